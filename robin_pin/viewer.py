"""A MeshCat scene of ROBIN on its pipe, with the developed view drawn flat beside it.

The robot is drawn by Pinocchio's :class:`pinocchio.visualize.MeshcatVisualizer` from its
visual model. Around it: the main pipe (translucent cylinder of radius R along z_0), one
branch cylinder per :class:`~robin_pin.objective.CircularObstacle` (its axis radial at
phi0 = l / R, its radius the obstacle radius) with the obstacle circle wrapped onto the pipe
surface, and optionally the h* band (a translucent cylinder of radius R + h*). Beside the
pipe stands the developed view: the unrolled surface, 2 pi R wide (l, to the right) and the
pipe's length high (z, at the same heights as the pipe), with the obstacle circles, the
extremal points P_i and the links P_i P_{i+1}, the probe with an arrow for its heading alpha,
and the probe's trail. A point, link or obstacle circle turns red while a point or link is
inside an obstacle.

Scene frames: every object is drawn under ``/meshcat/robin``, whose transform only shifts
frame 0 (the world, z_0 the pipe axis) so that the middle of the picture is at the origin
of the orbit camera. Lengths are in metres, angles in radians.

The web server is meshcat's own ZMQ/websocket bridge, run in a child process that binds
both of its sockets to a loopback address only (meshcat 0.3's ``meshcat-server`` listens on
all interfaces). Its ZMQ socket takes only peers that log in with a random key it gives its
parent (ZMTP's PLAIN mechanism, checked while they connect: another process gets no message
to it at all, and a message part over :data:`MAX_MESSAGE` disconnects its sender before it
is read), and it answers web requests for its own loopback host and port only (others get
403): another local process cannot jam it, nor a web page reach it through DNS rebinding.
Pages are the server's own business: one whose connection is gone is dropped, one that
does not read what it is sent misses frames (it gets the whole scene once it has caught
up) and is closed after :data:`PAGE_STALE` s, at most :data:`MAX_PAGES` are served; none of
it ever ends the live view. The child ends when :meth:`MeshcatServer.close` is called, at
interpreter exit, or when this process dies (it watches its stdin pipe).

The JOG loop never waits for the server: :meth:`RobinViewer.display` hands its frame to a
sender thread (a queue of one frame: while the server is busy, newer frames replace the
pending one) and returns. A server that ended or did not answer within the viewer's
``timeout`` (2 s) ends the live view once and for all; :attr:`RobinViewer.error` says why,
and :meth:`~RobinViewer.display` raises it from then on. The deadline holds whatever holds
up the sender (signals interrupting its waits, a failure in it): ``display`` itself ends
the view :data:`GRACE` s past it.
"""

from __future__ import annotations

import atexit
import contextlib
import ipaddress
import math
import os
import select
import selectors
import subprocess
import sys
import threading
import time
import warnings
import webbrowser
from collections import deque
from collections.abc import Iterable, Sequence
from pathlib import Path

import numpy as np
import pinocchio as pin
import umsgpack
import zmq

with warnings.catch_warnings():  # meshcat 0.3 imports the deprecated zmq.eventloop.ioloop
    warnings.simplefilter("ignore", DeprecationWarning)
    import meshcat
    import meshcat.geometry as mg
    from meshcat.animation import Animation
    from pinocchio.visualize import MeshcatVisualizer

from robin_pin.checks import LENGTH, POSITION, Range, real
from robin_pin.description import default_parameters
from robin_pin.developed_view import check_radius, developed_view, point_coordinates, wrap_l
from robin_pin.exceptions import ConfigurationError, ParameterError, RobinError, SingularityError
from robin_pin.kinematics import check_vector, frame_id
from robin_pin.objective import CircularObstacle, Objective, ObjectiveTerms

__all__ = [
    "EXTREMAL_FRAMES",
    "PROBE_FRAME",
    "MeshcatServer",
    "RobinViewer",
    "ViewerError",
    "save_animation_html",
]

#: The extremal points P_i of the full robot (report eq. 22), in link order.
EXTREMAL_FRAMES: tuple[str, ...] = ("dh_4", "dh_6", "dh_8", "dh_10", "dh_13")
#: The probe (end-effector) frame.
PROBE_FRAME = "ee"

# Colours (0xRRGGBB). The flat developed-view items use unlit materials, so that these are
# the colours on screen.
PIPE_COLOUR = 0x7FAEDB
BAND_COLOUR = 0x5CBF6E
BRANCH_COLOUR = 0x8C939C
SHEET_COLOUR = 0xDDEFD6
SHEET_LINE_COLOUR = 0x55605A
OBSTACLE_COLOUR = 0x7B3FA0
OBSTACLE_FILL_COLOUR = 0xD3C2E3
POINT_COLOUR = 0x1F3B73
PROBE_COLOUR = 0x0B63CE
TRAIL_COLOUR = 0x0B63CE
WARN_COLOUR = 0xE01B1B


class ViewerError(RobinError, RuntimeError):
    """The MeshCat server could not be started, or stopped answering."""


#: Heights and gaps drawn (h*, the developed view's distance from the pipe): 0 to 10 m.
GAP = Range(0.0, LENGTH.upper, "m")
#: Probe positions kept in the trail.
TRAIL = Range(2, 100_000, "")
#: Repetitions of an animation.
REPETITIONS = Range(1, 1_000_000, "")
#: The time step of an animation (its frames; not the control period): 10 us to 1 s.
FRAME_STEP = Range(1e-5, 1.0, "s")


def _integer(name: str, value: object, within: Range) -> int:
    if isinstance(value, bool) or not isinstance(value, int | np.integer):
        raise ParameterError(f"{name} must be an integer, got {value!r}")
    if not within.lower <= value <= within.upper:
        raise ParameterError(f"{name} = {value!r} is outside its range {within}")
    return int(value)


# --------------------------------------------------------------------------- server

#: How long [s] the server may take to answer one frame of the live view (``display``)
#: before the view counts as gone; loading a scene, an animation or the page may take
#: :data:`SLOW_FACTOR` times as long.
ANSWER_TIMEOUT = 2.0
SLOW_FACTOR = 10.0
#: Accepted answer timeouts [s].
ANSWER = Range(0.05, 60.0, "s")
#: Accepted start-up timeouts of the server [s].
STARTUP = Range(0.1, 600.0, "s")
#: The largest ZMQ message part the server takes [bytes]: libzmq disconnects a peer that
#: announces a bigger one before reading it (``zmq.MAXMSGSIZE``). The viewer's largest part
#: is a :data:`CHUNK` of a long animation (a scene command is at most ~30 kB, a frame of
#: the live view ~17 kB in all, an animation ~6 kB per frame: ~70 MB for a 10 min run,
#: sent in chunks).
MAX_MESSAGE = 2 << 20
#: Scene data longer than this [bytes] go to the server in chunks of this size.
CHUNK = 1 << 20
#: The pages (websockets) the server serves at once; more are refused (503).
MAX_PAGES = 8
#: A page that has not taken this much [bytes] of what was sent to it (beyond its largest
#: message; each message counts 1 kB more, what the server holds for it) is behind: it
#: misses the frames until it has taken all, then gets the whole scene again; a page behind
#: for :data:`PAGE_STALE` s is closed. A frame of the live view is ~170 messages, ~17 kB.
PAGE_LAG = 2 << 20
PAGE_STALE = 10.0

# Run in the child with ``python -c`` (so that it imports meshcat's server alone, not
# pinocchio). It subclasses meshcat 0.3's bridge without calling its __init__, which would
# listen on all interfaces, binds the ZMQ and HTTP sockets to ``host`` on free ports, sends
# the animations after the objects they animate (meshcat sends the root node's animation
# first, so a page opened later binds it to empty groups), and ends at EOF on stdin.
#
# What it accepts: on ZMQ (a ROUTER socket, so that no peer can make it wait for another)
# only peers that log in with the random token it printed on its stdout (read by its
# parent only): ZMTP's PLAIN mechanism, checked by its own ZAP handler while the peer
# connects, so that no other process gets a message to it at all (a message part bigger
# than max_message disconnects the peer before it is read, a handshake included). Of
# these, only requests [token, command, ...] from a REQ socket, and of these only meshcat's
# scene commands, "batch" (several of them in one request, one answer, data split into
# continuation triples (b"+", b"", more data)), "url" and "get_scene"; anything else is
# dropped unanswered. Over HTTP and the websocket: only requests whose Host header names a
# loopback address with the server's port (no DNS rebinding), else 403; nothing from the
# page (images are never asked for), at most max_pages pages at once (503). A page whose
# connection is gone is dropped (its error is never the viewer's), one that does not read
# what it is sent is skipped and then closed, so that the server's memory stays bounded.
_SERVER_SOURCE = r'''
import asyncio, base64, hmac, os, socket, sys, time

def main(host, max_message, max_pages, page_lag, page_stale):
    import tornado.httpserver, tornado.ioloop, tornado.netutil, tornado.web
    import tornado.websocket, zmq
    from zmq.eventloop.zmqstream import ZMQStream
    from meshcat.servers.tree import SceneTree, walk
    from meshcat.servers.zmqserver import (
        MESHCAT_COMMANDS, VIEWER_HTML, VIEWER_ROOT, StaticFileHandlerNoCache,
        ZMQWebSocketBridge,
    )

    token = os.urandom(32).hex().encode()
    commands = {c.encode() for c in MESHCAT_COMMANDS}

    class Answer:
        """Stands in for the REP socket while meshcat's handler runs: keeps its answer."""
        data = b"error: no answer"

        def send(self, data):
            self.data = data

    class Page(tornado.websocket.WebSocketHandler):
        """A page's websocket: what was sent to it and not yet taken, and since when it is
        behind (None: it has every frame)."""

        def initialize(self, bridge):
            self.bridge = bridge
            self.backlog = 0
            self.largest = 0
            self.behind = None

        async def get(self, *args, **kwargs):
            if len(self.bridge.websocket_pool) >= max_pages:
                self.set_status(503)
                self.set_header("Connection", "close")
                self.finish("too many pages")
                return
            await super().get(*args, **kwargs)

        def open(self):
            if len(self.bridge.websocket_pool) >= max_pages:
                self.bridge.drop(self)
                return
            # what the kernel holds for the page is bounded too (256 kB, not up to 4 MB)
            self.ws_connection.stream.socket.setsockopt(
                socket.SOL_SOCKET, socket.SO_SNDBUF, 1 << 18
            )
            self.bridge.websocket_pool.add(self)
            self.bridge.send_scene(self)

        def on_message(self, message):
            pass  # the page has nothing to say (images are never asked for)

        def on_close(self):
            self.bridge.websocket_pool.discard(self)

    class LoopbackBridge(ZMQWebSocketBridge):
        def __init__(self):
            self.host = host
            self.websocket_pool = set()
            self.targets = None
            self.tree = SceneTree()
            self.ioloop = tornado.ioloop.IOLoop.current()
            sockets = tornado.netutil.bind_sockets(0, address=host)
            self.fileserver_port = sockets[0].getsockname()[1]
            self.app = self.make_app()
            self.http_server = tornado.httpserver.HTTPServer(
                self.app, idle_connection_timeout=10.0
            )
            self.http_server.add_sockets(sockets)
            self.web_url = "http://%s:%d/static/" % (host, self.fileserver_port)
            self.zap_socket, self.zap_stream = self.setup_zap()
            self.zmq_socket, self.zmq_stream, _ = self.setup_zmq("tcp://%s:*" % host)
            self.zmq_url = self.zmq_socket.getsockopt_string(zmq.LAST_ENDPOINT)

        # ---- HTTP: only our own Host headers
        def make_app(self):
            app = tornado.web.Application(
                [
                    (
                        r"/static/(.*)",
                        StaticFileHandlerNoCache,
                        {"path": VIEWER_ROOT, "default_filename": VIEWER_HTML},
                    ),
                    (r"/", Page, {"bridge": self}),
                ],
                websocket_max_message_size=1 << 16,
            )
            names = {host, "127.0.0.1", "localhost", "[::1]"}
            allowed = {"%s:%d" % (name, self.fileserver_port) for name in names}
            find_handler = app.find_handler

            def guarded(request, **kwargs):
                if request.headers.get("Host", "").strip().lower() not in allowed:
                    return app.get_handler_delegate(
                        request, tornado.web.ErrorHandler, {"status_code": 403}
                    )
                return find_handler(request, **kwargs)

            app.find_handler = guarded
            return app

        # ---- the pages
        def write(self, page, data):
            """Queue one message to a page; a page whose connection is gone is dropped."""
            try:
                future = page.write_message(data, binary=True)
            except Exception:  # closed or closing: the page's trouble, not ours
                self.drop(page)
                return
            size = len(data) + 1024  # with what the server holds for each message
            page.backlog += size
            page.largest = max(page.largest, size)

            def taken(future):
                page.backlog -= size
                if future.cancelled() or future.exception() is not None:
                    self.drop(page)
                elif page.backlog == 0:
                    page.largest = 0
                    if page.behind is not None and page in self.websocket_pool:
                        page.behind = None  # it has caught up: the whole scene again
                        self.send_scene(page)

            future.add_done_callback(taken)

        def drop(self, page):
            """Forget a page and close its connection at once (freeing what it holds)."""
            self.websocket_pool.discard(page)
            connection = page.ws_connection
            if connection is not None and connection.stream is not None:
                connection.stream.close()

        def begin_frame(self):
            """The pages that get the commands of this request: those not behind."""
            now = time.monotonic()
            self.targets = []
            for page in list(self.websocket_pool):
                if page.behind is None and page.backlog <= page_lag + page.largest:
                    self.targets.append(page)
                elif page.behind is None:
                    page.behind = now
                elif now - page.behind > page_stale:
                    self.drop(page)

        def forward_to_websockets(self, frames):
            pages = self.websocket_pool if self.targets is None else self.targets
            for page in list(pages):
                self.write(page, frames[2])

        def send_image(self, data):
            pass  # images are never asked for

        # ---- ZMQ: only our own peers and requests
        def setup_zap(self):
            # ZMTP's authentication handler (ZAP) of this context: a peer logs in with the
            # token while it connects, or is disconnected before it can send anything
            socket = self.context.socket(zmq.REP)
            socket.setsockopt(zmq.LINGER, 0)
            socket.bind("inproc://zeromq.zap.01")
            stream = ZMQStream(socket)
            stream.on_recv(self.handle_zap)
            return socket, stream

        def handle_zap(self, frames):
            # [version, request id, domain, address, identity, mechanism, credentials...]
            ok = (
                len(frames) == 8
                and frames[5] == b"PLAIN"
                and hmac.compare_digest(frames[7], token)
            )
            request_id = frames[1] if len(frames) > 1 else b""
            status = [b"200", b"OK"] if ok else [b"400", b"refused"]
            self.zap_socket.send_multipart([b"1.0", request_id, *status, b"", b""])

        def setup_zmq(self, url):
            socket = self.context.socket(zmq.ROUTER)
            socket.setsockopt(zmq.LINGER, 0)
            socket.setsockopt(zmq.MAXMSGSIZE, max_message)
            socket.setsockopt(zmq.HANDSHAKE_IVL, 5000)
            socket.setsockopt(zmq.PLAIN_SERVER, 1)
            socket.setsockopt(zmq.ZAP_DOMAIN, b"robin_pin")
            socket.bind(url)
            stream = ZMQStream(socket)
            stream.on_recv(self.handle_zmq)
            return socket, stream, url

        def handle_zmq(self, frames):
            # a REQ peer's request arrives as [peer, b"", token, command, ...]
            if len(frames) < 4 or frames[1] != b"" or not hmac.compare_digest(frames[2], token):
                return  # not ours: dropped, and nobody waits for an answer
            try:
                answer = self.answer(frames[3:])
            except Exception as error:  # a bad request of ours: say so, stay up
                answer = ("error: %s: %s" % (type(error).__name__, error)).encode()
            finally:
                self.targets = None
            self.zmq_socket.send_multipart([frames[0], b"", answer])

        def answer(self, request):
            command = request[0]
            if command == b"batch":
                parts = request[1:]
                if len(parts) % 3:
                    return b"error: a batch holds (command, path, data) triples"
                items = []
                for i in range(0, len(parts), 3):
                    command, path, data = parts[i : i + 3]
                    if command != b"+":
                        items.append((command, path, [data]))
                    elif items and path == b"":
                        items[-1][2].append(data)
                    else:
                        return b"error: a continuation without its command"
                self.begin_frame()
                for command, path, data in items:
                    answer = self.command([command, path, b"".join(data)])
                    if answer != b"ok":
                        return answer
                return b"ok"
            if command == b"get_scene" and len(request) == 1:
                return self.static_html().encode("utf-8")
            if command == b"url" and len(request) == 1:
                return self.web_url.encode("utf-8")
            self.begin_frame()
            return self.command(request)

        def command(self, frames):
            """One of meshcat's scene commands, run by meshcat's own handler."""
            if len(frames) != 3 or frames[0] not in commands:
                return b"error: refused"
            answer, socket = Answer(), self.zmq_socket
            self.zmq_socket = answer
            try:
                ZMQWebSocketBridge.handle_zmq(self, frames)
            finally:
                self.zmq_socket = socket
            return answer.data

        # ---- the scene
        def scene_commands(self):
            first, last = [], []
            for node in walk(self.tree):
                if node.object is not None:
                    first.append(node.object)
                first.extend(node.properties)
                if node.transform is not None:
                    first.append(node.transform)
                if node.animation is not None:
                    last.append(node.animation)
            return first + last

        def send_scene(self, page):
            for data in self.scene_commands():
                self.write(page, data)

        def static_html(self):
            with open(os.path.join(VIEWER_ROOT, "main.min.js")) as f:
                script = f.read()
            payload = ",\n".join(
                '"%s"' % base64.b64encode(c).decode() for c in self.scene_commands()
            )
            return HTML % (script, payload)

    async def run():
        bridge = LoopbackBridge()
        print("zmq_url=" + bridge.zmq_url, flush=True)
        print("web_url=" + bridge.web_url, flush=True)
        print("token=" + token.decode(), flush=True)
        null = os.open(os.devnull, os.O_WRONLY)
        os.dup2(null, 1)
        os.dup2(null, 2)
        done = asyncio.Event()
        loop = asyncio.get_running_loop()

        def on_stdin():
            if not os.read(0, 4096):
                done.set()

        loop.add_reader(0, on_stdin)
        await done.wait()
        bridge.http_server.stop()
        bridge.zmq_socket.close(linger=0)
        bridge.zap_socket.close(linger=0)

    asyncio.run(run())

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

main(sys.argv[1], *map(int, sys.argv[2:5]), float(sys.argv[5]))
'''


class MeshcatServer:
    """meshcat's ZMQ/websocket bridge in a child process bound to a loopback ``host`` only.

    Both ports are chosen free by the child. ``web_url`` is the page to open; ``zmq_url``
    and ``token`` the address and the key of its ZMQ socket, which takes only peers that
    log in with the key (ZMTP PLAIN, user ``robin_pin``, password ``token``) and of their
    requests only those that carry it (as :class:`RobinViewer` sends them; meshcat's own
    ``meshcat.Visualizer`` is refused). Its web server answers only requests for a loopback
    host with its port (``127.0.0.1``, ``localhost``, ``[::1]``), others get 403. Use it as
    a context manager or call :meth:`close`; it is closed at interpreter exit in any case.
    ``timeout`` [s]: how long it may take to start.
    """

    def __init__(self, host: str = "127.0.0.1", timeout: float = 30.0) -> None:
        timeout = real("timeout", timeout, within=STARTUP)
        try:
            address = ipaddress.ip_address(host)
        except ValueError:
            address = None
        if address is None or address.version != 4 or not address.is_loopback:
            raise ParameterError(f"host must be an IPv4 loopback address, got {host!r}")
        self.host = host
        self.process = subprocess.Popen(
            [
                sys.executable,
                "-u",
                "-c",
                _SERVER_SOURCE,
                host,
                *map(str, (MAX_MESSAGE, MAX_PAGES, PAGE_LAG, PAGE_STALE)),
            ],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            start_new_session=True,  # a terminal's Ctrl-C is the parent's to handle
        )
        atexit.register(self.close)
        try:
            lines = self._read_lines(3, timeout)
            self.zmq_url = lines[0].removeprefix("zmq_url=")
            self.web_url = lines[1].removeprefix("web_url=")
            self.token = lines[2].removeprefix("token=").encode()
        except BaseException:
            self.close()
            raise

    def _read_lines(self, count: int, timeout: float) -> list[str]:
        assert self.process.stdout is not None
        deadline = time.monotonic() + timeout
        buffer = b""
        with selectors.DefaultSelector() as selector:
            selector.register(self.process.stdout, selectors.EVENT_READ)
            while buffer.count(b"\n") < count:
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    raise ViewerError(f"the MeshCat server did not start within {timeout} s")
                if not selector.select(remaining):
                    continue
                chunk = os.read(self.process.stdout.fileno(), 4096)
                if not chunk:
                    self.process.wait(timeout=5)
                    assert self.process.stderr is not None
                    error = self.process.stderr.read().decode(errors="replace").strip()
                    raise ViewerError(
                        f"the MeshCat server exited with code {self.process.returncode}: "
                        f"{error or 'no message'}"
                    )
                buffer += chunk
        return buffer.decode().splitlines()[:count]

    @property
    def pid(self) -> int:
        """Process id of the server child."""
        return self.process.pid

    @property
    def alive(self) -> bool:
        """Whether the server child is still running."""
        return self.process.poll() is None

    def close(self, timeout: float = 5.0) -> None:
        """End the server child (EOF on its stdin, then SIGKILL after ``timeout`` s)."""
        atexit.unregister(self.close)
        process = self.process
        if process.poll() is None:
            with contextlib.suppress(OSError):
                process.stdin.close()
            try:
                process.wait(timeout=timeout)
            except subprocess.TimeoutExpired:
                process.kill()
                process.wait()
        for stream in (process.stdin, process.stdout, process.stderr):
            if stream is not None:
                with contextlib.suppress(OSError):
                    stream.close()

    def __enter__(self) -> MeshcatServer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __repr__(self) -> str:
        state = "running" if self.alive else "closed"
        return f"<MeshcatServer {getattr(self, 'web_url', '?')} pid={self.pid} {state}>"


# --------------------------------------------------------------------------- the link


_CONTEXT = zmq.Context()
#: How much later than its own deadline [s] a frame in flight makes the view count as gone
#: even if the sender thread has not said so (a backstop: the thread should say so first).
GRACE = 0.5
#: The longest the sender thread waits [s] before it looks at the clock again.
_POLL = 0.05


class _Channel:
    """The ZMQ link of a :class:`RobinViewer` to its server, in place of meshcat's
    ``ViewerWindow``: whatever the meshcat nodes send is recorded, keyed by command, path
    (and property), a newer command replacing an older one of the same key.

    :meth:`submit` hands the recorded commands to a sender thread and returns at once: the
    thread sends them in one request, and while it waits for the answer newer frames merge
    into one pending frame (a queue of one frame, the newest command of every key: older
    frames are dropped, never the state they set). An answer that does not come within
    ``timeout`` s, or a ZMQ error, ends the live view: :attr:`error` holds why (the socket
    is closed with LINGER 0 and opened again, a REQ socket being stuck after a timeout).
    Every wait has a deadline on the monotonic clock (an interrupted system call does not
    restart it), and :meth:`check`, run by the viewer at each frame, ends the view itself
    when the frame in flight or the pending one is :data:`GRACE` s past its deadline, or
    the thread is gone, whatever holds the thread up.
    :meth:`flush` sends the recorded and pending commands and waits for the answer (at most
    ``SLOW_FACTOR * timeout``); :meth:`request` asks the server for something."""

    def __init__(self, server: MeshcatServer, timeout: float) -> None:
        self.server = server
        self.web_url = server.web_url
        self.zmq_url = server.zmq_url
        self.timeout = timeout
        self.error: ViewerError | None = None
        self.frames_sent = 0
        self.frames_dropped = 0
        self._token = server.token
        self._recorded: dict[tuple[str, ...], dict] = {}
        self._pending: dict[tuple[str, ...], dict] = {}
        self._wake = threading.Condition()
        self._io = threading.Lock()  # held by whoever uses the socket
        self._closing = False
        # (deadline, timeout) by which the server must have answered, or None when nothing
        # is in flight nor pending (changed under self._wake)
        self._due: tuple[float, float] | None = None
        self._socket = self._connect()
        self._thread = threading.Thread(target=self._run, name="robin_pin viewer", daemon=True)
        self._thread.start()

    # -- the meshcat window interface
    def send(self, command: object) -> None:
        data = command.lower()
        key = (data["type"], data["path"], data.get("property", ""))
        self._recorded.pop(key, None)  # a later command goes after the earlier ones
        self._recorded[key] = data

    def discard(self) -> None:
        """Forget the recorded commands."""
        self._recorded = {}

    def close(self) -> None:
        """Stop the sender thread; it closes the socket (at once, or after its answer)."""
        with self._wake:
            self._closing = True
            self._wake.notify_all()
        self._thread.join(timeout=0.2)

    def check(self) -> ViewerError | None:
        """:attr:`error`, after ending the view if its sender is held up past its deadline
        (by :data:`GRACE` s) or gone."""
        if self.error is None and not self._closing:
            due = self._due
            if due is not None and time.monotonic() > due[0] + GRACE:
                self._fail(f"the MeshCat server did not answer within {due[1]:g} s")
            elif not self._thread.is_alive():
                self._fail("the MeshCat link's sender thread ended")
        return self.error

    # -- sending
    def submit(self) -> None:
        """Hand the recorded commands to the sender thread, without waiting."""
        frame, self._recorded = self._recorded, {}
        if not frame:
            return
        with self._wake:
            if self._pending:
                self.frames_dropped += 1
            _merge(self._pending, frame)
            if self._due is None:
                self._due = (time.monotonic() + self.timeout, self.timeout)
            self._wake.notify_all()

    def flush(self) -> None:
        """Send the recorded and pending commands and wait for the server's answer."""
        self.request()

    def request(self, *parts: bytes) -> bytes:
        """Send what is recorded and pending, then the request ``parts`` (if any); return
        the answer to ``parts`` (b"ok" without). Raises ViewerError."""
        frame, self._recorded = self._recorded, {}
        timeout = SLOW_FACTOR * self.timeout
        if not self._io.acquire(timeout=timeout):
            raise self._fail(f"the MeshCat link stayed busy for {timeout:g} s")
        try:
            if self.error is not None:
                raise ViewerError(str(self.error))
            with self._wake:
                pending, self._pending = self._pending, {}
            _merge(pending, frame)
            if pending:
                self._exchange(_batch(pending), timeout)
            return self._exchange(parts, timeout) if parts else b"ok"
        finally:
            self._io.release()

    def _run(self) -> None:
        while True:
            with self._wake:
                while not self._pending and not self._closing:
                    self._wake.wait()
                if self._closing:
                    break
            with self._io:
                with self._wake:
                    frame, self._pending = self._pending, {}
                if frame and self.error is None:
                    try:
                        self._exchange(_batch(frame), self.timeout)
                        self.frames_sent += 1
                    except ViewerError:
                        pass  # kept in self.error
                    except Exception as error:  # whatever it is, the view is gone
                        self._fail(f"the MeshCat link failed: {type(error).__name__}: {error}")
        with self._io:
            self._socket.close(linger=0)

    def _connect(self) -> zmq.Socket:
        socket = _CONTEXT.socket(zmq.REQ)
        socket.setsockopt(zmq.LINGER, 0)
        socket.setsockopt(zmq.PLAIN_USERNAME, b"robin_pin")  # the server's login
        socket.setsockopt(zmq.PLAIN_PASSWORD, self._token)
        socket.connect(self.zmq_url)
        return socket

    def _fail(self, message: str) -> ViewerError:
        if self.error is None:
            self.error = ViewerError(message)
        return self.error

    def _exchange(self, parts: Sequence[bytes], timeout: float) -> bytes:
        """One request and its answer, within ``timeout`` s in all (the caller holds the
        socket). An answer other than ``ok`` to a scene command is an error."""
        deadline = time.monotonic() + timeout
        with self._wake:
            self._due = (deadline, timeout)
        socket = self._socket
        try:
            _wait(socket, zmq.POLLOUT, deadline)
            socket.send_multipart([self._token, *parts], flags=zmq.NOBLOCK, copy=False)
            _wait(socket, zmq.POLLIN, deadline)
            answer = socket.recv(zmq.NOBLOCK)
        except zmq.ZMQError as error:
            socket.close(linger=0)
            self._socket = self._connect()
            if isinstance(error, zmq.Again):
                message = f"the MeshCat server did not answer within {timeout:g} s"
            else:
                message = f"the MeshCat server stopped answering: {error}"
            raise self._fail(message) from None
        finally:
            with self._wake:  # a pending frame is due one timeout from now
                self._due = None
                if self._pending:
                    self._due = (time.monotonic() + self.timeout, self.timeout)
        if answer.startswith(b"error") or (parts[0] == b"batch" and answer != b"ok"):
            raise self._fail(f"the MeshCat server refused {parts[0].decode()}: {answer[:200]!r}")
        return answer


def _wait(socket: zmq.Socket, event: int, deadline: float) -> None:
    """Wait until ``socket`` is ready for ``event`` (zmq.POLLIN, zmq.POLLOUT), raising
    zmq.Again at ``deadline`` (monotonic). It waits on the socket's file descriptor with
    ``select.poll``, which keeps its deadline when a signal interrupts it (pyzmq's own waits
    start their timeout again), and looks at the socket's state at least every
    :data:`_POLL` s (the descriptor only signals changes)."""
    poller = select.poll()
    poller.register(socket.getsockopt(zmq.FD), select.POLLIN)
    while not socket.getsockopt(zmq.EVENTS) & event:
        remaining = deadline - time.monotonic()
        if remaining <= 0:
            raise zmq.Again()
        poller.poll(math.ceil(1000 * min(remaining, _POLL)))


def _merge(into: dict, frame: dict) -> None:
    for key, data in frame.items():
        into.pop(key, None)
        into[key] = data


def _batch(frame: dict) -> list[bytes | memoryview]:
    """The request of a frame: b"batch", then (command, path, data) triples, data longer
    than :data:`CHUNK` continued in triples (b"+", b"", the next chunk)."""
    parts: list[bytes | memoryview] = [b"batch"]
    for data in frame.values():
        packed = memoryview(umsgpack.packb(data))
        parts += [data["type"].encode(), data["path"].encode(), packed[:CHUNK]]
        for start in range(CHUNK, len(packed), CHUNK):
            parts += [b"+", b"", packed[start : start + CHUNK]]
    return parts


# --------------------------------------------------------------------------- geometry


def _rgb(colour: int) -> list[float]:
    return [((colour >> shift) & 0xFF) / 255.0 for shift in (16, 8, 0)]


def _rotation_y_to(direction: np.ndarray, normal: np.ndarray) -> np.ndarray:
    """A rotation whose y column is ``direction`` (unit) and x column ``normal`` (unit, _|_)."""
    z = np.cross(normal, direction)
    return np.column_stack([normal, direction, z])


def _homogeneous(rotation: np.ndarray, translation: Sequence[float]) -> np.ndarray:
    matrix = np.eye(4)
    matrix[:3, :3] = rotation
    matrix[:3, 3] = translation
    return matrix


def _annulus(
    centre: tuple[float, float], inner: float, outer: float, rings: int = 1, n: int = 96
) -> tuple[np.ndarray, np.ndarray]:
    """Vertices (N, 2) in (l, z) [m] and triangles (M, 3) of an annulus (rings radial steps)."""
    angles = np.linspace(0.0, 2.0 * math.pi, n, endpoint=False)
    radii = np.linspace(inner, outer, rings + 1)
    vertices = np.concatenate(
        [
            np.column_stack([centre[0] + r * np.cos(angles), centre[1] + r * np.sin(angles)])
            for r in radii
        ]
    )
    faces = []
    for k in range(rings):
        for i in range(n):
            a, b = k * n + i, k * n + (i + 1) % n
            faces += [[a, b, b + n], [a, b + n, a + n]]
    return vertices, np.array(faces, dtype=np.uint32)


def _link_transforms(
    starts: np.ndarray, ends: np.ndarray, normal: np.ndarray
) -> list[tuple[np.ndarray, float]]:
    """(pose without scale, length) of unit-length y-cylinders from ``starts`` to ``ends``."""
    out = []
    for start, end in zip(starts, ends, strict=True):
        vector = end - start
        length = float(np.linalg.norm(vector))
        direction = vector / length if length > 1e-12 else np.cross([0.0, 0.0, 1.0], normal)
        rotation = _rotation_y_to(direction, normal)
        out.append((_homogeneous(rotation, 0.5 * (start + end)), max(length, 1e-6)))
    return out


# --------------------------------------------------------------------------- viewer


class RobinViewer:
    """ROBIN on its pipe with the developed view beside it, in a MeshCat page.

    Parameters:

    - ``robot``: a ``pin.RobotWrapper`` (:func:`robin_pin.load`), drawn from its visual model;
    - ``pipe_radius`` R [m] (default: the description's); ``obstacles``: circular obstacles
      in the developed view (l, z, radius) [m], drawn as branch pipes; ``h_star`` h* [m]:
      draws the band at R + h* when given;
    - ``pipe_length`` [m] and ``pipe_centre`` z [m] of the drawn pipe (default: centred on
      the home posture's extremal points and the obstacles); ``branch_length`` [m] of the
      branch pipes beyond the main pipe's surface;
    - ``points``: the extremal frames P_i (link order), ``probe``: the probe frame;
    - ``trail_length``: number of past probe positions kept in the trail;
    - ``view_gap`` [m]: distance from the pipe surface to the developed view's near edge;
    - ``server``: a running :class:`MeshcatServer` to use (not closed by :meth:`close`);
      without it the viewer starts and owns one; ``open_browser``: open the page;
      ``verbose``: print the page's URL;
    - ``timeout`` [s]: how long the server may take to answer a frame of the live view
      before the view counts as gone (loading the scene, an animation or the page may take
      ten times as long).

    Ranges: lengths (``pipe_length``, ``branch_length``) 1 mm to 10 m, ``h_star`` and
    ``view_gap`` 0 to 10 m, ``pipe_centre`` within 1 km, ``trail_length`` 2 to 100 000,
    ``timeout`` 0.05 to 60 s; anything else is a ParameterError naming the value.

    :meth:`display` draws a configuration without waiting for the server: the frame goes to
    a sender thread, which keeps only the newest one while the server is busy. A server
    that ended, or did not answer within ``timeout``, ends the live view: :attr:`error`
    says why, and :meth:`display` raises it as a ViewerError from then on (the caller stops
    or goes on without the view). :meth:`animate` loads a whole trajectory as a MeshCat
    animation, :meth:`static_html` / :meth:`save_html` write a self-contained page: these
    wait for the server's answer (ViewerError if it does not come).
    """

    def __init__(
        self,
        robot: pin.RobotWrapper,
        pipe_radius: float | None = None,
        obstacles: Sequence[CircularObstacle] = (),
        h_star: float | None = None,
        *,
        pipe_length: float = 1.5,
        pipe_centre: float | None = None,
        branch_length: float = 0.3,
        points: Sequence[str] = EXTREMAL_FRAMES,
        probe: str = PROBE_FRAME,
        trail_length: int = 500,
        view_gap: float = 0.6,
        server: MeshcatServer | None = None,
        open_browser: bool = False,
        verbose: bool = True,
        timeout: float = ANSWER_TIMEOUT,
    ) -> None:
        if not isinstance(robot, pin.RobotWrapper):
            raise ParameterError(f"robot must be a pin.RobotWrapper, got {robot!r}")
        radius = default_parameters()["pipe_radius"] if pipe_radius is None else pipe_radius
        self.radius = check_radius(radius)
        self.h_star = None if h_star is None else real("h_star", h_star, within=GAP)
        self.pipe_length = real("pipe_length", pipe_length, within=LENGTH)
        self.branch_length = real("branch_length", branch_length, within=LENGTH)
        self.view_gap = real("view_gap", view_gap, within=GAP)
        self.timeout = real("timeout", timeout, within=ANSWER)
        trail_length = _integer("trail_length", trail_length, TRAIL)
        for name, flag in (("open_browser", open_browser), ("verbose", verbose)):
            if not isinstance(flag, bool | np.bool_):
                raise ParameterError(f"{name} must be True or False, got {flag!r}")
        if server is not None and not isinstance(server, MeshcatServer):
            raise ParameterError(f"server must be a MeshcatServer, got {server!r}")
        if isinstance(points, str) or len(points) < 1:
            raise ParameterError(f"points must be a sequence of frame names, got {points!r}")
        self.robot = robot
        self.model = robot.model
        self.point_ids = [frame_id(self.model, name) for name in points]
        self.probe_id = frame_id(self.model, probe)
        self.objective = Objective(
            self.radius,
            tuple(obstacles),
            h_star=0.0 if self.h_star is None else self.h_star,
            n_points=len(self.point_ids),
            margin=0.0,
        )
        self.obstacles: tuple[CircularObstacle, ...] = self.objective.obstacles
        self.data = self.model.createData()
        home = robot.q0 if getattr(robot, "q0", None) is not None else pin.neutral(self.model)
        if pipe_centre is None:
            pin.framesForwardKinematics(self.model, self.data, check_vector(home, self.model.nq))
            zs = [self.data.oMf[i].translation[2] for i in self.point_ids]
            zs += [o.z for o in self.obstacles]
            pipe_centre = 0.5 * (min(zs) + max(zs))
        self.pipe_centre = real("pipe_centre", pipe_centre, within=POSITION)
        self._trail: deque[np.ndarray] = deque(maxlen=trail_length)
        self._colours: dict[str, int] = {}
        self._heading_visible = True
        self.terms: ObjectiveTerms | None = None

        self._own_server = server is None
        self._closed = False
        self._channel: _Channel | None = None
        if server is not None and not server.alive:
            raise ViewerError(f"the MeshCat server (pid {server.pid}) is not running")
        self.server = MeshcatServer() if server is None else server
        atexit.register(self.close)
        try:
            self._channel = _Channel(self.server, self.timeout)
            self.vis = meshcat.Visualizer(window=self._channel)
            self.root = self.vis["robin"]
            self._viz = MeshcatVisualizer(self.model, None, robot.visual_model, data=self.data)
            self._viz.initViewer(viewer=self.vis)
            self._viz.loadViewerModel(rootNodeName="robin/robot")
            self._build_scene()
            self._draw(home)
            self._channel.flush()  # the scene is there before the page is opened
        except BaseException:
            self.close()
            raise
        if verbose:
            print(f"robin_pin viewer: {self.url}", flush=True)
        if open_browser:
            webbrowser.open(self.url, new=2)

    # ------------------------------------------------------------------ layout

    @property
    def url(self) -> str:
        """The page of the live scene (loopback only)."""
        return self.server.web_url

    @property
    def sheet_origin(self) -> np.ndarray:
        """Frame-0 position [m] of (l, z) = (0, 0) of the developed view; l runs along y_0."""
        return np.array([0.0, self.radius + self.view_gap + math.pi * self.radius, 0.0])

    def sheet_point(self, lz: np.ndarray, lift: float = 0.0) -> np.ndarray:
        """Frame-0 positions (..., 3) [m] of developed-view points ``lz`` (..., 2) = (l, z),
        ``lift`` [m] in front of the sheet (towards +x_0)."""
        lz = np.asarray(lz, dtype=float)
        out = np.empty((*lz.shape[:-1], 3))
        out[..., 0] = lift
        out[..., 1] = self.sheet_origin[1] + lz[..., 0]
        out[..., 2] = lz[..., 1]
        return out

    def _surface_point(self, lz: np.ndarray, lift: float = 0.0) -> np.ndarray:
        """Frame-0 positions of developed-view points wrapped onto the pipe surface."""
        phi = lz[..., 0] / self.radius
        rho = self.radius + lift
        return np.stack([rho * np.cos(phi), rho * np.sin(phi), lz[..., 1]], axis=-1)

    def _scene_centre(self) -> np.ndarray:
        left = -(self.radius + 0.45)
        right = self.sheet_origin[1] + math.pi * self.radius
        return np.array([0.0, 0.5 * (left + right), self.pipe_centre])

    # ------------------------------------------------------------------ static scene

    def _build_scene(self) -> None:
        R, half = self.radius, 0.5 * self.pipe_length
        zc = self.pipe_centre
        centre = self._scene_centre()
        self.root.set_transform(_homogeneous(np.eye(3), -centre))
        for node in ("/Background", "/Grid", "/Axes"):
            self.vis[node].set_property("visible", False)
        # the orbit camera looks at the origin; fit the picture into its 75 degree field of
        # view (4:3) with a margin. Its position is in three.js axes (x, z, -y).
        fov = math.tan(math.radians(37.5))
        half_width = centre[1] + R + 0.45
        distance = 1.2 * max(half_width / (fov * 4.0 / 3.0), 0.5 * self.pipe_length / fov)
        camera = np.array([distance * math.cos(0.15), -distance * math.sin(0.15), 0.1])
        self.vis["/Cameras/default/rotated/<object>"].set_property(
            "position", [float(camera[0]), float(camera[2]), float(-camera[1])]
        )

        along_z = _rotation_y_to(np.array([0.0, 0.0, 1.0]), np.array([1.0, 0.0, 0.0]))
        pipe = self.root["pipe"]
        pipe["main"].set_object(
            mg.Cylinder(self.pipe_length, R),
            mg.MeshPhongMaterial(color=PIPE_COLOUR, opacity=0.3, transparent=True),
        )
        pipe["main"].set_transform(_homogeneous(along_z, [0.0, 0.0, zc]))
        if self.h_star is not None and self.h_star > 0.0:
            pipe["band"].set_object(
                mg.Cylinder(self.pipe_length, R + self.h_star),
                mg.MeshLambertMaterial(color=BAND_COLOUR, opacity=0.12, transparent=True),
            )
            pipe["band"].set_transform(_homogeneous(along_z, [0.0, 0.0, zc]))

        sheet = self.root["sheet"]
        # the unrolled surface: l in [-pi R, pi R], z over the pipe's length
        sheet["surface"].set_object(
            mg.Box([0.002, 2.0 * math.pi * R, self.pipe_length]),
            mg.MeshBasicMaterial(color=SHEET_COLOUR),
        )
        sheet["surface"].set_transform(_homogeneous(np.eye(3), self.sheet_point([0.0, zc], -0.002)))
        lines = []
        for l in (-math.pi * R, -0.5 * math.pi * R, 0.0, 0.5 * math.pi * R, math.pi * R):
            lines += [[l, zc - half], [l, zc + half]]
        for z in (zc - half, zc + half):
            lines += [[-math.pi * R, z], [math.pi * R, z]]
        sheet["grid"].set_object(
            mg.LineSegments(
                mg.PointsGeometry(self.sheet_point(np.array(lines), 0.001).T.astype(np.float32)),
                mg.LineBasicMaterial(color=SHEET_LINE_COLOUR),
            )
        )

        for j, obstacle in enumerate(self.obstacles):
            self._build_obstacle(j, obstacle)

        r_point = 0.06 * R
        for i in range(len(self.point_ids)):
            self._set_mesh(sheet[f"points/{i}"], mg.Sphere(r_point), POINT_COLOUR)
        for i in range(len(self.point_ids) - 1):
            self._set_mesh(sheet[f"links/{i}"], mg.Cylinder(1.0, 0.025 * R), POINT_COLOUR)
        probe = sheet["probe"]
        arrow = 0.45 * R
        basic = mg.MeshBasicMaterial(color=PROBE_COLOUR)
        probe["dot"].set_object(mg.Sphere(0.08 * R), basic)
        probe["shaft"].set_object(mg.Cylinder(arrow, 0.02 * R), basic)
        probe["shaft"].set_transform(_homogeneous(np.eye(3), [0.0, 0.5 * arrow, 0.0]))
        probe["head"].set_object(mg.Cylinder(0.15 * R, radiusTop=0.0, radiusBottom=0.06 * R), basic)
        probe["head"].set_transform(_homogeneous(np.eye(3), [0.0, arrow + 0.075 * R, 0.0]))

    def _build_obstacle(self, j: int, obstacle: CircularObstacle) -> None:
        R, r = self.radius, obstacle.radius
        phi0 = obstacle.l / R
        radial = np.array([math.cos(phi0), math.sin(phi0), 0.0])
        inner = math.sqrt(max(R * R - r * r, 0.0))  # where the branch meets the main pipe
        outer = R + self.branch_length
        branch = self.root[f"obstacles/{j}/branch"]
        branch.set_object(
            mg.Cylinder(outer - inner, r),
            mg.MeshPhongMaterial(color=BRANCH_COLOUR, opacity=0.75, transparent=True),
        )
        rotation = _rotation_y_to(radial, np.array([0.0, 0.0, 1.0]))
        centre = 0.5 * (inner + outer) * radial + np.array([0.0, 0.0, obstacle.z])
        branch.set_transform(_homogeneous(rotation, centre))
        # the circle wrapped onto the pipe surface, as a thin ring
        width = 0.04 * R
        lz, faces = _annulus((obstacle.l, obstacle.z), r - width, r + width)
        self._set_mesh(
            self.root[f"obstacles/{j}/circle"],
            mg.TriangularMeshGeometry(self._surface_point(lz, 0.003), faces),
            OBSTACLE_COLOUR,
        )
        # in the developed view: a filled disc and its ring, with the copies one turn away,
        # clipped to the sheet
        centre_l = float(wrap_l(obstacle.l, R))
        fill_v, fill_f, ring_v, ring_f = [], [], [], []
        for shift in (-2.0 * math.pi * R, 0.0, 2.0 * math.pi * R):
            for vs, fs, (a, b, rings, lift) in (
                (fill_v, fill_f, (1e-4, r, 8, 0.002)),
                (ring_v, ring_f, (r - width, r + width, 1, 0.003)),
            ):
                v, f = _annulus((centre_l + shift, obstacle.z), a, b, rings)
                keep = np.all(np.abs(v[f, 0]) <= math.pi * R + 1e-9, axis=1)
                if keep.any():
                    offset = sum(len(x) for x in vs)
                    vs.append(self.sheet_point(v, lift))
                    fs.append(f[keep] + offset)
        sheet = self.root[f"sheet/obstacles/{j}"]
        sheet["fill"].set_object(
            mg.TriangularMeshGeometry(np.concatenate(fill_v), np.concatenate(fill_f)),
            mg.MeshBasicMaterial(color=OBSTACLE_FILL_COLOUR),
        )
        self._set_mesh(
            sheet["ring"],
            mg.TriangularMeshGeometry(np.concatenate(ring_v), np.concatenate(ring_f)),
            OBSTACLE_COLOUR,
        )

    def _set_mesh(self, node: meshcat.Visualizer, geometry: mg.Geometry, colour: int) -> None:
        node.set_object(geometry, mg.MeshBasicMaterial(color=colour))
        self._colours[node.path.lower()] = colour

    def _set_colour(self, node: meshcat.Visualizer, colour: int) -> None:
        """Recolour a node, sending a message only when its colour changes."""
        key = node.path.lower()
        if self._colours.get(key) != colour:
            node.set_property("color", [*_rgb(colour), 1.0])
            self._colours[key] = colour

    # ------------------------------------------------------------------ per configuration

    def _state(self, q: np.ndarray) -> dict:
        """Everything drawn for configuration ``q`` (frame 0) except the robot itself."""
        pin.framesForwardKinematics(self.model, self.data, q)
        origins = np.array([self.data.oMf[i].translation for i in self.point_ids])
        probe = self.data.oMf[self.probe_id]
        terms = self.objective.terms(origins)
        R = self.radius
        lz = terms.points[:, :2]
        ends = lz[:-1] + np.column_stack(
            [wrap_l(np.diff(lz[:, 0]), R), np.diff(lz[:, 1])]
        )  # each link drawn from its start, the short way round
        normal = np.array([1.0, 0.0, 0.0])
        links = _link_transforms(
            self.sheet_point(lz[:-1], 0.004), self.sheet_point(ends, 0.004), normal
        )
        l, z, _ = point_coordinates(probe.translation, R)
        try:
            alpha: float | None = float(developed_view(probe, R)[3])
        except SingularityError:  # the probe's z axis is radial: no heading
            alpha = None
        heading = 0.0 if alpha is None else alpha
        direction = np.array([0.0, math.cos(heading), math.sin(heading)])
        probe_pose = _homogeneous(
            _rotation_y_to(direction, normal), self.sheet_point(np.array([l, z]), 0.006)
        )
        point_in = np.any(terms.point_clearance < 0.0, axis=1)
        link_in = np.any(terms.link_clearance < 0.0, axis=1)
        obstacle_hit = np.any(terms.point_clearance < 0.0, axis=0) | np.any(
            terms.link_clearance < 0.0, axis=0
        )
        return {
            "terms": terms,
            "points": self.sheet_point(lz, 0.006),
            "links": links,
            "probe_pose": probe_pose,
            "probe_position": probe.translation.copy(),
            "probe_lz": np.array([l, z]),
            "alpha": alpha,
            "point_in": point_in,
            "link_in": link_in,
            "obstacle_hit": obstacle_hit,
        }

    def _check(self, q: object) -> np.ndarray:
        if self._closed:
            raise ViewerError("the viewer is closed")
        return check_vector(q, self.model.nq)

    @property
    def error(self) -> ViewerError | None:
        """Why the live view is gone (the server ended, did not answer within ``timeout``
        or refused a frame), or None while it works."""
        channel = self._channel
        if channel is None:
            return None
        if channel.error is None and not self.server.alive:
            code = self.server.process.returncode
            channel.error = ViewerError(
                f"the MeshCat server (pid {self.server.pid}) ended with exit code {code}"
            )
        return channel.check()

    @property
    def frames_sent(self) -> int:
        """Frames of :meth:`display` the server has answered."""
        return 0 if self._channel is None else self._channel.frames_sent

    @property
    def frames_dropped(self) -> int:
        """Frames of :meth:`display` replaced by a newer one before they could be sent."""
        return 0 if self._channel is None else self._channel.frames_dropped

    def _raise_if_gone(self) -> None:
        error = self.error
        if error is not None:
            raise ViewerError(str(error))

    def display(self, q: np.ndarray) -> ObjectiveTerms:
        """Draw configuration ``q`` (shape (nq,), finite) and return its objective terms.

        Updates the robot, the developed view (points, links, probe and heading), the trail
        and the warning colours. It does not wait for the server: the frame is sent by a
        thread, a newer frame replacing it while the server is busy. Raises
        ConfigurationError for a bad ``q``, ViewerError when the view is gone (see
        :attr:`error`) or closed.
        """
        q = self._check(q)
        self._raise_if_gone()
        try:
            terms = self._draw(q)
        except BaseException:
            self._discard()
            raise
        self._channel.submit()
        return terms

    def _draw(self, q: np.ndarray) -> ObjectiveTerms:
        """Record the commands that draw ``q`` (sent by the channel's submit or flush)."""
        self._viz.display(q)
        state = self._state(q)
        self._draw_state(state)
        self._trail.append(np.concatenate([state["probe_position"], state["probe_lz"]]))
        self._draw_trail(np.array(self._trail))
        self.terms = state["terms"]
        return self.terms

    def _discard(self) -> None:
        """Forget recorded commands and what they would have set (sent again in full)."""
        self._channel.discard()
        self._colours.clear()
        self._heading_visible = None

    def _draw_state(self, state: dict) -> None:
        sheet = self.root["sheet"]
        for i, (position, inside) in enumerate(
            zip(state["points"], state["point_in"], strict=True)
        ):
            node = sheet[f"points/{i}"]
            node.set_transform(_homogeneous(np.eye(3), position))
            self._set_colour(node, WARN_COLOUR if inside else POINT_COLOUR)
        for i, ((pose, length), inside) in enumerate(
            zip(state["links"], state["link_in"], strict=True)
        ):
            node = sheet[f"links/{i}"]
            node.set_transform(pose @ np.diag([1.0, length, 1.0, 1.0]))
            self._set_colour(node, WARN_COLOUR if inside else POINT_COLOUR)
        for j, hit in enumerate(state["obstacle_hit"]):
            colour = WARN_COLOUR if hit else OBSTACLE_COLOUR
            self._set_colour(self.root[f"obstacles/{j}/circle"], colour)
            self._set_colour(sheet[f"obstacles/{j}/ring"], colour)
        sheet["probe"].set_transform(state["probe_pose"])
        visible = state["alpha"] is not None
        if visible != self._heading_visible:
            for part in ("shaft", "head"):
                sheet[f"probe/{part}"].set_property("visible", visible)
            self._heading_visible = visible

    def _draw_trail(self, trail: np.ndarray) -> None:
        """Lines through past probe positions: ``trail`` (K, 5) = (x, y, z, l, z)."""
        if len(trail) == 1:
            trail = np.repeat(trail, 2, axis=0)
        material = mg.LineBasicMaterial(color=TRAIL_COLOUR)
        self.root["trail"].set_object(
            mg.Line(mg.PointsGeometry(trail[:, :3].T.astype(np.float32)), material)
        )
        lz = trail[:, 3:]
        pairs = np.stack([lz[:-1], lz[1:]], axis=1)  # (K-1, 2, 2)
        pairs = pairs[np.abs(pairs[:, 1, 0] - pairs[:, 0, 0]) < math.pi * self.radius]
        if len(pairs) == 0:
            pairs = np.stack([lz[-1:], lz[-1:]], axis=1)
        positions = self.sheet_point(pairs.reshape(-1, 2), 0.005)
        self.root["sheet/trail"].set_object(
            mg.LineSegments(mg.PointsGeometry(positions.T.astype(np.float32)), material)
        )

    def clear_trail(self) -> None:
        """Forget the probe trail (it restarts at the next :meth:`display`)."""
        self._trail.clear()

    # ------------------------------------------------------------------ trajectories

    def animate(
        self,
        trajectory: Iterable[np.ndarray],
        dt: float,
        *,
        play: bool = True,
        repetitions: int = 1,
    ) -> int:
        """Load a trajectory (configurations, ``dt`` [s] apart) as a MeshCat animation.

        Every configuration is checked first (ConfigurationError names the bad one). The
        robot, the developed-view points, links, probe and the warning colours are keyed
        at every step; the trail shows the whole path. The scene is left at the first
        configuration, and :meth:`static_html` then holds the animation. Returns the number
        of frames.
        """
        dt = real("dt", dt, within=FRAME_STEP)
        if not isinstance(play, bool | np.bool_):
            raise ParameterError(f"play must be True or False, got {play!r}")
        repetitions = _integer("repetitions", repetitions, REPETITIONS)
        qs = []
        for k, q in enumerate(trajectory):
            try:
                qs.append(self._check(q))
            except ConfigurationError as error:
                raise ConfigurationError(f"trajectory[{k}]: {error}") from None
        if not qs:
            raise ConfigurationError("trajectory is empty")
        animation = Animation(default_framerate=1.0 / dt)
        visual_model, visual_data = self._viz.visual_model, self._viz.visual_data
        nodes = [
            self._viz.getViewerNodeName(g, pin.GeometryType.VISUAL)
            for g in visual_model.geometryObjects
        ]
        trail = []
        for k, q in enumerate(qs):
            state = self._state(q)
            pin.updateGeometryPlacements(self.model, self.data, visual_model, visual_data)
            trail.append(np.concatenate([state["probe_position"], state["probe_lz"]]))
            with animation.at_frame(self.vis, k) as frame:
                for g, node in enumerate(nodes):
                    frame[node].set_transform(visual_data.oMg[g].homogeneous)
                sheet = frame["robin/sheet"]
                for i, (position, inside) in enumerate(
                    zip(state["points"], state["point_in"], strict=True)
                ):
                    sheet[f"points/{i}"].set_transform(_homogeneous(np.eye(3), position))
                    colour = WARN_COLOUR if inside else POINT_COLOUR
                    sheet[f"points/{i}/<object>"].set_property(
                        "material.color", "color", _rgb(colour)
                    )
                for i, ((pose, length), inside) in enumerate(
                    zip(state["links"], state["link_in"], strict=True)
                ):
                    sheet[f"links/{i}"].set_transform(pose)
                    sheet[f"links/{i}"].set_property("scale", "vector3", [1.0, length, 1.0])
                    colour = WARN_COLOUR if inside else POINT_COLOUR
                    sheet[f"links/{i}/<object>"].set_property(
                        "material.color", "color", _rgb(colour)
                    )
                for j, hit in enumerate(state["obstacle_hit"]):
                    colour = _rgb(WARN_COLOUR if hit else OBSTACLE_COLOUR)
                    frame[f"robin/obstacles/{j}/circle/<object>"].set_property(
                        "material.color", "color", colour
                    )
                    sheet[f"obstacles/{j}/ring/<object>"].set_property(
                        "material.color", "color", colour
                    )
                sheet["probe"].set_transform(state["probe_pose"])
        self._raise_if_gone()
        try:
            self._trail.clear()
            self._draw(qs[0])
            self._draw_trail(np.array(trail))
            self._trail.extend(trail[-self._trail.maxlen :])
            self.vis.set_animation(animation, play=play, repetitions=repetitions)
        except BaseException:
            self._discard()
            raise
        self._channel.flush()
        return len(qs)

    def static_html(self) -> str:
        """The scene as one self-contained HTML page (no network needed), animation included."""
        if self._closed:
            raise ViewerError("the viewer is closed")
        self._raise_if_gone()
        return self._channel.request(b"get_scene").decode("utf-8")

    def save_html(
        self,
        path: str | os.PathLike[str],
        trajectory: Iterable[np.ndarray] | None = None,
        dt: float = 0.05,
    ) -> Path:
        """Write :meth:`static_html` to ``path``, after :meth:`animate` of ``trajectory``
        (``dt`` [s] per step) when given. Returns the path."""
        if trajectory is not None:
            self.animate(trajectory, dt)
        path = Path(path)
        path.write_text(self.static_html(), encoding="utf-8")
        return path

    # ------------------------------------------------------------------ lifetime

    def close(self) -> None:
        """Disconnect, and end the server if this viewer started it. Idempotent."""
        atexit.unregister(self.close)
        if self._closed:
            return
        self._closed = True
        if self._channel is not None:
            self._channel.close()
        if self._own_server:
            self.server.close()

    def __enter__(self) -> RobinViewer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def save_animation_html(
    robot: pin.RobotWrapper,
    trajectory: Iterable[np.ndarray],
    path: str | os.PathLike[str],
    dt: float,
    **viewer_options: object,
) -> Path:
    """Write an offline HTML animation of ``trajectory`` (``dt`` [s] per step) to ``path``.

    ``viewer_options`` go to :class:`RobinViewer` (pipe_radius, obstacles, h_star, ...).
    The server it starts is ended before returning.
    """
    viewer_options.setdefault("verbose", False)
    with RobinViewer(robot, **viewer_options) as viewer:
        return viewer.save_html(path, trajectory, dt)
