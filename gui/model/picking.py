"""Picking a point on the mock-up in the 3D view: the view camera's ray through a screen point, cast on the mesh.

The ray casting is the engine's (:func:`colorstation.geometry.raycast.make_caster`,
Embree where it is installed, else numpy), so a picked point lies exactly on
the mesh the solver lights, not on the view's splats. Used by the
registration dialog to add fiducials (Projector → Register…, *Pick on 3D view*).
"""

from __future__ import annotations

import numpy as np

from colorstation.geometry.raycast import make_caster


class SurfacePicker:
    """Picks points of ``mesh`` (a :class:`colorstation.geometry.mesh.Mesh`) from an OrbitCamera's view."""

    def __init__(self, mesh):
        self.mesh = mesh
        try:
            self._caster = make_caster(mesh)
        except ImportError:  # no Embree: numpy is exact too, one ray is cheap
            self._caster = make_caster(mesh, "numpy")

    def pick(self, camera, xy, width: int, height: int) -> np.ndarray | None:
        """The first mesh point (3,) scene units under screen point ``xy`` (pixels, y down) of a
        ``width`` × ``height`` view, or None where the ray misses the mock-up."""
        eye, direction = camera.ray(xy, width, height)
        hits = self._caster.cast(eye[None], direction[None])
        return hits.point[0].copy() if hits.hit[0] else None
