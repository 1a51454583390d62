"""A split's overlap solved with the pair's interreflection: the corner lit by two projectors."""

import numpy as np
from corner_factory import POSES, build_corner, truth_Lab

from colorstation.colorimetry import delta_E
from colorstation.simulate.projector import ProjectorModel
from colorstation.solve.frame import MASK_OVERLAP, SolveOptions
from colorstation.split.overlap import solve_overlapping
from colorstation.station import Station

SCALE = 0.25


def test_the_overlap_of_a_split_shows_its_colours_with_the_light_the_corner_throws_on_itself(tmp_path):
    station = Station(build_corner(tmp_path, bounces=2, extra_projector=True))
    frames = solve_overlapping(station, ["main", "spare"], "sand", SolveOptions(), scale=SCALE)
    images = {name: (POSES[i], SCALE, frames[name].rgb) for name, i in (("main", 0), ("spare", 2))}
    for name in ("main", "spare"):
        geometry = station.geometry(name, None, SCALE)
        rows = np.flatnonzero(frames[name].mask.reshape(-1)[geometry.index] == MASK_OVERLAP)[::13]
        assert rows.size > 100
        Lab = truth_Lab(station.scene, ProjectorModel.default(), images, geometry, rows, bounces=6)
        de = delta_E(Lab, frames[name].desired_Lab.reshape(-1, 3)[geometry.index[rows]])
        # without the pair's indirect light in the overlap's eq. 19 it errs 1.9 mean, 6.2 p99
        assert de.mean() < 0.4 and np.percentile(de, 99) < 1.2, (name, de.mean(), np.percentile(de, 99))
