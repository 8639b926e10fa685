"""What a long command will cost, said before it starts: over the budget it asks for --force.

Each estimate is the run's size times a rate measured on this project's reference machine
(2 cores; ``bench`` re-measures them), rounded up: a machine twice as fast takes half as long,
and the message says what the estimate is made of, so a reader can judge it. A run within the
budget starts at once; one beyond it (the work or the memory) is refused in one line that says
how much and how to go on (``--force``, or a smaller run).
"""

from __future__ import annotations

from dataclasses import dataclass

WORK_SECONDS = 300.0
"""Estimated computing time beyond which a command asks for ``--force`` (5 minutes)."""
MEMORY_BYTES = 2 * 2**30
"""Estimated memory beyond which a command asks for ``--force`` (2 GiB)."""

SIMULATE_RATE = 10.0
"""× real time of ``simulate`` (the reference integrator) on the slow built-ins, measured:
keep-out 11x (100 s in 9 s), figure-eight 3x (its adaptive solve fails where the path crosses
itself and it goes on by fixed steps), the demo 60x."""
SIMULATE_SAMPLE_BYTES = 400.0
"""Memory per kept sample of ``simulate`` (the state, the torques, the CSV row)."""
RECORD_FRAME = {".html": (0.005, 600.0), ".viser": (0.005, 600.0), ".gif": (0.04, 5e5)}
"""(seconds, bytes held) per frame of ``record`` by format, measured on 60 s of the demo: an
HTML replay 1,500 frames in 6.4 s and 0.67 MB; a GIF 900 frames in 34 s and 424 MB (held until
it is written); an MP4 (:data:`MP4_FRAME`) streams its frames to the encoder."""
MP4_FRAME = (0.025, 0.0)
"""(seconds, bytes held) per MP4 frame: 1,500 frames in 32 s."""
BATCH_RATE = 2e6
"""Vehicle-steps a second of a basin map or a study on the compiled loop, on the scenes with
curves (demo, figure-eight, keep-out: 2-3 M/s on 2 cores; plain scenes are ~10x faster)."""
START_BYTES = 3000.0
"""Memory per start of a basin map or a study (its state, warm starts and outcomes)."""


class BudgetError(ValueError):
    """A run beyond the budget without ``--force``: one line, nothing started."""


@dataclass(frozen=True)
class Cost:
    """What a run will take: ``seconds`` of computing and ``memory`` bytes, from ``how``."""

    what: str
    seconds: float
    memory: float
    how: str


def duration(seconds: float) -> str:
    """A time as a person says it: 40 s, 12 min, 3.5 h, 2.1 days."""
    if seconds < 120:
        return f"{seconds:.0f} s"
    if seconds < 7200:
        return f"{seconds / 60:.0f} min"
    if seconds < 172800:
        return f"{seconds / 3600:.1f} h"
    return f"{seconds / 86400:.1f} days"


def check(cost: Cost, force: bool) -> None:
    """Nothing if ``cost`` is within the budget or ``force``; else :class:`BudgetError`."""
    over = []
    if cost.seconds > WORK_SECONDS:
        over.append(f"about {duration(cost.seconds)} of computing")
    if cost.memory > MEMORY_BYTES:
        over.append(f"about {cost.memory / 2**30:.1f} GiB of memory")
    if over and not force:
        raise BudgetError(
            f"{cost.what} would take {' and '.join(over)} ({cost.how}); the budget is "
            f"{duration(WORK_SECONDS)} and {MEMORY_BYTES / 2**30:.0f} GiB: pass --force to run "
            "it anyway, or make it smaller"
        )


def simulate_cost(name: str, vehicles: int, t_end: float, samples: float) -> Cost:
    return Cost(
        f"simulate {name} to {t_end:g} s",
        t_end * vehicles / SIMULATE_RATE,
        samples * SIMULATE_SAMPLE_BYTES * vehicles,
        f"{vehicles} vehicle(s) at ~{SIMULATE_RATE:g}x real time, {samples:,.0f} samples",
    )


def record_cost(name: str, vehicles: int, t_end: float, frames: float, fmt: str) -> Cost:
    seconds, held = RECORD_FRAME.get(fmt, MP4_FRAME)
    return Cost(
        f"record {name} to {t_end:g} s",
        frames * seconds + t_end * vehicles / SIMULATE_RATE,
        frames * held,
        f"{frames:,.0f} frames of {fmt} at ~{seconds * 1e3:g} ms each",
    )


def batch_cost(what: str, starts: float, steps: float, held: float | None = None) -> Cost:
    """``starts`` runs of ``steps`` steps each, ``held`` of them in memory at once (all)."""
    return Cost(
        what,
        starts * steps / BATCH_RATE,
        (starts if held is None else held) * START_BYTES,
        f"{starts:,.0f} starts x {steps:,.0f} steps at ~{BATCH_RATE / 1e6:g} M vehicle-steps/s",
    )
