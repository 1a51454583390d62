"""The project's own projector physics: demo LUTs, test round trips, truth on the object.

- :mod:`.projector`: :class:`ProjectorModel`, ``L_c(I, λ)`` of a DLP projector.
- :mod:`.physics`: radiance and XYZ on the object (eq. 4, formats.md ambient),
  simulated spectroradiometer readings of a LUT grid.
- :mod:`.demo_scene`: ``build_demo(directory)`` writes the bundled demo.
"""

from colorstation.simulate.physics import (
    ambient_irradiance,
    ambient_radiance,
    instrument_noise,
    measure_lut_spectra,
    observed_XYZ,
    radiance_on_surface,
)
from colorstation.simulate.projector import ProjectorModel

__all__ = [
    "ProjectorModel",
    "ambient_irradiance",
    "ambient_radiance",
    "instrument_noise",
    "measure_lut_spectra",
    "observed_XYZ",
    "radiance_on_surface",
]
