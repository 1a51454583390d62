"""Table 1's report: per pose and method, measured and predicted ΔE, honesty, plots, HTML and PDF.

Per point: ΔE*ab and ΔE2000 of the measured colour against the desired
(nominal) one, the ΔE the station predicted for it (its predicted Lab
against the nominal), and the honesty gap, measured − predicted ΔE in the
report's metric. Per run (pose × method): mean and max of each, as the
paper's Table 1; a summary row per method over all poses. Criteria: the LUT
method's accuracy (the single validation's rules), and for every run the
prediction's honesty: no point may be more than ``HONESTY_TOLERANCE``
(the metric's JND) worse than the station said. Files: ``report.json``,
``points.csv``, ``report.html`` (self-contained, plots inline) and with
``pdf`` ``report.pdf`` (docs/validation.md).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from colorstation.colorimetry import XYZ_to_Lab, delta_E, spectral_to_XYZ
from colorstation.validation.criteria import JND, METRIC_LABELS, RULES, describe, evaluate
from colorstation.validation.documents import render_template, report_head, write_json_and_csv

FORMAT = "colorstation-validation-table"
VERSION = 1
HONESTY_TOLERANCE = JND
CSV_FIELDS = (
    "index", "pose", "method", "u", "v", "material", "gamut",
    "nominal_L", "nominal_a", "nominal_b", "predicted_L", "predicted_a", "predicted_b",
    "measured_L", "measured_a", "measured_b",
    "delta_E76", "delta_E00", "predicted_delta_E76", "predicted_delta_E00", "honesty_gap",
)  # fmt: skip


def _point_rows(run, readings, scene, metric) -> list[dict]:
    pts = run.points
    XYZ = spectral_to_XYZ(np.array([readings[p.index].radiance_on() for p in pts]), scene.observer)
    Lab = XYZ_to_Lab(XYZ, scene.white.XYZ_n)
    nominal = np.array([p.nominal_Lab for p in pts])
    predicted = np.array([p.predicted_Lab for p in pts])
    de = {m: np.atleast_1d(delta_E(nominal, Lab, m)) for m in ("CIE 1976", "CIE 2000")}
    pred = {m: np.atleast_1d(delta_E(nominal, predicted, m)) for m in ("CIE 1976", "CIE 2000")}
    rows = []
    for k, p in enumerate(pts):
        rows.append(
            {
                "index": p.index,
                "pose": run.pose,
                "method": run.method,
                "pixel": list(p.pixel),
                "point": list(p.point),
                "material": p.material,
                "gamut": p.gamut,
                "rgb": list(p.rgb),
                "partner_lit": p.index in run.partner,
                "nominal_Lab": nominal[k].tolist(),
                "predicted_Lab": predicted[k].tolist(),
                "measured_Lab": Lab[k].tolist(),
                "delta_E76": float(de["CIE 1976"][k]),
                "delta_E00": float(de["CIE 2000"][k]),
                "predicted_delta_E76": float(pred["CIE 1976"][k]),
                "predicted_delta_E00": float(pred["CIE 2000"][k]),
                "honesty_gap": float(de[metric][k] - pred[metric][k]),
            }
        )
    return rows


def _stats(rows: list[dict]) -> dict:
    def mm(key):
        v = [r[key] for r in rows]
        return {"mean": float(np.mean(v)), "max": float(np.max(v))} if v else {"mean": None, "max": None}

    return {
        "points": len(rows),
        "measured_76": mm("delta_E76"),
        "measured_00": mm("delta_E00"),
        "predicted_76": mm("predicted_delta_E76"),
        "predicted_00": mm("predicted_delta_E00"),
        "honesty_gap": mm("honesty_gap"),
    }


def build_table_report(runs, readings, scene, metric: str, info: dict) -> dict:
    """report.json's data: ``info``, points, the table rows, the summary rows, criteria and the verdict."""
    points, table = [], []
    for run in runs:
        rows = _point_rows(run, readings, scene, metric)
        points += rows
        honest = _stats(rows)["honesty_gap"]["max"]
        table.append(
            {
                "pose": run.pose,
                "method": run.method,
                **_stats(rows),
                "honest": honest is not None and honest <= HONESTY_TOLERANCE[metric],
            }
        )
    summary = []
    for method in info["methods"]:
        rows = [r for r in points if r["method"] == method]
        summary.append({"pose": "all", "method": method, **_stats(rows)})
    criteria = []
    for run_row in table:
        gap = run_row["honesty_gap"]["max"]
        criteria.append(
            {
                "name": f"Prediction honesty {run_row['pose']}/{run_row['method']}: max (measured − predicted) "
                f"{METRIC_LABELS[metric]}",
                "actual": gap,
                "nominal": HONESTY_TOLERANCE[metric],
                "status": "ok" if run_row["honest"] else "ko",
            }
        )
        if run_row["method"] == "lut":
            in_gamut = [
                r["delta_E76" if metric == "CIE 1976" else "delta_E00"]
                for r in points
                if r["pose"] == run_row["pose"] and r["method"] == "lut" and r["gamut"] != "out_of_gamut"
            ]
            for result in evaluate(RULES, {"in_gamut": describe(in_gamut)}, metric):
                if result.rule.group != "in_gamut" or result.actual is None:
                    continue
                criteria.append(
                    {
                        "name": f"{result.rule.name}, {run_row['pose']}",
                        "actual": result.actual,
                        "nominal": result.rule.nominal,
                        "status": result.nominal_result,
                    }
                )
    passed = all(c["status"] != "ko" for c in criteria)
    return {
        **report_head(FORMAT, VERSION, info, metric),
        "table": table,
        "summary": summary,
        "points": points,
        "criteria": criteria,
        "result": {"passed": passed, "verdict": "PASSED" if passed else "FAILED"},
    }


def write_table_report(directory, report: dict, runs, scene, pdf: bool = False) -> dict[str, Path]:
    """Write ``report.json``, ``points.csv``, ``report.html`` (and ``report.pdf``); returns their paths."""
    from colorstation.validation.plots import figures, html_images, write_pdf

    rows = (
        [r["index"], r["pose"], r["method"], *r["pixel"], r["material"], r["gamut"]]
        + [*r["nominal_Lab"], *r["predicted_Lab"], *r["measured_Lab"]]
        + [r[k] for k in CSV_FIELDS[-5:]]
        for r in report["points"]
    )
    paths = write_json_and_csv(directory, report, CSV_FIELDS, rows)
    figs = figures(report, runs, scene)
    paths["report.html"].write_text(render_table_html(report, html_images(figs)), encoding="utf-8")
    if pdf:
        paths["report.pdf"] = write_pdf(directory / "report.pdf", report, figs)
    return paths


def render_table_html(report: dict, images: dict[str, str]) -> str:
    """Self-contained HTML (inline CSS, plots as data: URIs, no scripts) of the table report."""
    return render_template("table.html.j2", report=report, images=images)
