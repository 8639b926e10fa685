"""Following any path: the path-following heading law on loops, figure eights and the sine."""

from __future__ import annotations

import math

import numpy as np
import pytest

from app.experiments.tracking import paths, slanted_line, track_one
from app.scenario import FollowSpec, Scenario, ScenarioError, dumps, loads
from app.scenario.builtins import BUILTINS
from dynamics.simulate import Stepper, simulate_fixed
from surfaces import CurveDrive, CurveTrough
from tests.conftest import assert_round_trips


@pytest.mark.parametrize("name", ["circle r=5", "figure eight (half-width 6)"])
def test_closed_paths_are_tracked_tightly_at_speed_one(name):
    r = track_one((paths()[name], 1.0, 1.0))
    assert r["max_distance"] < 0.03
    assert r["mean_speed"] == pytest.approx(1.0, abs=0.02)


def test_the_sine_is_tracked_without_the_pt2_lag():
    r = track_one((paths()["sine (PT-2)"], 1.0, 1.0))
    assert r["max_distance"] < 0.03  # PT-2's own law lags by ~0.4 (test_simulate)


def test_norm_saturation_removes_the_slanted_line_bias():
    componentwise = slanted_line("componentwise")["steady_offset"]
    norm = slanted_line("norm")["steady_offset"]
    assert componentwise > 0.1 and norm < 1e-3


def test_frame_gives_tangent_curvature_and_signed_offset():
    wp = paths()["circle r=5"][0]
    curve = CurveTrough(wp, closed=True).curve
    tx, ty, kappa, n, directed = curve.frame_at(0.0, 4.0)  # inside the ccw circle: left
    assert directed
    assert n == pytest.approx(1.0, abs=0.02) and kappa == pytest.approx(0.2, abs=0.01)
    assert tx == pytest.approx(-1.0, abs=0.01) and abs(ty) < 0.01


def test_follow_scenarios_round_trip_and_need_a_path():
    s = BUILTINS["figure-eight"]
    assert_round_trips(s)
    text = dumps(s).split("[[surface]]")[0]  # the strategy without its path
    with pytest.raises(ScenarioError, match="needs a curve path term"):
        loads(text)


def test_fixed_step_run_through_the_self_crossing():
    s = BUILTINS["figure-eight"]
    tr = simulate_fixed(s.vehicle, s.strategy_object(), s.initial_state(), 30.0, 0.05)
    curve = s.terms[0].curve
    d = [
        math.hypot(x - curve.closest_at(x, y)[0], y - curve.closest_at(x, y)[1])
        for x, y in tr.q[tr.t > 15][:, :2]
    ]
    assert max(d) < 0.03
    assert np.array_equal(tr.t, np.arange(len(tr.t)) * 0.05)


def test_live_stepper_uses_the_heading_law():
    wp = paths()["circle r=5"][0]
    s = Scenario(
        "c",
        "",
        BUILTINS["line"].vehicle,
        (
            ("x", wp[1][0]),
            ("y", wp[1][1]),
            ("theta", math.atan2(wp[2][1] - wp[0][1], wp[2][0] - wp[0][0])),
        ),
        FollowSpec(),
        (CurveTrough(wp, closed=True), CurveDrive(wp, closed=True, c=1.0)),
    )
    st = Stepper(s.vehicle, s.strategy_object(), s.initial_state(), dt=0.005)
    st.step(4000)
    r = math.hypot(st.y[0], st.y[1])
    assert abs(r - 5.0) < 0.05
