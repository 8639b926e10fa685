"""``virtual-surfaces study``: the command line of a gain study (see
:mod:`app.experiments.study_run`)."""

from __future__ import annotations

import argparse
import os
from pathlib import Path

from tqdm import tqdm

from app.commands import UsageError, scenario_arg
from app.experiments.basins import BasinError
from app.experiments.study import CHUNK, Study, StudyError, parse_vary
from app.experiments.study_run import run_study


def cmd_study(args: argparse.Namespace) -> int:
    scenario = scenario_arg(args.scenario)
    try:
        study = Study(
            scenario,
            tuple(parse_vary(v) for v in args.vary),
            starts=args.starts or 200,
            grid=args.grid or 0,
            seed=args.seed,
            t_end=args.t_end,
            tol=args.tol,
        )
    except (StudyError, BasinError) as exc:
        raise UsageError(str(exc)) from None
    out = Path(args.out or f"study-{scenario.name}")
    jobs = args.jobs or os.cpu_count() or 1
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
                scheduler=args.scheduler,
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
    print(
        f"{len(result.rows)} combinations on {result.engine}: {result.disk_steps / 1e6:.1f} M "
        f"disk-steps in {result.seconds:.1f} s ({rate:.2f} M/s); wrote {out / 'combinations.csv'}"
        f", {out / 'success.png'}, {out / 'settle_p95.png'}, {out / 'best.toml'}"
    )
    return 0
