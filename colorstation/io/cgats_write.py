"""CGATS writer: tables to CGATS.17 text that :func:`colorstation.io.cgats.parse_cgats` reads back."""

from __future__ import annotations

import os
import re
import tempfile
from pathlib import Path

from colorstation.errors import CGATSError
from colorstation.io.cgats import RESERVED, CGATSTable

# Printable ASCII 33–126 without # " ', not starting with a digit or '-' (CGATS.17 identifiers).
_LINE_END = re.compile(r"[\r\n]")
_IDENTIFIER = re.compile(r"^(?![0-9-])[!$-&(-~]+$")


def _quoted(value: str) -> str:
    return '"' + value.replace('"', '""') + '"'


def _bare_or_quoted(value: str) -> str:
    """A data value bare when it reads back unchanged, quoted otherwise."""
    if value and not re.search(r"[\s#\"']", value) and value.upper() not in RESERVED:
        return value
    return _quoted(value)


def format_cgats(tables: list[CGATSTable]) -> str:
    """CGATS text of ``tables``, keyword values quoted, one data set per line.

    ``parse_cgats(format_cgats(t)) == t`` for upper-case keyword names. Raises
    CGATSError on a name that is not a CGATS identifier, a line break in a
    value, or a row whose length differs from the field count.
    """
    out: list[str] = []
    for t in tables:
        names = [t.file_type, *t.keywords, *t.fields]
        for name in names:
            if not _IDENTIFIER.match(name) or name.upper() in RESERVED:
                raise CGATSError(
                    f"{name!r} is not a valid CGATS name",
                    file=t.source,
                    key=t.file_type,
                    expected="printable ASCII without # \" ', not a reserved word",
                )
        if not t.fields:
            raise CGATSError("table has no fields", file=t.source, key=t.file_type, expected="at least one field")
        for r, row in enumerate(t.rows):
            if len(row) != len(t.fields):
                raise CGATSError(
                    f"data set {r + 1} has {len(row)} values",
                    file=t.source,
                    key=t.file_type,
                    expected=f"{len(t.fields)} values, one per field",
                )
        values = [*t.keywords.values(), *(v for row in t.rows for v in row)]
        if any(_LINE_END.search(str(v)) for v in values):
            raise CGATSError(
                "a value contains a line break", file=t.source, key=t.file_type, expected="single-line values"
            )
        out += [t.file_type, ""]
        out += [f"{k.upper()} {_quoted(str(v))}" for k, v in t.keywords.items()]
        out += [
            "",
            f"NUMBER_OF_FIELDS {len(t.fields)}",
            "BEGIN_DATA_FORMAT",
            " ".join(t.fields),
            "END_DATA_FORMAT",
            "",
            f"NUMBER_OF_SETS {len(t.rows)}",
            "BEGIN_DATA",
        ]
        out += [" ".join(_bare_or_quoted(str(v)) for v in row) for row in t.rows]
        out += ["END_DATA", ""]
    return "\n".join(out)


def write_cgats(path: str | Path, tables: list[CGATSTable]) -> None:
    """Write ``tables`` atomically (temporary file, fsync, rename): no reader sees half a file."""
    path = Path(path)
    text = format_cgats(tables)
    try:
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    except OSError as e:
        raise CGATSError(f"cannot write here ({e.strerror})", file=path, expected="a writable directory") from None
    try:
        with os.fdopen(fd, "w", encoding="utf-8", newline="\n") as f:
            os.fchmod(f.fileno(), 0o644)  # mkstemp makes 0600; a measurement is a shared document
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException as e:
        Path(tmp).unlink(missing_ok=True)
        if isinstance(e, OSError):
            raise CGATSError(f"cannot write the file ({e.strerror})", file=path) from None
        raise
