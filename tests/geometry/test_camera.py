"""Pinhole model: pixel rays, forward projection, OpenCV distortion."""

import numpy as np
import pytest

import colorstation.geometry.pinhole as pinhole
from colorstation.errors import SceneError
from colorstation.geometry import Intrinsics, pixel_rays, project_points
from colorstation.geometry.camera import distort_normalized, project_points_reference, undistort_normalized
from colorstation.poses import Pose, look_at

LENS = (-0.28, 0.09, 0.0012, -0.0008, -0.012)


def intrinsics(distortion=(0, 0, 0, 0, 0)):
    return Intrinsics(140, 105, 165.0, 160.0, 69.5, 52.5, distortion)


POSE = look_at([0.3, -2.0, 0.5], [0.0, 0.0, 0.2])


def test_K_and_pixel_order():
    intr = intrinsics()
    np.testing.assert_array_equal(intr.K, [[165, 0, 69.5], [0, 160, 52.5], [0, 0, 1]])
    o, d = pixel_rays(intr, Pose(np.eye(3), [0, 0, 0]))
    assert o.shape == d.shape == (140 * 105, 3)
    np.testing.assert_allclose(np.linalg.norm(d, axis=1), 1.0)
    # index v*width + u: pixel (u=3, v=2) is ray 2*140+3 and goes along K⁻¹[3, 2, 1]
    expected = np.array([(3 - 69.5) / 165, (2 - 52.5) / 160, 1.0])
    np.testing.assert_allclose(d[2 * 140 + 3], expected / np.linalg.norm(expected))
    # x right, y down: u grows -> x grows, v grows -> y grows
    assert d[1, 0] > d[0, 0] and d[140, 1] > d[0, 1]


def test_principal_ray_is_pose_z_axis():
    for distortion in ((0, 0, 0, 0, 0), LENS):
        o, d = pixel_rays(intrinsics(distortion), POSE, np.array([[69.5, 52.5]]))
        np.testing.assert_allclose(d[0], POSE.rotation[:, 2], atol=1e-12)
        np.testing.assert_allclose(o[0], POSE.position)


def test_flat_indices_and_pairs_agree():
    intr = intrinsics(LENS)
    _, d_all = pixel_rays(intr, POSE)
    idx = np.array([0, 139, 140, 5000, 140 * 105 - 1])
    _, d_idx = pixel_rays(intr, POSE, idx)
    _, d_uv = pixel_rays(intr, POSE, np.column_stack([idx % 140, idx // 140]).astype(float))
    np.testing.assert_allclose(d_idx, d_all[idx])
    np.testing.assert_allclose(d_uv, d_all[idx])


@pytest.mark.parametrize("distortion", [(0, 0, 0, 0, 0), LENS])
def test_round_trip_project_pixel_rays(distortion):
    intr = intrinsics(distortion)
    o, d = pixel_rays(intr, POSE)
    depth_along = np.linspace(0.5, 3.0, len(d))
    uv, depth = project_points(intr, POSE, o + depth_along[:, None] * d)
    v, u = np.divmod(np.arange(len(d)), 140)
    np.testing.assert_allclose(uv, np.column_stack([u, v]), atol=1e-8)
    assert np.all(depth > 0)


def test_distortion_golden_value():
    # hand evaluation of the OpenCV model at (x, y) = (0.3, -0.2)
    x, y = 0.3, -0.2
    r2 = 0.13
    c = 1 - 0.28 * r2 + 0.09 * r2**2 - 0.012 * r2**3
    xd = x * c + 2 * 0.0012 * x * y - 0.0008 * (r2 + 2 * x * x)
    yd = y * c + 0.0012 * (r2 + 2 * y * y) + 2 * -0.0008 * x * y
    got = distort_normalized(LENS, np.array([x]), np.array([y]))
    np.testing.assert_allclose(np.concatenate(got), [xd, yd], rtol=0, atol=1e-15)
    back = undistort_normalized(LENS, np.array([xd]), np.array([yd]))
    np.testing.assert_allclose(np.concatenate(back), [x, y], rtol=0, atol=1e-12)


def test_undistortion_converges_to_tolerance():
    xd, yd = np.meshgrid(np.linspace(-0.45, 0.45, 91), np.linspace(-0.35, 0.35, 71))
    x, y = undistort_normalized(LENS, xd.ravel(), yd.ravel())
    rx, ry = distort_normalized(LENS, x, y)
    assert max(np.abs(rx - xd.ravel()).max(), np.abs(ry - yd.ravel()).max()) <= 1e-12


def test_folding_distortion_raises():
    # k1 strongly negative: x_d(x) peaks near x = 0.58 at ~0.38, larger x_d has no pre-image
    with pytest.raises(SceneError, match="cannot be inverted"):
        undistort_normalized((-1.0, 0, 0, 0, 0), np.array([0.1, 0.6]), np.array([0.0, 0.0]))


def test_points_behind_are_nan():
    intr = intrinsics()
    ahead = POSE.position + POSE.rotation[:, 2]
    behind = POSE.position - POSE.rotation[:, 2]
    uv, depth = project_points(intr, POSE, np.array([ahead, behind]))
    np.testing.assert_allclose(uv[0], [69.5, 52.5])
    assert np.isnan(uv[1]).all()
    np.testing.assert_allclose(depth, [1.0, -1.0])


@pytest.mark.parametrize("n", [pinhole.NUMPY_BELOW + 7])
def test_the_pinhole_kernel_projects_as_the_numpy_model(n):
    """Without distortion the numba pass gives the numpy model's pixels to the bit, NaN behind the lens included."""
    intr = intrinsics()
    rng = np.random.default_rng(3)
    # in the device frame: ahead (z 1…3, a wide field), every fifth behind the lens
    device = np.column_stack([rng.normal(0, 0.8, n), rng.normal(0, 0.8, n), rng.uniform(1.0, 3.0, n)])
    device[::5, 2] *= -1
    points = POSE.position + device @ POSE.rotation.T
    uv, depth = pinhole.pinhole_project(intr, POSE, points)
    assert np.array_equal(project_points(intr, POSE, points)[0], uv, equal_nan=True)
    uv_ref, depth_ref = project_points_reference(intr, POSE, points)
    assert np.isnan(uv[::5]).all() and np.isfinite(uv[1::5]).all()
    assert np.array_equal(uv, uv_ref, equal_nan=True) and np.array_equal(depth, depth_ref)


@pytest.mark.parametrize(
    "kwargs, key",
    [
        ({"width": 0}, "width"),
        ({"height": 10.5}, "height"),
        ({"fx": -1.0}, "fx"),
        ({"cy": float("nan")}, "cy"),
        ({"distortion": (0, 0, 0)}, "distortion"),
    ],
)
def test_invalid_intrinsics(kwargs, key):
    args = {"width": 10, "height": 10, "fx": 10.0, "fy": 10.0, "cx": 4.5, "cy": 4.5} | kwargs
    with pytest.raises(SceneError) as info:
        Intrinsics(**args)
    assert info.value.key == key


def test_bad_pixels_rejected():
    with pytest.raises(SceneError, match="out of range"):
        pixel_rays(intrinsics(), POSE, np.array([140 * 105]))
    with pytest.raises(SceneError, match="not understood"):
        pixel_rays(intrinsics(), POSE, np.zeros((3, 3)))
