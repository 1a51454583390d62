"""Render the OpenGL 3D view of a known scene to a PNG (run under a display, e.g. Xvfb).

``python tests/gl_scene_check.py OUT.png`` writes OUT.png (the view's framebuffer),
OUT-lost.png (the same after the projector's tracking is lost) and OUT.json: the screen
positions (pixels, y down) of probe points and whether the mouse, wheel and R moved the
camera as they should, for tests/test_gui_scene_gl.py to assert on.

The scene: a 3 × 1.2 m floor (z = 0) and, 0.5 m above it, a 0.3 m square that hides part
of the floor from a projector 2 m up, whose image reaches past the floor's near and far
edges (those pixels hit nothing). The projector's frame (320 × 240 px at preview scale
0.25, with some barrel distortion) is the engine's ray cast of that mesh, every hit pixel
out of gamut with black drive: the 2D view's image is a magenta hatch and outline on black.
Probes: a floor point the projector lights, the occluder's top (lit), the centre of the
occluder's shadow on the floor and a floor point outside the image (both clay), and the
midpoints of the frustum's four edges from the projector's centre.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np

from colorstation.geometry.camera import Intrinsics
from colorstation.geometry.mesh import mesh_from_arrays
from colorstation.geometry.raycast import make_caster
from colorstation.poses import look_at
from colorstation.solve.frame import MASK_FALLBACK, MASK_OFF
from colorstation.solve.pixels import cast_pixels, scaled_intrinsics

SIZE = (640, 480)  # the view, pixels
SCALE = 0.25
INTRINSICS = Intrinsics(1280, 960, 1200.0, 1200.0, 639.5, 479.5, (-0.08, 0.01, 0.0, 0.0, 0.0))
POSE = look_at((0.0, 0.0, 2.0), (0.0, 0.0, 0.0), up=(0, 1, 0))
OCCLUDER = (np.array([0.3, 0.2]), 0.15, 0.5)  # centre (x, y), half side, height (m)
PROBES = {
    "lit": (-0.5, -0.3, 0.0),
    "occluder": (0.3, 0.2, 0.5),
    "shadow": (0.4, 0.2667, 0.0),
    "outside": (1.35, 0.0, 0.0),
}


def rectangle(centre, half, z: float, n: int):
    """An n × n grid of quads (two triangles each) over a rectangle of half sides ``half``
    (x, y) at height z."""
    s = np.linspace(-1, 1, n + 1)
    X, Y = np.meshgrid(centre[0] + half[0] * s, centre[1] + half[1] * s, indexing="ij")
    vertices = np.stack([X, Y, np.full_like(X, z)], -1).reshape(-1, 3)
    i, j = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
    a = (i * (n + 1) + j).ravel()
    b, c, d = a + n + 1, a + n + 2, a + 1
    return vertices, np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)])


def build():
    """The check scene: (station with its ``scene``, frame, PixelGeometry of the frame, the
    embree caster of the mesh)."""
    floor_v, floor_f = rectangle(np.zeros(2), (1.5, 0.6), 0.0, 12)
    occ_v, occ_f = rectangle(OCCLUDER[0], (OCCLUDER[1], OCCLUDER[1]), OCCLUDER[2], 2)
    mesh = mesh_from_arrays(np.vstack([floor_v, occ_v]), np.vstack([floor_f, occ_f + len(floor_v)]))
    caster = make_caster(mesh, "embree")
    geometry = cast_pixels(caster, np.zeros(mesh.n_faces, np.int64), scaled_intrinsics(INTRINSICS, SCALE), POSE)
    h, w = geometry.height, geometry.width
    mask = np.full(h * w, MASK_OFF, np.uint8)
    mask[geometry.index] = MASK_FALLBACK
    frame = SimpleNamespace(
        mask=mask.reshape(h, w),
        rgb=np.zeros((h, w, 3), np.float32),
        achieved_Lab=np.zeros((h, w, 3), np.float32),
        delta_E=np.zeros((h, w), np.float32),
    )
    projector = SimpleNamespace(intrinsics=INTRINSICS, pose=POSE, tracking=None)
    scene = SimpleNamespace(
        name="GL check",
        source=Path("gl-check.toml"),
        variants={"v": {}},
        mesh=mesh,
        projectors={"main": projector},
        ambient=SimpleNamespace(up=np.array([0.0, 0, 1])),
        white=SimpleNamespace(XYZ_n=np.array([96.42, 100.0, 82.49])),
    )
    return SimpleNamespace(scene=scene), frame, geometry, caster


def main(out: Path) -> int:
    """Render, save OUT.png, OUT-lost.png (tracking lost) and OUT.json; 0 on success, else
    non-zero with the reason on stderr (3: the factory gave no OpenGL view)."""
    from PyQt6.QtWidgets import QApplication

    from gui.model.jobs import SolvedFrame
    from gui.model.review import DisplaySettings, StationModel
    from gui.model.surface import OrbitCamera, frustum
    from gui.views import make_scene_view
    from gui.views.scene_gl import GLSceneView

    app = QApplication.instance() or QApplication([sys.argv[0]])
    station, frame, geometry, caster = build()
    model, display = StationModel(), DisplaySettings(mode="drive")
    model.set_preview_scale(SCALE)
    model.set_station(station)
    model.accept_frame(SolvedFrame(model.job("main", "preview"), frame, geometry, {}, 0.0, 1.0))
    view = make_scene_view(model, display)
    if not isinstance(view, GLSceneView):
        print(f"the factory gave {type(view).__name__}, not the OpenGL view", file=sys.stderr)
        return 3
    view.resize(*SIZE)
    view.show()
    # from the far side of the occluder, so that its shadow on the floor is in sight
    view.camera = OrbitCamera(
        np.array([0.1, 0.0, 0.2]), np.array([0.0, 0, 1]), azimuth=-56.0, elevation=50.0, distance=5.5
    )
    app.processEvents()
    images = {out: view.grabFramebuffer()}
    model.set_tracking_lost("main", True)
    images[out.with_name(out.stem + "-lost.png")] = view.grabFramebuffer()
    if view.error:
        print(view.error, file=sys.stderr)
        return 4
    for path, image in images.items():
        if not image.save(str(path)):
            print(f"cannot write {path}", file=sys.stderr)
            return 2
    points = {name: np.array(p) for name, p in PROBES.items()}
    corners = frustum(INTRINSICS, POSE, float(np.median(geometry.distance)))  # as the view draws it
    points.update({f"edge{i}": (corners[0] + corners[i]) / 2 for i in range(1, 5)})
    eye = view.camera.basis()[0]
    for name, p in points.items():  # a probe hidden from the view's eye would test nothing
        if caster.cast(eye, (p - eye)[None]).distance[0] < np.linalg.norm(p - eye) - 1e-6:
            print(f"probe {name} is hidden from the view", file=sys.stderr)
            return 5
    image = images[out]
    xy, _ = view.camera.project(np.array(list(points.values())), image.width(), image.height())
    probes = {name: [float(x), float(y)] for name, (x, y) in zip(points, xy)}
    out.with_suffix(".json").write_text(
        json.dumps({"size": [image.width(), image.height()], "probes": probes, "interaction": interact(view)})
    )
    return 0


def interact(view) -> dict:
    """Whether a drag orbits, a Shift+drag pans, the wheel zooms and R resets the camera."""
    from PyQt6.QtCore import QPoint, QPointF, Qt
    from PyQt6.QtGui import QWheelEvent
    from PyQt6.QtTest import QTest

    from gui.model.surface import OrbitCamera

    def drag(modifier=Qt.KeyboardModifier.NoModifier):
        QTest.mousePress(view, Qt.MouseButton.LeftButton, modifier, QPoint(300, 200))
        QTest.mouseMove(view, QPoint(340, 230))
        QTest.mouseRelease(view, Qt.MouseButton.LeftButton, modifier, QPoint(340, 230))

    def state(c):
        return np.array([c.azimuth, c.elevation, c.distance, *c.target])

    before = state(view.camera)
    drag()
    orbited = state(view.camera)
    drag(Qt.KeyboardModifier.ShiftModifier)
    panned = state(view.camera)
    view.wheelEvent(
        QWheelEvent(
            QPointF(300, 200),
            QPointF(300, 200),
            QPoint(0, 0),
            QPoint(0, 120),
            Qt.MouseButton.NoButton,
            Qt.KeyboardModifier.NoModifier,
            Qt.ScrollPhase.NoScrollPhase,
            False,
        )
    )
    zoomed = state(view.camera)
    QTest.keyClick(view, Qt.Key.Key_R)
    scene = view.model.scene
    home = OrbitCamera.looking_at(scene.mesh.vertices, scene.ambient.up, POSE.position)
    return {
        "orbit": bool(np.all(orbited[:2] != before[:2]) and np.array_equal(orbited[2:], before[2:])),
        "pan": bool(np.array_equal(panned[:3], orbited[:3]) and np.any(panned[3:] != orbited[3:])),
        "zoom": bool(zoomed[2] < panned[2]),
        "reset": bool(np.allclose(state(view.camera), state(home))),
    }


if __name__ == "__main__":
    sys.exit(main(Path(sys.argv[1])))
