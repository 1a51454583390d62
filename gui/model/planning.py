"""Pose → Suggest poses… without Qt: the heat map slice, the top five and the overlay they draw.

:func:`suggest_poses` runs the engine's search (colorstation.plan) for one
projector and scores a slice of the region at the projector's current height
(along the scene's up axis) on a grid, so the 3D view can show where in the
room the variants show best.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from colorstation.plan.region import Region
from colorstation.plan.score import PoseScore, PoseScorer
from colorstation.plan.search import SearchSettings, plan_poses, rank_key
from colorstation.poses import Pose

TOP = 5
HEAT_CELLS = (9, 7)
"""Heat-map grid over the slice's two horizontal axes (63 poses: a minute on 2 cores at scale 0.1)."""
QUICK = SearchSettings(initial=24, rounds=4, population=8)
"""The dialog's search: a smaller budget than the CLI's, the same method."""


@dataclass(frozen=True)
class PlanOverlay:
    """What the 3D view draws for a suggestion.

    projector : the projector planned
    lo, hi : (3,) the region's box
    heat_positions : (n, 3) slice cell centres; heat_scores : (n,) their score (NaN: not allowed)
    ghosts : the top poses (best first) drawn as ghost frusta
    """

    projector: str
    lo: np.ndarray
    hi: np.ndarray
    heat_positions: np.ndarray
    heat_scores: np.ndarray
    ghosts: tuple[Pose, ...]


@dataclass(frozen=True)
class Suggestion:
    """The dialog's result: the top five (distinct) poses and the overlay."""

    top: tuple[PoseScore, ...]
    overlay: PlanOverlay
    height: float
    evaluations: int


def height_axis(up: np.ndarray) -> int:
    """The box axis (0, 1, 2) closest to the scene's up direction."""
    return int(np.argmax(np.abs(np.asarray(up, dtype=np.float64))))


def heat_slice(
    scorer: PoseScorer, region: Region, height: float, cells=HEAT_CELLS, cancelled: Callable[[], bool] = lambda: False
) -> tuple[np.ndarray, np.ndarray]:
    """Scores on a ``cells`` grid of the box's horizontal slice at ``height`` (clamped into the box).

    Returns positions (n, 3) and scores (n,), NaN where a constraint forbids the cell.
    """
    axis = height_axis(scorer.up)
    a, b = [i for i in range(3) if i != axis]
    lo, hi = region.position_min, region.position_max
    grid_a = lo[a] + (np.arange(cells[0]) + 0.5) / cells[0] * (hi[a] - lo[a])
    grid_b = lo[b] + (np.arange(cells[1]) + 0.5) / cells[1] * (hi[b] - lo[b])
    A, B = np.meshgrid(grid_a, grid_b, indexing="ij")
    positions = np.zeros((A.size, 3))
    positions[:, a], positions[:, b] = A.ravel(), B.ravel()
    positions[:, axis] = np.clip(height, lo[axis], hi[axis])
    allowed = ~region.in_avoided_box(positions)
    if region.min_distance > 0:
        allowed &= scorer.distance_to_object(positions) >= region.min_distance
    scores = np.full(len(positions), np.nan)
    cells_allowed = np.flatnonzero(allowed)
    for start in range(0, cells_allowed.size, scorer.batch):  # the in-gamut kernel scores a batch in one call
        if cancelled():
            break
        batch = cells_allowed[start : start + scorer.batch]
        scores[batch] = [r.score for r in scorer.score_many([p[None] for p in positions[batch]])]
    return positions, scores


def suggest_poses(
    scorer: PoseScorer,
    region: Region,
    height: float,
    settings: SearchSettings = QUICK,
    cells=HEAT_CELLS,
    start=None,
    progress: Callable[[str], None] | None = None,
    cancelled: Callable[[], bool] = lambda: False,
) -> Suggestion:
    """Search ``region`` for ``scorer``'s single projector and score the slice at ``height``."""
    (name,) = scorer.names
    results = plan_poses(scorer, region, settings, start=start, progress=progress, cancelled=cancelled)
    top = _distinct(results, rank_key(region), min_gap=0.05 * float(np.linalg.norm(region.size)))
    if progress is not None:
        progress("scoring the heat map slice")
    positions, scores = heat_slice(scorer, region, height, cells, cancelled)
    overlay = PlanOverlay(
        name, region.position_min, region.position_max, positions, scores, tuple(r.poses[name] for r in top)
    )
    return Suggestion(tuple(top), overlay, float(height), scorer.evaluations)


def _distinct(results, key, min_gap: float) -> list[PoseScore]:
    """The best ``TOP`` results whose positions lie at least ``min_gap`` apart (no five near-copies)."""
    chosen: list[PoseScore] = []
    for r in sorted(results, key=key, reverse=True):
        p = next(iter(r.poses.values())).position
        if all(np.linalg.norm(p - next(iter(c.poses.values())).position) >= min_gap for c in chosen):
            chosen.append(r)
        if len(chosen) == TOP:
            break
    return chosen
