"""What the validation reports' files share: the head of ``report.json``, writing it with
``points.csv``, and rendering the jinja2 templates (``templates/*.html.j2``).

Used by the single validation (:mod:`colorstation.validation.report`), Table 1's report
(:mod:`colorstation.validation.table_report`) and the registration page
(:mod:`colorstation.validation.registration`); field meanings are in docs/validation.md.
"""

from __future__ import annotations

import csv
import json
from collections.abc import Iterable, Sequence
from pathlib import Path

from colorstation.validation.criteria import JND, METRIC_LABELS


def report_head(format: str, version: int, info: dict, metric: str) -> dict:
    """The first keys of a report: ``format``, ``version``, ``info``'s keys, the ``metric``,
    its label and its tolerance (the metric's JND, ΔE units)."""
    return {
        "format": format,
        "version": version,
        **info,
        "metric": metric,
        "metric_label": METRIC_LABELS[metric],
        "tolerance": JND[metric],
    }


def write_json_and_csv(directory: str | Path, report: dict, fields: Sequence[str], rows: Iterable[list]) -> dict:
    """Create ``directory``, write ``report.json`` (``report``) and ``points.csv`` (the header
    ``fields``, then ``rows``, one list per point); returns the paths by file name, with that of
    ``report.html`` for the caller to write."""
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    paths = {name: directory / name for name in ("report.json", "points.csv", "report.html")}
    paths["report.json"].write_text(json.dumps(report, indent=1, allow_nan=False) + "\n", encoding="utf-8")
    with paths["points.csv"].open("w", newline="", encoding="utf-8") as f:
        writer = csv.writer(f)
        writer.writerow(fields)
        writer.writerows(rows)
    return paths


def render_template(name: str, **context) -> str:
    """The HTML of template ``templates/name`` with ``context``, autoescaped; a name the
    template uses but ``context`` lacks is an error. ``fmt(value, digits=2)`` formats numbers."""
    import jinja2

    env = jinja2.Environment(
        loader=jinja2.PackageLoader("colorstation.validation", "templates"),
        autoescape=jinja2.select_autoescape(["html", "j2"]),
        undefined=jinja2.StrictUndefined,
    )
    return env.get_template(name).render(fmt=fmt, **context)


def fmt(value: float | None, digits: int = 2) -> str:
    """``value`` with ``digits`` decimals; an em dash for None (not measured)."""
    return "—" if value is None else f"{value:.{digits}f}"
