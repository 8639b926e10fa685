"""Scenario files: strict loading against a catalogue of bad files, exact round trips."""

from __future__ import annotations

import math
from dataclasses import fields

import pytest
from hypothesis import given
from hypothesis import strategies as st

from app.scenario import (
    DescentSpec,
    OrientSettleSpec,
    Scenario,
    ScenarioError,
    dumps,
    load,
    loads,
    save,
)
from app.scenario.builtins import BUILTINS
from app.scenario.fields import field
from app.scenario.toml import as_saved
from dynamics import engine
from dynamics.control import Gains
from dynamics.vehicles import RollingDisk, TwoWheeledRobot, rigid_robot_problem
from surfaces import CurveTrough, Drive, GaussianObstacle, GoalBowl, LineTrough, PathTrough
from tests.conftest import assert_round_trips

GOOD = """
name = "t"
[vehicle]
kind = "disk"
[start]
x = 1.0
[strategy]
kind = "descent"
K_star = 6
a = 2
[[surface]]
kind = "obstacle"
x_o = 1.0
y_o = 2.0
"""


def test_minimal_file_loads_with_defaults():
    s = loads(GOOD)
    assert s.vehicle == RollingDisk()
    assert s.strategy == DescentSpec(Gains(6.0, 2.0))
    assert s.terms == (GaussianObstacle(1.0, 2.0),)
    assert dict(s.start)["x"] == 1.0 and dict(s.start)["theta"] == 0.0


@pytest.mark.parametrize("name", list(BUILTINS))
def test_builtins_round_trip_exactly(name, tmp_path):
    s = BUILTINS[name]
    path = tmp_path / "s.toml"
    save(s, path)
    assert load(path) == as_saved(s)
    assert dumps(load(path)) == dumps(s)


def within(owner: str, name: str):
    """Any float the table of fields allows for ``owner.name`` (what a file may hold)."""
    spec = field(owner, name)
    values = st.floats(spec.low, spec.high, allow_nan=False, allow_infinity=False)
    if spec.least > 0:  # 0 (none), or at least its least size
        return values.filter(lambda v: v == 0 or abs(v) >= spec.least)
    return values


def record(cls, owner: str, **fixed):
    """``cls`` built from values drawn within each of its fields' ranges."""
    names = [f.name for f in fields(cls) if f.name not in fixed]
    return st.builds(
        cls, **{n: within(owner, n) for n in names}, **{k: st.just(v) for k, v in fixed.items()}
    )


buildable_robots = (
    st.fixed_dictionaries({f.name: within("robot", f.name) for f in fields(TwoWheeledRobot)})
    .filter(lambda kw: not rigid_robot_problem(**kw))
    .map(lambda kw: TwoWheeledRobot(**kw))
)
"""A lumped robot within the table's ranges that a rigid robot can have."""

term_strategy = st.one_of(
    record(GoalBowl, "goal"),
    record(LineTrough, "line"),
    record(PathTrough, "path", shape="sine") | record(PathTrough, "path", shape="line"),
    record(Drive, "drive"),
    record(GaussianObstacle, "obstacle"),
)


@given(
    st.lists(term_strategy, max_size=6),
    record(RollingDisk, "disk") | buildable_robots,
    st.text(max_size=40),
    within("start", "x"),
    st.booleans(),
)
def test_random_scenarios_round_trip_exactly(terms, vehicle, name, x0, orient):
    coords = list(vehicle.coordinates)
    rates = [f"{vehicle.coordinates[i]}dot" for i in vehicle.actuated]
    start = tuple((c, x0 if c == "x" else 0.0) for c in coords + rates)
    strategy = OrientSettleSpec(1.5, -2.0, 0.3, 0.1) if orient else DescentSpec(Gains(3.0, 0.5))
    s = Scenario(name, 'd\n"quoted" \\ back', vehicle, start, strategy, tuple(terms), 12.5)
    assert_round_trips(s)


def test_curve_terms_round_trip():
    s = BUILTINS["line"].with_terms((CurveTrough(((0, 0), (1, 2), (3, 1)), closed=False),))
    assert_round_trips(s)


def with_(text: str, old: str, new: str) -> str:
    assert old in text
    return text.replace(old, new)


BAD = [
    (
        with_(GOOD, 'kind = "disk"', 'kind = "car"'),
        "vehicle.kind = 'car': must be one of 'disk', 'robot'",
    ),
    (with_(GOOD, 'kind = "disk"', 'kind = "disk"\nmass = 2.0'), "vehicle.mass: unknown key"),
    (
        with_(GOOD, 'kind = "disk"', 'kind = "disk"\nm = -1.0'),
        "vehicle.m = -1.0: must be a number in [0.01, 100]",
    ),
    (
        with_(GOOD, 'kind = "disk"', 'kind = "disk"\nrho = 0.0'),
        "vehicle.rho = 0.0: must be a number in [0.05, 10]",
    ),
    (
        with_(GOOD, 'kind = "disk"', 'kind = "disk"\nJ_spin = "1"'),
        "vehicle.J_spin = '1': must be a number",
    ),
    (
        with_(GOOD, 'kind = "disk"', 'kind = "disk"\nJ_roll = nan'),
        "vehicle.J_roll = nan: must be a number in [0.001, 100]",
    ),
    (
        with_(GOOD, 'kind = "disk"', 'kind = "disk"\nm = inf'),
        "vehicle.m = inf: must be a number in [0.01, 100]",
    ),
    (with_(GOOD, 'kind = "disk"', 'kind = "disk"\nm = true'), "vehicle.m = True: must be a number"),
    (with_(GOOD, "x = 1.0", "x = 1.0\npsi_R = 2.0"), "start.psi_R: unknown key"),
    (
        with_(GOOD, "x = 1.0", "x = 1e300"),
        "start.x = 1e+300: must be a number in [-500, 500]",
    ),
    (with_(GOOD, "a = 2", "a = -2"), "strategy.a = -2: must be a number in [0, 50]"),
    (with_(GOOD, "K_star = 6", "K_star = [6]"), "strategy.K_star = [6]: must be a number"),
    (with_(GOOD, 'kind = "descent"', 'kind = "teleport"'), "strategy.kind = 'teleport'"),
    (
        with_(GOOD, 'kind = "descent"', 'kind = "descent"\nepsilon = 0.1'),
        "strategy.epsilon: unknown key",
    ),
    (
        with_(GOOD, 'kind = "obstacle"', 'kind = "obstacle"\nbeta = 0.0'),
        "surface[0].beta = 0.0: must be a number in [0.01, 100]",
    ),
    (
        with_(GOOD, 'kind = "obstacle"', 'kind = "obstacle"\nbeta = -1.0'),
        "surface[0].beta = -1.0: must be a number in [0.01, 100]",
    ),
    (
        with_(GOOD, 'kind = "obstacle"', 'kind = "obstacle"\nweight = 0'),
        "surface[0].weight = 0: must be a number in [0.001, 100]",
    ),
    (
        with_(GOOD, 'kind = "obstacle"', 'kind = "volcano"'),
        "surface[0].kind = 'volcano': must be one of",
    ),
    (
        with_(GOOD, 'kind = "obstacle"', 'kind = "obstacle"\nradius = 1.0'),
        "surface[0].radius: unknown key",
    ),
    (with_(GOOD, "x_o = 1.0", 'x_o = "left"'), "surface[0].x_o = 'left': must be a number"),
    (
        GOOD + '[[surface]]\nkind = "curve"\nwaypoints = [[0, 0], [1]]\n',
        "surface[1].waypoints[1] = [1]: must be an [x, y] pair",
    ),
    (
        GOOD + '[[surface]]\nkind = "curve"\nwaypoints = [[0, 0], [0, 0]]\n',
        "surface[1]: waypoints: two consecutive waypoints coincide",
    ),
    (
        GOOD + '[[surface]]\nkind = "curve"\nwaypoints = [[0, 0], [1, 1]]\nclosed = true\n',
        "surface[1]: waypoints: 2 distinct points given",
    ),
    (
        GOOD + '[[surface]]\nkind = "curve"\nwaypoints = 3\n',
        "surface[1].waypoints = 3: must be a list",
    ),
    (
        GOOD + '[[surface]]\nkind = "path"\nshape = "zigzag"\n',
        "surface[1].shape = 'zigzag': must be one of 'line', 'sine'",
    ),
    (GOOD + "surprise = 1\n", "surface[0].surprise: unknown key"),
    ("name = 3\n[vehicle]\nkind='disk'\n", "name = 3: must be a string"),
    ("[start]\nx = 1.0\n", "vehicle: missing; a table is required"),
    ("vehicle = 3\n", "vehicle = 3: must be a table"),
    (
        "[vehicle]\nkind='disk'\n[strategy]\nkind='orient-settle'\nepsilon=0\n",
        "strategy.epsilon = 0: must be a number in [0.001, 3.14]",
    ),
    (
        "[vehicle]\nkind='disk'\n[strategy]\nkind='orient-settle'\n[strategy.orient]\nk=1\n",
        "strategy.orient.k: unknown key",
    ),
    ("[vehicle]\nkind='disk'\nduration = 0\n", "vehicle.duration: unknown key"),
    ("duration = -1\n[vehicle]\nkind='disk'\n", "duration = -1: must be a number in [0.1, 10000]"),
    ("[vehicle]\nkind='disk'\n[[surface]]\n", "surface[0].kind: missing"),
    ("[vehicle]\nkind='disk'\nsurface = 1\n", "vehicle.surface: unknown key"),
    (
        "[vehicle]\nkind='disk'\n[surface]\nkind='goal'\n",
        "surface = {'kind': 'goal'}: must be an array of tables",
    ),
    ("this is not toml", "not valid TOML"),
]


@pytest.mark.parametrize("text, message", BAD)
def test_bad_files_give_one_clear_error(text, message):
    with pytest.raises(ScenarioError) as err:
        loads(text)
    assert message in str(err.value)
    assert "\n" not in str(err.value)


def test_unreadable_and_binary_files(tmp_path):
    with pytest.raises(ScenarioError, match="cannot read"):
        load(tmp_path / "missing.toml")
    p = tmp_path / "latin1.toml"
    p.write_bytes('name = "caf\xe9"\n'.encode("latin-1"))
    with pytest.raises(ScenarioError, match="not UTF-8"):
        load(p)


def test_save_is_atomic_and_leaves_no_temporary_files(tmp_path):
    p = tmp_path / "s.toml"
    save(BUILTINS["sine"], p)
    save(BUILTINS["line"], p)
    assert load(p) == as_saved(BUILTINS["line"])
    assert [f.name for f in tmp_path.iterdir()] == ["s.toml"]


@pytest.mark.parametrize("vehicle", [RollingDisk(rho=0.5), TwoWheeledRobot(d=0.7)])
def test_initial_state_from_base_rates_satisfies_the_constraints(vehicle):
    rates = [f"{vehicle.coordinates[i]}dot" for i in vehicle.actuated]
    start = (("x", 1.0), ("theta", 0.7), (rates[0], 1.5), (rates[1], -0.5))
    s = Scenario("v", "", vehicle, start, DescentSpec(), ())
    y0 = s.initial_state()
    n = vehicle.n
    assert engine.constraint_residual(vehicle, y0[:n], y0[n:]) < 1e-14
    assert y0[0] == 1.0 and y0[2] == 0.7
    for name, value in start[2:]:
        assert y0[n + vehicle.coordinates.index(name[:-3])] == pytest.approx(value)


def test_orient_settle_surfaces_are_the_normal_forms():
    s = BUILTINS["orient-settle"].strategy_object()
    orient, settle = (p.surface for p in s.phases)
    assert orient.value(3.0, 2.0) == pytest.approx(2.0)  # y²/2
    assert settle.value(3.0, 2.0) == pytest.approx(4.5)  # x²/2 (the report's tan(π/2) form fails)
    assert s.epsilon == 0.05 and s.theta_f == 0.0
    assert [p.gains for p in s.phases] == [Gains(6.0, 2.0), Gains(0.0, 2.0)]


def test_saved_files_hold_12_digits_and_no_noise():
    from dataclasses import replace

    from app.scenario.toml import number_text

    assert number_text(6.123233995736766e-16) == "0.0"
    assert number_text(math.pi / 3) == "1.0471975512"
    assert number_text(2.0) == "2.0" and number_text(-1e20) == "-1e+20"
    s = BUILTINS["line"]
    noisy = replace(s, start=(("x", math.cos(math.pi / 2) * 7), *s.start[1:]))
    assert noisy.start[0][1] != 0.0  # 4.3e-16
    text = dumps(noisy)
    assert "\nx = 0.0\n" in text and "\ntheta = 1.0471975512\n" in text
    assert "e-1" not in text
    for builtin in BUILTINS.values():
        assert_round_trips(builtin)


ROBOT_FILE = """name = "r"
[vehicle]
kind = "robot"
{vehicle}
[start]
x = 1.0
[strategy]
kind = "descent"
[[surface]]
kind = "goal"
"""


def test_a_robot_file_takes_its_parts_and_makes_the_lumped_set():
    parts = "\n".join(
        [
            "chassis_mass = 3.0",
            "chassis_inertia = 0.7",
            "wheel_mass = 0.4",
            "wheel_spin_inertia = 0.05",
            "wheel_diameter_inertia = 0.03",
            "rho = 0.4",
            "d = 0.9",
        ]
    )
    s = loads(ROBOT_FILE.format(vehicle=parts))
    v = s.vehicle
    assert (v.m, v.rho, v.J_roll, v.d) == (3.8, 0.4, 0.05, 0.9)
    assert v.I_body == pytest.approx(0.7 + 2 * (0.03 + 0.4 * 0.9**2 / 4), rel=1e-15)
    assert loads(dumps(s)).vehicle == as_saved(s).vehicle  # saved as the lumped set it makes


@pytest.mark.parametrize(
    "vehicle, message",
    [
        ("m = 1.0\nI_body = 1.0\nJ_roll = 1.0", "vehicle: robot J_roll = 1 with m = 1, rho = 1:"),
        ("I_body = 0.6", "vehicle: robot I_body = 0.6: no rigid robot"),
        ("wheel_mass = 0.1\nwheel_spin_inertia = 0.5", "vehicle: wheel_spin_inertia = 0.5: a whee"),
        ("wheel_mass = 0.5\nm = 2.0", "vehicle: m with a robot's parts"),
        ("wheel_mass = -1.0", "vehicle.wheel_mass = -1.0: must be a number in [0.01, 100]"),
    ],
)
def test_a_robot_no_one_can_build_is_refused_in_one_line(vehicle, message):
    with pytest.raises(ScenarioError) as err:
        loads(ROBOT_FILE.format(vehicle=vehicle))
    text = str(err.value)
    assert text.startswith(message) and "\n" not in text, text
