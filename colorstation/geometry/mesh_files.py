"""Mesh file readers: OBJ (own parser), PLY (trimesh's decoder, faces in file order), STL and
glTF/GLB (a trimesh scene flattened to world coordinates), for :func:`colorstation.geometry.mesh.load_mesh`.

Each returns ``(V (n, 3), F (m, 3) int, VN (n, 3) or None, groups {name: face indices},
face attributes {name: (m,) values})`` in file units; polygons become fans in file order.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from colorstation.errors import MeshError

# trimesh names each primitive of a multi-primitive glTF mesh "<node>_<6 hex>"
# as a child frame of the node; the node's own name is the parent frame.
_PRIMITIVE_FRAME = re.compile(r"_[0-9a-f]{6}$")


def read_obj(path: Path):
    """Parse v / vn / f / g / o / usemtl; return the _read_* tuple."""
    positions, normals = [], []
    corners_v, corners_n, owner = [], [], []
    state_index: dict[tuple, int] = {}
    names, state = {"g": (), "o": (), "usemtl": ()}, 0  # current names; their state id
    text = path.read_text(errors="replace").replace("\\\r\n", " ").replace("\\\n", " ")
    for number, line in enumerate(text.splitlines(), start=1):
        parts = line.split("#", 1)[0].split()
        if not parts:
            continue
        tag = parts[0]
        try:
            if tag in ("v", "vn"):
                xyz = [float(x) for x in parts[1:4]]
                if len(xyz) != 3:
                    raise ValueError(f"'{tag}' needs x y z")
                (positions if tag == "v" else normals).append(xyz)
            elif tag == "f":
                fields = [corner.split("/") for corner in parts[1:]]  # v, v/vt, v//vn, v/vt/vn
                vs = [_obj_index(f[0], len(positions), "vertex", "v") for f in fields]
                ns = [_obj_index(f[2], len(normals), "normal", "vn") if len(f) > 2 and f[2] else -1 for f in fields]
                if len(vs) < 3:
                    raise ValueError("a face needs at least 3 corners")
                for i in range(1, len(vs) - 1):
                    corners_v.append((vs[0], vs[i], vs[i + 1]))
                    corners_n.append((ns[0], ns[i], ns[i + 1]))
                    owner.append(state)
            elif tag in names:
                words = parts[1:] if tag == "g" else [" ".join(parts[1:])]  # o, usemtl: one name
                names[tag] = tuple(w for w in words if w) or (("default",) if tag == "g" else ())
                state = state_index.setdefault(tuple(names.values()), len(state_index) + 1)
        except (ValueError, IndexError) as exc:
            raise MeshError(
                f"cannot read '{line.strip()[:60]}': {exc}",
                file=path,
                key=f"line {number}",
                expected="OBJ v / vn / f statements",
            ) from None
    V = np.array(positions, dtype=np.float64).reshape(-1, 3)
    F = np.array(corners_v, dtype=np.int64).reshape(-1, 3)
    owner = np.array(owner, dtype=np.int64)
    groups: dict[str, list] = {}
    for key, s in state_index.items():
        faces_of_state = np.flatnonzero(owner == s)
        for name in {n for group in key for n in group}:
            groups.setdefault(name, []).append(faces_of_state)
    groups = {k: np.concatenate(v) for k, v in groups.items()}
    Ni = np.array(corners_n, dtype=np.int64).reshape(-1, 3)
    if (Ni < 0).all():
        return V, F, None, groups, {}
    V, F, VN = _split_by_normal(V, F, Ni, np.array(normals, dtype=np.float64).reshape(-1, 3))
    return V, F, VN, groups, {}


def _obj_index(field: str, count: int, what: str, tag: str) -> int:
    """OBJ 1-based (or negative, relative to the end so far) ``v`` or ``vn`` index to 0-based."""
    i = int(field)
    j = i - 1 if i > 0 else count + i
    if not 0 <= j < count:  # also catches the invalid 0
        raise ValueError(f"{what} index {i} is out of range: a '{tag}' index, and {count} '{tag}' lines come before it")
    return j


def _split_by_normal(V, F, Ni, normals):
    """Give every (vertex, normal) pair its own vertex; keep original indices first.

    The first pair met for a vertex keeps the vertex's index; later pairs become
    copies appended at the end. Corners without a normal (index −1) each get a
    copy of their own with a NaN normal (filled with the face normal later).
    """
    key = np.where(
        Ni.ravel() >= 0, F.ravel() * (len(normals) + 1) + Ni.ravel(), -1 - np.arange(F.size)
    )  # a corner without normal: a key of its own
    _, first, inverse = np.unique(key, return_index=True, return_inverse=True)
    order = np.argsort(first)  # unique pairs in order of first use
    pair_vertex = F.ravel()[first[order]]
    pair_normal = Ni.ravel()[first[order]]
    primary = np.zeros(len(order), dtype=bool)
    primary[np.unique(pair_vertex, return_index=True)[1]] = True
    new_index = np.empty(len(order), dtype=np.int64)
    new_index[primary] = pair_vertex[primary]
    new_index[~primary] = len(V) + np.arange((~primary).sum())
    rank = np.empty(len(order), dtype=np.int64)
    rank[order] = np.arange(len(order))
    F_new = new_index[rank[inverse.ravel()]].reshape(F.shape)
    V_new = np.concatenate([V, V[pair_vertex[~primary]]])
    VN = np.full_like(V_new, np.nan)
    has = pair_normal >= 0
    VN[new_index[has]] = normals[pair_normal[has]]
    return V_new, F_new, VN


def read_ply(path: Path):
    """PLY via trimesh's decoder; faces rebuilt from the raw elements in file order."""
    import trimesh.exchange.ply  # imported here: OBJ scenes never need trimesh (1–2 s of start-up)

    with open(path, "rb") as handle:
        kwargs = _load_trimesh(path, lambda: trimesh.exchange.ply.load_ply(handle))
    raw = kwargs.get("metadata", {}).get("_ply_raw", {})
    vertex = _ply_columns(raw.get("vertex", {}))
    face = _ply_columns(raw.get("face", {}))
    if not {"x", "y", "z"} <= set(vertex):
        raise MeshError("no vertex x/y/z properties", file=path, key="element vertex", expected="property x, y and z")
    V = np.column_stack([vertex[c].ravel() for c in "xyz"]).astype(np.float64)
    VN = (
        np.column_stack([vertex[c].ravel() for c in ("nx", "ny", "nz")]).astype(np.float64)
        if {"nx", "ny", "nz"} <= set(vertex)
        else None
    )
    lists = next((face.pop(k) for k in ("vertex_indices", "vertex_index") if k in face), None)
    if lists is None:
        raise MeshError("no faces", file=path, key="element face", expected="property list … vertex_indices")
    F, counts = _fan(lists)
    attrs = {
        name: np.repeat(col.reshape(len(counts), -1)[:, 0], counts)
        for name, col in face.items()
        if col.size == len(counts)
    }
    return V, F, VN, {}, attrs


def _fan(polygons) -> tuple[np.ndarray, np.ndarray]:
    """Fan-triangulate polygons in file order: faces (F, 3), triangles per polygon (n,)."""
    if isinstance(polygons, np.ndarray) and polygons.dtype != object and polygons.ndim == 2 and polygons.shape[1] >= 3:
        p = polygons.astype(np.int64)  # all polygons have k corners
        k = p.shape[1]
        tris = np.stack([np.repeat(p[:, :1], k - 2, 1), p[:, 1:-1], p[:, 2:]], axis=2)
        return tris.reshape(-1, 3), np.full(len(p), k - 2)
    polygons = [np.asarray(p, dtype=np.int64).ravel() for p in polygons]
    faces = [np.column_stack([np.full(len(p) - 2, p[0]), p[1:-1], p[2:]]) for p in polygons if len(p) >= 3]
    counts = np.array([max(len(p) - 2, 0) for p in polygons], dtype=np.int64)
    return (np.concatenate(faces) if faces else np.zeros((0, 3), np.int64)), counts


def _ply_columns(element: dict) -> dict:
    """Name -> column of a trimesh raw PLY element (dict form or structured array)."""
    data = element.get("data", {})
    if isinstance(data, dict):
        return dict(data)
    # structured array; a list property is a (count, values) sub-structure
    return {n: data[n][data[n].dtype.names[-1]] if data[n].dtype.names else data[n] for n in data.dtype.names}


def read_scene(path: Path):
    """STL / glTF / GLB through a trimesh scene, every instance in world coordinates."""
    import trimesh

    scene = _load_trimesh(path, lambda: trimesh.load_scene(str(path), process=False))
    graph = scene.graph
    instances = [
        (n, *graph[n])
        for n in graph.nodes_geometry
        if isinstance(scene.geometry[graph[n][1]], trimesh.Trimesh) and len(scene.geometry[graph[n][1]].faces)
    ]
    if not instances:
        raise MeshError("file holds no triangles", file=path, expected="a triangle mesh")
    # Only the cache tells normals read from the file from ones trimesh would
    # compute on first access; it is read before anything touches the geometry.
    file_normals = {g: scene.geometry[g]._cache.cache.get("vertex_normals") for _, _, g in instances}
    any_normals = any(vn is not None for vn in file_normals.values())
    # A multi-primitive glTF mesh: one child frame per primitive under its node,
    # geometries named "mesh", "mesh_1", …; the node and the shortest name stand for all.
    owner = {n: graph.transforms.parents.get(n) for n, _, _ in instances}
    owner = {n: p for n, p in owner.items() if p and n.startswith(p) and _PRIMITIVE_FRAME.search(n)}
    mesh_name = {}
    for n, _, g in instances:
        if n in owner:
            mesh_name[owner[n]] = min(mesh_name.get(owner[n], g), g, key=lambda x: (len(x), x))
    Vs, Fs, VNs, groups, offset, face_offset = [], [], [], {}, 0, 0
    for node, T, g in instances:
        geom = scene.geometry[g]
        names = {
            owner.get(node, node),
            mesh_name.get(owner.get(node), g),
            getattr(getattr(geom.visual, "material", None), "name", None),
        }
        names -= {None, "", path.name}  # trimesh's placeholder is the file name
        A = np.asarray(T, dtype=np.float64)[:3, :3]
        V = np.asarray(geom.vertices, dtype=np.float64)
        F = np.asarray(geom.faces, dtype=np.int64)
        if any_normals and file_normals[g] is None:  # unshared corners, face normal (module doc)
            V, F = V[F].reshape(-1, 3), np.arange(F.size).reshape(-1, 3)
            VNs.append(np.full_like(V, np.nan))
        elif any_normals:
            VNs.append(np.asarray(file_normals[g], dtype=np.float64) @ np.linalg.inv(A))  # (A⁻ᵀn)ᵀ
        if np.linalg.det(A) < 0:  # a mirror flips the winding
            F = F[:, ::-1]
        Vs.append(V @ A.T + np.asarray(T, dtype=np.float64)[:3, 3])
        Fs.append(F + offset)
        for name in names:
            groups.setdefault(name, []).append(face_offset + np.arange(len(F)))
        offset, face_offset = offset + len(V), face_offset + len(F)
    groups = {k: np.concatenate(v) for k, v in groups.items()}
    return (np.concatenate(Vs), np.concatenate(Fs), np.concatenate(VNs) if any_normals else None, groups, {})


def _load_trimesh(path: Path, load):
    """Run a trimesh loader, turning its exceptions into MeshError."""
    try:
        return load()
    except Exception as exc:  # trimesh raises anything from ValueError to struct.error
        raise MeshError(
            f"cannot read mesh: {type(exc).__name__}: {exc}",
            file=path,
            expected=f"a valid {path.suffix.lstrip('.').upper()} file",
        ) from None
