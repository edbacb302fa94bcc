"""The link of a viewer to its MeshCat server: a ZMQ socket and the thread that sends.

:class:`Channel` stands in for meshcat's ``ViewerWindow``: the meshcat nodes of a viewer
send their commands to it, and it records them; :meth:`Channel.submit` hands a frame to a
sender thread and returns at once (a queue of one frame: while the server is busy, newer
frames replace the pending one). A server that did not answer within the viewer's
``timeout`` ends the live view once and for all (:attr:`Channel.error`). The deadline holds
whatever holds up the sender (signals interrupting its waits, a failure in it): the viewer's
:meth:`Channel.check` at each frame ends the view :data:`GRACE` s past it.
"""

from __future__ import annotations

import functools
import math
import select
import threading
import time
from collections.abc import Sequence
from typing import Any

import umsgpack
import zmq

from robin_pin.checks import Range
from robin_pin.viewer.process import MeshcatServer, ViewerError

#: How long [s] the server may take to answer one frame of the live view (``display``)
#: before the view counts as gone; loading a scene, an animation or the page may take
#: :data:`SLOW_FACTOR` times as long.
ANSWER_TIMEOUT = 2.0
SLOW_FACTOR = 10.0
#: Accepted answer timeouts [s].
ANSWER = Range(0.05, 60.0, "s")
#: Scene data longer than this [bytes] go to the server in chunks of this size (under the
#: server's :data:`~robin_pin.viewer.process.MAX_MESSAGE`).
CHUNK = 1 << 20
#: How much later than its own deadline [s] a frame in flight makes the view count as gone
#: even if the sender thread has not said so (a backstop: the thread should say so first).
GRACE = 0.5
#: The longest the sender thread waits [s] before it looks at the clock again.
_POLL = 0.05


@functools.cache
def _context() -> zmq.Context:
    """The ZMQ context of the viewers' links (made at the first link, not at import)."""
    return zmq.Context()


class Channel:
    """The ZMQ link of a :class:`~robin_pin.viewer.RobinViewer` to its server, in place of
    meshcat's ``ViewerWindow``: whatever the meshcat nodes send is recorded, keyed by
    command, path (and property), a newer command replacing an older one of the same key.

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
    def send(self, command: Any) -> None:  # a meshcat.commands object (untyped)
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
        socket = _context().socket(zmq.REQ)
        socket.setsockopt(zmq.LINGER, 0)
        socket.setsockopt(zmq.PLAIN_USERNAME, b"robin_pin")  # the server's login
        socket.setsockopt(zmq.PLAIN_PASSWORD, self._token)
        socket.connect(self.zmq_url)
        return socket

    def _fail(self, message: str) -> ViewerError:
        if self.error is None:
            self.error = ViewerError(message)
        return self.error

    def _exchange(self, parts: Sequence[bytes | memoryview], timeout: float) -> bytes:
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
            raise self._fail(
                f"the MeshCat server refused {bytes(parts[0]).decode()}: {answer[:200]!r}"
            )
        return answer


def _wait(socket: zmq.Socket, event: int, deadline: float) -> None:
    """Wait until ``socket`` is ready for ``event`` (zmq.POLLIN, zmq.POLLOUT), raising
    zmq.Again at ``deadline`` (monotonic). It waits on the socket's file descriptor with
    ``select.poll``, which keeps its deadline when a signal interrupts it (pyzmq's own waits
    start their timeout again), and looks at the socket's state at least every
    :data:`_POLL` s (the descriptor only signals changes)."""
    poller = select.poll()
    # pyzmq types getsockopt as int | bytes: FD and EVENTS are ints
    poller.register(socket.getsockopt(zmq.FD), select.POLLIN)  # type: ignore[arg-type]
    while not socket.getsockopt(zmq.EVENTS) & event:  # type: ignore[operator]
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
