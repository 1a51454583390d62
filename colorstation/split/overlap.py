"""Two projectors on one object: both images solved together where they overlap (paper Sec. 6).

Every pixel of each projector is first solved alone by
:func:`colorstation.solve.frame.solve_frame`; pixels whose point the other
projector does not light (``colorstation.split.correspondence``: nearest pixel,
depth test) keep that. In the overlap the first projector named leads
(projector 1 of eq. 19–23), the second follows:

1. where the overlap ends, a pixel's partner may keep its single-projector
   value, or follow a third pixel: then the pixel fills in what that value
   leaves (eq. 22–23), in chains from the edge inwards (``_edge_chains``);
2. at every other leader overlap pixel the colour is split between the two
   projectors at that point — ``search`` (default, ``split_search``: the
   exact split nearest to mid-light for both) or ``greedy`` (the paper's
   eq. 19–23, ``split_greedy``) — and the pixel keeps the leader's share;
3. every other follower overlap pixel fills in what the leader's actual
   value at its partner pixel leaves, by exact inversion;
4. a pixel whose colour, with its partner's actual value, is still off
   (its remainder left the gamut a pixel away from where the split was
   made) fills in its partner's value instead (``_pair``).

Filling in is exact inversion where the remainder is in gamut, and the
nearest colour on the object where it is just outside (``split_points.fill``).

A pixel is reproduced (mask class 3) when the colour predicted at its point
from its own value and its partner pixel's is within ``SOLVED_DELTA_E``.
Both methods are run and counted in each frame's ``overlap`` stats (unless
``compare=False``: the other method's pair repair doubles the fills and
predictions, which a moving preview cannot afford); where no
split makes the colour, ``options.out_of_gamut`` decides (the leader shows
its greedy colour or black, the follower what ``split_points.fill`` gives).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import replace

import numpy as np

from colorstation.errors import ColorstationError, SolveCancelled
from colorstation.invert.threads import kernel_threads
from colorstation.solve.frame import MASK_IN_GAMUT, MASK_OVERLAP, ProjectorFrame, SolveOptions
from colorstation.solve.pixels import scaled_intrinsics
from colorstation.split.correspondence import partner_rows, same_material
from colorstation.split.images import SplitFrame, split_images
from colorstation.split.points import Split, fill, overlap_points, split_lead
from colorstation.split.predict import Predicted, predict, repredict
from colorstation.vocabulary import SPLIT_METHODS

POLISH_ROUNDS = 2
"""Rounds of the pair repair in :func:`_pair`; a repaired pair is consistent after one."""
LINEAR_BLOCK = 1 << 18
"""Hits whose solo drive is linearised between two cancellation checks."""
SINGLE_THREAD_HITS = 1 << 17
"""Hits of the larger image below which the split's passes other than the leader's split and the pair
repair (the solo solves, the correspondence, the overlap points, the edge chains, the border band, the
images) run on one numba thread: at preview scale each is a few milliseconds of CPU or less, and waking
numba's sleeping threads for each of their ~40 launches cost 2–9 ms on busy cores (docs/split.md)."""
MAX_CHAIN = 8
"""Rounds of :func:`_edge_chains`: a chain runs from where the overlap ends into it, one
pixel per round; past a few pixels the round trip a → b → a returns to its start."""


def solve_overlapping(
    station,
    names,
    variant: str,
    options: SolveOptions = SolveOptions(),
    poses: dict | None = None,
    *,
    scale: float = 1.0,
    method: str = "search",
    geometries: dict | None = None,
    cancelled: Callable[[], bool] | None = None,
    compare: bool = True,
) -> dict[str, SplitFrame]:
    """Solve two projectors' images together.

    Parameters
    ----------
    station : colorstation.station.Station
    names : the two projector names, leader first
    variant : variant name
    options : SolveOptions (its method must be ``lut``)
    poses : {name: Pose} overrides of the scene's poses
    scale : image resolution relative to the projectors' (previews)
    method : ``search`` or ``greedy``, the split the images carry
    geometries : {name: PixelGeometry} already cast at ``scale`` (and the
        pose), used instead of casting again (a caller that keeps them)
    cancelled : called between the stages of the solve and between the
        blocks of every pass over the whole overlap (the solo solves, the
        correspondence, the overlap points, the leader's split, each fill
        and its nearest search, the predictions, the images: docs/split.md,
        "Cancellation"); when it returns True the solve stops with
        :class:`SolveCancelled` (a caller that has a newer pose for the
        pair, or is closing)
    compare : also repair and count the other method's split (its
        ``*_solved`` count; None without), as ``compensate`` reports it;
        the images are the same either way

    Returns
    -------
    {name: SplitFrame}
    """
    names = list(names)
    if len(names) != 2 or names[0] == names[1]:
        raise ColorstationError(
            f"a split needs two different projectors, got {names}",
            key="--projector",
            expected="exactly two --projector names",
        )
    method = SPLIT_METHODS.validate(method, key="method")
    if options.method != "lut":
        raise ColorstationError(
            f"two projectors are split with the LUT method, not {options.method!r}", key="--method", expected="lut"
        )
    poses, geometries = poses or {}, geometries or {}

    def check() -> None:
        if cancelled is not None and cancelled():
            raise SolveCancelled(f"the split of {names[0]} and {names[1]} was cancelled")

    luts = [station.luts(name) for name in names]
    geo = [geometries.get(name) or station.geometry(name, poses.get(name), scale) for name in names]
    # A_g "auto": one offset for both images (Siegl eq. 7), before the split aims at it
    offset = station.lightness_offset(names, variant, options, poses, dict(zip(names, geo)))
    options = replace(options, lightness_offset=offset)
    together = {name: g.pose for name, g in zip(names, geo)}
    small = max(g.index.size for g in geo) < SINGLE_THREAD_HITS
    with _threads(small):
        t0 = time.perf_counter()
        intr = [scaled_intrinsics(station.scene.projectors[name].intrinsics, scale) for name in names]
        # b's pixels whose ray ends at each point of a, whatever their material (the border band's), and
        # of those the split's partners: the same material
        lit = [partner_rows(geo[i], geo[1 - i], intr[1 - i], same_material=False, check=check) for i in (0, 1)]
        partner = [same_material(lit[i], geo[i], geo[1 - i]) for i in (0, 1)]
        t_corr = time.perf_counter() - t0
        solo = []
        for i, name in enumerate(names):
            check()
            # the overlap's values are the split's: its solo fallback would be thrown away
            solo.append(
                station.solve(
                    name, variant, options, geometry=geo[i], together=together, check=check, black_at=partner[i] >= 0
                )
            )
        t0 = time.perf_counter()
        P = []
        for i in (0, 1):
            check()
            points = overlap_points(station, luts, i, variant, options, geo[i], geo[1 - i], partner[i], check)
            P.append(_with_stray(station, names, i, variant, options, geo, together, points, check))
        # a solo value is read only where it lights a point of the other (its partner or across a border) and
        # is not itself an overlap pixel: those take the edge chains' or the split's value before anything reads them
        u_solo = [
            _linear(luts[i], solo[i], geo[i], _solo_rows(lit[1 - i], P[i].rows, geo[i].index.size), check)
            for i in (0, 1)
        ]
        check()
        t1 = time.perf_counter()
        t_corr += t1 - t0
        u_known, pending = _edge_chains(luts, P, u_solo, options, check)
    todo = [np.flatnonzero(pending[0]), np.flatnonzero(pending[1])]
    t_lead = time.perf_counter()
    splits = split_lead(luts, P[0].take(todo[0]), options, check, tuple(SPLIT_METHODS) if compare else (method,))
    t_lead = time.perf_counter() - t_lead
    methods = [name for name in splits if compare or name == method]
    results = {}
    for j, name in enumerate(methods):
        check()
        # the last repair may change the known values in place; the others each take a copy
        last = j == len(methods) - 1
        count_only = name != method  # the other method's repair gives its *_solved count, not images
        results[name] = _pair(luts, P, u_known, todo, splits[name], options, check, not last, count_only)
    t2 = time.perf_counter()
    out = {}
    u, predicted = results[method]
    # what each projector makes alone, read before the images are written into its solo frame
    alone = [solo[i].mask.reshape(-1)[geo[i].index[P[i].rows]] == MASK_IN_GAMUT for i in (0, 1)]
    with _threads(small):
        band, band_predicted = _border(station, names, luts, variant, options, geo, together, lit, partner, u, check)
        frames = []
        for i in (0, 1):
            check()
            parts = ((P[i], predicted[i], MASK_OVERLAP), (band[i], band_predicted[i], MASK_IN_GAMUT))
            frames.append(split_images(luts, i, solo[i], geo[i], parts, u, check))
    for i, role in enumerate(("lead", "follow")):
        solved = predicted[i].solved
        frame = frames[i]
        m = int(P[i].rows.size)
        n_solved, gained = int(solved.sum()), int(np.sum(solved & ~alone[i]))
        counts = {
            f"{name}_solved": int(results[name][1][i].solved.sum()) if name in results else None
            for name in SPLIT_METHODS
        }
        frame.overlap.update(
            partner=names[1 - i],
            role=role,
            method=method,
            pixels=m,
            solved=n_solved,
            **counts,
            alone=int(alone[i].sum()),
            gained=gained,
            border=int(band[i].rows.size),
            solved_fraction=n_solved / m if m else None,
            gained_fraction=gained / m if m else None,
        )
        frame.timings_ms.update(correspondence=t_corr * 1e3, split=(t2 - t1) * 1e3, lead_split=t_lead * 1e3)
        out[names[i]] = frame
    return out


def _threads(small: bool):
    """One numba thread for the block when ``small`` (:data:`SINGLE_THREAD_HITS`), else as set."""
    return kernel_threads(1 if small else None)


def _solo_rows(lit: np.ndarray, overlap: np.ndarray, n: int) -> np.ndarray:
    """(n,) bool: the hits of a projector's n that ``lit`` (the other's ``partner_rows``, −1 for none) names,
    less its own overlap pixels' rows ``overlap``."""
    out = np.zeros(n, dtype=bool)
    out[lit[lit >= 0]] = True
    out[overlap] = False
    return out


def _linear(lut, frame: ProjectorFrame, geometry, needed: np.ndarray, check) -> np.ndarray:
    """(n, 3) linear light of ``frame``'s drive values at the hits ``needed`` (n,) bool of ``geometry``.

    NaN at the other hits (the split replaces or never reads them); LINEAR_BLOCK hits a check.
    """
    rgb = frame.rgb.reshape(-1, 3)
    u = np.full((geometry.index.size, 3), np.nan)
    rows = np.flatnonzero(needed)
    for start in range(0, rows.size, LINEAR_BLOCK):
        check()
        block = rows[start : start + LINEAR_BLOCK]
        u[block] = lut.linear(np.nan_to_num(rgb[geometry.index[block]].astype(np.float64)))
    return u


def _with_stray(station, names, i: int, variant: str, options, geo, together: dict, P, check=None):
    """Overlap points of projector ``names[i]`` with the pair's stray light in XYZ_amb and T (eq. 19).

    The stray light is the black of the scene's other projectors and the
    light the mock-up throws on itself from both images (colorstation.stray),
    as in each projector's solo image; none (P as it is) where the pair is the scene's only projectors
    and nothing interreflects.
    """
    if not station.stray.active_for(names) or P.rows.size == 0:
        return P
    field = station.stray.converge(tuple(names), variant, options, together)
    extra = station.stray.extra_XYZ(names[i], geo[i].subset(P.rows), field, tuple(names), check)
    return replace(P, ambient=P.ambient + extra, T=P.T - extra)


def _border(station, names, luts, variant: str, options, geo, together: dict, lit, partner, u, check=None):
    """Pixels outside the overlap that the other projector lights all the same, filled in with its light.

    At a material edge (the crease between two paints) the other projector's
    pixel nearest to a point straddles the edge: the correspondence gives the
    point no partner (its hit is the other material), yet that pixel's drive
    lands on it. Each such pixel fills in what the other's actual value
    leaves (``split_points.fill``), the follower's band first, then the
    leader's: where two band pixels light each other no value makes both
    materials, and the leader leads. ``lit`` and ``partner`` are each
    projector's ``partner_rows`` without and with the material test; ``u``
    (per projector, (n_i, 3) linear light) is updated in place.

    Returns
    -------
    band : per projector, OverlapPoints of its border band
    predicted : per projector, Predicted there with both projectors' final values
    """
    band = []
    for i in (0, 1):
        if check is not None:
            check()
        across = np.where(partner[i] >= 0, -1, lit[i])
        points = overlap_points(station, luts, i, variant, options, geo[i], geo[1 - i], across, check)
        band.append(_with_stray(station, names, i, variant, options, geo, together, points, check))
    for i in (1, 0):
        if check is not None:
            check()
        if band[i].rows.size:
            u[i][band[i].rows], _, _ = fill(luts, band[i], u[1 - i][band[i].partner], i, options, check)
    return band, [predict(luts, band[i], i, u, options, check) for i in (0, 1)]


def _pair(luts, P, u_known, todo, split: Split, options, check=None, copy: bool = True, count_only: bool = False):
    """Both images from the leader's splits ``split`` at its pending pixels ``todo[0]``.

    The follower's pending pixels ``todo[1]`` fill in the leader's values.
    Then, for ``POLISH_ROUNDS``, every overlap pixel whose colour (its value
    plus its partner pixel's) is off by more than SOLVED_DELTA_E fills in
    its partner's value instead, leader first: this repairs a follower pixel
    whose remainder left its gamut a pixel away from where the split was
    made, and a leader pixel whose split changes fast (near where the colour
    stops being feasible), making each such pair consistent. Each point's
    colour is predicted once and again only where a value it depends on
    changed; a follower point whose fill inverted its remainder exactly
    makes its colour (achieved Lab = desired, ΔE* 0, as ``solve_frame``
    says of its in-gamut pixels) and is predicted only when its partner's
    value changes. ``copy=False`` writes into ``u_known`` (its last use).
    ``count_only`` (the other method's repair, for its ``*_solved`` count):
    so is a follower point its fill solved by its nearest colour within
    SOLVED_DELTA_E (the ΔE* a prediction computes), whose Lab and ΔE* are
    then not its own: only ``predicted[i].solved`` holds.

    Returns
    -------
    u : per projector, (n_i, 3) linear-light values of every hit
    predicted : per projector, Predicted at its overlap points
    """
    u = [u_known[0].copy(), u_known[1].copy()] if copy else list(u_known)
    u[0][P[0].rows[todo[0]]] = split.u[:, 0]
    if check is not None:
        check()
    filled = fill(luts, P[1], u[0][P[1].partner[todo[1]]], 1, options, check, at=todo[1])
    u[1][P[1].rows[todo[1]]] = filled[0]
    m = P[1].rows.size
    unknown = np.ones(m, dtype=bool)
    unknown[todo[1][filled[1] if count_only else filled[2]]] = False
    # the points not predicted below make their colour; every other point's Lab and ΔE* are written there
    follower = Predicted(P[1].Lab_des.copy(), np.zeros(m))
    predicted = [predict(luts, P[0], 0, u, options, check), follower]
    predict(luts, P[1], 1, u, options, check, np.flatnonzero(unknown), follower)
    for _ in range(POLISH_ROUNDS):
        for i in (0, 1):
            bad = np.flatnonzero(~predicted[i].solved)
            if check is not None:
                check()
            fixed, ok, _ = fill(luts, P[i], u[1 - i][P[i].partner[bad]], i, options, check, at=bad)
            u[i][P[i].rows[bad[ok]]] = fixed[ok]
            repredict(luts, P, i, bad[ok], u, predicted, options, check)
    return u, predicted


def _edge_chains(luts, P, u_solo, options, check=None):
    """Overlap pixels whose partner's value does not depend on them, resolved in order.

    Where the overlap ends, a pixel's partner may be solved alone, or follow
    a third pixel: then its value is given, and the pixel fills in what it
    leaves (``split_points.fill``). Each round does so for every pixel whose
    partner's value is known, follower first, until none is left or
    ``MAX_CHAIN`` rounds are done.

    Returns
    -------
    u : per projector, (n_i, 3) linear-light values of every hit known so far
    pending : per projector, (m_i,) bool, overlap pixels still to solve
    """
    u = list(u_solo)  # written in place: the solo values are not read again
    known = [np.ones(a.shape[0], dtype=bool) for a in u_solo]
    for i in (0, 1):
        known[i][P[i].rows] = False
    for _ in range(MAX_CHAIN):
        progress = False
        for i in (1, 0):
            ready = np.flatnonzero(~known[i][P[i].rows] & known[1 - i][P[i].partner])
            if ready.size == 0:
                continue
            if check is not None:
                check()
            rows = P[i].rows[ready]
            u[i][rows], _, _ = fill(luts, P[i], u[1 - i][P[i].partner[ready]], i, options, check, at=ready)
            known[i][rows] = True
            progress = True
        if not progress:
            break
    return u, [~known[i][P[i].rows] for i in (0, 1)]
