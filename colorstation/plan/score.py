"""Score a projector pose by what the station predicts the object will show.

Score of a pose = the share of the object's surface area (all of the mesh)
that the projectors light and can show in the variant's colour, averaged over
the variants. It is read off the frames ``compensate`` would solve (same
transport, falloff, ambient, LUT inversion; the split for two projectors), at
``scale`` × the projectors' resolution, each pixel weighted by the surface
area it covers so that the preview's coarser pixels do not bias the share.

Where the frames' in-gamut class is the LUT's containment test and nothing
else (one projector, the LUT method, no per-pixel light but the room's:
:func:`colorstation.plan.gamut.unsupported`), many poses are scored in one
parallel call of the fused in-gamut kernel (:mod:`colorstation.plan.gamut`),
which marks exactly the pixels ``solve_frame`` marks in gamut without solving
their drives; otherwise, and always in :meth:`PoseScorer.frame_score`, the
frames themselves are solved.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np
from scipy.spatial import cKDTree

from colorstation.geometry.raster import undistorted_grid
from colorstation.invert.threads import kernel_threads
from colorstation.plan.gamut import gamut_model, in_gamut_areas, unsupported
from colorstation.poses import Pose, look_at
from colorstation.solve.frame import MASK_IN_GAMUT, MASK_OVERLAP, SolveOptions
from colorstation.solve.pixels import PixelGeometry, scaled_intrinsics
from colorstation.split.correspondence import partner_rows
from colorstation.split.overlap import solve_overlapping

COS_FLOOR = 0.05
"""Smallest cos θ a pixel's area is computed with: a pixel whose centre grazes the
surface (cos θ → 0) would otherwise stand for an unbounded area; below 3° the
strip it hits is a negligible share of a mock-up."""


SINGLE_THREAD_SCALE = 0.3
"""Frames at or below this scale (≤ 130k pixels for 1400 × 1050) are solved with one numba
thread: in a frame that small the parallel kernels spend more on waking and joining their
threads than they save — 13× fewer poses per second on two busy cores (docs/planning.md)."""


KERNEL_BATCH = 16
"""Poses per call of the in-gamut kernel in the search: enough to keep both cores busy, few enough
that a cancelled search stops within ~0.1 s on a loaded machine (it is asked between calls)."""


@dataclass(frozen=True)
class PoseScore:
    """One evaluated pose (set).

    poses : {projector: Pose}
    score : share of the mesh area lit and shown in colour, mean over the variants (0…1)
    lit : share of the mesh area lit by any of the projectors (0…1)
    in_gamut : share of the lit area shown in colour, mean over the variants (0…1)
    per_variant : {variant: score}
    scale : resolution the frames were solved at, relative to the projectors'
    """

    poses: dict
    score: float
    lit: float
    in_gamut: float
    per_variant: dict
    scale: float

    def to_json(self) -> dict:
        """The candidates.jsonl line: one pose as the contract's ``pose``, a pair under ``poses``."""
        line = {"score": self.score, "lit": self.lit, "in_gamut": self.in_gamut}
        poses = {name: pose.to_dict() for name, pose in self.poses.items()}
        if len(poses) == 1:
            line = {"pose": next(iter(poses.values())), **line}
        else:
            line = {"pose": poses[next(iter(poses))], "poses": poses, **line}
        line.update(per_variant=self.per_variant, scale=self.scale)
        return line


def mesh_area(mesh) -> float:
    """Total surface area of ``mesh`` (scene units²)."""
    V = mesh.vertices[mesh.faces]
    return float(0.5 * np.linalg.norm(np.cross(V[:, 1] - V[:, 0], V[:, 2] - V[:, 0]), axis=1).sum())


def pixel_areas(geometry: PixelGeometry, intr) -> np.ndarray:
    """Surface area (n,) in scene units² that each compensable hit's pixel covers.

    A pixel spans 1/(f_x f_y) on the undistorted z = 1 plane, i.e. a solid angle
    of 1/(|q|³ f_x f_y) at the lens (q = (x, y, 1)); at ray distance d on a
    surface turned cos θ from the ray that is d² / (|q|³ f_x f_y cos θ).
    """
    q, _ = undistorted_grid(intr)
    norm = q[2].take(geometry.index)
    cos = np.maximum(geometry.cos_incidence, COS_FLOOR)
    return geometry.distance**2 / (norm**3 * intr.fx * intr.fy * cos)


class PoseScorer:
    """Scores projector positions aimed at ``aim`` for ``variants`` (the station's prediction).

    Parameters
    ----------
    station : colorstation.station.Station (its LUT set-up is reused for every pose)
    names : one or two projector names
    variants : variant names, equally weighted
    aim : (3,) the point every pose looks at
    options : SolveOptions of the frames (default: the LUT method, ``compensate``'s default)
    scale : frame resolution relative to the projectors'
    kernel : score with the fused in-gamut kernel where it stands for the frames (False: always solve frames)

    Attributes
    ----------
    frames_reason : why poses are scored by solving frames (None: by the in-gamut kernel)
    batch : poses worth scoring in one :meth:`score_many` call (a kernel call is cheap per pose; a frame is not)
    """

    def __init__(
        self,
        station,
        names,
        variants,
        aim,
        options: SolveOptions = SolveOptions(),
        scale: float = 0.1,
        kernel: bool = True,
    ):
        self.station, self.names, self.variants = station, list(names), list(variants)
        self.aim = np.asarray(aim, dtype=np.float64)
        self.options, self.scale = options, float(scale)
        scene = station.scene
        for name in self.names:
            station.luts(name)
        for variant in self.variants:
            scene.desired_XYZ(variant)
        self.up = np.asarray(scene.ambient.up, dtype=np.float64)
        self.total_area = mesh_area(scene.mesh)
        mesh = scene.mesh
        self._surface = cKDTree(np.vstack([mesh.vertices, mesh.vertices[mesh.faces].mean(axis=1)]))
        self.evaluations = 0
        self.frames_reason = unsupported(station, self.names, options) if kernel else "frames asked for"
        self.gamut = None
        if self.frames_reason is None:
            self.gamut = gamut_model(station, self.names[0], self.variants, options, COS_FLOOR)
        self.batch = KERNEL_BATCH if self.gamut is not None else 1

    def pose(self, position) -> Pose:
        """The pose at ``position`` (3,) looking at the aim point, no roll (y towards −up)."""
        return look_at(position, self.aim, self.up)

    def distance_to_object(self, positions) -> np.ndarray:
        """(n,) distance from each of ``positions`` (n, 3) to the nearest vertex or face centre."""
        return self._surface.query(np.atleast_2d(positions))[0]

    def score(self, positions, scale: float | None = None) -> PoseScore:
        """Score projectors at ``positions`` ({name: (3,)} or (n_projectors, 3), in ``names`` order)."""
        return self.score_many([positions], scale)[0]

    def score_many(self, positions_list, scale: float | None = None) -> list[PoseScore]:
        """:meth:`score` of each of ``positions_list``; with the in-gamut kernel all in one parallel call."""
        if self.gamut is None:
            return [self.frame_score(p, scale) for p in positions_list]
        scale = self.scale if scale is None else float(scale)
        name = self.names[0]
        positions = [self._positions(p)[name] for p in positions_list]
        poses = [self.pose(p) for p in positions]
        intr = scaled_intrinsics(self.station.scene.projectors[name].intrinsics, scale)
        lit, shown = in_gamut_areas(
            self.gamut, np.stack([p.rotation for p in poses]), np.stack([p.position for p in poses]), intr
        )
        self.evaluations += len(poses)
        out = []
        for pose, lit_area, shown_area in zip(poses, lit, shown):
            per_variant = {v: min(float(a) / self.total_area, 1.0) for v, a in zip(self.variants, shown_area)}
            out.append(self._result({name: pose}, per_variant, float(lit_area) / self.total_area, scale))
        return out

    def frame_score(self, positions, scale: float | None = None) -> PoseScore:
        """:meth:`score` from the frames ``compensate`` would solve (the in-gamut kernel's peer)."""
        positions = self._positions(positions)
        scale = self.scale if scale is None else float(scale)
        with kernel_threads(1 if scale <= SINGLE_THREAD_SCALE else numba.config.NUMBA_NUM_THREADS):
            return self._score(positions, scale)

    def _score(self, positions: dict, scale: float) -> PoseScore:
        poses = {name: self.pose(positions[name]) for name in self.names}
        intr = {name: scaled_intrinsics(self.station.scene.projectors[name].intrinsics, scale) for name in self.names}
        geos = {name: self.station.geometry(name, poses[name], scale) for name in self.names}
        counted = {name: np.ones(geos[name].index.size, dtype=bool) for name in self.names}
        if len(self.names) == 2:  # the overlap is the lead's to count, once
            a, b = self.names
            counted[b] = partner_rows(geos[b], geos[a], intr[a]) < 0
        area = {name: pixel_areas(geos[name], intr[name]) for name in self.names}
        lit = sum(float(area[n][counted[n]].sum()) for n in self.names) / self.total_area
        per_variant = {}
        for variant in self.variants:
            frames = self._frames(variant, poses, geos, scale)
            shown = 0.0
            for name in self.names:
                mask = frames[name].mask.reshape(-1).take(geos[name].index)
                ok = ((mask == MASK_IN_GAMUT) | (mask == MASK_OVERLAP)) & counted[name]
                shown += float(area[name][ok].sum())
            per_variant[variant] = min(shown / self.total_area, 1.0)
        self.evaluations += 1
        return self._result(poses, per_variant, lit, scale)

    def _positions(self, positions) -> dict:
        if not isinstance(positions, dict):
            positions = dict(zip(self.names, np.atleast_2d(positions)))
        return positions

    @staticmethod
    def _result(poses: dict, per_variant: dict, lit: float, scale: float) -> PoseScore:
        score = float(np.mean(list(per_variant.values())))
        lit = min(lit, 1.0)
        return PoseScore(poses, score, lit, score / lit if lit > 0 else 0.0, per_variant, scale)

    def _frames(self, variant, poses, geos, scale) -> dict:
        if len(self.names) == 1:
            name = self.names[0]
            return {name: self.station.solve(name, variant, self.options, geometry=geos[name])}
        # the score reads the images' masks only: no second method's repair for the counts
        return solve_overlapping(
            self.station, self.names, variant, self.options, poses, scale=scale, geometries=geos, compare=False
        )
