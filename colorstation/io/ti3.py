"""The projector's spectral 3D LUT, measured at one pixel (formats.md, "Spectral LUT measurement").

A .ti3 file lists, for a rectilinear grid of drive values (percent, any
order, any non-uniform spacing), the spectral radiance at the measurement
pixel p. :func:`load_lut` turns it into a :class:`SpectralLUT` on the grid:
repeats averaged with their spread, spectra resampled to the working shape,
file XYZ checked against the spectra. :func:`write_lut` writes the contract's
file so that ``load_lut`` reads it back to float precision. The checks of
the table are :mod:`colorstation.io.ti3_checks`; the LUT itself is
:class:`colorstation.io.spectral_lut.SpectralLUT`.
"""

from __future__ import annotations

from datetime import datetime
from pathlib import Path

import numpy as np

from colorstation.cache.store import cached_file
from colorstation.colorimetry import DEFAULT_OBSERVER, cmfs, spectral_to_XYZ
from colorstation.errors import MeasurementError
from colorstation.io.cgats import CGATSTable, read_cgats
from colorstation.io.cgats_spectra import table_spectra
from colorstation.io.cgats_write import write_cgats
from colorstation.io.spectral_lut import SpectralLUT
from colorstation.io.ti3_checks import (
    RGB_FIELDS,
    XYZ_FIELDS,
    absolute_scale,
    check_spectra,
    lut_table,
    measurement_pixel,
    node_text,
    refuse_flagged,
    repeat_warning,
    xyz_check,
)
from colorstation.spectra import WAVELENGTHS, WORKING_SHAPE, resample

GRID_DECIMALS = 6  # drive percent rounded to 1e-6 % to merge float noise of other writers
# Keywords write_lut sets itself: the data it writes are absolute, on the working shape.
_WRITTEN = frozenset(
    {
        "DEVICE_CLASS",
        "COLOR_REP",
        "SPECTRAL_BANDS",
        "SPECTRAL_START_NM",
        "SPECTRAL_END_NM",
        "SPECTRAL_NORM",
        "SPECTRAL_UNITS",
        "NORMALIZED_TO_Y_100",
    }
)


def _readonly(a: np.ndarray | None) -> np.ndarray | None:
    if a is not None:
        a.setflags(write=False)
    return a


def _grid_rows(pct: np.ndarray) -> np.ndarray:
    """Which rows (n_sets,) bool belong to the grid; the others are extra readings.

    A grid value of a channel is met in every colour of its plane of the grid;
    a value met in fewer than half as many colours as the most frequent one is an
    extra reading's (an extra ramp step, a mixed colour). A grid with missing
    nodes keeps its values (and is reported missing, not taken for extras).
    """
    distinct, row_of = np.unique(np.round(pct, GRID_DECIMALS), axis=0, return_inverse=True)
    grid = np.ones(len(distinct), dtype=bool)
    for c in range(3):  # distinct colours, not rows: repeats of some nodes must not outweigh the others
        _, inverse, counts = np.unique(distinct[:, c], return_inverse=True, return_counts=True)
        grid &= counts[inverse] * 2 >= counts.max()
    return grid[row_of.ravel()]


def _grid(pct: np.ndarray, table: CGATSTable) -> tuple[tuple[np.ndarray, ...], np.ndarray, np.ndarray]:
    """Grid nodes (percent) per channel, flat node index of each grid row, readings per node (N_r, N_g, N_b)."""
    source = table.source
    bad = ~np.isfinite(pct) | (pct < -(10.0**-GRID_DECIMALS)) | (pct > 100 + 10.0**-GRID_DECIMALS)
    refuse_flagged(table, pct, bad, RGB_FIELDS, "drive value {:g} outside 0…100", "percent 0…100")
    pct = pct[_grid_rows(pct)]
    nodes, index = [], np.empty(pct.shape, dtype=np.int64)
    for c, name in enumerate(RGB_FIELDS):
        keys, index[:, c] = np.unique(np.round(pct[:, c], GRID_DECIMALS), return_inverse=True)
        listed = ", ".join(f"{k:g}" for k in keys)
        if keys.size < 2:
            raise MeasurementError(
                f"{name} takes only the value {listed} %",
                file=source,
                key=name,
                expected="at least 2 grid nodes per channel, including 0 and 100 %",
            )
        if keys[0] != 0 or keys[-1] != 100:
            end = "0" if keys[0] != 0 else "100"
            raise MeasurementError(
                f"the {name} grid ({listed} %) has no {end} % node",
                file=source,
                key=name,
                expected="a grid from 0 to 100 %",
            )
        node = np.bincount(index[:, c], weights=pct[:, c]) / np.bincount(index[:, c])
        node[0], node[-1] = 0.0, 100.0  # the ends are exact by definition; drop the rounding noise
        nodes.append(node)
    shape = tuple(n.size for n in nodes)
    counts = np.bincount(np.ravel_multi_index(index.T, shape), minlength=int(np.prod(shape)))
    missing = np.flatnonzero(counts == 0)
    if missing.size:
        first = [node_text([nodes[c][i] for c, i in enumerate(np.unravel_index(m, shape))]) for m in missing[:5]]
        raise MeasurementError(
            f"{missing.size} of the {counts.size} grid nodes "
            f"({' × '.join(map(str, shape))}) are not measured: {'; '.join(first)}"
            + (" …" if missing.size > 5 else ""),
            file=source,
            key="RGB_R RGB_G RGB_B",
            expected="every node of the full R × G × B product",
        )
    return tuple(nodes), np.ravel_multi_index(index.T, shape), counts.reshape(shape)


def _node_mean(index: np.ndarray, rows: np.ndarray, counts: np.ndarray) -> np.ndarray:
    sums = np.zeros((counts.size, rows.shape[1]))
    np.add.at(sums, index, rows)
    return sums / counts.reshape(-1, 1)


def _spread(index: np.ndarray, y: np.ndarray, counts: np.ndarray) -> np.ndarray:
    """Relative sample std of ``y`` (n_sets,) per node; 0 where measured once."""
    n = counts.ravel()
    mean = np.bincount(index, y, minlength=n.size) / n
    ss = np.bincount(index, (y - mean[index]) ** 2, minlength=n.size)
    std = np.sqrt(ss / np.maximum(n - 1, 1))
    spread = np.divide(std, np.abs(mean), out=np.where(std > 0, np.inf, 0.0), where=mean != 0)
    return spread.reshape(counts.shape)


def load_lut(path: str | Path, observer: str = DEFAULT_OBSERVER) -> SpectralLUT:
    """Read a spectral LUT measurement (.ti3) onto its grid.

    Raises
    ------
    MeasurementError
        (or its CGATSError subclass) naming the file, row and field: no
        RGB or spectral fields, drive values outside 0…100 %, fewer than 2
        nodes or no 0 / 100 % node in a channel, nodes missing from the full
        product (listed), NaN/inf or clearly negative spectra, a malformed
        ``MEASUREMENT_PIXEL``.
    """
    cmfs(observer)  # reject an unknown observer before any work
    # parsing is a second or more for a big LUT; the result is kept in the user cache, keyed by the file's bytes
    return cached_file(
        "lut", path, lambda: _read_lut(path, observer), cls=SpectralLUT, code=_CODE, inputs={"observer": observer}
    )


_CODE = (
    __name__,
    "colorstation.io.spectral_lut",
    "colorstation.io.ti3_checks",
    "colorstation.io.cgats",
    "colorstation.io.cgats_spectra",
    "colorstation.spectra",
    "colorstation.colorimetry",
)
"""Modules whose source defines a parsed LUT (the cache's code version)."""


def _read_lut(path: str | Path, observer: str) -> SpectralLUT:
    source = str(path)
    table = lut_table(read_cgats(path), source)
    pct = table.columns(RGB_FIELDS)
    pct_nodes, index, counts = _grid(pct, table)
    names, wavelength, values = table_spectra(table)
    xyz_scale, spec_scale = absolute_scale(table)
    check_spectra(values, names, table)
    rows = resample(wavelength, values * spec_scale, WORKING_SHAPE, source=source)
    on_grid = _grid_rows(pct)
    extra_rgb, extra_radiance = pct[~on_grid] / 100.0, rows[~on_grid]
    rows = rows[on_grid]
    radiance = _node_mean(index, rows, counts)
    shape = counts.shape
    warnings = []
    XYZ_file = agreement = None
    if any(table.has(f) for f in XYZ_FIELDS):
        XYZ_rows = table.columns(XYZ_FIELDS)
        refuse_flagged(
            table,
            XYZ_rows,
            ~np.isfinite(XYZ_rows),
            XYZ_FIELDS,
            "XYZ value {} is not a finite number",
            "finite XYZ in cd/m²",
        )
        XYZ_rows = XYZ_rows[on_grid] * xyz_scale
        XYZ_file = _node_mean(index, XYZ_rows, counts).reshape(*shape, 3)
        y = XYZ_rows[:, 1]
    else:
        y = rows.sum(axis=1) * WORKING_SHAPE.interval
    radiance = radiance.reshape(*shape, WAVELENGTHS.size)
    spread = _spread(index, y, counts)
    if np.any(counts > 1):
        warnings.append(
            repeat_warning(counts, spread, pct_nodes, "Y" if XYZ_file is not None else "the spectral integral")
        )
    if XYZ_file is not None:
        agreement, message = xyz_check(XYZ_file, spectral_to_XYZ(radiance, observer), pct_nodes)
        if message:
            warnings.append(message)
    if len(extra_rgb):
        warnings.append(
            f"{len(extra_rgb)} readings off the {' × '.join(map(str, shape))} grid: used by the LUT model "
            "(lut_model), not by the grid itself"
        )
    return SpectralLUT(
        nodes=tuple(_readonly(n / 100.0) for n in pct_nodes),
        radiance=_readonly(radiance),
        XYZ_file=_readonly(XYZ_file),
        repeats=_readonly(counts),
        spread=_readonly(spread),
        measurement_pixel=measurement_pixel(table),
        keywords=dict(table.keywords),
        source=source,
        warnings=tuple(warnings),
        observer=observer,
        xyz_agreement=agreement,
        extra_rgb=_readonly(np.clip(extra_rgb, 0.0, 1.0)),
        extra_radiance=_readonly(extra_radiance),
    )


def lut_to_rows(lut: SpectralLUT) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """The LUT's nodes as rows for :func:`write_lut`: rgb (n, 3) 0…1, radiance (n, n_λ), XYZ_file (n, 3) | None.

    Rows run over the grid in C order (R slowest); repeats are already averaged.
    """
    grid = np.meshgrid(*lut.nodes, indexing="ij")
    rgb = np.stack([g.ravel() for g in grid], axis=1)
    XYZ = None if lut.XYZ_file is None else lut.XYZ_file.reshape(-1, 3)
    return rgb, lut.radiance.reshape(-1, lut.radiance.shape[-1]), XYZ


def _percent(x: float) -> str:
    """Shortest text that reads back as the same float, at least 4 decimals (Argyll style)."""
    return np.format_float_positional(x, unique=True, min_digits=4)


def write_lut(path: str | Path, rgb, radiance, XYZ=None, keywords: dict[str, str] | None = None) -> None:
    """Write a spectral LUT measurement in the contract's .ti3 layout (atomically).

    Parameters
    ----------
    rgb : (n, 3) float, drive values 0…1 (rows in any order, repeats allowed)
    radiance : (n, n_λ) float, W sr⁻¹ m⁻² nm⁻¹ on ``WORKING_SHAPE``
    XYZ : (n, 3) float cd/m², or None to write spectra only
    keywords : dict[str, str], optional
        Extra header keywords (``MEASUREMENT_PIXEL "u v"``, ``INSTRUMENT``, …);
        may replace DESCRIPTOR, ORIGINATOR and CREATED. The layout keywords
        (spectral bands and units, colour representation) are always
        written by this function.
    """
    rgb = np.asarray(rgb, dtype=np.float64)
    radiance = np.asarray(radiance, dtype=np.float64)
    n = rgb.shape[0] if rgb.ndim == 2 else -1
    checks = [
        ("rgb", rgb, 3, "drive values 0…1"),
        ("radiance", radiance, WAVELENGTHS.size, f"one spectrum per row on {WAVELENGTHS.size} bands, 380–780 nm"),
    ]
    if XYZ is not None:
        XYZ = np.asarray(XYZ, dtype=np.float64)
        checks.append(("XYZ", XYZ, 3, "XYZ in cd/m² per row"))
    for name, a, width, what in checks:
        if a.shape != (n, width):
            raise MeasurementError(
                f"{name} has shape {a.shape}",
                file=path,
                key=name,
                expected=f"shape (n, {width}) with n = len(rgb): {what}",
            )
        if not np.all(np.isfinite(a)):
            raise MeasurementError(f"{name} holds NaN or inf", file=path, key=name, expected=f"finite {what}")
    if np.any((rgb < 0) | (rgb > 1)):
        raise MeasurementError("drive values outside 0…1", file=path, key="rgb", expected="drive values 0…1")
    given = {k.upper(): str(v) for k, v in (keywords or {}).items() if k.upper() not in _WRITTEN}
    header = {
        "DESCRIPTOR": "colorstation spectral LUT measurement",
        "ORIGINATOR": "colorstation",
        "CREATED": datetime.now().isoformat(timespec="seconds"),
    }
    header.update({k: given.pop(k) for k in list(header) if k in given})
    header.update(
        {
            "DEVICE_CLASS": "DISPLAY",
            "COLOR_REP": "RGB_XYZ",
            "SPECTRAL_BANDS": str(WAVELENGTHS.size),
            "SPECTRAL_START_NM": f"{WAVELENGTHS[0]:.6f}",
            "SPECTRAL_END_NM": f"{WAVELENGTHS[-1]:.6f}",
            "SPECTRAL_NORM": "1.000000",
            "SPECTRAL_UNITS": "W/(sr m^2 nm)",
            **given,
        }
    )
    fields = [
        "SAMPLE_ID",
        *RGB_FIELDS,
        *(XYZ_FIELDS if XYZ is not None else ()),
        *(f"SPEC_{round(w)}" for w in WAVELENGTHS),
    ]
    rows = []
    for i in range(n):
        row = [str(i + 1), *(_percent(100.0 * x) for x in rgb[i])]
        if XYZ is not None:
            row += [f"{x:.8g}" for x in XYZ[i]]
        rows.append(row + [f"{x:.8g}" for x in radiance[i]])
    write_cgats(path, [CGATSTable("CTI3", header, fields, rows)])
