"""Least-squares fit of projector poses (and a shared lens) to cross-hair placements.

The model is OpenCV's pinhole with ``(k1, k2, p1, p2, k3)`` distortion
(colorstation.geometry.camera). Parameters: the nine lens values
``fx, fy, cx, cy, k1, k2, p1, p2, k3`` (any subset free, the rest held at the
first guess) shared by every points file, and one pose (Rodrigues ``rvec``,
``tvec``: device-from-world) per file. Initial poses come from OpenCV's
``solvePnP`` (SQPnP) with the first-guess lens; the joint fit is a
Levenberg–Marquardt ``scipy.optimize.least_squares`` on OpenCV's
``projectPoints`` residuals and its analytic Jacobian, which also gives the
hat matrix used to judge each point (colorstation.register.robust).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from scipy.optimize import least_squares

from colorstation.errors import RegistrationError, SceneError
from colorstation.geometry.camera import Intrinsics
from colorstation.poses import Pose

LENS_TERMS = ("fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2", "k3")
# Fewest placements per file for a pose: 6 unknowns need 3 points, but one
# misplaced point among 5 could not be told from the others.
MIN_POINTS_PER_FILE = 6


@dataclass(frozen=True)
class PointSet:
    """The placements of one points file (one projector pose).

    Attributes
    ----------
    label : str
        The file's stem (names ``<label>.pose.json``).
    names : tuple of str
        Fiducial names, (n,).
    uv : (n, 2) float64
        Placed cross-hair pixel coordinates.
    xyz : (n, 3) float64
        Fiducial positions in scene units.
    source : str
        The file the placements came from ("" when built in memory).
    """

    label: str
    names: tuple
    uv: np.ndarray
    xyz: np.ndarray
    source: str = ""


@dataclass(frozen=True)
class Fit:
    """One least-squares solution.

    Attributes
    ----------
    intrinsics : Intrinsics
        The lens (the first guess where a term was held).
    poses : list of Pose
        World-from-projector pose per point set.
    residuals : list of (n_i, 2) float64
        Placed minus predicted pixel, every point (used or not).
    jacobians : list of (n_i, 2, P) float64
        d(predicted pixel)/d(free parameters), P = 6·files + free lens terms.
    free : tuple of str
        The lens terms that were fitted.
    """

    intrinsics: Intrinsics
    poses: list
    residuals: list
    jacobians: list
    free: tuple


def lens_vector(intr: Intrinsics) -> np.ndarray:
    """(9,) ``fx, fy, cx, cy, k1, k2, p1, p2, k3`` of an Intrinsics."""
    return np.array([intr.fx, intr.fy, intr.cx, intr.cy, *intr.distortion], dtype=np.float64)


def lens_from_vector(guess: Intrinsics, lens: np.ndarray) -> Intrinsics:
    return Intrinsics(guess.width, guess.height, *lens[:4], tuple(lens[4:]))


def pose_from_rt(rvec, tvec) -> Pose:
    """World-from-device Pose from OpenCV's device-from-world ``rvec, tvec``."""
    R_cv, _ = cv2.Rodrigues(np.asarray(rvec, dtype=np.float64))
    return Pose(R_cv.T, -R_cv.T @ np.asarray(tvec, dtype=np.float64).ravel())


def rt_from_pose(pose: Pose) -> np.ndarray:
    """(6,) ``rvec, tvec`` of a world-from-device Pose."""
    R_cv = pose.rotation.T
    rvec, _ = cv2.Rodrigues(R_cv)
    return np.concatenate([rvec.ravel(), -R_cv @ pose.position])


def project(lens: np.ndarray, rt: np.ndarray, xyz: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Pixel coordinates (n, 2) of world points (n, 3) and the Jacobian (n, 2, 15).

    Jacobian columns: rvec (3), tvec (3), then the nine ``LENS_TERMS``.
    """
    K = np.array([[lens[0], 0.0, lens[2]], [0.0, lens[1], lens[3]], [0.0, 0.0, 1.0]])
    uv, jac = cv2.projectPoints(xyz.reshape(-1, 1, 3), rt[:3], rt[3:], K, lens[4:])
    return uv.reshape(-1, 2), jac.reshape(-1, 2, 15)


def initial_pose(point_set: PointSet, guess: Intrinsics, used: np.ndarray) -> np.ndarray:
    """(6,) ``rvec, tvec`` from OpenCV's SQPnP on the used points with the guessed lens."""
    if used.sum() < MIN_POINTS_PER_FILE:
        raise RegistrationError(
            f"only {int(used.sum())} usable points",
            file=point_set.source or point_set.label,
            expected=f"at least {MIN_POINTS_PER_FILE} fiducials per points file",
        )
    ok, rvec, tvec = cv2.solvePnP(
        point_set.xyz[used], point_set.uv[used], guess.K, np.array(guess.distortion), flags=cv2.SOLVEPNP_SQPNP
    )
    if not ok:
        raise RegistrationError(
            "no projector pose fits these points",
            file=point_set.source or point_set.label,
            expected="fiducials that are not all on one line",
        )
    return np.concatenate([rvec.ravel(), tvec.ravel()])


def fit(
    sets: list[PointSet],
    guess: Intrinsics,
    free: tuple = (),
    used: list | None = None,
    start: Fit | None = None,
) -> Fit:
    """Fit one pose per point set and the ``free`` lens terms to the used points.

    Parameters
    ----------
    sets : list of PointSet
    guess : Intrinsics
        First guess of the lens; terms not in ``free`` keep its values.
    free : tuple of str
        Subset of ``LENS_TERMS`` to fit (empty: poses only).
    used : list of (n_i,) bool, optional
        Which points enter the fit (default all).
    start : Fit, optional
        A previous solution to start from (poses and lens).
    """
    used = [np.ones(len(s.names), bool) for s in sets] if used is None else [np.asarray(u, bool) for u in used]
    free_idx = np.array([LENS_TERMS.index(t) for t in free], dtype=np.int64)
    base = lens_vector(guess if start is None else start.intrinsics)
    if start is None:
        rts = [initial_pose(s, guess, u) for s, u in zip(sets, used, strict=True)]
    else:
        rts = [rt_from_pose(p) for p in start.poses]
    x0 = np.concatenate([*rts, base[free_idx]])
    n_pose = 6 * len(sets)
    xyz_used = [s.xyz[u] for s, u in zip(sets, used, strict=True)]
    uv_used = [s.uv[u] for s, u in zip(sets, used, strict=True)]

    def unpack(x):
        lens = base.copy()
        lens[free_idx] = x[n_pose:]
        return lens, [x[6 * i : 6 * i + 6] for i in range(len(sets))]

    def jac_rows(lens, rt, i, xyz):
        uv, j = project(lens, rt, xyz)
        J = np.zeros((len(xyz), 2, x0.size))
        J[:, :, 6 * i : 6 * i + 6] = j[:, :, :6]
        J[:, :, n_pose:] = j[:, :, 6 + free_idx]
        return uv, J

    def residual(x):
        lens, rts_ = unpack(x)
        return np.concatenate(
            [(project(lens, rt, xyz)[0] - uv).ravel() for rt, xyz, uv in zip(rts_, xyz_used, uv_used, strict=True)]
        )

    def jacobian(x):
        lens, rts_ = unpack(x)
        return np.concatenate(
            [jac_rows(lens, rt, i, xyz)[1].reshape(-1, x0.size) for i, (rt, xyz) in enumerate(zip(rts_, xyz_used))]
        )

    if sum(int(u.sum()) for u in used) * 2 < x0.size:
        raise RegistrationError(
            f"{x0.size} unknowns but only {sum(int(u.sum()) for u in used)} usable points",
            expected="more fiducials, or fewer lens terms to solve",
        )
    sol = least_squares(residual, x0, jac=jacobian, method="lm", x_scale="jac", xtol=1e-12, ftol=1e-12)
    lens, rts_ = unpack(sol.x)
    try:
        intrinsics = lens_from_vector(guess, lens)
    except SceneError as exc:
        raise RegistrationError(f"the lens fit diverged: {exc}", expected="fiducials spread over the image") from None
    residuals, jacobians = [], []
    for i, (s, rt) in enumerate(zip(sets, rts_, strict=True)):
        uv, J = jac_rows(lens, rt, i, s.xyz)
        residuals.append(s.uv - uv)
        jacobians.append(J)
    return Fit(intrinsics, [pose_from_rt(rt[:3], rt[3:]) for rt in rts_], residuals, jacobians, tuple(free))
