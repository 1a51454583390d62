"""`colorstation bench plan` measures what it says: the kernel beside its peer, and the search against the rest."""

import numpy as np
from scene_factory import build_scene

from colorstation.bench.plan import KERNEL_POSES, format_report, run_plan_bench
from colorstation.plan.gamut import KERNEL_AGREEMENT


def test_plan_bench_reports_rates_and_quality(tmp_path):
    scene = build_scene(tmp_path / "scene", grid=6)
    region = tmp_path / "region.toml"
    region.write_text("position_min = [-1.0, -1.0, 1.2]\nposition_max = [1.0, 1.0, 2.4]\naim = [0.0, 0.0, 0.0]\n")
    report = run_plan_bench(scene, "main", ["sand"], region, poses=2, quality=True, grid=2)
    rates = report["poses_per_s"]
    assert rates["kernel"] > 0 and rates["frames"] > 0 and rates["full_resolution"] > 0
    assert np.isclose(report["speedup"], rates["kernel"] / rates["frames"])
    assert report["kernel_poses"] == KERNEL_POSES and report["agreement"] <= KERNEL_AGREEMENT
    assert report["cpu_ms_per_pose"]["kernel"] > 0 and report["load_average"] >= 0
    q = report["quality"]
    assert q["exhaustive"]["poses"] == 8 and q["search"]["poses"] > 48
    assert q["search_4x"]["poses"] > 3 * q["search"]["poses"]
    assert 0 <= q["random_48"]["median"] <= q["random_48"]["best"] <= 1
    text = format_report(report)
    assert "in-gamut kernel" in text and "its peer" in text and "search / exhaustive" in text
