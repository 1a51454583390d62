"""The registration section of a validation report (paper Table 2 style).

Built from the ``report.json`` that ``colorstation register`` writes: per
points file the registration error of the points used (px and mm on the
surface: mean, std, max), and every point with its residual and whether it
was used. Rendered by ``templates/registration.html.j2``, which the
validation report includes when its ``registration`` key is present and
which ``registration.html`` shows on its own.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from colorstation.errors import read_json
from colorstation.validation.documents import render_template
from colorstation.validation.plan import ValidationError


def _stats(values) -> dict:
    v = np.asarray(values, dtype=np.float64)
    if v.size == 0:
        return {"count": 0, "mean": None, "std": None, "max": None}
    return {"count": int(v.size), "mean": float(v.mean()), "std": float(v.std()), "max": float(v.max())}


def _entries(read, source: str, key: str, expected: str) -> list[dict]:
    """``read()``, the entries of the report's ``key`` list; a missing or malformed field is a
    ValidationError naming ``source``, ``key`` and the ``expected`` shape."""
    try:
        return read()
    except (KeyError, TypeError, ValueError) as exc:
        raise ValidationError(
            f"not a registration report: {exc}", file=source or None, key=key, expected=expected
        ) from None


def registration_section(report: dict, source: str = "") -> dict:
    """The section's data from a registration ``report.json`` object.

    Returns ``{"source", "projector", "lens_terms_fitted", "noise_px", "files": [{"file", "px", "mm",
    "check_px", "check_mm", "misplaced"}], "points": [{"file", "name", "used", "px", "mm",
    "leave_one_out_px"}], "checks": [{"file", "name", "px", "mm"}]}``; ``px`` and ``mm`` are
    statistics (count, mean, std, max) over the points used, ``check_*`` over the check points
    placed but not fitted (``colorstation register --check``).
    """
    points = _entries(
        lambda: [
            {
                "file": p["file"],
                "name": p["name"],
                "used": bool(p["used"]),
                "px": float(p["reprojection_px"]),
                "mm": None if p.get("reprojection_mm") is None else float(p["reprojection_mm"]),
                "leave_one_out_px": float(p.get("leave_one_out_px", p["reprojection_px"])),
            }
            for p in report["points"]
        ],
        source,
        "points",
        '{"points": [{"file", "name", "reprojection_px", "used"}, …]} from colorstation register',
    )
    checks = _entries(
        lambda: [
            {"file": c["file"], "name": c["name"], "px": float(c["reprojection_px"]), "mm": float(c["reprojection_mm"])}
            for c in report.get("checks", [])
        ],
        source,
        "checks",
        '[{"file", "name", "reprojection_px", "reprojection_mm"}, …]',
    )
    files = []
    for label in dict.fromkeys(p["file"] for p in points):
        used = [p for p in points if p["file"] == label and p["used"]]
        checked = [c for c in checks if c["file"] == label]
        files.append(
            {
                "file": label,
                "px": _stats([p["px"] for p in used]),
                "mm": _stats([p["mm"] for p in used if p["mm"] is not None]),
                "check_px": _stats([c["px"] for c in checked]),
                "check_mm": _stats([c["mm"] for c in checked]),
                "misplaced": [p["name"] for p in points if p["file"] == label and not p["used"]],
            }
        )
    return {
        "source": source,
        "projector": report.get("projector", ""),
        "lens_terms_fitted": list(report.get("lens_terms_fitted", [])),
        "noise_px": report.get("noise_px"),
        "files": files,
        "points": points,
        "checks": checks,
    }


def load_registration_section(path: str | Path) -> dict:
    """:func:`registration_section` of a registration ``report.json`` file."""
    data = read_json(path, ValidationError, "report.json of colorstation register")
    if not isinstance(data, dict):
        raise ValidationError("not a JSON object", file=path, expected="report.json of colorstation register")
    return registration_section(data, str(path))


def render_registration_html(section: dict) -> str:
    """``registration.html``: the section on its own page (inline CSS, no scripts)."""
    return render_template("registration_page.html.j2", report={"registration": section})
