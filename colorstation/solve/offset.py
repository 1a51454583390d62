"""The anti-negative-light offset (Siegl et al., eq. 7–8), as an automatic A_g of eq. 6.

Where the light a pixel gets with its projector at drive 0 — the projector's
own black g·LUT_k(0), the room's XYZ_amb(q) and the stray light (other
projectors' black, interreflection) — exceeds the desired colour in any of
X, Y, Z, the pixel would need negative light. Siegl et al. scan the final
targets for the smallest component and lift the whole projection by it
(eq. 7), the same amount in every channel so no colour shifts (eq. 8). Here
the lift is a lightness offset: the A_g of eq. 6 is raised until every
on-object pixel's desired XYZ lies at or above that floor, component by
component. Each of X, Y, Z grows with L* at fixed a*, b*, so the smallest
such A_g is a closed form per pixel (:func:`required_offset`) and the
frame's is their maximum — no iteration, no damping (Siegl's α serves a
real-time loop; a review frame is solved once).
"""

from __future__ import annotations

import numpy as np
from colour.models.cie_lab import intermediate_lightness_function_CIE1976

from colorstation.colorimetry import XYZ_to_Lab
from colorstation.solve.kernels import transported_targets_kernel

AUTO = "auto"
MARGIN = 1e-3
"""ΔL* added to the exact offset so the pixels that set it invert at, not below, their black."""


def floor_XYZ(luts, geometry, k: int, extra_XYZ: np.ndarray | None = None) -> np.ndarray:
    """(m, 3) cd/m² on material ``k``'s hits of ``geometry`` at drive 0 (eq. 4–5 with u = 0).

    g(q)·LUT_k(0) + XYZ_amb(q) (eq. 15–16) + ``extra_XYZ`` (n, 3) cd/m² (all hits, optional).
    """
    sel = geometry.material_slice(k)
    scene = luts.scene
    mat = luts.material(k)
    _, g, amb = transported_targets_kernel(
        geometry.distance[sel],
        geometry.cos_incidence[sel],
        geometry.normal[sel],
        scene.ambient.up,
        scene.ambient.floor_ratio,
        mat.ambient,
        np.zeros(3),
    )
    floor = g[:, None] * mat.XYZ[0, 0, 0] + amb
    if extra_XYZ is not None:
        floor += extra_XYZ[sel]
    return floor


def required_offset(floor: np.ndarray, Lab_des: np.ndarray, XYZ_n: np.ndarray) -> np.ndarray:
    """ΔL* (m,) each pixel's desired L*a*b* (3,) needs so that its XYZ ≥ ``floor`` (m, 3) cd/m².

    With f the CIE 1976 intermediate function, X ≥ X_f ⇔ f_y ≥ f(X_f/X_n) − a*/500,
    Y ≥ Y_f ⇔ f_y ≥ f(Y_f/Y_n), Z ≥ Z_f ⇔ f_y ≥ f(Z_f/Z_n) + b*/200, and L* = 116 f_y − 16.
    Negative where the pixel has room to spare.
    """
    XYZ_n = np.asarray(XYZ_n, dtype=np.float64)
    f = intermediate_lightness_function_CIE1976(np.maximum(floor, 0.0), XYZ_n)
    L, a, b = Lab_des
    f_y = np.maximum.reduce([f[:, 1], f[:, 0] - a / 500.0, f[:, 2] + b / 200.0])
    return 116.0 * f_y - 16.0 - L


def below_black(floor: np.ndarray, XYZ_des: np.ndarray) -> np.ndarray:
    """(m,) bool: pixels whose desired XYZ (3,) is below ``floor`` (m, 3) in some component (negative light)."""
    return np.any(np.asarray(XYZ_des)[None, :] < floor, axis=1)


def frame_offset(luts, geometry, desired: dict, extra_XYZ: np.ndarray | None = None) -> float:
    """The smallest A_g ≥ 0 that lifts every hit of ``geometry`` above its floor (eq. 7, as ΔL*).

    ``desired`` {material index: XYZ (3,)} after eq. 6 with A_g = 0
    (colorstation.solve.lightness.desired_per_material).
    """
    XYZ_n = luts.scene.white.XYZ_n
    need = 0.0
    for k, XYZ_des in desired.items():
        sel = geometry.material_slice(k)
        if sel.stop == sel.start:
            continue
        floor = floor_XYZ(luts, geometry, k, extra_XYZ)
        need = max(need, float(required_offset(floor, XYZ_to_Lab(XYZ_des, XYZ_n), XYZ_n).max()))
    return need + MARGIN if need > 0 else 0.0


def count_below_black(luts, geometry, desired: dict, extra_XYZ: np.ndarray | None = None) -> int:
    """How many hits of ``geometry`` would need negative light for ``desired`` {k: XYZ (3,)}."""
    n = 0
    for k, XYZ_des in desired.items():
        if geometry.material_slice(k).stop > geometry.material_slice(k).start:
            n += int(below_black(floor_XYZ(luts, geometry, k, extra_XYZ), XYZ_des).sum())
    return n
