"""Start the live app: a viser server on loopback, the render loop, a clean stop on Ctrl-C."""

from __future__ import annotations

import errno
import gc
import signal
import socket
import sys
import threading
from dataclasses import dataclass
from pathlib import Path

import viser

from app.live.autosave import Autosaver
from app.live.state import AppState
from app.scenario.model import Scenario
from app.viewer.viewer import Viewer

LOOPBACK = {"127.0.0.1", "localhost", "::1"}

NO_AUTH_WARNING = (
    "warning: binding {host}: anyone who can reach this port controls the app (viser has no "
    "authentication). To keep it private, bind 127.0.0.1 and use an SSH tunnel: "
    "ssh -L {port}:127.0.0.1:{port} this-host"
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
):
    """The viser server, the state and the viewer, with no loop running yet."""
    check_port_free(host, port)
    server = viser.ViserServer(host=host, port=port, verbose=False)
    state = AppState(scenario, resolution=resolution)
    viewer = Viewer(server, state, save_dir=save_dir)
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
) -> App:
    """Start the server and the render loop in a thread; return the running :class:`App`."""
    server, state, viewer = build(scenario, host, port, resolution=resolution, save_dir=save_dir)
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


def serve(scenario: Scenario, host: str, port: int, autosave: Path | None = None) -> int:
    """Run until Ctrl-C (or SIGTERM). Returns the exit status."""
    if host not in LOOPBACK:
        print(NO_AUTH_WARNING.format(host=host, port=port or 8080), file=sys.stderr)
    try:
        app = start(scenario, host, port, autosave=autosave)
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
