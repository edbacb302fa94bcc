"""The MeshCat server's child process, seen from its parent: start it, read its addresses,
end it.

The child runs :mod:`robin_pin.viewer.server` by its file path, with the limits of this
module on its command line; it binds both of its sockets to a loopback address only
(meshcat 0.3's ``meshcat-server`` listens on all interfaces), takes on its ZMQ socket only
peers that log in with the random key it gives its parent, and answers web requests for its
own loopback host and port only. The child ends when :meth:`MeshcatServer.close` is called,
at interpreter exit, or when this process dies (it watches its stdin pipe).
"""

from __future__ import annotations

import atexit
import contextlib
import ipaddress
import os
import selectors
import subprocess
import sys
import time
from pathlib import Path

from robin_pin.checks import Range, real
from robin_pin.exceptions import ParameterError, RobinError


class ViewerError(RobinError, RuntimeError):
    """The MeshCat server could not be started, or stopped answering."""


#: The server's program, run by its file path (see :mod:`robin_pin.viewer.server`).
SERVER_PROGRAM = Path(__file__).with_name("server.py")
#: Accepted start-up timeouts of the server [s].
STARTUP = Range(0.1, 600.0, "s")
#: The largest ZMQ message part the server takes [bytes]: libzmq disconnects a peer that
#: announces a bigger one before reading it (``zmq.MAXMSGSIZE``). The viewer's largest part
#: is a :data:`~robin_pin.viewer.channel.CHUNK` of a long animation (a scene command is at
#: most ~30 kB, a frame of the live view ~17 kB in all, an animation ~6 kB per frame: ~70 MB
#: for a 10 min run, sent in chunks).
MAX_MESSAGE = 2 << 20
#: The pages (websockets) the server serves at once; more are refused (503).
MAX_PAGES = 8
#: A page that has not taken this much [bytes] of what was sent to it (beyond its largest
#: message; each message counts 1 kB more, what the server holds for it) is behind: it
#: misses the frames until it has taken all, then gets the whole scene again; a page behind
#: for :data:`PAGE_STALE` s is closed. A frame of the live view is ~170 messages, ~17 kB.
PAGE_LAG = 2 << 20
PAGE_STALE = 10.0


class MeshcatServer:
    """meshcat's ZMQ/websocket bridge in a child process bound to a loopback ``host`` only.

    Both ports are chosen free by the child. ``web_url`` is the page to open,
    ``console_url`` the console page (with ``page_token``, the key of the console's page
    and socket); ``zmq_url`` and ``token`` the address and the key of its ZMQ socket, which
    takes only peers that log in with the key (ZMTP PLAIN, user ``robin_pin``, password
    ``token``) and of their requests only those that carry it (as
    :class:`~robin_pin.viewer.RobinViewer` sends them; meshcat's own
    ``meshcat.Visualizer`` is refused). Its web server answers only
    requests for a loopback host with its port (``127.0.0.1``, ``localhost``, ``[::1]``),
    others get 403. Use it as a context manager or call :meth:`close`; it is closed at
    interpreter exit in any case. ``timeout`` [s]: how long it may take to start.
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
                "-P",  # not the program's directory on sys.path: nothing of it shadows a module
                str(SERVER_PROGRAM),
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
            lines = self._read_lines(4, timeout)
            self.zmq_url = lines[0].removeprefix("zmq_url=")
            self.web_url = lines[1].removeprefix("web_url=")
            self.token = lines[2].removeprefix("token=").encode()
            self.page_token = lines[3].removeprefix("page_token=")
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
    def console_url(self) -> str:
        """The console page (:mod:`robin_pin.viewer.console`), its page token in the URL."""
        return self.web_url.removesuffix("static/") + "console?token=" + self.page_token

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
            assert process.stdin is not None  # started with stdin=PIPE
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
