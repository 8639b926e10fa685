"""Hostile but plausible input that once stopped the server or hung it (issue 13), each a case:
refused at once with one short line, or run without harm."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from app.live.state import AppState, EditError
from app.scenario import ScenarioError, loads
from app.scenario.builtins import BUILTINS
from app.scenario.toml import dumps
from tests.conftest import assert_round_trips

LINE = dumps(BUILTINS["line"])
DEMO = dumps(BUILTINS["demo"])
KEEP_OUT = dumps(BUILTINS["keep-out"])
EIGHT = dumps(BUILTINS["figure-eight"])
CROSSING = dumps(BUILTINS["crossing"])


def curve(points, closed=False) -> str:
    pts = ", ".join(f"[{x!r}, {y!r}]" for x, y in points)
    return f'\n[[surface]]\nkind = "curve"\nwaypoints = [{pts}]\nclosed = {str(closed).lower()}\n'


def swap(text: str, old: str, new: str) -> str:
    assert old in text, old
    return text.replace(old, new, 1)


ROBOT = dumps(BUILTINS["line"].with_vehicle_kind("robot"))
PARK = dumps(BUILTINS["park"])
CASES = {
    "J_spin = 1e-300": swap(LINE, "J_spin = 1.0", "J_spin = 1e-300"),
    "J_spin = 5e-324": swap(LINE, "J_spin = 1.0", "J_spin = 5e-324"),
    "J_roll = 1e-300": swap(LINE, "J_roll = 1.0", "J_roll = 1e-300"),
    "robot d = 5e-324": swap(ROBOT, "d = 1.0", "d = 5e-324"),
    "400-digit m": swap(LINE, "m = 1.0", "m = " + "9" * 400),
    "a line's max_slope 1e-300, weight 1e300": LINE
    + '\n[[surface]]\nkind = "line"\nmax_slope = 1e-300\nweight = 1e300\n',
    # round 3, item 7: a denormal cap on a goal bowl or a line trough divided by zero
    "a goal bowl's max_slope 5e-324": LINE + '\n[[surface]]\nkind = "goal"\nmax_slope = 5e-324\n',
    "a line's max_slope 5e-324": LINE + '\n[[surface]]\nkind = "line"\nmax_slope = 5e-324\n',
    "a capped goal bowl of weight 0": LINE
    + '\n[[surface]]\nkind = "goal"\nmax_slope = 1.0\nweight = 0.0\n',
    "park's speed limit 5e-324": swap(PARK, "max_speed = 0.0", "max_speed = 5e-324"),
    "navigate x_f = 1e7": swap(KEEP_OUT, "x_f = 12.0", "x_f = 10000000.0"),
    "navigate x_f = 1e300": swap(KEEP_OUT, "x_f = 12.0", "x_f = 1e300"),
    "alpha = 1.79e308": swap(DEMO, "alpha = 8.0", "alpha = 1.79e308"),
    "weight = 1e300": swap(DEMO, "weight = 0.2", "weight = 1e300"),
    "drive c = 1e300": swap(LINE, "c = 1.0", "c = 1e300"),
    "amplitude = 1e300": swap(LINE, "amplitude = 1.0", "amplitude = 1e300"),
    "K_star = 1e6": swap(LINE, "K_star = 6.0", "K_star = 1000000.0"),
    "a drive of 1e6": swap(LINE, "c = 1.0", "c = 1000000.0"),
    "65 curves of 500 waypoints": LINE
    + "".join(curve([(k * 0.01 + j, (j % 7) * 0.3) for k in range(500)]) for j in range(65)),
    "a closed curve through collinear points": LINE + curve([(0, 0), (1, 0), (2, 0)], True),
    "waypoints 1e-8 apart under follow": swap(
        EIGHT, "[[surface]]", curve([(0, 0), (1e-8, 0), (1, 1)]) + "[[surface]]"
    ),
    "a mover on equal waypoints": CROSSING
    + "\n[[movers]]\nradius = 1.0\nwaypoints = [[0.0, 0.0], [0.0, 0.0]]\n",
    "surface = 0.0 in a follow scenario": EIGHT.split("[[surface]]")[0] + "surface = 0.0\n",
    "surface = true in a follow scenario": EIGHT.split("[[surface]]")[0] + "surface = true\n",
    "1000 nested [": "x = " + "[" * 1000 + "]" * 1000 + "\n" + LINE,
    "a 5000-level dotted key": "[" + ".".join(["a"] * 5000) + "]\nb = 1\n" + LINE,
    "a 100k-waypoint array": LINE + curve([(k * 0.001, 0.0) for k in range(100_000)]),
    "a barrier containing the start": LINE
    + '\n[[surface]]\nkind = "barrier"\nx_o = -6.0\ny_o = 4.0\nradius = 2.0\n',
    "5000 barriers": LINE
    + "".join(
        f'\n[[surface]]\nkind = "barrier"\nx_o = {k % 100}.5\ny_o = {20 + k // 100}.5\n'
        f"radius = 0.1\n"
        for k in range(5000)
    ),
}


@pytest.mark.parametrize("name", list(CASES))
def test_hostile_files_are_refused_in_one_short_line(name):
    # split: a document may also be refused by its TOML (the dotted key's bracket-less table)
    with pytest.raises(ScenarioError) as err:
        loads(CASES[name])
    message = str(err.value)
    assert "\n" not in message and len(message) < 400, message[:500]


def test_the_gui_edit_that_stopped_the_server_is_refused():
    st = AppState(BUILTINS["demo"], resolution=32)
    curve_id = next(i for i, t in st.terms() if t.kind == "curve")
    before = st.scenario
    with pytest.raises(EditError, match="turns back on itself"):
        st.update_term(curve_id, closed=True, waypoints=[(0, 0), (1, 0), (2, 0)])
    assert st.scenario == before


def cli(*args: str, timeout: float = 60) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "app", *args], capture_output=True, text=True, timeout=timeout
    )


@pytest.mark.parametrize(
    "args",
    [
        ("simulate", "line", "--t-end", "1e308"),
        ("simulate", "line", "--t-end", "1e9"),
        ("simulate", "line", "--t-end", "1e6"),
        ("simulate", "line", "--sample-dt", "1e-300"),
        ("simulate", "line", "--sample-dt", "5e-324"),
        ("simulate", "line", "--sample-dt", "1e-7"),
        ("simulate", "line", "--t-end", "10000", "--sample-dt", "0.001"),
        ("sweep", "random-parking", "--seed", "-1"),
        ("sweep", "line", "--grid", "1000", "--headings", "64"),
        ("sweep", "line", "--t-end", "1e9"),
        ("reproduce", "--out", "/proc/x"),
        ("check", "disk", "--param", "J_spin=5e-324"),
        ("simulate", "/dev/zero"),
        ("--host", "999.1.1.1", "--port", "0"),
        ("sweep", "crossing", "--jobs", "100000"),
    ],
)
def test_command_line_refuses_in_one_line(args):
    out = cli(*args)
    assert out.returncode == 2, (out.returncode, out.stderr[-500:])
    lines = [line for line in out.stderr.splitlines() if line.strip()]
    assert "Traceback" not in out.stderr and "error:" in lines[-1]
    assert sum("error:" in line for line in lines) == 1


def test_reproduce_onto_a_file_or_a_read_only_folder_is_one_line(tmp_path):
    target = tmp_path / "a-file"
    target.write_text("x")
    assert cli("reproduce", "--out", str(target)).returncode == 2
    if os.geteuid() != 0:  # root writes anywhere: the read-only case needs a plain user
        ro = tmp_path / "ro"
        ro.mkdir(mode=0o500)
        out = cli("reproduce", "--out", str(ro))
        assert out.returncode == 2 and "cannot write" in out.stderr


def test_simulate_on_a_fifo_does_not_hang(tmp_path):
    fifo = tmp_path / "pipe.toml"
    os.mkfifo(fifo)
    out = cli("simulate", str(fifo), timeout=30)
    assert out.returncode == 2 and "not a regular file" in out.stderr


def test_a_stiff_system_costs_a_bounded_number_of_evaluations():
    """Found by the fuzz: the figure eight with J_spin = 0.001 and b = 48.8 made the adaptive
    integrator crawl for minutes of evaluations; the budget grows with the simulated time."""
    from dataclasses import replace

    from dynamics.integrate import EVALUATIONS_BASE, EVALUATIONS_PER_SECOND, BlowUpError
    from dynamics.simulate import simulate

    s = BUILTINS["figure-eight"]
    s = replace(s, vehicle=replace(s.vehicle, J_spin=0.001), strategy=replace(s.strategy, b=48.76))
    with pytest.raises(BlowUpError) as err:
        simulate(s.vehicle, s.strategy_object(), s.initial_state(), 1.0, 0.01)
    budget = EVALUATIONS_BASE + EVALUATIONS_PER_SECOND * 1.0
    assert f"more than {int(budget)} evaluations" in err.value.reason


def test_the_gui_keeps_the_caps_a_file_has():
    """What the GUI may make, a file may hold: else --resume of its autosave would fail."""
    from app.scenario.fields import MAX_BARRIERS

    st = AppState(BUILTINS["line"], resolution=32)
    for k in range(MAX_BARRIERS):
        st.add_term("barrier", x_o=-400.0 + 3 * (k % 100), y_o=-400.0 + 3 * (k // 100), radius=0.5)
    with pytest.raises(EditError, match="keep-out barriers; at most"):
        st.add_term("barrier", x_o=300.0, y_o=300.0, radius=0.5)
    assert_round_trips(st.scenario)  # what the GUI made loads back
    with pytest.raises(EditError, match="inside the keep-out disk"):
        st.set_start(x=-400.0, y=-400.0)
