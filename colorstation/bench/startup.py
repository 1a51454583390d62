"""``colorstation bench startup``: where the seconds of one CLI call go, beside its dependencies' import.

Each round runs, one after the other in fresh processes, the peer
``python -c "import numpy, scipy, colour"`` (what any colour tool on this
stack pays before its first line), the whole ``colorstation compensate``
call and a timed copy of that call (``python -m colorstation.bench.startup``)
that reports its stages: imports (the dependencies, numba, the engine), the
scene (TOML, mesh, spectra, LUT file), per-material set-up (eq. 3–5
transport), ``TetraLUT.build`` or its cached copy, the first frame (kernels
loaded from numba's cache, or compiled), a second frame (the frame alone,
so the difference is the kernel loading) and the output files. Ratios are
taken within a round, so a busy machine slows both sides alike.

With ``--cold`` the first round runs with empty caches (numba's and ours,
in temporary directories): what a first run in a fresh clone costs. With
``--demo`` each round also runs a whole ``colorstation demo`` (six frames,
out of gamut nearest), its CPU including the second process that compiles
the nearest kernel meanwhile (cache.precompile); cold in the first round
with ``--cold``, with caches of its own.
"""

from __future__ import annotations

import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

PEER = "import numpy, scipy, colour"
STAGES = (
    ("import_dependencies", "import numpy, scipy, colour"),
    ("import_numba", "import numba"),
    ("import_engine", "import colorstation's engine"),
    ("scene", "scene: TOML, mesh, spectra, LUT file"),
    ("materials", "per-material set-up (transport, eq. 3–5)"),
    ("tetra", "TetraLUT.build (cached)"),
    ("kernel_loading", "kernel loading (first frame − frame)"),
    ("frame", "frame (ray cast, targets, inversion)"),
    ("write", "output files"),
)


def demo_scene_at(directory: Path, width: int, height: int) -> Path:
    """The demo scene with its projector at ``width`` × ``height`` (same field of view), written to ``directory``."""
    from colorstation.bench.frame import demo_scene_text

    s = width / 1400
    text = demo_scene_text().replace("resolution = [1400, 1050]", f"resolution = [{width}, {height}]")
    text = text.replace(
        "intrinsics = { fx = 1650.0, fy = 1650.0, cx = 699.5, cy = 524.5 }",
        f"intrinsics = {{ fx = {1650 * s}, fy = {1650 * height / 1050}, "
        f"cx = {(width - 1) / 2}, cy = {(height - 1) / 2} }}",
    )
    path = directory / "scene.toml"
    path.write_text(text)
    return path


def _run(argv: list[str], env: dict) -> dict:
    """Wall and CPU seconds (children's user + system) of one process; raises when it fails."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    done = subprocess.run(argv, env=env, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if done.returncode != 0:
        raise RuntimeError(f"{' '.join(argv)} failed ({done.returncode}): {done.stderr.strip()[-2000:]}")
    cpu = after.ru_utime - before.ru_utime + after.ru_stime - before.ru_stime
    return {"wall_s": wall, "cpu_s": cpu, "stdout": done.stdout, "stderr": done.stderr}


def run_startup_bench(
    scene: Path | None = None,
    variant: str = "sand",
    rounds: int = 3,
    cold: bool = False,
    out_of_gamut: str = "black",
    demo: bool = False,
) -> dict:
    """Time ``rounds`` rounds of peer import, whole CLI call and staged call (and with ``demo`` a whole
    ``colorstation demo``: every variant of both designs, out of gamut nearest); returns the report dict."""
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        scene = Path(scene) if scene is not None else demo_scene_at(tmp, 640, 480)
        base_env = dict(os.environ)
        cli = [
            sys.executable,
            "-c",
            "import sys; from colorstation.cli import main; sys.exit(main(sys.argv[1:]))",
            "compensate",
            str(scene),
            "--variant",
            variant,
            "--out-of-gamut",
            out_of_gamut,
            "--out",
            str(tmp / "out"),
        ]
        staged = [sys.executable, "-m", __name__, str(scene), variant, out_of_gamut, str(tmp / "staged")]
        report = {
            "scene": str(scene),
            "variant": variant,
            "out_of_gamut": out_of_gamut,
            "python": sys.executable,
            "cpus": len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count(),
            "load_average": os.getloadavg()[0],
            "rounds": [],
        }
        for r in range(rounds):
            env = dict(base_env)
            if cold and r == 0:
                env["NUMBA_CACHE_DIR"] = str(tmp / "numba-cold")
                env["COLORSTATION_CACHE"] = str(tmp / "cache-cold")
            peer = _run([sys.executable, "-c", PEER], env)
            whole = _run(cli, env)
            if cold and r == 0:
                whole["compiled_notice"] = "compiling kernels, once" in whole["stderr"]
            if demo:
                # cold in a first --cold round: its own empty caches, so the compensate call compiled nothing for it
                if cold and r == 0:
                    env["NUMBA_CACHE_DIR"] = str(tmp / "numba-cold-demo")
                    env["COLORSTATION_CACHE"] = str(tmp / "cache-cold-demo")
                shown = _run([*cli[:3], "demo", "--out", str(tmp / "demo")], env)
                shown["second_process"] = "in a second process" in shown["stderr"]
            if cold and r == 0:
                for key in ("NUMBA_CACHE_DIR", "COLORSTATION_CACHE"):
                    env.pop(key)
            stages = json.loads(_run(staged, env)["stdout"])
            report["rounds"].append(
                {
                    "cold": bool(cold and r == 0),
                    "peer_wall_s": peer["wall_s"],
                    "peer_cpu_s": peer["cpu_s"],
                    "cli_wall_s": whole["wall_s"],
                    "cli_cpu_s": whole["cpu_s"],
                    "ratio_wall": whole["wall_s"] / peer["wall_s"],
                    "ratio_cpu": whole["cpu_s"] / peer["cpu_s"],
                    **({"compiled_notice": whole["compiled_notice"]} if "compiled_notice" in whole else {}),
                    **(
                        {
                            "demo_wall_s": shown["wall_s"],
                            "demo_cpu_s": shown["cpu_s"],
                            "demo_ratio_wall": shown["wall_s"] / peer["wall_s"],
                            "demo_second_process": shown["second_process"],
                        }
                        if demo
                        else {}
                    ),
                    "stages_s": stages["stages_s"],
                    "kernels_compiled": stages["kernels_compiled"],
                }
            )
        warm = [x for x in report["rounds"] if not x["cold"]]
        if warm:
            report["warm"] = {
                "peer_wall_s": statistics.median(x["peer_wall_s"] for x in warm),
                "cli_wall_s": statistics.median(x["cli_wall_s"] for x in warm),
                "ratio_wall": statistics.median(x["ratio_wall"] for x in warm),
                "ratio_cpu": statistics.median(x["ratio_cpu"] for x in warm),
                **(
                    {k: statistics.median(x[k] for x in warm) for k in ("demo_wall_s", "demo_cpu_s", "demo_ratio_wall")}
                    if demo
                    else {}
                ),
                "stages_s": {k: statistics.median(x["stages_s"][k] for x in warm) for k, _ in STAGES},
            }
        report["load_average_end"] = os.getloadavg()[0]
    return report


def format_report(report: dict) -> str:
    """The report as a table: one column per round, the warm rounds' median last."""
    rounds, warm = report["rounds"], report.get("warm")
    head = ["cold" if x["cold"] else f"round {i + 1}" for i, x in enumerate(rounds)] + (["warm median"] if warm else [])
    rows = [("", head)]

    def row(label, key, fmt="{:.2f}", stage=False):
        values = [x["stages_s"][key] if stage else x[key] for x in rounds]
        if warm:
            values.append(warm["stages_s"][key] if stage else warm[key])
        rows.append((label, [fmt.format(v) for v in values]))

    row(f"peer: python -c '{PEER}' s", "peer_wall_s")
    row("colorstation compensate, whole call s", "cli_wall_s")
    row("× peer (wall)", "ratio_wall")
    row("× peer (CPU)", "ratio_cpu")
    if "demo_wall_s" in rounds[0]:
        row("colorstation demo (6 frames), wall s", "demo_wall_s")
        row("colorstation demo, CPU s (with a second process)", "demo_cpu_s")
        row("colorstation demo × peer (wall)", "demo_ratio_wall")
    for key, label in STAGES:
        row(f"  {label} s", key, "{:.3f}", stage=True)
    rows.append(("  kernels compiled", [str(x["kernels_compiled"]) for x in rounds]))
    width = max(len(label) for label, _ in rows)
    lines = [f"{report['scene']} ({report['variant']}, out of gamut {report['out_of_gamut']})"]
    lines += [f"{label:<{width}}  " + "  ".join(f"{v:>11}" for v in values) for label, values in rows]
    lines.append(
        f"load average {report['load_average']:.1f} → {report['load_average_end']:.1f} on {report['cpus']} CPUs; "
        "the stages are a staged copy of the call, in one process per round"
    )
    return "\n".join(lines)


def staged_call(scene: str, variant: str, out_of_gamut: str, out: str) -> dict:
    """Run the compensation of ``colorstation compensate`` in this process, timing each stage (seconds)."""
    t = {}
    t0 = time.perf_counter()
    import colour  # noqa: F401
    import numpy  # noqa: F401
    import scipy  # noqa: F401

    t["import_dependencies"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    import numba  # noqa: F401

    t["import_numba"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    from colorstation.cache.kernels import announce_compilation, compiled_seconds
    from colorstation.io.outputs import write_projector_outputs
    from colorstation.solve.frame import SolveOptions
    from colorstation.station import Station

    t["import_engine"] = time.perf_counter() - t0
    announce_compilation()
    t0 = time.perf_counter()
    station = Station(scene)
    t["scene"] = time.perf_counter() - t0
    names = list(station.scene.projectors)
    luts = [station.luts(name) for name in names]
    t["materials"] = sum(x.timings_ms["materials"] for x in luts) / 1e3
    t["tetra"] = sum(x.timings_ms["tetra"] for x in luts) / 1e3
    options = SolveOptions(out_of_gamut=out_of_gamut)
    t0 = time.perf_counter()
    frames = [station.solve(name, variant, options) for name in names]
    first = time.perf_counter() - t0
    t0 = time.perf_counter()
    for name in names:
        station.solve(name, variant, options)
    t["frame"] = time.perf_counter() - t0
    t["kernel_loading"] = max(first - t["frame"], 0.0)
    t0 = time.perf_counter()
    for frame in frames:
        write_projector_outputs(Path(out), frame)
    t["write"] = time.perf_counter() - t0
    compiled, _ = compiled_seconds()
    return {"stages_s": t, "kernels_compiled": compiled}


if __name__ == "__main__":
    print(json.dumps(staged_call(*sys.argv[1:5])))
