"""``colorstation calibrate target``: the tracking-target → projector transform (eq. 1).

::

    colorstation calibrate target --projector-pose P.json --target-pose T.json --out X.json

``P.json`` is the projector pose ``R_P``, ``C_P`` (e.g. from a projector
calibration), ``T.json`` the tracking target's pose ``R_Tar``, ``C_Tar``
reported by the tracker at the same moment, both world-from-device in the
scene's units (docs/formats.md). ``X.json`` receives
``R_Tar→P = R_Tarᵀ R_P``, ``C_Tar→P = R_Tarᵀ (C_P − C_Tar)`` as a pose file,
the ``tracking.target_to_projector`` of the scene.
"""

from __future__ import annotations

import math
from pathlib import Path

from colorstation.errors import TrackingError


def register(subparsers) -> None:
    from colorstation.cli import add_command_with_actions

    sub = add_command_with_actions(
        subparsers,
        "calibrate",
        "calibration helpers (tracking target → projector, eq. 1)",
        "Calibration helpers.",
        dest="calibration",
        metavar="WHAT",
    )
    t = sub.add_parser(
        "target",
        help="target-to-projector transform from two poses (eq. 1)",
        description="Compute the transform from tracking target to projector "
        "(paper eq. 1) from the projector pose and the target pose "
        "measured at the same moment, both in scene units.",
    )
    t.add_argument(
        "--projector-pose", required=True, metavar="P.json", type=Path, help="projector pose (world-from-projector)"
    )
    t.add_argument(
        "--target-pose",
        required=True,
        metavar="T.json",
        type=Path,
        help="tracking target pose at the same moment (world-from-target)",
    )
    t.add_argument(
        "--out", required=True, metavar="X.json", type=Path, help="where to write the target-to-projector pose"
    )
    t.set_defaults(func=run_target)


def run_target(args) -> int:
    """Load and validate both poses, apply eq. 1, write ``--out``, print a summary."""
    import numpy as np

    from colorstation.poses import load_pose, save_pose, target_to_projector

    out = Path(args.out)
    if out.resolve() in (Path(args.projector_pose).resolve(), Path(args.target_pose).resolve()):
        raise TrackingError("output would overwrite an input pose", file=out, key="--out", expected="a new file")
    if not out.parent.is_dir():
        raise TrackingError(
            "folder does not exist", file=out.parent, key="--out", expected="an existing folder for the output"
        )
    projector = load_pose(args.projector_pose)
    target = load_pose(args.target_pose)
    offset = target_to_projector(projector, target)
    try:
        save_pose(offset, out)
    except OSError as exc:
        raise TrackingError(f"cannot write: {exc.strerror or exc}", file=out, key="--out") from None
    angle = math.degrees(math.acos(np.clip((np.trace(offset.rotation) - 1.0) / 2.0, -1.0, 1.0)))
    print(
        f"target → projector: offset {np.linalg.norm(offset.position):.6g} scene units, "
        f"rotation {angle:.4g}°; written to {out}"
    )
    return 0
