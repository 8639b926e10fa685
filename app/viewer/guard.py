"""The guard between viser's websocket and the app: what a client may send is what a person's
browser sends, at the rate a person sends it.

viser applies every message a client sends as it comes. Here each client's input updates are
checked for type and range before viser casts them, and may name only the input's value; camera
reports must be finite; GUI updates, camera reports and clicks are each limited per client (a
token bucket: a rate a second, a burst at once), so one client cannot crowd out the others; an
upload is refused when it declares more than a scenario file may hold, when more bytes arrive than
it declared, or when a client has too many under way. A refusal is told to that client (at most
every 2 s per kind); a fault in a handler is logged and told. :mod:`app.server` installs it.
"""

from __future__ import annotations

import logging
import math
import time
from typing import Any

import viser
from viser._messages import (
    FileTransferPart,
    FileTransferStartUpload,
    GuiUpdateMessage,
    SceneNodeClickMessage,
    ScenePointerMessage,
    ViewerCameraMessage,
)

from app.scenario.toml import MAX_BYTES

log = logging.getLogger(__name__)

UPLOADS_AT_ONCE = 2
"""Uploads one client may have under way (each at most :data:`MAX_BYTES`)."""

RATES = {"input": (60.0, 120.0), "camera": (60.0, 120.0), "click": (20.0, 40.0)}
"""(a second, at once) of each kind of message a client may send: a browser's camera reports
come at most at its frame rate while the view is dragged; a person clicks a few times a second."""

CLICKS = (ScenePointerMessage, SceneNodeClickMessage)


MAX_TEXT_INPUT = 65536
"""Characters a text input may send (a path of 500 waypoints fits; a 40 MB name does not)."""


def wrong_type(current, value) -> str | None:
    """Why ``value`` cannot replace an input's ``current`` value (its type), or None."""
    if isinstance(current, bool):
        return None if isinstance(value, bool) else "must be true or false"
    if isinstance(current, int | float):
        ok = isinstance(value, int | float) and not isinstance(value, bool)
        return None if ok and abs(value) < float("inf") else "must be a finite number"
    if isinstance(current, str):
        if not isinstance(value, str):
            return "must be text"
        return None if len(value) <= MAX_TEXT_INPUT else f"at most {MAX_TEXT_INPUT} characters"
    if isinstance(current, tuple):
        if not isinstance(value, list | tuple) or len(value) != len(current):
            return f"must be {len(current)} values"
        return next(
            (why for c, v in zip(current, value, strict=True) if (why := wrong_type(c, v))), None
        )
    return "set by the page itself (a file picker's upload), never by an update"


async def passed(dispatch, client_id, message) -> None:
    """``dispatch(client_id, message)``; a message viser's handlers cannot read (its fields of
    the wrong types: a page never sends one) is dropped with one line in the log, not a task's
    traceback."""
    try:
        await dispatch(client_id, message)
    except Exception as exc:
        log.warning(
            "dropped a %s from client %s that viser could not read: %s: %s",
            type(message).__name__,
            client_id,
            type(exc).__name__,
            " ".join(str(exc).split())[:160],
        )


def outside(props, value) -> str | None:
    """Why ``value`` is not among a dropdown's options or within an input's own min and max."""
    options = getattr(props, "options", None)
    if options is not None and value not in options:
        return "not one of the choices"
    lo, hi = getattr(props, "min", None), getattr(props, "max", None)
    if isinstance(value, int | float) and not isinstance(value, bool):
        if (lo is not None and value < lo) or (hi is not None and value > hi):
            low, high = ("-inf" if lo is None else lo), ("inf" if hi is None else hi)
            return f"must be in [{low}, {high}]"
    return None


class Buckets:
    """A token bucket per (client, kind): ``admit`` is True while the client is within the kind's
    rate (:data:`RATES`), else False, and the client is told (at most every 2 s per kind)."""

    def __init__(self, tell, rates: dict[str, tuple[float, float]]):
        self.tell, self.rates = tell, rates
        self.tokens: dict[tuple[int, str], tuple[float, float]] = {}
        self.told: dict[tuple[int, str], float] = {}

    def admit(self, client_id: int, kind: str) -> bool:
        rate, burst = self.rates[kind]
        now = time.monotonic()
        key = (client_id, kind)
        tokens, last = self.tokens.get(key, (burst, now))
        tokens = min(burst, tokens + (now - last) * rate)
        if tokens < 1.0:
            self.tokens[key] = (tokens, now)
            what = {"input": "changes", "camera": "camera reports", "click": "clicks"}[kind]
            self.say(client_id, kind, f"too many {what} at once (over {rate:g} a second)")
            return False
        self.tokens[key] = (tokens - 1.0, now)
        return True

    def say(self, client_id: int, kind: str, body: str) -> None:
        """Tell the client ``body``, at most every 2 s for each kind."""
        now = time.monotonic()
        if now - self.told.get((client_id, kind), 0.0) > 2.0:
            self.told[(client_id, kind)] = now
            self.tell(client_id, body)

    def forget(self, client_id: int) -> None:
        for table in (self.tokens, self.told):
            for key in [k for k in table if k[0] == client_id]:
                del table[key]


def camera_refusal(m: ViewerCameraMessage) -> str | None:
    """Why a camera report is not one a browser sends (a number not finite, a field of viewing
    that is no angle, a negative canvas), or None. A canvas of 0 pixels passes: the app fits
    such a browser as a default one."""
    numbers = [*m.wxyz, *m.position, *m.look_at, *m.up_direction, m.fov, m.near, m.far]
    try:
        if not all(math.isfinite(float(v)) for v in numbers):
            return "a camera number that is not finite"
        if not 0.0 < m.fov < math.pi:
            return f"field of view {m.fov!r}: must be in (0, π)"
        if not (0 <= int(m.image_width) <= 1 << 16 and 0 <= int(m.image_height) <= 1 << 16):
            return f"canvas {m.image_width!r} x {m.image_height!r}: must be 0 to 65536 pixels"
    except (TypeError, ValueError, OverflowError):
        return "a camera field of the wrong type"
    return None


class UpdateGuard:
    """Installed on a viser server: every client's messages pass through it (see the module)."""

    def __init__(self, server: viser.ViserServer):
        self.server = server
        self.buckets = Buckets(self._tell, RATES)
        self.sent: dict[str, Any] = {}
        """The last value a client sent for each input (by uuid), as it came: viser runs an
        input's callbacks later, on a thread pool, and by then the render thread may have set
        the input again (the timeline follows t): the callback reads what was sent here."""
        self.refused: dict[str, int] = {}
        """How many messages of each kind were refused (for tests and the bench)."""
        gui = server.gui
        self._inputs = gui._gui_input_handle_from_uuid
        self._uploads = gui._current_file_upload_states
        ws = server._websock_server
        self._handle = self._swap(GuiUpdateMessage, self.checked)
        self._upload = self._swap(FileTransferStartUpload, self.upload)
        self._part = self._swap(FileTransferPart, self.part)
        # clicks reach the server's handlers, camera reports the connection's: both are gated
        # where viser hands a message to them
        self._server_dispatch = ws._handle_incoming_message
        setattr(ws, "_handle_incoming_message", self._server_gate)  # noqa: B010 (a method)
        ws.on_client_connect(self._gate_connection)
        server.on_client_disconnect(lambda client: self.buckets.forget(client.client_id))

    def _swap(self, cls, mine) -> Any:
        """Put ``mine`` in the place of viser's one handler of ``cls``; returns viser's."""
        ws = self.server._websock_server
        (theirs,) = ws._incoming_handlers[cls]
        ws.unregister_handler(cls, theirs)
        ws.register_handler(cls, mine)
        return theirs

    def _refuse(self, kind: str) -> None:
        self.refused[kind] = self.refused.get(kind, 0) + 1

    async def _server_gate(self, client_id, message) -> None:
        if isinstance(message, CLICKS) and not self.buckets.admit(client_id, "click"):
            self._refuse("click")
            return
        await passed(self._server_dispatch, client_id, message)

    def _gate_connection(self, connection) -> None:
        dispatch = connection._handle_incoming_message

        async def gate(client_id, message) -> None:
            if isinstance(message, ViewerCameraMessage):
                if not self.buckets.admit(client_id, "camera"):
                    self._refuse("camera")
                    return
                why = camera_refusal(message)
                if why is not None:
                    self._refuse("camera")
                    self.buckets.say(client_id, "camera report", f"camera report refused: {why}")
                    return
            await passed(dispatch, client_id, message)

        setattr(connection, "_handle_incoming_message", gate)  # noqa: B010 (a method)

    def client_value(self, handle) -> object | None:
        """What a client last sent for ``handle`` (cast as viser casts it), or None."""
        if handle._impl.uuid not in self.sent:
            return None
        value, current = self.sent[handle._impl.uuid], handle._impl.value
        if isinstance(current, tuple):
            kinds = [type(c) for c in current] or [float]
            return tuple(kinds[min(i, len(kinds) - 1)](v) for i, v in enumerate(value))
        return type(current)(value)

    def _tell(self, client_id: int, body: str) -> None:
        client = self.server.get_clients().get(client_id)
        if client is not None:
            client.add_notification("Not applied", body[:300], auto_close_seconds=6.0, color="red")

    def _restore(self, handle) -> None:
        """Send the input's own value to every client: the sender's input shows the refused one."""
        update = GuiUpdateMessage(handle._impl.uuid, {"value": handle._impl.value})
        self.server.gui._websock_interface.queue_message(update)

    def upload(self, client_id, message: FileTransferStartUpload) -> None:
        """An upload larger than a scenario file may be, or beyond :data:`UPLOADS_AT_ONCE` of
        one client, is refused before any of it arrives (its parts are then dropped)."""
        name = str(message.filename)[:80]
        if not 0 <= message.size_bytes <= MAX_BYTES:
            self._refuse("upload")
            self._tell(
                client_id,
                f"{name}: {message.size_bytes} bytes; at most {MAX_BYTES // 1_000_000} MB",
            )
            return
        mine = sum(1 for s in list(self._uploads.values()) if s["client_id"] == client_id)
        if mine >= UPLOADS_AT_ONCE:
            self._refuse("upload")
            self._tell(client_id, f"{name}: {mine} uploads under way; wait for them to end")
            return
        self._upload(client_id, message)

    def part(self, client_id, message: FileTransferPart) -> None:
        """A part of an upload counts by the bytes that arrive: the upload is dropped when they
        pass what it declared (viser held every part until the count of parts was reached), and
        a part of another client's upload is dropped."""
        state = self._uploads.get(message.transfer_uuid)
        if state is None or state["client_id"] != client_id:
            return
        with state["lock"]:
            over = state["transferred_bytes"] + len(message.content) > state["total_bytes"]
        if over:
            self._refuse("upload")
            self._uploads.pop(message.transfer_uuid, None)
            self._tell(
                client_id,
                f"{str(state['filename'])[:80]}: more bytes than the {state['total_bytes']} it "
                "declared; dropped",
            )
            return
        self._part(client_id, message)

    async def checked(self, client_id, message: GuiUpdateMessage) -> None:
        """An input's update passes only as a person's browser sends it: ``{"value": v}`` on an
        input of this app, of the input's type and within its range. Anything else (another
        property, such as ``props`` or ``update_cb``, which viser would set on the handle for
        every client) is refused and told."""
        if not self.buckets.admit(client_id, "input"):
            self._refuse("input")
            return
        handle = self._inputs.get(message.uuid)
        updates = message.updates
        if handle is None:
            return  # an input that is gone (or never was): nothing to change
        if not isinstance(updates, dict) or list(updates) != ["value"]:
            self._refuse("input")
            names = ", ".join(repr(str(k)[:30]) for k in list(updates)[:3]) if updates else "none"
            self._tell(client_id, f"{handle.label}: only its value can be changed (sent {names})")
            return
        value = updates["value"]
        why = wrong_type(handle._impl.value, value) or outside(handle._impl.props, value)
        if why is not None:
            self._refuse("input")
            self._tell(client_id, f"{handle.label} = {str(value)[:60]!r}: {why}")
            self._restore(handle)
            return
        self.sent[message.uuid] = value
        try:
            await self._handle(client_id, message)
        except Exception as exc:
            log.exception("a GUI update failed")
            self._tell(client_id, f"internal error: {type(exc).__name__}: {exc}")
