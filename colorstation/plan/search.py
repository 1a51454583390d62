"""Search the region for the best projector positions (docs/planning.md).

Two stages, both on the station's own prediction (:class:`PoseScorer`):

1. a Latin hypercube of ``initial`` feasible positions over the allowed box
   (one 3-D block per projector, so two projectors search 6-D), plus the
   scene's own pose where it is allowed;
2. ``rounds`` of a (μ, λ) evolution strategy: ``population`` positions drawn
   around the ``elite`` best so far with a Gaussian step (a share of the box)
   that shrinks when a round finds nothing better — the score is piecewise
   constant at pixel level, which a gradient or simplex method stalls on.

The best few are then scored again at ``verify_scale`` from solved frames
(:meth:`PoseScorer.frame_score`) so that the score the command reports for
its answer comes from the finer frames ``compensate`` would write.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.stats import qmc

from colorstation.errors import ColorstationError
from colorstation.plan.region import Region
from colorstation.plan.score import PoseScore, PoseScorer


@dataclass(frozen=True)
class SearchSettings:
    """How hard :func:`plan_poses` searches (the search is reproducible for a ``seed``)."""

    initial: int = 48
    """Latin hypercube positions (feasible ones) of the first stage."""
    rounds: int = 8
    """Evolution rounds."""
    population: int = 12
    """Positions drawn per round."""
    elite: int = 4
    """Parents each round draws around, the best most often."""
    step: float = 0.15
    """First Gaussian step as a share of the box's edges."""
    shrink: float = 0.6
    """Factor of the step after a round without gain."""
    verify_scale: float = 0.25
    """Resolution the best are re-scored at, from solved frames."""
    verify_top: int = 3
    """How many of the best may be re-scored."""
    seed: int = 0


def rank_key(region: Region) -> Callable[[PoseScore], tuple]:
    """Sort key, best first: poses lighting at least ``min_lit`` before the others, then by score."""
    return lambda s: (s.lit >= region.min_lit, s.score)


class _Space:
    """The flattened positions of all projectors, (n_projectors·3,), and which are allowed."""

    def __init__(self, scorer: PoseScorer, region: Region):
        self.scorer, self.region, self.n = scorer, region, len(scorer.names)
        self.lo = np.tile(region.position_min, self.n)
        self.hi = np.tile(region.position_max, self.n)

    def feasible(self, x: np.ndarray) -> np.ndarray:
        """(m,) bool for flattened positions ``x`` (m, 3·n)."""
        x = np.atleast_2d(x)
        ok = np.all((x >= self.lo - 1e-12) & (x <= self.hi + 1e-12), axis=1)
        for i in range(self.n):
            p = x[:, 3 * i : 3 * i + 3]
            ok &= ~self.region.in_avoided_box(p)
            if self.region.min_distance > 0:
                ok &= self.scorer.distance_to_object(p) >= self.region.min_distance
        return ok

    def latin(self, count: int, rng: np.random.Generator) -> np.ndarray:
        """Up to ``count`` feasible points of Latin hypercubes over the box (m, 3·n)."""
        found = []
        sampler = qmc.LatinHypercube(d=3 * self.n, seed=rng)
        for _ in range(20):
            x = self.lo + sampler.random(count) * (self.hi - self.lo)
            found.extend(x[self.feasible(x)])
            if len(found) >= count:
                break
        return np.array(found[:count]).reshape(-1, 3 * self.n)


def plan_poses(
    scorer: PoseScorer,
    region: Region,
    settings: SearchSettings = SearchSettings(),
    start: dict | None = None,
    progress: Callable[[str], None] | None = None,
    cancelled: Callable[[], bool] = lambda: False,
) -> list[PoseScore]:
    """Every evaluated pose (set), best first (:func:`rank_key`); the first is the answer.

    ``start`` ({name: (3,)}) is evaluated too where allowed (the scene's
    current poses: the answer is never worse than where the projectors are).
    ``cancelled`` is asked between poses: once it returns True the search
    stops and returns what it has scored (at least one pose).

    Raises
    ------
    ColorstationError
        When no allowed position exists (the box lies inside avoided boxes or
        closer to the object than ``min_distance``).
    """
    rng = np.random.default_rng(settings.seed)
    space = _Space(scorer, region)
    key = rank_key(region)
    x0 = space.latin(settings.initial, rng)
    if start is not None:
        s = np.concatenate([np.asarray(start[name], dtype=np.float64) for name in scorer.names])[None]
        x0 = np.vstack([x0, s[space.feasible(s)]])
    if not len(x0):
        raise ColorstationError(
            "no allowed projector position in the region",
            file=region.source,
            key="position_min/position_max",
            expected="a box not covered by [[avoid]] boxes and farther than min_distance from the object",
        )
    results = _evaluate(scorer, x0, cancelled, at_least=1)
    _say(progress, f"{len(results)} Latin hypercube poses, best {max(results, key=lambda r: key(r[1]))[1].score:.3f}")
    step = settings.step * (space.hi - space.lo)
    best = max(key(r[1]) for r in results)
    for round_ in range(settings.rounds):
        if cancelled():
            break
        results.sort(key=lambda r: key(r[1]), reverse=True)
        parents = np.array([r[0] for r in results[: settings.elite]])
        children = _children(space, parents, step, settings.population, rng)
        results += _evaluate(scorer, children, cancelled)
        now = max(key(r[1]) for r in results)
        if now <= best:
            step = step * settings.shrink
        best = max(best, now)
        _say(progress, f"round {round_ + 1}/{settings.rounds}: best {best[1]:.3f}")
    if cancelled():  # no verification either: the caller is leaving
        return [r[1] for r in sorted(results, key=lambda r: key(r[1]), reverse=True)]
    return _verify(scorer, results, settings, key)


def _evaluate(scorer: PoseScorer, xs: np.ndarray, cancelled, at_least: int = 0) -> list[tuple[np.ndarray, PoseScore]]:
    """(position, score) of each of ``xs`` (m, 3·n), ``scorer.batch`` at a time, until ``cancelled``
    (asked between batches, once ``at_least`` are scored)."""
    out = []
    for i in range(0, len(xs), scorer.batch):
        if len(out) >= at_least and cancelled():
            break
        batch = xs[i : i + scorer.batch]
        out.extend(zip(batch, scorer.score_many([x.reshape(-1, 3) for x in batch])))
    return out


def _children(space: _Space, parents: np.ndarray, step: np.ndarray, count: int, rng) -> np.ndarray:
    """``count`` feasible points drawn around ``parents`` (p, 3·n), best parent most often."""
    weights = np.log(len(parents) + 1.0) - np.log(np.arange(1, len(parents) + 1))
    weights /= weights.sum()
    out = []
    for _ in range(20 * count):
        x = parents[rng.choice(len(parents), p=weights)] + rng.normal(size=parents.shape[1]) * step
        x = np.clip(x, space.lo, space.hi)
        if space.feasible(x)[0]:
            out.append(x)
            if len(out) == count:
                break
    return np.array(out).reshape(-1, parents.shape[1])


def _verify(scorer: PoseScorer, results, settings: SearchSettings, key) -> list[PoseScore]:
    """Re-score the best at ``verify_scale`` from solved frames until the top of the list is a verified one."""
    verified = 0
    results.sort(key=lambda r: key(r[1]), reverse=True)
    while verified < settings.verify_top and results[0][1].scale != settings.verify_scale:
        x, _ = results.pop(0)
        results.append((x, scorer.frame_score(x.reshape(-1, 3), scale=settings.verify_scale)))
        results.sort(key=lambda r: key(r[1]), reverse=True)
        verified += 1
    return [r[1] for r in results]


def _say(progress, text: str) -> None:
    if progress is not None:
        progress(text)
