"""Stray light in a solve: other projectors' black and the mock-up's interreflection.

Both enter eq. 15 like the room light, as a per-pixel XYZ added to
XYZ_amb(q) (``solve_frame(extra_XYZ=…)``):

- **Every projector's black.** A scene projector that is not being solved
  shows black, and its black level L_c(0, λ) reaches every point it sees:
  ``g_B(q) · LUT_k^B(0)`` with B's own form factor at q, visible where B's
  depth image at q's projection meets q.
- **Interreflection** (``[interreflection] bounces``): the indirect light
  depends on the drive images, which depend on it. The fixed point is found
  on the patches (flux.py: each lit centroid solved as a pixel): solve, put
  the drives' light on the patches, bounce it (radiosity.py), re-solve with
  the new indirect light — Siegl et al.'s iterative target correction,
  spectral and with the exact LUT inversion in the loop, over-relaxed
  (:data:`RELAXATION`) and stopped when the error left is below
  :data:`TOLERANCE`; a field kept from the previous solve of the same
  projectors, variant and options starts it (a tracked projector moving).
  The full-resolution image is then solved once with the converged field.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from colorstation.geometry.camera import project_points
from colorstation.invert.threads import kernel_threads
from colorstation.solve.frame import SolveOptions, solve_frame
from colorstation.solve.pixels import scaled_intrinsics
from colorstation.stray.black import black_light_kernel
from colorstation.stray.flux import PatchView, patch_irradiance, patch_view
from colorstation.stray.radiosity import Interreflection

# The patches' centroids are solved as hits of an image this much coarser than the projector's
# (it places the falloff; centroids sharing one of its pixels are solved in separate passes).
COARSE_SCALE = 0.25
# Black-level visibility is judged on a depth image this much coarser than the projector's.
BLACK_SCALE = 0.5
MAX_ITERATIONS = 8
# Over-relaxation of the fixed point. The light a field takes away comes back as
# indirect light times λ ∈ [0, ρ] (ρ the largest indirect share, ≲ 0.3 on clay and
# primer), so a plain iteration errs by −λ times the last error and alternates; the
# step ω = 2 / (2 + ρ) errs by at most ρ / (2 + ρ) = 0.13 of it, whatever λ.
RELAXATION = 2.0 / (2.0 + 0.3)
# The fixed point stops when an iteration moves the indirect Y by less than this share of its largest.
TOLERANCE = 5e-3
# A point is seen by another projector when its depth there agrees this well (share of the distance).
DEPTH_TOLERANCE = 0.01
# Hits whose black level is added between two cancellation checks (~15 ms on two cores).
BLACK_BLOCK = 1 << 18


def _present(material: np.ndarray) -> np.ndarray:
    """The materials (k,) present in ``material`` (n,), increasing: runs where it is sorted (a PixelGeometry's is)."""
    if np.all(material[1:] >= material[:-1]):
        return material[np.r_[0, np.flatnonzero(material[1:] != material[:-1]) + 1]]
    return np.unique(material)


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
        self._views: dict = {}

    @property
    def active(self) -> bool:
        """Whether a solve has light other than its own projector's and the room's."""
        return self.scene.interreflection.bounces > 0 or len(self.scene.projectors) > 1

    def active_for(self, names) -> bool:
        """Whether projectors ``names`` solved together get stray light: interreflection, or another's black."""
        return self.scene.interreflection.bounces > 0 or any(o not in names for o in self.scene.projectors)

    @property
    def model(self) -> Interreflection:
        if self._model is None:
            self._model = Interreflection(self.scene, self.station.caster)
        return self._model

    def black_XYZ(self, name: str, geometry, others, check=None) -> np.ndarray:
        """(n, 3) cd/m² the black level of projectors ``others`` puts on the hits of ``geometry``.

        ``check`` is called before each block of :data:`BLACK_BLOCK` hits (a
        caller's way to stop by raising); every hit is computed on its own.
        """
        out = np.zeros((geometry.index.size, 3))
        if geometry.index.size == 0:
            return out
        for other in others:
            luts = self.station.luts(other)
            depth, intr = self._depth_image(other)
            ks = _present(geometry.material)
            black = np.zeros((int(ks[-1]) + 1, 3))
            for k in ks:
                black[k] = luts.material(int(k)).XYZ[0, 0, 0]
            spec = self.scene.projectors[other]
            position = np.asarray(spec.pose.position, dtype=np.float64)
            material = np.ascontiguousarray(geometry.material, dtype=np.int64)
            for start in range(0, out.shape[0], BLACK_BLOCK):
                if check is not None:
                    check()
                block = slice(start, start + BLACK_BLOCK)
                point, normal = geometry.point[block], geometry.normal[block]
                uv, _ = project_points(intr, spec.pose, point)
                # g_B · LUT_k^B(0) where B sees the hit (cos θ / (π d²), eq. 17)
                black_light_kernel(
                    uv, point, normal, material[block], position, depth, DEPTH_TOLERANCE, black, out[block]
                )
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

    def _view(self, name: str, pose) -> PatchView:
        """The patches projector ``name`` lights from ``pose`` (kept for the scene pose of a projector not solved)."""
        spec = self.scene.projectors[name]
        intr = scaled_intrinsics(spec.intrinsics, COARSE_SCALE)
        if pose is not None and pose is not spec.pose:
            return patch_view(self.model.patches, self.model.patch_material, self.station.caster, intr, pose)
        if name not in self._views:
            self._views[name] = patch_view(
                self.model.patches, self.model.patch_material, self.station.caster, intr, spec.pose
            )
        return self._views[name]

    def converge(self, names, variant: str, options: SolveOptions, poses: dict, refine: bool = True) -> StrayField:
        """The indirect light of ``names`` solved together for ``variant`` (others show black).

        ``refine=False`` (a preview while a projector moves): the field kept
        from the last solve of the same projectors, variant and options as it
        is, without an iteration — converged only when there is none yet.

        The fixed point is solved at the patches' centroids (flux.py), from
        the field kept for the same projectors, variant and options when there
        is one; it stops once the error left (estimated from the last two
        steps) is below :data:`TOLERANCE` of the field's largest Y, after
        :data:`MAX_ITERATIONS` at most.
        """
        bounces = self.scene.interreflection.bounces
        if bounces == 0:
            return StrayField(None, {})
        key = (tuple(names), variant, options)
        if not refine and key in self._fields:
            return StrayField(self._fields[key], {"interreflection_iterations": 0})
        t0 = time.perf_counter()
        model = self.model
        t1 = time.perf_counter()
        n_patches = model.patches.n_patches
        others = [o for o in self.scene.projectors if o not in names]
        E_black = np.zeros((n_patches, len(self.scene.ambient.irradiance)))
        for other in others:
            E_black += patch_irradiance(self._view(other, None), self.station.luts(other), None, n_patches)
        views = {}
        for name in names:
            view = self._view(name, poses.get(name))
            blacks = [self.black_XYZ(name, geometry, others) for geometry in view.passes]
            views[name] = (view, blacks)
        field = self._fields.get(key)
        field = np.zeros((model.patches.n_receivers, 3)) if field is None else field
        iterations, last = 0, np.inf
        with kernel_threads(1, blas=True):  # small products: no thread wake-ups on a busy machine
            while iterations < MAX_ITERATIONS:
                iterations += 1
                step = model.receiver_XYZ(E_black + self._direct(views, field, variant, options), bounces) - field
                field = field + RELAXATION * step
                size = float(np.max(np.abs(step[:, 1]), initial=0.0))
                # the error left is at most q / (1 − q) of the step, q the contraction seen (≤ ½ assumed)
                q = min(size / last, 0.5) if np.isfinite(last) else 0.5
                if size * q / (1 - q) <= TOLERANCE * float(np.max(np.abs(field[:, 1]), initial=0.0)):
                    break
                last = size
        self._fields[key] = field
        timings = {
            "interreflection_setup": (t1 - t0) * 1e3,
            "interreflection": (time.perf_counter() - t1) * 1e3,
            "interreflection_iterations": iterations,
        }
        return StrayField(field, timings)

    def _direct(self, views: dict, field: np.ndarray, variant: str, options: SolveOptions) -> np.ndarray:
        """(P, n_λ) the patches' irradiance from the projectors ``views`` solved with the indirect ``field``."""
        model = self.model
        E = np.zeros((model.patches.n_patches, len(self.scene.ambient.irradiance)))
        # each image is solved for the whole colour; where several light a patch they share it
        # (a split gives each a part), so each brings its share of the light there
        lit = np.zeros(model.patches.n_patches)
        for view, _ in views.values():
            lit[view.patch] += 1
        share = 1.0 / np.maximum(lit, 1.0)
        for name, (view, blacks) in views.items():
            luts = self.station.luts(name)
            frames = [
                solve_frame(
                    luts,
                    geometry,
                    variant,
                    options,
                    extra_XYZ=black + model.at_hits(geometry.face, geometry.point, field),
                )
                for geometry, black in zip(view.passes, blacks)
            ]
            E += share[:, None] * patch_irradiance(view, luts, view.drive(frames), model.patches.n_patches)
        return E

    def extra_XYZ(self, name: str, geometry, field: StrayField, together=None, check=None) -> np.ndarray:
        """(n, 3) cd/m² of stray light on the hits of ``geometry`` (projector ``name``).

        ``together`` : the projectors solved with ``name`` (default: it alone);
        the others show black. ``check`` is passed to :meth:`black_XYZ`.
        """
        return self.parts(name, geometry, field, together, check)[0]

    def parts(self, name: str, geometry, field: StrayField, together=None, check=None):
        """(:meth:`extra_XYZ`, its interreflected part (n, 3) cd/m² or None when interreflection is off).

        ``check`` is passed to :meth:`black_XYZ`.
        """
        others = [o for o in self.scene.projectors if o not in (together or (name,))]
        if field.receiver_XYZ is None or geometry.index.size == 0:
            return self.black_XYZ(name, geometry, others, check), None
        indirect = self.model.at_hits(geometry.face, geometry.point, field.receiver_XYZ)
        if not others:
            return indirect, indirect
        return indirect + self.black_XYZ(name, geometry, others, check), indirect
