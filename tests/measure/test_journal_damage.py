"""Damaged journal lines name file, line and what was expected; a torn tail and a version 1 journal resume."""

import json

import pytest
from test_measure_session import FakeInstrument, check_complete, run

from colorstation.errors import InstrumentTimeout, JournalWarning, MeasurementError
from colorstation.instruments.base import Reading
from colorstation.measure.journal import Journal, checksum
from colorstation.measure.plan import SessionParams, uniform_nodes
from colorstation.measure.session import JOURNAL_NAME
from colorstation.validation.plan import ValidationError

FORMAT = "colorstation-test-journal"
PARAMS = {"instrument": "cs2000", "repeat": 2}
RESUME = {"same": "the same instrument", "by": "index"}


def _reading(Y: float) -> dict:
    return Reading("cs2000", [380.0, 390.0, 400.0], [Y, Y, Y], [Y, Y, Y], "ok").to_json()


def _journal(tmp_path, *readings, sums=True):
    """A journal file: header, then one reading record per dict of fields (checksummed unless ``sums`` is off)."""
    header = {"type": "header", "format": FORMAT, "version": 1, "created": "2026-01-01T00:00:00", "params": PARAMS}
    records = [header] + [{"type": "reading", "t": "2026-01-01T00:00:01", **fields} for fields in readings]
    lines = []
    for seq, record in enumerate(records, start=1):
        if sums:
            record = {**record, "seq": seq}
            record["sum"] = checksum(record)
        lines.append(json.dumps(record, separators=(",", ":")))
    path = tmp_path / JOURNAL_NAME
    path.write_text("".join(line + "\n" for line in lines))
    return path


def _resume(path, error=MeasurementError):
    with Journal(path, FORMAT, error=error) as journal:
        return journal.resume(FORMAT, 1, PARAMS, "test", **RESUME)


@pytest.mark.parametrize(
    ("damage", "why"),
    [
        ({"reading": _reading(1.0)}, "no field 'index'"),
        ({"index": 1}, "no field 'reading'"),
        ({"index": "1", "reading": _reading(1.0)}, "index '1' is not a whole number"),
        ({"index": 1.5, "reading": _reading(1.0)}, "index 1.5 is not a whole number"),
        ({"index": 1, "reading": "a spectrum"}, "stored reading is incomplete"),
        ({"index": 1, "reading": {**_reading(1.0), "radiance": [1.0]}}, "1 values"),
    ],
)
def test_a_malformed_reading_names_file_line_and_what_to_do(tmp_path, damage, why):
    path = _journal(tmp_path, {"index": 0, "reading": _reading(1.0)}, damage)
    with pytest.raises(MeasurementError) as info:
        _resume(path)
    assert info.value.file == str(path) and info.value.key == "line 3"
    assert why in info.value.message and "delete this line" in info.value.expected


def test_the_error_class_is_the_callers(tmp_path):
    path = _journal(tmp_path, {"index": "x", "reading": _reading(1.0)})
    with pytest.raises(ValidationError, match="line 2"):
        _resume(path, ValidationError)


def test_a_header_without_parameters_is_refused(tmp_path):
    path = _journal(tmp_path)
    header = json.loads(path.read_text())
    header["params"] = ["not", "a", "table"]
    header["sum"] = checksum(header)
    path.write_text(json.dumps(header) + "\n")
    with pytest.raises(MeasurementError, match="line 1: journal header has no session parameters"):
        _resume(path)


@pytest.mark.parametrize("bad", [b'{"type":"reading","seq":"2"}', b'{"type":"reading","x":NaN}'])
def test_a_record_with_a_bad_number_is_refused_not_crashed_on(tmp_path, bad):
    path = _journal(tmp_path, {"index": 0, "reading": _reading(1.0)})
    lines = path.read_bytes().split(b"\n")[:-1]
    record = json.loads(bad.replace(b"NaN", b"0"))
    if "x" not in record:
        record["sum"] = checksum(record)
        bad = json.dumps(record).encode()
    path.write_bytes(b"\n".join([lines[0], bad, lines[1]]) + b"\n")
    with pytest.raises(MeasurementError, match="line 2"):
        _resume(path)


def test_the_latest_reading_of_a_point_stands(tmp_path):
    path = _journal(tmp_path, {"index": 0, "reading": _reading(1.0)}, {"index": 0, "reading": _reading(2.0)})
    assert _resume(path)[0].XYZ[1] == pytest.approx(2.0)


@pytest.mark.parametrize("tail", [b'{"type":"reading","index":1,"rea', b'{"type":"read\n', b"\0" * 512])
def test_a_truncated_last_line_is_reported_and_the_session_resumes(tmp_path, tail):
    path = _journal(tmp_path, {"index": 0, "reading": _reading(1.0)})
    good = path.read_bytes()
    path.write_bytes(good + tail)
    with pytest.warns(JournalWarning, match=r"line 3 on\) dropped; the session resumes from the 2 records before"):
        readings = _resume(path)
    assert list(readings) == [0] and path.read_bytes() == good
    with Journal(path, FORMAT) as journal:
        journal.append_reading(Reading.from_json(_reading(3.0)), index=1)
    assert sorted(_resume(path)) == [0, 1]


def test_a_version_1_journal_is_read_with_a_warning_and_goes_on_checksummed(tmp_path):
    path = _journal(tmp_path, {"index": 0, "reading": _reading(1.0)}, sums=False)
    with pytest.warns(JournalWarning, match=r"version 1 journal .*its 2 records are read unchecked"):
        with Journal(path, FORMAT) as journal:
            assert list(journal.resume(FORMAT, 1, PARAMS, "test", **RESUME)) == [0]
            journal.append_reading(Reading.from_json(_reading(2.0)), index=1)
    records = [json.loads(line) for line in path.read_text().splitlines()]
    assert records[2]["seq"] == 3 and records[2]["sum"] == checksum(records[2])
    with pytest.warns(JournalWarning, match="version 1"):
        assert sorted(_resume(path)) == [0, 1]


def test_a_version_1_journal_is_still_checked_where_it_can_be(tmp_path):
    path = _journal(tmp_path, {"index": 0, "reading": _reading(1.0)}, sums=False)
    with pytest.warns(JournalWarning), Journal(path, FORMAT) as journal:
        journal.append_reading(Reading.from_json(_reading(2.0)), index=1)
    lines = path.read_text().splitlines()
    edited = json.loads(lines[2])
    edited["index"] = 2
    path.write_text("\n".join([*lines[:2], json.dumps(edited)]) + "\n")
    with pytest.raises(MeasurementError, match="line 3: .*checksum does not match"):
        _resume(path)
    unchecked = json.dumps({"type": "reading", "index": 3, "reading": _reading(1.0)})
    path.write_text("\n".join([*lines, unchecked]) + "\n")
    with pytest.raises(MeasurementError, match="line 4: .*no checksum but follows"):
        _resume(path)


def test_a_version_1_lut_session_resumes_and_finishes(tmp_path):
    params = SessionParams(uniform_nodes(2), "cs2000")
    with pytest.raises(InstrumentTimeout):
        run(tmp_path, params, FakeInstrument(fail_at={5}))
    v1 = []
    for line in (tmp_path / JOURNAL_NAME).read_text().splitlines():
        record = json.loads(line)
        v1.append(json.dumps({k: v for k, v in record.items() if k not in ("seq", "sum")}))
    (tmp_path / JOURNAL_NAME).write_text("\n".join(v1) + "\n")
    result = run(tmp_path, params, FakeInstrument())
    check_complete(result.path, params)
    assert 0 < result.resumed_from < result.patches and any("version 1 journal" in w for w in result.warnings)


def test_the_command_line_prints_a_repair_as_one_warning_line(tmp_path, capsys, monkeypatch):
    import warnings

    from colorstation.cli import print_warnings

    monkeypatch.setattr(warnings, "showwarning", warnings.showwarning)  # print_warnings replaces it
    path = _journal(tmp_path, {"index": 0, "reading": _reading(1.0)})
    path.write_bytes(path.read_bytes() + b'{"type":"rea')
    print_warnings("colorstation measure ambient")
    with warnings.catch_warnings():
        warnings.simplefilter("always")
        _resume(path)
    err = capsys.readouterr().err
    assert err.startswith(f"colorstation measure ambient: warning: {path}: journal repaired: 12 bytes")
    assert err.count("\n") == 1
