"""Trajectory JSON Lines and the DTrack2 sender: round trips, degradations, pacing."""

import json
import socket

import numpy as np
import pytest

from colorstation.errors import TrackingError
from colorstation.poses import Pose, look_at
from colorstation.tracking.dtrack import parse_datagram
from colorstation.tracking.replay import (
    ReplayFrame,
    TrajectorySample,
    encode_datagram,
    frames_from_trajectory,
    plan_packets,
    read_trajectory,
    send_packets,
    write_trajectory,
)


def _poses(n, seed=0):
    rng = np.random.default_rng(seed)
    return [look_at(rng.uniform(-2, 2, 3), rng.uniform(-0.5, 0.5, 3)) for _ in range(n)]


def test_trajectory_round_trip(tmp_path):
    poses = _poses(4)
    samples = [
        TrajectorySample(poses[0]),
        TrajectorySample(poses[1], t=0.5),
        TrajectorySample(poses[2], body=3),
        TrajectorySample(poses[3], t=1, body=0),
    ]
    path = tmp_path / "traj.jsonl"
    write_trajectory(path, samples)
    assert len(path.read_text().splitlines()) == 4
    back = read_trajectory(path)
    for a, b in zip(samples, back):
        assert (a.t, a.body) == (b.t, b.body)
        np.testing.assert_allclose(b.pose.rotation, a.pose.rotation, atol=1e-15)
        np.testing.assert_array_equal(b.pose.position, a.pose.position)


@pytest.mark.parametrize(
    "line, key",
    [
        ("{not json", "line 2"),
        ('{"position": [0, 0, 0]}', "line 2: rotation"),
        ('{"rotation": [[2,0,0],[0,1,0],[0,0,1]], "position": [0, 0, 0]}', "line 2: rotation"),
        ('{"rotation": [[1,0,0],[0,1,0],[0,0,1]], "position": [0, 0]}', "line 2: position"),
        ('{"rotation": [[1,0,0],[0,1,0],[0,0,1]], "position": [0, 0, 0], "t": "now"}', "line 2: t"),
        ('{"rotation": [[1,0,0],[0,1,0],[0,0,1]], "position": [0, 0, 0], "body": -1}', "line 2: body"),
        ('{"rotation": [[1,0,0],[0,1,0],[0,0,1]], "position": [0, 0, 0], "body": 1.5}', "line 2: body"),
        ("[1, 2, 3]", "line 2"),
    ],
)
def test_trajectory_errors_name_file_and_line(tmp_path, line, key):
    path = tmp_path / "bad.jsonl"
    good = json.dumps(Pose(np.eye(3), [0, 0, 0]).to_dict())
    path.write_text(good + "\n" + line + "\n\n")
    with pytest.raises(TrackingError) as info:
        read_trajectory(path)
    assert info.value.file == str(path) and info.value.key.startswith(key)
    with pytest.raises(TrackingError, match="not found"):
        read_trajectory(tmp_path / "missing.jsonl")


def test_frames_grouped_by_time_and_body():
    p = _poses(5)
    samples = [
        TrajectorySample(p[0], t=0.0, body=0),
        TrajectorySample(p[1], t=0.0, body=1),
        TrajectorySample(p[2], t=0.0, body=1),
        TrajectorySample(p[3]),
        TrajectorySample(p[4]),
    ]
    frames = frames_from_trajectory(samples, default_body=7)
    assert [sorted(f.bodies) for f in frames] == [[0, 1], [1], [7], [7]]
    assert frames[1].bodies[1] is p[2]


def test_encode_parse_round_trip():
    poses = _poses(3, seed=2)
    data = encode_datagram(4294967295, 12.25, {0: poses[0], 9: poses[1]}, untracked=[4])
    f = parse_datagram(data)
    assert (f.frame, f.ts, f.untracked, f.warnings) == (4294967295, 12.25, (4,), ())
    for body_id, pose in ((0, poses[0]), (9, poses[1])):
        np.testing.assert_allclose(f.bodies[body_id].position_mm, pose.position * 1000, atol=1e-6)
        np.testing.assert_allclose(f.bodies[body_id].rotation, pose.rotation, atol=1e-9)


def test_plan_degradations_are_seeded_and_described():
    frames = [ReplayFrame({0: p, 1: p}) for p in _poses(400, seed=3)]
    plan = plan_packets(
        frames, rate=100.0, loss=0.2, reorder=0.2, untracked=0.2, junk=0.5, seed=11, start_frame=2**32 - 10
    )
    again = plan_packets(
        frames, rate=100.0, loss=0.2, reorder=0.2, untracked=0.2, junk=0.5, seed=11, start_frame=2**32 - 10
    )
    assert [p.data for p in plan] == [p.data for p in again]
    assert 260 < len(plan) < 360  # about 20 % lost
    counters = [p.frame for p in plan]
    assert set(counters) <= set(range(2**32 - 10, 2**32)) | set(range(390))  # wraps to 0
    assert min(counters) < 10 and max(counters) >= 2**32 - 10
    unwrapped = [(c - (2**32 - 10)) % 2**32 for c in counters]
    assert sum(b < a for a, b in zip(unwrapped, unwrapped[1:])) > 20  # reordered
    times = [p.send_at for p in plan]
    assert times == sorted(times)
    n_untracked = sum(len(p.untracked) for p in plan)
    assert 0.1 < n_untracked / (2 * len(plan)) < 0.3
    junk = 0
    for p in plan:
        f = parse_datagram(p.data)
        assert f.frame == p.frame and sorted(f.bodies) == sorted(p.tracked)
        assert f.untracked == p.untracked
        junk += bool(f.warnings) or f.ignored > 1
    assert 0.35 < junk / len(plan) < 0.65


def test_plan_timing_from_t_and_errors():
    p = _poses(3)
    frames = [ReplayFrame({0: p[0]}, 10.0), ReplayFrame({0: p[1]}, 10.5), ReplayFrame({0: p[2]}, 12.0)]
    assert [x.send_at for x in plan_packets(frames, rate=None)] == [0.0, 0.5, 2.0]
    assert parse_datagram(plan_packets(frames, rate=None)[1].data).ts == 10.5
    with pytest.raises(TrackingError, match="need a rate"):
        plan_packets([ReplayFrame({0: p[0]})], rate=None)
    with pytest.raises(TrackingError, match="rate"):
        plan_packets(frames, rate=0)
    with pytest.raises(TrackingError, match="probability"):
        plan_packets(frames, loss=1.5)


def test_send_paced_to_loopback():
    frames = [ReplayFrame({0: p}) for p in _poses(5)]
    plan = plan_packets(frames, rate=50.0)
    now, slept = [0.0], []

    def clock():  # each reading costs 1 ms
        now[0] += 0.001
        return now[0]

    def sleep(s):
        slept.append(s)
        now[0] += s

    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as rx:
        rx.bind(("127.0.0.1", 0))
        rx.settimeout(1.0)
        assert send_packets(plan, rx.getsockname(), clock=clock, sleep=sleep) == 5
        got = [rx.recv(65535) for _ in range(5)]
    assert got == [p.data for p in plan]
    assert slept == pytest.approx([0.018, 0.019, 0.019, 0.019])  # on schedule, not drifting
    with pytest.raises(TrackingError, match="cannot send"):
        send_packets(plan[:1], ("256.0.0.1", 9))
