"""The Suggest poses… overlay of the 3D views: the region's box, the heat map slice, ghost frusta.

Drawn with QPainter over either 3D view (the software one and the OpenGL one
paint their labels the same way), from a :class:`gui.model.planning.PlanOverlay`.
"""

from __future__ import annotations

import numpy as np
from PyQt6.QtCore import QPointF, Qt
from PyQt6.QtGui import QColor, QPainter, QPen

from gui.model.surface import frustum

BOX_COLOUR = (200, 200, 210, 150)
GHOST_COLOUR = (255, 255, 255)
GHOST_DEPTH = 0.35
"""Ghost frusta are drawn this far along their axis (scene units): a marker, not the full throw."""


def score_colour(score: float) -> QColor:
    """Score 0…1 on a blue → green → yellow ramp (viridis-like), translucent; grey when not allowed."""
    if not np.isfinite(score):
        return QColor(90, 90, 90, 90)
    s = float(np.clip(score, 0.0, 1.0))
    stops = np.array([[68, 1, 84], [59, 82, 139], [33, 145, 140], [94, 201, 98], [253, 231, 37]], float)
    x = s * (len(stops) - 1)
    i = min(int(x), len(stops) - 2)
    r, g, b = stops[i] + (x - i) * (stops[i + 1] - stops[i])
    return QColor(int(r), int(g), int(b), 200)


def box_edges(lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """The 12 edges of the box ``lo``–``hi`` as (12, 2, 3) world points."""
    corners = np.array([[(lo, hi)[i >> k & 1][k] for k in range(3)] for i in range(8)])
    return np.array([(corners[i], corners[i | 1 << k]) for i in range(8) for k in range(3) if not i >> k & 1])


def draw_plan_overlay(p: QPainter, camera, overlay, intrinsics, w: int, h: int) -> None:
    """Draw ``overlay`` (PlanOverlay) for ``camera`` on a ``w``×``h`` view with ``p``."""
    p.setRenderHint(QPainter.RenderHint.Antialiasing, True)
    p.setPen(QPen(QColor(*BOX_COLOUR), 1.0, Qt.PenStyle.DotLine))
    for a, b in box_edges(overlay.lo, overlay.hi):
        (pa, pb), _ = camera.project(np.array([a, b]), w, h)
        if np.all(np.isfinite([pa, pb])):
            p.drawLine(QPointF(*pa), QPointF(*pb))
    xy, depth = camera.project(overlay.heat_positions, w, h)
    p.setPen(Qt.PenStyle.NoPen)
    for (x, y), score in zip(xy, overlay.heat_scores):
        if np.isfinite(x) and np.isfinite(y):
            p.setBrush(score_colour(score))
            p.drawRect(int(x) - 4, int(y) - 4, 9, 9)
    for rank, pose in enumerate(overlay.ghosts):
        corners, _ = camera.project(frustum(intrinsics, pose, GHOST_DEPTH), w, h)
        if not np.all(np.isfinite(corners)):
            continue
        alpha = 230 - 30 * rank
        p.setPen(QPen(QColor(*GHOST_COLOUR, alpha), 1.2, Qt.PenStyle.DashLine))
        p.setBrush(Qt.BrushStyle.NoBrush)
        c = QPointF(*corners[0])
        for i in range(1, 5):
            p.drawLine(c, QPointF(*corners[i]))
            p.drawLine(QPointF(*corners[i]), QPointF(*corners[1 + i % 4]))
        p.drawText(c + QPointF(6, 12), f"#{rank + 1}")
