"""``colorstation instrument``: read a spectroradiometer once, or run a simulated one.

``instrument read --model pr670 --port /dev/ttyACM0 [--timeout S] [--json]``
prints one reading; with ``--json`` one JSON object whose numbers are
written repr-exact, so the spectrum the instrument sent round-trips digit
for digit. ``instrument simulate --model M`` opens a pseudo-terminal that
speaks M's protocol, prints its path on the first line of stdout, and serves
until interrupted. ``instrument list`` names the models.
"""

from __future__ import annotations

import json
import sys
from collections.abc import Iterator
from contextlib import contextmanager

from colorstation.cli import add_command_with_actions
from colorstation.instruments.models import MODELS

FAULTS = ("timeout", "garbage", "short", "error", "disconnect", "mute")


@contextmanager
def resumable(command: str, where) -> Iterator[None]:
    """Around a journaled session: on an instrument failure or Ctrl-C, say where the readings
    are kept and that the same command resumes, then let the error go on."""
    from colorstation.errors import InstrumentError

    try:
        yield
    except (InstrumentError, KeyboardInterrupt):
        print(
            f"colorstation {command}: readings so far are kept in {where}; run the same command to resume",
            file=sys.stderr,
        )
        raise


def add_connection_arguments(parser) -> None:
    """How to talk to the instrument, for every command that reads one: --timeout, --baud,
    --spotread, --spotread-mode, --eol."""
    parser.add_argument(
        "--timeout", type=float, metavar="S", help="longest wait for one reading, seconds (default: the model's)"
    )
    parser.add_argument("--baud", type=int, help="bit rate (default: the model's; specbos: searched)")
    parser.add_argument("--spotread", metavar="PATH", help="spotread executable (default: on PATH)")
    parser.add_argument("--spotread-mode", choices=("emissive", "telephoto"), default="emissive")
    parser.add_argument(
        "--eol", choices=("cr", "lf"), help="PR-655/670 command terminator (default cr, the manual; lf as psychopy)"
    )


def register(subparsers) -> None:
    sub = add_command_with_actions(subparsers, "instrument", "read or simulate a spectroradiometer", __doc__)

    read = sub.add_parser("read", help="take one reading and print it")
    read.add_argument("--model", required=True, choices=list(MODELS))
    read.add_argument("--port", required=True, help="serial device or pyserial URL (spotread: its port number)")
    read.add_argument("--json", action="store_true", help="print one JSON object")
    add_connection_arguments(read)
    read.set_defaults(func=_read)

    sim = sub.add_parser("simulate", help="serve a simulated instrument on a pseudo-terminal")
    sim.add_argument("--model", required=True, choices=list(MODELS))
    sim.add_argument("--spectrum", metavar="CSV", help="radiance to serve, wavelength_nm,value (W/(sr m² nm))")
    sim.add_argument("--measure-seconds", type=float, default=0.0, metavar="S", help="time per measurement")
    sim.add_argument("--fault", choices=FAULTS, help="misbehave on measurements")
    sim.add_argument(
        "--fault-after", type=int, default=0, metavar="N", help="serve N measurements normally before the fault"
    )
    sim.set_defaults(func=_simulate)

    lst = sub.add_parser("list", help="list the supported models")
    lst.set_defaults(func=_list)


def driver_options(model: str, args) -> dict:
    """Driver keywords from the optional command-line flags (shared with ``measure``)."""
    options = {}
    if getattr(args, "baud", None):
        options["baudrate"] = args.baud
    if model.startswith("pr") and getattr(args, "eol", None):
        options["eol"] = args.eol
    if model == "spotread":
        if getattr(args, "spotread", None):
            options["executable"] = args.spotread
        options["mode"] = getattr(args, "spotread_mode", "emissive")
    return options


def open_from_args(model: str, port: str, args):
    """The (not yet connected) driver for ``model`` on ``port`` with the command line's --timeout and
    connection options (:func:`driver_options`)."""
    from colorstation.instruments.models import open_instrument

    return open_instrument(model, port, timeout_s=getattr(args, "timeout", None), **driver_options(model, args))


def format_reading(reading) -> str:
    """Human-readable reading; spectral values printed repr-exact."""
    X, Y, Z = (float(v) for v in reading.XYZ)
    s = X + Y + Z
    lines = [
        f"model: {reading.model}",
        f"status: {reading.status}",
        f"identity: {reading.identity or '(unknown)'}",
        f"XYZ (cd/m^2): {X!r} {Y!r} {Z!r}  ({reading.XYZ_source})",
    ]
    if s > 0:
        lines.append(f"Yxy: {Y!r} {X / s:.6f} {Y / s:.6f}")
    if reading.integration_time_s is not None:
        lines.append(f"integration time (s): {reading.integration_time_s!r}")
    lines += [f"warning: {w}" for w in reading.warnings]
    lines.append("wavelength_nm,radiance_W_per_sr_m2_nm")
    lines += [f"{float(w)!r},{float(v)!r}" for w, v in zip(reading.wavelength_nm, reading.radiance)]
    return "\n".join(lines)


def _read(args) -> int:
    instrument = open_from_args(args.model, args.port, args)
    with instrument:
        reading = instrument.measure()
    if args.json:
        print(json.dumps(reading.to_json(), allow_nan=False))
    else:
        print(format_reading(reading))
    return 0


def _simulate(args) -> int:
    import signal
    import threading

    from colorstation.instruments.sim.pty import Faults, make_simulator

    spectrum = None
    if args.spectrum:
        from colorstation.io.spectrum_files import read_spectrum_csv

        s = read_spectrum_csv(args.spectrum, kind="radiance")
        spectrum = (s.wavelength_nm, s.values)
    faults = Faults(args.fault, after=args.fault_after) if args.fault else None
    simulator = make_simulator(args.model, spectrum, measure_seconds=args.measure_seconds, faults=faults)
    stop = threading.Event()
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, lambda *_: stop.set())
    with simulator:
        if args.model == "spotread":
            print(simulator.executable, flush=True)
            print(
                f"simulated spotread: read it with --model spotread --port {simulator.port} "
                f"--spotread {simulator.executable}; Ctrl-C stops",
                file=sys.stderr,
            )
        else:
            print(simulator.port, flush=True)
            print(f"simulated {args.model} on {simulator.port}; Ctrl-C stops", file=sys.stderr)
        while not stop.wait(0.5):
            pass
    return 0


def _list(args) -> int:
    for info in MODELS.values():
        print(f"{info.name:9s} {info.label:30s} port: {info.port_help}")
    return 0
