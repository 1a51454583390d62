"""Reading a session journal's bytes: one checked record per line, the torn tail found.

Two layouts are read. Version 2 (every journal written since records were
checksummed): each record has ``seq`` (1, 2, … in writing order) and ``sum``
(:func:`checksum`); a record whose ``sum`` does not match is refused. Version 1
(the header has no ``sum``): records carry neither, so they are read as they
stand, with a note saying so; records appended to such a journal since are
version 2 and checked, and no unchecked record may follow them.

Whatever follows the last complete, valid record (a line torn by a kill, NUL
blocks after a power cut) is reported and dropped; an invalid line followed by
valid records is corruption, refused naming its line (nothing is guessed).
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, field
from pathlib import Path

from colorstation.errors import ColorstationError, MeasurementError


def checksum(record: dict) -> str:
    """The ``sum`` of a record: 16 hex digits of SHA-256 over its canonical JSON without ``sum``."""
    body = {k: v for k, v in record.items() if k != "sum"}
    text = json.dumps(body, sort_keys=True, separators=(",", ":"), allow_nan=False)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()[:16]


def _no_constant(name: str):
    raise ValueError(f"{name} is not a JSON number")  # NaN/Infinity: colorstation never writes them


def _parse(line: bytes) -> dict:
    """One journal line → its record; ValueError if it is none."""
    record = json.loads(line.decode("utf-8"), parse_constant=_no_constant)
    if not isinstance(record, dict) or not isinstance(record.get("type"), str):
        raise ValueError("not a journal record")
    return record


@dataclass
class Scan:
    """What :func:`scan` found: the records, their lines, where the good part ends, notes for the user."""

    records: list[dict] = field(default_factory=list)
    lines: list[int] = field(default_factory=list)
    valid_length: int = 0
    notes: list[str] = field(default_factory=list)
    last_seq: int = 0
    unchecked: int = 0

    @property
    def dropped(self) -> str | None:
        return "; ".join(self.notes) or None


def _check_seq(record: dict, lineno: int, source: str, error: type[ColorstationError]) -> int:
    seq = record.get("seq")
    if type(seq) is not int or seq < 1:
        raise error(
            f"journal record has no valid record number (seq {seq!r})",
            file=source,
            key=f"line {lineno}",
            expected="a whole number seq ≥ 1, as colorstation wrote it",
        )
    return seq


def scan(data: bytes, source: str = "", error: type[ColorstationError] = MeasurementError) -> Scan:
    """Parse journal bytes into a :class:`Scan`; ``error`` is the class of what is refused.

    Raises ``error`` naming the line: a record whose checksum does not match (or is missing
    in a version 2 journal), an invalid line before valid ones, a record number used twice
    for different contents, an unchecked record after checked ones.
    """
    out, seen = Scan(), {}
    bad_line, legacy = None, None
    pos, lineno = 0, 0
    while pos < len(data):
        lineno += 1
        end = data.find(b"\n", pos)
        if end < 0:
            break
        try:
            record = _parse(data[pos:end])
        except (UnicodeDecodeError, ValueError):
            bad_line = bad_line or lineno
            pos = end + 1
            continue
        if legacy is None:
            legacy = "sum" not in record
        unchecked = legacy and "sum" not in record
        if unchecked and out.last_seq:
            raise error(
                "journal record has no checksum but follows checksummed ones",
                file=source,
                key=f"line {lineno}",
                expected="the journal as colorstation wrote it: undo the edit, or delete the line",
            )
        if not unchecked and record.get("sum") != checksum(record):
            raise error(
                "journal record was edited or damaged (its checksum does not match)",
                file=source,
                key=f"line {lineno}",
                expected="the journal as colorstation wrote it: undo the edit, or delete the line to measure "
                "that patch again",
            )
        if bad_line is not None:
            raise error(
                "journal line is corrupt", file=source, key=f"line {bad_line}", expected="one JSON record per line"
            )
        seq = len(out.records) + 1 if unchecked else _check_seq(record, lineno, source, error)
        if seq in seen and not unchecked:
            first, earlier = seen[seq]
            if earlier != record:
                raise error(
                    f"journal record {seq} appears twice with different contents (lines {first} and {lineno})",
                    file=source,
                    key=f"line {lineno}",
                    expected="each record once: keep the line that is right and delete the other",
                )
            out.notes.append(f"line {lineno} repeats line {first} and is counted once")
        else:
            seen[seq] = (lineno, record)
            out.records.append(record)
            out.lines.append(lineno)
            out.unchecked += unchecked
            if not unchecked:
                out.last_seq = max(out.last_seq, seq)
        out.valid_length = end + 1
        pos = end + 1
    out.last_seq = max(out.last_seq, out.unchecked)
    if out.unchecked:
        out.notes.insert(
            0,
            f"version 1 journal (written before records were checksummed): its {out.unchecked} records are read "
            "unchecked; new records are checksummed",
        )
    if out.valid_length != len(data):
        first = bad_line or lineno
        out.notes.append(
            f"{len(data) - out.valid_length} bytes after the last complete record (line {first} on) dropped; "
            f"the session resumes from the {len(out.records)} records before"
        )
    return out


def scan_journal(data: bytes, source: str = "") -> tuple[list[dict], int, str | None]:
    """Parse journal bytes.

    Returns
    -------
    records : list of dict
        The complete, valid records in order (a repeated record once).
    valid_length : int
        Byte length of the part holding them (truncate the file to it).
    dropped : str or None
        What was dropped (a torn or invalid tail), skipped (repeated lines)
        or read unchecked (a version 1 journal), None if clean.

    Raises
    ------
    MeasurementError
        Naming the line (see :func:`scan`).
    """
    found = scan(data, source)
    return found.records, found.valid_length, found.dropped


def check_owner(data: bytes, format: str, path: Path, error: type[ColorstationError] = MeasurementError) -> None:
    """Refuse a file that is not this kind of journal (its first line is not our header)."""
    prefix = json.dumps({"type": "header", "format": format}, separators=(",", ":"))[:-1].encode()
    end = data.find(b"\n")
    if end < 0:
        ours = data.startswith(prefix) or prefix.startswith(data)  # a header torn by a kill
    else:
        try:
            first = _parse(data[:end])
            ours = first.get("type") == "header" and first.get("format") == format
        except (UnicodeDecodeError, ValueError):
            ours = False
    if not ours:
        raise error(
            f"{path.name} is not a {format} (another program's file?); it is left untouched",
            file=path,
            key="line 1",
            expected="a session directory of its own: give a new --session DIR, or move the file away",
        )
