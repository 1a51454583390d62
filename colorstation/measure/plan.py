"""What a LUT measurement session measures, and what its journal says so far.

:class:`SessionParams` is the plan (grid nodes, repeats, drift interval,
instrument), stored in the journal header and checked on resume.
:class:`SessionState` replays the journal records: readings per node and
re-measure request, which nodes still need readings, the white re-reads.
Pure data; no I/O.
"""

from __future__ import annotations

import itertools
from dataclasses import asdict, dataclass, field

import numpy as np

from colorstation.errors import ColorstationError, MeasurementError
from colorstation.instruments.base import Reading
from colorstation.measure.journal import unusable_record


@dataclass(frozen=True)
class SessionParams:
    """What a session measures; the fields in :attr:`IDENTITY` must match on resume.

    Attributes
    ----------
    nodes : three tuples of float
        Drive values 0…1 per channel (R, G, B), strictly increasing.
    instrument : str
        Registry model name.
    repeat : int
        Readings per node (averaged in the result).
    drift_every : int
        Re-read white after this many patches (0: no drift check).
    projector, scene : str
        Projector name and scene file, for the record.
    measurement_pixel : (u, v) or None
        Projector pixel measured, written as ``MEASUREMENT_PIXEL``.
    simulate : bool
        Measured against the projector simulator.
    extra : tuple of (r, g, b)
        Readings off the grid, drive values 0…1 (``--plan sparse``: extra ramp
        steps and mixed colours for the LUT model); patch key ``(k,)``.
    """

    nodes: tuple[tuple[float, ...], tuple[float, ...], tuple[float, ...]]
    instrument: str
    repeat: int = 1
    drift_every: int = 0
    projector: str = "projector"
    scene: str = ""
    measurement_pixel: tuple[float, float] | None = None
    simulate: bool = False
    extra: tuple[tuple[float, float, float], ...] = ()

    IDENTITY = ("nodes", "instrument", "repeat", "projector", "scene", "measurement_pixel", "simulate", "extra")

    def __post_init__(self):
        nodes = tuple(tuple(float(x) for x in axis) for axis in self.nodes)
        object.__setattr__(self, "nodes", nodes)
        if self.measurement_pixel is not None:
            object.__setattr__(self, "measurement_pixel", tuple(float(x) for x in self.measurement_pixel))
        for axis in nodes:
            a = np.asarray(axis)
            if len(nodes) != 3 or a.size < 2 or np.any(np.diff(a) <= 0) or a[0] != 0 or a[-1] != 1:
                raise MeasurementError(
                    f"invalid grid nodes {[round(100 * x, 4) for x in axis]} %",
                    key="nodes",
                    expected="at least 2 strictly increasing drive values from 0 to 100 %",
                )
        extra = tuple(tuple(float(x) for x in rgb) for rgb in self.extra)
        object.__setattr__(self, "extra", extra)
        if any(len(rgb) != 3 or not all(0.0 <= x <= 1.0 for x in rgb) for rgb in extra):
            raise MeasurementError("extra patches must be R, G, B drive values 0…1", key="extra")
        if self.repeat < 1 or self.drift_every < 0:
            raise MeasurementError("repeat must be ≥ 1 and drift_every ≥ 0", key="repeat")

    def to_json(self) -> dict:
        data = asdict(self)
        data["nodes"] = [list(axis) for axis in self.nodes]
        data["measurement_pixel"] = None if self.measurement_pixel is None else list(self.measurement_pixel)
        data["extra"] = [list(rgb) for rgb in self.extra]
        return data

    @classmethod
    def from_json(cls, data: dict) -> SessionParams:
        return cls(**{k: data[k] for k in cls.__dataclass_fields__ if k in data})

    def patches(self) -> list[tuple[int, ...]]:
        """Every grid node as (i_r, i_g, i_b), in C order (R slowest), then each extra patch as (k,)."""
        grid = list(itertools.product(*(range(len(axis)) for axis in self.nodes)))
        return grid + [(k,) for k in range(len(self.extra))]

    def rgb(self, node) -> np.ndarray:
        """Drive values (3,) 0…1 of a node (or extra patch)."""
        if len(node) == 1:
            return np.array(self.extra[node[0]])
        return np.array([self.nodes[c][i] for c, i in enumerate(node)])


def uniform_nodes(n: int) -> tuple[tuple[float, ...], ...]:
    """``n`` evenly spaced drive values 0…1 for each channel."""
    if n < 2:
        raise MeasurementError(f"grid of {n} nodes", key="--grid", expected="at least 2 nodes per channel")
    axis = tuple(float(x) for x in np.linspace(0.0, 1.0, n))
    return axis, axis, axis


def parse_percent_list(text: str, key: str) -> tuple[float, ...]:
    """``"0,2,5,100"`` (percent) → drive values 0…1."""
    try:
        values = tuple(float(x) / 100.0 for x in text.split(",") if x.strip())
    except ValueError:
        raise MeasurementError(
            f"{text!r} is not a list of numbers",
            key=key,
            expected="comma-separated percentages, e.g. 0,2,5,10,18,30,50,75,100",
        ) from None
    return values


def parse_remeasure(text: str, params: SessionParams) -> list[tuple[int, int, int]]:
    """``"100,0,0;50,50,50"`` (percent drive values of grid nodes) → node indices."""
    nodes = []
    for item in filter(str.strip, text.split(";")):
        rgb = parse_percent_list(item, "--remeasure")
        if len(rgb) != 3:
            raise MeasurementError(f"{item!r} is not R,G,B", key="--remeasure", expected="R,G,B in percent")
        node = []
        for c, value in enumerate(rgb):
            axis = np.asarray(params.nodes[c])
            hits = np.flatnonzero(np.abs(axis - value) < 1e-6)
            if hits.size == 0:
                grid = ", ".join(f"{100 * x:g}" for x in axis)
                raise MeasurementError(
                    f"{100 * value:g} % is not a node of the grid", key="--remeasure", expected=f"one of {grid}"
                )
            node.append(int(hits[0]))
        nodes.append(tuple(node))
    return nodes


@dataclass(frozen=True)
class DriftCheck:
    """White re-read against the session's first white reading."""

    after_patches: int
    Y: float
    delta_Y_percent: float
    delta_xy: float


@dataclass
class SessionState:
    """What the journal says: readings per (node, request), latest request per node, drift."""

    params: SessionParams
    readings: dict[tuple, list[Reading]] = field(default_factory=dict)
    request_of: dict[tuple, int] = field(default_factory=dict)
    last_request: tuple[int, tuple] | None = None
    drift: list[tuple[int, Reading]] = field(default_factory=list)  # (patch readings before it, white)
    patch_readings: int = 0
    since_drift: int = 0

    @classmethod
    def from_records(cls, params: SessionParams, records: list[dict], source: str, lines=None) -> SessionState:
        """The state a journal's records describe; ``lines`` are their line numbers (default 1, 2, …)."""
        state = cls(params)
        lines = range(1, len(records) + 1) if lines is None else lines
        for n, record in zip(lines[1:], records[1:]):
            kind = record.get("type")
            try:
                if kind == "remeasure":
                    nodes = tuple(tuple(node) for node in record["nodes"])
                    state.last_request = (int(record["request"]), nodes)
                    for node in nodes:
                        state.request_of[node] = int(record["request"])
                elif kind == "reading" and record["role"] == "drift":
                    state.drift.append((state.patch_readings, Reading.from_json(record["reading"])))
                    state.since_drift = 0
                elif kind == "reading":
                    key = (tuple(record["node"]), int(record["request"]))
                    state.readings.setdefault(key, []).append(Reading.from_json(record["reading"]))
                    state.patch_readings += 1
                    state.since_drift += 1
            except (KeyError, TypeError, ValueError, ColorstationError) as exc:
                raise unusable_record(exc, source, n) from None
        return state

    def current(self, node) -> list[Reading]:
        return self.readings.get((node, self.request_of.get(node, 0)), [])

    def pending(self) -> list[tuple[tuple[int, int, int], int]]:
        """(node, readings still needed) for every node short of ``repeat`` readings."""
        return [
            (node, self.params.repeat - len(self.current(node)))
            for node in self.params.patches()
            if len(self.current(node)) < self.params.repeat
        ]


def _xy(XYZ) -> np.ndarray:
    s = float(np.sum(XYZ))
    return np.zeros(2) if s <= 0 else np.asarray(XYZ[:2]) / s


def drift_checks(state: SessionState) -> list[DriftCheck]:
    """Every white re-read against the first one (ΔY in %, Δxy Euclidean)."""
    if not state.drift:
        return []
    ref = state.drift[0][1].XYZ
    out = []
    for after, reading in state.drift:
        dY = 100.0 * (reading.XYZ[1] / ref[1] - 1.0) if ref[1] > 0 else 0.0
        out.append(
            DriftCheck(
                after // state.params.repeat,
                float(reading.XYZ[1]),
                float(dY),
                float(np.hypot(*(_xy(reading.XYZ) - _xy(ref)))),
            )
        )
    return out
