"""What each subcommand of ``virtual-surfaces`` does; :mod:`app.cli` parses and dispatches.

Each ``cmd_*`` takes the parsed arguments and returns the exit status. A bad value raises
:class:`UsageError`, which the command line reports in one line with exit status 2.

The file is long because every command's checks sit beside its work, where a reader of one
command finds them (``study`` has its own file, :mod:`app.study_command`).
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from dataclasses import fields
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path

import numpy as np
from tqdm import tqdm

from app import budget
from app.bench import bench
from app.experiments.basins import basin_map
from app.experiments.crossing import crossing, crossing_table
from app.experiments.obstacles import OBSTACLE_VARIANTS, obstacles_table, random_obstacles
from app.experiments.parking import STRATEGIES, VARIANTS, sweep, table
from app.experiments.pool import to_json
from app.experiments.reproduce import FIGURES, reproduce
from app.experiments.targets import BasinError
from app.experiments.tracking import path_tracking, tracking_table
from app.live.autosave import resume
from app.live.video import FORMATS as VIDEO_FORMATS
from app.live.video import GIF_MAX_FPS, MissingExtra, encoder, video
from app.paths import autosave_path, whole
from app.recording import FORMATS, record
from app.scenario.build import run_for
from app.scenario.builtins import BUILTINS, DEFAULT, resolve
from app.scenario.fields import field, shown
from app.scenario.model import Scenario, ScenarioError
from app.scenario.toml import save, write_atomic
from app.server import serve
from app.text import file_stem
from dynamics import engine, mujoco_plant
from dynamics.controller import Controller
from dynamics.fleet import sample_run
from dynamics.geometry import controllability, evaluate
from dynamics.integrate import BlowUpError
from dynamics.simulate import LIVE_DT, simulate, simulate_fixed
from dynamics.vehicles import VEHICLES


def package_version() -> str:
    try:
        return version("virtual-surfaces")
    except PackageNotFoundError:  # running from a source tree that was not installed
        return "0+unknown"


MAX_T_END = 1e4
"""The longest run a command simulates, in seconds (a file's ``duration`` has the same bound)."""
MAX_SAMPLES = 2_000_000
"""Samples ``simulate`` keeps (t_end / sample_dt); more would not fit a CSV one reads."""
MAX_STARTS = 1_000_000
"""Starts of one basin map (grid² × headings), about 1 GB of batch state at most."""


SIM_BAR = "{desc}: {percentage:3.0f}% |{bar}| t = {n:.1f} of {total:g} s [{elapsed}<{remaining}]"
"""simulate's progress bar: simulated seconds, and how long the rest will take."""


class UsageError(ValueError):
    """A bad command-line value: reported in one line, exit status 2."""


def _parse_params(items: Sequence[str], kind: str) -> dict[str, float]:
    """``NAME=VALUE`` physical parameters of vehicle ``kind``, each checked by the table of
    fields (the ranges a file and the GUI allow)."""
    allowed = [f.name for f in fields(VEHICLES[kind])]
    out: dict[str, float] = {}
    for item in items:
        name, sep, value = item.partition("=")
        if not sep or name not in allowed:
            raise UsageError(
                f"--param {item[:80]!r}: expected NAME=VALUE with NAME one of {', '.join(allowed)}"
            )
        try:
            number = float(value)
        except ValueError:
            raise UsageError(f"--param {name}={value[:40]!r}: the value must be a number") from None
        out[name] = field(kind, name).parse(number, f"--param {name}", UsageError)
    return out


def _fmt_vector(v: np.ndarray, names: Sequence[str]) -> str:
    terms = [f"{c:+.4g} ∂{n}" for c, n in zip(v, names, strict=True) if abs(c) > 1e-12]
    return " ".join(terms) if terms else "0"


def cmd_check(args: argparse.Namespace) -> int:
    kinds = list(VEHICLES) if args.vehicle == "all" else [args.vehicle]
    for kind in kinds:
        try:
            vehicle = VEHICLES[kind](**_parse_params(args.param, kind))
        except ValueError as exc:  # a set no rigid robot has
            raise UsageError(f"--param: {exc}") from None
        names = vehicle.coordinates
        q = np.zeros(vehicle.n)
        q[2] = np.pi / 6
        print(f"== {vehicle.name}: {vehicle}")
        print(f"   Q has coordinates q = ({', '.join(names)}), dim Q = {vehicle.n}")
        print(f"   values below at q* = ({', '.join(f'{v:.4g}' for v in q)}) (theta = pi/6)")
        print("   D = ker Omega, spanned by")
        for name, X in vehicle.vector_fields().items():
            print(f"     {name} = {_fmt_vector(evaluate(X, q), names)}")
        P_D, _ = engine.projections(vehicle, q)
        print(f"   P_D is the G-orthogonal projection onto D: rank {np.linalg.matrix_rank(P_D)}")
        report = controllability(vehicle.vector_fields(), names)
        print("   Lie brackets ([X, Y] = (DY)X - (DX)Y) that raise the rank:")
        for b in report.spanning:
            print(f"     {b.name:<18} = {_fmt_vector(evaluate(b.field, q), names)}")
        print(f"   rank {report.rank} (at {len(report.samples)} random configurations)")
        print(f"   verdict: {report.verdict()}")
        claim = vehicle.report_rank_claim
        agrees = "confirmed" if claim == report.rank else "NOT confirmed (see ERRATA)"
        print(f"   the report claims rank {claim}: {agrees}")
        if report.conserved:
            for c in report.conserved:
                print(f"   conserved: {c}  (its differential annihilates every bracket)")
        elif not report.controllable:
            print("   the annihilating one-forms vary with q: no linear conserved quantity")
        else:
            print("   conserved: none")
        print()
    return 0


def scenario_arg(name_or_path: str) -> Scenario:
    try:
        return resolve(name_or_path)
    except ScenarioError as exc:
        if not any(c in name_or_path for c in "/\\.") and name_or_path not in BUILTINS:
            raise UsageError(
                f"scenario {shown(name_or_path)}: not a built-in ({', '.join(BUILTINS)}) "
                f"and not a readable file"
            ) from None
        raise UsageError(f"scenario {shown(name_or_path)[1:-1]}: {exc}") from None


def cmd_scenario_list(args: argparse.Namespace) -> int:
    width = max(map(len, BUILTINS))
    for name, s in BUILTINS.items():
        print(f"{name:<{width}}  {s.description}")
    return 0


def cmd_scenario_export(args: argparse.Namespace) -> int:
    if args.name not in BUILTINS:
        raise UsageError(f"scenario {args.name!r}: not a built-in; one of {', '.join(BUILTINS)}")
    try:
        save(BUILTINS[args.name], args.file)
    except OSError as exc:
        raise UsageError(f"cannot write {args.file}: {exc.strerror}") from None
    print(f"wrote {args.file}")
    return 0


def _write_csv(out: str, header: list[str], rows: np.ndarray) -> None:
    """``simulate --out``: the rows, every digit of each number, written whole or not at all."""
    try:
        with whole(out) as tmp:
            np.savetxt(tmp, rows, delimiter=",", header=",".join(header), comments="", fmt="%.17g")
    except OSError as exc:
        raise UsageError(f"cannot write {out}: {exc.strerror}") from None
    print(f"wrote {len(rows)} rows to {out}")


def _check_fleet_sampling(s: Scenario, sample_dt: float) -> None:
    """A fleet is sampled at its live steps: refuse a ``sample_dt`` between them, else say how
    it runs."""
    every = sample_dt / LIVE_DT
    if abs(every - round(every)) > 1e-9 or round(every) < 1:
        raise UsageError(
            f"--sample-dt {sample_dt:g}: {s.name} is a fleet, stepped in {LIVE_DT * 1e3:g} ms "
            "steps; must be a whole number of them"
        )
    print(
        f"virtual-surfaces simulate: note: {s.name} is a fleet ({1 + len(s.others)} "
        f"vehicle(s), {len(s.movers)} mover(s)): every vehicle on the live loop (RK4, "
        f"{LIVE_DT * 1e3:g} ms steps, the others held for a step), not the adaptive integrator",
        file=sys.stderr,
    )


def _simulate_fleet(s: Scenario, t_end: float, sample_dt: float, out: str | None, progress) -> int:
    """``simulate`` of a fleet (others or movers): every vehicle on the live loop, each seeing
    the others where they were at the step's start (as the app runs it: the fleet's model is
    that hold, so there is no adaptive integration of it), sampled every ``sample_dt``."""
    _, fleet = run_for(s, s.strategy_object(), s.initial_state())
    assert fleet is not None  # (is_fleet)
    try:
        t, y, tau = sample_run(fleet, t_end, round(sample_dt / LIVE_DT), progress)
    except BlowUpError as exc:
        print(f"virtual-surfaces simulate: {exc}", file=sys.stderr)
        return 1
    v = s.vehicle
    names = [*v.coordinates, *(f"{c}dot" for c in v.coordinates), *v.torques]
    if out:
        header = ["t", *(f"{n}_{k + 1}" for k in range(y.shape[1]) for n in names)]
        _write_csv(
            out, header, np.column_stack([t, np.concatenate([y, tau], 2).reshape(len(t), -1)])
        )
    goals = [s.goal(), *((o.x_f, o.y_f) for o in s.others)]
    for k, goal in enumerate(goals):
        x, yy = y[-1, k, 0], y[-1, k, 1]
        where = f", {np.hypot(x - goal[0], yy - goal[1]):.3g} from its goal" if goal else ""
        print(f"  vehicle {k + 1}: ended at ({x:.4g}, {yy:.4g}){where}")
    near = []
    if len(goals) > 1:
        near.append(
            f"the closest two came {fleet.closest:.3g} apart (centre to centre; keep-out radius "
            f"{s.separation.radius:g})"
        )
    if s.movers:
        near.append(f"the least clearance to a mover's keep-out disc {fleet.closest_mover:.3g}")
    where = "".join(f"; {n}" for n in near)
    print(f"{s.name}: {len(goals)} vehicle(s), {len(t)} samples to t = {t[-1]:g} s{where}")
    return 0


def _on_mujoco(s: Scenario, t_end: float, sample_dt: float, progress):
    """The scenario's controller run on the MuJoCo plant of its vehicle (1 ms steps, the
    controller shown the state every step)."""
    if s.is_fleet:
        raise UsageError(f"--plant mujoco: {s.name} is a fleet; the MuJoCo plant is one vehicle")
    steps = sample_dt / mujoco_plant.TIMESTEP
    if abs(steps - round(steps)) > 1e-9 or steps < 1:
        raise UsageError(
            f"--plant mujoco --sample-dt {sample_dt:g}: must be a whole number of MuJoCo's "
            f"{mujoco_plant.TIMESTEP * 1e3:g} ms steps"
        )
    try:
        plant = mujoco_plant.MujocoPlant(s.vehicle, s.initial_state())
    except ImportError as exc:
        raise UsageError(str(exc)) from None
    return mujoco_plant.run(plant, Controller(s), t_end, sample_dt=sample_dt, progress=progress)


def cmd_simulate(args: argparse.Namespace) -> int:
    s = scenario_arg(args.scenario)
    if args.vehicle:
        s = s.with_vehicle_kind(args.vehicle)
    t_end = args.t_end if args.t_end is not None else 20.0
    if args.sample_dt > t_end:
        raise UsageError(f"--sample-dt {args.sample_dt:g} is longer than --t-end {t_end:g}")
    if t_end / args.sample_dt > MAX_SAMPLES:
        raise UsageError(
            f"--t-end {t_end:g} / --sample-dt {args.sample_dt:g} is more than "
            f"{MAX_SAMPLES:,} samples; sample less often"
        )
    samples = t_end / args.sample_dt
    budget.check(budget.simulate_cost(s.name, 1 + len(s.others), t_end, samples), args.force)
    fleet = s.is_fleet and getattr(args, "plant", "ours") != "mujoco"
    if fleet:
        _check_fleet_sampling(s, args.sample_dt)
    bar = tqdm(total=t_end, unit="s", desc=f"simulating {s.name}", bar_format=SIM_BAR, leave=False)

    def progress(t: float) -> None:
        bar.update(min(t, t_end) - bar.n)

    if fleet:
        try:
            return _simulate_fleet(s, t_end, args.sample_dt, args.out, progress)
        finally:
            bar.close()
    try:
        if getattr(args, "plant", "ours") == "mujoco":
            tr = _on_mujoco(s, t_end, args.sample_dt, progress)
        else:
            tr = simulate(
                s.vehicle,
                s.strategy_object(),
                s.initial_state(),
                t_end,
                args.sample_dt,
                progress=progress,
            )
    except BlowUpError as exc:
        if "integrator failed" not in exc.reason:
            print(f"virtual-surfaces simulate: {exc}", file=sys.stderr)
            return 1
        note = (
            f"virtual-surfaces simulate: note: the adaptive integrator could not step past "
            f"t = {exc.t:.4g} s (a discontinuous right-hand side, e.g. where a path crosses "
            f"itself); this run uses fixed RK4 steps of at most 5 ms instead"
        )
        print(note, file=sys.stderr)
        try:
            bar.reset()
            tr = simulate_fixed(
                s.vehicle,
                s.strategy_object(),
                s.initial_state(),
                t_end,
                args.sample_dt,
                progress=progress,
            )
        except BlowUpError as exc2:
            print(f"virtual-surfaces simulate: {exc2}", file=sys.stderr)
            return 1
    finally:
        bar.close()
    if args.out:
        _write_csv(args.out, tr.header(), tr.table())
    else:
        names = tr.header()[1 : 1 + 2 * s.vehicle.n]
        print(f"final state at t = {tr.t[-1]:g} s:")
        for name, v in zip(names, tr.y[-1], strict=True):
            print(f"  {name:<10} = {v: .10g}")
    x, y = tr.q[-1, 0], tr.q[-1, 1]
    goal = s.goal()
    where = f", {np.hypot(x - goal[0], y - goal[1]):.3g} from the goal" if goal else ""
    switch = "".join(f", switched to {n} at t = {t:.4f} s" for t, n in tr.switches)
    print(
        f"{s.name}: {len(tr.t)} samples to t = {tr.t[-1]:g} s, ended at ({x:.4g}, {y:.4g}){where}"
        f"{switch}, max constraint residual {tr.constraint_residual().max():.1e}"
    )
    return 0


def cmd_record(args: argparse.Namespace) -> int:
    s = scenario_arg(args.scenario)
    out = Path(args.out)
    formats = (*FORMATS, *VIDEO_FORMATS)
    if out.suffix not in formats:
        raise UsageError(f"--out {args.out}: must end in {', '.join(formats)}")
    t_end = args.t_end if args.t_end is not None else s.duration
    if t_end * args.fps > MAX_SAMPLES:
        raise UsageError(
            f"--t-end {t_end:g} at --fps {args.fps:g}: more than {MAX_SAMPLES:,} frames"
        )
    frames = t_end * (min(args.fps, GIF_MAX_FPS) if out.suffix == ".gif" else args.fps)
    cost = budget.record_cost(s.name, 1 + len(s.others), t_end, frames, out.suffix)
    budget.check(cost, args.force)
    if out.suffix in VIDEO_FORMATS:
        try:
            encoder(out.suffix)  # before any work: say which extra is missing
        except MissingExtra as exc:
            raise UsageError(f"--out {args.out}: {exc}") from None
    fps = min(args.fps, GIF_MAX_FPS) if out.suffix == ".gif" else args.fps
    with tqdm(total=round(t_end * fps), unit="frame", desc=f"recording {s.name}") as bar:

        def progress(done: int, total: int) -> None:
            bar.update(done - bar.n)

        if out.suffix in VIDEO_FORMATS:
            try:
                with whole(out) as tmp:
                    v = video(s, t_end, tmp, fps=fps, view=args.view, progress=progress)
            except OSError as exc:
                raise UsageError(f"cannot write {out}: {exc.strerror or exc}") from None
            frames, t_done, nbytes, status = v.frames, v.t_end, v.nbytes, v.status
        else:
            rec = record(s, t_end, fps=fps, fmt=out.suffix, progress=progress, view=args.view)
            try:
                write_atomic(out, rec.data)
            except OSError as exc:
                raise UsageError(f"cannot write {out}: {exc.strerror}") from None
            frames, t_done, nbytes, status = rec.frames, rec.t_end, len(rec.data), rec.status
    print(
        f"wrote {out}: {frames} frames, {t_done:.1f} s at {fps:g} fps, "
        f"{nbytes / 1e6:.2f} MB; {status}"
    )
    return 0


def cmd_bench(args: argparse.Namespace) -> int:
    for name in args.only or ():
        if name not in bench.SECTIONS:
            raise UsageError(f"--only {name!r}: one of {', '.join(bench.SECTIONS)}")
    result = bench.run(args.only, quick=args.quick)
    _write_json(args.json, result)
    return 0


MAX_PATH = 255
"""Characters of a file or folder name (of each part of a path) that file systems take."""


def writable_folder(out: str | Path, option: str = "--out") -> Path:
    """``out`` as a folder to write into (made if need be), checked before any work: not an
    existing file, no part longer than a file system takes, and writable; else a UsageError in
    one line."""
    path = Path(out)
    shown = str(path)[:200]
    if any(len(part) > MAX_PATH for part in path.parts):
        raise UsageError(f"{option} {shown}...: a name longer than {MAX_PATH} characters")
    if path.exists() and not path.is_dir():
        raise UsageError(f"{option} {shown}: a file, not a folder; give a folder to write into")
    try:
        path.mkdir(parents=True, exist_ok=True)
        probe = path / ".write-test"
        probe.write_bytes(b"")
        probe.unlink()
    except OSError as exc:
        raise UsageError(f"{option} {shown}: cannot write there ({exc.strerror})") from None
    return path


def cmd_reproduce(args: argparse.Namespace) -> int:
    out = writable_folder(args.out)
    with tqdm(total=len(FIGURES), desc="figures", unit="fig") as bar:
        summary = reproduce(out, progress=lambda fig: bar.update(1))
    print(f"wrote {summary} and {len(FIGURES)} figures")
    return 0


def cmd_sweep(args: argparse.Namespace) -> int:
    if args.task not in SWEEP_TASKS:
        return _basins(args)
    if args.task == "crossing":
        with tqdm(total=args.starts or 100, desc="versions", unit="run") as bar:
            out = crossing(
                args.starts or 100,
                t_end=args.t_end or 120.0,
                jobs=args.jobs,
                progress=lambda: bar.update(1),
            )
        print(crossing_table(out))
        _write_json(args.json, out)
        return 0
    if args.task == "random-obstacles":
        names = args.strategy or ["navigate", "descent"]
        for name in names:
            if name not in ("navigate", "descent"):
                raise UsageError(f"--strategy {name!r}: one of navigate, descent")
        fields = args.fields
        with tqdm(total=fields * len(names) * len(OBSTACLE_VARIANTS), desc="runs") as bar:
            out = random_obstacles(fields, names, jobs=args.jobs, progress=lambda: bar.update(1))
        print(obstacles_table(out))
        _write_json(args.json, to_json(out))
        return 0
    if args.task == "path-tracking":
        with tqdm(total=18, desc="runs", unit="run") as bar:
            out = path_tracking(jobs=args.jobs, progress=lambda: bar.update(1))
        print(tracking_table(out))
        _write_json(args.json, out)
        return 0
    strategies = args.strategy or ["park", "park-speed-limited", "orient-settle"]
    for name in strategies:
        if name not in STRATEGIES:
            raise UsageError(f"--strategy {name!r}: one of {', '.join(STRATEGIES)}")
    variants = list(VARIANTS) if not args.nominal_only else ["nominal"]
    starts = args.starts or 200
    total = len(strategies) * len(variants) * starts
    with tqdm(total=total, desc="runs", unit="run") as bar:
        out = sweep(
            strategies,
            variants,
            starts,
            args.seed,
            args.t_end or 60.0,
            args.tol_pos,
            args.tol_angle,
            jobs=args.jobs,
            progress=lambda: bar.update(1),
        )
    print(table(out))
    _write_json(args.json, to_json(out))
    return 0


SWEEP_TASKS = ("random-parking", "path-tracking", "random-obstacles", "crossing")


def _basins(args: argparse.Namespace) -> int:
    scenario = scenario_arg(args.task)
    starts = args.grid**2 * args.headings
    if starts > MAX_STARTS:
        raise UsageError(
            f"--grid {args.grid} x --headings {args.headings}: {starts:,} starts; "
            f"at most {MAX_STARTS:,}"
        )
    steps = round((args.t_end or 60.0) / LIVE_DT)
    what = f"sweep {scenario.name} --grid {args.grid} --headings {args.headings}"
    budget.check(budget.batch_cost(what, starts, steps), args.force)
    prefix = Path(args.out or f"basins-{file_stem(scenario.name)}")
    with tqdm(total=1000, desc=f"{args.grid}x{args.grid} starts", unit="‰") as bar:
        try:
            out = basin_map(
                scenario,
                args.grid,
                args.headings,
                args.t_end or 60.0,
                tol=args.tol_pos,
                jobs=args.jobs,
                progress=lambda f: bar.update(round(1000 * f) - bar.n),
            )
        except BasinError as exc:
            raise UsageError(str(exc)) from None
    print(out.summary())
    try:
        prefix.parent.mkdir(parents=True, exist_ok=True)
        with whole(prefix.with_suffix(".png")) as png, whole(prefix.with_suffix(".csv")) as table:
            out.write_png(png)
            out.write_csv(table)
    except OSError as exc:
        raise UsageError(f"cannot write {prefix}: {exc.strerror}") from None
    print(f"wrote {prefix.with_suffix('.png')} and {prefix.with_suffix('.csv')}")
    return 0


def _write_json(path: str | None, data) -> None:
    if not path:
        return
    try:
        with open(path, "w", encoding="utf-8") as fh:
            json.dump(data, fh, indent=2, allow_nan=False)
    except OSError as exc:
        raise UsageError(f"cannot write {path}: {exc.strerror}") from None
    print(f"wrote {path}")


def cmd_app(args: argparse.Namespace) -> int:
    path = autosave_path()
    if args.resume:
        if args.scenario:
            raise UsageError("--resume and --scenario: choose one")
        if not path.exists():
            raise UsageError(f"--resume: nothing to resume, {path} does not exist")
        scenario, happened = resume(path, BUILTINS[DEFAULT])
        print(f"virtual-surfaces: {happened}", flush=True)
    else:
        scenario = scenario_arg(args.scenario or DEFAULT)
    if args.vehicle:
        scenario = scenario.with_vehicle_kind(args.vehicle)
    return serve(
        scenario,
        args.host,
        args.port,
        autosave=path,
        allow_origins=args.allow_origin,
        share=args.share,
        paused=args.paused,
    )
