"""The validation report's "Stray light" section (validation/stray.py, templates/stray.html.j2)."""

import jinja2
import numpy as np
from corner_factory import build_corner, crease_distance

from colorstation.solve.frame import SolveOptions
from colorstation.station import Station
from colorstation.validation.documents import fmt
from colorstation.validation.stray import stray_summary

SCALE = 0.25


def _summary(path, near: bool):
    station = Station(path)
    geometry = station.geometry("main", scale=SCALE)
    options = SolveOptions()
    frame = station.solve("main", "sand", options, geometry=geometry)
    d = crease_distance(geometry.point)
    rows = np.flatnonzero(d < 0.03 if near else d > 0.2)[::25][:12]
    pixels = [(int(i % geometry.width), int(i // geometry.width)) for i in geometry.index[rows]]
    return stray_summary(station, "main", "sand", options, geometry, frame, pixels)


def test_the_section_says_what_the_prediction_holds_and_how_much_is_indirect(tmp_path):
    near = _summary(build_corner(tmp_path / "on", bounces=2, extra_projector=True), near=True)
    assert near["interreflection_bounces"] == 2 and near["other_projectors"] == ["spare"] and near["room_light"]
    assert near["points"] == 12
    share = near["share"]
    assert 0.03 < share["interreflection"]["mean"] < 0.6  # near the crease the panel lights the sill
    assert share["interreflection"]["max"] >= share["interreflection"]["mean"]
    assert share["other_black"]["mean"] > 0 and share["room"]["mean"] > 0
    total = sum(share[k]["mean"] for k in share)
    assert total < 1  # the projector's own light is the rest

    off = _summary(build_corner(tmp_path / "off", bounces=0), near=True)
    assert off["other_projectors"] == [] and off["share"]["interreflection"]["mean"] == 0.0
    assert off["share"]["other_black"]["mean"] == 0.0


def test_the_template_renders_the_shares():
    env = jinja2.Environment(
        loader=jinja2.PackageLoader("colorstation.validation", "templates"),
        autoescape=True,
        undefined=jinja2.StrictUndefined,
    )
    stray = {
        "interreflection_bounces": 2,
        "other_projectors": ["spare"],
        "room_light": True,
        "points": 12,
        "share": {
            "interreflection": {"mean": 0.125, "max": 0.2},
            "other_black": {"mean": 0.01, "max": 0.02},
            "room": {"mean": None, "max": None},
        },
    }
    html = env.get_template("stray.html.j2").render(report={"stray": stray}, fmt=fmt)
    assert "interreflection on (2 bounces)" in html and "on (spare)" in html
    assert '<td class="num">12.5 %</td>' in html and "—" in html


def test_points_off_the_object_are_left_out(tmp_path):
    station = Station(build_corner(tmp_path, bounces=0))
    geometry = station.geometry("main", scale=SCALE)
    frame = station.solve("main", "sand", SolveOptions(), geometry=geometry)
    off = np.setdiff1d(np.arange(geometry.width * geometry.height), geometry.index)[:3]
    pixels = [(int(i % geometry.width), int(i // geometry.width)) for i in off]
    summary = stray_summary(station, "main", "sand", SolveOptions(), geometry, frame, pixels)
    assert summary["points"] == 0 and summary["share"]["room"] == {"mean": None, "max": None}
