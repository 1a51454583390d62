"""``colorstation measure ambient``: the room's light, read on the white tile with every projector black.

``measure ambient --scene S (--instrument M --port P | --simulate) --session DIR
[--tile REFLECTANCE.csv] [--facing X,Y,Z] [--repeat K]`` reads the
spectroradiometer aimed at a diffuse white tile lying in the reviewed area,
K times (averaged), and turns the radiance into the irradiance on a surface
facing the scene's ``[ambient] up``: ``E_up = π L / (ρ_tile · w(n))``
(formats.md, "Room light"). It writes DIR/ambient.csv and prints the
``[ambient] irradiance = "…"`` line to put in the scene, with the drift of
the white tile from the scene's present room light. Every reading is
journaled: the same command resumes after a crash, a timeout or Ctrl-C.
``--simulate`` reads a simulated instrument lit by the scene's own room light
(``--simulate-room CSV`` and ``--simulate-scale F`` change it).
"""

from __future__ import annotations

import sys
from pathlib import Path

from colorstation.cli.instrument import add_connection_arguments, resumable
from colorstation.cli.measure import add_session_arguments

SIMULATED_INSTRUMENT = "cs2000"
"""The instrument simulated when --simulate is given without --instrument."""


def add_parser(sub) -> None:
    p = sub.add_parser("ambient", help="read the room light on the white tile (projectors black)", description=__doc__)
    add_session_arguments(
        p,
        scene_required=True,
        simulated=SIMULATED_INSTRUMENT,
        projector=False,
        scene_help="scene file (its [ambient] up and design white)",
        simulate_help="read a simulated instrument in a simulated room",
        result="ambient.csv",
    )
    p.add_argument("--tile", metavar="CSV", help="the tile's reflectance (default: the LUT's measurement_surface)")
    p.add_argument("--facing", metavar="X,Y,Z", help="the tile's normal in scene coordinates (default: [ambient] up)")
    p.add_argument("--repeat", type=int, default=3, metavar="K", help="readings, averaged (default 3)")
    p.add_argument(
        "--drift-threshold",
        type=float,
        metavar="DE",
        help="ΔE*ab of the white tile that counts as a changed room (default 1)",
    )
    p.add_argument("--simulate-room", metavar="CSV", help="with --simulate: E_up of the room (default: the scene's)")
    p.add_argument("--simulate-scale", type=float, default=1.0, metavar="F", help="with --simulate: room light × F")
    p.add_argument("--simulate-seconds", type=float, default=0.0, metavar="S", help="with --simulate: s per reading")
    add_connection_arguments(p)
    p.add_argument("--quiet", action="store_true", help="no progress lines")
    p.set_defaults(func=run)


def _vector(text: str, key: str):
    import numpy as np

    from colorstation.errors import MeasurementError

    try:
        v = np.array([float(x) for x in text.split(",")])
    except ValueError:
        v = np.zeros(0)
    if v.shape != (3,) or not np.all(np.isfinite(v)) or not np.linalg.norm(v) > 0:
        raise MeasurementError(f"{key} {text!r}", key=key, expected="a direction X,Y,Z, e.g. 0,0,1")
    return v / np.linalg.norm(v)


def tile_reflectance(scene, tile: str | None):
    """The tile's reflectance (n_λ,) and where it came from: --tile, else a projector's measurement_surface."""

    from colorstation.errors import MeasurementError

    if tile:
        from colorstation.io.spectrum_files import read_spectrum
        from colorstation.spectra import check_reflectance

        return check_reflectance(read_spectrum(tile, "reflectance"), key="--tile").resampled(), str(
            Path(tile).resolve()
        )
    for name, spec in scene.projectors.items():
        if spec.measurement_surface is not None:
            return spec.measurement_surface.reflectance, f"projectors.{name}.measurement_surface.reflectance"
    raise MeasurementError(
        "no white tile reflectance",
        file=scene.source,
        key="--tile",
        expected="--tile REFLECTANCE.csv, or a projector with a measurement_surface in the scene",
    )


def session_parts(args, scene):
    """(params, tile reflectance) of an ambient session from the command's options (the app reuses it)."""
    import numpy as np

    from colorstation.errors import MeasurementError
    from colorstation.measure.ambient_session import AmbientParams

    if not args.simulate and not (args.instrument and args.port):
        raise MeasurementError(
            "no instrument", key="--instrument", expected="--instrument MODEL --port PORT, or --simulate"
        )
    facing = scene.ambient.up if not args.facing else _vector(args.facing, "--facing")
    weight = float(scene.ambient.weight(np.asarray(facing)[None])[0])
    reflectance, tile = tile_reflectance(scene, args.tile)
    params = AmbientParams(
        args.instrument or SIMULATED_INSTRUMENT,
        int(args.repeat),
        tuple(float(x) for x in facing),
        weight,
        tile,
        str(Path(args.scene).resolve()),
        bool(args.simulate),
    )
    return params, reflectance


def simulated_room(scene, room: str | None, scale: float):
    """E_up (n_λ,) W m⁻² nm⁻¹ of the simulated room: ``room`` (a CSV) or the scene's [ambient], × ``scale``."""
    import numpy as np

    from colorstation.errors import MeasurementError

    if room:
        from colorstation.io.spectrum_files import read_spectrum

        E_up = read_spectrum(room, "irradiance").resampled()
    else:
        E_up = scene.ambient.irradiance
    if not scale >= 0 or not np.any(E_up > 0):
        raise MeasurementError(
            "the simulated room is dark",
            key="--simulate-room" if scale >= 0 else "--simulate-scale",
            expected="a scene with an [ambient] irradiance, or --simulate-room CSV, and --simulate-scale ≥ 0",
        )
    return E_up * scale


def read_room(
    params,
    reflectance,
    directory,
    *,
    instrument=None,
    port=None,
    options=None,
    room=None,
    seconds=0.0,
    prepare=None,
    progress=None,
    session_hook=None,
):
    """Run (or resume) an ambient session; with ``room`` (E_up (n_λ,)) a simulated instrument reads it.

    ``session_hook(session)`` receives the session before it runs (the app keeps it to stop it).
    Returns the :class:`AmbientResult`.
    """
    from colorstation.instruments.models import open_instrument
    from colorstation.measure.ambient import tile_radiance
    from colorstation.measure.ambient_session import AmbientSession
    from colorstation.spectra import WAVELENGTHS

    options = dict(options or {})
    simulator = None
    if room is not None:
        from colorstation.simulate.measure import simulated_station

        simulator, _, port, sim_options = simulated_station(params.instrument, patch_seconds=seconds)
        simulator.set_spectrum(WAVELENGTHS, tile_radiance(room, reflectance, params.weight))
        options.update(sim_options)
    try:
        device = instrument or open_instrument(params.instrument, port, **options)
        session = AmbientSession(directory, params, device, reflectance, prepare=prepare, progress=progress)
        if session_hook is not None:
            session_hook(session)
        return session.run()
    finally:
        if simulator is not None:
            simulator.stop()


def run(args) -> int:
    import numpy as np

    from colorstation.cli.instrument import driver_options
    from colorstation.measure.ambient import DRIFT_THRESHOLD, room_drift, scene_line
    from colorstation.scene import load_scene

    scene = load_scene(args.scene, require_measurements=False)
    params, reflectance = session_parts(args, scene)
    options = driver_options(params.instrument, args)
    if args.timeout is not None:
        options["timeout_s"] = args.timeout
    room = simulated_room(scene, args.simulate_room, args.simulate_scale) if args.simulate else None
    interactive = not args.simulate and sys.stdin.isatty()

    def prepare() -> None:
        print("set every projector to black and aim the instrument at the white tile", file=sys.stderr)
        if interactive:
            input("press Enter when it is aimed ")

    def progress(done: int, total: int) -> None:
        if not args.quiet:
            print(f"reading {done}/{total}", file=sys.stderr, flush=True)

    with resumable("measure ambient", args.session):
        result = read_room(
            params,
            reflectance,
            args.session,
            port=args.port,
            options=options,
            room=room,
            seconds=args.simulate_seconds,
            prepare=prepare,
            progress=progress,
        )
    print(
        f"{result.readings} readings ({result.resumed_from} from earlier runs, {result.measured_now} now), "
        f"spread {100 * result.spread:.2f} % in Y",
        file=sys.stderr,
    )
    if np.any(scene.ambient.irradiance > 0):
        drift = room_drift(
            scene.ambient.irradiance,
            result.irradiance,
            reflectance,
            scene.white.XYZ_n,
            DRIFT_THRESHOLD if args.drift_threshold is None else args.drift_threshold,
            scene.observer,
        )
        print(drift.describe(), file=sys.stderr)
    else:
        from colorstation.measure.ambient import illuminance

        print(f"the scene has no [ambient] yet; the room: {illuminance(result.irradiance):.3g} lx", file=sys.stderr)
    print(scene_line(result.path.resolve()))
    return 0
