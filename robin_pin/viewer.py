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
all interfaces). The child ends when :meth:`MeshcatServer.close` is called, at interpreter
exit, or when this process dies (it watches its stdin pipe).
"""

from __future__ import annotations

import atexit
import contextlib
import io
import ipaddress
import math
import os
import selectors
import subprocess
import sys
import time
import warnings
import webbrowser
from collections import deque
from collections.abc import Iterable, Sequence
from pathlib import Path

import numpy as np
import pinocchio as pin
import zmq

with warnings.catch_warnings():  # meshcat 0.3 imports the deprecated zmq.eventloop.ioloop
    warnings.simplefilter("ignore", DeprecationWarning)
    import meshcat
    import meshcat.geometry as mg
    from meshcat.animation import Animation
    from pinocchio.visualize import MeshcatVisualizer

from robin_pin.checks import real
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


# --------------------------------------------------------------------------- server

# Run in the child with ``python -c`` (so that it imports meshcat's server alone, not
# pinocchio). It subclasses meshcat 0.3's bridge without calling its __init__, which would
# listen on all interfaces, binds the ZMQ and HTTP sockets to ``host`` on free ports, sends
# the animations after the objects they animate (meshcat sends the root node's animation
# first, so a page opened later binds it to empty groups), and ends at EOF on stdin.
_SERVER_SOURCE = r'''
import asyncio, base64, os, sys

def main(host):
    import tornado.httpserver, tornado.ioloop, tornado.netutil, zmq
    from meshcat.servers.tree import SceneTree, walk
    from meshcat.servers.zmqserver import VIEWER_ROOT, ZMQWebSocketBridge

    class LoopbackBridge(ZMQWebSocketBridge):
        def __init__(self):
            self.host = host
            self.websocket_pool = set()
            self.tree = SceneTree()
            self.app = self.make_app()
            self.ioloop = tornado.ioloop.IOLoop.current()
            self.zmq_socket, self.zmq_stream, _ = self.setup_zmq("tcp://%s:*" % host)
            self.zmq_url = self.zmq_socket.getsockopt_string(zmq.LAST_ENDPOINT)
            sockets = tornado.netutil.bind_sockets(0, address=host)
            self.http_server = tornado.httpserver.HTTPServer(self.app)
            self.http_server.add_sockets(sockets)
            self.fileserver_port = sockets[0].getsockname()[1]
            self.web_url = "http://%s:%d/static/" % (host, self.fileserver_port)

        def commands(self):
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

        def send_scene(self, websocket):
            for data in self.commands():
                websocket.write_message(data, binary=True)

        def static_html(self):
            with open(os.path.join(VIEWER_ROOT, "main.min.js")) as f:
                script = f.read()
            payload = ",\n".join('"%s"' % base64.b64encode(c).decode() for c in self.commands())
            return HTML % (script, payload)

        def handle_zmq(self, frames):
            if frames[0] == b"get_scene":
                self.zmq_socket.send(self.static_html().encode("utf-8"))
            else:
                super().handle_zmq(frames)

    async def run():
        bridge = LoopbackBridge()
        print("zmq_url=" + bridge.zmq_url, flush=True)
        print("web_url=" + bridge.web_url, flush=True)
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

main(sys.argv[1])
'''


class MeshcatServer:
    """meshcat's ZMQ/websocket bridge in a child process bound to a loopback ``host`` only.

    Both ports are chosen free by the child. ``web_url`` is the page to open, ``zmq_url``
    the address for ``meshcat.Visualizer(zmq_url=...)``. Use it as a context manager or call
    :meth:`close`; it is closed at interpreter exit in any case.
    """

    def __init__(self, host: str = "127.0.0.1", timeout: float = 30.0) -> None:
        try:
            address = ipaddress.ip_address(host)
        except ValueError:
            address = None
        if address is None or address.version != 4 or not address.is_loopback:
            raise ParameterError(f"host must be an IPv4 loopback address, got {host!r}")
        self.host = host
        self.process = subprocess.Popen(
            [sys.executable, "-u", "-c", _SERVER_SOURCE, host],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            start_new_session=True,  # a terminal's Ctrl-C is the parent's to handle
        )
        atexit.register(self.close)
        try:
            lines = self._read_lines(2, timeout)
            self.zmq_url = lines[0].removeprefix("zmq_url=")
            self.web_url = lines[1].removeprefix("web_url=")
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
      ``verbose``: print the page's URL.

    :meth:`display` draws a configuration, :meth:`animate` a whole trajectory as a MeshCat
    animation, :meth:`static_html` / :meth:`save_html` write a self-contained page.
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
    ) -> None:
        if not isinstance(robot, pin.RobotWrapper):
            raise ParameterError(f"robot must be a pin.RobotWrapper, got {robot!r}")
        radius = default_parameters()["pipe_radius"] if pipe_radius is None else pipe_radius
        self.radius = check_radius(radius)
        self.h_star = None if h_star is None else real("h_star", h_star, non_negative=True)
        self.pipe_length = real("pipe_length", pipe_length, positive=True)
        self.branch_length = real("branch_length", branch_length, positive=True)
        self.view_gap = real("view_gap", view_gap, non_negative=True)
        if isinstance(trail_length, bool) or not isinstance(trail_length, int) or trail_length < 2:
            raise ParameterError(f"trail_length must be an integer >= 2, got {trail_length!r}")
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
        self.pipe_centre = real("pipe_centre", pipe_centre)
        self._trail: deque[np.ndarray] = deque(maxlen=trail_length)
        self._colours: dict[str, int] = {}
        self._heading_visible = True
        self.terms: ObjectiveTerms | None = None

        self._own_server = server is None
        self.server = MeshcatServer() if server is None else server
        self._closed = False
        atexit.register(self.close)
        try:
            with contextlib.redirect_stdout(io.StringIO()):  # meshcat prints its own banner
                self.vis = meshcat.Visualizer(zmq_url=self.server.zmq_url)
            self.vis.window.zmq_socket.setsockopt(zmq.RCVTIMEO, 30_000)
            self.vis.window.zmq_socket.setsockopt(zmq.LINGER, 0)
            self.root = self.vis["robin"]
            self._viz = MeshcatVisualizer(self.model, None, robot.visual_model, data=self.data)
            self._viz.initViewer(viewer=self.vis)
            self._viz.loadViewerModel(rootNodeName="robin/robot")
            self._build_scene()
            self.display(home)
        except zmq.ZMQError as error:
            self.close()
            raise ViewerError(f"the MeshCat server stopped answering: {error}") from error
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

    def display(self, q: np.ndarray) -> ObjectiveTerms:
        """Draw configuration ``q`` (shape (nq,), finite) and return its objective terms.

        Updates the robot, the developed view (points, links, probe and heading), the trail
        and the warning colours. Raises ConfigurationError for a bad ``q``.
        """
        q = self._check(q)
        try:
            self._viz.display(q)
            state = self._state(q)
            self._draw_state(state)
            self._trail.append(np.concatenate([state["probe_position"], state["probe_lz"]]))
            self._draw_trail(np.array(self._trail))
        except zmq.ZMQError as error:
            raise ViewerError(f"the MeshCat server stopped answering: {error}") from error
        self.terms = state["terms"]
        return self.terms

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
        dt = real("dt", dt, positive=True)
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
        try:
            self._trail.clear()
            self.display(qs[0])
            self._draw_trail(np.array(trail))
            self._trail.extend(trail[-self._trail.maxlen :])
            self.vis.set_animation(animation, play=play, repetitions=repetitions)
        except zmq.ZMQError as error:
            raise ViewerError(f"the MeshCat server stopped answering: {error}") from error
        return len(qs)

    def static_html(self) -> str:
        """The scene as one self-contained HTML page (no network needed), animation included."""
        if self._closed:
            raise ViewerError("the viewer is closed")
        try:
            return self.vis.static_html()
        except zmq.ZMQError as error:
            raise ViewerError(f"the MeshCat server stopped answering: {error}") from error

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
        vis = getattr(self, "vis", None)
        if vis is not None:
            vis.window.zmq_socket.close(linger=0)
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
