"""Widgets that show a :class:`gui.models.StationModel`: the 2D projector view
(:mod:`.projector_view`), the 3D scene view (:mod:`.scene_view`), the control
panels (:mod:`.review_panel`, :mod:`.pose_panel`) and the projector table
(:mod:`.projector_table`). Each takes the model in its constructor and listens
to its events.
"""

from __future__ import annotations

import numpy as np
from PyQt6.QtGui import QImage


def qimage(rgb: np.ndarray) -> QImage:
    """An (h, w, 3) uint8 array as a QImage that owns a copy of the pixels (no colour space,
    so Qt converts nothing)."""
    rgb = np.ascontiguousarray(rgb, dtype=np.uint8)
    h, w, _ = rgb.shape
    return QImage(rgb.data, w, h, 3 * w, QImage.Format.Format_RGB888).copy()
