"""One vocabulary: every name a user picks from, declared and validated in one place.

The CLI's choices, :class:`colorstation.solve.frame.SolveOptions`, the app's
menus, the tablet remote and the validation report all read these
registries, so a name means one thing everywhere.

>>> OUT_OF_GAMUT.validate("clip")
'clip'
>>> DELTA_E.validate("de2000")
'CIE 2000'
>>> SOLVE_METHODS.names
('lut', 'matrix', 'none')
"""

from __future__ import annotations

from dataclasses import dataclass, field

from colorstation.errors import ColorstationError


@dataclass(frozen=True)
class Choice:
    """One name of a registry: ``name`` as typed, ``label`` for a UI, ``description`` for help texts."""

    name: str
    label: str
    description: str = ""


@dataclass(frozen=True)
class Registry:
    """The names of one kind of choice, in display order, with accepted aliases (alias → name)."""

    what: str
    key: str
    choices: tuple[Choice, ...]
    aliases: dict[str, str] = field(default_factory=dict)

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(c.name for c in self.choices)

    def __contains__(self, name: object) -> bool:
        return name in self.names or name in self.aliases

    def __iter__(self):
        return iter(self.names)

    def label(self, name: str) -> str:
        return self.choice(name).label

    def choice(self, name: str) -> Choice:
        name = self.validate(name)
        return next(c for c in self.choices if c.name == name)

    def code(self, name: str) -> int:
        """The position of ``name``: the integer a numba kernel takes for it."""
        return self.names.index(self.validate(name))

    def validate(self, name: str, *, key: str | None = None, file=None, error=ColorstationError) -> str:
        """``name`` (or the name an alias stands for); an ``error`` (a :class:`ColorstationError`
        subclass) naming ``key`` otherwise."""
        if name in self.names:
            return name
        if name in self.aliases:
            return self.aliases[name]
        raise error(f"unknown {self.what} {name!r}", file=file, key=key or self.key, expected=" | ".join(self.names))


DELTA_E = Registry(
    "ΔE metric",
    "--metric",
    (
        Choice("CIE 1976", "ΔE*76", "CIE 1976 ΔE*ab: Euclidean distance in CIELAB"),
        Choice("CIE 2000", "ΔE00", "CIEDE2000"),
    ),
    aliases={"de76": "CIE 1976", "de2000": "CIE 2000", "CIE76": "CIE 1976", "CIE2000": "CIE 2000"},
)
"""ΔE formulas of the fallback, the reported ΔE and the validation report (short names ``de76``, ``de2000``)."""

OUT_OF_GAMUT = Registry(
    "out-of-gamut mode",
    "--out-of-gamut",
    (
        Choice("black", "Black", "drive black where the colour is out of gamut (the paper's option)"),
        Choice("clip", "Clip", "the last in-gamut colour on the line from the pixel's black to the target"),
        Choice("nearest", "Nearest ΔE", "the reproducible colour nearest on the object (eq. 14)"),
    ),
)

SOLVE_METHODS = Registry(
    "method",
    "--method",
    (
        Choice("lut", "Spectral 3D LUT", "the paper's method: exact inversion of the transported LUT"),
        Choice("matrix", "Colour-mixing matrix", "the paper's baseline (eq. 11–13)"),
        Choice("none", "Uncompensated", "the LUT as measured, ignoring pose, material and ambient"),
    ),
)

SPLIT_METHODS = Registry(
    "split method",
    "--split-method",
    (
        Choice("search", "Constrained search", "the drive pair nearest mid-range that reproduces the colour"),
        Choice("greedy", "Greedy (paper)", "the paper's greedy split (eq. 19–23)"),
    ),
)

BACKENDS = Registry(
    "inversion backend",
    "--backend",
    (
        Choice("numba", "CPU (numba)", "parallel CPU kernels"),
        Choice("opencl", "OpenCL", "the OpenCL kernel (invert.cl) on the first device found"),
        Choice("numpy", "numpy reference", "the brute-force reference (slow)"),
    ),
)
