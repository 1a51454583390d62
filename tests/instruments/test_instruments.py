"""Real drivers against the pty simulators: exact bytes written, exact numbers read, faults."""

import time

import numpy as np
import pytest

from colorstation.errors import InstrumentError
from colorstation.instruments import (
    InstrumentDisconnected,
    InstrumentProtocolError,
    InstrumentReportedError,
    InstrumentTimeout,
    open_instrument,
)
from colorstation.instruments.serial_link import PortSettings, SerialTransport
from colorstation.instruments.sim.pty import Faults, PtySimulator, make_simulator

FAST_PR = {"char_gap_s": 0.001, "settle_s": 0.01, "stall_s": 0.3}

EXPECTED_BYTES = {
    "pr670": b"PHOTO" + b"M5\rD2\r" * 2 + b"Q",
    "pr655": b"PHOTO" + b"M5\rD2\r" * 2 + b"Q",
    "cs2000": b"RMTS,1\r\nIDDR\r\nMSWE,0\r\n"
    + b"MEAS,1\r\nMEDR,2,0,00\r\nMEDR,0,0,1\r\nMEDR,1,0,1\r\nMEDR,1,0,2\r\nMEDR,1,0,3\r\nMEDR,1,0,4\r\n" * 2
    + b"RMTS,0\r\n",
    "specbos": b"*idn?\r*conf:default\r*para:calibn 0\r*para:expo 1\r*conf:maxtin 3000\r*conf:func 6\r"
    b"*conf:form 4\r*contr:mhead?\r*para:wavbeg?\r*para:wavend?\r*conf:wran 380 830 1\r*conf:aver 1\r"
    + b"*init\r*fetch:sprad\r*fetch:XYZ\r"
    * 2,
}
NATIVE = {
    "pr670": (380, 780, 201),
    "pr655": (380, 780, 101),
    "cs2000": (380, 780, 401),
    "specbos": (380, 830, 451),
    "spotread": (380, 780, 41),
}


def _options(model, sim):
    if model == "spotread":
        return {"executable": sim.executable}
    return dict(FAST_PR) if model.startswith("pr") else {}


def _random_spectrum(seed):
    rng = np.random.default_rng(seed)
    w = np.arange(380.0, 781.0, 5.0)
    return w, rng.uniform(1e-5, 5e-3, w.size)


def _wait_received(sim, expected, timeout=2.0):
    end = time.monotonic() + timeout
    while bytes(sim.received) != expected and time.monotonic() < end:
        time.sleep(0.01)
    return bytes(sim.received)


@pytest.mark.parametrize("model", ["pr670", "pr655", "cs2000", "specbos", "spotread"])
def test_reading_round_trips_exactly_and_bytes_are_exact(model):
    fmt = {} if model == "spotread" else {"value_format": "{!r}"}
    with make_simulator(model, _random_spectrum(1), **fmt) as sim:
        instrument = open_instrument(model, sim.port, **_options(model, sim))
        with instrument:
            first = instrument.measure()
            served_first = sim.served.copy()
            sim.set_spectrum(*_random_spectrum(2))
            second = instrument.measure()
        start, end, n = NATIVE[model]
        for reading, served in ((first, served_first), (second, sim.served)):
            assert reading.model == model and reading.status == "ok"
            assert reading.wavelength_nm.size == n
            assert reading.wavelength_nm[0] == start and reading.wavelength_nm[-1] == end
            assert np.array_equal(reading.radiance, served)  # to the last digit
            assert reading.XYZ_source == "instrument" and reading.XYZ[1] > 0
        assert not np.array_equal(first.radiance, second.radiance)
        assert np.array_equal(second.XYZ, sim.served_XYZ)
        if model == "spotread":
            assert sim.runs() == [["-N", "-O", "-s", "-x", "-e", "-c", "1"]] * 2
        else:
            assert _wait_received(sim, EXPECTED_BYTES[model]) == EXPECTED_BYTES[model]


def test_cs2000_reports_integration_time_and_identity():
    with make_simulator("cs2000", integration_us=250000) as sim:
        with open_instrument("cs2000", sim.port) as instrument:
            reading = instrument.measure()
    assert reading.integration_time_s == 0.25
    assert reading.identity == "CS-2000 10001234"


def test_pr_writes_one_byte_at_a_time_with_the_gap():
    transport = SerialTransport("loop://", PortSettings(char_gap_s=0.02))
    writes = []
    real_write = transport._port.write
    transport._port.write = lambda data: (writes.append((time.monotonic(), bytes(data))), real_write(data))[1]
    transport.write(b"M5\r")
    assert [data for _, data in writes] == [b"M", b"5", b"\r"]
    assert all(b - a >= 0.018 for (a, _), (b, _) in zip(writes, writes[1:]))
    assert transport.read_until(b"\r", 1.0) == b"M5\r"
    transport.close()


def test_pr_reenters_remote_mode_when_photo_gets_no_answer():
    with make_simulator("pr670", start_remote=True) as sim:
        with open_instrument("pr670", sim.port, timeout_s=0.5, **FAST_PR) as instrument:
            assert instrument.measure().status == "ok"
        expected = b"PHOTO" + b"\rQ" + b"PHOTO" + b"M5\rD2\r" + b"Q"
        assert _wait_received(sim, expected) == expected


@pytest.mark.parametrize("model, code, size", [("pr655", 10, 101), ("pr655", -1, 101), ("pr670", -8, 201)])
def test_pr_too_dark_gives_zero_reading_on_the_native_grid(model, code, size):
    with make_simulator(model, faults=Faults("error"), error_code=code) as sim:
        with open_instrument(model, sim.port, **FAST_PR) as instrument:
            reading = instrument.measure()
        assert _wait_received(sim, b"PHOTOM5\rQ") == b"PHOTOM5\rQ"  # no retry, no D2
    assert reading.status == f"too dark (PR code {code})"
    assert reading.wavelength_nm.size == size and not reading.radiance.any() and not reading.XYZ.any()


@pytest.mark.parametrize("model, code", [("pr655", -8), ("pr670", -1), ("pr670", -10)])
def test_pr_sync_failure_codes_per_model_are_measured_again_with_sync_off(model, code):
    with make_simulator(model, faults=Faults("error", times=1), error_code=code) as sim:
        with open_instrument(model, sim.port, **FAST_PR) as instrument:
            reading = instrument.measure()
        expected = b"PHOTOM5\rSS0\rM5\rD2\rQ"
        assert _wait_received(sim, expected) == expected
    assert reading.status == "ok" and any(f"sync failure (code {code})" in w for w in reading.warnings)


@pytest.mark.parametrize("model, code", [("pr670", 10), ("pr670", 18), ("pr655", -10), ("pr655", 7)])
def test_pr_codes_the_model_does_not_document_are_errors(model, code):
    with make_simulator(model, faults=Faults("error"), error_code=code) as sim:
        with open_instrument(model, sim.port, **FAST_PR) as instrument:
            with pytest.raises(InstrumentReportedError) as info:
                instrument.measure()
    assert info.value.code == str(code) and f"for the {instrument.label}" in str(info.value)


def test_pr_lf_terminator_as_psychopy_sends_it():
    with make_simulator("pr670") as sim:
        with open_instrument("pr670", sim.port, eol="lf", **FAST_PR) as instrument:
            assert instrument.measure().XYZ_source == "instrument"
        assert _wait_received(sim, b"PHOTOM5\nD2\nQ") == b"PHOTOM5\nD2\nQ"
    with pytest.raises(InstrumentError, match="terminator"):
        open_instrument("pr670", "/dev/null", eol="crlf")


def test_pr_four_digit_units_field_keeps_the_instrument_xyz():
    with make_simulator("pr655", units="0000") as sim:
        with open_instrument("pr655", sim.port, **FAST_PR) as instrument:
            reading = instrument.measure()
    assert reading.XYZ_source == "instrument" and not reading.warnings
    assert np.array_equal(reading.XYZ, sim.served_XYZ)


def test_pr_sync_failure_measures_again_with_sync_off():
    with make_simulator("pr670", faults=Faults("error", times=1), error_code=-1) as sim:
        with open_instrument("pr670", sim.port, **FAST_PR) as instrument:
            reading = instrument.measure()
        expected = b"PHOTOM5\rSS0\rM5\rD2\rQ"
        assert _wait_received(sim, expected) == expected
    assert reading.status == "ok" and any("sync" in w for w in reading.warnings)


def test_pr_flagged_status_keeps_the_data():
    with make_simulator("pr655", status=18) as sim:
        with open_instrument("pr655", sim.port, **FAST_PR) as instrument:
            reading = instrument.measure()
    assert reading.status == "low light (PR code 18)"
    assert np.array_equal(reading.radiance, sim.served)


def test_pr_unknown_error_code_is_raised_with_the_code():
    with make_simulator("pr670", faults=Faults("error"), error_code=-5) as sim:
        with open_instrument("pr670", sim.port, **FAST_PR) as instrument:
            with pytest.raises(InstrumentReportedError) as info:
                instrument.measure()
    assert info.value.code == "-5"


FAULT_ERRORS = {
    "timeout": InstrumentTimeout,
    "garbage": (InstrumentProtocolError, InstrumentTimeout),
    "short": (InstrumentProtocolError, InstrumentTimeout),
    "error": InstrumentReportedError,
    "disconnect": InstrumentDisconnected,
    "mute": InstrumentTimeout,
}


# PR's error code (-8) is a usable 'too dark' reading, tested above, so pr670 has no "error" case.
FAULT_CASES = [
    (model, fault)
    for model in ("pr670", "cs2000", "specbos", "spotread")
    for fault in ("timeout", "garbage", "short", "error", "disconnect", "mute")
    if (model, fault) != ("pr670", "error")
]


@pytest.mark.parametrize("model, fault", FAULT_CASES)
def test_faults_raise_clear_errors_quickly(model, fault):
    if model == "spotread" and fault == "disconnect":
        expected = InstrumentReportedError  # spotread reports the lost instrument as a failed read
    else:
        expected = FAULT_ERRORS[fault]
    with make_simulator(model, faults=Faults(fault)) as sim:
        start = time.monotonic()
        with pytest.raises(expected) as info:
            with open_instrument(model, sim.port, timeout_s=0.5, **_options(model, sim)) as instrument:
                instrument.measure()
        assert time.monotonic() - start < 5.0
    assert str(info.value)


def test_fault_after_n_readings_then_recovery():
    with make_simulator("cs2000", faults=Faults("timeout", after=1, times=1)) as sim:
        with open_instrument("cs2000", sim.port, timeout_s=0.5) as instrument:
            instrument.measure()
            with pytest.raises(InstrumentTimeout):
                instrument.measure()
            assert instrument.measure().status == "ok"


def test_specbos_error_code_is_looked_up():
    with make_simulator("specbos", faults=Faults("error"), error_code=121) as sim:
        with open_instrument("specbos", sim.port) as instrument:
            with pytest.raises(InstrumentReportedError, match="underexposed") as info:
                instrument.measure()
    assert info.value.code == "121"


def test_unknown_model_and_missing_port_and_bad_spotread_port():
    with pytest.raises(InstrumentError, match="unknown instrument model"):
        open_instrument("pr999", "/dev/null")
    with pytest.raises(InstrumentDisconnected, match="cannot open"):
        open_instrument("cs2000", "/dev/does-not-exist").connect()
    with pytest.raises(InstrumentError, match="port number"):
        open_instrument("spotread", "/dev/ttyUSB0")
    with pytest.raises(InstrumentError, match="not found"):
        open_instrument("spotread", "1", executable="/nonexistent/spotread").connect()


def test_measure_before_connect_is_an_error():
    with pytest.raises(InstrumentError, match="not connected"):
        open_instrument("pr670", "/dev/null").measure()


class MinimalPR670(PtySimulator):
    """Another reading of the PR protocol: 4-digit status, a 5 nm grid, no D2 (silent)."""

    model, grid_nm, default_format = "pr670", (380.0, 780.0, 5.0), "{:.4e}"

    def __init__(self, *args, **kw):
        super().__init__(*args, **kw)
        self.remote, self.buf = False, b""

    def feed(self, byte):
        self.buf += byte
        if not self.remote:
            if self.buf.endswith(b"PHOTO"):
                self.remote, self.buf = True, b""
                self.send(b"REMOTE\r\n")
        elif byte == b"\r":
            if self.buf.strip() == b"M5":
                _, _, text = self.native_spectrum()
                self.send(
                    b"0000,0,5.5e+02,1.0e-01,2.0e+01\r\n"
                    + b"".join(f"{380 + 5 * i},{t}\r\n".encode() for i, t in enumerate(text))
                )
            self.buf = b""


class MinimalSpecbos(PtySimulator):
    """A specbos that knows only *init, *fetch:sprad and *stat:err? (NAK for the rest)."""

    model, grid_nm = "specbos", (380.0, 780.0, 5.0)

    def __init__(self, *args, **kw):
        super().__init__(*args, **kw)
        self.buf = b""

    def feed(self, byte):
        if byte != b"\r":
            self.buf += byte
            return
        command, self.buf = self.buf.strip().lower(), b""
        if command == b"*init":
            self.send(b"\x06\x07")
        elif command == b"*fetch:sprad":
            _, _, text = self.native_spectrum()
            self.send(b"head\rer\r" + b"".join(t.encode() + b"\r" for t in text) + b"\r")
        elif command == b"*stat:err?":
            self.send(b"Error Code: 4\r")
        else:
            self.send(b"\x15")


@pytest.mark.parametrize("cls, options", [(MinimalPR670, FAST_PR), (MinimalSpecbos, {})])
def test_tolerates_other_readings_of_the_unconfirmed_protocol(cls, options):
    with cls(_random_spectrum(4)) as sim:
        with open_instrument(cls.model, sim.port, timeout_s=2.0, **options) as instrument:
            instrument.measure()
            start = time.monotonic()
            reading = instrument.measure()
            if cls is MinimalPR670:
                assert time.monotonic() - start < 1.8  # the unanswered D2 (a 2 s wait) is not asked again
    assert np.array_equal(reading.radiance, sim.served)
    assert reading.wavelength_nm.tolist() == list(range(380, 781, 5))
    assert reading.XYZ_source == "spectrum" and reading.warnings
