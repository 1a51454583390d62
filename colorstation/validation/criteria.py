"""Colour differences, their statistics and the pass/fail criteria of a validation.

ΔE comes from colour-science (:func:`colorstation.colorimetry.delta_E`, i.e.
``colour.delta_E``); the CIE 1976 components ΔL*, ΔC*ab and ΔH*ab are
computed here because colour-science offers no function for them.

Criteria are evaluated as DisplayCAL's verification report does. A rule
compares one statistic of one group of ΔE values with a nominal and a
recommended tolerance. The actual value is rounded to 2 decimals; it is
``ok`` below the tolerance, ``warn`` equal to it, ``ko`` above it. ``ok``
and ``warn`` pass (the tolerances are "≤"). Only rules of the selected
metric count. The footer says "Nominal tolerance passed" when every
counted rule passes its nominal tolerance, "Nominal tolerance exceeded"
otherwise, "MISSING DATA" when a required rule has no values, and adds
"Recommended tolerance passed" when every counted rule passes its
recommended one.

The tolerances rest on the just-noticeable difference: ΔE*ab ≈ 2.3
(Mahy, Van Eycken & Oosterlinck 1994), ΔE00 ≈ 1.0. Average ≤ 1 JND and
maximum ≤ 2 JND are nominal; the recommended tolerances are tighter.
Out-of-gamut points cannot show the nominal colour; for them the engine's
prediction (the fallback's colour) is judged, so a wrong prediction fails.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import colour
import numpy as np

from colorstation.colorimetry import delta_E
from colorstation.vocabulary import DELTA_E

METRIC_LABELS = {name: DELTA_E.label(name) for name in DELTA_E}


def metric_name(name: str) -> str:
    """``de76`` / ``de2000`` (or the colour-science names) → ``"CIE 1976"`` / ``"CIE 2000"``."""
    return DELTA_E.validate(name)


def delta_LCH_CIE1976(Lab_1: np.ndarray, Lab_2: np.ndarray) -> np.ndarray:
    """CIE 1976 lightness, chroma and hue differences of ``Lab_2`` against ``Lab_1``.

    ``ΔL* = L*₂ − L*₁``, ``ΔC*ab = C*₂ − C*₁`` and
    ``ΔH*ab = s · sqrt(ΔE*ab² − ΔL*² − ΔC*ab²)`` where ``s`` is the sign of the
    hue-angle difference ``h₂ − h₁`` wrapped to (−180°, 180°]
    (CIE 015:2004 *Colorimetry*, CIELAB colour differences; the square root
    is clipped at 0 against rounding).

    Parameters
    ----------
    Lab_1 : (..., 3) float, reference (nominal) CIE L*a*b*
    Lab_2 : (..., 3) float, sample (measured) CIE L*a*b*

    Returns
    -------
    (..., 3) float64: ΔL*, ΔC*ab, ΔH*ab

    Examples
    --------
    >>> delta_LCH_CIE1976(np.array([50.0, 10.0, 0.0]), np.array([52.0, 0.0, 10.0])).round(4).tolist()
    [2.0, 0.0, 14.1421]
    """
    Lab_1 = np.asarray(Lab_1, dtype=np.float64)
    Lab_2 = np.asarray(Lab_2, dtype=np.float64)
    LCh_1, LCh_2 = colour.Lab_to_LCHab(Lab_1), colour.Lab_to_LCHab(Lab_2)
    dL = LCh_2[..., 0] - LCh_1[..., 0]
    dC = LCh_2[..., 1] - LCh_1[..., 1]
    dE = delta_E(Lab_1, Lab_2, "CIE 1976")
    dh = (LCh_2[..., 2] - LCh_1[..., 2] + 180.0) % 360.0 - 180.0
    dH = np.where(dh < 0, -1.0, 1.0) * np.sqrt(np.maximum(dE**2 - dL**2 - dC**2, 0.0))
    return np.stack([dL, dC, dH], axis=-1)


def describe(values) -> dict:
    """Statistics of ΔE values (n,): count, mean, median, p95, max, std (population, ddof 0).

    Every statistic is None when there are no values.

    >>> describe([1.0, 2.0, 3.0])["median"]
    2.0
    """
    v = np.asarray(values, dtype=np.float64).reshape(-1)
    if v.size == 0:
        return {"count": 0, "mean": None, "median": None, "p95": None, "max": None, "std": None}
    return {
        "count": int(v.size),
        "mean": float(v.mean()),
        "median": float(np.median(v)),
        "p95": float(np.percentile(v, 95)),
        "max": float(v.max()),
        "std": float(v.std()),
    }


PASSED, EXCEEDED, MISSING = "Nominal tolerance passed", "Nominal tolerance exceeded", "MISSING DATA"
RECOMMENDED_PASSED = "Recommended tolerance passed"


@dataclass(frozen=True)
class Rule:
    """One criterion.

    name : text of the summary's Criteria column
    statistic : key of :func:`colorstation.validation.statistics.describe` ("mean", "max", …)
    group : which ΔE values: "in_gamut" (measured vs nominal, in-gamut and overlap points) or
        "out_of_gamut" (measured vs predicted, out-of-gamut points)
    nominal, recommended : tolerances in ΔE units of ``metric``
    metric : "CIE 1976" or "CIE 2000"
    required : a required rule without values makes the report "MISSING DATA"; an optional one is n/a
    """

    name: str
    statistic: str
    group: str
    nominal: float
    recommended: float
    metric: str
    required: bool = True


RULES = (
    Rule("Average ΔE*76, in gamut, measured vs nominal", "mean", "in_gamut", 2.3, 1.0, "CIE 1976"),
    Rule("Maximum ΔE*76, in gamut, measured vs nominal", "max", "in_gamut", 4.6, 2.3, "CIE 1976"),
    Rule(
        "Maximum ΔE*76, out of gamut, measured vs predicted",
        "max",
        "out_of_gamut",
        2.3,
        1.0,
        "CIE 1976",
        required=False,
    ),
    Rule("Average ΔE00, in gamut, measured vs nominal", "mean", "in_gamut", 1.0, 0.5, "CIE 2000"),
    Rule("Maximum ΔE00, in gamut, measured vs nominal", "max", "in_gamut", 2.0, 1.0, "CIE 2000"),
    Rule(
        "Maximum ΔE00, out of gamut, measured vs predicted", "max", "out_of_gamut", 1.0, 0.5, "CIE 2000", required=False
    ),
)

JND = {"CIE 1976": 2.3, "CIE 2000": 1.0}  # the overview bar turns red above this


def compare(actual: float | None, tolerance: float) -> str | None:
    """``ok`` / ``warn`` / ``ko`` of ``actual`` rounded to 2 decimals against ``tolerance``; None without data.

    >>> compare(2.294, 2.3), compare(2.299, 2.3), compare(2.306, 2.3)
    ('ok', 'warn', 'ko')
    """
    if actual is None:
        return None
    value = round(float(actual), 2)
    if value < tolerance:
        return "ok"
    return "warn" if value == tolerance else "ko"


@dataclass(frozen=True)
class RuleResult:
    """A rule with its count, actual value and ``ok``/``warn``/``ko`` (None: no data) per tolerance."""

    rule: Rule
    count: int
    actual: float | None
    nominal_result: str | None
    recommended_result: str | None

    def to_json(self) -> dict:
        return {
            **asdict(self.rule),
            "count": self.count,
            "actual": self.actual,
            "nominal_result": self.nominal_result,
            "recommended_result": self.recommended_result,
        }


def evaluate(rules, statistics: dict[str, dict], metric: str) -> list[RuleResult]:
    """Evaluate the rules of ``metric`` on ``statistics`` (group → :func:`describe` dict)."""
    results = []
    for rule in rules:
        if rule.metric != metric:
            continue
        stats = statistics.get(rule.group) or {"count": 0}
        actual = stats.get(rule.statistic) if stats.get("count") else None
        results.append(
            RuleResult(
                rule,
                int(stats.get("count", 0)),
                actual,
                compare(actual, rule.nominal),
                compare(actual, rule.recommended),
            )
        )
    return results


def verdict(results: list[RuleResult]) -> dict:
    """The footer: ``nominal`` (PASSED | EXCEEDED | MISSING), ``recommended`` (bool), ``passed`` and ``lines``."""
    missing = any(r.rule.required and r.actual is None for r in results)
    counted = [r for r in results if r.actual is not None]
    nominal_ok = bool(counted) and all(r.nominal_result in ("ok", "warn") for r in counted)
    recommended = not missing and nominal_ok and all(r.recommended_result in ("ok", "warn") for r in counted)
    nominal = MISSING if missing or not counted else (PASSED if nominal_ok else EXCEEDED)
    lines = [("✔ " if nominal == PASSED else "✖ ") + nominal if nominal != MISSING else MISSING]
    if recommended:
        lines.append("✔ " + RECOMMENDED_PASSED)
    return {"nominal": nominal, "recommended": recommended, "passed": nominal == PASSED, "lines": lines}
