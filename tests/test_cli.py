"""The command line, run as a user runs it: the installed console script."""

from __future__ import annotations

import shutil
import subprocess
import sys

import pytest

from app.scenario.toml import as_saved

EXE = shutil.which("virtual-surfaces")


def run(*args: str) -> subprocess.CompletedProcess:
    cmd = [EXE, *args] if EXE else [sys.executable, "-m", "app", *args]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=120)


def test_version():
    out = run("--version")
    assert out.returncode == 0
    assert out.stdout.startswith("virtual-surfaces ")


def test_help_lists_subcommands():
    out = run("--help")
    assert out.returncode == 0
    assert "check" in out.stdout


def test_check_reports_ranks_and_the_robot_invariant():
    out = run("check")
    assert out.returncode == 0, out.stderr
    text = out.stdout
    assert "rank 4 = dim Q" in text
    assert "rank 4 < dim Q = 5" in text
    assert "conserved: theta - psi_R + psi_L" in text
    assert "the report claims rank 5: NOT confirmed" in text


def test_check_with_parameters():
    rigid = ("--param", "J_roll=0.2", "--param", "I_body=2")  # a robot one can build at rho, d
    out = run("check", "robot", "--param", "rho=0.5", "--param", "d=2", *rigid)
    assert out.returncode == 0, out.stderr
    assert "theta - 0.25*psi_R + 0.25*psi_L" in out.stdout


@pytest.mark.parametrize(
    "args, message",
    [
        (["check", "--param", "rho=-1"], "--param rho = -1.0: must be a number in [0.05, 10]"),
        (["check", "--param", "mass=1"], "NAME one of"),
        (["check", "car"], "invalid choice"),
        (["check", "robot", "--param", "J_roll=3"], "--param: robot J_roll = 3 with m = 2, rho"),
        (["nonsense"], "invalid choice"),
    ],
)
def test_bad_arguments_exit_2_with_one_line(args, message):
    out = run(*args)
    assert out.returncode == 2
    assert message in out.stderr
    assert "Traceback" not in out.stderr


def test_scenario_list_and_export_round_trip(tmp_path):
    out = run("scenario", "list")
    assert out.returncode == 0
    names = [line.split()[0] for line in out.stdout.splitlines()]
    from app.scenario.builtins import BUILTINS as ALL

    assert names == list(ALL)
    assert names[:5] == ["bowl", "orient-settle", "line", "sine", "obstacles"]
    path = tmp_path / "sine.toml"
    assert run("scenario", "export", "sine", str(path)).returncode == 0
    from app.scenario import load
    from app.scenario.builtins import BUILTINS

    assert load(path) == as_saved(BUILTINS["sine"])
    # and the exported file simulates like the built-in
    a = run("simulate", str(path), "--t-end", "2")
    b = run("simulate", "sine", "--t-end", "2")
    assert a.returncode == 0 and a.stdout.splitlines()[:9] == b.stdout.splitlines()[:9]


def test_a_save_replaces_only_a_regular_file(tmp_path):
    """Round 3, item 10: every save renamed a temporary file over its target, so a FIFO, a
    symbolic link or (as root) ``/dev/full`` itself was replaced by a regular file. Those are
    refused in one line now, and left as they were; a regular file is replaced."""
    import os

    fifo, target, link = tmp_path / "fifo", tmp_path / "elsewhere.toml", tmp_path / "link.toml"
    os.mkfifo(fifo)
    target.write_text("mine\n")
    link.symlink_to(target)
    for path, why in ((fifo, "not a regular file"), (link, "a symbolic link")):
        out = run("scenario", "export", "line", str(path))
        assert out.returncode == 2 and why in out.stderr, out.stderr
        assert len(out.stderr.strip().splitlines()) == 1 and "Traceback" not in out.stderr
    assert fifo.is_fifo() and link.is_symlink() and target.read_text() == "mine\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["elsewhere.toml", "fifo", "link.toml"]
    assert run("scenario", "export", "line", str(target)).returncode == 0
    assert target.read_text() != "mine\n" and not target.is_symlink()


def test_simulate_writes_the_csv(tmp_path):
    import numpy as np

    path = tmp_path / "run.csv"
    out = run("simulate", "orient-settle", "--t-end", "3", "--sample-dt", "0.5", "--out", str(path))
    assert out.returncode == 0, out.stderr
    assert "switched to settle at t = 0.9489" in out.stdout
    lines = path.read_text().splitlines()
    assert lines[0] == "t,x,y,theta,phi,xdot,ydot,thetadot,phidot,tau_theta,tau_phi"
    data = np.loadtxt(path, delimiter=",", skiprows=1)
    assert data.shape == (7, 11)
    np.testing.assert_array_equal(data[:, 0], np.arange(7) * 0.5)
    np.testing.assert_allclose(data[0, 1:5], [-6, 4, np.pi / 3, 0])


def test_simulate_prints_the_final_state():
    out = run("simulate", "line")
    assert out.returncode == 0
    assert "final state at t = 20 s:" in out.stdout
    assert "line: 2001 samples to t = 20 s" in out.stdout


@pytest.mark.parametrize(
    "args, message",
    [
        (["simulate", "nowhere"], "not a built-in"),
        (["simulate", "line", "--t-end", "0"], "must be a finite number > 0"),
        (["simulate", "line", "--sample-dt", "nan"], "must be a finite number > 0"),
        (["simulate", "line", "--t-end", "1", "--sample-dt", "2"], "longer than --t-end"),
        (["scenario", "export", "nowhere", "x.toml"], "not a built-in"),
        (["scenario"], "required"),
    ],
)
def test_simulate_and_scenario_bad_arguments(args, message):
    out = run(*args)
    assert out.returncode == 2
    assert message in out.stderr
    assert "Traceback" not in out.stderr


def test_simulate_reports_a_bad_file(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text("[vehicle]\nkind = 'disk'\nm = -3\n")
    out = run("simulate", str(path))
    assert out.returncode == 2
    assert "vehicle.m = -3: must be a number in [0.01, 100]" in out.stderr


def test_reproduce_writes_figures_and_an_honest_summary(tmp_path):
    out = run("reproduce", "--out", str(tmp_path))
    assert out.returncode == 0, out.stderr
    pngs = sorted(p.name for p in tmp_path.glob("*.png"))
    assert len(pngs) == 5
    for p in tmp_path.glob("*.png"):
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and p.stat().st_size > 20_000
    summary = (tmp_path / "summary.md").read_text()
    assert "The run does not reach (0, 0, 0)" in summary
    assert "θ does not converge" in summary
    assert "PT-1 converges" in summary
    assert "avoidance is not exercised" in summary
    assert "Switch to settle at t = 0.9489" in summary


def test_sweep_random_parking_prints_rates_and_writes_json(tmp_path):
    import json

    path = tmp_path / "sweep.json"
    out = run(
        "sweep",
        "random-parking",
        "--starts",
        "3",
        "--nominal-only",
        "--jobs",
        "1",
        "--strategy",
        "park",
        "--strategy",
        "orient-settle",
        "--json",
        str(path),
    )
    assert out.returncode == 0, out.stderr
    assert "park                 nominal" in out.stdout
    data = json.loads(path.read_text())
    park = data["results"]["park"]["nominal"]
    assert park["runs"] == 3 and park["successes"] == 3
    assert data["results"]["orient-settle"]["nominal"]["successes"] == 0
    assert park["settle_p95"] is not None and park["peak_speed"] > 0


def test_sweep_rejects_unknown_strategies():
    out = run("sweep", "random-parking", "--strategy", "teleport", "--starts", "1")
    assert out.returncode == 2 and "--strategy 'teleport'" in out.stderr


def test_engine_reference_maps_the_same_basins_as_the_compiled_engine(tmp_path):
    """``--engine reference`` (before or after the subcommand) steps every start on the
    reference path; its map is the compiled engine's to the digits the CSV keeps."""
    tables = []
    for where, engine in (("before", "reference"), ("after", "reference"), ("after", "compiled")):
        out = tmp_path / f"{where}-{engine}"
        args = ["sweep", "demo", "--grid", "3", "--t-end", "3", "--jobs", "1", "--out", str(out)]
        args = ["--engine", engine, *args] if where == "before" else [*args, "--engine", engine]
        done = run(*args)
        assert done.returncode == 0, done.stderr
        tables.append((out.parent / (out.name + ".csv")).read_text())
    assert tables[0] == tables[1] == tables[2]
    assert len(tables[0].splitlines()) >= 9
    bad = run("--engine", "fast", "sweep", "demo")
    assert bad.returncode == 2 and "--engine: invalid choice: 'fast'" in bad.stderr


@pytest.fixture
def small_disk(tmp_path):
    """A real file system of 32 KB (a tmpfs): less than a basin map's picture."""
    where = tmp_path / "small"
    where.mkdir()
    made = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", "size=32k", "tmpfs", str(where)], capture_output=True
    )
    if made.returncode != 0:
        pytest.skip(f"mounting a 32 KB tmpfs needs root: {made.stderr.decode()[:80]}")
    yield where
    subprocess.run(["umount", str(where)], check=True)


def test_a_full_disk_leaves_no_part_of_a_file_behind(small_disk, capsys):
    """Round 3, item 12: a full disk left partial ``basins.*`` (and ``run.csv``, ``run.gif``)
    files behind. Each is written beside its name and renamed once whole: a failed write
    leaves nothing, and an older file of that name stays as it was."""
    from app.cli import main

    old = small_disk / "b.csv"
    old.write_text("an older map\n")
    code = main(["sweep", "bowl", "--grid", "6", "--t-end", "1", "--out", str(small_disk / "b")])
    err = capsys.readouterr().err
    assert code == 2 and "No space left on device" in err and "Traceback" not in err
    assert sorted(p.name for p in small_disk.iterdir()) == ["b.csv"]  # no .png, no .partial
    assert old.read_text() == "an older map\n"
    out = small_disk / "run.csv"
    code = main(["simulate", "line", "--t-end", "20", "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 2 and "No space left on device" in err
    assert sorted(p.name for p in small_disk.iterdir()) == ["b.csv"]
    gif = small_disk / "run.gif"
    code = main(["record", "line", "--t-end", "2", "--fps", "10", "--out", str(gif)])
    err = capsys.readouterr().err
    assert code == 2 and "No space left on device" in err
    assert sorted(p.name for p in small_disk.iterdir()) == ["b.csv"]


def test_simulate_of_a_fleet_steps_every_vehicle_as_the_app_does(tmp_path):
    """A fleet's `simulate` writes every vehicle, stepped as the app steps the fleet (it used
    to integrate vehicle 1 alone, the others absent); a sample step between the fleet's live
    steps is refused in one line."""
    import numpy as np

    from app.scenario.build import run_for
    from app.scenario.builtins import BUILTINS
    from dynamics.fleet import sample_run

    path = tmp_path / "fleet.csv"
    out = run("simulate", "crossing", "--t-end", "16", "--sample-dt", "0.5", "--out", str(path))
    assert out.returncode == 0, out.stderr
    assert "crossing is a fleet (5 vehicle(s), 1 mover(s))" in out.stderr
    assert "crossing: 5 vehicle(s), 33 samples to t = 16 s; the closest two came 3.0" in out.stdout
    header = path.read_text().splitlines()[0].split(",")
    assert header[:3] == ["t", "x_1", "y_1"] and header[-1] == "tau_phi_5" and len(header) == 51
    data = np.loadtxt(path, delimiter=",", skiprows=1)
    s = BUILTINS["crossing"]
    _, fleet = run_for(s, s.strategy_object(), s.initial_state())
    assert fleet is not None
    t, y, _ = sample_run(fleet, 16.0, 50)
    np.testing.assert_array_equal(data[:, 0], t)
    np.testing.assert_allclose(data[:, 1:].reshape(len(t), 5, 10)[:, :, :8], y, rtol=0, atol=1e-9)
    xy = y[:, :, :2]
    gaps = [np.hypot(*(xy[:, i] - xy[:, j]).T).min() for i in range(5) for j in range(i + 1, 5)]
    assert 2.5 < min(gaps) < 6  # they met in the middle, and each kept out of the others' way
    bad = run("simulate", "crossing", "--t-end", "1", "--sample-dt", "0.015")
    assert bad.returncode == 2 and "Traceback" not in bad.stderr
    assert bad.stderr.strip().endswith("must be a whole number of them")
    assert "--sample-dt 0.015: crossing is a fleet" in bad.stderr
