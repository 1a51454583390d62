"""``measure lut`` without ``--instrument``: a simulated PR-655 with --simulate, a clear error without."""

from colorstation.io.ti3 import load_lut
from colorstation.measure.journal import scan_journal
from colorstation.measure.session import JOURNAL_NAME


def test_simulate_without_instrument_measures_with_a_simulated_pr655(tmp_path, capsys):
    from colorstation.cli import main

    argv = ["measure", "lut", "--grid", "2", "--simulate", "--session", str(tmp_path), "--quiet"]
    assert main(argv) == 0, capsys.readouterr().err
    assert load_lut(tmp_path / "measurement.ti3").radiance.shape == (2, 2, 2, 81)
    records, _, _ = scan_journal((tmp_path / JOURNAL_NAME).read_bytes())
    assert records[0]["params"]["instrument"] == "pr655"


def test_no_instrument_and_no_simulate_names_the_missing_option(tmp_path, capsys):
    from colorstation.cli import main

    assert main(["measure", "lut", "--grid", "2", "--port", "/dev/null", "--session", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "--instrument" in err and "--simulate" in err and "Traceback" not in err
