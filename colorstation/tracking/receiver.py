"""UDP receiver of DTrack2 ASCII frames: ordering, latest pose per body, tracking lost.

UDP may reorder and duplicate datagrams, so a frame whose counter is not
newer than the newest one accepted is dropped. Counters are compared in
serial-number arithmetic modulo 2³² (RFC 1982), so the wrap from
4294967295 to 0 is a step forward. A frame more than ``restart_window``
frames *behind* the newest is taken as a restarted tracker (counter reset)
and accepted; reordering never delays a datagram by that many frames.
Likewise, after ``restart_after`` seconds without an accepted frame the order
is forgotten, so a tracker restarted after a pause is followed at once.
A datagram without ``fr`` line cannot be ordered and is accepted as it comes.

A counter far *ahead* of the newest is no newer frame either: a tracker cannot
have sent more than ``JUMP_SLACK + MAX_RATE_HZ · elapsed`` frames since the newest
arrived. Such a jump (a forged datagram, a tracker restarted at another counter)
is accepted as a restart, but does not become the newest: the order is forgotten,
so the tracker's next real frame is accepted too instead of looking older than
the forged one until ``restart_after``. With ``tracker=HOST`` only datagrams from
that address are taken in at all (the others are counted in ``foreign``).

Every socket read has a timeout; the receiver runs either in the caller's
loop (:meth:`DTrackReceiver.receive`) or in its own thread
(:meth:`DTrackReceiver.start`).
"""

from __future__ import annotations

import dataclasses
import socket
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

from colorstation.errors import TrackingError
from colorstation.tracking.dtrack import FRAME_MODULUS, Body6D, DTrackFrame, parse_datagram

#: Largest DTrack datagram accepted, bytes (the UDP maximum).
MAX_DATAGRAM = 65535
#: Receive buffer asked for, bytes (the kernel caps it at net.core.rmem_max):
#: a few seconds of 60 Hz datagrams while the caller is busy.
RECEIVE_BUFFER = 1 << 22
#: A frame this many frames behind the newest means the tracker restarted
#: (about 17 s at 60 Hz; UDP reordering spans a few frames at most).
RESTART_WINDOW = 1000
#: Default age after which a body counts as lost, s (15 frames at 60 Hz).
LOST_AFTER_S = 0.25
#: Silence after which the frame order is forgotten, s (a tracker restart
#: takes seconds; a reordered datagram is late by milliseconds).
RESTART_AFTER_S = 2.0
#: Highest frame rate a DTrack2 system runs at, Hz (ARTTRACK cameras: up to 300 Hz).
MAX_RATE_HZ = 300.0
#: Frames a counter may run ahead of the newest at once on top of the elapsed time's
#: worth: a few datagrams lost in a row (UDP loss comes in short bursts).
JUMP_SLACK = 10


def parse_host_port(text: str) -> tuple[str, int]:
    """Split ``"HOST:PORT"`` (IPv4 address or host name) into ``(host, port)``.

    Raises
    ------
    TrackingError
        If the port is missing or not 0…65535.
    """
    host, sep, port = text.rpartition(":")
    if not sep or not host or not port.isdigit() or int(port) > 65535:
        raise TrackingError(f"'{text}' is not HOST:PORT", key="address", expected="e.g. 127.0.0.1:5000 (port 0…65535)")
    return host, int(port)


def resolve_tracker(host: str) -> str:
    """The IPv4 address of the tracker ``host`` (an address or a name), as ``recvfrom`` reports it."""
    try:
        return socket.gethostbyname(host)
    except OSError as exc:
        raise TrackingError(
            f"cannot resolve the tracker {host!r}: {exc}", key="tracker", expected="the tracker's IPv4 address or name"
        ) from None


class FrameOrder:
    """Decides whether a frame counter is newer than the newest accepted one.

    Parameters
    ----------
    restart_window : int
        A counter more than this many frames behind the newest is accepted as
        a tracker restart.
    max_rate_hz, jump_slack : float, int
        A counter more than ``jump_slack + max_rate_hz · elapsed`` frames ahead is an
        implausible jump: accepted as a restart, not as the newest (see the module).
    """

    def __init__(self, restart_window: int = RESTART_WINDOW, max_rate_hz: float = MAX_RATE_HZ, jump_slack=JUMP_SLACK):
        self.restart_window = restart_window
        self.max_rate_hz, self.jump_slack = max_rate_hz, jump_slack
        self.newest: int | None = None
        self.jumps = 0

    def reset(self) -> None:
        """Forget the newest frame; the next counter is accepted whatever it is."""
        self.newest = None

    def accept(self, frame: int | None, elapsed: float | None = None) -> bool:
        """True when ``frame`` is to be used; it then becomes the newest unless it jumped.

        ``elapsed``: seconds since the newest was accepted (None: no jump check)."""
        if frame is None:
            return True
        if self.newest is not None:
            ahead = (frame - self.newest) % FRAME_MODULUS
            behind = FRAME_MODULUS - ahead
            if ahead == 0 or (ahead >= FRAME_MODULUS // 2 and behind <= self.restart_window):
                return False
            if ahead < FRAME_MODULUS // 2 and elapsed is not None:
                if ahead > self.jump_slack + self.max_rate_hz * max(elapsed, 0.0):
                    self.jumps += 1
                    self.newest = None
                    return True
        self.newest = frame
        return True


@dataclass(frozen=True)
class BodySample:
    """The latest pose of one body and when it arrived.

    Attributes
    ----------
    body : Body6D
        Id, quality, position (mm) and rotation as parsed.
    frame : int or None
        Frame counter of the datagram.
    ts : float or None
        Tracker timestamp of the datagram, s.
    received : float
        Receive time on the receiver's clock (``time.monotonic``), s.
    """

    body: Body6D
    frame: int | None
    ts: float | None
    received: float


@dataclass(frozen=True)
class ReceiverStats:
    """Counters since the receiver was made.

    ``datagrams`` received; ``frames`` accepted; ``stale`` dropped as older than
    (or equal to) the newest; ``empty`` datagrams without frame counter or
    ``6d`` line; ``junk`` lines and bodies skipped (``last_warning`` is the
    latest message); ``ignored`` lines of unknown type; ``jumps`` frames whose
    counter jumped implausibly far ahead (taken as restarts); ``foreign``
    datagrams from another address than the configured tracker (dropped).
    """

    jumps: int = 0
    foreign: int = 0
    datagrams: int = 0
    frames: int = 0
    stale: int = 0
    empty: int = 0
    junk: int = 0
    ignored: int = 0
    last_warning: str | None = None


class DTrackReceiver:
    """Receives DTrack2 ASCII datagrams on a UDP port.

    Parameters
    ----------
    host, port : str, int
        Address to bind; port 0 picks a free port (see :attr:`address`).
    lost_after : float
        Age in s after which a body's pose counts as lost.
    restart_window : int
        See :class:`FrameOrder`.
    restart_after : float
        Seconds without an accepted frame after which any counter is accepted.
    clock : callable
        Time source in s for receive times (default ``time.monotonic``).
    tracker : str, optional
        Host (IPv4 address or name) of the tracker: datagrams from any other
        address are dropped. None takes datagrams from anyone who reaches the port.

    Raises
    ------
    TrackingError
        If the address cannot be bound or ``tracker`` cannot be resolved.
    """

    def __init__(
        self,
        host: str,
        port: int,
        *,
        lost_after: float = LOST_AFTER_S,
        restart_window: int = RESTART_WINDOW,
        restart_after: float = RESTART_AFTER_S,
        clock: Callable[[], float] = time.monotonic,
        tracker: str | None = None,
    ):
        self.tracker = None if tracker is None else resolve_tracker(tracker)
        self.lost_after = lost_after
        self.restart_after = restart_after
        self._clock = clock
        self._order = FrameOrder(restart_window)
        self._latest: dict[int, BodySample] = {}
        self._last_accepted: float | None = None
        self._stats = ReceiverStats()
        self._lock = threading.Lock()
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self._socket = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._socket.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, RECEIVE_BUFFER)
        try:
            self._socket.bind((host, port))
        except OSError as exc:
            self._socket.close()
            raise TrackingError(
                f"cannot listen on {host}:{port}: {exc.strerror or exc}",
                key="address",
                expected="a free local UDP port",
            ) from None

    @property
    def address(self) -> tuple[str, int]:
        """The bound ``(host, port)``."""
        return self._socket.getsockname()[:2]

    @property
    def stats(self) -> ReceiverStats:
        with self._lock:
            return self._stats

    def receive(self, timeout: float) -> DTrackFrame | None:
        """Wait up to ``timeout`` s for one datagram and take it in.

        Returns the parsed frame when it is accepted (newer than the newest,
        with content); None on timeout or when the datagram was dropped.
        """
        self._socket.settimeout(max(timeout, 1e-3))
        try:
            data, sender = self._socket.recvfrom(MAX_DATAGRAM)
        except TimeoutError:
            return None
        if self.tracker is not None and sender[0] != self.tracker:
            with self._lock:
                self._stats = dataclasses.replace(
                    self._stats, datagrams=self._stats.datagrams + 1, foreign=self._stats.foreign + 1
                )
            return None
        return self._take(parse_datagram(data), self._clock())

    def _take(self, frame: DTrackFrame, received: float) -> DTrackFrame | None:
        with self._lock:
            s = self._stats
            changes = dict(
                datagrams=s.datagrams + 1,
                junk=s.junk + len(frame.warnings),
                ignored=s.ignored + frame.ignored,
                last_warning=frame.warnings[-1] if frame.warnings else s.last_warning,
            )
            if self._last_accepted is not None and received - self._last_accepted > self.restart_after:
                self._order.reset()
            elapsed = None if self._last_accepted is None else received - self._last_accepted
            jumps = self._order.jumps
            accepted = frame.has_content and self._order.accept(frame.frame, elapsed)
            changes["jumps"] = s.jumps + self._order.jumps - jumps
            if not frame.has_content:
                changes["empty"] = s.empty + 1
            elif not accepted:
                changes["stale"] = s.stale + 1
            else:
                changes["frames"] = s.frames + 1
                self._last_accepted = received
                for body in frame.bodies.values():
                    self._latest[body.id] = BodySample(body, frame.frame, frame.ts, received)
            self._stats = dataclasses.replace(s, **changes)
        return frame if accepted else None

    def latest(self, body_id: int) -> BodySample | None:
        """The newest sample of a body, or None if it was never tracked."""
        with self._lock:
            return self._latest.get(body_id)

    def is_lost(self, body_id: int, now: float | None = None) -> bool:
        """True when the body was never tracked or its pose is older than ``lost_after``."""
        sample = self.latest(body_id)
        now = self._clock() if now is None else now
        return sample is None or now - sample.received > self.lost_after

    def start(self, on_frame: Callable[[DTrackFrame], None] | None = None, poll_s: float = 0.05) -> None:
        """Receive in a background thread until :meth:`close`.

        ``on_frame`` is called from that thread with every accepted frame.
        ``poll_s`` is the socket timeout, s, i.e. how fast :meth:`close` is noticed.
        """
        if self._thread is not None:
            raise TrackingError("receiver already started")

        def loop():
            while not self._stop.is_set():
                try:
                    frame = self.receive(poll_s)
                except OSError:
                    return  # socket closed under us
                if frame is not None and on_frame is not None:
                    on_frame(frame)

        self._thread = threading.Thread(target=loop, name="dtrack-receiver", daemon=True)
        self._thread.start()

    def close(self) -> None:
        """Stop the thread (if any) and close the socket."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5.0)
            self._thread = None
        self._socket.close()

    def __enter__(self) -> DTrackReceiver:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
