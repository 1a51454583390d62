"""One frame: drive values for every pixel of a projector pose (paper Sec. 3–4).

Per pixel q of material k: desired XYZ (after the eq. 6 lightness
adjustment) → transported target (eq. 15) → exact tetrahedral inversion
through LUT_k (eq. 7–10) → drive value, or an out-of-gamut fallback.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace

import numpy as np

from colorstation.colorimetry import XYZ_to_Lab, delta_E
from colorstation.errors import ColorstationError
from colorstation.fallback.dispatch import PixelContext, apply_fallback, fallback_black
from colorstation.invert import Backend, forward, get_backend, invert
from colorstation.lut.baselines import matrix_solve
from colorstation.lut.transport import on_object_XYZ
from colorstation.lut.uniformity import falloff_XYZ
from colorstation.solve.kernels import add_stray_kernel, predict_on_object, scatter_group, transported_targets_kernel
from colorstation.solve.lightness import desired_per_material
from colorstation.solve.luts import ProjectorLUTs
from colorstation.solve.offset import AUTO, frame_offset
from colorstation.solve.pixels import PixelGeometry
from colorstation.vocabulary import BACKENDS, DELTA_E, OUT_OF_GAMUT, SOLVE_METHODS

MASK_OFF, MASK_IN_GAMUT, MASK_FALLBACK, MASK_OVERLAP = 0, 1, 2, 3
INVERT_BLOCK = 1 << 17
"""Pixels inverted between two cancellation checks of a solve that has them (~20 ms on two cores);
a multiple of the inversion kernel's blocks (invert.numba_backend.BLOCK)."""
FALLBACK_BLOCK = 1 << 15
"""Out-of-gamut pixels between two checks; a multiple of the nearest kernel's blocks."""
BASELINE_IN_GAMUT_DELTA_E = 0.5
"""A baseline's (matrix, none) pixel counts as in gamut only when the colour predicted from
its drive is within this ΔE (options.metric) of the desired one: a drive in range that
misses the colour is not "exact"."""


@dataclass(frozen=True)
class SolveOptions:
    """How a frame is solved.

    method : lut (the paper's method, spectral) | matrix (eq. 11–13) | none
    out_of_gamut : black | clip | nearest
    lightness_scale, lightness_offset : S_g and A_g of eq. 6; A_g "auto" is the smallest
        offset that needs no negative light (Siegl eq. 7–8, colorstation.solve.offset)
    metric : ΔE formula for the fallback and the reported ΔE ("CIE 1976" or "CIE 2000")
    backend : inversion backend (numba, opencl, numpy)
    """

    method: str = "lut"
    out_of_gamut: str = "black"
    lightness_scale: float = 1.0
    lightness_offset: float | str = 0.0
    metric: str = "CIE 1976"
    backend: str = "numba"

    def __post_init__(self):
        # the one vocabulary (colorstation.vocabulary) validates and normalises every name
        object.__setattr__(self, "method", SOLVE_METHODS.validate(self.method))
        object.__setattr__(self, "out_of_gamut", OUT_OF_GAMUT.validate(self.out_of_gamut))
        object.__setattr__(self, "metric", DELTA_E.validate(self.metric))
        object.__setattr__(self, "backend", BACKENDS.validate(self.backend))
        object.__setattr__(self, "lightness_offset", _offset(self.lightness_offset))

    @property
    def kernels(self) -> Backend:
        """The :class:`colorstation.invert.Backend` of ``backend``, resolved once per name."""
        return get_backend(self.backend)


def _offset(value) -> float | str:
    """A_g as a number of ΔL*, or "auto"."""
    if isinstance(value, str):
        if value.strip().lower() == AUTO:
            return AUTO
        try:
            return float(value)
        except ValueError:
            raise ColorstationError(
                f"bad lightness offset {value!r}", key="lightness_offset", expected='a ΔL* number or "auto"'
            ) from None
    return float(value)


@dataclass
class ProjectorFrame:
    """The solved image of one projector.

    rgb : (h, w, 3) float32 drive 0…1, NaN off the object
    mask : (h, w) uint8, MASK_* classes
    delta_E : (h, w) float32 predicted ΔE on the object of the drive sent
        (g·LUT_k(u) + ambient, eq. 4–5): 0 where the LUT method inverts
        exactly, NaN off the object
    desired_Lab, achieved_Lab : (h, w, 3) float32, NaN off the object
    indirect_Y : (h, w) float32 cd/m², the luminance of the light the mock-up throws on
        itself at each pixel's point (interreflection, colorstation.stray), NaN off the
        object; None where interreflection is off
    """

    name: str
    rgb: np.ndarray
    mask: np.ndarray
    delta_E: np.ndarray
    desired_Lab: np.ndarray
    achieved_Lab: np.ndarray
    timings_ms: dict = field(default_factory=dict)
    warnings: tuple = ()
    lightness_offset: float = 0.0
    indirect_Y: np.ndarray | None = None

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
        return {
            "width": int(self.mask.shape[1]),
            "height": int(self.mask.shape[0]),
            "pixels": counts,
            "on_object": on,
            "in_gamut_fraction": (counts["in_gamut"] + counts["overlap"]) / on if on else None,
            "fallback_delta_E": _describe(self.delta_E[self.mask == MASK_FALLBACK]),
            "delta_E": _describe(self.delta_E[self.mask != MASK_OFF]),
            "timings_ms": dict(self.timings_ms),
            "warnings": list(self.warnings),
            "lightness_offset": float(self.lightness_offset),
        }


def _describe(de: np.ndarray) -> dict:
    """Mean, p95 and max of the finite values of ``de`` (n,), None each when there are none."""
    de = de[np.isfinite(de)]
    if not de.size:
        return {"mean": None, "p95": None, "max": None}
    return {"mean": float(de.mean()), "p95": float(np.percentile(de, 95)), "max": float(de.max())}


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


def _solve_material(luts, k, targets, context, options, check=None, black_at=None):
    """Drive values, linear coordinates, found flags and (lut method) the fallback's LUT_k XYZ.

    ``check`` (a caller's way to stop by raising) is called before each
    block of :data:`INVERT_BLOCK` inversions and :data:`FALLBACK_BLOCK`
    fallback pixels; both are multiples of their kernels' own blocks, so the
    result is the one of a single call. ``black_at`` (n,) bool: hits whose
    fallback is black whatever ``options.out_of_gamut`` (their value is the
    caller's to replace), in whole blocks of the nearest kernel
    (:func:`_whole_blocks`) so that the other misses' results do not move.
    """
    mat = luts.material(k)
    if options.method == "matrix":
        drive, found = matrix_solve(mat.XYZ, luts.gray_response, targets)
        if options.out_of_gamut == "black":
            drive[~found] = 0.0
        u = luts.linear(drive)
        return drive, u, found, None
    tetra = luts.measured_tetra if options.method == "none" else mat.tetra
    if check is None:
        u, found = invert(tetra, targets, backend=options.kernels)
    else:
        u, found = np.empty((len(targets), 3)), np.empty(len(targets), dtype=bool)
        for start in range(0, len(targets), INVERT_BLOCK):
            check()
            block = slice(start, start + INVERT_BLOCK)
            u[block], found[block] = invert(tetra, targets[block], backend=options.kernels)
    miss = np.flatnonzero(~found)
    fallback_XYZ = None
    if miss.size:
        fallback_XYZ = np.empty((miss.size, 3))
        todo = np.arange(miss.size)
        if black_at is not None:
            black = _whole_blocks(black_at[miss])
            u[miss[black]], fallback_XYZ[black] = fallback_black(tetra, targets.take(miss[black], axis=0))
            todo = todo[~black]
        step = max(todo.size, 1) if check is None else FALLBACK_BLOCK
        for start in range(0, todo.size, step):
            if check is not None:
                check()
            at = todo[start : start + step]
            rows = miss[at]
            u[rows], fallback_XYZ[at] = apply_fallback(
                options.out_of_gamut, tetra, targets.take(rows, axis=0), context.subset(rows), options.kernels
            )
    # the fallback's LUT XYZ is LUT_k's only for the full method ("none" falls back in the measured LUT)
    return luts.drive(u), u, found, fallback_XYZ if options.method == "lut" else None


def _whole_blocks(black: np.ndarray) -> np.ndarray:
    """``black`` (n,) bool over a material's misses, kept only in whole blocks of the nearest kernel.

    The kernel solves each block of consecutive misses from its predecessor's
    optimum and every block afresh: leaving out whole blocks leaves every
    other miss's result as it was.
    """
    from colorstation.fallback.nearest.kernels import BLOCK

    n = black.size
    padded = np.ones(-(-n // BLOCK) * BLOCK, dtype=bool)
    padded[:n] = black
    return np.repeat(padded.reshape(-1, BLOCK).all(axis=1), BLOCK)[:n]


def _predict(rows, idx, lut_xyz, amb, g, XYZ_n, Lab_k, lab_ach, de, metric) -> None:
    """Achieved Lab and ΔE of the material's hits ``rows`` (m,) from their LUT_k XYZ (m, 3), into the frame."""
    if metric == "CIE 1976":
        predict_on_object(
            rows,
            idx.take(rows),
            np.ascontiguousarray(lut_xyz, dtype=np.float64),
            amb,
            g,
            np.array(XYZ_n, dtype=np.float64),  # writable: read-only when set up afresh, a second signature
            Lab_k,
            lab_ach,
            de,
        )
        return
    achieved = XYZ_to_Lab(on_object_XYZ(lut_xyz, amb[rows], g[rows]), XYZ_n)
    lab_ach[idx[rows]] = achieved
    de[idx[rows]] = delta_E(achieved, np.broadcast_to(Lab_k, achieved.shape), metric)


def auto_offset(luts, geometry, variant: str, options: SolveOptions, extra_XYZ=None) -> float:
    """The smallest A_g (ΔL*) with which no hit of ``geometry`` needs negative light (eq. 7–8)."""
    base = replace(options, lightness_offset=0.0)
    desired = desired_per_material(luts.scene, variant, base, luts.material_areas)
    return frame_offset(luts, geometry, desired, extra_XYZ if options.method != "none" else None)


def solve_frame(
    luts: ProjectorLUTs,
    geometry: PixelGeometry,
    variant: str,
    options: SolveOptions = SolveOptions(),
    extra_XYZ: np.ndarray | None = None,
    check=None,
    black_at: np.ndarray | None = None,
) -> ProjectorFrame:
    """Solve one projector image for ``variant`` on the given pixel geometry.

    extra_XYZ : (n, 3) cd/m², optional: light on each hit of ``geometry`` that
        is neither this projector's nor the room's (interreflection, other
        projectors' black; colorstation.stray), added to XYZ_amb of eq. 15.
    check : optional, called between blocks of the inversion and the
        fallback (``_solve_material``); raising from it stops the solve (a
        split that was cancelled).
    black_at : optional (n,) bool over the hits of ``geometry``: out-of-gamut
        hits there show black instead of ``options.out_of_gamut``'s fallback
        (a split's overlap, whose values the split replaces: the nearest
        search there would be thrown away); their mask class is the same.

    A_g "auto" is resolved on this frame's own pixels; callers that solve
    several projectors resolve it once for all (Station.lightness_offset).
    """
    if options.lightness_offset == AUTO:
        options = replace(options, lightness_offset=auto_offset(luts, geometry, variant, options, extra_XYZ))
    t0 = time.perf_counter()
    scene = luts.scene
    XYZ_n = scene.white.XYZ_n
    n_pix = geometry.size
    rgb = np.full((n_pix, 3), np.nan, dtype=np.float32)
    mask = np.zeros(n_pix, dtype=np.uint8)
    de = np.full(n_pix, np.nan, dtype=np.float32)
    lab_des = np.full((n_pix, 3), np.nan, dtype=np.float32)
    lab_ach = np.full((n_pix, 3), np.nan, dtype=np.float32)
    desired = desired_per_material(scene, variant, options, luts.material_areas)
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
        if extra_XYZ is not None and options.method != "none":
            add_stray_kernel(targets, g, amb, np.ascontiguousarray(extra_XYZ[sel], dtype=np.float64))
        Lab_k = XYZ_to_Lab(XYZ_des, XYZ_n)
        idx = geometry.index[sel]
        corrected = None
        if options.method == "none":
            targets = np.tile(XYZ_des, (sel.stop - sel.start, 1))
        else:
            corrected = luts.falloff_targets(k, geometry.width, geometry.height, idx, targets)
        if corrected is not None:
            # the pixel's own LUT is M_k(q)·LUT_k: its target in LUT_k space is M⁻¹ T; the
            # nearest fallback searches with the falloff's scalar part, its prediction is exact
            targets, gain = corrected
            g_search = g * gain
        else:
            g_search = g
        t2 = time.perf_counter()
        context = _LazyContext(g_search, amb, Lab_k, XYZ_n, options)
        skip = None if black_at is None else black_at[sel]
        drive, u, found, fallback_XYZ = _solve_material(luts, k, targets, context, options, check, skip)
        t3 = time.perf_counter()
        scatter_group(idx, drive, found, Lab_k, rgb, mask, de, lab_des, lab_ach, MASK_IN_GAMUT, MASK_FALLBACK)
        if options.method == "lut":
            # in gamut the inversion through LUT_k is exact; only the fallback's drive needs predicting
            rows = np.flatnonzero(~found)
            lut_xyz = fallback_XYZ if fallback_XYZ is not None or not rows.size else forward(mat.tetra, u[rows])
        else:
            # a baseline's drive is no inversion through LUT_k: what every pixel shows is predicted
            # from the drive sent, through the same transport (eq. 4–5)
            rows = np.arange(idx.size)
            lut_xyz = forward(mat.tetra, luts.linear(np.clip(drive, 0.0, 1.0)))
        if rows.size:
            if mat.falloff is not None:  # what the pixel shows is the falloff's, whatever the method
                lut_xyz = falloff_XYZ(luts.falloff_matrices(k, geometry.width, geometry.height, idx[rows]), lut_xyz)
            _predict(rows, idx, lut_xyz, amb, g, XYZ_n, Lab_k, lab_ach, de, options.metric)
        if options.method != "lut":
            missed = found & ~(de[idx] <= BASELINE_IN_GAMUT_DELTA_E)
            mask[idx[missed]] = MASK_FALLBACK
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
        lightness_offset=float(options.lightness_offset),
    )
