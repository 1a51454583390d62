"""The validation report's "Stray light" section: what light besides the projector's own the prediction holds.

For the validation points of one projector: whether interreflection, the
other projectors' black level and the room light were part of the
prediction, and what share of the predicted luminance Y at the points each
one is (the rest is the projector's own light, its black included).
"""

from __future__ import annotations

import numpy as np

from colorstation.colorimetry import Lab_to_XYZ
from colorstation.solve.kernels import transported_targets_kernel


def _share(part: np.ndarray, total: np.ndarray) -> dict:
    """Mean and max of ``part / total`` (n,) over the points with light, None each without any."""
    ok = total > 0
    if not ok.any():
        return {"mean": None, "max": None}
    s = part[ok] / total[ok]
    return {"mean": float(s.mean()), "max": float(s.max())}


def _room_XYZ(station, projector: str, geometry, rows: np.ndarray) -> np.ndarray:
    """XYZ_amb(q) (m, 3) cd/m² of eq. 15–16 at the hits ``rows`` (m,) of ``geometry``."""
    scene = station.scene
    luts = station.luts(projector)
    out = np.zeros((rows.size, 3))
    for k in np.unique(geometry.material[rows]):
        sel = np.flatnonzero(geometry.material[rows] == k)
        r = rows[sel]
        _, _, amb = transported_targets_kernel(
            geometry.distance[r],
            geometry.cos_incidence[r],
            geometry.normal[r],
            scene.ambient.up,
            scene.ambient.floor_ratio,
            luts.material(int(k)).ambient,
            np.zeros(3),
        )
        out[sel] = amb
    return out


def stray_summary(station, projector: str, variant: str, options, geometry, frame, pixels) -> dict:
    """The section's data for the points at ``pixels`` [(u, v), …] of ``frame`` solved on ``geometry``.

    ``options`` are the SolveOptions ``frame`` was solved with (A_g resolved).
    Shares are of the predicted Y at each point: ``interreflection``,
    ``other_black`` (other projectors' black level), ``room`` (``[ambient]``).
    """
    scene = station.scene
    others = [o for o in scene.projectors if o != projector]
    position = np.full(geometry.width * geometry.height, -1, dtype=np.int64)
    position[geometry.index] = np.arange(geometry.index.size)
    flat = np.array([int(v) * geometry.width + int(u) for u, v in pixels], dtype=np.int64)
    rows = position[flat] if flat.size else flat
    rows = rows[rows >= 0]
    black = np.zeros((rows.size, 3))
    indirect = np.zeros((rows.size, 3))
    if rows.size and others:
        black = station.stray.black_XYZ(projector, geometry, others)[rows]
    if rows.size and scene.interreflection.bounces > 0:
        field = station.stray.converge([projector], variant, options, {projector: geometry.pose})
        indirect = station.stray.model.at_hits(geometry.face[rows], geometry.point[rows], field.receiver_XYZ)
    room = _room_XYZ(station, projector, geometry, rows) if rows.size else np.zeros((0, 3))
    achieved = frame.achieved_Lab.reshape(-1, 3)[geometry.index[rows]]
    total = Lab_to_XYZ(achieved, scene.white.XYZ_n)[:, 1] if rows.size else np.zeros(0)
    return {
        "interreflection_bounces": int(scene.interreflection.bounces),
        "other_projectors": others,
        "room_light": bool(np.any(np.asarray(scene.ambient.irradiance) > 0)),
        "points": int(rows.size),
        "share": {
            "interreflection": _share(indirect[:, 1], total),
            "other_black": _share(black[:, 1], total),
            "room": _share(room[:, 1], total),
        },
    }
