"""Registration points CSV (docs/formats.md "Registration points"): ``name,u,v,x,y,z``.

One file is one projector pose: the pixel ``(u, v)`` where the operator put
the cross-hair on fiducial ``name`` at ``(x, y, z)`` (scene units). Columns
may come in any order; extra columns are ignored with a warning naming the
nearest expected one. Every error names the file, line and column.
"""

from __future__ import annotations

import csv
import difflib
import math
import warnings
from pathlib import Path

import numpy as np

from colorstation.errors import RegistrationError
from colorstation.register.fit import PointSet

COLUMNS = ("name", "u", "v", "x", "y", "z")


class PointsWarning(UserWarning):
    """A points file holds something that is ignored (an unknown column)."""


def read_points(path: str | Path) -> PointSet:
    """Read a points CSV into a :class:`~colorstation.register.fit.PointSet` labelled by the file's stem.

    Raises
    ------
    RegistrationError
        Missing file, missing column, a value that is not a finite number,
        an empty name, a repeated name, or no data row.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8-sig")
    except FileNotFoundError:
        raise RegistrationError("file not found", file=path, expected="a points CSV name,u,v,x,y,z") from None
    except (UnicodeDecodeError, IsADirectoryError) as exc:
        raise RegistrationError(f"not a text file: {exc}", file=path, expected="a points CSV name,u,v,x,y,z") from None
    rows = [(n, r) for n, r in enumerate(csv.reader(text.splitlines()), start=1) if any(c.strip() for c in r)]
    if not rows:
        raise RegistrationError("empty file", file=path, expected="a header name,u,v,x,y,z and one line per fiducial")
    header_line, header = rows[0]
    header = [h.strip().lower() for h in header]
    for col in COLUMNS:
        if col not in header:
            raise RegistrationError(
                f"no column {col!r} in the header {','.join(header)}",
                file=path,
                key=f"line {header_line}",
                expected="the header name,u,v,x,y,z",
            )
    for extra in (h for h in header if h not in COLUMNS):
        near = difflib.get_close_matches(extra, COLUMNS, n=1)
        hint = f"; did you mean {near[0]!r}?" if near else ""
        warnings.warn(f"{path}: column {extra!r} is ignored{hint}", PointsWarning, stacklevel=2)
    index = {col: header.index(col) for col in COLUMNS}
    names, values, lines = [], [], {}
    for line, row in rows[1:]:
        if len(row) < len(header):
            raise RegistrationError(
                f"{len(row)} values, the header has {len(header)}",
                file=path,
                key=f"line {line}",
                expected="name,u,v,x,y,z",
            )
        name = row[index["name"]].strip()
        if not name:
            raise RegistrationError(
                "empty name", file=path, key=f"line {line}, column name", expected="a fiducial name"
            )
        if name in lines:
            raise RegistrationError(
                f"fiducial {name!r} again (first on line {lines[name]})",
                file=path,
                key=f"line {line}, column name",
                expected="each fiducial once per file",
            )
        lines[name] = line
        numbers = []
        for col in COLUMNS[1:]:
            cell = row[index[col]].strip()
            try:
                value = float(cell)
            except ValueError:
                value = math.nan
            if not math.isfinite(value):
                raise RegistrationError(
                    f"{cell!r} is not a number",
                    file=path,
                    key=f"line {line}, column {col}",
                    expected="a finite number" + (" (pixels)" if col in "uv" else " (scene units)"),
                )
            numbers.append(value)
        names.append(name)
        values.append(numbers)
    if not names:
        raise RegistrationError("no fiducial lines", file=path, expected="one line name,u,v,x,y,z per fiducial")
    values = np.array(values, dtype=np.float64)
    return PointSet(path.stem, tuple(names), values[:, :2], values[:, 2:], str(path))


def write_points(path: str | Path, names, uv, xyz) -> None:
    """Write placements (n,), (n, 2) px, (n, 3) scene units as a points CSV."""
    uv = np.asarray(uv, dtype=np.float64).reshape(-1, 2)
    xyz = np.asarray(xyz, dtype=np.float64).reshape(-1, 3)
    lines = [",".join(COLUMNS)]
    lines += [
        f"{n},{p[0]:.3f},{p[1]:.3f},{q[0]:.6f},{q[1]:.6f},{q[2]:.6f}" for n, p, q in zip(names, uv, xyz, strict=True)
    ]
    Path(path).write_text("\n".join(lines) + "\n")
