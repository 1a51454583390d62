"""The tablet remote: protocol, server thread, the Qt bridge on a real StationModel with a
fake station, the main window's wiring, the CLI option and the page in a headless browser.

Commands cross to the UI thread through a queued signal, so tests wait with ``qtbot``
(which runs the Qt loop) for the model to change and only then read the websockets.
"""

from __future__ import annotations

import json
import shutil
import socket
import subprocess
import sys
import threading
import time
import urllib.error
import urllib.request

import numpy as np
import pytest
from test_gui_models import VARIANTS, XYZ_D50, FakeStation, fake_split
from websockets.exceptions import ConnectionClosed
from websockets.sync.client import connect

from colorstation.cli import main as colorstation_main
from colorstation.colorimetry import Lab_to_XYZ
from gui.app import MainWindow
from gui.cli import main as gui_main
from gui.model import imaging
from gui.model.jobs import solve_job
from gui.remote.server import RemoteError, RemoteServer, page_url, parse_address


def painted_station(path=None) -> FakeStation:
    """A FakeStation whose scene also knows each variant's desired XYZ (for the swatches)."""
    station = FakeStation(path)
    station.scene.desired_XYZ = lambda v: {"clay": Lab_to_XYZ(np.array(VARIANTS[v]), XYZ_D50)}
    return station


def ws_url(bridge) -> str:
    return f"ws://127.0.0.1:{bridge.server.port}/ws?token={bridge.server.pairing.token}"


def next_message(qtbot, ws, predicate=lambda m: True, timeout=3.0) -> dict:
    """The next message satisfying ``predicate``, running the Qt loop while waiting."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        try:
            message = json.loads(ws.recv(timeout=0.02))
        except TimeoutError:
            qtbot.wait(10)
            continue
        if predicate(message):
            return message
    raise AssertionError("no such message within the timeout")


def test_server_and_protocol_load_no_qt():
    code = (
        "import sys, gui.remote.server, gui.remote.protocol\n"
        "sys.exit(1 if any(m.split('.')[0] in ('PyQt6', 'pyqtgraph') for m in sys.modules) else 0)"
    )
    assert subprocess.run([sys.executable, "-c", code], timeout=60).returncode == 0


def test_parse_address_and_url():
    assert parse_address(":8765") == ("", 8765)
    assert parse_address("192.168.1.20:9000") == ("192.168.1.20", 9000)
    for bad in ("8765", "host:", "host:99999", "host:http"):
        with pytest.raises(RemoteError, match="HOST:PORT"):
            parse_address(bad)
    assert page_url("127.0.0.1", 8765) == "http://127.0.0.1:8765/"
    lan = page_url("", 8765)  # all interfaces: an address the tablet can reach, not 0.0.0.0
    assert lan.startswith("http://") and lan.endswith(":8765/") and "0.0.0.0" not in lan


def test_state_on_connect(qtbot, bridge):
    with connect(ws_url(bridge)) as ws:
        state = next_message(qtbot, ws)
    assert state["type"] == "state" and state["scene"] == "Fake panel"
    assert [v["name"] for v in state["variants"]] == ["sand", "red"]
    assert (state["variant"], state["out_of_gamut"], state["lightness_offset"]) == ("sand", "black", 0.0)
    assert state["clients"] == 1
    swatches = {v["name"]: v["swatch"] for v in state["variants"]}
    for name, lab in VARIANTS.items():
        r, g, b = imaging.Lab_to_sRGB8(np.array(lab), XYZ_D50)
        assert swatches[name] == f"#{r:02x}{g:02x}{b:02x}"
    sand, red = (tuple(int(swatches[n][i : i + 2], 16) for i in (1, 3, 5)) for n in ("sand", "red"))
    assert sand[0] > sand[2] and red[0] > 2 * red[1]  # warm beige, red
    assert [p["name"] for p in state["projectors"]] == ["left", "right"]
    assert state["projectors"][0]["status"] == "solving" and state["projectors"][0]["in_gamut"] is None


def test_frame_stats_reach_the_tablet(qtbot, bridge):
    model = bridge.model
    model.accept_frame(solve_job(model.job("left", "preview"), {}))
    with connect(ws_url(bridge)) as ws:  # frame figures follow within one push interval
        state = next_message(qtbot, ws, lambda m: m["projectors"][0]["status"] == "ready")
    left = state["projectors"][0]
    assert left["status"] == "ready" and 0 < left["in_gamut"] < 1
    assert left["fallback_delta_E"] == {"mean": 20.0, "p95": 20.0, "max": 20.0}


def test_set_variant_applies_on_the_ui_thread_and_every_tablet_sees_it(qtbot, bridge):
    threads = []
    bridge.model.events.variant.connect(lambda _: threads.append(threading.current_thread()))
    with connect(ws_url(bridge)) as a, connect(ws_url(bridge)) as b:
        next_message(qtbot, b, lambda m: m.get("clients") == 2)
        a.send(json.dumps({"type": "set_variant", "variant": "red"}))
        qtbot.waitUntil(lambda: bridge.model.variant == "red", timeout=3000)
        for ws in (a, b):
            assert next_message(qtbot, ws, lambda m: m["variant"] == "red")["type"] == "state"
    assert threads == [threading.main_thread()]
    qtbot.waitUntil(lambda: bridge.connected == 0, timeout=3000)


def test_set_options(qtbot, bridge):
    with connect(ws_url(bridge)) as ws:
        ws.send(json.dumps({"type": "set_options", "out_of_gamut": "nearest", "lightness_offset": -5}))
        qtbot.waitUntil(lambda: bridge.model.options.out_of_gamut == "nearest", timeout=3000)
        state = next_message(qtbot, ws, lambda m: m["out_of_gamut"] == "nearest")
    assert bridge.model.options.lightness_offset == -5.0 and state["lightness_offset"] == -5.0
    assert bridge.model.options.lightness_scale == 1.0  # untouched


BAD = [
    ("{not json", "message: not JSON"),
    ("[1, 2]", "message: a JSON list"),
    ('{"variant": "red"}', "type: missing"),
    ('{"type": "reboot"}', "type: unknown 'reboot'"),
    ('{"type": "set_variant"}', "variant: missing"),
    ('{"type": "set_variant", "variant": 3}', "variant: a int"),
    ('{"type": "set_variant", "variant": "blue"}', "variant: unknown 'blue' (expected one of sand, red)"),
    ('{"type": "set_variant", "variant": "red", "x": 1}', "x: not a field of set_variant"),
    ('{"type": "set_options"}', "set_options: no option given"),
    ('{"type": "set_options", "out_of_gamut": "grey"}', "out_of_gamut: 'grey'"),
    ('{"type": "set_options", "lightness_offset": "5"}', "lightness_offset: '5'"),
    ('{"type": "set_options", "lightness_offset": true}', "lightness_offset: True"),
    ('{"type": "set_options", "lightness_offset": NaN}', "lightness_offset: nan"),
    ('{"type": "set_options", "lightness_offset": 80}', "lightness_offset: 80 out of range"),
]


def test_bad_messages_get_errors_and_the_server_keeps_working(qtbot, bridge):
    with connect(ws_url(bridge)) as ws:
        next_message(qtbot, ws)
        for text, expected in BAD:
            ws.send(text)
            error = next_message(qtbot, ws, lambda m: m["type"] == "error")
            assert error["message"].startswith(expected), (text, error)
            assert "expected" in error["message"]
        assert (bridge.model.variant, bridge.model.options.lightness_offset) == ("sand", 0.0)
        ws.send(json.dumps({"type": "set_variant", "variant": "red"}))
        qtbot.waitUntil(lambda: bridge.model.variant == "red", timeout=3000)


def test_http_serves_the_page(bridge):
    with urllib.request.urlopen(f"http://127.0.0.1:{bridge.server.port}/", timeout=3) as response:
        assert response.status == 200 and response.headers["Content-Type"].startswith("text/html")
        page = response.read().decode()
    assert "<title>colorstation remote</title>" in page and "new WebSocket" in page
    assert "http://" not in page and "https://" not in page  # self-contained: no external assets
    with pytest.raises(urllib.error.HTTPError, match="404"):
        urllib.request.urlopen(f"http://127.0.0.1:{bridge.server.port}/nope", timeout=3)


def test_port_in_use_is_a_clear_error(qapp, capsys):
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        port = busy.getsockname()[1]
        with pytest.raises(RemoteError, match=f"port {port} is already in use"):
            RemoteServer("127.0.0.1", port, lambda *a: None).start()
        assert colorstation_main(["gui", "fake.toml", "--remote", f"127.0.0.1:{port}"]) == 2
        assert gui_main(["fake.toml", "--remote", f"127.0.0.1:{port}"]) == 2  # colorstation-gui
    err = capsys.readouterr().err
    assert err.count(f"port {port} is already in use") == 2 and "Traceback" not in err


def test_stop_closes_connected_tablets_promptly():
    server = RemoteServer("127.0.0.1", 0, lambda *a: None)
    server.start()
    with connect(f"ws://127.0.0.1:{server.port}/ws?token={server.pairing.token}") as ws:
        assert json.loads(ws.recv(timeout=3))["clients"] == 1
        t0 = time.monotonic()
        server.stop()
        assert time.monotonic() - t0 < 2 and not server.running
        with pytest.raises(ConnectionClosed):
            ws.recv(timeout=3)
    server.publish({"type": "state", "variants": []})  # after stop: ignored, no error


def test_window_shows_the_url_and_tablets_and_stops_the_server(qtbot):
    w = MainWindow(station_factory=painted_station, split_solver=fake_split)
    qtbot.addWidget(w)
    w.show()
    w.open_scene("fake/scene.toml")
    w.start_remote("127.0.0.1:0")
    server = w.remote.server
    assert w.remote_label.text() == f"tablet remote http://127.0.0.1:{server.port}/ · 0 connected"
    with connect(f"ws://127.0.0.1:{server.port}/ws?token={server.pairing.token}") as ws:
        qtbot.waitUntil(lambda: w.remote_label.text().endswith("· 1 connected"), timeout=3000)
        state = next_message(qtbot, ws, lambda m: m["scene"] == "Fake panel")
        assert state["variant"] == "sand"
        w.close()
        assert not server.running
        with pytest.raises(ConnectionClosed):
            while True:
                ws.recv(timeout=3)


def test_view_menu_starts_the_remote_and_shows_its_url_and_qr_code(qtbot, monkeypatch):
    import gui.remote.dialog

    monkeypatch.setattr(gui.remote.dialog.QInputDialog, "getText", lambda *a, **k: ("127.0.0.1:0", True))
    w = MainWindow(station_factory=painted_station, split_solver=fake_split)
    qtbot.addWidget(w)
    view = next(a.menu() for a in w.menuBar().actions() if a.text() == "&View")
    action = next(a for a in view.actions() if a.text() == "Tablet &remote…")
    action.trigger()
    assert w.remote is not None and w.remote.server.running
    server = w.remote.server
    dialog = next(d for d in w.findChildren(gui.remote.dialog.RemoteDialog) if d.isVisible())
    assert dialog.url.text() == f"http://127.0.0.1:{server.port}/?token={server.pairing.token}"
    assert not dialog.qr.pixmap().isNull() and "review room" in dialog.note.text()
    dialog.close()
    action.trigger()  # running: shows the dialog again, starts nothing new
    assert w.remote.server is server and server.running
    w.close()
    assert not w.remote.server.running


def _browser() -> str | None:
    return next((p for p in map(shutil.which, ("chromium", "chromium-browser", "google-chrome")) if p), None)


PAGE_LOADS = 3
"""Page loads at most in a fresh browser profile until the paired page shows the station's state."""


def _dump_dom(browser: str, url: str, profile) -> str:
    """The page's DOM after headless Chromium ran it (the server answers from its own thread)."""
    return subprocess.run(
        [
            browser,
            "--headless=new",
            "--no-sandbox",
            "--disable-gpu",
            "--no-first-run",
            f"--user-data-dir={profile}",
            "--virtual-time-budget=10000",  # the page pairs (GET /pair) before it opens the websocket
            "--dump-dom",
            url,
        ],
        capture_output=True,
        text=True,
        timeout=60,
    ).stdout


def test_page_pairs_and_renders_the_variants_in_a_headless_browser(qtbot, bridge, tmp_path):
    browser = _browser()
    if browser is None:
        pytest.skip("chromium not installed")
    # with the pairing token, as the QR code gives it; on busy cores the page's pairing and websocket can miss
    # Chromium's virtual-time budget (the server's answers take real time), so a page load is tried again
    for loads in range(1, PAGE_LOADS + 1):
        dom = _dump_dom(browser, bridge.url, tmp_path / f"paired{loads}")
        if 'data-variant="sand"' in dom:
            break
    assert 'data-variant="sand"' in dom and 'data-variant="red"' in dom
    assert 'data-mode="nearest"' in dom and "Fake panel" in dom
    tablets = bridge.server.pairing.tablets()  # each load exchanged the pairing token for a tablet token of its own
    assert 1 <= len(tablets) <= loads  # one a load that paired: one when the first load shows the state
    assert all(t.token is not None and "Chrome" in t.agent for t in tablets)
    unpaired = _dump_dom(browser, bridge.address, tmp_path / "unpaired")  # no token: no state, a hint
    assert "not paired" in unpaired and 'data-variant="sand"' not in unpaired
