"""Per-channel tone curves and ramp spectra of a projector from its single-channel readings.

A reading with two channels at 0 lies on the ramp of the third. Each ramp
gives the channel's spectrum ``S_c(d, λ)`` at the measured drive values; the
model needs it at any ``d``. It is written as

    S_c(d, λ) = S_0(λ) + t_c(d) · P_c(λ) + h_c(d, λ),

``S_0`` the black reading, ``P_c = S_c(1) − S_0`` the full-drive primary,
``t_c`` a monotone tone curve (a power law with a linear toe fitted by least
squares, plus a monotone correction through the measured points), and
``h_c`` what is not proportional to the primary: spoke crosstalk that
follows the drive differently, primaries whose spectrum drifts with drive.
``h_c`` is zero at both ends and small, so interpolating it between the
ramp's readings costs far less than interpolating ``S_c`` itself.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.interpolate import PchipInterpolator
from scipy.optimize import least_squares

from colorstation.errors import MeasurementError
from colorstation.lut.linearize import isotonic

AXIS_TOL = 1e-9  # drive value counted as 0 (readings are exact on the grid)


def toe_power(d: np.ndarray, gamma: float, toe: float) -> np.ndarray:
    """``t(d) = (((d + a)/(1 + a))^γ − b) / (1 − b)``, ``b = (a/(1 + a))^γ``; t(0)=0, t(1)=1; (n,) -> (n,)."""
    d = np.clip(np.asarray(d, dtype=np.float64), 0.0, 1.0)
    b = (toe / (1 + toe)) ** gamma
    return (((d + toe) / (1 + toe)) ** gamma - b) / (1 - b)


@dataclass(frozen=True)
class ChannelRamp:
    """One channel's ramp: tone curve and spectra at any drive value.

    d_nodes : (m,) measured drive values, 0 … 1
    coef : (m, 3) the ramp's lift ``S_c(d) − S_0`` at each node as a mix of the three primaries
        (least squares); column c is the measured tone curve, the others the crosstalk
    rest : (m, n_λ) what the mix leaves (drift of the spectrum with drive)
    gamma, toe : the toe power law fitted to column c
    """

    d_nodes: np.ndarray
    coef: np.ndarray
    rest: np.ndarray
    gamma: float
    toe: float
    channel: int

    @classmethod
    def fit(cls, d: np.ndarray, lift: np.ndarray, primaries: np.ndarray, channel: int) -> ChannelRamp:
        """Fit from drive values (m,) 0…1, lifts over black (m, n_λ) (repeats averaged) and primaries (3, n_λ)."""
        keys, index = np.unique(np.round(d, 9), return_inverse=True)
        mean = np.zeros((keys.size, lift.shape[1]))
        np.add.at(mean, index, lift)
        mean /= np.bincount(index)[:, None]
        # Unmixing removes the other primaries' spoke crosstalk from the tone curve.
        coef = np.linalg.lstsq(primaries.T, mean.T, rcond=None)[0].T
        coef[0], coef[-1] = 0.0, np.eye(3)[channel]
        rest = mean - coef @ primaries
        u = coef[:, channel]
        gamma, toe = _fit_toe_power(keys, u)
        u = isotonic(u)  # noise must not make the tone curve dip
        coef[:, channel] = (u - u[0]) / (u[-1] - u[0]) if u[-1] > u[0] else keys
        return cls(keys, coef, rest, gamma, toe, channel)

    def tone(self, d: np.ndarray) -> np.ndarray:
        """t_c(d) (n,): the toe power law corrected to pass through every measured point."""
        base = toe_power(d, self.gamma, self.toe)
        if self.d_nodes.size <= 2:
            return base
        u = self.coef[:, self.channel]
        correction = PchipInterpolator(self.d_nodes, u - toe_power(self.d_nodes, self.gamma, self.toe))
        return base + correction(np.clip(d, 0.0, 1.0))

    def spectra_at(self, d: np.ndarray, primaries: np.ndarray) -> np.ndarray:
        """S_c(d, λ) − S_0(λ) for drive values (n,): (n, n_λ)."""
        d = np.clip(np.asarray(d, dtype=np.float64), 0.0, 1.0)
        if self.d_nodes.size <= 2:
            return self.tone(d)[:, None] * primaries[self.channel]
        coef = PchipInterpolator(self.d_nodes, self.coef, axis=0)(d)
        coef[:, self.channel] = self.tone(d)
        return coef @ primaries + PchipInterpolator(self.d_nodes, self.rest, axis=0)(d)


def _fit_toe_power(d: np.ndarray, u: np.ndarray) -> tuple[float, float]:
    """Least-squares (γ, a) of the toe power law through the ramp's interior points, relative errors."""
    inner = (d > 0) & (d < 1) & (u > 0)
    if not np.any(inner):
        return 2.2, 0.0
    weight = 1.0 / np.maximum(u[inner], 1e-3)

    def residual(p):
        return (toe_power(d[inner], p[0], p[1]) - u[inner]) * weight

    fit = least_squares(residual, x0=[2.2, 0.03], bounds=([0.3, 0.0], [5.0, 1.0]))
    return float(fit.x[0]), float(fit.x[1])


@dataclass(frozen=True)
class Ramps:
    """The three channel ramps of one projector.

    black : (n_λ,) the black reading; primaries : (3, n_λ) full-drive lifts over black.
    """

    black: np.ndarray
    primaries: np.ndarray
    channels: tuple[ChannelRamp, ChannelRamp, ChannelRamp]

    @classmethod
    def fit(cls, rgb: np.ndarray, spectra: np.ndarray) -> Ramps:
        """From all readings: drive values (n, 3) 0…1 and spectra (n, n_λ); uses those on the axes."""
        zero = rgb <= AXIS_TOL
        black_rows = zero.all(axis=1)
        full = rgb >= 1 - AXIS_TOL
        axes = []
        for c, name in enumerate("RGB"):
            on_axis = zero[:, [i for i in range(3) if i != c]].all(axis=1)
            if not (np.any(black_rows) and np.any(on_axis & full[:, c])):
                values = ", ".join(f"{100 * v:g}" for v in np.unique(rgb[on_axis, c]))
                raise MeasurementError(
                    f"the {name} ramp has readings at {values or 'no'} %",
                    key=f"RGB_{name}",
                    expected="readings of the channel alone at 0 and 100 % at least",
                )
            axes.append(on_axis)
        black = spectra[black_rows].mean(axis=0)
        primaries = np.stack([spectra[axes[c] & full[:, c]].mean(axis=0) - black for c in range(3)])
        channels = tuple(ChannelRamp.fit(rgb[axes[c], c], spectra[axes[c]] - black, primaries, c) for c in range(3))
        return cls(black, primaries, channels)

    def linear(self, rgb: np.ndarray) -> np.ndarray:
        """Linear light t_c(d_c) of drive values (n, 3): (n, 3)."""
        return np.stack([ch.tone(rgb[:, c]) for c, ch in enumerate(self.channels)], axis=1)

    def additive(self, rgb: np.ndarray) -> np.ndarray:
        """The additive prediction ``S_0 + Σ_c (S_c(d_c) − S_0)``, (n, n_λ)."""
        out = np.broadcast_to(self.black, (len(rgb), self.black.size)).copy()
        for c, ch in enumerate(self.channels):
            out += ch.spectra_at(rgb[:, c], self.primaries)
        return out
