"""Benchmark of the live overlay: a trajectory replayed at 60 Hz through the model and
the solve workers, without a window (a QCoreApplication event loop, as in the app).

Per accepted preview frame the overlay image is composed as the 2D view does,
and the time from the pose being due to the overlay being ready is recorded.
The full-resolution and split workers run meanwhile, as in the app, and their
frames of the moving projector are counted too (the split's at a moving scale
among them); then the projector stops and the report gives the time from its
last pose to the full-quality frames (for a pair: the split at the preview
scale, then at full resolution). ``--window`` runs the same replay through the
whole main window instead; ``--still`` times, with nothing moving, how long
each kind of frame (the split ones included) takes to be solved and on screen
after a request::

    uv run python -m gui.bench measurements/demo/scene.toml --seconds 10 [--window]
    uv run python -m gui.bench measurements/demo/two_projectors.toml --seconds 6 --window
    uv run python -m gui.bench measurements/demo/two_projectors.toml --still
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

import numpy as np

from colorstation.poses import look_at
from colorstation.solve.frame import SolveOptions
from colorstation.tracking.replay import TrajectorySample
from colorstation.vocabulary import OUT_OF_GAMUT
from gui.bench_report import format_report, format_still
from gui.model.imaging import compose
from gui.model.jobs import choose_pair
from gui.model.pose_sources import PoseFeeds, TrajectoryPlayer
from gui.model.review import DEFAULT_PREVIEW_SCALE, KINDS, StationModel
from gui.workers import WARM_UP_SCALE, SolveThread, connect_workers, engine_split_solver

SWAY_M = (0.10, 0.05)  # a hand-held sweep: ±10 cm sideways, ±5 cm up and down
SWAY_PERIOD_S = 4.0
POSE_TICK_S = 0.008  # the app's pose polling interval


def demo_trajectory(scene, projector: str, seconds: float = 10.0, rate: float = 60.0) -> list[TrajectorySample]:
    """A sweep of ``projector`` around its scene pose, aimed at the point it aims at
    (Lissajous 1:2, ``SWAY_M`` amplitudes, ``SWAY_PERIOD_S``), as projector poses in scene units."""
    pose = scene.projectors[projector].pose
    centre = scene.mesh.vertices.mean(axis=0)
    axis = pose.rotation[:, 2]
    target = pose.position + axis * float((centre - pose.position) @ axis)
    right, down = pose.rotation[:, 0], pose.rotation[:, 1]
    ax, ay = (a / scene.units_scale for a in SWAY_M)
    samples = []
    for i in range(int(round(seconds * rate))):
        t = i / rate
        phase = 2 * np.pi * t / SWAY_PERIOD_S
        position = pose.position + ax * np.sin(phase) * right + ay * np.sin(2 * phase) * down
        samples.append(TrajectorySample(look_at(position, target, up=-down), t))
    return samples


def run_benchmark(
    station,
    variant: str | None = None,
    projector: str | None = None,
    seconds: float = 10.0,
    rate: float = 60.0,
    preview_scale: float = DEFAULT_PREVIEW_SCALE,
    options: SolveOptions = SolveOptions(),
    full: bool = True,
    window: bool = False,
    warm_up_s: float = 1.5,
    split: bool = True,
    split_solver=None,
    rest_timeout_s: float = 60.0,
) -> dict:
    """Replay :func:`demo_trajectory` at ``rate`` Hz for ``warm_up_s`` + ``seconds`` and report
    the last ``seconds``: per kind fps, pose-to-image latency (ms) and solve time, and how many
    frames (and at which median scale) the split thread solved at a moving scale; then stop the
    projector and report ``rest_ms``: per kind after the preview, the ms from the last pose to its
    frame at full quality (the preview-scale and the full-resolution split for a pair; None if
    not within ``rest_timeout_s``).

    Headless (default): model, pose feeds and workers on a QCoreApplication, the overlay
    composed per frame as the 2D view does; ``full=False`` leaves the full-resolution
    and split workers out, to see what they cost; ``split`` is the model's split
    setting (it applies with two projectors or more); ``split_solver`` as for
    :class:`gui.workers.SolveThread`. ``window=True``: the whole main window (2D and 3D
    views, table, output panel) on the current Qt platform (offscreen without a display).
    """
    from PyQt6.QtCore import QCoreApplication, QEventLoop, QTimer

    if window:
        from PyQt6.QtWidgets import QApplication

        from gui.app import MainWindow

        app = QApplication.instance() or QApplication([sys.argv[0]])
        win = MainWindow(station_factory=lambda _path: station, split_solver=split_solver)
        win.model.set_options(
            **{
                f: getattr(options, f)
                for f in ("out_of_gamut", "lightness_scale", "lightness_offset", "metric", "backend")
            }
        )
        win.model.set_preview_scale(preview_scale)
        win.model.set_split(split)
        win.show()
        loaded = QEventLoop()
        win.model.events.station.connect(lambda _: loaded.quit())
        win.open_scene(station.scene.source, variant)
        loaded.exec()
        model, feeds, workers = win.model, win.feeds, win.workers
    else:
        app = QCoreApplication.instance() or QCoreApplication([sys.argv[0]])
        model = StationModel()
        model.options = options
        model.preview_scale = preview_scale
        model.set_split(split)
        model.set_station(station, variant)
        feeds = PoseFeeds(model)
        workers = {kind: SolveThread(kind, split_solver=split_solver) for kind in (KINDS if full else ("preview",))}
        connect_workers(model, workers)
        for worker in workers.values():
            worker.start()
    name = projector or next(iter(model.projectors))
    feeds.players[name] = TrajectoryPlayer(
        demo_trajectory(station.scene, name, warm_up_s + seconds + 1, rate), rate=rate, loop=True
    )
    records = {kind: [] for kind in (*KINDS, "overlay")}  # overlay: a preview or split frame put on screen
    errors: list[str] = []
    model.events.error.connect(errors.append)
    XYZ_n = station.scene.white.XYZ_n

    def on_frame(projector_name: str, kind: str) -> None:  # after the views' own handlers
        if projector_name != name:  # the moving projector's frames (one per pair job)
            return
        solved = model.projectors[projector_name].frames[kind]
        if kind == "preview" and not window:
            compose(solved.frame, "appearance", XYZ_n, solved.job.scale)
        now = model.clock()
        job = solved.job
        cpu = np.nan if solved.cpu_ms is None else solved.cpu_ms
        row = (now, (now - job.pose_stamp) * 1e3, solved.solve_ms, job.scale, job.moving, cpu)
        records[kind].append(row)
        if kind != "full" and model.projectors[projector_name].overlay_frame() is solved:
            records["overlay"].append(row)

    model.events.frame.connect(on_frame)
    timer = QTimer(interval=int(POSE_TICK_S * 1000))
    if not window:  # the window polls its feeds itself
        timer.timeout.connect(feeds.tick)
    loop = QEventLoop()
    load_before = os.getloadavg()[0]
    start = model.clock()
    model.set_source(name, "trajectory")
    feeds.players[name].play(start)
    timer.start()
    cpu = {}
    QTimer.singleShot(int(warm_up_s * 1000), lambda: cpu.setdefault("start", time.process_time()))
    QTimer.singleShot(int((warm_up_s + seconds) * 1000), loop.quit)
    loop.exec()
    cpu["used"] = time.process_time() - cpu["start"]
    model.events.frame.disconnect(on_frame)
    rest = _rest_latency(model, feeds.players[name], name, [k for k in workers if k != "preview"], rest_timeout_s)
    timer.stop()
    if window:
        win.close()
    else:
        for worker in workers.values():
            worker.stop()
    app.processEvents()
    t0 = start + warm_up_s
    report = {
        "projector": name,
        "variant": model.variant,
        "seconds": seconds,
        "pose_rate_hz": rate,
        "preview_scale": preview_scale,
        "out_of_gamut": options.out_of_gamut,
        "mode": "window" if window else "headless",
        "split_pair": model.split_pair,
        "preview_size": None,
        "errors": errors[:3],
        "cpus": os.cpu_count(),
        "process_cpu_per_s": cpu["used"] / seconds,
        "load_average": [load_before, os.getloadavg()[0]],
        "superseded_preview_jobs": workers["preview"].superseded,
        "rest_ms": rest,
    }
    for kind in (*workers, "overlay"):
        rows = np.array([r for r in records[kind] if r[0] >= t0], float).reshape(-1, 6)
        latency, solve, scale, moving, cpu = rows[:, 1], rows[:, 2], rows[:, 3], rows[:, 4].astype(bool), rows[:, 5]
        report[kind] = {
            "frames": len(rows),
            "fps": len(rows) / seconds,
            "latency_ms": _summary(latency),
            "solve_ms": _summary(solve),
            "thread_cpu_ms": _summary(cpu[np.isfinite(cpu)]),
            "moving_frames": int(moving.sum()),
            "moving_scale": float(np.median(scale[moving])) if moving.any() else None,
        }
    if "split" in workers:
        w = workers["split"]
        report["split_jobs"] = {"submitted": w.submitted, "completed": w.completed, "cancelled": w.cancelled}
    frame = model.projectors[name].frames.get("preview")
    if frame is not None:
        report["preview_size"] = list(frame.frame.mask.shape[::-1])
    return report


def _rest_latency(model, player, name: str, kinds: list[str], timeout_s: float) -> dict:
    """Stop ``player`` and wait, up to ``timeout_s``, until every kind of ``kinds`` the model
    solves for ``name`` has a frame of the last pose at full quality (not at a moving scale);
    ms from that pose being due to each frame being accepted (None: not within ``timeout_s``)."""
    from PyQt6.QtCore import QEventLoop, QTimer

    state = model.projectors[name]
    player.pause(model.clock())
    wanted = [k for k in kinds if model.job(name, k) is not None]
    rest: dict = dict.fromkeys(wanted)
    loop = QEventLoop()

    def at_rest(kind: str) -> bool:
        solved = state.frames.get(kind)
        if solved is None or solved.job.moving or solved.job.pose_stamp != state.pose_stamp:
            return False
        return state.partner is None or state.split_frame(kind) is solved

    def on_frame(projector_name: str, kind: str) -> None:
        if projector_name == name and kind in rest and rest[kind] is None and at_rest(kind):
            rest[kind] = (model.clock() - state.pose_stamp) * 1e3
        if all(v is not None for v in rest.values()):
            loop.quit()

    if wanted:
        model.events.frame.connect(on_frame)
        QTimer.singleShot(int(timeout_s * 1000), loop.quit)
        loop.exec()
        model.events.frame.disconnect(on_frame)
    return rest


def run_still(
    station,
    variant: str | None = None,
    preview_scale: float = DEFAULT_PREVIEW_SCALE,
    options: SolveOptions = SolveOptions(),
    split: bool = True,
    split_solver=None,
    timeout_s: float = 300.0,
) -> dict:
    """The scene's poses, nothing moving: per kind, the first frame's solve time and how long
    after the request (the station being set) it is accepted; the split pair's overlap pixels.

    Headless workers as in the app; ``split`` and ``split_solver`` as for :func:`run_benchmark`.
    Ends when every kind the model solves for the first projector has a frame, or after ``timeout_s``.
    """
    from PyQt6.QtCore import QCoreApplication, QEventLoop, QTimer

    app = QCoreApplication.instance() or QCoreApplication([sys.argv[0]])
    model = StationModel()
    model.options, model.preview_scale = options, preview_scale
    model.set_split(split)
    workers = {kind: SolveThread(kind, split_solver=split_solver) for kind in KINDS}
    connect_workers(model, workers)
    for worker in workers.values():
        worker.start()
    first: dict[str, dict] = {}
    errors: list[str] = []
    loop = QEventLoop()
    start = model.clock()

    def on_frame(name: str, kind: str) -> None:
        solved = model.projectors[name].frames[kind]
        entry = first.setdefault(
            kind,
            {
                "size": list(solved.frame.mask.shape[::-1]),
                "solve_ms": solved.solve_ms,
                "accepted_s": model.clock() - start,
                "overlap_pixels": {},
            },
        )
        if "overlap" in solved.stats:  # both projectors of the pair job that came first
            entry["overlap_pixels"].setdefault(name, solved.stats["overlap"]["pixels"])
        lead = next(iter(model.projectors))
        if all(model.job(lead, k) is None or k in first for k in KINDS):
            loop.quit()

    model.events.frame.connect(on_frame)
    model.events.error.connect(lambda message: (errors.append(message), loop.quit()))
    model.set_station(station, variant)
    QTimer.singleShot(int(timeout_s * 1000), loop.quit)
    loop.exec()
    for worker in workers.values():
        worker.stop()
    app.processEvents()
    return {
        "variant": model.variant,
        "split_pair": model.split_pair,
        "preview_scale": preview_scale,
        "kinds": first,
        "errors": errors[:3],
        "cpus": os.cpu_count(),
        "load_average": os.getloadavg()[0],
    }


def _summary(values: np.ndarray) -> dict | None:
    if not len(values):
        return None
    return {
        "mean": float(values.mean()),
        "p50": float(np.percentile(values, 50)),
        "p95": float(np.percentile(values, 95)),
        "max": float(values.max()),
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m gui.bench", description=__doc__.split("\n\n")[0])
    parser.add_argument("scene", nargs="?", default="measurements/demo/scene.toml")
    parser.add_argument("--variant")
    parser.add_argument("--projector")
    parser.add_argument("--seconds", type=float, default=10.0)
    parser.add_argument("--rate", type=float, default=60.0, help="pose rate, Hz")
    parser.add_argument("--preview-scale", type=float, default=DEFAULT_PREVIEW_SCALE)
    parser.add_argument("--out-of-gamut", default="black", choices=OUT_OF_GAMUT.names)
    parser.add_argument("--no-full", action="store_true", help="without the full-resolution and split workers")
    parser.add_argument("--no-split", action="store_true", help="each projector alone (no pair jobs)")
    parser.add_argument(
        "--window", action="store_true", help="through the whole main window (offscreen without a display)"
    )
    parser.add_argument(
        "--still", action="store_true", help="nothing moving: time each kind's first frame (the split ones included)"
    )
    parser.add_argument(
        "--rest-timeout",
        type=float,
        default=60.0,
        help="after the motion, wait at most this long (s) for the full-quality frames of the last pose",
    )
    parser.add_argument("--json", action="store_true", help="print the report as JSON")
    args = parser.parse_args(argv)
    if args.window and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")
    from colorstation.station import Station

    t0 = time.perf_counter()
    station = Station(args.scene)
    options = SolveOptions(out_of_gamut=args.out_of_gamut)
    variant = args.variant or next(iter(station.scene.variants))
    for name in station.scene.projectors:  # BVH, LUTs and kernels before the clock starts
        station.solve(name, variant, options, scale=WARM_UP_SCALE)
    pair = choose_pair(station.scene.projectors)
    if pair is not None and not args.no_split:  # the split's first call costs about a second more
        engine_split_solver()(station, pair, variant, options, scale=WARM_UP_SCALE)
    print(f"scene ready in {time.perf_counter() - t0:.1f} s", file=sys.stderr)
    if args.still:
        report = run_still(station, args.variant, args.preview_scale, options, split=not args.no_split)
        print(json.dumps(report, indent=2) if args.json else format_still(report))
        return 0
    report = run_benchmark(
        station,
        args.variant,
        args.projector,
        args.seconds,
        args.rate,
        args.preview_scale,
        options,
        full=not args.no_full,
        window=args.window,
        split=not args.no_split,
        rest_timeout_s=args.rest_timeout,
    )
    print(json.dumps(report, indent=2) if args.json else format_report(report))
    return 0


if __name__ == "__main__":
    sys.exit(main())
