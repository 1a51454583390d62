"""``colorstation bench interreflection``: a solve with interreflection against the same solve without.

Same scene, pose, variant and options; the scene's ``[interreflection]``
bounces against 0 (other projectors' black stays in both). Reports the
one-off set-up (patches, visibility, form factors: once per mesh, then read
back from the user cache — both measured here, in an empty cache of the
run's own so an earlier run's entry cannot flatter the cold figure), the
full-resolution solve with and without and their ratio, and the tracked
case: re-solves at preview scale while the pose moves a little each frame,
with the fixed point warm-started from the previous field and with that field
kept as it is (the app's preview while a projector moves), as frames per second.
"""

from __future__ import annotations

import dataclasses
import os
import tempfile
import time
from contextlib import contextmanager

import numpy as np

from colorstation.cache.location import ENV
from colorstation.poses import Pose
from colorstation.scene import load_scene
from colorstation.scene.model import InterreflectionSpec
from colorstation.solve.frame import SolveOptions
from colorstation.station import Station


def _moved(pose: Pose, step: int) -> Pose:
    """The pose shifted a few millimetres per step (a tracked projector drifting)."""
    return Pose(pose.rotation, pose.position + np.array([0.002, -0.001, 0.0015]) * step)


@contextmanager
def _fresh_cache():
    """The user cache moved to an empty temporary directory for the block."""
    before = os.environ.get(ENV)
    with tempfile.TemporaryDirectory(prefix="colorstation-bench-") as root:
        os.environ[ENV] = root
        try:
            yield
        finally:
            if before is None:
                os.environ.pop(ENV, None)
            else:
                os.environ[ENV] = before


def _time(run, repeat: int) -> float:
    best = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        run()
        best = min(best, time.perf_counter() - t0)
    return best


def bench_interreflection(scene_path, projector=None, variant=None, repeat=3, preview_scale=0.5, moves=10) -> dict:
    """Timings (s) and ratios of solves with and without the scene's interreflection."""
    scene = load_scene(scene_path)
    if scene.interreflection.bounces == 0:
        scene = dataclasses.replace(scene, interreflection=InterreflectionSpec(2))
    name = projector or next(iter(scene.projectors))
    variant = variant or next(iter(scene.variants))
    options = SolveOptions()
    on = Station(scene)
    off = Station(dataclasses.replace(scene, interreflection=InterreflectionSpec(0)))
    with _fresh_cache():
        t0 = time.perf_counter()
        on.stray.model  # noqa: B018 (built once per mesh)
        setup = time.perf_counter() - t0
        t0 = time.perf_counter()
        cached = Station(scene).stray.model  # a second process: read back from the cache
        setup_cached = time.perf_counter() - t0
    geometry = on.geometry(name)
    for station in (on, off):
        station.solve(name, variant, options, geometry=geometry)  # warm: kernels compiled, LUTs built
    on.stray._fields.clear()
    with_ir = _time(lambda: (on.stray._fields.clear(), on.solve(name, variant, options, geometry=geometry)), repeat)
    without = _time(lambda: off.solve(name, variant, options, geometry=geometry), repeat)
    pose = scene.projectors[name].pose

    def moving(station, **kw) -> float:
        t = time.perf_counter()
        for step in range(1, moves + 1):
            station.solve(name, variant, options, pose=_moved(pose, step), scale=preview_scale, **kw)
        return (time.perf_counter() - t) / moves

    refined, kept, moving_off = moving(on), moving(on, refine_stray=False), moving(off)
    model = on.stray.model
    return {
        "scene": str(scene.source),
        "projector": name,
        "variant": variant,
        "bounces": scene.interreflection.bounces,
        "patches": model.patches.n_patches,
        "receivers": model.patches.n_receivers,
        "setup_s": setup,
        "setup_ms": dict(model.timings_ms),
        "setup_cached_s": setup_cached,
        "setup_cached_ms": dict(cached.timings_ms),
        "solve_s": {"with": with_ir, "without": without},
        "ratio": with_ir / without,
        "preview": {
            "scale": preview_scale,
            "fps_with": 1 / refined,
            "fps_with_kept_field": 1 / kept,
            "fps_without": 1 / moving_off,
        },
    }


def format_report(r: dict) -> str:
    s = r["solve_s"]
    p = r["preview"]
    return "\n".join(
        [
            f"interreflection bench: {r['scene']} ({r['projector']}, {r['variant']}, {r['bounces']} bounces)",
            f"  set-up once per scene: {r['setup_s']:.2f} s for {r['patches']} patches, {r['receivers']} receivers "
            + " ".join(f"{k}={v:.0f} ms" for k, v in r["setup_ms"].items()),
            f"  set-up from the cache (a second run): {r['setup_cached_s']:.2f} s: "
            f"{r['setup_s'] / r['setup_cached_s']:.0f}× faster",
            f"  full-resolution solve: {s['with']:.3f} s with, {s['without']:.3f} s without: ratio {r['ratio']:.2f}×",
            f"  moving preview (scale {p['scale']}): {p['fps_with']:.1f} fps with (field refined each frame), "
            f"{p['fps_with_kept_field']:.1f} fps with the last field kept (the app's preview), "
            f"{p['fps_without']:.1f} fps without",
        ]
    )
