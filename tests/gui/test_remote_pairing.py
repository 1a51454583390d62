"""The tablet remote you can trust: pairing tokens, the 403 handshakes, Origin, revoke, TLS,
hostile messages, and the ``remote: URL`` line of ``colorstation gui --remote``."""

from __future__ import annotations

import json
import os
import select
import socket
import ssl
import subprocess
import sys
import time
import urllib.error
import urllib.request
from pathlib import Path

import pytest
from test_gui_remote import next_message, painted_station
from websockets.exceptions import ConnectionClosed, InvalidStatus
from websockets.sync.client import connect

from gui.model.review import StationModel
from gui.remote.bridge import RemoteBridge, pairing_for
from gui.remote.pairing import MIN_PINNED, Pairing, PairingError, same_origin
from gui.remote.protocol import MAX_MESSAGE, parse_command
from gui.remote.server import REVOKED, RemoteError, RemoteServer

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture
def server():
    server = RemoteServer("127.0.0.1", 0, lambda *a: None)
    server.start()
    yield server
    server.stop()


def ws(server, token, **kw):
    query = "" if token is None else f"?token={token}"
    return connect(f"ws://127.0.0.1:{server.port}/ws{query}", open_timeout=3, **kw)


def refused(server, token, **kw) -> int:
    with pytest.raises(InvalidStatus) as info:
        ws(server, token, **kw).close()
    return info.value.response.status_code


def test_tokens_are_random_per_session_unless_pinned(monkeypatch):
    assert Pairing().token != Pairing().token and len(Pairing().token) >= 24
    assert Pairing("pinned-token-1234").token == "pinned-token-1234"
    for weak in ("short", "has space in it!", "x" * (MIN_PINNED - 1)):
        with pytest.raises(PairingError):
            Pairing(weak)
    monkeypatch.setenv("COLORSTATION_REMOTE_TOKEN", "from-the-environment")
    assert pairing_for(None).token == "from-the-environment" and pairing_for("given-on-the-cli").pinned
    monkeypatch.setenv("COLORSTATION_REMOTE_TOKEN", "weak")
    with pytest.raises(RemoteError, match="COLORSTATION_REMOTE_TOKEN"):
        pairing_for(None)


def test_pinned_tokens_survive_renew_random_ones_do_not():
    random, pinned = Pairing(), Pairing("pinned-token-1234")
    old = random.token
    assert random.renew() != old and not random.is_pairing_token(old)
    assert pinned.renew() == "pinned-token-1234"


@pytest.mark.parametrize(
    ("origin", "host", "scheme", "ok"),
    [
        (None, "127.0.0.1:8765", "http", True),  # not a browser: the token alone decides
        ("http://127.0.0.1:8765", "127.0.0.1:8765", "http", True),
        ("http://192.168.1.20:8765", "192.168.1.20:8765", "http", True),
        ("https://192.168.1.20:8765", "192.168.1.20:8765", "https", True),
        ("http://[::1]:8765", "[::1]:8765", "http", True),
        ("http://localhost:8765", "localhost:8765", "http", True),
        ("http://evil.example", "127.0.0.1:8765", "http", False),  # a foreign page
        ("http://127.0.0.1:8766", "127.0.0.1:8765", "http", False),  # another port is another origin
        ("http://192.168.1.20:8765", "192.168.1.20:8765", "https", False),  # scheme differs
        ("http://evil.example:8765", "evil.example:8765", "http", False),  # DNS rebinding
        ("null", "127.0.0.1:8765", "http", False),  # a sandboxed frame or a file:// page
        ("http://127.0.0.1:8765", None, "http", False),
    ],
)
def test_same_origin(origin, host, scheme, ok):
    assert same_origin(origin, host, scheme) is ok


def test_handshakes_without_a_valid_token_or_from_a_foreign_origin_get_403(server):
    applied = []
    server.on_command = lambda *a: applied.append(a)
    assert refused(server, None) == 403
    assert refused(server, "") == 403
    assert refused(server, "wrong" + server.pairing.token) == 403
    assert refused(server, server.pairing.token[:-1]) == 403
    assert refused(server, server.pairing.token, origin="http://evil.example") == 403
    own = f"http://127.0.0.1:{server.port}"
    with ws(server, server.pairing.token, origin=own) as client:
        assert json.loads(client.recv(timeout=3))["type"] == "state"
    assert applied == []


def test_pair_issues_a_tablet_token_that_revoke_invalidates(server):
    base = f"http://127.0.0.1:{server.port}"
    with pytest.raises(urllib.error.HTTPError, match="403"):
        urllib.request.urlopen(f"{base}/pair?token=nope", timeout=3)
    first = server.pairing.token
    with urllib.request.urlopen(f"{base}/pair?token={first}", timeout=3) as response:
        paired = json.loads(response.read())
    assert paired["tablet"] == "tablet-1" and paired["token"] != first
    with ws(server, paired["token"], origin=base) as client:
        assert json.loads(client.recv(timeout=3))["clients"] == 1
        assert [(t.id, n) for t, n in server.tablets()] == [("tablet-1", 1)]
        server.revoke("tablet-1")
        with pytest.raises(ConnectionClosed) as closed:
            while True:
                client.recv(timeout=3)
    assert closed.value.rcvd.code == REVOKED
    assert refused(server, paired["token"]) == 403
    assert server.pairing.token != first and refused(server, first) == 403  # the old URL pairs no more
    assert server.tablets() == []


def test_a_client_with_the_pairing_token_is_listed_while_connected(server):
    with ws(server, server.pairing.token, user_agent_header="tablet-test") as client:
        client.recv(timeout=3)
        ((tablet, n),) = server.tablets()
        assert n == 1 and tablet.token is None and tablet.agent == "tablet-test" and tablet.address == "127.0.0.1"
    deadline = time.monotonic() + 3
    while server.tablets() and time.monotonic() < deadline:
        time.sleep(0.02)
    assert server.tablets() == []


def test_a_malformed_upgrade_with_the_token_leaves_no_tablet(server):
    with socket.create_connection(("127.0.0.1", server.port), timeout=3) as raw:
        raw.sendall(
            f"GET /ws?token={server.pairing.token} HTTP/1.1\r\nHost: 127.0.0.1\r\nConnection: Upgrade\r\n"
            "Upgrade: websocket\r\nSec-WebSocket-Version: 13\r\n\r\n".encode()  # no Sec-WebSocket-Key
        )
        assert raw.recv(200).startswith(b"HTTP/1.1 400")
    assert server.tablets() == [] and server._handshakes == {}


HOSTILE = [
    ('{"type": "set_options", "lightness_offset": ' + "9" * 400 + "}", "lightness_offset: an integer of 400 digits"),
    ('{"type": "set_options", "lightness_offset": -' + "1" * 5000 + "}", "lightness_offset: an integer of 5000"),
    ("[" * 60_000 + "]" * 60_000, "message: nested too deeply"),
    ('{"type": "set_options", "lightness_offset": ' + "[" * 60_000 + "]" * 60_000 + "}", "message: nested too"),
    ('{"type": "set_options", "lightness_offset": ' + "[" * 900 + "]" * 900 + "}", "lightness_offset: a JSON list"),
    ('{"type": "set_options", "x": ' + "[" * 900 + "]" * 900 + "}", "x: not a field of set_options"),
    ('{"type": ' + "{" * 30_000, "message: "),
    ('{"type": "set_options", "lightness_offset": NaN}', "lightness_offset: nan"),
    ('{"type": "set_options", "lightness_offset": Infinity}', "lightness_offset: inf"),
    ('{"type": "set_options", "lightness_offset": -Infinity}', "lightness_offset: -inf"),
    ('{"type": "set_options", "lightness_offset": 1e400}', "lightness_offset: inf"),
    (json.dumps({"type": "set_variant", "variant": "v" * 200_000}), "variant: unknown 'vvvv"),
    (json.dumps({"type": "set_options", "out_of_gamut": "o" * 100_000}), "out_of_gamut: 'oooo"),
    (json.dumps({"type": "t" * 100_000}), "type: unknown 'tttt"),
    (json.dumps({"type": "set_variant", "variant": "x" * (MAX_MESSAGE + 1)}), "message: "),
    ("\u0000\ud7ff" * 1000, "message: not JSON"),
]


def test_hostile_messages_get_an_error_naming_the_field_and_the_connection_stays(qtbot, bridge):
    with connect(f"ws://127.0.0.1:{bridge.server.port}/ws?token={bridge.server.pairing.token}") as client:
        next_message(qtbot, client)
        for text, expected in HOSTILE:
            client.send(text)
            error = next_message(qtbot, client, lambda m: m["type"] == "error", timeout=10)
            assert error["message"].startswith(expected), (text[:60], error["message"][:200])
            assert len(error["message"]) < 400  # a huge value is not echoed back
        assert (bridge.model.variant, bridge.model.options.lightness_offset) == ("sand", 0.0)
        client.send(json.dumps({"type": "set_options", "lightness_offset": 3}))
        qtbot.waitUntil(lambda: bridge.model.options.lightness_offset == 3.0, timeout=3000)


def test_parse_command_never_raises_anything_but_protocol_errors():
    from gui.remote.protocol import ProtocolError

    samples = ["", "{", "}", '"', "\\", "[{" * 3000, '{"type": "set_options", "lightness_offset": 1e-400}', b"\xff"]
    for text in samples:
        try:
            parse_command(text, ["sand"])
        except ProtocolError:
            pass
    assert parse_command('{"type": "set_options", "lightness_offset": 1e-400}', []).fields["lightness_offset"] == 0


def test_tls_serves_https_and_wss_with_a_kept_self_signed_certificate(qtbot, tmp_path):
    from gui.remote import tls

    model = StationModel()
    model.set_station(painted_station())
    bridge = RemoteBridge(model, "127.0.0.1:0", tls=True, tls_folder=tmp_path)
    try:
        assert bridge.url.startswith(f"https://127.0.0.1:{bridge.server.port}/?token=")
        context = ssl.create_default_context(cafile=tmp_path / "cert.pem")
        with urllib.request.urlopen(bridge.address, context=context, timeout=5) as response:
            assert response.status == 200
        uri = f"wss://127.0.0.1:{bridge.server.port}/ws?token={bridge.server.pairing.token}"
        with connect(uri, ssl=context, origin=bridge.address.rstrip("/")) as client:
            assert next_message(qtbot, client)["scene"] == "Fake panel"
        # a client that checks certificates against the system's CAs refuses it
        with pytest.raises(urllib.error.URLError, match="CERTIFICATE_VERIFY_FAILED"):
            urllib.request.urlopen(bridge.address, context=ssl.create_default_context(), timeout=5)
        fingerprint = bridge.fingerprint
    finally:
        bridge.stop()
    assert len(fingerprint.split(":")) == 32
    assert tls.fingerprint(tls.certificate("127.0.0.1", tmp_path)[0]) == fingerprint  # kept, not remade
    assert (tmp_path / "key.pem").stat().st_mode & 0o077 == 0


def _read_line(process, prefix: str, timeout: float) -> str:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        ready, _, _ = select.select([process.stdout], [], [], 0.2)
        if ready:
            line = process.stdout.readline()
            if line.startswith(prefix):
                return line.rstrip("\n")
            if not line and process.poll() is not None:
                break
    raise AssertionError(f"no {prefix!r} line within {timeout:g} s (exit code {process.poll()})")


@pytest.mark.timeout(900)  # loading the demo scene in a fresh process takes minutes on a loaded machine
def test_colorstation_gui_prints_the_remote_line_and_a_paired_tablet_switches_the_variant(tmp_path):
    env = {**os.environ, "QT_QPA_PLATFORM": "offscreen", "COLORSTATION_3D": "software"}
    env.pop("COLORSTATION_REMOTE_TOKEN", None)
    scene = ROOT / "measurements" / "demo" / "scene.toml"
    errors = (tmp_path / "stderr.txt").open("w")  # a pipe nobody reads could fill and block the app
    process = subprocess.Popen(
        [str(Path(sys.executable).with_name("colorstation")), "gui", str(scene), "--remote", "127.0.0.1:0"],
        stdout=subprocess.PIPE,
        stderr=errors,
        text=True,
        env=env,
    )
    try:
        line = _read_line(process, "remote: ", 240)
        url = line.removeprefix("remote: ")
        assert url.startswith("http://127.0.0.1:") and "/?token=" in url
        base, token = url.split("/?token=")
        port = int(base.rsplit(":", 1)[1])
        for bad in ("", "?token=", f"?token=x{token}"):
            with pytest.raises(InvalidStatus) as info:
                connect(f"ws://127.0.0.1:{port}/ws{bad}", open_timeout=5).close()
            assert info.value.response.status_code == 403
        with pytest.raises(InvalidStatus):
            connect(f"ws://127.0.0.1:{port}/ws?token={token}", origin="http://evil.example", open_timeout=5).close()
        with connect(f"ws://127.0.0.1:{port}/ws?token={token}", origin=base, open_timeout=5) as client:
            deadline = time.monotonic() + 600
            state = {}
            while not state.get("variants") and time.monotonic() < deadline:
                state = json.loads(client.recv(timeout=600))
            other = next(v["name"] for v in state["variants"] if v["name"] != state["variant"])
            client.send('{"type": "set_options", "lightness_offset": ' + "9" * 400 + "}")
            while (reply := json.loads(client.recv(timeout=10)))["type"] != "error":
                pass
            assert reply["message"].startswith("lightness_offset:")
            client.send(json.dumps({"type": "set_variant", "variant": other}))
            while state.get("variant") != other and time.monotonic() < deadline:
                state = json.loads(client.recv(timeout=30))
            assert state["variant"] == other
    finally:
        process.terminate()
        try:
            process.communicate(timeout=30)
        except subprocess.TimeoutExpired:
            process.kill()
            process.communicate()
        errors.close()


def test_the_dialog_lists_paired_tablets_and_revokes_them(qtbot):
    from test_gui_models import fake_split

    from gui.app import MainWindow
    from gui.remote.dialog import RemoteDialog

    w = MainWindow(station_factory=painted_station, split_solver=fake_split)
    qtbot.addWidget(w)
    w.open_scene("fake/scene.toml")
    w.start_remote("127.0.0.1:0")
    server = w.remote.server
    dialog = RemoteDialog(w)
    qtbot.addWidget(dialog)
    base = f"http://127.0.0.1:{server.port}"
    with urllib.request.urlopen(f"{base}/pair?token={server.pairing.token}", timeout=3) as response:
        tablet_token = json.loads(response.read())["token"]
    first_url = dialog.url.text()
    with ws(server, tablet_token, origin=base) as client:
        qtbot.waitUntil(lambda: dialog.tablets.topLevelItemCount() == 1 and w.remote.connected == 1, timeout=3000)
        row = dialog.tablets.topLevelItem(0)
        assert (row.text(0), row.text(1), row.text(3)) == ("tablet-1", "127.0.0.1", "1")
        assert not dialog.revoke_button.isEnabled()
        row.setSelected(True)
        dialog.revoke_button.click()
        with pytest.raises(ConnectionClosed):
            while True:
                next_message(qtbot, client, timeout=3)
    qtbot.waitUntil(lambda: dialog.tablets.topLevelItemCount() == 0, timeout=3000)
    assert dialog.url.text() != first_url  # a new pairing code: the old URL pairs no one
    dialog.renew_button.click()
    assert dialog.url.text() == w.remote.url and not dialog.qr.pixmap().isNull()
    dialog.close()
    w.close()
