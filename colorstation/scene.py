"""Scene loading and validation (scene TOML, docs/formats.md).

A :class:`Scene` is plain, immutable data: the solvers take it and a pose and
return results. Loading either returns a complete scene or raises
:class:`SceneError` naming the file, the key and what was expected; nothing
is half-loaded.
"""

from __future__ import annotations

import json
import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np

from colorstation.colorimetry import DEFAULT_OBSERVER, DesignWhite, Lab_to_XYZ, cmfs, design_white, reflected_XYZ
from colorstation.errors import ColorstationError, SceneError
from colorstation.geometry.camera import Intrinsics
from colorstation.geometry.mesh import Mesh, load_mesh, select_faces
from colorstation.io.spectrum_files import read_spectrum
from colorstation.io.ti3 import SpectralLUT, load_lut
from colorstation.io.toml_file import read_toml
from colorstation.io.uniformity import UniformityMeasurement, load_uniformity
from colorstation.poses import Pose, load_pose
from colorstation.schema import limits
from colorstation.schema.keys import warn_unknown_keys
from colorstation.spectra import check_reflectance

SCHEMA_VERSION = 1
UNITS = {"m": 1.0, "mm": 0.001}


@dataclass(frozen=True)
class MaterialSpec:
    """A diffuse material: ``reflectance`` (n_λ,) 0…1 on the working shape."""

    name: str
    reflectance: np.ndarray
    selector: str


@dataclass(frozen=True)
class AmbientSpec:
    """Room light: ``E(n) = E_up(λ)·((1 + n·up)/2 + floor_ratio·(1 − n·up)/2)``.

    ``irradiance`` is E_up (n_λ,) in W m⁻² nm⁻¹; ``up`` a unit vector (3,).
    """

    irradiance: np.ndarray
    up: np.ndarray
    floor_ratio: float

    def weight(self, normals: np.ndarray) -> np.ndarray:
        """The geometric factor of E(n) for unit normals (n, 3) -> (n,)."""
        return ambient_weight(normals, self.up, self.floor_ratio)


def ambient_weight(normals: np.ndarray, up: np.ndarray, floor_ratio: float) -> np.ndarray:
    """The contract's ambient model: E(n) / E_up = (1 + n·up)/2 + floor_ratio · (1 − n·up)/2, (n, 3) -> (n,)."""
    c = np.asarray(normals) @ np.asarray(up)
    return (1 + c) / 2 + floor_ratio * (1 - c) / 2


@dataclass(frozen=True)
class InterreflectionSpec:
    """``[interreflection]``: diffuse bounces between the mesh's own faces (0 = off)."""

    bounces: int = 0


# more bounces add less than the spread of a LUT measurement (each one is ≲ 0.3 of the last)
MAX_BOUNCES = 8


@dataclass(frozen=True)
class MeasurementSurface:
    """The surface the LUT was measured on, when it is not the mesh."""

    distance: float
    cos_incidence: float
    reflectance: np.ndarray


@dataclass(frozen=True)
class UniformitySpec:
    """The projector's uniformity measurement and the reflectance (n_λ,) of the surface it was measured on."""

    measurement: UniformityMeasurement
    reflectance: np.ndarray


@dataclass(frozen=True)
class TrackingSpec:
    """Tracking body of a projector and the eq. 1 target-to-projector transform."""

    body: int
    target_to_projector: Pose


@dataclass(frozen=True)
class ProjectorSpec:
    """A projector; ``lut`` is None only in scenes loaded with ``require_measurements=False``."""

    name: str
    intrinsics: Intrinsics
    lut: SpectralLUT | None
    pose: Pose
    measurement_pose: Pose | None
    measurement_surface: MeasurementSurface | None
    tracking: TrackingSpec | None
    uniformity: UniformitySpec | None = None
    lut_model: str = "auto"  # "auto" | "on" | "off": invert a model fitted to a sparse LUT (docs/lut_model.md)


@dataclass(frozen=True)
class DesiredColour:
    """A variant's colour for one material: ``kind`` is lab, xyz or reflectance."""

    kind: str
    value: np.ndarray


@dataclass(frozen=True)
class Scene:
    source: Path
    schema_version: int
    name: str
    units_scale: float
    observer: str
    mesh: Mesh
    materials: Mapping[str, MaterialSpec]
    material_names: tuple[str, ...]
    face_material: np.ndarray
    ambient: AmbientSpec
    white: DesignWhite
    projectors: Mapping[str, ProjectorSpec]
    variants: Mapping[str, Mapping[str, DesiredColour]]
    warnings: tuple[str, ...] = field(default=())
    # [fiducials]: registration targets, name → (3,) position in scene units
    fiducials: Mapping[str, np.ndarray] = field(default_factory=lambda: MappingProxyType({}))
    interreflection: InterreflectionSpec = field(default=InterreflectionSpec())

    def desired_XYZ(self, variant: str) -> dict[str, np.ndarray]:
        """Absolute XYZ (3,) in cd/m² wanted on each material of ``variant``.

        ``lab`` is taken against the reference white, ``xyz`` is absolute on
        the object, ``reflectance`` is the paint under the design illuminant,
        carried to the adapted white when ``[design] adaptation`` is given (CAT16).
        """
        if variant not in self.variants:
            raise SceneError(
                f"unknown variant {variant!r}",
                file=self.source,
                key="variants",
                expected=f"one of {sorted(self.variants)}",
            )
        out = {}
        for material, colour in self.variants[variant].items():
            if colour.kind == "lab":
                out[material] = Lab_to_XYZ(colour.value, self.white.XYZ_n)
            elif colour.kind == "xyz":
                out[material] = colour.value.copy()
            else:
                out[material] = self.white.adapted(reflected_XYZ(self.white.irradiance, colour.value, self.observer))
        return out


class _Reader:
    """Typed access to the TOML tree with errors that name file and key."""

    def __init__(self, path: Path):
        self.path = path
        self.base = path.parent

    def error(self, key: str, message: str, expected: str | None = None) -> SceneError:
        return SceneError(message, file=self.path, key=key, expected=expected)

    def table(self, data: Any, key: str, required: bool = True) -> dict:
        if data is None and not required:
            return {}
        if not isinstance(data, dict):
            raise self.error(key, "missing" if data is None else "not a table", "a [table]")
        return data

    def get(self, data: dict, key: str, name: str, types, expected: str, default=...):
        if name not in data:
            if default is ...:
                raise self.error(f"{key}.{name}" if key else name, "missing", expected)
            return default
        value = data[name]
        if isinstance(value, bool) and bool not in (types if isinstance(types, tuple) else (types,)):
            raise self.error(f"{key}.{name}" if key else name, f"wrong type {value!r}", expected)
        if not isinstance(value, types):
            raise self.error(f"{key}.{name}" if key else name, f"wrong type {value!r}", expected)
        return value

    def vector(self, data: dict, key: str, name: str, n: int, default=...) -> np.ndarray:
        value = self.get(data, key, name, list, f"a list of {n} numbers", default)
        if value is default and default is not ...:
            return np.asarray(default, dtype=np.float64)
        if len(value) != n or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value):
            raise self.error(f"{key}.{name}", f"wrong array length or type {value!r}", f"a list of {n} numbers")
        arr = np.asarray(value, dtype=np.float64)
        if not np.all(np.isfinite(arr)):
            raise self.error(f"{key}.{name}", "not finite", f"{n} finite numbers")
        return arr

    def number(self, data: dict, key: str, name: str, default=..., positive=False) -> float:
        value = float(self.get(data, key, name, (int, float), "a number", default))
        if not np.isfinite(value) or (positive and value <= 0):
            raise self.error(
                f"{key}.{name}", f"invalid value {value!r}", "a positive number" if positive else "a finite number"
            )
        return value

    def file(self, data: dict, key: str, name: str, max_bytes: int = limits.MAX_TEXT_BYTES) -> Path:
        """The existing file ``data[name]`` names (relative to the scene), at most ``max_bytes`` long."""
        value = self.get(data, key, name, str, "a file path (relative to the scene file)")
        try:
            path = (self.base / value).resolve(strict=True)
            problem = None if path.is_file() else "not a file (a directory?)"
            problem = problem or limits.size_problem(path, max_bytes)
        except FileNotFoundError:
            raise self.error(f"{key}.{name}", f"file not found: {self.base / value}", "an existing file") from None
        except (OSError, RuntimeError) as exc:  # RuntimeError: a symlink loop (Python < 3.13)
            loop = isinstance(exc, RuntimeError) or getattr(exc, "errno", None) == 40
            why = "a loop of symbolic links" if loop else (getattr(exc, "strerror", None) or str(exc))
            raise self.error(f"{key}.{name}", f"{self.base / value}: {why}", "an existing file") from None
        if problem:
            raise self.error(f"{key}.{name}", f"{path}: {problem}", "an existing file of a sensible size")
        return path

    def wrap(self, key: str, exc: ColorstationError, path: Path | None = None) -> SceneError:
        """``exc`` as an error of this scene's ``key``. A file outside the scene's folder may be
        anyone's (``../../etc/passwd``): its error says that it is not readable, where (a line
        number) and what was expected, but not the reader's message, which may quote its contents."""
        if path is not None and not path.is_relative_to(self.base):
            line = exc.key if exc.key and re.fullmatch(r"line \d+", exc.key) else None
            where = f" at {line}" if line else ""
            message = f"{path}: cannot be read{where} (contents not shown: the file is outside the scene's folder)"
            return SceneError(message, file=self.path, key=key, expected=exc.expected)
        return SceneError(str(exc), file=self.path, key=key)

    def reflectance(self, data: dict, key: str, name: str = "reflectance") -> np.ndarray:
        path = self.file(data, key, name)
        try:
            return check_reflectance(read_spectrum(path, "reflectance")).resampled()
        except ColorstationError as exc:
            raise self.wrap(f"{key}.{name}", exc, path) from None

    def pose(self, data: dict, key: str, name: str, required=True) -> Pose | None:
        if name not in data and not required:
            return None
        path = self.file(data, key, name)
        try:
            return load_pose(path)
        except ColorstationError as exc:
            raise self.wrap(f"{key}.{name}", exc, path) from None


def load_scene(path: str | Path, *, require_measurements: bool = True) -> Scene:
    """Load and validate a scene TOML file (see docs/formats.md).

    ``require_measurements=False`` accepts projectors whose LUT measurement
    file does not exist yet (their ``lut`` is None): the scene a LUT
    measurement session is set up from, before the first measurement.
    """
    path, data = read_toml(path, lambda p: limits.size_problem(p, limits.MAX_TEXT_BYTES))
    r = _Reader(path)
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


def _intrinsics_file(r: _Reader, spec: dict, key: str, resolution: np.ndarray) -> dict:
    """``intrinsics = "FILE.json"``: ``{"fx", "fy", "cx", "cy", "distortion"?, "resolution"?}`` (the
    ``intrinsics.json`` of ``colorstation register``); its resolution must be the projector's."""
    path = r.file(spec, key, "intrinsics")
    try:
        data = json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise SceneError(f"not valid JSON: {exc}", file=path, expected="an intrinsics JSON file") from None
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


def _fiducials(r: _Reader, data: dict) -> Mapping[str, np.ndarray]:
    """``[fiducials]``: NAME = [x, y, z] in scene units (cross-hair registration targets)."""
    table = r.table(data.get("fiducials", {}), "fiducials")
    out = {}
    for name in table:
        point = r.vector(table, "fiducials", name, 3)
        point.setflags(write=False)
        out[name] = point
    return MappingProxyType(out)


def _materials(r: _Reader, data: dict, mesh: Mesh):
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


def _ambient(r: _Reader, data: dict) -> AmbientSpec:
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


def _interreflection(r: _Reader, data: dict) -> InterreflectionSpec:
    table = r.table(data.get("interreflection"), "interreflection", required=False)
    bounces = r.get(table, "interreflection", "bounces", int, f"an integer 0…{MAX_BOUNCES}", 0)
    if not 0 <= bounces <= MAX_BOUNCES:
        raise r.error("interreflection.bounces", f"{bounces} bounces", f"an integer 0…{MAX_BOUNCES} (0 = off)")
    return InterreflectionSpec(bounces)


def _white_source(r: _Reader, table: dict, name: str, ambient: AmbientSpec):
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


def _design(r: _Reader, data: dict, observer: str, ambient: AmbientSpec) -> DesignWhite:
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


def _projector(r: _Reader, name: str, spec, require_measurement: bool = True) -> ProjectorSpec:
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


def _variant(r: _Reader, name: str, spec, materials: dict) -> dict[str, DesiredColour]:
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
