"""UDP receiver: frame ordering with wrap-around, latest pose per body, tracking lost."""

import socket
import threading

import numpy as np
import pytest

from colorstation.errors import TrackingError
from colorstation.poses import Pose
from colorstation.tracking.dtrack import parse_datagram
from colorstation.tracking.receiver import DTrackReceiver, FrameOrder, parse_host_port
from colorstation.tracking.replay import encode_datagram


class FakeClock:
    def __init__(self):
        self.now = 100.0

    def __call__(self):
        return self.now


def _datagram(frame, x_m=0.0, body=1):
    return encode_datagram(frame, None, {body: Pose(np.eye(3), [x_m, 0.0, 0.0])})


@pytest.fixture
def receiver():
    clock = FakeClock()
    with DTrackReceiver("127.0.0.1", 0, lost_after=0.5, restart_after=1.0, clock=clock) as r:
        r.clock = clock
        yield r


def test_frame_order_serial_arithmetic():
    order = FrameOrder(restart_window=100)
    assert [order.accept(f) for f in (10, 12, 11, 12, 13)] == [True, True, False, False, True]
    assert order.accept(None) and order.newest == 13
    order = FrameOrder(restart_window=100)
    wrap = [2**32 - 2, 2**32 - 1, 2**32 - 3, 0, 2**32 - 1, 1, 5]
    assert [order.accept(f) for f in wrap] == [True, True, False, True, False, True, True]
    # far behind the newest: a restarted tracker, followed
    assert order.accept(2**32 - 1000) and order.newest == 2**32 - 1000
    assert not order.accept(2**32 - 1001)
    order.reset()
    assert order.accept(0)


def test_reordered_and_duplicate_frames_dropped(receiver):
    taken = []
    for frame in (5, 7, 6, 7, 8, 3, 9):
        f = receiver._take(parse_datagram(_datagram(frame, x_m=frame / 1000)), receiver.clock())
        taken.append(None if f is None else f.frame)
    assert taken == [5, 7, None, None, 8, None, 9]
    s = receiver.stats
    assert (s.datagrams, s.frames, s.stale) == (7, 4, 3)
    sample = receiver.latest(1)
    assert sample.frame == 9
    np.testing.assert_allclose(sample.body.position_mm, [9.0, 0.0, 0.0])


def test_lost_after_age_and_restart_after_pause(receiver):
    clock = receiver.clock
    assert receiver.is_lost(1) and receiver.latest(1) is None
    receiver._take(parse_datagram(_datagram(500)), clock())
    assert not receiver.is_lost(1)
    clock.now += 0.4
    assert not receiver.is_lost(1)
    clock.now += 0.2
    assert receiver.is_lost(1) and receiver.is_lost(1, now=clock.now - 0.3) is False
    # lost, but within restart_after an older counter is still a late datagram
    assert receiver._take(parse_datagram(_datagram(499)), clock()) is None
    # the tracker restarted: its counter begins again at 0, after a pause
    clock.now += 0.5
    assert receiver._take(parse_datagram(_datagram(0, x_m=0.25)), clock()) is not None
    assert receiver.latest(1).frame == 0 and not receiver.is_lost(1)
    # within lost_after, an older counter is a reordered datagram
    clock.now += 0.01
    assert receiver._take(parse_datagram(_datagram(2)), clock()) is not None
    assert receiver._take(parse_datagram(_datagram(1)), clock()) is None


def test_untracked_and_junk_counted_without_update(receiver):
    clock = receiver.clock
    receiver._take(parse_datagram(_datagram(1, x_m=0.1)), clock())
    clock.now += 0.1
    data = encode_datagram(2, 0.5, {}, untracked=[1], extra_lines=[b"!!junk!!", b"3d 0"])
    frame = receiver._take(parse_datagram(data), clock())
    assert frame.untracked == (1,)
    assert receiver.latest(1).frame == 1 and receiver.latest(1).received == 100.0
    s = receiver.stats
    assert s.junk == 1 and s.ignored == 3 and "not a DTrack line" in s.last_warning  # 2 6dcal, 3d
    receiver._take(parse_datagram(b"nothing useful"), clock())
    assert receiver.stats.empty == 1


def test_udp_receive_with_timeout():
    with DTrackReceiver("127.0.0.1", 0) as r, socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as tx:
        assert r.receive(0.05) is None  # nothing sent: the read times out
        for frame in (3, 2, 4):
            tx.sendto(_datagram(frame), r.address)
        got = [r.receive(1.0) for _ in range(3)]
        assert [None if f is None else f.frame for f in got] == [3, None, 4]
        assert r.latest(1).received > 0


def test_thread_mode_calls_back_and_stops():
    seen, done = [], threading.Event()

    def on_frame(frame):
        seen.append(frame.frame)
        if len(seen) == 3:
            done.set()

    r = DTrackReceiver("127.0.0.1", 0)
    r.start(on_frame, poll_s=0.02)
    with pytest.raises(TrackingError, match="already started"):
        r.start()
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as tx:
        for frame in (10, 11, 12):
            tx.sendto(_datagram(frame), r.address)
        assert done.wait(2.0)
    r.close()
    assert seen == [10, 11, 12]
    assert not any(t.name == "dtrack-receiver" for t in threading.enumerate())


def test_bind_error_and_address_parsing():
    with DTrackReceiver("127.0.0.1", 0) as r:
        with pytest.raises(TrackingError, match="cannot listen"):
            DTrackReceiver("127.0.0.1", r.address[1])
    assert parse_host_port("127.0.0.1:5000") == ("127.0.0.1", 5000)
    assert parse_host_port("localhost:0") == ("localhost", 0)
    for bad in ("127.0.0.1", ":5000", "host:", "host:99999", "host:x"):
        with pytest.raises(TrackingError, match="HOST:PORT"):
            parse_host_port(bad)
