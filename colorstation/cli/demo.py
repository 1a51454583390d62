"""``colorstation demo``: the bundled demo scene, every variant, with a summary."""

from __future__ import annotations

from pathlib import Path

from colorstation.cli.compensate import add_solve_arguments, run_compensation, solve_options

DEMO_SCENE = Path(__file__).resolve().parents[2] / "measurements" / "demo" / "scene.toml"


def _run(args) -> int:
    from colorstation.cache.kernels import announce_compilation
    from colorstation.errors import ColorstationError
    from colorstation.station import Station

    announce_compilation()

    if not DEMO_SCENE.is_file():
        raise ColorstationError(
            "the bundled demo scene is missing",
            file=DEMO_SCENE,
            expected="a checkout with measurements/demo/ (python -m colorstation.simulate.demo_scene rebuilds it)",
        )
    station = Station(DEMO_SCENE)
    scene = station.scene
    options = solve_options(args)
    out = Path(args.out)
    variants = args.variant or list(scene.variants)
    print(f"demo scene: {scene.name} ({DEMO_SCENE}); out of gamut: {options.out_of_gamut}")
    print(f"{'variant':<12} {'projector':<10} {'on object':>10} {'in gamut':>9} {'fallback ΔE mean/max':>22}  output")
    for variant in variants:
        stats = run_compensation(station, variant, [], {}, options, out / variant, quiet=True)
        for name, s in stats["projectors"].items():
            de = s["fallback_delta_E"]
            de_text = "—" if de["mean"] is None else f"{de['mean']:.2f} / {de['max']:.2f}"
            share = s["in_gamut_fraction"]
            print(
                f"{variant:<12} {name:<10} {s['on_object']:>10} "
                f"{'n/a' if share is None else f'{100 * share:.1f} %':>9} {de_text:>22}  {out / variant}"
            )
    print(f"wrote {{NAME}}.rgb.npy, .rgb.png, .mask.png, .de.npy and stats.json per variant under {out}")
    return 0


def register(sub) -> None:
    p = sub.add_parser("demo", help="run the bundled demo scene and print a summary")
    p.add_argument("--out", default="out/demo", help="output directory (default out/demo)")
    p.add_argument("--variant", action="append", default=[], help="only this variant (repeatable)")
    add_solve_arguments(p)
    p.set_defaults(func=_run, out_of_gamut="nearest")
