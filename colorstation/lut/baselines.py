"""Comparison baselines: the colour-mixing matrix (eq. 11–13) and no compensation.

Both exist so the gain of the full method can be measured (Table 1 of the
paper: 5.63 ΔE* for the matrix, 8.57 uncompensated, against 1.33 for the LUT).
"""

from __future__ import annotations

import numpy as np
from scipy.interpolate import RegularGridInterpolator

from colorstation.lut.linearize import ToneCurve

# Linear weights this far outside [0, 1] still count as in gamut (round-off).
MATRIX_EPS = 1e-9


def gray_response(nodes, Y: np.ndarray) -> ToneCurve:
    """f_p of eq. 11: normalised luminance of the gray ramp R = G = B.

    Parameters
    ----------
    nodes : three (N_c,) node arrays; Y : (N_r, N_g, N_b) luminance grid
    """
    interp = RegularGridInterpolator(tuple(nodes), Y)
    levels = np.unique(np.concatenate(nodes))
    return ToneCurve.from_ramp(levels, interp(np.repeat(levels[:, None], 3, axis=1)))


def matrix_solve(LUT_XYZ: np.ndarray, f_p: ToneCurve, targets: np.ndarray):
    """Eq. 11–13 on one transported material LUT.

    Parameters
    ----------
    LUT_XYZ : (N_r, N_g, N_b, 3) LUT_k (the corners give I_black, I_rmax, …)
    f_p : gray response
    targets : (n, 3) transported targets

    Returns
    -------
    drive : (n, 3) 0…1 (weights clipped to [0, 1] where out of gamut)
    found : (n,) bool, all weights in [0, 1]
    """
    black = LUT_XYZ[0, 0, 0]
    # Eq. 12–13: black-corrected primaries at full drive as columns.
    M = np.column_stack([LUT_XYZ[-1, 0, 0] - black, LUT_XYZ[0, -1, 0] - black, LUT_XYZ[0, 0, -1] - black])
    w = np.linalg.solve(M, (np.asarray(targets) - black).T).T
    found = np.all((w >= -MATRIX_EPS) & (w <= 1 + MATRIX_EPS), axis=1) & np.all(np.isfinite(w), axis=1)
    w = np.clip(np.nan_to_num(w, nan=0.0), 0.0, 1.0)
    drive = np.stack([f_p.to_drive(w[:, c]) for c in range(3)], axis=1)
    return drive, found
