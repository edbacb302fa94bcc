"""The MeshCat server: meshcat 0.3's ZMQ/websocket bridge, bound to one loopback address.

This is the program of the child process that :class:`~robin_pin.viewer.process.MeshcatServer`
starts, by its file path (``python -u -P server.py HOST MAX_MESSAGE MAX_PAGES PAGE_LAG
PAGE_STALE``), so that the child imports meshcat's server, tornado and pyzmq alone, not
robin_pin nor pinocchio; ``python -m robin_pin.viewer.server HOST ...`` runs it too. It
imports nothing of robin_pin. It prints four lines on its stdout, read by its parent only
(``zmq_url=``, ``web_url=``, ``token=``, ``page_token=``), then sends its stdout and stderr
to /dev/null, and ends at EOF on its stdin (its parent closing it, or dying), after closing
its pages' websockets with code 1001 ("the program ended").

It subclasses meshcat 0.3's bridge without calling its ``__init__``, which would listen on
all interfaces, binds the ZMQ and HTTP sockets to HOST on free ports, and sends the
animations after the objects they animate (meshcat sends the root node's animation first,
so that a page opened later binds it to empty groups).

What it accepts: on ZMQ (a ROUTER socket, so that no peer can make it wait for another) only
peers that log in with the random token it printed (ZMTP's PLAIN mechanism, checked by its
own ZAP handler while the peer connects, so that no other process gets a message to it at
all; a message part bigger than MAX_MESSAGE disconnects the peer before it is read, a
handshake included). Of these, only requests [token, command, ...] from a REQ socket, and of
these only meshcat's scene commands, ``batch`` (several of them in one request, one answer,
data split into continuation triples (b"+", b"", more data)), ``url`` and ``get_scene``;
anything else is dropped unanswered. Over HTTP and the websocket: only requests whose Host
header names a loopback address with the server's port (no DNS rebinding), else 403; nothing
from the page (images are never asked for), at most MAX_PAGES pages at once (503). A page
whose connection is gone is dropped (its error is never the viewer's); one that has not
taken PAGE_LAG bytes of what it was sent (beyond its largest message) is skipped until it
has taken all, then gets the whole scene again, and is closed once it has been behind for
PAGE_STALE s, so that the server's memory stays bounded.

The console (:mod:`robin_pin.viewer.console`): ``/console?token=PAGE_TOKEN`` is its page
(the files of ``static/`` beside this program), ``/console/socket?token=PAGE_TOKEN`` its
websocket, which carries the scene (binary, as meshcat's) and the console's JSON messages
(text). Both refuse a request without the page token (a second random key, so that the URL
printed for the operator does not give the ZMQ key away) with 403, and the socket also one
whose Origin is not this server's. A console page's text messages (at most
:data:`MAX_PAGE_TEXT` bytes, :data:`PAGE_RATE` a second) go to the parent's console peer as
events [b"", kind, page number, data] (kind ``open``, ``close`` or ``page``); the parent's
requests [token, b"console", page number or b"", data] send data to one console page or to
all, unanswered. The console peer is the ZMQ peer that sent the last such request; it gets
an ``open`` event for every console page when it first speaks.
"""

from __future__ import annotations

import asyncio
import base64
import hmac
import json
import os
import re
import socket
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import tornado.httpserver
import tornado.httputil
import tornado.ioloop
import tornado.netutil
import tornado.web
import tornado.websocket
import zmq
from meshcat.servers.tree import SceneTree, walk
from meshcat.servers.zmqserver import (
    MESHCAT_COMMANDS,
    VIEWER_HTML,
    VIEWER_ROOT,
    StaticFileHandlerNoCache,
    ZMQWebSocketBridge,
)
from zmq.eventloop.zmqstream import ZMQStream

#: meshcat's scene commands, the only single commands the server runs.
COMMANDS = frozenset(command.encode() for command in MESHCAT_COMMANDS)
#: What the server holds for each message to a page [bytes], beyond the message itself.
MESSAGE_OVERHEAD = 1024
#: The console's page and its script and style (robin_pin/viewer/static).
STATIC = Path(__file__).with_name("static")
CONSOLE_FILES = ("console.js", "console.css")
#: The longest text message [bytes] a console page may send, and how many a second (a
#: token bucket: bursts of as many); longer or more are dropped.
MAX_PAGE_TEXT = 1024
PAGE_RATE = 100.0
#: How long [s] the server waits for its pages to acknowledge the close at its end.
CLOSE_WAIT = 0.5
#: The console page's headers: nothing but this server's own files and socket, never in a
#: frame, no Referer (the URL holds the page token), never cached.
CONSOLE_HEADERS = {
    "Content-Security-Policy": (
        "default-src 'none'; script-src 'self'; style-src 'self' 'unsafe-inline'; "
        "img-src 'self' data:; connect-src 'self'; frame-ancestors 'none'; base-uri 'none'; "
        "form-action 'none'"
    ),
    "X-Frame-Options": "DENY",
    "X-Content-Type-Options": "nosniff",
    "Referrer-Policy": "no-referrer",
    "Cache-Control": "no-store",
}

#: The self-contained page of ``get_scene``: meshcat's script, then the scene's commands
#: (base64 strings).
HTML = """<!DOCTYPE html>
<html>
<head><meta charset="utf-8"><title>ROBIN - MeshCat</title>
<style>body {margin: 0;} #meshcat-pane {width: 100vw; height: 100vh; overflow: hidden;}</style>
</head>
<body>
<div id="meshcat-pane"></div>
<script>%s</script>
<script>
var viewer = new MeshCat.Viewer(document.getElementById("meshcat-pane"));
(function () {
  var commands = [%s];
  for (var i = 0; i < commands.length; i++) {
    var text = atob(commands[i]);
    var bytes = new Uint8Array(text.length);
    for (var j = 0; j < text.length; j++) { bytes[j] = text.charCodeAt(j); }
    viewer.handle_command_bytearray(bytes);
  }
})();
</script>
</body>
</html>
"""


@dataclass(frozen=True)
class Limits:
    """What the server takes and holds: the largest ZMQ message part [bytes], the pages
    served at once, how far [bytes] and how long [s] a page may fall behind."""

    max_message: int
    max_pages: int
    page_lag: int
    page_stale: float


class Answer:
    """Stands in for the ZMQ socket while meshcat's handler runs: keeps its answer."""

    data = b"error: no answer"

    def send(self, data: bytes) -> None:
        self.data = data


class Page(tornado.websocket.WebSocketHandler):
    """A page's websocket: what was sent to it and not yet taken [bytes], its largest
    message, and since when it is behind (None: it has every frame)."""

    bridge: LoopbackBridge
    backlog: int
    largest: int
    behind: float | None

    def initialize(self, bridge: LoopbackBridge) -> None:
        self.bridge = bridge
        self.backlog = 0
        self.largest = 0
        self.behind = None

    async def get(self, *args: Any, **kwargs: Any) -> None:
        if len(self.bridge.websocket_pool) >= self.bridge.limits.max_pages:
            self.set_status(503)
            self.set_header("Connection", "close")
            self.finish("too many pages")
            return
        await super().get(*args, **kwargs)

    def open(self, *args: str, **kwargs: str) -> None:
        if len(self.bridge.websocket_pool) >= self.bridge.limits.max_pages:
            self.bridge.drop(self)
            return
        connection = self.ws_connection
        assert connection is not None and connection.stream is not None  # it is open
        # what the kernel holds for the page is bounded too (256 kB, not up to 4 MB)
        connection.stream.socket.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, 1 << 18)
        self.bridge.websocket_pool.add(self)
        self.bridge.send_scene(self)

    def on_message(self, message: str | bytes) -> None:
        pass  # the page has nothing to say (images are never asked for)

    def on_close(self) -> None:
        self.bridge.websocket_pool.discard(self)


class ConsolePage(Page):
    """A console page's websocket: the scene, plus the console's messages both ways. It
    opens only with the page token and this server's Origin; ``number`` names the page
    to the parent (0 until it is open), ``allowance`` is what it may still send (a token
    bucket of :data:`PAGE_RATE` messages a second)."""

    number: int
    allowance: float
    refilled: float

    def initialize(self, bridge: LoopbackBridge) -> None:
        super().initialize(bridge)
        self.number = 0
        self.allowance = PAGE_RATE
        self.refilled = time.monotonic()

    async def get(self, *args: Any, **kwargs: Any) -> None:
        origin = self.request.headers.get("Origin", "").strip().lower()
        if not self.bridge.page_token_ok(self.get_query_argument("token", "")):
            self.send_error(403, reason="no console token")
        elif origin not in self.bridge.origins:
            self.send_error(403, reason="not this console's origin")
        else:
            await super().get(*args, **kwargs)

    def check_origin(self, origin: str) -> bool:
        return origin.strip().lower() in self.bridge.origins

    def open(self, *args: str, **kwargs: str) -> None:
        super().open(*args, **kwargs)
        if self in self.bridge.websocket_pool:
            self.bridge.open_console_page(self)

    def on_message(self, message: str | bytes) -> None:
        now = time.monotonic()
        self.allowance = min(self.allowance + (now - self.refilled) * PAGE_RATE, PAGE_RATE)
        self.refilled = now
        if self.allowance < 1.0 or not isinstance(message, str) or self.number == 0:
            return
        self.allowance -= 1.0
        data = message.encode()
        if len(data) <= MAX_PAGE_TEXT:
            self.bridge.tell_console(b"page", self.number, data)

    def on_close(self) -> None:
        super().on_close()
        if self.number:
            self.bridge.tell_console(b"close", self.number, b"")


class ConsoleFile(tornado.web.RequestHandler):
    """The console's page (with the page token, else 403)."""

    bridge: LoopbackBridge

    def initialize(self, bridge: LoopbackBridge) -> None:
        self.bridge = bridge

    def get(self) -> None:
        if not self.bridge.page_token_ok(self.get_query_argument("token", "")):
            self.send_error(403, reason="no console token")
            return
        for name, value in CONSOLE_HEADERS.items():
            self.set_header(name, value)
        self.set_header("Content-Type", "text/html; charset=utf-8")
        self.finish((STATIC / "console.html").read_bytes())


class ConsoleAsset(tornado.web.StaticFileHandler):
    """The console's script and style (no secret in them: served without the token)."""

    def set_extra_headers(self, path: str) -> None:
        self.set_header("X-Content-Type-Options", "nosniff")
        self.set_header("Cache-Control", "no-store")


class LoopbackApplication(tornado.web.Application):
    """A tornado application that answers only requests whose Host header is one of
    ``allowed`` (lower case, with the port); others get 403."""

    def __init__(self, handlers: list[Any], allowed: set[str], **settings: Any) -> None:
        super().__init__(handlers, **settings)
        self.allowed = allowed

    def find_handler(
        self, request: tornado.httputil.HTTPServerRequest, **kwargs: Any
    ) -> tornado.web._HandlerDelegate:
        if request.headers.get("Host", "").strip().lower() not in self.allowed:
            return self.get_handler_delegate(
                request, tornado.web.ErrorHandler, {"status_code": 403}
            )
        return super().find_handler(request, **kwargs)


class LoopbackBridge(ZMQWebSocketBridge):  # type: ignore[misc]  # meshcat is untyped
    """meshcat's bridge on ``host`` only, for the peers that log in with ``token``."""

    def __init__(self, host: str, token: bytes, page_token: bytes, limits: Limits) -> None:
        self.host = host
        self.token = token
        self.page_token = page_token
        self.limits = limits
        self.websocket_pool: set[Page] = set()
        self.console_peer: bytes | None = None  # the parent's console (its ZMQ identity)
        self.console_pages = 0  # console pages opened so far (their numbers)
        self.targets: list[Page] | None = None
        self.tree = SceneTree()
        self.ioloop = tornado.ioloop.IOLoop.current()
        sockets = tornado.netutil.bind_sockets(0, address=host)
        self.fileserver_port = sockets[0].getsockname()[1]
        self.app = self.make_app()
        self.http_server = tornado.httpserver.HTTPServer(self.app, idle_connection_timeout=10.0)
        self.http_server.add_sockets(sockets)
        self.web_url = f"http://{host}:{self.fileserver_port}/static/"
        names = {self.host, "127.0.0.1", "localhost", "[::1]"}
        self.origins = {f"http://{name}:{self.fileserver_port}" for name in names}
        self.zap_socket, self.zap_stream = self.setup_zap()
        self.router, self.zmq_stream, _ = self.setup_zmq(f"tcp://{host}:*")
        # meshcat's handler answers on zmq_socket: the router, or an Answer while it runs
        self.zmq_socket: zmq.Socket[bytes] | Answer = self.router
        self.zmq_url = self.router.getsockopt_string(zmq.LAST_ENDPOINT)

    # ---- HTTP: only our own Host headers
    def make_app(self) -> LoopbackApplication:
        names = {self.host, "127.0.0.1", "localhost", "[::1]"}
        return LoopbackApplication(
            [
                (
                    r"/static/(.*)",
                    StaticFileHandlerNoCache,
                    {"path": VIEWER_ROOT, "default_filename": VIEWER_HTML},
                ),
                (r"/", Page, {"bridge": self}),
                (r"/console", ConsoleFile, {"bridge": self}),
                (r"/console/socket", ConsolePage, {"bridge": self}),
                (
                    r"/console/({})".format("|".join(map(re.escape, CONSOLE_FILES))),
                    ConsoleAsset,
                    {"path": str(STATIC)},
                ),
            ],
            allowed={f"{name}:{self.fileserver_port}" for name in names},
            websocket_max_message_size=1 << 16,
        )

    # ---- the pages
    def page_token_ok(self, token: str) -> bool:
        """Whether ``token`` is the console's page token."""
        return hmac.compare_digest(token.encode(errors="replace"), self.page_token)

    def write(self, page: Page, data: bytes, binary: bool = True) -> None:
        """Queue one message to a page (``binary``, else UTF-8 text); a page whose
        connection is gone is dropped."""
        try:
            future = page.write_message(data if binary else data.decode(), binary=binary)
        except Exception:  # closed or closing: the page's trouble, not ours
            self.drop(page)
            return
        size = len(data) + MESSAGE_OVERHEAD
        page.backlog += size
        page.largest = max(page.largest, size)

        def taken(future: asyncio.Future[None]) -> None:
            page.backlog -= size
            if future.cancelled() or future.exception() is not None:
                self.drop(page)
            elif page.backlog == 0:
                page.largest = 0
                if page.behind is not None and page in self.websocket_pool:
                    page.behind = None  # it has caught up: the whole scene again
                    self.send_scene(page)

        future.add_done_callback(taken)

    def drop(self, page: Page) -> None:
        """Forget a page and close its connection at once (freeing what it holds)."""
        self.websocket_pool.discard(page)
        connection = page.ws_connection
        if connection is not None and connection.stream is not None:
            connection.stream.close()

    def begin_frame(self) -> None:
        """The pages that get the commands of this request: those not behind."""
        now = time.monotonic()
        self.targets = []
        for page in list(self.websocket_pool):
            if page.behind is None and page.backlog <= self.limits.page_lag + page.largest:
                self.targets.append(page)
            elif page.behind is None:
                page.behind = now
            elif now - page.behind > self.limits.page_stale:
                self.drop(page)

    def forward_to_websockets(self, frames: Sequence[bytes]) -> None:
        pages = self.websocket_pool if self.targets is None else self.targets
        for page in list(pages):
            self.write(page, frames[2])

    def send_image(self, data: bytes) -> None:
        pass  # images are never asked for

    # ---- the console
    def open_console_page(self, page: ConsolePage) -> None:
        """Number a console page that opened, tell it its number and tell the parent."""
        self.console_pages += 1
        page.number = self.console_pages
        hello = {"type": "hello", "page": page.number, "console": self.console_peer is not None}
        self.write(page, json.dumps(hello).encode(), binary=False)
        self.tell_console(b"open", page.number, b"")

    def tell_console(self, kind: bytes, number: int, data: bytes) -> None:
        """An event to the parent's console, dropped if it has none or is not reading (the
        ROUTER drops what a peer's queue cannot take: its inputs time out there). Sent by
        the socket's stream, as this runs outside the stream's own handler: a send on the
        socket itself could take the edge of its file descriptor that says a request came,
        and the server would not read it."""
        if self.console_peer is not None:
            self.zmq_stream.send_multipart(
                [self.console_peer, b"", kind, str(number).encode(), data]
            )

    def console_message(self, peer: bytes, target: bytes, data: bytes) -> None:
        """The parent console's ``data`` to console page ``target`` (a number), or to
        every console page (b"")."""
        if peer != self.console_peer:
            self.console_peer = peer
            for page in self.websocket_pool:
                if isinstance(page, ConsolePage) and page.number:
                    self.tell_console(b"open", page.number, b"")
        for page in list(self.websocket_pool):
            if isinstance(page, ConsolePage) and target in (b"", str(page.number).encode()):
                self.write(page, data, binary=False)

    # ---- ZMQ: only our own peers and requests
    def setup_zap(self) -> tuple[zmq.Socket[bytes], ZMQStream]:
        """ZMTP's authentication handler (ZAP) of this context: a peer logs in with the
        token while it connects, or is disconnected before it can send anything."""
        zap = self.context.socket(zmq.REP)
        zap.setsockopt(zmq.LINGER, 0)
        zap.bind("inproc://zeromq.zap.01")
        stream = ZMQStream(zap)
        stream.on_recv(self.handle_zap)
        return zap, stream

    def handle_zap(self, frames: list[bytes]) -> None:
        # [version, request id, domain, address, identity, mechanism, credentials...]
        ok = (
            len(frames) == 8
            and frames[5] == b"PLAIN"
            and hmac.compare_digest(frames[7], self.token)
        )
        request_id = frames[1] if len(frames) > 1 else b""
        status = [b"200", b"OK"] if ok else [b"400", b"refused"]
        self.zap_socket.send_multipart([b"1.0", request_id, *status, b"", b""])

    def setup_zmq(self, url: str) -> tuple[zmq.Socket[bytes], ZMQStream, str]:
        router = self.context.socket(zmq.ROUTER)
        router.setsockopt(zmq.LINGER, 0)
        router.setsockopt(zmq.MAXMSGSIZE, self.limits.max_message)
        router.setsockopt(zmq.HANDSHAKE_IVL, 5000)
        router.setsockopt(zmq.PLAIN_SERVER, 1)
        router.setsockopt(zmq.ZAP_DOMAIN, b"robin_pin")
        router.bind(url)
        stream = ZMQStream(router)
        stream.on_recv(self.handle_zmq)
        return router, stream, url

    def handle_zmq(self, frames: list[bytes]) -> None:
        # a REQ peer's request arrives as [peer, b"", token, command, ...]
        if len(frames) < 4 or frames[1] != b"" or not hmac.compare_digest(frames[2], self.token):
            return  # not ours: dropped, and nobody waits for an answer
        if frames[3] == b"console":  # the console's messages to its pages: unanswered
            if len(frames) == 6:
                self.console_message(frames[0], frames[4], frames[5])
            return
        try:
            answer = self.answer(frames[3:])
        except Exception as error:  # a bad request of ours: say so, stay up
            answer = f"error: {type(error).__name__}: {error}".encode()
        finally:
            self.targets = None
        self.router.send_multipart([frames[0], b"", answer])

    def answer(self, request: list[bytes]) -> bytes:
        """The answer to one request [command, ...] of ours."""
        if request[0] == b"batch":
            parts = request[1:]
            if len(parts) % 3:
                return b"error: a batch holds (command, path, data) triples"
            items: list[tuple[bytes, bytes, list[bytes]]] = []
            for i in range(0, len(parts), 3):
                command, path, data = parts[i : i + 3]
                if command != b"+":
                    items.append((command, path, [data]))
                elif items and path == b"":
                    items[-1][2].append(data)
                else:
                    return b"error: a continuation without its command"
            self.begin_frame()
            for command, path, chunks in items:
                answer = self.command([command, path, b"".join(chunks)])
                if answer != b"ok":
                    return answer
            return b"ok"
        if request[0] == b"get_scene" and len(request) == 1:
            return self.static_html().encode("utf-8")
        if request[0] == b"url" and len(request) == 1:
            return self.web_url.encode("utf-8")
        self.begin_frame()
        return self.command(request)

    def command(self, frames: list[bytes]) -> bytes:
        """One of meshcat's scene commands, run by meshcat's own handler."""
        if len(frames) != 3 or frames[0] not in COMMANDS:
            return b"error: refused"
        answer = Answer()
        self.zmq_socket = answer
        try:
            ZMQWebSocketBridge.handle_zmq(self, frames)
        finally:
            self.zmq_socket = self.router
        return answer.data

    # ---- the scene
    def scene_commands(self) -> list[bytes]:
        """The commands that make the scene: objects, properties and transforms first, in
        tree order, then the animations."""
        first: list[bytes] = []
        last: list[bytes] = []
        for node in walk(self.tree):
            if node.object is not None:
                first.append(node.object)
            first.extend(node.properties)
            if node.transform is not None:
                first.append(node.transform)
            if node.animation is not None:
                last.append(node.animation)
        return first + last

    def send_scene(self, page: Page) -> None:
        for data in self.scene_commands():
            self.write(page, data)

    def static_html(self) -> str:
        with open(os.path.join(VIEWER_ROOT, "main.min.js")) as f:
            script = f.read()
        payload = ",\n".join(f'"{base64.b64encode(c).decode()}"' for c in self.scene_commands())
        return HTML % (script, payload)


async def serve(host: str, limits: Limits) -> None:
    """Run the bridge until EOF on stdin, after printing its addresses and tokens; at the
    end, close the pages' websockets (code 1001, "the program ended")."""
    token = os.urandom(32).hex().encode()
    page_token = os.urandom(32).hex().encode()
    bridge = LoopbackBridge(host, token, page_token, limits)
    print("zmq_url=" + bridge.zmq_url, flush=True)
    print("web_url=" + bridge.web_url, flush=True)
    print("token=" + token.decode(), flush=True)
    print("page_token=" + page_token.decode(), flush=True)
    null = os.open(os.devnull, os.O_WRONLY)
    os.dup2(null, 1)
    os.dup2(null, 2)
    done = asyncio.Event()
    loop = asyncio.get_running_loop()

    def on_stdin() -> None:
        if not os.read(0, 4096):
            done.set()

    loop.add_reader(0, on_stdin)
    await done.wait()
    bridge.http_server.stop()
    for page in list(bridge.websocket_pool):
        page.close(1001, "the program ended")
    deadline = time.monotonic() + CLOSE_WAIT
    while bridge.websocket_pool and time.monotonic() < deadline:
        await asyncio.sleep(0.01)
    bridge.router.close(linger=0)
    bridge.zap_socket.close(linger=0)


def main(argv: Sequence[str]) -> None:
    """``HOST MAX_MESSAGE MAX_PAGES PAGE_LAG PAGE_STALE`` (see :class:`Limits`)."""
    host, max_message, max_pages, page_lag, page_stale = argv
    asyncio.run(
        serve(host, Limits(int(max_message), int(max_pages), int(page_lag), float(page_stale)))
    )


if __name__ == "__main__":
    main(sys.argv[1:])
