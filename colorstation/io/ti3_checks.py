"""The checks of a .ti3 LUT table: errors that name the row and field, and warnings.

Pure functions of a parsed :class:`~colorstation.io.cgats.CGATSTable`: which
table holds the LUT, the drive values and spectra it may hold, the absolute
scale of its values, its measurement pixel, and the warnings on repeated
nodes and on XYZ columns that disagree with the spectra.
"""

from __future__ import annotations

import re

import numpy as np

from colorstation.errors import MeasurementError
from colorstation.io.cgats import CGATSTable
from colorstation.io.cgats_spectra import spectral_fields

RGB_FIELDS = ("RGB_R", "RGB_G", "RGB_B")
XYZ_FIELDS = ("XYZ_X", "XYZ_Y", "XYZ_Z")
NEGATIVE_NOISE = 0.01  # negative radiance tolerated, fraction of the file's peak (radiometer dark noise)
XYZ_REL_TOL = 0.01  # ‖ΔXYZ‖ ≤ 1 % of the node's Y …
XYZ_ABS_TOL = 0.002  # … + 0.2 % of the file's max Y (dark nodes)


def _row(table: CGATSTable, r: int) -> str:
    if table.has("SAMPLE_ID"):
        return f"SAMPLE_ID {table.rows[r][table.index('SAMPLE_ID')]} ({table.where(r)})"
    return table.where(r)


def refuse_flagged(table: CGATSTable, values: np.ndarray, flagged: np.ndarray, fields, message: str, expected: str):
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


def node_text(pct) -> str:
    return "(" + ", ".join(f"{p:g}" for p in pct) + ") %"


def lut_table(tables: list[CGATSTable], source: str) -> CGATSTable:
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


def absolute_scale(table: CGATSTable) -> tuple[float, float]:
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


def check_spectra(values: np.ndarray, names: list[str], table: CGATSTable) -> None:
    refuse_flagged(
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
    refuse_flagged(
        table,
        values,
        values < -NEGATIVE_NOISE * peak,
        names,
        f"negative radiance {{:g}}, beyond the noise floor ({NEGATIVE_NOISE:.0%} of the peak {peak:g})",
        "radiance ≥ 0",
    )


def measurement_pixel(table: CGATSTable) -> tuple[float, float] | None:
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


def repeat_warning(counts: np.ndarray, spread: np.ndarray, pct_nodes, what: str) -> str:
    repeated = counts > 1
    worst = np.unravel_index(np.argmax(np.where(repeated, spread, -1.0)), counts.shape)
    return (
        f"{int(repeated.sum())} of {counts.size} nodes measured more than once "
        f"({int((counts - 1)[repeated].sum())} extra readings) and averaged; worst spread "
        f"{spread[worst]:.2%} of {what} at RGB {node_text([pct_nodes[c][i] for c, i in enumerate(worst)])}"
    )


def xyz_check(XYZ_file, XYZ_spec, pct_nodes) -> tuple[float, str | None]:
    """Relative disagreement (see SpectralLUT.xyz_agreement) and a warning when out of tolerance."""
    Y = np.abs(XYZ_file[..., 1])
    floor = XYZ_ABS_TOL / XYZ_REL_TOL * Y.max()
    diff = np.linalg.norm(XYZ_file - XYZ_spec, axis=-1)
    rel = np.divide(diff, Y + floor, out=np.where(diff > 0, np.inf, 0.0), where=(Y + floor) > 0)
    worst = np.unravel_index(np.argmax(rel), rel.shape)
    out = int(np.count_nonzero(rel > XYZ_REL_TOL))
    if not out:
        return float(rel.max()), None
    node = node_text([pct_nodes[c][i] for c, i in enumerate(worst)])
    f, s = XYZ_file[worst], XYZ_spec[worst]
    return float(rel.max()), (
        f"XYZ columns disagree with the spectra at {out} of {rel.size} nodes (tolerance 1 % of Y + 0.2 % of "
        f"max Y); worst at RGB {node}: file XYZ ({f[0]:.4g}, {f[1]:.4g}, {f[2]:.4g}), from the spectrum "
        f"({s[0]:.4g}, {s[1]:.4g}, {s[2]:.4g}) cd/m²"
    )
