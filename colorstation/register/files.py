"""What ``colorstation register`` writes: pose files, ``intrinsics.json``, ``report.json``.

docs/formats.md "Registration points": ``DIR/<stem>.pose.json`` per points
file, ``DIR/intrinsics.json`` when the lens was solved, and ``DIR/report.json``
with every point's reprojection error and whether it was used. The files of
one run are written next to each other under temporary names and renamed
into place last, so an interrupted run leaves the previous set intact.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

from colorstation.errors import RegistrationError
from colorstation.geometry.camera import Intrinsics
from colorstation.poses import Pose, target_to_projector
from colorstation.register.fit import PointSet
from colorstation.register.robust import D2_THRESHOLD, Registration

MM_PER_M = 1000.0


def intrinsics_dict(intr: Intrinsics) -> dict:
    """``{"fx", "fy", "cx", "cy", "distortion": [k1, k2, p1, p2, k3], "resolution": [w, h]}``."""
    return {
        "fx": intr.fx,
        "fy": intr.fy,
        "cx": intr.cx,
        "cy": intr.cy,
        "distortion": list(intr.distortion),
        "resolution": [intr.width, intr.height],
    }


def residual_mm(reg: Registration, sets: list[PointSet], units_scale: float) -> list[float]:
    """Per point (in ``reg.points`` order): the reprojection error as a length on the surface, mm.

    A pixel at the fiducial's depth z spans z / f scene units across the ray
    (the surface taken square to the ray: the least it can be).
    """
    f = reg.fit
    focal = 0.5 * (f.intrinsics.fx + f.intrinsics.fy)
    out = []
    for s, pose, r in zip(sets, f.poses, f.residuals, strict=True):
        depth = pose.world_to_device(s.xyz)[:, 2]
        out += list(np.hypot(r[:, 0], r[:, 1]) * depth / focal * units_scale * MM_PER_M)
    return out


def report_dict(
    reg: Registration,
    sets: list[PointSet],
    *,
    projector: str,
    scene: str,
    solve_intrinsics: bool,
    placing_noise_px: float,
    units_scale: float,
    poses: dict,
    offsets: dict,
) -> dict:
    """The ``report.json`` object (contract keys ``points[].file/name/reprojection_px/used`` and more)."""
    mm = residual_mm(reg, sets, units_scale)
    by_file = {s.label: s for s in sets}
    points = []
    for p, m in zip(reg.points, mm, strict=True):
        s = by_file[p.file]
        k = s.names.index(p.name)
        points.append(
            {
                "file": p.file,
                "name": p.name,
                "reprojection_px": p.reprojection_px,
                "used": p.used,
                "reprojection_mm": m,
                "leave_one_out_px": p.loo_px,
                "mahalanobis": p.d,
                "u": float(s.uv[k, 0]),
                "v": float(s.uv[k, 1]),
                "xyz": s.xyz[k].tolist(),
            }
        )
    files = []
    for s, r in zip(sets, reg.fit.residuals, strict=True):
        used = [p.used for p in reg.points if p.file == s.label]
        err = np.hypot(r[:, 0], r[:, 1])[np.array(used)]
        entry = {
            "file": s.label,
            "source": s.source,
            "pose": poses[s.label],
            "points": len(s.names),
            "used": int(sum(used)),
            "rms_px": float(np.sqrt(np.mean(err**2))),
        }
        if s.label in offsets:
            entry["target_to_projector"] = offsets[s.label]
        files.append(entry)
    return {
        "projector": projector,
        "scene": scene,
        "solve_intrinsics": solve_intrinsics,
        "lens_terms_fitted": list(reg.lens_model),
        "lens_model_press_px2": reg.press,
        "placing_noise_px": placing_noise_px,
        "noise_px": reg.sigma_px,
        "misplaced_threshold_sigma": float(np.sqrt(D2_THRESHOLD)),
        "intrinsics": intrinsics_dict(reg.fit.intrinsics),
        "files": files,
        "points": points,
        "misplaced": reg.messages(),
    }


def write_outputs(out: Path, files: dict[str, object]) -> list[Path]:
    """Write ``{name: JSON object or text}`` into ``out`` (created), each via a temporary file renamed last."""
    try:
        out.mkdir(parents=True, exist_ok=True)
        staged = []
        for name, data in files.items():
            tmp = out / f".{name}.tmp"
            tmp.write_text(data if isinstance(data, str) else json.dumps(data, indent=2) + "\n", encoding="utf-8")
            staged.append((tmp, out / name))
        for tmp, final in staged:
            os.replace(tmp, final)
    except OSError as exc:
        raise RegistrationError(f"cannot write: {exc.strerror or exc}", file=out, key="--out") from None
    return [final for _, final in staged]


def check_residuals(reg: Registration, sets: list[PointSet], checks: list[PointSet], units_scale: float) -> list[dict]:
    """Placements at check points, not fitted (the paper's Table 2 method), against the fit.

    ``checks[i]`` was placed at the pose of ``sets[i]``; returns per point ``file`` (the pose's
    label), ``check`` (the check file's label), ``name``, ``reprojection_px``, ``reprojection_mm``.
    """
    from colorstation.geometry.camera import project_points

    rows = []
    focal = 0.5 * (reg.fit.intrinsics.fx + reg.fit.intrinsics.fy)
    for s, c, pose in zip(sets, checks, reg.fit.poses, strict=False):
        uv, depth = project_points(reg.fit.intrinsics, pose, c.xyz)
        px = np.hypot(*(c.uv - uv).T)
        for name, e, z in zip(c.names, px, depth, strict=True):
            rows.append(
                {
                    "file": s.label,
                    "check": c.label,
                    "name": name,
                    "reprojection_px": float(e),
                    "reprojection_mm": float(e * z / focal * units_scale * MM_PER_M),
                }
            )
    return rows


def body_offsets(reg: Registration, sets: list[PointSet], body_poses: list[Pose]) -> dict[str, Pose]:
    """Eq. 1 per points file that has a tracked body pose (in ``--points`` order)."""
    return {s.label: target_to_projector(p, b) for s, p, b in zip(sets, reg.fit.poses, body_poses, strict=False)}
