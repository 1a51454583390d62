"""Pure parser of ART DTrack2 ASCII datagrams (one UDP datagram = one frame).

A datagram holds lines separated by CR and/or LF. Three line types are read:

- ``fr <uint>``: frame counter (unsigned 32 bit, wraps to 0).
- ``ts <double>``: timestamp in seconds (meaning set by the tracker), or
  ``ts2 <sec> <usec> <latency>`` (DTrack3): timestamp ``sec + usec·10⁻⁶``;
  the latency (µs) is not used.
- ``6d <n> [id qu][sx sy sz eta theta phi][b0 … b8]`` repeated ``n`` times:
  body id (0-based, as in the packet), quality 0…1 (−1 = not tracked),
  position in **mm** in room coordinates, three angles (skipped: their
  convention is unconfirmed, the matrix is authoritative) and the rotation
  matrix **column-major**, ``b[i + 3·j] = R[i][j]``, with
  ``loc_room = R · p_body + s``.

Any other line type (``6dcal``, ``6df2``, ``3d``, ``gl``, …) is ignored, as the
DTrack SDK does. A line that is neither (non-ASCII bytes, free text, a broken
``fr``/``ts``/``6d`` line, a counter of thousands of digits, a body whose matrix
is not a rotation, whose quality is above 1 or whose position is farther than
:data:`MAX_POSITION_MM` from the room's origin) is skipped and reported in
:attr:`DTrackFrame.warnings`; the parser never raises, whatever the bytes.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field

import numpy as np

from colorstation.errors import PoseError
from colorstation.poses import validate_rotation

#: DTrack frame counters are unsigned 32-bit integers.
FRAME_MODULUS = 2**32
#: Farthest plausible body position from the room's origin, mm: tracking rooms span
#: metres to tens of metres; a kilometre is a corrupt or forged datagram.
MAX_POSITION_MM = 1.0e5
#: Most bodies one ``6d`` line may announce (DTrack2 tracks a few dozen at most).
MAX_BODIES = 1000
#: Largest body id accepted (DTrack ids are small 0-based indices).
MAX_BODY_ID = 2**31 - 1

_LINE_SPLIT = re.compile(rb"[\r\n]+")
# A DTrack line: a lowercase type token, then numbers and brackets only.
_DTRACK_LINE = re.compile(r"^[0-9a-z]+[ \t]+[-+0-9.eE\[\] \t]+$")
_BLOCK = re.compile(r"\[([^\[\]]*)\]")


@dataclass(frozen=True)
class Body6D:
    """One tracked 6DOF body of a ``6d`` line.

    Attributes
    ----------
    id : int
        Body id as in the packet (0-based).
    quality : float
        Tracking quality, 0…1.
    position_mm : (3,) float64
        Body origin in room coordinates, mm.
    rotation : (3, 3) float64
        Room-from-body rotation (columns are the body axes in room
        coordinates), re-orthonormalised.
    """

    id: int
    quality: float
    position_mm: np.ndarray
    rotation: np.ndarray


@dataclass(frozen=True)
class DTrackFrame:
    """The content of one datagram.

    Attributes
    ----------
    frame : int or None
        Frame counter of the ``fr`` line; None when the datagram has none.
    ts : float or None
        Timestamp of the ``ts`` line, s; None when absent.
    bodies : dict[int, Body6D]
        Tracked bodies (quality ≥ 0) by id.
    untracked : tuple[int, ...]
        Ids listed with quality < 0 (not tracked in this frame).
    warnings : tuple[str, ...]
        One message per skipped junk line or body.
    ignored : int
        Number of lines of unknown type (ignored by design, not junk).
    """

    frame: int | None
    ts: float | None
    bodies: dict[int, Body6D] = field(default_factory=dict)
    untracked: tuple[int, ...] = ()
    warnings: tuple[str, ...] = ()
    ignored: int = 0

    @property
    def has_content(self) -> bool:
        """True when the datagram held a frame counter or a ``6d`` line."""
        return self.frame is not None or bool(self.bodies) or bool(self.untracked)


class _LineError(ValueError):
    """A known line type that does not follow its layout."""


def _numbers(text: str, count: int, what: str) -> list[float]:
    """The first ``count`` numbers of a ``[...]`` block; surplus is ignored (SDK)."""
    parts = text.split()
    if len(parts) < count:
        raise _LineError(f"{what} has {len(parts)} values, needs {count}")
    try:
        values = [float(p) for p in parts[:count]]
    except ValueError:
        raise _LineError(f"{what} is not numeric: [{text[:60]}]") from None
    if not all(math.isfinite(v) for v in values):
        raise _LineError(f"{what} is not finite: [{text[:60]}]")
    return values


def _parse_frame_counter(args: str) -> int:
    """First value of an ``fr`` line (surplus ignored, as the SDK does)."""
    first = args.split()[0] if args.split() else ""
    # a length check first: int() of thousands of digits raises (and costs) before any range check
    if not first.isdigit() or len(first) > 10 or int(first) >= FRAME_MODULUS:
        raise _LineError(f"'fr {args[:40]}' is not an unsigned 32-bit frame counter")
    return int(first)


def _parse_timestamp(args: str) -> float:
    """First value of a ``ts`` line, s (surplus ignored, as the SDK does)."""
    try:
        ts = float(args.split()[0]) if args.split() else math.nan
    except ValueError:
        ts = math.nan
    if not math.isfinite(ts):
        raise _LineError(f"'ts {args[:40]}' is not a timestamp in seconds")
    return ts


def _parse_timestamp2(args: str) -> float:
    """``ts2 <sec> <usec> <latency>``: the timestamp sec + usec·10⁻⁶, s (latency not used)."""
    parts = args.split()
    if len(parts) < 2 or not (parts[0].isdigit() and parts[1].isdigit()) or int(parts[1]) >= 1_000_000:
        raise _LineError(f"'ts2 {args[:40]}' is not 'ts2 <seconds> <microseconds> <latency>'")
    return int(parts[0]) + int(parts[1]) * 1e-6


def _parse_6d(args: str) -> list[tuple[int, float, str, str]]:
    """Split a ``6d`` line into raw bodies ``(id, qu, position block, matrix block)``."""
    head, rest = (args.split(None, 1) + ["", ""])[:2]
    if not head.isdigit():
        raise _LineError(f"'6d {args[:40]}' has no body count")
    if len(head) > len(str(MAX_BODIES)) or int(head) > MAX_BODIES:
        raise _LineError(f"6d line announces {head[:12]}{'…' if len(head) > 12 else ''} bodies (at most {MAX_BODIES})")
    n = int(head)
    blocks = _BLOCK.findall(rest)
    if _BLOCK.sub("", rest).strip():
        raise _LineError("6d line has text outside [...] blocks")
    if len(blocks) != 3 * n:
        raise _LineError(f"6d line announces {n} bodies but has {len(blocks)} blocks (needs {3 * n})")
    raw = []
    for k in range(n):
        id_qu = _numbers(blocks[3 * k], 2, f"6d body {k} [id qu]")
        if not 0 <= id_qu[0] <= MAX_BODY_ID or id_qu[0] != int(id_qu[0]):
            raise _LineError(f"6d body {k} has id {blocks[3 * k].split()[0][:20]!r}, needs an integer ≥ 0")
        raw.append((int(id_qu[0]), id_qu[1], blocks[3 * k + 1], blocks[3 * k + 2]))
    return raw


def parse_datagram(data: bytes) -> DTrackFrame:
    """Parse one DTrack2 ASCII datagram.

    Parameters
    ----------
    data : bytes
        The UDP payload.

    Returns
    -------
    DTrackFrame
        Frame counter, timestamp, tracked and untracked bodies, and the
        warnings of every skipped line or body. A repeated ``fr`` or ``ts``
        line or body id keeps the first and warns about the rest; the bodies
        of several ``6d`` lines are merged (a broken ``6d`` line is skipped
        whole, a bad body alone).
    """
    frame = ts = None
    bodies: dict[int, Body6D] = {}
    untracked: list[int] = []
    warnings: list[str] = []
    ignored = 0
    for number, raw_line in enumerate(_LINE_SPLIT.split(data), start=1):
        if not raw_line.strip():
            continue
        try:
            line = raw_line.decode("ascii").strip()
        except UnicodeDecodeError:
            warnings.append(f"line {number}: not ASCII, skipped")
            continue
        kind, args = (line.split(None, 1) + ["", ""])[:2]  # str.split knows more blanks than bytes.strip
        try:
            if not kind:
                continue
            if kind == "fr":
                value = _parse_frame_counter(args)
                if frame is not None:
                    raise _LineError("second 'fr' line")
                frame = value
            elif kind in ("ts", "ts2"):
                value = _parse_timestamp(args) if kind == "ts" else _parse_timestamp2(args)
                if ts is not None:
                    raise _LineError(f"second timestamp line ('{kind}')")
                ts = value
            elif kind == "6d":
                for body_id, quality, pos_block, rot_block in _parse_6d(args):
                    message = _add_body(bodies, untracked, body_id, quality, pos_block, rot_block)
                    if message:
                        warnings.append(f"line {number}: {message}, body skipped")
            elif _DTRACK_LINE.match(line):
                ignored += 1
            else:
                warnings.append(f"line {number}: not a DTrack line ({line[:40]!r}), skipped")
        except _LineError as exc:
            warnings.append(f"line {number}: {exc}, skipped")
        except (ValueError, ArithmeticError, MemoryError) as exc:  # the promise: datagram content never raises
            warnings.append(f"line {number}: unreadable ({type(exc).__name__}), skipped")
    return DTrackFrame(frame, ts, bodies, tuple(untracked), tuple(warnings), ignored)


def _add_body(bodies, untracked, body_id, quality, pos_block, rot_block) -> str | None:
    """Add one body to ``bodies`` or ``untracked``; returns a warning or None."""
    if body_id in bodies or body_id in untracked:
        return f"body {body_id} listed twice"
    if quality < 0:
        untracked.append(body_id)  # position and matrix of an untracked body are meaningless
        return None
    if quality > 1:
        return f"body {body_id} quality {quality:g} is outside 0…1"
    try:
        s = _numbers(pos_block, 3, f"body {body_id} position")
        farthest = max(abs(v) for v in s)
        if farthest > MAX_POSITION_MM:
            return f"body {body_id} position {farthest:g} mm from the origin (at most {MAX_POSITION_MM:g} mm)"
        b = _numbers(rot_block, 9, f"body {body_id} rotation")
        largest = max(abs(v) for v in b)
        if largest > 1.5:  # entries of a rotation are within ±1; spares the check an overflow
            return f"body {body_id} rotation is not orthonormal (an entry of {largest:g})"
        # column-major: b[i + 3 j] = R[i][j], i.e. reshape (j, i) and transpose
        R = validate_rotation(np.reshape(b, (3, 3)).T, key=f"6d body {body_id}")
    except _LineError as exc:
        return str(exc)
    except PoseError as exc:
        return exc.message
    position = np.asarray(s, dtype=np.float64)
    R.setflags(write=False)
    position.setflags(write=False)
    bodies[body_id] = Body6D(body_id, quality, position, R)
    return None
