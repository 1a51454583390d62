"""Ray casting: Embree against the numpy reference, and both against geometry."""

import numpy as np
import pytest
import trimesh

from colorstation.errors import SceneError
from colorstation.geometry import CASTERS, EmbreeCaster, Intrinsics, make_caster, mesh_from_arrays, pixel_rays
from colorstation.poses import look_at

BACKENDS = sorted(CASTERS)


def plane(z=0.0, size=4.0, offset=(0.0, 0.0)):
    """Square of side ``size`` at height z, two triangles, normal +z by winding."""
    h = size / 2
    x0, y0 = offset
    v = [[x0 - h, y0 - h, z], [x0 + h, y0 - h, z], [x0 + h, y0 + h, z], [x0 - h, y0 + h, z]]
    return mesh_from_arrays(v, [[0, 1, 2], [0, 2, 3]])


def sphere(radius=1.0, subdivisions=4, normals=True):
    s = trimesh.creation.icosphere(subdivisions=subdivisions, radius=radius)
    return mesh_from_arrays(s.vertices, s.faces, vertex_normals=s.vertex_normals if normals else None)


def stored_rays(n=400, seed=7):
    """Fixed rays from a ring of origins at radius 3 toward jittered points near the centre."""
    rng = np.random.default_rng(seed)
    phi = rng.uniform(0, 2 * np.pi, n)
    origins = np.column_stack([3 * np.cos(phi), 3 * np.sin(phi), rng.uniform(-1, 1, n)])
    targets = rng.uniform(-1.2, 1.2, (n, 3))
    return origins, targets - origins


@pytest.mark.parametrize("backend", BACKENDS)
def test_plane_analytic_distance_and_incidence(backend):
    caster = make_caster(plane(z=0.25, size=20.0), backend)
    theta = np.radians([0.0, 30.0, 60.0, 80.0])
    d = np.column_stack([np.sin(theta), np.zeros(4), -np.cos(theta)])
    o = np.array([0.1, -0.3, 1.25])
    hits = caster.cast(o, d)
    np.testing.assert_allclose(hits.distance, 1.0 / np.cos(theta), rtol=1e-6)
    np.testing.assert_allclose(hits.cos_incidence, np.cos(theta), atol=1e-6)
    np.testing.assert_allclose(hits.normal, [[0, 0, 1]] * 4, atol=1e-7)
    np.testing.assert_allclose(hits.point[:, 2], 0.25, atol=1e-6)
    np.testing.assert_allclose(hits.point, o + hits.distance[:, None] * d, atol=1e-12)


@pytest.mark.parametrize("backend", BACKENDS)
def test_sphere_analytic_distance(backend):
    r = 0.8
    mesh = sphere(r, subdivisions=5, normals=True)
    o = np.array([0.0, -3.0, 0.0])
    rng = np.random.default_rng(1)
    # impact parameter b: true sphere distance = 3 − sqrt(r² − b²), normal = radial
    b = rng.uniform(0, 0.7, 50)
    a = rng.uniform(0, 2 * np.pi, 50)
    target = np.column_stack([b * np.cos(a), np.zeros(50), b * np.sin(a)])
    d = target - o
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    t_true = -(o @ d.T) - np.sqrt((o @ d.T) ** 2 - (o @ o - r * r))
    hits = make_caster(mesh, backend).cast(o, d)
    # facets lie inside the sphere by up to δ (along their normal): along a ray
    # that is at most δ / cos(incidence) farther than the true sphere
    delta = r - np.abs(np.einsum("ij,ij->i", mesh.face_normals, mesh.vertices[mesh.faces[:, 0]])).min()
    cos_true = np.sqrt(1 - (b / r) ** 2)
    error = hits.distance - t_true
    assert np.all(error >= -1e-6) and np.all(error <= delta / cos_true + 1e-6)
    assert error.max() > delta / 4  # the bound is not vacuous
    radial = hits.point / np.linalg.norm(hits.point, axis=1, keepdims=True)
    np.testing.assert_allclose(hits.normal, radial, atol=2e-3)  # smooth vertex normals
    np.testing.assert_allclose(hits.cos_incidence, np.einsum("ij,ij->i", -d, radial), atol=2e-3)


@pytest.mark.parametrize("backend", BACKENDS)
def test_misses(backend):
    hits = make_caster(plane(), backend).cast([0, 0, 1], [[0, 0, 1], [1, 0, 0], [0, 0, -1]])
    np.testing.assert_array_equal(hits.face[:2], [-1, -1])
    np.testing.assert_array_equal(hits.hit, [False, False, True])
    assert np.isinf(hits.distance[:2]).all()
    assert np.isnan(hits.point[:2]).all() and np.isnan(hits.normal[:2]).all()
    assert np.isnan(hits.cos_incidence[:2]).all()


@pytest.mark.parametrize("backend", BACKENDS)
def test_vertex_normal_interpolation_follows_embree_barycentrics(backend):
    # distinct normals at the three corners; hit = (1−u−v)·v0 + u·v1 + v·v2
    n = np.array([[0, 0, 1], [0.6, 0, 0.8], [0, 0.6, 0.8]])
    mesh = mesh_from_arrays([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 2]], vertex_normals=n)
    u, v = 0.2, 0.5
    target = np.array([u, v, 0.0])
    hits = make_caster(mesh, backend).cast(target + [0, 0, 2], [[0, 0, -1]])
    expected = (1 - u - v) * n[0] + u * n[1] + v * n[2]
    np.testing.assert_allclose(hits.normal[0], expected / np.linalg.norm(expected), atol=1e-6)
    np.testing.assert_allclose(hits.point[0], target, atol=1e-6)


@pytest.mark.parametrize("backend", BACKENDS)
def test_back_side_normal_faces_the_ray(backend):
    n = np.array([[0, 0, 1], [0.6, 0, 0.8], [0, 0.6, 0.8]])
    for vn in (None, n):
        mesh = mesh_from_arrays([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 2]], vertex_normals=vn)
        hits = make_caster(mesh, backend).cast([0.25, 0.25, -1.0], [[0, 0.2, 1.0]])
        assert hits.face[0] == 0
        assert hits.normal[0, 2] < 0  # flipped toward the origin below
        assert hits.cos_incidence[0] > 0
        np.testing.assert_allclose(hits.cos_incidence[0], -np.dot(hits.normal[0], [0, 0.2, 1.0] / np.hypot(0.2, 1)))


def test_backends_agree_on_stored_rays():
    mesh = sphere(1.0, subdivisions=3)
    o, d = stored_rays()
    a = make_caster(mesh, "embree").cast(o, d)
    b = make_caster(mesh, "numpy").cast(o, d)
    assert 0.3 < a.hit.mean() < 0.95  # the set exercises hits and misses
    np.testing.assert_array_equal(a.face, b.face)
    hit = a.hit
    np.testing.assert_allclose(a.distance[hit], b.distance[hit], rtol=1e-5)
    np.testing.assert_allclose(a.normal[hit], b.normal[hit], atol=1e-5)
    np.testing.assert_allclose(a.cos_incidence[hit], b.cos_incidence[hit], atol=1e-5)


def test_embree_precision_far_from_origin_and_threads():
    # a scene placed 10 km away: re-centring keeps float32 sub-micrometre
    mesh = plane(z=0.5, size=2.0, offset=(1e4, -1e4))
    o, d = pixel_rays(
        Intrinsics(200, 150, 150.0, 150.0, 99.5, 74.5), look_at([1e4 + 0.3, -1e4 - 0.2, 2.5], [1e4, -1e4, 0.5])
    )
    one = EmbreeCaster(mesh, threads=1).cast(o, d)
    many = EmbreeCaster(mesh, threads=2)
    many_hits = many.cast(np.repeat(o, 10, axis=0), np.repeat(d, 10, axis=0))  # > one tile
    ref = make_caster(mesh, "numpy").cast(o, d)
    np.testing.assert_array_equal(one.face, ref.face)
    np.testing.assert_allclose(one.point[one.hit][:, 2], 0.5, atol=1e-6)
    np.testing.assert_allclose(one.distance[one.hit], ref.distance[ref.hit], rtol=1e-6)
    np.testing.assert_array_equal(many_hits.face, np.repeat(one.face, 10))
    np.testing.assert_array_equal(many_hits.distance, np.repeat(one.distance, 10))


def test_degenerate_faces_are_never_hit():
    v = [[0, 0, 0], [1, 0, 0], [0, 1, 0], [0.2, 0.2, 0], [0.4, 0.4, 0], [0.6, 0.6, 0]]
    mesh = mesh_from_arrays(v, [[3, 4, 5], [0, 1, 2]])
    np.testing.assert_array_equal(mesh.face_normals[0], [0, 0, 0])
    for backend in BACKENDS:
        hits = make_caster(mesh, backend).cast([0.4, 0.4, 1], [[0, 0, -1]])
        assert hits.face[0] == 1


def test_bad_input():
    with pytest.raises(SceneError, match="unknown ray-casting backend"):
        make_caster(plane(), "optix")
    caster = make_caster(plane(), "numpy")
    with pytest.raises(SceneError, match="non-zero"):
        caster.cast([0, 0, 1], [[0, 0, 0]])
    with pytest.raises(SceneError, match="origins"):
        caster.cast(np.zeros((2, 3)), np.ones((3, 3)))
