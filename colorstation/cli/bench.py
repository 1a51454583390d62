"""``colorstation bench``: throughput measurements.

Sub-commands: ``invert`` (our inversion backends against the paper's
Algorithm 1, scipy and colour-science, see ``colorstation.bench.invert``),
``nearest`` (the nearest fallback), ``frame`` (one whole live frame,
``colorstation.bench.frame``), ``startup`` (one CLI call against the
import of its dependencies, ``colorstation.bench.startup``), ``plan`` (pose
guidance, ``colorstation.bench.plan``) and ``split`` (two projectors,
``colorstation.bench.split``).

Each bench is a function declared with :func:`_bench`: its name, help,
description and options stand above the code that reads them; every bench
also takes ``--json``.
"""

from __future__ import annotations

import argparse

from colorstation.vocabulary import DELTA_E, OUT_OF_GAMUT

_BENCHES: list[tuple] = []  # (name, run, help, description, options), in the order of `bench --help`


def _positive(text: str) -> int:
    value = int(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"{text} is not a positive integer")
    return value


def _grid(text: str) -> int:
    value = int(text)
    if value < 2:
        raise argparse.ArgumentTypeError(f"a LUT grid needs at least 2 nodes per axis, got {text}")
    return value


def _option(*flags: str, **kwargs) -> tuple[tuple[str, ...], dict]:
    """One option as ``add_argument`` takes it."""
    return flags, kwargs


def _count(flag: str, default: int, help: str) -> tuple[tuple[str, ...], dict]:
    """A positive integer option whose help ends with its default."""
    return _option(flag, type=_positive, default=default, help=f"{help} (default {default})")


_JSON = _option("--json", action="store_true", help="print the report as JSON")


def _bench(name: str, help: str, description: str, *options: tuple[tuple[str, ...], dict]):
    """Declare the decorated function as ``bench NAME`` with ``options`` (and ``--json``)."""

    def declare(run):
        _BENCHES.append((name, run, help, description, (*options, _JSON)))
        return run

    return declare


def _show(args: argparse.Namespace, report: dict, text) -> int:
    """Print ``report`` as JSON with ``--json``, else as ``text(report)``."""
    import json

    print(json.dumps(report, indent=1) if args.json else text(report))
    return 0


@_bench(
    "invert",
    "exact LUT inversion: our backends vs Algorithm 1, scipy, colour",
    "Invert image-like targets (10 % out of gamut) through a synthetic "
    "non-additive LUT with every backend and peer, on the same inputs.",
    _option("--pixels", type=_positive, default=1400 * 1050, help="number of targets (default 1400×1050 = 1470000)"),
    _option("--grid", type=_grid, default=12, help="LUT nodes per axis (default 12)"),
    _count("--repeats", 3, "timed runs of the fast backends, best taken"),
)
def _invert(args: argparse.Namespace) -> int:
    from colorstation.bench.invert import format_table, run_invert_bench

    doc, setup = run_invert_bench(pixels=args.pixels, grid=args.grid, repeats=args.repeats)
    return _show(args, doc, lambda d: format_table(d, setup))


def _format_nearest(report: dict, metric: str) -> str:
    lines = [f"nearest fallback, {metric}, index built in {report['index_build_s']:.2f} s (once per LUT)"]
    for name, case in report["cases"].items():
        shown = {k: v for k, v in case.items() if isinstance(v, (int, float))}
        lines.append(f"  {name:<7} " + "  ".join(f"{k}={v:.4g}" for k, v in shown.items()))
    lines.append(f"share within 0.3 ΔE of the brute-force optimum: {100 * report['within_0_3']:.2f} %")
    return "\n".join(lines)


@_bench(
    "nearest",
    "nearest-ΔE fallback: throughput and accuracy vs brute force",
    "Out-of-gamut pixels (frame-like and random) on a synthetic "
    "non-additive 12³ LUT; accuracy against a dense brute-force search.",
    _option("--pixels", type=_positive, default=1_000_000, help="out-of-gamut pixels (default 10⁶)"),
    _count("--reference", 2000, "pixels checked against the brute force"),
    _option("--metric", choices=DELTA_E.names, default="CIE 1976"),
)
def _nearest(args: argparse.Namespace) -> int:
    from colorstation.bench.nearest import bench_nearest

    report = bench_nearest(args.pixels, reference=args.reference, metric=args.metric)
    return _show(args, report, lambda r: _format_nearest(r, args.metric))


@_bench(
    "lut-model",
    "accuracy of the inverted LUT vs grid size, measured grid vs fitted model",
    "Simulated measurements of several grid sizes, each inverted as measured and through "
    "the fitted projector model; ΔE*ab against the simulator at random drive values.",
    _option("--grids", default="3,4,5,6,8,12", help="nodes per channel, comma-separated"),
    _option("--projector", default="default", help="simulated projector: default, random seed=N, …"),
    _count("--samples", 20000, "random drive values"),
    _option("--noise", type=float, default=0.0, help="relative instrument noise of each reading"),
)
def _lut_model(args: argparse.Namespace) -> int:
    from colorstation.bench.lut_model import format_report, run_lut_model_bench

    report = run_lut_model_bench(
        grids=tuple(int(g) for g in args.grids.split(",")),
        projector=args.projector,
        samples=args.samples,
        noise=args.noise,
    )
    return _show(args, report, format_report)


@_bench(
    "frame",
    "one compensated frame end to end (ray casting to fallback)",
    "The demo door subdivided to ~136k faces at 1400×1050, about 10 % "
    "of the pixels out of gamut, solved as the live station does.",
    _option("--repeat", type=int, default=5, help="frames to time after one warm-up frame"),
    _option("--variant", default="sand"),
    _option("--out-of-gamut", default="nearest", choices=OUT_OF_GAMUT.names),
    _option("--backend", default="numba"),
)
def _frame(args: argparse.Namespace) -> int:
    from colorstation.bench.frame import bench_frame

    return bench_frame(args)


@_bench(
    "startup",
    "one CLI call's start-up, stage by stage, beside `import numpy, scipy, colour`",
    "Time `colorstation compensate` (whole call and stage by stage: imports, scene, "
    "per-material set-up, TetraLUT.build, kernel loading, frame, files) against importing its "
    "dependencies, in fresh processes, round by round.",
    _option("--scene", help="scene TOML (default: the demo scene at 640×480)"),
    _option("--variant", default="sand", help="variant (default sand)"),
    _option("--out-of-gamut", default="black", choices=OUT_OF_GAMUT.names),
    _count("--rounds", 3, "rounds of peer, call and staged call"),
    _option("--cold", action="store_true", help="first round with empty kernel and set-up caches"),
    _option("--demo", action="store_true", help="each round also times a whole `colorstation demo` (cold with --cold)"),
)
def _startup(args: argparse.Namespace) -> int:
    from colorstation.bench.startup import format_report, run_startup_bench

    report = run_startup_bench(args.scene, args.variant, args.rounds, args.cold, args.out_of_gamut, args.demo)
    return _show(args, report, format_report)


@_bench(
    "interreflection",
    "a solve with interreflection against the same solve without (full resolution, moving preview)",
    "Solve a scene's projector with its [interreflection] bounces (2 when the scene has none) "
    "and with 0, on the same pose; then re-solve at preview scale while the pose moves.",
    _option("scene", help="scene TOML"),
    _option("--projector", help="projector (default: the scene's first)"),
    _option("--variant", help="variant (default: the scene's first)"),
    _count("--repeat", 3, "timed solves, best taken"),
    _option("--preview-scale", type=float, default=0.5, help="resolution of the moving preview (default 0.5)"),
)
def _interreflection(args: argparse.Namespace) -> int:
    from colorstation.bench.stray import bench_interreflection, format_report

    report = bench_interreflection(args.scene, args.projector, args.variant, args.repeat, args.preview_scale)
    return _show(args, report, format_report)


@_bench(
    "plan",
    "pose guidance: poses/s of the in-gamut kernel vs solved frames (its peer), search vs exhaustive",
    "Score random poses of a region at the search's preview scale with the in-gamut kernel and from solved "
    "frames (their largest difference), and from full-resolution frames; with --quality, compare the "
    "search's answer (defaults and 4x the poses) with 48 random poses and a dense exhaustive grid.",
    _option("--scene", help="scene TOML (default: the demo scene)"),
    _option("--projector", default="main"),
    _option("--variant", action="append", help="variant (repeatable; default sand, graphite, red)"),
    _option("--region", help="region TOML (default: a box in front of the demo door)"),
    _count("--poses", 20, "poses the frames are timed on at preview scale (the kernel: at least 256)"),
    _option("--quality", action="store_true", help="also run the search against random and exhaustive"),
    _option("--grid", type=_grid, default=7, help="exhaustive grid points per axis (default 7)"),
)
def _plan(args: argparse.Namespace) -> int:
    from colorstation.bench.plan import DEMO_VARIANTS, format_report, run_plan_bench

    report = run_plan_bench(
        args.scene,
        args.projector,
        args.variant or DEMO_VARIANTS,
        args.region,
        poses=args.poses,
        quality=args.quality,
        grid=args.grid,
    )
    return _show(args, report, format_report)


@_bench(
    "split",
    "two projectors: the split search (warm starts) vs cold starts, the vectorised path and the greedy, "
    "whole split, cancel",
    "The leader's search by the fused kernel with warm starts, the same with cold starts, the vectorised path "
    "and the paper's greedy split in one run (ratios, LUT evaluations a point); the whole split and the "
    "latency of a cancelled split at each --scales.",
    _option("--scene", help="scene TOML (default: measurements/demo/two_projectors.toml)"),
    _option("--projector", action="append", help="the two projectors, leader first (default main, rear)"),
    _option("--variant", default="red", help="variant (default red)"),
    _option("--scales", default="0.25,1.0", help="comma-separated resolutions of the split (default 0.25,1.0)"),
    _count("--repeat", 3, "timed runs, median taken"),
    _option("--cancel-trials", type=int, default=10, help="cancelled splits per scale (default 10; 0: none)"),
)
def _split(args: argparse.Namespace) -> int:
    from colorstation.bench.split import DEMO_SCENE, format_report, run_split_bench

    names, scales = args.projector or ("main", "rear"), tuple(float(s) for s in args.scales.split(","))
    report = run_split_bench(args.scene or DEMO_SCENE, names, args.variant, scales, args.repeat, args.cancel_trials)
    return _show(args, report, format_report)


def register(subparsers) -> None:
    """Add ``bench`` and its sub-commands to the top-level parser."""
    from colorstation.cli import add_command_with_actions

    sub = add_command_with_actions(
        subparsers,
        "bench",
        "measure throughput (inversion, frames)",
        "Throughput measurements on synthetic inputs.",
        dest="bench",
        metavar="WHAT",
    )
    for name, run, help, description, options in _BENCHES:
        parser = sub.add_parser(name, help=help, description=description)
        for flags, kwargs in options:
            parser.add_argument(*flags, **kwargs)
        parser.set_defaults(func=run)
