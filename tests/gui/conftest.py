"""Fixtures of the tablet remote's tests (test_gui_remote, test_remote_pairing)."""

from __future__ import annotations

import pytest

from gui.model.review import StationModel
from gui.remote.bridge import RemoteBridge


@pytest.fixture
def bridge(qtbot):
    """A RemoteBridge on a free local port over a painted fake station; stopped, and checked
    to be stopped, after the test."""
    from test_gui_remote import painted_station

    model = StationModel()
    model.set_station(painted_station())
    bridge = RemoteBridge(model, "127.0.0.1:0")
    yield bridge
    bridge.stop()
    assert not bridge.server.running
