"""``colorstation track``: print live projector poses, or replay a trajectory as DTrack2.

Listen::

    colorstation track SCENE --listen HOST:PORT [--frames N] [--timeout S]
                       [--lost-lines] [--json]

prints one JSON line per accepted frame per tracked projector whose body is
tracked in that frame: ``projector``, ``frame``, ``ts`` (when the datagram has
one), ``body``, ``quality``, ``rotation`` (3×3), ``position`` (scene units),
``tracked: true``. A projector whose body is missing or untracked in a frame
prints nothing, unless ``--lost-lines`` asks for a line
``{"projector", "frame", "body", "tracked": false}``. Frames older than the
newest are dropped (UDP reorders). Stops after N accepted frames or S
seconds (wall clock) and reports counters on stderr; "listening on
HOST:PORT" goes to stderr first (port 0 picks a free port).

Send::

    colorstation track replay TRAJ.jsonl --to HOST:PORT [--rate HZ] [--loss P]
                       [--reorder P] [--untracked P] [--junk P] [--seed N]
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

from colorstation.errors import TrackingError

EPILOG = """\
listen:  colorstation track SCENE --listen HOST:PORT [--frames N] [--timeout S] [--lost-lines] [--json]
send:    colorstation track replay TRAJ.jsonl --to HOST:PORT [--rate HZ] [--loss P] [--reorder P]
                                 [--untracked P] [--junk P] [--seed N] [--body ID]
"""


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "track",
        help="print tracked projector poses (DTrack2 over UDP), or replay a trajectory",
        description="Listen for ART DTrack2 ASCII frames and print each tracked projector's "
        "pose (eq. 2) as JSON lines, or send a trajectory as DTrack2 datagrams.",
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("scene", metavar="SCENE|replay", help="scene TOML to listen for, or 'replay'")
    p.add_argument(
        "trajectory",
        nargs="?",
        metavar="TRAJ.jsonl",
        help="with 'replay': trajectory of body poses (metres, JSON Lines)",
    )
    listen = p.add_argument_group("listen")
    listen.add_argument("--listen", metavar="HOST:PORT", help="UDP address to receive on")
    listen.add_argument(
        "--tracker", metavar="HOST", help="take datagrams from this host only (the DTrack PC; default: anyone)"
    )
    listen.add_argument("--frames", type=int, metavar="N", help="stop after N accepted frames")
    listen.add_argument("--timeout", type=float, metavar="S", help="stop after S seconds")
    listen.add_argument(
        "--lost-lines", action="store_true", help='print {"tracked": false} lines for projectors not tracked in a frame'
    )
    listen.add_argument(
        "--json", action="store_true", help="JSON lines on stdout (the only format; the flag may be left out)"
    )
    send = p.add_argument_group("replay")
    send.add_argument("--to", metavar="HOST:PORT", help="UDP address to send to")
    send.add_argument(
        "--rate", type=float, metavar="HZ", help="frames per second (default: the trajectory's t, else 60)"
    )
    send.add_argument("--loss", type=float, default=0.0, metavar="P", help="datagram loss probability")
    send.add_argument(
        "--reorder", type=float, default=0.0, metavar="P", help="probability of swapping a datagram with the next"
    )
    send.add_argument(
        "--untracked",
        type=float,
        default=0.0,
        metavar="P",
        help="probability per body and frame of sending it untracked (quality -1)",
    )
    send.add_argument(
        "--junk", type=float, default=0.0, metavar="P", help="probability per datagram of adding a junk line"
    )
    send.add_argument("--seed", type=int, metavar="N", help="seed of the random choices")
    send.add_argument("--body", type=int, default=0, metavar="ID", help="body id of lines without 'body' (default 0)")
    p.set_defaults(func=run, _parser=p)


def run(args) -> int:
    parser = args._parser
    if args.scene == "replay":
        if args.trajectory is None or args.to is None or args.listen is not None:
            parser.error("replay needs TRAJ.jsonl and --to HOST:PORT (and no --listen)")
        return _replay(args)
    if args.trajectory is not None or args.to is not None:
        parser.error("listening takes SCENE only; to send use 'track replay TRAJ.jsonl --to HOST:PORT'")
    if args.listen is None:
        parser.error("--listen HOST:PORT is required")
    if args.frames is not None and args.frames < 1:
        parser.error("--frames must be ≥ 1")
    if args.timeout is not None and not args.timeout > 0:
        parser.error("--timeout must be > 0")
    return _listen(args)


def _listen(args) -> int:
    from colorstation.scene import load_scene
    from colorstation.tracking.mapping import BodyMapping
    from colorstation.tracking.receiver import DTrackReceiver, parse_host_port

    host, port = parse_host_port(args.listen)
    # Bind before the (slow) scene load: datagrams sent meanwhile wait in the socket buffer.
    with DTrackReceiver(host, port, tracker=args.tracker) as receiver:
        mapping = BodyMapping.from_scene(load_scene(args.scene))
        if not mapping.projectors:
            raise TrackingError(
                "no projector has a [tracking] entry",
                file=args.scene,
                key="projectors.*.tracking",
                expected="tracking = { body = …, target_to_projector = … }",
            )
        bound = receiver.address
        print(
            f"colorstation track: listening on {bound[0]}:{bound[1]} for "
            + ", ".join(f"{n} (body {mapping.offsets[n][0]})" for n in mapping.projectors),
            file=sys.stderr,
            flush=True,
        )
        try:
            frames = listen(
                receiver, mapping, sys.stdout, frames=args.frames, timeout=args.timeout, lost_lines=args.lost_lines
            )
        except BrokenPipeError:  # the reader (e.g. `head`) has gone: stop quietly
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
            return 0
        s = receiver.stats
    print(
        f"colorstation track: {s.datagrams} datagrams, {frames} frames accepted, {s.stale} older "
        f"frames dropped, {s.empty} empty, {s.junk} junk lines skipped, {s.ignored} lines of other "
        f"types ignored"
        + (f", {s.jumps} counter jumps taken as restarts" if s.jumps else "")
        + (f", {s.foreign} datagrams from other hosts than {args.tracker} dropped" if s.foreign else "")
        + (f" (last junk: {s.last_warning})" if s.last_warning else ""),
        file=sys.stderr,
        flush=True,
    )
    if frames == 0 and args.timeout is not None:
        print(f"colorstation track: no DTrack frame received in {args.timeout:g} s", file=sys.stderr)
        return 1
    return 0


def listen(
    receiver,
    mapping,
    out,
    *,
    frames: int | None = None,
    timeout: float | None = None,
    lost_lines: bool = False,
    poll_s: float = 0.2,
) -> int:
    """Print JSON lines for accepted frames until ``frames`` or ``timeout`` s; returns frames seen.

    ``receiver`` is a :class:`~colorstation.tracking.receiver.DTrackReceiver`,
    ``mapping`` a :class:`~colorstation.tracking.mapping.BodyMapping`; each
    socket wait is at most ``poll_s`` s.
    """
    deadline = None if timeout is None else time.monotonic() + timeout
    count = 0
    while frames is None or count < frames:
        wait = poll_s
        if deadline is not None:
            wait = min(wait, deadline - time.monotonic())
            if wait <= 0:
                break
        frame = receiver.receive(wait)
        if frame is None:
            continue
        count += 1
        tracked = {t.projector: t for t in mapping.map_frame(frame)}
        for name in mapping.projectors:
            track = tracked.get(name)
            if track is not None:
                line = {"projector": name, "frame": frame.frame}
                if frame.ts is not None:
                    line["ts"] = frame.ts
                line.update(
                    body=track.body,
                    quality=track.quality,
                    rotation=track.pose.rotation.tolist(),
                    position=track.pose.position.tolist(),
                    tracked=True,
                )
            elif lost_lines:
                line = {"projector": name, "frame": frame.frame, "body": mapping.offsets[name][0], "tracked": False}
            else:
                continue
            out.write(json.dumps(line) + "\n")
        out.flush()
    return count


def _replay(args) -> int:
    from colorstation.tracking.receiver import parse_host_port
    from colorstation.tracking.replay import frames_from_trajectory, plan_packets, read_trajectory, send_packets

    address = parse_host_port(args.to)
    frames = frames_from_trajectory(read_trajectory(args.trajectory), default_body=args.body)
    rate = args.rate
    if rate is None and (not frames or any(f.t is None for f in frames)):
        rate = 60.0
    packets = plan_packets(
        frames,
        rate=rate,
        loss=args.loss,
        reorder=args.reorder,
        untracked=args.untracked,
        junk=args.junk,
        seed=args.seed,
    )
    sent = send_packets(packets, address)
    print(
        f"colorstation track replay: {sent} datagrams sent to {address[0]}:{address[1]} "
        f"({len(frames) - sent} lost of {len(frames)} frames)",
        file=sys.stderr,
    )
    return 0
