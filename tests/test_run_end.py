"""Runs that end and say what happened: the goal reached, a calm stop, spinning in place."""

from __future__ import annotations

import math

import numpy as np
import pytest

from app.live.simulation import GOAL_TOLERANCE, Simulation, wrapped
from app.live.state import AppState
from app.scenario import guide
from app.scenario.builtins import BUILTINS, COMPARISONS, REPORT_SCENARIOS
from app.scenario.model import DescentSpec
from dynamics.control import Gains

APP_BUILTINS = [n for n in BUILTINS if n not in REPORT_SCENARIOS and n not in COMPARISONS]
"""A comparison's vehicle is the side that does not settle; its ghost is a built-in tested here."""


def run_to_the_end(name: str):
    s = BUILTINS[name]
    sim = Simulation()
    sim.start(s)
    n = s.vehicle.n
    rows = []
    while sim.stepper.t < s.duration - 1e-9:
        sim.run_steps(1)
        sim.check_goal()
        st = sim.stepper
        rows.append((st.t, st.y[n + 2], *st.torques()))
    return sim, np.array(rows)


@pytest.mark.parametrize("name", [n for n in APP_BUILTINS if BUILTINS[n].goal() is not None])
def test_every_app_builtin_with_a_goal_ends_calmly(name):
    """Within 10 s of reaching its goal, |θ̇| < 0.01 and |τ| < 0.01, with no torque jumps."""
    sim, r = run_to_the_end(name)
    assert sim.reached is not None, f"{name} never came within {GOAL_TOLERANCE} of its goal"
    t_reach, error = sim.reached
    assert error < GOAL_TOLERANCE and t_reach < BUILTINS[name].duration - 10
    after, late = r[r[:, 0] >= t_reach], r[r[:, 0] >= t_reach + 10]
    assert np.abs(late[:, 1]).max() < 0.01, "still turning 10 s after reaching the goal"
    assert np.abs(late[:, 2:]).max() < 0.01, "still pushing 10 s after reaching the goal"
    assert np.abs(np.diff(after[:, 2:], axis=0)).max() < 0.05, "a torque spike after the goal"
    assert sim.end_message().startswith(f"ended at t = {BUILTINS[name].duration:.1f} s: reached")


def test_the_only_app_builtin_without_a_goal_is_a_loop_and_the_guide_says_so():
    goalless = [n for n in APP_BUILTINS if BUILTINS[n].goal() is None]
    assert goalless == ["figure-eight"]
    assert "no end" in guide.caveat(BUILTINS["figure-eight"])


@pytest.mark.parametrize("name", REPORT_SCENARIOS)
def test_the_reports_five_say_why_they_do_not_settle(name):
    """They reproduce the report as stated; the run's end message carries the reason."""
    assert guide.caveat(BUILTINS[name])
    st = AppState(BUILTINS[name], resolution=32)
    st.set_speed(10.0)
    while not st.ended:
        st.advance(0.25)
    assert st.status.startswith("ended at t = ") and guide.caveat(BUILTINS[name]) in st.status


def test_orient_settle_ends_4_9_from_the_goal_as_its_caveat_says():
    sim, _ = run_to_the_end("orient-settle")
    assert sim.reached is None and sim.distance_to_goal == pytest.approx(4.9, abs=0.05)
    assert "4.9 from the goal" in guide.caveat(BUILTINS["orient-settle"])


def test_reaching_the_goal_is_said_once_with_the_time_and_error():
    sim = Simulation()
    sim.start(BUILTINS["park"])
    said = []
    while sim.stepper.t < 30:
        sim.run_steps(10)
        if (m := sim.check_goal()) is not None:
            said.append(m)
    assert len(said) == 1
    t, e = sim.reached
    assert said[0] == f"reached the goal at t = {t:.1f} s, error {e:.3f}" and e < GOAL_TOLERANCE


def test_spinning_in_place_is_detected_and_said():
    """K* = 50 with a = 0 on the demo spins the disk on the spot (the issue's θ = 676 rad)."""
    from dataclasses import replace

    s = replace(BUILTINS["demo"], strategy=DescentSpec(Gains(50.0, 0.0)))
    st = AppState(s, resolution=32)
    st.set_speed(10.0)
    for _ in range(200):
        st.advance(0.25)
        if "spin" in st.warnings:
            break
    assert st.warnings["spin"].startswith("spinning in place")
    assert "K* = 50" in st.warnings["spin"] and st.playing  # said, and it runs on


@pytest.mark.parametrize("name", ["demo", "line", "park"])
def test_a_tiny_spin_inertia_pauses_with_its_cause_named(name):
    from dataclasses import replace

    s = BUILTINS[name]
    st = AppState(replace(s, vehicle=replace(s.vehicle, J_spin=0.001)), resolution=32)
    for _ in range(20):
        st.advance(0.05)
    assert not st.playing and st.status.startswith("paused: the simulation blew up")
    assert "J_spin = 0.001 is small" in st.status


def test_a_calm_run_raises_no_spin_warning():
    st = AppState(BUILTINS["park"], resolution=32)
    st.set_speed(10.0)
    while not st.ended:
        st.advance(0.25)
        assert "spin" not in st.warnings


@pytest.mark.parametrize("angle", [0.0, 1.0, -3.0, math.pi, -math.pi, 676.0, 132287.0])
def test_theta_is_wrapped_into_minus_pi_to_pi(angle):
    w = wrapped(angle)
    assert -math.pi < w <= math.pi
    assert math.isclose(math.cos(w), math.cos(angle), abs_tol=1e-9)
    assert math.isclose(math.sin(w), math.sin(angle), abs_tol=1e-9)


def test_the_first_browser_starts_the_run_at_t_0():
    st = AppState(BUILTINS["demo"], resolution=32)
    st.wait_for_viewer()
    for _ in range(10):
        st.advance(0.25)
    assert st.stepper.t == 0.0 and not st.playing and "waiting" in st.status
    st.viewer_connected()
    assert st.playing and st.stepper.t == 0.0
    st.advance(0.25)
    t = st.stepper.t
    st.viewer_connected()  # a second browser changes nothing
    assert st.stepper.t == t and st.playing
