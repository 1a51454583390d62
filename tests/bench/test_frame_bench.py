"""``colorstation bench frame --json``: the document of one whole-frame benchmark (speed is not tested)."""

from __future__ import annotations

import contextlib
import io
import json

from colorstation.cli import main


def test_frame_bench_json_document():
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        assert main(["bench", "frame", "--repeat", "1", "--json"]) == 0
    doc = json.loads(out.getvalue())
    assert {"width", "height", "faces", "frame_ms_median", "stages_ms"} <= set(doc)
    assert (doc["width"], doc["height"]) == (1400, 1050)
    assert doc["faces"] > 100_000  # the ~100k-face mock-up of the issue
    assert {"raycast", "targets", "invert", "predict", "solve_total"} <= set(doc["stages_ms"])
    assert doc["frame_ms_median"] > 0 and doc["frame_cpu_ms_median"] > 0
    # the variant is tuned to about 10 % out of gamut, and those take the nearest fallback
    assert 0.07 < doc["out_of_gamut_share"] < 0.13 and doc["out_of_gamut"] == "nearest"
