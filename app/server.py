"""Start the live app: a viser server on loopback, the render loop, a clean stop on Ctrl-C.

viser has no authentication and checks no websocket ``Origin``, and browsers let any web page
open a websocket to 127.0.0.1 (websockets are not covered by CORS). So the server here refuses
a websocket handshake whose ``Origin`` is not the page's own (the ``Host`` it connected to), and,
on a loopback bind, one addressed to any name but a loopback one (DNS rebinding);
``allow_origins`` widens it. viser's share tunnel, which any client may ask for and which would
publish the app on a public URL, is switched off unless the user asks for it (``--share``).

The file is long because it holds, beside the server's start and stop, the origin and share
guards; the guard of what clients send (inputs, camera reports, clicks, uploads) is
:mod:`app.viewer.guard`.
"""

from __future__ import annotations

import base64
import contextlib
import errno
import gc
import hashlib
import html.parser
import http
import io
import ipaddress
import logging
import re
import signal
import socket
import sys
import threading
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from urllib.parse import urlsplit

import viser
import websockets.asyncio.server
from viser._messages import ShareUrlRequest

from app.live.autosave import Autosaver
from app.live.state import AppState
from app.scenario.model import Scenario
from app.viewer.baseline import BaselinePage, SceneTap
from app.viewer.guard import UpdateGuard
from app.viewer.panels.run import KEYS
from app.viewer.panels.study import CLICKS
from app.viewer.presenter import SCRIPT as PRESENTER
from app.viewer.viewer import Viewer
from dynamics import compiled

LOOPBACK_NAMES = {"localhost", "127.0.0.1", "::1"}
log = logging.getLogger(__name__)


def is_loopback(host: str) -> bool:
    """Whether ``host`` names this machine only (127.0.0.0/8, ::1, localhost, or a name or
    short form such as ``127.1`` that resolves to those alone)."""
    name = host.strip().strip("[]")
    if name in LOOPBACK_NAMES:
        return True
    try:
        return ipaddress.ip_address(name).is_loopback
    except ValueError:
        pass
    try:
        found = {str(info[4][0]) for info in socket.getaddrinfo(name, None)}
    except (OSError, UnicodeError):
        return False
    return bool(found) and all(ipaddress.ip_address(a.split("%")[0]).is_loopback for a in found)


def check_host(host: str) -> str:
    """``host`` as a socket binds it (``[::1]`` is ``::1``); ValueError unless it is an address
    or a name this machine can bind."""
    name = host.strip()
    if not name:
        raise ValueError(
            "--host '': an empty host binds every interface; say --host 0.0.0.0 to mean that"
        )
    if name.startswith("[") and name.endswith("]"):
        name = name[1:-1]
    if "%" in name:
        raise ValueError(f"--host {host!r}: an address with a scope (%) cannot be served; use ::1")
    try:
        address = ipaddress.ip_address(name)
    except ValueError:
        address = None
    if isinstance(address, ipaddress.IPv6Address) and address.ipv4_mapped is not None:
        raise ValueError(
            f"--host {host!r}: an IPv4-mapped address; say --host {address.ipv4_mapped}"
        )
    try:
        socket.getaddrinfo(name, None)
    except (OSError, UnicodeError):
        raise ValueError(f"--host {host!r}: not an address or a name of this machine") from None
    return name


def origin_refusal(headers, loopback: bool, allowed: Sequence[str] = ()) -> str | None:
    """Why a websocket handshake with these headers is refused, or None to accept it.

    No ``Origin``: not a browser (a script on this machine); accepted. Otherwise the origin must
    be the page's own (``http://`` + the ``Host`` it connected to) or one of ``allowed``; on a
    loopback bind the ``Host`` must be a loopback name too (a rebound DNS name is refused).
    """
    origins, hosts = headers.get_all("Origin"), headers.get_all("Host")
    if len(origins) > 1 or len(hosts) != 1:
        return "more than one Origin, or not one Host"
    if not origins or origins[0] in allowed:
        return None
    origin, host = origins[0], hosts[0]
    if origin.rstrip("/") not in (f"http://{host}", f"https://{host}"):
        return f"origin {origin[:100]!r} is not this app's ({host[:100]})"
    name = urlsplit(f"http://{host}").hostname or ""
    if loopback and not is_loopback(name):
        return f"host {host[:100]!r} is not a loopback name"
    return None


def content_security_policy(page: str, handlers: Sequence[str]) -> str:
    """The Content-Security-Policy served with viser's page ``page`` (its HTML).

    Scripts: only the page's own inline loader (by its hash) and what it starts
    (``'strict-dynamic'``: the bundle it unpacks), WebAssembly (its zstd decoder), and the
    app's own inline handlers ``handlers`` (by their hashes, ``'unsafe-hashes'``: the keys,
    the heat map's clicks and presenter mode). So a ``<script>``, an ``onerror`` or an
    ``<iframe srcdoc>`` that reached the page by any other way (which
    :func:`app.text.plain` is there to stop) does not run, and no frame, plugin, form target
    or ``<base>`` is allowed. ``'unsafe-eval'`` is there because viser's bundle builds
    functions from strings (the Gaussian splats' sorter at start, its Plotly loader): without
    it the page logs an error at every start; it lets no text in, since eval needs a script
    running first. Styles stay open (the client's components set them inline); images may be
    data: and blob: URLs (colour bars, the heat map).
    """
    scripts = re.findall(r"<script\b[^>]*>(.*?)</script>", page, flags=re.DOTALL)
    hashes = " ".join(f"'sha256-{_sha256(code)}'" for code in [*scripts, *handlers])
    return "; ".join(
        (
            "default-src 'self'",
            "script-src 'strict-dynamic' 'unsafe-eval' 'wasm-unsafe-eval' 'unsafe-hashes' "
            + hashes,
            "style-src 'self' 'unsafe-inline'",
            "img-src 'self' data: blob:",
            "font-src 'self' data:",
            "connect-src 'self' ws: wss: data: blob:",
            "worker-src 'self' blob: data:",
            "frame-src 'none'",
            "object-src 'none'",
            "base-uri 'none'",
            "form-action 'none'",
        )
    )


def _sha256(code: str) -> str:
    return base64.b64encode(hashlib.sha256(code.encode()).digest()).decode()


def inline_handlers(*fragments: str) -> list[str]:
    """The JavaScript of every ``on...`` attribute in the HTML ``fragments`` (decoded, as the
    browser hashes it)."""
    found: list[str] = []

    class Collect(html.parser.HTMLParser):
        def handle_starttag(self, tag, attrs):
            found.extend(v for k, v in attrs if k.startswith("on") and v)

    for fragment in fragments:
        Collect().feed(fragment)
    return found


def viser_page() -> str:
    """The HTML of viser's client page, as its HTTP server serves it."""
    return (Path(viser.__file__).parent / "client" / "build" / "index.html").read_text()


class OneLineFaults(logging.Filter):
    """A client's connection that ends on a frame viser cannot read (malformed msgpack, an
    unknown message type, a field missing) is logged in one line, not with a traceback: the
    other clients are served on, and one hostile client cannot fill the log."""

    def filter(self, record: logging.LogRecord) -> bool:
        if record.getMessage() == "connection handler failed" and record.exc_info:
            kind, exc = record.exc_info[0], record.exc_info[1]
            name = kind.__name__ if kind else "error"
            record.msg = f"a client's connection ended on a frame it sent: {name}: {exc}"[:300]
            record.args, record.exc_info, record.exc_text = (), None, None
        return True


ONE_LINE = OneLineFaults()


@contextlib.contextmanager
def origin_checked(
    refusal: Callable[[object], str | None], policy: str | None = None
) -> Iterator[None]:
    """Within: every websocket server viser starts refuses a handshake that ``refusal`` names,
    and serves its HTML with the Content-Security-Policy ``policy``.

    viser offers no hook for the handshake, so this wraps the ``process_request`` it passes to
    ``websockets`` while a server is being started (viser starts it, and waits, in its
    constructor).
    """
    original = websockets.asyncio.server.serve

    def serve(*args, process_request=None, **kwargs):
        def guarded(connection, request):
            if request.headers.get("Upgrade", "").lower() == "websocket":
                why = refusal(request.headers)
                if why is not None:
                    log.warning("refused a websocket: %s", why)
                    return connection.respond(http.HTTPStatus.FORBIDDEN, f"refused: {why}\n")
            response = process_request(connection, request) if process_request else None
            if (
                policy
                and response is not None
                and "html" in response.headers.get("Content-Type", "")
            ):
                response.headers["Content-Security-Policy"] = policy
            return response

        return original(*args, process_request=guarded, **kwargs)

    websockets.asyncio.server.serve = serve  # type: ignore[misc,assignment]
    try:
        yield
    finally:
        websockets.asyncio.server.serve = original  # type: ignore[misc]


def disable_share(server: viser.ViserServer) -> None:
    """Take away viser's handler of share requests: no client can publish the app.

    viser registers it on its websocket server and offers no switch (1.1.1), so the handler is
    removed from there.
    """
    handlers = server._websock_server._incoming_handlers
    if ShareUrlRequest in handlers:
        server._websock_server.unregister_handler(ShareUrlRequest)


NO_AUTH_WARNING = (
    "warning: binding {host}: anyone who can reach this port controls the app (viser has no "
    "authentication). To keep it private, bind 127.0.0.1 and use an SSH tunnel: "
    "ssh -L {port}:127.0.0.1:{port} this-host"
)


SHARE_WARNING = (
    "warning: --share: the Share button can publish this app on a public URL through viser's "
    "share server; anyone with the URL then controls it"
)


class PortInUse(RuntimeError):
    pass


def check_port_free(host: str, port: int) -> None:
    """Raise PortInUse when (host, port) cannot be bound (viser would silently move on)."""
    if port == 0:
        return
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    with socket.socket(family, socket.SOCK_STREAM) as sock:
        # as servers do: a port in TIME_WAIT from an earlier run is free, a listening one is not
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            sock.bind((host, port))
        except OSError as exc:
            if exc.errno in (errno.EADDRINUSE, errno.EACCES):
                raise PortInUse(
                    f"port {port} on {host} is in use; choose another with --port "
                    f"(or --port 0 for any free port)"
                ) from None
            raise


def baseline_page(n: int) -> BaselinePage:
    """The click benchmark's minimal page (one n × n mesh a click raises), on a free port."""
    return BaselinePage(n)


def scene_tap(server: viser.ViserServer) -> SceneTap:
    """Counts of what ``server`` sends to the scene from now on (for the benchmarks)."""
    return SceneTap(server)


@dataclass
class App:
    """A running app: the viser server, the state, the viewer and its loop thread."""

    server: viser.ViserServer
    state: AppState
    viewer: Viewer
    thread: threading.Thread
    stop_event: threading.Event
    autosave_thread: threading.Thread | None = None

    @property
    def port(self) -> int:
        return self.server.get_port()

    def stop(self) -> None:
        self.state.cancel_basins()  # a basin map being computed in its own process
        self.state.live_basins.stop()  # the live map's worker
        self.state.study.cancel()  # and a gain study
        self.stop_event.set()
        self.thread.join(timeout=5)
        if self.autosave_thread is not None:
            self.autosave_thread.join(timeout=5)
        self.server.stop()


FPS = 50.0
"""The animation's target frame rate: a 20 ms period leaves room under 30 Hz for the moments
the machine is busy (measured with 10 browsers on the same 2 cores; README)."""


def build(
    scenario: Scenario,
    host: str = "127.0.0.1",
    port: int = 8080,
    *,
    resolution: int = 128,
    save_dir=None,
    allow_origins: Sequence[str] = (),
    share: bool = False,
    wait_for_browser: bool = True,
    paused: bool = False,
    quiet: bool = False,
):
    """The viser server, the state and the viewer, with no loop running yet.

    With ``wait_for_browser`` the run holds at t = 0 until the first browser connects; with
    ``paused`` it holds there until Play is pressed; ``quiet`` keeps viser's URL banner off
    the terminal (an off-screen recording has no URL to visit).
    """
    host = check_host(host)
    check_port_free(host, port)
    loopback = is_loopback(host)
    allowed = tuple(o.rstrip("/") for o in allow_origins)
    logging.getLogger("websockets.server").addFilter(ONE_LINE)  # (once: the same filter)
    policy = content_security_policy(viser_page(), inline_handlers(KEYS, CLICKS, PRESENTER))
    with origin_checked(lambda headers: origin_refusal(headers, loopback, allowed), policy):
        with contextlib.redirect_stdout(io.StringIO()) if quiet else contextlib.nullcontext():
            server = viser.ViserServer(host=host, port=port, verbose=False)
    if not share:
        disable_share(server)
    guard = UpdateGuard(server)
    compiled.prepare(background=True)  # serves at once; steps compiled once they are ready
    state = AppState(scenario, resolution=resolution)
    if paused:
        state.hold_paused()
    elif wait_for_browser:
        state.wait_for_viewer()
    viewer = Viewer(server, state, save_dir=save_dir, share=share, sent=guard.client_value)
    # what is built so far lives as long as the app: keep the cyclic collector off it, so that
    # its full passes (which would walk all of it) do not pause the animation
    gc.freeze()
    return server, state, viewer


def start(
    scenario: Scenario,
    host: str = "127.0.0.1",
    port: int = 8080,
    *,
    fps: float = FPS,
    resolution: int = 128,
    save_dir=None,
    autosave: Path | None = None,
    allow_origins: Sequence[str] = (),
    share: bool = False,
    wait_for_browser: bool = True,
    paused: bool = False,
) -> App:
    """Start the server and the render loop in a thread; return the running :class:`App`."""
    server, state, viewer = build(
        scenario,
        host,
        port,
        resolution=resolution,
        save_dir=save_dir,
        allow_origins=allow_origins,
        share=share,
        wait_for_browser=wait_for_browser,
        paused=paused,
    )
    stop_event = threading.Event()
    thread = threading.Thread(
        target=viewer.run, args=(stop_event, fps), name="sim-loop", daemon=True
    )
    thread.start()
    saver_thread = None
    if autosave is not None:
        saver = Autosaver(state, autosave)
        saver_thread = threading.Thread(
            target=saver.run, args=(stop_event,), name="autosave", daemon=True
        )
        saver_thread.start()
    return App(server, state, viewer, thread, stop_event, saver_thread)


def serve(
    scenario: Scenario,
    host: str,
    port: int,
    autosave: Path | None = None,
    *,
    allow_origins: Sequence[str] = (),
    share: bool = False,
    paused: bool = False,
) -> int:
    """Run until Ctrl-C (or SIGTERM). Returns the exit status."""
    try:
        host = check_host(host)
    except ValueError as exc:
        print(f"virtual-surfaces: error: {exc}", file=sys.stderr)
        return 2
    if not is_loopback(host):
        print(NO_AUTH_WARNING.format(host=host, port=port or 8080), file=sys.stderr)
    if share:
        print(SHARE_WARNING, file=sys.stderr)
    try:
        app = start(
            scenario,
            host,
            port,
            autosave=autosave,
            allow_origins=allow_origins,
            share=share,
            paused=paused,
        )
    except PortInUse as exc:
        print(f"virtual-surfaces: error: {exc}", file=sys.stderr)
        return 1
    real = app.port
    shown = f"[{host}]" if ":" in host else host
    print(
        f"virtual-surfaces: serving '{scenario.name}' at http://{shown}:{real}  (Ctrl-C to stop)",
        flush=True,
    )
    if port not in (0, real):
        print(f"note: port {port} was taken at the last moment; using {real}", flush=True)

    def on_term(signum, frame):
        raise KeyboardInterrupt

    signal.signal(signal.SIGTERM, on_term)
    try:
        while app.thread.is_alive():
            app.thread.join(timeout=0.5)
    except KeyboardInterrupt:
        print("\nvirtual-surfaces: stopping", flush=True)
    finally:
        app.stop()
    return 0
