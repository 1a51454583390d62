"""``colorstation bench frame``: one whole live frame on a ~100k-face mock-up.

The demo door, subdivided to ~136k faces, lit by the demo projector at
1400×1050; the variant's lightness is tuned so about 10 % of the pixels on
the object are out of gamut, and those take the ``nearest`` fallback. A frame
is what the live station does per pose: ray casting, targets, inversion,
fallback, prediction (files are not written in the live loop).
"""

from __future__ import annotations

import json
import os
import statistics
import tempfile
import time
from pathlib import Path

import numba
import numpy as np

REPO = Path(__file__).resolve().parents[2]
DEMO = REPO / "measurements" / "demo"
OUT_OF_GAMUT_SHARE = 0.10


def build_bench_scene(directory: Path) -> Path:
    """Write the subdivided door and a scene TOML into ``directory``; returns the TOML path."""
    import trimesh

    from colorstation.simulate.demo_scene import door_mesh, write_obj

    vertices, normals, faces, groups = door_mesh()
    v2, f2, attributes = trimesh.remesh.subdivide(vertices, faces, vertex_attributes={"normal": normals})
    n2 = attributes["normal"] / np.linalg.norm(attributes["normal"], axis=1, keepdims=True)
    # each original face becomes four consecutive faces
    groups2 = {name: (4 * idx[:, None] + np.arange(4)).ravel() for name, idx in groups.items()}
    write_obj(directory / "door_fine.obj", v2, n2, f2, groups2)
    text = demo_scene_text().replace(json.dumps(str(DEMO / "door.obj")), '"door_fine.obj"')
    path = directory / "scene.toml"
    path.write_text(text)
    return path


def demo_scene_text() -> str:
    """The demo scene TOML with every file it names as an absolute path (to be written anywhere)."""
    text = (DEMO / "scene.toml").read_text()
    for rel in (
        "door.obj",
        "../clay.csv",
        "../primer.csv",
        "../room_warm_dim.csv",
        "../white_tile.csv",
        "../paint_red.csv",
        "../../luts/demo_projector.ti3",
        "measure_pose.json",
        "pose.json",
        "target_to_projector.json",
    ):
        text = text.replace(f'"{rel}"', json.dumps(str((DEMO / rel).resolve())))
    return text


def tune_lightness(station, variant: str, options) -> float:
    """Lightness offset A_g (eq. 6) giving about 10 % out-of-gamut pixels (preview bisection)."""
    from dataclasses import replace

    from colorstation.solve.frame import MASK_FALLBACK

    geometry = station.geometry("main", scale=0.25)
    lo, hi = -30.0, 40.0
    probe = replace(options, out_of_gamut="black")
    for _ in range(12):
        mid = (lo + hi) / 2
        frame = station.solve("main", variant, replace(probe, lightness_offset=mid), geometry=geometry)
        on = frame.mask > 0
        share = np.mean(frame.mask[on] == MASK_FALLBACK)
        lo, hi = (lo, mid) if share > OUT_OF_GAMUT_SHARE else (mid, hi)
    return (lo + hi) / 2


def bench_frame(args) -> int:
    from dataclasses import replace

    from colorstation.solve.frame import MASK_FALLBACK, SolveOptions
    from colorstation.station import Station

    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        station = Station(build_bench_scene(Path(tmp)))
        station.luts("main")
        _ = station.caster
        setup_ms = (time.perf_counter() - t0) * 1e3
        options = SolveOptions(out_of_gamut=args.out_of_gamut, backend=args.backend)
        options = replace(options, lightness_offset=tune_lightness(station, args.variant, options))
        frames, cpu, stages = [], [], []
        for i in range(args.repeat + 1):
            t1, c1 = time.perf_counter(), time.process_time()
            frame = station.solve("main", args.variant, options)
            total, total_cpu = (time.perf_counter() - t1) * 1e3, (time.process_time() - c1) * 1e3
            if i == 0:
                continue  # the first frame compiles kernels and fills caches
            frames.append(total)
            cpu.append(total_cpu)
            stages.append(frame.timings_ms)
        on = frame.mask > 0
        result = {
            "width": int(frame.mask.shape[1]),
            "height": int(frame.mask.shape[0]),
            "faces": int(len(station.scene.mesh.faces)),
            "frame_ms_median": statistics.median(frames),
            "frame_ms": frames,
            # CPU of all threads: a busy machine disturbs it less than the wall clock
            "frame_cpu_ms_median": statistics.median(cpu),
            "threads": numba.get_num_threads(),
            "stages_ms": {k: statistics.median(s[k] for s in stages) for k in stages[0]},
            "pixels_on_object": int(on.sum()),
            "out_of_gamut_share": float(np.mean(frame.mask[on] == MASK_FALLBACK)),
            "out_of_gamut": options.out_of_gamut,
            "backend": options.backend,
            "lightness_offset": options.lightness_offset,
            "setup_ms": setup_ms,
        }
    if args.json:
        print(json.dumps(result))
    else:
        print(
            f"frame {result['width']}x{result['height']}, {result['faces']} faces, "
            f"{100 * result['out_of_gamut_share']:.1f} % out of gamut ({options.out_of_gamut}), "
            f"backend {options.backend}"
        )
        print(
            f"median frame: {result['frame_ms_median']:.1f} ms over {len(frames)} frames "
            f"(setup {setup_ms:.0f} ms, once per scene); CPU {result['frame_cpu_ms_median']:.1f} ms "
            f"on {result['threads']} threads; load average {os.getloadavg()[0]:.1f}"
        )
        for k, v in result["stages_ms"].items():
            print(f"  {k:<12} {v:8.1f} ms")
    return 0
