"""Projector and tracking-target poses (world-from-device), paper eq. 1–2.

A pose is ``R_P`` (3, 3), whose columns are the device's x, y, z axes in world
coordinates, and ``C_P`` (3,), the device centre in world coordinates.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from colorstation.errors import PoseError, read_json

# A measured or tracked rotation is orthonormal to float precision only after
# re-orthonormalisation; 1e-4 admits rounding in hand-written files (4-5 digits)
# and still rejects scaled or sheared matrices.
ROTATION_TOLERANCE = 1e-4


@dataclass(frozen=True)
class Pose:
    """World-from-device rigid transform.

    Attributes
    ----------
    rotation : (3, 3) float64
        ``R_P``; columns are the device axes in world coordinates.
    position : (3,) float64
        ``C_P``; device centre in world coordinates (scene units).
    """

    rotation: np.ndarray
    position: np.ndarray

    def __post_init__(self):
        R = np.asarray(self.rotation, dtype=np.float64)
        C = np.asarray(self.position, dtype=np.float64)
        if R.shape != (3, 3) or C.shape != (3,):
            raise PoseError(
                "pose has wrong shape", key="rotation/position", expected="rotation 3x3 and position of 3 numbers"
            )
        R.setflags(write=False)
        C.setflags(write=False)
        object.__setattr__(self, "rotation", R)
        object.__setattr__(self, "position", C)

    def to_dict(self) -> dict:
        return {"rotation": self.rotation.tolist(), "position": self.position.tolist()}

    def world_to_device(self, points: np.ndarray) -> np.ndarray:
        """Map world points (n, 3) into the device frame (n, 3)."""
        # einsum, not BLAS: a (n, 3) · (3, 3) product wakes every BLAS thread for little work (6× the CPU of a
        # frame's points on a busy machine)
        return np.einsum("ij,jk->ik", np.asarray(points, dtype=np.float64) - self.position, self.rotation)


def validate_rotation(R: np.ndarray, *, file=None, key="rotation") -> np.ndarray:
    """Check that ``R`` is a proper rotation and return it re-orthonormalised.

    Raises
    ------
    PoseError
        If ``R`` is not 3×3 and finite, not orthonormal within
        ``ROTATION_TOLERANCE``, or a reflection (det < 0).
    """
    R = np.asarray(R, dtype=np.float64)
    if R.shape != (3, 3) or not np.all(np.isfinite(R)):
        raise PoseError("rotation must be a finite 3x3 matrix", file=file, key=key, expected="3 rows of 3 numbers")
    err = np.abs(R.T @ R - np.eye(3)).max()
    if err > ROTATION_TOLERANCE:
        raise PoseError(
            f"rotation is not orthonormal (|RᵀR − I| = {err:.3g})", file=file, key=key, expected="an orthonormal matrix"
        )
    if np.linalg.det(R) < 0:
        raise PoseError(
            "rotation is a reflection (det < 0)", file=file, key=key, expected="a proper rotation, det = +1"
        )
    U, _, Vt = np.linalg.svd(R)
    return U @ Vt


def pose_from_dict(data: dict, *, file=None) -> Pose:
    """Build a validated :class:`Pose` from ``{"rotation": …, "position": …}``."""
    if not isinstance(data, dict):
        raise PoseError("pose must be an object", file=file, expected='{"rotation": …, "position": …}')
    for key in ("rotation", "position"):
        if key not in data:
            raise PoseError(f"missing '{key}'", file=file, key=key, expected='{"rotation": 3x3, "position": [x, y, z]}')
    try:
        R = np.asarray(data["rotation"], dtype=np.float64)
        C = np.asarray(data["position"], dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise PoseError(f"not numeric: {exc}", file=file, key="rotation/position", expected="numbers") from None
    if C.shape != (3,) or not np.all(np.isfinite(C)):
        raise PoseError("position must be 3 finite numbers", file=file, key="position", expected="[x, y, z]")
    return Pose(validate_rotation(R, file=file), C)


def load_pose(path: str | Path) -> Pose:
    """Read a pose JSON file (contract: ``{"rotation": 3x3, "position": 3}``)."""
    data = read_json(path, PoseError, "a pose JSON file")
    return pose_from_dict(data, file=path)


def save_pose(pose: Pose, path: str | Path) -> None:
    Path(path).write_text(json.dumps(pose.to_dict(), indent=2) + "\n")


def look_at(position, target, up=(0.0, 0.0, 1.0)) -> Pose:
    """Pose of a device at ``position`` whose z axis points at ``target``.

    The device's y axis points down (OpenCV), i.e. as close to ``-up`` as the
    viewing direction allows.

    >>> pose = look_at((0.0, -2.0, 0.0), (0.0, 0.0, 0.0))
    >>> pose.rotation[:, 2].tolist(), pose.rotation[:, 1].tolist()
    ([0.0, 1.0, 0.0], [0.0, 0.0, -1.0])
    """
    C = np.asarray(position, dtype=np.float64)
    z = np.asarray(target, dtype=np.float64) - C
    z /= np.linalg.norm(z)
    up = np.asarray(up, dtype=np.float64)
    x = np.cross(z, up)
    if np.linalg.norm(x) < 1e-9:
        x = np.cross(z, [1.0, 0.0, 0.0] if abs(z[0]) < 0.9 else [0.0, 1.0, 0.0])
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    return Pose(np.column_stack([x, y, z]), C)


def target_to_projector(projector: Pose, target: Pose) -> Pose:
    """Eq. 1: transform from tracking target to projector (computed once).

    ``C_Tar→P = R_Tarᵀ (C_P − C_Tar)``, ``R_Tar→P = R_Tarᵀ R_P``.
    """
    R_T = target.rotation
    return Pose(R_T.T @ projector.rotation, R_T.T @ (projector.position - target.position))


def projector_from_target(target: Pose, offset: Pose) -> Pose:
    """Eq. 2: current projector pose from the tracked target pose.

    ``C_P' = C_Tar' + R_Tar' C_Tar→P``, ``R_P' = R_Tar' R_Tar→P``.
    """
    R_T = target.rotation
    return Pose(R_T @ offset.rotation, target.position + R_T @ offset.position)
