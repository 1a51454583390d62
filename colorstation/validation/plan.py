"""Where to measure: validation points on the object, and the plan file.

A validation point is one projector pixel whose light lands on the
compensable surface. :func:`choose_points` spreads N of them over every
(material, gamut class) region of the solved frame by stratified sampling:
the region's pixels, shrunk by ``margin`` pixels away from the image edge,
material borders, the silhouette and depth steps (so the instrument's spot
sees one surface and one target colour), are split into strata of equal
pixel count by recursive median cuts, and one pixel is drawn from each
stratum with a seeded generator. :func:`points_at_pixels` takes the
engineer's own pixels instead.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
from scipy import ndimage

from colorstation.errors import ColorstationError
from colorstation.solve.frame import MASK_FALLBACK, MASK_IN_GAMUT, MASK_OFF, MASK_OVERLAP, ProjectorFrame
from colorstation.solve.pixels import PixelGeometry

GAMUT_CLASSES = {MASK_IN_GAMUT: "in_gamut", MASK_FALLBACK: "out_of_gamut", MASK_OVERLAP: "overlap"}
DEPTH_STEP = 0.02  # relative distance jump between neighbours that counts as a surface edge
SEED = 20261213


class ValidationError(ColorstationError):
    """A validation's input or session is not usable (names the field)."""


@dataclass(frozen=True)
class ValidationPoint:
    """One measured spot.

    Attributes
    ----------
    index : int, 1-based number in the report
    pixel : (u, v) int projector pixel
    point : (3,) float hit point, world, scene units
    material : str
    gamut : "in_gamut" | "out_of_gamut" | "overlap"
    rgb : (3,) float drive values 0…1 of the solved frame at the pixel
    nominal_Lab : (3,) float desired CIE L*a*b* (after eq. 6)
    predicted_Lab : (3,) float the engine's prediction (the fallback's for out-of-gamut points)
    distance : float, scene units; cos_incidence : float; normal : (3,) unit, facing the projector
    """

    index: int
    pixel: tuple[int, int]
    point: tuple[float, float, float]
    material: str
    gamut: str
    rgb: tuple[float, float, float]
    nominal_Lab: tuple[float, float, float]
    predicted_Lab: tuple[float, float, float]
    distance: float
    cos_incidence: float
    normal: tuple[float, float, float]

    def to_json(self) -> dict:
        return {k: list(v) if isinstance(v, tuple) else v for k, v in asdict(self).items()}


def default_margin(width: int, height: int) -> int:
    """Border kept clear around a point, pixels: 1.5 % of the short side.

    At the demo's throw (1650 px focal length, 1.5 m) that is about 15 mm on
    the object, the radius of a 1° spectroradiometer spot.
    """
    return max(2, int(round(0.015 * min(width, height))))


def _surface_edges(geometry: PixelGeometry) -> np.ndarray:
    """(h, w) bool: pixels next to a depth step (self-occlusion, creases seen edge-on)."""
    h, w = geometry.height, geometry.width
    depth = np.full(h * w, np.nan)
    depth[geometry.index] = geometry.distance
    depth = depth.reshape(h, w)
    edges = np.zeros((h, w), dtype=bool)
    for axis in (0, 1):
        step = np.abs(np.diff(depth, axis=axis)) > DEPTH_STEP * np.fmin(
            np.delete(depth, 0, axis=axis), np.delete(depth, -1, axis=axis)
        )
        if axis == 0:
            edges[1:] |= step
            edges[:-1] |= step
        else:
            edges[:, 1:] |= step
            edges[:, :-1] |= step
    return edges


def _strata(uv: np.ndarray, n: int) -> list[np.ndarray]:
    """Split points ``uv`` (m, 2) into ``n`` groups of near-equal count by recursive median cuts."""
    if n == 1:
        return [uv]
    axis = int(np.ptp(uv[:, 1]) > np.ptp(uv[:, 0]))
    order = np.argsort(uv[:, axis], kind="stable")
    n_low = n // 2
    cut = int(round(len(uv) * n_low / n))
    return _strata(uv[order[:cut]], n_low) + _strata(uv[order[cut:]], n - n_low)


def _allocate(sizes: list[int], n: int) -> list[int]:
    """Points per region: one for each of the largest regions while ``n`` allows, the rest by area.

    Each further point goes to the region furthest below its area share
    (never more points than a region has pixels).
    """
    sizes = np.asarray(sizes, dtype=np.float64)
    share = sizes / sizes.sum() * n
    counts = np.zeros(len(sizes), dtype=int)
    counts[np.argsort(-sizes, kind="stable")[:n]] = 1
    for _ in range(n - int(counts.sum())):
        room = np.where(counts < sizes, share - counts, -np.inf)
        counts[int(np.argmax(room))] += 1
    return counts.tolist()


def choose_points(
    frame: ProjectorFrame,
    geometry: PixelGeometry,
    material_names,
    n: int,
    *,
    seed: int = SEED,
    margin: int | None = None,
) -> list[ValidationPoint]:
    """``n`` stratified, seeded points over the compensable surface of every material.

    Parameters
    ----------
    frame : the solved frame (its mask gives the gamut class of each region)
    geometry : the pixel geometry it was solved on (full resolution)
    material_names : Scene.material_names
    n : int ≥ 1
    seed : random seed (same inputs and seed: the same points)
    margin : pixels kept clear of edges and borders (default :func:`default_margin`)
    """
    if not isinstance(n, (int, np.integer)) or n < 1:
        raise ValidationError(f"{n!r} validation points", key="--points", expected="an integer N ≥ 1")
    h, w = geometry.height, geometry.width
    margin = default_margin(w, h) if margin is None else margin
    region = np.full(h * w, -1, dtype=np.int64)
    n_classes = max(GAMUT_CLASSES) + 1
    region[geometry.index] = geometry.material * n_classes + frame.mask.reshape(-1)[geometry.index]
    region = region.reshape(h, w)
    edges = _surface_edges(geometry)
    regions, eligible = [], []
    for label in np.unique(region[region >= 0]):
        inside = (region == label) & ~edges
        # distance to the nearest pixel outside the region or beyond the image edge
        clear = ndimage.distance_transform_edt(np.pad(inside, 1))[1:-1, 1:-1]
        v, u = np.nonzero(clear > margin)
        if u.size and int(label % n_classes) != MASK_OFF:
            regions.append(int(label))
            eligible.append(np.stack([u, v], axis=1))
    total = sum(len(e) for e in eligible)
    if total < n:
        raise ValidationError(
            f"only {total} pixels lie {margin} px inside the object's compensable regions",
            key="--points",
            expected=f"fewer points than {n}, or --pixels",
        )
    rng = np.random.default_rng(seed)
    chosen = []
    for uv, count in zip(eligible, _allocate([len(e) for e in eligible], n)):
        for stratum in _strata(uv, count) if count else []:
            chosen.append(tuple(int(x) for x in stratum[rng.integers(len(stratum))]))
    chosen.sort(key=lambda p: (p[1], p[0]))
    return points_at_pixels(frame, geometry, material_names, chosen)


def parse_pixels(text: str) -> list[tuple[int, int]]:
    """``"700,525;310,400"`` → [(700, 525), (310, 400)] (integer pixel coordinates)."""
    pixels = []
    for item in filter(str.strip, text.split(";")):
        try:
            u, v = (int(x) for x in item.split(","))
        except ValueError:
            raise ValidationError(
                f"{item.strip()!r} is not a pixel",
                key="--pixels",
                expected="u,v;u,v… in integer pixels, e.g. 700,525;310,400",
            ) from None
        pixels.append((u, v))
    if not pixels:
        raise ValidationError("no pixels given", key="--pixels", expected="u,v;u,v…")
    return pixels


def points_at_pixels(frame: ProjectorFrame, geometry: PixelGeometry, material_names, pixels) -> list[ValidationPoint]:
    """Validation points at the given pixels (each must light the compensable surface)."""
    h, w = geometry.height, geometry.width
    row_of = np.full(h * w, -1, dtype=np.int64)
    row_of[geometry.index] = np.arange(geometry.index.size)
    rgb = frame.rgb.reshape(-1, 3)
    mask = frame.mask.reshape(-1)
    points = []
    for number, (u, v) in enumerate(pixels, start=1):
        if not (0 <= u < w and 0 <= v < h):
            raise ValidationError(
                f"pixel ({u}, {v}) is outside the {w}×{h} image",
                key="--pixels",
                expected=f"0 ≤ u < {w} and 0 ≤ v < {h}",
            )
        flat = v * w + u
        row = row_of[flat]
        if row < 0 or mask[flat] == MASK_OFF:
            raise ValidationError(
                f"pixel ({u}, {v}) does not light the object's compensable surface",
                key="--pixels",
                expected="a pixel on the object (mask class 1, 2 or 3)",
            )
        points.append(
            ValidationPoint(
                number,
                (int(u), int(v)),
                tuple(float(x) for x in geometry.point[row]),
                str(material_names[geometry.material[row]]),
                GAMUT_CLASSES[int(mask[flat])],
                tuple(float(x) for x in rgb[flat]),
                tuple(float(x) for x in frame.desired_Lab.reshape(-1, 3)[flat]),
                tuple(float(x) for x in frame.achieved_Lab.reshape(-1, 3)[flat]),
                float(geometry.distance[row]),
                float(geometry.cos_incidence[row]),
                tuple(float(x) for x in geometry.normal[row]),
            )
        )
    return points


def write_plan(path: str | Path, points: list[ValidationPoint], context: dict) -> Path:
    """Write the aiming plan (JSON): ``context`` plus, per point, everything in :class:`ValidationPoint`."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps({**context, "points": [p.to_json() for p in points]}, indent=1) + "\n")
    return path
