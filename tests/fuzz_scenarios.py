"""A long randomized fuzz of everything a scenario file reaches (run by hand, not by pytest).

    python tests/fuzz_scenarios.py [--docs 20000] [--jobs 2] [--seed 0]

Each generated document (every strategy and term kind, more vehicles and movers, the fleet at
its cap, wrong types at every level, numbers at the float limits, a denormal at every number,
strings that try HTML in every string field, degenerate geometry, sizes at and past the caps)
goes through what a user's file goes through: the loader (from the parsed table, and as TOML text),
the live state, 20 frames of the real viewer on a real viser server, and a 1 s ``simulate``,
under a time and a memory budget, and no Markdown the viewer shows may hold raw HTML. One in ten
is a study file instead, through what ``study`` reads before it runs. It prints its counts: documents refused with the one-line
error, accepted and run, tracebacks (distinct), hangs and memory errors. What it finds becomes a
regression test (tests/test_hostile_files.py).
"""

from __future__ import annotations

import argparse
import copy
import json
import multiprocessing
import random
import re
import resource
import signal
import sys
import tempfile
import time
import traceback
from collections import Counter
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import viser

from app.commands import UsageError
from app.scenario import ScenarioError, dumps, from_dict, loads, to_dict
from app.scenario.builtins import BUILTINS
from app.scenario.fields import FIELDS
from app.server import build
from app.study_command import make_study
from dynamics.integrate import BlowUpError
from dynamics.simulate import simulate, simulate_fixed

LIMITS = [
    0,
    -1,
    1,
    1e308,
    -1e308,
    1.79e308,
    5e-324,
    1e-300,
    -5e-324,
    1e-8,
    1e7,
    1e300,
    float("nan"),
    float("inf"),
    -float("inf"),
    10**400,
    -(10**20),
    2**63,
]
WEIRD = [
    "",
    "x",
    "disk",
    "robot",
    "curve",
    True,
    False,
    [],
    {},
    [[0, 0]],
    [[0, 0], [0, 0]],
    [[0, 0], [1, 0], [2, 0]],
    [[0, 0], [1e-8, 0], [1, 1]],
    {"kind": "goal"},
    *(
        "<script>document.title='XSS'</script>",
        "<img src=x onerror=\"document.title='XSS'\">",
        "<iframe srcdoc=\"<script>parent.document.title='XSS'</script>\"></iframe>",
        "[click](javascript:document.title='XSS')",
        "<b>bold</b> **md** `code` # heading",
    ),
]
HTML = [w for w in WEIRD if isinstance(w, str) and ("<" in w or "javascript:" in w)]
"""Strings that try HTML or script: they must reach every screen as text."""
RAW_HTML = re.compile(r"(?<!\\)<(script|img|iframe|b)\b|(?<!\\)\]\(javascript:")
"""Markdown that a browser would render as HTML (plain() escapes every < and every ](... )."""
KEYS = sorted({k.split(".")[-1] for k in FIELDS} | {"kind", "surface", "others", "movers"})
BUDGET_S = 20.0
"""Seconds one document may take (load, 20 frames, 1 s simulate): more is a hang."""
MEMORY_BYTES = 3 * 2**30


def junk(rng: random.Random, depth: int = 0):
    r = rng.random()
    if r < 0.45:
        return rng.choice(LIMITS)
    if r < 0.7:
        return copy.deepcopy(rng.choice(WEIRD))
    if r < 0.8:
        return rng.uniform(-1e3, 1e3)
    if r < 0.85 and depth < 3:
        return [junk(rng, depth + 1) for _ in range(rng.randint(0, 5))]
    if r < 0.9 and depth < 3:
        return {rng.choice(KEYS): junk(rng, depth + 1) for _ in range(rng.randint(0, 4))}
    if r < 0.93:
        return [
            [rng.uniform(-600, 600), rng.uniform(-600, 600)] for _ in range(rng.randint(2, 600))
        ]
    if r < 0.96:
        return "z" * rng.choice([1, 100, 3000])
    return rng.randint(-(10**6), 10**6)


def paths(doc, prefix=()):
    """Every path into a document: tables' keys and arrays' indices."""
    yield prefix
    if isinstance(doc, dict):
        for k, v in doc.items():
            yield from paths(v, (*prefix, k))
    elif isinstance(doc, list):
        for i, v in enumerate(doc[:8]):
            yield from paths(v, (*prefix, i))


def plausible(rng: random.Random, key) -> object:
    """A value of the right type at the edge of (or inside) its field's range."""
    spec = next((f for k, f in FIELDS.items() if k.split(".")[-1] == key), None)
    if spec is None or spec.widget in ("text", "checkbox") or spec.choices:
        return junk(rng)
    if spec.widget == "points":
        n = rng.choice([2, 3, 4, 50, 500])
        pts = [[rng.uniform(-50, 50), rng.uniform(-50, 50)] for _ in range(n)]
        if rng.random() < 0.3:  # doubled, collinear or nearly coincident points
            pts[1] = rng.choice(
                [list(pts[0]), [pts[0][0] + 2e-3, pts[0][1]], [2 * pts[0][0], 2 * pts[0][1]]]
            )
        return pts
    return rng.choice(
        [
            spec.low,
            spec.high,
            0.0,
            rng.uniform(spec.low, spec.high),
            rng.uniform(spec.low, spec.low + 1e-3 * (spec.high - spec.low)),
        ]
    )


def mutate(rng: random.Random, doc: dict) -> dict:
    doc = copy.deepcopy(doc)
    gentle = rng.random() < 0.6  # values of the right type at the edges of their ranges
    for _ in range(rng.randint(1, 4)):
        where = rng.choice(list(paths(doc))[1:] or [()])
        node = doc
        for key in where[:-1]:
            node = node[key]
        if not where:
            continue
        if gentle:
            if isinstance(where[-1], str) and not isinstance(node[where[-1]], dict | list):
                node[where[-1]] = plausible(rng, where[-1])
            elif where[-1] in ("waypoints",):
                node[where[-1]] = plausible(rng, "waypoints")
        elif rng.random() < 0.15 and isinstance(node, dict):
            node[rng.choice(KEYS)] = junk(rng)  # a key that may not belong there
        else:
            node[where[-1]] = junk(rng)
    if rng.random() < 0.1:  # strings that try HTML in every string field
        for where in list(paths(doc))[1:]:
            node = doc
            for key in where[:-1]:
                node = node[key]
            if isinstance(node[where[-1]], str) and where[-1] != "kind":
                node[where[-1]] = rng.choice(HTML)
    if rng.random() < 0.05:  # a denormal at every number
        denormal = rng.choice([5e-324, -5e-324, 1e-310])
        for where in list(paths(doc))[1:]:
            node = doc
            for key in where[:-1]:
                node = node[key]
            v = node[where[-1]]
            if isinstance(v, float) or (isinstance(v, int) and not isinstance(v, bool)):
                node[where[-1]] = denormal
    r = rng.random()
    if r < 0.03:  # the fleet at its cap
        doc["others"] = [
            {"x": rng.uniform(-30, 30), "y": rng.uniform(-30, 30), "x_f": 0.0, "y_f": 0.0}
            for _ in range(rng.choice([50, 51]))
        ]
    elif r < 0.05:  # sizes at and past the caps
        doc["surface"] = [
            {
                "kind": "barrier",
                "x_o": rng.uniform(-50, 50),
                "y_o": rng.uniform(-50, 50),
                "radius": 0.5,
            }
            for _ in range(rng.choice([150, 201, 5001]))
        ]
    elif r < 0.08:
        wp = [[rng.uniform(-50, 50), rng.uniform(-50, 50)] for _ in range(500)]
        doc["surface"] = [{"kind": "curve", "waypoints": wp} for _ in range(rng.choice([3, 5]))]
    elif r < 0.1 and isinstance(doc.get("surface", []), list):  # a keep-out disk around the start
        doc.setdefault("surface", []).append(
            {"kind": "barrier", "x_o": 0.0, "y_o": 0.0, "radius": 50.0}
        )
    return doc


def shown_markdown(viewer) -> list[str]:
    """The Markdown and HTML the viewer and its panels show now."""
    kinds = (viser.GuiMarkdownHandle, viser.GuiHtmlHandle)
    owners = [viewer, *(v for v in vars(viewer).values() if hasattr(v, "__dict__"))]
    return [
        h.content
        for owner in owners
        for h in vars(owner).values()
        if isinstance(h, kinds) and isinstance(h.content, str)
    ]


def seeds() -> list[dict]:
    """Valid documents of every strategy, term and vehicle kind to mutate."""
    docs = [to_dict(s) for s in BUILTINS.values()]
    docs += [to_dict(s.with_vehicle_kind("robot")) for s in BUILTINS.values()]
    return docs


_app = None


def worker_init() -> None:
    global _app
    resource.setrlimit(resource.RLIMIT_AS, (MEMORY_BYTES, MEMORY_BYTES))
    server, state, viewer = build(BUILTINS["line"], port=0, resolution=32)
    _app = (server, state, viewer)


class Hang(Exception):
    """The budget of one document ran out (raised by SIGALRM where the work was)."""


def on_alarm(signum, frame):
    raise Hang


def run_one(args) -> tuple[str, str]:
    """(outcome, detail) for one document: refused, ran, traceback, memory, hang."""
    signal.signal(signal.SIGALRM, on_alarm)
    signal.alarm(int(BUDGET_S))
    try:
        return _run_one(args)
    except Hang:
        tb = traceback.format_exc().strip().splitlines()
        where = [x.strip() for x in tb if x.strip().startswith("File")][-3:]
        return "hang", f"document {args[0]} in " + " < ".join(reversed(where))[:400]
    finally:
        signal.alarm(0)


STUDY = {
    "scenario": "park",
    "vary": ["K_star=2:8:3", "a=1,2"],
    "starts": 20,
    "grid": 0,
    "seed": 0,
    "t_end": 5.0,
    "tol": 0.05,
}
"""A valid study file's [study] table, to mutate."""


def toml_value(v) -> str:
    """``v`` as TOML (what tomllib cannot read is written anyway: the reader must refuse it)."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return (
            "nan" if v != v else ("inf" if v > 0 else "-inf") if abs(v) == float("inf") else repr(v)
        )
    if isinstance(v, int):
        return str(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return (
            "{" + ", ".join(f"{json.dumps(str(k))} = {toml_value(x)}" for k, x in v.items()) + "}"
        )
    return json.dumps(str(v))


def study_one(rng: random.Random) -> tuple[str, str]:
    """A mutated study file through what ``study`` reads before it runs anything."""
    table = copy.deepcopy(STUDY)
    for _ in range(rng.randint(1, 3)):
        key = rng.choice([*table, "zzz"])
        r = rng.random()
        if key == "vary" and r < 0.5:
            table["vary"] = [
                rng.choice(["K_star", "a", "x", "", "theta_f"])
                + "="
                + rng.choice(
                    ["1:2:3", "1,2", "nan", "1:2:0", "1:2:100000", "a,b", "", "1e400", "<b>1</b>"]
                )
                for _ in range(rng.randint(0, 4))
            ]
        elif r < 0.7:
            table[key] = junk(rng)
        else:
            table[key] = plausible(rng, key)
    text = "[study]\n" + "".join(f"{k} = {toml_value(v)}\n" for k, v in table.items())
    if rng.random() < 0.05:
        text = "[study]\nvary = " + "[" * 1000 + "]" * 1000 + "\n"
    with tempfile.NamedTemporaryFile("w", suffix=".toml", delete=False) as fh:
        fh.write(text)
    ns = argparse.Namespace(
        scenario=fh.name, vary=None, starts=None, grid=None, seed=None, t_end=None, tol=None
    )
    try:
        make_study(ns)
    except UsageError as exc:
        msg = str(exc)
        return (
            ("refused", "") if "\n" not in msg and len(msg) < 400 else ("long message", msg[:200])
        )
    finally:
        Path(fh.name).unlink()
    return "ran", ""


def _run_one(args) -> tuple[str, str]:
    k, seed = args
    rng = random.Random(seed * 1_000_003 + k)
    if rng.random() < 0.1:  # a study file
        try:
            return study_one(rng)
        except Exception:
            tb = traceback.format_exc().strip().splitlines()
            return "traceback", f"study file: {tb[-1][:160]}"
    base = rng.choice(seeds())
    doc = mutate(rng, base) if rng.random() < 0.97 else base
    _, state, viewer = _app
    try:
        try:
            s = from_dict(doc)
            if rng.random() < 0.3:
                s = loads(dumps(s))  # and back through TOML text
        except ScenarioError as exc:
            msg = str(exc)
            if "\n" in msg or len(msg) > 400:
                return "long message", msg[:200]
            return "refused", ""
        try:
            state.load(s)
        except ValueError as exc:
            return ("refused", "") if "\n" not in str(exc) else ("long message", str(exc)[:200])
        state.set_playing(True)
        for _ in range(20):
            state.advance(1 / 50)
            viewer.render()
        shown = shown_markdown(viewer)
        raw = next((c for c in shown if RAW_HTML.search(c)), None)
        if raw is not None:
            return "raw html", RAW_HTML.search(raw).group(0) + " in " + raw[:120]
        t_end = min(1.0, s.duration)
        try:
            simulate(s.vehicle, s.strategy_object(), s.initial_state(), t_end, 0.01)
        except BlowUpError as exc:
            if "integrator failed" in exc.reason:
                try:
                    simulate_fixed(s.vehicle, s.strategy_object(), s.initial_state(), t_end, 0.01)
                except BlowUpError:
                    pass
        return "ran", ""
    except MemoryError:
        return "memory", ""
    except Hang:
        raise
    except Exception:
        tb = traceback.format_exc()
        last = [line for line in tb.strip().splitlines() if line.strip()]
        where = next((x for x in reversed(last) if x.strip().startswith("File")), "")
        return "traceback", f"{last[-1][:160]} @ {where.strip()[:160]}"


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--docs", type=int, default=20000)
    p.add_argument("--jobs", type=int, default=2)
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args()
    counts: Counter = Counter()
    distinct: Counter = Counter()
    t0 = time.time()
    ctx = multiprocessing.get_context("spawn")
    todo = list(range(args.docs))
    while todo:
        pool = ctx.Pool(args.jobs, initializer=worker_init, maxtasksperchild=2000)
        pending = [(k, pool.apply_async(run_one, ((k, args.seed),))) for k in todo[:2000]]
        todo = todo[2000:]
        hung = False
        for k, res in pending:
            try:
                outcome, detail = res.get(timeout=2 * BUDGET_S if not hung else 0.1)
            except multiprocessing.TimeoutError:
                outcome, detail = ("hang", f"document {k}") if not hung else ("requeued", "")
                if not hung:
                    hung = True
                else:
                    todo.append(k)
                    continue
            counts[outcome] += 1
            if detail:
                distinct[(outcome, detail)] += 1
        pool.terminate()
        pool.join()
        done = sum(v for key, v in counts.items() if key != "requeued")
        print(
            f"{done} documents, {time.time() - t0:.0f} s: "
            + ", ".join(f"{key} {v}" for key, v in sorted(counts.items())),
            flush=True,
        )
    print("\ndistinct findings:")
    for (outcome, detail), n in distinct.most_common(40):
        print(f"  {n:5d} {outcome}: {detail}")
    bad = sum(counts[k] for k in ("traceback", "hang", "memory", "long message", "raw html"))
    print(
        f"\n{args.docs} documents: refused {counts['refused']}, ran {counts['ran']}, "
        f"tracebacks {counts['traceback']}, hangs {counts['hang']}, memory {counts['memory']}, "
        f"long messages {counts['long message']}, raw html {counts['raw html']}"
    )
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
