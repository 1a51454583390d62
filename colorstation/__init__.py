"""colorstation: colour-critical design review by spatial augmented reality.

The method is Menk & Koch's (C. Menk and R. Koch, "Truthful Color
Reproduction in Spatial Augmented Reality Applications", IEEE Transactions
on Visualization and Computer Graphics 19(2), 2013): a spectroradiometer
measures the projector's 3D LUT at one pixel, physics transports it to every
pixel of every pose, and each pixel's desired colour is inverted through it.
Equation numbers in the code ("eq. 15") are that paper's.

The public API, imported when first used (``import colorstation`` stays
light, so the command line answers at once)::

    import colorstation as cs
    station = cs.Station("measurements/demo/scene.toml")
    frame = station.solve("main", "sand", cs.SolveOptions(out_of_gamut="nearest"))
    frame.stats()["in_gamut_fraction"]
"""

from __future__ import annotations

import importlib

_API = {
    "ColorstationError": "colorstation.errors",
    "Scene": "colorstation.scene",
    "load_scene": "colorstation.scene",
    "Station": "colorstation.station",
    "Pose": "colorstation.poses",
    "load_pose": "colorstation.poses",
    "save_pose": "colorstation.poses",
    "look_at": "colorstation.poses",
    "SpectralLUT": "colorstation.io.ti3",
    "load_lut": "colorstation.io.ti3",
    "write_lut": "colorstation.io.ti3",
    "read_spectrum": "colorstation.io.spectrum_files",
    "XYZ_to_Lab": "colorstation.colorimetry",
    "Lab_to_XYZ": "colorstation.colorimetry",
    "delta_E": "colorstation.colorimetry",
    "spectral_to_XYZ": "colorstation.colorimetry",
    "TetraLUT": "colorstation.invert",
    "invert": "colorstation.invert",
    "forward": "colorstation.invert",
    "get_backend": "colorstation.invert",
    "SolveOptions": "colorstation.solve.frame",
    "ProjectorFrame": "colorstation.solve.frame",
    "solve_frame": "colorstation.solve.frame",
    "SplitFrame": "colorstation.split.images",
    "solve_overlapping": "colorstation.split.overlap",
    "DELTA_E": "colorstation.vocabulary",
    "OUT_OF_GAMUT": "colorstation.vocabulary",
    "SOLVE_METHODS": "colorstation.vocabulary",
    "SPLIT_METHODS": "colorstation.vocabulary",
    "BACKENDS": "colorstation.vocabulary",
}
__all__ = ["__version__", *_API]


def _version() -> str:
    # importlib.metadata costs ~0.5 s of start-up, so the version is looked up when asked for
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("colorstation")
    except PackageNotFoundError:  # run from a source tree that is not installed
        return "0.0.0+unknown"


def __getattr__(name: str):
    if name == "__version__":
        globals()[name] = value = _version()
        return value
    if name in _API:
        value = getattr(importlib.import_module(_API[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'colorstation' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(__all__)
