"""The tablet remote's server (Qt-free): one port serves the tablet page (``GET /``), the
pairing exchange (``GET /pair?token=T``) and the websocket (any request asking for an
upgrade, the page uses ``/ws?token=…``), on a background thread with its own asyncio loop.

A websocket handshake is refused with HTTP 403 unless its ``token`` is the pairing token
or a paired tablet's token, and its Origin (if any) is the page's own
(:mod:`gui.remote.pairing`); nothing of a refused client reaches the model.

The server never touches the station model. Commands it has checked
(:func:`gui.remote.protocol.parse_command`) go to ``on_command`` on the server
thread, whose owner hands them to the UI thread; the UI thread gives the server each
new state with :meth:`RemoteServer.publish`, which is thread-safe. Every tablet gets
the latest state on connect and on every change; all see the same.
"""

from __future__ import annotations

import asyncio
import errno
import json
import logging
import socket
import ssl
import threading
from collections.abc import Callable
from pathlib import Path
from urllib.parse import parse_qs, urlsplit

from websockets.asyncio.server import ServerConnection, broadcast, serve
from websockets.datastructures import Headers
from websockets.exceptions import ConnectionClosed
from websockets.http11 import Request, Response

from colorstation.errors import ColorstationError
from gui.remote.pairing import Pairing, Tablet, same_origin
from gui.remote.protocol import MAX_FRAME, Command, ProtocolError, error_message, parse_command

PAGE = Path(__file__).with_name("page") / "index.html"
DEFAULT_PORT = 8765
START_TIMEOUT_S = 5.0
STOP_TIMEOUT_S = 5.0
CLOSE_TIMEOUT_S = 1.0  # a tablet that does not answer the closing handshake delays stop() this long
ALL_INTERFACES = ("0.0.0.0", "::")
REVOKED = 4003  # close code sent to a revoked tablet: the page forgets its tokens instead of pairing again


class RemoteError(ColorstationError):
    """The tablet remote cannot start (bad address, port in use)."""


def parse_address(text: str) -> tuple[str, int]:
    """``"HOST:PORT"`` → ``(host, port)``; an empty host (``":8765"``) means this machine's
    address on its local network (:func:`lan_address`), ``0.0.0.0`` every interface.

    Raises :class:`RemoteError` when the port is missing or not 0…65535."""
    host, sep, port = text.strip().rpartition(":")
    if not sep or not port.isdigit() or int(port) > 65535:
        raise RemoteError(
            f"{text!r} is not HOST:PORT",
            key="--remote",
            expected=f"e.g. :{DEFAULT_PORT} (the local network's address) or 192.168.1.20:{DEFAULT_PORT}",
        )
    return host.strip("[]"), int(port)


def lan_address() -> str:
    """This machine's address on its local network (the interface of the default route),
    or 127.0.0.1 without one. A UDP connect sends nothing; it only picks the interface."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
        try:
            probe.connect(("10.255.255.255", 1))
            return probe.getsockname()[0]
        except OSError:
            return "127.0.0.1"


def page_url(host: str, port: int, scheme: str = "http") -> str:
    """The page's URL, without token, for a server bound to ``host`` (every interface: the LAN address)."""
    shown = lan_address() if host in ("", *ALL_INTERFACES) else host
    return f"{scheme}://[{shown}]:{port}/" if ":" in shown else f"{scheme}://{shown}:{port}/"


class RemoteServer:
    """The websocket + HTTP server on its own thread.

    ``host``, ``port``: where to listen (``""`` the LAN address, ``0.0.0.0`` every
    interface, port 0 a free one); ``on_command(client, command)``: called on the server
    thread with each valid :class:`~gui.remote.protocol.Command` (``client`` is an opaque
    token for :meth:`send_error`); ``on_clients(n)``: called on the server thread when the
    number of connected tablets or the paired tablets change; ``page``: the HTML file served
    at ``/``; ``pairing``: the tokens (default: a random pairing token); ``tls``: an
    :class:`ssl.SSLContext` to serve https/wss with (:mod:`gui.remote.tls`), None for http/ws.
    """

    def __init__(
        self,
        host: str,
        port: int,
        on_command: Callable[[object, Command], None],
        on_clients: Callable[[int], None] = lambda n: None,
        page: Path = PAGE,
        pairing: Pairing | None = None,
        tls: ssl.SSLContext | None = None,
    ):
        self.host, self.port = (lan_address() if host == "" else host), port
        self.on_command, self.on_clients = on_command, on_clients
        self.pairing = Pairing() if pairing is None else pairing
        self.tls = tls
        self.scheme = "https" if tls is not None else "http"
        self._page = page.read_bytes()
        self._clients: dict[ServerConnection, Tablet] = {}
        self._handshakes: dict[ServerConnection, Tablet] = {}
        self._state: dict = {"type": "state", "scene": None, "variants": []}
        self._loop: asyncio.AbstractEventLoop | None = None
        self._stopping: asyncio.Event | None = None
        self._thread: threading.Thread | None = None
        self._started = threading.Event()
        self._error: BaseException | None = None

    @property
    def running(self) -> bool:
        return self._thread is not None and self._thread.is_alive()

    @property
    def address(self) -> str:
        """The page's URL without the token (for a status bar)."""
        return page_url(self.host, self.port, self.scheme)

    @property
    def url(self) -> str:
        """The pairing URL to open on a tablet: the page with the pairing token."""
        return f"{self.address}?token={self.pairing.token}"

    def tablets(self) -> list[tuple[Tablet, int]]:
        """Every paired tablet with its number of open connections (a snapshot, any thread)."""
        connected = list(self._clients.values())
        return [(t, sum(c is t for c in connected)) for t in self.pairing.tablets()]

    def start(self) -> None:
        """Bind and serve; returns once listening. Raises :class:`RemoteError` if it cannot bind."""
        self._thread = threading.Thread(target=self._run, name="tablet-remote", daemon=True)
        self._thread.start()
        if not self._started.wait(START_TIMEOUT_S):
            raise RemoteError(f"the tablet remote did not start within {START_TIMEOUT_S:g} s", key="--remote")
        if self._error is not None:
            self._thread.join()
            self._thread = None
            error, self._error = self._error, None
            where = f"port {self.port} on {self.host or 'all interfaces'}"
            if isinstance(error, OSError) and error.errno == errno.EADDRINUSE:
                raise RemoteError(
                    f"port {self.port} is already in use (another program or station listens "
                    f"on {self.host or 'some interface'})",
                    key="--remote",
                    expected=f"a free TCP port, e.g. --remote :{self.port + 1}",
                ) from None
            raise RemoteError(
                f"cannot listen on {where}: {getattr(error, 'strerror', None) or error}",
                key="--remote",
                expected="a local address and a free TCP port",
            ) from None

    def publish(self, state: dict) -> None:
        """Make ``state`` (a JSON-ready ``state`` message) current and send it to every tablet;
        safe from any thread, a no-op once stopped."""
        self._call(self._set_state, state)

    def send_error(self, client, message: str) -> None:
        """Reply an ``error`` message to one tablet (a token given to ``on_command``); any thread."""
        self._call(self._send, client, error_message(message))

    def revoke(self, tablet_id: str) -> None:
        """Forget a paired tablet and close its connections (any thread). A pairing token that is
        not pinned is renewed too, so a revoked tablet cannot pair again from its old URL."""
        if self.pairing.revoke(tablet_id) is not None:
            self.pairing.renew()
        self._call(self._close_tablet, tablet_id)

    def stop(self) -> None:
        """Close every connection and the port, and end the thread (idempotent)."""
        if self._thread is None:
            return
        self._call(lambda: self._stopping.set())
        self._thread.join(STOP_TIMEOUT_S)
        self._thread = None

    # -- server thread -------------------------------------------------------------
    def _call(self, function, *args) -> None:
        loop = self._loop
        if loop is not None and not loop.is_closed():
            try:
                loop.call_soon_threadsafe(function, *args)
            except RuntimeError:  # the loop closed between the check and the call
                pass

    def _run(self) -> None:
        self._loop = asyncio.new_event_loop()
        try:
            self._loop.run_until_complete(self._serve())
        except Exception as exc:  # reported by start(), which waits for it
            self._error = exc
        finally:
            self._loop.close()
            self._started.set()

    async def _serve(self) -> None:
        self._stopping = asyncio.Event()
        async with serve(
            self._handle,
            self.host or None,
            self.port,
            process_request=self._http,
            process_response=self._handshake_done,
            max_size=MAX_FRAME,
            ssl=self.tls,
            close_timeout=CLOSE_TIMEOUT_S,
            logger=logging.getLogger("gui.remote.server"),
        ) as server:
            self.port = server.sockets[0].getsockname()[1]
            self._started.set()
            await self._stopping.wait()

    def _http(self, connection: ServerConnection, request: Request) -> Response | None:
        """Plain GETs get the page (``/``), a tablet token (``/pair``) or 404; a websocket upgrade
        goes on to :meth:`_handle` only with a valid token and the page's own Origin, else 403."""
        url = urlsplit(request.path)
        token = (parse_qs(url.query).get("token") or [None])[0]
        upgrade = "upgrade" in request.headers.get("Connection", "").lower()
        if upgrade or url.path == "/pair":
            if not same_origin(request.headers.get("Origin"), request.headers.get("Host"), self.scheme):
                return connection.respond(403, "forbidden: this page's origin may not use the station's remote\n")
            tablet = self.pairing.tablet(token)
            if tablet is None:
                agent = request.headers.get("User-Agent", "")
                tablet = self.pairing.pair(token, self._peer(connection), agent, issue=not upgrade)
            if tablet is None:
                return connection.respond(403, "forbidden: no valid token (open the URL the station shows)\n")
            if upgrade:
                self._handshakes[connection] = tablet
                return None
            self._call(self._clients_changed)
            body = json.dumps({"tablet": tablet.id, "token": tablet.token}).encode()
            return Response(200, "OK", self._headers("application/json", body), body)
        if url.path not in ("/", "/index.html"):
            return connection.respond(404, "not found: the tablet page is at /\n")
        return Response(200, "OK", self._headers("text/html; charset=utf-8", self._page), self._page)

    def _handshake_done(self, connection: ServerConnection, request: Request, response: Response) -> None:
        """A handshake that passed the token check but failed later (a malformed upgrade) leaves no tablet."""
        if response.status_code != 101:
            tablet = self._handshakes.pop(connection, None)
            if tablet is not None and tablet.token is None:
                self.pairing.revoke(tablet.id)

    @staticmethod
    def _headers(content_type: str, body: bytes) -> Headers:
        return Headers(
            [("Content-Type", content_type), ("Content-Length", str(len(body))), ("Cache-Control", "no-store")]
        )

    @staticmethod
    def _peer(connection: ServerConnection) -> str:
        peer = connection.remote_address
        return str(peer[0]) if peer else "?"

    async def _handle(self, connection: ServerConnection) -> None:
        tablet = self._handshakes.pop(connection)
        self._clients[connection] = tablet
        self._clients_changed()
        try:
            async for text in connection:
                try:
                    command = parse_command(text, [v["name"] for v in self._state["variants"]])
                except ProtocolError as exc:
                    await connection.send(error_message(str(exc)))
                    continue
                self.on_command(connection, command)
        except ConnectionClosed:
            pass
        finally:
            self._clients.pop(connection, None)
            if tablet.token is None and tablet not in self._clients.values():
                self.pairing.revoke(tablet.id)  # paired with the pairing token for this connection only
            self._clients_changed()

    def _close_tablet(self, tablet_id: str) -> None:
        for connection, tablet in list(self._clients.items()):
            if tablet.id == tablet_id:
                asyncio.ensure_future(connection.close(REVOKED, "revoked by the station"))
        self._clients_changed()

    def _clients_changed(self) -> None:
        self.on_clients(len(self._clients))
        self._broadcast()  # every tablet shows how many are connected; a new one gets the state

    def _set_state(self, state: dict) -> None:
        self._state = state
        self._broadcast()

    def _broadcast(self) -> None:
        broadcast(list(self._clients), json.dumps({**self._state, "clients": len(self._clients)}))

    def _send(self, client, text: str) -> None:
        if client in self._clients:
            broadcast([client], text)
