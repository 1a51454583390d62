"""`colorstation track`: degraded DTrack streams in, eq. 2 poses out (to 1e-6), and `track replay`."""

import io
import json
import os
import select
import subprocess
import sys
import threading
import time
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from colorstation.cli.track import listen
from colorstation.poses import Pose, look_at, projector_from_target, save_pose
from colorstation.tracking.dtrack import FRAME_MODULUS
from colorstation.tracking.mapping import BodyMapping
from colorstation.tracking.receiver import DTrackReceiver
from colorstation.tracking.replay import ReplayFrame, TrajectorySample, plan_packets, send_packets, write_trajectory

ROOT = Path(__file__).resolve().parents[2]
START = FRAME_MODULUS - 40  # the counter wraps during the stream
WAVELENGTHS = range(380, 781, 5)


def _body_frames(n, seed=0):
    """Poses (metres) of bodies 0 and 3 moving along a smooth path."""
    frames = []
    for i in range(n):
        s = i / n
        a = look_at([0.4 * np.cos(3 * s), -1.5 + 0.2 * s, 0.8], [0.1 * s, 0.0, 0.4])
        b = look_at([-0.5, -1.2 - 0.3 * s, 0.6 + 0.1 * np.sin(5 * s)], [0.0, 0.2, 0.5])
        frames.append(ReplayFrame({0: a, 3: b}))
    return frames


def _expected(packets, offsets, units_scale):
    """What the listener must print: newest-wins on unwrapped counters, eq. 2, scene units.

    Returns the lines ``(projector, frame, body, pose)`` and the number of accepted frames."""
    newest, lines, accepted = -1, [], 0
    for p in packets:
        u = (p.frame - START) % FRAME_MODULUS
        if u <= newest:
            continue
        newest, accepted = u, accepted + 1
        for name, (body, offset) in offsets.items():
            if body in p.tracked:
                T = p.tracked[body]
                pose = projector_from_target(Pose(T.rotation, T.position / units_scale), offset)
                lines.append((name, p.frame, body, pose))
    return lines, accepted


def _compare(printed, expected):
    assert [(d["projector"], d["frame"], d["body"]) for d in printed] == [e[:3] for e in expected]
    for d, (_, _, _, pose) in zip(printed, expected):
        assert d["tracked"] is True and d["quality"] == 1.0
        np.testing.assert_allclose(d["rotation"], pose.rotation, atol=1e-6, rtol=0)
        np.testing.assert_allclose(d["position"], pose.position, atol=1e-6, rtol=0)


def test_listen_in_process_with_degraded_stream():
    offsets = {
        "left": (3, look_at([0.05, 0.1, -0.02], [0.3, 2.0, 0.1])),
        "spare": (5, Pose(np.eye(3), [0, 0, 0])),
        "right": (0, Pose(np.eye(3), [0.0, 0.0, 0.12])),
    }
    mapping = BodyMapping(offsets, 1.0)
    packets = plan_packets(
        _body_frames(120), rate=400.0, loss=0.1, reorder=0.15, untracked=0.1, junk=0.3, seed=5, start_frame=START
    )
    expected, n_frames = _expected(packets, offsets, 1.0)
    out = io.StringIO()
    with DTrackReceiver("127.0.0.1", 0) as receiver:
        sender = threading.Thread(target=send_packets, args=(packets, receiver.address))
        sender.start()
        n = listen(receiver, mapping, out, frames=n_frames, timeout=10.0, lost_lines=True)
        sender.join(5.0)
        stale = receiver.stats.stale
    lines = [json.loads(x) for x in out.getvalue().splitlines()]
    assert stale > 0 and n == n_frames
    _compare([d for d in lines if d["tracked"]], expected)
    lost = [d for d in lines if not d["tracked"]]
    assert {d["projector"] for d in lost} >= {"spare"} and all(
        set(d) == {"projector", "frame", "body", "tracked"} for d in lost
    )
    assert len(lines) == 3 * n  # one line per frame per tracked projector with --lost-lines


def _write_scene(folder: Path) -> dict:
    """A minimal scene in mm with two tracked projectors; returns the offsets (mm)."""
    (folder / "grey.csv").write_text("wavelength_nm,value\n" + "".join(f"{w},0.5\n" for w in WAVELENGTHS))
    (folder / "tri.obj").write_text("v 0 0 0\nv 1000 0 0\nv 0 0 1000\nf 1 2 3\n")
    rows = [
        f"{i + 1} {r:.4f} {g:.4f} {b:.4f} " + " ".join([f"{1e-4 + 1e-5 * (r + g + b):.6g}"] * 81)
        for i, (r, g, b) in enumerate((r, g, b) for r in (0, 100) for g in (0, 100) for b in (0, 100))
    ]
    (folder / "lut.ti3").write_text(
        'CTI3\nDESCRIPTOR "tracking test LUT"\nORIGINATOR "colorstation tests"\nDEVICE_CLASS "DISPLAY"\n'
        'COLOR_REP "RGB_XYZ"\nSPECTRAL_BANDS "81"\nSPECTRAL_START_NM "380.000000"\n'
        'SPECTRAL_END_NM "780.000000"\nSPECTRAL_NORM "1.000000"\nSPECTRAL_UNITS "W/(sr m^2 nm)"\n\n'
        "NUMBER_OF_FIELDS 85\nBEGIN_DATA_FORMAT\nSAMPLE_ID RGB_R RGB_G RGB_B "
        + " ".join(f"SPEC_{w}" for w in WAVELENGTHS)
        + "\nEND_DATA_FORMAT\n\nNUMBER_OF_SETS 8\nBEGIN_DATA\n"
        + "\n".join(rows)
        + "\nEND_DATA\n"
    )
    offsets = {
        "left": (3, look_at([40.0, 100.0, -20.0], [300.0, 2000.0, 100.0])),
        "right": (0, Pose(np.eye(3), [0.0, 0.0, 120.0])),
    }
    save_pose(Pose(np.eye(3), [0.0, -1500.0, 500.0]), folder / "pose.json")
    projectors = ""
    for name, (body, offset) in offsets.items():
        save_pose(offset, folder / f"{name}_target.json")
        projectors += (
            f"[projectors.{name}]\nresolution = [64, 48]\n"
            "intrinsics = { fx = 80.0, fy = 80.0, cx = 31.5, cy = 23.5 }\n"
            'measurement = "lut.ti3"\n'
            'measurement_surface = { distance = 1500.0, cos_incidence = 1.0, reflectance = "grey.csv" }\n'
            f'pose = "pose.json"\ntracking = {{ body = {body}, target_to_projector = "{name}_target.json" }}\n'
        )
    (folder / "scene.toml").write_text(
        'name = "tracking test"\nunits = "mm"\n[mesh]\npath = "tri.obj"\n[materials.clay]\n'
        'reflectance = "grey.csv"\n[design]\nilluminant = "D50"\nilluminance = 150.0\n'
        + projectors
        + "[projectors.static]\nresolution = [64, 48]\n"
        "intrinsics = { fx = 80.0, fy = 80.0, cx = 31.5, cy = 23.5 }\n"
        'measurement = "lut.ti3"\n'
        'measurement_surface = { distance = 1500.0, cos_incidence = 1.0, reflectance = "grey.csv" }\n'
        'pose = "pose.json"\n[variants.grey]\nclay = { lab = [50.0, 0.0, 0.0] }\n'
    )
    return offsets


def _cli(*args):
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    command = [sys.executable, "-c", "import sys; from colorstation.cli import main; sys.exit(main())"]
    return subprocess.Popen(
        [*command, *map(str, args)], cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )


def _listening_port(proc, timeout=20.0):
    """Read stderr until the 'listening on HOST:PORT' line; returns the port."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        ready, _, _ = select.select([proc.stderr], [], [], deadline - time.monotonic())
        if not ready:
            break
        line = proc.stderr.readline()
        if not line:
            break
        if "listening on" in line:
            return int(line.split("listening on ")[1].split()[0].rsplit(":", 1)[1])
    proc.kill()
    pytest.fail(f"colorstation track did not start: {proc.communicate()}")


def test_track_subprocess_end_to_end(tmp_path):
    offsets = _write_scene(tmp_path)
    packets = plan_packets(
        _body_frames(150), rate=300.0, loss=0.15, reorder=0.2, untracked=0.15, junk=0.4, seed=9, start_frame=START
    )
    expected, n_frames = _expected(packets, offsets, 0.001)
    proc = _cli(
        "track", tmp_path / "scene.toml", "--listen", "127.0.0.1:0", "--frames", n_frames, "--timeout", 20, "--json"
    )
    try:
        port = _listening_port(proc)
        send_packets(packets, ("127.0.0.1", port))
        stdout, stderr = proc.communicate(timeout=20)
    finally:
        proc.kill()
    assert proc.returncode == 0, stderr
    printed = [json.loads(x) for x in stdout.splitlines()]
    assert all("ts" in d for d in printed) and {d["projector"] for d in printed} == {"left", "right"}
    _compare(printed, expected)
    assert "older frames dropped" in stderr and "junk lines skipped" in stderr


def test_track_timeout_without_frames_and_scene_without_tracking(tmp_path, capsys):
    from colorstation.cli import main

    _write_scene(tmp_path)
    scene = tmp_path / "scene.toml"
    assert main(["track", str(scene), "--listen", "127.0.0.1:0", "--timeout", "0.3", "--json"]) == 1
    err = capsys.readouterr().err
    assert "listening on 127.0.0.1:" in err and "no DTrack frame received in 0.3 s" in err
    text = scene.read_text()
    scene.write_text("\n".join(x for x in text.splitlines() if not x.startswith("tracking")))
    assert main(["track", str(scene), "--listen", "127.0.0.1:0", "--json"]) == 2
    assert "no projector has a [tracking] entry" in capsys.readouterr().err


@pytest.mark.parametrize(
    "args, message",
    [
        (["replay", "--to", "127.0.0.1:9"], "replay needs TRAJ.jsonl"),
        (["replay", "t.jsonl"], "replay needs TRAJ.jsonl"),
        (["scene.toml", "--json"], "--listen HOST:PORT is required"),
        (["scene.toml", "t.jsonl", "--listen", "127.0.0.1:0", "--json"], "listening takes SCENE only"),
        (["scene.toml", "--listen", "127.0.0.1:0", "--json", "--frames", "0"], "--frames"),
    ],
)
def test_track_argument_errors(args, message, capsys):
    from colorstation.cli import main

    with pytest.raises(SystemExit) as info:
        main(["track", *args])
    assert info.value.code == 2 and message in capsys.readouterr().err


def test_track_replay_cli_sends_trajectory(tmp_path):
    poses = [f.bodies[3] for f in _body_frames(20)]
    samples = [TrajectorySample(p, t=0.01 * i, body=3) for i, p in enumerate(poses)]
    write_trajectory(tmp_path / "traj.jsonl", samples)
    with DTrackReceiver("127.0.0.1", 0) as receiver:
        host, port = receiver.address
        proc = _cli(
            "track", "replay", tmp_path / "traj.jsonl", "--to", f"{host}:{port}", "--untracked", 0.3, "--seed", 2
        )
        got = []
        deadline = time.monotonic() + 20
        while len(got) < 20 and time.monotonic() < deadline:
            frame = receiver.receive(0.5)
            if frame is not None:
                got.append(frame)
        _, stderr = proc.communicate(timeout=20)
    assert proc.returncode == 0 and "20 datagrams sent" in stderr
    assert [f.frame for f in got] == list(range(20))
    assert [f.ts for f in got] == pytest.approx([0.01 * i for i in range(20)])
    assert 0 < sum(3 in f.untracked for f in got) < 20
    for f, pose in zip(got, poses):
        if 3 in f.bodies:
            np.testing.assert_allclose(f.bodies[3].position_mm, pose.position * 1000, atol=1e-6)
            np.testing.assert_allclose(f.bodies[3].rotation, pose.rotation, atol=1e-8)


def test_mapping_from_standin_matches_listen_json_keys():
    offset = Pose(np.eye(3), [0.0, 0.0, 0.1])
    scene = SimpleNamespace(
        units_scale=1.0, projectors={"p": SimpleNamespace(tracking=SimpleNamespace(body=0, target_to_projector=offset))}
    )
    packets = plan_packets([ReplayFrame({0: Pose(np.eye(3), [1.0, 2.0, 3.0])})], rate=100.0)
    out = io.StringIO()
    with DTrackReceiver("127.0.0.1", 0) as receiver:
        send_packets(packets, receiver.address)
        assert listen(receiver, BodyMapping.from_scene(scene), out, frames=1, timeout=5.0) == 1
    line = json.loads(out.getvalue())
    assert list(line) == ["projector", "frame", "ts", "body", "quality", "rotation", "position", "tracked"]
    assert line["position"] == pytest.approx([1.0, 2.0, 3.1]) and line["ts"] == 0.0
