"""``colorstation bench interreflection --json`` on the inner corner: the document's contents (speed is not tested)."""

from __future__ import annotations

import contextlib
import io
import json
import math

from corner_factory import build_corner

from colorstation.cli import main


def _bench(scene, *extra) -> dict:
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        assert main(["bench", "interreflection", str(scene), "--repeat", "1", "--json", *extra]) == 0
    return json.loads(out.getvalue())


def test_interreflection_bench_reports_both_solves_and_the_moving_preview(tmp_path):
    # a scene without bounces is benched with two
    doc = _bench(build_corner(tmp_path / "corner", bounces=0), "--preview-scale", "0.25")
    assert (doc["projector"], doc["variant"], doc["bounces"]) == ("main", "sand", 2)
    assert 0 < doc["patches"] <= doc["receivers"]
    times = [doc["setup_s"], doc["setup_cached_s"], *doc["solve_s"].values()]
    assert all(math.isfinite(t) and t > 0 for t in times)
    assert math.isclose(doc["ratio"], doc["solve_s"]["with"] / doc["solve_s"]["without"])
    preview = doc["preview"]
    assert preview["scale"] == 0.25
    assert all(preview[k] > 0 for k in ("fps_with", "fps_with_kept_field", "fps_without"))
