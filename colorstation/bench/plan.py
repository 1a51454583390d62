"""``colorstation bench plan``: pose-guidance throughput and search quality on the demo.

Throughput: poses scored per second at the search's preview scale by the
fused in-gamut kernel (:mod:`colorstation.plan.gamut`, in the batches the
search scores), beside its peer in the same run — the same score read off
the frames ``compensate`` solves, pose by pose — with the ratio and their
largest difference; and full-resolution frames (what watching
``compensate``'s output pose by pose would cost).
Quality (``--quality``): the best and median of random poses in the region,
the search's answer and the best of a dense exhaustive grid, each scored at
the verification scale so the figures compare.
"""

from __future__ import annotations

import os
import time
from pathlib import Path

import numba
import numpy as np

REPO = Path(__file__).resolve().parents[2]
DEMO_SCENE = REPO / "measurements" / "demo" / "scene.toml"
DEMO_REGION = {"position_min": [-1.6, -2.6, 0.2], "position_max": [1.6, -1.0, 1.4], "aim": [0.0, 0.0, 0.58]}
DEMO_VARIANTS = ("sand", "graphite", "red")
KERNEL_POSES = 256
"""Poses the kernel is timed on (at least): a few dozen take it too little time to measure."""


def _positions(lo, hi, count, rng) -> np.ndarray:
    return lo + rng.random((count, 3)) * (hi - lo)


def _rate(score, positions, scale, batch=1) -> tuple[float, float, list]:
    """Poses per second (wall clock) and CPU ms per pose (all threads) of ``score`` (PoseScorer.score_many,
    or a one-pose method with ``batch`` 1), and the scores."""
    out = []
    t0, c0 = time.perf_counter(), time.process_time()
    for i in range(0, len(positions), batch):
        if batch == 1:
            out.append(score(positions[i][None], scale=scale))
        else:
            out.extend(score([p[None] for p in positions[i : i + batch]], scale=scale))
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    return len(positions) / wall, 1e3 * cpu / len(positions), [r.score for r in out]


def run_plan_bench(
    scene=None, projector="main", variants=DEMO_VARIANTS, region=None, poses=20, quality=False, grid=7, seed=0
) -> dict:
    """Measure throughput (and with ``quality`` the search against random and exhaustive) ; returns the report."""
    from colorstation.plan.region import Region, load_region
    from colorstation.plan.score import PoseScorer
    from colorstation.plan.search import SearchSettings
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
    scorer.frame_score(lo[None])
    scorer.frame_score(lo[None], scale=1.0)
    positions = _positions(lo, hi, max(poses, KERNEL_POSES), rng)
    frames, frames_cpu, frame_scores = _rate(scorer.frame_score, positions[:poses], scorer.scale)
    full, _, _ = _rate(scorer.frame_score, positions[: max(2, poses // 10)], 1.0)
    report = {
        "scene": str(station.scene.source),
        "projector": projector,
        "variants": list(variants),
        "preview_scale": scorer.scale,
        "poses_per_s": {"frames": frames, "full_resolution": full},
        "cpu_ms_per_pose": {"frames": frames_cpu},
        "kernel": scorer.frames_reason or "in-gamut kernel",
        "load_average": os.getloadavg()[0],
        "cpus": os.cpu_count(),
        "numba_threads": numba.get_num_threads(),
    }
    if scorer.gamut is not None:
        kernel, kernel_cpu, kernel_scores = _rate(scorer.score_many, positions, scorer.scale, scorer.batch)
        report["poses_per_s"]["kernel"] = kernel
        report["cpu_ms_per_pose"]["kernel"] = kernel_cpu
        report["kernel_batch"] = scorer.batch
        report["kernel_poses"] = len(positions)
        report["agreement"] = float(np.max(np.abs(np.subtract(kernel_scores[:poses], frame_scores))))
        report["speedup"] = kernel / frames
    if quality:
        report["quality"] = _quality(scorer, region, settings, projector, grid, rng)
    return report


def _quality(scorer, region, settings, projector, grid, rng) -> dict:
    """Random poses, the search (defaults and a 4× budget) and an exhaustive grid, scored at the verify scale."""
    from dataclasses import replace

    from colorstation.plan.search import plan_poses

    verify = settings.verify_scale
    lo, hi = region.position_min, region.position_max

    def scores(positions, scale=verify):
        return [r.score for r in scorer.score_many([p[None] for p in positions], scale=scale)]

    rand = sorted(scores(_positions(lo, hi, 48, rng)), reverse=True)
    searches = {}
    wide = replace(
        settings, initial=4 * settings.initial, population=4 * settings.population, rounds=2 * settings.rounds
    )
    for label, chosen in (("search", settings), ("search_4x", wide)):
        t0, n0 = time.perf_counter(), scorer.evaluations
        results = plan_poses(scorer, region, chosen)
        seconds, evaluated = time.perf_counter() - t0, scorer.evaluations - n0
        answer = scorer.frame_score(results[0].poses[projector].position[None], scale=verify).score
        searches[label] = {"score": answer, "poses": evaluated, "seconds": seconds}
    axes = [np.linspace(lo[i], hi[i], grid) for i in range(3)]
    cells = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)
    coarse = scores(cells, scorer.scale)
    top = cells[np.argsort(coarse)[::-1][:5]]
    return {
        "random_48": {"best": rand[0], "median": float(np.median(rand))},
        **searches,
        "exhaustive": {"grid": f"{grid}³", "poses": len(cells), "best": max(scores(top))},
        "scale": verify,
    }


def format_report(report: dict) -> str:
    rate, cpu = report["poses_per_s"], report["cpu_ms_per_pose"]
    lines = [f"pose scoring, {report['projector']} × {len(report['variants'])} variants ({report['scene']})"]
    scale = f"scale {report['preview_scale']:g}"
    if "kernel" in rate:
        lines += [
            f"  in-gamut kernel ({scale}, {report['kernel_batch']} poses a call): {rate['kernel']:.1f} poses/s "
            f"({cpu['kernel']:.2f} CPU ms a pose)",
            f"  frames ({scale}, pose by pose, its peer):      {rate['frames']:.2f} poses/s "
            f"({cpu['frames']:.2f} CPU ms a pose)",
            f"  kernel / frames: {report['speedup']:.1f}×, largest score difference {report['agreement']:.1e}",
        ]
    else:
        lines += [
            f"  frames ({scale}): {rate['frames']:.2f} poses/s (no in-gamut kernel: {report['kernel']})",
        ]
    lines += [
        f"  full-resolution frames: {rate['full_resolution']:.2f} poses/s",
        f"  load average {report['load_average']:.1f} on {report['cpus']} CPUs, "
        f"{report['numba_threads']} numba threads",
    ]
    q = report.get("quality")
    if q:
        lines += [
            f"scores at scale {q['scale']:g}:",
            f"  48 random poses: best {q['random_48']['best']:.3f}, median {q['random_48']['median']:.3f}",
            *(
                f"  {label}: {q[key]['score']:.3f} ({q[key]['poses']} poses, {q[key]['seconds']:.1f} s)"
                for key, label in (("search", "search (defaults)"), ("search_4x", "search, 4× the poses"))
            ),
            f"  exhaustive {q['exhaustive']['grid']} grid ({q['exhaustive']['poses']} poses): "
            f"best {q['exhaustive']['best']:.3f}",
            f"  search / exhaustive: {q['search']['score'] / q['exhaustive']['best']:.3f}",
        ]
    return "\n".join(lines)
