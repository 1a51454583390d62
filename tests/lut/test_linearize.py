import numpy as np
import pytest

from colorstation.lut.linearize import ToneCurve, ToneCurves, isotonic


def test_isotonic_pools_violators_and_keeps_monotone_data():
    assert np.allclose(isotonic(np.array([0.0, 0.2, 0.1, 0.5])), [0.0, 0.15, 0.15, 0.5])
    data = np.array([0.0, 0.1, 0.3, 0.9])
    assert np.allclose(isotonic(data), data)


def test_tone_curve_follows_a_gamma_far_better_than_straight_segments():
    nodes = np.linspace(0, 1, 12)
    curve = ToneCurve.from_ramp(nodes, 0.02 + nodes**2.2)
    d = np.linspace(0, 1, 1001)
    err_pchip = np.abs(curve.to_linear(d) - (d**2.2) / 1.0).max()
    err_linear = np.abs(np.interp(d, nodes, nodes**2.2) - d**2.2).max()
    assert err_pchip < err_linear / 3


def test_tone_curve_round_trip_and_nan():
    nodes = np.array([0, 0.02, 0.05, 0.1, 0.2, 0.4, 0.7, 1.0])
    curve = ToneCurve.from_ramp(nodes, nodes**2.4)
    d = np.linspace(0.05, 1, 200)
    assert np.allclose(curve.to_drive(curve.to_linear(d)), d, atol=2e-4)
    assert np.isnan(curve.to_drive(np.array([np.nan]))[0])


def test_noisy_dip_and_dead_channel_stay_strictly_increasing():
    nodes = np.linspace(0, 1, 6)
    curve = ToneCurve.from_ramp(nodes, np.array([0.0, 0.01, 0.009, 0.3, 0.6, 1.0]))
    assert np.all(np.diff(curve.u_nodes) > 0)
    flat = ToneCurve.from_ramp(nodes, np.zeros(6))
    assert np.allclose(flat.u_nodes, nodes)


@pytest.mark.parametrize("linearize", [True, False])
def test_tone_curves_from_lut_grid(linearize):
    nodes = (np.linspace(0, 1, 5),) * 3
    r, g, b = np.meshgrid(*nodes, indexing="ij")
    Y = 0.1 + 3 * r**2.2 + 5 * g**2.0 + b**2.5
    curves = ToneCurves.from_lut_Y(nodes, Y, linearize)
    d = np.array([[0.3, 0.6, 0.9]])
    u = curves.to_linear(d)
    expected = np.array([[0.3**2.2, 0.6**2.0, 0.9**2.5]]) if linearize else d
    assert np.allclose(u, expected, atol=0.01)
    assert np.allclose(curves.to_drive(u), d, atol=1e-3)
