"""``colorstation measure uniformity``: spots across the projector's image, for the falloff correction.

``measure uniformity --scene S --projector P --lattice 5x5 [--distance D |
--wall-pose WALL.json [--projector-pose POSE.json]] (--instrument M --port P |
--simulate) --session DIR`` shows a spot at each lattice pixel (reaching the
image's edges) and at the LUT's measurement pixel, at full white, red, green
and blue, on a wall at distance D facing the projector (or on a registered
wall: the plane of WALL.json, its z axis the normal, met by each pixel's ray
from the projector's pose: the scene's, or POSE.json such as the one
``colorstation register`` wrote), and writes DIR/uniformity.ti3 (formats.md, "Uniformity
measurement"). Each pixel is announced before it is measured so the operator
can aim the instrument at it (Enter to go on, at a terminal). Every reading
is journaled: the same command resumes after a crash, a timeout or Ctrl-C.
``--simulate`` measures the projector simulator seen through a typical
vignetting (corners at 72 %) with a simulated instrument.
"""

from __future__ import annotations

import sys
from pathlib import Path

from colorstation.cli.instrument import add_connection_arguments, resumable
from colorstation.cli.measure import add_session_arguments

SIMULATED_INSTRUMENT = "cs2000"
"""The instrument simulated when --simulate is given without --instrument."""


def add_parser(sub) -> None:
    p = sub.add_parser("uniformity", help="measure (or resume measuring) spots across the image", description=__doc__)
    add_session_arguments(p, scene_required=True, simulated=SIMULATED_INSTRUMENT)
    p.add_argument("--lattice", default="5x5", metavar="CxR", help="spots per row and column (default 5x5)")
    p.add_argument("--distance", type=float, default=None, metavar="D", help="wall distance, scene units (default 2)")
    p.add_argument(
        "--wall-pose", metavar="JSON", help="a registered wall: pose file, z axis = wall normal (instead of --distance)"
    )
    p.add_argument(
        "--projector-pose", metavar="JSON", help="the projector's pose for --wall-pose (default: the scene's pose)"
    )
    add_connection_arguments(p)
    p.add_argument("--quiet", action="store_true", help="no progress lines")
    p.set_defaults(func=run)

    r = sub.add_parser("uniformity-report", help="the uniformity report (HTML and JSON) of a uniformity file")
    r.add_argument("file", help="uniformity .ti3 file")
    r.add_argument(
        "--out", required=True, metavar="DIR", help="directory for uniformity.html and uniformity_report.json"
    )
    r.add_argument(
        "--pixel", metavar="U,V", help="reference pixel (default: the file's MEASUREMENT_PIXEL, else the centre)"
    )
    r.set_defaults(func=run_report)


def _projector(args):
    from colorstation.cli.measure import scene_projector
    from colorstation.scene import load_scene

    scene = load_scene(args.scene, require_measurements=False)
    return scene, scene_projector(scene, args.projector, args.scene)


def session_parts(args):
    """(params, projector spec) of a uniformity session from the command's options (the app reuses it)."""
    import numpy as np

    from colorstation.errors import MeasurementError
    from colorstation.measure.uniformity_plan import (
        DEFAULT_DISTANCE,
        lattice_pixels,
        parse_lattice,
        registered_wall_geometry,
        wall_geometry,
    )
    from colorstation.measure.uniformity_session import UniformityParams
    from colorstation.poses import load_pose

    if not args.simulate and not (args.instrument and args.port):
        raise MeasurementError(
            "no instrument", key="--instrument", expected="--instrument MODEL --port PORT, or --simulate"
        )
    if not args.scene:
        raise MeasurementError("no scene", key="--scene", expected="--scene TOML: the projector's lens and LUT")
    wall_pose_file = getattr(args, "wall_pose", None)
    projector_pose_file = getattr(args, "projector_pose", None)
    if wall_pose_file and args.distance is not None:
        raise MeasurementError(
            "--distance and --wall-pose both given", key="--wall-pose", expected="one wall: --distance D or --wall-pose"
        )
    if projector_pose_file and not wall_pose_file:
        raise MeasurementError(
            "--projector-pose without --wall-pose", key="--projector-pose", expected="--wall-pose WALL.json with it"
        )
    lattice = parse_lattice(args.lattice)
    _, spec = _projector(args)
    p = None if spec.lut is None else spec.lut.measurement_pixel
    if p is None:
        p = ((spec.intrinsics.width - 1) / 2, (spec.intrinsics.height - 1) / 2)
    pixels = lattice_pixels(spec.intrinsics, lattice, p)
    wall_pose = projector_pose = None
    if wall_pose_file:
        wall_pose = load_pose(wall_pose_file)
        projector_pose = load_pose(projector_pose_file) if projector_pose_file else spec.pose
        distance, cos = registered_wall_geometry(
            spec.intrinsics, projector_pose, wall_pose, pixels, file=Path(wall_pose_file)
        )
        wall = distance[np.argmin(np.linalg.norm(pixels - np.asarray(p), axis=1))]
    else:
        wall = DEFAULT_DISTANCE if args.distance is None else args.distance
        distance, cos = wall_geometry(spec.intrinsics, pixels, wall)
    params = UniformityParams(
        spec.name,
        args.instrument or SIMULATED_INSTRUMENT,
        lattice,
        tuple((float(u), float(v)) for u, v in pixels),
        tuple(float(x) for x in distance),
        tuple(float(x) for x in cos),
        float(wall),
        (float(p[0]), float(p[1])),
        str(Path(args.scene).resolve()),
        args.simulate,
        None if wall_pose is None else wall_pose.to_dict(),
        None if projector_pose is None else projector_pose.to_dict(),
    )
    return params, spec


def simulated_spots(params, spec):
    """A started instrument simulator, the spot display that lights it, its port and driver options."""
    import numpy as np

    from colorstation.simulate.falloff import FalloffProjector, SimulatedSpotDisplay, Vignetting
    from colorstation.simulate.measure import simulated_station
    from colorstation.simulate.projector import ProjectorModel
    from colorstation.spectra import WAVELENGTHS

    simulator, _, port, options = simulated_station(params.instrument)
    projector = FalloffProjector(ProjectorModel.default(), Vignetting(spec.intrinsics.width, spec.intrinsics.height))
    geometry = {px: (d, c) for px, d, c in zip(params.pixels, params.distance, params.cos_incidence)}
    return (
        simulator,
        SimulatedSpotDisplay(simulator, projector, geometry, np.full(WAVELENGTHS.size, 0.95)),
        port,
        options,
    )


def run(args) -> int:
    from colorstation.cli.instrument import driver_options
    from colorstation.instruments.base import open_instrument
    from colorstation.measure.uniformity_session import UniformitySession

    params, spec = session_parts(args)
    options = driver_options(params.instrument, args)
    simulator, display, port = None, _OperatorSpot(), args.port
    if args.simulate:
        simulator, display, port, sim_options = simulated_spots(params, spec)
        options.update(sim_options)
    interactive = not args.simulate and sys.stdin.isatty()

    def aim(spot) -> None:
        print(f"aim the instrument at the spot at pixel ({spot.pixel[0]:.1f}, {spot.pixel[1]:.1f})", file=sys.stderr)
        if interactive:
            input("press Enter when it is aimed ")

    def progress(pr) -> None:
        if not args.quiet:
            where = f"pixel {pr.spot.pixel[0]:.1f} {pr.spot.pixel[1]:.1f}"
            print(f"spot {pr.done}/{pr.total}  {where}  {pr.spot.drive}", file=sys.stderr, flush=True)

    try:
        instrument = open_instrument(params.instrument, port, timeout_s=args.timeout, **options)
        session = UniformitySession(args.session, params, instrument, display, aim=aim, progress=progress)
        with resumable("measure uniformity", args.session):
            result = session.run()
    finally:
        if simulator is not None:
            simulator.stop()
    write_uniformity_report(result.path, Path(args.session), params.measurement_pixel, f"Uniformity of {spec.name}")
    print(f"{result.spots} spots ({result.resumed_from} from earlier runs, {result.measured_now} now)", file=sys.stderr)
    print(result.path)
    return 0


def write_uniformity_report(path, directory, reference, title, quiet=False):
    """The report of uniformity file ``path`` into ``directory``; returns its cells."""
    from colorstation.io.uniformity import load_uniformity
    from colorstation.measure.uniformity_report import uniformity_cells, write_report

    cells = uniformity_cells(load_uniformity(path), reference)
    html_path, _ = write_report(directory, cells, title)
    if not quiet:
        print(f"report: {html_path}", file=sys.stderr)
    return cells


def run_report(args) -> int:
    from colorstation.errors import MeasurementError

    reference = file_measurement_pixel(args.file)
    if args.pixel:
        try:
            reference = tuple(float(x) for x in args.pixel.split(","))
        except ValueError:
            reference = ()
        if len(reference) != 2:
            raise MeasurementError(f"--pixel {args.pixel!r}", key="--pixel", expected="U,V, e.g. 700,525")
    write_uniformity_report(args.file, Path(args.out), reference, f"Uniformity: {Path(args.file).name}")
    print(Path(args.out) / "uniformity.html")
    return 0


def file_measurement_pixel(path):
    """The MEASUREMENT_PIXEL keyword the session writes, or None."""
    from colorstation.io.cgats import read_cgats

    for table in read_cgats(path):
        text = table.keywords.get("MEASUREMENT_PIXEL")
        if text:
            try:
                u, v = (float(x) for x in text.split())
                return (u, v)
            except ValueError:
                return None
    return None


class _OperatorSpot:
    """Without the app the spot is the operator's to show: say which one."""

    def show_spot(self, pixel, rgb) -> None:
        r, g, b = (100 * float(x) for x in rgb)
        print(f"show a spot at pixel ({pixel[0]:.1f}, {pixel[1]:.1f}) with RGB {r:g} {g:g} {b:g} %", file=sys.stderr)
