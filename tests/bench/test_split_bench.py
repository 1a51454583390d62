"""`colorstation bench split` measures what it says: the fused search beside its peers, the split, cancels."""

import json

import numpy as np

from colorstation.bench.split import DEMO_SCENE, format_report, run_split_bench
from colorstation.cli import main
from colorstation.invert import TOL


def test_split_bench_reports_ratios_the_whole_split_and_cancel_latency():
    report = run_split_bench(DEMO_SCENE, ("main", "rear"), "red", scales=(0.05,), repeats=1, cancel_trials=3)
    s = report["search"]
    assert s["points"] > 100
    assert s["fused"]["solved"] == s["vectorised"]["solved"] > 0  # the same splits
    assert s["max_abs_du"] <= TOL.split_float64
    # warm starts: fewer LUT evaluations a point than cold ones, never fewer splits
    assert 1.0 <= s["fused"]["steps_mean"] < s["cold"]["steps_mean"]
    assert s["fused"]["solved"] >= s["cold"]["solved"] and s["cold_du_median"] < 1e-3
    # chord steps: fewer LUT values a point than a fresh secant every step, nearly the same splits
    assert s["fused"]["interpolations_mean"] < s["warm"]["interpolations_mean"]
    assert np.isclose(s["fused"]["interpolations_mean"], 2 * s["fused"]["steps_mean"] + 12 * s["fused"]["secants_mean"])
    assert sum(s["fused"]["steps_histogram"]) == s["points"] and s["warm_du"]["median"] < 1e-3
    for peer in ("warm", "cold", "vectorised", "greedy"):
        assert np.isclose(s[f"vs_{peer}"]["wall"], s[peer]["wall_s"] / s["fused"]["wall_s"])
    # the greedy's one pass a point against its array path: the same splits
    assert s["greedy"]["solved"] == s["greedy_arrays"]["solved"] > 0
    assert s["greedy_vs_arrays"]["max_abs_du"] <= TOL.split_float64
    assert np.isclose(s["greedy_vs_arrays"]["cpu"], s["greedy_arrays"]["cpu_s"] / s["greedy"]["cpu_s"])
    (whole,) = report["split"]
    assert whole["scale"] == 0.05 and whole["wall_s"] > 0 and whole["own_method"]["cpu_s"] > 0
    assert set(whole["overlap_pixels"]) == {"main", "rear"}
    assert 0 < whole["solved"]["main"] <= whole["overlap_pixels"]["main"]
    # the leader's split is a part of each run: its median is at most the whole's
    assert 0 < whole["lead_split_ms"] <= 1e3 * whole["wall_s"]
    (cancel,) = report["cancel"]
    # a loaded machine may finish a late-cancelled split first; the early ones always cancel
    assert cancel["trials"] + cancel["finished_first"] == 3 and cancel["trials"] >= 1
    assert 0 <= cancel["mean_ms"] <= cancel["max_ms"]
    text = format_report(report)
    assert "vectorised / fused" in text and "cold / fused" in text and "cancel at scale 0.05" in text
    assert "the leader's split (search and greedy)" in text and "warm / fused" in text
    assert "LUT evaluations a point, fused" in text
    assert "greedy_arrays / greedy" in text
    assert 0 < whole["own_method"]["lead_split_ms"] <= 1e3 * whole["own_method"]["wall_s"]


def test_split_bench_command_prints_json(capsys):
    args = ["bench", "split", "--scales", "0.04", "--repeat", "1", "--cancel-trials", "0", "--json"]
    assert main(args) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["projectors"] == ["main", "rear"] and report["cancel"] == []
    assert report["search"]["fused"]["solved"] == report["search"]["vectorised"]["solved"]
