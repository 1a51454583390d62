"""One validation from start to report: solve, plan, measure (journaled), evaluate, write.

:func:`validate` is what ``colorstation validate`` runs. The instrument and
the :class:`~colorstation.validation.measure.Aimer` are given by the
caller: a real spectroradiometer with an aimer that asks the engineer, or
:func:`simulated_instrument` (``--simulate``), which measures the project's
projector simulator in-process or through a pty instrument simulator.
"""

from __future__ import annotations

from dataclasses import dataclass
from datetime import datetime
from pathlib import Path

from colorstation.colorimetry import spectral_to_XYZ
from colorstation.instruments.base import Instrument
from colorstation.poses import Pose
from colorstation.solve.frame import ProjectorFrame, SolveOptions
from colorstation.solve.offset import AUTO
from colorstation.station import Station
from colorstation.validation.criteria import metric_name
from colorstation.validation.measure import (
    Aimer,
    SessionOutcome,
    SimulatedProjection,
    SpectrumInstrument,
    lut_model,
    run_session,
    session_params,
)
from colorstation.validation.plan import (
    SEED,
    ValidationError,
    ValidationPoint,
    choose_points,
    default_margin,
    points_at_pixels,
    write_plan,
)
from colorstation.validation.report import build_report, evaluate_points, write_report
from colorstation.validation.stray import stray_summary

LUT_KEYWORDS = (
    "CREATED",
    "INSTRUMENT",
    "INSTRUMENT_MODEL",
    "INSTRUMENT_IDENTITY",
    "DESCRIPTOR",
    "SIMULATED",
    "MEASUREMENT_PIXEL",
    "REPEATS",
)


@dataclass(frozen=True)
class ValidationResult:
    """A finished validation: the report data, the files written and what the session did."""

    report: dict
    paths: dict[str, Path]
    outcome: SessionOutcome
    frame: ProjectorFrame
    points: list[ValidationPoint]


def _require_one_of(what: str, name: str, choices, source) -> None:
    """A ValidationError naming the option ``--what`` unless ``name`` is one of the scene's ``choices``."""
    if name not in choices:
        raise ValidationError(
            f"unknown {what} {name!r}", file=source, key=f"--{what}", expected="one of " + ", ".join(sorted(choices))
        )


def plan_points(
    station: Station,
    variant: str,
    projector: str,
    *,
    points: int | None = None,
    pixels=None,
    out_of_gamut: str = "black",
    seed: int = SEED,
    margin: int | None = None,
    pose: Pose | None = None,
    lightness: tuple[float, float | str] = (1.0, 0.0),
) -> tuple[ProjectorFrame, list[ValidationPoint]]:
    """Solve ``variant`` at full resolution and choose the validation points (``points`` N, or ``pixels``).

    ``pose`` is the projector's pose (default: the scene's; the app passes the tracked or
    adjusted one), ``lightness`` (S_g, A_g) the eq. 6 adjustment the review uses (A_g a
    number or "auto", resolved on this frame: ``frame.lightness_offset``).
    """
    scene = station.scene
    _require_one_of("projector", projector, scene.projectors, scene.source)
    _require_one_of("variant", variant, scene.variants, scene.source)
    if (points is None) == (pixels is None):
        raise ValidationError(
            "give either a number of points or pixels", key="--points", expected="--points N or --pixels u,v;u,v…"
        )
    if points is not None and (not isinstance(points, int) or points < 1):
        raise ValidationError(f"{points!r} validation points", key="--points", expected="an integer N ≥ 1")
    geometry = station.geometry(projector, pose)
    options = SolveOptions(out_of_gamut=out_of_gamut, lightness_scale=lightness[0], lightness_offset=lightness[1])
    frame = station.solve(projector, variant, options, geometry=geometry)
    if pixels is not None:
        return frame, points_at_pixels(frame, geometry, scene.material_names, pixels)
    return frame, choose_points(frame, geometry, scene.material_names, points, seed=seed, margin=margin)


def simulated_instrument(
    scene,
    model=None,
    *,
    projector: str | None = None,
    instrument_model: str | None = None,
    gain: float = 1.0,
    noise: float = 0.0,
    seed: int = 0,
):
    """``--simulate``: an instrument, its aimer and a ``stop()`` to call when done.

    ``model`` is the :class:`~colorstation.simulate.projector.ProjectorModel`
    that made the LUT; by default
    :func:`~colorstation.validation.measure.lut_model` of ``projector``. Without
    ``instrument_model`` the reading is taken in-process
    (:class:`SpectrumInstrument`, with ``gain`` and ``noise``); with one,
    through that model's pty simulator and real driver.
    """
    if model is None:
        model = lut_model(scene, projector)
    if instrument_model is None:
        instrument = SpectrumInstrument(gain, noise, seed)
        return instrument, SimulatedProjection(scene, model, instrument), lambda: None
    from colorstation.instruments.base import open_instrument
    from colorstation.simulate.measure import simulated_station

    simulator, _, port, options = simulated_station(instrument_model)
    instrument = open_instrument(instrument_model, port, **options)
    return instrument, SimulatedProjection(scene, model, simulator), simulator.stop


def _info(
    station: Station,
    variant: str,
    projector: str,
    instrument: Instrument,
    simulate: bool,
    out_of_gamut: str,
    outcome: SessionOutcome,
    session: Path,
    plan: dict,
) -> dict:
    scene = station.scene
    lut = scene.projectors[projector].lut
    a = scene.ambient
    identities = {r.identity for r in outcome.readings.values() if r.identity}
    return {
        "scene": str(Path(scene.source).resolve()),
        "scene_name": scene.name,
        "variant": variant,
        "projector": projector,
        "observer": scene.observer,
        "design": scene.white.description,
        "reference_white_XYZ": [float(x) for x in scene.white.XYZ_n],
        "lut": {
            "file": str(lut.source),
            "created": lut.keywords.get("CREATED"),
            "keywords": {k: lut.keywords[k] for k in LUT_KEYWORDS if k in lut.keywords},
        },
        "lut_model": station.luts(projector).lut_fit.to_dict(),
        "instrument": {
            "model": instrument.model,
            "label": instrument.label,
            "simulated": simulate,
            "identity": sorted(identities),
        },
        "out_of_gamut": out_of_gamut,
        "date": datetime.now().isoformat(timespec="seconds"),
        "ambient": {
            "illuminance_up_lux": float(spectral_to_XYZ(a.irradiance, scene.observer)[1]),
            "up": [float(x) for x in a.up],
            "floor_ratio": float(a.floor_ratio),
        },
        "plan": plan,
        "session": {
            "directory": str(session),
            "measured_now": outcome.measured_now,
            "resumed_from": outcome.resumed_from,
            "dropped": outcome.dropped,
        },
    }


def validate(
    station: Station,
    variant: str,
    projector: str,
    out: str | Path,
    instrument: Instrument,
    aimer: Aimer,
    *,
    points: int | None = None,
    pixels=None,
    metric: str = "de76",
    out_of_gamut: str = "black",
    session: str | Path | None = None,
    seed: int = SEED,
    margin: int | None = None,
    simulate: bool = False,
    progress=None,
    pose: Pose | None = None,
    lightness: tuple[float, float | str] = (1.0, 0.0),
    on_plan=None,
) -> ValidationResult:
    """Run (or resume) a validation and write its report into ``out``; ``pose`` and
    ``lightness`` as for :func:`plan_points`; ``on_plan(frame, points)`` is called once the
    image is solved and the points chosen, before the first reading (the app shows the image).

    Writes, before measuring, ``out/plan.json`` (where to aim) and the
    compensated image to project (``out/NAME.rgb.png`` etc., as
    ``compensate`` writes it); the journal goes to ``session`` (default
    ``out``); after measuring, ``report.json``, ``points.csv`` and ``report.html``.
    """
    metric = metric_name(metric)
    out = Path(out)
    session = Path(session) if session is not None else out
    frame, chosen = plan_points(
        station,
        variant,
        projector,
        points=points,
        pixels=pixels,
        out_of_gamut=out_of_gamut,
        seed=seed,
        margin=margin,
        pose=pose,
        lightness=lightness,
    )
    if on_plan is not None:
        on_plan(frame, chosen)
    geometry_size = (frame.mask.shape[1], frame.mask.shape[0])
    plan = {
        "points_requested": points,
        "pixels_given": pixels is not None,
        "seed": seed,
        "margin_px": default_margin(*geometry_size) if margin is None else margin,
    }
    write_plan(
        out / "plan.json",
        chosen,
        {
            "scene": str(station.scene.source),
            "variant": variant,
            "projector": projector,
            "units_scale_m": station.scene.units_scale,
            **plan,
        },
    )
    from colorstation.io.outputs import write_projector_outputs

    write_projector_outputs(out, frame)
    params = session_params(
        str(Path(station.scene.source).resolve()), variant, projector, instrument.model, simulate, chosen
    )
    outcome = run_session(session, params, chosen, instrument, aimer, progress)
    rows = evaluate_points(chosen, outcome.readings, station.scene.observer, station.scene.white.XYZ_n, metric)
    info = _info(station, variant, projector, instrument, simulate, out_of_gamut, outcome, session, plan)
    used = pose or station.scene.projectors[projector].pose
    info.update(
        pose={
            "given": pose is not None,
            "position": [float(x) for x in used.position],
            "rotation": [[float(x) for x in row] for row in used.rotation],
        },
        # A_g "auto" (Siegl eq. 7–8) is resolved by the solve: the report gives the offset used
        lightness={"S_g": float(lightness[0]), "A_g": frame.lightness_offset, "A_g_auto": lightness[1] == AUTO},
    )
    options = SolveOptions(
        out_of_gamut=out_of_gamut, lightness_scale=lightness[0], lightness_offset=frame.lightness_offset
    )
    info["stray"] = stray_summary(
        station, projector, variant, options, station.geometry(projector, pose), frame, [p.pixel for p in chosen]
    )
    report = build_report(rows, metric, info)
    return ValidationResult(report, write_report(out, report), outcome, frame, chosen)
