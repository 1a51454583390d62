"""Interreflection and other projectors' black: kernels against references, then the corner end to end.

The end-to-end truth is colorstation.simulate.interreflection (independent
elements and form factors), lit by the project's projector simulator.
"""

import numpy as np
import pytest
from corner_factory import POSES, build_corner, crease_distance, truth_Lab

from colorstation.colorimetry import delta_E
from colorstation.errors import SceneError
from colorstation.scene import load_scene
from colorstation.simulate.projector import ProjectorModel
from colorstation.solve.frame import SolveOptions
from colorstation.station import Station
from colorstation.stray.flux import _ranks, accumulate_flux, accumulate_flux_reference
from colorstation.stray.formfactors import (
    form_factor_matrix,
    point_triangle_form_factor,
    point_triangle_form_factor_reference,
)
from colorstation.stray.patches import (
    build_patches,
    interpolate_receivers,
    interpolate_receivers_reference,
    patch_of_hits,
)

SCALE = 0.25
TRI = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 1.0], [0.0, 1.0, 1.0]])


@pytest.mark.parametrize(
    "x, n",
    [
        ((0.2, 0.2, 0.0), (0.0, 0.0, 1.0)),
        ((0.3, 0.3, 1.2), (0.3, 0.2, -1.0)),  # the triangle crosses the receiver's horizon: clipped
        ((2.0, -1.0, 0.5), (-0.5, 0.4, 0.3)),
    ],
)
def test_point_to_triangle_form_factor_matches_quadrature(x, n):
    x, n = np.array(x), np.array(n) / np.linalg.norm(n)
    exact = point_triangle_form_factor(x, n, TRI)
    assert exact > 0
    assert exact == pytest.approx(point_triangle_form_factor_reference(x, n, TRI, m=96), rel=2e-3)


def test_a_triangle_behind_the_receiver_or_edge_on_sends_nothing():
    assert point_triangle_form_factor(np.array([0.2, 0.2, 2.0]), np.array([0.0, 0.0, 1.0]), TRI) == 0.0
    assert point_triangle_form_factor(np.array([0.0, 0.0, 1.0]), np.array([1.0, 0.0, 0.0]), TRI) == 0.0


def _square():
    V = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]], float)
    F = np.array([[0, 1, 2], [1, 3, 2]])
    return V, F, np.tile([0.0, 0.0, 1.0], (2, 1))


def test_patches_cover_the_mesh_and_interpolate_linear_fields_exactly():
    V, F, N = _square()
    p = build_patches(V, F, -N, np.array([[0.3, 0.4, 2.0]]))
    assert p.area.sum() == pytest.approx(1.0)
    assert np.allclose(p.normal, [0, 0, 1])  # turned to the projector's side
    rng = np.random.default_rng(0)
    pts = np.column_stack([rng.random((200, 2)), np.zeros(200)])
    face = np.where(pts[:, 0] + pts[:, 1] < 1, 0, 1)
    field = p.receiver_point @ np.array([[1.0, 2.0], [-3.0, 0.5], [0.0, 0.0]])
    got = interpolate_receivers(face, pts, p.frames, p.level, p.receiver_offset, field)
    assert np.allclose(got, interpolate_receivers_reference(face, pts, p.frames, p.level, p.receiver_offset, field))
    assert np.allclose(
        got, pts @ np.array([[1.0, 2.0], [-3.0, 0.5], [0.0, 0.0]]), atol=1e-3
    )  # receivers sit 1e-3·h inside
    inside = patch_of_hits(face, pts, p.frames, p.level, p.patch_offset)
    for k, q in zip(inside, pts):
        T = p.triangle[k]
        b = np.linalg.solve(np.column_stack([T[1] - T[0], T[2] - T[0]])[:2], (q - T[0])[:2])
        assert b.min() > -1e-9 and b.sum() < 1 + 1e-9


def test_form_factor_matrix_agrees_with_the_pointwise_form_factors():
    V = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1], [1, 0, 1]], float)
    F = np.array([[0, 1, 2], [0, 1, 3], [1, 4, 3]])
    normals = np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]])
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    p = build_patches(V, F, normals, np.array([[0.4, 0.5, 0.6]]))
    radius = np.linalg.norm(p.triangle - p.centroid[:, None], axis=2).max(axis=1)
    rows = np.arange(p.n_patches)
    visible = np.ones((p.n_patches, p.n_patches), dtype=bool)
    M = form_factor_matrix(
        p.receiver_point,
        p.receiver_normal,
        p.receiver_patch,
        p.triangle,
        p.centroid,
        p.normal,
        p.area,
        radius,
        rows,
        visible,
    )
    rng = np.random.default_rng(3)
    # the quadrature reference is good only away from the crease (the x axis)
    clear = np.flatnonzero(np.hypot(p.receiver_point[:, 1], p.receiver_point[:, 2]) > 0.25)
    for r in rng.choice(clear, 20, replace=False):
        x, n = p.receiver_point[r], p.receiver_normal[r]
        want = [
            0.0 if q == p.receiver_patch[r] else point_triangle_form_factor_reference(x, n, p.triangle[q], m=24)
            for q in range(p.n_patches)
        ]
        assert np.sum(M[r]) == pytest.approx(np.sum(want), rel=0.02, abs=1e-4)
    assert np.all(M.sum(axis=1) <= 1.0 + 1e-6)  # no receiver sees more than its hemisphere


def test_flux_accumulation_matches_the_reference():
    rng = np.random.default_rng(1)
    nodes = [np.array([0.0, 0.2, 0.5, 1.0])] * 3
    L_c = rng.random((4, 4, 4, 5))
    u = rng.random((300, 3)) * 1.1 - 0.05
    weight = rng.random(300)
    patch = rng.integers(0, 7, 300)
    a, b = np.zeros((7, 5)), np.zeros((7, 5))
    accumulate_flux(u, weight, patch, *nodes, L_c, a)
    accumulate_flux_reference(u, weight, patch, *nodes, L_c, b)
    assert np.allclose(a, b, rtol=1e-10)


def test_centroids_sharing_a_pixel_are_solved_in_separate_passes():
    # a frame holds one drive per pixel: the n-th centroid in a pixel goes to pass n
    assert _ranks(np.array([5, 3, 5, 5, 3, 9])).tolist() == [0, 0, 1, 2, 1, 0]
    assert _ranks(np.array([], dtype=np.int64)).size == 0


def test_bounces_are_checked_with_the_key_named(tmp_path):
    path = build_corner(tmp_path, bounces=2)
    assert load_scene(path).interreflection.bounces == 2
    path.write_text(path.read_text().replace("bounces = 2", "bounces = -1"))
    with pytest.raises(SceneError, match="interreflection.bounces"):
        load_scene(path)


@pytest.fixture(scope="module")
def model():
    return ProjectorModel.default()


def _errors(station, model, pose, truth_bounces=6, step=29):
    geometry = station.geometry("main", pose, SCALE)
    frame = station.solve("main", "sand", SolveOptions(), geometry=geometry)
    rows = np.arange(0, geometry.index.size, step)
    Lab = truth_Lab(station.scene, model, {"main": (pose, SCALE, frame.rgb)}, geometry, rows, bounces=truth_bounces)
    de = delta_E(Lab, frame.desired_Lab.reshape(-1, 3)[geometry.index[rows]])
    return de, crease_distance(geometry.point[rows]) < 0.12


@pytest.mark.parametrize("pose", POSES[:2], ids=["pose0", "pose1"])
def test_the_corner_shows_its_colours_with_interreflection(tmp_path, model, pose):
    station = Station(build_corner(tmp_path, bounces=2))
    de, near = _errors(station, model, pose)
    assert de[near].mean() < 0.5 and de[~near].mean() < 0.35
    assert np.percentile(de, 99) < 1.2


def test_without_the_bounces_the_corner_is_visibly_wrong(tmp_path, model):
    station = Station(build_corner(tmp_path, bounces=0))
    de, near = _errors(station, model, POSES[0])
    assert de[near].mean() > 2.0 and de[~near].mean() > 1.0


def test_a_projector_that_shows_black_is_part_of_the_light(tmp_path, model):
    """The spare projector is not solved; its black reaches the corner and is compensated."""
    station = Station(build_corner(tmp_path, bounces=0, extra_projector=True))
    de, _ = _errors(station, model, POSES[0], truth_bounces=0)
    geometry = station.geometry("main", POSES[0], SCALE)
    black = station.stray.black_XYZ("main", geometry, ["spare"])
    assert np.mean(black[:, 1] > 0) > 0.5  # the spare sees most of what main lights
    assert de.mean() < 0.25 and np.percentile(de, 99) < 0.6
