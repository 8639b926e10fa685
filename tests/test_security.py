"""Other web pages stay out: the websocket's Origin is checked, and the share tunnel is off."""

from __future__ import annotations

import base64
import http.client
import os
import socket
import subprocess
import sys
import time

import pytest
import viser
import websockets.sync.client
from viser._messages import ShareUrlRequest
from websockets.datastructures import Headers

from app.scenario.builtins import BUILTINS
from app.server import check_host, is_loopback, origin_refusal, start


@pytest.fixture(scope="module")
def app(tmp_path_factory):
    app = start(
        BUILTINS["line"],
        port=0,
        resolution=64,
        save_dir=tmp_path_factory.mktemp("s"),
        allow_origins=["http://lecture.example:9000"],
    )
    yield app
    app.stop()


def connect(app, origin: str | None):
    """Open the app's websocket as a browser on ``origin`` would; returns the connection."""
    headers = {} if origin is None else {"Origin": origin}
    return websockets.sync.client.connect(
        f"ws://127.0.0.1:{app.port}",
        additional_headers=headers,
        subprotocols=[f"viser-v{viser.__version__}"],
        open_timeout=10,
    )


def handshake(app, origin: str, host: str) -> int:
    """The HTTP status of a websocket handshake with exactly these Origin and Host headers."""
    conn = http.client.HTTPConnection("127.0.0.1", app.port, timeout=10)
    conn.putrequest("GET", "/", skip_host=True)
    for name, value in (
        ("Host", host),
        ("Origin", origin),
        ("Upgrade", "websocket"),
        ("Connection", "Upgrade"),
        ("Sec-WebSocket-Version", "13"),
        ("Sec-WebSocket-Key", base64.b64encode(os.urandom(16)).decode()),
        ("Sec-WebSocket-Protocol", f"viser-v{viser.__version__}"),
    ):
        conn.putheader(name, value)
    conn.endheaders()
    status = conn.getresponse().status
    conn.close()
    return status


@pytest.mark.parametrize(
    "origin, host",
    [
        ("http://evil.example", None),
        ("null", None),  # a sandboxed frame or a file:// page
        ("http://evil.example:{port}", "evil.example:{port}"),  # DNS rebinding
        ("http://127.0.0.1:1", None),  # another port of this machine
    ],
)
def test_other_origins_are_refused(app, origin, host):
    fill = {"port": app.port}
    host = (host or "127.0.0.1:{port}").format(**fill)
    assert handshake(app, origin.format(**fill), host) == 403
    assert handshake(app, f"http://{host}", host) == (403 if "evil" in host else 101)


@pytest.mark.parametrize("origin", ["http://127.0.0.1:{port}", "http://lecture.example:9000"])
def test_the_apps_own_page_and_allowed_origins_are_served(app, origin):
    with connect(app, origin.format(port=app.port)) as ws:
        assert ws.recv(timeout=10)  # the scene's first messages arrive


def test_localhost_is_the_apps_own_page_too(app):
    assert handshake(app, f"http://localhost:{app.port}", f"localhost:{app.port}") == 101


def test_a_script_without_an_origin_is_served(app):
    with connect(app, None) as ws:
        assert ws.recv(timeout=10)


def test_share_requests_have_no_handler_unless_asked_for(app, tmp_path):
    assert ShareUrlRequest not in app.server._websock_server._incoming_handlers
    shared = start(BUILTINS["line"], port=0, resolution=64, save_dir=tmp_path, share=True)
    try:
        assert ShareUrlRequest in shared.server._websock_server._incoming_handlers
    finally:
        shared.stop()


def test_origin_rules():
    def h(**kv):
        return Headers(**kv)

    own = h(Origin="http://127.0.0.1:8080", Host="127.0.0.1:8080")
    assert origin_refusal(own, loopback=True) is None
    assert origin_refusal(h(Host="127.0.0.1:8080"), loopback=True) is None
    lan = h(Origin="http://192.168.1.5:8080", Host="192.168.1.5:8080")
    assert origin_refusal(lan, loopback=True) is not None  # a LAN name on a loopback bind
    assert origin_refusal(lan, loopback=False) is None
    evil = h(Origin="http://evil.example", Host="192.168.1.5:8080")
    assert origin_refusal(evil, loopback=False) is not None


def test_hosts():
    assert is_loopback("127.0.0.2") and is_loopback("localhost") and is_loopback("::1")
    assert not is_loopback("0.0.0.0") and not is_loopback("192.168.1.5")
    with pytest.raises(ValueError, match="empty host binds every interface"):
        check_host("")
    with pytest.raises(ValueError, match="not an address or a name"):
        check_host("999.1.1.1")
    # round 3, item 12: '[::1]' ended in a socket.gaierror traceback (a URL's form, not a
    # socket's); 127.1 binds loopback but was warned about as open to anyone
    assert check_host("[::1]") == "::1" and check_host(" 127.0.0.1 ") == "127.0.0.1"
    assert is_loopback("127.1") and is_loopback("[::1]")


@pytest.mark.parametrize(
    "host, says",
    [
        ("", "empty host binds every interface"),
        ("999.1.1.1", "not an address or a name"),
        ("::ffff:127.0.0.1", "IPv4-mapped address; say --host 127.0.0.1"),  # hung
        ("fe80::1%lo", "an address with a scope"),  # hung
    ],
)
def test_cli_refuses_bad_hosts_in_one_line(host, says):
    out = subprocess.run(
        [sys.executable, "-m", "app", "--host", host, "--port", "0"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert out.returncode == 2 and says in out.stderr
    assert "Traceback" not in out.stderr and len(out.stderr.strip().splitlines()) == 1


def test_the_cli_serves_an_ipv6_loopback_written_as_in_a_url():
    """Round 3, item 12: ``--host '[::1]' --port 0`` hung, and with a port it tracebacked."""
    try:
        with socket.socket(socket.AF_INET6, socket.SOCK_STREAM) as probe:
            probe.bind(("::1", 0))
    except OSError as exc:
        pytest.skip(f"this machine has no IPv6 loopback to bind ({exc.strerror})")
    proc = subprocess.Popen(
        [sys.executable, "-m", "app", "--host", "[::1]", "--port", "0", "--paused"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        assert proc.stdout is not None
        line = ""
        deadline = time.time() + 90
        while "serving" not in line and time.time() < deadline:
            line = proc.stdout.readline()
        assert "serving 'demo' at http://[::1]:" in line, line
        port = int(line.split("]:")[1].split()[0])
        page = http.client.HTTPConnection("::1", port, timeout=10)
        page.request("GET", "/")
        assert page.getresponse().status == 200
        page.close()
    finally:
        proc.terminate()
        _, err = proc.communicate(timeout=30)
    assert "Traceback" not in err and "anyone who can reach" not in err


@pytest.mark.parametrize(
    "name", ["x/../../../escaped", "..", "", "../etc/passwd", "a" * 300, "C:\\evil", "/abs", "ok"]
)
def test_a_scenarios_name_is_never_a_path_where_files_are_written(name):
    """Round 3, item 8: ``name = "x/../../../escaped"`` made ``sweep`` and ``study`` without
    ``--out`` write outside the working folder (``basins-NAME``, ``study-NAME``); the recorder
    and the CSV download take their names from it too."""
    from pathlib import Path

    from app.text import file_stem

    stem = file_stem(name)
    for out in (Path(f"basins-{stem}"), Path(f"study-{stem}"), Path(f"{stem}-run.csv")):
        assert out.parent == Path(".") and len(out.parts) == 1
    assert stem and not stem.startswith((".", "-")) and len(stem) <= 80
    assert "/" not in stem and "\\" not in stem
    if name == "ok":
        assert stem == "ok"
