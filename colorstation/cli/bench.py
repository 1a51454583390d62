"""``colorstation bench``: throughput measurements.

Sub-commands: ``invert`` (our inversion backends against the paper's
Algorithm 1, scipy and colour-science, see ``colorstation.bench.invert``),
``nearest`` (the nearest fallback), ``frame`` (one whole live frame,
``colorstation.bench.frame``), ``startup`` (one CLI call against the
import of its dependencies, ``colorstation.bench.startup``) and ``plan`` (pose
guidance, ``colorstation.bench.plan``).
"""

from __future__ import annotations

import argparse

from colorstation.vocabulary import DELTA_E, OUT_OF_GAMUT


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


def _invert(args: argparse.Namespace) -> int:
    import json

    from colorstation.bench.invert import format_table, run_invert_bench

    doc, setup = run_invert_bench(pixels=args.pixels, grid=args.grid, repeats=args.repeats)
    print(json.dumps(doc, indent=1) if args.json else format_table(doc, setup))
    return 0


def _nearest(args: argparse.Namespace) -> int:
    import json

    from colorstation.bench.nearest import bench_nearest

    report = bench_nearest(args.pixels, reference=args.reference, metric=args.metric)
    if args.json:
        print(json.dumps(report, indent=1))
        return 0
    print(f"nearest fallback, {args.metric}, index built in {report['index_build_s']:.2f} s (once per LUT)")
    for name, case in report["cases"].items():
        shown = {k: v for k, v in case.items() if isinstance(v, (int, float))}
        print(f"  {name:<7} " + "  ".join(f"{k}={v:.4g}" for k, v in shown.items()))
    print(f"share within 0.3 ΔE of the brute-force optimum: {100 * report['within_0_3']:.2f} %")
    return 0


def _lut_model(args: argparse.Namespace) -> int:
    import json

    from colorstation.bench.lut_model import format_report, run_lut_model_bench

    report = run_lut_model_bench(
        grids=tuple(int(g) for g in args.grids.split(",")),
        projector=args.projector,
        samples=args.samples,
        noise=args.noise,
    )
    print(json.dumps(report, indent=1) if args.json else format_report(report))
    return 0


def _frame(args: argparse.Namespace) -> int:
    from colorstation.bench.frame import bench_frame

    return bench_frame(args)


def _startup(args: argparse.Namespace) -> int:
    import json

    from colorstation.bench.startup import format_report, run_startup_bench

    report = run_startup_bench(args.scene, args.variant, args.rounds, args.cold, args.out_of_gamut)
    print(json.dumps(report, indent=1) if args.json else format_report(report))
    return 0


def _plan(args: argparse.Namespace) -> int:
    import json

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
    print(json.dumps(report, indent=1) if args.json else format_report(report))
    return 0


def _interreflection(args: argparse.Namespace) -> int:
    import json

    from colorstation.bench.stray import bench_interreflection, format_report

    report = bench_interreflection(args.scene, args.projector, args.variant, args.repeat, args.preview_scale)
    print(json.dumps(report, indent=1) if args.json else format_report(report))
    return 0


def register(subparsers) -> None:
    """Add ``bench`` and its sub-commands to the top-level parser."""
    parser = subparsers.add_parser(
        "bench",
        help="measure throughput (inversion, frames)",
        description="Throughput measurements on synthetic inputs.",
    )
    sub = parser.add_subparsers(dest="bench", metavar="WHAT")
    sub.required = True
    inv = sub.add_parser(
        "invert",
        help="exact LUT inversion: our backends vs Algorithm 1, scipy, colour",
        description="Invert image-like targets (10 % out of gamut) through a synthetic "
        "non-additive LUT with every backend and peer, on the same inputs.",
    )
    inv.add_argument(
        "--pixels", type=_positive, default=1400 * 1050, help="number of targets (default 1400×1050 = 1470000)"
    )
    inv.add_argument("--grid", type=_grid, default=12, help="LUT nodes per axis (default 12)")
    inv.add_argument(
        "--repeats", type=_positive, default=3, help="timed runs of the fast backends, best taken (default 3)"
    )
    inv.add_argument("--json", action="store_true", help="print the results as JSON")
    inv.set_defaults(func=_invert)
    nearest = sub.add_parser(
        "nearest",
        help="nearest-ΔE fallback: throughput and accuracy vs brute force",
        description="Out-of-gamut pixels (frame-like and random) on a synthetic "
        "non-additive 12³ LUT; accuracy against a dense brute-force search.",
    )
    nearest.add_argument("--pixels", type=_positive, default=1_000_000, help="out-of-gamut pixels (default 10⁶)")
    nearest.add_argument(
        "--reference", type=_positive, default=2000, help="pixels checked against the brute force (default 2000)"
    )
    nearest.add_argument("--metric", choices=DELTA_E.names, default="CIE 1976")
    nearest.add_argument("--json", action="store_true", help="print the report as JSON")
    nearest.set_defaults(func=_nearest)
    lm = sub.add_parser(
        "lut-model",
        help="accuracy of the inverted LUT vs grid size, measured grid vs fitted model",
        description="Simulated measurements of several grid sizes, each inverted as measured and through "
        "the fitted projector model; ΔE*ab against the simulator at random drive values.",
    )
    lm.add_argument("--grids", default="3,4,5,6,8,12", help="nodes per channel, comma-separated")
    lm.add_argument("--projector", default="default", help="simulated projector: default, random seed=N, …")
    lm.add_argument("--samples", type=_positive, default=20000, help="random drive values (default 20000)")
    lm.add_argument("--noise", type=float, default=0.0, help="relative instrument noise of each reading")
    lm.add_argument("--json", action="store_true", help="print the report as JSON")
    lm.set_defaults(func=_lut_model)

    fp = sub.add_parser(
        "frame",
        help="one compensated frame end to end (ray casting to fallback)",
        description="The demo door subdivided to ~136k faces at 1400×1050, about 10 % "
        "of the pixels out of gamut, solved as the live station does.",
    )
    fp.add_argument("--repeat", type=int, default=5, help="frames to time after one warm-up frame")
    fp.add_argument("--variant", default="sand")
    fp.add_argument("--out-of-gamut", default="nearest", choices=OUT_OF_GAMUT.names)
    fp.add_argument("--backend", default="numba")
    fp.add_argument("--json", action="store_true", help="print one JSON object")
    fp.set_defaults(func=_frame)
    st = sub.add_parser(
        "startup",
        help="one CLI call's start-up, stage by stage, beside `import numpy, scipy, colour`",
        description="Time `colorstation compensate` (whole call and stage by stage: imports, scene, "
        "per-material set-up, TetraLUT.build, kernel loading, frame, files) against importing its "
        "dependencies, in fresh processes, round by round.",
    )
    st.add_argument("--scene", help="scene TOML (default: the demo scene at 640×480)")
    st.add_argument("--variant", default="sand", help="variant (default sand)")
    st.add_argument("--out-of-gamut", default="black", choices=OUT_OF_GAMUT.names)
    st.add_argument("--rounds", type=_positive, default=3, help="rounds of peer, call and staged call (default 3)")
    st.add_argument("--cold", action="store_true", help="first round with empty kernel and set-up caches")
    st.add_argument("--json", action="store_true", help="print the report as JSON")
    st.set_defaults(func=_startup)
    ir = sub.add_parser(
        "interreflection",
        help="a solve with interreflection against the same solve without (full resolution, moving preview)",
        description="Solve a scene's projector with its [interreflection] bounces (2 when the scene has none) "
        "and with 0, on the same pose; then re-solve at preview scale while the pose moves.",
    )
    ir.add_argument("scene", help="scene TOML")
    ir.add_argument("--projector", help="projector (default: the scene's first)")
    ir.add_argument("--variant", help="variant (default: the scene's first)")
    ir.add_argument("--repeat", type=_positive, default=3, help="timed solves, best taken (default 3)")
    ir.add_argument("--preview-scale", type=float, default=0.5, help="resolution of the moving preview (default 0.5)")
    ir.add_argument("--json", action="store_true", help="print the report as JSON")
    ir.set_defaults(func=_interreflection)
    pl = sub.add_parser(
        "plan",
        help="pose guidance: poses scored per second (preview vs full resolution), search vs exhaustive",
        description="Score random poses of a region at the search's preview scale and at full resolution; "
        "with --quality, compare the search's answer with 48 random poses and a dense exhaustive grid.",
    )
    pl.add_argument("--scene", help="scene TOML (default: the demo scene)")
    pl.add_argument("--projector", default="main")
    pl.add_argument("--variant", action="append", help="variant (repeatable; default sand, graphite, red)")
    pl.add_argument("--region", help="region TOML (default: a box in front of the demo door)")
    pl.add_argument("--poses", type=_positive, default=20, help="poses timed at preview scale (default 20)")
    pl.add_argument("--quality", action="store_true", help="also run the search against random and exhaustive")
    pl.add_argument("--grid", type=_grid, default=7, help="exhaustive grid points per axis (default 7)")
    pl.add_argument("--json", action="store_true", help="print the report as JSON")
    pl.set_defaults(func=_plan)
