"""The paper's split of one colour over two projectors (Sec. 6, eq. 19–23).

At a point Q of material k lit by both projectors, with form factors g_i
(the paper's F_i(q_i)⁻¹, eq. 17–18) and LUTs LUT_ik at unit form factor:

1. eq. 19: T' = XYZ_des − XYZ_amb;
2. eq. 20: T'' = T' − g_2 · B_2, B_2 = LUT_2k(0) projector 2's black level;
3. eq. 21: projector 1 alone: invert T'' / g_1 through LUT_1k; if inside,
   projector 2 shows black and the colour is made;
4. otherwise projector 1 shows the largest colour it can make below the
   target. The paper looks it up in its kd-tree; here it is the last point
   of projector 1's gamut on the segment from its black B_1 towards T'/g_1
   (the hue line of ``fallback.fallback_clip``), shortened first so that the
   remainder stays at or above projector 2's black in every component;
5. eq. 22–23: the remainder (T' − g_1 X_1) / g_2 is inverted through LUT_2k.

With a numba search backend each point's whole split runs in one kernel pass
(``split.greedy_fused``); :func:`greedy_split_reference` is the array path
it follows, the reference its tests compare to.

It is greedy: projector 1's share is fixed before projector 2 is asked, so
colours that need projector 1 to make a different hue than the target's are
missed (the paper's Sec. 6.2); ``split_search`` finds those.
"""

from __future__ import annotations

import numpy as np

from colorstation.fallback.dispatch import fallback_clip
from colorstation.invert import TetraLUT, forward, invert
from colorstation.split.fused import fill_points, fused
from colorstation.split.greedy_fused import greedy_points
from colorstation.split.kernels import lut_forward


def greedy_split(
    tetra: tuple[TetraLUT, TetraLUT], T: np.ndarray, g: np.ndarray, backend: str = "numba"
) -> tuple[np.ndarray, np.ndarray]:
    """The paper's split of each target, projector 1 first.

    Parameters
    ----------
    tetra : the TetraLUTs of material k of projectors 1 and 2 (linear-light nodes)
    T : (n, 3) T' = XYZ_des − XYZ_amb on the object, cd/m² (eq. 19)
    g : (n, 2) form factors g_1, g_2 at the points
    backend : a numba search backend (numba, opencl) runs ``greedy_fused.greedy_points``,
        ``numpy`` the array path

    Returns
    -------
    u : (n, 2, 3) linear-light coordinates; where not solved, projector 1's
        value is its step-4 colour and projector 2's is black
    solved : (n,) bool
    """
    if fused(backend):
        return greedy_points(tetra, T, g)
    return greedy_split_reference(tetra, T, g, backend)


def greedy_split_reference(
    tetra: tuple[TetraLUT, TetraLUT], T: np.ndarray, g: np.ndarray, backend: str = "numba"
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`greedy_split` over arrays, each step one inversion call over the points (step 4:
    ``fallback_clip``'s CLIP_STEPS calls); arguments and result as there."""
    T = np.asarray(T, dtype=np.float64)
    n = T.shape[0]
    u = np.zeros((n, 2, 3))
    B_1, B_2 = (forward(t, np.zeros((1, 3)))[0] for t in tetra)
    g_1, g_2 = g[:, 0, None], g[:, 1, None]
    T_2 = T - g_2 * B_2  # eq. 20
    coords, alone = invert(tetra[0], T_2 / g_1, backend=backend)  # eq. 21
    u[alone, 0] = coords[alone]
    rest = np.flatnonzero(~alone)
    solved = alone.copy()
    if rest.size == 0:
        return u, solved
    # step 4: the segment B_1 → T'/g_1, capped so that T' − g_1 X_1 − g_2 B_2 ≥ 0
    rise = T[rest] - g_1[rest] * B_1  # g_1 (T'/g_1 − B_1)
    room = T_2[rest] - g_1[rest] * B_1  # T' − g_1 B_1 − g_2 B_2
    with np.errstate(divide="ignore", invalid="ignore"):
        limits = np.where(rise > 0, room / rise, np.inf)
    t_max = np.clip(limits.min(axis=1), 0.0, 1.0)
    u[rest, 0], _ = fallback_clip(tetra[0], B_1 + t_max[:, None] * rise / g_1[rest], backend)
    coords, found = fill_in(tetra, T[rest], g[rest], u[rest, 0], 1, backend)
    u[rest[found], 1] = coords[found]
    solved[rest[found]] = True
    return u, solved


def fill_in(
    tetra: tuple[TetraLUT, TetraLUT],
    T: np.ndarray,
    g: np.ndarray,
    u_other: np.ndarray,
    own: int,
    backend: str = "numba",
    check=None,
) -> tuple[np.ndarray, np.ndarray]:
    """Projector ``own``'s value that completes T' given the other's, eq. 22–23.

    The remainder (T' − g_other · LUT_other(u_other)) / g_own is inverted
    exactly through ``own``'s LUT. Arguments as :func:`greedy_split`;
    ``u_other`` (n, 3). Returns coords (n, 3) (NaN where not found) and
    found (n,) bool. With a numba search backend in one pass per point
    (``split.fused.fill_points``, which calls ``check`` between its blocks);
    with ``numpy`` here, over arrays.
    """
    if fused(backend):
        return fill_points(tetra, T, g, u_other, own, check)
    other = 1 - own
    remainder = (T - g[:, other, None] * lut_forward(tetra[other], u_other)) / g[:, own, None]
    return invert(tetra[own], remainder, backend=backend)
