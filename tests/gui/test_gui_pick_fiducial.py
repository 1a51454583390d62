"""Picking fiducials on the mesh in the 3D view for Projector → Register… (offscreen)."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest
from PyQt6.QtCore import QPointF, Qt

from colorstation.geometry.mesh import mesh_from_arrays
from colorstation.scene import load_scene
from colorstation.simulate.registration import simulate_registration, write_case
from gui.dialogs.register import RegisterWindow
from gui.model.picking import SurfacePicker
from gui.model.review import DisplaySettings, StationModel
from gui.model.surface import OrbitCamera
from gui.views.scene_view import SceneView


def test_picker_hits_a_plane_where_a_hand_computation_says():
    # a 2 × 2 plane at z = 0; the camera 3 units above its centre, looking straight down
    plane = mesh_from_arrays(np.array([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]], float), [[0, 1, 2], [0, 2, 3]])
    camera = OrbitCamera(np.zeros(3), np.array([0.0, 0.0, 1.0]), azimuth=0.0, elevation=89.999, distance=3.0)
    w, h = 400, 300
    picker = SurfacePicker(plane)
    np.testing.assert_allclose(picker.pick(camera, (w / 2, h / 2), w, h), [0, 0, 0], atol=1e-4)
    f = camera.focal_px(w, h)
    _, right, upv, _ = camera.basis()
    point = picker.pick(camera, (w / 2 + 50, h / 2 - 30), w, h)
    # 50 px right and 30 px up at depth 3: 3·50/f along the view's right, 3·30/f along its up
    np.testing.assert_allclose(point, 3 * 50 / f * right + 3 * 30 / f * upv, atol=1e-3)
    assert picker.pick(camera, (0, 0), w, h) is None  # past the plane's corner: a miss


@pytest.fixture
def scene(tmp_path):
    sim = simulate_registration(11, n_files=1)
    return load_scene(write_case(tmp_path, sim, scene_lens=sim.lens)["scene"], require_measurements=False)


def test_click_on_the_mesh_adds_a_named_fiducial_to_the_dialog(qtbot, scene):
    model = StationModel()
    view = SceneView(model, DisplaySettings())
    qtbot.addWidget(view)
    view.resize(480, 360)
    model.station = SimpleNamespace(scene=scene)
    view._on_station(model.station)
    window = RegisterWindow(scene, "main", scene_view=view)
    qtbot.addWidget(window)
    rows = window.table.rowCount()
    # the mesh vertex nearest the eye is visible; click where the view draws it
    eye = view.camera.basis()[0]
    vertex = scene.mesh.vertices[np.argmin(np.linalg.norm(scene.mesh.vertices - eye, axis=1))]
    xy, depth = view.camera.project(vertex[None], view.width(), view.height())
    at = QPointF(*np.round(xy[0])).toPoint()
    qtbot.mouseClick(view, Qt.MouseButton.LeftButton, pos=at)
    assert window.table.rowCount() == rows  # picking is off: a click only orbits
    window.pick_button.setChecked(True)
    assert view.picking
    qtbot.mouseClick(view, Qt.MouseButton.LeftButton, pos=at)
    assert window.table.rowCount() == rows + 1
    name = window.session.names[-1]
    assert name == "pick01" and window.session.current_name == name
    footprint = depth[0] / view.camera.focal_px(view.width(), view.height())  # scene units per screen pixel
    np.testing.assert_allclose(window.session.fiducials[name], vertex, atol=3 * footprint)
    assert window.table.item(rows, 0).text() == name and "pick01 picked" in window.status.text()
    # the cross-hair starts where the current pose puts the new point
    np.testing.assert_allclose(window.session.crosshair, window.session.predicted(name), atol=1e-9)
    window.close()
    assert not view.picking
