"""One frame: drive values for every pixel of a projector pose (paper Sec. 3–4).

Per pixel q of material k: desired XYZ (after the eq. 6 lightness
adjustment) → transported target (eq. 15) → exact tetrahedral inversion
through LUT_k (eq. 7–10) → drive value, or an out-of-gamut fallback.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from colorstation.colorimetry import Lab_to_XYZ, XYZ_to_Lab, delta_E, lightness_adjust
from colorstation.errors import ColorstationError
from colorstation.fallback.dispatch import MODES, PixelContext, apply_fallback
from colorstation.invert import forward, invert
from colorstation.lut.baselines import matrix_solve
from colorstation.lut.transport import on_object_XYZ
from colorstation.solve.kernels import predict_fallback, scatter_group, transported_targets_kernel
from colorstation.solve.luts import ProjectorLUTs
from colorstation.solve.pixels import PixelGeometry

METHODS = ("lut", "matrix", "none")
MASK_OFF, MASK_IN_GAMUT, MASK_FALLBACK, MASK_OVERLAP = 0, 1, 2, 3


@dataclass(frozen=True)
class SolveOptions:
    """How a frame is solved.

    method : lut (the paper's method, spectral) | matrix (eq. 11–13) | none
    out_of_gamut : black | clip | nearest
    lightness_scale, lightness_offset : S_g and A_g of eq. 6
    metric : ΔE formula for the fallback and the reported ΔE ("CIE 1976" or "CIE 2000")
    backend : inversion backend (numba, opencl, numpy)
    """

    method: str = "lut"
    out_of_gamut: str = "black"
    lightness_scale: float = 1.0
    lightness_offset: float = 0.0
    metric: str = "CIE 1976"
    backend: str = "numba"

    def __post_init__(self):
        if self.method not in METHODS:
            raise ColorstationError(f"unknown method {self.method!r}", key="--method", expected=" | ".join(METHODS))
        if self.out_of_gamut not in MODES:
            raise ColorstationError(
                f"unknown out-of-gamut mode {self.out_of_gamut!r}", key="--out-of-gamut", expected=" | ".join(MODES)
            )
        if self.metric not in ("CIE 1976", "CIE 2000"):
            raise ColorstationError(f"unknown metric {self.metric!r}", key="--metric", expected="CIE 1976 or CIE 2000")


@dataclass
class ProjectorFrame:
    """The solved image of one projector.

    rgb : (h, w, 3) float32 drive 0…1, NaN off the object
    mask : (h, w) uint8, MASK_* classes
    delta_E : (h, w) float32 predicted ΔE on the object: 0 in gamut, the
        fallback's residual where out of gamut, NaN off the object
    desired_Lab, achieved_Lab : (h, w, 3) float32, NaN off the object
    """

    name: str
    rgb: np.ndarray
    mask: np.ndarray
    delta_E: np.ndarray
    desired_Lab: np.ndarray
    achieved_Lab: np.ndarray
    timings_ms: dict = field(default_factory=dict)
    warnings: tuple = ()

    def stats(self) -> dict:
        counts = {
            name: int(np.sum(self.mask == value))
            for name, value in (
                ("off_object", MASK_OFF),
                ("in_gamut", MASK_IN_GAMUT),
                ("out_of_gamut", MASK_FALLBACK),
                ("overlap", MASK_OVERLAP),
            )
        }
        on = counts["in_gamut"] + counts["out_of_gamut"] + counts["overlap"]
        de = self.delta_E[self.mask == MASK_FALLBACK]
        de = de[np.isfinite(de)]
        fallback = (
            {"mean": float(de.mean()), "p95": float(np.percentile(de, 95)), "max": float(de.max())}
            if de.size
            else {"mean": None, "p95": None, "max": None}
        )
        return {
            "width": int(self.mask.shape[1]),
            "height": int(self.mask.shape[0]),
            "pixels": counts,
            "on_object": on,
            "in_gamut_fraction": (counts["in_gamut"] + counts["overlap"]) / on if on else None,
            "fallback_delta_E": fallback,
            "timings_ms": dict(self.timings_ms),
            "warnings": list(self.warnings),
        }


def desired_per_material(
    luts: ProjectorLUTs, variant: str, geometry: PixelGeometry, options: SolveOptions
) -> dict[int, np.ndarray]:
    """Desired XYZ (3,) per material index after eq. 6 (pixel-weighted mean L*)."""
    scene = luts.scene
    wanted = scene.desired_XYZ(variant)
    XYZ_n = scene.white.XYZ_n
    indices = {scene.material_names.index(m): xyz for m, xyz in wanted.items()}
    if options.lightness_scale == 1 and options.lightness_offset == 0:
        return indices
    Lab = {k: XYZ_to_Lab(xyz, XYZ_n) for k, xyz in indices.items()}
    slices = {k: geometry.material_slice(k) for k in indices}
    counts = {k: sl.stop - sl.start for k, sl in slices.items()}
    total = sum(counts.values())
    if total == 0:
        return indices
    # every pixel of a material has its L*, so the image's mean is the count-weighted one
    mean = sum(counts[k] * Lab[k][0] for k in indices) / total
    out = {}
    for k in indices:
        L_adj = float(lightness_adjust(Lab[k][0], options.lightness_scale, options.lightness_offset, mean))
        out[k] = Lab_to_XYZ(np.array([L_adj, Lab[k][1], Lab[k][2]]), XYZ_n) if counts[k] else indices[k]
    return out


class _LazyContext:
    """The fallback's per-pixel data, built only for the pixels that need it."""

    def __init__(self, g, ambient, Lab_k, XYZ_n, options):
        self.g, self.ambient, self.Lab_k, self.XYZ_n, self.options = g, ambient, Lab_k, XYZ_n, options

    def subset(self, rows: np.ndarray) -> PixelContext:
        """The context of the material's hits ``rows`` (m,) int."""
        n = rows.size
        if self.options.method == "none":  # the LUT as measured: no form factor, no room light
            return PixelContext(
                np.ones(n), np.zeros((n, 3)), np.tile(self.Lab_k, (n, 1)), self.XYZ_n, self.options.metric
            )
        return PixelContext(
            self.g.take(rows),
            self.ambient.take(rows, axis=0),
            np.tile(self.Lab_k, (n, 1)),
            self.XYZ_n,
            self.options.metric,
        )


def _solve_material(luts, k, targets, context, options):
    """Drive values, linear coordinates, found flags and (lut method) the fallback's LUT_k XYZ."""
    mat = luts.material(k)
    if options.method == "matrix":
        drive, found = matrix_solve(mat.XYZ, luts.gray_response, targets)
        if options.out_of_gamut == "black":
            drive[~found] = 0.0
        u = luts.linear(drive)
        return drive, u, found, None
    tetra = luts.measured_tetra if options.method == "none" else mat.tetra
    u, found = invert(tetra, targets, backend=options.backend)
    bad = np.flatnonzero(~found)
    fallback_XYZ = None
    if bad.size:
        u[bad], fallback_XYZ = apply_fallback(
            options.out_of_gamut, tetra, targets.take(bad, axis=0), context.subset(bad), options.backend
        )
    # the fallback's LUT XYZ is LUT_k's only for the full method ("none" falls back in the measured LUT)
    return luts.drive(u), u, found, fallback_XYZ if options.method == "lut" else None


def solve_frame(
    luts: ProjectorLUTs, geometry: PixelGeometry, variant: str, options: SolveOptions = SolveOptions()
) -> ProjectorFrame:
    """Solve one projector image for ``variant`` on the given pixel geometry."""
    t0 = time.perf_counter()
    scene = luts.scene
    XYZ_n = scene.white.XYZ_n
    n_pix = geometry.size
    rgb = np.full((n_pix, 3), np.nan, dtype=np.float32)
    mask = np.zeros(n_pix, dtype=np.uint8)
    de = np.full(n_pix, np.nan, dtype=np.float32)
    lab_des = np.full((n_pix, 3), np.nan, dtype=np.float32)
    lab_ach = np.full((n_pix, 3), np.nan, dtype=np.float32)
    desired = desired_per_material(luts, variant, geometry, options)
    timings = {"raycast": geometry.cast_ms, "targets": 0.0, "invert": 0.0, "predict": 0.0}
    up = scene.ambient.up
    for k, XYZ_des in desired.items():
        sel = geometry.material_slice(k)
        if sel.stop == sel.start:
            continue
        t1 = time.perf_counter()
        mat = luts.material(k)
        targets, g, amb = transported_targets_kernel(
            geometry.distance[sel],
            geometry.cos_incidence[sel],
            geometry.normal[sel],
            up,
            scene.ambient.floor_ratio,
            mat.ambient,
            np.asarray(XYZ_des, dtype=np.float64),
        )
        Lab_k = XYZ_to_Lab(XYZ_des, XYZ_n)
        if options.method == "none":
            targets = np.tile(XYZ_des, (sel.stop - sel.start, 1))
        t2 = time.perf_counter()
        context = _LazyContext(g, amb, Lab_k, XYZ_n, options)
        drive, u, found, fallback_XYZ = _solve_material(luts, k, targets, context, options)
        t3 = time.perf_counter()
        idx = geometry.index[sel]
        scatter_group(idx, drive, found, Lab_k, rgb, mask, de, lab_des, lab_ach, MASK_IN_GAMUT, MASK_FALLBACK)
        bad = np.flatnonzero(~found)
        if bad.size:
            # the physical prediction of what the fallback drive shows (eq. 4–5)
            lut_xyz = forward(mat.tetra, u[bad]) if fallback_XYZ is None else fallback_XYZ
            if options.metric == "CIE 1976":
                predict_fallback(
                    bad,
                    idx.take(bad),
                    np.ascontiguousarray(lut_xyz, dtype=np.float64),
                    amb,
                    g,
                    np.asarray(XYZ_n, dtype=np.float64),
                    Lab_k,
                    lab_ach,
                    de,
                )
            else:
                achieved = XYZ_to_Lab(on_object_XYZ(lut_xyz, amb[bad], g[bad]), XYZ_n)
                lab_ach[idx[bad]] = achieved
                de[idx[bad]] = delta_E(achieved, np.broadcast_to(Lab_k, achieved.shape), options.metric)
        t4 = time.perf_counter()
        timings["targets"] += (t2 - t1) * 1e3
        timings["invert"] += (t3 - t2) * 1e3
        timings["predict"] += (t4 - t3) * 1e3
    timings["solve_total"] = (time.perf_counter() - t0) * 1e3
    h, w = geometry.height, geometry.width
    return ProjectorFrame(
        luts.name,
        rgb.reshape(h, w, 3),
        mask.reshape(h, w),
        de.reshape(h, w),
        lab_des.reshape(h, w, 3),
        lab_ach.reshape(h, w, 3),
        timings,
    )
