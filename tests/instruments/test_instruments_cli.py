"""``colorstation instrument read|simulate|list``: exact JSON numbers, clear errors, a usable simulator."""

import json
import multiprocessing
import os
import select
import signal
import sys

import numpy as np
import pytest

from colorstation.cli import main
from colorstation.instruments.sim.pty import Faults, make_simulator


@pytest.mark.parametrize("model", ["pr670", "cs2000", "specbos"])
def test_read_json_round_trips_the_served_spectrum(model, capsys):
    with make_simulator(model, value_format="{!r}") as sim:
        rng = np.random.default_rng(3)
        sim.set_spectrum(np.arange(380.0, 781.0, 5.0), rng.uniform(1e-6, 1e-2, 81))
        assert main(["instrument", "read", "--model", model, "--port", sim.port, "--json"]) == 0
        served = sim.served.copy()
    data = json.loads(capsys.readouterr().out)
    assert data["model"] == model and data["status"] == "ok"
    assert data["radiance"] == served.tolist()  # digit for digit
    assert len(data["wavelength_nm"]) == len(data["radiance"]) and len(data["XYZ"]) == 3
    assert data["radiance_units"] == "W/(sr m^2 nm)" and data["XYZ_units"] == "cd/m^2"


def test_read_text_output_lists_the_spectrum(capsys):
    with make_simulator("cs2000") as sim:
        assert main(["instrument", "read", "--model", "cs2000", "--port", sim.port]) == 0
        served = sim.served.copy()
    out = capsys.readouterr().out.splitlines()
    assert out[0] == "model: cs2000" and "status: ok" in out
    start = out.index("wavelength_nm,radiance_W_per_sr_m2_nm")
    assert [float(line.split(",")[1]) for line in out[start + 1 :]] == served.tolist()


@pytest.mark.parametrize(
    "argv, match",
    [
        (["--model", "cs2000", "--port", "/dev/does-not-exist"], "cannot open"),
        (["--model", "spotread", "--port", "COM3"], "port number"),
        (["--model", "spotread", "--port", "1", "--spotread", "/nonexistent/spotread"], "not found"),
    ],
)
def test_read_errors_are_one_line_messages(argv, match, capsys):
    assert main(["instrument", "read", *argv]) == 2
    err = capsys.readouterr().err
    assert match in err and "Traceback" not in err and err.startswith("colorstation instrument: error:")


def test_read_times_out_on_a_silent_instrument(capsys):
    with make_simulator("specbos", faults=Faults("timeout")) as sim:
        assert main(["instrument", "read", "--model", "specbos", "--port", sim.port, "--timeout", "0.5"]) == 2
    assert "BELL" in capsys.readouterr().err


def _simulate_child(write_fd, argv):
    sys.stdout = os.fdopen(write_fd, "w")
    sys.stderr = open(os.devnull, "w")
    os._exit(main(argv))


def test_simulate_prints_a_port_that_read_can_use(capsys):
    read_fd, write_fd = os.pipe()
    child = multiprocessing.get_context("fork").Process(
        target=_simulate_child, args=(write_fd, ["instrument", "simulate", "--model", "pr655"])
    )
    child.start()
    os.close(write_fd)
    try:
        assert select.select([read_fd], [], [], 30)[0], "simulate printed nothing"
        with os.fdopen(read_fd) as pipe:
            port = pipe.readline().strip()
            assert port.startswith("/dev/")
            assert main(["instrument", "read", "--model", "pr655", "--port", port, "--json"]) == 0
    finally:
        os.kill(child.pid, signal.SIGTERM)
        child.join(10)
    assert child.exitcode == 0
    data = json.loads(capsys.readouterr().out)
    assert len(data["radiance"]) == 101 and data["wavelength_nm"][1] - data["wavelength_nm"][0] == 4


def test_list_names_every_model(capsys):
    assert main(["instrument", "list"]) == 0
    out = capsys.readouterr().out
    assert all(m in out for m in ("pr655", "pr670", "cs2000", "specbos", "spotread"))


def test_cli_fault_names_match_the_simulator():
    from colorstation.cli.instrument import FAULTS
    from colorstation.instruments.sim.pty import FAULT_KINDS

    assert FAULTS == FAULT_KINDS
