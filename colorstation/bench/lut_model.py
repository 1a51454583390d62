"""``colorstation bench lut-model``: accuracy of the inverted LUT vs grid size, with and without the model.

For a simulated projector (the demo's unit by default) each grid size is
"measured" on the simulator's reference surface, loaded like a user's file
and turned into the LUT the engine inverts (:func:`model_lut`, model on and
off). Inversion is exact against that LUT, so the error of a compensated
in-gamut pixel is the LUT's own forward error: tetrahedral interpolation in
linear-light coordinates (as the engine does) at random drive values,
ΔE*ab against the simulator's truth, white = full drive. Also measured: the
time to fit and sample the model and the dense grid size (speed vs accuracy).
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

import numpy as np

from colorstation.colorimetry import XYZ_to_Lab, delta_E, spectral_to_XYZ
from colorstation.invert import TetraLUT
from colorstation.invert.forward import forward
from colorstation.io.ti3 import load_lut, write_lut
from colorstation.lut.linearize import ToneCurves
from colorstation.lut.model.sparse import DENSE_NODES, model_lut
from colorstation.simulate.measure import Surface
from colorstation.simulate.physics import measure_lut_spectra, radiance_on_surface
from colorstation.simulate.projector import model_from_spec


def lut_error(lut, model, surface: Surface, drive: np.ndarray) -> np.ndarray:
    """ΔE*ab (n,) of the engine's interpolation of ``lut`` at drive values (n, 3) against the simulator."""
    XYZ = spectral_to_XYZ(lut.radiance, lut.observer)
    curves = ToneCurves.from_lut_Y(lut.nodes, XYZ[..., 1])
    tetra = TetraLUT.build(curves.u_nodes, XYZ)
    s = surface
    truth = spectral_to_XYZ(radiance_on_surface(model, drive, s.distance, s.cos_incidence, s.reflectance))
    white = spectral_to_XYZ(radiance_on_surface(model, np.ones((1, 3)), s.distance, s.cos_incidence, s.reflectance))
    predicted = forward(tetra, curves.to_linear(drive))
    return delta_E(XYZ_to_Lab(predicted, white[0]), XYZ_to_Lab(truth, white[0]))


def _stats(de: np.ndarray) -> dict:
    return {"mean": float(de.mean()), "p99": float(np.percentile(de, 99)), "max": float(de.max())}


def run_lut_model_bench(
    grids=(3, 4, 5, 6, 8, 12),
    dense_sizes=(9, 13, DENSE_NODES, 25),
    projector: str = "default",
    samples: int = 20000,
    noise: float = 0.0,
    seed: int = 1,
) -> dict:
    """Accuracy per grid (model off / on) and, on the 5³ grid, per dense size; see the module doc."""
    model = model_from_spec(projector)
    surface = Surface.reference()
    rng = np.random.default_rng(seed)
    drive = rng.random((samples, 3))
    report = {"projector": projector, "samples": samples, "noise": noise, "grids": [], "dense": []}
    with tempfile.TemporaryDirectory() as tmp:
        luts = {}
        for n in sorted(set(grids) | {5}):
            rgb, radiance = measure_lut_spectra(
                model,
                [np.linspace(0, 1, n)] * 3,
                surface.distance,
                surface.cos_incidence,
                surface.reflectance,
                noise=noise,
                rng=rng,
                noise_floor=noise * 1e-5,
            )
            path = Path(tmp) / f"grid{n}.ti3"
            write_lut(path, rgb, radiance, spectral_to_XYZ(radiance))
            luts[n] = load_lut(path)
        for n in grids:
            row = {"grid": n, "readings": n**3, "measured": _stats(lut_error(luts[n], model, surface, drive))}
            t0 = time.perf_counter()
            fitted = model_lut(luts[n], "on", report=False)
            row["fit_s"] = time.perf_counter() - t0
            row["model"] = _stats(lut_error(fitted.lut, model, surface, drive))
            report["grids"].append(row)
        for size in dense_sizes:
            t0 = time.perf_counter()
            fitted = model_lut(luts[5], "on", dense=size, report=False)
            seconds = time.perf_counter() - t0
            row = {"dense": size, "fit_s": seconds, **_stats(lut_error(fitted.lut, model, surface, drive))}
            report["dense"].append(row)
    return report


def format_report(report: dict) -> str:
    lines = [
        f"LUT accuracy vs grid size, projector {report['projector']!r}, {report['samples']} random drive values, "
        f"noise {report['noise']:g}: ΔE*ab mean / p99 / max of the LUT the engine inverts",
        f"{'grid':>5} {'readings':>8}  {'as measured':>22}  {'model':>22}  {'fit s':>6}  {'gain (mean)':>11}",
    ]
    for r in report["grids"]:
        m, f = r["measured"], r["model"]
        lines.append(
            f"{r['grid']:>4}³ {r['readings']:>8}  {m['mean']:6.3f} {m['p99']:6.3f} {m['max']:6.3f}  "
            f"  {f['mean']:6.3f} {f['p99']:6.3f} {f['max']:6.3f}  {r['fit_s']:6.2f}  {m['mean'] / f['mean']:10.1f}×"
        )
    lines.append("dense grid sampled from the 5³ model:")
    for r in report["dense"]:
        lines.append(
            f"  {r['dense']:>3}³  ΔE*ab {r['mean']:.3f} / {r['p99']:.3f} / {r['max']:.3f}"
            f"  fit + sample {r['fit_s']:.2f} s"
        )
    return "\n".join(lines)
