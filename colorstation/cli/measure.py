"""``colorstation measure``: measure a projector's spectral LUT, or import measurements.

``measure lut --grid 12 --instrument pr670 --port /dev/ttyACM0 --session DIR``
measures every node of the grid (or ``--nodes 0,2,5,…,100`` in percent),
journaling each reading in DIR; run the same command again to resume after
a crash, a timeout or Ctrl-C. The result is DIR/measurement.ti3.
``--simulate`` measures the project's projector simulator through a
simulated instrument instead (no hardware; a simulated PR-655 unless
``--instrument`` names another model). ``measure import FILE --out OUT``
converts an ArgyllCMS .ti3, CSV spectra or a CxF3 file.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from colorstation.cli.instrument import add_connection_arguments, resumable
from colorstation.instruments.models import MODELS

SIMULATED_DEFAULT = "pr655"  # the instrument --simulate measures with when none is named


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "measure",
        help="measure a spectral LUT or import measurements",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    sub = parser.add_subparsers(dest="action", metavar="ACTION")
    sub.required = True

    lut = sub.add_parser("lut", help="measure (or resume measuring) a spectral 3D LUT")
    add_session_arguments(lut)
    add_grid_arguments(lut, plans=True)
    lut.add_argument(
        "--patch-seconds", type=float, default=0.0, metavar="S", help="with --simulate: seconds per simulated reading"
    )
    lut.add_argument("--repeat", type=int, default=1, metavar="K", help="readings per node (averaged)")
    lut.add_argument("--drift-every", type=int, default=0, metavar="N", help="re-read white every N patches")
    lut.add_argument("--remeasure", metavar="R,G,B;…", help="measure these nodes (percent) again")
    lut.add_argument("--pixel", metavar="U,V", help="measured projector pixel (default: the image centre)")
    lut.add_argument("--settle", type=float, default=0.0, metavar="S", help="wait after showing a patch")
    add_connection_arguments(lut)
    lut.add_argument("--quiet", action="store_true", help="no progress lines")
    lut.set_defaults(func=_lut)

    from colorstation.cli.measure_uniformity import add_parser as add_uniformity

    add_uniformity(sub)

    from colorstation.cli.measure_ambient import add_parser as add_ambient

    add_ambient(sub)

    imp = sub.add_parser("import", help="convert an ArgyllCMS .ti3, CSV spectra or a CxF3 file")
    imp.add_argument("source", help="file to import")
    imp.add_argument("--out", required=True, help=".ti3 for a LUT measurement, a directory for spectra")
    imp.set_defaults(func=_import)


def add_session_arguments(
    parser, *, scene_required: bool = False, instrument_required: bool = False, simulated: str = SIMULATED_DEFAULT
) -> None:
    """The options of every measuring session (``measure lut``, ``measure uniformity``, ``measure-gui``).

    ``simulated`` is the instrument model ``--simulate`` measures with when ``--instrument`` names none.
    """
    parser.add_argument(
        "--scene",
        required=scene_required,
        metavar="TOML",
        help="scene file (the projector's lens, measurement surface)",
    )
    parser.add_argument("--projector", metavar="NAME", help="projector name (default: the scene's only one)")
    parser.add_argument(
        "--instrument",
        required=instrument_required,
        choices=list(MODELS),
        help="instrument model" + ("" if instrument_required else f" (with --simulate: default {simulated})"),
    )
    parser.add_argument("--port", help="instrument port (not needed with --simulate)")
    parser.add_argument("--session", required=True, metavar="DIR", help="session directory (journal and result)")
    parser.add_argument("--simulate", action="store_true", help="measure the projector simulator instead")


def add_grid_arguments(parser, *, plans: bool = False) -> None:
    """The LUT's nodes: ``--grid N`` or ``--nodes LIST`` (and, with ``plans``, ``--plan sparse --budget N``)."""
    grid = parser.add_mutually_exclusive_group(required=True)
    grid.add_argument("--grid", type=int, metavar="N", help="N evenly spaced nodes per channel")
    grid.add_argument("--nodes", metavar="LIST", help="node drive values in percent, e.g. 0,2,5,10,18,30,50,75,100")
    if plans:
        grid.add_argument(
            "--plan",
            choices=("sparse",),
            help="sparse: the grid, ramp mid-steps and mixed colours that constrain the LUT model best (with --budget)",
        )
        parser.add_argument("--budget", type=int, metavar="N", help="readings of a --plan sparse session (e.g. 150)")


def scene_projector(scene, name: str | None, file):
    """The projector spec of ``--projector name`` (default: the scene's only one); a MeasurementError otherwise."""
    from colorstation.errors import MeasurementError

    if name is None and len(scene.projectors) != 1:
        raise MeasurementError(
            "the scene has several projectors",
            file=file,
            key="--projector",
            expected="--projector " + "|".join(scene.projectors),
        )
    name = name or next(iter(scene.projectors))
    if name not in scene.projectors:
        raise MeasurementError(
            f"no projector {name!r}", file=file, key="--projector", expected="one of " + ", ".join(scene.projectors)
        )
    return scene.projectors[name]


def _duration(seconds: float) -> str:
    seconds = int(round(seconds))
    if seconds < 60:
        return f"{seconds} s"
    if seconds < 3600:
        return f"{seconds // 60} min {seconds % 60:02d} s"
    return f"{seconds // 3600} h {seconds % 3600 // 60:02d} min"


def _print_progress(p) -> None:
    r, g, b = (100 * x for x in p.rgb)
    print(
        f"patch {p.done}/{p.total}  RGB {r:.4g} {g:.4g} {b:.4g} %  {p.seconds_per_patch:.2f} s/patch  "
        f"{_duration(p.seconds_left)} left",
        file=sys.stderr,
        flush=True,
    )


def _print_drift(d) -> None:
    print(
        f"drift check after {d.after_patches} patches: white Y {d.Y:.5g} cd/m², "
        f"ΔY {d.delta_Y_percent:+.3f} %, Δxy {d.delta_xy:.5f}",
        file=sys.stderr,
        flush=True,
    )


def _scene_context(args):
    """(projector name, pixel, measurement surface or None, scene path) from --scene/--projector/--pixel."""
    from colorstation.errors import MeasurementError

    name, pixel, surface, scene_path = args.projector or "projector", None, None, ""
    if args.scene:
        from colorstation.io.toml_file import preflight_scene

        preflight_scene(args.scene)  # answered before the engine is imported
        from colorstation.scene import load_scene
        from colorstation.simulate.measure import Surface

        scene = load_scene(args.scene, require_measurements=False)
        scene_path = str(Path(args.scene).resolve())
        spec = scene_projector(scene, args.projector, args.scene)
        name = spec.name
        pixel = (spec.intrinsics.width // 2, spec.intrinsics.height // 2)
        if spec.measurement_surface is not None:
            s = spec.measurement_surface
            surface = Surface(s.distance, s.cos_incidence, s.reflectance)
    if args.pixel:
        try:
            u, v = (float(x) for x in args.pixel.split(","))
        except ValueError:
            raise MeasurementError(f"--pixel {args.pixel!r}", key="--pixel", expected="U,V, e.g. 700,525") from None
        pixel = (u, v)
    return name, pixel, surface, scene_path


def _lut(args) -> int:
    from colorstation.cli.instrument import driver_options
    from colorstation.errors import MeasurementError
    from colorstation.instruments.models import open_instrument
    from colorstation.measure.plan import SessionParams, parse_percent_list, parse_remeasure, uniform_nodes
    from colorstation.measure.session import MeasurementSession

    if args.instrument is None:
        if not args.simulate:
            models = "|".join(MODELS)
            expected = f"--instrument {models}, or --simulate"
            raise MeasurementError("no instrument model", key="--instrument", expected=expected)
        args.instrument = SIMULATED_DEFAULT
    if not args.simulate and not args.port:
        raise MeasurementError("no instrument port", key="--port", expected="--port PORT, or --simulate")
    extra = ()
    if args.plan == "sparse":
        from colorstation.measure.sparse_plan import sparse_plan

        if args.budget is None:
            raise MeasurementError("--plan sparse needs a budget", key="--budget", expected="--budget N, e.g. 150")
        nodes, extra = sparse_plan(args.budget)
    elif args.budget is not None:
        raise MeasurementError(
            "--budget is only for --plan sparse", key="--budget", expected="--plan sparse --budget N"
        )
    elif args.grid is not None:
        nodes = uniform_nodes(args.grid)
    else:
        nodes = (parse_percent_list(args.nodes, "--nodes"),) * 3
    name, pixel, surface, scene_path = _scene_context(args)
    params = SessionParams(
        nodes,
        args.instrument,
        repeat=args.repeat,
        drift_every=args.drift_every,
        projector=name,
        scene=scene_path,
        measurement_pixel=pixel,
        simulate=args.simulate,
        extra=extra,
    )
    remeasure = parse_remeasure(args.remeasure, params) if args.remeasure else ()
    options = driver_options(args.instrument, args)
    simulator, display, port = None, None, args.port
    if args.simulate:
        from colorstation.simulate.measure import simulated_station

        simulator, display, port, sim_options = simulated_station(
            args.instrument, surface, patch_seconds=args.patch_seconds
        )
        options.update(sim_options)
    try:
        instrument = open_instrument(args.instrument, port, timeout_s=args.timeout, **options)
        session = MeasurementSession(
            args.session,
            params,
            instrument,
            display,
            settle_s=args.settle,
            progress=None if args.quiet else _print_progress,
            on_drift=_print_drift,
        )
        with resumable("measure", args.session):
            result = session.run(remeasure)
    finally:
        if simulator is not None:
            simulator.stop()
    for warning in result.warnings:
        print(f"warning: {warning}", file=sys.stderr)
    print(
        f"{result.patches} patches ({result.resumed_from} from earlier runs, {result.measured_now} now)",
        file=sys.stderr,
    )
    print(result.path)
    return 0


def _import(args) -> int:
    from colorstation.io.read import import_file

    for line in import_file(args.source, args.out):
        print(line)
    return 0
