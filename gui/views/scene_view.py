"""The software 3D view, the fallback of the OpenGL one (:mod:`gui.views.scene_gl`):
the mock-up, each projector's frustum, and its solved image (gamut mask included)
splatted onto the surface.

Rendered in software (depth-buffered point splats in numpy, see
:mod:`gui.model.surface`; QPainter for the frusta and labels), so it works where no
OpenGL 4.1 core context can be made: on Qt's offscreen platform (tests,
``--screenshot`` without a display) and on PCs without a capable driver.
:func:`gui.views.make_scene_view` chooses; ``COLORSTATION_3D=software`` forces this one.
Drag orbits, Shift+drag pans, the wheel zooms, R resets. While ``picking`` is on
(the registration dialog's *Pick on 3D view*), a click (a press and release
without a drag) casts the view's ray on the mesh and emits ``picked`` with
the point (3,) scene units.
"""

from __future__ import annotations

import time

import numpy as np
from PyQt6.QtCore import QPointF, QRectF, Qt, QTimer, pyqtSignal
from PyQt6.QtGui import QColor, QImage, QLinearGradient, QPainter, QPen
from PyQt6.QtWidgets import QSizePolicy, QWidget

from gui.model.imaging import surface_colours
from gui.model.surface import MAX_SPLATS, OrbitCamera, frustum, sample_surface, shade, splat, splat_radius
from gui.views.plan_overlay import draw_plan_overlay

PROJECTOR_COLOURS = [(255, 196, 0), (0, 190, 255), (140, 230, 120), (255, 120, 90)]
LOST_COLOUR = (230, 40, 40)
CLAY = np.array([168, 160, 150], float)
MIN_REPAINT_MS = 100  # the 3D view follows streaming frames at ≤ 10 Hz; the 2D view at full rate
CLICK_SLOP_PX = 4  # a press and release closer than this is a click (a pick), not a drag


class SceneView(QWidget):
    """Software-rendered 3D view of a :class:`gui.model.review.StationModel`."""

    picked = pyqtSignal(object)  # (3,) mesh point clicked while picking is on

    def __init__(self, model, display, parent=None):
        super().__init__(parent)
        self.model, self.display = model, display
        self.setMinimumSize(240, 180)
        self.setSizePolicy(QSizePolicy.Policy.Expanding, QSizePolicy.Policy.Expanding)
        self.setFocusPolicy(Qt.FocusPolicy.StrongFocus)
        self.camera: OrbitCamera | None = None
        self.surface = None  # (points, normals, spacing) of the mock-up
        self._surface_cache = None  # (camera and size, layer, depth buffer)
        self._drag = None
        self.picking, self._picker, self._press = False, None, None
        self._timer = QTimer(self, singleShot=True, interval=MIN_REPAINT_MS)
        self._timer.timeout.connect(self.update)
        self.render_ms = 0.0
        self.plan_overlay = None  # gui.model.planning.PlanOverlay while Suggest poses… shows one
        model.events.station.connect(self._on_station)
        model.events.frame.connect(lambda name, kind: self.schedule())
        model.events.pose.connect(lambda name: self.schedule())
        model.events.tracking.connect(lambda name: self.schedule())
        for event in (display.events.mode, display.events.de_max):
            event.connect(lambda *_: self.schedule())
        if model.station is not None:
            self._on_station(model.station)

    def _on_station(self, station) -> None:
        scene = station.scene
        self.surface = sample_surface(scene.mesh.vertices, scene.mesh.faces)
        self._surface_cache = None
        self.reset_camera()

    def reset_camera(self) -> None:
        scene = self.model.scene
        if scene is None:
            return
        first = next(iter(scene.projectors.values()), None)
        self.camera = OrbitCamera.looking_at(
            scene.mesh.vertices, scene.ambient.up, None if first is None else first.pose.position
        )
        self.update()

    def schedule(self) -> None:
        """Repaint soon, at most every MIN_REPAINT_MS."""
        if not self._timer.isActive():
            self._timer.start()

    # -- interaction -------------------------------------------------------------
    def mousePressEvent(self, event) -> None:
        self._drag = (event.position(), event.modifiers())
        self._press = event.position()

    def mouseReleaseEvent(self, event) -> None:
        self._drag = None
        press, self._press = self._press, None
        if self.picking and press is not None and (event.position() - press).manhattanLength() < CLICK_SLOP_PX:
            point = self.pick_at(event.position().x(), event.position().y())
            if point is not None:
                self.picked.emit(point)

    def pick_at(self, x: float, y: float):
        """The mesh point (3,) under widget position (x, y) px, or None (a miss, no scene)."""
        from gui.model.picking import SurfacePicker

        scene = self.model.scene
        if scene is None or self.camera is None:
            return None
        if self._picker is None or self._picker.mesh is not scene.mesh:
            self._picker = SurfacePicker(scene.mesh)
        return self._picker.pick(self.camera, (x, y), self.width(), self.height())

    def mouseMoveEvent(self, event) -> None:
        if self._drag is None or self.camera is None:
            return
        start, modifiers = self._drag
        delta = event.position() - start
        self._drag = (event.position(), modifiers)
        if modifiers & Qt.KeyboardModifier.ShiftModifier:
            _, right, upv, _ = self.camera.basis()
            k = self.camera.distance / max(self.height(), 1)
            self.camera.target = self.camera.target - k * delta.x() * right + k * delta.y() * upv
        else:
            self.camera.azimuth -= 0.4 * delta.x()
            self.camera.elevation = float(np.clip(self.camera.elevation + 0.4 * delta.y(), -89, 89))
        self.update()

    def wheelEvent(self, event) -> None:
        if self.camera is not None:
            self.camera.distance *= 0.85 ** (event.angleDelta().y() / 120)
            self.update()

    def keyPressEvent(self, event) -> None:
        if event.key() == Qt.Key.Key_R:
            self.reset_camera()
        else:
            super().keyPressEvent(event)

    # -- rendering ---------------------------------------------------------------
    def paintEvent(self, event) -> None:
        t0 = time.perf_counter()
        p = self._backdrop(self.camera is not None and self.surface is not None, "No scene loaded")
        if p is None:
            return
        w, h = self.width(), self.height()
        layer, zbuffer = (a.copy() for a in self._surface_layer(w, h))
        for name in self.model.projectors:
            self._splat_projector(layer, zbuffer, name, w, h)
        p.drawImage(0, 0, QImage(layer.data, w, h, 4 * w, QImage.Format.Format_RGBA8888))
        self._annotate(p, self._draw_frustum)
        self.render_ms = (time.perf_counter() - t0) * 1e3

    def _backdrop(self, ready: bool, message: str) -> QPainter | None:
        """A painter on the backdrop gradient; None once ``message`` is shown instead (not ``ready``)."""
        p = QPainter(self)
        gradient = QLinearGradient(0, 0, 0, self.height())
        gradient.setColorAt(0, QColor(52, 56, 62))
        gradient.setColorAt(1, QColor(22, 23, 26))
        p.fillRect(self.rect(), gradient)
        if ready:
            return p
        p.setPen(QColor(180, 180, 180))
        p.drawText(self.rect(), Qt.AlignmentFlag.AlignCenter, message)
        p.end()
        return None

    def _annotate(self, p: QPainter, mark) -> None:
        """``mark(p, name, colour, w, h)`` for each projector in its colour, the pose plan's overlay
        when one is shown, then the controls' hint; ends ``p``."""
        w, h = self.width(), self.height()
        for i, name in enumerate(self.model.projectors):
            mark(p, name, PROJECTOR_COLOURS[i % len(PROJECTOR_COLOURS)], w, h)
        if self.plan_overlay is not None:
            intr = self.model.scene.projectors[self.plan_overlay.projector].intrinsics
            draw_plan_overlay(p, self.camera, self.plan_overlay, intr, w, h)
        p.setPen(QColor(150, 150, 150))
        p.drawText(
            QRectF(8, h - 22, w - 16, 18),
            Qt.AlignmentFlag.AlignLeft,
            "drag: orbit · shift+drag: pan · wheel: zoom · R: reset",
        )
        p.end()

    def _light(self) -> np.ndarray:
        """A head light, a little above and to the left of the eye (unit vector)."""
        _, right, upv, forward = self.camera.basis()
        light = -forward + 0.4 * upv - 0.3 * right
        return light / np.linalg.norm(light)

    def _surface_layer(self, w: int, h: int) -> tuple[np.ndarray, np.ndarray]:
        """The shaded mock-up as an RGBA layer and its depth buffer, cached per camera and size
        (streaming frames only redraw the projectors' splats)."""
        c = self.camera
        key = (w, h, c.azimuth, c.elevation, c.distance, c.fov, *c.target)
        if self._surface_cache is None or self._surface_cache[0] != key:
            points, normals, spacing = self.surface
            layer = np.zeros((h, w, 4), np.uint8)
            zbuffer = np.full(h * w, np.inf)
            xy, depth = c.project(points, w, h)
            colours = np.clip(CLAY * shade(normals, self._light())[:, None], 0, 255).astype(np.uint8)
            radius = splat_radius(spacing, float(np.median(depth)), c.focal_px(w, h))
            splat(layer, zbuffer, xy, depth, colours, radius)
            self._surface_cache = (key, layer, zbuffer)
        return self._surface_cache[1], self._surface_cache[2]

    def _splat_projector(self, layer: np.ndarray, zbuffer: np.ndarray, name: str, w: int, h: int) -> None:
        state = self.model.projectors[name]
        solved = state.overlay_frame()
        if solved is None:
            return
        g = solved.geometry
        stride = max(1, int(np.ceil(len(g.index) / MAX_SPLATS)))
        index, points = g.index[::stride], g.point[::stride]
        colours = surface_colours(
            solved.frame, index, self.display.mode, self.model.scene.white.XYZ_n, self.display.de_max
        )
        relief = 0.6 + 0.4 * shade(g.normal[::stride], self._light(), ambient=0.0)  # keeps the shape readable
        colours = (colours * relief[:, None]).astype(np.uint8)
        xy, depth = self.camera.project(points, w, h)
        if len(depth) == 0:
            return
        # the projected image lies on the surface: a bias of a few samples keeps it in front
        fx = self.model.scene.projectors[name].intrinsics.fx * solved.job.scale
        spacing = float(np.median(g.distance)) * stride**0.5 / fx
        radius = splat_radius(spacing, float(np.median(depth)), self.camera.focal_px(w, h))
        splat(layer, zbuffer, xy, depth - 3 * self.surface[2], colours, radius)

    def _draw_frustum(self, p: QPainter, name: str, colour, w: int, h: int) -> None:
        state = self.model.projectors[name]
        spec = self.model.scene.projectors[name]
        solved = state.display_frame()
        if solved is not None and len(solved.geometry.distance):
            depth = float(np.median(solved.geometry.distance))
        else:
            depth = float(np.linalg.norm(self.camera.target - state.pose.position))
        corners, _ = self.camera.project(frustum(spec.intrinsics, state.pose, depth), w, h)
        if not np.all(np.isfinite(corners)):
            return
        lost = state.tracking_lost
        pen = QPen(
            QColor(*(LOST_COLOUR if lost else colour), 190),
            1.5,
            Qt.PenStyle.DashLine if lost else Qt.PenStyle.SolidLine,
        )
        p.setRenderHint(QPainter.RenderHint.Antialiasing, True)
        p.setPen(pen)
        c = QPointF(*corners[0])
        for i in range(1, 5):
            p.drawLine(c, QPointF(*corners[i]))
            p.drawLine(QPointF(*corners[i]), QPointF(*corners[1 + i % 4]))
        p.setBrush(QColor(*(LOST_COLOUR if lost else colour)))
        p.drawEllipse(c, 4, 4)
        label = f"{name} (tracking lost)" if lost else f"{name} · {state.source}"
        p.drawText(c + QPointF(8, -6), label)
