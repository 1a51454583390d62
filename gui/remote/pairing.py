"""Who may drive the station from a tablet (Qt-free): the pairing token, the tablets paired
with it, and the Origin check of a websocket handshake.

The station shows a URL (and its QR code) holding the **pairing token** ``T``: random per
session (:func:`secrets.token_urlsafe`) unless the user pins one. Opening it, the page
exchanges ``T`` for a **tablet token** of its own (``POST /pair?token=T``) and uses that
for its websocket; the operator sees every paired tablet and can revoke one, which
invalidates its tablet token (the server closes its connections). A client may also open
the websocket with ``T`` itself (``/ws?token=T``, the contract); it then counts as a tablet
of its own for as long as it is connected. Tokens are compared in constant time
(:func:`hmac.compare_digest`).
"""

from __future__ import annotations

import hmac
import ipaddress
import re
import secrets
import socket
import threading
import time
from dataclasses import dataclass, field

TOKEN_BYTES = 18  # 24 URL-safe characters, 144 bits
MIN_PINNED = 12  # characters; a short pinned token could be guessed over the network
TOKEN_CHARS = re.compile(r"[A-Za-z0-9_\-]+")


class PairingError(ValueError):
    """A pinned token that cannot be used (too short, characters a URL would mangle)."""


def check_pinned(token: str) -> str:
    """``token`` if it may be pinned: at least :data:`MIN_PINNED` URL-safe characters
    (letters, digits, ``-``, ``_``); raises :class:`PairingError` otherwise."""
    if len(token) < MIN_PINNED or not TOKEN_CHARS.fullmatch(token):
        raise PairingError(
            f"a pinned remote token needs at least {MIN_PINNED} characters, only letters, digits, '-' and '_'"
        )
    return token


@dataclass
class Tablet:
    """One paired tablet: ``id`` (``tablet-N``), the address it paired from, when (epoch s),
    its browser's User-Agent, and whether it holds a tablet token (else it used the pairing token)."""

    id: str
    address: str
    paired_at: float
    agent: str = ""
    token: str | None = field(default=None, repr=False)


class Pairing:
    """The pairing token and the tablets paired with it; thread-safe.

    ``pinned``: a fixed pairing token (checked by :func:`check_pinned`), None for a random one."""

    def __init__(self, pinned: str | None = None):
        self.pinned = pinned is not None
        self._token = check_pinned(pinned) if pinned is not None else secrets.token_urlsafe(TOKEN_BYTES)
        self._tablets: dict[str, Tablet] = {}
        self._count = 0
        self._lock = threading.Lock()

    @property
    def token(self) -> str:
        return self._token

    def renew(self) -> str:
        """A new random pairing token (a pinned one stays); paired tablets keep their tokens."""
        with self._lock:
            if not self.pinned:
                self._token = secrets.token_urlsafe(TOKEN_BYTES)
            return self._token

    def is_pairing_token(self, token: str | None) -> bool:
        return token is not None and hmac.compare_digest(token.encode(), self._token.encode())

    def pair(self, token: str | None, address: str, agent: str = "", issue: bool = True) -> Tablet | None:
        """A new :class:`Tablet` for a client that shows the pairing ``token``, or None if it is not
        that token. ``issue``: give it a tablet token (the page); else it is paired for one connection."""
        if not self.is_pairing_token(token):
            return None
        with self._lock:
            self._count += 1
            tablet = Tablet(f"tablet-{self._count}", address, time.time(), agent[:120])
            if issue:
                tablet.token = secrets.token_urlsafe(TOKEN_BYTES)
            self._tablets[tablet.id] = tablet
            return tablet

    def tablet(self, token: str | None) -> Tablet | None:
        """The tablet whose tablet token is ``token`` (constant-time per tablet), or None."""
        if token is None:
            return None
        with self._lock:
            tablets = list(self._tablets.values())
        found = None
        for tablet in tablets:  # no early exit: the time taken does not tell which one matched
            if tablet.token is not None and hmac.compare_digest(token.encode(), tablet.token.encode()):
                found = tablet
        return found

    def tablets(self) -> list[Tablet]:
        """Every paired tablet, oldest first."""
        with self._lock:
            return list(self._tablets.values())

    def revoke(self, tablet_id: str) -> Tablet | None:
        """Forget ``tablet_id``: its tablet token no longer opens a connection. Returns it (None if unknown)."""
        with self._lock:
            return self._tablets.pop(tablet_id, None)


def _local_names() -> set[str]:
    name = socket.gethostname().lower()
    names = {"localhost", name, f"{name}.local"}
    try:
        names.add(socket.getfqdn().lower())
    except OSError:
        pass
    return names


def same_origin(origin: str | None, host: str | None, scheme: str) -> bool:
    """Whether a websocket handshake with ``Origin: origin`` comes from the station's own page.

    Browsers always send Origin on a websocket handshake; it must be the page's own origin,
    ``scheme://HOST`` with HOST the ``Host`` header the browser sent. A host that is a domain
    name must also be this machine's own name (localhost, its hostname, hostname.local, its FQDN):
    otherwise a page on a foreign domain that resolves to the station (DNS rebinding) would pass.
    No Origin at all is a client that is not a browser (a script, a test); such a client cannot
    be steered by a web page, and still needs the token. ``scheme`` is ``http`` or ``https``."""
    if origin is None:
        return True
    if not host or origin.rstrip("/").lower() != f"{scheme}://{host}".lower():
        return False
    hostname = host.rsplit(":", 1)[0] if not host.endswith("]") else host
    hostname = hostname.strip("[]").lower()
    try:
        ipaddress.ip_address(hostname)
        return True
    except ValueError:
        return hostname in _local_names()
