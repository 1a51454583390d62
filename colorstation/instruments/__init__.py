"""Spectroradiometers: typed readings, drivers and simulated instruments.

``open_instrument(model, port)`` gives a driver from the registry
(:data:`MODELS`); drivers are imported only when asked for, and nothing
touches a port at import time. The names below are loaded on first use, so
that the registry (``instruments.models``) can be read without numpy.
"""

from __future__ import annotations

import importlib

_EXPORTS = {
    "MODELS": "models",
    "model_info": "models",
    "open_instrument": "models",
    "Instrument": "base",
    "InstrumentDisconnected": "base",
    "InstrumentProtocolError": "base",
    "InstrumentReportedError": "base",
    "InstrumentTimeout": "base",
    "Reading": "base",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str):
    if name not in _EXPORTS:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return getattr(importlib.import_module(f"{__name__}.{_EXPORTS[name]}"), name)


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_EXPORTS))
