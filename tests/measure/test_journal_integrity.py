"""The journal's integrity: checksums, repeated lines, foreign files, records without a reading."""

import json

import pytest
from test_measure_session import FakeInstrument, check_complete, run

from colorstation.errors import MeasurementError
from colorstation.measure.journal import Journal, checksum, scan_journal
from colorstation.measure.plan import SessionParams, uniform_nodes
from colorstation.measure.session import JOURNAL_NAME

PARAMS = SessionParams(uniform_nodes(2), "cs2000")


def _lines(directory):
    return (directory / JOURNAL_NAME).read_bytes().split(b"\n")[:-1]


def _write(directory, lines):
    (directory / JOURNAL_NAME).write_bytes(b"".join(line + b"\n" for line in lines))


def test_every_record_is_numbered_and_checksummed(tmp_path):
    run(tmp_path, PARAMS, FakeInstrument())
    records = [json.loads(line) for line in _lines(tmp_path)]
    assert [r["seq"] for r in records] == list(range(1, len(records) + 1))
    assert all(r["sum"] == checksum(r) and len(r["sum"]) == 16 for r in records)


def test_an_edited_value_is_refused_with_file_and_line(tmp_path):
    run(tmp_path, PARAMS, FakeInstrument(fail_at={5}).__class__())
    lines = _lines(tmp_path)
    record = json.loads(lines[3])
    record["reading"]["radiance"][40] *= 1.5
    lines[3] = json.dumps(record).encode()
    _write(tmp_path, lines)
    with pytest.raises(MeasurementError) as info:
        run(tmp_path, PARAMS, FakeInstrument())
    assert info.value.file.endswith(JOURNAL_NAME) and info.value.key == "line 4"
    assert "checksum" in str(info.value) and "delete the line" in str(info.value)


def test_a_duplicated_line_is_counted_once(tmp_path):
    try:
        run(tmp_path, PARAMS, FakeInstrument(fail_at={5}))
    except Exception:
        pass
    lines = _lines(tmp_path)
    _write(tmp_path, [*lines[:3], lines[2], *lines[3:]])  # line 3 twice
    records, _, dropped = scan_journal((tmp_path / JOURNAL_NAME).read_bytes())
    assert len(records) == len(lines) and "line 4 repeats line 3" in dropped
    result = run(tmp_path, PARAMS, FakeInstrument())
    check_complete(result.path, PARAMS)  # every node exactly once
    assert any("line 4 repeats line 3 and is counted once" in w for w in result.warnings)
    seqs = [json.loads(line)["seq"] for line in _lines(tmp_path)]
    assert seqs.count(3) == 2 and sorted(set(seqs)) == list(range(1, max(seqs) + 1))  # new records go on numbering


def test_one_number_with_two_contents_is_refused(tmp_path):
    run(tmp_path, PARAMS, FakeInstrument())
    lines = _lines(tmp_path)
    twin = json.loads(lines[2])
    twin["rgb"] = [0.5, 0.5, 0.5]
    twin["sum"] = checksum(twin)
    _write(tmp_path, [*lines[:3], json.dumps(twin).encode(), *lines[3:]])
    with pytest.raises(MeasurementError, match=r"line 4: journal record 3 appears twice with different contents"):
        run(tmp_path, PARAMS, FakeInstrument())


@pytest.mark.parametrize(
    "content",
    [b'{"type":"event","app":"other"}\n{"type":"event","app":"other"}\n', b"some notes\nmore notes\n", b"x"],
)
def test_a_foreign_journal_is_refused_and_left_untouched(tmp_path, content):
    (tmp_path / JOURNAL_NAME).write_bytes(content)
    with pytest.raises(MeasurementError) as info:
        run(tmp_path, PARAMS, FakeInstrument())
    assert "left untouched" in str(info.value) and info.value.key == "line 1" and "--session" in str(info.value)
    assert (tmp_path / JOURNAL_NAME).read_bytes() == content


def test_a_header_torn_by_a_kill_is_not_foreign(tmp_path):
    run(tmp_path / "full", PARAMS, FakeInstrument())
    header = _lines(tmp_path / "full")[0]
    (tmp_path / JOURNAL_NAME).write_bytes(header[:25])
    check_complete(run(tmp_path, PARAMS, FakeInstrument()).path, PARAMS)
    with Journal(tmp_path / JOURNAL_NAME, "colorstation-measure-journal") as journal:
        assert journal.records[0]["type"] == "header"


def test_a_record_without_a_reading_names_file_line_and_what_to_do(tmp_path, capsys):
    from colorstation.cli import main

    argv = ["measure", "lut", "--grid", "2", "--instrument", "cs2000", "--simulate", "--session", str(tmp_path)]
    assert main([*argv, "--quiet"]) == 0
    lines = _lines(tmp_path)
    record = json.loads(lines[2])
    record["reading"] = {}
    record["sum"] = checksum(record)
    lines[2] = json.dumps(record).encode()
    _write(tmp_path, lines[:-1])  # not finished: the session resumes and replays every record
    capsys.readouterr()
    assert main([*argv, "--quiet"]) == 2
    err = capsys.readouterr().err
    assert f"{tmp_path / JOURNAL_NAME}: line 3: journal record has no usable reading" in err
    assert "delete this line" in err and "run the same command to resume" not in err
