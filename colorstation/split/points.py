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
from colorstation.invert import invert
from colorstation.lut.transport import form_factor
from colorstation.lut.uniformity import falloff_XYZ, luminance_gain
from colorstation.solve.lightness import desired_per_material
from colorstation.split.correspondence import partner_form_factor
from colorstation.split.greedy import fill_in, greedy_split
from colorstation.split.kernels import lut_forward, pair_light_kernel
from colorstation.split.search import search_split
from colorstation.vocabulary import SPLIT_METHODS

SOLVED_DELTA_E = 0.5
"""A pair makes the colour when its ΔE* (options.metric) on the object is within this. A pair
is exact at one of its two points; at the other the nearest-pixel registration leaves the
change of both contributions over up to half a pixel, a few tenths for saturated colours on a
280-pixel preview; a fifth of the just-noticeable difference (2.3) allows that."""
BLOCK = 1 << 15
"""Points of the leader's split solved together between two cancellation checks. The search
and the greedy split solve every point on its own, so the blocks change no result; a block's
linearisation takes milliseconds, so a cancelled split stops within one."""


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
    station, luts, own: int, variant: str, options, geometry, other_geometry, partner: np.ndarray
) -> OverlapPoints:
    """Inputs of the split at the pixels of ``geometry`` (projector ``own``) with a partner ≥ 0."""
    scene = station.scene
    rows = np.flatnonzero(partner >= 0)
    g_own = form_factor(geometry.distance[rows], geometry.cos_incidence[rows])
    g_other = partner_form_factor(geometry, rows, other_geometry.pose.position)  # eq. 17 at Q
    material = geometry.material[rows]
    ambient, T, Lab_des = (np.zeros((rows.size, 3)) for _ in range(3))
    for k, XYZ_des in desired_per_material(scene, variant, options, luts[own].material_areas).items():
        sel = material == k
        ambient[sel] = scene.ambient.weight(geometry.normal[rows[sel]])[:, None] * luts[own].material(k).ambient
        T[sel] = XYZ_des - ambient[sel]  # eq. 19
        Lab_des[sel] = XYZ_to_Lab(XYZ_des, scene.white.XYZ_n)
    g = np.stack([g_own, g_other] if own == 0 else [g_other, g_own], axis=1)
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


def materials(P: OverlapPoints, luts, check=None, whole: bool = False):
    """(indices into P, the (leader, follower) TetraLUTs) per material present, BLOCK points at most.

    ``check()`` is called before each block (a caller's way to stop by raising);
    ``whole=True`` gives each material in one piece.
    """
    for k in np.unique(P.material):
        idx = np.flatnonzero(P.material == k)
        tetra = tuple(lut.material(int(k)).tetra for lut in luts)
        step = max(idx.size, 1) if whole else BLOCK
        for start in range(0, idx.size, step):
            if check is not None:
                check()
            yield idx[start : start + step], tetra


def split_lead(luts, P: OverlapPoints, options, check=None) -> dict[str, Split]:
    """Split the colour at each point between leader and follower, for each method.

    ``search`` (split_search) and ``greedy`` (split_greedy, the paper's
    eq. 19–23). Where no split is found the leader shows its greedy colour
    (step 4 of split_greedy), or black with ``out_of_gamut = black``, and the
    follower's value is left to :func:`fill`. ``check`` is called before each
    block of points (:func:`materials`) and passed to the search
    (``split_search.search_split``).
    """
    m = P.rows.size
    out = {name: Split(np.zeros((m, 2, 3)), np.zeros(m, dtype=bool)) for name in SPLIT_METHODS}
    for idx, tetra in materials(P, luts, check):
        u_g, ok_g = greedy_split(tetra, P.T[idx], P.g[idx], options.kernels)
        u_s, ok_s = search_split(tetra, P.T[idx], P.g[idx], 0, options.kernels, check)
        # the search never does worse than the greedy: where it finds nothing, the greedy's split
        # (or, unsolved, its colour) is taken
        u_s[~ok_s] = u_g[~ok_s]
        ok_s |= ok_g
        if options.out_of_gamut == "black":
            u_g[~ok_g] = 0.0
            u_s[~ok_s] = 0.0
        for name, u, ok in (("greedy", u_g, ok_g), ("search", u_s, ok_s)):
            out[name].u[idx], out[name].solved[idx] = u, ok
    return out


def fill(luts, P: OverlapPoints, u_other: np.ndarray, own: int, options, check=None) -> Split:
    """Projector ``own``'s values completing the other's given values ``u_other`` (m, 3), eq. 22–23.

    The remainder (T' − g_other · LUT_other(u_other)) / g_own is inverted
    exactly where it lies in ``own``'s gamut. Where it lies just outside
    (the other's value was chosen for a point a fraction of a pixel away,
    with ``own`` at a limit there), the colour of smallest ΔE* on the object
    (eq. 14, ``colorstation.fallback.nearest.search`` through ``apply_fallback``), the other's
    light counted as ambient, is as good: it counts as solved within
    ``SOLVED_DELTA_E``. Beyond that the colour is out of reach and
    ``options.out_of_gamut`` decides ``own``'s value: black, clip (the last
    in-gamut point towards the remainder) or that nearest colour. The exact
    part runs in blocks with ``check`` before each (``split.fused.fill_points``);
    the nearest fallback of the rest is not cut: it starts each pixel from
    its predecessor's optimum, so blocks would move its results (within its
    tolerance).
    """
    m = P.rows.size
    split = Split(np.zeros((m, 2, 3)), np.zeros(m, dtype=bool))
    split.u[:, 1 - own] = u_other
    XYZ_n = luts[0].scene.white.XYZ_n
    for idx, tetra in materials(P, luts, whole=True):
        if P.shift is None:
            coords, found = fill_in(tetra, P.T[idx], P.g[idx], u_other[idx], own, options.kernels, check)
        else:  # eq. 22–23 with the falloff's colour shift of both projectors
            rest = P.T[idx] - P.g[idx, 1 - own, None] * _light(P, idx, 1 - own, tetra, u_other[idx])
            coords, found = invert(
                tetra[own], _unshift(P, idx, own, rest / P.g[idx, own, None]), backend=options.kernels
            )
        split.u[idx[found], own] = coords[found]
        split.solved[idx] = found
        bad = idx[~found]
        if bad.size == 0:
            continue
        g_own = P.g[bad, own]
        ambient = P.ambient[bad] + P.g[bad, 1 - own, None] * _light(P, bad, 1 - own, tetra, u_other[bad])
        remainder = _unshift(P, bad, own, (P.T[bad] + P.ambient[bad] - ambient) / g_own[:, None])
        # the nearest search scores with the scalar part of the falloff; the check below is exact
        context = PixelContext(g_own, ambient, P.Lab_des[bad], XYZ_n, options.metric)
        u, XYZ = apply_fallback("nearest", tetra[own], remainder, context, options.kernels)
        if P.shift is not None:
            XYZ = falloff_XYZ(P.shift[bad, own], XYZ)
        close = (
            delta_E(XYZ_to_Lab(g_own[:, None] * XYZ + ambient, XYZ_n), P.Lab_des[bad], options.metric) <= SOLVED_DELTA_E
        )
        far = ~close
        if options.out_of_gamut != "nearest" and far.any():
            context = PixelContext(g_own[far], ambient[far], P.Lab_des[bad[far]], XYZ_n, options.metric)
            u[far], _ = apply_fallback(options.out_of_gamut, tetra[own], remainder[far], context, options.kernels)
        split.u[bad, own] = u
        split.solved[bad] = close
    return split


def on_object_XYZ(luts, P: OverlapPoints, u: np.ndarray) -> np.ndarray:
    """(m, 3) XYZ on the object of pairs u (m, 2, 3): g_1 LUT_1(u_1) + g_2 LUT_2(u_2) + XYZ_amb (eq. 4–5)."""
    XYZ = P.ambient.copy()
    shift = np.zeros((0, 2, 3, 3)) if P.shift is None else np.ascontiguousarray(P.shift)
    u, g = np.ascontiguousarray(u, dtype=np.float64), np.ascontiguousarray(P.g)
    for idx, tetra in materials(P, luts, whole=True):
        grids = [a for t in tetra for a in (*t.nodes, t.XYZ)]
        pair_light_kernel(idx, u, g, shift, XYZ, *grids)
    return XYZ


def _light(P: OverlapPoints, idx, i: int, tetra, u) -> np.ndarray:
    """Projector i's LUT-space light (n, 3) at points ``idx`` for values u (n, 3), its colour shift applied."""
    XYZ = lut_forward(tetra[i], u)
    return XYZ if P.shift is None else falloff_XYZ(P.shift[idx, i], XYZ)


def _unshift(P: OverlapPoints, idx, i: int, XYZ) -> np.ndarray:
    """LUT_i-space targets (n, 3) of light XYZ wanted from projector i at points ``idx`` (its shift undone)."""
    return XYZ if P.shift is None else np.linalg.solve(P.shift[idx, i], XYZ[..., None])[..., 0]
