"""What the session dialogs' tests share (LUT and uniformity measurement, ΔE validation):
waiting for a session to end and reading what its journal recorded."""

from __future__ import annotations

import json
from pathlib import Path


def wait_until_idle(qtbot, window, timeout_ms: int = 120_000) -> None:
    """Run the Qt loop until ``window``'s session has ended and Start is enabled again (a hang guard:
    a simulated validation takes 20 s and more on two busy cores)."""
    qtbot.waitUntil(
        lambda: window.worker is not None and not window.running() and window.start_button.isEnabled(),
        timeout=timeout_ms,
    )


def journal_readings(directory: str | Path) -> list[dict]:
    """The ``reading`` records of ``directory/journal.jsonl``, in the order they were written."""
    lines = (Path(directory) / "journal.jsonl").read_text().splitlines()
    return [r for r in map(json.loads, lines) if r["type"] == "reading"]
