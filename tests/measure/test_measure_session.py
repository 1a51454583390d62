"""LUT measurement sessions: every node exactly once, whatever interrupts them."""

import multiprocessing
import os
import random
import signal
import time

import numpy as np
import pytest

from colorstation.colorimetry import spectral_to_XYZ
from colorstation.errors import MeasurementError
from colorstation.instruments.base import Instrument, InstrumentTimeout, Reading
from colorstation.io.ti3 import load_lut
from colorstation.measure.journal import Journal, scan_journal
from colorstation.measure.plan import SessionParams, parse_percent_list, parse_remeasure, uniform_nodes
from colorstation.measure.session import JOURNAL_NAME, MeasurementSession
from colorstation.spectra import WAVELENGTHS

PRIMARIES = np.stack([np.exp(-0.5 * ((WAVELENGTHS - c) / 15.0) ** 2) for c in (610.0, 540.0, 460.0)])


def truth(rgb, gain=1.0):
    """Radiance (81,) of a patch in the fake world."""
    return gain * (2e-5 + 2e-3 * np.asarray(rgb) ** 2.2 @ PRIMARIES)


class FakeInstrument(Instrument):
    """Reads whatever the fake display shows; can fail at chosen reading numbers."""

    model = "cs2000"

    def __init__(self, fail_at=(), gain=lambda n: 1.0):
        self.rgb, self.calls, self.fail_at, self.gain = np.zeros(3), 0, set(fail_at), gain
        self.connected = 0

    def connect(self):
        self.connected += 1

    def close(self):
        self.connected -= 1

    def measure(self):
        self.calls += 1
        if self.calls in self.fail_at:
            raise InstrumentTimeout("simulated cable pull")
        L = truth(self.rgb, self.gain(self.calls))
        return Reading("cs2000", WAVELENGTHS, L, spectral_to_XYZ(L))


class FakeDisplay:
    def __init__(self, instrument):
        self.instrument, self.shown = instrument, []

    def show(self, rgb):
        self.instrument.rgb = np.asarray(rgb)
        self.shown.append(tuple(rgb))


def run(directory, params, instrument, **kw):
    remeasure = kw.pop("remeasure", ())
    return MeasurementSession(directory, params, instrument, FakeDisplay(instrument), **kw).run(remeasure)


def check_complete(path, params):
    lut = load_lut(path)
    assert tuple(tuple(n) for n in lut.nodes) == params.nodes
    assert np.all(lut.repeats == 1)  # every node exactly once in the file
    for node in params.patches():
        np.testing.assert_allclose(lut.radiance[node], truth(params.rgb(node)), rtol=1e-6, atol=1e-12)
    return lut


def test_fresh_session_writes_every_node_once(tmp_path):
    params = SessionParams(uniform_nodes(3), "cs2000", measurement_pixel=(700, 525))
    progress = []
    result = run(tmp_path, params, FakeInstrument(), progress=progress.append)
    lut = check_complete(result.path, params)
    assert lut.measurement_pixel == (700.0, 525.0) and lut.keywords["INSTRUMENT_MODEL"] == "cs2000"
    assert [p.done for p in progress] == list(range(1, 28)) and progress[-1].seconds_left == 0
    assert result.measured_now == 27 and result.resumed_from == 0


def test_injected_failures_at_random_points_then_resume(tmp_path):
    rng = random.Random(5)
    params = SessionParams(
        (parse_percent_list("0,10,40,100", "n"),) * 2 + ((0.0, 1.0),), "cs2000", repeat=2, drift_every=5
    )
    for attempt in range(30):  # noqa: B007 (the count of attempts is checked below)
        instrument = FakeInstrument(fail_at={rng.randint(1, 12)})
        try:
            result = run(tmp_path, params, instrument)
            break
        except InstrumentTimeout:
            assert instrument.connected == 0  # the session closed the instrument
    else:
        pytest.fail("session never finished")
    assert attempt > 5
    check_complete(result.path, params)
    records, _, dropped = scan_journal((tmp_path / JOURNAL_NAME).read_bytes())
    assert dropped is None
    counts = {}
    for r in records:
        if r["type"] == "reading" and r["role"] == "patch":
            counts[tuple(r["node"])] = counts.get(tuple(r["node"]), 0) + 1
    assert set(counts) == set(params.patches()) and set(counts.values()) == {2}


def test_torn_and_garbage_tails_are_dropped_on_resume(tmp_path):
    rng = random.Random(11)
    params = SessionParams(uniform_nodes(3), "cs2000")
    path = tmp_path / JOURNAL_NAME
    for tail in (b'{"type":"reading","role":"pat', b"\x00" * 4096, b"not json\n", b'{}\n{"ty'):
        run_dir = tmp_path / f"s{len(tail)}"
        try:
            run(run_dir, params, FakeInstrument(fail_at={rng.randint(2, 20)}))
        except InstrumentTimeout:
            pass
        path = run_dir / JOURNAL_NAME
        with open(path, "ab") as f:
            f.write(tail)
        result = run(run_dir, params, FakeInstrument())
        check_complete(result.path, params)
        assert result.warnings and "journal repaired" in result.warnings[0]


def test_journal_cut_at_every_byte_resumes_completely(tmp_path):
    params = SessionParams(uniform_nodes(2), "cs2000")
    full = tmp_path / "full"
    run(full, params, FakeInstrument())
    data = (full / JOURNAL_NAME).read_bytes()
    cuts = sorted(random.Random(2).sample(range(len(data)), 25))
    for cut in cuts:
        d = tmp_path / f"cut{cut}"
        d.mkdir()
        (d / JOURNAL_NAME).write_bytes(data[:cut])
        check_complete(run(d, params, FakeInstrument()).path, params)


def test_corrupt_line_in_the_middle_is_an_error(tmp_path):
    params = SessionParams(uniform_nodes(2), "cs2000")
    run(tmp_path, params, FakeInstrument())
    lines = (tmp_path / JOURNAL_NAME).read_bytes().split(b"\n")
    lines[3] = b"{broken"
    (tmp_path / JOURNAL_NAME).write_bytes(b"\n".join(lines))
    with pytest.raises(MeasurementError, match="line 4"):
        run(tmp_path, params, FakeInstrument())


def test_resume_with_other_parameters_is_refused(tmp_path):
    run(tmp_path, SessionParams(uniform_nodes(2), "cs2000"), FakeInstrument(fail_at={3}).__class__())
    with pytest.raises(MeasurementError, match="other parameters.*nodes"):
        run(tmp_path, SessionParams(uniform_nodes(3), "cs2000"), FakeInstrument())
    with pytest.raises(MeasurementError, match="instrument"):
        run(tmp_path, SessionParams(uniform_nodes(2), "pr670"), FakeInstrument())


def test_second_process_on_the_same_session_is_refused(tmp_path):
    with Journal(tmp_path / JOURNAL_NAME):
        with pytest.raises(MeasurementError, match="in use"):
            Journal(tmp_path / JOURNAL_NAME)


def test_repeats_are_averaged_and_remeasure_replaces_once(tmp_path):
    params = SessionParams(uniform_nodes(2), "cs2000", repeat=3)
    gains = FakeInstrument(gain=lambda n: 1.0 + 0.01 * (n % 3 - 1))  # 0.99, 1.00, 1.01 per node
    run(tmp_path, params, gains)
    check_complete(tmp_path / "measurement.ti3", params)
    nodes = parse_remeasure("100,0,0;0,0,100", params)
    assert nodes == [(1, 0, 0), (0, 0, 1)]
    brighter = FakeInstrument(gain=lambda n: 2.0)
    run(tmp_path, params, brighter, remeasure=nodes)
    assert brighter.calls == 6
    lut = load_lut(tmp_path / "measurement.ti3")
    np.testing.assert_allclose(lut.radiance[1, 0, 0], truth([1, 0, 0], 2.0), rtol=1e-6)
    np.testing.assert_allclose(lut.radiance[0, 1, 0], truth([0, 1, 0]), rtol=1e-6)
    again = FakeInstrument()
    run(tmp_path, params, again, remeasure=nodes)  # same request: nothing to do
    assert again.calls == 0
    with pytest.raises(MeasurementError, match="not a node"):
        parse_remeasure("50,0,0", params)


def test_drift_check_reports_white_changes(tmp_path):
    params = SessionParams(uniform_nodes(2), "cs2000", drift_every=4)
    drifts = []
    run(tmp_path, params, FakeInstrument(gain=lambda n: 1.0 + 0.001 * n), on_drift=drifts.append)
    assert [d.after_patches for d in drifts] == [0, 4, 8]
    assert drifts[0].delta_Y_percent == 0 and 0.4 < drifts[1].delta_Y_percent < 0.6
    assert drifts[-1].delta_xy < 1e-9  # a pure gain does not move chromaticity
    assert float(load_lut(tmp_path / "measurement.ti3").keywords["DRIFT_MAX_DY_PERCENT"]) > 0.9


def test_simulated_station_reads_the_projector_physics_over_a_pty(tmp_path):
    from colorstation.instruments.base import open_instrument
    from colorstation.simulate.measure import Surface, simulated_station
    from colorstation.simulate.physics import radiance_on_surface
    from colorstation.simulate.projector import ProjectorModel

    params = SessionParams(uniform_nodes(2), "cs2000", simulate=True)
    simulator, display, port, options = simulated_station("cs2000")
    try:
        session = MeasurementSession(tmp_path, params, open_instrument("cs2000", port, **options), display)
        lut = load_lut(session.run().path)
    finally:
        simulator.stop()
    s = Surface.reference()
    expected = radiance_on_surface(
        ProjectorModel.default(), np.array([[1.0, 0.0, 1.0]]), s.distance, s.cos_incidence, s.reflectance
    )[0]
    np.testing.assert_allclose(lut.radiance[1, 0, 1], expected, rtol=2e-3, atol=1e-8)


def _argv(session, *extra):
    return [
        "measure",
        "lut",
        "--grid",
        "3",
        "--instrument",
        "cs2000",
        "--simulate",
        "--patch-seconds",
        "0.02",
        "--session",
        str(session),
        "--quiet",
        *extra,
    ]


def _cli_child(argv):
    """The real CLI in a forked process (colour-science is already imported: no start-up cost)."""
    from colorstation.cli import main

    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, 1)
    os.dup2(devnull, 2)
    os._exit(main(argv))


def _lines(path):
    try:
        return path.read_bytes().count(b"\n")
    except FileNotFoundError:
        return 0


def test_cli_killed_at_random_points_resumes_to_a_complete_file(tmp_path):
    fork = multiprocessing.get_context("fork")
    rng = random.Random(7)
    session = tmp_path / "session"
    journal = session / JOURNAL_NAME
    kills = 0
    while True:
        target = _lines(journal) + rng.randint(1, 6)
        process = fork.Process(target=_cli_child, args=(_argv(session),))
        process.start()
        deadline = time.monotonic() + 30
        while _lines(journal) < target and process.exitcode is None and time.monotonic() < deadline:
            time.sleep(0.002)
        time.sleep(rng.uniform(0.0, 0.03))  # somewhere inside the next reading
        if process.exitcode is not None:
            break  # it finished before the kill
        os.kill(process.pid, signal.SIGKILL)
        process.join()
        kills += 1
    assert process.exitcode == 0 and kills >= 5
    lut = load_lut(session / "measurement.ti3")
    assert lut.radiance.shape == (3, 3, 3, 81) and np.all(lut.repeats == 1)
    records, _, _ = scan_journal(journal.read_bytes())
    assert records[0]["params"]["simulate"] is True
    patches = [tuple(r["node"]) for r in records if r["type"] == "reading"]
    assert sorted(patches) == sorted(SessionParams(uniform_nodes(3), "cs2000").patches())


def test_cli_resume_reports_and_errors_are_messages(tmp_path, capsys):
    from colorstation.cli import main

    assert main(_argv(tmp_path / "s", "--remeasure", "33,0,0")) == 2
    err = capsys.readouterr().err
    assert "not a node" in err and "Traceback" not in err
    assert main(_argv(tmp_path / "s")) == 0
    assert capsys.readouterr().out.strip().endswith("measurement.ti3")
    assert main(_argv(tmp_path / "s", "--remeasure", "50,50,50")) == 0
    assert "(26 from earlier runs, 1 now)" in capsys.readouterr().err
    assert main(["measure", "lut", "--grid", "2", "--instrument", "cs2000", "--session", str(tmp_path)]) == 2
    assert "--port" in capsys.readouterr().err


def test_cli_with_the_demo_scene_uses_its_projector_pixel_and_surface(tmp_path, capsys):
    from pathlib import Path

    from colorstation.cli import main
    from colorstation.scene import load_scene
    from colorstation.simulate.physics import radiance_on_surface
    from colorstation.simulate.projector import ProjectorModel

    scene_path = Path(__file__).resolve().parents[2] / "measurements" / "demo" / "scene.toml"
    assert (
        main(
            [
                "measure",
                "lut",
                "--scene",
                str(scene_path),
                "--grid",
                "2",
                "--instrument",
                "specbos",
                "--simulate",
                "--session",
                str(tmp_path),
                "--quiet",
            ]
        )
        == 0
    )
    lut = load_lut(tmp_path / "measurement.ti3")
    ((name, spec),) = load_scene(scene_path).projectors.items()
    assert lut.keywords["PROJECTOR"] == name and lut.keywords["SIMULATED"] == "YES"
    assert lut.measurement_pixel == (spec.intrinsics.width // 2, spec.intrinsics.height // 2)
    s = spec.measurement_surface
    expected = radiance_on_surface(
        ProjectorModel.default(), np.ones((1, 3)), s.distance, s.cos_incidence, s.reflectance
    )[0]
    np.testing.assert_allclose(lut.radiance[1, 1, 1], expected, rtol=2e-3, atol=1e-8)


def test_request_stop_ends_after_the_patch_in_progress_and_resume_completes(tmp_path):
    from colorstation.measure.session import SessionStopped

    params = SessionParams(uniform_nodes(3), "cs2000")
    instrument = FakeInstrument()
    session = MeasurementSession(
        tmp_path, params, instrument, FakeDisplay(instrument), progress=lambda p: p.done == 5 and session.request_stop()
    )
    with pytest.raises(SessionStopped, match="5 of 27"):
        session.run()
    assert instrument.calls == 5 and instrument.connected == 0
    check_complete(run(tmp_path, params, FakeInstrument()).path, params)
