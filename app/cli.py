"""The ``virtual-surfaces`` command line: one entry point, a subcommand per job."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from importlib.metadata import PackageNotFoundError, version

import numpy as np

from dynamics import engine
from dynamics.geometry import controllability, evaluate
from dynamics.vehicles import VEHICLES


def _version() -> str:
    try:
        return version("virtual-surfaces")
    except PackageNotFoundError:  # running from a source tree that was not installed
        return "0+unknown"


class UsageError(Exception):
    """A bad command-line value: reported in one line, exit status 2."""


def _parse_params(items: Sequence[str], cls) -> dict[str, float]:
    allowed = [f for f in cls.__dataclass_fields__]
    out: dict[str, float] = {}
    for item in items:
        name, sep, value = item.partition("=")
        if not sep or name not in allowed:
            raise UsageError(
                f"--param {item!r}: expected NAME=VALUE with NAME one of {', '.join(allowed)}"
            )
        try:
            number = float(value)
        except ValueError:
            raise UsageError(f"--param {name}={value!r}: the value must be a number") from None
        if not (np.isfinite(number) and number > 0):
            raise UsageError(f"--param {name}={value!r}: must be a finite number > 0")
        out[name] = number
    return out


def _fmt_vector(v: np.ndarray, names: Sequence[str]) -> str:
    terms = [f"{c:+.4g} ∂{n}" for c, n in zip(v, names, strict=True) if abs(c) > 1e-12]
    return " ".join(terms) if terms else "0"


def cmd_check(args: argparse.Namespace) -> int:
    kinds = list(VEHICLES) if args.vehicle == "all" else [args.vehicle]
    for kind in kinds:
        cls = VEHICLES[kind]
        vehicle = cls(**_parse_params(args.param, cls))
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


def _scenario(name_or_path: str):
    from app.builtins import BUILTINS, resolve
    from app.scenario import ScenarioError

    try:
        return resolve(name_or_path)
    except ScenarioError as exc:
        if not any(c in name_or_path for c in "/\\.") and name_or_path not in BUILTINS:
            raise UsageError(
                f"scenario {name_or_path!r}: not a built-in ({', '.join(BUILTINS)}) "
                f"and not a readable file"
            ) from None
        raise UsageError(f"scenario {name_or_path}: {exc}") from None


def cmd_scenario_list(args: argparse.Namespace) -> int:
    from app.builtins import BUILTINS

    width = max(map(len, BUILTINS))
    for name, s in BUILTINS.items():
        print(f"{name:<{width}}  {s.description}")
    return 0


def cmd_scenario_export(args: argparse.Namespace) -> int:
    from app.builtins import BUILTINS
    from app.scenario import save

    if args.name not in BUILTINS:
        raise UsageError(f"scenario {args.name!r}: not a built-in; one of {', '.join(BUILTINS)}")
    try:
        save(BUILTINS[args.name], args.file)
    except OSError as exc:
        raise UsageError(f"cannot write {args.file}: {exc.strerror}") from None
    print(f"wrote {args.file}")
    return 0


def _whole(low: int, high: int):
    """An argparse type: a whole number in low..high, else a one-line error."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not a whole number") from None
        if not low <= value <= high:
            raise argparse.ArgumentTypeError(f"{value} must be in {low}..{high}")
        return value

    return parse


_count = _whole(1, 100_000)
_port = _whole(0, 65535)


def _positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not (np.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"{text!r} must be a finite number > 0")
    return value


def cmd_simulate(args: argparse.Namespace) -> int:
    from dynamics.integrate import BlowUpError
    from dynamics.simulate import simulate, simulate_fixed

    s = _scenario(args.scenario)
    if args.vehicle:
        s = s.with_vehicle_kind(args.vehicle)
    t_end = args.t_end if args.t_end is not None else 20.0
    if args.sample_dt > t_end:
        raise UsageError(f"--sample-dt {args.sample_dt:g} is longer than --t-end {t_end:g}")
    try:
        tr = simulate(s.vehicle, s.strategy_object(), s.initial_state(), t_end, args.sample_dt)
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
            tr = simulate_fixed(s.vehicle, s.strategy_object(), s.initial_state(), t_end,
                                args.sample_dt)  # fmt: skip
        except BlowUpError as exc2:
            print(f"virtual-surfaces simulate: {exc2}", file=sys.stderr)
            return 1
    if args.out:
        header = ",".join(tr.header())
        try:
            np.savetxt(args.out, tr.table(), delimiter=",", header=header, comments="", fmt="%.17g")
        except OSError as exc:
            raise UsageError(f"cannot write {args.out}: {exc.strerror}") from None
        print(f"wrote {len(tr.t)} rows to {args.out}")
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


BENCH_SECTIONS = ("live", "obstacles", "heightfield", "click", "frame", "batch", "memory",
                  "basins", "browser")  # fmt: skip


def cmd_bench(args: argparse.Namespace) -> int:
    from app import bench

    for name in args.only or ():
        if name not in bench.SECTIONS:
            raise UsageError(f"--only {name!r}: one of {', '.join(bench.SECTIONS)}")
    result = bench.run(args.only, quick=args.quick)
    _write_json(args.json, result)
    return 0


def cmd_reproduce(args: argparse.Namespace) -> int:
    from pathlib import Path

    from tqdm import tqdm

    from app.reproduce import FIGURES, reproduce

    with tqdm(total=len(FIGURES), desc="figures", unit="fig") as bar:
        summary = reproduce(Path(args.out), progress=lambda fig: bar.update(1))
    print(f"wrote {summary} and {len(FIGURES)} figures")
    return 0


def cmd_sweep(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from app.sweep import STRATEGIES, VARIANTS, sweep, table, to_json

    if args.task not in SWEEP_TASKS:
        return _basins(args)
    if args.task == "crossing":
        from app.sweep import crossing, crossing_table

        with tqdm(total=args.starts or 100, desc="versions", unit="run") as bar:
            out = crossing(args.starts or 100, t_end=args.t_end or 120.0, jobs=args.jobs,
                           progress=lambda: bar.update(1))  # fmt: skip
        print(crossing_table(out))
        _write_json(args.json, out)
        return 0
    if args.task == "random-obstacles":
        from app.sweep import OBSTACLE_VARIANTS, obstacles_table, random_obstacles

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
        from app.sweep import path_tracking, tracking_table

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
        out = sweep(strategies, variants, starts, args.seed, args.t_end or 60.0, args.tol_pos,
                    args.tol_angle, jobs=args.jobs, progress=lambda: bar.update(1))  # fmt: skip
    print(table(out))
    _write_json(args.json, to_json(out))
    return 0


SWEEP_TASKS = ("random-parking", "path-tracking", "random-obstacles", "crossing")


def _basins(args: argparse.Namespace) -> int:
    from pathlib import Path

    from tqdm import tqdm

    from app.basins import BasinError, basin_map

    scenario = _scenario(args.task)
    prefix = Path(args.out or f"basins-{scenario.name}")
    with tqdm(total=1000, desc=f"{args.grid}x{args.grid} starts", unit="‰") as bar:
        try:
            out = basin_map(scenario, args.grid, args.headings, args.t_end or 60.0,
                            tol=args.tol_pos,
                            progress=lambda f: bar.update(round(1000 * f) - bar.n))  # fmt: skip
        except BasinError as exc:
            raise UsageError(str(exc)) from None
    print(out.summary())
    try:
        prefix.parent.mkdir(parents=True, exist_ok=True)
        out.write_png(prefix.with_suffix(".png"))
        out.write_csv(prefix.with_suffix(".csv"))
    except OSError as exc:
        raise UsageError(f"cannot write {prefix}: {exc.strerror}") from None
    print(f"wrote {prefix.with_suffix('.png')} and {prefix.with_suffix('.csv')}")
    return 0


def _write_json(path: str | None, data) -> None:
    import json

    if not path:
        return
    try:
        with open(path, "w", encoding="utf-8") as fh:
            json.dump(data, fh, indent=2, allow_nan=False)
    except OSError as exc:
        raise UsageError(f"cannot write {path}: {exc.strerror}") from None
    print(f"wrote {path}")


def cmd_app(args: argparse.Namespace) -> int:
    from app.autosave import autosave_path
    from app.builtins import DEFAULT
    from app.scenario import ScenarioError, load
    from app.server import serve

    path = autosave_path()
    if args.resume:
        if args.scenario:
            raise UsageError("--resume and --scenario: choose one")
        if not path.exists():
            raise UsageError(f"--resume: nothing to resume, {path} does not exist")
        try:
            scenario = load(path)
        except ScenarioError as exc:
            raise UsageError(f"--resume: {exc}") from None
        print(f"virtual-surfaces: resuming from {path}", flush=True)
    else:
        scenario = _scenario(args.scenario or DEFAULT)
    if args.vehicle:
        scenario = scenario.with_vehicle_kind(args.vehicle)
    return serve(scenario, args.host, args.port, autosave=path)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="virtual-surfaces",
        description=(
            "Steer nonholonomic vehicles with virtual surfaces. "
            "Run a subcommand; `virtual-surfaces SUBCOMMAND --help` explains each."
        ),
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {_version()}")
    app_opts = parser.add_argument_group("the live app (runs when no subcommand is given)")
    app_opts.add_argument(
        "--host",
        default="127.0.0.1",
        help="address to bind (default 127.0.0.1; viser has no authentication)",
    )
    app_opts.add_argument(
        "--port",
        type=_port,
        default=8080,
        help="port (default 8080; 0 picks a free one); a taken port is an error",
    )
    app_opts.add_argument(
        "--scenario",
        default=None,
        metavar="FILE",
        help="a scenario file or built-in name to start with (default: demo)",
    )
    app_opts.add_argument(
        "--vehicle",
        choices=("disk", "robot"),
        help="drive the scenario with this vehicle instead of its own (default: the scenario's)",
    )
    app_opts.add_argument(
        "--resume", action="store_true",
        help="start from the automatically saved scenario of the last session",
    )  # fmt: skip
    sub = parser.add_subparsers(dest="command", metavar="SUBCOMMAND")

    p = sub.add_parser(
        "check",
        help="controllability of the vehicles by the Lie algebra rank condition",
        description=(
            "Print, for each vehicle, the distribution D, the Lie brackets that reach the rank, "
            "the verdict of the Lie algebra rank condition and any conserved quantity."
        ),
    )
    p.add_argument("vehicle", nargs="?", default="all", choices=[*VEHICLES, "all"])
    p.add_argument(
        "--param",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="a physical parameter, e.g. --param rho=0.5 (repeatable)",
    )
    p.set_defaults(func=cmd_check)

    p = sub.add_parser("scenario", help="list the built-in scenarios or export one to a file")
    ssub = p.add_subparsers(dest="scenario_command", metavar="ACTION", required=True)
    q = ssub.add_parser("list", help="list the built-in scenarios with a line each")
    q.set_defaults(func=cmd_scenario_list)
    q = ssub.add_parser("export", help="write a built-in scenario to a TOML file")
    q.add_argument("name", help="built-in scenario name (see `scenario list`)")
    q.add_argument("file", help="the TOML file to write")
    q.set_defaults(func=cmd_scenario_export)

    p = sub.add_parser(
        "simulate",
        help="run a scenario with the accurate integrator; print the end or write a CSV",
        description=(
            "Simulate SCENARIO (a built-in name or a scenario file) with scipy's adaptive "
            "integrator (DOP853, rtol 1e-10, atol 1e-12; switches located by event detection)."
        ),
    )
    p.add_argument("scenario", metavar="SCENARIO")
    p.add_argument(
        "--t-end",
        type=_positive_float,
        default=None,
        metavar="T",
        help="end time in seconds (default 20)",
    )
    p.add_argument(
        "--sample-dt",
        type=_positive_float,
        default=0.01,
        metavar="DT",
        help="sample every DT seconds, at t = k DT exactly (default 0.01)",
    )
    p.add_argument("--out", metavar="FILE.csv", help="write every sample to a CSV file")
    p.add_argument("--vehicle", choices=("disk", "robot"),
                   help="drive the scenario with this vehicle instead of its own")  # fmt: skip
    p.set_defaults(func=cmd_simulate)

    p = sub.add_parser(
        "sweep",
        help="measured strategies: random-parking success rates; path-tracking errors",
        description=(
            "random-parking: from N random starts to random goal poses, the fraction of runs "
            "that end within --tol-pos and --tol-angle of the goal by --t-end, for each strategy "
            "and for J_spin, m and J_roll scaled by 0.5 and 2 (the strategy not retuned)."
        ),
    )
    p.add_argument(
        "task",
        metavar="TASK",
        help="random-parking, path-tracking, random-obstacles, or a SCENARIO (built-in name or "
        "TOML file): its basins of attraction over a grid of starts (PNG + CSV)",
    )
    p.add_argument("--grid", type=_whole(2, 1000), default=100,
                   help="SCENARIO: starts per side of the grid (default 100)")  # fmt: skip
    p.add_argument(
        "--headings",
        type=_whole(1, 64),
        default=1,
        help="SCENARIO: start headings, evenly spaced from the scenario's (default 1)",
    )
    p.add_argument(
        "--out",
        metavar="PREFIX",
        help="SCENARIO: write PREFIX.png and PREFIX.csv (default basins-NAME)",
    )
    p.add_argument("--fields", type=_count, default=500, help="random-obstacles: fields (500)")
    p.add_argument("--starts", type=_count, default=None,
                   help="random runs (default 200; crossing: 100 versions)")  # fmt: skip
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--t-end", type=_positive_float, default=None,
                   help="simulated seconds per run (crossing: 120, else 60)")  # fmt: skip
    p.add_argument("--tol-pos", type=_positive_float, default=0.01)
    p.add_argument("--tol-angle", type=_positive_float, default=0.01)
    p.add_argument(
        "--strategy",
        action="append",
        metavar="NAME",
        help="park, park-speed-limited or orient-settle (repeatable; default all)",
    )
    p.add_argument("--nominal-only", action="store_true", help="skip the scaled-parameter variants")
    p.add_argument("--jobs", type=_count, default=2, help="worker processes (default 2)")
    p.add_argument("--json", metavar="FILE", help="also write the numbers as JSON")
    p.set_defaults(func=cmd_sweep)

    p = sub.add_parser(
        "bench",
        help="measure speed and memory beside naive baselines (prints a table)",
        description="Measure the figures of the Performance section of the README: each a "
        "median (or p95) of repeats, beside a naive baseline run in the same process.",
    )
    p.add_argument(
        "--only",
        action="append",
        metavar="SECTION",
        help="run only these sections (repeatable): " + ", ".join(BENCH_SECTIONS),
    )
    p.add_argument("--quick", action="store_true", help="fewer repeats, shorter runs")
    p.add_argument("--json", metavar="FILE", help="also write the numbers as JSON")
    p.set_defaults(func=cmd_bench)

    p = sub.add_parser(
        "reproduce",
        help="re-run the report's figures 6.4-6.10; write PNGs and a markdown summary",
    )
    p.add_argument(
        "--out",
        default="reproduction",
        metavar="DIR",
        help="output folder (default ./reproduction)",
    )
    p.set_defaults(func=cmd_reproduce)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        if args.command is None:
            return cmd_app(args)
        return args.func(args)
    except UsageError as exc:
        print(
            f"virtual-surfaces{' ' + args.command if args.command else ''}: error: {exc}",
            file=sys.stderr,
        )
        return 2


if __name__ == "__main__":
    sys.exit(main())
