"""``colorstation plan poses SCENE --projector NAME --variant V --region REGION.toml --out DIR``.

Pose guidance (docs/formats.md, "Pose guidance"; docs/planning.md): searches the
region's allowed positions for the pose that shows the variants on most of the
object and writes ``best.pose.json`` (the pose file format; with two projectors
``best.NAME.pose.json`` each too) and ``candidates.jsonl``, best first.
"""

from __future__ import annotations

import argparse
import sys


def _share(text: str) -> float:
    value = float(text)
    if not 0 < value <= 1:
        raise argparse.ArgumentTypeError(f"{text} is not in (0, 1]")
    return value


SEARCH_WIDTH, VERIFY_WIDTH = 140, 350
"""Frame widths (pixels) the search and the verification solve at by default: 0.1 and 0.25
of a 1400-pixel projector, all of a small one (a 280-pixel image at 0.1 would be 28 pixels)."""


def auto_scale(width: int, pixels: int) -> float:
    """The scale that gives a ``pixels``-wide frame of a ``width``-pixel projector (at most 1)."""
    return min(1.0, pixels / width)


def _count(text: str) -> int:
    value = int(text)
    if value < 0:
        raise argparse.ArgumentTypeError(f"{text} is negative")
    return value


def write_plan(results, out_dir) -> None:
    """``best.pose.json`` (+ ``best.NAME.pose.json`` per projector of a pair) and ``candidates.jsonl``."""
    import json
    from pathlib import Path

    from colorstation.poses import save_pose

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    best = results[0]
    names = list(best.poses)
    save_pose(best.poses[names[0]], out / "best.pose.json")
    if len(names) > 1:
        for name in names:
            save_pose(best.poses[name], out / f"best.{name}.pose.json")
    lines = "".join(json.dumps(r.to_json()) + "\n" for r in results)
    tmp = out / "candidates.jsonl.tmp"
    tmp.write_text(lines)
    tmp.replace(out / "candidates.jsonl")


def _poses(args) -> int:
    from colorstation.io.toml_file import preflight_scene

    preflight_scene(args.scene)
    from colorstation.errors import ColorstationError
    from colorstation.plan.region import load_region
    from colorstation.plan.score import PoseScorer
    from colorstation.plan.search import SearchSettings, plan_poses
    from colorstation.station import Station

    region = load_region(args.region)
    names = list(dict.fromkeys(args.projector))
    if not 1 <= len(names) <= 2:
        raise ColorstationError(
            f"{len(names)} projectors given", key="--projector", expected="one or two different --projector names"
        )
    from colorstation.cache.kernels import announce_compilation
    from colorstation.cli.compensate import solve_options

    announce_compilation()
    station = Station(args.scene)
    for name in names:
        station.check_projector(name)
    width = station.scene.projectors[names[0]].intrinsics.width
    scale = args.scale or auto_scale(width, SEARCH_WIDTH)
    verify = args.verify_scale or max(scale, auto_scale(width, VERIFY_WIDTH))
    scorer = PoseScorer(station, names, list(dict.fromkeys(args.variant)), region.aim, solve_options(args), scale=scale)
    settings = SearchSettings(
        initial=max(1, args.initial),
        rounds=args.rounds,
        population=args.population,
        verify_scale=verify,
        seed=args.seed,
    )
    start = {name: station.scene.projectors[name].pose.position for name in names}
    say = None if args.quiet else (lambda text: print(f"plan poses: {text}", file=sys.stderr, flush=True))
    results = plan_poses(scorer, region, settings, start=start, progress=say)
    write_plan(results, args.out)
    best = results[0]
    where = ", ".join(f"{n} at {[round(float(c), 3) for c in p.position]}" for n, p in best.poses.items())
    print(
        f"best: {where}: score {best.score:.3f} (lit {best.lit:.3f}, in gamut {best.in_gamut:.3f}) "
        f"of {len(results)} poses"
    )
    if best.lit < region.min_lit:
        print(f"warning: no pose lights min_lit = {region.min_lit:g} of the object", file=sys.stderr)
    print(f"wrote {args.out}")
    return 0


def register(sub) -> None:
    from colorstation.cli import add_command_with_actions
    from colorstation.cli.compensate import add_solve_arguments

    plan_sub = add_command_with_actions(
        sub, "plan", "plan a review: where to put the projectors", None, dest="plan_command", metavar="WHAT"
    )
    q = plan_sub.add_parser(
        "poses",
        help="search the allowed positions for the projector pose that shows the variants best",
        description="Score = share of the object's surface area lit and shown in the variants' colours, "
        "predicted by the station (the frames compensate solves). Writes best.pose.json and candidates.jsonl.",
    )
    q.add_argument("scene", help="scene TOML file")
    q.add_argument("--projector", action="append", required=True, help="projector name (once, or twice for a pair)")
    q.add_argument("--variant", action="append", required=True, help="variant name (repeatable, equally weighted)")
    q.add_argument("--region", required=True, help="region TOML: position_min, position_max, aim (+ constraints)")
    q.add_argument("--out", required=True, help="output directory")
    q.add_argument(
        "--scale", type=_share, help=f"search resolution relative to the projector's (default: {SEARCH_WIDTH} px wide)"
    )
    q.add_argument(
        "--verify-scale", type=_share, help=f"resolution the best are re-scored at (default: {VERIFY_WIDTH} px wide)"
    )
    q.add_argument("--initial", type=_count, default=48, help="Latin hypercube poses of the first stage (48)")
    q.add_argument("--rounds", type=_count, default=8, help="evolution rounds around the best (8)")
    q.add_argument("--population", type=_count, default=12, help="poses per evolution round (12)")
    q.add_argument("--seed", type=int, default=0, help="random seed of the search (0)")
    q.add_argument("--quiet", action="store_true", help="no progress lines on stderr")
    add_solve_arguments(q)
    q.set_defaults(func=_poses)
