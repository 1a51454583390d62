"""What a uniformity session measures: spots on a lattice of pixels, at full white, red, green and blue.

The lattice reaches the image's edges (a spot's centre on the first and last
pixel row and column); the LUT's measurement pixel p is added, since the
falloff is relative to it. Each spot is lit at each of :data:`DRIVES`. The
spot's geometry comes from a wall: by default a plane at distance D facing
the projector (normal along its optical axis), so a pixel whose ray leaves
at angle θ to the axis meets it at distance D / cos θ with incidence cos θ.
A registered wall is a pose file whose z axis is the wall's normal (either
sign) and whose position is a point on it: each pixel's ray from the
projector's pose meets that plane (:func:`registered_wall_geometry`).
"""

from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np

from colorstation.errors import MeasurementError
from colorstation.geometry.camera import Intrinsics, pixel_rays
from colorstation.poses import Pose

DRIVES = {"white": (1.0, 1.0, 1.0), "red": (1.0, 0.0, 0.0), "green": (0.0, 1.0, 0.0), "blue": (0.0, 0.0, 1.0)}
"""Drive values 0…1 of each spot, in the order measured."""
MAX_LATTICE = 33
DEFAULT_DISTANCE = 2.0
"""Scene units from the lens to the default wall."""
MIN_COS_INCIDENCE = 0.25
"""Spots meeting the wall more obliquely (beyond ≈ 75.5°) are refused: the spot smears off its pixel."""


def parse_lattice(text: str) -> tuple[int, int]:
    """``"5x5"`` → (columns, rows); each 2…MAX_LATTICE."""
    match = re.fullmatch(r"\s*(\d+)\s*[xX×]\s*(\d+)\s*", text or "")
    if match is None or not all(2 <= int(n) <= MAX_LATTICE for n in match.groups()):
        raise MeasurementError(
            f"--lattice {text!r}", key="--lattice", expected=f"COLUMNSxROWS, each 2…{MAX_LATTICE}, e.g. 5x5"
        )
    return int(match[1]), int(match[2])


def lattice_pixels(intrinsics: Intrinsics, lattice: tuple[int, int], measurement_pixel=None) -> np.ndarray:
    """(n, 2) pixel centres (u, v): the lattice row by row, then p when it is not on it."""
    cols, rows = lattice
    us = np.linspace(0.0, intrinsics.width - 1.0, cols)
    vs = np.linspace(0.0, intrinsics.height - 1.0, rows)
    pixels = np.array([(u, v) for v in vs for u in us])
    if measurement_pixel is not None:
        p = np.asarray(measurement_pixel, dtype=np.float64)
        if np.min(np.linalg.norm(pixels - p, axis=1)) > 0.5:
            pixels = np.vstack([pixels, p])
    return pixels


def wall_geometry(intrinsics: Intrinsics, pixels: np.ndarray, distance: float) -> tuple[np.ndarray, np.ndarray]:
    """DISTANCE (n,) and COS_INCIDENCE (n,) of pixels on a plane at ``distance`` facing the projector."""
    if not distance > 0:
        raise MeasurementError(f"--distance {distance}", key="--distance", expected="a distance > 0 in scene units")
    _, directions = pixel_rays(intrinsics, Pose(np.eye(3), np.zeros(3)), np.asarray(pixels, dtype=np.float64))
    cos = directions[:, 2]  # the device frame's z is the optical axis, the wall's normal
    return distance / cos, cos


def registered_wall_geometry(
    intrinsics: Intrinsics, projector: Pose, wall: Pose, pixels: np.ndarray, *, file=None
) -> tuple[np.ndarray, np.ndarray]:
    """DISTANCE (n,) and COS_INCIDENCE (n,) of pixels (n, 2) on the plane of pose ``wall``.

    The plane passes through ``wall.position`` with normal n = the wall's z
    axis (``wall.rotation[:, 2]``); the ray of pixel (u, v) leaves
    ``projector.position`` along unit d (formats.md's pinhole convention) and
    meets it at t = n·(P_w − C_P) / (n·d) scene units, with incidence |n·d|.
    A pixel whose ray misses the plane (parallel, or the plane behind the
    lens) or meets it more obliquely than :data:`MIN_COS_INCIDENCE` is refused.
    """
    origins, d = pixel_rays(intrinsics, projector, np.asarray(pixels, dtype=np.float64))
    normal = wall.rotation[:, 2]
    along = d @ normal
    gap = float(normal @ (wall.position - projector.position))
    with np.errstate(divide="ignore", invalid="ignore"):
        t = gap / along
    cos = np.abs(along)
    for (u, v), ti, ci in zip(np.asarray(pixels), t, cos):
        if not (np.isfinite(ti) and ti > 0):
            raise MeasurementError(
                f"the ray of pixel ({u:g}, {v:g}) misses the wall (the plane is behind the lens or parallel to it)",
                file=file,
                key="--wall-pose",
                expected="a wall in front of the projector that every lattice pixel lights",
            )
        if ci < MIN_COS_INCIDENCE:
            raise MeasurementError(
                f"pixel ({u:g}, {v:g}) meets the wall at {np.degrees(np.arccos(ci)):.1f}° incidence",
                file=file,
                key="--wall-pose",
                expected=f"incidence under {np.degrees(np.arccos(MIN_COS_INCIDENCE)):.1f}° at every lattice pixel "
                "(turn the projector or the wall toward each other)",
            )
    return t, cos


@dataclass(frozen=True)
class Spot:
    """One reading of the plan: the pixel (u, v), the drive (3,) 0…1 and its name."""

    index: int
    pixel: tuple[float, float]
    rgb: tuple[float, float, float]
    drive: str


def spots(pixels: np.ndarray) -> list[Spot]:
    """Every pixel at every drive, pixel by pixel (the operator aims once per pixel)."""
    out = []
    for pixel in pixels:
        for name, rgb in DRIVES.items():
            out.append(Spot(len(out), (float(pixel[0]), float(pixel[1])), rgb, name))
    return out
