"""The public viewer: ROBIN on its pipe with the developed view beside it, in a MeshCat page.

:class:`RobinViewer` checks its settings, starts (or shares) a
:class:`~robin_pin.viewer.process.MeshcatServer`, links to it through a
:class:`~robin_pin.viewer.channel.Channel`, draws the robot with Pinocchio's
:class:`pinocchio.visualize.MeshcatVisualizer` from its visual model and the rest with a
:class:`~robin_pin.viewer.scene.Scene`. :func:`save_animation_html` writes an offline page
of a trajectory.

The JOG loop never waits for the server: :meth:`RobinViewer.display` hands its frame to the
channel's sender thread (a queue of one frame: while the server is busy, newer frames
replace the pending one) and returns. A server that ended or did not answer within the
viewer's ``timeout`` (2 s) ends the live view once and for all; :attr:`RobinViewer.error`
says why, and :meth:`~RobinViewer.display` raises it from then on. The deadline holds
whatever holds up the sender: ``display`` itself ends the view
:data:`~robin_pin.viewer.channel.GRACE` s past it.
"""

from __future__ import annotations

import atexit
import os
import webbrowser
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from robin_pin.checks import LENGTH, POSITION, Range, real
from robin_pin.developed_view import check_radius
from robin_pin.exceptions import ConfigurationError, ParameterError
from robin_pin.kinematics import check_vector, frame_id
from robin_pin.model import EXTREMAL_FRAMES, default_parameters
from robin_pin.objective import Objective, ObjectiveTerms
from robin_pin.plant import Inlet
from robin_pin.ui.session import JogSession
from robin_pin.viewer._meshcat import MeshcatVisualizer, meshcat
from robin_pin.viewer.animation import keyframes
from robin_pin.viewer.channel import ANSWER, ANSWER_TIMEOUT, Channel
from robin_pin.viewer.console import Console
from robin_pin.viewer.process import MeshcatServer, ViewerError
from robin_pin.viewer.scene import Scene

#: The probe (end-effector) frame.
PROBE_FRAME = "ee"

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


class RobinViewer:
    """ROBIN on its pipe with the developed view beside it, in a MeshCat page.

    Parameters:

    - ``robot``: a ``pin.RobotWrapper`` (:func:`robin_pin.load`), drawn from its visual model;
    - ``pipe_radius`` R [m] (default: the description's); ``obstacles``: the inlets
      (:class:`robin_pin.plant.Inlet`: l, z, radius [m]), drawn as branch pipes; ``h_star`` h* [m]:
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
        obstacles: Sequence[Inlet] = (),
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
        self.obstacles: tuple[Inlet, ...] = self.objective.obstacles
        self.data = self.model.createData()
        home = robot.q0 if getattr(robot, "q0", None) is not None else pin.neutral(self.model)
        if pipe_centre is None:
            pin.framesForwardKinematics(self.model, self.data, check_vector(home, self.model.nq))
            zs = [self.data.oMf[i].translation[2] for i in self.point_ids]
            zs += [o.z for o in self.obstacles]
            pipe_centre = 0.5 * (min(zs) + max(zs))
        self.pipe_centre = real("pipe_centre", pipe_centre, within=POSITION)
        self.terms: ObjectiveTerms | None = None

        self._own_server = server is None
        self._closed = False
        self._channel: Channel | None = None
        self._consoles: list[Console] = []
        if server is not None and not server.alive:
            raise ViewerError(f"the MeshCat server (pid {server.pid}) is not running")
        self.server = MeshcatServer() if server is None else server
        atexit.register(self.close)
        try:
            self._channel = Channel(self.server, self.timeout)
            self.vis = meshcat.Visualizer(window=self._channel)
            self._viz = MeshcatVisualizer(self.model, None, robot.visual_model, data=self.data)
            self._viz.initViewer(viewer=self.vis)
            self._viz.loadViewerModel(rootNodeName="robin/robot")
            self._scene = Scene(
                self.vis,
                self.model,
                self.data,
                self.objective,
                self.point_ids,
                self.probe_id,
                h_star=self.h_star,
                pipe_length=self.pipe_length,
                pipe_centre=self.pipe_centre,
                branch_length=self.branch_length,
                view_gap=self.view_gap,
                trail_length=trail_length,
            )
            self.root = self._scene.root
            self._scene.build()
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
        return self._scene.sheet_origin

    def sheet_point(self, lz: np.ndarray, lift: float = 0.0) -> np.ndarray:
        """Frame-0 positions (..., 3) [m] of developed-view points ``lz`` (..., 2) = (l, z),
        ``lift`` [m] in front of the sheet (towards +x_0)."""
        return self._scene.sheet_point(lz, lift)

    # ------------------------------------------------------------------ per configuration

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
        assert self._channel is not None  # set by __init__
        self._channel.submit()
        return terms

    def _draw(self, q: np.ndarray) -> ObjectiveTerms:
        """Record the commands that draw ``q`` (sent by the channel's submit or flush)."""
        self._viz.display(q)
        self.terms = self._scene.show(q)
        return self.terms

    def _discard(self) -> None:
        """Forget recorded commands and what they would have set (sent again in full)."""
        assert self._channel is not None  # set by __init__
        self._channel.discard()
        self._scene.forget()

    def clear_trail(self) -> None:
        """Forget the probe trail (it restarts at the next :meth:`display`)."""
        self._scene.trail.clear()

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
        animation, trail = keyframes(self._scene, self._viz, qs, dt)
        self._raise_if_gone()
        try:
            scene = self._scene
            scene.trail.clear()
            self._draw(qs[0])
            scene.draw_trail(np.array(trail))
            assert scene.trail.maxlen is not None  # the Scene's trail_length
            scene.trail.extend(trail[-scene.trail.maxlen :])
            self.vis.set_animation(animation, play=play, repetitions=repetitions)
        except BaseException:
            self._discard()
            raise
        assert self._channel is not None  # set by __init__
        self._channel.flush()
        return len(qs)

    def static_html(self) -> str:
        """The scene as one self-contained HTML page (no network needed), animation included."""
        if self._closed:
            raise ViewerError("the viewer is closed")
        self._raise_if_gone()
        assert self._channel is not None  # set by __init__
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

    # ------------------------------------------------------------------ console

    def console(
        self, session: JogSession, *, verbose: bool = True, open_browser: bool = False
    ) -> Console:
        """The operator's console page of this scene for a keyboard JOG ``session``
        (:class:`~robin_pin.viewer.console.Console`: give it to the JOG's keyboard as its
        ``remote``); closed with the viewer. ``verbose`` prints its URL, ``open_browser``
        opens it."""
        if self._closed:
            raise ViewerError("the viewer is closed")
        console = Console(self, session, verbose=verbose, open_browser=open_browser)
        self._consoles.append(console)
        return console

    # ------------------------------------------------------------------ lifetime

    def close(self) -> None:
        """Disconnect (its consoles too), and end the server if this viewer started it.
        Idempotent."""
        atexit.unregister(self.close)
        if self._closed:
            return
        self._closed = True
        for console in self._consoles:
            console.close()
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
    **viewer_options: Any,
) -> Path:
    """Write an offline HTML animation of ``trajectory`` (``dt`` [s] per step) to ``path``.

    ``viewer_options`` go to :class:`RobinViewer` (pipe_radius, obstacles, h_star, ...).
    The server it starts is ended before returning.
    """
    viewer_options.setdefault("verbose", False)
    with RobinViewer(robot, **viewer_options) as viewer:
        return viewer.save_html(path, trajectory, dt)
