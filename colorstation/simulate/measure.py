"""``measure lut --simulate``: the projector simulator lighting a simulated instrument.

The patch display computes, for each patch, the spectral radiance the
simulated projector (:class:`colorstation.simulate.projector.ProjectorModel`)
puts on the measurement surface (paper eq. 4, through
:func:`colorstation.simulate.physics.radiance_on_surface`) and hands it to a
pty simulator of the chosen instrument; the real driver then reads it over
the pseudo-terminal, byte for byte as it would read the real instrument.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from colorstation.spectra import WAVELENGTHS


@dataclass(frozen=True)
class Surface:
    """Where the measured light lands: distance (m), incidence cosine, reflectance (n_λ,) 0…1."""

    distance: float
    cos_incidence: float
    reflectance: np.ndarray

    @classmethod
    def reference(cls) -> Surface:
        """The simulator's reference surface: a flat 0.4 reflector at 1.5 m, lit head-on."""
        from colorstation.simulate.projector import REFERENCE_DISTANCE, REFERENCE_REFLECTANCE

        return cls(REFERENCE_DISTANCE, 1.0, np.full(WAVELENGTHS.size, REFERENCE_REFLECTANCE))


class SimulatedProjectorDisplay:
    """A :class:`PatchDisplay` that lights a simulated instrument with the projector model.

    Parameters
    ----------
    simulator : PtySimulator or SimSpotread
        Gets the patch's radiance through ``set_spectrum``.
    model : ProjectorModel
    surface : Surface
    """

    def __init__(self, simulator, model, surface: Surface):
        self.simulator = simulator
        self.model = model
        self.surface = surface

    def show(self, rgb: np.ndarray) -> None:
        from colorstation.simulate.physics import radiance_on_surface

        s = self.surface
        L = radiance_on_surface(
            self.model, np.asarray(rgb, dtype=np.float64)[None], s.distance, s.cos_incidence, s.reflectance
        )[0]
        self.simulator.set_spectrum(WAVELENGTHS, L)


def simulated_station(
    instrument_model: str, surface: Surface | None = None, *, patch_seconds: float = 0.0, seed: int | None = None
):
    """A started instrument simulator, its display and the driver options to read it.

    Returns
    -------
    simulator : started; stop it when done
    display : SimulatedProjectorDisplay
    port : str
    options : dict
        Driver keywords: the spotread stand-in's executable; for the PR-6xx a
        1 ms character gap (the simulator does not drop fast characters).
    """
    from colorstation.instruments.sim.pty import make_simulator
    from colorstation.simulate.projector import ProjectorModel

    simulator = make_simulator(instrument_model, measure_seconds=patch_seconds).start()
    display = SimulatedProjectorDisplay(simulator, ProjectorModel.default(seed), surface or Surface.reference())
    options: dict = {}
    if instrument_model == "spotread":
        options["executable"] = simulator.executable
    elif instrument_model.startswith("pr"):
        options.update(char_gap_s=0.001, settle_s=0.01)
    return simulator, display, simulator.port, options
