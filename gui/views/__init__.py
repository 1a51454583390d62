"""Widgets that show a :class:`gui.model.review.StationModel`: the 2D projector view
(:mod:`.projector_view`), the 3D scene view (OpenGL :mod:`.scene_gl`, software
fallback :mod:`.scene_view`, chosen by :func:`make_scene_view`), the control
panels (:mod:`.review_panel`, :mod:`.pose_panel`) and the projector table
(:mod:`.projector_table`). Each takes the model in its constructor and listens
to its events.
"""

from __future__ import annotations

import os

import numpy as np
from PyQt6.QtGui import QImage
from PyQt6.QtWidgets import QDoubleSpinBox

from colorstation.errors import ColorstationError

SCENE_VIEW_ENV = "COLORSTATION_3D"  # "software" or "opengl" forces the 3D view; unset: OpenGL if it works


def qimage(rgb: np.ndarray) -> QImage:
    """An (h, w, 3) uint8 array as a QImage that owns a copy of the pixels (no colour space,
    so Qt converts nothing)."""
    rgb = np.ascontiguousarray(rgb, dtype=np.uint8)
    h, w, _ = rgb.shape
    return QImage(rgb.data, w, h, 3 * w, QImage.Format.Format_RGB888).copy()


def spin_box(lo: float, hi: float, step: float, decimals: int, *, suffix: str = "", tip: str = "") -> QDoubleSpinBox:
    """A number field of the control panels: ``lo`` … ``hi`` in steps of ``step``, ``decimals`` shown.

    It reports a typed value once it is entered, not digit by digit: typing "1.2" solves
    once, not for "1" and "1." too.
    """
    box = QDoubleSpinBox()
    box.setRange(lo, hi)
    box.setSingleStep(step)
    box.setDecimals(decimals)
    box.setSuffix(suffix)
    box.setKeyboardTracking(False)
    box.setToolTip(tip)
    return box


def make_scene_view(model, display, parent=None):
    """The 3D view of ``model`` (:class:`gui.model.review.StationModel`) under ``display``
    (:class:`gui.model.review.DisplaySettings`): :class:`.scene_gl.GLSceneView` when an OpenGL 4.1
    core context can be made (not on Qt's offscreen platform), else the software
    :class:`.scene_view.SceneView`; ``COLORSTATION_3D=software|opengl`` forces one (a forced
    OpenGL view where no context can be made stays empty; Qt says why on stderr). Needs a
    QApplication."""
    choice = os.environ.get(SCENE_VIEW_ENV, "").strip().lower()
    if choice not in ("", "software", "opengl"):
        raise ColorstationError(
            f"{SCENE_VIEW_ENV}={choice!r}",
            key=SCENE_VIEW_ENV,
            expected="software or opengl (or unset: OpenGL where it works)",
        )
    if choice != "software":
        try:
            from gui.views.scene_gl import GLSceneView, opengl_available
        except ImportError:  # PyQt6 without its OpenGL modules, or no libGL
            if choice == "opengl":
                raise
        else:
            if choice == "opengl" or opengl_available():
                return GLSceneView(model, display, parent)
    from gui.views.scene_view import SceneView

    return SceneView(model, display, parent)
