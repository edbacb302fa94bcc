"""A MeshCat scene of ROBIN on its pipe, with the developed view drawn flat beside it.

:class:`RobinViewer` draws the robot (Pinocchio's meshcat visualizer, from its visual
model), the pipe, its inlets and the developed view (the unrolled surface with the
extremal points P_i, their links, the probe and its trail), live while the JOG runs or as an
animation; :func:`save_animation_html` writes an offline page of a trajectory. The web
server is meshcat's own ZMQ/websocket bridge in a child process bound to a loopback address
only, which takes only its parent's requests and serves at most a few pages; none of what
the pages do ever ends the live view.

Read top-down, one concept per module:

- :mod:`~robin_pin.viewer.viewer`: :class:`RobinViewer` and :func:`save_animation_html`,
  the public API (settings, lifetime, live view, animation, HTML page);
- :mod:`~robin_pin.viewer.scene`: what is drawn around the robot, its layout and colours;
- :mod:`~robin_pin.viewer.animation`: a trajectory as MeshCat keyframes;
- :mod:`~robin_pin.viewer.geometry`: transforms and meshes (plain numpy);
- :mod:`~robin_pin.viewer.channel`: the ZMQ link to the server and its sender thread (a
  queue of one frame, the timeouts);
- :mod:`~robin_pin.viewer.console`: :class:`Console`, the operator's console page of a
  keyboard JOG (numbers, warnings, the JOG from the page or a gamepad; ``static/`` holds
  the page);
- :mod:`~robin_pin.viewer.process`: :class:`MeshcatServer`, the server's child process seen
  from its parent, and the server's limits;
- :mod:`~robin_pin.viewer.server`: the server's program itself (run in the child only: the
  token login, the Host-header check, page dropping, the console's page and socket).
"""

from robin_pin.viewer.console import Console
from robin_pin.viewer.process import MeshcatServer, ViewerError
from robin_pin.viewer.viewer import (
    EXTREMAL_FRAMES,
    PROBE_FRAME,
    RobinViewer,
    save_animation_html,
)

__all__ = [
    "EXTREMAL_FRAMES",
    "PROBE_FRAME",
    "Console",
    "MeshcatServer",
    "RobinViewer",
    "ViewerError",
    "save_animation_html",
]
