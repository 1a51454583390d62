"""End to end: solve with the engine, project with the simulator, measure the truth.

The truth uses the project's projector simulator and analytic plane geometry,
not the engine's transport code.
"""

import numpy as np
import pytest
from scene_factory import build_scene, truth_Lab

from colorstation.colorimetry import delta_E
from colorstation.poses import look_at
from colorstation.solve.frame import MASK_FALLBACK, MASK_IN_GAMUT, SolveOptions
from colorstation.station import Station

SCALE = 0.2  # preview resolution keeps the suite fast; the physics is the same
POSES = [
    look_at((0.0, -0.3, 1.6), (0.0, 0.0, 0.0), up=(0, 1, 0)),
    look_at((0.5, -0.6, 1.3), (0.1, 0.1, 0.0), up=(0, 1, 0)),
    look_at((-0.6, 0.3, 1.9), (-0.1, 0.0, 0.0), up=(0, 1, 0)),
    look_at((0.2, 0.5, 1.1), (0.0, -0.1, 0.0), up=(0, 1, 0)),
]


def solve(station, pose, variant="sand", scale=SCALE, **kw):
    geometry = station.geometry("main", pose, scale=scale)
    return station.solve("main", variant, SolveOptions(**kw), geometry=geometry), geometry


def errors(station, model, pose, variant="sand", **kw):
    frame, geometry = solve(station, pose, variant, **kw)
    mask = frame.mask.reshape(-1)[geometry.index]
    sel = np.flatnonzero(mask == MASK_IN_GAMUT) if kw.get("method", "lut") == "lut" else np.arange(len(mask))
    Lab = truth_Lab(station, model, frame, geometry, sel)
    desired = frame.desired_Lab.reshape(-1, 3)[geometry.index[sel]]
    return delta_E(Lab, desired), mask


@pytest.mark.parametrize("pose", POSES, ids=[f"pose{i}" for i in range(len(POSES))])
def test_in_gamut_colours_are_reproduced_at_every_pose(station, model, pose):
    de, mask = errors(station, model, pose)
    assert np.mean(mask == MASK_IN_GAMUT) > 0.5
    assert de.size > 100
    assert de.mean() < 0.2 and de.max() < 0.6


def test_colour_on_the_object_does_not_depend_on_the_pose(station, model):
    per_pose = []
    for pose in POSES:
        frame, geometry = solve(station, pose)
        sel = np.flatnonzero((frame.mask.reshape(-1)[geometry.index] == MASK_IN_GAMUT) & (geometry.material == 0))
        per_pose.append(truth_Lab(station, model, frame, geometry, sel).mean(axis=0))
    spread = max(delta_E(a, b) for a in per_pose for b in per_pose)
    assert spread < 0.3


def test_baselines_are_clearly_worse_than_the_lut(station, model):
    pose = POSES[1]
    lut, _ = errors(station, model, pose)
    matrix, _ = errors(station, model, pose, method="matrix", out_of_gamut="clip")
    none, _ = errors(station, model, pose, method="none", out_of_gamut="clip")
    assert matrix.mean() > 4 * lut.mean() and matrix.mean() > 1.0
    assert none.mean() > 4 * lut.mean() and none.mean() > 2.0


def test_out_of_gamut_pixels_are_flagged_and_clip_beats_black(station, model):
    frame_black, geometry = solve(station, POSES[0], "vivid", out_of_gamut="black")
    frame_clip, _ = solve(station, POSES[0], "vivid", out_of_gamut="clip")
    fallback = frame_black.mask == MASK_FALLBACK
    assert fallback.any()
    assert np.array_equal(fallback, frame_clip.mask == MASK_FALLBACK)
    assert np.all(frame_black.rgb[fallback] == 0)
    assert np.nanmean(frame_clip.delta_E[fallback]) < np.nanmean(frame_black.delta_E[fallback])
    assert np.all(frame_black.delta_E[frame_black.mask == MASK_IN_GAMUT] == 0)


def test_lightness_adjustment_shifts_desired_lightness(station):
    frame, geometry = solve(station, POSES[0], lightness_scale=1.0, lightness_offset=-5.0)
    base, _ = solve(station, POSES[0])
    on = geometry.index
    dL = frame.desired_Lab.reshape(-1, 3)[on, 0] - base.desired_Lab.reshape(-1, 3)[on, 0]
    assert np.allclose(dL, -5.0, atol=1e-3)


@pytest.mark.parametrize("noise", [0.0, 0.003])
def test_measurement_on_the_object_itself(tmp_path, model, noise):
    station = Station(build_scene(tmp_path, model=model, measure_on_object=True, bend=0.15 * 0, noise=noise))
    de, mask = errors(station, model, POSES[2])
    assert np.mean(mask == MASK_IN_GAMUT) > 0.5
    assert de.mean() < (0.2 if noise == 0 else 0.4) and de.max() < 1.0


def test_reference_and_numba_inversion_give_the_same_image(station):
    # the numpy reference is a brute force over all tetrahedra: a small image
    a, _ = solve(station, POSES[0], "vivid", scale=0.04, backend="numba")
    b, _ = solve(station, POSES[0], "vivid", scale=0.04, backend="numpy")
    assert (a.mask == 1).any() and (a.mask == 2).any()
    assert np.array_equal(a.mask, b.mask)
    assert np.allclose(np.nan_to_num(a.rgb, nan=-1), np.nan_to_num(b.rgb, nan=-1), atol=1e-5)


def test_glb_mesh_whose_nodes_name_the_materials(tmp_path, model):
    """The same panel as a GLB with one node per material, measured on the object."""
    import trimesh

    from colorstation.geometry.mesh import load_mesh

    path = build_scene(tmp_path, model=model, measure_on_object=True)
    obj = load_mesh(tmp_path / "panel.obj")
    scene = trimesh.Scene()
    for name in ("clay", "primer"):
        faces = obj.faces[obj.groups[name]]
        used, inverse = np.unique(faces, return_inverse=True)
        part = trimesh.Trimesh(obj.vertices[used], inverse.reshape(-1, 3), process=False)
        scene.add_geometry(part, node_name=name, geom_name=f"{name}_mesh")
    scene.export(tmp_path / "panel.glb")
    text = path.read_text().replace('path = "panel.obj"', 'path = "panel.glb"')
    path.write_text(text)
    station = Station(path)
    assert set(np.unique(station.scene.face_material)) == {0, 1}
    de, mask = errors(station, model, POSES[1])
    assert np.mean(mask == MASK_IN_GAMUT) > 0.5
    assert de.mean() < 0.2 and de.max() < 0.6
