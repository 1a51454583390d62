"""The in-gamut share of many poses at once: what ``compensate`` would mark in gamut, without solving drives.

:func:`gamut_model` gathers, once per plan, everything the fused kernel
(:mod:`colorstation.plan.kernels`) needs that does not depend on the pose:
the mesh's raster arrays, each material's ambient colour and TetraLUT (its
packed tetrahedra and bin index), the variants' desired XYZ after eq. 6. It
returns None, with the reason, where the frames hold more than an in-gamut
test against LUT_k can reproduce: another method than the LUT's, A_g "auto"
(it depends on the frame's pixels), light that is not the projector's own
or the room's (interreflection, other projectors' black), a measured falloff
(its per-pixel M_k(q)), or a caster other than the raster caster; the
scorer then solves frames (:class:`colorstation.plan.score.PoseScorer`).

:func:`in_gamut_areas` runs the kernel; :func:`in_gamut_areas_reference`
computes the same from the engine's separate pieces (numpy caster, numpy
transport, the inversion's own entry point).
"""

from __future__ import annotations

import threading
from dataclasses import dataclass, field

import numba
import numpy as np

from colorstation.geometry.camera import Intrinsics, pixel_rays
from colorstation.geometry.raster import RasterCaster, raster_lens, undistorted_grid
from colorstation.geometry.raycast import NumpyCaster
from colorstation.invert import invert
from colorstation.invert.tolerances import TOL
from colorstation.plan.kernels import score_poses
from colorstation.poses import Pose
from colorstation.solve.frame import SolveOptions
from colorstation.solve.kernels import compact_hits_reference, transported_targets_reference
from colorstation.solve.lightness import desired_per_material

KERNEL_AGREEMENT = 1e-3
"""Largest difference (share of the mesh area) between the kernel's score and the frames' that the tests
accept: the same pixels are in gamut and only the order of the area sums differs (measured ≤ 1e-13 on the
demo door); 1e-3 is a few preview pixels, well inside the issue's 0.01."""


class _Scratch:
    """Per-chunk work arrays of :func:`score_poses`, kept from call to call (fresh pages cost more than a pose)."""

    def __init__(self):
        self.lock = threading.Lock()
        self.arrays: tuple | None = None

    def get(self, chunks: int, n_vertices: int, n_faces: int, n_pixels: int) -> tuple:
        a = self.arrays
        if a is None or a[0].shape[0] < chunks or a[5].shape[1] != n_pixels or a[1].shape[1] != n_faces:
            S, F, N = chunks, n_faces, n_pixels
            a = (
                np.empty((S, n_vertices, 3)),
                np.empty((S, F, 9)),
                np.empty((S, F)),
                np.empty((S, F, 4), np.int64),
                np.empty((S, F), np.int64),
                np.empty((S, N), np.int64),
                np.empty((S, N)),
                np.empty((S, N, 3)),
                np.empty((S, N, 3)),
                np.empty((S, N)),
            )
            self.arrays = a
        return a


@dataclass(frozen=True, eq=False)
class GamutModel:
    """What the in-gamut kernel needs of one projector, its materials and the variants.

    mesh : the kernel's mesh tuple (vertices, faces, castable, normals, has_vn, face_material)
    room : (up (3,), floor_ratio, cos_floor)
    ambient : (K, 3) cd/m² each material under E_up
    desired : (n_v, K, 3) cd/m² desired XYZ (eq. 6 applied); wanted : (n_v, K) bool
    gamut, bins : the materials' TetraLUTs and bin indices, concatenated (see ``kernels.score_poses``)
    tetras : the K TetraLUTs themselves (the numpy reference inverts through them)
    source : the scene's Mesh (the numpy reference casts against it)
    scratch : the kernel's work arrays, reused from call to call
    """

    mesh: tuple
    room: tuple
    ambient: np.ndarray
    desired: np.ndarray
    wanted: np.ndarray
    gamut: tuple
    bins: tuple
    tetras: tuple
    source: object
    scratch: _Scratch = field(default_factory=_Scratch)


def unsupported(station, names, options: SolveOptions) -> str | None:
    """Why the in-gamut kernel cannot stand for the frames of ``names`` under ``options`` (None: it can)."""
    if len(names) != 1:
        return "two projectors: the overlap is the split's to solve"
    if options.method != "lut":
        return f"--method {options.method}: in gamut is the drive's predicted ΔE, not the LUT's containment"
    if isinstance(options.lightness_offset, str):
        return 'A_g "auto" depends on each frame\'s pixels'
    if station.stray.active:
        return "interreflection or other projectors' black adds light per pixel"
    luts = station.luts(names[0])
    if any(m.falloff is not None for m in luts.materials.values()):
        return "a measured falloff turns each pixel's target by M_k(q)"
    if not isinstance(station.caster, RasterCaster):
        return f"the {station.raycast} caster: the kernel rasterises"
    return None


def gamut_model(station, name: str, variants, options: SolveOptions, cos_floor: float) -> GamutModel:
    """The :class:`GamutModel` of projector ``name`` for ``variants`` (check :func:`unsupported` first)."""
    scene, luts = station.scene, station.luts(name)
    mats = [luts.material(k) for k in range(len(scene.material_names))]
    caster = station.caster
    mesh = (*caster.raster_arrays(), np.ascontiguousarray(scene.face_material, dtype=np.int64))
    desired = np.zeros((len(variants), len(mats), 3))
    wanted = np.zeros((len(variants), len(mats)), dtype=bool)
    for v, variant in enumerate(variants):
        for k, xyz in desired_per_material(scene, variant, options, luts.material_areas).items():
            desired[v, k], wanted[v, k] = xyz, True
    tetras = tuple(m.tetra for m in mats)
    ix = [t.index for t in tetras]
    gamut = (
        np.ascontiguousarray(np.concatenate([t.packed for t in tetras])),
        np.ascontiguousarray(np.concatenate([t.exclusive for t in tetras])),
        np.ascontiguousarray(np.concatenate([t.neighbours for t in tetras])),
        _offsets([t.n_tetrahedra for t in tetras]),
    )
    bins = (
        np.stack([i.P for i in ix]),
        np.stack([i.origin for i in ix]),
        np.stack([i.lo for i in ix]),
        np.stack([i.fine_scale for i in ix]),
        np.ascontiguousarray(np.stack([i.fine_to_bin for i in ix])),
        np.stack([np.asarray(i.shape, dtype=np.int64) for i in ix]),
        np.ascontiguousarray(np.concatenate([i.start for i in ix])),
        _offsets([i.start.size for i in ix]),
        np.ascontiguousarray(np.concatenate([i.tetra for i in ix])),
        _offsets([i.tetra.size for i in ix]),
        float(TOL.inside_float64),
        float(TOL.shortcut),
    )
    room = (np.asarray(scene.ambient.up, dtype=np.float64), float(scene.ambient.floor_ratio), float(cos_floor))
    ambient = np.stack([np.asarray(m.ambient, dtype=np.float64) for m in mats])
    return GamutModel(mesh, room, ambient, desired, wanted, gamut, bins, tetras, scene.mesh)


def _offsets(sizes) -> np.ndarray:
    return np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)


def in_gamut_areas(model: GamutModel, rotations, positions, intr: Intrinsics) -> tuple[np.ndarray, np.ndarray]:
    """Lit area (P,) and in-gamut area (P, n_v), scene units², of poses ``rotations`` (P, 3, 3), ``positions`` (P, 3).

    ``intr`` : the (preview) intrinsics the pixels are cast with. All poses in
    one parallel call, a chunk of them per numba thread.
    """
    R = np.ascontiguousarray(rotations, dtype=np.float64).reshape(-1, 3, 3)
    C = np.ascontiguousarray(positions, dtype=np.float64).reshape(-1, 3)
    q, _ = undistorted_grid(intr)
    lens = raster_lens(intr)
    lit = np.zeros(len(R))
    shown = np.zeros((len(R), model.desired.shape[0]))
    chunks = max(1, min(len(R), numba.get_num_threads()))
    with model.scratch.lock:
        work = model.scratch.get(chunks, model.mesh[0].shape[0], model.mesh[1].shape[0], intr.n_pixels)
        score_poses(
            R, C, model.mesh, lens, q, model.room, model.ambient, model.desired, model.wanted, model.gamut, model.bins,
            tuple(w[:chunks] for w in work), lit, shown,
        )  # fmt: skip
    return lit, shown


def in_gamut_areas_reference(
    model: GamutModel, rotations, positions, intr: Intrinsics
) -> tuple[np.ndarray, np.ndarray]:
    """Reference of :func:`in_gamut_areas` from the engine's separate pieces: Möller–Trumbore rays (the numpy
    caster), eq. 15–16 with colorstation.lut.transport, ``invert``'s found flags (its numba backend: the
    brute-force numpy inversion takes minutes per frame; tests/invert holds the two equal) and
    score.pixel_areas' formula."""
    up, floor_ratio, cos_floor = model.room
    face_material = model.mesh[5]
    caster = NumpyCaster(model.source)
    q, _ = undistorted_grid(intr)
    R = np.asarray(rotations, dtype=np.float64).reshape(-1, 3, 3)
    C = np.asarray(positions, dtype=np.float64).reshape(-1, 3)
    lit = np.zeros(len(R))
    shown = np.zeros((len(R), model.desired.shape[0]))
    for p, (rotation, position) in enumerate(zip(R, C)):
        hits = caster.cast(*pixel_rays(intr, Pose(rotation, position)))
        index, _ = compact_hits_reference(hits.face, face_material, hits.cos_incidence, model.ambient.shape[0])
        d, cos, normal = hits.distance[index], hits.cos_incidence[index], hits.normal[index]
        area = d**2 / (q[2, index] ** 3 * intr.fx * intr.fy * np.maximum(cos, cos_floor))
        lit[p] = area.sum()
        k_of = face_material[hits.face[index]]
        for k in range(model.ambient.shape[0]):
            sel = k_of == k
            for v in np.flatnonzero(model.wanted[:, k]):
                targets, _, _ = transported_targets_reference(
                    d[sel], cos[sel], normal[sel], up, floor_ratio, model.ambient[k], model.desired[v, k]
                )
                _, found = invert(model.tetras[k], targets)
                shown[p, v] += area[sel][found].sum()
    return lit, shown
