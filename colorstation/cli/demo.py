"""``colorstation demo``: the bundled demo scene, every variant, with a summary.

The demo offers both choices of desired colours (docs/formats.md ``[design]``):
``scene.toml`` takes the paint under D50 at 150 lx, ``room_light.toml`` under
the room's own warm light (the paper's choice); ``--design`` picks one or both.
"""

from __future__ import annotations

from pathlib import Path

from colorstation.cli.compensate import add_solve_arguments, precompile_fallback, run_compensation, solve_options

DEMO_DIR = Path(__file__).resolve().parents[2] / "measurements" / "demo"
DEMO_SCENE = DEMO_DIR / "scene.toml"
# --design → (scene file, output subdirectory)
DESIGNS = {"d50": (DEMO_SCENE, ""), "room": (DEMO_DIR / "room_light.toml", "room_light")}


def _run(args) -> int:
    from colorstation.cache.kernels import announce_compilation
    from colorstation.errors import ColorstationError

    announce_compilation()
    precompile_fallback(args)
    from colorstation.station import Station

    previous = None
    for design in ("d50", "room") if args.design == "both" else (args.design,):
        path, sub = DESIGNS[design]
        if not path.is_file():
            raise ColorstationError(
                "the bundled demo scene is missing",
                file=path,
                expected="a checkout with measurements/demo/ (python -m colorstation.simulate.demo_scene rebuilds it)",
            )
        station = Station(path, lut_model=args.lut_model)
        if previous is not None:
            station.share_geometry(previous)  # the designs differ in [design] only: the same hits
        _summary(station, args, Path(args.out) / sub if sub else Path(args.out))
        previous = station
    print(f"wrote {{NAME}}.rgb.npy, .rgb.png, .mask.png, .de.npy and stats.json per variant under {args.out}")
    return 0


def _summary(station, args, out: Path) -> None:
    """Solve every (chosen) variant of one demo scene and print a line per projector."""
    scene = station.scene
    options = solve_options(args)
    variants = args.variant or list(scene.variants)
    print(f"demo scene: {scene.name} ({scene.source}); desired colours: {scene.white.description}")
    print(f"out of gamut: {options.out_of_gamut}, method: {options.method}")
    print(f"{'variant':<12} {'projector':<10} {'on object':>10} {'in gamut':>9} {'predicted ΔE mean/max':>22}  output")
    for variant in variants:
        stats = run_compensation(station, variant, [], {}, options, out / variant, quiet=True)
        for name, s in stats["projectors"].items():
            de = s["delta_E"]
            de_text = "—" if de["mean"] is None else f"{de['mean']:.2f} / {de['max']:.2f}"
            share = s["in_gamut_fraction"]
            print(
                f"{variant:<12} {name:<10} {s['on_object']:>10} "
                f"{'n/a' if share is None else f'{100 * share:.1f} %':>9} {de_text:>22}  {out / variant}"
            )


def register(sub) -> None:
    p = sub.add_parser("demo", help="run the bundled demo scene and print a summary")
    p.add_argument("--out", default="out/demo", help="output directory (default out/demo)")
    p.add_argument("--variant", action="append", default=[], help="only this variant (repeatable)")
    p.add_argument(
        "--design",
        choices=("d50", "room", "both"),
        default="both",
        help="desired colours under D50 (scene.toml), the room's light (room_light.toml, under OUT/room_light) "
        "or both (default)",
    )
    add_solve_arguments(p)
    p.set_defaults(func=_run, out_of_gamut="nearest")
