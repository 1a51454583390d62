"""``colorstation compensate SCENE --variant NAME --out DIR`` (docs/formats.md)."""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import replace

from colorstation.vocabulary import BACKENDS, DELTA_E, OUT_OF_GAMUT, SOLVE_METHODS

# stages that add up to a frame's time (the others are parts of these)
TIMED_STAGES = (
    "raycast",
    "solve_total",
    "correspondence",
    "split",
    "interreflection_setup",
    "interreflection",
    "stray_pixels",
)


def lightness_offset_arg(text: str) -> float | str:
    """``--lightness-offset``: a number or "auto"."""
    if text.strip().lower() == "auto":
        return "auto"
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'expected a number (ΔL*) or "auto", got {text!r}') from None


def add_out_of_gamut_argument(parser: argparse.ArgumentParser) -> None:
    """``--out-of-gamut``, as every command that solves (and the app) declares it."""
    parser.add_argument(
        "--out-of-gamut",
        choices=OUT_OF_GAMUT.names,
        default="black",
        help="what out-of-gamut pixels show (default: black, the paper's first option)",
    )


def add_lightness_arguments(parser: argparse.ArgumentParser) -> None:
    """``--lightness-scale`` S_g and ``--lightness-offset`` A_g (a number or "auto") of eq. 6."""
    parser.add_argument("--lightness-scale", type=float, default=1.0, metavar="S_g", help="eq. 6 scale (default 1)")
    parser.add_argument(
        "--lightness-offset",
        type=lightness_offset_arg,
        default=0.0,
        metavar="A_g",
        help='eq. 6 offset in ΔL* (default 0), or "auto": the smallest that needs no negative light (Siegl eq. 7-8)',
    )


def add_solve_arguments(parser: argparse.ArgumentParser) -> None:
    """Options shared by ``compensate``, ``demo`` and ``plan poses``."""
    add_out_of_gamut_argument(parser)
    parser.add_argument(
        "--method",
        choices=SOLVE_METHODS.names,
        default="lut",
        help="lut: spectral 3D LUT (default); matrix: eq. 11-13 baseline; none: uncompensated",
    )
    add_lightness_arguments(parser)
    parser.add_argument(
        "--metric",
        choices=(*DELTA_E.names, *DELTA_E.aliases),
        default="CIE 1976",
        help="ΔE formula for the fallback and reports",
    )
    parser.add_argument("--backend", choices=BACKENDS.names, default="numba", help="inversion backend")
    parser.add_argument(
        "--lut-model",
        choices=("auto", "on", "off"),
        default=None,
        help="invert a projector model fitted to the LUT readings: auto (default: the scene's lut_model, "
        "itself auto = when a channel has < 9 grid nodes), on, off",
    )


def solve_options(args):
    """The :class:`SolveOptions` of :func:`add_solve_arguments`' options: each option is named as the
    field it sets, and SolveOptions validates the names (a metric alias such as de2000 included)."""
    from dataclasses import fields

    from colorstation.solve.frame import SolveOptions

    return SolveOptions(**{f.name: getattr(args, f.name) for f in fields(SolveOptions) if hasattr(args, f.name)})


def precompile_fallback(args) -> None:
    """When the call falls back to ``nearest``, have a second process compile its kernel meanwhile
    (fallback/nearest/compiled.py), unless numba's cache holds it: half of a first run's compiling."""
    if args.out_of_gamut == "nearest" and args.method != "matrix":
        from colorstation.fallback.nearest.compiled import precompile
        from colorstation.vocabulary import DELTA_E

        # the frame's kernels after the fallback are compiled here while the search waits for the helper
        precompile(DELTA_E.validate(args.metric, key="--metric"), meanwhile="colorstation.solve.compiled:late_kernels")


def parse_pose_overrides(items: list[str]) -> dict:
    from colorstation.errors import ColorstationError
    from colorstation.poses import load_pose

    poses = {}
    for item in items:
        name, sep, path = item.partition("=")
        if not sep or not name or not path:
            raise ColorstationError(f"bad --pose {item!r}", key="--pose", expected="NAME=POSE.json")
        poses[name] = load_pose(path)
    return poses


def run_compensation(station, variant, projectors, poses, options, out_dir, quiet=False) -> dict:
    """Solve and write the outputs of ``projectors``; returns the stats written."""
    from colorstation.io.outputs import OutputSet

    t0 = time.perf_counter()
    scene = station.scene
    names = projectors or list(scene.projectors)
    for name in list(poses) + names:
        station.check_projector(name)
    scene.desired_XYZ(variant)
    for name in names:
        station.luts(name)
    auto = options.lightness_offset == "auto"
    # one A_g for every projector: the pixels that need the most set it for all (Siegl eq. 7)
    options = replace(options, lightness_offset=station.lightness_offset(names, variant, options, poses))
    load_ms = (time.perf_counter() - t0) * 1e3
    frames = solve_projectors(station, names, variant, options, poses)
    stats = {
        "scene": str(scene.source),
        "variant": variant,
        "method": options.method,
        "out_of_gamut": options.out_of_gamut,
        "metric": options.metric,
        "design": scene.white.description,
        "lightness": {"S_g": options.lightness_scale, "A_g": options.lightness_offset, "A_g_auto": auto},
        "prepare_ms": load_ms,
        "projectors": {},
    }
    with OutputSet(out_dir) as out:  # all projectors' files or none: never a mixed set
        for frame in frames.values():
            t1 = time.perf_counter()
            out.write_projector(frame)
            frame.timings_ms["write"] = (time.perf_counter() - t1) * 1e3
            stats["projectors"][frame.name] = frame.stats()
            stats["projectors"][frame.name]["lut_model"] = station.luts(frame.name).lut_fit.to_dict()
            for warning in frame.warnings:
                if not quiet:
                    print(f"warning: {frame.name}: {warning}", file=sys.stderr)
        out.write_stats(stats)
    return stats


def solve_projectors(station, names, variant, options, poses) -> dict:
    """One frame per projector; two projectors are split together where they overlap.

    The split (paper Sec. 6) is defined for two projectors and the LUT method;
    the baselines solve each of two alone and predict the overlap with both
    projectors' light; with more, each is solved alone and every frame says
    so in its warnings.
    """
    if len(names) == 2:
        from colorstation.split.overlap import solve_overlapping
        from colorstation.split.side_by_side import solve_side_by_side

        split = solve_overlapping if options.method == "lut" else solve_side_by_side
        return split(station, names, variant, options, poses)
    frames = {name: station.solve(name, variant, options, pose=poses.get(name)) for name in names}
    if len(names) > 2:
        for frame in frames.values():
            frame.warnings += (
                f"{len(names)} projectors solved one by one: overlaps are split only "
                "for two (pass --projector A --projector B)",
            )
    return frames


def _run(args) -> int:
    from colorstation.io.toml_file import preflight_scene

    preflight_scene(args.scene)  # a missing file or a syntax error is answered before the engine is imported
    from colorstation.cache.kernels import announce_compilation

    announce_compilation()
    precompile_fallback(args)
    from colorstation.station import Station

    options = solve_options(args)
    poses = parse_pose_overrides(args.pose)
    stats = run_compensation(
        Station(args.scene, lut_model=args.lut_model), args.variant, args.projector, poses, options, args.out
    )
    for name, s in stats["projectors"].items():
        share = s["in_gamut_fraction"]
        print(
            f"{name}: {s['on_object']} pixels on the object, "
            f"{'n/a' if share is None else f'{100 * share:.1f} %'} in gamut, "
            f"{sum(v for k, v in s['timings_ms'].items() if k in TIMED_STAGES):.0f} ms"
        )
    print(f"wrote {args.out}")
    return 0


def register(sub) -> None:
    p = sub.add_parser(
        "compensate",
        help="solve drive images for a variant of a scene",
        description="Solve, for every projector pixel, the drive RGB that makes the mock-up show the variant's colour.",
    )
    p.add_argument("scene", help="scene TOML file")
    p.add_argument("--variant", required=True, help="variant name from the scene's [variants]")
    p.add_argument("--projector", action="append", default=[], help="projector name (repeatable; default all)")
    p.add_argument(
        "--pose", action="append", default=[], metavar="NAME=POSE.json", help="override a projector's pose (repeatable)"
    )
    p.add_argument("--out", required=True, help="output directory")
    add_solve_arguments(p)
    p.set_defaults(func=_run)
