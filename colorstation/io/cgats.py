"""CGATS.17 / ArgyllCMS .ti3 text files: reader and writer (spectral columns: cgats_spectra).

A file holds one or more tables, each ``TYPE`` line (CTI3, CGATS.17, CAL, …),
header keywords (``NAME "value"`` or bare values; ``KEYWORD "NAME"``
declarations allowed), ``NUMBER_OF_FIELDS`` + ``BEGIN_DATA_FORMAT`` … ``END_DATA_FORMAT``,
``NUMBER_OF_SETS`` + ``BEGIN_DATA`` … ``END_DATA`` with one set per line.
The rules follow ArgyllCMS cgats/cgats.c and Little-CMS cmscgats.c
(reference/instruments.md §5): ``#`` starts a comment outside quotes; spaces
or tabs separate tokens; CR, LF or CRLF end a line; strings are in double (or
single) quotes with an embedded quote doubled; keyword names are
case-insensitive and stored upper-case.
"""

from __future__ import annotations

import os
import re
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from colorstation.errors import CGATSError

RESERVED = frozenset(
    {"NUMBER_OF_FIELDS", "BEGIN_DATA_FORMAT", "END_DATA_FORMAT", "NUMBER_OF_SETS", "BEGIN_DATA", "END_DATA", "KEYWORD"}
)
_LINE_END = re.compile(r"\r\n|\r|\n")
# One token after optional blanks: a comment, a bare word, or a "…" / '…' string (quote doubled inside).
_TOKEN = re.compile(r"""\s*(?:(#.*)|([^\s#"'][^\s#]*)|"((?:[^"]|"")*)"|'((?:[^']|'')*)'|$)""")
# Printable ASCII 33–126 without # " ', not starting with a digit or '-' (CGATS.17 identifiers).
_IDENTIFIER = re.compile(r"^(?![0-9-])[!$-&(-~]+$")


@dataclass(frozen=True)
class _Token:
    text: str
    quoted: bool

    @property
    def word(self) -> str | None:  # upper-case bare text, to match reserved words
        return None if self.quoted else self.text.upper()


@dataclass
class CGATSTable:
    """One table of a CGATS file.

    Attributes
    ----------
    file_type : str, the type line (``CTI3``, ``CGATS.17``, ``CAL``, …) without padding
    keywords : dict[str, str], header keywords in file order, names upper-case, values unquoted
    fields : list[str], field names of the data format as written
    rows : list[list[str]], data sets of ``len(fields)`` strings each (quotes removed)
    source : str, the file read from (for error messages; not compared)
    lines : list[int], 1-based line of each row in ``source`` (not compared)
    """

    file_type: str
    keywords: dict[str, str]
    fields: list[str]
    rows: list[list[str]]
    source: str = field(default="", compare=False, repr=False)
    lines: list[int] = field(default_factory=list, compare=False, repr=False)

    def index(self, name: str) -> int:
        """Position of field ``name`` (case-insensitive) in :attr:`fields`."""
        for i, f in enumerate(self.fields):
            if f.upper() == name.upper():
                return i
        raise CGATSError(
            f"no field {name}", file=self.source, key=self.file_type, expected=f"a {name} field in the data format"
        )

    def has(self, name: str) -> bool:
        """Whether the data format has field ``name`` (case-insensitive)."""
        return any(f.upper() == name.upper() for f in self.fields)

    def where(self, row: int) -> str:
        """Human description of data set ``row`` (0-based): its line, or its position."""
        return f"line {self.lines[row]}" if row < len(self.lines) else f"set {row + 1}"

    def column(self, name: str) -> np.ndarray:
        """Values of field ``name`` as numbers, (n_sets,) float64 (``nan``/``inf`` parse as such)."""
        return self.columns([name])[:, 0]

    def columns(self, names) -> np.ndarray:
        """Values of several fields as numbers, (n_sets, len(names)) float64."""
        index = [self.index(n) for n in names]
        try:
            return np.array([[row[i] for i in index] for row in self.rows], dtype=np.float64).reshape(
                len(self.rows), len(index)
            )
        except ValueError:
            for r, row in enumerate(self.rows):
                for i in index:
                    try:
                        float(row[i])
                    except ValueError:
                        raise CGATSError(
                            f"{row[i]!r} is not a number",
                            file=self.source,
                            key=f"field {self.fields[i]}, {self.where(r)}",
                            expected="a number",
                        ) from None
            raise


def _error(message: str, source: str, lineno: int, expected: str | None = None) -> CGATSError:
    return CGATSError(message, file=source, key=f"line {lineno}", expected=expected)


def _tokenize(line: str, source: str, lineno: int) -> list[_Token]:
    tokens, pos = [], 0
    while m := _TOKEN.match(line, pos):
        if m.lastindex in (None, 1):  # end of line, or a comment
            return tokens
        pos = m.end()
        bare, dq, sq = m.group(2, 3, 4)
        tokens.append(
            _Token(bare, False)
            if bare is not None
            else _Token(dq.replace('""', '"') if dq is not None else sq.replace("''", "'"), True)
        )
    quote = line[pos:].lstrip()[0]
    raise _error("unterminated string", source, lineno, f"a closing {quote} on the same line")


def _identifier(token: _Token, what: str, source: str, lineno: int) -> str:
    if token.quoted or not _IDENTIFIER.match(token.text):
        raise _error(
            f"{token.text!r} is not a valid {what}",
            source,
            lineno,
            "printable ASCII without # \" ', not starting with a digit or '-'",
        )
    return token.text


def _count(tokens: list[_Token], source: str, lineno: int) -> int:
    name = tokens[0].text.upper()
    if len(tokens) != 2 or not re.fullmatch(r"\d+", tokens[1].text):
        raise _error(f"{name} needs one count", source, lineno, f"{name} followed by a non-negative integer")
    return int(tokens[1].text)


def parse_cgats(text: str, source: str = "") -> list[CGATSTable]:
    """Parse CGATS text into its tables.

    Raises
    ------
    CGATSError
        Naming ``source`` and the line, on any break of the rules: no type
        line, unterminated string, field count differing from
        ``NUMBER_OF_FIELDS``, set count differing from ``NUMBER_OF_SETS``, a
        row whose length differs from the field count, a missing ``END_*``.
    """
    items = []
    for lineno, line in enumerate(_LINE_END.split(text.removeprefix("\ufeff")), start=1):
        tokens = _tokenize(line, source, lineno)
        if tokens:
            items.append((lineno, tokens))
    if not items:
        raise CGATSError("file is empty", file=source, expected="a CGATS file starting with a type line such as CTI3")
    tables, pos = [], 0
    while pos < len(items):
        lineno, tokens = items[pos]
        if len(tokens) != 1 or tokens[0].word in RESERVED:
            raise _error(
                f"expected a file-type line, found {' '.join(t.text for t in tokens)!r}",
                source,
                lineno,
                "a file-type identifier such as CTI3 or CGATS.17 alone on its line",
            )
        file_type = _identifier(tokens[0], "file type", source, lineno)
        table, pos = _parse_table(items, pos + 1, file_type, source)
        tables.append(table)
    return tables


def _parse_table(items, pos: int, file_type: str, source: str) -> tuple[CGATSTable, int]:
    keywords: dict[str, str] = {}
    declared = {}  # NUMBER_OF_FIELDS / NUMBER_OF_SETS -> (count, line)
    fields: list[str] | None = None
    last_line = items[pos - 1][0]
    while True:
        if pos >= len(items):
            raise _error(f"table {file_type} ends before its data", source, last_line, "BEGIN_DATA … END_DATA")
        lineno, tokens = items[pos]
        pos += 1
        word = tokens[0].word
        if word == "BEGIN_DATA_FORMAT":
            fields, pos = _read_format(items, pos, tokens[1:], source, lineno)
        elif word == "BEGIN_DATA":
            if fields is None:
                raise _error(
                    "BEGIN_DATA before the data format", source, lineno, "BEGIN_DATA_FORMAT … END_DATA_FORMAT first"
                )
            if len(tokens) > 1:
                raise _error("text after BEGIN_DATA", source, lineno, "BEGIN_DATA alone on its line")
            rows, lines, pos = _read_data(items, pos, len(fields), source, lineno)
            break
        elif word in ("NUMBER_OF_FIELDS", "NUMBER_OF_SETS"):
            declared[word] = (_count(tokens, source, lineno), lineno)
        elif word in ("END_DATA_FORMAT", "END_DATA"):
            raise _error(f"{word} without its BEGIN", source, lineno)
        elif word == "KEYWORD":  # custom-keyword declaration: nothing to store
            if len(tokens) != 2:
                raise _error("KEYWORD needs one name", source, lineno, 'KEYWORD "NAME"')
        else:
            name = _identifier(tokens[0], "keyword name", source, lineno).upper()
            if len(tokens) != 2:
                raise _error(
                    f"keyword {name} has {len(tokens) - 1} values",
                    source,
                    lineno,
                    f'{name} "value" (quote a value that contains spaces)',
                )
            keywords[name] = tokens[1].text
        n, line = declared.get("NUMBER_OF_FIELDS", (None, 0))
        if fields is not None and n is not None and n != len(fields):
            raise _error(
                f"NUMBER_OF_FIELDS is {n} but the data format lists {len(fields)} fields",
                source,
                line,
                "NUMBER_OF_FIELDS equal to the number of field names",
            )
    n, line = declared.get("NUMBER_OF_SETS", (None, 0))
    if n is not None and n != len(rows):
        raise _error(
            f"NUMBER_OF_SETS is {n} but the data holds {len(rows)} sets",
            source,
            line,
            "NUMBER_OF_SETS equal to the number of data lines",
        )
    return CGATSTable(file_type, keywords, fields, rows, source, lines), pos


def _read_format(items, pos, first: list[_Token], source: str, begin: int) -> tuple[list[str], int]:
    fields: list[str] = []
    pending, lineno = first, begin
    while True:
        for i, token in enumerate(pending):
            if token.word == "END_DATA_FORMAT":
                if i != len(pending) - 1:
                    raise _error("text after END_DATA_FORMAT", source, lineno)
                if not fields:
                    raise _error("data format lists no fields", source, lineno, "at least one field name")
                upper = [f.upper() for f in fields]
                twice = [f for f in fields if upper.count(f.upper()) > 1]
                if twice:
                    raise _error(f"field {twice[0]} appears twice", source, lineno, "distinct field names")
                return fields, pos
            if token.word in RESERVED:
                raise _error(
                    f"{token.text} inside the data format",
                    source,
                    lineno,
                    f"END_DATA_FORMAT to close BEGIN_DATA_FORMAT of line {begin}",
                )
            fields.append(_identifier(token, "field name", source, lineno))
        if pos >= len(items):
            raise _error(
                "file ends inside the data format",
                source,
                lineno,
                f"END_DATA_FORMAT to close BEGIN_DATA_FORMAT of line {begin}",
            )
        lineno, pending = items[pos]
        pos += 1


def _read_data(items, pos, n_fields: int, source: str, begin: int):
    rows: list[list[str]] = []
    lines: list[int] = []
    while pos < len(items):
        lineno, tokens = items[pos]
        pos += 1
        if tokens[0].word == "END_DATA":
            if len(tokens) > 1:
                raise _error("text after END_DATA", source, lineno, "END_DATA alone on its line")
            return rows, lines, pos
        if tokens[0].word in RESERVED:
            raise _error(
                f"{tokens[0].text} inside the data", source, lineno, f"END_DATA to close BEGIN_DATA of line {begin}"
            )
        if len(tokens) != n_fields:
            raise _error(f"data set has {len(tokens)} values", source, lineno, f"{n_fields} values, one per field")
        rows.append([t.text for t in tokens])
        lines.append(lineno)
    raise _error("file ends inside the data", source, items[-1][0], f"END_DATA to close BEGIN_DATA of line {begin}")


def read_cgats(path: str | Path) -> list[CGATSTable]:
    """Read a CGATS / .ti3 file (see :func:`parse_cgats`); CGATSError when missing, unreadable or binary."""
    path = Path(path)
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        raise CGATSError("file not found", file=path, expected="a CGATS / .ti3 file") from None
    except OSError as e:
        raise CGATSError(f"cannot read the file ({e.strerror})", file=path, expected="a readable CGATS file") from None
    if b"\0" in data:
        raise CGATSError("not a text file", file=path, expected="a CGATS / .ti3 text file")
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError:  # descriptors typed on older systems are often Latin-1
        text = data.decode("latin-1")
    return parse_cgats(text, str(path))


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
