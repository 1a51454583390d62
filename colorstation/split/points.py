"""The overlap pixels of one projector, and the two steps that give them drive values.

Used by :mod:`colorstation.split.overlap`. Projector 1 of eq. 19–23 is the leader
(index 0), projector 2 the follower (index 1); values are linear-light
coordinates u (colorstation.lut.linearize), (m, 2, 3) for the pair at m points.

- :func:`split_lead` splits the colour at leader overlap points between the
  two projectors (both methods, ``search`` and ``greedy``);
- :func:`fill` gives one projector the value that completes the other's
  given value at the partner pixel (eq. 22–23), or, where nothing does,
  what ``options.out_of_gamut`` says (paper, end of Sec. 6).
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

from colorstation.colorimetry import XYZ_to_Lab, delta_E
from colorstation.fallback.dispatch import PixelContext, apply_fallback
from colorstation.fallback.nearest.kernels import BLOCK as NEAREST_KERNEL_BLOCK
from colorstation.fallback.nearest.search import nearest_with_delta_E
from colorstation.invert import get_backend, invert
from colorstation.invert.threads import kernel_threads
from colorstation.lut.uniformity import falloff_XYZ, luminance_gain
from colorstation.solve.lightness import desired_per_material
from colorstation.split.fill import fill_indexed
from colorstation.split.fused import fused
from colorstation.split.greedy import fill_in, greedy_split
from colorstation.split.kernels import lut_forward
from colorstation.split.search import search_split
from colorstation.split.targets import targets
from colorstation.vocabulary import SPLIT_METHODS

SOLVED_DELTA_E = 0.5
"""A pair makes the colour when its ΔE* (options.metric) on the object is within this. A pair
is exact at one of its two points; at the other the nearest-pixel registration leaves the
change of both contributions over up to half a pixel, a few tenths for saturated colours on a
280-pixel preview; a fifth of the just-noticeable difference (2.3) allows that."""
BLOCK = 1 << 13
"""Points of the leader's split solved together between two cancellation checks. The greedy
split solves every point on its own and the search chains of ``split.fused.CHAIN`` neighbours
(each from its predecessor's split), so blocks of a multiple of CHAIN change no result. The
greedy split of a block runs uncut: 8192 points take ~10 ms on two quiet cores (32 768 took
120-230 ms of CPU at load 7, past the 50 ms a cancel may take)."""
NEAREST_BLOCK = 1024 * NEAREST_KERNEL_BLOCK
"""Points of a fill's nearest search between two cancellation checks (32 768: ~20 ms on two cores);
a multiple of the kernel's blocks, each of which starts afresh, so the result is the same."""
NEAREST_SERIAL_BELOW = 1 << 12
"""Points below which a fill's nearest search runs on the calling thread alone (~2.5 ms of CPU at most):
between two calls numba's threads fall asleep, and waking them on busy cores took 4–9 ms at load 1.7
for any call (0.2 ms on one thread for 100 points). The kernel's blocks are independent of the thread
count, so the result is the same."""


@dataclass(frozen=True)
class OverlapPoints:
    """The split's inputs at m overlap pixels of one projector.

    rows : (m,) rows of the projector's PixelGeometry; partner : (m,) rows of
    the other projector's (its nearest pixel, correspondence.partner_rows);
    material : (m,); g : (m, 2) form factors of (leader, follower) at the
    points; ambient, T : (m, 3) XYZ_amb and T' = XYZ_des − XYZ_amb (eq. 19),
    cd/m²; Lab_des : (m, 3); shift : (m, 2, 3, 3) or None, each projector's
    falloff at the point (its uniformity file, colorstation.lut.uniformity) less
    its scalar part, which is in ``g``: the light of projector i there is
    g_i · shift_i · LUT_i(u_i). None when neither projector has a file.
    """

    rows: np.ndarray
    partner: np.ndarray
    material: np.ndarray
    g: np.ndarray
    ambient: np.ndarray
    T: np.ndarray
    Lab_des: np.ndarray
    shift: np.ndarray | None = None

    def take(self, keep: np.ndarray) -> OverlapPoints:
        """The points selected by ``keep`` (bool or indices)."""
        values = {f.name: getattr(self, f.name) for f in fields(self)}
        return OverlapPoints(**{k: v if v is None else v[keep] for k, v in values.items()})


@dataclass
class Split:
    """Drive values of both projectors at m points.

    u : (m, 2, 3) linear light (leader, follower); solved : (m,) bool, the
    pair makes the colour (exactly, or within SOLVED_DELTA_E).
    """

    u: np.ndarray
    solved: np.ndarray


def overlap_points(
    station, luts, own: int, variant: str, options, geometry, other_geometry, partner: np.ndarray, check=None
) -> OverlapPoints:
    """Inputs of the split at the pixels of ``geometry`` (projector ``own``) with a partner ≥ 0.

    The form factors, XYZ_amb, T′ and Lab_des are one pass (``split.targets``); ``check`` is called
    before each of its blocks (a caller's way to stop by raising).
    """
    scene = station.scene
    rows = np.flatnonzero(partner >= 0)
    material = geometry.material[rows]
    present = {k for k, _ in material_groups(material)}
    K = len(scene.material_names)
    wanted = np.zeros(K, dtype=bool)
    ambient_k, XYZ_k, Lab_k = (np.zeros((K, 3)) for _ in range(3))
    for k, XYZ_des in desired_per_material(scene, variant, options, luts[own].material_areas).items():
        if k in present:
            wanted[k] = True
            ambient_k[k], XYZ_k[k] = luts[own].material(k).ambient, XYZ_des
            Lab_k[k] = XYZ_to_Lab(XYZ_des, scene.white.XYZ_n)
    position = other_geometry.pose.position  # eq. 17 at Q, toward the other's lens
    tables = (wanted, ambient_k, XYZ_k, Lab_k)
    g, ambient, T, Lab_des = targets(rows, geometry, position, scene.ambient, *tables, own, check)
    shift = _falloff(luts, own, geometry, other_geometry, rows, partner[rows], material, g)
    return OverlapPoints(rows, partner[rows], material, g, ambient, T, Lab_des, shift)


def _falloff(luts, own, geometry, other_geometry, rows, partner, material, g) -> np.ndarray | None:
    """Each projector's M_k at the point (own pixel, partner pixel): its scalar part multiplies ``g``
    (in place), the rest is returned as (m, 2, 3, 3), or None when neither projector has a file."""
    if all(lut.falloff is None for lut in luts):
        return None
    shift = np.broadcast_to(np.eye(3), (rows.size, 2, 3, 3)).copy()
    other = 1 - own
    for k in np.unique(material):
        sel = np.flatnonzero(material == k)
        for i, geo, at in ((own, geometry, rows[sel]), (other, other_geometry, partner[sel])):
            M = luts[i].falloff_matrices(int(k), geo.width, geo.height, geo.index[at])
            if M is None:
                continue
            gain = luminance_gain(M, luts[i].material(int(k)).XYZ[-1, -1, -1])
            g[sel, i] *= gain
            shift[sel, i] = M / gain[:, None, None]
    return shift


def material_groups(material: np.ndarray) -> list[tuple[int, slice | np.ndarray]]:
    """(k, the positions of material k in ``material`` (m,)) for each material present, k increasing.

    Overlap points come sorted by material (a PixelGeometry's hits are, and
    every subset keeps their order), so the positions are a slice of each
    run, found in one pass; otherwise (k,) int64 indices from one stable
    argsort.
    """
    m = material.size
    if m == 0:
        return []
    order = None if np.all(material[1:] >= material[:-1]) else np.argsort(material, kind="stable")
    ordered = material if order is None else material[order]
    cuts = np.flatnonzero(ordered[1:] != ordered[:-1]) + 1
    bounds = zip(np.r_[0, cuts].tolist(), np.r_[cuts, m].tolist())
    return [(int(ordered[a]), slice(a, b) if order is None else order[a:b]) for a, b in bounds]


def materials(P: OverlapPoints, luts, check=None, whole: bool = False):
    """(indices into P, the (leader, follower) TetraLUTs) per material present, BLOCK points at most.

    ``check()`` is called before each block (a caller's way to stop by raising);
    ``whole=True`` gives each material in one piece.
    """
    for k, sel in material_groups(P.material):
        idx = np.arange(P.rows.size)[sel]
        tetra = tuple(lut.material(k).tetra for lut in luts)
        step = max(idx.size, 1) if whole else BLOCK
        for start in range(0, idx.size, step):
            if check is not None:
                check()
            yield idx[start : start + step], tetra


def split_lead(luts, P: OverlapPoints, options, check=None, methods=tuple(SPLIT_METHODS)) -> dict[str, Split]:
    """Split the colour at each point between leader and follower, for each method of ``methods``.

    ``search`` (split_search) and ``greedy`` (split_greedy, the paper's
    eq. 19–23). Where no split is found the leader shows its greedy colour
    (step 4 of split_greedy), or black with ``out_of_gamut = black``, and the
    follower's value is left to :func:`fill`. Without ``greedy`` in
    ``methods`` (solve_overlapping's ``compare=False``) the greedy split runs
    only where the search finds none, for its split or colour there; without
    ``search``, the search does not run. ``check`` is called before each
    block of points (:func:`materials`) and passed to the search
    (``split_search.search_split``).
    """
    m = P.rows.size
    out = {name: Split(np.zeros((m, 2, 3)), np.zeros(m, dtype=bool)) for name in methods}
    for idx, tetra in materials(P, luts, check):
        T, g = P.T[idx], P.g[idx]
        if "search" in methods:
            u_s, ok_s = search_split(tetra, T, g, 0, options.kernels, check)
            # per point the greedy's result does not depend on the others': where it is not counted,
            # only the search's misses need it
            at = np.arange(idx.size) if "greedy" in methods else np.flatnonzero(~ok_s)
        else:
            at = np.arange(idx.size)
        u_g, ok_g = greedy_split(tetra, T[at], g[at], options.kernels)
        if options.out_of_gamut == "black":
            u_g[~ok_g] = 0.0
        if "search" in methods:
            # the search never does worse than the greedy: where it finds nothing, the greedy's split
            # (or, unsolved, its colour) is taken
            miss = ~ok_s[at]
            u_s[at[miss]], ok_s[at[miss]] = u_g[miss], ok_g[miss]
            out["search"].u[idx], out["search"].solved[idx] = u_s, ok_s
        if "greedy" in methods:
            out["greedy"].u[idx], out["greedy"].solved[idx] = u_g, ok_g
    return out


def fill(luts, P: OverlapPoints, u_other: np.ndarray, own: int, options, check=None, at=None):
    """Projector ``own``'s values u (k, 3) completing the other's given values ``u_other`` (k, 3), eq. 22–23.

    Returns u, solved (k,) bool and exact (k,) bool, the points whose
    remainder was inverted exactly (a subset of solved). ``at`` (k,) int64: the points of P to
    fill (default all of them, k = m); ``u_other`` and the result follow it.
    The remainder
    (T' − g_other · LUT_other(u_other)) / g_own is inverted exactly where it
    lies in ``own``'s gamut. Where it lies just outside (the other's value
    was chosen for a point a fraction of a pixel away, with ``own`` at a
    limit there), the colour of smallest ΔE* on the object (eq. 14,
    ``colorstation.fallback.nearest.search``), the other's light counted as
    ambient, is as good: it counts as solved within ``SOLVED_DELTA_E``.
    Beyond that the colour is out of reach and ``options.out_of_gamut``
    decides ``own``'s value: black, clip (the last in-gamut point towards
    the remainder) or that nearest colour. ``check`` is called between
    blocks of the exact part (``split.fused.fill_points``) and of the
    nearest search (:data:`NEAREST_BLOCK`, a multiple of the nearest
    kernel's own blocks, so the cut changes no result).
    """
    at = np.arange(P.rows.size) if at is None else np.asarray(at)
    m = at.size
    u_own, solved, exact = np.empty((m, 3)), np.zeros(m, dtype=bool), np.zeros(m, dtype=bool)
    XYZ_n = luts[0].scene.white.XYZ_n
    for k, sel in material_groups(P.material[at]):
        if check is not None:
            check()
        pts = at[sel]
        tetra = tuple(lut.material(k).tetra for lut in luts)
        u_k = u_other[sel]
        if P.shift is None and fused(options.kernels):
            coords, found, ambient_miss, remainder_miss = fill_indexed(tetra, pts, P.T, P.g, P.ambient, u_k, own, check)
            miss = np.flatnonzero(~found)
            ambient, remainder = ambient_miss[miss], remainder_miss[miss]
        else:
            T, g = P.T[pts], P.g[pts]
            if P.shift is None:
                coords, found = fill_in(tetra, T, g, u_k, own, options.kernels, check)
            else:  # eq. 22–23 with the falloff's colour shift of both projectors
                rest = T - g[:, 1 - own, None] * _light(P, pts, 1 - own, tetra, u_k)
                coords, found = invert(
                    tetra[own], _unshift(P, pts, own, rest / g[:, own, None]), backend=options.kernels
                )
            miss = np.flatnonzero(~found)
            bad = pts[miss]
            ambient = P.ambient[bad] + g[miss, 1 - own, None] * _light(P, bad, 1 - own, tetra, u_k[miss])
            remainder = _unshift(P, bad, own, (T[miss] + P.ambient[bad] - ambient) / g[miss, own, None])
        u_own[sel] = coords  # NaN at the misses, each of which gets a value below
        solved[sel] = exact[sel] = found
        if miss.size == 0:
            continue
        at_miss = np.arange(m)[sel][miss]
        if check is not None:
            check()
        bad = pts[miss]
        g_own = P.g[bad, own]
        # the nearest search scores with the scalar part of the falloff; the check below is exact
        u, XYZ, de = _nearest(tetra[own], remainder, g_own, ambient, P.Lab_des[bad], XYZ_n, options, check)
        if P.shift is None:
            close = de <= SOLVED_DELTA_E
        else:
            XYZ = falloff_XYZ(P.shift[bad, own], XYZ)
            Lab = XYZ_to_Lab(g_own[:, None] * XYZ + ambient, XYZ_n)
            close = delta_E(Lab, P.Lab_des[bad], options.metric) <= SOLVED_DELTA_E
        far = ~close
        if options.out_of_gamut != "nearest" and far.any():
            context = PixelContext(g_own[far], ambient[far], P.Lab_des[bad[far]], XYZ_n, options.metric)
            u[far], _ = apply_fallback(options.out_of_gamut, tetra[own], remainder[far], context, options.kernels)
        u_own[at_miss] = u
        solved[at_miss] = close
    return u_own, solved, exact


def _nearest(tetra, remainder, g, ambient, Lab_des, XYZ_n, options, check=None):
    """u (n, 3), LUT-space XYZ (n, 3) and ΔE* (n,) of eq. 14 at n points, NEAREST_BLOCK points between checks."""
    n = remainder.shape[0]
    u, XYZ, de = np.empty((n, 3)), np.empty((n, 3)), np.empty(n)
    backend = get_backend(options.kernels) if isinstance(options.kernels, str) else options.kernels
    with kernel_threads(1 if n < NEAREST_SERIAL_BELOW else None):
        for start in range(0, n, NEAREST_BLOCK):
            if check is not None:
                check()
            b = slice(start, start + NEAREST_BLOCK)
            context = PixelContext(g[b], ambient[b], Lab_des[b], XYZ_n, options.metric)
            u[b], XYZ[b], de[b] = nearest_with_delta_E(tetra, remainder[b], context, backend)
    return u, XYZ, de


def _light(P: OverlapPoints, idx, i: int, tetra, u) -> np.ndarray:
    """Projector i's LUT-space light (n, 3) at points ``idx`` for values u (n, 3), its colour shift applied."""
    XYZ = lut_forward(tetra[i], u)
    return XYZ if P.shift is None else falloff_XYZ(P.shift[idx, i], XYZ)


def _unshift(P: OverlapPoints, idx, i: int, XYZ) -> np.ndarray:
    """LUT_i-space targets (n, 3) of light XYZ wanted from projector i at points ``idx`` (its shift undone)."""
    return XYZ if P.shift is None else np.linalg.solve(P.shift[idx, i], XYZ[..., None])[..., 0]
