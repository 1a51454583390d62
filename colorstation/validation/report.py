"""The validation's results: per-point colour differences, statistics, criteria and the report files.

:func:`evaluate_points` turns the plan and its readings into one row per
point; :func:`build_report` adds statistics, criteria and the verdict;
:func:`write_report` writes ``report.json``, ``points.csv`` and the
self-contained ``report.html`` (jinja2 template ``templates/report.html.j2``).
Field meanings are documented in docs/validation.md.
"""

from __future__ import annotations

from pathlib import Path

import colour
import numpy as np

from colorstation.colorimetry import XYZ_to_Lab, delta_E, spectral_to_XYZ
from colorstation.validation.criteria import RULES, delta_LCH_CIE1976, describe, evaluate, verdict
from colorstation.validation.documents import render_template, report_head, write_json_and_csv
from colorstation.validation.plan import ValidationPoint

FORMAT = "colorstation-validation-report"
VERSION = 1
BAR_PX_PER_DE = 10  # as DisplayCAL's overview
BAR_MAX_PX = 300
CSV_FIELDS = (
    "index",
    "u",
    "v",
    "x",
    "y",
    "z",
    "material",
    "gamut",
    "R",
    "G",
    "B",
    "nominal_L",
    "nominal_a",
    "nominal_b",
    "predicted_L",
    "predicted_a",
    "predicted_b",
    "measured_X",
    "measured_Y",
    "measured_Z",
    "measured_L",
    "measured_a",
    "measured_b",
    "delta_L",
    "delta_C",
    "delta_H",
    "delta_E",
    "delta_E_predicted",
)


def Lab_to_sRGB_hex(Lab: np.ndarray, XYZ_n: np.ndarray) -> list[str]:
    """Swatch colours: CIE L*a*b* (n, 3) against white ``XYZ_n`` → ``#rrggbb`` sRGB.

    The white is adapted to sRGB's D65 (CAT02) so the scene's white shows as
    sRGB white; out-of-range values are clipped (swatches are indicative).
    """
    XYZ_n = np.asarray(XYZ_n, dtype=np.float64)
    xy_n = colour.XYZ_to_xy(XYZ_n)
    XYZ = colour.Lab_to_XYZ(np.atleast_2d(np.asarray(Lab, dtype=np.float64)), xy_n)
    RGB = np.clip(colour.XYZ_to_sRGB(XYZ, illuminant=xy_n, chromatic_adaptation_transform="CAT02"), 0, 1)
    return ["#" + "".join(f"{int(round(255 * c)):02x}" for c in rgb) for rgb in RGB]


def evaluate_points(
    points: list[ValidationPoint], readings: dict, observer: str, XYZ_n: np.ndarray, metric: str
) -> list[dict]:
    """One dict per point: the plan's fields plus measured XYZ (cd/m²) and Lab and the differences.

    The reading's spectrum (resampled to the working shape) is integrated
    with the scene's observer; Lab is against the scene's white ``XYZ_n`` (3,).
    ``delta_E`` is measured vs nominal, ``delta_E_predicted`` measured vs the
    engine's prediction, both in ``metric``; ΔL ΔC ΔH are CIE 1976.
    """
    radiance = np.array([readings[p.index].radiance_on() for p in points])
    XYZ = spectral_to_XYZ(radiance, observer)
    Lab = XYZ_to_Lab(XYZ, XYZ_n)
    nominal = np.array([p.nominal_Lab for p in points])
    predicted = np.array([p.predicted_Lab for p in points])
    dE = np.atleast_1d(delta_E(nominal, Lab, metric))
    dE_pred = np.atleast_1d(delta_E(predicted, Lab, metric))
    dLCH = delta_LCH_CIE1976(nominal, Lab)
    swatch_nominal, swatch_measured = Lab_to_sRGB_hex(nominal, XYZ_n), Lab_to_sRGB_hex(Lab, XYZ_n)
    rows = []
    for k, p in enumerate(points):
        reading = readings[p.index]
        rows.append(
            {
                **p.to_json(),
                "measured_XYZ": XYZ[k].tolist(),
                "measured_Lab": Lab[k].tolist(),
                "delta_L": float(dLCH[k, 0]),
                "delta_C": float(dLCH[k, 1]),
                "delta_H": float(dLCH[k, 2]),
                "delta_E": float(dE[k]),
                "delta_E_predicted": float(dE_pred[k]),
                "nominal_sRGB": swatch_nominal[k],
                "measured_sRGB": swatch_measured[k],
                "reading_status": reading.status,
            }
        )
    return rows


def build_report(rows: list[dict], metric: str, info: dict) -> dict:
    """The whole report as JSON-ready data: ``info`` plus points, statistics, criteria and result."""
    in_gamut = [r["delta_E"] for r in rows if r["gamut"] != "out_of_gamut"]
    outside = [r["delta_E_predicted"] for r in rows if r["gamut"] == "out_of_gamut"]
    statistics = {
        "in_gamut": describe(in_gamut),
        "out_of_gamut": describe(outside),
        "all": describe([r["delta_E"] for r in rows]),
    }
    results = evaluate(RULES, statistics, metric)
    return {
        **report_head(FORMAT, VERSION, info, metric),
        "points": rows,
        "statistics": statistics,
        "criteria": [r.to_json() for r in results],
        "result": verdict(results),
    }


def _bar(delta: float, tolerance: float) -> dict:
    """The overview bar: 10 px per ΔE unit (capped), hue green → red up to the tolerance, red beyond."""
    ratio = delta / tolerance
    hue = 0.0 if ratio > 1 else 120.0 * (1.0 - ratio)
    return {
        "width": round(min(BAR_PX_PER_DE * delta, BAR_MAX_PX), 1),
        "colour": f"hsl({hue:.0f}, 85%, 42%)",
        "over": bool(ratio > 1),
    }


def render_html(report: dict) -> str:
    """``report.html``: self-contained (inline CSS, no scripts, no external assets)."""
    bars = [_bar(r["delta_E"], report["tolerance"]) for r in report["points"]]
    return render_template("report.html.j2", report=report, bars=bars)


def _csv_row(r: dict) -> list:
    return [
        r["index"],
        *r["pixel"],
        *r["point"],
        r["material"],
        r["gamut"],
        *r["rgb"],
        *r["nominal_Lab"],
        *r["predicted_Lab"],
        *r["measured_XYZ"],
        *r["measured_Lab"],
        r["delta_L"],
        r["delta_C"],
        r["delta_H"],
        r["delta_E"],
        r["delta_E_predicted"],
    ]


def write_report(directory: str | Path, report: dict) -> dict[str, Path]:
    """Write ``report.json``, ``points.csv`` and ``report.html`` into ``directory``; returns their paths."""
    paths = write_json_and_csv(directory, report, CSV_FIELDS, (_csv_row(r) for r in report["points"]))
    paths["report.html"].write_text(render_html(report), encoding="utf-8")
    return paths
