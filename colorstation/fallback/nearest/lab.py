"""CIE L*a*b* pieces of the nearest fallback: the CIEDE2000 residual vector, scalar and vectorised.

ΔE00 (CIE 142-2001, as colour-science computes it, k_L = k_C = k_H = 1) is

    ΔE00² = (ΔL'/S_L)² + (ΔC'/S_C)² + (ΔH'/S_H)² + R_T (ΔC'/S_C)(ΔH'/S_H).

Completing the square in the last three terms gives a residual vector
r = (ΔL'/S_L, c + R_T h / 2, √(1 − R_T²/4) h), c = ΔC'/S_C, h = ΔH'/S_H,
with r·r = ΔE00² exactly (|R_T| ≤ 2), so that Gauss-Newton can minimise it
like the CIE 1976 residual Lab − Lab_des.
"""

from __future__ import annotations

import numba as nb
import numpy as np

LAB_EPSILON = (24.0 / 116.0) ** 3
"""CIE 1976 cube-root / linear threshold of t = Y/Y_n (colour-science's value)."""
LAB_KAPPA = 841.0 / 108.0
"""Slope of the linear segment f(t) = κ t + 16/116 below LAB_EPSILON."""
FD_STEP = 1e-6
"""Forward-difference step (Lab units) of the CIE 2000 residual's Jacobian: the
residual's curvature is O(1/C*), so the derivative is good to ~1e-6 relative."""


@nb.njit(cache=True, error_model="numpy")
def _hue(a, b):
    """Hue angle in degrees [0, 360), 0 on the achromatic axis (colour-science's rule)."""
    if a == 0.0 and b == 0.0:
        return 0.0
    return np.degrees(np.arctan2(b, a)) % 360.0


def _weighted_residual(L_1, L_2, C_p_1, C_p_2, dH, h_bar):
    """The residual r from the primed differences, for scalars (numba) and arrays (numpy) alike.

    L_1, L_2 : L*; C_p_1, C_p_2 : C'; dH : ΔH'; h_bar : mean hue h̄' in degrees -> (r_L, r_C, r_H)
    """
    T = (
        1.0
        - 0.17 * np.cos(np.radians(h_bar - 30.0))
        + 0.24 * np.cos(np.radians(2.0 * h_bar))
        + 0.32 * np.cos(np.radians(3.0 * h_bar + 6.0))
        - 0.20 * np.cos(np.radians(4.0 * h_bar - 63.0))
    )
    d_theta = 30.0 * np.exp(-(((h_bar - 275.0) / 25.0) ** 2))
    C_bar_p = (C_p_1 + C_p_2) / 2.0
    C_bar_p_7 = C_bar_p**7
    R_T = -np.sin(np.radians(2.0 * d_theta)) * 2.0 * np.sqrt(C_bar_p_7 / (C_bar_p_7 + 25.0**7))
    L_2m = ((L_1 + L_2) / 2.0 - 50.0) ** 2
    S_L = 1.0 + 0.015 * L_2m / np.sqrt(20.0 + L_2m)
    c = (C_p_2 - C_p_1) / (1.0 + 0.045 * C_bar_p)
    h = dH / (1.0 + 0.015 * C_bar_p * T)
    return (L_2 - L_1) / S_L, c + 0.5 * R_T * h, np.sqrt(np.maximum(1.0 - 0.25 * R_T * R_T, 0.0)) * h


_weighted_residual_nb = nb.njit(cache=True, inline="always", error_model="numpy")(_weighted_residual)


@nb.njit(cache=True, error_model="numpy")
def residual_CIE2000(Lab_1, Lab_2):
    """r (3-tuple) with r·r = ΔE00(Lab_1, Lab_2)², for 3-tuples Lab_1 and Lab_2."""
    C_bar_7 = ((np.hypot(Lab_1[1], Lab_1[2]) + np.hypot(Lab_2[1], Lab_2[2])) / 2.0) ** 7
    G = 0.5 * (1.0 - np.sqrt(C_bar_7 / (C_bar_7 + 25.0**7)))
    a_p_1, a_p_2 = (1.0 + G) * Lab_1[1], (1.0 + G) * Lab_2[1]
    C_p_1, C_p_2 = np.hypot(a_p_1, Lab_1[2]), np.hypot(a_p_2, Lab_2[2])
    h_p_1, h_p_2 = _hue(a_p_1, Lab_1[2]), _hue(a_p_2, Lab_2[2])
    CC = C_p_1 * C_p_2
    dh = h_p_2 - h_p_1
    if CC == 0.0:
        dh = 0.0
    elif dh > 180.0:
        dh -= 360.0
    elif dh < -180.0:
        dh += 360.0
    dH = 2.0 * np.sqrt(CC) * np.sin(np.radians(dh / 2.0))
    s = h_p_1 + h_p_2
    if CC == 0.0:
        h_bar = s
    elif abs(h_p_1 - h_p_2) <= 180.0:
        h_bar = s / 2.0
    elif s < 360.0:
        h_bar = (s + 360.0) / 2.0
    else:
        h_bar = (s - 360.0) / 2.0
    return _weighted_residual_nb(Lab_1[0], Lab_2[0], C_p_1, C_p_2, dH, h_bar)


def residual_CIE2000_numpy(Lab_1: np.ndarray, Lab_2: np.ndarray) -> np.ndarray:
    """Vectorised :func:`residual_CIE2000`: Lab_1, Lab_2 (..., 3) -> r (..., 3)."""
    L_1, a_1, b_1 = np.moveaxis(np.asarray(Lab_1, dtype=np.float64), -1, 0)
    L_2, a_2, b_2 = np.moveaxis(np.asarray(Lab_2, dtype=np.float64), -1, 0)
    C_bar_7 = ((np.hypot(a_1, b_1) + np.hypot(a_2, b_2)) / 2.0) ** 7
    G = 0.5 * (1.0 - np.sqrt(C_bar_7 / (C_bar_7 + 25.0**7)))
    a_p_1, a_p_2 = (1.0 + G) * a_1, (1.0 + G) * a_2
    C_p_1, C_p_2 = np.hypot(a_p_1, b_1), np.hypot(a_p_2, b_2)
    h_p_1 = np.where((a_p_1 == 0) & (b_1 == 0), 0.0, np.degrees(np.arctan2(b_1, a_p_1)) % 360.0)
    h_p_2 = np.where((a_p_2 == 0) & (b_2 == 0), 0.0, np.degrees(np.arctan2(b_2, a_p_2)) % 360.0)
    CC = C_p_1 * C_p_2
    dh = h_p_2 - h_p_1
    dh = np.select([CC == 0, dh > 180.0, dh < -180.0], [0.0, dh - 360.0, dh + 360.0], dh)
    dH = 2.0 * np.sqrt(CC) * np.sin(np.radians(dh / 2.0))
    s = h_p_1 + h_p_2
    wide = np.abs(h_p_1 - h_p_2) > 180.0
    h_bar = np.select([CC == 0, ~wide, s < 360.0], [s, s / 2.0, (s + 360.0) / 2.0], (s - 360.0) / 2.0)
    return np.stack(_weighted_residual(L_1, L_2, C_p_1, C_p_2, dH, h_bar), axis=-1)
