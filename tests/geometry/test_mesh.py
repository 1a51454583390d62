"""Mesh loading (OBJ, PLY, STL, glTF/GLB), material groups and face selectors."""

import base64
import json

import numpy as np
import pytest
import trimesh

from colorstation.errors import MeshError
from colorstation.geometry import load_mesh, mesh_from_arrays, select_faces

OBJ_GROUPS = """\
# no mtllib: trimesh would drop the names below
v 0 0 0
v 1 0 0
v 1 1 0
v 0 1 0
v 2 0 0
v 2 1 0
o door
g panel trim
usemtl clay
f 1 2 3 4
g handle
usemtl chrome satin
f -5 5 6
f 2 6 3
"""


def write(path, text):
    path.write_text(text)
    return path


def test_obj_groups_without_mtl_and_fan_triangulation(tmp_path):
    mesh = load_mesh(write(tmp_path / "door.obj", OBJ_GROUPS))
    # the quad is a fan (1 2 3), (1 3 4); vertex order is kept
    np.testing.assert_array_equal(mesh.faces, [[0, 1, 2], [0, 2, 3], [1, 4, 5], [1, 5, 2]])
    np.testing.assert_array_equal(mesh.vertices[4], [2, 0, 0])
    assert mesh.vertex_normals is None
    expected = {
        "door": [0, 1, 2, 3],
        "panel": [0, 1],
        "trim": [0, 1],
        "clay": [0, 1],
        "handle": [2, 3],
        "chrome satin": [2, 3],
    }
    assert {k: v.tolist() for k, v in mesh.groups.items()} == expected
    np.testing.assert_allclose(mesh.face_normals, [[0, 0, 1]] * 4)


def test_obj_parser_agrees_with_trimesh(tmp_path):
    sphere = trimesh.creation.icosphere(2)
    sphere.export(tmp_path / "s.obj", include_normals=False)
    ours = load_mesh(tmp_path / "s.obj")
    theirs = trimesh.load_mesh(tmp_path / "s.obj", process=False, maintain_order=True)
    np.testing.assert_array_equal(ours.faces, theirs.faces)
    np.testing.assert_allclose(ours.vertices, theirs.vertices)
    np.testing.assert_allclose(ours.face_normals, theirs.face_normals, atol=1e-12)


def test_obj_polygon_fan_order(tmp_path):
    text = "v 0 0 0\nv 1 0 0\nv 2 1 0\nv 1 2 0\nv 0 1 0\nf 1 2 3 4 5\n"
    mesh = load_mesh(write(tmp_path / "p.obj", text))
    np.testing.assert_array_equal(mesh.faces, [[0, 1, 2], [0, 2, 3], [0, 3, 4]])


def test_obj_normals_split_where_corners_differ(tmp_path):
    text = """v 0 0 0
v 1 0 0
v 0 1 0
v 1 1 0
vt 0 0
vn 0 0 1
vn 0 0.6 0.8
f 1/1/1 2/1/1 3//1
f 2//2 4//2 3//2
"""
    mesh = load_mesh(write(tmp_path / "n.obj", text))
    # vertices 2 and 3 (1-based) are used with both normals: copies appended
    assert len(mesh.vertices) == 6
    np.testing.assert_array_equal(mesh.faces[0], [0, 1, 2])
    np.testing.assert_array_equal(mesh.faces[1], [4, 3, 5])
    np.testing.assert_array_equal(mesh.vertices[4], mesh.vertices[1])
    np.testing.assert_array_equal(mesh.vertices[5], mesh.vertices[2])
    np.testing.assert_allclose(mesh.vertex_normals[mesh.faces[0]], [[0, 0, 1]] * 3)
    np.testing.assert_allclose(mesh.vertex_normals[mesh.faces[1]], [[0, 0.6, 0.8]] * 3)


def test_obj_corner_without_normal_gets_face_normal(tmp_path):
    text = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nvn 1 0 0\nf 1//1 2//1 4//1\nf 1 3 2\n"
    mesh = load_mesh(write(tmp_path / "m.obj", text))
    # second face has no vn: its corners are unshared and carry its face normal (0, 0, -1)
    assert not set(mesh.faces[1]) & set(mesh.faces[0])
    np.testing.assert_allclose(mesh.vertex_normals[mesh.faces[1]], [[0, 0, -1]] * 3)
    np.testing.assert_allclose(mesh.vertex_normals[mesh.faces[0]], [[1, 0, 0]] * 3)


def test_obj_negative_indices_and_scale(tmp_path):
    text = "v 0 0 0\nv 1000 0 0\nv 0 1000 0\nf -3 -2 -1\n"
    mesh = load_mesh(write(tmp_path / "mm.obj", text), scale=0.001)
    np.testing.assert_allclose(mesh.vertices, [[0, 0, 0], [1, 0, 0], [0, 1, 0]])
    np.testing.assert_array_equal(mesh.faces, [[0, 1, 2]])


@pytest.mark.parametrize(
    "text, key",
    [
        ("v 0 0 0\nv 1 0 0\nf 1 2 3\n", "line 3"),
        ("v 0 0 0\nv 1 0 x\nv 0 1 0\nf 1 2 3\n", "line 2"),
        ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2\n", "line 4"),
    ],
)
def test_obj_bad_lines_name_the_line(tmp_path, text, key):
    with pytest.raises(MeshError) as info:
        load_mesh(write(tmp_path / "bad.obj", text))
    assert info.value.key == key and info.value.file.endswith("bad.obj")


def test_obj_bad_normal_index_says_it_is_a_vn_index(tmp_path):
    with pytest.raises(MeshError) as info:
        load_mesh(write(tmp_path / "bad.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nvn 0 0 1\nf 1//1 2//1 3//2\n"))
    assert info.value.key == "line 5"
    assert "normal index 2 is out of range: a 'vn' index, and 1 'vn' lines come before it" in str(info.value)
    with pytest.raises(MeshError, match="vertex index 4 is out of range: a 'v' index"):
        load_mesh(write(tmp_path / "bad.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 4\n"))


@pytest.mark.parametrize(
    "text, words",
    [
        ("v 0 0 0\n", "no faces"),
        ("v 0 0 0\nv nan 0 0\nv 0 1 0\nf 1 2 3\n", "not finite"),
        ("v 0 0 0\nv 1 0 0\nv 2 0 0\nf 1 2 3\n", "degenerate"),
    ],
)
def test_obj_invalid_meshes(tmp_path, text, words):
    with pytest.raises(MeshError, match=words):
        load_mesh(write(tmp_path / "x.obj", text))


def test_missing_and_unsupported_files(tmp_path):
    with pytest.raises(MeshError, match="not found") as info:
        load_mesh(tmp_path / "nope.obj")
    assert info.value.file.endswith("nope.obj")
    with pytest.raises(MeshError, match="unsupported"):
        load_mesh(write(tmp_path / "a.xyz", "1 2 3\n"))
    with pytest.raises(MeshError, match="cannot read"):
        load_mesh(write(tmp_path / "g.glb", "garbage"))
    with pytest.raises(MeshError, match="scale"):
        load_mesh(write(tmp_path / "ok.obj", OBJ_GROUPS), scale=0)


PLY_HEADER = """ply
format ascii 1.0
element vertex 5
property float x
property float y
property float z
{normals}element face 2
property list uchar int vertex_indices
property int material
end_header
"""


def test_ply_face_attribute_in_file_order(tmp_path):
    # a quad before a triangle: trimesh alone would put the triangle first
    body = "0 0 0\n1 0 0\n1 1 0\n0 1 0\n2 0 0\n4 0 1 2 3 7\n3 1 4 2 9\n"
    mesh = load_mesh(write(tmp_path / "a.ply", PLY_HEADER.format(normals="") + body))
    np.testing.assert_array_equal(mesh.faces, [[0, 1, 2], [0, 2, 3], [1, 4, 2]])
    np.testing.assert_array_equal(mesh.face_attributes["material"], [7, 7, 9])
    assert mesh.vertex_normals is None
    np.testing.assert_array_equal(select_faces(mesh, "attribute:material=9"), [0, 0, 1])


def test_ply_binary_with_normals(tmp_path):
    header = (
        b"ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\n"
        b"property float y\nproperty float z\nproperty float nx\nproperty float ny\n"
        b"property float nz\nelement face 1\nproperty list uchar int vertex_indices\n"
        b"property uchar material\nend_header\n"
    )
    v = np.array([[0, 0, 0, 0, 0, 2], [1, 0, 0, 0, 0, 2], [0, 1, 0, 0, 0, 2]], "<f4").tobytes()
    f = np.array([3], "u1").tobytes() + np.array([0, 1, 2], "<i4").tobytes() + b"\x05"
    (tmp_path / "b.ply").write_bytes(header + v + f)
    mesh = load_mesh(tmp_path / "b.ply")
    np.testing.assert_allclose(mesh.vertex_normals, [[0, 0, 1]] * 3)  # normalised
    np.testing.assert_array_equal(mesh.face_attributes["material"], [5])


def test_stl_solids_are_groups_and_have_no_vertex_normals(tmp_path):
    facet = "facet normal 0 0 1\nouter loop\nvertex 0 0 {z}\nvertex 1 0 {z}\nvertex 0 1 {z}\nendloop\nendfacet\n"
    text = (
        "solid top\n"
        + facet.format(z=0)
        + "endsolid top\nsolid bottom\n"
        + facet.format(z=1)
        + facet.format(z=2)
        + "endsolid bottom\n"
    )
    mesh = load_mesh(write(tmp_path / "s.stl", text))
    assert mesh.vertex_normals is None and len(mesh.faces) == 3
    assert sorted(mesh.groups) == ["bottom", "top"]
    assert mesh.vertices[mesh.faces[mesh.groups["bottom"]]][:, :, 2].tolist() == [[1] * 3, [2] * 3]


def _gltf(path):
    """Node 'body' (translated) with child 'door' (rotated 90° about z) holding a mesh of
    two primitives: a quad with NORMAL (material 'paint') and a triangle without ('chrome')."""
    pos0 = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], np.float32)
    nrm0 = np.array([[0, 0, 1], [0, 0, 1], [0, 0.6, 0.8], [0, 0, 1]], np.float32)
    idx0 = np.array([0, 1, 2, 0, 2, 3], np.uint16)
    pos1 = np.array([[0, 0, 1], [1, 0, 1], [0, 1, 1]], np.float32)
    idx1 = np.array([0, 1, 2, 0], np.uint16)  # padded to 4 bytes
    buf, views = b"", []
    for blob in (pos0.tobytes(), nrm0.tobytes(), idx0.tobytes(), pos1.tobytes(), idx1.tobytes()):
        views.append({"buffer": 0, "byteOffset": len(buf), "byteLength": len(blob)})
        buf += blob
    accessors = [
        {"bufferView": 0, "componentType": 5126, "count": 4, "type": "VEC3", "min": [0, 0, 0], "max": [1, 1, 0]},
        {"bufferView": 1, "componentType": 5126, "count": 4, "type": "VEC3"},
        {"bufferView": 2, "componentType": 5123, "count": 6, "type": "SCALAR"},
        {"bufferView": 3, "componentType": 5126, "count": 3, "type": "VEC3", "min": [0, 0, 1], "max": [1, 1, 1]},
        {"bufferView": 4, "componentType": 5123, "count": 3, "type": "SCALAR"},
    ]
    doc = {
        "asset": {"version": "2.0"},
        "scene": 0,
        "scenes": [{"nodes": [0]}],
        "nodes": [
            {"name": "body", "children": [1], "translation": [10, 0, 0]},
            {"name": "door", "mesh": 0, "rotation": [0, 0, 0.70710678, 0.70710678]},
        ],
        "meshes": [
            {
                "name": "doormesh",
                "primitives": [
                    {"attributes": {"POSITION": 0, "NORMAL": 1}, "indices": 2, "material": 0},
                    {"attributes": {"POSITION": 3}, "indices": 4, "material": 1},
                ],
            }
        ],
        "materials": [{"name": "paint"}, {"name": "chrome"}],
        "accessors": accessors,
        "bufferViews": views,
        "buffers": [
            {"byteLength": len(buf), "uri": "data:application/octet-stream;base64," + base64.b64encode(buf).decode()}
        ],
    }
    path.write_text(json.dumps(doc))
    return path


def test_gltf_flattened_to_world_with_node_and_material_groups(tmp_path):
    mesh = load_mesh(_gltf(tmp_path / "a.gltf"))
    assert len(mesh.faces) == 3
    assert mesh.groups["door"].tolist() == [0, 1, 2]
    assert mesh.groups["paint"].tolist() == [0, 1]
    assert mesh.groups["chrome"].tolist() == [2]
    assert "body" not in mesh.groups  # the parent node holds no geometry
    # world = translate(10,0,0) · rot_z(90°): (1, 0, 0) -> (10, 1, 0)
    corners = mesh.vertices[mesh.faces[0]]
    np.testing.assert_allclose(corners, [[10, 0, 0], [10, 1, 0], [9, 1, 0]], atol=1e-6)
    # normals rotate with the node; (0, .6, .8) -> (-.6, 0, .8)
    np.testing.assert_allclose(mesh.vertex_normals[mesh.faces[0, 2]], [-0.6, 0, 0.8], atol=1e-6)
    # the primitive without NORMAL carries its face normal (0, 0, 1)
    np.testing.assert_allclose(mesh.vertex_normals[mesh.faces[2]], [[0, 0, 1]] * 3, atol=1e-6)


def test_glb_nodes_without_normals(tmp_path):
    scene = trimesh.Scene()
    scene.add_geometry(
        trimesh.creation.box(),
        node_name="panel",
        geom_name="panelmesh",
        transform=trimesh.transformations.translation_matrix([5, 0, 0]),
    )
    scene.add_geometry(trimesh.creation.icosphere(1), node_name="knob", geom_name="knob")
    scene.export(tmp_path / "s.glb")
    mesh = load_mesh(tmp_path / "s.glb")
    assert mesh.vertex_normals is None
    assert {"panel", "panelmesh", "knob"} <= set(mesh.groups)
    assert mesh.groups["panel"].tolist() == mesh.groups["panelmesh"].tolist()
    assert len(mesh.groups["panel"]) == 12 and len(mesh.groups["knob"]) == 80
    np.testing.assert_allclose(mesh.vertices[mesh.faces[mesh.groups["panel"]]].mean(axis=(0, 1)), [5, 0, 0], atol=1e-6)


def test_glb_normals_follow_mirroring_non_uniform_transform(tmp_path):
    ball = trimesh.creation.icosphere(3)
    ball.vertex_normals = ball.vertices / np.linalg.norm(ball.vertices, axis=1, keepdims=True)
    scene = trimesh.Scene()
    scene.add_geometry(ball, node_name="egg", transform=np.diag([2.0, 1.0, -1.0, 1.0]))
    scene.export(tmp_path / "e.glb", include_normals=True)
    mesh = load_mesh(tmp_path / "e.glb")
    # ellipsoid x²/4 + y² + z² = 1: normal ∝ (x/4, y, z), i.e. A⁻ᵀ n
    p = mesh.vertices
    expected = p / [4.0, 1.0, 1.0]
    expected /= np.linalg.norm(expected, axis=1, keepdims=True)
    np.testing.assert_allclose(mesh.vertex_normals, expected, atol=1e-6)
    # the mirror flipped the winding back: face normals still point outward
    centres = p[mesh.faces].mean(axis=1)
    assert np.all(np.einsum("ij,ij->i", mesh.face_normals, centres) > 0)


def test_select_faces_forms_and_errors(tmp_path):
    mesh = load_mesh(write(tmp_path / "door.obj", OBJ_GROUPS))
    assert select_faces(mesh, "all").all()
    np.testing.assert_array_equal(select_faces(mesh, "group:handle"), [0, 0, 1, 1])
    with pytest.raises(MeshError, match="no group 'knob'") as info:
        select_faces(mesh, "group:knob", file="scene.toml", key="materials.x.faces")
    assert "chrome satin" in info.value.expected and info.value.file == "scene.toml"
    with pytest.raises(MeshError, match="no face attribute"):
        select_faces(mesh, "attribute:material=1")
    with pytest.raises(MeshError, match="unknown face selector"):
        select_faces(mesh, "faces:1")


def test_select_attribute_values():
    mesh = mesh_from_arrays(
        [[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]],
        [[0, 1, 2], [1, 3, 2]],
        face_attributes={"material": [1, 2], "paint": ["red", "blue"]},
    )
    np.testing.assert_array_equal(select_faces(mesh, "attribute:material=2"), [0, 1])
    np.testing.assert_array_equal(select_faces(mesh, "attribute:paint=red"), [1, 0])
    with pytest.raises(MeshError, match="no face has material=3") as info:
        select_faces(mesh, "attribute:material=3")
    assert "1, 2" in info.value.expected
    with pytest.raises(MeshError, match="not a number"):
        select_faces(mesh, "attribute:material=two")


def test_mesh_arrays_are_read_only():
    mesh = mesh_from_arrays([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 2]])
    with pytest.raises(ValueError):
        mesh.vertices[0, 0] = 1.0
    with pytest.raises(ValueError):
        mesh.faces[0, 0] = 1


def test_group_indices_checked():
    with pytest.raises(MeshError, match="group refers to a face"):
        mesh_from_arrays([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 2]], groups={"a": [1]})
