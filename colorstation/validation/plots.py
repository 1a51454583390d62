"""The table report's plots (matplotlib, no pyplot): ΔE bars, a*b* plane, histogram, points on the object.

Figures are built once and written twice: as PNG data URIs inside the
self-contained HTML and as pages of the PDF (``PdfPages``), after a first
page that holds Table 1.
"""

from __future__ import annotations

import base64
import io
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure
from matplotlib.patches import Patch

METHOD_COLOURS = {"lut": "#1a7f37", "matrix": "#d08700", "none": "#c62828"}
METHOD_NAMES = {"lut": "3D LUT", "matrix": "colour-mixing matrix", "none": "uncompensated"}
PICTURE_STRIDE = 4  # the object's picture at a quarter of the projector's resolution


def _colour(method: str) -> str:
    return METHOD_COLOURS.get(method, "#555555")


def bars_figure(report: dict) -> Figure:
    """Measured ΔE per point as bars (colour: method), the predicted ΔE as a black tick, the JND dashed."""
    pts = report["points"]
    key = "delta_E76" if report["metric"] == "CIE 1976" else "delta_E00"
    fig = Figure(figsize=(10, 3.9), layout="constrained")
    ax = fig.add_subplot()
    x = np.arange(len(pts))
    ax.bar(x, [p[key] for p in pts], color=[_colour(p["method"]) for p in pts], width=0.8)
    ax.scatter(x, [p["predicted_" + key] for p in pts], marker="_", s=120, color="black", label="predicted", zorder=3)
    ax.axhline(report["tolerance"], color="#555", linestyle="--", linewidth=1, label=f"JND {report['tolerance']}")
    handles = [
        Patch(color=_colour(m), label=f"measured, {METHOD_NAMES.get(m, m)}") for m in report["methods"]
    ] + ax.get_legend_handles_labels()[0]
    ax.set_xticks(x, [str(p["index"]) for p in pts], fontsize=6 if len(pts) > 40 else 8)
    start = 0
    for run in report["table"]:  # points are numbered run by run, in the table's order
        if start:
            ax.axvline(start - 0.5, color="#999", linewidth=0.8)
        ax.text(
            start - 0.4,
            1.0,
            f" {run['pose']}/{run['method']}",
            transform=ax.get_xaxis_transform(),
            fontsize=7,
            va="bottom",
        )
        start += run["points"]
    ax.set_xlabel("point")
    ax.set_ylabel(report["metric_label"])
    ax.set_title("ΔE per point, measured (bars) and predicted (ticks)", pad=16)
    fig.legend(handles=handles, fontsize=8, ncols=len(handles), loc="outside lower center")
    return fig


def ab_figure(report: dict) -> Figure:
    """Desired (circle) → achieved (dot) on the a*b* plane, one panel per method, shared axes."""
    methods = report["methods"]
    fig = Figure(figsize=(4 * len(methods), 4.2), layout="constrained")
    axes = fig.subplots(1, len(methods), squeeze=False)[0]
    for ax, method in zip(axes, methods):
        pts = [p for p in report["points"] if p["method"] == method]
        for p in pts:
            (_, a0, b0), (_, a1, b1) = p["nominal_Lab"], p["measured_Lab"]
            ax.annotate("", (a1, b1), (a0, b0), arrowprops={"arrowstyle": "->", "color": _colour(method), "lw": 1})
        ax.scatter(
            [p["nominal_Lab"][1] for p in pts],
            [p["nominal_Lab"][2] for p in pts],
            facecolors="none",
            edgecolors="black",
            label="desired",
        )
        ax.scatter(
            [p["measured_Lab"][1] for p in pts],
            [p["measured_Lab"][2] for p in pts],
            s=12,
            color=_colour(method),
            label="measured",
        )
        ax.axhline(0, color="#bbb", linewidth=0.8)
        ax.axvline(0, color="#bbb", linewidth=0.8)
        ax.set_title(METHOD_NAMES.get(method, method))
        ax.set_xlabel("a*")
        ax.set_ylabel("b*")
        ax.set_aspect("equal", adjustable="datalim")
        ax.legend(fontsize=8)
    return fig


def histogram_figure(report: dict) -> Figure:
    """Measured ΔE histogram per method (shared bins)."""
    key = "delta_E76" if report["metric"] == "CIE 1976" else "delta_E00"
    values = {m: [p[key] for p in report["points"] if p["method"] == m] for m in report["methods"]}
    top = max([max(v) for v in values.values() if v] + [report["tolerance"]])
    bins = np.linspace(0.0, top * 1.05, 21)
    fig = Figure(figsize=(6, 3.4), layout="constrained")
    ax = fig.add_subplot()
    for method, v in values.items():
        ax.hist(v, bins=bins, histtype="stepfilled", alpha=0.45, color=_colour(method), label=METHOD_NAMES.get(method))
    ax.axvline(report["tolerance"], color="#555", linestyle="--", linewidth=1)
    ax.set_xlabel(report["metric_label"] + " measured vs desired")
    ax.set_ylabel("points")
    ax.set_title("ΔE histogram")
    ax.legend(fontsize=8)
    return fig


def _desired_picture(frame, XYZ_n) -> np.ndarray:
    """The desired colours from the projector's view, sRGB (h/s, w/s, 3) 0…1, grey off the object."""
    import colour

    Lab = frame.desired_Lab[::PICTURE_STRIDE, ::PICTURE_STRIDE].astype(np.float64)
    off = ~np.isfinite(Lab[..., 0])
    xy_n = colour.XYZ_to_xy(np.asarray(XYZ_n, dtype=np.float64))
    XYZ = colour.Lab_to_XYZ(np.nan_to_num(Lab), xy_n)
    rgb = np.clip(colour.XYZ_to_sRGB(XYZ, illuminant=xy_n, chromatic_adaptation_transform="CAT02"), 0.0, 1.0)
    rgb[off] = 0.82
    return rgb


def picture_figure(report: dict, run, scene) -> Figure:
    """The object as the leading projector sees it, in its desired colours, with the pose's points numbered."""
    frame = run.frames[report["projectors"][0]]
    fig = Figure(figsize=(7, 7 * frame.mask.shape[0] / frame.mask.shape[1] + 0.4), layout="constrained")
    ax = fig.add_subplot()
    ax.imshow(_desired_picture(frame, scene.white.XYZ_n), extent=(0, frame.mask.shape[1], frame.mask.shape[0], 0))
    key = "delta_E76" if report["metric"] == "CIE 1976" else "delta_E00"
    rows = {p["index"]: p for p in report["points"]}
    for point in run.points:
        u, v = point.pixel
        over = rows[point.index][key] > report["tolerance"]
        ax.scatter([u], [v], s=60, facecolors="none", edgecolors="#c62828" if over else "black", linewidths=1.5)
        ax.annotate(str(point.index), (u, v), (6, -6), textcoords="offset points", fontsize=8)
    ax.set_title(f"pose {run.pose}: points on the object (red: measured over the JND with {run.method})")
    ax.set_axis_off()
    return fig


def figures(report: dict, runs, scene) -> dict[str, Figure]:
    """Every plot of the report, by name; one picture per pose (its first method's run)."""
    out = {"bars": bars_figure(report), "ab": ab_figure(report), "histogram": histogram_figure(report)}
    seen = set()
    for run in runs:
        if run.pose not in seen:
            seen.add(run.pose)
            out[f"picture {run.pose}"] = picture_figure(report, run, scene)
    return out


def html_images(figs: dict[str, Figure]) -> dict[str, str]:
    """PNG data URIs (``data:image/png;base64,…``) of the figures, by name."""
    out = {}
    for name, fig in figs.items():
        buffer = io.BytesIO()
        fig.savefig(buffer, format="png", dpi=110)
        out[name] = "data:image/png;base64," + base64.b64encode(buffer.getvalue()).decode("ascii")
    return out


def table_figure(report: dict) -> Figure:
    """Table 1 as a page: per pose and method, mean / max measured and predicted ΔE*ab and ΔE00."""
    header = ["pose", "method", "points", "ΔE*ab mean", "ΔE*ab max", "predicted mean", "predicted max"]
    header += ["ΔE00 mean", "ΔE00 max", "honest"]
    rows = []
    for r in report["table"] + report["summary"]:
        rows.append(
            [
                r["pose"],
                r["method"],
                str(r["points"]),
                *(f"{r[k][s]:.2f}" for k in ("measured_76", "predicted_76") for s in ("mean", "max")),
                *(f"{r['measured_00'][s]:.2f}" for s in ("mean", "max")),
                ("yes" if r["honest"] else "NO") if "honest" in r else "",
            ]
        )
    fig = Figure(figsize=(11, 1.6 + 0.3 * len(rows)), layout="constrained")
    ax = fig.add_subplot()
    ax.set_axis_off()
    title = f"{report['scene_name']} · {report['variant']} · {', '.join(report['projectors'])} — {report['design']}"
    ax.set_title(f"Table 1 — {title}\nverdict: {report['result']['verdict']}", fontsize=10)
    table = ax.table(cellText=rows, colLabels=header, loc="center", cellLoc="center")
    table.auto_set_font_size(False)
    table.set_fontsize(8)
    table.scale(1, 1.3)
    return fig


def write_pdf(path: Path, report: dict, figs: dict[str, Figure]) -> Path:
    """``report.pdf``: Table 1, then every plot, one per page."""
    from matplotlib.backends.backend_pdf import PdfPages

    tmp = path.with_name(path.name + ".part")
    with PdfPages(tmp) as pdf:
        pdf.savefig(table_figure(report))
        for fig in figs.values():
            pdf.savefig(fig)
    tmp.replace(path)
    return path
