"""The projector's spectral 3D LUT, measured at one pixel (formats.md, "Spectral LUT measurement").

A .ti3 file lists, for a rectilinear grid of drive values (percent, any
order, any non-uniform spacing), the spectral radiance at the measurement
pixel p. :func:`load_lut` turns it into a :class:`SpectralLUT` on the grid:
repeats averaged with their spread, spectra resampled to the working shape,
file XYZ checked against the spectra. :func:`write_lut` writes the contract's
file so that ``load_lut`` reads it back to float precision.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from datetime import datetime
from functools import cached_property
from pathlib import Path

import numpy as np

from colorstation.cache.store import cached_file
from colorstation.colorimetry import DEFAULT_OBSERVER, cmfs, spectral_to_XYZ
from colorstation.errors import MeasurementError
from colorstation.io.cgats import CGATSTable, read_cgats
from colorstation.io.cgats_spectra import spectral_fields, table_spectra
from colorstation.io.cgats_write import write_cgats
from colorstation.spectra import WAVELENGTHS, WORKING_SHAPE, resample

RGB_FIELDS = ("RGB_R", "RGB_G", "RGB_B")
XYZ_FIELDS = ("XYZ_X", "XYZ_Y", "XYZ_Z")
GRID_DECIMALS = 6  # drive percent rounded to 1e-6 % to merge float noise of other writers
NEGATIVE_NOISE = 0.01  # negative radiance tolerated, fraction of the file's peak (radiometer dark noise)
XYZ_REL_TOL = 0.01  # ‖ΔXYZ‖ ≤ 1 % of the node's Y …
XYZ_ABS_TOL = 0.002  # … + 0.2 % of the file's max Y (dark nodes)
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


@dataclass(frozen=True, eq=False)
class SpectralLUT:
    """A measured spectral 3D LUT on a rectilinear drive grid (arrays read-only).

    Attributes
    ----------
    nodes : tuple of 3 (N_c,) float64
        Drive values 0…1 per channel R, G, B, strictly increasing, from 0 to 1.
    radiance : (N_r, N_g, N_b, n_λ) float64
        Spectral radiance at the measurement pixel, W sr⁻¹ m⁻² nm⁻¹, on
        ``WORKING_SHAPE``; repeats averaged.
    XYZ_file : (N_r, N_g, N_b, 3) float64 or None
        The file's XYZ columns (cd/m²), repeats averaged.
    repeats : (N_r, N_g, N_b) int64
        Readings per node.
    spread : (N_r, N_g, N_b) float64
        Relative standard deviation of Y over the repeats (of the spectral
        integral when the file has no XYZ); 0 where measured once.
    measurement_pixel : (u, v) or None
        Projector pixel p of the measurement (``MEASUREMENT_PIXEL``).
    keywords : dict[str, str]
        Header keywords of the file.
    source : str
        The file.
    warnings : tuple[str, ...]
        Repeats averaged, XYZ/spectrum disagreement.
    observer : str
        CMFS used for :attr:`XYZ` and the XYZ check.
    xyz_agreement : float or None
        ``max ‖XYZ_file − XYZ(radiance)‖ / (Y_n + 0.2·Y_max)`` over the nodes;
        ≤ 0.01 is within tolerance. None without XYZ columns.
    extra_rgb : (m, 3) float64, extra_radiance : (m, n_λ) float64
        Readings off the grid (extra ramp steps, mixed colours of a sparse
        plan), drive values 0…1 and radiance as ``radiance``; used by the
        LUT model (colorstation.lut.model), not by the grid's inversion.
    """

    nodes: tuple[np.ndarray, np.ndarray, np.ndarray]
    radiance: np.ndarray
    XYZ_file: np.ndarray | None
    repeats: np.ndarray
    spread: np.ndarray
    measurement_pixel: tuple[float, float] | None
    keywords: dict[str, str]
    source: str
    warnings: tuple[str, ...]
    observer: str = DEFAULT_OBSERVER
    xyz_agreement: float | None = None
    extra_rgb: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    extra_radiance: np.ndarray = field(default_factory=lambda: np.zeros((0, WAVELENGTHS.size)))

    @property
    def shape(self) -> tuple[int, int, int]:
        """Grid size (N_r, N_g, N_b)."""
        return self.radiance.shape[:3]

    @cached_property
    def XYZ(self) -> np.ndarray:
        """Absolute XYZ of each node from its spectrum, (N_r, N_g, N_b, 3) cd/m², read-only."""
        XYZ = spectral_to_XYZ(self.radiance, self.observer)
        XYZ.setflags(write=False)
        return XYZ


def _readonly(a: np.ndarray | None) -> np.ndarray | None:
    if a is not None:
        a.setflags(write=False)
    return a


def _row(table: CGATSTable, r: int) -> str:
    if table.has("SAMPLE_ID"):
        return f"SAMPLE_ID {table.rows[r][table.index('SAMPLE_ID')]} ({table.where(r)})"
    return table.where(r)


def _refuse_flagged(table: CGATSTable, values: np.ndarray, flagged: np.ndarray, fields, message: str, expected: str):
    """Raise a MeasurementError naming the first cell of ``values`` (n_rows, k) that ``flagged``
    (n_rows, k) bool marks, by its row and its name in ``fields`` (k); ``message`` formats its value."""
    if np.any(flagged):
        r, c = np.argwhere(flagged)[0]
        raise MeasurementError(
            message.format(values[r, c]),
            file=table.source,
            key=f"{_row(table, r)}, field {fields[c]}",
            expected=expected,
        )


def _node_text(pct) -> str:
    return "(" + ", ".join(f"{p:g}" for p in pct) + ") %"


def _lut_table(tables: list[CGATSTable], source: str) -> CGATSTable:
    for table in tables:
        if all(table.has(f) for f in RGB_FIELDS):
            if not spectral_fields(table):
                raise MeasurementError(
                    "the table has no spectra",
                    file=source,
                    key=table.file_type,
                    expected="SPEC_nnn fields: a spectral LUT needs spectral radiance",
                )
            if not table.rows:
                raise MeasurementError(
                    "the table has no data sets",
                    file=source,
                    key=table.file_type,
                    expected="one data set per grid node",
                )
            return table
    raise MeasurementError(
        "no table has RGB_R, RGB_G and RGB_B fields", file=source, expected="a .ti3 table of drive values in percent"
    )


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
    _refuse_flagged(table, pct, bad, RGB_FIELDS, "drive value {:g} outside 0…100", "percent 0…100")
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
        first = [_node_text([nodes[c][i] for c, i in enumerate(np.unravel_index(m, shape))]) for m in missing[:5]]
        raise MeasurementError(
            f"{missing.size} of the {counts.size} grid nodes "
            f"({' × '.join(map(str, shape))}) are not measured: {'; '.join(first)}"
            + (" …" if missing.size > 5 else ""),
            file=source,
            key="RGB_R RGB_G RGB_B",
            expected="every node of the full R × G × B product",
        )
    return tuple(nodes), np.ravel_multi_index(index.T, shape), counts.reshape(shape)


def _absolute_scale(table: CGATSTable) -> tuple[float, float]:
    """Factors (for XYZ, for spectra) from the file's values to cd/m² and W sr⁻¹ m⁻² nm⁻¹."""
    scale = 1.0
    if table.keywords.get("NORMALIZED_TO_Y_100", "NO").upper() == "YES":
        # Argyll dispread scales XYZ and spectra so that white Y = 100 (instruments.md §4.2).
        white = re.split(r"[\s,]+", table.keywords.get("LUMINANCE_XYZ_CDM2", "").strip())
        try:
            scale = float(white[1]) / 100.0
        except (IndexError, ValueError):
            raise MeasurementError(
                "values are normalised to Y = 100 but the absolute white is not given",
                file=table.source,
                key="LUMINANCE_XYZ_CDM2",
                expected='LUMINANCE_XYZ_CDM2 "X Y Z" in cd/m²',
            ) from None
    units = table.keywords.get("SPECTRAL_UNITS")
    if units is None:
        # ArgyllCMS writes emissive spectra in mW/(m² sr nm) without saying so; the contract is W.
        argyll = table.keywords.get("ORIGINATOR", "").upper().startswith("ARGYLL")
        return scale, scale * (1e-3 if argyll else 1.0)
    compact = re.sub(r"[\s·*]", "", units).replace("²", "^2")
    m = re.fullmatch(r"(m?)W/\((?:sr\.?m\^2|m\^2\.?sr)\.?nm\)", compact, flags=re.IGNORECASE)
    if not m:
        raise MeasurementError(
            f"unknown spectral unit {units!r}",
            file=table.source,
            key="SPECTRAL_UNITS",
            expected="W/(sr m^2 nm) or mW/(sr m^2 nm)",
        )
    return scale, scale * (1e-3 if m.group(1) else 1.0)


def _check_spectra(values: np.ndarray, names: list[str], table: CGATSTable) -> None:
    _refuse_flagged(
        table,
        values,
        ~np.isfinite(values),
        names,
        "spectral value {} is not a finite number",
        "finite spectral radiance",
    )
    peak = values.max()
    if not peak > 0:
        raise MeasurementError(
            "no data set has any spectral power",
            file=table.source,
            key=names[0],
            expected="positive spectral radiance at the lit nodes",
        )
    _refuse_flagged(
        table,
        values,
        values < -NEGATIVE_NOISE * peak,
        names,
        f"negative radiance {{:g}}, beyond the noise floor ({NEGATIVE_NOISE:.0%} of the peak {peak:g})",
        "radiance ≥ 0",
    )


def _pixel(table: CGATSTable) -> tuple[float, float] | None:
    text = table.keywords.get("MEASUREMENT_PIXEL")
    if text is None:
        return None
    parts = re.split(r"[\s,]+", text.strip())
    try:
        u, v = (float(p) for p in parts)
    except ValueError:
        u = v = float("nan")
    if not (np.isfinite(u) and np.isfinite(v)):
        raise MeasurementError(
            f"{text!r} is not a pixel", file=table.source, key="MEASUREMENT_PIXEL", expected='two numbers "u v"'
        )
    return u, v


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


def _repeat_warning(counts: np.ndarray, spread: np.ndarray, pct_nodes, what: str) -> str:
    repeated = counts > 1
    worst = np.unravel_index(np.argmax(np.where(repeated, spread, -1.0)), counts.shape)
    return (
        f"{int(repeated.sum())} of {counts.size} nodes measured more than once "
        f"({int((counts - 1)[repeated].sum())} extra readings) and averaged; worst spread "
        f"{spread[worst]:.2%} of {what} at RGB {_node_text([pct_nodes[c][i] for c, i in enumerate(worst)])}"
    )


def _xyz_check(XYZ_file, XYZ_spec, pct_nodes) -> tuple[float, str | None]:
    """Relative disagreement (see SpectralLUT.xyz_agreement) and a warning when out of tolerance."""
    Y = np.abs(XYZ_file[..., 1])
    floor = XYZ_ABS_TOL / XYZ_REL_TOL * Y.max()
    diff = np.linalg.norm(XYZ_file - XYZ_spec, axis=-1)
    rel = np.divide(diff, Y + floor, out=np.where(diff > 0, np.inf, 0.0), where=(Y + floor) > 0)
    worst = np.unravel_index(np.argmax(rel), rel.shape)
    out = int(np.count_nonzero(rel > XYZ_REL_TOL))
    if not out:
        return float(rel.max()), None
    node = _node_text([pct_nodes[c][i] for c, i in enumerate(worst)])
    f, s = XYZ_file[worst], XYZ_spec[worst]
    return float(rel.max()), (
        f"XYZ columns disagree with the spectra at {out} of {rel.size} nodes (tolerance 1 % of Y + 0.2 % of "
        f"max Y); worst at RGB {node}: file XYZ ({f[0]:.4g}, {f[1]:.4g}, {f[2]:.4g}), from the spectrum "
        f"({s[0]:.4g}, {s[1]:.4g}, {s[2]:.4g}) cd/m²"
    )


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
    "colorstation.io.cgats",
    "colorstation.io.cgats_spectra",
    "colorstation.spectra",
    "colorstation.colorimetry",
)
"""Modules whose source defines a parsed LUT (the cache's code version)."""


def _read_lut(path: str | Path, observer: str) -> SpectralLUT:
    source = str(path)
    table = _lut_table(read_cgats(path), source)
    pct = table.columns(RGB_FIELDS)
    pct_nodes, index, counts = _grid(pct, table)
    names, wavelength, values = table_spectra(table)
    xyz_scale, spec_scale = _absolute_scale(table)
    _check_spectra(values, names, table)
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
        _refuse_flagged(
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
            _repeat_warning(counts, spread, pct_nodes, "Y" if XYZ_file is not None else "the spectral integral")
        )
    if XYZ_file is not None:
        agreement, message = _xyz_check(XYZ_file, spectral_to_XYZ(radiance, observer), pct_nodes)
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
        measurement_pixel=_pixel(table),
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
