"""Geometry: meshes with material groups, the pinhole projector model, ray casting."""

from colorstation.geometry.camera import Intrinsics, pixel_coordinates, pixel_rays, project_points
from colorstation.geometry.mesh import Mesh, load_mesh, mesh_from_arrays, select_faces
from colorstation.geometry.raycast import CASTERS, EmbreeCaster, Hits, NumpyCaster, make_caster

__all__ = [
    "CASTERS",
    "EmbreeCaster",
    "Hits",
    "Intrinsics",
    "Mesh",
    "NumpyCaster",
    "load_mesh",
    "make_caster",
    "mesh_from_arrays",
    "pixel_coordinates",
    "pixel_rays",
    "project_points",
    "select_faces",
]
