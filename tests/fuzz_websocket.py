"""A long randomized fuzz of the app's websocket (run by hand, not by pytest).

    python tests/fuzz_websocket.py [--messages 20000] [--seed 0]

One real app (the demo) and two raw websocket clients. Client A sends every message class viser
defines (121 in viser 1.1.1: what a browser sends and what only a server sends), each with one
field mutated (junk of every type, NaN and the float limits, huge strings and arrays, a field
dropped or added, another client's ids), GUI updates aimed at the app's real inputs, camera
reports, clicks and uploads; it reconnects every 400 messages (fresh rate limits, fresh ids).
Client B only reads, as a browser watching the lecture does. It prints its counts: messages
sent, refused by the guard, tracebacks (logged with one, or a thread's), faults that paused the
run for everyone, and stalls (5 s in which B was sent nothing), with B's message rate beside
its rate with no fuzz. What it finds becomes a case in tests/test_websocket_input.py.
"""

from __future__ import annotations

import argparse
import bisect
import dataclasses
import logging
import random
import sys
import threading
import time
import uuid
from collections import Counter
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import msgspec.msgpack
import viser
import websockets.exceptions
import websockets.sync.client
from viser import _messages

from app.live.state import AppState
from app.scenario.builtins import BUILTINS
from app.server import start
from tests.conftest import gui_inputs
from tests.test_websocket_input import CAMERA

JUNK = [
    None,
    True,
    0,
    -1,
    2**63,
    -(2**63),
    10**30,
    1e308,
    float("nan"),
    float("inf"),
    -float("inf"),
    5e-324,
    "",
    "x",
    "<script>document.title='XSS'</script>",
    "x" * 100_000,
    b"",
    b"\x00" * 1000,
    [],
    [1.0, 2.0],
    [float("nan")] * 3,
    list(range(10_000)),
    {},
    {"value": 1},
    {"a": {"b": {"c": [1, 2, 3]}}},
]
STALL_S = 5.0


def classes() -> list[type]:
    """Every message class viser defines (dataclasses under ``Message``)."""
    out, todo = set(), [_messages.Message]
    while todo:
        for sub in todo.pop().__subclasses__():
            todo.append(sub)
            if dataclasses.is_dataclass(sub):
                out.add(sub)
    return sorted(out, key=lambda c: c.__name__)


def plausible(annotation: str, rng: random.Random, ids: list[str]):
    """A value of about the right shape for a field annotated ``annotation``."""
    a = annotation.replace("typing.", "")
    if "bool" in a and "Tuple" not in a and "tuple" not in a:
        return rng.random() < 0.5
    if a in ("str", "Optional[str]") or "Literal" in a:
        return rng.choice(ids) if ids and rng.random() < 0.5 else "x"
    if a.startswith("Tuple[float") or a.startswith("tuple[float"):
        return [rng.uniform(-10, 10) for _ in range(a.count("float") or 3)]
    if "float" in a:
        return rng.uniform(-10, 10)
    if "int" in a:
        return rng.randint(0, 10)
    if "bytes" in a:
        return b"\x00" * rng.randint(0, 64)
    if "Props" in a or "Dict" in a or "dict" in a:
        return {}
    return None


def message(cls: type, rng: random.Random, ids: list[str]) -> dict:
    """An instance of ``cls`` as a client would encode it, one field mutated (or dropped, or
    one added)."""
    doc = {"type": cls.__name__}
    names = [f.name for f in dataclasses.fields(cls)]
    for f in dataclasses.fields(cls):
        doc[f.name] = plausible(str(f.type), rng, ids)
    r = rng.random()
    if names and r < 0.8:
        doc[rng.choice(names)] = rng.choice(JUNK)
    elif names and r < 0.9:
        del doc[rng.choice(names)]
    else:
        doc[rng.choice(["props", "value", "zzz", "updates"])] = rng.choice(JUNK)
    return doc


def gui_update(rng: random.Random, inputs: list, ids: list[str]) -> dict:
    """A GuiUpdateMessage for one of the app's real inputs: a wrong value, another name, or a
    plausible one."""
    h = rng.choice(inputs)
    key = rng.choice(["value"] * 6 + ["props", "update_cb", "label", "visible", "zzz"])
    value = rng.choice([*JUNK, h.value, h.value])
    return {"type": "GuiUpdateMessage", "uuid": h._impl.uuid, "updates": {key: value}}


def camera(rng: random.Random) -> dict:
    doc = dict(CAMERA)
    if rng.random() < 0.7:
        doc[rng.choice(list(doc)[1:])] = rng.choice(JUNK)
    return doc


def click(rng: random.Random) -> dict:
    doc = {
        "type": "ScenePointerMessage",
        "event_type": "click",
        "ray_origin": [rng.uniform(-20, 20), rng.uniform(-20, 20), 40.0],
        "ray_direction": [0.0, 0.0, -1.0],
        "screen_pos": [[0.5, 0.5]],
    }
    if rng.random() < 0.6:
        doc[rng.choice(list(doc)[1:])] = rng.choice(JUNK)
    return doc


def upload(rng: random.Random) -> list[dict]:
    """An upload's start and parts, declared and sent sizes at odds."""
    tid = str(uuid.uuid4())
    n = rng.choice([1, 2, 1000, 10**6])
    start = {
        "type": "FileTransferStart",
        "source_component_uuid": rng.choice(["x", tid]),
        "transfer_uuid": tid,
        "filename": rng.choice(["a.toml", "../../x.toml", "<b>.toml", "x" * 300]),
        "mime_type": "text/plain",
        "part_count": n,
        "size_bytes": rng.choice([10, 10**9, -1]),
    }
    parts = [
        {
            "type": "FileTransferPart",
            "source_component_uuid": start["source_component_uuid"],
            "transfer_uuid": rng.choice([tid, str(uuid.uuid4())]),
            "part_index": rng.choice([0, 1, n, -1]),
            "content": b"x" * rng.choice([0, 10, 2**20]),
        }
        for _ in range(rng.randint(0, 3))
    ]
    return [start, *parts]


class Reader:
    """Client B: connects like a browser (its camera reports in) and counts what it is sent."""

    def __init__(self, port: int):
        self.ws = websockets.sync.client.connect(
            f"ws://127.0.0.1:{port}", subprotocols=[f"viser-v{viser.__version__}"], max_size=None
        )
        self.times: list[float] = []
        self.ws.send(msgspec.msgpack.encode(CAMERA))
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self) -> None:
        try:
            for _ in self.ws:
                self.times.append(time.monotonic())
        except websockets.exceptions.ConnectionClosed:
            pass

    def rate(self, since: float) -> float:
        """Messages a second sent to B since ``since`` (every one: its times are in order)."""
        n = len(self.times) - bisect.bisect_left(self.times, since)
        return n / max(1e-9, time.monotonic() - since)


class Tracebacks(logging.Handler):
    def __init__(self) -> None:
        super().__init__(logging.WARNING)
        self.found: Counter = Counter()

    def emit(self, record: logging.LogRecord) -> None:
        if record.name.startswith("websockets.client"):
            return  # the fuzzing client's own side of a connection the server closed
        if record.exc_info or "Traceback" in record.getMessage():
            last = ""
            if record.exc_info and record.exc_info[1] is not None:
                e = record.exc_info[1]
                last = f" [{type(e).__name__}: {str(e)[:120]}]"
            self.found[f"{record.name}: {record.getMessage()[:100]}{last}"] += 1


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--messages", type=int, default=20000)
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args()
    rng = random.Random(args.seed)
    logs = Tracebacks()
    logging.getLogger().addHandler(logs)
    thread_errors: Counter = Counter()
    threading.excepthook = lambda a: thread_errors.update(
        [f"{a.exc_type.__name__}: {a.exc_value}"[:160]]
    )
    faults: list[str] = []
    real_fault = AppState.fault

    def fault(self, message: str) -> None:
        faults.append(message[:160])
        real_fault(self, message)

    AppState.fault = fault  # type: ignore[method-assign]
    app = start(BUILTINS["demo"], port=0, resolution=64, wait_for_browser=False)
    st = app.state
    counts: Counter = Counter()
    try:
        b = Reader(app.port)
        time.sleep(3.0)
        t0 = time.monotonic()
        time.sleep(5.0)
        quiet_rate = b.rate(t0)
        kinds = classes()
        t_start = time.monotonic()
        a = None
        sent = 0
        stalls = 0
        last_check = time.monotonic()
        while sent < args.messages:
            if sent % 400 == 0:
                if a is not None:
                    a.close()
                a = websockets.sync.client.connect(
                    f"ws://127.0.0.1:{app.port}",
                    subprotocols=[f"viser-v{viser.__version__}"],
                    max_size=None,
                )
                a.send(msgspec.msgpack.encode(CAMERA))
                st.load(BUILTINS["demo"])  # each round from the demo, playing
                st.set_playing(True)
            inputs = [h for h in gui_inputs(app.server) if not h._impl.removed]
            ids = [h._impl.uuid for h in inputs] + [str(uuid.uuid4())]
            r = rng.random()
            if r < 0.35:
                docs = [message(rng.choice(kinds), rng, ids)]
                kind = docs[0]["type"]
            elif r < 0.65:
                docs, kind = [gui_update(rng, inputs, ids)], "GuiUpdateMessage (an input)"
            elif r < 0.8:
                docs, kind = [camera(rng)], "ViewerCameraMessage"
            elif r < 0.93:
                docs, kind = [click(rng)], "ScenePointerMessage"
            else:
                docs, kind = upload(rng), "FileTransfer"
            for doc in docs:
                try:
                    raw = msgspec.msgpack.encode(doc)
                except (TypeError, OverflowError, msgspec.EncodeError):
                    raw = msgspec.msgpack.encode({k: v for k, v in doc.items() if k == "type"})
                try:
                    a.send(raw)
                except websockets.exceptions.ConnectionClosed:
                    counts["closed by the server"] += 1
                    a = websockets.sync.client.connect(
                        f"ws://127.0.0.1:{app.port}",
                        subprotocols=[f"viser-v{viser.__version__}"],
                        max_size=None,
                    )
                sent += 1
            counts[kind] += 1
            now = time.monotonic()
            if now - last_check > STALL_S:
                if not [t for t in b.times[-5000:] if t > now - STALL_S]:
                    stalls += 1
                last_check = now
            if sent % 2000 < len(docs):
                print(
                    f"{sent} messages, {now - t_start:.0f} s: tracebacks "
                    f"{sum(logs.found.values()) + sum(thread_errors.values())}, faults "
                    f"{len(faults)}, stalls {stalls}, B {b.rate(now - 10):.0f} msgs/s",
                    flush=True,
                )
        time.sleep(2.0)
        fuzz_rate = b.rate(t_start)
        refused = dict(app.guard.refused) if hasattr(app, "guard") else {}
    finally:
        app.stop()
    print("\nsent by kind:")
    for k, n in counts.most_common():
        print(f"  {n:6d} {k}")
    print("\ndistinct tracebacks:")
    for k, n in (logs.found + thread_errors).most_common(30):
        print(f"  {n:5d} {k}")
    for f in sorted(set(faults))[:20]:
        print(f"  fault: {f}")
    tb = sum(logs.found.values()) + sum(thread_errors.values())
    print(
        f"\n{sent} messages from {len(kinds)} classes: tracebacks {tb}, faults {len(faults)}, "
        f"stalls {stalls}; refused by the guard {refused}; B was sent {fuzz_rate:.1f} msgs/s "
        f"(with no fuzz {quiet_rate:.1f})"
    )
    return 1 if tb or faults or stalls else 0


if __name__ == "__main__":
    sys.exit(main())
