"""``colorstation validate``: prove the compensated colour on the object with a spectroradiometer.

``validate SCENE --variant V --projector P --out DIR --points 24 --instrument pr655 --port /dev/ttyUSB0``
solves the variant at full resolution, chooses the validation points and
writes DIR/plan.json (pixel, 3D point, material, expected Lab per point)
and the compensated image (DIR/P.rgb.png) to project. For each point it
asks you to aim the instrument at that point, then reads it, journaling
every reading (run the same command again to resume). ``--simulate``
measures the project's projector simulator instead. The report is
DIR/report.html, DIR/report.json and DIR/points.csv (docs/validation.md).
"""

from __future__ import annotations

import argparse
import sys

from colorstation.cli.compensate import add_lightness_arguments
from colorstation.cli.instrument import add_connection_arguments, resumable
from colorstation.instruments.models import MODELS
from colorstation.vocabulary import DELTA_E, OUT_OF_GAMUT


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "validate",
        help="measure ΔE on the object and write a validation report",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("scene", help="scene TOML")
    parser.add_argument("--variant", required=True, help="variant to validate")
    parser.add_argument(
        "--projector",
        action="append",
        required=True,
        help="projector name; twice for a split (both light the object, the partner's light is measured too)",
    )
    parser.add_argument("--out", required=True, metavar="DIR", help="output directory (plan, image, report)")
    where = parser.add_mutually_exclusive_group()
    where.add_argument("--points", type=int, metavar="N", help="number of stratified points (default 24)")
    where.add_argument("--pixels", metavar="u,v;u,v…", help="measure these projector pixels instead")
    parser.add_argument("--instrument", choices=list(MODELS), help="spectroradiometer model")
    parser.add_argument("--port", help="instrument port")
    parser.add_argument(
        "--pose",
        action="append",
        default=[],
        metavar="[NAME=]POSE.json",
        help="the (first) projector's pose to validate (default: the scene's; e.g. a tracked pose); "
        "repeat for several poses in one session",
    )
    parser.add_argument(
        "--methods",
        metavar="lut,matrix,none",
        help="validate these methods at every pose, in one session (the paper's Table 1)",
    )
    parser.add_argument("--pdf", action="store_true", help="also write report.pdf (Table 1 and the plots)")
    add_lightness_arguments(parser)
    parser.add_argument(
        "--simulate",
        action="store_true",
        help="measure the projector simulator (in-process, or through --instrument's simulator)",
    )
    parser.add_argument(
        "--noise",
        type=float,
        default=0.0,
        metavar="REL",
        help="with --simulate and no --instrument: relative instrument noise per band",
    )
    parser.add_argument(
        "--metric", choices=(*DELTA_E.aliases, *DELTA_E.names), default="de76", help="ΔE formula (default de76)"
    )
    parser.add_argument(
        "--out-of-gamut",
        choices=OUT_OF_GAMUT.names,
        default="black",
        help="fallback of the solve (default: black, as compensate)",
    )
    parser.add_argument("--session", metavar="DIR", help="journal directory (default: --out)")
    parser.add_argument(
        "--registration",
        metavar="REPORT.json",
        help="add the registration section (report.json of colorstation register) to the report",
    )
    parser.add_argument("--seed", type=int, help="seed of the point choice")
    add_connection_arguments(parser)
    parser.add_argument("--quiet", action="store_true", help="no progress lines")
    parser.set_defaults(func=_validate)


class _AskEngineer:
    """Aims a real instrument: prints where the point is and waits for Enter."""

    def aim(self, point, done: int, total: int) -> None:
        x, y, z = point.point
        L, a, b = point.nominal_Lab
        print(
            f"point {done + 1}/{total}: aim at pixel {point.pixel[0]},{point.pixel[1]} = "
            f"({x:.4f}, {y:.4f}, {z:.4f}) on {point.material}, expect L*a*b* {L:.1f} {a:.1f} {b:.1f}; "
            "press Enter to measure",
            file=sys.stderr,
            flush=True,
        )
        if sys.stdin.readline() == "":
            raise KeyboardInterrupt


def _real_instrument(args):
    """(the spectroradiometer of --instrument on --port, not yet connected; the engineer who aims it)."""
    from colorstation.cli.instrument import open_from_args

    return open_from_args(args.instrument, args.port, args), _AskEngineer()


def _progress(point, reading, done: int, total: int) -> None:
    print(
        f"measured {done}/{total}: pixel {point.pixel[0]},{point.pixel[1]}  Y {reading.XYZ[1]:.4g} cd/m²",
        file=sys.stderr,
        flush=True,
    )


def _poses(items: list[str]) -> dict:
    """``--pose`` values → {name: Pose}; a bare path is named by its file stem; none → the scene's pose."""
    from pathlib import Path

    from colorstation.poses import load_pose
    from colorstation.validation.plan import ValidationError

    poses = {}
    for item in items:
        name, sep, path = item.partition("=")
        if not sep:
            name, path = Path(item).stem, item
        if not name or not path or name in poses:
            raise ValidationError(
                f"bad or repeated --pose {item!r}", key="--pose", expected="NAME=POSE.json, each NAME once"
            )
        poses[name] = load_pose(path)
    return poses or {"scene": None}


def _validate_table(args, station, poses, registration) -> int:
    from colorstation.validation.plan import SEED, ValidationError
    from colorstation.validation.table import parse_methods, validate_table

    methods = parse_methods(args.methods or "lut")
    instrument = aimer = None
    if not args.simulate or args.instrument:
        if args.simulate:
            raise ValidationError(
                "--simulate over several runs reads in-process", key="--instrument", expected="no --instrument"
            )
        instrument, aimer = _real_instrument(args)
    with resumable("validate", args.session or args.out):
        report = validate_table(
            station,
            args.variant,
            args.projector,
            poses,
            methods,
            args.out,
            instrument,
            aimer,
            points=12 if args.points is None else args.points,
            metric=args.metric,
            out_of_gamut=args.out_of_gamut,
            session=args.session,
            seed=SEED if args.seed is None else args.seed,
            simulate=args.simulate,
            noise=args.noise,
            progress=None if args.quiet else _progress,
            announce=None if args.quiet else (lambda line: print(line, file=sys.stderr, flush=True)),
            lightness=(args.lightness_scale, args.lightness_offset),
            pdf=args.pdf,
            registration=registration,
        )
    for row in report["table"] + report["summary"]:
        m = row["measured_76"]
        p = row["predicted_76"]
        print(
            f"{row['pose']:>10} {row['method']:>6}: ΔE*ab mean {m['mean']:.2f} (predicted {p['mean']:.2f}), "
            f"max {m['max']:.2f} (predicted {p['max']:.2f})",
            file=sys.stderr,
        )
    print(report["result"]["verdict"], file=sys.stderr)
    from pathlib import Path

    print(Path(args.out) / "report.html")
    return 0 if report["result"]["passed"] else 1


def _validate(args) -> int:
    from colorstation.io.toml_file import preflight_scene

    preflight_scene(args.scene)  # answered before the engine is imported
    from colorstation.cache.kernels import announce_compilation
    from colorstation.station import Station
    from colorstation.validation.plan import SEED, ValidationError, parse_pixels
    from colorstation.validation.run import simulated_instrument, validate

    if not args.simulate and not (args.instrument and args.port):
        raise ValidationError(
            "no instrument", key="--instrument", expected="--instrument MODEL --port PORT, or --simulate"
        )
    registration = None
    if args.registration is not None:
        from colorstation.validation.registration import load_registration_section

        registration = load_registration_section(args.registration)  # a bad file fails before measuring
    announce_compilation()
    poses = _poses(args.pose)
    if args.methods or len(poses) > 1 or len(args.projector) > 1 or args.pdf:
        if args.pixels is not None:
            raise ValidationError(
                "--pixels is for one run; several runs choose their points", key="--pixels", expected="--points N"
            )
        return _validate_table(args, Station(args.scene), poses, registration)
    (pose,) = poses.values()
    (projector,) = args.projector
    pixels = parse_pixels(args.pixels) if args.pixels is not None else None
    points = None if pixels is not None else (24 if args.points is None else args.points)
    station = Station(args.scene)
    stop = None
    if args.simulate:
        instrument, aimer, stop = simulated_instrument(
            station.scene, projector=projector, instrument_model=args.instrument, noise=args.noise
        )
    else:
        instrument, aimer = _real_instrument(args)
    try:
        with resumable("validate", args.session or args.out):
            result = validate(
                station,
                args.variant,
                projector,
                args.out,
                instrument,
                aimer,
                points=points,
                pixels=pixels,
                metric=args.metric,
                out_of_gamut=args.out_of_gamut,
                session=args.session,
                seed=SEED if args.seed is None else args.seed,
                simulate=args.simulate,
                progress=None if args.quiet else _progress,
                pose=pose,
                lightness=(args.lightness_scale, args.lightness_offset),
            )
    finally:
        if stop is not None:
            stop()
    report = result.report
    if registration is not None:
        from colorstation.validation.report import write_report

        report["registration"] = registration
        write_report(args.out, report)
    stats = report["statistics"]["in_gamut"]
    print(
        f"{len(report['points'])} points ({result.outcome.resumed_from} from earlier runs, "
        f"{result.outcome.measured_now} now); in gamut {report['metric_label']} mean "
        f"{stats['mean'] if stats['mean'] is None else round(stats['mean'], 2)}, max "
        f"{stats['max'] if stats['max'] is None else round(stats['max'], 2)}",
        file=sys.stderr,
    )
    for line in report["result"]["lines"]:
        print(line, file=sys.stderr)
    print(result.paths["report.html"])
    return 0 if report["result"]["passed"] else 1
