"""Per-channel tone curves: the LUT grid in linear-light coordinates.

The paper inverts the grid in drive space, where tetrahedral interpolation
has to follow the projector's tone curve (γ ≈ 2.2) with straight segments;
at 12 nodes that costs a few tenths of a ΔE*. Mapping every channel through
its own measured tone curve first, ``u_c = f_c(d_c)``, moves the nodes, not
their colours. The gamut stays the same because the six tetrahedra of each
cell are built from node indices, so they join the same measured XYZ in
either coordinate system. What changes is the interpolation inside a cell:
with different curves per channel a drive value's fractional coordinates
can change order (``d_r > d_g`` in a cell while ``u_r < u_g``), so a colour
lies in another tetrahedron of the cell than in drive space. An additive
projector becomes exactly linear in ``u`` only when each primary keeps its
chromaticity as it dims (its X and Z follow its Y, which f_c linearises);
a primary whose spectrum shifts with drive, or channels that interact,
leave a residual nonlinearity, smaller than the drive-space one. Eq. 9 then
yields ``u``, and the drive value is ``d_c = f_c⁻¹(u_c)`` — the 1D inverse
response of eq. 11 applied after the 3D inversion.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numba
import numpy as np
from scipy.interpolate import PchipInterpolator

# Samples of the dense inverse table: the inverse is interpolated linearly
# between them, 1/8192 in drive is far below an 8- or 10-bit step.
INVERSE_SAMPLES = 8193
# Uniform-in-u samples of f⁻¹ for the per-pixel lookup (no search needed).
# f⁻¹ is steep near black (d ∝ u^(1/γ)), so the table is fine: 2¹⁶ + 1.
UNIFORM_SAMPLES = 65537


def isotonic(y: np.ndarray) -> np.ndarray:
    """Non-decreasing least-squares fit (pool adjacent violators), (n,) -> (n,)."""
    values = [float(v) for v in y]
    weights = [1.0] * len(values)
    sizes = [1] * len(values)
    i = 0
    while i < len(values) - 1:
        if values[i] > values[i + 1]:
            w = weights[i] + weights[i + 1]
            values[i] = (values[i] * weights[i] + values[i + 1] * weights[i + 1]) / w
            weights[i] = w
            sizes[i] += sizes[i + 1]
            del values[i + 1], weights[i + 1], sizes[i + 1]
            i = max(i - 1, 0)
        else:
            i += 1
    return np.repeat(values, sizes)


@dataclass(frozen=True)
class ToneCurve:
    """A monotone map from drive value d (0…1) to linear light u (0…1).

    Attributes
    ----------
    nodes : (N,) drive values of the grid
    u_nodes : (N,) strictly increasing, 0 at the first node, 1 at the last
    """

    nodes: np.ndarray
    u_nodes: np.ndarray

    @classmethod
    def identity(cls, nodes: np.ndarray) -> ToneCurve:
        nodes = np.asarray(nodes, dtype=np.float64)
        return cls(nodes, (nodes - nodes[0]) / (nodes[-1] - nodes[0]))

    @classmethod
    def from_ramp(cls, nodes: np.ndarray, Y: np.ndarray) -> ToneCurve:
        """Tone curve from a channel's ramp luminance ``Y`` (N,) at ``nodes`` (N,).

        Noise can make a measured ramp dip; the isotonic fit removes that and a
        tiny slope keeps the curve strictly increasing. A ramp with no signal
        falls back to the identity.
        """
        nodes = np.asarray(nodes, dtype=np.float64)
        Y = np.asarray(Y, dtype=np.float64)
        span = Y[-1] - Y[0]
        if not np.all(np.isfinite(Y)) or span <= 0:
            return cls.identity(nodes)
        u = isotonic((Y - Y[0]) / span)
        u = u + 1e-6 * (nodes - nodes[0]) / (nodes[-1] - nodes[0])
        u = (u - u[0]) / (u[-1] - u[0])
        return cls(nodes, u)

    @cached_property
    def _forward(self) -> PchipInterpolator:
        return PchipInterpolator(self.nodes, self.u_nodes, extrapolate=False)

    def to_linear(self, d: np.ndarray) -> np.ndarray:
        """u = f(d) for drive values (…,) in the node range."""
        return self._forward(np.clip(d, self.nodes[0], self.nodes[-1]))

    @cached_property
    def inverse_table(self) -> tuple[np.ndarray, np.ndarray]:
        """Dense samples (u, d) of f⁻¹, both (INVERSE_SAMPLES,), u non-decreasing."""
        d = np.linspace(self.nodes[0], self.nodes[-1], INVERSE_SAMPLES)
        d = np.union1d(d, self.nodes)
        u = np.maximum.accumulate(self._forward(d))
        return u, d

    def to_drive(self, u: np.ndarray) -> np.ndarray:
        """d = f⁻¹(u); NaN stays NaN."""
        table_u, table_d = self.inverse_table
        u = np.asarray(u, dtype=np.float64)
        out = np.interp(u, table_u, table_d)
        return np.where(np.isnan(u), np.nan, out)


@dataclass(frozen=True)
class ToneCurves:
    """The three channel curves of one projector."""

    curves: tuple[ToneCurve, ToneCurve, ToneCurve]

    @classmethod
    def from_lut_Y(cls, nodes, Y: np.ndarray, linearize: bool = True) -> ToneCurves:
        """Curves from the luminance grid ``Y`` (N_r, N_g, N_b) of the measured LUT.

        The ramp of channel c is the grid line with the other two channels at
        their first node (black).
        """
        if not linearize:
            return cls(tuple(ToneCurve.identity(n) for n in nodes))
        ramps = (Y[:, 0, 0], Y[0, :, 0], Y[0, 0, :])
        return cls(tuple(ToneCurve.from_ramp(n, y) for n, y in zip(nodes, ramps)))

    @property
    def u_nodes(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return tuple(c.u_nodes for c in self.curves)

    @cached_property
    def uniform_inverse(self) -> np.ndarray:
        """f_c⁻¹ sampled uniformly on u ∈ [0, 1], (3, UNIFORM_SAMPLES)."""
        u = np.linspace(0.0, 1.0, UNIFORM_SAMPLES)
        return np.stack([c.to_drive(u) for c in self.curves])

    def to_drive(self, u: np.ndarray) -> np.ndarray:
        """Drive values (n, 3) of linear coordinates (n, 3); NaN stays NaN."""
        return uniform_table_lookup(np.ascontiguousarray(u, dtype=np.float64), self.uniform_inverse, 0.0, 1.0)

    def to_linear(self, d: np.ndarray) -> np.ndarray:
        """Linear coordinates (n, 3) of drive values (n, 3)."""
        d = np.asarray(d, dtype=np.float64)
        return np.stack([c.to_linear(d[:, i]) for i, c in enumerate(self.curves)], axis=1)


@numba.njit(cache=True, inline="always")
def table_value(table, j, v, x0, scale):
    """Column j of ``table`` (3, m), sampled uniformly from x0 with ``scale`` = (m − 1) / (x1 − x0) samples
    per unit, linearly interpolated at v; clamped to the ends, NaN stays NaN."""
    if np.isnan(v):
        return np.nan
    m = table.shape[1]
    t = (v - x0) * scale
    if t <= 0.0:
        return table[j, 0]
    if t >= m - 1:
        return table[j, m - 1]
    k = int(t)
    f = t - k
    return table[j, k] * (1.0 - f) + table[j, k + 1] * f


@numba.njit(parallel=True, cache=True)
def uniform_table_lookup(x, table, x0, x1):
    """Linear interpolation in a table sampled uniformly on [x0, x1]; NaN stays NaN.

    x : (n, 3); table : (3, m) per-column tables. Returns (n, 3).
    """
    n = x.shape[0]
    scale = (table.shape[1] - 1) / (x1 - x0)
    out = np.empty((n, 3))
    for i in numba.prange(n):
        for j in range(3):
            out[i, j] = table_value(table, j, x[i, j], x0, scale)
    return out


def uniform_table_lookup_reference(x, table, x0, x1):
    """numpy reference of :func:`uniform_table_lookup`."""
    grid = np.linspace(x0, x1, table.shape[1])
    return np.stack([np.interp(x[:, j], grid, table[j]) for j in range(3)], axis=1) + 0 * x
