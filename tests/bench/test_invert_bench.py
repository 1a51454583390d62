"""``colorstation bench invert``: the JSON document and the table (tiny sizes; speed is not tested)."""

from __future__ import annotations

import contextlib
import io
import json

import numpy as np
import pytest

from colorstation.bench.synthetic import coherent_targets, image_shape, synthetic_lut
from colorstation.cli import main
from colorstation.invert import TetraLUT, invert

NAMES = {"opencl", "numba", "numpy", "algorithm1", "scipy_delaunay", "colour_lut3d_invert"}


@pytest.fixture(scope="module")
def doc():
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        assert main(["bench", "invert", "--pixels", "3000", "--grid", "5", "--repeats", "1", "--json"]) == 0
    return json.loads(out.getvalue())


def test_json_document(doc):
    assert set(doc) == {"pixels", "grid", "results"}
    assert doc["pixels"] == 3000 and doc["grid"] == 5
    rows = {r["name"]: r for r in doc["results"]}
    assert set(rows) == NAMES
    for r in rows.values():
        assert {"mpx_per_s", "found_in_gamut", "max_rgb_error", "extrapolated"} <= set(r)
        if r.get("skipped"):  # only OpenCL without a device
            assert r["name"] == "opencl" and r["mpx_per_s"] is None
            continue
        assert r["mpx_per_s"] > 0 and isinstance(r["extrapolated"], bool)
    for name in ("numba", "numpy", "opencl"):
        r = rows[name]
        if r["mpx_per_s"] is not None:  # exact inversion: every in-gamut target, no extrapolation
            assert r["found_in_gamut"] == 1.0 and r["max_rgb_error"] < 1e-9 and not r["extrapolated"]
    assert rows["numpy"]["scaled_from"] == 2000 and "scaled_from" not in rows["algorithm1"]
    assert rows["colour_lut3d_invert"]["extrapolated"]  # a KD-tree inverse answers everything


def test_table_names_every_method():
    from colorstation.bench.invert import format_table

    setup = {
        "image": (3, 4),
        "out_of_gamut_share": 0.1,
        "tetrahedra": 384,
        "bins": 512,
        "candidates_per_bin_mean": 3.0,
        "repeats": 1,
    }
    doc = {
        "pixels": 10,
        "grid": 5,
        "results": [
            {
                "name": "numba",
                "mpx_per_s": 50.0,
                "found_in_gamut": 1.0,
                "max_rgb_error": 1e-15,
                "extrapolated": False,
                "first_call_s": 0.1,
            },
            {"name": "opencl", "mpx_per_s": None, "skipped": "no OpenCL device found"},
            {
                "name": "algorithm1",
                "mpx_per_s": 0.01,
                "found_in_gamut": 0.9,
                "max_rgb_error": 0.02,
                "extrapolated": True,
                "scaled_from": 5,
                "build_s": 0.0,
            },
        ],
    }
    text = format_table(doc, setup)
    assert "numba" in text and "skipped: no OpenCL device found" in text
    assert "0.0002×" in text and "timed on 5 px, scaled" in text


def test_coherent_targets_are_what_they_claim():
    nodes, XYZ = synthetic_lut(5)
    tlut = TetraLUT.build(nodes, XYZ)
    targets, truth, in_gamut = coherent_targets(tlut, 5000)
    assert image_shape(1400 * 1050) == (1050, 1400)
    assert targets.shape == (5000, 3) and abs(in_gamut.mean() - 0.9) < 0.01
    coords, found = invert(tlut, targets, backend="numpy")
    np.testing.assert_array_equal(found, in_gamut)
    np.testing.assert_allclose(coords[in_gamut], truth[in_gamut], atol=1e-9)
    # image-like, not i.i.d.: neighbouring pixels differ by a few % of the spread of the frame
    step = np.linalg.norm(np.diff(targets, axis=0), axis=1)
    assert np.median(step) < 0.05 * np.linalg.norm(targets.std(axis=0))
