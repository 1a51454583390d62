"""What the serial drivers (PR-6xx, CS-2000, specbos) share: the port, the timeout cap and the
open transport, opened for a bounded connect and released with a best-effort goodbye."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager

from colorstation.errors import InstrumentError
from colorstation.instruments.base import Instrument
from colorstation.instruments.serial_link import PortSettings, SerialTransport, exchange_limit


class SerialInstrument(Instrument):
    """An instrument behind a :class:`SerialTransport`; subclasses set ``port`` and ``timeout_s``
    (s, or None for the model's defaults) and start with ``transport = None``."""

    port: str
    timeout_s: float | None
    transport: SerialTransport | None

    def _wait(self, default_s: float) -> float:
        """A command's timeout (s): the model's ``default_s``, capped by the user's ``timeout_s``."""
        return default_s if self.timeout_s is None else min(default_s, self.timeout_s)

    def _require(self) -> SerialTransport:
        if self.transport is None:
            raise InstrumentError(
                f"{self.label} on {self.port} is not connected", expected="connect() (or a with-block) before measure()"
            )
        return self.transport

    @contextmanager
    def _connecting(self, settings: PortSettings, default_limit_s: float, what: str) -> Iterator[float]:
        """Open the port and bound the block to one exchange limit (s, yielded: the model's
        ``default_limit_s`` or the user's timeout); on any failure the port is closed again."""
        self.transport = SerialTransport(self.port, settings, name=f"{self.label} on {self.port}")
        try:
            limit = exchange_limit(default_limit_s, self.timeout_s)
            with self.transport.bounded(limit, what):
                yield limit
        except BaseException:
            self.transport.close()
            self.transport = None
            raise

    def _leave_remote(self) -> None:
        """Tell the instrument the session ends (an :class:`InstrumentError` here is ignored)."""

    def close(self) -> None:
        if self.transport is None:
            return
        try:
            self._leave_remote()
        except InstrumentError:
            pass
        finally:
            self.transport.close()
            self.transport = None
