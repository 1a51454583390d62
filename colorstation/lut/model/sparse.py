"""The LUT the engine inverts when the measured grid is sparse: sampled from the fitted model.

Rule (docs/lut_model.md): a LUT whose grid has fewer than
:data:`SPARSE_NODES` nodes in any channel is *sparse*; the projector model
(:mod:`.fit`) is fitted to every reading and sampled on a dense rectilinear
grid (:data:`DENSE_NODES` per channel plus the measured nodes, so the dense
LUT holds every reading). The existing inversion (tetrahedra in
linear-light coordinates) then runs on that grid, exactly against the
model. ``mode`` ``"on"``/``"off"`` forces the model on or off.

The fit report says how far the model is from the readings (ΔE*ab at the
readings; of the physical part alone) and, from a k-fold leave-out over the
readings off the three ramps, how far it is likely to be between them.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np
from scipy.interpolate import RegularGridInterpolator

from colorstation.colorimetry import XYZ_to_Lab, delta_E, spectral_to_XYZ
from colorstation.errors import ColorstationError
from colorstation.io.spectral_lut import SpectralLUT
from colorstation.io.ti3 import lut_to_rows
from colorstation.lut.model.fit import ProjectorFit, fit_projector
from colorstation.lut.model.ramps import AXIS_TOL

SPARSE_NODES = 9  # fewer nodes than this in any channel: the grid is sparse
DENSE_NODES = 17  # per channel of the grid sampled from the model (docs/lut_model.md, accuracy vs size)
MERGE_GAP = 0.02  # a dense node this close (drive 0…1) to a measured one is dropped
LEAVE_OUT_FOLDS = 5
MODES = ("auto", "on", "off")


@dataclass(frozen=True)
class FitReport:
    """How well the model fits one LUT's readings (ΔE*ab against the white reading).

    fitted : the model is used; grid : measured nodes per channel; readings : readings used;
    dense : nodes per channel of the sampled LUT; residual_mean/max : model vs readings;
    physical_mean/max : the physical part alone (no residual correction) vs readings;
    leave_out_mean/p95/max : k-fold prediction of readings left out; leave_out_n : how many;
    white_exponent : p of the white-segment term (inf = min); gamma : fitted tone-curve exponents.
    """

    fitted: bool
    grid: tuple[int, int, int]
    readings: int
    dense: tuple[int, int, int] | None = None
    residual_mean: float | None = None
    residual_max: float | None = None
    physical_mean: float | None = None
    physical_max: float | None = None
    leave_out_mean: float | None = None
    leave_out_p95: float | None = None
    leave_out_max: float | None = None
    leave_out_n: int = 0
    white_exponent: float | None = None
    gamma: tuple[float, float, float] | None = None
    notes: tuple[str, ...] = field(default_factory=tuple)

    def to_dict(self) -> dict:
        """JSON-ready (stats.json ``lut_model``); p = ∞ is written as the string "min"."""
        out = {k: getattr(self, k) for k in self.__dataclass_fields__}
        if self.white_exponent is not None and np.isinf(self.white_exponent):
            out["white_exponent"] = "min"
        for k in ("grid", "dense", "gamma", "notes"):
            out[k] = None if out[k] is None else list(out[k])
        return out

    def summary(self) -> str:
        """One line for tables and tooltips."""
        grid = "×".join(map(str, self.grid))
        if not self.fitted:
            return f"{grid} grid inverted as measured"
        if self.leave_out_mean is None:
            return (
                f"{grid} grid + {self.readings - int(np.prod(self.grid))} readings, model fit: ΔE*ab "
                f"{self.residual_mean:.2f} mean / {self.residual_max:.2f} max at the readings; {self.notes[0]}"
            )
        return (
            f"{grid} grid, model fit: ΔE*ab {self.residual_mean:.2f} mean / {self.residual_max:.2f} max at the "
            f"readings, {self.leave_out_mean:.2f} / {self.leave_out_max:.2f} between them (leave-out)"
        )


def is_sparse(lut: SpectralLUT) -> bool:
    """True when any channel has fewer than SPARSE_NODES grid nodes."""
    return min(lut.shape) < SPARSE_NODES


def uses_model(lut: SpectralLUT, mode: str = "auto") -> bool:
    if mode not in MODES:
        raise ColorstationError(f"unknown LUT model mode {mode!r}", key="lut_model", expected=" or ".join(MODES))
    return mode == "on" or (mode == "auto" and is_sparse(lut))


def dense_nodes(measured: np.ndarray, n: int = DENSE_NODES) -> np.ndarray:
    """``n`` uniform drive values merged with the measured nodes (N,), dropping near-duplicates."""
    uniform = np.linspace(0.0, 1.0, n)
    far = np.min(np.abs(uniform[:, None] - measured[None, :]), axis=1) > MERGE_GAP
    return np.union1d(measured, uniform[far])


def _readings(lut: SpectralLUT) -> tuple[np.ndarray, np.ndarray]:
    """Every reading of the LUT: grid nodes (repeats averaged) then the extra ones; (n, 3), (n, n_λ)."""
    rgb, radiance, _ = lut_to_rows(lut)
    return np.concatenate([rgb, lut.extra_rgb]), np.concatenate([radiance, lut.extra_radiance])


def _delta_E(fit_radiance: np.ndarray, radiance: np.ndarray, white_XYZ: np.ndarray, observer: str) -> np.ndarray:
    a = XYZ_to_Lab(spectral_to_XYZ(fit_radiance, observer), white_XYZ)
    b = XYZ_to_Lab(spectral_to_XYZ(radiance, observer), white_XYZ)
    return delta_E(a, b)


def leave_out(rgb: np.ndarray, radiance: np.ndarray, observer: str, folds: int = LEAVE_OUT_FOLDS) -> np.ndarray:
    """ΔE*ab (m,) of each reading off the ramps predicted by a model fitted without its fold.

    The ramps (two channels at 0) and the white reading stay in every fit: the
    model cannot exist without them. Folds interleave the readings in grid
    order, so every fold spreads over the cube.
    """
    on_axis = (rgb <= AXIS_TOL).sum(axis=1) >= 2
    white = np.all(rgb >= 1 - AXIS_TOL, axis=1)
    candidates = np.flatnonzero(~on_axis & ~white)
    if candidates.size < folds:
        return np.zeros(0)
    white_XYZ = spectral_to_XYZ(radiance[white].mean(axis=0), observer)
    out = np.empty(candidates.size)
    for k in range(folds):
        held = candidates[k::folds]
        keep = np.setdiff1d(np.arange(len(rgb)), held)
        fit = fit_projector(rgb[keep], radiance[keep], observer)
        out[k::folds] = _delta_E(fit.radiance(rgb[held]), radiance[held], white_XYZ, observer)
    return out


@dataclass(frozen=True)
class ModelLUT:
    """The LUT to invert, the fit behind it (None when inverted as measured) and its report."""

    lut: SpectralLUT
    fit: ProjectorFit | None
    report: FitReport


def model_lut(lut: SpectralLUT, mode: str = "auto", dense: int = DENSE_NODES, report: bool = True) -> ModelLUT:
    """The LUT the engine inverts for measured ``lut`` under ``mode`` (see module doc).

    Returns the measured LUT itself when the model is not used. Otherwise a
    :class:`SpectralLUT` on :func:`dense_nodes` with the model's radiance
    (same unit as the readings), the file's XYZ calibration carried over by
    trilinear interpolation of its per-node ratio, and ``keywords``
    ``LUT_MODEL`` naming the fit. ``report=False`` skips the leave-out refits.
    """
    if not uses_model(lut, mode):
        rgb, _ = _readings(lut)
        return ModelLUT(lut, None, FitReport(False, lut.shape, len(rgb)))
    observer = lut.observer
    rgb, radiance = _readings(lut)
    fit = fit_projector(rgb, radiance, observer)
    nodes = tuple(dense_nodes(np.asarray(n), dense) for n in lut.nodes)
    grid = np.stack([g.ravel() for g in np.meshgrid(*nodes, indexing="ij")], axis=1)
    shape = tuple(n.size for n in nodes)
    dense_radiance = fit.radiance(grid)
    XYZ_file = None
    if lut.XYZ_file is not None:
        XYZ_spec = spectral_to_XYZ(lut.radiance, observer)
        ratio = np.divide(lut.XYZ_file, XYZ_spec, out=np.ones_like(XYZ_spec), where=np.abs(XYZ_spec) > 0)
        ratio = RegularGridInterpolator(lut.nodes, ratio)(grid)
        XYZ_file = spectral_to_XYZ(dense_radiance, observer) * ratio
        XYZ_file = XYZ_file.reshape(*shape, 3)
        XYZ_file.setflags(write=False)
    dense_radiance = dense_radiance.reshape(*shape, -1)
    dense_radiance.setflags(write=False)
    for n in nodes:
        n.setflags(write=False)
    ones = np.ones(shape, dtype=np.int64)
    zeros = np.zeros(shape)
    ones.setflags(write=False)
    zeros.setflags(write=False)
    keywords = dict(lut.keywords, LUT_MODEL=f"fitted to {len(rgb)} readings, sampled {'×'.join(map(str, shape))}")
    dense_lut = replace(
        lut, nodes=nodes, radiance=dense_radiance, XYZ_file=XYZ_file, repeats=ones, spread=zeros, keywords=keywords
    )
    return ModelLUT(dense_lut, fit, _report(lut, fit, rgb, radiance, shape, report))


def _report(lut, fit: ProjectorFit, rgb, radiance, shape, with_leave_out: bool) -> FitReport:
    observer = lut.observer
    white = np.all(rgb >= 1 - AXIS_TOL, axis=1)
    white_XYZ = spectral_to_XYZ(radiance[white].mean(axis=0), observer)
    residual = _delta_E(fit.radiance(rgb), radiance, white_XYZ, observer)
    physical = _delta_E(fit.physical(rgb), radiance, white_XYZ, observer)
    held = leave_out(rgb, radiance, observer) if with_leave_out else np.zeros(0)
    notes = []
    if held.size == 0:
        notes.append("too few readings off the ramps for a leave-out estimate")
    return FitReport(
        fitted=True,
        grid=lut.shape,
        readings=len(rgb),
        dense=shape,
        residual_mean=float(residual.mean()),
        residual_max=float(residual.max()),
        physical_mean=float(physical.mean()),
        physical_max=float(physical.max()),
        leave_out_mean=float(held.mean()) if held.size else None,
        leave_out_p95=float(np.percentile(held, 95)) if held.size else None,
        leave_out_max=float(held.max()) if held.size else None,
        leave_out_n=int(held.size),
        white_exponent=float(fit.p),
        gamma=tuple(float(ch.gamma) for ch in fit.ramps.channels),
        notes=tuple(notes),
    )
