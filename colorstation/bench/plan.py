"""``colorstation bench plan``: pose-guidance throughput and search quality on the demo.

Throughput: poses scored per second by :class:`PoseScorer` at the search's
preview scale, beside the same score from full-resolution frames (what
watching ``compensate``'s output pose by pose would cost), and the ratio.
Quality (``--quality``): the best and median of random poses in the region,
the search's answer and the best of a dense exhaustive grid, each scored at
the verification scale so the figures compare.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[2]
DEMO_SCENE = REPO / "measurements" / "demo" / "scene.toml"
DEMO_REGION = {"position_min": [-1.6, -2.6, 0.2], "position_max": [1.6, -1.0, 1.4], "aim": [0.0, 0.0, 0.58]}
DEMO_VARIANTS = ("sand", "graphite", "red")


def _positions(lo, hi, count, rng) -> np.ndarray:
    return lo + rng.random((count, 3)) * (hi - lo)


def _rate(scorer, positions, scale) -> float:
    t0 = time.perf_counter()
    for p in positions:
        scorer.score(p[None], scale=scale)
    return len(positions) / (time.perf_counter() - t0)


def run_plan_bench(
    scene=None, projector="main", variants=DEMO_VARIANTS, region=None, poses=20, quality=False, grid=7, seed=0
) -> dict:
    """Measure throughput (and with ``quality`` the search against random and exhaustive) ; returns the report."""
    from colorstation.plan.region import Region, load_region
    from colorstation.plan.score import PoseScorer
    from colorstation.plan.search import SearchSettings, plan_poses
    from colorstation.station import Station

    station = Station(str(scene or DEMO_SCENE))
    if region is None:
        region = Region(
            *(np.asarray(DEMO_REGION[k], dtype=np.float64) for k in ("position_min", "position_max", "aim"))
        )
    else:
        region = load_region(region)
    settings = SearchSettings(seed=seed)
    scorer = PoseScorer(station, [projector], list(variants), region.aim, scale=0.1)
    rng = np.random.default_rng(seed)
    lo, hi = region.position_min, region.position_max
    scorer.score(lo[None])  # kernels compiled, LUT set-up built: not timed
    scorer.score(lo[None], scale=1.0)
    preview = _rate(scorer, _positions(lo, hi, poses, rng), scorer.scale)
    full = _rate(scorer, _positions(lo, hi, max(2, poses // 10), rng), 1.0)
    report = {
        "scene": str(station.scene.source),
        "projector": projector,
        "variants": list(variants),
        "preview_scale": scorer.scale,
        "poses_per_s": {"preview": preview, "full_resolution": full},
        "speedup": preview / full,
    }
    if quality:
        verify = settings.verify_scale
        rand = sorted((scorer.score(p[None], scale=verify).score for p in _positions(lo, hi, 48, rng)), reverse=True)
        t0 = time.perf_counter()
        n0 = scorer.evaluations
        results = plan_poses(scorer, region, settings)
        search_s, search_poses = time.perf_counter() - t0, scorer.evaluations - n0
        answer = scorer.score(results[0].poses[projector].position[None], scale=verify).score
        axes = [np.linspace(lo[i], hi[i], grid) for i in range(3)]
        cells = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)
        coarse = [(scorer.score(p[None]).score, i) for i, p in enumerate(cells)]
        top = [cells[i] for _, i in sorted(coarse, reverse=True)[:5]]
        exhaustive = max(scorer.score(p[None], scale=verify).score for p in top)
        report["quality"] = {
            "random_48": {"best": rand[0], "median": float(np.median(rand))},
            "search": {"score": answer, "poses": search_poses, "seconds": search_s},
            "exhaustive": {"grid": f"{grid}³", "poses": len(cells), "best": exhaustive},
            "scale": verify,
        }
    return report


def format_report(report: dict) -> str:
    rate = report["poses_per_s"]
    lines = [
        f"pose scoring, {report['projector']} × {len(report['variants'])} variants ({report['scene']})",
        f"  preview (scale {report['preview_scale']:g}): {rate['preview']:.2f} poses/s",
        f"  full resolution:        {rate['full_resolution']:.2f} poses/s",
        f"  ratio preview / full:   {report['speedup']:.1f}×",
    ]
    q = report.get("quality")
    if q:
        lines += [
            f"scores at scale {q['scale']:g}:",
            f"  48 random poses: best {q['random_48']['best']:.3f}, median {q['random_48']['median']:.3f}",
            f"  search: {q['search']['score']:.3f} ({q['search']['poses']} poses, {q['search']['seconds']:.0f} s)",
            f"  exhaustive {q['exhaustive']['grid']} grid ({q['exhaustive']['poses']} poses): "
            f"best {q['exhaustive']['best']:.3f}",
            f"  search / exhaustive: {q['search']['score'] / q['exhaustive']['best']:.3f}",
        ]
    return "\n".join(lines)
