"""``colorstation bench split``: the two-projector split, its search against the vectorised path, cancellation.

On the bundled two-projector demo (measurements/demo/two_projectors.toml,
``main`` leading ``rear``) or any scene with two named projectors:

- **search**: the leader's overlap points at the preview scale, split by the
  fused kernel (``split.fused``, warm starts along chains of neighbours with
  chord steps and predicted starts), by the same kernel with every warm point
  started from its predecessor's split (the search before predicted starts,
  ``predict=False``), by the same kernel with a fresh secant at every step (the
  search before chord steps, ``chord=False``), by the same kernel with every
  point started cold from mid-light (the search before warm starts), by the
  vectorised path (``search.search_split_reference``,
  the same steps as the fused kernel, one kernel call per linearisation) and
  by the paper's greedy split (``greedy.greedy_split``, one kernel pass a
  point, and ``greedy_split_reference``, its array path) in the same run;
  ratios of wall and CPU time, LUT evaluations, fresh secants and LUT
  interpolations a point (2 an evaluation, 12 a secant) with the histogram
  of evaluations a point, and how far the results are apart;
- **split**: the whole ``solve_overlapping`` (both images, both methods, as
  the CLI and the app run it) at each scale asked for;
- **cancel**: a split at each scale cancelled at spread-out moments;
  the latency from the moment ``cancelled()`` first returns True to
  ``SolveCancelled`` reaching the caller.
"""

from __future__ import annotations

import os
import statistics
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[2]
DEMO_SCENE = REPO / "measurements" / "demo" / "two_projectors.toml"


def _timed(fn, repeats: int) -> tuple[float, float, object]:
    """Median wall and CPU seconds of ``repeats`` calls of fn (after one warm-up call) and its last result."""
    fn()
    walls, cpus, result = [], [], None
    for _ in range(repeats):
        t, c = time.perf_counter(), time.process_time()
        result = fn()
        walls.append(time.perf_counter() - t)
        cpus.append(time.process_time() - c)
    return statistics.median(walls), statistics.median(cpus), result


def leader_points(station, names, variant: str, options, scale: float):
    """The leader's OverlapPoints at ``scale`` (correspondence and targets as solve_overlapping makes them)."""
    from colorstation.solve.pixels import scaled_intrinsics
    from colorstation.split.correspondence import partner_rows
    from colorstation.split.points import overlap_points

    luts = [station.luts(name) for name in names]
    geo = [station.geometry(name, None, scale) for name in names]
    intr = scaled_intrinsics(station.scene.projectors[names[1]].intrinsics, scale)
    partner = partner_rows(geo[0], geo[1], intr)
    return luts, overlap_points(station, luts, 0, variant, options, geo[0], geo[1], partner)


def bench_search(station, names, variant: str, options, scale: float, repeats: int) -> dict:
    """The splits of the leader's points at ``scale``: seconds, steps a point, ratios and agreement."""
    from colorstation.split.greedy import greedy_split, greedy_split_reference
    from colorstation.split.points import materials
    from colorstation.split.search import search_split, search_split_reference

    luts, P = leader_points(station, names, variant, options, scale)
    pieces = list(materials(P, luts, whole=True))
    counted_paths = ("fused", "chord", "warm", "cold")
    steps = {name: np.zeros(P.rows.size, dtype=np.int64) for name in counted_paths}
    secants = {name: np.zeros(P.rows.size, dtype=np.int64) for name in counted_paths}

    def run(split):
        return [split(idx, tetra, P.T[idx], P.g[idx]) for idx, tetra in pieces]

    def counted(name, warm, fn, chord=True, predict=True):
        def split(idx, t, T, g):
            count, fresh = np.zeros((2, idx.size), dtype=np.int64)
            result = fn(
                t, T, g, 0, options.kernels, warm=warm, steps=count, chord=chord, secants=fresh, predict=predict
            )
            steps[name][idx], secants[name][idx] = count, fresh
            return result

        return split

    paths = {
        "fused": counted("fused", True, search_split),
        "chord": counted("chord", True, search_split, predict=False),
        "warm": counted("warm", True, search_split, chord=False),
        "cold": counted("cold", False, search_split),
        "vectorised": lambda idx, t, T, g: search_split_reference(t, T, g, 0, options.kernels),
        "greedy": lambda idx, t, T, g: greedy_split(t, T, g, options.kernels),
        "greedy_arrays": lambda idx, t, T, g: greedy_split_reference(t, T, g, options.kernels),
    }
    report, results = {"points": int(P.rows.size)}, {}
    for name, split in paths.items():
        wall, cpu, results[name] = _timed(lambda split=split: run(split), repeats)
        solved = sum(int(ok.sum()) for _, ok in results[name])
        report[name] = {"wall_s": wall, "cpu_s": cpu, "solved": solved}
        if name in steps:
            report[name].update(_work(steps[name], secants[name]))
    for peer in ("chord", "warm", "cold", "vectorised", "greedy"):
        report[f"vs_{peer}"] = {
            "wall": report[peer]["wall_s"] / report["fused"]["wall_s"],
            "cpu": report[peer]["cpu_s"] / report["fused"]["cpu_s"],
        }
    report["greedy_vs_arrays"] = {
        "wall": report["greedy_arrays"]["wall_s"] / report["greedy"]["wall_s"],
        "cpu": report["greedy_arrays"]["cpu_s"] / report["greedy"]["cpu_s"],
        "max_abs_du": _largest_du(results["greedy"], results["greedy_arrays"]),
    }
    report["max_abs_du"] = _largest_du(results["fused"], results["vectorised"])
    both = [(f - c, ok_f & ok_c) for (f, ok_f), (c, ok_c) in zip(results["fused"], results["cold"])]
    du = np.concatenate([np.abs(d)[ok].max(axis=(1, 2)) for d, ok in both]) if both else np.zeros(0)
    report["cold_du_median"] = float(np.median(du)) if du.size else 0.0
    report["warm_du"] = _leader_du(results["fused"], results["warm"])
    report["chord_du"] = _leader_du(results["fused"], results["chord"])
    return report


def _leader_du(a, b) -> dict:
    """Median and p99 of the leader's largest |Δu| a point between two lists of (u, solved), where both solve."""
    both = [(x - y, ok_x & ok_y) for (x, ok_x), (y, ok_y) in zip(a, b)]
    du = np.concatenate([np.abs(d[:, 0])[ok].max(axis=1) for d, ok in both]) if both else np.zeros(0)
    return {q: float(np.quantile(du, v)) if du.size else 0.0 for q, v in (("median", 0.5), ("p99", 0.99))}


def _work(steps: np.ndarray, secants: np.ndarray) -> dict:
    """Per point means of LUT evaluations, fresh secants and LUT interpolations, and the evaluations' histogram."""
    if steps.size == 0:
        return {"steps_mean": 0.0, "secants_mean": 0.0, "interpolations_mean": 0.0, "steps_histogram": []}
    return {
        "steps_mean": float(steps.mean()),
        "secants_mean": float(secants.mean()),
        "interpolations_mean": float((2 * steps + 12 * secants).mean()),
        "steps_histogram": np.bincount(steps).tolist(),
    }


def _largest_du(a, b) -> float:
    """Largest |Δu| between two lists of (u, solved) where both solve."""
    both = [(u_a, u_b, ok_a & ok_b) for (u_a, ok_a), (u_b, ok_b) in zip(a, b)]
    return max((float(np.abs(x - y)[ok].max()) for x, y, ok in both if ok.any()), default=0.0)


def bench_whole(station, names, variant: str, options, scale: float, repeats: int) -> dict:
    """``solve_overlapping`` at ``scale`` (geometry cast once, as the app keeps it): seconds and pixel counts."""
    from colorstation.split.overlap import solve_overlapping

    geometries = {name: station.geometry(name, None, scale) for name in names}
    leads = {True: [], False: []}  # the leader's split of each call, ms wall (the first is _timed's warm-up)

    def split(compare: bool):
        def run():
            frames = solve_overlapping(
                station, names, variant, options, scale=scale, geometries=geometries, compare=compare
            )
            leads[compare].append(frames[names[0]].timings_ms["lead_split"])
            return frames

        return run

    wall, cpu, frames = _timed(split(True), repeats)
    one_wall, one_cpu, _ = _timed(split(False), repeats)
    return {
        "scale": scale,
        "wall_s": wall,
        "cpu_s": cpu,
        "own_method": {
            "wall_s": one_wall,
            "cpu_s": one_cpu,
            "lead_split_ms": round(statistics.median(leads[False][1:]), 1),
        },
        "overlap_pixels": {name: frames[name].overlap["pixels"] for name in names},
        "solved": {name: frames[name].overlap["solved"] for name in names},
        "split_ms": {name: round(frames[name].timings_ms["split"], 1) for name in names},
        "lead_split_ms": round(statistics.median(leads[True][1:]), 1),
    }


def bench_cancel(station, names, variant: str, options, scale: float, trials: int) -> dict:
    """Cancel a split at ``trials`` moments spread over its run; latency from the cancel to the raise, ms."""
    from colorstation.errors import SolveCancelled
    from colorstation.split.overlap import solve_overlapping

    geometries = {name: station.geometry(name, None, scale) for name in names}
    runs = []
    # the fastest of two runs: the first may still compile or fill caches, and a deadline
    # past the end of a faster run would cancel nothing
    for _ in range(2):
        t = time.perf_counter()
        solve_overlapping(station, names, variant, options, scale=scale, geometries=geometries)
        runs.append(time.perf_counter() - t)
    whole = min(runs)
    latencies = []
    finished = 0
    for k in range(trials):
        at = {"t": None}
        deadline = time.perf_counter() + whole * (k + 0.5) / trials

        def cancelled(deadline=deadline, at=at) -> bool:
            now = time.perf_counter()
            if now < deadline:
                return False
            if at["t"] is None:
                at["t"] = now
            return True

        try:
            solve_overlapping(station, names, variant, options, scale=scale, geometries=geometries, cancelled=cancelled)
        except SolveCancelled:
            # the split only asks at its checks: the wait runs from the deadline (the moment a
            # caller's flag would have been set) to the raise
            latencies.append((time.perf_counter() - deadline) * 1e3)
        else:
            finished += 1
    return {
        "scale": scale,
        "split_s": whole,
        "trials": len(latencies),
        "finished_first": finished,
        "mean_ms": statistics.fmean(latencies) if latencies else None,
        "max_ms": max(latencies) if latencies else None,
    }


def run_split_bench(
    scene: Path = DEMO_SCENE,
    names=("main", "rear"),
    variant: str = "red",
    scales=(0.25, 1.0),
    repeats: int = 3,
    cancel_trials: int = 10,
) -> dict:
    """All three parts (module docstring); the search at the first scale, the rest at each."""
    from colorstation.solve.frame import SolveOptions
    from colorstation.station import Station

    station = Station(Path(scene))
    names = list(names)
    options = SolveOptions(out_of_gamut="nearest")
    start = os.times()
    report = {
        "scene": str(scene),
        "projectors": names,
        "variant": variant,
        "search": bench_search(station, names, variant, options, scales[0], repeats),
        "split": [bench_whole(station, names, variant, options, s, repeats) for s in scales],
        "cancel": [bench_cancel(station, names, variant, options, s, cancel_trials) for s in scales if cancel_trials],
    }
    end = os.times()
    report["load_average"] = os.getloadavg()[0]
    report["cpus_used"] = (end.user + end.system - start.user - start.system) / max(end.elapsed - start.elapsed, 1e-9)
    return report


def format_report(report: dict) -> str:
    """The report as the lines ``colorstation bench split`` prints."""
    s = report["search"]
    pair = " + ".join(report["projectors"])
    lines = [f"split of {pair}, variant {report['variant']} ({report['scene']})"]
    lines.append(f"search at the first scale, {s['points']} leader overlap points (median of repeats):")
    for name in ("fused", "chord", "warm", "cold", "vectorised", "greedy", "greedy_arrays"):
        r = s[name]
        steps = (
            f"  {r['steps_mean']:.2f} steps, {r['secants_mean']:.2f} secants, "
            f"{r['interpolations_mean']:.1f} LUT values a point"
            if "steps_mean" in r
            else ""
        )
        lines.append(
            f"  {name:<13} {r['wall_s'] * 1e3:8.1f} ms wall {r['cpu_s'] * 1e3:8.1f} ms CPU  solved {r['solved']}{steps}"
        )
    for peer in ("chord", "warm", "cold", "vectorised", "greedy"):
        ratio = s[f"vs_{peer}"]
        lines.append(f"  {peer} / fused: {ratio['wall']:.2f}× in wall time, {ratio['cpu']:.2f}× in CPU")
    ratio = s["greedy_vs_arrays"]
    lines.append(
        f"  greedy_arrays / greedy (its array path / one pass a point): {ratio['wall']:.2f}× in wall time, "
        f"{ratio['cpu']:.2f}× in CPU, largest |Δu| {ratio['max_abs_du']:.1e}"
    )
    lines.append(
        f"  fused (warm starts) vs cold: {s['cold']['steps_mean'] / max(s['fused']['steps_mean'], 1e-9):.2f}× fewer "
        f"LUT evaluations, median |Δu| where both solve {s['cold_du_median']:.1e}"
    )
    fewer = s["warm"]["interpolations_mean"] / max(s["fused"]["interpolations_mean"], 1e-9)
    lines.append(
        f"  fused (chord steps) vs warm: {fewer:.2f}× fewer LUT values, the leader's |Δu| where both solve "
        f"median {s['warm_du']['median']:.1e}, "
        f"p99 {s['warm_du']['p99']:.1e}"
    )
    fewer = s["chord"]["steps_mean"] / max(s["fused"]["steps_mean"], 1e-9)
    one = s["fused"]["steps_histogram"][1:2] or [0]
    lines.append(
        f"  fused (predicted starts) vs chord: {fewer:.2f}× fewer LUT evaluations, "
        f"{100 * one[0] / max(s['points'], 1):.1f}% of points settled at their first, the leader's |Δu| where "
        f"both solve median {s['chord_du']['median']:.1e}, p99 {s['chord_du']['p99']:.1e}"
    )
    for name in ("fused", "chord", "warm"):
        lines.append(f"  LUT evaluations a point, {name}: {_histogram(s[name]['steps_histogram'])}")
    lines.append(f"  fused vs vectorised, largest |Δu| where both solve: {s['max_abs_du']:.2e}")
    for w in report["split"]:
        pixels = " + ".join(str(p) for p in w["overlap_pixels"].values())
        lines.append(
            f"whole split at scale {w['scale']}: {w['wall_s'] * 1e3:.0f} ms wall, {w['cpu_s'] * 1e3:.0f} ms CPU "
            f"({pixels} overlap pixels); the leader's split (search and greedy) {w['lead_split_ms']:.0f} ms wall "
            f"(median), the rest {w['wall_s'] * 1e3 - w['lead_split_ms']:.0f} ms"
        )
        own = w["own_method"]
        lines.append(
            f"  without the greedy's repair for its count (compare=False, the app's moving split): "
            f"{own['wall_s'] * 1e3:.0f} ms wall, {own['cpu_s'] * 1e3:.0f} ms CPU; the leader's split (the greedy "
            f"only where the search finds none) {own['lead_split_ms']:.0f} ms wall (median)"
        )
    for c in report["cancel"]:
        if c["trials"]:
            lines.append(
                f"cancel at scale {c['scale']} (split {c['split_s'] * 1e3:.0f} ms): {c['trials']} trials, "
                f"latency mean {c['mean_ms']:.1f} ms, max {c['max_ms']:.1f} ms"
            )
    lines.append(f"load average {report['load_average']:.1f}, the process used {report['cpus_used']:.2f} CPUs")
    return "\n".join(lines)


def _histogram(counts: list[int]) -> str:
    """'k: n' for every count of evaluations a point that occurs, the share of points in per cent."""
    total = max(sum(counts), 1)
    return ", ".join(f"{k}: {100 * n / total:.1f}%" for k, n in enumerate(counts) if n)
