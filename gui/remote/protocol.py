"""The tablet remote's JSON messages (Qt-free): the ``state`` the station pushes, the
commands a tablet sends, their validation and how they are applied to the model.

Server → tablet::

    {"type": "state", "scene": ..., "variants": [{"name", "swatch"}], "variant": ...,
     "out_of_gamut": ..., "out_of_gamut_modes": [...], "lightness_offset": ...,
     "lightness_offset_range": [lo, hi], "projectors": [...], "clients": n}
    {"type": "error", "message": "FIELD: what was wrong (expected ...)"}

Tablet → server::

    {"type": "set_variant", "variant": NAME}
    {"type": "set_options", "out_of_gamut": "black" | "nearest" | "clip", "lightness_offset": A_g}

docs/gui.md, section "Tablet remote", describes every field.
"""

from __future__ import annotations

import json
import math
import re
from dataclasses import dataclass

import numpy as np

from colorstation.colorimetry import XYZ_to_Lab
from colorstation.vocabulary import OUT_OF_GAMUT
from gui.model.imaging import Lab_to_sRGB8

COMMANDS = ("set_variant", "set_options")
OPTION_FIELDS = ("out_of_gamut", "lightness_offset")
LIGHTNESS_OFFSET_RANGE = (-50.0, 50.0)  # the desktop's A_g spin box (gui/views/review_panel.py)
EXAMPLE = '{"type": "set_variant", "variant": "sand"}'
MAX_MESSAGE = 256 * 1024  # bytes: a command is a few dozen; longer ones are refused before parsing
MAX_DIGITS = 20  # an integer with more digits is no offset; never turned into a Python int
MAX_FRAME = 16 * 1024 * 1024  # websocket frames up to this get an error reply; larger ones close (1009)
SHOWN = 40  # characters of a bad value repeated in an error reply


class ProtocolError(ValueError):
    """A tablet message that cannot be applied; ``str()`` is the error reply's message."""


@dataclass(frozen=True)
class Command:
    """A validated tablet command: ``kind`` one of :data:`COMMANDS`, ``fields`` its
    checked values (``variant`` for set_variant, the given :data:`OPTION_FIELDS` for set_options)."""

    kind: str
    fields: dict


def _fail(field: str, problem: str, expected: str) -> ProtocolError:
    return ProtocolError(f"{field}: {problem} (expected {expected})")


class _LongInteger(str):
    """An integer literal of more than :data:`MAX_DIGITS` digits, kept as its text."""

    def __repr__(self) -> str:
        return f"an integer of {len(self.lstrip('-'))} digits"


_LONG_DIGITS = re.compile(rf"\d{{{MAX_DIGITS + 1},}}")


def _integer(text: str) -> int | _LongInteger:
    return int(text) if len(text) <= MAX_DIGITS else _LongInteger(text)


def _show(value) -> str:
    """``repr(value)`` cut to :data:`SHOWN` characters: a huge string is not echoed back, and a
    list or object is named, not printed (its repr could recurse as deeply as it nests)."""
    if isinstance(value, (list, dict)):
        return f"a JSON {'list' if isinstance(value, list) else 'object'} of {len(value)} items"
    text = repr(value)
    return text if len(text) <= SHOWN else f"{text[:SHOWN]}… ({len(text)} characters)"


def parse_command(text: str | bytes, variants: list[str]) -> Command:
    """Check one tablet message.

    ``text`` is the raw websocket message; ``variants`` the variant names of the state
    last pushed (empty while no scene is loaded). Raises :class:`ProtocolError` naming
    the field and what was expected, for any input: a message over :data:`MAX_MESSAGE`
    bytes is refused before it is parsed, nesting deeper than the interpreter's recursion
    limit (about 1000) is caught as the parser reaches it, an integer of more than
    :data:`MAX_DIGITS` digits is never converted, and no field takes a list or an object."""
    size = len(text.encode() if isinstance(text, str) else text)
    if size > MAX_MESSAGE:
        raise _fail("message", f"{size} bytes", f"at most {MAX_MESSAGE} bytes, a JSON object such as {EXAMPLE}")
    try:
        if isinstance(text, bytes):  # a binary frame
            text = text.decode()
        # the hook costs a Python call per integer: only where a long one may be
        message = json.loads(text, parse_int=_integer) if _LONG_DIGITS.search(text) else json.loads(text)
    except RecursionError:  # raised by the C parser as it nests: no Python frames are left deep
        raise _fail("message", "nested too deeply", f"a flat JSON object such as {EXAMPLE}") from None
    except ValueError as exc:  # UnicodeDecodeError and JSONDecodeError are ValueErrors
        raise _fail("message", f"not JSON ({_show(str(exc))})", f"a JSON object such as {EXAMPLE}") from None
    if not isinstance(message, dict):
        raise _fail("message", f"a JSON {type(message).__name__}", f"a JSON object such as {EXAMPLE}")
    kind = message.get("type")
    if kind not in COMMANDS:
        problem = "missing" if kind is None else f"unknown {_show(kind)}"
        raise _fail("type", problem, " or ".join(COMMANDS))
    extra = sorted(set(message) - {"type"} - ({"variant"} if kind == "set_variant" else set(OPTION_FIELDS)))
    if extra:
        allowed = "variant" if kind == "set_variant" else ", ".join(OPTION_FIELDS)
        name = extra[0] if len(extra[0]) <= SHOWN else f"{extra[0][:SHOWN]}…"
        raise _fail(name, f"not a field of {kind}", f"only type and {allowed}")
    if kind == "set_variant":
        return Command(kind, {"variant": _variant(message.get("variant"), variants)})
    fields = {}
    if "out_of_gamut" in message:
        mode = message["out_of_gamut"]
        if not isinstance(mode, str) or mode not in OUT_OF_GAMUT.names:
            raise _fail("out_of_gamut", _show(mode), "one of " + ", ".join(OUT_OF_GAMUT.names))
        fields["out_of_gamut"] = mode
    if "lightness_offset" in message:
        fields["lightness_offset"] = _offset(message["lightness_offset"])
    if not fields:
        raise _fail("set_options", "no option given", "out_of_gamut and/or lightness_offset")
    return Command(kind, fields)


def _variant(name, variants: list[str]) -> str:
    if not isinstance(name, str):
        raise _fail("variant", "missing" if name is None else f"a {type(name).__name__}", "a variant name (string)")
    if not variants:
        raise _fail("variant", "no scene is loaded yet", "a scene on the station first")
    if name not in variants:
        raise _fail("variant", f"unknown {_show(name)}", "one of " + ", ".join(variants))
    return name


def _offset(value) -> float:
    lo, hi = LIGHTNESS_OFFSET_RANGE
    # bool is an int in Python, but true/false from a tablet is a bug, not an offset
    # an int of up to MAX_DIGITS digits converts to float exactly enough; longer ones stay text
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(float(value)):
        raise _fail("lightness_offset", _show(value), f"a number (ΔL*) from {lo:g} to {hi:g}")
    if not lo <= value <= hi:
        raise _fail("lightness_offset", f"{value:g} out of range", f"{lo:g} … {hi:g}")
    return float(value)


def apply_command(model, command: Command) -> None:
    """Apply ``command`` with the :class:`gui.model.review.StationModel` setters (UI thread only);
    they raise ``ColorstationError`` if it no longer fits (e.g. another scene was opened)."""
    if command.kind == "set_variant":
        model.set_variant(command.fields["variant"])
    else:
        model.set_options(**command.fields)


def variant_swatches(scene) -> dict[str, str]:
    """``#rrggbb`` per variant of ``scene`` (a :class:`colorstation.scene.Scene`): the sRGB
    approximation of the desired colour of the variant's first material, as the review
    monitor shows it."""
    XYZ_n = scene.white.XYZ_n
    swatches = {}
    for name in scene.variants:
        desired = scene.desired_XYZ(name)
        Lab = XYZ_to_Lab(np.asarray(next(iter(desired.values()))), XYZ_n)
        r, g, b = (int(c) for c in Lab_to_sRGB8(Lab, XYZ_n))
        swatches[name] = f"#{r:02x}{g:02x}{b:02x}"
    return swatches


def _round(value: float | None, digits: int) -> float | None:
    return None if value is None else round(float(value), digits)


def projector_state(model, name: str) -> dict:
    """One projector's figures from the frame on screen (None until one is solved): ``in_gamut``
    share 0…1, ``fallback_delta_E`` mean / p95 / max of the out-of-gamut pixels, the overlay
    and full-image rates (fps) and ``status`` (solving / ready / live / tracking lost)."""
    state = model.projectors[name]
    solved = state.display_frame()
    stats = None if solved is None else solved.stats
    status = state.status()
    de = None if stats is None else stats["fallback_delta_E"]
    return {
        "name": name,
        "status": status,
        "in_gamut": None if stats is None else _round(stats["in_gamut_fraction"], 4),
        "fallback_delta_E": None if de is None else {k: _round(de[k], 2) for k in ("mean", "p95", "max")},
        "overlay_fps": round(model.overlay_rate(name), 1),
        "image_fps": round(model.rate(name, "full"), 1),
    }


def state_message(model, swatches: dict[str, str]) -> dict:
    """The ``state`` message of ``model`` (a StationModel, read on the UI thread);
    ``swatches`` from :func:`variant_swatches` of its scene. The server adds ``clients``."""
    scene = model.scene
    return {
        "type": "state",
        "scene": None if scene is None else scene.name,
        "variants": [] if scene is None else [{"name": v, "swatch": swatches.get(v)} for v in scene.variants],
        "variant": model.variant,
        "out_of_gamut": model.options.out_of_gamut,
        "out_of_gamut_modes": list(OUT_OF_GAMUT.names),
        "lightness_offset": model.options.lightness_offset,
        "lightness_offset_range": list(LIGHTNESS_OFFSET_RANGE),
        "projectors": [projector_state(model, name) for name in model.projectors],
    }


def error_message(message: str) -> str:
    """The JSON text of an ``error`` reply."""
    return json.dumps({"type": "error", "message": message})
