"""Stray light in a solve: other projectors' black and the mock-up's interreflection.

Both enter eq. 15 like the room light, as a per-pixel XYZ added to
XYZ_amb(q) (``solve_frame(extra_XYZ=…)``):

- **Every projector's black.** A scene projector that is not being solved
  shows black, and its black level L_c(0, λ) reaches every point it sees:
  ``g_B(q) · LUT_k^B(0)`` with B's own form factor at q, visible where B's
  depth image at q's projection meets q.
- **Interreflection** (``[interreflection] bounces``): the indirect light
  depends on the drive images, which depend on it. The fixed point is found
  at a coarse resolution (:data:`COARSE_SCALE` of the projector's pixels;
  the patches average far more than a coarse pixel's footprint): solve,
  put the images' light on the patches, bounce it (radiosity.py), re-solve
  with the new indirect light — Siegl et al.'s iterative target correction,
  spectral and with the exact LUT inversion in the loop. Each iteration
  shrinks the error by the share of indirect light (≲ 0.3), so
  :data:`ITERATIONS` leave < 1 % of it; a field kept from the previous
  solve of the same variant (a tracked projector moving) needs one. The
  full-resolution image is then solved once with the converged field.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from colorstation.geometry.camera import project_points
from colorstation.solve.frame import SolveOptions, solve_frame
from colorstation.solve.pixels import scaled_intrinsics
from colorstation.stray.flux import patch_irradiance, stride_for
from colorstation.stray.radiosity import Interreflection

COARSE_SCALE = 0.25
# Black-level visibility is judged on a depth image this much coarser than the projector's.
BLACK_SCALE = 0.5
ITERATIONS = 3
WARM_ITERATIONS = 1
# A point is seen by another projector when its depth there agrees this well (share of the distance).
DEPTH_TOLERANCE = 0.01


@dataclass
class StrayField:
    """The converged stray light of one solve.

    receiver_XYZ : (R, 3) cd/m² indirect light on the receivers (None: interreflection off)
    timings_ms : stages of the estimate
    """

    receiver_XYZ: np.ndarray | None
    timings_ms: dict


class StrayLight:
    """Stray light of a station's scene; keeps the pose-independent form factors and the last field.

    Parameters
    ----------
    station : colorstation.station.Station
    """

    def __init__(self, station):
        self.station = station
        self.scene = station.scene
        self._model: Interreflection | None = None
        self._fields: dict = {}
        self._depth: dict = {}

    @property
    def active(self) -> bool:
        """Whether a solve has light other than its own projector's and the room's."""
        return self.scene.interreflection.bounces > 0 or len(self.scene.projectors) > 1

    @property
    def model(self) -> Interreflection:
        if self._model is None:
            self._model = Interreflection(self.scene, self.station.caster)
        return self._model

    def black_XYZ(self, name: str, geometry, others) -> np.ndarray:
        """(n, 3) cd/m² the black level of projectors ``others`` puts on the hits of ``geometry``."""
        out = np.zeros((geometry.index.size, 3))
        if geometry.index.size == 0:
            return out
        for other in others:
            luts = self.station.luts(other)
            spec = self.scene.projectors[other]
            depth, intr = self._depth_image(other)
            uv, _ = project_points(intr, spec.pose, geometry.point)
            to_eye = spec.pose.position - geometry.point
            d = np.linalg.norm(to_eye, axis=1)
            cos = np.einsum("ij,ij->i", geometry.normal, to_eye) / d
            ok = np.isfinite(uv).all(axis=1)
            u = np.where(ok, np.round(uv[:, 0]), -1).astype(np.int64)
            v = np.where(ok, np.round(uv[:, 1]), -1).astype(np.int64)
            ok &= (u >= 0) & (u < intr.width) & (v >= 0) & (v < intr.height) & (cos > 0)
            seen = np.zeros(len(d), dtype=bool)
            seen[ok] = np.abs(depth[v[ok], u[ok]] - d[ok]) < DEPTH_TOLERANCE * d[ok]
            g = np.where(seen, cos / (np.pi * d**2), 0.0)
            for k in np.unique(geometry.material):
                rows = geometry.material == k
                out[rows] += g[rows, None] * luts.material(int(k)).XYZ[0, 0, 0]
        return out

    def _depth_image(self, name: str):
        """Distance (h, w) from projector ``name`` at its scene pose to what each pixel hits (inf: nothing)."""
        if name not in self._depth:
            spec = self.scene.projectors[name]
            intr = scaled_intrinsics(spec.intrinsics, BLACK_SCALE)
            geometry = self.station.geometry(name, spec.pose, BLACK_SCALE)
            depth = np.full(intr.width * intr.height, np.inf)
            depth[geometry.index] = geometry.distance
            depth[geometry.occluded] = -np.inf
            self._depth[name] = (depth.reshape(intr.height, intr.width), intr)
        return self._depth[name]

    def converge(self, names, variant: str, options: SolveOptions, poses: dict) -> StrayField:
        """The indirect light of ``names`` solved together for ``variant`` (others show black)."""
        bounces = self.scene.interreflection.bounces
        if bounces == 0:
            return StrayField(None, {})
        t0 = time.perf_counter()
        model = self.model
        t1 = time.perf_counter()
        others = [o for o in self.scene.projectors if o not in names]
        E_black = np.zeros((model.patches.n_patches, len(self.scene.ambient.irradiance)))
        for other in others:
            spec = self.scene.projectors[other]
            intr = scaled_intrinsics(spec.intrinsics, COARSE_SCALE)
            geometry = self.station.geometry(other, spec.pose, COARSE_SCALE)
            luts = self.station.luts(other)
            E_black += patch_irradiance(
                model.patches, luts, geometry, intr, None, stride_for(model.patches, geometry, intr)
            )
        coarse = {}
        for name in names:
            spec = self.scene.projectors[name]
            geometry = self.station.geometry(name, poses.get(name) or spec.pose, COARSE_SCALE)
            intr = scaled_intrinsics(spec.intrinsics, COARSE_SCALE)
            coarse[name] = (geometry, intr, self.black_XYZ(name, geometry, others))
        key = (tuple(names), variant, options)
        field = self._fields.get(key)
        iterations = ITERATIONS if field is None else WARM_ITERATIONS
        if field is None:
            field = np.zeros((model.patches.n_receivers, 3))
        for _ in range(iterations):
            E = E_black.copy()
            for name, (geometry, intr, black) in coarse.items():
                luts = self.station.luts(name)
                extra = black + model.at_hits(geometry.face, geometry.point, field)
                frame = solve_frame(luts, geometry, variant, options, extra_XYZ=extra)
                E += patch_irradiance(
                    model.patches, luts, geometry, intr, frame.rgb, stride_for(model.patches, geometry, intr)
                )
            field = model.receiver_XYZ(E, bounces)
        self._fields[key] = field
        timings = {"interreflection_setup": (t1 - t0) * 1e3, "interreflection": (time.perf_counter() - t1) * 1e3}
        return StrayField(field, timings)

    def extra_XYZ(self, name: str, geometry, field: StrayField) -> np.ndarray:
        """(n, 3) cd/m² of stray light on the hits of ``geometry`` (projector ``name``, solved alone)."""
        others = [o for o in self.scene.projectors if o != name]
        extra = self.black_XYZ(name, geometry, others)
        if field.receiver_XYZ is not None and geometry.index.size:
            extra += self.model.at_hits(geometry.face, geometry.point, field.receiver_XYZ)
        return extra
