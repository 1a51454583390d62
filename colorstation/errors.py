"""One exception type per layer, each carrying file, key and expectation.

The CLI prints ``str(error)`` and exits non-zero; no traceback reaches a user.
:func:`read_json` reads a JSON file into these errors for every layer, and
:func:`os_errors` turns a failing system call into one.
"""

from __future__ import annotations

import json
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path


class ColorstationError(Exception):
    """Base of every error the engine raises on purpose.

    Parameters
    ----------
    message : str
        What went wrong, in words a user can act on.
    file : str or Path, optional
        The file the problem is in.
    key : str, optional
        The key, field or line inside that file.
    expected : str, optional
        What was expected instead.
    """

    def __init__(
        self, message: str, *, file: str | Path | None = None, key: str | None = None, expected: str | None = None
    ):
        self.message = message
        self.file = None if file is None else str(file)
        self.key = key
        self.expected = expected
        super().__init__(self._format())

    def _format(self) -> str:
        where = ""
        if self.file:
            where = self.file
        if self.key:
            where = f"{where}: {self.key}" if where else self.key
        text = f"{where}: {self.message}" if where else self.message
        if self.expected:
            text += f" (expected {self.expected})"
        return text


class SceneError(ColorstationError):
    """A scene file, or a file it names, is invalid."""


class SceneWarning(UserWarning):
    """A scene loads but holds something doubtful: an unknown key, a value outside its usual range.

    The message names the file and the key; the CLI prints it as ``colorstation CMD: warning: ...``."""


class JournalWarning(UserWarning):
    """A session journal was repaired on opening (a torn tail dropped, a repeated line skipped) or is
    read without checksums (version 1); the CLI prints it as ``colorstation CMD: warning: ...``."""


class SpectrumError(ColorstationError):
    """A spectrum file cannot be read or holds invalid values."""


class MeasurementError(ColorstationError):
    """A LUT measurement (.ti3 / CGATS) is unreadable or incomplete."""


class CGATSError(MeasurementError):
    """A CGATS text file breaks the CGATS.17 rules."""


class MeshError(SceneError):
    """A mesh cannot be loaded or its material groups cannot be resolved."""


class PoseError(SceneError):
    """A pose is malformed or its rotation is not a rotation."""


class InstrumentError(ColorstationError):
    """An instrument did not answer, answered garbage, or reported an error."""


class InstrumentTimeout(InstrumentError):
    """The instrument did not answer (or stopped answering) within the timeout."""


class InstrumentDisconnected(InstrumentError):
    """The port went away (cable pulled, instrument switched off)."""


class InstrumentProtocolError(InstrumentError):
    """The instrument answered something that is not a valid reply."""


class InstrumentReportedError(InstrumentError):
    """The instrument answered with one of its own error codes.

    Attributes
    ----------
    code : str
        The instrument's code as it sent it (``"ER10"``, ``"-8"``, ``"120"``).
    """

    def __init__(self, message: str, *, code: str, **kwargs):
        self.code = code
        super().__init__(message, **kwargs)


class TrackingError(ColorstationError):
    """A tracking stream or calibration is invalid."""


class InversionError(ColorstationError):
    """A LUT cannot be inverted, a target array is malformed, or a backend is unavailable."""


class SolveCancelled(ColorstationError):
    """A long solve stopped because its caller asked it to (a newer pose, a closing window)."""


class RegistrationError(ColorstationError):
    """Cross-hair placements cannot be read or no projector pose fits them."""


def read_json(path: str | Path, error: type[ColorstationError], expected: str):
    """The parsed content of the JSON file ``path``.

    Raises ``error`` naming the file, with ``expected`` (what the file should
    be, e.g. ``"a pose JSON file"``), when it is missing, unreadable, not UTF-8
    or not valid JSON (thousands of nested brackets included: no traceback).
    """
    try:
        return json.loads(Path(path).read_text())
    except FileNotFoundError:
        raise error("file not found", file=path, expected=expected) from None
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise error(f"not valid JSON: {exc}", file=path, expected=expected) from None
    except RecursionError:
        raise error("not valid JSON: nested too deeply", file=path, expected=expected) from None
    except OSError as exc:  # a directory, no permission
        raise error(f"cannot be read: {exc.strerror}", file=path, expected=expected) from None


@contextmanager
def os_errors(
    error: type[ColorstationError], what: str, *, file: str | Path, key: str | None = None, expected: str | None = None
) -> Iterator[None]:
    """An OSError inside the block becomes ``error``: ``what`` (e.g. ``"cannot write the journal"``)
    with the system's reason, naming ``file``, ``key`` and ``expected``."""
    try:
        yield
    except OSError as exc:
        raise error(f"{what} ({exc.strerror or exc})", file=file, key=key, expected=expected) from None
