"""Trajectories (JSON Lines) and a DTrack2 ASCII UDP sender that replays them.

A trajectory file holds one pose a line, ``{"rotation": 3x3, "position": 3}``
(docs/formats.md), optionally with ``"t"`` (s) and ``"body"`` (tracking body
id). For replay the poses are tracking-body poses in room coordinates,
**metres**; the sender writes them in mm as the tracker does.

The sender can degrade the stream the way a network and a tracker do: lost
datagrams, reordered datagrams, bodies reported untracked (quality −1) and
junk lines. Every choice is drawn from a seeded generator, and the planned
:class:`Packet` list says exactly what each datagram carries, so tests can
compare what a receiver printed with what was sent.
"""

from __future__ import annotations

import json
import math
import socket
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from colorstation.errors import ColorstationError, TrackingError
from colorstation.poses import Pose, pose_from_dict
from colorstation.tracking.dtrack import FRAME_MODULUS

#: Lines the sender mixes in as junk: free text, broken known lines, bytes
#: that are not ASCII, and valid lines of types a pose receiver ignores.
JUNK_LINES = (
    b"hello from a broken switch",
    b"6d 2 [0 1.000][1.0 2.0",
    b"fr twelve",
    b"ts --",
    b"6d 1 [0 1.000][1 2 3 0 0 0][2 0 0 0 2 0 0 0 2]",
    b"\xff\xfe\x00garbage",
    b"6dcal 7",
    b"3d 1 [5 1.000][100.0 200.0 300.0]",
    b"6df2 1 1 [0 1.000 3 2][0 0 0][1 0 0 0 1 0 0 0 1][0 0 0][0.0 0.0]",
    b"gl 0",
)


@dataclass(frozen=True)
class TrajectorySample:
    """One line of a trajectory: a pose, optionally its time (s) and body id."""

    pose: Pose
    t: float | None = None
    body: int | None = None

    def to_dict(self) -> dict:
        data = self.pose.to_dict()
        if self.t is not None:
            data["t"] = self.t
        if self.body is not None:
            data["body"] = self.body
        return data


def read_trajectory(path: str | Path) -> list[TrajectorySample]:
    """Read a JSON Lines trajectory; blank lines are skipped.

    Raises
    ------
    TrackingError
        With the file and line number, for a line that is not JSON, a pose,
        a finite ``t`` or an integer ``body`` ≥ 0.
    """
    path = Path(path)
    try:
        text = path.read_text()
    except FileNotFoundError:
        raise TrackingError("file not found", file=path, expected="a trajectory (JSON Lines)") from None
    except UnicodeDecodeError:
        raise TrackingError("not a text file", file=path, expected="a trajectory (JSON Lines)") from None
    samples = []
    for number, line in enumerate(text.splitlines(), start=1):
        if not line.strip():
            continue
        key = f"line {number}"
        try:
            data = json.loads(line)
            pose = pose_from_dict(data)
        except json.JSONDecodeError as exc:
            raise TrackingError(f"not valid JSON: {exc.msg}", file=path, key=key) from None
        except ColorstationError as exc:
            raise TrackingError(
                exc.message, file=path, key=f"{key}: {exc.key or 'pose'}", expected=exc.expected
            ) from None
        t, body = data.get("t"), data.get("body")
        if t is not None and (isinstance(t, bool) or not isinstance(t, (int, float)) or not math.isfinite(t)):
            raise TrackingError(f"t = {t!r}", file=path, key=f"{key}: t", expected="seconds, a finite number")
        if body is not None and (isinstance(body, bool) or not isinstance(body, int) or body < 0):
            raise TrackingError(f"body = {body!r}", file=path, key=f"{key}: body", expected="a body id, integer ≥ 0")
        samples.append(TrajectorySample(pose, None if t is None else float(t), body))
    return samples


def write_trajectory(path: str | Path, samples: Iterable[TrajectorySample]) -> None:
    """Write samples as JSON Lines (the inverse of :func:`read_trajectory`)."""
    Path(path).write_text("".join(json.dumps(s.to_dict()) + "\n" for s in samples))


@dataclass(frozen=True)
class ReplayFrame:
    """Bodies that the tracker sees at one instant: id → pose (metres), time s or None."""

    bodies: dict[int, Pose]
    t: float | None = None


def frames_from_trajectory(samples: Sequence[TrajectorySample], default_body: int = 0) -> list[ReplayFrame]:
    """Group samples into frames: consecutive samples with the same ``t`` and
    different bodies make one frame; a sample without ``t`` is a frame alone.
    Samples without ``body`` use ``default_body``."""
    frames: list[ReplayFrame] = []
    for s in samples:
        body = default_body if s.body is None else s.body
        last = frames[-1] if frames else None
        if last is not None and s.t is not None and last.t == s.t and body not in last.bodies:
            last.bodies[body] = s.pose
        else:
            frames.append(ReplayFrame({body: s.pose}, s.t))
    return frames


@dataclass(frozen=True)
class Packet:
    """One planned datagram and what it carries.

    Attributes
    ----------
    data : bytes
        The datagram.
    frame : int
        Its ``fr`` counter.
    send_at : float
        Send time relative to the start of the replay, s.
    tracked : dict[int, Pose]
        Bodies sent tracked, with their pose in metres.
    untracked : tuple[int, ...]
        Bodies sent with quality −1.
    """

    data: bytes
    frame: int
    send_at: float
    tracked: dict[int, Pose] = field(default_factory=dict)
    untracked: tuple[int, ...] = ()


def encode_datagram(
    frame: int,
    ts: float | None,
    tracked: dict[int, Pose],
    untracked: Sequence[int] = (),
    quality: float = 1.0,
    extra_lines: Sequence[bytes] = (),
) -> bytes:
    """Encode one DTrack2 ASCII datagram (layout of docs/tracking.md).

    Positions are written in mm with 6 decimals (1 nm), matrices column-major
    with 9 decimals; the three angles are written as 0 (receivers use the
    matrix). Untracked bodies get quality −1, zero position and a zero matrix.
    ``extra_lines`` are appended as they are.
    """
    blocks = []
    for body_id, pose in sorted(tracked.items()):
        s = pose.position * 1000.0
        b = pose.rotation.T.reshape(9)  # b[i + 3 j] = R[i][j]
        blocks.append(
            f"[{body_id} {quality:.3f}][{s[0]:.6f} {s[1]:.6f} {s[2]:.6f} 0 0 0][{' '.join(f'{v:.9f}' for v in b)}]"
        )
    for body_id in sorted(untracked):
        blocks.append(f"[{body_id} -1.000][0 0 0 0 0 0][0 0 0 0 0 0 0 0 0]")
    lines = [f"fr {frame}"]
    if ts is not None:
        lines.append(f"ts {ts:.6f}")
    lines.append(f"6dcal {len(tracked) + len(untracked)}")
    lines.append(f"6d {len(blocks)} " + " ".join(blocks))
    return "\r\n".join(lines).encode("ascii") + b"\r\n" + b"".join(x + b"\r\n" for x in extra_lines)


def plan_packets(
    frames: Sequence[ReplayFrame],
    *,
    rate: float | None = 60.0,
    loss: float = 0.0,
    reorder: float = 0.0,
    untracked: float = 0.0,
    junk: float = 0.0,
    seed: int | None = None,
    start_frame: int = 0,
) -> list[Packet]:
    """Plan the datagrams of a replay.

    Parameters
    ----------
    frames : sequence of ReplayFrame
        What the tracker sees, in order.
    rate : float or None
        Frames per second; None uses the frames' ``t`` (all must have one).
    loss : float
        Probability 0…1 that a datagram is not sent (its counter is used up).
    reorder : float
        Probability 0…1 that a datagram is swapped with the next one sent.
    untracked : float
        Probability 0…1, per body and frame, that the body is sent with quality −1.
    junk : float
        Probability 0…1 per datagram that one of :data:`JUNK_LINES` is added.
    seed : int, optional
        Seed of the generator behind every random choice.
    start_frame : int
        Counter of the first frame; counters wrap modulo 2³².

    Returns
    -------
    list of Packet
        In sending order, ``send_at`` non-decreasing.
    """
    for name, p in (("loss", loss), ("reorder", reorder), ("untracked", untracked), ("junk", junk)):
        if not 0.0 <= p <= 1.0:
            raise TrackingError(f"{name} = {p}", key=name, expected="a probability 0…1")
    if rate is None:
        if any(f.t is None for f in frames):
            raise TrackingError("frames without 't' need a rate", key="rate", expected="a rate in Hz")
        t0 = frames[0].t if frames else 0.0
        times = [f.t - t0 for f in frames]
    elif rate > 0:
        times = [i / rate for i in range(len(frames))]
    else:
        raise TrackingError(f"rate = {rate}", key="rate", expected="frames per second > 0")
    rng = np.random.default_rng(seed)
    packets = []
    for i, (f, send_at) in enumerate(zip(frames, times)):
        counter = (start_frame + i) % FRAME_MODULUS
        off = {b for b in f.bodies if rng.random() < untracked}
        tracked = {b: p for b, p in f.bodies.items() if b not in off}
        extra = [JUNK_LINES[rng.integers(len(JUNK_LINES))]] if rng.random() < junk else []
        ts = f.t if f.t is not None else send_at
        data = encode_datagram(counter, ts, tracked, sorted(off), extra_lines=extra)
        if rng.random() >= loss:
            packets.append(Packet(data, counter, send_at, tracked, tuple(sorted(off))))
    i = 0
    while i < len(packets) - 1:
        if rng.random() < reorder:
            a, b = packets[i], packets[i + 1]
            packets[i] = Packet(b.data, b.frame, a.send_at, b.tracked, b.untracked)
            packets[i + 1] = Packet(a.data, a.frame, b.send_at, a.tracked, a.untracked)
            i += 2
        else:
            i += 1
    return packets


def send_packets(
    packets: Sequence[Packet],
    address: tuple[str, int],
    *,
    clock: Callable[[], float] = time.monotonic,
    sleep: Callable[[float], None] = time.sleep,
) -> int:
    """Send packets over UDP at their ``send_at`` times; returns the number sent.

    Raises
    ------
    TrackingError
        If a datagram cannot be sent (bad host, network down).
    """
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        start = clock()
        for packet in packets:
            delay = start + packet.send_at - clock()
            if delay > 0:
                sleep(delay)
            try:
                sock.sendto(packet.data, address)
            except OSError as exc:
                raise TrackingError(
                    f"cannot send to {address[0]}:{address[1]}: {exc.strerror or exc}", key="address"
                ) from None
    return len(packets)
