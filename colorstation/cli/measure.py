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

import sys
from contextlib import contextmanager
from pathlib import Path

from colorstation.cli import add_command_with_actions
from colorstation.cli.instrument import add_connection_arguments, resumable
from colorstation.instruments.models import MODELS

SIMULATED_DEFAULT = "pr655"  # the instrument --simulate measures with when none is named


def register(subparsers) -> None:
    sub = add_command_with_actions(subparsers, "measure", "measure a spectral LUT or import measurements", __doc__)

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
    parser,
    *,
    scene_required: bool = False,
    instrument_required: bool = False,
    simulated: str = SIMULATED_DEFAULT,
    projector: bool = True,
    scene_help: str = "scene file (the projector's lens, measurement surface)",
    simulate_help: str = "measure the projector simulator instead",
    result: str = "result",
) -> None:
    """The options of every measuring session (``measure lut``, ``measure uniformity``, ``measure ambient``,
    ``measure-gui``).

    ``simulated`` is the instrument model ``--simulate`` measures with when ``--instrument`` names none;
    ``projector`` adds ``--projector`` (the room light is read with every projector black); ``result``
    names what the session directory receives besides the journal.
    """
    parser.add_argument("--scene", required=scene_required, metavar="TOML", help=scene_help)
    if projector:
        parser.add_argument("--projector", metavar="NAME", help="projector name (default: the scene's only one)")
    parser.add_argument(
        "--instrument",
        required=instrument_required,
        choices=list(MODELS),
        help="instrument model" + ("" if instrument_required else f" (with --simulate: default {simulated})"),
    )
    parser.add_argument("--port", help="instrument port (not needed with --simulate)")
    parser.add_argument("--session", required=True, metavar="DIR", help=f"session directory (journal and {result})")
    parser.add_argument("--simulate", action="store_true", help=simulate_help)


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


def session_parts(args):
    """(SessionParams, measurement surface or None) of a LUT session from ``measure lut``'s options
    (the app's measurement dialog reuses it; its setup has no --plan, --budget or --remeasure)."""
    from colorstation.errors import MeasurementError
    from colorstation.measure.plan import SessionParams, parse_percent_list, uniform_nodes

    if args.instrument is None and not args.simulate:
        expected = f"--instrument {'|'.join(MODELS)}, or --simulate"
        raise MeasurementError("no instrument model", key="--instrument", expected=expected)
    if not args.simulate and not args.port:
        raise MeasurementError("no instrument port", key="--port", expected="--port PORT, or --simulate")
    plan, budget = getattr(args, "plan", None), getattr(args, "budget", None)
    extra = ()
    if plan == "sparse":
        from colorstation.measure.sparse_plan import sparse_plan

        if budget is None:
            raise MeasurementError("--plan sparse needs a budget", key="--budget", expected="--budget N, e.g. 150")
        nodes, extra = sparse_plan(budget)
    elif budget is not None:
        raise MeasurementError(
            "--budget is only for --plan sparse", key="--budget", expected="--plan sparse --budget N"
        )
    elif args.grid is not None:
        nodes = uniform_nodes(args.grid)
    elif args.nodes:
        nodes = (parse_percent_list(args.nodes, "--nodes"),) * 3
    else:
        raise MeasurementError("no grid", key="--grid", expected="--grid N or --nodes LIST")
    name, pixel, surface, scene_path = _scene_context(args)
    params = SessionParams(
        nodes,
        args.instrument or SIMULATED_DEFAULT,
        repeat=args.repeat,
        drift_every=args.drift_every,
        projector=name,
        scene=scene_path,
        measurement_pixel=pixel,
        simulate=args.simulate,
        extra=extra,
    )
    return params, surface


class _BothDisplays:
    """With ``--simulate`` and a display of the caller's: the patch goes on it and lights the simulated instrument."""

    def __init__(self, *displays):
        self.displays = displays

    def show(self, rgb) -> None:
        for display in self.displays:
            display.show(rgb)


class _WatchedInstrument:
    """The instrument, reporting each reading to ``on_reading``."""

    def __init__(self, instrument, on_reading):
        self.instrument, self.on_reading = instrument, on_reading

    def __enter__(self):
        self.instrument.__enter__()
        return self

    def __exit__(self, *exc) -> None:
        self.instrument.__exit__(*exc)

    def measure(self):
        reading = self.instrument.measure()
        self.on_reading(reading)
        return reading


@contextmanager
def lut_session(args, params, surface, *, display=None, on_reading=None, progress=None, on_drift=None):
    """The :class:`MeasurementSession` of ``params`` in ``args.session``, on the instrument ``args`` names.

    With ``args.simulate`` a simulated station (lit at ``surface``) measures the projector
    simulator, and stops when the block ends; ``display``, when given, shows the patches too.
    ``on_reading(reading)`` follows each reading (the app's last Y).
    """
    from colorstation.cli.instrument import driver_options
    from colorstation.instruments.models import open_instrument
    from colorstation.measure.session import MeasurementSession

    options = driver_options(params.instrument, args)
    simulator, port = None, args.port
    if args.simulate:
        from colorstation.simulate.measure import simulated_station

        simulator, sim_display, port, sim_options = simulated_station(
            params.instrument, surface, patch_seconds=args.patch_seconds
        )
        options.update(sim_options)
        display = sim_display if display is None else _BothDisplays(display, sim_display)
    try:
        instrument = open_instrument(params.instrument, port, timeout_s=args.timeout, **options)
        if on_reading is not None:
            instrument = _WatchedInstrument(instrument, on_reading)
        yield MeasurementSession(
            args.session, params, instrument, display, settle_s=args.settle, progress=progress, on_drift=on_drift
        )
    finally:
        if simulator is not None:
            simulator.stop()


def _lut(args) -> int:
    from colorstation.measure.plan import parse_remeasure

    params, surface = session_parts(args)
    remeasure = parse_remeasure(args.remeasure, params) if args.remeasure else ()
    progress = None if args.quiet else _print_progress
    with lut_session(args, params, surface, progress=progress, on_drift=_print_drift) as session:
        with resumable("measure", args.session):
            result = session.run(remeasure)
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
