"""The instrument registry: model names, labels and where each driver lives.

Pure data without numpy, so that the command line can offer the model names
(``--model``, ``--instrument``) without importing any driver or the maths.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass
from typing import TYPE_CHECKING

from colorstation.errors import InstrumentError

if TYPE_CHECKING:
    from colorstation.instruments.base import Instrument


@dataclass(frozen=True)
class ModelInfo:
    """One entry of the registry: where the driver lives and what it is."""

    name: str
    label: str
    module: str
    cls: str
    port_help: str


MODELS: dict[str, ModelInfo] = {
    info.name: info
    for info in (
        ModelInfo(
            "pr655",
            "Photo Research PR-655",
            "colorstation.instruments.pr6xx",
            "PR655",
            "serial device (USB CDC), e.g. /dev/ttyACM0 or COM3",
        ),
        ModelInfo(
            "pr670",
            "Photo Research PR-670",
            "colorstation.instruments.pr6xx",
            "PR670",
            "serial device (USB CDC), e.g. /dev/ttyACM0 or COM3",
        ),
        ModelInfo(
            "cs2000",
            "Konica Minolta CS-2000/2000A",
            "colorstation.instruments.cs2000",
            "CS2000",
            "serial device (USB virtual COM or RS-232C), e.g. /dev/ttyUSB0",
        ),
        ModelInfo(
            "specbos",
            "JETI specbos 1211",
            "colorstation.instruments.specbos",
            "Specbos",
            "serial device (FTDI USB-serial), e.g. /dev/ttyUSB0",
        ),
        ModelInfo(
            "spotread",
            "ArgyllCMS spotread",
            "colorstation.instruments.spotread",
            "Spotread",
            "spotread's port number from `spotread -?` (1, 2, …)",
        ),
    )
}


def model_info(model: str) -> ModelInfo:
    """Registry entry of ``model``; InstrumentError naming the known models otherwise."""
    try:
        return MODELS[model]
    except KeyError:
        raise InstrumentError(f"unknown instrument model {model!r}", expected="one of " + ", ".join(MODELS)) from None


def open_instrument(model: str, port: str, *, timeout_s: float | None = None, **options) -> Instrument:
    """Create (not yet connect) the driver for ``model`` on ``port``.

    Parameters
    ----------
    model : str
        A key of :data:`MODELS`.
    port : str
        Serial device path or pyserial URL (spotread: its port number).
    timeout_s : float, optional
        Longest wait for a measurement reply, seconds (default: the model's).
    **options
        Driver keywords (e.g. ``char_gap_s`` for the PR-6xx, ``executable``
        for spotread, ``baudrate``).
    """
    info = model_info(model)
    cls = getattr(importlib.import_module(info.module), info.cls)
    return cls(port, timeout_s=timeout_s, **options)
