"""View → Tablet remote…: start the remote, show its pairing URL as text and QR code (the
``qrcode`` package), list the paired tablets and revoke them, renew the pairing token."""

from __future__ import annotations

import time

import qrcode
from PyQt6.QtCore import Qt
from PyQt6.QtGui import QColor, QImage, QPixmap
from PyQt6.QtWidgets import (
    QDialog,
    QHBoxLayout,
    QInputDialog,
    QLabel,
    QMessageBox,
    QPushButton,
    QTreeWidget,
    QTreeWidgetItem,
    QVBoxLayout,
)

from gui.remote.server import DEFAULT_PORT, RemoteError, lan_address

QR_MODULE_PX = 6  # screen pixels per QR module: a phone camera reads it from a metre away
COLUMNS = ("Tablet", "Address", "Paired", "Connections", "Browser")


def qr_image(text: str, module: int = QR_MODULE_PX) -> QImage:
    """The QR code of ``text``, black on white, ``module`` pixels per module, with a quiet zone."""
    code = qrcode.QRCode(border=4, error_correction=qrcode.constants.ERROR_CORRECT_M)
    code.add_data(text)
    code.make(fit=True)
    matrix = code.get_matrix()
    image = QImage(len(matrix), len(matrix), QImage.Format.Format_RGB32)
    image.fill(QColor("white"))
    black = QColor("black").rgb()
    for y, row in enumerate(matrix):
        for x, dark in enumerate(row):
            if dark:
                image.setPixel(x, y, black)
    return image.scaled(len(matrix) * module, len(matrix) * module)


class RemoteDialog(QDialog):
    """The running remote of ``window`` (a :class:`gui.app.MainWindow`): pairing URL and QR code,
    certificate fingerprint with TLS, the paired tablets with Revoke, New pairing code."""

    def __init__(self, window):
        super().__init__(window)
        self.setWindowTitle("Tablet remote")
        self.bridge = window.remote
        self.qr = QLabel(alignment=Qt.AlignmentFlag.AlignCenter)
        self.url = QLabel(textInteractionFlags=Qt.TextInteractionFlag.TextSelectableByMouse)
        self.note = QLabel(wordWrap=True)
        self.tablets = QTreeWidget(columnCount=len(COLUMNS), rootIsDecorated=False)
        self.tablets.setHeaderLabels(COLUMNS)
        self.revoke_button = QPushButton("Revoke")
        self.revoke_button.clicked.connect(self.revoke)
        self.renew_button = QPushButton("New pairing code")
        self.renew_button.clicked.connect(self.bridge.renew)
        self.renew_button.setEnabled(not self.bridge.server.pairing.pinned)
        close = QPushButton("Close")
        close.clicked.connect(self.close)
        buttons = QHBoxLayout()
        for button in (self.revoke_button, self.renew_button):
            buttons.addWidget(button)
        buttons.addStretch(1)
        buttons.addWidget(close)
        layout = QVBoxLayout(self)
        for widget in (self.qr, self.url, self.note, QLabel("Paired tablets"), self.tablets):
            layout.addWidget(widget)
        layout.addLayout(buttons)
        self.bridge.clients.connect(self.refresh)
        self._listening = True
        self.tablets.itemSelectionChanged.connect(self._selection)
        self.refresh()

    def refresh(self, *_) -> None:
        """Show the current pairing URL and tablets (the token may have been renewed)."""
        url = self.bridge.url
        self.qr.setPixmap(QPixmap.fromImage(qr_image(url)))
        self.url.setText(url)
        pairing = self.bridge.server.pairing
        lines = ["Scan the code or open the URL on the tablet (same network)."]
        if self.bridge.fingerprint:
            lines.append(f"TLS certificate SHA-256: {self.bridge.fingerprint}")
        else:
            lines.append("Not encrypted (--remote-tls encrypts): use the review room's network only.")
        if pairing.pinned:
            lines.append("The pairing token is pinned: a revoked tablet that kept the URL can pair again.")
        self.note.setText("\n".join(lines))
        selected = {item.text(0) for item in self.tablets.selectedItems()}
        self.tablets.clear()
        for tablet, connections in self.bridge.server.tablets():
            paired = time.strftime("%H:%M:%S", time.localtime(tablet.paired_at))
            kind = "" if tablet.token is not None else " (pairing token)"
            item = QTreeWidgetItem(
                [tablet.id, tablet.address, paired, f"{connections}{kind}", tablet.agent[:60] or "—"]
            )
            self.tablets.addTopLevelItem(item)
            item.setSelected(tablet.id in selected)
        self._selection()

    def _selection(self) -> None:
        self.revoke_button.setEnabled(bool(self.tablets.selectedItems()))

    def revoke(self) -> None:
        """Revoke the selected tablets."""
        for item in self.tablets.selectedItems():
            self.bridge.revoke(item.text(0))

    def closeEvent(self, event) -> None:
        if self._listening:  # a dialog may be closed twice (the window's close, then its own)
            self.bridge.clients.disconnect(self.refresh)
            self._listening = False
        super().closeEvent(event)


def remote_dialog(window) -> RemoteDialog | None:
    """View → Tablet remote…: start the remote on an address the user gives (default this
    machine's LAN address, port 8765) unless it runs, then show the :class:`RemoteDialog`."""
    if window.remote is None:
        address, ok = QInputDialog.getText(
            window,
            "Tablet remote",
            "Listen on HOST:PORT (0.0.0.0: every interface of this machine)",
            text=f"{lan_address()}:{DEFAULT_PORT}",
        )
        if not ok:
            return None
        try:
            window.start_remote(address)
        except RemoteError as exc:
            QMessageBox.warning(window, "Tablet remote", str(exc))
            return None
    dialog = RemoteDialog(window)
    dialog.setAttribute(Qt.WidgetAttribute.WA_DeleteOnClose)
    dialog.show()
    return dialog
