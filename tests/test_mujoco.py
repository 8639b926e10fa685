"""Our equations and our controller against MuJoCo (the mujoco extra, in the test extra)."""

from __future__ import annotations

import itertools
import math
import os
import subprocess
import sys

import numpy as np
import pytest

from app.scenario.builtins import BUILTINS
from dynamics import compiled
from dynamics.controller import Controller
from dynamics.mujoco_plant import MujocoPlant, mjcf, run, wheel_parts
from dynamics.simulate import simulate
from dynamics.strategies import wrap_angle
from dynamics.vehicles import RobotParts, RollingDisk, TwoWheeledRobot

if os.environ.get("CI") != "true":  # in CI the test extra installs it: a missing one fails
    pytest.importorskip("mujoco", reason="mujoco is not installed (pip install -e '.[mujoco]')")

VEHICLES = [
    RollingDisk(),
    RollingDisk(m=2.0, rho=0.5, J_spin=0.3, J_roll=0.9),  # J_roll > 2 J_spin: an armature
    TwoWheeledRobot(),
    TwoWheeledRobot(m=3.0, rho=0.4, I_body=1.0, J_roll=0.05, d=0.9),
]


@pytest.mark.parametrize("vehicle", VEHICLES, ids=repr)
def test_mujocos_mass_matrix_on_our_coordinates_is_our_metric(vehicle):
    rng = np.random.default_rng(0)
    for _ in range(5):
        y0 = np.zeros(2 * vehicle.n)
        y0[: vehicle.n] = rng.normal(0.0, 2.0, vehicle.n)
        plant = MujocoPlant(vehicle, y0)
        q, _ = plant.state()
        assert np.allclose(q, y0[: vehicle.n], atol=1e-12)
        assert np.max(np.abs(plant.mass_matrix() - vehicle.metric(q))) < 1e-14


def test_a_robots_parts_are_its_mujoco_bodies():
    parts = RobotParts(3.0, 0.7, 0.4, 0.05, 0.03, 0.4, 0.9)
    robot = TwoWheeledRobot.from_parts(parts)
    plant = MujocoPlant(robot, parts=parts)
    assert np.allclose(plant.mass_matrix(), robot.metric(np.zeros(5)), atol=1e-14)
    assert np.isclose(plant.model.body("psi_R").mass[0], 0.4)
    assert TwoWheeledRobot.from_parts(wheel_parts(robot)) == robot
    with pytest.raises(ValueError, match="are not this robot's"):
        mjcf(TwoWheeledRobot(), parts=parts)


def torques(t, q, qdot):
    return np.array([0.3 * np.sin(t), 0.5 * np.cos(0.7 * t)])


@pytest.mark.parametrize("vehicle", [RollingDisk(), TwoWheeledRobot()], ids=repr)
def test_open_loop_errors_halve_with_mujocos_step(vehicle):
    """The same torques on both: MuJoCo's error against our accurate solve is first order in
    its step (Euler, the contact's time constant two steps) and extrapolates to ~0."""
    y0 = np.zeros(2 * vehicle.n)
    y0[2] = 0.4
    ours = simulate(vehicle, torques=torques, y0=y0, t_end=3.0, sample_dt=1.0, rtol=1e-12)
    qs = [
        run(MujocoPlant(vehicle, y0, timestep=dt), torques, 3.0, sample_dt=1.0).y[:, : vehicle.n]
        for dt in (0.002, 0.001, 0.0005)
    ]
    errs = [np.max(np.abs(q - ours.q)) for q in qs]
    assert errs[0] < 5e-3
    for a, b in itertools.pairwise(errs):
        assert 1.9 < a / b < 2.1, errs
    assert np.max(np.abs(2 * qs[2] - qs[1] - ours.q)) < 0.02 * errs[2]


@pytest.mark.parametrize("kind", ["disk", "robot"])
def test_the_scenarios_controller_parks_the_mujoco_vehicle(kind):
    compiled.prepare()
    s = BUILTINS["park"].with_vehicle_kind(kind)
    spec = s.strategy
    ctl = Controller(s)
    tr = run(MujocoPlant(s.vehicle, s.initial_state()), ctl, s.duration, sample_dt=0.05)
    ours = simulate(s.vehicle, s.strategy_object(), s.initial_state(), s.duration, 0.05)
    q = tr.q[-1]
    assert math.hypot(q[0] - spec.x_f, q[1] - spec.y_f) < 0.01
    assert abs(wrap_angle(q[2] - spec.theta_f)) < 0.01
    assert [n for _, n in tr.switches] == [n for _, n in ours.switches] == ["turn", "roll"]
    assert all(abs(a[0] - b[0]) < 0.02 for a, b in zip(tr.switches, ours.switches, strict=True))
    assert np.array_equal(np.unique(tr.phase), [0, 1, 2])


def test_simulate_on_the_mujoco_plant_from_the_command_line():
    out = subprocess.run(
        [sys.executable, "-m", "app", "simulate", "park", "--plant", "mujoco", "--t-end", "30"],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert out.returncode == 0, out.stderr
    last = out.stdout.strip().splitlines()[-1]
    assert last.startswith("park: 3001 samples to t = 30 s") and "switched to roll" in last
    bad = subprocess.run(
        [sys.executable, "-m", "app", "simulate", "crossing", "--plant", "mujoco"],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert bad.returncode == 2
    assert bad.stderr.strip().endswith("crossing is a fleet; the MuJoCo plant is one vehicle")


def test_the_docs_mujoco_robot_parks_as_written():
    from pathlib import Path

    readme = (Path(__file__).resolve().parents[1] / "docs" / "guide" / "python.md").read_text()
    block = readme.split("## The controller on any plant")[1].split("```python\n")[1]
    namespace: dict = {}
    exec(compile(block.split("```")[0], "README MuJoCo snippet", "exec"), namespace)
    ctl, q = namespace["ctl"], namespace["q"]
    assert len(block.split("```")[0].strip().splitlines()) <= 12
    assert ctl.phase_name == "roll" and [n for _, n in ctl.switches] == ["turn", "roll"]
    assert math.hypot(q[0], q[1]) < 0.01 and abs(q[2]) < 0.01
