"""The controller for any plant: ``tau = Controller(scenario)(t, q, qdot)``, its phase and switches."""

from __future__ import annotations

import numpy as np
import pytest

from app.scenario.builtins import BUILTINS
from dynamics import compiled
from dynamics.controller import Controller
from dynamics.simulate import Stepper
from dynamics.vehicles import lift

SINGLE = [n for n, s in BUILTINS.items() if not s.is_fleet]


def random_states(s, count: int, seed: int = 0):
    """States on D near the scenario's start: positions and headings spread, base rates drawn."""
    rng = np.random.default_rng(seed)
    y = s.initial_state()
    n, k = s.vehicle.n, len(s.vehicle.base)
    for _ in range(count):
        q = y[:n].copy()
        q[:2] += rng.normal(0.0, 3.0, 2)
        q[2] += rng.normal(0.0, 1.5)
        yield q, lift(s.vehicle, q, rng.normal(0.0, 1.0, k))


@pytest.mark.parametrize("kind", ["disk", "robot"])
@pytest.mark.parametrize("name", SINGLE)
def test_its_torques_are_the_reference_controllers_in_every_phase(name, kind):
    """The compiled kernel's torques (where it writes the strategy) equal the reference
    VirtualSurfaceController's at random states on D, in every phase of the strategy."""
    compiled.prepare()
    s = BUILTINS[name].with_vehicle_kind(kind)
    fast = Controller(s)
    assert fast.loop == "compiled"  # every built-in is written by the compiled loop
    for p in range(len(fast.strategy.phases)):
        fast.reset(p)
        for q, qdot in random_states(s, 20, seed=p):
            ref = fast.controllers[p].torques(q, qdot)
            tau = fast.torques(q, qdot)
            assert tau.shape == ref.shape == (2,)
            assert np.allclose(tau, ref, rtol=1e-11, atol=1e-11), (p, tau, ref)


@pytest.mark.parametrize("kind", ["disk", "robot"])
def test_shown_the_live_loops_states_it_switches_when_the_live_loop_does(kind):
    """A plant (here the live loop's own steps) shows the controller its state every step: the
    controller enters each phase at the first state past the switch, within one step of the
    time the live loop locates by bisection, and its torques then are the live loop's."""
    compiled.prepare()
    s = BUILTINS["park"].with_vehicle_kind(kind)
    st = Stepper(s.vehicle, s.strategy_object(), s.initial_state())
    ctl = Controller(s)
    n = s.vehicle.n
    assert ctl.phase == 0 and ctl.phase_name == "approach" and ctl.switches == []
    for _ in range(3000):
        st.step()
        tau = ctl(st.t, st.y[:n], st.y[n:])
        assert ctl.phase == st.phase
        assert np.allclose(tau, st.torques(), atol=1e-11)
    assert [p for _, p in ctl.switches] == [p for _, p in st.switches] == ["turn", "roll"]
    for (t_ctl, _), (t_live, _) in zip(ctl.switches, st.switches, strict=True):
        assert 0.0 <= t_ctl - t_live < st.dt + 1e-9
    ctl.reset()
    assert ctl.phase == 0 and ctl.switches == [] and ctl.switch_points == []


def test_the_live_loop_and_the_fleet_keep_their_phase_in_a_controller():
    """Not a copy: a Stepper's phase and switches are its Controller's, and so are those of each
    member of a fleet."""
    from app.scenario.build import run_for

    s = BUILTINS["park"]
    st = Stepper(s.vehicle, s.strategy_object(), s.initial_state())
    assert isinstance(st.control, Controller)
    st.step(1500)
    assert st.switches is st.control.switches and st.phase == st.control.phase > 0
    c = BUILTINS["crossing"]
    _, fleet = run_for(c, c.strategy_object(), c.initial_state())
    assert fleet is not None
    assert all(isinstance(m.control, Controller) for m in fleet.steppers)


def test_it_is_made_from_a_vehicle_and_a_strategy_or_a_scenario_and_says_what_is_wrong():
    s = BUILTINS["bowl"]
    a, b = Controller(s), Controller(s.vehicle, s.strategy_object())
    q, qdot = next(random_states(s, 1))
    assert np.array_equal(a(0.0, q, qdot), b(0.0, q, qdot))
    with pytest.raises(TypeError, match="Controller\\(scenario\\) or Controller\\(vehicle"):
        Controller(s.vehicle)
    with pytest.raises(ValueError, match="engine = 'fast': must be one of"):
        Controller(s, engine="fast")
    with pytest.raises(ValueError, match=r"phase = 3: the strategy has phases 0\.\.0"):
        Controller(s, phase=3)
    ref = Controller(s, engine="reference")
    assert ref.loop == "reference" and ref.law is None
    assert np.allclose(ref(0.0, q, qdot), a(0.0, q, qdot), atol=1e-12)
