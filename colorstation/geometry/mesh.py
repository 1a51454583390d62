"""Triangle meshes of the physical mock-up, with their material groups.

:func:`load_mesh` reads OBJ (own parser: trimesh drops ``g``/``usemtl`` names
without a .mtl and merges corners with different normals), PLY (trimesh's
decoder, faces rebuilt in file order so face properties stay aligned), STL and
glTF/GLB (trimesh scene, flattened to world coordinates). Polygons become
fans ``(p0, p_i, p_i+1)`` in file order.

Vertex normals exist only where the file gives them (OBJ ``vn``, PLY
``nx ny nz``, glTF ``NORMAL``). A face corner without one, in a file that has
them elsewhere, gets a vertex of its own carrying the face normal, so the
barycentric interpolation of vertex normals gives the face normal there — the
surface-normal rule of docs/formats.md.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from colorstation.cache.store import cached_file
from colorstation.errors import MeshError
from colorstation.geometry.mesh_files import read_obj, read_ply, read_scene

# A face is degenerate when |e1 × e2| (twice its area) is below this fraction of
# the squared bounding-box diagonal: float64 rounding of the cross product is
# ~1e-16 L², so 1e-12 flags rounding-level slivers and nothing a scanner makes.
DEGENERATE_RTOL = 1e-12

_CODE = (__name__, "colorstation.geometry.mesh_files")
"""Modules whose source defines a parsed mesh (the cache's code version)."""


@dataclass(frozen=True)
class Mesh:
    """An immutable triangle mesh in scene units.

    Attributes
    ----------
    vertices : (V, 3) float64
        Positions in scene units (already multiplied by the load scale).
    faces : (F, 3) int64
        Vertex indices; winding as in the file.
    face_normals : (F, 3) float64
        Unit normals from the winding (right-hand rule); zero for degenerate faces.
    vertex_normals : (V, 3) float64 or None
        Unit normals where the file provides them, else None. Zero for
        vertices no face uses.
    groups : dict[str, (k,) int64]
        Sorted face indices per OBJ ``g``/``o``/``usemtl`` name, glTF node,
        mesh or material name, or STL solid name.
    face_attributes : dict[str, (F,) array]
        Per-face properties (PLY face properties such as ``material``).
    source : str
        The file it came from.
    """

    vertices: np.ndarray
    faces: np.ndarray
    face_normals: np.ndarray
    vertex_normals: np.ndarray | None
    groups: dict
    face_attributes: dict
    source: str

    @property
    def n_faces(self) -> int:
        return len(self.faces)


def mesh_from_arrays(
    vertices, faces, *, vertex_normals=None, groups=None, face_attributes=None, source="<arrays>"
) -> Mesh:
    """Validate arrays and build a :class:`Mesh` (face normals computed here).

    ``vertex_normals`` rows that are NaN mean "no normal in the file"; each such
    vertex must be used by one face only and receives that face's normal.

    Raises
    ------
    MeshError
        No faces, non-finite vertices, indices out of range, or only degenerate faces.
    """
    V = np.array(vertices, dtype=np.float64).reshape(-1, 3)
    F = np.array(faces, dtype=np.int64).reshape(-1, 3)
    if len(F) == 0:
        raise MeshError("mesh has no faces", file=source, expected="at least one triangle")
    bad = np.flatnonzero(~np.isfinite(V).all(axis=1))
    if bad.size:
        raise MeshError(
            f"{bad.size} vertices are not finite", file=source, key=f"vertex {bad[0]}", expected="finite coordinates"
        )
    if F.min() < 0 or F.max() >= len(V):
        raise MeshError(
            "a face refers to a vertex that does not exist",
            file=source,
            key="faces",
            expected=f"vertex indices 0…{len(V) - 1}",
        )
    cross = np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]])
    length = np.linalg.norm(cross, axis=1)
    extent = np.linalg.norm(np.ptp(V[F.ravel()], axis=0))
    good = length > DEGENERATE_RTOL * extent**2
    if not good.any():
        raise MeshError("every face is degenerate (zero area)", file=source, expected="triangles with non-zero area")
    N = np.zeros_like(cross)
    N[good] = cross[good] / length[good, None]
    VN = None
    if vertex_normals is not None:
        VN = np.array(vertex_normals, dtype=np.float64).reshape(V.shape)
        missing = np.isnan(VN).any(axis=1)
        corner = missing[F]
        VN[F[corner]] = np.repeat(N, 3, axis=0)[corner.ravel()]
        VN[~np.isfinite(VN).all(axis=1)] = 0.0
        norm = np.linalg.norm(VN, axis=1)
        VN[norm > 0] /= norm[norm > 0, None]
    groups = {str(k): np.unique(np.asarray(v, dtype=np.int64)) for k, v in (groups or {}).items()}
    for name, faces_of_group in groups.items():
        if faces_of_group.size and (faces_of_group[0] < 0 or faces_of_group[-1] >= len(F)):
            raise MeshError(
                "group refers to a face that does not exist",
                file=source,
                key=name,
                expected=f"face indices 0…{len(F) - 1}",
            )
    attrs = {str(k): np.asarray(v) for k, v in (face_attributes or {}).items()}
    for name, column in attrs.items():
        if column.shape != (len(F),):
            raise MeshError(
                "face attribute has wrong length", file=source, key=name, expected=f"one value per face ({len(F)})"
            )
    for array in (V, F, N, VN, *groups.values(), *attrs.values()):
        if array is not None:
            array.setflags(write=False)
    return Mesh(V, F, N, VN, groups, attrs, str(source))


def load_mesh(path: str | Path, scale: float = 1.0) -> Mesh:
    """Read a mesh file and multiply its coordinates by ``scale``.

    Parameters
    ----------
    path : str or Path
        ``.obj``, ``.ply``, ``.stl``, ``.gltf`` or ``.glb``.
    scale : float
        Factor from file units to scene units (> 0).

    Raises
    ------
    MeshError
        Missing or unreadable file, unsupported suffix, empty, non-finite
        or degenerate-only mesh.
    """
    path = Path(path)
    if not (np.isfinite(scale) and scale > 0):
        raise MeshError(f"scale {scale!r} is not a positive number", file=path, key="scale", expected="a factor > 0")
    if not path.is_file():
        raise MeshError("file not found", file=path, expected="a mesh file (OBJ, PLY, STL, glTF/GLB)")
    suffix = path.suffix.lower()
    readers = {".obj": read_obj, ".ply": read_ply, ".stl": read_scene, ".gltf": read_scene, ".glb": read_scene}
    if suffix not in readers:
        raise MeshError(f"unsupported mesh format '{suffix}'", file=path, expected="one of " + ", ".join(readers))

    def read() -> Mesh:
        V, F, VN, groups, attrs = readers[suffix](path)
        return mesh_from_arrays(
            np.asarray(V, dtype=np.float64) * scale,
            F,
            vertex_normals=VN,
            groups=groups,
            face_attributes=attrs,
            source=str(path),
        )

    if suffix == ".gltf":  # its buffers and images are other files: always read afresh
        return read()
    # parsing is seconds for a big OBJ; the parsed mesh is kept in the user cache, keyed by the file's bytes
    return cached_file("mesh", path, read, cls=Mesh, code=_CODE, inputs={"scale": float(scale)})


def select_faces(mesh: Mesh, selector: str, *, file=None, key=None) -> np.ndarray:
    """Faces chosen by a material selector, (F,) bool.

    ``"all"``, ``"group:NAME"`` or ``"attribute:NAME=VALUE"`` (VALUE compared as
    a number when the attribute is numeric).

    Raises
    ------
    MeshError
        Malformed selector, unknown group or attribute (the available ones are
        listed), or an attribute value that no face has.
    """
    selector = str(selector).strip()
    if selector == "all":
        return np.ones(mesh.n_faces, dtype=bool)
    kind, _, name = selector.partition(":")
    if kind == "group" and name:
        if name not in mesh.groups:
            raise _not_in_mesh(mesh, "group", name, mesh.groups, file, key)
        return np.isin(np.arange(mesh.n_faces), mesh.groups[name])
    attribute, eq, text = name.partition("=")
    if kind != "attribute" or not eq or not attribute:
        raise MeshError(
            f"unknown face selector '{selector}'",
            file=file,
            key=key,
            expected='"all" | "group:NAME" | "attribute:NAME=VALUE"',
        )
    if attribute not in mesh.face_attributes:
        raise _not_in_mesh(mesh, "face attribute", attribute, mesh.face_attributes, file, key)
    column = mesh.face_attributes[attribute]
    if column.dtype.kind in "biuf":
        try:
            value = float(text)
        except ValueError:
            raise MeshError(
                f"'{text}' is not a number",
                file=file,
                key=key,
                expected=f"a numeric value of face attribute '{attribute}'",
            ) from None
        chosen = column == value
    else:
        chosen = column.astype(str) == text
    if not chosen.any():
        present = ", ".join(str(v) for v in np.unique(column)[:20])
        raise MeshError(
            f"no face has {attribute}={text}", file=file, key=key, expected=f"one of the values present: {present}"
        )
    return chosen


def _not_in_mesh(mesh: Mesh, what: str, name: str, names, file, key) -> MeshError:
    """The error for a selector naming a ``what`` (group, face attribute) the mesh lacks; lists ``names``."""
    return MeshError(
        f"mesh {mesh.source} has no {what} '{name}'",
        file=file,
        key=key,
        expected="one of: " + (", ".join(sorted(names)) or f"(no {what}s)"),
    )
