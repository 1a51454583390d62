"""Hostile DTrack datagrams: the parser never raises, absurd values are skipped, a forged
frame counter does not freeze tracking, and only the configured tracker is listened to."""

import random
import socket
import time

import numpy as np
import pytest

from colorstation.errors import TrackingError
from colorstation.poses import Pose
from colorstation.tracking.dtrack import MAX_POSITION_MM, parse_datagram
from colorstation.tracking.receiver import JUMP_SLACK, DTrackReceiver, FrameOrder
from colorstation.tracking.replay import encode_datagram

BODY = "[1 0.9][100 200 300 0 0 0][1 0 0 0 1 0 0 0 1]"
GOOD = f"6d 1 {BODY}"

HOSTILE = [
    ("fr " + "9" * 5000, "frame counter"),
    ("fr 4294967296", "frame counter"),
    ("fr -1", "frame counter"),
    ("6d " + "9" * 5000 + " " + BODY, "bodies"),
    ("6d 100000000 " + BODY, "bodies"),
    ("6d 1 [" + "9" * 5000 + " 0.9][0 0 0 0 0 0][1 0 0 0 1 0 0 0 1]", "id"),
    ("6d 1 [1e300 0.9][0 0 0 0 0 0][1 0 0 0 1 0 0 0 1]", "id"),
    ("6d 1 [2 1e308][0 0 0 0 0 0][1 0 0 0 1 0 0 0 1]", "quality"),
    ("6d 1 [2 1.5][0 0 0 0 0 0][1 0 0 0 1 0 0 0 1]", "quality"),
    ("6d 1 [2 0.9][1e300 0 0 0 0 0][1 0 0 0 1 0 0 0 1]", "position"),
    (f"6d 1 [2 0.9][0 {MAX_POSITION_MM * 1.01} 0 0 0 0][1 0 0 0 1 0 0 0 1]", "position"),
    ("6d 1 [2 0.9][" + "9" * 5000 + " 0 0 0 0 0][1 0 0 0 1 0 0 0 1]", "finite"),
    ("6d 1 [2 0.9][nan 0 0 0 0 0][1 0 0 0 1 0 0 0 1]", "finite"),
    ("6d 1 [2 0.9][x 0 0 0 0 0][1 0 0 0 1 0 0 0 1]", "numeric"),
    ("6d 1 [2 0.9][0 0 0 0 0 0][1e308 0 0 0 1e308 0 0 0 1e308]", "orthonormal"),
    ("ts " + "9" * 5000, "timestamp"),
    ("6d 1 " + "[" * 5000, "blocks"),
]


@pytest.mark.parametrize(("line", "word"), HOSTILE)
def test_a_hostile_line_is_skipped_with_a_warning_and_the_rest_is_kept(line, word):
    frame = parse_datagram(f"fr 7\n{line}\n{GOOD}\n".encode())
    assert frame.frame == 7 and list(frame.bodies) == [1], frame.warnings
    assert len(frame.warnings) == 1 and word in frame.warnings[0], frame.warnings
    assert len(frame.warnings[0]) < 200  # a 5,000-digit value is not copied into the message


def test_parse_datagram_never_raises_on_random_bytes():
    rng = random.Random(17)
    alphabet = b"fr6dts []\r\n0123456789.-+eE" + bytes(range(256))
    for _ in range(3000):
        data = bytes(rng.choice(alphabet) for _ in range(rng.randrange(0, 300)))
        parse_datagram(data)
    parse_datagram(b"\n" * 65535)
    parse_datagram(b"6d 1000 " + b"[1 1][0 0 0 0 0 0][1 0 0 0 1 0 0 0 1]" * 1000)


def test_a_physical_body_at_the_limits_is_kept():
    frame = parse_datagram(f"fr 1\n6d 1 [3 1.0][{MAX_POSITION_MM} -5000 0 0 0 0][1 0 0 0 1 0 0 0 1]".encode())
    assert frame.warnings == () and frame.bodies[3].quality == 1.0


def test_an_implausible_jump_is_a_restart_not_the_newest():
    order = FrameOrder()
    assert order.accept(100, None)
    assert order.accept(101, 1 / 60)
    assert order.accept(101 + JUMP_SLACK, 1 / 60)  # a few datagrams lost: still in order
    newest = order.newest
    assert order.accept(newest + 500, 1 / 60) and order.jumps == 1  # forged: used once ...
    assert order.newest is None
    assert order.accept(newest + 1, 1 / 60) and order.newest == newest + 1  # ... the tracker goes on
    assert order.accept(newest + 2 + 3000, 10.0) and order.jumps == 1  # after 10 s silence 3,000 frames are fine


def _datagram(frame, x_m):
    return encode_datagram(frame, None, {1: Pose(np.eye(3), [x_m, 0.0, 0.0])})


def test_a_forged_frame_counter_does_not_freeze_tracking():
    now = [100.0]
    with DTrackReceiver("127.0.0.1", 0, clock=lambda: now[0]) as receiver:
        accepted = []
        for k in range(60):
            now[0] += 1 / 60
            frame = 1000 + k
            if receiver._take(parse_datagram(_datagram(frame, 0.001 * k)), now[0]) is not None:
                accepted.append(frame)
            if k % 10 == 5:  # a forged datagram 600 frames ahead, six times a second
                receiver._take(parse_datagram(_datagram(frame + 600, 9.0)), now[0])
        assert accepted == [1000 + k for k in range(60)]
        assert receiver.latest(1).frame == 1059 and receiver.stats.jumps == 6


def test_only_the_configured_tracker_is_listened_to():
    with (
        DTrackReceiver("127.0.0.1", 0, tracker="127.0.0.2") as receiver,
        socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sender,
    ):
        sender.sendto(_datagram(5, 0.1), receiver.address)  # from 127.0.0.1: not the tracker
        assert receiver.receive(2.0) is None
        assert (receiver.stats.foreign, receiver.stats.frames, receiver.latest(1)) == (1, 0, None)
    with (
        DTrackReceiver("127.0.0.1", 0, tracker="localhost") as receiver,
        socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sender,
    ):
        sender.sendto(_datagram(5, 0.1), receiver.address)
        assert receiver.receive(2.0).frame == 5 and receiver.stats.foreign == 0


def test_an_unknown_tracker_name_is_a_clear_error():
    t0 = time.monotonic()
    with pytest.raises(TrackingError, match="cannot resolve the tracker 'no-such-tracker.invalid'"):
        DTrackReceiver("127.0.0.1", 0, tracker="no-such-tracker.invalid")
    assert time.monotonic() - t0 < 30
