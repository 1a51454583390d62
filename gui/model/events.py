"""Change notifications of the Qt-free models (napari style) and a rate meter.

An :class:`Event` calls its callbacks in order with the new value or the
name of what changed; :class:`Events` is a namespace of them, one per field.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable
from typing import Any


class Event:
    """A change notification; ``emit(*args)`` calls every connected callback in order."""

    def __init__(self, name: str):
        self.name = name
        self._callbacks: list[Callable[..., Any]] = []

    def connect(self, callback: Callable[..., Any]) -> Callable[..., Any]:
        if callback not in self._callbacks:
            self._callbacks.append(callback)
        return callback

    def disconnect(self, callback: Callable[..., Any]) -> None:
        if callback in self._callbacks:
            self._callbacks.remove(callback)

    def emit(self, *args) -> None:
        for callback in list(self._callbacks):
            callback(*args)


class Events:
    """A namespace of :class:`Event` objects, one per name."""

    def __init__(self, *names: str):
        for name in names:
            setattr(self, name, Event(name))


class RateMeter:
    """Events per second over a sliding window (0 after ``window_s`` of silence)."""

    def __init__(self, window_s: float = 1.0):
        self.window_s = window_s
        self._times: deque[float] = deque()

    def tick(self, now: float) -> None:
        self._times.append(now)
        self._prune(now)

    def rate(self, now: float) -> float:
        self._prune(now)
        if len(self._times) < 2:
            return 0.0
        span = self._times[-1] - self._times[0]
        return (len(self._times) - 1) / span if span > 0 else 0.0

    def _prune(self, now: float) -> None:
        while self._times and now - self._times[0] > self.window_s:
            self._times.popleft()
