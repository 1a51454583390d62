"""``colorstation gui SCENE …`` (registered through the ``colorstation.commands`` entry
point) and the options shared with the ``colorstation-gui`` script.

With ``--screenshot FILE.png`` the window opens, waits until every projector's
preview and full-resolution frames are solved (with the split on, the split
ones of the pair too; while the pair moves, the split following it), saves a screenshot of itself
and exits (0, or 2 with a message on the first error: the scene cannot be
loaded, a frame cannot be solved, or the frames do not come within
``--timeout`` s). Without a display it runs on Qt's
offscreen platform.
"""

from __future__ import annotations

import os
import sys
import traceback

from colorstation.cli.compensate import add_lightness_arguments, add_out_of_gamut_argument
from colorstation.errors import ColorstationError

VIEWS = ("appearance", "drive", "heatmap", "indirect")
SETTLE_MS = 400  # after the last frame: lets the throttled 3D view and the table repaint


def add_arguments(parser, scene_required: bool = True) -> None:
    parser.add_argument(
        "scene",
        metavar="SCENE",
        nargs=None if scene_required else "?",
        help="scene TOML (e.g. measurements/demo/scene.toml)",
    )
    parser.add_argument("--variant", metavar="V", help="variant to show first (default: the scene's first)")
    add_out_of_gamut_argument(parser)
    add_lightness_arguments(parser)
    parser.add_argument("--view", choices=VIEWS, default="appearance", help="what the 2D view shows")
    parser.add_argument("--no-overlay", action="store_true", help="do not mark out-of-gamut areas")
    parser.add_argument("--preview-scale", type=float, metavar="S", help="overlay resolution (0.2 … 0.5)")
    parser.add_argument(
        "--no-split",
        action="store_true",
        help="solve every projector alone (default: the first two are split where they overlap)",
    )
    parser.add_argument(
        "--trajectory", metavar="TRAJ.jsonl", help="play this projector-pose trajectory on the first projector"
    )
    parser.add_argument(
        "--listen", metavar="HOST:PORT", help="receive DTrack2 tracking here and use it for every tracked projector"
    )
    parser.add_argument(
        "--tracker", metavar="HOST", help="with --listen: take tracking datagrams from this host only (the tracker)"
    )
    parser.add_argument(
        "--remote",
        metavar="HOST:PORT",
        help="serve the tablet remote here (':8765': this machine's LAN address, '0.0.0.0:8765': every "
        "interface); prints 'remote: URL' with the pairing token",
    )
    parser.add_argument(
        "--remote-token",
        metavar="T",
        help="pin the remote's pairing token (12+ letters, digits, - or _; default: $COLORSTATION_REMOTE_TOKEN, "
        "else a random one per session)",
    )
    parser.add_argument(
        "--remote-tls", action="store_true", help="serve the remote over https/wss with a self-signed certificate"
    )
    parser.add_argument("--screenshot", metavar="FILE.png", help="save a screenshot once solved, then exit")
    parser.add_argument("--size", default="1600x1000", metavar="WxH", help="window size (default 1600x1000)")
    parser.add_argument(
        "--timeout",
        type=float,
        default=300.0,
        metavar="S",
        help="with --screenshot: give up after S seconds (default 300)",
    )


def register(subparsers) -> None:
    """The app's sub-commands: ``gui``, ``measure-gui`` and ``validate-gui``."""
    commands = (
        (
            "gui",
            "open the review station (desktop app)",
            "Open the colorstation review station on a scene.",
            add_arguments,
            run,
        ),
        (
            "measure-gui",
            "measure a projector's LUT with patches shown full screen",
            "Open the LUT measurement dialog: the patches go full screen on "
            "--screen, the session is that of `colorstation measure lut`.",
            add_measure_arguments,
            run_measure,
        ),
        (
            "validate-gui",
            "measure ΔE on the object, aiming with the projector",
            "Open the ΔE validation dialog: the compensated image goes full screen "
            "on --screen with a marker at each point; the validation is that of "
            "`colorstation validate`.",
            add_validate_arguments,
            run_validate,
        ),
    )
    for name, summary, description, add, func in commands:
        parser = subparsers.add_parser(name, help=summary, description=description)
        add(parser)
        parser.set_defaults(func=func)


def add_measure_arguments(parser) -> None:
    """``measure-gui``: the session options of ``measure lut`` (declared once there), the screen and the start."""
    from colorstation.cli.measure import add_grid_arguments, add_session_arguments

    add_session_arguments(parser, instrument_required=True)
    add_grid_arguments(parser)
    parser.add_argument("--screen", type=int, metavar="N", help="screen index for the patches (default: the last)")
    parser.add_argument("--settle", type=float, default=0.0, metavar="S", help="wait after showing a patch")
    parser.add_argument("--start", action="store_true", help="start measuring at once")


def add_validate_arguments(parser) -> None:
    from colorstation.cli.instrument import add_connection_arguments
    from colorstation.instruments.models import MODELS

    parser.add_argument("scene", metavar="SCENE", help="scene TOML")
    parser.add_argument("--variant", required=True, help="variant to validate")
    parser.add_argument("--projector", required=True, help="projector name")
    parser.add_argument("--instrument", choices=list(MODELS), help="spectroradiometer model")
    parser.add_argument("--port", help="instrument port")
    parser.add_argument("--simulate", action="store_true", help="measure the projector simulator instead")
    parser.add_argument("--points", type=int, default=24, metavar="N", help="number of points (default 24)")
    parser.add_argument("--metric", choices=("de76", "de2000"), default="de76", help="ΔE formula (default de76)")
    add_out_of_gamut_argument(parser)
    parser.add_argument(
        "--out", metavar="DIR", help="output directory (default: validation-VARIANT-PROJECTOR next to the scene)"
    )
    parser.add_argument("--screen", type=int, metavar="I", help="screen index of the projector (default: the last)")
    add_connection_arguments(parser)
    parser.add_argument("--start", action="store_true", help="start measuring at once")


def _size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(x) for x in text.lower().split("x"))
    except ValueError:
        raise ColorstationError(f"--size {text!r}", key="--size", expected="WIDTHxHEIGHT, e.g. 1600x1000") from None
    if w < 640 or h < 480:
        raise ColorstationError(f"--size {text!r} is too small", key="--size", expected="at least 640x480")
    return w, h


def run(args) -> int:
    size = _size(args.size)
    if args.screenshot and not args.scene:
        raise ColorstationError("--screenshot needs a SCENE", key="--screenshot")
    if args.screenshot and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")
    from PyQt6.QtWidgets import QApplication

    from colorstation.cache.kernels import announce_compilation
    from gui.app import MainWindow
    from gui.window.layout import apply_theme

    announce_compilation()  # the terminal says why a first run's window waits for its frames
    app = QApplication.instance() or QApplication([sys.argv[0]])
    app.setApplicationName("colorstation")
    apply_theme(app)
    window = MainWindow()
    window.model.set_options(
        out_of_gamut=args.out_of_gamut, lightness_scale=args.lightness_scale, lightness_offset=args.lightness_offset
    )
    if args.preview_scale is not None:
        window.model.set_preview_scale(args.preview_scale)
    window.model.set_split(not args.no_split)
    window.display.set_mode(args.view)
    window.display.set_overlay(not args.no_overlay)
    window.resize(*size)
    if args.remote is not None:
        try:
            window.start_remote(args.remote, token=args.remote_token, tls=args.remote_tls)
        except ColorstationError:
            window.close()  # stops the workers the window started
            window.deleteLater()
            raise
        print(f"remote: {window.remote.url}", flush=True)  # the contract: one line, once it serves
    outcome = {"code": 0, "message": None}
    window.model.events.station.connect(lambda _: _apply_pose_options(window, args))
    if args.screenshot:
        # the run quits itself; closing the window after the loop must not post a second quit
        # (it would end the next event loop of this process at once)
        app.setQuitOnLastWindowClosed(False)
        _screenshot_when_ready(window, app, args, outcome)
    window.show()
    if args.scene:
        window.open_scene(args.scene, args.variant)
    previous_hook = sys.excepthook
    sys.excepthook = _reporting_hook(window)
    try:
        code = app.exec()
    finally:
        sys.excepthook = previous_hook
        window.close()  # stops workers, feeds and output windows
        window.deleteLater()
    if outcome["message"]:
        raise ColorstationError(outcome["message"])
    return outcome["code"] or code


def _run_dialog(dialog_factory, start: bool):
    """Show the dialog ``dialog_factory()`` makes (after the application exists), Start it when
    ``start``, and return it once it is closed."""
    from PyQt6.QtWidgets import QApplication

    from gui.window.layout import apply_theme

    app = QApplication.instance() or QApplication([sys.argv[0]])
    app.setApplicationName("colorstation")
    apply_theme(app)
    window = dialog_factory()
    window.show()
    if start:
        window.start()
    app.exec()
    return window


def run_measure(args) -> int:
    """``colorstation measure-gui``: the measurement dialog until it is closed."""
    from gui.dialogs.measure import MeasureSetup, MeasureWindow

    window = _run_dialog(lambda: MeasureWindow(MeasureSetup.from_args(args)), args.start)
    return 0 if window.result is not None else 1


def run_validate(args) -> int:
    """``colorstation validate-gui``: the validation dialog until it is closed (0: the last run passed)."""
    from gui.dialogs.validate import ValidateSetup, ValidateWindow

    window = _run_dialog(lambda: ValidateWindow(ValidateSetup.from_args(args)), args.start)
    return 0 if window.result is not None and window.result.report["result"]["passed"] else 1


def _reporting_hook(window):
    """An excepthook for slots: a bug is printed and shown in the status bar instead of ending
    the session (PyQt aborts on an exception in a slot when the default hook is in place)."""

    def hook(kind, value, tb) -> None:
        traceback.print_exception(kind, value, tb)
        window.model.report_error(f"internal error, see the terminal: {kind.__name__}: {value}")

    return hook


def _apply_pose_options(window, args) -> None:
    """--trajectory and --listen, once the scene is there."""
    model, feeds = window.model, window.feeds
    try:
        if args.trajectory:
            first = next(iter(model.projectors))
            player = feeds.load_trajectory(first, args.trajectory)
            model.set_source(first, "trajectory")
            player.play(model.clock())
        if args.listen:
            feeds.connect_tracking(args.listen, tracker=args.tracker)
            for name, state in model.projectors.items():
                if state.tracked_body is not None:
                    model.set_source(name, "tracking")
    except ColorstationError as exc:
        model.report_error(str(exc))


def _screenshot_when_ready(window, app, args, outcome) -> None:
    from PyQt6.QtCore import QTimer

    def shown(s) -> bool:
        """Projector ``s`` shows what the shot should: alone its preview and full image; split at
        rest the current split frames, while the pair moves (a trajectory plays) the split following it."""
        if s.tracking_lost:
            return True
        if s.partner is None:
            return all(k in s.frames for k in ("preview", "full"))
        if all(s.split_frame(k) for k in ("split", "full")):
            return True
        live = any(p.source in ("trajectory", "tracking") for p in (s, s.partner))
        return live and "preview" in s.frames and s.following_split() is not None

    def ready() -> bool:  # a split pair waits for its split frames, so the shot shows them
        states = window.model.projectors.values()
        return bool(states) and all(shown(s) for s in states)

    def save() -> None:
        window.table.refresh()
        window.scene_view.repaint()
        if not window.grab().save(args.screenshot):
            outcome["message"] = f"cannot write {args.screenshot}"
        app.quit()

    def on_frame(*_) -> None:
        if ready() and not timer.isActive():
            timer.start()

    def give_up(message: str) -> None:
        if outcome["message"] is None:
            outcome["message"] = message
        app.quit()

    timer = QTimer(window, singleShot=True, interval=SETTLE_MS)
    timer.timeout.connect(save)
    window.model.events.frame.connect(on_frame)
    window.model.events.tracking.connect(on_frame)
    window.model.events.error.connect(give_up)  # a scene or solve error ends a screenshot run
    QTimer.singleShot(
        int(args.timeout * 1000),
        lambda: give_up(f"no solved frame within {args.timeout:g} s; nothing saved to {args.screenshot}"),
    )


def main(argv: list[str] | None = None) -> int:
    """``colorstation-gui [SCENE] [--variant V] [--screenshot FILE.png] …``"""
    import argparse

    from colorstation.cli import print_warnings

    print_warnings("colorstation-gui")
    parser = argparse.ArgumentParser(prog="colorstation-gui", description="The colorstation review station.")
    add_arguments(parser, scene_required=False)
    try:
        return run(parser.parse_args(sys.argv[1:] if argv is None else argv))
    except ColorstationError as exc:  # as `colorstation gui` reports it: a message, no traceback
        print(f"colorstation-gui: error: {exc}", file=sys.stderr)
        return 2
