"""The text reports of :mod:`gui.bench`: a moving replay's frame rates and latencies, and a still run's
first frames (the ``--json`` report's fields are in docs/gui.md)."""

from __future__ import annotations

from gui.model.review import KINDS


def format_still(r: dict) -> str:
    pair = f"{' and '.join(r['split_pair'])} split" if r["split_pair"] else "no split"
    lines = [f"still: variant {r['variant']}, {pair}; load average {r['load_average']:.1f} on {r['cpus']} CPUs"]
    for kind, k in r["kinds"].items():
        overlap = ", ".join(f"{name} {n}" for name, n in k["overlap_pixels"].items())
        lines.append(
            f"  {kind} {k['size'][0]}×{k['size'][1]}: solve {k['solve_ms']:.0f} ms, accepted "
            f"{k['accepted_s']:.2f} s after the request" + (f" · overlap px {overlap}" if overlap else "")
        )
    if r["errors"]:
        lines.append(f"  errors: {r['errors']}")
    return "\n".join(lines)


def format_report(r: dict) -> str:
    lines = [
        f"{r['mode']}: projector {r['projector']}, variant {r['variant']}, out of gamut {r['out_of_gamut']}, "
        f"poses at {r['pose_rate_hz']:g} Hz for {r['seconds']:g} s, "
        + (f"{' and '.join(r['split_pair'])} split" if r["split_pair"] else "no split")
    ]
    for kind in (*KINDS, "overlay"):
        if kind not in r:
            lines.append(f"  {kind}: not run")
            continue
        k = r[kind]
        size = f" {r['preview_size'][0]}×{r['preview_size'][1]}" if kind == "preview" and r["preview_size"] else ""
        size = " on screen (preview alone or split)" if kind == "overlay" else size
        if k["latency_ms"] is None:
            lines.append(f"  {kind}{size}: no frames while moving")
            continue
        lat, solve = k["latency_ms"], k["solve_ms"]
        moving = (
            f" · {k['moving_frames']} at a moving scale (median {k['moving_scale']:.3g}×)" if k["moving_frames"] else ""
        )
        cpu = f" (thread CPU {k['thread_cpu_ms']['mean']:.0f} ms)" if k.get("thread_cpu_ms") else ""
        lines.append(
            f"  {kind}{size}: {k['fps']:.1f} fps · pose→image latency mean {lat['mean']:.0f} ms, "
            f"p95 {lat['p95']:.0f} ms, max {lat['max']:.0f} ms · solve {solve['mean']:.0f} ms mean{cpu}{moving}"
        )
    if r.get("split_jobs"):
        j = r["split_jobs"]
        lines.append(f"  split jobs: {j['submitted']} submitted, {j['completed']} solved, {j['cancelled']} cancelled")
    if r.get("rest_ms"):
        after = ", ".join(
            f"{kind} {'not within the timeout' if ms is None else f'{ms / 1e3:.2f} s'}"
            for kind, ms in r["rest_ms"].items()
        )
        lines.append(f"  at rest, from the last pose to full quality: {after}")
    lines.append(
        f"  preview jobs superseded (latest wins): {r['superseded_preview_jobs']}; this process used "
        f"{r['process_cpu_per_s']:.2f} of {r['cpus']} CPUs; load average {r['load_average'][0]:.1f} → "
        f"{r['load_average'][1]:.1f}"
    )
    if r["errors"]:
        lines.append(f"  errors: {r['errors']}")
    return "\n".join(lines)
