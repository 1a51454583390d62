"""``measure lut --plan sparse --budget N``: the plan, a journaled session and the file the model reads."""

import numpy as np
import pytest

from colorstation.cli import main
from colorstation.colorimetry import spectral_to_XYZ
from colorstation.errors import MeasurementError
from colorstation.instruments.base import Instrument, InstrumentTimeout, Reading
from colorstation.io.ti3 import load_lut
from colorstation.lut.model.sparse import model_lut
from colorstation.measure.plan import SessionParams
from colorstation.measure.session import MeasurementSession
from colorstation.measure.sparse_plan import plan_grid, sparse_plan
from colorstation.simulate.physics import radiance_on_surface
from colorstation.simulate.projector import ProjectorModel
from colorstation.spectra import WAVELENGTHS

TILE = np.full(WAVELENGTHS.size, 0.95)


class SimulatedInstrument(Instrument):
    """Reads the simulated projector's radiance of the patch shown; can fail at chosen reading numbers."""

    model = "cs2000"

    def __init__(self, fail_at=()):
        self.model_ = ProjectorModel.default()
        self.rgb, self.calls, self.fail_at = np.zeros(3), 0, set(fail_at)

    def connect(self):
        pass

    def close(self):
        pass

    def measure(self):
        self.calls += 1
        if self.calls in self.fail_at:
            raise InstrumentTimeout("simulated cable pull")
        L = radiance_on_surface(self.model_, self.rgb[None], 1.5, 1.0, TILE)[0]
        return Reading("cs2000", WAVELENGTHS, L, spectral_to_XYZ(L))


class Display:
    def __init__(self, instrument):
        self.instrument = instrument

    def show(self, rgb):
        self.instrument.rgb = np.asarray(rgb, dtype=np.float64)


@pytest.mark.parametrize("budget", [33, 60, 100, 150, 300])
def test_plan_fills_the_budget_in_order(budget):
    nodes, extra = sparse_plan(budget)
    n = len(nodes[0])
    assert n == plan_grid(budget) and n**3 + len(extra) == budget
    assert np.allclose(nodes[0], np.linspace(0, 1, n))
    extra = np.array(extra)
    on_ramp = (extra == 0).sum(axis=1) == 2
    assert on_ramp[: 3 * (n - 1)].all() and on_ramp.sum() == 3 * (n - 1)
    assert np.all((extra >= 0) & (extra <= 1))
    assert sparse_plan(budget) == sparse_plan(budget)  # reproducible: resumable


def test_plan_150_is_the_5_cubed_grid_plus_25():
    nodes, extra = sparse_plan(150)
    assert len(nodes[0]) == 5 and len(extra) == 25


def test_too_small_a_budget_is_a_clear_error():
    with pytest.raises(MeasurementError, match="too small") as info:
        sparse_plan(20)
    assert info.value.key == "--budget"


def test_sparse_session_resumes_and_the_model_uses_every_reading(tmp_path):
    nodes, extra = sparse_plan(150)
    params = SessionParams(nodes, "cs2000", extra=extra)
    instrument = SimulatedInstrument(fail_at={140})
    with pytest.raises(InstrumentTimeout):
        MeasurementSession(tmp_path, params, instrument, Display(instrument)).run()
    instrument = SimulatedInstrument()
    result = MeasurementSession(tmp_path, params, instrument, Display(instrument)).run()
    assert result.resumed_from == 139 and result.measured_now == 11
    lut = load_lut(result.path)
    assert lut.shape == (5, 5, 5) and lut.extra_rgb.shape == (25, 3)
    assert np.allclose(np.sort(lut.extra_rgb, axis=0), np.sort(np.array(extra), axis=0), atol=1e-6)
    assert any("25 readings off the 5 × 5 × 5 grid" in w for w in lut.warnings)
    report = model_lut(lut).report
    assert report.readings == 150 and report.leave_out_n == 150 - 13 - 12 - 1
    assert report.residual_max < 1e-3 and report.leave_out_max < 0.6


def test_other_plan_on_resume_is_refused(tmp_path):
    nodes, extra = sparse_plan(40)
    instrument = SimulatedInstrument()
    MeasurementSession(tmp_path, SessionParams(nodes, "cs2000", extra=extra), instrument, Display(instrument)).run()
    other = SessionParams(nodes, "cs2000", extra=sparse_plan(41)[1])
    with pytest.raises(MeasurementError, match="extra"):
        MeasurementSession(tmp_path, other, instrument, Display(instrument)).run()


def test_cli_budget_needs_the_sparse_plan(tmp_path, capsys):
    argv = ["measure", "lut", "--grid", "3", "--budget", "150", "--simulate", "--session", str(tmp_path)]
    assert main(argv) != 0
    assert "--budget" in capsys.readouterr().err
    argv = ["measure", "lut", "--plan", "sparse", "--simulate", "--session", str(tmp_path)]
    assert main(argv) != 0
    assert "--budget" in capsys.readouterr().err


def test_cli_sparse_plan_measures_the_simulator(tmp_path):
    argv = ["measure", "lut", "--plan", "sparse", "--budget", "40", "--instrument", "cs2000", "--simulate"]
    assert main([*argv, "--session", str(tmp_path), "--quiet"]) == 0
    lut = load_lut(tmp_path / "measurement.ti3")
    assert lut.shape == (3, 3, 3) and len(lut.extra_rgb) == 13
