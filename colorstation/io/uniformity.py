"""The uniformity measurement of a projector (formats.md, "Uniformity measurement (CGATS)").

A CTI3 table, one row per spot: the spectral radiance of the spot that
projector pixel (PIXEL_U, PIXEL_V) lights on a flat diffuse surface, for the
drive RGB_* (percent), with the projector-to-spot DISTANCE and the cosine of
incidence there. :func:`load_uniformity` reads it onto the working shape;
:func:`write_uniformity` writes the contract's file (atomically).
"""

from __future__ import annotations

from dataclasses import dataclass
from datetime import datetime
from pathlib import Path

import numpy as np

from colorstation.colorimetry import spectral_to_XYZ
from colorstation.errors import MeasurementError
from colorstation.io.cgats import CGATSTable, read_cgats
from colorstation.io.cgats_spectra import spectral_fields, table_spectra
from colorstation.io.cgats_write import write_cgats
from colorstation.io.ti3_checks import RGB_FIELDS, XYZ_FIELDS
from colorstation.spectra import WAVELENGTHS, WORKING_SHAPE, resample

GEOMETRY_FIELDS = ("PIXEL_U", "PIXEL_V", "DISTANCE", "COS_INCIDENCE")
DESCRIPTOR = "uniformity"


@dataclass(frozen=True, eq=False)
class UniformityMeasurement:
    """The spots of a uniformity file.

    pixel : (n, 2) float64 projector pixel (u, v), OpenCV convention
    distance : (n,) float64 projector-to-spot distance, scene units
    cos_incidence : (n,) float64 cosine of incidence at the spot, (0, 1]
    rgb : (n, 3) float64 drive values 0…1
    radiance : (n, n_λ) float64 spectral radiance, W sr⁻¹ m⁻² nm⁻¹, working shape
    source : the file read
    """

    pixel: np.ndarray
    distance: np.ndarray
    cos_incidence: np.ndarray
    rgb: np.ndarray
    radiance: np.ndarray
    source: str = ""

    def __len__(self) -> int:
        return len(self.rgb)


def _table(tables: list[CGATSTable], source: str) -> CGATSTable:
    for table in tables:
        if all(table.has(f) for f in GEOMETRY_FIELDS + RGB_FIELDS) and spectral_fields(table):
            return table
    raise MeasurementError(
        "no table with the uniformity fields",
        file=source,
        key="BEGIN_DATA_FORMAT",
        expected=f"a table with {' '.join(GEOMETRY_FIELDS + RGB_FIELDS)} and SPEC_nnn fields",
    )


def _check(table: CGATSTable, values: np.ndarray, names, valid, expected: str) -> None:
    bad = np.argwhere(~valid(values))
    if bad.size:
        r, c = bad[0]
        raise MeasurementError(
            f"{names[c]} is {values[r, c]!r}",
            file=table.source,
            key=f"{table.where(r)}, field {names[c]}",
            expected=expected,
        )


def load_uniformity(path: str | Path) -> UniformityMeasurement:
    """Read a uniformity file.

    Raises
    ------
    MeasurementError
        (or CGATSError) naming the file, line and field: a missing field, no
        rows, a pixel or drive that is not finite, drive values outside
        0…100 %, a distance ≤ 0, a cosine outside (0, 1], spectra that are
        not finite or clearly negative.
    """
    source = str(path)
    table = _table(read_cgats(path), source)
    if not table.rows:
        raise MeasurementError("the uniformity table has no rows", file=source, key="BEGIN_DATA", expected="spots")
    geo = table.columns(GEOMETRY_FIELDS)
    _check(table, geo[:, :2], GEOMETRY_FIELDS[:2], np.isfinite, "a finite pixel coordinate")
    _check(table, geo[:, 2:3], GEOMETRY_FIELDS[2:3], lambda d: np.isfinite(d) & (d > 0), "a distance > 0")
    _check(
        table, geo[:, 3:4], GEOMETRY_FIELDS[3:4], lambda c: np.isfinite(c) & (c > 0) & (c <= 1), "a cosine in (0, 1]"
    )
    pct = table.columns(RGB_FIELDS)
    _check(table, pct, RGB_FIELDS, lambda p: np.isfinite(p) & (p >= 0) & (p <= 100), "drive percent 0…100")
    names, wavelength, values = table_spectra(table)
    peak = np.nanmax(np.abs(values)) if np.isfinite(values).any() else 0.0
    # a radiometer's dark noise may leave a little below zero; more is a broken file
    _check(table, values, names, lambda v: np.isfinite(v) & (v >= -0.01 * peak), "finite radiance ≥ 0")
    radiance = resample(wavelength, values, WORKING_SHAPE, source=source)
    return UniformityMeasurement(geo[:, :2], geo[:, 2], geo[:, 3], pct / 100.0, np.maximum(radiance, 0.0), source)


def write_uniformity(
    path: str | Path,
    pixel,
    distance,
    cos_incidence,
    rgb,
    radiance,
    keywords: dict[str, str] | None = None,
) -> None:
    """Write a uniformity file per contract (shapes as :class:`UniformityMeasurement`, rgb 0…1)."""
    pixel = np.asarray(pixel, dtype=np.float64).reshape(-1, 2)
    n = len(pixel)
    distance = np.broadcast_to(np.asarray(distance, dtype=np.float64), (n,))
    cos_incidence = np.broadcast_to(np.asarray(cos_incidence, dtype=np.float64), (n,))
    rgb = np.asarray(rgb, dtype=np.float64).reshape(n, 3)
    radiance = np.asarray(radiance, dtype=np.float64).reshape(n, WAVELENGTHS.size)
    XYZ = spectral_to_XYZ(radiance)
    header = {
        "DESCRIPTOR": DESCRIPTOR,
        "ORIGINATOR": "colorstation",
        "CREATED": datetime.now().isoformat(timespec="seconds"),
        **{k.upper(): str(v) for k, v in (keywords or {}).items()},
        "SPECTRAL_BANDS": str(WAVELENGTHS.size),
        "SPECTRAL_START_NM": f"{WAVELENGTHS[0]:.6f}",
        "SPECTRAL_END_NM": f"{WAVELENGTHS[-1]:.6f}",
        "SPECTRAL_UNITS": "W/(sr m^2 nm)",
    }
    fields = ["SAMPLE_ID", *GEOMETRY_FIELDS, *RGB_FIELDS, *XYZ_FIELDS, *(f"SPEC_{round(w)}" for w in WAVELENGTHS)]
    rows = []
    for i in range(n):
        rows.append(
            [
                str(i + 1),
                *(f"{x:.4f}" for x in pixel[i]),
                f"{distance[i]:.8g}",
                f"{cos_incidence[i]:.8g}",
                *(np.format_float_positional(100.0 * x, unique=True, min_digits=4) for x in rgb[i]),
                *(f"{x:.8g}" for x in XYZ[i]),
                *(f"{x:.8g}" for x in radiance[i]),
            ]
        )
    write_cgats(path, [CGATSTable("CTI3", header, fields, rows)])
