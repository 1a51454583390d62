"""The colour a pair of drive values makes at overlap points: both projectors' light, CIELAB and ΔE* in one pass.

At a point of material k lit by the leader's pixel (value u_1) and the
follower's (u_2), with form factors g_i and falloff colour shifts M_i:

    XYZ = g_1 M_1 LUT_1k(u_1) + g_2 M_2 LUT_2k(u_2) + XYZ_amb        (eq. 4–5, both projectors)

then CIE 1976 L*a*b* of XYZ against the scene white and ΔE* (CIE 1976 or
CIE 2000, colour-science's formulas) to the desired colour. The split's pair
repair asks this of every overlap point after every change, so
:func:`predict_kernel` does the three steps per point in one parallel pass
over a material's points (colour-science's ``XYZ_to_Lab`` and ``delta_E``
over arrays took three quarters of it); :func:`predict_reference` does them
over arrays with colour-science, and the test holds the kernel to it
(``TOL.lab_float64``).

:func:`predict` runs the kernel over a projector's OverlapPoints (one call a
material, blocks between cancellation checks) and :func:`repredict` again
at the points a change of values touches.

Both kernels take the same arguments: ``idx`` (k,) int64, the points to predict
(one material's); ``u`` the two projectors' (n_i, 3) linear-light values of
every hit, ``rows`` the two (m,) int64 rows lighting each point (the
leader's first); g (m, 2); shift (m, 2, 3, 3) or (0, 2, 3, 3) for none;
ambient and Lab_des (m, 3); XYZ_n (3,) cd/m²; ``metric`` a
``vocabulary.DELTA_E`` name; ``Lab`` (m, 3) and ``dE`` (m,) are written at
``idx``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np

from colorstation.colorimetry import XYZ_to_Lab, delta_E
from colorstation.fallback.nearest.lab import residual_CIE2000
from colorstation.fallback.nearest.model import lab_jacobian
from colorstation.invert import TetraLUT, forward
from colorstation.invert.interpolate import interpolate
from colorstation.invert.threads import serial_build
from colorstation.lut.uniformity import falloff_XYZ
from colorstation.split.points import SOLVED_DELTA_E, material_groups
from colorstation.vocabulary import DELTA_E

BLOCK = 1 << 16
"""Points predicted between two cancellation checks: ~0.1 µs of CPU a point, a few milliseconds a block."""
SERIAL_BELOW = 1 << 13
"""Points below which the serial kernel runs."""


@numba.njit(cache=True, inline="always")
def _light(X, g, shift, p, i, n0, n1, n2, grid, u0, u1, u2):
    """X (3-tuple) plus g · M_i · LUT(u) of projector i at point p; M_i = shift[p, i], none when shift is empty."""
    F = interpolate(n0, n1, n2, grid, u0, u1, u2)
    if shift.shape[0] == 0:
        return X[0] + g * F[0], X[1] + g * F[1], X[2] + g * F[2]
    M = shift[p, i]
    return (
        X[0] + g * (M[0, 0] * F[0] + M[0, 1] * F[1] + M[0, 2] * F[2]),
        X[1] + g * (M[1, 0] * F[0] + M[1, 1] * F[1] + M[1, 2] * F[2]),
        X[2] + g * (M[2, 0] * F[0] + M[2, 1] * F[1] + M[2, 2] * F[2]),
    )


@numba.njit(cache=True, error_model="numpy")
def _predict_point(p, u_0, u_1, r_0, r_1, g, shift, ambient, Lab_des, inv_white, metric, Lab, dE, lut_0, lut_1):
    """Point p of :func:`predict_kernel` (a function of its own: parfors does not take the inlined maths)."""
    a0, a1, a2, XYZ_0 = lut_0
    b0, b1, b2, XYZ_1 = lut_1
    X = (ambient[p, 0], ambient[p, 1], ambient[p, 2])
    X = _light(X, g[p, 0], shift, p, 0, a0, a1, a2, XYZ_0, u_0[r_0, 0], u_0[r_0, 1], u_0[r_0, 2])
    X = _light(X, g[p, 1], shift, p, 1, b0, b1, b2, XYZ_1, u_1[r_1, 0], u_1[r_1, 1], u_1[r_1, 2])
    L, _ = lab_jacobian(X, inv_white)
    Lab[p, 0], Lab[p, 1], Lab[p, 2] = L
    if metric == 0:
        d = ((L[0] - Lab_des[p, 0]) ** 2 + (L[1] - Lab_des[p, 1]) ** 2 + (L[2] - Lab_des[p, 2]) ** 2) ** 0.5
    else:
        r = residual_CIE2000((Lab_des[p, 0], Lab_des[p, 1], Lab_des[p, 2]), L)  # r·r = ΔE00²
        d = (r[0] * r[0] + r[1] * r[1] + r[2] * r[2]) ** 0.5
    dE[p] = d


@numba.njit(cache=True, parallel=True)
def predict_points(
    idx,  # (k,) int64 points to predict (one material's)
    u_0,  # (n_0, 3) leader's linear-light values of every hit
    u_1,  # (n_1, 3) follower's
    rows_0,  # (m,) int64 leader's row lighting each point
    rows_1,  # (m,) int64 follower's row
    g,  # (m, 2) form factors (eq. 4–5, 17)
    shift,  # (m, 2, 3, 3) falloff colour shifts, or (0, 2, 3, 3) for none
    ambient,  # (m, 3) XYZ_amb, cd/m²
    Lab_des,  # (m, 3) desired CIELAB
    inv_white,  # (3,) 1 / XYZ_n, m²/cd
    metric,  # vocabulary.DELTA_E code: 0 CIE 1976, 1 CIE 2000
    Lab,  # (m, 3) out at idx: predicted CIELAB
    dE,  # (m,) out at idx: ΔE* to Lab_des
    a0, a1, a2, XYZ_0,  # leader's LUT of the material: node axes and grid (N_r, N_g, N_b, 3)
    b0, b1, b2, XYZ_1,  # follower's
):  # fmt: skip
    """eq. 4–5 for the pair, CIELAB and ΔE* at the points ``idx``, in parallel."""
    w = (inv_white[0], inv_white[1], inv_white[2])
    for q in numba.prange(idx.shape[0]):
        p = idx[q]
        _predict_point(
            p,
            u_0,
            u_1,
            rows_0[p],
            rows_1[p],
            g,
            shift,
            ambient,
            Lab_des,
            w,
            metric,
            Lab,
            dE,
            (a0, a1, a2, XYZ_0),
            (b0, b1, b2, XYZ_1),
        )


predict_points_serial = serial_build(predict_points.py_func)
"""The serial build of :func:`predict_points`, for the pair repair's few changed points: a parallel launch
costs more than they do."""


def predict_kernel(tetra: tuple[TetraLUT, TetraLUT], idx, u, rows, g, shift, ambient, Lab_des, XYZ_n, metric, Lab, dE):
    """:func:`predict_points` on the material's (leader, follower) TetraLUTs ``tetra`` (arguments: module docstring)."""
    shift = np.zeros((0, 2, 3, 3)) if shift is None else shift
    grids = [a for t in tetra for a in (*t.nodes, t.XYZ)]
    inv_white = 1.0 / np.asarray(XYZ_n, dtype=np.float64)
    idx = np.asarray(idx, dtype=np.int64)
    kernel = predict_points_serial if idx.size < SERIAL_BELOW else predict_points
    kernel(
        idx,
        *u,
        *rows,
        g,
        shift,
        ambient,
        Lab_des,
        inv_white,
        DELTA_E.code(metric),
        Lab,
        dE,
        *grids,
    )


def predict_reference(
    tetra: tuple[TetraLUT, TetraLUT], idx, u, rows, g, shift, ambient, Lab_des, XYZ_n, metric, Lab, dE
):
    """numpy and colour-science reference of :func:`predict_kernel`: the same arguments and result."""
    XYZ = ambient[idx].copy()
    for i in (0, 1):
        F = forward(tetra[i], u[i][rows[i][idx]])
        if shift is not None:
            F = falloff_XYZ(shift[idx, i], F)
        XYZ += g[idx, i, None] * F
    Lab[idx] = XYZ_to_Lab(XYZ, XYZ_n)
    dE[idx] = delta_E(Lab[idx], Lab_des[idx], metric)


@dataclass
class Predicted:
    """The colour at m overlap points from both projectors' values: Lab (m, 3) and ΔE* (m,) to the desired one."""

    Lab: np.ndarray
    dE: np.ndarray

    @property
    def solved(self) -> np.ndarray:
        """(m,) bool: within SOLVED_DELTA_E of the desired colour (NaN is not)."""
        return self.dE <= SOLVED_DELTA_E


def predict(luts, P, own: int, u, options, check=None, at=None, out: Predicted | None = None) -> Predicted:
    """The colour at the points ``at`` (default all) of projector ``own``: its pixel's value plus the partner pixel's.

    One pass per material (:func:`predict_kernel`), :data:`BLOCK` points
    between checks; written into ``out`` (the points not in ``at`` kept)
    when given.
    """
    m = P.rows.size
    out = Predicted(np.full((m, 3), np.nan), np.full(m, np.nan)) if out is None else out
    at = np.arange(m) if at is None else at
    rows = (P.rows, P.partner) if own == 0 else (P.partner, P.rows)
    XYZ_n = luts[0].scene.white.XYZ_n
    for k, sel in material_groups(P.material[at]):
        tetra = tuple(lut.material(k).tetra for lut in luts)
        pts = at[sel]
        for start in range(0, pts.size, BLOCK):
            if check is not None:
                check()
            block = pts[start : start + BLOCK]
            predict_kernel(
                tetra, block, u, rows, P.g, P.shift, P.ambient, P.Lab_des, XYZ_n, options.metric, out.Lab, out.dE
            )
    return out


def repredict(luts, P, i: int, changed, u, predicted, options, check=None) -> None:
    """After projector i's values changed at its overlap points ``changed`` ((k,) int64 increasing, into
    ``P[i]``): the predictions of those points and of the other side's points their pixels light."""
    if changed.size == 0:
        return
    predict(luts, P[i], i, u, options, check, changed, predicted[i])
    lit = np.zeros(u[i].shape[0], dtype=bool)
    lit[P[i].rows[changed]] = True
    predict(luts, P[1 - i], 1 - i, u, options, check, np.flatnonzero(lit[P[1 - i].partner]), predicted[1 - i])
