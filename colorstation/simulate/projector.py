"""A physically based model of a single-chip DLP projector's light output.

The model returns ``L_c(I, λ)`` of paper eq. 3/4: the spectral radiant
intensity leaving the lens for drive values ``I`` (W sr⁻¹ nm⁻¹), defined so
that a Lambertian surface of reflectance ``m(λ)`` at distance ``d`` (m),
lit at incidence cosine ``c``, shows the radiance
``L(λ) = L_c(I, λ) · c · m(λ) / (π d²)`` (W sr⁻¹ m⁻² nm⁻¹).

What it reproduces of real projectors, none of which a colour-mixing matrix
captures (the paper's reason for a 3D LUT, its section 3.2):

- three narrowish spectral primaries: a UHP mercury lamp behind a colour
  wheel (``"lamp"``) or three LEDs (``"led"``);
- a white segment (BrilliantColor-style clear segment): broadband light
  proportional to a smooth minimum of the three linear-light channels;
- per-channel tone curves ``x^γ`` with a linear toe, different per channel;
- segment-boundary ("spoke") crosstalk: driving one channel emits a little
  of the other primaries, following the drive more linearly than the
  channel itself, so primaries desaturate towards black;
- a black level (off-state scatter) present at every drive;
- LED primaries that shift in wavelength with drive (no chromaticity
  constancy).

Everything is on :data:`colorstation.spectra.WORKING_SHAPE`.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np

from colorstation.colorimetry import spectral_to_XYZ
from colorstation.errors import ColorstationError
from colorstation.spectra import WAVELENGTHS, WORKING_SHAPE

N_BANDS = WAVELENGTHS.size

# The white segment follows a smooth minimum of the three linear channels:
# the power mean with exponent -6. It equals the common value for equal
# channels, is 0 when any channel is 0, exceeds min() by at most 3^(1/6)
# (20 %) and by under 2 % once one channel is 2x below the others, and has
# no kink for the LUT to alias.
WHITE_MIN_EXPONENT = 6.0

# Scale reference (task brief): a white drive at 1.5 m on a 0.4 reflector
# shows about 30-80 cd/m² on a real design-review projector.
REFERENCE_DISTANCE = 1.5  # m
REFERENCE_REFLECTANCE = 0.4


def reference_luminance(lens_XYZ_Y: float) -> float:
    """Luminance (cd/m²) on the reference surface for an ``L_c`` of luminous value ``Y``.

    ``Y`` is ``K_m Σ ȳ L_c Δλ`` (cd, luminous intensity).
    """
    return lens_XYZ_Y * REFERENCE_REFLECTANCE / (np.pi * REFERENCE_DISTANCE**2)


@dataclass(frozen=True)
class ProjectorModel:
    """Light output of one projector as a function of drive values.

    Attributes
    ----------
    name : str
        Family and variant, for messages (``"lamp"``, ``"led"``, …).
    primaries : (3, n_λ) float64
        Radiant intensity of R, G, B at full drive, W sr⁻¹ nm⁻¹.
    white_segment : (n_λ,) float64
        Radiant intensity of the white segment at full drive of all channels.
    black : (n_λ,) float64
        Off-state leakage, emitted at every drive, W sr⁻¹ nm⁻¹.
    gamma : (3,) float64
        Tone-curve exponent per channel (about 2.0–2.6).
    toe : (3,) float64
        Tone-curve toe offset ``a`` per channel (0 = pure power law).
    crosstalk : (3, 3) float64
        ``crosstalk[i, j]``: fraction of primary j's full output emitted when
        channel i is fully driven; zero diagonal.
    leak_gamma : float
        Exponent of the crosstalk's response to drive.
    shift_nm : (3,) float64
        Wavelength shift of each primary at full linear drive, nm.
    """

    name: str
    primaries: np.ndarray
    white_segment: np.ndarray
    black: np.ndarray
    gamma: np.ndarray
    toe: np.ndarray
    crosstalk: np.ndarray
    leak_gamma: float
    shift_nm: np.ndarray

    def __post_init__(self):
        shapes = {
            "primaries": (3, N_BANDS),
            "white_segment": (N_BANDS,),
            "black": (N_BANDS,),
            "gamma": (3,),
            "toe": (3,),
            "crosstalk": (3, 3),
            "shift_nm": (3,),
        }
        for key, shape in shapes.items():
            value = np.array(getattr(self, key), dtype=np.float64)
            if value.shape != shape or not np.all(np.isfinite(value)):
                raise ColorstationError(
                    f"projector model {key} has shape {value.shape}", key=key, expected=f"finite array of shape {shape}"
                )
            value.setflags(write=False)
            object.__setattr__(self, key, value)
        for key in ("primaries", "white_segment", "black", "toe", "crosstalk"):
            if np.any(getattr(self, key) < 0):
                raise ColorstationError(f"projector model {key} is negative", key=key, expected="values ≥ 0")
        if np.any(self.gamma <= 0) or not self.leak_gamma > 0:
            raise ColorstationError(
                "tone-curve exponents must be positive", key="gamma", expected="gamma > 0 and leak_gamma > 0"
            )

    def tone(self, rgb: np.ndarray) -> np.ndarray:
        """Linear-light fraction of each channel, (n, 3) in 0…1.

        ``f(x) = (((x + a)/(1 + a))^γ − b) / (1 − b)`` with
        ``b = (a/(1 + a))^γ``: a power law with a linear toe, f(0)=0, f(1)=1.
        """
        x = _drive(rgb)
        a = self.toe
        b = (a / (1 + a)) ** self.gamma
        return (((x + a) / (1 + a)) ** self.gamma - b) / (1 - b)

    def lens_radiance(self, rgb: np.ndarray) -> np.ndarray:
        """``L_c(I, λ)`` of paper eq. 3/4 for drive values ``rgb``.

        Parameters
        ----------
        rgb : (n, 3) float
            Drive values 0…1; values outside are clipped as the projector's
            input stage does, NaN is sent as 0 (as ``rgb.png`` writes it).

        Returns
        -------
        (n, n_λ) float64, W sr⁻¹ nm⁻¹
        """
        x = _drive(rgb)
        f = self.tone(x)
        leak = x**self.leak_gamma
        out = np.broadcast_to(self.black, (len(x), N_BANDS)).copy()
        for i in range(3):
            out += f[:, i, None] * _shifted(self.primaries[i], self.shift_nm[i] * f[:, i])
        out += (leak @ self.crosstalk) @ self.primaries
        out += _smooth_min(f)[:, None] * self.white_segment
        return out

    @classmethod
    def default(cls, seed: int | None = None) -> ProjectorModel:
        """The demo projector: a UHP-lamp DLP with a white segment.

        ``seed=None`` gives the nominal unit; an integer gives a unit of the
        same design with production spread (±3 % channel balance, ±0.08 in
        gamma, ±20 % in crosstalk and black level).
        """
        rng = None if seed is None else np.random.default_rng(seed)
        primaries, white = _uhp_spectra()
        return _assemble(
            "lamp",
            primaries,
            white,
            rng=rng,
            spread=1.0,
            gamma=(2.35, 2.2, 2.5),
            toe=(0.04, 0.05, 0.03),
            crosstalk=((0.0, 0.015, 0.004), (0.012, 0.0, 0.01), (0.003, 0.018, 0.0)),
            leak_gamma=1.7,
            shift_nm=(0.0, 0.0, 0.0),
            white_ratio=0.35,
            white_xy=(0.300, 0.320),
            contrast=1800.0,
            luminance=55.0,
        )

    @classmethod
    def random(cls, rng: np.random.Generator) -> ProjectorModel:
        """A random member of the family (lamp or LED), for tests.

        Ranges: gamma 2.0–2.6 and toe 0.01–0.08 per channel, crosstalk up to
        3 %, white segment 0.1–0.5 of the RGB luminance, contrast 800–3000:1,
        reference luminance 35–75 cd/m², LED shifts up to ±3 nm.
        """
        led = bool(rng.random() < 0.5)
        primaries, white = _led_spectra(rng) if led else _uhp_spectra()
        crosstalk = rng.uniform(0.0, 0.03, (3, 3)) * (1 - np.eye(3))
        return _assemble(
            "led" if led else "lamp",
            primaries,
            white,
            rng=None,
            spread=0.0,
            gamma=rng.uniform(2.0, 2.6, 3),
            toe=rng.uniform(0.01, 0.08, 3),
            crosstalk=crosstalk,
            leak_gamma=rng.uniform(1.3, 2.2),
            shift_nm=rng.uniform(-3.0, 3.0, 3) if led else np.zeros(3),
            white_ratio=rng.uniform(0.1, 0.5),
            white_xy=(rng.uniform(0.29, 0.32), rng.uniform(0.31, 0.34)),
            contrast=rng.uniform(800.0, 3000.0),
            luminance=rng.uniform(35.0, 75.0),
        )


SIMULATED_PROJECTOR_KEY = "SIMULATED_PROJECTOR"
"""The .ti3 keyword naming the simulated projector that measured a LUT (see :func:`model_spec`)."""


def model_spec(kind: str, seed: int | None = None) -> str:
    """The text that names a simulated projector: ``"default"``, ``"default seed=N"``
    (:meth:`ProjectorModel.default`) or ``"random seed=N"`` (:meth:`ProjectorModel.random`
    with ``np.random.default_rng(N)``)."""
    if kind not in ("default", "random") or (kind == "random" and seed is None):
        raise ColorstationError(
            f"no simulated projector {kind!r} (seed {seed})",
            key=SIMULATED_PROJECTOR_KEY,
            expected="default, default seed=N or random seed=N",
        )
    return kind if seed is None else f"{kind} seed={int(seed)}"


def model_from_spec(spec: str, source: str = "") -> ProjectorModel:
    """The :class:`ProjectorModel` that :func:`model_spec` names; ``source`` is the file, for errors."""
    match = re.fullmatch(r"(default|random)(?: seed=(\d+))?", spec.strip())
    if match is None or (match[1] == "random" and match[2] is None):
        raise ColorstationError(
            f"{spec!r} names no simulated projector",
            file=source or None,
            key=SIMULATED_PROJECTOR_KEY,
            expected="default, default seed=N or random seed=N",
        )
    seed = None if match[2] is None else int(match[2])
    if match[1] == "default":
        return ProjectorModel.default(seed)
    return ProjectorModel.random(np.random.default_rng(seed))


def _drive(rgb) -> np.ndarray:
    x = np.asarray(rgb, dtype=np.float64)
    if x.ndim != 2 or x.shape[1] != 3:
        raise ColorstationError(
            f"drive values have shape {x.shape}", key="rgb", expected="an (n, 3) array of drive values 0…1"
        )
    return np.clip(np.nan_to_num(x, nan=0.0), 0.0, 1.0)


def _smooth_min(f: np.ndarray) -> np.ndarray:
    """Smooth minimum of (n, 3) values ≥ 0: ``(mean f_i^-p)^(-1/p)``, 0 where any is 0."""
    lo = f.min(axis=1)
    safe = np.where(lo > 0, lo, 1.0)
    ratio = safe[:, None] / np.where(f > 0, f, 1.0)
    return np.where(lo > 0, safe * np.mean(ratio**WHITE_MIN_EXPONENT, axis=1) ** (-1 / WHITE_MIN_EXPONENT), 0.0)


def _shifted(spectrum: np.ndarray, delta_nm: np.ndarray) -> np.ndarray:
    """``spectrum(λ − δ)`` for each δ in (n,): (n, n_λ), linear interpolation, constant ends."""
    pos = np.arange(N_BANDS)[None, :] - delta_nm[:, None] / WORKING_SHAPE.interval
    pos = np.clip(pos, 0, N_BANDS - 1)
    i0 = np.minimum(np.floor(pos).astype(np.int64), N_BANDS - 2)
    w = pos - i0
    return spectrum[i0] * (1 - w) + spectrum[i0 + 1] * w


def _band(low: float, high: float, edge: float = 6.0) -> np.ndarray:
    """Dichroic band-pass transmission: logistic edges of width ``edge`` nm."""
    lam = WAVELENGTHS
    return 1 / (1 + np.exp(-(lam - low) / edge)) / (1 + np.exp((lam - high) / edge))


def _gaussian(centre: float, fwhm: float) -> np.ndarray:
    return np.exp(-4 * np.log(2) * ((WAVELENGTHS - centre) / fwhm) ** 2)


def _uhp_spectra() -> tuple[np.ndarray, np.ndarray]:
    """Relative R, G, B (3, n_λ) and white segment (n_λ,) of a UHP lamp behind a colour wheel."""
    # UHP: high-pressure mercury, pressure-broadened lines on a continuum weak in the red.
    lamp = (
        0.30 * _gaussian(560, 260)
        + 0.45 * _gaussian(405, 10)
        + 0.80 * _gaussian(436, 12)
        + 1.00 * _gaussian(546, 12)
        + 0.85 * _gaussian(578, 16)
        + 0.12 * _gaussian(640, 60)
    )
    lamp *= _band(395, 720, 5)  # UV/IR cut filter of the lamp module
    segments = np.stack([_band(592, 760), _band(492, 572), _band(380, 498)])
    return lamp * segments, lamp


def _led_spectra(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Relative R, G, B (3, n_λ) and white (n_λ,) of an RGB-LED engine (peaks jittered ±4 nm)."""
    peaks = np.array([623.0, 525.0, 455.0]) + rng.uniform(-4, 4, 3)
    red = _gaussian(peaks[0], 18)
    green = _gaussian(peaks[1], 34) + 0.08 * _gaussian(peaks[1] + 45, 60)  # phosphor-like tail
    blue = _gaussian(peaks[2], 22)
    primaries = np.stack([red, green, blue])
    # white slot: all three LEDs together at lower current (green-heavy)
    return primaries, np.array([0.5, 0.8, 0.3]) @ primaries


def _assemble(
    name,
    primaries,
    white,
    *,
    rng,
    spread,
    gamma,
    toe,
    crosstalk,
    leak_gamma,
    shift_nm,
    white_ratio,
    white_xy,
    contrast,
    luminance,
) -> ProjectorModel:
    """Balance, scale and jitter relative spectra into a :class:`ProjectorModel`.

    The channel gains make R+G+B at full drive hit ``white_xy``; the white
    segment adds ``white_ratio`` of that luminance; the full white drive gives
    ``luminance`` cd/m² on the reference surface; black is white/``contrast``.
    With ``rng``, parameters get production spread scaled by ``spread``.
    """

    def jitter(value, rel):
        value = np.asarray(value, dtype=np.float64)
        if rng is None:
            return value
        return value * (1 + spread * rel * rng.uniform(-1, 1, value.shape))

    XYZ_p = spectral_to_XYZ(primaries)  # (3, 3): rows are primaries
    x, y = white_xy
    gains = np.linalg.solve(XYZ_p.T, np.array([x / y, 1.0, (1 - x - y) / y]))
    if np.any(gains <= 0):
        raise ColorstationError(
            f"white point {white_xy} is outside the primaries' gamut",
            key="white_xy",
            expected="a white point the primaries can mix",
        )
    primaries = primaries * jitter(gains, 0.03)[:, None]
    Y_rgb = spectral_to_XYZ(primaries.sum(axis=0))[1]
    white = white * (white_ratio * Y_rgb / spectral_to_XYZ(white)[1])
    full = primaries.sum(axis=0) + white
    black = full / jitter(contrast, 0.2)
    gamma = np.asarray(gamma, dtype=np.float64)
    if rng is not None:
        gamma = gamma + spread * rng.uniform(-0.08, 0.08, 3)
    shape = dict(
        gamma=gamma,
        toe=np.asarray(toe),
        crosstalk=jitter(crosstalk, 0.2),
        leak_gamma=float(leak_gamma),
        shift_nm=np.asarray(shift_nm, dtype=np.float64),
    )
    unscaled = ProjectorModel(name, primaries, white, black, **shape)
    # L_c is linear in the spectra: one scale sets the full-white luminance.
    scale = luminance / reference_luminance(spectral_to_XYZ(unscaled.lens_radiance(np.ones((1, 3))))[0, 1])
    return ProjectorModel(name, primaries * scale, white * scale, black * scale, **shape)
