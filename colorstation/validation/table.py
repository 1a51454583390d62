"""The paper's Table 1 on the station: one session over several poses, methods and projectors.

:func:`validate_table` solves the variant for every pose × method (two
projectors are split together, so the partner's light is part of what is
measured), chooses the points once per pose (on the first method's image)
and measures the same pixels for every method, in one journal
(``journal.jsonl``, resumable as :func:`colorstation.validation.run.validate`).
Each run's image to project is written to ``out/POSE/METHOD/``; the
report (:mod:`.table_report`) puts the predicted ΔE beside the measured one.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from colorstation.solve.frame import ProjectorFrame, SolveOptions
from colorstation.solve.offset import AUTO
from colorstation.station import Station
from colorstation.validation.measure import Aimer, SpectrumInstrument, lut_model, run_session, session_params
from colorstation.validation.plan import SEED, ValidationError, ValidationPoint, choose_points, points_at_pixels
from colorstation.validation.plan import write_plan as write_plan_file
from colorstation.vocabulary import SOLVE_METHODS


@dataclass(frozen=True)
class PartnerLight:
    """The second projector's pixel at a point: drive (3,), distance (scene units), −r·n."""

    rgb: tuple[float, float, float]
    distance: float
    cos_incidence: float


@dataclass
class Run:
    """One row of Table 1: a pose and a method, its frames and points (global numbers)."""

    pose: str
    method: str
    frames: dict[str, ProjectorFrame]
    points: list[ValidationPoint]
    partner: dict[int, PartnerLight]

    @property
    def key(self) -> str:
        return f"{self.pose}/{self.method}"


def parse_methods(text: str) -> list[str]:
    """``lut,matrix,none`` → the list, checked against the vocabulary's SOLVE_METHODS."""
    methods = [m.strip() for m in text.split(",") if m.strip()]
    bad = [m for m in methods if m not in SOLVE_METHODS.names]
    if not methods or bad or len(set(methods)) != len(methods):
        raise ValidationError(
            f"bad --methods {text!r}", key="--methods", expected="distinct names of " + ", ".join(SOLVE_METHODS.names)
        )
    return methods


def _solve(station, variant, projectors, method, pose, options) -> dict[str, ProjectorFrame]:
    options = replace(options, method=method)
    lead = projectors[0]
    if len(projectors) == 1:
        return {lead: station.solve(lead, variant, options, pose=pose)}
    if method != "lut":
        raise ValidationError(
            f"two projectors are split with the LUT method; {method!r} has no split",
            key="--methods",
            expected="--methods lut with two --projector",
        )
    from colorstation.split.overlap import solve_overlapping

    return solve_overlapping(station, projectors, variant, options, {} if pose is None else {lead: pose})


def _partner_light(station, lead_geometry, partner: str, frame: ProjectorFrame, points) -> dict[int, PartnerLight]:
    """Which points the partner projector also lights, and with what drive.

    The partner pixel is the split's (:func:`colorstation.split.correspondence.partner_rows`:
    nearest pixel, depth test), so what is measured is what the split solved for,
    across a material edge too (the split's border band is solved with that light).
    """
    from colorstation.split.correspondence import partner_rows

    spec = station.scene.projectors[partner]
    geometry = station.geometry(partner)
    partner_of = partner_rows(lead_geometry, geometry, spec.intrinsics, same_material=False)
    row_of = np.full(lead_geometry.size, -1, dtype=np.int64)
    row_of[lead_geometry.index] = np.arange(lead_geometry.index.size)
    rgb = frame.rgb.reshape(-1, 3)
    out = {}
    for p in points:
        row = partner_of[row_of[p.pixel[1] * lead_geometry.width + p.pixel[0]]]
        if row < 0:
            continue
        drive = rgb[geometry.index[row]]
        to_lens = spec.pose.position - np.asarray(p.point)
        d = float(np.linalg.norm(to_lens))
        cos = float(np.dot(to_lens / d, p.normal))
        if cos > 0 and np.all(np.isfinite(drive)):
            out[p.index] = PartnerLight(tuple(float(c) for c in drive), d, cos)
    return out


def plan_runs(
    station: Station,
    variant: str,
    projectors: list[str],
    poses: dict[str, object],
    methods: list[str],
    *,
    points: int = 12,
    seed: int = SEED,
    out_of_gamut: str = "black",
    lightness: tuple[float, float | str] = (1.0, 0.0),
) -> list[Run]:
    """Every pose × method solved, with the same pixels per pose; ``poses`` {name: Pose or None (the scene's)}."""
    for name in projectors:
        station.check_projector(name)
    if len(projectors) > 2 or len(set(projectors)) != len(projectors):
        raise ValidationError(
            f"projectors {projectors}", key="--projector", expected="one projector, or two different ones (a split)"
        )
    station.scene.desired_XYZ(variant)
    options = SolveOptions(out_of_gamut=out_of_gamut, lightness_scale=lightness[0], lightness_offset=lightness[1])
    lead, names = projectors[0], station.scene.material_names
    runs, number = [], 0
    for pose_name, pose in poses.items():
        frames = {m: _solve(station, variant, projectors, m, pose, options) for m in methods}
        geometry = station.geometry(lead, pose)
        chosen = choose_points(frames[methods[0]][lead], geometry, names, points, seed=seed)
        pixels = [p.pixel for p in chosen]
        for method in methods:
            pts = points_at_pixels(frames[method][lead], geometry, names, pixels)
            pts = [replace(p, index=number + k + 1) for k, p in enumerate(pts)]
            number += len(pts)
            partner = (
                _partner_light(station, geometry, projectors[1], frames[method][projectors[1]], pts)
                if len(projectors) == 2
                else {}
            )
            runs.append(Run(pose_name, method, frames[method], pts, partner))
    return runs


class SimulatedRuns:
    """An :class:`Aimer` for ``--simulate``: the simulated projectors light each run's point, plus the room.

    models : {projector: ProjectorModel}; sink : ``set_spectrum(wavelength_nm, radiance)``.
    """

    def __init__(self, scene, projectors: list[str], models: dict, sink, runs: list[Run]):
        self.scene, self.projectors, self.models, self.sink = scene, projectors, models, sink
        self.run_of = {p.index: run for run in runs for p in run.points}

    def radiance(self, point: ValidationPoint) -> np.ndarray:
        """(n_λ,) W sr⁻¹ m⁻² nm⁻¹ at ``point``: its pixel's light, the partner's (eq. 4) and the room's."""
        from colorstation.simulate.physics import ambient_radiance, radiance_on_surface

        scene = self.scene
        m = scene.materials[point.material].reflectance
        s = scene.units_scale
        lead = self.models[self.projectors[0]]
        L = radiance_on_surface(lead, np.array([point.rgb]), point.distance * s, point.cos_incidence, m)[0]
        other = self.run_of[point.index].partner.get(point.index)
        if other is not None:
            model = self.models[self.projectors[1]]
            L = L + radiance_on_surface(model, np.array([other.rgb]), other.distance * s, other.cos_incidence, m)[0]
        a = scene.ambient
        return L + ambient_radiance(a.irradiance, a.up, a.floor_ratio, np.array([point.normal]), m)[0]

    def aim(self, point: ValidationPoint, done: int, total: int) -> None:
        from colorstation.spectra import WAVELENGTHS

        self.sink.set_spectrum(WAVELENGTHS, self.radiance(point))


class AnnounceRuns:
    """Wraps an aimer: says, before a run's first point, which pose and image to set up."""

    def __init__(self, aimer: Aimer, runs: list[Run], out: Path, announce: Callable[[str], None]):
        self.aimer, self.out, self.announce = aimer, out, announce
        self.run_of = {p.index: run for run in runs for p in run.points}
        self.current = None

    def aim(self, point: ValidationPoint, done: int, total: int) -> None:
        run = self.run_of[point.index]
        if run is not self.current:
            self.current = run
            images = ", ".join(str(self.out / run.pose / run.method / f"{n}.rgb.png") for n in run.frames)
            self.announce(f"run {run.key}: projector(s) at pose {run.pose!r}, project {images}")
        self.aimer.aim(point, done, total)


def _lightness_record(lightness: tuple, runs: list[Run], lead: str) -> dict:
    """report.json's ``lightness``: S_g, A_g used (with "auto", each run's in A_g_by_run, A_g their largest)."""
    used = {run.key: run.frames[lead].lightness_offset for run in runs}
    auto = lightness[1] == AUTO
    offset = max(used.values(), default=0.0) if auto else float(lightness[1])
    return {"S_g": float(lightness[0]), "A_g": offset, "A_g_auto": auto, "A_g_by_run": used}


def validate_table(
    station: Station,
    variant: str,
    projectors: list[str],
    poses: dict[str, object],
    methods: list[str],
    out: str | Path,
    instrument=None,
    aimer: Aimer | None = None,
    *,
    points: int = 12,
    metric: str = "de76",
    out_of_gamut: str = "black",
    session: str | Path | None = None,
    seed: int = SEED,
    simulate: bool = False,
    noise: float = 0.0,
    progress=None,
    announce: Callable[[str], None] | None = None,
    lightness: tuple[float, float | str] = (1.0, 0.0),
    pdf: bool = False,
    registration: dict | None = None,
) -> dict:
    """Plan, measure (one journal) and report every run; returns the report (report.json's data).

    With ``simulate`` and no ``instrument``, an in-process simulated
    spectroradiometer (``noise``) reads the simulated projectors.
    ``registration`` (validation.registration's section) is added to the report.
    """
    from colorstation.io.outputs import write_projector_outputs
    from colorstation.validation.criteria import metric_name
    from colorstation.validation.table_report import build_table_report, write_table_report

    metric = metric_name(metric)
    out = Path(out)
    session = Path(session) if session is not None else out
    runs = plan_runs(
        station,
        variant,
        projectors,
        poses,
        methods,
        points=points,
        seed=seed,
        out_of_gamut=out_of_gamut,
        lightness=lightness,
    )
    for run in runs:
        run_dir = out / run.pose / run.method
        for frame in run.frames.values():
            write_projector_outputs(run_dir, frame)
        context = {"scene": str(station.scene.source), "variant": variant, "pose": run.pose, "method": run.method}
        write_plan_file(run_dir / "plan.json", run.points, {**context, "projectors": projectors})
    if simulate and instrument is None:
        instrument = SpectrumInstrument(noise=noise, seed=seed)
        models = {name: lut_model(station.scene, name) for name in projectors}  # the truth of each LUT
        aimer = SimulatedRuns(station.scene, projectors, models, instrument, runs)
    if instrument is None or aimer is None:
        raise ValidationError(
            "no instrument", key="--instrument", expected="--instrument MODEL --port PORT, or --simulate"
        )
    if announce is not None:
        aimer = AnnounceRuns(aimer, runs, out, announce)
    every = [p for run in runs for p in run.points]
    params = session_params(
        str(Path(station.scene.source).resolve()), variant, ",".join(projectors), instrument.model, simulate, every
    )
    params["runs"] = [{"pose": r.pose, "method": r.method, "points": len(r.points)} for r in runs]
    outcome = run_session(session, params, every, instrument, aimer, progress)
    info = {
        "scene": str(Path(station.scene.source).resolve()),
        "scene_name": station.scene.name,
        "variant": variant,
        "projectors": projectors,
        "poses": list(poses),
        "methods": methods,
        "design": station.scene.white.description,
        "observer": station.scene.observer,
        "reference_white_XYZ": [float(x) for x in station.scene.white.XYZ_n],
        "out_of_gamut": out_of_gamut,
        "lightness": _lightness_record(lightness, runs, projectors[0]),
        "instrument": {"model": instrument.model, "label": instrument.label, "simulated": simulate},
        "session": {
            "directory": str(session),
            "measured_now": outcome.measured_now,
            "resumed_from": outcome.resumed_from,
        },
    }
    if registration is not None:
        info["registration"] = registration
    report = build_table_report(runs, outcome.readings, station.scene, metric, info)
    write_table_report(out, report, runs, station.scene, pdf=pdf)
    return report
