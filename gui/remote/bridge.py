"""The Qt side of the tablet remote: the bridge between the server thread and the model,
and the View → Tablet remote… dialog.

Tablet commands arrive on the server thread and cross to the UI thread through a
queued Qt signal, where the model's own setters apply them; model changes on the UI
thread become ``state`` messages the server sends (:meth:`gui.remote.server.RemoteServer.publish`).
"""

from __future__ import annotations

from PyQt6.QtCore import QObject, QTimer, pyqtSignal
from PyQt6.QtWidgets import QInputDialog, QMessageBox

from colorstation.errors import ColorstationError
from gui.remote.protocol import Command, apply_command, state_message, variant_swatches
from gui.remote.server import DEFAULT_PORT, RemoteError, RemoteServer, parse_address

STATE_MS = 500  # frame statistics and rates reach the tablets at most twice a second


class RemoteBridge(QObject):
    """Serves the tablet remote for ``model`` (a :class:`gui.model.review.StationModel`) on
    ``address`` (``"HOST:PORT"``, empty host: all interfaces); ``parent`` owns it (the
    main window). Raises :class:`gui.remote.server.RemoteError` if the server cannot start.
    ``clients(n)`` is emitted on the UI thread when the number of tablets changes."""

    command = pyqtSignal(object, object)  # (client, Command), emitted on the server thread
    clients = pyqtSignal(int)

    def __init__(self, model, address: str, parent=None):
        super().__init__(parent)
        self.model = model
        host, port = parse_address(address)
        # the bridge lives on the UI thread, so both signals are queued to it from the server's
        self.command.connect(self._apply)
        self.connected = 0  # tablets connected, as last reported by the server
        self.clients.connect(self._count)
        self.server = RemoteServer(host, port, self.command.emit, self.clients.emit)
        self._station = None
        self._swatches: dict[str, str] = {}
        self._last: dict | None = None
        self.server.start()
        self._events = (model.events.station, model.events.variant, model.events.options, model.events.tracking)
        for event in self._events:
            event.connect(self._changed)
        self.timer = QTimer(self, interval=STATE_MS)
        self.timer.timeout.connect(self.push)
        self.timer.start()
        self.push()

    @property
    def url(self) -> str:
        return self.server.url

    def push(self) -> None:
        """Send the model's state to the tablets if it differs from the last one sent."""
        if self.model.station is not self._station:
            self._station = self.model.station
            self._swatches = {} if self._station is None else variant_swatches(self._station.scene)
        state = state_message(self.model, self._swatches)
        if state != self._last:
            self._last = state
            self.server.publish(state)

    def stop(self) -> None:
        """Stop pushing and shut the server down (idempotent)."""
        self.timer.stop()
        for event in self._events:
            event.disconnect(self._changed)
        self.server.stop()

    def _changed(self, *_) -> None:
        self.push()

    def _count(self, n: int) -> None:
        self.connected = n

    def _apply(self, client, command: Command) -> None:
        try:
            apply_command(self.model, command)
        except ColorstationError as exc:  # e.g. another scene was opened since the tablet's state
            self.server.send_error(client, str(exc))


def remote_dialog(window) -> None:
    """View → Tablet remote…: start the remote on an address the user gives (default
    ``:8765``) unless it runs, then show its URL. ``window`` is the :class:`gui.app.MainWindow`."""
    if window.remote is None:
        address, ok = QInputDialog.getText(
            window,
            "Tablet remote",
            "Listen on HOST:PORT (no host: every interface of this machine)",
            text=f":{DEFAULT_PORT}",
        )
        if not ok:
            return
        try:
            window.start_remote(address)
        except RemoteError as exc:
            QMessageBox.warning(window, "Tablet remote", str(exc))
            return
    remote = window.remote
    QMessageBox.information(
        window,
        "Tablet remote",
        f"Open {remote.url} on the tablet (same network).\n{remote.connected} tablet(s) connected.\n\n"
        "The remote has no authentication: run it on the review room's network only.",
    )
