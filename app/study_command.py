"""``virtual-surfaces study``: the command line of a gain study (see
:mod:`app.experiments.study_run`)."""

from __future__ import annotations

import argparse
import math
import os
import socket
import tomllib
from pathlib import Path

from tqdm import tqdm

from app import budget
from app.commands import UsageError, scenario_arg, writable_folder
from app.experiments.study import CHUNK, Study, StudyError, parse_vary
from app.experiments.study_run import ANSWER_SECONDS, run_study
from app.experiments.targets import BasinError
from app.scenario.fields import shown
from app.text import file_stem

STUDY_KEYS = {"scenario", "vary", "starts", "grid", "seed", "t_end", "tol"}
"""What a study file's ``[study]`` table may say (the command line's options win)."""


MAX_WHOLE = 10**9
"""The largest whole number a study file's starts, grid or seed may be (a 400-digit one made a
400-digit message)."""


def study_file(path: str) -> dict | None:
    """A study file's ``[study]`` table (checked), or None when ``path`` is not one."""
    if not path.endswith(".toml") or not Path(path).is_file():
        return None
    try:
        doc = tomllib.loads(Path(path).read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        raise UsageError(f"study file {path}: {exc}") from None
    except RecursionError:
        raise UsageError(f"study file {path}: nested too deeply to read") from None
    table = doc.get("study")
    if table is None:
        return None
    if not isinstance(table, dict):
        raise UsageError(f"study file {path}: [study] must be a table")
    unknown = set(table) - STUDY_KEYS
    if unknown:
        raise UsageError(
            f"study file {path}: [study] has no {', '.join(sorted(unknown))} "
            f"(it may hold {', '.join(sorted(STUDY_KEYS))})"
        )
    if not isinstance(table.get("scenario"), str):
        raise UsageError(f"study file {path}: [study] scenario must be a built-in name or a file")
    vary = table.get("vary", [])
    if not isinstance(vary, list) or not all(isinstance(v, str) for v in vary):
        raise UsageError(f"study file {path}: [study] vary must be a list of 'NAME=SPEC' strings")
    for key in ("starts", "grid", "seed"):
        v = table.get(key, 0)
        if not isinstance(v, int) or isinstance(v, bool) or not 0 <= v <= MAX_WHOLE:
            raise UsageError(
                f"study file {path}: [study] {key} = {shown(v)}: must be a whole number "
                f"from 0 to {MAX_WHOLE:,}"
            )
    for key in ("t_end", "tol"):
        v = table.get(key, 1.0)
        number = isinstance(v, int | float) and not isinstance(v, bool)
        if not number or (isinstance(v, int) and abs(v) > MAX_WHOLE) or not math.isfinite(v):
            raise UsageError(
                f"study file {path}: [study] {key} = {shown(v)}: must be a finite number"
            )
    return table


SCHEMES = ("tcp",)
"""How ``--scheduler`` may reach a Dask scheduler (tls needs certificates this command cannot
be given; inproc is within one process; ucx needs its own libraries)."""


def check_scheduler(address: str) -> str:
    """``--scheduler``'s address as Dask takes it, ``tcp://HOST:PORT`` (``HOST:PORT`` means the
    same), checked before any connection; else a UsageError in one line."""
    shown = address[:100]
    scheme, sep, rest = address.partition("://")
    if not sep:
        scheme, rest = "tcp", address
    if scheme not in SCHEMES:
        raise UsageError(
            f"--scheduler {shown}: {scheme}:// is not served here; give tcp://HOST:PORT"
        )
    host, colon, port = rest.rpartition(":")
    host = host.strip("[]")
    if not colon or not host or not port.isdigit() or not 1 <= int(port) <= 65535:
        raise UsageError(f"--scheduler {shown}: give tcp://HOST:PORT, a port from 1 to 65535")
    if len(host) > 253 or any(c in host for c in "/?#@ "):
        raise UsageError(f"--scheduler {shown}: {host[:40]!r} is not a host name")
    return f"tcp://[{host}]:{port}" if ":" in host else f"tcp://{host}:{port}"


def reach(scheduler: str) -> None:
    """A UsageError in one line unless something answers at the scheduler's address within
    :data:`ANSWER_SECONDS` (before the study's progress bar, and before Dask's own retries)."""
    host, _, port = scheduler.removeprefix("tcp://").rpartition(":")
    try:
        with socket.create_connection((host.strip("[]"), int(port)), timeout=ANSWER_SECONDS):
            pass
    except OSError as exc:
        why = "no answer" if isinstance(exc, TimeoutError) else exc.strerror or type(exc).__name__
        raise UsageError(
            f"--scheduler {scheduler}: no scheduler answered there in {ANSWER_SECONDS} s ({why})"
        ) from None


def make_study(args: argparse.Namespace) -> Study:
    """The study the command line and its study file (if ``args.scenario`` is one) describe,
    every value checked: else :class:`UsageError`, one line."""
    table = study_file(args.scenario) or {}
    scenario = scenario_arg(table.get("scenario", args.scenario))
    try:
        varies = tuple(parse_vary(v) for v in (args.vary or table.get("vary", [])))
        return Study(
            scenario,
            varies,
            starts=args.starts or table.get("starts", 200),
            grid=args.grid or table.get("grid", 0),
            seed=args.seed if args.seed is not None else table.get("seed", 0),
            t_end=args.t_end if args.t_end is not None else table.get("t_end", 60.0),
            tol=args.tol if args.tol is not None else table.get("tol", 0.05),
        )
    except (StudyError, BasinError) as exc:
        raise UsageError(str(exc)) from None
    except (TypeError, ValueError) as exc:
        raise UsageError(f"study: {exc}") from None


def cmd_study(args: argparse.Namespace) -> int:
    study = make_study(args)
    scenario = study.scenario
    scheduler = check_scheduler(args.scheduler) if args.scheduler else None
    if scheduler:
        reach(scheduler)
    jobs = args.jobs or os.cpu_count() or 1
    steps = round(study.t_end / study.dt)
    cost = budget.batch_cost(
        f"study {scenario.name}", study.count * study.start_count, steps, held=jobs * CHUNK
    )
    budget.check(cost, args.force)
    out = writable_folder(args.out or f"study-{file_stem(scenario.name)}")
    print(
        f"{study.count} combinations x {study.start_count} starts x {study.t_end:g} s "
        f"({study.count * len(range(0, study.start_count, CHUNK))} chunks) -> {out}"
    )
    with tqdm(total=None, desc="chunks", unit="chunk") as bar:

        def progress(done: int, total: int) -> None:
            bar.total = total
            bar.update(done - bar.n)

        try:
            result = run_study(
                study,
                out,
                jobs=jobs,
                scheduler=scheduler,
                resume=args.resume,
                runs=args.runs,
                progress=progress,
            )
        except StudyError as exc:
            raise UsageError(str(exc)) from None
    best = result.best()
    r = result.rows[best]
    print(
        f"best: {study.describe(best)}: success {100 * r['success']:.1f} %, settle p95 "
        f"{r['settle_p95']:.2f} s, final distance max {r['final_max']:.3g}"
    )
    rate = result.disk_steps / result.seconds / 1e6 if result.seconds else 0.0
    stepped = " and ".join(sorted(result.loops)) or "nothing new"
    print(
        f"{len(result.rows)} combinations on {result.engine} ({stepped}): "
        f"{result.disk_steps / 1e6:.1f} M "
        f"disk-steps in {result.seconds:.1f} s ({rate:.2f} M/s); wrote {out / 'combinations.csv'}"
        f", {out / 'success.png'}, {out / 'settle_p95.png'}, {out / 'best.toml'}"
    )
    return 0
