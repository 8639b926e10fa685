"""Gain studies: the varied fields, the chunks, resuming, and the same numbers on a local pool,
an in-process Dask cluster, and a real scheduler with two workers (one of them killed)."""

from __future__ import annotations

import csv
import os
import re
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from app.cli import main
from app.experiments.study import Study, StudyError, parse_vary, run_chunk
from app.experiments.study_run import FIGURES, run_study
from app.scenario.builtins import BUILTINS
from app.scenario.toml import dumps, load
from dynamics.simulate import LIVE_DT, Stepper


def need_dask():
    """``distributed`` (the cluster extra, in the test extra): skipped locally without it,
    never in CI."""
    if os.environ.get("CI") == "true":
        import distributed

        return distributed
    return pytest.importorskip("distributed", reason="needs the cluster extra (Dask)")


def small(**kw) -> Study:
    """The report's line, K* and a varied (a as factors), a few seeded starts, 12 s."""
    args: dict = {"starts": 12, "t_end": 12.0}
    args.update(kw)
    return Study(BUILTINS["line"], (parse_vary("K_star=2,6"), parse_vary("a=x0.5,x1")), **args)


def rows_of(path: Path) -> dict[int, tuple]:
    with open(path / "combinations.csv", newline="") as fh:
        return {
            int(r["combination"]): tuple(float(r[f]) for f in FIGURES) for r in csv.DictReader(fh)
        }


def test_vary_specs_and_refusals():
    assert parse_vary("K_star=1:20:10").values[-1] == 20.0
    assert len(parse_vary("K_star=1:20:10").values) == 10
    v = parse_vary("J_spin=x0.5,x1,x2")
    assert v.factor and v.values == (0.5, 1.0, 2.0) and v.labels == ["x0.5", "x1", "x2"]
    assert parse_vary("goal.weight=0.1,0.2").values == (0.1, 0.2)
    with pytest.raises(StudyError, match=r"K_star = '1:2': must be lo:hi:count"):
        parse_vary("K_star=1:2")
    with pytest.raises(StudyError, match="must be NAME=SPEC"):
        parse_vary("K_star")
    demo = BUILTINS["demo"]
    with pytest.raises(
        StudyError, match="Kstar: not a field of the strategy, the vehicle or a term"
    ):
        Study(demo, (parse_vary("Kstar=1,2"),))
    with pytest.raises(
        StudyError, match=r"weight: a field of several term kinds .* e.g. curve.weight"
    ):
        Study(demo, (parse_vary("weight=1,2"),))
    with pytest.raises(StudyError, match=r"J_spin = x0: vehicle.J_spin = 0.0: must be a number in"):
        Study(demo, (parse_vary("J_spin=x0,x1"),))
    with pytest.raises(StudyError, match="varied twice"):
        Study(demo, (parse_vary("a=1,2"), parse_vary("a=3")))


def test_a_combination_sets_its_values_and_each_start_ends_as_in_the_live_loop():
    s = small()
    k = 3  # K* = 6, a = x1 (the report's gains)
    scenario = s.scenario_of(k)
    assert scenario.strategy.gains.K_star == 6.0
    assert scenario.strategy.gains.a == BUILTINS["line"].strategy.gains.a
    starts = s.start_states()
    assert np.array_equal(starts, s.start_states())  # the same seeded starts every time
    task = (k, 0, dumps(scenario), starts[:3], s.t_end, s.tol, s.dt)
    out = run_chunk((*task, "compiled"))
    for i in range(3):
        st = Stepper(scenario.vehicle, scenario.strategy_object(), starts[i], dt=LIVE_DT)
        st.step(round(s.t_end / LIVE_DT))
        assert out["final"][i] == pytest.approx(abs(st.y[1]), abs=1e-9)  # the line's distance
    assert out["loop"] == "compiled"
    ref = run_chunk((*task, "reference"))  # the reference: the same outcomes
    assert ref["loop"] == "reference"
    for key in ("final", "settle", "peak_speed", "peak_torque"):
        assert np.allclose(out[key], ref[key], rtol=1e-10, atol=1e-10, equal_nan=True), key


def test_study_on_a_local_pool_writes_rows_heat_maps_and_the_best(tmp_path):
    s = small()
    r = run_study(s, tmp_path, jobs=2, use_dask=False)
    assert sorted(r.rows) == [0, 1, 2, 3]
    rows = rows_of(tmp_path)
    assert sorted(rows) == [0, 1, 2, 3]
    for k, row in r.rows.items():
        assert row["runs"] == 12 and 0.0 <= row["success"] <= 1.0
        assert rows[k] == pytest.approx(tuple(row[f] for f in FIGURES), rel=1e-11)
    assert r.rows[3]["success"] == 1.0  # the report's K* = 6, a = 2 reaches the line
    assert r.loops == {"compiled"}  # numba is a core dependency
    assert r.rows[0]["success"] < 1.0  # K* = 2 with half the damping: some do not in 12 s
    assert r.best() == 3 or r.rows[r.best()]["success"] == 1.0
    best = load(tmp_path / "best.toml")
    assert best.strategy.gains.K_star == s.scenario_of(r.best()).strategy.gains.K_star
    for name in ("success.png", "settle_p95.png"):
        assert (tmp_path / name).stat().st_size > 5000


def test_resume_runs_only_what_is_missing_and_refuses_another_study(tmp_path):
    s = small()
    full = run_study(s, tmp_path, jobs=1, use_dask=False)
    lines = (tmp_path / "combinations.csv").read_text().splitlines()
    (tmp_path / "combinations.csv").write_text("\n".join(lines[:3]) + "\n")  # 2 rows kept
    seen = []
    again = run_study(
        s, tmp_path, jobs=1, use_dask=False, resume=True, progress=lambda d, t: seen.append(t)
    )
    assert seen and seen[-1] == 2  # only the two missing combinations ran
    rows = rows_of(tmp_path)
    assert sorted(rows) == [0, 1, 2, 3]  # each exactly once
    with open(tmp_path / "combinations.csv") as fh:
        assert len(fh.read().splitlines()) == 5
    for k in range(4):
        assert rows[k] == pytest.approx(tuple(full.rows[k][f] for f in FIGURES), rel=1e-11)
        assert again.rows[k]["success"] == pytest.approx(full.rows[k]["success"])
    with pytest.raises(StudyError, match="holds another study"):
        run_study(small(starts=5), tmp_path, jobs=1, use_dask=False, resume=True)


def test_an_in_process_dask_cluster_gives_the_same_numbers(tmp_path):
    distributed = need_dask()
    s = small()
    local = run_study(s, None, jobs=1, use_dask=False)
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=False, dashboard_address=None
    ) as cluster:
        r = run_study(s, tmp_path, scheduler=cluster.scheduler_address)
    assert r.engine == "dask"
    for k in range(4):
        assert r.rows[k] == pytest.approx(local.rows[k], rel=1e-12)


def _scheduler_and_workers(tmp_path: Path, workers: int):
    """A real ``dask scheduler`` and ``dask worker`` processes (no nanny) on 127.0.0.1."""
    need_dask()
    file = tmp_path / "scheduler.json"
    dask = [sys.executable, "-m", "distributed.cli.dask_scheduler"]
    env = {**os.environ, "DASK_DISTRIBUTED__WORKER__DAEMON": "False"}
    sched = subprocess.Popen(
        [
            *dask,
            "--host",
            "127.0.0.1",
            "--port",
            "0",
            "--no-dashboard",
            "--scheduler-file",
            str(file),
        ],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        env=env,
    )
    t0 = time.time()
    while not file.exists() and time.time() - t0 < 30:
        time.sleep(0.1)
    assert file.exists(), "the scheduler did not start"
    procs = [
        subprocess.Popen(
            [
                sys.executable,
                "-m",
                "distributed.cli.dask_worker",
                "--scheduler-file",
                str(file),
                "--nthreads",
                "1",
                "--no-nanny",
                "--no-dashboard",
                "--host",
                "127.0.0.1",
            ],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
            env=env,
        )
        for _ in range(workers)
    ]
    import json

    from distributed import Client

    address = json.loads(file.read_text())["address"]
    with Client(address, timeout="30s") as c:
        c.wait_for_workers(workers, timeout=60)
    return address, sched, procs


def _stop(*procs) -> None:
    for p in procs:
        if p.poll() is None:
            p.terminate()
    for p in procs:
        try:
            p.wait(timeout=10)
        except subprocess.TimeoutExpired:
            p.kill()


def test_a_real_scheduler_and_two_workers_give_the_same_numbers(tmp_path):
    address, sched, workers = _scheduler_and_workers(tmp_path, 2)
    try:
        s = small()
        local = run_study(s, None, jobs=1, use_dask=False)
        r = run_study(s, tmp_path / "out", scheduler=address)
        for k in range(4):
            assert r.rows[k] == pytest.approx(local.rows[k], rel=1e-12)
    finally:
        _stop(*workers, sched)


def test_a_worker_killed_mid_study_loses_nothing(tmp_path):
    """SIGKILL one of two workers once the first combination is back: the scheduler runs its
    chunks again on the other; every combination is written exactly once, with the numbers of
    a local run."""
    address, sched, workers = _scheduler_and_workers(tmp_path, 2)
    try:
        s = Study(
            BUILTINS["line"],
            (parse_vary("K_star=2,4,6,8"), parse_vary("a=x0.5,x1")),
            starts=30,
            t_end=15.0,
        )
        out = tmp_path / "out"
        killed = threading.Event()

        def progress(done: int, total: int) -> None:
            if done == 1 and not killed.is_set():
                workers[0].send_signal(signal.SIGKILL)
                killed.set()

        r = run_study(s, out, scheduler=address, progress=progress)
        assert killed.is_set() and workers[0].wait(timeout=10) == -signal.SIGKILL
        rows = rows_of(out)
        with open(out / "combinations.csv") as fh:
            assert len(fh.read().splitlines()) == 1 + s.count  # header + each exactly once
        local = run_study(s, None, jobs=2, use_dask=False)
        for k in range(s.count):
            assert rows[k] == pytest.approx(tuple(local.rows[k][f] for f in FIGURES), rel=1e-11)
            assert r.rows[k] == pytest.approx(local.rows[k], rel=1e-12)
    finally:
        _stop(*workers, sched)


def test_cli_study_prints_the_best_and_writes_its_files(tmp_path, capsys):
    out = tmp_path / "st"
    code = main(
        [
            "study",
            "line",
            "--vary",
            "K_star=2,6",
            "--vary",
            "a=2",
            "--starts",
            "8",
            "--t-end",
            "10",
            "--out",
            str(out),
            "--jobs",
            "1",
            "--runs",
        ]
    )
    text = capsys.readouterr().out
    assert code == 0
    assert "2 combinations x 8 starts x 10 s" in text and "best: K_star = 6, a = 2" in text
    assert (out / "best.toml").exists() and (out / "success.png").exists()
    with open(out / "runs.csv") as fh:
        assert len(fh.read().splitlines()) == 1 + 2 * 8
    code = main(["study", "line", "--vary", "K_star=-5000", "--starts", "3"])
    assert code != 0
    assert "K_star" in capsys.readouterr().err


def test_scheduler_without_dask_says_which_extra(monkeypatch):
    from app.experiments.study_run import MissingCluster, dask_client

    monkeypatch.setitem(sys.modules, "dask", None)
    monkeypatch.setitem(sys.modules, "dask.distributed", None)
    with pytest.raises(MissingCluster, match=r"pip install 'virtual-surfaces\[cluster\]'"):
        dask_client("tcp://127.0.0.1:1", None)
    assert dask_client(None, 1) is None  # no scheduler named: the local pool


def test_the_apps_study_runs_in_the_background_and_a_cell_sets_its_gains():
    """The app's two-gain study (K*, a) of the scenario as it is: refusals in one line, the
    heat map marks the gains now, adopting a cell is one undoable edit."""
    from app.live.state import AppState, EditError
    from app.live.study import HEAT_AREA, HEAT_SIZE, cell_box

    st = AppState(BUILTINS["line"], resolution=64)
    with pytest.raises(EditError, match="study K_star: from 8 to 2: the first must be smaller"):
        st.study.start((8.0, 2.0), (1.0, 3.0), 3, 20, 10.0)
    with pytest.raises(EditError, match="values per gain = 50"):
        st.study.start((2.0, 8.0), (1.0, 3.0), 50, 20, 10.0)
    st.study.start((2.0, 6.0), (1.0, 2.0), 2, 10, 10.0)
    with pytest.raises(EditError, match="already running"):
        st.study.start((2.0, 6.0), (1.0, 2.0), 2, 10, 10.0)
    deadline = time.time() + 120
    while st.study.result is None and time.time() < deadline:
        time.sleep(0.1)
    result = st.study.result
    assert result is not None and sorted(result.rows) == [0, 1, 2, 3]
    assert "best" in st.study.status and st.study.current
    img = st.study.heat_map()
    assert img.shape == (HEAT_SIZE[1], HEAT_SIZE[0], 3)
    # K* = 6, a = 2 are the line's own gains: that cell (column 1, top row) is outlined white
    x0, y0, x1, y1 = cell_box(1, 1, 2, 2)
    assert (img[y0 + 1, (x0 + x1) // 2] == (255, 255, 255)).all()
    assert not (img[(y0 + y1) // 2, x0 + 6] == (255, 255, 255)).all()  # its inside is coloured
    left, _, _, bottom = HEAT_AREA  # K* = 2, a = 1: the bottom-left cell
    assert cell_box(0, 0, 2, 2)[0] == left and cell_box(0, 0, 2, 2)[3] == bottom
    st.study.adopt(0, 0)  # K* = 2, a = 1
    g = st.scenario.strategy.gains
    assert (g.K_star, g.a) == (2.0, 1.0)
    assert st.study.current  # only its gains changed
    st.undo()
    g = st.scenario.strategy.gains
    assert (g.K_star, g.a) == (6.0, 2.0)
    assert st.study.current  # undone: still the study's scenario but for its gains
    st.redo()
    assert st.study.current
    st.study.adopt(1, 0)  # another cell after an undo and a redo (refused before)
    g = st.scenario.strategy.gains
    assert (g.K_star, g.a) == (6.0, 1.0)
    st.set_gain("fade", 0.1)  # not a field it varies: the study no longer holds
    assert not st.study.current
    st.undo()
    assert st.study.current
    st.add_obstacle(0.0, 0.0)
    assert not st.study.current
    with pytest.raises(EditError, match="the scenario changed since this study"):
        st.study.adopt(1, 1)


def test_in_the_browser_a_click_on_the_heat_map_or_a_cell_button_sets_the_gains(chromium):
    """Basins tab → Gain study: Run study, the heat map appears, a cell's button sets K*, a, and
    so does a click on a cell of the heat map."""
    from app.server import start
    from app.viewer.panels.study import LABEL
    from tests.conftest import wait_for

    app = start(BUILTINS["line"], port=0, resolution=64)
    ctx = chromium.new_context(viewport={"width": 1000, "height": 800})
    try:
        pg = ctx.new_page()
        pg.goto(f"http://127.0.0.1:{app.port}/")
        pg.get_by_text("Connected").first.wait_for(timeout=30_000)
        pg.get_by_role("tab", name="Basins").click()
        pg.get_by_text("Gain study (K*, a)").click()
        assert pg.get_by_role("button", name="Run study").is_visible()
        app.state.study.start((2.0, 6.0), (1.0, 2.0), 2, 10, 5.0)  # small, as the button would
        assert wait_for(lambda: app.state.study.result is not None, 120)
        cells = pg.get_by_role("button").filter(has_text="%")
        cells.first.wait_for(timeout=30_000)
        assert cells.count() == 4
        pg.get_by_text(LABEL).wait_for()
        pg.get_by_role("button", name=re.compile(r"^2: \d+%$")).first.click()  # a = 2 (top row)
        assert wait_for(lambda: app.state.scenario.strategy.gains.K_star == 2.0, 20)
        assert app.state.scenario.strategy.gains.a == 2.0
        # a click on the heat map itself: its bottom-right cell is K* = 6, a = 1
        heat = pg.locator("img[src^='blob:']").filter(visible=True).last
        heat.scroll_into_view_if_needed()
        box = heat.bounding_box()
        assert box is not None and box["width"] > 20
        w, h = box["width"], box["height"]
        heat.click(position={"x": 0.75 * w, "y": 0.75 * h})  # where a person clicks it
        assert wait_for(lambda: app.state.scenario.strategy.gains.K_star == 6.0, 20)
        assert app.state.scenario.strategy.gains.a == 1.0
        heat.click(position={"x": 0.25 * w, "y": 0.75 * h})
        assert wait_for(lambda: app.state.scenario.strategy.gains.K_star == 2.0, 20)
        assert app.state.scenario.strategy.gains.a == 1.0  # bottom-left: K* = 2, a = 1
        pg.get_by_role("button", name="Run study").click()  # the button starts one too
        assert wait_for(
            lambda: "starting" in app.state.study.status or app.state.study.job.running, 10
        )
        app.state.study.cancel()
    finally:
        ctx.close()
        app.stop()


STUDY = ["study", "line", "--vary", "K_star=2,6", "--starts", "2", "--t-end", "1", "--jobs", "1"]


@pytest.mark.parametrize(
    ("extra", "says"),
    [
        (["--scheduler", "junk"], "give tcp://HOST:PORT"),
        (["--scheduler", "tcp://"], "give tcp://HOST:PORT"),
        (["--scheduler", "tcp://127.0.0.1:99999"], "a port from 1 to 65535"),
        (["--scheduler", "inproc://x"], "inproc:// is not served here"),
        (["--scheduler", "ucx://127.0.0.1:8786"], "ucx:// is not served here"),
        (["--scheduler", "tls://127.0.0.1:8786"], "tls:// is not served here"),
        (["--scheduler", "http://127.0.0.1:8786"], "http:// is not served here"),
        (["--scheduler", "tcp://" + "h" * 300 + ":8786"], "is not a host name"),
        (["--scheduler", "tcp://127.0.0.1:1"], "no scheduler answered there in 10 s"),
        (["--out", "/proc/x"], "cannot write there"),
        (["--out", "/dev/full"], "a file, not a folder"),
        (["--out", "a" * 300], "a name longer than 255 characters"),
    ],
)
def test_study_is_as_strict_as_the_loader(tmp_path, capsys, extra, says):
    """Round 3, item 9: each of these ended in a traceback (a scheduler that did not answer,
    after 20 s); each is one line now, before any work."""
    if "--out" not in extra:
        extra = [*extra, "--out", str(tmp_path / "out")]
    code = main(STUDY + extra)
    err = capsys.readouterr().err
    assert code == 2 and says in err, err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err


@pytest.mark.parametrize(
    ("table", "says"),
    [
        ("starts = nan", "starts = nan: must be a whole number"),
        ("grid = 2.5", "grid = 2.5: must be a whole number"),
        ("t_end = inf", "t_end = inf: must be a finite number"),
        ("seed = true", "seed = True: must be a whole number"),
        ("starts = -3", "starts = -3: must be a whole number from 0 to 1,000,000,000"),
        # found by tests/fuzz_scenarios.py: a 400-digit message
        ("starts = " + "9" * 400, r"starts = 9{18}\.\.\.9{19}: must be a whole number from 0"),
        # tomllib reads it or runs out of stack, by the machine: one line either way
        ("vary = " + "[" * 1000 + "]" * 1000, "nested too deeply|vary must be a list of"),
    ],
)
def test_a_study_file_is_checked_as_a_scenario_file_is(tmp_path, capsys, table, says):
    path = tmp_path / "s.toml"
    path.write_text(f'[study]\nscenario = "line"\n{table}\n')
    code = main(["study", str(path), "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert code == 2 and re.search(says, err), err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
