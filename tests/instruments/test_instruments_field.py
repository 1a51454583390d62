"""Protocol details from the manufacturers' documents, and hostile devices that must not hang a read."""

import threading
import time

import numpy as np
import pytest

import colorstation.instruments.pr6xx
import colorstation.instruments.specbos
from colorstation.cli import build_parser, main
from colorstation.instruments import InstrumentReportedError, open_instrument
from colorstation.instruments.cs2000 import COMMAND_TIMEOUT_S
from colorstation.instruments.sim.protocols import SimCS2000
from colorstation.instruments.sim.pty import PtySimulator, make_simulator

# imported before the timed reads, so that a read's time is the read's
PRELOADED = (colorstation.instruments.pr6xx, colorstation.instruments.specbos, build_parser())
FAST_PR = {"char_gap_s": 0.001, "settle_s": 0.01, "stall_s": 0.3}


def _wait_received(sim, expected, timeout=2.0):
    end = time.monotonic() + timeout
    while bytes(sim.received) != expected and time.monotonic() < end:
        time.sleep(0.01)
    return bytes(sim.received)


@pytest.mark.parametrize("where", ["spectrum", "xyz", "zero"])
def test_cs2000_calculation_error_is_refused_not_measured(where):
    with make_simulator("cs2000", calculation_error=where) as sim:
        with open_instrument("cs2000", sim.port) as instrument:
            with pytest.raises(InstrumentReportedError) as info:
                instrument.measure()
    assert info.value.code == "calculation error" and "-9.9999E+09" in str(info.value)
    assert ("firmware 1.01" in str(info.value)) == (where == "zero")


def test_cs2000_flow_control_key_off_and_a_first_reply_timeout_beyond_10_s():
    assert COMMAND_TIMEOUT_S > 10.0  # the document: at least 10 s
    with make_simulator("cs2000") as sim:
        instrument = open_instrument("cs2000", sim.port)
        assert instrument.settings.rtscts is True
        with instrument:
            reading = instrument.measure()
        expected = b"RMTS,1\r\nIDDR\r\nMSWE,0\r\nMEAS,1\r\nMEDR,2,0,00\r\n"
        assert bytes(sim.received).startswith(expected)
    assert reading.XYZ_source == "instrument" and not reading.warnings


class KeyAlwaysOnCS2000(SimCS2000):
    """Older firmware that refuses MSWE: the key stays on, so reading the spectrum clears the data."""

    def handle(self, command):
        if command.startswith("MSWE"):
            self.reply("ER00")
        else:
            super().handle(command)


def test_cs2000_with_the_key_left_enabled_still_gets_the_instrument_xyz():
    with KeyAlwaysOnCS2000() as sim:
        with open_instrument("cs2000", sim.port) as instrument:
            reading = instrument.measure()
    assert reading.XYZ_source == "instrument" and np.array_equal(reading.XYZ, sim.served_XYZ)
    assert any("MEASURE key stays enabled" in w for w in reading.warnings)


@pytest.mark.parametrize(
    "identity, maxtin, label", [("JETI_SB1211 V3.2", 3000, "specbos 1211"), ("SB05 2.10", 8000, "specbos 1201")]
)
def test_specbos_model_limits_and_the_830_nm_cap(identity, maxtin, label):
    with make_simulator("specbos", identity=identity) as sim:
        with open_instrument("specbos", sim.port) as instrument:
            reading = instrument.measure()
            assert instrument.label == label
        received = bytes(sim.received)
    assert f"*conf:maxtin {maxtin}\r".encode() in received and b"*conf:wran 380 830 1\r" in received
    assert reading.wavelength_nm[-1] == 830 and reading.wavelength_nm.size == 451


class Hostile(PtySimulator):
    """Answers every first byte with an endless stream: babble, CR LF, a trickle, or (PR) an endless spectrum."""

    model = "hostile"

    def __init__(self, behaviour, **kw):
        super().__init__(**kw)
        self.behaviour, self.streaming, self.buf = behaviour, False, b""

    def feed(self, byte):
        self.buf += byte
        if self.behaviour == "spectrum":  # a well-behaved PHOTO, then an M5 that never ends
            if self.buf.endswith(b"PHOTO"):
                self.send(b"REMOTE\r\n")
                self.buf = b""
                return
            if not self.buf.endswith(b"M5\r"):
                return
        if not self.streaming:
            self.streaming = True
            threading.Thread(target=self.stream, daemon=True).start()

    def stream(self):
        chunk = {
            "babble": b"\x8fZZ!q" * 200,
            "crlf": b"\r\n" * 500,
            "trickle": b"0",
            "spectrum": b"".join(b"%d,1.0e-03\r\n" % w for w in range(380, 700)),  # never reaching 780 nm
        }[self.behaviour]
        if self.behaviour == "spectrum":
            self.send(b"00000,0,5.5e+02,1.0e-01,2.0e+01\r\n")
        while not self._stop.is_set() and self._master >= 0:
            self.send(chunk)
            time.sleep(0.05 if self.behaviour == "trickle" else 0.001)


HOSTILE_CASES = [
    (model, behaviour) for model in ("pr670", "cs2000", "specbos") for behaviour in ("babble", "crlf", "trickle")
] + [("pr670", "spectrum"), ("pr655", "spectrum")]


@pytest.mark.parametrize("model, behaviour", HOSTILE_CASES)
def test_instrument_read_with_timeout_ends_on_time_whatever_the_device_sends(model, behaviour, capsys):
    with Hostile(behaviour) as sim:
        start = time.monotonic()
        argv = ["instrument", "read", "--model", model, "--port", sim.port, "--timeout", "1"]
        assert main(argv) == 2
        elapsed = time.monotonic() - start
    err = capsys.readouterr().err
    assert elapsed < 4.0, (elapsed, err)  # 1 s to connect or to read, + 1 s of grace each
    assert "error" in err and "Traceback" not in err
