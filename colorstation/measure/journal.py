"""The append-only, crash-safe journal of a measurement session.

One JSON object per line (UTF-8, ``\\n``-terminated). Each line is written
with a single ``write`` and made durable with ``os.fsync`` before the next
patch is shown, so a killed process, a pulled cable or a power cut loses at
most the reading in flight. On opening:

- whatever follows the last complete, valid record (a line torn by a kill,
  NUL blocks after a power cut) is dropped and the file truncated there;
- an invalid line followed by valid records is corruption and raises
  :class:`MeasurementError` (nothing is guessed).

The file is locked (``flock``) while open, so two processes cannot append
to the same session; the lock dies with the process.
"""

from __future__ import annotations

import hashlib
import json
import os
from datetime import datetime
from pathlib import Path

from colorstation.errors import MeasurementError, os_errors

try:
    import fcntl
except ImportError:  # Windows: no advisory lock; one process per session is then the user's job
    fcntl = None


def checksum(record: dict) -> str:
    """The ``sum`` of a record: 16 hex digits of SHA-256 over its canonical JSON without ``sum``."""
    body = {k: v for k, v in record.items() if k != "sum"}
    text = json.dumps(body, sort_keys=True, separators=(",", ":"), allow_nan=False)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()[:16]


def _scan(data: bytes, source: str):
    """(records, their line numbers, valid length, what was dropped or skipped) of journal bytes."""
    records, lines, notes = [], [], []
    valid_length, bad_line, seen = 0, None, {}
    pos, lineno = 0, 0
    while pos < len(data):
        lineno += 1
        end = data.find(b"\n", pos)
        if end < 0:
            break
        try:
            record = json.loads(data[pos:end].decode("utf-8"))
            if not isinstance(record, dict) or "type" not in record:
                raise ValueError("not a journal record")
        except (UnicodeDecodeError, ValueError):
            bad_line = bad_line or lineno
        else:
            if record.get("sum") != checksum(record):
                raise MeasurementError(
                    "journal record was edited or damaged (its checksum does not match)",
                    file=source,
                    key=f"line {lineno}",
                    expected="the journal as colorstation wrote it: undo the edit, or delete the line to measure "
                    "that patch again",
                )
            if bad_line is not None:
                raise MeasurementError(
                    "journal line is corrupt", file=source, key=f"line {bad_line}", expected="one JSON record per line"
                )
            seq = record.get("seq")
            if seq in seen:
                first, earlier = seen[seq]
                if earlier != record:
                    raise MeasurementError(
                        f"journal record {seq} appears twice with different contents (lines {first} and {lineno})",
                        file=source,
                        key=f"line {lineno}",
                        expected="each record once: keep the line that is right and delete the other",
                    )
                notes.append(f"line {lineno} repeats line {first} and is counted once")
            else:
                seen[seq] = (lineno, record)
                records.append(record)
                lines.append(lineno)
            valid_length = end + 1
        pos = end + 1
    if valid_length != len(data):
        first = bad_line or lineno
        notes.append(f"{len(data) - valid_length} bytes after the last complete record (line {first} on) dropped")
    return records, lines, valid_length, "; ".join(notes) or None


def scan_journal(data: bytes, source: str = "") -> tuple[list[dict], int, str | None]:
    """Parse journal bytes.

    Returns
    -------
    records : list of dict
        The complete, valid records in order (a repeated record once).
    valid_length : int
        Byte length of the part holding them (truncate the file to it).
    dropped : str or None
        What was dropped (a torn or invalid tail) or skipped (repeated
        lines), None if clean.

    Raises
    ------
    MeasurementError
        Naming the line: a record whose checksum does not match, an invalid
        line before valid ones, a record number used twice for different
        contents.
    """
    records, _, valid_length, dropped = _scan(data, source)
    return records, valid_length, dropped


def _check_owner(data: bytes, format: str, path: Path) -> None:
    """Refuse a file that is not this kind of journal (its first line is not our header)."""
    prefix = json.dumps({"type": "header", "format": format}, separators=(",", ":"))[:-1].encode()
    end = data.find(b"\n")
    if end < 0:
        ours = data.startswith(prefix) or prefix.startswith(data)  # a header torn by a kill
    else:
        try:
            first = json.loads(data[:end].decode("utf-8"))
            ours = isinstance(first, dict) and first.get("type") == "header" and first.get("format") == format
        except (UnicodeDecodeError, ValueError):
            ours = False
    if not ours:
        raise MeasurementError(
            f"{path.name} is not a {format} (another program's file?); it is left untouched",
            file=path,
            key="line 1",
            expected="a session directory of its own: give a new --session DIR, or move the file away",
        )


class Journal:
    """An open session journal: read what is there, then append records durably.

    Parameters
    ----------
    path : str or Path
        The journal file (created with its directory if missing).
    format : str, optional
        The ``format`` of this journal's header: a file that starts with
        anything else is refused, untouched.

    Attributes
    ----------
    records : list of dict
        Everything read at opening plus everything appended since.
    lines : list of int
        The line of each record in the file.
    dropped : str or None
        What the opening repair dropped or skipped, if anything.
    """

    def __init__(self, path: str | Path, format: str | None = None):
        self.path = Path(path)
        with os_errors(
            MeasurementError, "cannot open the journal", file=self.path, expected="a writable session directory"
        ):
            self.path.parent.mkdir(parents=True, exist_ok=True)
            created = not self.path.exists()
            self._fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            if fcntl is not None:
                try:
                    fcntl.flock(self._fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                except OSError:
                    raise MeasurementError(
                        "session is in use by another process",
                        file=self.path,
                        expected="one measurement process per session directory",
                    ) from None
            data = self.path.read_bytes()
            if data and format is not None:
                _check_owner(data, format, self.path)
            self.records, self.lines, valid, self.dropped = _scan(data, str(self.path))
            self._seq = max((r.get("seq", 0) for r in self.records), default=0)
            self._line = data[:valid].count(b"\n")
            if valid < len(data):
                os.ftruncate(self._fd, valid)
                os.fsync(self._fd)
            os.lseek(self._fd, 0, os.SEEK_END)
            if created:
                self._sync_directory()
        except BaseException:
            os.close(self._fd)
            raise

    def _sync_directory(self) -> None:
        try:
            fd = os.open(self.path.parent, os.O_RDONLY)
        except OSError:
            return
        try:
            os.fsync(fd)
        except OSError:
            pass
        finally:
            os.close(fd)

    def append(self, record: dict) -> None:
        """Write one record as one line, numbered and checksummed, and fsync it."""
        record = {**record, "seq": self._seq + 1}
        record["sum"] = checksum(record)
        line = (json.dumps(record, separators=(",", ":"), allow_nan=False) + "\n").encode("utf-8")
        view = memoryview(line)
        with os_errors(
            MeasurementError,
            "cannot write the journal",
            file=self.path,
            expected="space on a writable disk; the session resumes from here",
        ):
            while view:
                view = view[os.write(self._fd, view) :]
            os.fsync(self._fd)
        self._seq += 1
        self._line += 1
        self.records.append(record)
        self.lines.append(self._line)

    def header(self, format: str, version: int, params: dict, what: str, hint: str = "") -> dict | None:
        """Start a new journal with its header, or check the header of one being resumed.

        ``params`` (JSON-ready) goes into a new header; ``what`` names the journal kind and
        ``hint`` adds to the expectation in the error. Returns the existing header, or None
        when the journal was new.
        """
        if not self.records:
            created = datetime.now().isoformat(timespec="seconds")
            self.append({"type": "header", "format": format, "version": version, "created": created, "params": params})
            return None
        header = self.records[0]
        if header.get("type") != "header" or header.get("format") != format or header.get("version") != version:
            raise MeasurementError(
                f"not a colorstation {what} journal",
                file=self.path,
                key="line 1",
                expected=f"a {format} version {version} header{hint}",
            )
        return header

    def append_reading(self, reading, **fields) -> None:
        """Journal one instrument reading: a ``reading`` record of ``fields``, the time and the reading's JSON."""
        now = datetime.now().isoformat(timespec="milliseconds")
        self.append({"type": "reading", **fields, "t": now, "reading": reading.to_json()})

    def finish(self, file: str) -> None:
        """The last record: the session has written its result ``file``."""
        self.append({"type": "finished", "file": file, "t": datetime.now().isoformat(timespec="seconds")})

    def resume(self, format: str, version: int, params: dict, what: str, *, same: str, by: str, hint: str = ""):
        """The readings journaled so far, by their record's ``by`` field ({} for a new journal).

        A new journal gets its header (:meth:`header`); a resumed one whose parameters differ
        from ``params`` (the scene file's path aside) is refused, ``same`` saying what must match.
        """
        from colorstation.instruments.base import Reading

        header = self.header(format, version, params, what, hint)
        if header is None:
            return {}
        stored = header.get("params", {})
        differ = [k for k in params if k != "scene" and stored.get(k) != params[k]]
        if differ:
            raise MeasurementError(
                "session was started with other parameters (" + ", ".join(differ) + ")",
                file=self.path,
                expected=f"{same}, or a new --session",
            )
        return {int(r[by]): Reading.from_json(r["reading"]) for r in self.records[1:] if r.get("type") == "reading"}

    def close(self) -> None:
        if self._fd >= 0:
            os.close(self._fd)
            self._fd = -1

    def __enter__(self) -> Journal:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
