"""The OpenGL 3D view: the mock-up, each projector's frustum, and its displayed frame
(gamut mask included) projected onto the surface.

The mesh is uploaded once per station and shaded like the software view (two-sided
Lambert + ambient under a head light). Each projector's displayed frame
(``state.display_frame()``) is projected onto it by projective texturing through the
projector's intrinsics at the frame's resolution, OpenCV distortion included, from the
pose the frame was solved at: the 2D view's image as a texture, and each pixel's
ray-hit distance from the engine's own ray cast as a second one, so a fragment takes
the image only where the engine found that pixel hitting it (:mod:`gui.model.projective`).
Where projectors overlap, the later one in the scene is drawn. Frusta are GL lines,
hidden behind the mock-up; the labels are QPainter text on top.

Needs an OpenGL 4.1 core context (:func:`opengl_available`): Qt's offscreen platform
has none, and :func:`gui.views.make_scene_view` then picks the software
:class:`gui.views.scene_view.SceneView`. Shaders: ``shaders/*.glsl`` next to this file;
programs, buffers and textures are made in :mod:`gui.views.gl_objects`.
Interaction as the software view: drag orbits, Shift+drag pans, the wheel zooms, R resets.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from PyQt6.QtCore import QPointF, Qt, QTimer, pyqtSignal
from PyQt6.QtGui import QColor, QMatrix3x3, QMatrix4x4, QPainter, QVector3D, QVector4D
from PyQt6.QtOpenGL import QOpenGLTexture
from PyQt6.QtOpenGLWidgets import QOpenGLWidget
from PyQt6.QtWidgets import QSizePolicy

from gui.model.projective import (
    DEPTH_TOLERANCE_PX,
    MIN_COS_INCIDENCE,
    Projection,
    clip_matrix,
    frustum_segments,
    mesh_buffers,
    projector_images,
    view_frustum,
)
from gui.views.gl_objects import (
    GL_ALIASED_LINE_WIDTH_RANGE,
    GL_DEPTH_BUFFER_BIT,
    GL_DEPTH_TEST,
    GL_LEQUAL,
    GL_LINES,
    GL_TRIANGLES,
    GL_UNSIGNED_INT,
    destroy,
    gl_functions,
    opengl_available,
    program,
    surface_format,
    texture,
    vertex_array,
)
from gui.views.scene_view import CLAY, LOST_COLOUR, MIN_REPAINT_MS, PROJECTOR_COLOURS, SceneView

__all__ = ["GLSceneView", "opengl_available"]  # gui.views.make_scene_view asks this module

AMBIENT = 0.28  # as gui.model.surface.shade
LINE_WIDTH = 1.5  # frustum lines, logical pixels (where the driver draws wide lines; else 1)
DASHES = 24  # dash periods along a frustum edge of a projector whose tracking is lost


class GLSceneView(QOpenGLWidget):
    """OpenGL 3D view of a :class:`gui.model.review.StationModel` ``model`` under the
    :class:`gui.model.review.DisplaySettings` ``display`` (mode, overlay, heat-map ΔE max)."""

    # the software view's camera, throttle, mouse handling, backdrop and labels, unchanged
    reset_camera = SceneView.reset_camera
    schedule = SceneView.schedule
    mousePressEvent = SceneView.mousePressEvent
    mouseReleaseEvent = SceneView.mouseReleaseEvent
    mouseMoveEvent = SceneView.mouseMoveEvent
    wheelEvent = SceneView.wheelEvent
    pick_at = SceneView.pick_at
    picked = pyqtSignal(object)
    _light = SceneView._light
    _backdrop = SceneView._backdrop
    _annotate = SceneView._annotate

    def __init__(self, model, display, parent=None):
        super().__init__(parent)
        self.setFormat(surface_format())
        self.model, self.display = model, display
        self.setMinimumSize(240, 180)
        self.setSizePolicy(QSizePolicy.Policy.Expanding, QSizePolicy.Policy.Expanding)
        self.setFocusPolicy(Qt.FocusPolicy.StrongFocus)
        self.camera = None
        self.error: str | None = None  # why the GL content cannot be drawn
        self.render_ms = 0.0
        self.plan_overlay = None  # gui.model.planning.PlanOverlay while Suggest poses… shows one
        self._drag = None
        self.picking, self._picker, self._press = False, None, None
        self._gl = None  # functions, programs, mesh vertex array: made in initializeGL
        self._mesh = None  # (vertex data, indices) of the station's mesh, uploaded on the next paint
        self._textures: dict[str, _Uploaded] = {}  # per projector, its displayed frame on the GPU
        self._timer = QTimer(self, singleShot=True, interval=MIN_REPAINT_MS)
        self._timer.timeout.connect(self.update)
        model.events.station.connect(self._on_station)
        model.events.frame.connect(lambda name, kind: self.schedule())
        for event in (
            model.events.pose,
            model.events.tracking,
            model.events.split,
            display.events.mode,
            display.events.overlay,
            display.events.de_max,
        ):
            event.connect(lambda *_: self.schedule())
        if model.station is not None:
            self._on_station(model.station)

    def _on_station(self, station) -> None:
        self._mesh = mesh_buffers(station.scene.mesh)
        self.reset_camera()

    def keyPressEvent(self, event) -> None:
        if event.key() == Qt.Key.Key_R:
            self.reset_camera()
        else:
            super().keyPressEvent(event)

    # -- GL resources ------------------------------------------------------------
    def initializeGL(self) -> None:
        self._gl, self._textures = None, {}
        functions = gl_functions(self.context())
        if functions is None:
            fmt = self.context().format()
            self.error = f"OpenGL {fmt.majorVersion()}.{fmt.minorVersion()}: the 3D view needs 4.1 core"
            return
        try:
            surface = program("surface.vert.glsl", "surface.frag.glsl")
            lines = program("frustum.vert.glsl", "frustum.frag.glsl")
        except RuntimeError as exc:
            self.error = f"OpenGL shaders: {exc}"
            return
        low, high = functions.glGetFloatv(GL_ALIASED_LINE_WIDTH_RANGE)
        self._gl = {
            "f": functions,
            "surface": surface,
            "lines": lines,
            "mesh": None,
            "count": 0,
            "frusta": vertex_array(lines, np.zeros((16, 4), np.float32), ((0, 0, 3), (1, 3, 1))),
            "line_width": float(np.clip(LINE_WIDTH * self.devicePixelRatioF(), low, high)),
        }
        self.context().aboutToBeDestroyed.connect(self._release)
        if self.model.station is not None:  # a new context (the widget moved): upload again
            self._mesh = mesh_buffers(self.model.scene.mesh)

    def _release(self) -> None:
        """Free the GL objects while their context is still there."""
        self.makeCurrent()
        self._drop_textures(list(self._textures))
        if self._gl is not None:
            for arrays in (self._gl["mesh"], self._gl["frusta"]):
                if arrays is not None:
                    destroy(arrays)
        self._gl = None
        self.doneCurrent()

    def _drop_textures(self, names) -> None:
        for name in names:
            uploaded = self._textures.pop(name)
            uploaded.image.destroy()
            uploaded.distance.destroy()

    def _upload_mesh(self) -> None:
        if self._gl["mesh"] is not None:
            destroy(self._gl["mesh"])
        data, indices = self._mesh
        self._gl["mesh"] = vertex_array(self._gl["surface"], data, ((0, 0, 3), (1, 3, 3)), indices)
        self._gl["count"] = len(indices)
        self._mesh = None
        self._drop_textures(list(self._textures))

    def _projector_textures(self, name: str) -> _Uploaded | None:
        """The textures of the projector's displayed frame, uploaded again when the frame or
        the display settings change; None while it has no frame."""
        solved = self.model.projectors[name].display_frame()
        if solved is None:
            return None
        d = self.display
        settings = (d.mode, d.overlay, d.de_max)
        cached = self._textures.get(name)
        if cached is not None and cached.solved is solved and cached.settings == settings:
            return cached
        if cached is not None:
            self._drop_textures([name])
        image, distance = projector_images(solved, d.mode, self.model.scene.white.XYZ_n, d.overlay, d.de_max)
        hits = solved.geometry.distance
        self._textures[name] = _Uploaded(
            solved,
            settings,
            texture(image),
            texture(distance),
            Projection.of(self.model.scene.projectors[name].intrinsics, solved),
            float(np.median(hits)) if len(hits) else None,
        )
        return self._textures[name]

    # -- rendering ---------------------------------------------------------------
    def paintGL(self) -> None:
        t0 = time.perf_counter()
        p = self._backdrop(self._gl is not None and self.camera is not None, self.error or "No scene loaded")
        if p is None:
            return
        p.beginNativePainting()
        try:
            self._draw(self.width(), self.height())
        finally:
            p.endNativePainting()
        self._annotate(p, self._label)
        self.render_ms = (time.perf_counter() - t0) * 1e3  # CPU side: the GPU finishes later

    def _draw(self, w: int, h: int) -> None:
        """The GL part: clay pass, one pass per projector with a frame, frusta."""
        gl = self._gl
        f, surface = gl["f"], gl["surface"]
        if self._mesh is not None:
            self._upload_mesh()
        self._drop_textures([n for n in self._textures if n not in self.model.projectors])
        uploaded = {name: self._projector_textures(name) for name in self.model.projectors}
        frusta = {
            name: view_frustum(
                self.model.scene.projectors[name].intrinsics,
                state.pose,
                None if uploaded[name] is None else uploaded[name].median_distance,
                self.camera.target,
            )
            for name, state in self.model.projectors.items()
        }
        vertices = self.model.scene.mesh.vertices
        bounds = np.vstack([vertices.min(axis=0), vertices.max(axis=0), *frusta.values()])
        clip = QMatrix4x4(*clip_matrix(self.camera, w, h, bounds).ravel().tolist())
        f.glClear(GL_DEPTH_BUFFER_BIT)
        f.glEnable(GL_DEPTH_TEST)
        f.glDepthFunc(GL_LEQUAL)  # projector passes redraw the clay pass's depths exactly
        surface.bind()
        surface.setUniformValue("u_clip_from_world", clip)
        surface.setUniformValue("u_light", QVector3D(*self._light()))
        surface.setUniformValue("u_clay", QVector3D(*(CLAY / 255)))
        surface.setUniformValue("u_ambient", AMBIENT)
        surface.setUniformValue("u_tolerance", DEPTH_TOLERANCE_PX)
        surface.setUniformValue("u_min_cos", MIN_COS_INCIDENCE)
        surface.setUniformValue("u_image", 0)
        surface.setUniformValue("u_distance", 1)
        surface.setUniformValue("u_projected", 0)
        vao = gl["mesh"][0]
        vao.bind()
        f.glDrawElements(GL_TRIANGLES, gl["count"], GL_UNSIGNED_INT, None)
        surface.setUniformValue("u_projected", 1)
        for textures in filter(None, uploaded.values()):
            textures.image.bind(0)
            textures.distance.bind(1)
            projection = textures.projection
            surface.setUniformValue("u_device_from_world", QMatrix3x3(projection.device_from_world.ravel().tolist()))
            surface.setUniformValue("u_centre", QVector3D(*projection.centre))
            surface.setUniformValue("u_intrinsics", QVector4D(*projection.intrinsics))
            surface.setUniformValue("u_distortion", QVector4D(*projection.distortion[:4]))
            surface.setUniformValue("u_k3", projection.distortion[4])
            f.glDrawElements(GL_TRIANGLES, gl["count"], GL_UNSIGNED_INT, None)
        vao.release()
        surface.release()
        self._draw_frusta(clip, frusta)
        f.glDisable(GL_DEPTH_TEST)

    def _draw_frusta(self, clip: QMatrix4x4, frusta: dict) -> None:
        """Each projector's frustum (``frusta``: name → (5, 3) world points) as lines in its
        colour, dashed red while its tracking is lost."""
        if not frusta:
            return
        f, lines = self._gl["f"], self._gl["lines"]
        vao, (buffer,) = self._gl["frusta"]
        data = np.vstack([frustum_segments(corners) for corners in frusta.values()])
        vao.bind()
        buffer.bind()
        buffer.allocate(data, data.nbytes)
        lines.bind()
        lines.setUniformValue("u_clip_from_world", clip)
        f.glLineWidth(self._gl["line_width"])
        for i, (name, corners) in enumerate(frusta.items()):
            lost = self.model.projectors[name].tracking_lost
            colour = LOST_COLOUR if lost else PROJECTOR_COLOURS[i % len(PROJECTOR_COLOURS)]
            lines.setUniformValue("u_colour", QVector4D(*(np.array(colour) / 255), 1.0))
            edge = float(np.linalg.norm(corners[1] - corners[0]))
            lines.setUniformValue("u_dash", edge / DASHES if lost else 0.0)
            f.glDrawArrays(GL_LINES, 16 * i, 16)
        lines.release()
        vao.release()

    def _label(self, p: QPainter, name: str, colour, w: int, h: int) -> None:
        """The projector's centre as a dot and its name and pose source (QPainter, on top)."""
        state = self.model.projectors[name]
        xy, _ = self.camera.project(state.pose.position[None], w, h)
        if not np.all(np.isfinite(xy)):
            return
        lost = state.tracking_lost
        c = QPointF(*xy[0])
        p.setRenderHint(QPainter.RenderHint.Antialiasing, True)
        p.setPen(QColor(*(LOST_COLOUR if lost else colour), 190))
        p.setBrush(QColor(*(LOST_COLOUR if lost else colour)))
        p.drawEllipse(c, 4, 4)
        p.drawText(c + QPointF(8, -6), f"{name} (tracking lost)" if lost else f"{name} · {state.source}")


@dataclass
class _Uploaded:
    """A projector's frame on the GPU: ``solved`` and the display ``settings`` (mode,
    overlay, ΔE max) it was made for, its image and hit-distance textures, its
    :class:`gui.model.projective.Projection`, and the median hit distance (scene units; None
    without hits) that the frustum is drawn to."""

    solved: object
    settings: tuple
    image: QOpenGLTexture
    distance: QOpenGLTexture
    projection: Projection
    median_distance: float | None
