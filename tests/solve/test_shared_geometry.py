"""Station.share_geometry: two stations of one scene (the demo's two designs) cast a pose once;
a projector that sees the mesh differently casts its own."""

import numpy as np
from scene_factory import build_scene, default_pose, write_pose

from colorstation.station import Station


def test_same_view_shares_the_cast_and_a_moved_projector_casts_its_own(tmp_path):
    path = build_scene(tmp_path / "panel", grid=4)
    first = Station(path)
    cast = first.geometry("main")

    second = Station(path)
    second.share_geometry(first)
    assert second.geometry("main") is cast
    assert second.caster is first.caster

    other = build_scene(tmp_path / "moved", grid=4)
    write_pose(other.parent / "pose.json", default_pose(distance=1.9))
    moved = Station(other)
    moved.share_geometry(first)
    own = moved.geometry("main")
    assert own is not cast
    assert not np.array_equal(own.distance, cast.distance)  # farther away: its own hits
