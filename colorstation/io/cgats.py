"""CGATS.17 / ArgyllCMS .ti3 text files: the reader (writer: cgats_write; spectral columns: cgats_spectra).

A file holds one or more tables: a type line (CTI3, CGATS.17, CAL, …),
header keywords, ``BEGIN_DATA_FORMAT`` … ``END_DATA_FORMAT`` with the field
names, ``NUMBER_OF_SETS`` and ``BEGIN_DATA`` … ``END_DATA`` with the sets.
The reader follows the reading rules of ArgyllCMS ``cgats/cgats.c`` and
``pars.c`` (reference/instruments.md §5), so it reads what Argyll reads:

- The file is a stream of tokens separated by blanks; ``#`` outside quotes
  starts a comment; CR, LF or CRLF end a line. A ``"…"`` string (an embedded
  quote doubled) may hold blanks and ``#`` and may run over several lines;
  a ``'…'`` string closed on its line is a string too (Little-CMS).
- In the header only the first token of a line counts: it is a keyword whose
  value is the next token, wherever that is (on the same line or a later
  one); whatever else is on the line is ignored. Keyword names are any token
  (``3DLUT_SOURCE_PROFILE`` starts with a digit) and are stored upper-case;
  ``KEYWORD "NAME"`` declarations are accepted and not stored.
- ``BEGIN_NAME`` … ``END_NAME`` (DisplayCAL's ``ARGYLL_COLPROF_ARGS``) holds
  free text, stored as keyword ``NAME``.
- Field names and data values are tokens wherever they are on their lines;
  a set may wrap lines. ``NUMBER_OF_FIELDS`` is informative (Argyll does
  not check it); ``NUMBER_OF_SETS`` must equal the number of sets.
- Table inheritance: after ``END_DATA`` the first token of a line starts a
  new table. A standard keyword (ORIGINATOR, DESCRIPTOR, CREATED, …) or a
  reserved word (``NUMBER_OF_SETS``, ``BEGIN_DATA``, …) continues with the
  previous table's type, keywords and fields; any other token is the new
  table's type line (X-Rite's ``LGOROWLENGTH 10`` files begin so).

What Argyll refuses is refused here too, with the file, line and what was
expected: a first token that is not a type line, data before any field,
a count of values that is not a whole number of sets, a ``NUMBER_OF_SETS``
that differs from the data, a string still open at the end of the file, and
(stricter than Argyll, which keeps partial data) a file that ends inside the
data format or the data.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from colorstation.errors import CGATSError

RESERVED = frozenset(
    {"NUMBER_OF_FIELDS", "BEGIN_DATA_FORMAT", "END_DATA_FORMAT", "NUMBER_OF_SETS", "BEGIN_DATA", "END_DATA", "KEYWORD"}
)
#: keywords that continue the previous table rather than name a new type (Argyll ``standard_kword``)
STANDARD_KEYWORDS = frozenset(
    {
        "ORIGINATOR",
        "DESCRIPTOR",
        "CREATED",
        "MANUFACTURER",
        "PROD_DATE",
        "SERIAL",
        "MATERIAL",
        "INSTRUMENTATION",
        "MEASUREMENT_SOURCE",
        "PRINT_CONDITIONS",
    }
)
_LINE_END = re.compile(r"\r\n|\r|\n")
# One lexical item: a line end, blanks, a comment, a token (bare text and "…" sections), an unclosed quote.
_SCAN = re.compile(
    r"""(?P<nl>\r\n|\r|\n)|(?P<blank>[^\S\r\n]+)|(?P<comment>\#[^\r\n]*)"""
    r"""|(?P<single>'(?:[^'\r\n]|'')*'(?=\s|\#|\Z))|(?P<token>(?:"(?:[^"]|"")*"|[^\s\#"]+)+)|(?P<open>")"""
)
_DOUBLE_QUOTED = re.compile(r'"((?:[^"]|"")*)"', re.DOTALL)


@dataclass(frozen=True)
class _Token:
    text: str
    quoted: bool
    line: int
    first: bool  # the first token of its line (Argyll: only these start header entries)
    raw: str  # as written, quotes included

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


def _tokenize(text: str, source: str) -> list[_Token]:
    """The file's tokens with their line numbers (a string's line is where it opens)."""
    tokens: list[_Token] = []
    pos, line, first = 0, 1, True
    while pos < len(text):
        m = _SCAN.match(text, pos)
        kind = m.lastgroup
        pos = m.end()
        if kind == "nl":
            line, first = line + 1, True
        elif kind == "token":
            raw = m.group()
            if q := _DOUBLE_QUOTED.fullmatch(raw):
                tokens.append(_Token(q.group(1).replace('""', '"'), True, line, first, raw))
            else:
                tokens.append(_Token(raw, False, line, first, raw))
            first = False
            line += len(_LINE_END.findall(raw))
        elif kind == "single":
            tokens.append(_Token(m.group()[1:-1].replace("''", "'"), True, line, first, m.group()))
            first = False
        elif kind == "open":
            raise _error("unterminated string", source, line, 'a closing " (the file ends inside the string)')
    return tokens


def _count(name: str, value: _Token | None, source: str, line: int) -> int:
    text = "" if value is None else value.text.strip()
    if not re.fullmatch(r"\d+", text):
        raise _error(f"{name} needs one count", source, line, f"{name} followed by a non-negative integer")
    return int(text)


class _Parser:
    """Argyll's reading states over the token stream (see the module docstring)."""

    def __init__(self, tokens: list[_Token], source: str):
        self.tokens, self.source, self.pos = tokens, source, 0
        self.tables: list[CGATSTable] = []

    def next(self) -> _Token | None:
        token = self.tokens[self.pos] if self.pos < len(self.tokens) else None
        self.pos += 1
        return token

    def value(self) -> _Token | None:
        """The value of a keyword: the next token, unless that starts a structural line."""
        token = self.tokens[self.pos] if self.pos < len(self.tokens) else None
        if token is None or (token.first and token.word in RESERVED):
            return None
        self.pos += 1
        return token

    def parse(self) -> list[CGATSTable]:
        expected_sets: tuple[int, int] | None = None  # (count, line) of NUMBER_OF_SETS
        while (token := self.next()) is not None:
            if not token.first:
                continue  # Argyll ignores what follows the first token of a line in the header
            word = token.word
            if word not in RESERVED and word not in STANDARD_KEYWORDS:
                table = CGATSTable(token.text, {}, [], [], self.source)
                expected_sets = None
            elif not self.tables:
                raise _error(
                    f"expected a file-type line, found {token.text!r}",
                    self.source,
                    token.line,
                    "a file-type identifier such as CTI3 or CGATS.17 as the first word",
                )
            else:  # a table without a type line inherits the previous one's type, keywords and fields
                last = self.tables[-1]
                table = CGATSTable(last.file_type, dict(last.keywords), list(last.fields), [], self.source)
                self.pos -= 1
            self.tables.append(table)
            expected_sets = self.table(table, token.line, expected_sets)
        if not self.tables:
            raise CGATSError(
                "file is empty", file=self.source, expected="a CGATS file starting with a type line such as CTI3"
            )
        return self.tables

    def table(self, table: CGATSTable, start: int, expected_sets):
        """Header, format and data of one table; returns the NUMBER_OF_SETS in force after it."""
        while (token := self.next()) is not None:
            if not token.first:
                continue
            word = token.word or ""
            if word == "BEGIN_DATA_FORMAT":
                table.fields[:] = self.format(token)
            elif word == "SAMPLE_ID" and not table.fields:  # a format without BEGIN_DATA_FORMAT (Argyll copes)
                self.pos -= 1
                table.fields[:] = self.format(token)
            elif word == "BEGIN_DATA":
                if not table.fields:
                    raise _error(
                        "BEGIN_DATA before the data format",
                        self.source,
                        token.line,
                        "BEGIN_DATA_FORMAT … END_DATA_FORMAT first",
                    )
                self.data(table, token, expected_sets)
                return expected_sets
            elif word == "NUMBER_OF_SETS":
                expected_sets = (_count(word, self.value(), self.source, token.line), token.line)
            elif word in ("NUMBER_OF_FIELDS", "KEYWORD"):
                self.value()  # informative only, as in Argyll
            elif word in ("END_DATA_FORMAT", "END_DATA"):
                continue  # a stray end marker: Argyll reads on
            elif word.startswith("BEGIN_") and (block := self.block(token)) is not None:
                table.keywords[token.text[6:].upper()] = block
            else:
                value = self.value()
                table.keywords[token.text.upper()] = "" if value is None else value.text
        if table.fields or len(self.tables) == 1:  # truncated, or a file without any data
            raise _error(f"table {table.file_type} ends before its data", self.source, start, "BEGIN_DATA … END_DATA")
        return expected_sets  # header-only trailing table: kept empty, as Argyll keeps it

    def block(self, begin: _Token) -> str | None:
        """Free text of ``BEGIN_NAME`` … ``END_NAME``; None (a plain keyword) without the END line."""
        end = "END_" + begin.text[6:].upper()
        for k in range(self.pos, len(self.tokens)):
            token = self.tokens[k]
            if token.first and token.word == end:
                text = " ".join(t.raw for t in self.tokens[self.pos : k])
                self.pos = k + 1
                return text
            if token.first and token.word in RESERVED:
                return None
        return None

    def format(self, begin: _Token) -> list[str]:
        fields: list[str] = []
        while (token := self.next()) is not None:
            word = token.word
            if word == "END_DATA_FORMAT":
                break
            if word == "BEGIN_DATA":  # no END_DATA_FORMAT: Argyll goes on with the data
                self.pos -= 1
                break
            if word in RESERVED:
                raise self._unclosed("DATA_FORMAT", begin, token)
            fields.append(token.text)
        else:
            raise self._unclosed("DATA_FORMAT", begin, None)
        if not fields:
            raise _error("data format lists no fields", self.source, begin.line, "at least one field name")
        return fields

    def _unclosed(self, block: str, begin: _Token, token: _Token | None) -> CGATSError:
        """The error for a ``BEGIN_<block>`` (``DATA``, ``DATA_FORMAT``) at ``begin`` that ``END_<block>``
        does not close: ``token`` is the reserved word met inside it, None the end of the file."""
        expected = f"END_{block} to close BEGIN_{block} of line {begin.line}"
        inside = block.lower().replace("_", " ")
        if token is None:
            return _error(f"file ends inside the {inside}", self.source, self.tokens[-1].line, expected)
        return _error(f"{token.text} inside the {inside}", self.source, token.line, expected)

    def data(self, table: CGATSTable, begin: _Token, expected_sets) -> None:
        values: list[_Token] = []
        while (token := self.next()) is not None:
            word = token.word
            if word == "END_DATA":
                break
            if word in RESERVED:
                raise self._unclosed("DATA", begin, token)
            values.append(token)
        else:
            raise self._unclosed("DATA", begin, None)
        n = len(table.fields)
        if len(values) % n:
            per_line: dict[int, int] = {}
            for v in values:
                per_line[v.line] = per_line.get(v.line, 0) + 1
            line, got = next(((k, c) for k, c in per_line.items() if c != n), (token.line, len(values) % n))
            raise _error(
                f"data set has {got} values ({len(values)} values in all are not a whole number of sets)",
                self.source,
                line,
                f"{n} values, one per field",
            )
        table.rows[:] = [[t.text for t in values[i : i + n]] for i in range(0, len(values), n)]
        table.lines[:] = [values[i].line for i in range(0, len(values), n)]
        if expected_sets is not None and expected_sets[0] != len(table.rows):
            raise _error(
                f"NUMBER_OF_SETS is {expected_sets[0]} but the data holds {len(table.rows)} sets",
                self.source,
                expected_sets[1],
                "NUMBER_OF_SETS equal to the number of data sets",
            )


def parse_cgats(text: str, source: str = "") -> list[CGATSTable]:
    """Parse CGATS text into its tables, by ArgyllCMS's reading rules (module docstring).

    Raises
    ------
    CGATSError
        Naming ``source`` and the line, on what Argyll refuses: no type line,
        a string open at the end of the file, data before the data format, a
        number of values that is not a whole number of sets, a set count
        differing from ``NUMBER_OF_SETS``; and on a file that ends inside the
        data format or the data.
    """
    return _Parser(_tokenize(text.removeprefix("\ufeff"), source), source).parse()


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
