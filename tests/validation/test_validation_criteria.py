"""Validation criteria, statistics and colour differences on hand-made numbers."""

import numpy as np
import pytest

from colorstation.colorimetry import delta_E
from colorstation.validation.criteria import (
    EXCEEDED,
    MISSING,
    PASSED,
    RULES,
    Rule,
    compare,
    delta_LCH_CIE1976,
    describe,
    evaluate,
    verdict,
)
from colorstation.validation.report import Lab_to_sRGB_hex, _bar

RULE_AVG = Rule("Average", "mean", "in_gamut", 2.3, 1.0, "CIE 1976")
RULE_MAX = Rule("Maximum", "max", "in_gamut", 4.6, 2.3, "CIE 1976")
RULE_OOG = Rule("Prediction", "max", "out_of_gamut", 2.3, 1.0, "CIE 1976", required=False)


@pytest.mark.parametrize(
    "actual, expected",
    [
        (2.29, "ok"),
        (2.294, "ok"),
        (2.2999, "warn"),
        (2.3, "warn"),
        (2.304, "warn"),
        (2.306, "ko"),
        (9.0, "ko"),
        (None, None),
    ],
)
def test_compare_rounds_to_two_decimals(actual, expected):
    assert compare(actual, 2.3) == expected


def stats(in_gamut, out_of_gamut=()):
    return {"in_gamut": describe(in_gamut), "out_of_gamut": describe(out_of_gamut)}


def test_all_within_recommended_passes_both():
    results = evaluate([RULE_AVG, RULE_MAX, RULE_OOG], stats([0.5, 0.8, 1.1], [0.4]), "CIE 1976")
    assert [r.nominal_result for r in results] == ["ok", "ok", "ok"]
    assert [r.recommended_result for r in results] == ["ok", "ok", "ok"]
    v = verdict(results)
    assert v["passed"] and v["recommended"] and v["lines"] == ["✔ " + PASSED, "✔ Recommended tolerance passed"]


def test_a_value_at_the_tolerance_warns_and_still_passes():
    results = evaluate([RULE_AVG, RULE_MAX], stats([2.299, 2.301]), "CIE 1976")  # mean 2.30, max 2.30
    assert results[0].nominal_result == "warn" and results[0].recommended_result == "ko"
    assert results[1].nominal_result == "ok" and results[1].recommended_result == "warn"
    v = verdict(results)
    assert v["nominal"] == PASSED and not v["recommended"] and len(v["lines"]) == 1


def test_one_rule_over_nominal_fails():
    results = evaluate([RULE_AVG, RULE_MAX], stats([0.2, 0.3, 4.7]), "CIE 1976")  # mean 1.73 ok, max 4.7 ko
    assert [r.nominal_result for r in results] == ["ok", "ko"]
    v = verdict(results)
    assert v["nominal"] == EXCEEDED and not v["passed"] and v["lines"] == ["✖ " + EXCEEDED]


def test_a_dishonest_prediction_fails_even_when_in_gamut_points_pass():
    v = verdict(evaluate([RULE_AVG, RULE_MAX, RULE_OOG], stats([0.1, 0.2], [3.0]), "CIE 1976"))
    assert v["nominal"] == EXCEEDED


def test_missing_data_and_optional_rules():
    results = evaluate([RULE_AVG, RULE_OOG], stats([], []), "CIE 1976")
    assert results[0].count == 0 and results[0].actual is None and results[0].nominal_result is None
    assert verdict(results)["nominal"] == MISSING and verdict(results)["lines"] == [MISSING]
    only_in_gamut = evaluate([RULE_AVG, RULE_OOG], stats([0.5]), "CIE 1976")
    assert only_in_gamut[1].nominal_result is None  # n/a: no out-of-gamut points
    assert verdict(only_in_gamut)["passed"]


def test_only_rules_of_the_selected_metric_count():
    assert {r.rule.metric for r in evaluate(RULES, stats([0.5]), "CIE 2000")} == {"CIE 2000"}
    # 1.5 passes the ΔE*76 average (2.3) but not the ΔE00 one (1.0)
    assert verdict(evaluate(RULES, stats([1.5]), "CIE 1976"))["passed"]
    assert not verdict(evaluate(RULES, stats([1.5]), "CIE 2000"))["passed"]


def test_describe():
    s = describe([1.0, 2.0, 3.0, 10.0])
    assert s["count"] == 4 and s["mean"] == 4.0 and s["median"] == 2.5 and s["max"] == 10.0
    assert s["std"] == pytest.approx(np.std([1, 2, 3, 10])) and 3.0 < s["p95"] < 10.0
    assert describe([]) == {"count": 0, "mean": None, "median": None, "p95": None, "max": None, "std": None}


def test_delta_LCH_golden_values_and_sign_of_hue():
    nominal = np.array([50.0, 10.0, 0.0])
    assert np.allclose(delta_LCH_CIE1976(nominal, [52.0, 0.0, 10.0]), [2.0, 0.0, np.sqrt(200)])
    assert np.allclose(delta_LCH_CIE1976(nominal, [50.0, 0.0, -10.0]), [0.0, 0.0, -np.sqrt(200)])
    assert np.allclose(delta_LCH_CIE1976(nominal, [48.0, 12.0, 0.0]), [-2.0, 2.0, 0.0], atol=1e-6)  # sqrt of rounding
    # across the ±180° seam: from h = 170° to h = -170° (190°) is +20°
    a = np.array([60.0, 20 * np.cos(np.radians(170)), 20 * np.sin(np.radians(170))])
    b = np.array([60.0, 20 * np.cos(np.radians(190)), 20 * np.sin(np.radians(190))])
    assert delta_LCH_CIE1976(a, b)[2] > 0 and delta_LCH_CIE1976(b, a)[2] < 0


def test_delta_LCH_components_make_up_delta_E_and_broadcast():
    rng = np.random.default_rng(3)
    Lab_1 = rng.uniform([20, -60, -60], [90, 60, 60], (4, 5, 3))
    Lab_2 = Lab_1 + rng.normal(0, 3, Lab_1.shape)
    d = delta_LCH_CIE1976(Lab_1, Lab_2)
    assert d.shape == (4, 5, 3)
    assert np.allclose(np.sum(d**2, axis=-1), delta_E(Lab_1, Lab_2) ** 2)


def test_swatches_show_the_white_as_white_and_bars_turn_red_over_tolerance():
    XYZ_n = np.array([46.04, 47.75, 39.40])  # D50 at 150 lx
    assert Lab_to_sRGB_hex(np.array([[100.0, 0, 0], [0.0, 0, 0]]), XYZ_n) == ["#ffffff", "#000000"]
    assert _bar(1.0, 2.3)["width"] == 10 and not _bar(2.3, 2.3)["over"]
    assert _bar(0.0, 2.3)["colour"].startswith("hsl(120") and _bar(2.4, 2.3)["colour"].startswith("hsl(0")
    assert _bar(2.4, 2.3)["over"] and _bar(100.0, 2.3)["width"] == 300
