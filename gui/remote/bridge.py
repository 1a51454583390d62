"""The Qt side of the tablet remote: the bridge between the server thread and the model
(the View → Tablet remote… dialog is :mod:`gui.remote.dialog`).

Tablet commands arrive on the server thread and cross to the UI thread through a
queued Qt signal, where the model's own setters apply them; model changes on the UI
thread become ``state`` messages the server sends (:meth:`gui.remote.server.RemoteServer.publish`).
"""

from __future__ import annotations

import os

from PyQt6.QtCore import QObject, QTimer, pyqtSignal

from colorstation.errors import ColorstationError
from gui.remote.pairing import Pairing, PairingError
from gui.remote.protocol import Command, apply_command, state_message, variant_swatches
from gui.remote.server import ALL_INTERFACES, RemoteError, RemoteServer, lan_address, parse_address

STATE_MS = 500  # frame statistics and rates reach the tablets at most twice a second
TOKEN_ENV = "COLORSTATION_REMOTE_TOKEN"  # the user's pinned pairing token, where --remote-token is not given


def pairing_for(token: str | None) -> Pairing:
    """The :class:`~gui.remote.pairing.Pairing` of a session: pinned to ``token``, else to
    ``$COLORSTATION_REMOTE_TOKEN``, else a random token; raises :class:`RemoteError` for a
    pinned token too weak to use."""
    key = "--remote-token" if token is not None else TOKEN_ENV
    token = token if token is not None else os.environ.get(TOKEN_ENV) or None
    try:
        return Pairing(token)
    except PairingError as exc:
        raise RemoteError(str(exc), key=key, expected="a longer token") from None


class RemoteBridge(QObject):
    """Serves the tablet remote for ``model`` (a :class:`gui.model.review.StationModel`) on
    ``address`` (``"HOST:PORT"``, empty host: the LAN address); ``parent`` owns it (the
    main window); ``token`` pins the pairing token (:func:`pairing_for`); ``tls`` serves
    https/wss with the self-signed certificate of :mod:`gui.remote.tls` (``tls_folder``:
    where it is kept, default the user's configuration folder). Raises
    :class:`gui.remote.server.RemoteError` if the server cannot start. ``clients(n)`` is
    emitted on the UI thread when the connected or paired tablets change."""

    command = pyqtSignal(object, object)  # (client, Command), emitted on the server thread
    clients = pyqtSignal(int)

    def __init__(self, model, address: str, parent=None, token: str | None = None, tls: bool = False, tls_folder=None):
        super().__init__(parent)
        self.model = model
        host, port = parse_address(address)
        pairing = pairing_for(token)
        self.fingerprint: str | None = None
        context = None
        if tls:
            from gui.remote import tls as remote_tls

            cert, key = remote_tls.certificate(lan_address() if host in ("", *ALL_INTERFACES) else host, tls_folder)
            context = remote_tls.server_context(cert, key)
            self.fingerprint = remote_tls.fingerprint(cert)
        # the bridge lives on the UI thread, so both signals are queued to it from the server's
        self.command.connect(self._apply)
        self.connected = 0  # tablets connected, as last reported by the server
        self.clients.connect(self._count)
        self.server = RemoteServer(host, port, self.command.emit, self.clients.emit, pairing=pairing, tls=context)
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
        """The pairing URL (with the token) to open on a tablet."""
        return self.server.url

    @property
    def address(self) -> str:
        """The page's URL without the token."""
        return self.server.address

    def revoke(self, tablet_id: str) -> None:
        """Revoke a paired tablet: its token stops working and its connections close."""
        self.server.revoke(tablet_id)

    def renew(self) -> None:
        """A new pairing token (not for a pinned one); paired tablets stay paired."""
        self.server.pairing.renew()
        self.clients.emit(self.connected)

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
