"""Projector → Register…: placing with keys and mouse, live fit, misplaced point, check mode, Apply."""

from __future__ import annotations

import json

import numpy as np
import pytest
from PyQt6.QtCore import QPointF, Qt

from colorstation.errors import RegistrationError
from colorstation.geometry.camera import undistort_normalized
from colorstation.poses import load_pose, look_at, projector_from_target
from colorstation.scene import load_scene
from colorstation.simulate.registration import simulate_registration, write_case
from gui.dialogs.register import RegisterWindow
from gui.model.registration import RegistrationSession


@pytest.fixture
def case(tmp_path):
    sim = simulate_registration(11, n_files=1)
    files = write_case(tmp_path, sim, scene_lens=sim.lens)
    return sim, load_scene(files["scene"], require_measurements=False)


def _place_all(session, sim, names=None):
    s = sim.sets[0]
    for k, name in enumerate(s.names):
        if names is None or name in names:
            session.select(session.names.index(name))
            session.set_crosshair(s.uv[k])
            session.place()


def test_session_fits_live_and_names_the_misplaced_point(case):
    sim, scene = case
    session = RegistrationSession(scene, "main")
    s = sim.sets[0]
    _place_all(session, sim, s.names[:5])
    assert session.result is None and "fit starts at 6" in session.summary()
    _place_all(session, sim)
    (label, name) = sim.misplaced[0]
    assert [m.split(" ")[0] for m in session.messages()] == [name]
    rows = {r["name"]: r for r in session.rows()}
    assert rows[name]["used"] is False and rows[name]["residual_px"] > 5
    np.testing.assert_allclose(session.result.fit.poses[0].position, sim.poses[0].position, atol=0.01)


def test_cross_hair_is_predistorted_and_starts_at_the_prediction(case):
    sim, scene = case
    session = RegistrationSession(scene, "main", pose=sim.poses[0])
    np.testing.assert_allclose(session.crosshair, session.predicted(session.names[0]))
    session.set_crosshair((150.0, 120.0))  # near a corner, where the barrel lens bends most
    horizontal, vertical = session.crosshair_lines()
    lens = session.intrinsics
    for arm, axis in ((horizontal, 1), (vertical, 0)):
        assert np.min(np.linalg.norm(arm - session.crosshair, axis=1)) < 1e-6  # through the cross-hair
        x, y = undistort_normalized(lens.distortion, (arm[:, 0] - lens.cx) / lens.fx, (arm[:, 1] - lens.cy) / lens.fy)
        ideal = (x, y)[axis]
        np.testing.assert_allclose(ideal, ideal[0], atol=1e-9)  # straight on the object
        chord = 0.5 * (arm[0] + arm[-1])
        assert np.linalg.norm(arm[len(arm) // 2] - chord) > 0.1  # bent in the image (more than a fine step)


def test_check_markers_are_the_fiducials_not_placed(case):
    sim, scene = case
    session = RegistrationSession(scene, "main")
    _place_all(session, sim, sim.sets[0].names[:10])
    markers = dict(session.check_markers())
    assert set(markers) == set(sim.sets[0].names[10:])


def test_a_scene_without_fiducials_is_refused(case, tmp_path):
    sim, scene = case
    text = scene.source.read_text().split("[fiducials]")[0]
    scene.source.write_text(text)
    with pytest.raises(RegistrationError, match="fiducials.*at least 6"):
        RegistrationSession(load_scene(scene.source, require_measurements=False), "main")


def test_dialog_keys_mouse_place_and_apply(qtbot, case):
    sim, scene = case
    window = RegisterWindow(scene, "main")
    qtbot.addWidget(window)
    window.show()
    session = window.session
    start = session.crosshair.copy()
    qtbot.keyClick(window, Qt.Key.Key_Right)
    qtbot.keyClick(window, Qt.Key.Key_Down, Qt.KeyboardModifier.ShiftModifier)
    np.testing.assert_allclose(session.crosshair, start + [1.0, 0.1], atol=1e-9)
    assert f"u {start[0] + 1:.1f}" in window.position.text()
    # the mouse on the projector's output puts the cross-hair where it is pressed
    window.output.resize(400, 300)
    qtbot.mouseClick(window.output, Qt.MouseButton.LeftButton, pos=QPointF(120, 80).toPoint())
    dpr = window.output.devicePixelRatioF()
    np.testing.assert_allclose(session.crosshair, [120 * dpr, 80 * dpr], atol=1.0)
    s = sim.sets[0]
    assert not window.apply_button.isEnabled()
    for k, name in enumerate(s.names):
        window._select(session.names.index(name))
        session.set_crosshair(s.uv[k])
        qtbot.keyClick(window, Qt.Key.Key_Return)
    assert sim.misplaced[0][1] in window.warning.text() and "place it again" in window.warning.text()
    assert window.apply_button.isEnabled()
    window.check.setChecked(True)
    assert window.output.check_mode
    window.output.grab()  # paints cross-hair, placements and markers without error
    window.apply()
    out = scene.source.parent / "registration-main"
    report = json.loads((out / "report.json").read_text())
    assert [p["name"] for p in report["points"] if not p["used"]] == [sim.misplaced[0][1]]
    assert (out / "register.csv").exists() and (out / "registration.html").exists()
    pose = load_pose(scene.source.parent / "pose.json")
    np.testing.assert_allclose(pose.position, session.result.fit.poses[0].position)
    assert (scene.source.parent / "pose.json.bak").exists()
    assert "written:" in window.status.text()


def test_apply_at_a_tracked_pose_stores_the_eq1_transform(qtbot, case):
    sim, scene = case
    target = look_at(sim.poses[0].position + [0.05, 0.1, 0.25], [0.2, 0.0, 0.3])
    window = RegisterWindow(scene, "main", body_pose=lambda: target)
    qtbot.addWidget(window)
    _place_all(window.session, sim)
    window.apply()
    out = scene.source.parent / "registration-main"
    offset = load_pose(out / "register.target_to_projector.json")
    again = projector_from_target(target, offset)  # eq. 2 from the tracked target: the registered pose
    np.testing.assert_allclose(again.position, window.session.result.fit.poses[0].position, atol=1e-9)
    report = json.loads((out / "report.json").read_text())
    assert report["files"][0]["target_to_projector"] == "register.target_to_projector.json"
    assert "eq. 1" in window.status.text()


def test_register_from_the_app_without_fiducials_reports_why(qtbot):
    from test_gui_models import FakeStation, fake_split

    from gui.app import MainWindow

    w = MainWindow(station_factory=lambda path: FakeStation(path), split_solver=fake_split)
    qtbot.addWidget(w)
    w.open_scene("fake/scene.toml")
    qtbot.waitUntil(lambda: w.model.scene is not None and w.tabs.count() == 2, timeout=5000)
    w.model.scene.fiducials = {}
    errors = []
    w.model.events.error.connect(errors.append)
    w._register()
    assert errors and "cannot register" in errors[0] and "fiducials" in errors[0]
    assert not w.findChildren(RegisterWindow)
    assert w._tracked_target("left") is None  # no tracking receiver running
    w.close()


def test_apply_with_a_solved_lens_writes_the_scenes_lens_file(qtbot, case):
    sim, scene = case
    lens_file = scene.source.parent / "lens.json"
    lens_file.write_text(json.dumps({"fx": 1700.0, "fy": 1700.0, "cx": 700.0, "cy": 540.0, "resolution": [1400, 1050]}))
    text = scene.source.read_text()
    start = text.index("intrinsics = {")
    text = text[:start] + 'intrinsics = "lens.json"' + text[text.index("\n", start) :]
    scene.source.write_text(text.replace("\ndistortion = [", "\n# distortion = ["))
    scene = load_scene(scene.source, require_measurements=False)
    assert scene.projectors["main"].intrinsics.fx == 1700.0
    session = RegistrationSession(scene, "main")
    session.set_solve_intrinsics(True)
    _place_all(session, sim)
    paths = session.apply()
    assert paths["scene lens"] == lens_file and (scene.source.parent / "lens.json.bak").exists()
    again = load_scene(scene.source, require_measurements=False).projectors["main"].intrinsics
    assert again.fx == pytest.approx(session.result.fit.intrinsics.fx)
    assert again.distortion == pytest.approx(session.result.fit.intrinsics.distortion)
