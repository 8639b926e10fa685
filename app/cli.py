"""The ``virtual-surfaces`` command line: the parser and the dispatch, one sub-parser per task.

What each task does is in :mod:`app.commands`. The file is long because every option of every
task is declared here, with its help, its type check and its default, in one parser.
"""

from __future__ import annotations

import argparse
import logging
import math
import sys
from collections.abc import Sequence

from app import budget, commands
from app.bench import bench
from app.commands import MAX_T_END, package_version
from app.experiments.pool import WorkerLost
from app.study_command import cmd_study
from dynamics import compiled, controller
from dynamics.vehicles import VEHICLES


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
_seed = _whole(0, 2**32 - 1)
_jobs = _whole(1, 64)


def _positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text[:40]!r} is not a number") from None
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"{text[:40]!r} must be a finite number > 0")
    return value


def _within(low: float, high: float):
    """An argparse type: a finite number in [low, high], else a one-line error."""

    def parse(text: str) -> float:
        value = _positive_float(text)
        if not low <= value <= high:
            raise argparse.ArgumentTypeError(f"{value:g} must be in [{low:g}, {high:g}]")
        return value

    return parse


_t_end = _within(0.01, MAX_T_END)
_sample_dt = _within(1e-4, MAX_T_END)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="virtual-surfaces",
        description=(
            "Steer nonholonomic vehicles with virtual surfaces. "
            "Run a subcommand; `virtual-surfaces SUBCOMMAND --help` explains each."
        ),
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {package_version()}")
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
        "--allow-origin",
        action="append",
        default=[],
        metavar="URL",
        help="also accept websockets from pages at this origin, e.g. http://myhost:8080 "
        "(repeatable; by default only the app's own page)",
    )
    app_opts.add_argument(
        "--share",
        action="store_true",
        help="show viser's Share button, which can publish the app on a public URL (off by "
        "default: anyone with the URL controls the app)",
    )
    app_opts.add_argument(
        "--paused",
        action="store_true",
        help="hold the run at t = 0 until Play is pressed (default: it starts when the first "
        "browser connects)",
    )
    app_opts.add_argument(
        "--resume",
        action="store_true",
        help="start from the automatically saved scenario of the last session",
    )
    _engine_option(parser, "compiled")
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
    p.set_defaults(func=commands.cmd_check)

    p = sub.add_parser("scenario", help="list the built-in scenarios or export one to a file")
    ssub = p.add_subparsers(dest="scenario_command", metavar="ACTION", required=True)
    q = ssub.add_parser("list", help="list the built-in scenarios with a line each")
    q.set_defaults(func=commands.cmd_scenario_list)
    q = ssub.add_parser("export", help="write a built-in scenario to a TOML file")
    q.add_argument("name", help="built-in scenario name (see `scenario list`)")
    q.add_argument("file", help="the TOML file to write")
    q.set_defaults(func=commands.cmd_scenario_export)

    p = sub.add_parser(
        "simulate",
        help="run a scenario with the accurate integrator; print the end or write a CSV",
        description=(
            "Simulate SCENARIO (a built-in name or a scenario file) with scipy's adaptive "
            "integrator (DOP853, rtol 1e-10, atol 1e-12; switches located by event detection). "
            "A fleet (other vehicles or movers, as crossing and swarm) runs every vehicle on the "
            "live loop instead (RK4, 10 ms steps, each seeing the others where they were at the "
            "step's start, as the app runs it), its CSV a column of each number for each "
            "vehicle: x_1, y_1, ..., x_2, ..."
        ),
    )
    p.add_argument("scenario", metavar="SCENARIO")
    p.add_argument(
        "--t-end",
        type=_t_end,
        default=None,
        metavar="T",
        help="end time in seconds (default 20, at most 10000)",
    )
    p.add_argument(
        "--sample-dt",
        type=_sample_dt,
        default=0.01,
        metavar="DT",
        help="sample every DT seconds, at t = k DT exactly (default 0.01)",
    )
    p.add_argument("--out", metavar="FILE.csv", help="write every sample to a CSV file")
    p.add_argument(
        "--vehicle",
        choices=("disk", "robot"),
        help="drive the scenario with this vehicle instead of its own",
    )
    p.add_argument(
        "--plant",
        choices=("ours", "mujoco"),
        default="ours",
        help="ours: our equations, solved accurately (default); mujoco: the scenario's "
        "controller run on a MuJoCo model of the vehicle, rolling held by contact friction, "
        "1 ms steps (the mujoco extra)",
    )
    p.add_argument(
        "--force",
        action="store_true",
        help="run even when the estimate is beyond the budget (5 min of computing or 2 GiB)",
    )
    p.set_defaults(func=commands.cmd_simulate)

    p = sub.add_parser(
        "record",
        help="simulate a scenario headless and write one self-contained HTML replay of it",
        description=(
            "Simulate SCENARIO (a built-in name or a scenario file) in the app's live loop, in "
            "simulated time, and record what the app's 3D view shows: the surface, the vehicles, "
            "trails, obstacles and markers. --out run.html writes one HTML file that replays it "
            "in any browser with no server (viser's own client); --out run.viser writes viser's "
            "recording format; --out run.mp4 or run.gif renders a video off-screen with "
            "matplotlib."
        ),
    )
    p.add_argument("scenario", metavar="SCENARIO")
    p.add_argument(
        "--t-end",
        type=_t_end,
        default=None,
        metavar="T",
        help="simulated seconds to record (default: the scenario's duration; at most 10000)",
    )
    p.add_argument(
        "--fps", type=_within(1.0, 60.0), default=25.0, help="frames per second (default 25)"
    )
    p.add_argument(
        "--out",
        default="run.html",
        metavar="FILE",
        help="run.html (default), run.viser, or a video for slides: run.mp4 (needs the video "
        "extra: pip install 'virtual-surfaces[video]') or run.gif (half size, at most 15 fps); "
        "or a still, run.png (the last frame)",
    )
    p.add_argument(
        "--view",
        choices=("3d", "top"),
        default="3d",
        help="the app's default camera (3d, default) or the top view with contours",
    )
    p.add_argument(
        "--force",
        action="store_true",
        help="run even when the estimate is beyond the budget (5 min of computing or 2 GiB)",
    )
    p.set_defaults(func=commands.cmd_record)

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
    p.add_argument(
        "--grid",
        type=_whole(2, 1000),
        default=100,
        help="SCENARIO: starts per side of the grid (default 100)",
    )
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
    p.add_argument(
        "--starts",
        type=_count,
        default=None,
        help="random runs (default 200; crossing: 100 versions)",
    )
    p.add_argument("--seed", type=_seed, default=0)
    p.add_argument(
        "--t-end",
        type=_t_end,
        default=None,
        help="simulated seconds per run (crossing: 120, else 60)",
    )
    p.add_argument("--tol-pos", type=_positive_float, default=0.01)
    p.add_argument("--tol-angle", type=_positive_float, default=0.01)
    p.add_argument(
        "--strategy",
        action="append",
        metavar="NAME",
        help="park, park-speed-limited or orient-settle (repeatable; default all)",
    )
    p.add_argument("--nominal-only", action="store_true", help="skip the scaled-parameter variants")
    p.add_argument("--jobs", type=_jobs, default=2, help="worker processes (default 2)")
    p.add_argument("--json", metavar="FILE", help="also write the numbers as JSON")
    p.add_argument(
        "--force",
        action="store_true",
        help="run even when the estimate is beyond the budget (5 min of computing or 2 GiB)",
    )
    p.set_defaults(func=commands.cmd_sweep)

    p = sub.add_parser(
        "study",
        help="which gains work: vary fields over the same seeded starts (a pool or Dask)",
        description=(
            "Run every combination of the --vary values over the same starts; write "
            "combinations.csv (a row per combination, as it finishes), success.png and "
            "settle_p95.png over the first two fields, and best.toml. On Dask when it is "
            "installed (a LocalCluster here, or --scheduler), else a local process pool."
        ),
    )
    p.add_argument(
        "scenario",
        metavar="SCENARIO",
        help="a built-in name, a scenario file, or a study file (a [study] table: scenario, "
        "vary = ['K_star=1:20:10', ...], starts, grid, seed, t_end, tol)",
    )
    p.add_argument(
        "--vary",
        action="append",
        metavar="NAME=SPEC",
        help="a field and its values: K_star=1:20:10, a=0.5,1,2, J_spin=x0.5,x1,x2, "
        "goal.weight=..., surface[2].alpha=... (repeatable)",
    )
    group = p.add_mutually_exclusive_group()
    group.add_argument("--starts", type=_count, default=None, help="random starts (default 200)")
    group.add_argument("--grid", type=_whole(2, 300), default=None, help="a grid of N x N starts")
    p.add_argument("--seed", type=_seed, default=None, help="of the random starts (default 0)")
    p.add_argument("--t-end", type=_t_end, default=None, help="simulated seconds (default 60)")
    p.add_argument("--tol", type=_positive_float, default=None, help="success distance (0.05)")
    p.add_argument("--out", metavar="DIR", default=None, help="output folder (study-NAME)")
    p.add_argument("--runs", action="store_true", help="also write runs.csv, a row per run")
    p.add_argument("--resume", action="store_true", help="run only what DIR has no row for")
    p.add_argument("--jobs", type=_jobs, default=None, help="local workers (default: cores)")
    p.add_argument(
        "--scheduler",
        metavar="tcp://HOST:PORT",
        help="an existing Dask scheduler (needs the cluster extra)",
    )
    p.add_argument(
        "--force",
        action="store_true",
        help="run even when the estimate is beyond the budget (5 min of computing or 2 GiB)",
    )
    p.set_defaults(func=cmd_study)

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
        help="run only these sections (repeatable): " + ", ".join(bench.SECTIONS),
    )
    p.add_argument("--quick", action="store_true", help="fewer repeats, shorter runs")
    p.add_argument("--json", metavar="FILE", help="also write the numbers as JSON")
    p.set_defaults(func=commands.cmd_bench)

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
    p.set_defaults(func=commands.cmd_reproduce)
    for name in STEPPING:  # also after the subcommand (it keeps the value given before it)
        _engine_option(sub.choices[name], argparse.SUPPRESS)
    return parser


STEPPING = ("record", "sweep", "study")
"""The subcommands that step runs by the live loop's engine (and take ``--engine``; the app
takes it too; ``simulate`` and ``reproduce`` solve adaptively)."""


def _engine_option(parser: argparse.ArgumentParser, default) -> None:
    parser.add_argument(
        "--engine",
        choices=controller.ENGINES,
        default=default,
        help="the closed loop that steps every run: compiled (default; numba, compiled once "
        "and cached) or reference (the vehicle's accelerations under the reference controller "
        "by RK4 on D, in Python: ~1000x slower, for checking)",
    )


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    controller.ENGINE = args.engine
    if args.engine == "compiled" and args.command in STEPPING:  # one line while it compiles
        compiled.prepare(say=lambda line: print(line, file=sys.stderr, flush=True))
    try:
        if args.command is None:
            return commands.cmd_app(args)
        return args.func(args)
    except (commands.UsageError, budget.BudgetError) as exc:
        print(
            f"virtual-surfaces{' ' + args.command if args.command else ''}: error: {exc}",
            file=sys.stderr,
        )
        return 2
    except WorkerLost as exc:  # a worker killed under a sweep: one line, not its traceback
        print(f"virtual-surfaces {args.command}: error: {exc}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
