"""The append-only, crash-safe journal of a measurement session.

One JSON object per line (UTF-8, ``\\n``-terminated). Each line is written
with a single ``write`` and made durable with ``os.fsync`` before the next
patch is shown, so a killed process, a pulled cable or a power cut loses at
most the reading in flight. On opening:

- whatever follows the last complete, valid record (a line torn by a kill,
  NUL blocks after a power cut) is dropped, reported, and the file truncated
  there: the session resumes from the good records;
- an invalid line followed by valid records is corruption and raises
  :class:`MeasurementError` (nothing is guessed);
- a version 1 journal (before checksums) is read with a warning and resumed
  (:mod:`colorstation.measure.journal_scan`).

The file is locked (``flock``) while open, so two processes cannot append
to the same session; the lock dies with the process.
"""

from __future__ import annotations

import json
import os
import warnings
from datetime import datetime
from pathlib import Path

from colorstation.errors import ColorstationError, JournalWarning, MeasurementError, os_errors
from colorstation.measure.journal_scan import check_owner, checksum, scan, scan_journal

__all__ = ["Journal", "checksum", "scan_journal", "unusable_record"]

try:
    import fcntl
except ImportError:  # Windows: no advisory lock; one process per session is then the user's job
    fcntl = None


def unusable_record(
    exc: Exception, source, line: int, what: str = "patch", error: type[ColorstationError] = MeasurementError
) -> ColorstationError:
    """The error for a journal record without a usable reading (``exc`` says what is wrong with it)."""
    if isinstance(exc, KeyError):
        why = f"no field {exc.args[0]!r}"
    else:
        why = exc.message if isinstance(exc, ColorstationError) else str(exc)
    return error(
        f"journal record has no usable reading ({why})",
        file=source,
        key=f"line {line}",
        expected=f"delete this line to measure that {what} again (the other readings are kept), "
        "or start a new --session",
    )


def _now(timespec: str) -> str:
    return datetime.now().isoformat(timespec=timespec)


class Journal:
    """An open session journal: read what is there, then append records durably.

    Parameters
    ----------
    path : str or Path
        The journal file (created with its directory if missing).
    format : str, optional
        The ``format`` of this journal's header: a file that starts with
        anything else is refused, untouched.
    error : ColorstationError subclass
        What the journal raises (a validation's journal: ValidationError).
    announce : bool
        Warn (:class:`JournalWarning`) what the opening repaired or read
        unchecked; False when the caller reports :attr:`dropped` itself.

    Attributes
    ----------
    records : list of dict
        Everything read at opening plus everything appended since.
    lines : list of int
        The line of each record in the file.
    dropped : str or None
        What the opening repair dropped or skipped, or that the journal is
        version 1 (unchecked), if anything.
    """

    def __init__(
        self,
        path: str | Path,
        format: str | None = None,
        *,
        error: type[ColorstationError] = MeasurementError,
        announce: bool = True,
    ):
        self.path = Path(path)
        self.error = error
        with os_errors(error, "cannot open the journal", file=self.path, expected="a writable session directory"):
            self.path.parent.mkdir(parents=True, exist_ok=True)
            created = not self.path.exists()
            self._fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            if fcntl is not None:
                try:
                    fcntl.flock(self._fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                except OSError:
                    raise error(
                        "session is in use by another process",
                        file=self.path,
                        expected="one measurement process per session directory",
                    ) from None
            data = self.path.read_bytes()
            if data and format is not None:
                check_owner(data, format, self.path, error)
            found = scan(data, str(self.path), error)
            self.records, self.lines, self.dropped = found.records, found.lines, found.dropped
            self._seq = found.last_seq
            self._line = data[: found.valid_length].count(b"\n")
            if found.valid_length < len(data):
                os.ftruncate(self._fd, found.valid_length)
                os.fsync(self._fd)
            os.lseek(self._fd, 0, os.SEEK_END)
            if created:
                self._sync_directory()
        except BaseException:
            os.close(self._fd)
            raise
        if announce and self.dropped:
            warnings.warn(f"{self.path}: journal repaired: {self.dropped}", JournalWarning, stacklevel=2)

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
            self.error,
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
            created = _now("seconds")
            self.append({"type": "header", "format": format, "version": version, "created": created, "params": params})
            return None
        header = self.records[0]
        if header.get("type") != "header" or header.get("format") != format or header.get("version") != version:
            raise self.error(
                f"not a colorstation {what} journal",
                file=self.path,
                key="line 1",
                expected=f"a {format} version {version} header{hint}",
            )
        return header

    def append_reading(self, reading, **fields) -> None:
        """Journal one instrument reading: a ``reading`` record of ``fields``, the time and the reading's JSON."""
        self.append({"type": "reading", **fields, "t": _now("milliseconds"), "reading": reading.to_json()})

    def finish(self, file: str | None = None) -> None:
        """The last record: the session is complete (and has written its result ``file``)."""
        self.append({"type": "finished", **({} if file is None else {"file": file}), "t": _now("seconds")})

    def resume(
        self,
        format: str,
        version: int,
        params: dict,
        what: str,
        *,
        same: str,
        by: str,
        hint: str = "",
        ignore: tuple[str, ...] = ("scene",),
    ) -> dict:
        """The readings journaled so far, by their record's ``by`` field ({} for a new journal).

        A new journal gets its header (:meth:`header`); a resumed one whose parameters differ
        from ``params`` (those in ``ignore`` aside: the scene file's path) is refused, ``same``
        saying what must match. A record without a usable reading is refused naming its line.
        When a ``by`` number was read twice (a re-measure), the latest reading stands.
        """
        from colorstation.instruments.base import Reading

        header = self.header(format, version, params, what, hint)
        if header is None:
            return {}
        stored = header.get("params")
        if not isinstance(stored, dict):
            raise self.error(
                "journal header has no session parameters",
                file=self.path,
                key="line 1",
                expected="a header written by colorstation, or a new --session",
            )
        differ = [k for k in params if k not in ignore and stored.get(k) != params[k]]
        if differ:
            raise self.error(
                "session was started with other parameters (" + ", ".join(differ) + ")",
                file=self.path,
                key="--session",
                expected=f"{same}, or a new --session",
            )
        readings = {}
        for line, record in zip(self.lines[1:], self.records[1:]):
            if record.get("type") != "reading":
                continue
            try:
                number = record[by]
                if type(number) is not int:
                    raise TypeError(f"{by} {number!r} is not a whole number")
                readings[number] = Reading.from_json(record["reading"])  # the latest reading stands
            except (KeyError, TypeError, ValueError, ColorstationError) as exc:
                raise unusable_record(exc, self.path, line, by, self.error) from None
        return readings

    def close(self) -> None:
        if self._fd >= 0:
            os.close(self._fd)
            self._fd = -1

    def __enter__(self) -> Journal:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
