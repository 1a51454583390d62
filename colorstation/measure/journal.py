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

import json
import os
from pathlib import Path

from colorstation.errors import MeasurementError

try:
    import fcntl
except ImportError:  # Windows: no advisory lock; one process per session is then the user's job
    fcntl = None


def scan_journal(data: bytes, source: str = "") -> tuple[list[dict], int, str | None]:
    """Parse journal bytes.

    Returns
    -------
    records : list of dict
        The complete, valid records in order.
    valid_length : int
        Byte length of the part holding them (truncate the file to it).
    dropped : str or None
        Why a tail was dropped (torn or invalid last line), None if clean.
    """
    records, valid_length, bad_line = [], 0, None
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
            if bad_line is not None:
                raise MeasurementError(
                    "journal line is corrupt", file=source, key=f"line {bad_line}", expected="one JSON record per line"
                )
            records.append(record)
            valid_length = end + 1
        pos = end + 1
    if valid_length == len(data):
        return records, valid_length, None
    first = bad_line or lineno
    return (
        records,
        valid_length,
        (f"{len(data) - valid_length} bytes after the last complete record (line {first} on) dropped"),
    )


class Journal:
    """An open session journal: read what is there, then append records durably.

    Parameters
    ----------
    path : str or Path
        The journal file (created with its directory if missing).

    Attributes
    ----------
    records : list of dict
        Everything read at opening plus everything appended since.
    dropped : str or None
        What the opening repair dropped, if anything.
    """

    def __init__(self, path: str | Path):
        self.path = Path(path)
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            created = not self.path.exists()
            self._fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        except OSError as exc:
            raise MeasurementError(
                f"cannot open the journal ({exc.strerror})", file=self.path, expected="a writable session directory"
            ) from None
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
            self.records, valid, self.dropped = scan_journal(data, str(self.path))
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
        """Write one record as one line and fsync it."""
        line = (json.dumps(record, separators=(",", ":"), allow_nan=False) + "\n").encode("utf-8")
        view = memoryview(line)
        try:
            while view:
                view = view[os.write(self._fd, view) :]
            os.fsync(self._fd)
        except OSError as exc:
            raise MeasurementError(
                f"cannot write the journal ({exc.strerror})",
                file=self.path,
                expected="space on a writable disk; the session resumes from here",
            ) from None
        self.records.append(record)

    def close(self) -> None:
        if self._fd >= 0:
            os.close(self._fd)
            self._fd = -1

    def __enter__(self) -> Journal:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
