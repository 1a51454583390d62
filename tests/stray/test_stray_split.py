"""A split's overlap solved with the pair's interreflection: the corner lit by two projectors."""

import numpy as np
import pytest
from corner_factory import POSES, build_corner, truth_Lab

from colorstation.colorimetry import delta_E
from colorstation.simulate.projector import ProjectorModel
from colorstation.solve.frame import MASK_OVERLAP, SolveOptions
from colorstation.solve.pixels import scaled_intrinsics
from colorstation.split.correspondence import partner_rows
from colorstation.split.overlap import solve_overlapping
from colorstation.station import Station

SCALE = 0.25


@pytest.fixture(scope="module")
def corner(tmp_path_factory):
    station = Station(build_corner(tmp_path_factory.mktemp("corner"), bounces=2, extra_projector=True))
    frames = solve_overlapping(station, ["main", "spare"], "sand", SolveOptions(), scale=SCALE)
    images = {name: (POSES[i], SCALE, frames[name].rgb) for name, i in (("main", 0), ("spare", 2))}
    return station, frames, images


def test_the_overlap_of_a_split_shows_its_colours_with_the_light_the_corner_throws_on_itself(corner):
    station, frames, images = corner
    for name in ("main", "spare"):
        geometry = station.geometry(name, None, SCALE)
        rows = np.flatnonzero(frames[name].mask.reshape(-1)[geometry.index] == MASK_OVERLAP)[::13]
        assert rows.size > 100
        Lab = truth_Lab(station.scene, ProjectorModel.default(), images, geometry, rows, bounces=6)
        de = delta_E(Lab, frames[name].desired_Lab.reshape(-1, 3)[geometry.index[rows]])
        # without the pair's indirect light in the overlap's eq. 19 it errs 1.9 mean, 6.2 p99
        assert de.mean() < 0.4 and np.percentile(de, 99) < 1.2, (name, de.mean(), np.percentile(de, 99))


def test_the_leaders_pixels_at_the_crease_show_their_colour_with_the_partners_drive_on_them(corner):
    station, frames, images = corner
    lead, follow = station.geometry("main", None, SCALE), station.geometry("spare", None, SCALE)
    intr = scaled_intrinsics(station.scene.projectors["spare"].intrinsics, SCALE)
    # the spare's pixels at the crease straddle it: their hit is the sill, their light also the panel's edge
    rows = np.flatnonzero(
        (partner_rows(lead, follow, intr, same_material=False) >= 0) & (partner_rows(lead, follow, intr) < 0)
    )
    assert rows.size > 20 and frames["main"].overlap["border"] == rows.size
    Lab = truth_Lab(station.scene, ProjectorModel.default(), images, lead, rows, bounces=6)
    de = delta_E(Lab, frames["main"].desired_Lab.reshape(-1, 3)[lead.index[rows]])
    assert np.all(frames["main"].mask.reshape(-1)[lead.index[rows]] != MASK_OVERLAP)  # no split there
    # solved alone, with only the spare's black in its ambient, the band erred 8.8 mean; filled in 2.3
    assert de.mean() < 3.0 and np.percentile(de, 99) < 3.5, (de.mean(), np.percentile(de, 99))
