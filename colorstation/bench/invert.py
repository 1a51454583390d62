"""``colorstation bench invert``: our inversion backends against the peers.

Everything runs in one process on the same LUT and the same targets (see
``synthetic.coherent_targets``): the synthetic non-additive LUT on a
non-uniform ``grid``³ node grid, ``pixels`` image-like targets of which
10 % are out of gamut. Throughput is pixels / best wall time of
``repeats`` runs of numba and OpenCL after a warm-up run (they compile
there; its time is ``first_call_s``); the others run once (no JIT to warm).
The slow ones (the numpy reference, Algorithm 1) are timed on a fixed
random subset of the pixels and scaled; ``scaled_from`` says how many
pixels were timed. Build times (``build_s``: TetraLUT.build for ours, the
peer's own set-up otherwise) are measured apart from the query.

Quality, on the same pixels a method was timed on:

- found_in_gamut: share of in-gamut targets that got a value;
- max_rgb_error: largest |coordinate − truth| (node units) over them;
- extrapolated: whether any out-of-gamut target got a value.

``mpx_per_cpu_s`` divides by the process's CPU time instead: on a shared
machine it shows the work done per core-second whatever the other load.
"""

from __future__ import annotations

import time

import numpy as np

OURS = ("opencl", "numba", "numpy")
SUBSET = {"numpy": 2000, "algorithm1": 20000}
"""Pixels timed (then scaled) for the methods too slow for a full frame."""


def _best_time(fn, repeats: int, warm_up: bool) -> tuple[float | None, float, float, object]:
    """(warm-up seconds or None, best wall seconds of `repeats` calls, its CPU seconds, last result).

    CPU seconds are this process's (all threads, spin-waits included), so
    wall / CPU shows how much of the machine the run got.
    """
    first = None
    if warm_up:
        t = time.perf_counter()
        fn()
        first = time.perf_counter() - t
    best, best_cpu, result = np.inf, np.inf, None
    for _ in range(repeats):
        t, c = time.perf_counter(), time.process_time()
        result = fn()
        wall, cpu = time.perf_counter() - t, time.process_time() - c
        if wall < best:
            best, best_cpu = wall, cpu
    return first, best, best_cpu, result


def _quality(coords: np.ndarray, truth: np.ndarray, in_gamut: np.ndarray) -> dict:
    got = np.all(np.isfinite(coords), axis=1)
    err = np.abs(coords - truth)[in_gamut & got]
    return {
        "found_in_gamut": float(got[in_gamut].mean()) if in_gamut.any() else 1.0,
        "max_rgb_error": float(err.max()) if err.size else float("nan"),
        "extrapolated": bool(got[~in_gamut].any()),
    }


def run_invert_bench(pixels: int = 1400 * 1050, grid: int = 12, repeats: int = 3, seed: int = 0) -> tuple[dict, dict]:
    """Measure every method.

    Returns
    -------
    doc : dict
        The ``--json`` document, exactly ``{"pixels", "grid", "results": [{"name",
        "mpx_per_s", "found_in_gamut", "max_rgb_error", "extrapolated", "seconds",
        "mpx_per_cpu_s", ...}]}``; a backend that cannot run here has
        ``mpx_per_s`` None and ``skipped`` with the reason.
    setup : dict
        What the table header says: image shape, out-of-gamut share, LUT and index sizes.
    """
    from colorstation.bench.peers import PEERS
    from colorstation.bench.synthetic import coherent_targets, image_shape, synthetic_lut
    from colorstation.invert import InversionError, TetraLUT, invert

    nodes, XYZ = synthetic_lut(grid)
    t = time.perf_counter()
    tlut = TetraLUT.build(nodes, XYZ)
    build_s = time.perf_counter() - t
    targets, truth, in_gamut = coherent_targets(tlut, pixels)
    rng = np.random.default_rng(seed)
    results = []

    def record(name, fn, idx, extra, warm_up):
        full = idx.size == pixels
        y = targets if full else np.ascontiguousarray(targets[idx])  # no copy inside the timing
        first, best, cpu, coords = _best_time(lambda: fn(y), repeats if full and warm_up else 1, warm_up)
        row = {
            "name": name,
            "mpx_per_s": idx.size / best / 1e6,
            **_quality(coords, truth[idx], in_gamut[idx]),
            "seconds": best,
            "mpx_per_cpu_s": idx.size / max(cpu, 1e-9) / 1e6,
        }
        if first is not None:
            row["first_call_s"] = first
        if idx.size != pixels:
            row["scaled_from"] = int(idx.size)
            row["seconds_full_frame_est"] = best * pixels / idx.size
        results.append({**row, **extra})

    everything = np.arange(pixels)
    for name in OURS:
        idx = (
            np.sort(rng.choice(pixels, SUBSET[name], replace=False))
            if name in SUBSET and pixels > SUBSET[name]
            else everything
        )
        try:
            record(
                name,
                lambda y, name=name: invert(tlut, y, backend=name)[0],
                idx,
                {"build_s": build_s},
                warm_up=name != "numpy",
            )
        except InversionError as exc:
            results.append(
                {
                    "name": name,
                    "mpx_per_s": None,
                    "found_in_gamut": None,
                    "max_rgb_error": None,
                    "extrapolated": None,
                    "skipped": str(exc),
                }
            )
    for peer_class in PEERS:
        peer = peer_class(tlut)
        t = time.perf_counter()
        peer.build()
        peer_build = time.perf_counter() - t
        n = SUBSET.get(peer.name, pixels)
        idx = np.sort(rng.choice(pixels, n, replace=False)) if n < pixels else everything
        record(peer.name, peer.query, idx, {"build_s": peer_build}, warm_up=False)
    setup = {
        "image": image_shape(pixels),
        "out_of_gamut_share": float(1.0 - in_gamut.mean()),
        "tetrahedra": tlut.n_tetrahedra,
        "bins": int(np.prod(tlut.index.shape)),
        "candidates_per_bin_mean": float(tlut.index.candidate_counts().mean()),
        "repeats": repeats,
    }
    return {"pixels": int(pixels), "grid": int(grid), "results": results}, setup


def format_table(doc: dict, setup: dict) -> str:
    """Human-readable table: throughput, ratio to our fastest backend, quality."""
    rows = doc["results"]
    ours = [r for r in rows if r["name"] in OURS and r["mpx_per_s"]]
    fastest = max(ours, key=lambda r: r["mpx_per_s"]) if ours else None
    h, w = setup["image"]
    lines = [
        f"inversion benchmark: {doc['pixels']} targets ({w}×{h} image, "
        f"{100 * setup['out_of_gamut_share']:.0f} % out of gamut), synthetic non-additive LUT "
        f"{doc['grid']}³ on non-uniform nodes ({setup['tetrahedra']} tetrahedra, {setup['bins']} bins, "
        f"{setup['candidates_per_bin_mean']:.1f} candidates/bin), best of {setup['repeats']}",
        "",
        f"{'method':<22}{'Mpx/s':>10}{'ratio':>10}{'Mpx/cpu-s':>11}{'found':>9}{'max err':>11}{'extrap':>8}  notes",
        "-" * 100,
    ]
    for r in rows:
        if r["mpx_per_s"] is None:
            lines.append(f"{r['name']:<22}{'—':>10}{'':>10}{'':>11}{'':>9}{'':>11}{'':>8}  skipped: {r['skipped']}")
            continue
        ratio = r["mpx_per_s"] / fastest["mpx_per_s"] if fastest else float("nan")
        notes = []
        if "scaled_from" in r:
            notes.append(f"timed on {r['scaled_from']} px, scaled")
        if r["name"] not in OURS:
            notes.append(f"build {r['build_s']:.2f} s apart")
        elif "first_call_s" in r:
            notes.append(f"first call {r['first_call_s']:.2f} s")
        lines.append(
            f"{r['name']:<22}{r['mpx_per_s']:>10.3f}{ratio:>9.3g}×{r.get('mpx_per_cpu_s', float('nan')):>11.3f}"
            f"{100 * r['found_in_gamut']:>8.1f}%"
            f"{r['max_rgb_error']:>11.2e}{'yes' if r['extrapolated'] else 'no':>8}  {', '.join(notes)}"
        )
    if fastest:
        lines += [
            "",
            f"ratio: throughput / {fastest['name']} (our fastest here); Mpx/cpu-s: per second of "
            "this process's CPU time (all threads); found: share of in-gamut targets given a value; "
            "max err: node units vs the true coordinates; extrap: values returned for out-of-gamut targets.",
            "algorithm1 is the paper's Algorithm 1 as written (test α, β, γ ∈ [0, 1] without the sum "
            "condition); colour_lut3d_invert runs on the LUT resampled to a uniform grid with XYZ "
            "normalised to [0, 1].",
        ]
    return "\n".join(lines)
