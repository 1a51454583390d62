"""The OpenGL 3D view: choosing it (offscreen, where OpenGL is unavailable), the Qt-free
data it uploads (gui.model.projective), and the view itself rendered under Xvfb in a subprocess
(tests/gl_scene_check.py), checked on its pixels."""

from __future__ import annotations

import ast
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from gl_scene_check import INTRINSICS, POSE, PROBES, SCALE, build, rectangle

from colorstation.errors import ColorstationError
from colorstation.geometry.mesh import mesh_from_arrays
from colorstation.geometry.raycast import make_caster
from colorstation.solve.frame import MASK_FALLBACK, MASK_OFF
from colorstation.solve.pixels import cast_pixels, scaled_intrinsics
from gui.model import imaging
from gui.model.projective import Projection, clip_matrix, frustum_segments, mesh_buffers, projector_images, view_frustum
from gui.model.review import DisplaySettings, StationModel
from gui.model.surface import OrbitCamera, frustum, sample_surface
from gui.views import SCENE_VIEW_ENV, make_scene_view
from gui.views.scene_view import LOST_COLOUR, PROJECTOR_COLOURS, SceneView

CHECK = Path(__file__).parents[1] / "gl_scene_check.py"
ROOT = CHECK.parents[1]


def test_offscreen_the_factory_falls_back_to_the_software_view(qtbot, monkeypatch):
    from gui.views.scene_gl import GLSceneView, opengl_available

    monkeypatch.delenv(SCENE_VIEW_ENV, raising=False)
    assert not opengl_available()  # Qt's offscreen platform has no OpenGL
    view = make_scene_view(StationModel(), DisplaySettings())
    qtbot.addWidget(view)
    assert type(view) is SceneView
    monkeypatch.setenv(SCENE_VIEW_ENV, "opengl")  # forced: the GL widget, even where it cannot draw
    forced = make_scene_view(StationModel(), DisplaySettings())
    qtbot.addWidget(forced)
    assert isinstance(forced, GLSceneView)


def test_the_environment_variable_forces_software_and_is_checked(qtbot, monkeypatch):
    import gui.views.scene_gl as scene_gl

    monkeypatch.setattr(scene_gl, "opengl_available", lambda: True)  # as under a display
    monkeypatch.delenv(SCENE_VIEW_ENV, raising=False)
    auto = make_scene_view(StationModel(), DisplaySettings())
    qtbot.addWidget(auto)
    assert isinstance(auto, scene_gl.GLSceneView)
    monkeypatch.setenv(SCENE_VIEW_ENV, "Software")
    view = make_scene_view(StationModel(), DisplaySettings())
    qtbot.addWidget(view)
    assert type(view) is SceneView
    monkeypatch.setenv(SCENE_VIEW_ENV, "vulkan")
    with pytest.raises(ColorstationError, match="software or opengl"):
        make_scene_view(StationModel(), DisplaySettings())


def test_projective_module_is_qt_free():
    tree = ast.parse((ROOT / "gui" / "model" / "projective.py").read_text())
    imported = [a.name for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names]
    imported += [n.module for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)]
    assert not [m for m in imported if m and "Qt" in m]


def test_clip_matrix_puts_points_where_the_orbit_camera_projects_them():
    rng = np.random.default_rng(3)
    points = rng.uniform(-1, 1, (50, 3))
    camera = OrbitCamera(np.zeros(3), np.array([0.0, 0, 1]), azimuth=30.0, elevation=20.0, distance=6.0)
    w, h = 640, 400
    clip = np.c_[points, np.ones(len(points))] @ clip_matrix(camera, w, h, points).T.astype(np.float64)
    ndc = clip[:, :3] / clip[:, 3:]
    xy = np.c_[(ndc[:, 0] + 1) * w / 2, (1 - ndc[:, 1]) * h / 2]
    expected, depth = camera.project(points, w, h)
    assert np.allclose(xy, expected, atol=1e-3)
    assert np.all(np.abs(ndc[:, 2]) < 1)  # inside the near and far planes
    assert np.all(np.diff(ndc[np.argsort(depth), 2]) > 0)  # nearer is smaller in the depth buffer


def test_mesh_buffers_with_and_without_vertex_normals():
    vertices = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0.5]])
    faces = np.array([[0, 1, 2], [1, 3, 2]])
    flat, index = mesh_buffers(SimpleNamespace(vertices=vertices, faces=faces))
    assert flat.shape == (6, 6) and flat.dtype == np.float32 and list(index) == list(range(6))
    assert np.allclose(flat[:3, 3:], [0, 0, 1]) and np.allclose(flat[:, :3], vertices[faces].reshape(-1, 3))
    assert np.allclose(np.linalg.norm(flat[:, 3:], axis=1), 1)
    normals = np.tile([0.0, 0, 1], (4, 1))
    smooth, index = mesh_buffers(SimpleNamespace(vertices=vertices, faces=faces, vertex_normals=normals))
    assert smooth.shape == (4, 6) and index.dtype == np.uint32 and list(index) == [0, 1, 2, 1, 3, 2]


def _solved():
    """The check scene's frame as a SolvedFrame stand-in, its station and its ray caster."""
    station, frame, geometry, caster = build()
    job = SimpleNamespace(scale=SCALE, pose=POSE)
    return SimpleNamespace(job=job, frame=frame, geometry=geometry), station, caster


def test_projector_images_are_the_2d_image_and_the_engines_hit_distances():
    solved, station, _ = _solved()
    frame, geometry = solved.frame, solved.geometry
    XYZ_n = station.scene.white.XYZ_n
    rgba, distance = projector_images(solved, "drive", XYZ_n, True, 10.0)
    assert rgba.shape == (*frame.mask.shape, 4) and distance.dtype == np.float32
    assert np.array_equal(rgba[..., :3], imaging.compose(frame, "drive", XYZ_n, SCALE, True, 10.0))
    assert np.array_equal(rgba[..., 3] == 0, frame.mask == MASK_OFF)
    assert np.allclose(distance.reshape(-1)[geometry.index], geometry.distance)
    off = np.setdiff1d(np.arange(distance.size), geometry.index)
    assert off.size > 0 and np.all(np.isinf(distance.reshape(-1)[off]))
    assert (frame.mask == MASK_FALLBACK).any()


def test_the_shaders_projection_maps_each_hit_back_onto_its_pixel():
    solved, _, _ = _solved()
    g = solved.geometry
    projection = Projection.of(INTRINSICS, solved)
    assert projection.intrinsics[0] == pytest.approx(INTRINSICS.fx * SCALE)
    assert projection.distortion[0] != 0  # the check scene's lens is distorted
    uv, distance = projection.pixels(g.point)
    assert np.allclose(uv, np.c_[g.index % g.width, g.index // g.width], atol=1e-3)
    assert np.allclose(distance, g.distance, rtol=1e-6)


def _engine_visible(caster, centre, points) -> np.ndarray:
    """Points (n, 3) the engine's ray cast reaches from ``centre`` unhidden."""
    rays = points - centre
    hits = caster.cast(np.tile(centre, (len(points), 1)), rays)
    return hits.distance >= np.linalg.norm(rays, axis=1) * (1 - 1e-6)


def test_the_occlusion_rule_agrees_with_the_engines_ray_cast():
    solved, station, caster = _solved()
    _, distance = projector_images(solved, "drive", station.scene.white.XYZ_n, True, 10.0)
    projection = Projection.of(INTRINSICS, solved)
    mesh = station.scene.mesh
    points, normals, _ = sample_surface(mesh.vertices, mesh.faces, 20000)
    lit = projection.lights(distance, points, normals)
    uv, _ = projection.pixels(points)
    inside = np.all((uv > -0.5) & (uv < [distance.shape[1] - 0.5, distance.shape[0] - 0.5]), axis=1)
    visible = _engine_visible(caster, POSE.position, points) & inside
    assert 0.3 < lit.mean() < 0.9 and (inside & ~visible).sum() > 200  # some of the floor is in shadow
    assert np.mean(lit != visible) < 0.005  # only at silhouettes, within a pixel
    probes = np.array([PROBES[k] for k in ("lit", "occluder", "shadow", "outside")])
    assert list(projection.lights(distance, probes, np.tile([0.0, 0, 1], (4, 1)))) == [True, True, False, False]


@pytest.mark.parametrize("tilt", [60, 75])
def test_oblique_faces_stay_lit(tilt):
    """A floor tilted away from the projector: incidence up to ~80°, where a point's range
    differs from its pixel's hit distance by several footprints."""
    a = np.radians(tilt)
    vertices, faces = rectangle(np.zeros(2), (3.0, 0.6), 0.0, 12)
    mesh = mesh_from_arrays(
        vertices @ np.array([[np.cos(a), 0, -np.sin(a)], [0, 1, 0], [np.sin(a), 0, np.cos(a)]]), faces
    )
    caster = make_caster(mesh, "embree")
    geometry = cast_pixels(caster, np.zeros(mesh.n_faces, np.int64), scaled_intrinsics(INTRINSICS, SCALE), POSE)
    solved = SimpleNamespace(
        job=SimpleNamespace(scale=SCALE, pose=POSE),
        geometry=geometry,
        frame=SimpleNamespace(mask=np.zeros((geometry.height, geometry.width), np.uint8)),
    )
    distance = np.full(geometry.size, np.inf, np.float32)
    distance[geometry.index] = geometry.distance
    projection = Projection.of(INTRINSICS, solved)
    points, normals, _ = sample_surface(mesh.vertices, mesh.faces, 20000)
    uv, _ = projection.pixels(points)
    u, v = np.floor(np.clip(np.nan_to_num(uv, nan=-1.0), -1, geometry.width) + 0.5).astype(int).T
    inside = (u >= 0) & (u < geometry.width) & (v >= 0) & (v < geometry.height)
    # points whose nearest pixel hits the floor (not those beside its silhouette)
    on = np.flatnonzero(inside)[np.isfinite(distance[v[inside] * geometry.width + u[inside]])]
    assert len(on) > 5000
    rays = points[on] - POSE.position
    assert np.min(np.abs(np.sum(rays * normals[on], axis=1)) / np.linalg.norm(rays, axis=1)) < 0.25
    lit = projection.lights(distance.reshape(geometry.height, geometry.width), points[on], normals[on])
    assert lit.mean() > 0.999


def test_frustum_segments_are_the_eight_edges_with_their_lengths():
    corners = view_frustum(INTRINSICS, POSE, 2.0, np.zeros(3))
    assert np.allclose(corners, frustum(INTRINSICS, POSE, 2.0))
    assert np.allclose(view_frustum(INTRINSICS, POSE, None, np.array([0.0, 0, -1])), frustum(INTRINSICS, POSE, 3.0))
    lines = frustum_segments(corners)
    assert lines.shape == (16, 4)
    assert np.allclose(lines[0::2, 3], 0)
    lengths = np.linalg.norm(lines[1::2, :3] - lines[0::2, :3], axis=1)
    assert np.allclose(lines[1::2, 3], lengths, rtol=1e-5)
    assert np.allclose(lines[0:8:2, :3], corners[0])  # four edges from the projector's centre


def _window(image: np.ndarray, xy, radius: int) -> np.ndarray:
    x, y = (int(round(c)) for c in xy)
    return image[y - radius : y + radius + 1, x - radius : x + radius + 1].reshape(-1, 3).astype(float)


def _magenta(pixels: np.ndarray) -> np.ndarray:
    """The out-of-gamut colour, relief-shaded and hatched on black (a scaled (255, 0, 200))."""
    r, g, b = pixels.T
    return (g < 20) & (r > 50) & (np.abs(r / 255 - b / 200) < 0.08)


def _clay(pixels: np.ndarray) -> np.ndarray:
    """The shaded mock-up (a scaled (168, 160, 150))."""
    r, g, b = pixels.T
    return (r > 50) & (np.abs(r / 168 - g / 160) < 0.05) & (np.abs(r / 168 - b / 150) < 0.05)


def _colour(pixels: np.ndarray, colour) -> np.ndarray:
    return np.all(np.abs(pixels - np.array(colour)) < 30, axis=1)


def test_the_opengl_view_projects_the_mask_with_the_engines_occlusion(tmp_path):
    if shutil.which("xvfb-run") is None:
        pytest.skip("xvfb-run not installed")
    from PIL import Image

    env = {k: v for k, v in os.environ.items() if k != SCENE_VIEW_ENV}
    env["QT_QPA_PLATFORM"] = "xcb"
    out = tmp_path / "gl.png"
    run = subprocess.run(
        ["xvfb-run", "-a", "-s", "-screen 0 1280x1024x24", sys.executable, str(CHECK), str(out)],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert run.returncode == 0, f"exit {run.returncode}\n{run.stdout}\n{run.stderr}"
    result = json.loads(out.with_suffix(".json").read_text())
    assert result["interaction"] == {"orbit": True, "pan": True, "zoom": True, "reset": True}
    probes = result["probes"]
    image = np.asarray(Image.open(out).convert("RGB"))
    for name in ("lit", "occluder"):  # lit by the projector: its hatched mask on the surface
        window = _window(image, probes[name], 6)
        assert _magenta(window).sum() >= 15, name
        assert not _clay(window).any(), name
    for name in ("shadow", "outside"):  # hidden from the projector by the occluder / outside its image
        window = _window(image, probes[name], 6)
        assert not _magenta(window).any(), name
        assert _clay(window).mean() > 0.9, name
    yellow = PROJECTOR_COLOURS[0]
    for i in range(1, 5):
        assert _colour(_window(image, probes[f"edge{i}"], 3), yellow).any(), f"frustum edge {i}"
    lost = np.asarray(Image.open(tmp_path / "gl-lost.png").convert("RGB")).reshape(-1, 3).astype(float)
    assert _colour(lost, LOST_COLOUR).sum() > 100  # dashed red frustum, red label
    assert not _colour(lost, yellow).any()
    assert _magenta(_window(lost.reshape(image.shape), probes["lit"], 6)).sum() >= 15  # the frozen frame stays
