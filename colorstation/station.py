"""The engine's front door: a scene, its ray caster and per-projector LUTs.

A :class:`Station` holds what is expensive and pose-independent (the BVH,
the transported LUTs and their inversion structures) so that a new pose or
variant costs one frame solve. The GUI and the CLI both use it.
"""

from __future__ import annotations

import time
from dataclasses import replace
from functools import cached_property

import numpy as np

from colorstation.errors import SceneError
from colorstation.geometry.raycast import make_caster
from colorstation.poses import Pose
from colorstation.scene import Scene, load_scene
from colorstation.solve.frame import ProjectorFrame, SolveOptions, auto_offset, solve_frame
from colorstation.solve.luts import ProjectorLUTs
from colorstation.solve.offset import AUTO
from colorstation.solve.pixels import PixelGeometry, cast_pixels, scaled_intrinsics
from colorstation.stray.compensation import StrayLight

OFFSET_PASSES = 3
OFFSET_TOLERANCE = 0.05
"""ΔL*: A_g "auto" is final once a re-estimate moves it less than this."""


class Station:
    """Solve frames for the projectors of one scene.

    Parameters
    ----------
    scene : Scene or path of a scene TOML
    raycast : primary-visibility backend: "raster" (exact z-buffer, default), "embree" or "numpy"
    linearize : invert in linear-light coordinates (colorstation.lut.linearize)
    lut_model : "auto", "on" or "off" for every projector (colorstation.lut.model.sparse);
        None: each projector's ``lut_model`` scene key
    """

    def __init__(
        self, scene: Scene | str, raycast: str = "raster", linearize: bool = True, lut_model: str | None = None
    ):
        self.scene = scene if isinstance(scene, Scene) else load_scene(scene)
        self.raycast = raycast
        self.linearize = linearize
        self.lut_model = lut_model
        self._luts: dict[str, ProjectorLUTs] = {}
        self._geometry: dict[tuple[str, float], tuple] = {}  # (name, scale) → (projector spec, geometry)

    @cached_property
    def stray(self) -> StrayLight:
        """Interreflection and other projectors' black (colorstation.stray), built on first use."""
        return StrayLight(self)

    @cached_property
    def caster(self):
        return make_caster(self.scene.mesh, self.raycast)

    def under_room(self, irradiance) -> Station:
        """This station in another room light: E_up (n_λ,) W m⁻² nm⁻¹ replaces ``[ambient] irradiance``
        (a re-read of the room, colorstation.measure.ambient). The ray caster and the LUTs' transport
        and inversion structures are shared; the design white stays the scene's, so desired colours
        do not move with the room."""
        ambient = replace(self.scene.ambient, irradiance=np.asarray(irradiance, dtype=np.float64))
        other = Station(replace(self.scene, ambient=ambient), self.raycast, self.linearize, self.lut_model)
        if "caster" in self.__dict__:
            other.__dict__["caster"] = self.caster
        other._geometry = self._geometry  # same mesh and poses: the same hits
        other._luts = {name: luts.under_room(other.scene) for name, luts in self._luts.items()}
        return other

    def share_geometry(self, other: Station) -> None:
        """Take ``other``'s ray caster and cast scene poses where both scenes cast alike: the same mesh and
        face materials, and per projector the same intrinsics and pose (two designs of one scene, as the
        demo's): the cast is a third of a frame. Anything different is cast afresh on use."""
        mine, theirs = self.scene, other.scene
        if not (
            np.array_equal(mine.mesh.vertices, theirs.mesh.vertices)
            and np.array_equal(mine.mesh.faces, theirs.mesh.faces)
            and np.array_equal(mine.face_material, theirs.face_material)
        ):
            return
        if self.raycast == other.raycast and "caster" in other.__dict__:
            self.__dict__["caster"] = other.caster
        for (name, scale), (spec, geometry) in other._geometry.items():
            own = mine.projectors.get(name)
            if own is not None and _same_view(own, spec):
                self._geometry[(name, scale)] = (own, geometry)

    def check_projector(self, name: str) -> None:
        if name not in self.scene.projectors:
            raise SceneError(
                f"unknown projector {name!r}",
                file=self.scene.source,
                key="projectors",
                expected=f"one of {sorted(self.scene.projectors)}",
            )

    def luts(self, name: str) -> ProjectorLUTs:
        self.check_projector(name)
        if name not in self._luts:
            self._luts[name] = ProjectorLUTs(self.scene, name, self.caster, self.linearize, self.lut_model)
        return self._luts[name]

    def geometry(self, name: str, pose: Pose | None = None, scale: float = 1.0) -> PixelGeometry:
        """Per-pixel geometry of projector ``name`` at ``pose`` (default: the scene's).

        The scene's own pose is cast once per scale and kept (the variants of a demo or a batch
        share it: the cast is a third of a frame); a pose given is cast afresh (tracking moves it).
        """
        self.check_projector(name)
        spec = self.scene.projectors[name]
        kept = self._geometry.get((name, scale)) if pose is None else None
        if kept is not None and kept[0] is spec:  # the same projector entry (a replaced one is cast again)
            return kept[1]
        geometry = cast_pixels(
            self.caster, self.scene.face_material, scaled_intrinsics(spec.intrinsics, scale), pose or spec.pose
        )
        if pose is None:
            self._geometry[(name, scale)] = (spec, geometry)
        return geometry

    def solve(
        self,
        name: str,
        variant: str,
        options: SolveOptions = SolveOptions(),
        pose: Pose | None = None,
        scale: float = 1.0,
        geometry: PixelGeometry | None = None,
        together: dict | None = None,
        refine_stray: bool = True,
        check=None,
        black_at=None,
    ) -> ProjectorFrame:
        """Solve projector ``name`` for ``variant`` (a new pose or a cached geometry).

        The other scene projectors show black and their black level is part of
        the light; with ``[interreflection]`` so is the light the mock-up
        throws on itself (colorstation.stray). ``together`` {projector: Pose
        or None (the scene's)}: the projectors lit with it (a split, ``name``
        among them), whose light bounces together; where their images do not
        overlap, the partner's black is stray light as any other's.
        ``refine_stray=False`` reuses the last interreflection field as it is
        (a coarse estimate for a preview while a projector moves; the next
        refined solve converges it from there). ``check`` is called between
        the stages and blocks of the solve (``solve_frame``); raising from it
        stops the solve. ``black_at`` (n,) bool over the geometry's hits: out
        of gamut there, black instead of the fallback (``solve_frame``).
        """
        luts = self.luts(name)
        if geometry is None:
            geometry = self.geometry(name, pose, scale)
        if options.lightness_offset == AUTO:
            options = replace(
                options, lightness_offset=self.lightness_offset([name], variant, options, {}, {name: geometry})
            )
        extra, indirect, timings = None, None, {}
        if self.stray.active:
            poses = {**(together or {}), name: geometry.pose or pose}
            field = self.stray.converge(tuple(together or (name,)), variant, options, poses, refine_stray)
            t0 = time.perf_counter()
            extra, indirect = self.stray.parts(name, geometry, field, check=check)
            timings = dict(field.timings_ms, stray_pixels=(time.perf_counter() - t0) * 1e3)
        frame = solve_frame(luts, geometry, variant, options, extra_XYZ=extra, check=check, black_at=black_at)
        if indirect is not None:
            image = np.full(geometry.size, np.nan, dtype=np.float32)
            image[geometry.index] = indirect[:, 1]
            frame.indirect_Y = image.reshape(geometry.height, geometry.width)
        frame.timings_ms.update(timings)
        frame.warnings = tuple(self.scene.warnings) + tuple(luts.spec.lut.warnings)
        frame.lightness_offset = options.lightness_offset
        return frame

    def lightness_offset(
        self, names, variant: str, options: SolveOptions, poses: dict, geometries: dict | None = None
    ) -> float:
        """A_g "auto" of ``names`` solved together: the largest any of their pixels needs (Siegl eq. 7–8).

        A numeric ``options.lightness_offset`` is returned as it is. The floor
        each pixel must clear includes the stray light, and interreflection
        grows with A_g, so the offset is re-estimated with the stray light of
        the last one (:data:`OFFSET_PASSES` times at most, until it moves
        less than :data:`OFFSET_TOLERANCE` ΔL*).
        """
        if options.lightness_offset != AUTO:
            return float(options.lightness_offset)
        geometries = dict(geometries or {})
        for name in names:
            if name not in geometries:
                geometries[name] = self.geometry(name, poses.get(name))
        offset = 0.0
        names = tuple(names)
        at = {name: geometries[name].pose or poses.get(name) for name in names}
        for _ in range(OFFSET_PASSES):
            trial = replace(options, lightness_offset=offset)
            need = 0.0
            field = self.stray.converge(names, variant, trial, at) if self.stray.active else None
            for name in names:
                geometry = geometries[name]
                extra = self.stray.extra_XYZ(name, geometry, field) if field is not None else None
                need = max(need, auto_offset(self.luts(name), geometry, variant, trial, extra))
            converged = abs(need - offset) < OFFSET_TOLERANCE or self.scene.interreflection.bounces == 0
            offset = need
            if converged:
                break
        return offset


def _same_view(a, b) -> bool:
    """Whether projector entries ``a`` and ``b`` see the mesh alike (intrinsics and pose)."""
    return (
        a.intrinsics == b.intrinsics
        and np.array_equal(a.pose.rotation, b.pose.rotation)
        and np.array_equal(a.pose.position, b.pose.position)
    )
