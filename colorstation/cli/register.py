"""``colorstation register``: projector pose (and lens) from cross-hair placements.

::

    colorstation register SCENE --projector NAME --points A.csv [--points B.csv …]
                         [--solve-intrinsics] [--placing-noise PX]
                         [--body-pose T.json …] --out DIR

writes ``DIR/<stem>.pose.json`` per points file, ``DIR/intrinsics.json``
with ``--solve-intrinsics``, ``DIR/<stem>.target_to_projector.json`` (eq. 1)
per ``--body-pose`` (the tracked target's pose while that file was placed,
in ``--points`` order), ``DIR/report.json`` (docs/formats.md) and
``DIR/registration.html`` (the validation report's registration section). Misplaced
points are named on stderr and left out of the fit; the command still
succeeds.
"""

from __future__ import annotations

import sys
import warnings
from pathlib import Path

from colorstation.errors import RegistrationError

DEFAULT_PLACING_NOISE_PX = 0.4
# A points file's fiducial further than this from the scene's [fiducials] entry of that name is reported.
FIDUCIAL_MISMATCH_M = 0.001


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "register",
        help="projector pose (and lens) from cross-hair placements on known fiducials",
        description="Fit the projector's pose per points file, and with --solve-intrinsics one lens "
        "shared by all files, leaving out placements that the other points contradict.",
    )
    p.add_argument("scene", metavar="SCENE", type=Path, help="scene TOML (the projector's lens is the first guess)")
    p.add_argument("--projector", required=True, metavar="NAME", help="projector in the scene")
    p.add_argument(
        "--points",
        required=True,
        action="append",
        type=Path,
        metavar="A.csv",
        help="placements name,u,v,x,y,z (one file per projector pose; repeat for several)",
    )
    p.add_argument(
        "--solve-intrinsics", action="store_true", help="also fit fx, fy, cx, cy and distortion (shared by all files)"
    )
    p.add_argument(
        "--placing-noise",
        type=float,
        default=DEFAULT_PLACING_NOISE_PX,
        metavar="PX",
        help=f"how exactly the operator places the cross-hair, px per axis (default {DEFAULT_PLACING_NOISE_PX})",
    )
    p.add_argument(
        "--body-pose",
        action="append",
        type=Path,
        default=[],
        metavar="T.json",
        help="tracked target pose while placing the matching --points file: writes the eq. 1 transform",
    )
    p.add_argument(
        "--check",
        action="append",
        type=Path,
        default=[],
        metavar="C.csv",
        help="placements at check points, not fitted, at the pose of the matching --points file: "
        "their residuals go into the report (Table 2)",
    )
    p.add_argument("--out", required=True, type=Path, metavar="DIR", help="folder for the pose, lens and report files")
    p.set_defaults(func=run)


def run(args) -> int:
    from colorstation.poses import load_pose
    from colorstation.register.files import (
        body_offsets,
        check_residuals,
        intrinsics_dict,
        report_dict,
        write_outputs,
    )
    from colorstation.register.points import PointsWarning, read_points
    from colorstation.register.robust import register as robust_register
    from colorstation.scene import load_scene
    from colorstation.validation.registration import registration_section, render_registration_html

    scene = load_scene(args.scene, require_measurements=False)
    if args.projector not in scene.projectors:
        raise RegistrationError(
            f"no projector {args.projector!r}",
            file=scene.source,
            key="--projector",
            expected=f"one of {sorted(scene.projectors)}",
        )
    stems = [p.stem for p in args.points]
    if len(set(stems)) != len(stems):
        raise RegistrationError(
            "two points files share a name", key="--points", expected="files with different stems (<stem>.pose.json)"
        )
    if len(args.body_pose) > len(args.points):
        raise RegistrationError(
            f"{len(args.body_pose)} body poses for {len(args.points)} points files",
            key="--body-pose",
            expected="at most one per --points file, in the same order",
        )
    if len(args.check) > len(args.points):
        raise RegistrationError(
            f"{len(args.check)} check files for {len(args.points)} points files",
            key="--check",
            expected="at most one per --points file, in the same order",
        )
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", PointsWarning)
        sets = [read_points(p) for p in args.points]
        checks = [read_points(p) for p in args.check]
    for w in caught:
        print(f"colorstation register: warning: {w.message}", file=sys.stderr)
    for line in fiducial_mismatches(sets + checks, scene.fiducials, scene.units_scale):
        print(f"colorstation register: warning: {line}", file=sys.stderr)
    bodies = [load_pose(p) for p in args.body_pose]
    reg = robust_register(
        sets,
        scene.projectors[args.projector].intrinsics,
        solve_intrinsics=args.solve_intrinsics,
        sigma_px=args.placing_noise,
    )
    outputs = {f"{s.label}.pose.json": pose.to_dict() for s, pose in zip(sets, reg.fit.poses, strict=True)}
    offsets = {label: o.to_dict() for label, o in body_offsets(reg, sets, bodies).items()}
    outputs.update({f"{label}.target_to_projector.json": o for label, o in offsets.items()})
    if args.solve_intrinsics:
        outputs["intrinsics.json"] = intrinsics_dict(reg.fit.intrinsics)
    outputs["report.json"] = report_dict(
        reg,
        sets,
        projector=args.projector,
        scene=str(scene.source),
        solve_intrinsics=args.solve_intrinsics,
        placing_noise_px=args.placing_noise,
        units_scale=scene.units_scale,
        poses={s.label: f"{s.label}.pose.json" for s in sets},
        offsets={label: f"{label}.target_to_projector.json" for label in offsets},
    )
    if checks:
        outputs["report.json"]["checks"] = check_residuals(reg, sets, checks, scene.units_scale)
    outputs["registration.html"] = render_registration_html(
        registration_section(outputs["report.json"], str(args.out / "report.json"))
    )
    write_outputs(args.out, outputs)
    for line in reg.messages():
        print(f"colorstation register: {line}", file=sys.stderr)
    report = outputs["report.json"]
    for f in report["files"]:
        print(
            f"{f['file']}: {f['used']} of {f['points']} points used, rms {f['rms_px']:.2f} px → {args.out / f['pose']}"
        )
    if args.solve_intrinsics:
        i = reg.fit.intrinsics
        print(
            f"lens ({', '.join(reg.lens_model) or 'as in the scene'} fitted): fx {i.fx:.1f} fy {i.fy:.1f} "
            f"cx {i.cx:.1f} cy {i.cy:.1f} distortion {', '.join(f'{d:.4g}' for d in i.distortion)}"
            f" → {args.out / 'intrinsics.json'}"
        )
    print(f"report → {args.out / 'report.json'}, {args.out / 'registration.html'}")
    return 0


def fiducial_mismatches(sets, fiducials, units_scale: float) -> list[str]:
    """Lines naming points whose x, y, z disagree with the scene's ``[fiducials]`` entry of the same name."""
    import numpy as np

    lines = []
    for s in sets:
        for name, xyz in zip(s.names, s.xyz, strict=True):
            if name in fiducials:
                off = float(np.linalg.norm(xyz - fiducials[name])) * units_scale
                if off > FIDUCIAL_MISMATCH_M:
                    lines.append(
                        f"{s.source}: {name} is {off * 1000:.1f} mm from the scene's fiducials.{name}; "
                        "the points file's x, y, z are used"
                    )
    return lines
