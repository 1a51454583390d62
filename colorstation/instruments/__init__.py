"""Spectroradiometers: typed readings, drivers and simulated instruments.

``open_instrument(model, port)`` gives a driver from the registry
(:data:`MODELS`); drivers are imported only when asked for, and nothing
touches a port at import time.
"""

from colorstation.instruments.base import (
    MODELS,
    Instrument,
    InstrumentDisconnected,
    InstrumentProtocolError,
    InstrumentReportedError,
    InstrumentTimeout,
    Reading,
    model_info,
    open_instrument,
)

__all__ = [
    "MODELS",
    "Instrument",
    "InstrumentDisconnected",
    "InstrumentProtocolError",
    "InstrumentReportedError",
    "InstrumentTimeout",
    "Reading",
    "model_info",
    "open_instrument",
]
