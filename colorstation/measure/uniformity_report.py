"""The uniformity report: the lattice as a grid of cells against the centre, like DisplayCAL's.

Each cell is a pixel of the uniformity file measured at full white. Its
light is taken back to the projector (the spot's radiance × d² / cos θ, so
a wall that is farther or tilted at the edge does not count as falloff) and
compared with the reference pixel's (the LUT's measurement pixel, else the
lattice pixel nearest the image centre):

- ΔY % : luminance difference;
- Δxy : CIE 1931 chromaticity distance;
- ΔE*ab : colour difference at equal luminance (the cell scaled to the
  reference's Y, so only the colour shift counts), CIE 1976 against the reference.

A cell passes when |ΔY| ≤ ``PASS_DELTA_Y`` and ΔE*ab ≤ ``PASS_DELTA_E``, else it
warns: the engine corrects the falloff when the scene names the file, the
marks say how far the projector itself is from uniform.
"""

from __future__ import annotations

import html
import json
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from colorstation.colorimetry import XYZ_to_Lab, spectral_to_XYZ
from colorstation.errors import MeasurementError
from colorstation.io.uniformity import UniformityMeasurement

PASS_DELTA_Y = 10.0
"""% luminance from the reference (ISO 14861 asks ±10 % for soft-proofing displays)."""
PASS_DELTA_E = 2.0
"""ΔE*ab at equal luminance: below the just-noticeable 2.3."""


@dataclass(frozen=True)
class Cell:
    """One lattice pixel at full white against the reference pixel."""

    pixel: tuple[float, float]
    Y_percent: float
    delta_Y_percent: float
    xy: tuple[float, float]
    delta_xy: float
    delta_E: float
    passed: bool
    reference: bool


def uniformity_cells(measurement: UniformityMeasurement, reference_pixel=None) -> list[Cell]:
    """The cells of every pixel measured at full white (rows averaged per pixel), reference first marked."""
    white = np.all(np.abs(measurement.rgb - 1.0) < 1e-4, axis=1)
    if not white.any():
        raise MeasurementError(
            "no spot at full white", file=measurement.source, key="RGB_R RGB_G RGB_B", expected="rows at 100 100 100"
        )
    geometry = measurement.distance**2 / measurement.cos_incidence
    XYZ_rows = spectral_to_XYZ(measurement.radiance[white]) * geometry[white, None]
    pixels, inverse = np.unique(np.round(measurement.pixel[white], 3), axis=0, return_inverse=True)
    inverse = inverse.ravel()
    XYZ = np.array([XYZ_rows[inverse == i].mean(axis=0) for i in range(len(pixels))])
    if reference_pixel is None:
        centre = np.array([pixels[:, 0].max() + pixels[:, 0].min(), pixels[:, 1].max() + pixels[:, 1].min()]) / 2
    else:
        centre = np.asarray(reference_pixel, dtype=np.float64)
    ref = int(np.argmin(np.linalg.norm(pixels - centre, axis=1)))
    XYZ_r = XYZ[ref]
    xy = XYZ[:, :2] / XYZ.sum(axis=1, keepdims=True)
    Lab_r = XYZ_to_Lab(XYZ_r, XYZ_r)
    cells = []
    for i, pixel in enumerate(pixels):
        equal_Y = XYZ[i] * (XYZ_r[1] / XYZ[i, 1])
        dE = float(np.linalg.norm(XYZ_to_Lab(equal_Y, XYZ_r) - Lab_r))
        dY = float(100 * (XYZ[i, 1] / XYZ_r[1] - 1))
        cells.append(
            Cell(
                (float(pixel[0]), float(pixel[1])),
                float(100 * XYZ[i, 1] / XYZ_r[1]),
                dY,
                (float(xy[i, 0]), float(xy[i, 1])),
                float(np.linalg.norm(xy[i] - xy[ref])),
                dE,
                abs(dY) <= PASS_DELTA_Y and dE <= PASS_DELTA_E,
                i == ref,
            )
        )
    return cells


def grid(cells: list[Cell]) -> list[list[Cell | None]]:
    """Cells arranged as rows (increasing v) of columns (increasing u); None where a lattice place is empty."""
    # a reference pixel off the lattice (p between lattice pixels) is shown in the summary only
    on = [c for c in cells if not (c.reference and _off_lattice(c, cells))]
    us = sorted({c.pixel[0] for c in on})
    vs = sorted({c.pixel[1] for c in on})
    rows = [[None] * len(us) for _ in vs]
    for c in on:
        rows[vs.index(c.pixel[1])][us.index(c.pixel[0])] = c
    return rows


def _off_lattice(cell: Cell, cells: list[Cell]) -> bool:
    u, v = cell.pixel
    others = [c for c in cells if c is not cell]
    return sum(c.pixel[0] == u for c in others) < 1 or sum(c.pixel[1] == v for c in others) < 1


def summary(cells: list[Cell]) -> dict:
    worst = max(cells, key=lambda c: abs(c.delta_Y_percent))
    return {
        "cells": len(cells),
        "passed": sum(c.passed for c in cells),
        "min_Y_percent": min(c.Y_percent for c in cells),
        "max_delta_E": max(c.delta_E for c in cells),
        "max_delta_xy": max(c.delta_xy for c in cells),
        "worst_pixel": list(worst.pixel),
        "pass": all(c.passed for c in cells),
    }


def write_report(directory: str | Path, cells: list[Cell], title: str) -> tuple[Path, Path]:
    """``uniformity.html`` and ``uniformity_report.json`` in ``directory``; returns both paths."""
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    data = {"title": title, "summary": summary(cells), "cells": [asdict(c) for c in cells]}
    json_path = directory / "uniformity_report.json"
    json_path.write_text(json.dumps(data, indent=2))
    html_path = directory / "uniformity.html"
    html_path.write_text(to_html(cells, title))
    return html_path, json_path


def to_html(cells: list[Cell], title: str) -> str:
    s = summary(cells)
    rows = []
    for row in grid(cells):
        tds = []
        for c in row:
            if c is None:
                tds.append("<td></td>")
                continue
            mark = "reference" if c.reference else ("pass" if c.passed else "warn")
            shade = int(round(255 * min(1.0, c.Y_percent / 100) ** (1 / 2.2)))
            tds.append(
                f'<td class="{mark}" style="background: rgb({shade},{shade},{shade})">'
                f"<b>{c.Y_percent:.1f} %</b><br>ΔY {c.delta_Y_percent:+.1f} %<br>Δxy {c.delta_xy:.4f}"
                f"<br>ΔE*ab {c.delta_E:.2f}<br><span>{mark}</span></td>"
            )
        rows.append("<tr>" + "".join(tds) + "</tr>")
    verdict = "PASS" if s["pass"] else "WARN"
    return f"""<!DOCTYPE html>
<html><head><meta charset="utf-8"><title>{html.escape(title)}</title>
<style>
body {{ font-family: sans-serif; }}
table {{ border-collapse: collapse; }}
td {{ width: 9em; height: 6em; text-align: center; border: 1px solid #888; color: #000;
     text-shadow: 0 0 3px #fff; }}
td.warn span {{ color: #b00; font-weight: bold; }}
td.pass span {{ color: #070; }}
td.reference {{ outline: 3px solid #06c; }}
</style></head><body>
<h1>{html.escape(title)}</h1>
<p>{verdict}: {s["passed"]} of {s["cells"]} cells within ΔY ±{PASS_DELTA_Y:g} % and ΔE*ab ≤ {PASS_DELTA_E:g}
(colour at equal luminance) of the reference; darkest {s["min_Y_percent"]:.1f} %, largest ΔE*ab
{s["max_delta_E"]:.2f}, largest Δxy {s["max_delta_xy"]:.4f}. Full white, the light of each spot taken
back to the projector (distance² / cos θ); the projector's image as seen from its lens.</p>
<table>{"".join(rows)}</table>
</body></html>
"""
