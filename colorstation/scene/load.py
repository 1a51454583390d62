"""Scene loading and validation (scene TOML, docs/formats.md).

Loading either returns a complete :class:`~colorstation.scene.model.Scene`
or raises :class:`SceneError` naming the file, the key and what was
expected; nothing is half-loaded.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from types import MappingProxyType

import numpy as np

from colorstation.colorimetry import DEFAULT_OBSERVER, DesignWhite, cmfs, design_white
from colorstation.errors import ColorstationError, SceneError, read_json
from colorstation.geometry.camera import Intrinsics
from colorstation.geometry.mesh import Mesh, load_mesh, select_faces
from colorstation.io.spectrum_files import read_spectrum
from colorstation.io.ti3 import load_lut
from colorstation.io.toml_file import read_toml
from colorstation.io.uniformity import load_uniformity
from colorstation.scene.model import (
    MAX_BOUNCES,
    AmbientSpec,
    DesiredColour,
    InterreflectionSpec,
    MaterialSpec,
    MeasurementSurface,
    ProjectorSpec,
    Scene,
    TrackingSpec,
    UniformitySpec,
)
from colorstation.scene.reader import TableReader
from colorstation.schema import limits
from colorstation.schema.keys import warn_unknown_keys

SCHEMA_VERSION = 1
UNITS = {"m": 1.0, "mm": 0.001}


def load_scene(path: str | Path, *, require_measurements: bool = True) -> Scene:
    """Load and validate a scene TOML file (see docs/formats.md).

    ``require_measurements=False`` accepts projectors whose LUT measurement
    file does not exist yet (their ``lut`` is None): the scene a LUT
    measurement session is set up from, before the first measurement.
    """
    path, data = read_toml(path, lambda p: limits.size_problem(p, limits.MAX_TEXT_BYTES))
    r = TableReader(path)
    warn_unknown_keys(data, path)  # through the warnings module: every command prints them, once
    version = r.get(data, "", "schema_version", int, "an integer", SCHEMA_VERSION)
    if version != SCHEMA_VERSION:
        raise r.error("schema_version", f"unsupported schema version {version}", f"{SCHEMA_VERSION}")
    units = r.get(data, "", "units", str, '"m" or "mm"', "m")
    if units not in UNITS:
        raise r.error("units", f"unknown units {units!r}", '"m" or "mm"')
    observer = r.get(data, "", "observer", str, "a CMFS name", DEFAULT_OBSERVER)
    try:
        cmfs(observer)
    except SceneError as exc:
        raise r.wrap("observer", exc) from None

    mesh_table = r.table(data.get("mesh"), "mesh")
    mesh_path = r.file(mesh_table, "mesh", "path", limits.MAX_MESH_BYTES)
    try:
        mesh = load_mesh(mesh_path)
    except ColorstationError as exc:
        raise r.wrap("mesh.path", exc, mesh_path) from None

    materials, names, face_material, warnings = _materials(r, data, mesh)
    ambient = _ambient(r, data)
    interreflection = _interreflection(r, data)
    white = _design(r, data, observer, ambient)
    projectors = {
        name: _projector(r, name, spec, require_measurements)
        for name, spec in r.table(data.get("projectors"), "projectors").items()
    }
    if not projectors:
        raise r.error("projectors", "no projector defined", "at least one [projectors.NAME] table")
    variants = {
        name: _variant(r, name, spec, materials) for name, spec in r.table(data.get("variants"), "variants").items()
    }
    if not variants:
        raise r.error("variants", "no variant defined", "at least one [variants.NAME] table")
    return Scene(
        path,
        version,
        r.get(data, "", "name", str, "a string", path.stem),
        UNITS[units],
        observer,
        mesh,
        MappingProxyType(materials),
        names,
        face_material,
        ambient,
        white,
        MappingProxyType(projectors),
        MappingProxyType(variants),
        tuple(warnings),
        _fiducials(r, data),
        interreflection,
    )


def _intrinsics_file(r: TableReader, spec: dict, key: str, resolution: np.ndarray) -> dict:
    """``intrinsics = "FILE.json"``: ``{"fx", "fy", "cx", "cy", "distortion"?, "resolution"?}`` (the
    ``intrinsics.json`` of ``colorstation register``); its resolution must be the projector's."""
    path = r.file(spec, key, "intrinsics")
    data = read_json(path, SceneError, "an intrinsics JSON file")
    if not isinstance(data, dict):
        raise SceneError("not a JSON object", file=path, expected='{"fx", "fy", "cx", "cy", "distortion"}')
    if "distortion" in data and "distortion" in spec:
        raise r.error(f"{key}.distortion", f"given here and in {path.name}", "the distortion in one place")
    if "resolution" in data and list(data["resolution"]) != [int(v) for v in resolution]:
        raise SceneError(
            f"resolution {data['resolution']} is not the projector's {[int(v) for v in resolution]}",
            file=path,
            key="resolution",
            expected="a lens calibrated at the projector's resolution",
        )
    return {k: data[k] for k in ("fx", "fy", "cx", "cy", "distortion") if k in data}


def _fiducials(r: TableReader, data: dict) -> Mapping[str, np.ndarray]:
    """``[fiducials]``: NAME = [x, y, z] in scene units (cross-hair registration targets)."""
    table = r.table(data.get("fiducials", {}), "fiducials")
    out = {}
    for name in table:
        point = r.vector(table, "fiducials", name, 3)
        point.setflags(write=False)
        out[name] = point
    return MappingProxyType(out)


def _materials(r: TableReader, data: dict, mesh: Mesh):
    tables = r.table(data.get("materials"), "materials")
    if not tables:
        raise r.error("materials", "no material defined", "at least one [materials.NAME] table")
    materials: dict[str, MaterialSpec] = {}
    face_material = np.full(len(mesh.faces), -1, dtype=np.int64)
    specific = np.zeros(len(mesh.faces), dtype=bool)
    # "all" is a default: a material with a specific selector wins over it.
    ordered = sorted(
        tables.items(), key=lambda kv: kv[1].get("faces", "all") != "all" if isinstance(kv[1], dict) else False
    )
    names = tuple(tables)
    for name, spec in ordered:
        key = f"materials.{name}"
        spec = r.table(spec, key)
        selector = r.get(spec, key, "faces", str, '"all", "group:NAME" or "attribute:NAME=VALUE"', "all")
        try:
            mask = select_faces(mesh, selector, file=r.path, key=f"{key}.faces")
        except ColorstationError as exc:
            raise r.wrap(f"{key}.faces", exc) from None
        if selector != "all":
            clash = mask & specific
            if np.any(clash):
                other = names[face_material[np.argmax(clash)]]
                raise r.error(
                    f"{key}.faces",
                    f"{int(clash.sum())} faces are also in material {other!r}",
                    "each face in one material",
                )
            specific |= mask
        face_material[mask] = names.index(name)
        materials[name] = MaterialSpec(name, r.reflectance(spec, key), selector)
    warnings = []
    unassigned = int(np.sum(face_material < 0))
    if unassigned:
        warnings.append(f"{unassigned} faces belong to no material: they occlude but are not compensated")
    return {n: materials[n] for n in names}, names, face_material, warnings


def _ambient(r: TableReader, data: dict) -> AmbientSpec:
    from colorstation.spectra import WAVELENGTHS

    if "ambient" not in data:
        return AmbientSpec(np.zeros_like(WAVELENGTHS), np.array([0.0, 0.0, 1.0]), 0.0)
    table = r.table(data["ambient"], "ambient")
    path = r.file(table, "ambient", "irradiance")
    try:
        E_up = read_spectrum(path, "irradiance").resampled()
    except ColorstationError as exc:
        raise r.wrap("ambient.irradiance", exc, path) from None
    if np.any(E_up < 0):
        raise r.error("ambient.irradiance", "negative irradiance", "irradiance ≥ 0 in W m⁻² nm⁻¹")
    up = r.vector(table, "ambient", "up", 3, (0.0, 0.0, 1.0))
    if np.linalg.norm(up) == 0:
        raise r.error("ambient.up", "zero vector", "a direction")
    ratio = r.number(table, "ambient", "floor_ratio", 0.2)
    if ratio < 0:
        raise r.error("ambient.floor_ratio", f"negative ({ratio})", "a ratio ≥ 0")
    return AmbientSpec(E_up, up / np.linalg.norm(up), ratio)


def _interreflection(r: TableReader, data: dict) -> InterreflectionSpec:
    table = r.table(data.get("interreflection"), "interreflection", required=False)
    bounces = r.get(table, "interreflection", "bounces", int, f"an integer 0…{MAX_BOUNCES}", 0)
    if not 0 <= bounces <= MAX_BOUNCES:
        raise r.error("interreflection.bounces", f"{bounces} bounces", f"an integer 0…{MAX_BOUNCES} (0 = off)")
    return InterreflectionSpec(bounces)


def _white_source(r: TableReader, table: dict, name: str, ambient: AmbientSpec):
    """``[design] NAME`` as design_white takes it: an illuminant name, an SPD file, or the room's light."""
    from colorstation.spectra import WAVELENGTHS, Spectrum

    value = r.get(table, "design", name, str, 'an illuminant name, a CSV SPD or "room"', "D50")
    if value == "room":
        if not np.any(ambient.irradiance > 0):
            raise r.error(
                f"design.{name}", '"room" needs the room\'s light', "an [ambient] table with an irradiance file"
            )
        return Spectrum(WAVELENGTHS, ambient.irradiance, "irradiance", "room"), "room light"
    if value.lower().endswith((".csv", ".txt", ".ti3", ".cgats")):
        spd_path = r.file(table, "design", name)
        try:
            return read_spectrum(spd_path, "relative"), None
        except ColorstationError as exc:
            raise r.wrap(f"design.{name}", exc, spd_path) from None
    return value, None


def _design(r: TableReader, data: dict, observer: str, ambient: AmbientSpec) -> DesignWhite:
    table = r.table(data.get("design"), "design")
    illuminant, label = _white_source(r, table, "illuminant", ambient)
    # the room's light keeps its own level unless an illuminance is given
    room = label is not None
    illuminance = (
        None if room and "illuminance" not in table else r.number(table, "design", "illuminance", positive=True)
    )
    if illuminance is not None and illuminance > limits.MAX_ILLUMINANCE:
        raise r.error(
            "design.illuminance",
            f"{illuminance:g} lx is brighter than direct sunlight",
            f"lux on the surface, at most {limits.MAX_ILLUMINANCE:g} (a review light: 500-2000)",
        )
    override = r.vector(table, "design", "reference_white", 3) if "reference_white" in table else None
    adapt_to = _white_source(r, table, "adaptation", ambient)[0] if "adaptation" in table else None
    try:
        return design_white(illuminant, illuminance, observer, override, adapt_to, label)
    except ColorstationError as exc:
        raise r.wrap("design.illuminant", exc) from None


def _projector(r: TableReader, name: str, spec, require_measurement: bool = True) -> ProjectorSpec:
    key = f"projectors.{name}"
    spec = r.table(spec, key)
    resolution = r.vector(spec, key, "resolution", 2)
    if np.any(resolution < 1) or np.any(resolution != np.round(resolution)):
        raise r.error(f"{key}.resolution", f"invalid {resolution.tolist()}", "[width, height] positive integers")
    too_big = limits.resolution_problem(int(resolution[0]), int(resolution[1]))
    if too_big:  # every solve allocates a few dozen bytes per pixel: refuse before it tries
        raise r.error(
            f"{key}.resolution",
            too_big,
            f"a projector's resolution, at most {limits.MAX_SIDE} per side and {limits.MAX_PIXELS / 1e6:.0f} M pixels",
        )
    if isinstance(spec.get("intrinsics"), str):  # a lens file, e.g. colorstation register's intrinsics.json
        intr = _intrinsics_file(r, spec, key, resolution)
    else:
        intr = r.table(spec.get("intrinsics"), f"{key}.intrinsics")
    fx, fy = (r.number(intr, f"{key}.intrinsics", k, positive=True) for k in ("fx", "fy"))
    cx, cy = (r.number(intr, f"{key}.intrinsics", k) for k in ("cx", "cy"))
    limits.check_intrinsics(r.error, f"{key}.intrinsics", resolution, (fx, fy), (cx, cy))
    distortion = r.vector(intr if "distortion" in intr else spec, key, "distortion", 5, (0.0,) * 5)
    intrinsics = Intrinsics(int(resolution[0]), int(resolution[1]), fx, fy, cx, cy, tuple(distortion))
    lut = None
    declared = r.get(spec, key, "measurement", str, "a .ti3 file path (relative to the scene file)")
    if require_measurement or (r.base / declared).is_file():
        lut_path = r.file(spec, key, "measurement", limits.MAX_LUT_BYTES)
        try:
            lut = load_lut(lut_path)
        except ColorstationError as exc:
            raise r.wrap(f"{key}.measurement", exc, lut_path) from None
        limits.check_black_below_white(r.error, f"{key}.measurement", lut.XYZ[..., 1])
    surface = None
    if "measurement_surface" in spec:
        s = r.table(spec["measurement_surface"], f"{key}.measurement_surface")
        k2 = f"{key}.measurement_surface"
        cos = r.number(s, k2, "cos_incidence", positive=True)
        if cos > 1:
            raise r.error(f"{k2}.cos_incidence", f"{cos} > 1", "a cosine in (0, 1]")
        surface = MeasurementSurface(r.number(s, k2, "distance", positive=True), cos, r.reflectance(s, k2))
    measurement_pose = r.pose(spec, key, "measurement_pose", required=surface is None)
    tracking = None
    if "tracking" in spec:
        t = r.table(spec["tracking"], f"{key}.tracking")
        body = r.get(t, f"{key}.tracking", "body", int, "an integer body id")
        if not 0 <= body <= limits.MAX_BODY_ID:
            raise r.error(f"{key}.tracking.body", f"body id {body}", "the 0-based id of the body in the 6d line, ≥ 0")
        tracking = TrackingSpec(body, r.pose(t, f"{key}.tracking", "target_to_projector"))
    uniformity = None
    if "uniformity" in spec:
        k3 = f"{key}.uniformity"
        u = r.table(spec["uniformity"], k3)
        declared = r.get(u, k3, "measurement", str, "a uniformity .ti3 file path (relative to the scene file)")
        # a scene may name the file before `measure uniformity` has written it
        if require_measurement or (r.base / declared).is_file():
            path = r.file(u, k3, "measurement")
            try:
                measurement = load_uniformity(path)
            except ColorstationError as exc:
                raise r.wrap(f"{k3}.measurement", exc) from None
            uniformity = UniformitySpec(measurement, r.reflectance(u, k3))
    lut_model = r.get(spec, key, "lut_model", str, '"auto", "on" or "off"', "auto")
    if lut_model not in ("auto", "on", "off"):
        raise r.error(f"{key}.lut_model", f"unknown value {lut_model!r}", '"auto", "on" or "off"')
    pose = r.pose(spec, key, "pose")
    return ProjectorSpec(name, intrinsics, lut, pose, measurement_pose, surface, tracking, uniformity, lut_model)


def _variant(r: TableReader, name: str, spec, materials: dict) -> dict[str, DesiredColour]:
    key = f"variants.{name}"
    spec = r.table(spec, key)
    if not spec:  # it would solve to an image of NaN: nothing on the object is wanted
        example = next(iter(materials))
        raise r.error(key, "no material colour given", f"a colour per material, e.g. {example} = {{ lab = [L, a, b] }}")
    out = {}
    for material, colour in spec.items():
        k = f"{key}.{material}"
        if material not in materials:
            raise r.error(k, f"unknown material {material!r}", f"one of {sorted(materials)}")
        colour = r.table(colour, k)
        kinds = [kind for kind in ("lab", "xyz", "reflectance") if kind in colour]
        if len(kinds) != 1:
            raise r.error(k, f"has {kinds or 'none'} of lab/xyz/reflectance", "exactly one of lab, xyz, reflectance")
        kind = kinds[0]
        value = r.reflectance(colour, k) if kind == "reflectance" else r.vector(colour, k, kind, 3)
        if kind == "xyz" and np.any(value < 0):
            raise r.error(f"{k}.xyz", "negative tristimulus value", "absolute XYZ ≥ 0 in cd/m²")
        if kind == "lab":
            limits.check_lab(r.error, f"{k}.lab", value)
        out[material] = DesiredColour(kind, value)
    return out
