"""``bench startup --demo``: which processes run with which caches, and what the report says (the
processes are stood in for: the whole runs take minutes; docs/performance.md has measured ones)."""

from __future__ import annotations

import json

import pytest

from colorstation.bench import startup


@pytest.fixture
def runs(monkeypatch):
    """Every process the bench would start: (sub-command, its cache variables); fixed timings back."""
    seen = []

    def fake(argv, env):
        command = argv[3] if argv[1] == "-c" and len(argv) > 3 else "other"
        seen.append((command, env.get("NUMBA_CACHE_DIR"), env.get("COLORSTATION_CACHE")))
        if argv[1] == "-m":  # the staged call
            stages = {key: 0.1 for key, _ in startup.STAGES}
            return {"wall_s": 2.0, "cpu_s": 1.5, "stdout": json.dumps({"stages_s": stages, "kernels_compiled": 0})}
        wall = 8.0 if "demo" in argv else 2.0
        stderr = "colorstation: compiling the nearest fallback's kernel in a second process (pid 1) meanwhile"
        return {"wall_s": wall, "cpu_s": wall * 1.5, "stdout": "", "stderr": stderr}

    monkeypatch.setattr(startup, "_run", fake)
    return seen


def test_the_cold_demo_has_caches_of_its_own_and_the_warm_one_the_user_s(runs, monkeypatch):
    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)
    monkeypatch.delenv("COLORSTATION_CACHE", raising=False)
    report = startup.run_startup_bench(rounds=2, cold=True, demo=True)
    demos = [r for r in runs if r[0] == "demo"]
    assert len(demos) == 2
    (_, numba_cold, ours_cold), (_, numba_warm, ours_warm) = demos
    assert numba_cold.endswith("numba-cold-demo") and ours_cold.endswith("cache-cold-demo")
    assert numba_warm is None and ours_warm is None  # the user's caches, as a second run finds them
    compensate_cold = next(r for r in runs if r[0] == "compensate")
    assert compensate_cold[1].endswith("numba-cold")  # not the demo's: each cold call compiles what it uses
    first, second = report["rounds"]
    assert first["cold"] and not second["cold"]
    assert first["demo_wall_s"] == 8.0 and first["demo_ratio_wall"] == pytest.approx(8.0 / 2.0)
    assert first["demo_second_process"] is True
    assert report["warm"]["demo_wall_s"] == 8.0


def test_the_table_has_the_demo_rows_only_when_asked(runs):
    with_demo = startup.format_report(startup.run_startup_bench(rounds=1, demo=True))
    assert "colorstation demo (6 frames), wall s" in with_demo and "× peer (wall)" in with_demo
    without = startup.format_report(startup.run_startup_bench(rounds=1))
    assert "colorstation demo" not in without
