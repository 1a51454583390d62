"""Raster caster against the ray casters (Embree, numpy reference) on the same pixel rays."""

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import trimesh

from colorstation.geometry import (
    CASTERS,
    EmbreeCaster,
    Intrinsics,
    NumpyCaster,
    load_mesh,
    make_caster,
    mesh_from_arrays,
    pixel_rays,
)
from colorstation.geometry.camera import distort_normalized
from colorstation.geometry.raster import RasterCaster, undistorted_grid
from colorstation.geometry.raster_kernels import curvature_bound
from colorstation.poses import Pose, load_pose, look_at
from colorstation.solve.pixels import cast_pixels

DEMO = Path(__file__).resolve().parents[2] / "measurements" / "demo"
LENS = (-0.15, 0.05, 1.5e-3, -2e-3, 0.01)  # strong barrel, tangential terms: invertible over the image
SMALL = Intrinsics(96, 72, 80.0, 84.0, 47.5, 35.5)  # non-square pixels


@pytest.fixture(scope="module")
def door():
    return load_mesh(DEMO / "door.obj")


def door_intrinsics(distortion=(0.0,) * 5):
    """The demo projector at a quarter of its resolution (350×262)."""
    return Intrinsics(350, 262, 412.5, 412.5, 174.5, 130.875, distortion)


def plane(z=0.0, size=4.0):
    """Square of side ``size`` at height z, two triangles, normal +z by winding."""
    h = size / 2
    return mesh_from_arrays([[-h, -h, z], [h, -h, z], [h, h, z], [-h, h, z]], [[0, 1, 2], [0, 2, 3]])


def combine(*meshes):
    """One mesh of several, faces in the order given."""
    vs, fs, offset = [], [], 0
    for m in meshes:
        vs.append(m.vertices)
        fs.append(m.faces + offset)
        offset += len(m.vertices)
    return mesh_from_arrays(np.concatenate(vs), np.concatenate(fs))


def assert_same_hits(a, b, agree=0.999, rtol=1e-5, normal_atol=1e-5):
    """Same face on ≥ ``agree`` of the pixels; attributes close where the faces agree."""
    same = a.face == b.face
    assert same.mean() >= agree, same.mean()
    hit = same & (a.face >= 0)
    np.testing.assert_allclose(a.distance[hit], b.distance[hit], rtol=rtol)
    np.testing.assert_allclose(a.point[hit], b.point[hit], atol=rtol * np.abs(b.distance[hit]).max())
    np.testing.assert_allclose(a.normal[hit], b.normal[hit], atol=normal_atol)
    np.testing.assert_allclose(a.cos_incidence[hit], b.cos_incidence[hit], atol=1e-5)
    miss = same & (a.face < 0)
    assert np.isinf(a.distance[miss]).all() and np.isnan(a.point[miss]).all()
    assert np.isnan(a.normal[miss]).all() and np.isnan(a.cos_incidence[miss]).all()


def both(mesh, intr, pose, reference=EmbreeCaster):
    return RasterCaster(mesh).cast_image(intr, pose), reference(mesh).cast(*pixel_rays(intr, pose))


@pytest.mark.parametrize("distortion", [(0.0,) * 5, LENS])
def test_door_matches_embree(door, distortion):
    intr = door_intrinsics(distortion)
    raster, embree = both(door, intr, load_pose(DEMO / "pose.json"))
    assert 0.3 < raster.hit.mean() < 0.9
    # Embree's float32 barycentrics move the interpolated normal by up to
    # ~2e-5 where the normals turn fast (the character line); see the next test
    assert_same_hits(raster, embree, normal_atol=5e-5)


def test_door_matches_numpy_reference_to_float64(door):
    intr = door_intrinsics(LENS)
    pose = load_pose(DEMO / "pose.json")
    raster = RasterCaster(door).cast_image(intr, pose)
    pixels = np.random.default_rng(3).choice(np.flatnonzero(raster.hit), 150, replace=False)
    ref = NumpyCaster(door).cast(*pixel_rays(intr, pose, pixels))
    np.testing.assert_array_equal(raster.face[pixels], ref.face)
    np.testing.assert_allclose(raster.distance[pixels], ref.distance, rtol=1e-10)
    np.testing.assert_allclose(raster.normal[pixels], ref.normal, atol=1e-10)
    np.testing.assert_allclose(raster.cos_incidence[pixels], ref.cos_incidence, atol=1e-10)


@pytest.mark.parametrize("normals", [True, False])
@pytest.mark.parametrize("distortion", [(0.0,) * 5, LENS])
def test_sphere_vertex_and_face_normals_match_numpy(normals, distortion):
    s = trimesh.creation.icosphere(subdivisions=2, radius=0.8)
    mesh = mesh_from_arrays(s.vertices, s.faces, vertex_normals=s.vertex_normals if normals else None)
    intr = replace(SMALL, distortion=distortion)
    raster, ref = both(mesh, intr, look_at([0.3, -2.5, 0.4], [0, 0, 0]), NumpyCaster)
    assert 0.2 < raster.hit.mean() < 0.8
    assert_same_hits(raster, ref, agree=0.995, rtol=1e-10, normal_atol=1e-10)
    facets = (
        np.abs(np.einsum("ij,ij->i", raster.normal[raster.hit], mesh.face_normals[raster.face[raster.hit]])) > 1 - 1e-12
    )
    assert facets.all() != normals  # smooth normals differ from the facets'


def test_occluding_box_in_front_of_plane():
    box = trimesh.creation.box(extents=[0.4, 0.4, 0.4])
    box.apply_translation([0.0, 0.0, 0.5])  # top at z = 0.7
    mesh = combine(plane(size=6.0), mesh_from_arrays(box.vertices, box.faces))
    pose = look_at([0.0, 0.0, 3.0], [0.0, 0.0, 0.0], up=(0.0, 1.0, 0.0))
    raster, embree = both(mesh, SMALL, pose)
    assert_same_hits(raster, embree)
    centre = 35 * SMALL.width + 47  # through the box's top face
    assert raster.face[centre] >= 2
    x, y = (47 - SMALL.cx) / SMALL.fx, (35 - SMALL.cy) / SMALL.fy
    np.testing.assert_allclose(raster.distance[centre], 2.3 * np.sqrt(1 + x * x + y * y), rtol=1e-12)
    on_box = raster.face >= 2
    assert 0.02 < on_box.mean() < 0.5 and (raster.face[~on_box] >= 0).all()
    # the z-buffer kept the nearer surface: the plane lies farther along every box pixel
    behind = NumpyCaster(plane(size=6.0)).cast(*pixel_rays(SMALL, pose, np.flatnonzero(on_box)))
    assert (behind.distance > raster.distance[on_box]).all()


@pytest.mark.parametrize("distortion", [(0.0,) * 5, LENS])
def test_mesh_partly_behind_the_lens(distortion):
    # a floor stretching far behind the projector, a wall triangle with one
    # corner behind it and one triangle wholly behind it
    floor = mesh_from_arrays(
        [[0, -20, 0], [20, -20, 0], [0, 40, 0], [-20, -20, 0]], [[0, 1, 2], [0, 2, 3]]
    )  # split along the view direction
    wall = mesh_from_arrays([[-1.0, 2.0, 0.3], [1.5, 2.5, 2.0], [0.8, -1.0, 1.5]], [[0, 1, 2]])
    back = mesh_from_arrays([[0.0, -2.0, 0.2], [0.5, -2.0, 1.0], [-0.5, -2.5, 1.0]], [[0, 1, 2]])
    mesh = combine(floor, wall, back)
    pose = look_at([0.0, 0.0, 0.5], [0.0, 4.0, 0.2])
    assert (pose.world_to_device(mesh.vertices)[:, 2] <= 0).sum() >= 4
    intr = replace(SMALL, distortion=distortion)
    raster, ref = both(mesh, intr, pose, NumpyCaster)
    assert_same_hits(raster, ref, agree=0.995, rtol=1e-10, normal_atol=1e-10)
    assert set(np.unique(raster.face)) == {-1, 0, 1, 2}  # floor, wall, sky; never the back one
    assert_same_hits(raster, EmbreeCaster(mesh).cast(*pixel_rays(intr, pose)), agree=0.995)


@pytest.mark.parametrize("normals", [None, np.array([[0, 0, 1], [0.6, 0, 0.8], [0, 0.6, 0.8], [0, 0, 1.0]])])
def test_back_facing_surface_turns_its_normal_to_the_projector(normals):
    mesh = mesh_from_arrays(plane(size=4.0).vertices, plane(size=4.0).faces, vertex_normals=normals)
    pose = look_at([0.2, 0.1, -2.0], [0.0, 0.0, 0.0])  # below: sees the back of the +z plane
    raster, embree = both(mesh, SMALL, pose)
    assert raster.hit.all()
    assert (raster.normal[:, 2] < 0).all() and (raster.cos_incidence > 0).all()
    directions = pixel_rays(SMALL, pose)[1]
    np.testing.assert_allclose(raster.cos_incidence, -np.einsum("ij,ij->i", directions, raster.normal), atol=1e-12)
    assert_same_hits(raster, embree)


def test_misses_and_degenerate_faces():
    v = [[0, 0, 0], [1, 0, 0], [0, 1, 0], [0.2, 0.2, 0], [0.4, 0.4, 0], [0.6, 0.6, 0]]
    mesh = mesh_from_arrays(v, [[3, 4, 5], [0, 1, 2]])
    caster = RasterCaster(mesh)
    down = caster.cast_image(SMALL, look_at([0.3, 0.3, 1.0], [0.3, 0.3, 0.0], up=(0, 1, 0)))
    assert 0 not in down.face and (down.face == 1).any()
    away = caster.cast_image(SMALL, look_at([0.3, 0.3, 1.0], [0.3, 0.3, 2.0], up=(0, 1, 0)))
    assert (away.face == -1).all() and np.isinf(away.distance).all()
    assert np.isnan(away.point).all() and np.isnan(away.normal).all()
    assert np.isnan(away.cos_incidence).all()


def test_new_poses_and_intrinsics_reuse_one_caster(door):
    caster, embree = RasterCaster(door), EmbreeCaster(door)
    pose = load_pose(DEMO / "pose.json")
    moved = Pose(pose.rotation, pose.position + [0.2, 0.3, -0.1])
    for intr, p in [(door_intrinsics(), pose), (door_intrinsics(LENS), moved), (SMALL, pose)]:
        assert_same_hits(caster.cast_image(intr, p), embree.cast(*pixel_rays(intr, p)), normal_atol=5e-5)


def test_cast_takes_arbitrary_rays_through_embree(door):
    rng = np.random.default_rng(5)
    o = np.array([0.0, -1.5, 0.6])
    d = rng.uniform(-0.3, 0.3, (200, 3)) + [0.0, 1.0, 0.0]
    a, b = make_caster(door, "raster").cast(o, d), EmbreeCaster(door).cast(o, d)
    np.testing.assert_array_equal(a.face, b.face)
    np.testing.assert_array_equal(a.distance, b.distance)


def test_cast_pixels_uses_the_whole_frame_path(door):
    assert "raster" in CASTERS
    intr, pose = door_intrinsics(LENS), load_pose(DEMO / "pose.json")
    materials = np.zeros(door.n_faces, np.int64)
    raster = cast_pixels(make_caster(door, "raster"), materials, intr, pose)
    embree = cast_pixels(make_caster(door, "embree"), materials, intr, pose)
    assert len(np.setxor1d(raster.index, embree.index)) <= 1e-3 * intr.n_pixels
    common, ia, ib = np.intersect1d(raster.index, embree.index, return_indices=True)
    np.testing.assert_allclose(raster.distance[ia], embree.distance[ib], rtol=1e-5)


def test_undistorted_grid_is_cached_read_only():
    q, box = undistorted_grid(door_intrinsics(LENS))
    assert undistorted_grid(door_intrinsics(LENS))[0] is q and not q.flags.writeable
    directions = pixel_rays(door_intrinsics(LENS), Pose(np.eye(3), np.zeros(3)))[1]
    np.testing.assert_allclose(q[:2].T, directions[:, :2] / directions[:, 2:], atol=1e-14)
    np.testing.assert_allclose(q[2], 1 / directions[:, 2], rtol=1e-14)
    np.testing.assert_array_equal(box, [q[0].min(), q[0].max(), q[1].min(), q[1].max()])


@pytest.mark.parametrize("distortion", [LENS, (0.3, -0.2, -4e-3, 3e-3, 0.08)])
def test_curvature_bound_holds(distortion):
    X, Y = 0.6, 0.45
    rng = np.random.default_rng(11)
    p = rng.uniform([-X, -Y], [X, Y], (4000, 2))
    a = rng.uniform(0, np.pi, 4000)
    w = np.column_stack([np.cos(a), np.sin(a)])
    h = 1e-4  # central second difference along w
    plus = distort_normalized(distortion, *(p + h * w).T)
    mid = distort_normalized(distortion, *p.T)
    minus = distort_normalized(distortion, *(p - h * w).T)
    second = np.abs((np.array(plus) - 2 * np.array(mid) + np.array(minus)) / h**2)
    hx, hy = curvature_bound(*distortion, X, Y)
    assert second[0].max() <= hx and second[1].max() <= hy
    assert second[0].max() > 0.1 * hx  # the bound is not vacuous


def test_frames_from_two_threads_do_not_share_scratch(door):
    from concurrent.futures import ThreadPoolExecutor

    caster = RasterCaster(door)
    pose = load_pose(DEMO / "pose.json")
    poses = [Pose(pose.rotation, pose.position + [0.05 * k, 0.0, 0.0]) for k in range(6)]
    serial = [caster.cast_image(door_intrinsics(), p).face for p in poses]
    with ThreadPoolExecutor(2) as pool:
        threaded = list(pool.map(lambda p: caster.cast_image(door_intrinsics(), p).face, poses))
    for a, b in zip(serial, threaded):
        np.testing.assert_array_equal(a, b)
