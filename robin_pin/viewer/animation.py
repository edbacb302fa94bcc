"""A trajectory as a MeshCat animation: one keyframe per configuration.

Each keyframe places the robot's visual geometries and the developed view's points, links
and probe, and colours the points, links and obstacle circles (red while inside an
obstacle), as :meth:`~robin_pin.viewer.scene.Scene.draw` does for the live view. The
server's static page (:meth:`~robin_pin.viewer.RobinViewer.static_html`) holds the
animation once it is loaded.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pinocchio as pin

from robin_pin.viewer._meshcat import Animation, MeshcatVisualizer
from robin_pin.viewer.geometry import homogeneous, rgb
from robin_pin.viewer.scene import OBSTACLE_COLOUR, POINT_COLOUR, WARN_COLOUR, Scene


def keyframes(
    scene: Scene, viz: MeshcatVisualizer, qs: Sequence[np.ndarray], dt: float
) -> tuple[Animation, list[np.ndarray]]:
    """The animation of configurations ``qs`` (checked), ``dt`` [s] apart, drawn by
    ``scene`` with the robot of ``viz``, and the probe's trail along them (see
    :attr:`Scene.trail <robin_pin.viewer.scene.Scene.trail>`)."""
    animation = Animation(default_framerate=1.0 / dt)
    visual_model, visual_data = viz.visual_model, viz.visual_data
    nodes = [
        viz.getViewerNodeName(g, pin.GeometryType.VISUAL) for g in visual_model.geometryObjects
    ]
    trail = []
    for k, q in enumerate(qs):
        state = scene.state(q)
        pin.updateGeometryPlacements(scene.model, scene.data, visual_model, visual_data)
        trail.append(state["trail_point"])
        with animation.at_frame(scene.vis, k) as frame:
            for g, node in enumerate(nodes):
                frame[node].set_transform(visual_data.oMg[g].homogeneous)
            sheet = frame["robin/sheet"]
            for i, (position, inside) in enumerate(
                zip(state["points"], state["point_in"], strict=True)
            ):
                sheet[f"points/{i}"].set_transform(homogeneous(np.eye(3), position))
                colour = WARN_COLOUR if inside else POINT_COLOUR
                sheet[f"points/{i}/<object>"].set_property("material.color", "color", rgb(colour))
            for i, ((pose, length), inside) in enumerate(
                zip(state["links"], state["link_in"], strict=True)
            ):
                sheet[f"links/{i}"].set_transform(pose)
                sheet[f"links/{i}"].set_property("scale", "vector3", [1.0, length, 1.0])
                colour = WARN_COLOUR if inside else POINT_COLOUR
                sheet[f"links/{i}/<object>"].set_property("material.color", "color", rgb(colour))
            for j, hit in enumerate(state["obstacle_hit"]):
                obstacle_rgb = rgb(WARN_COLOUR if hit else OBSTACLE_COLOUR)
                frame[f"robin/obstacles/{j}/circle/<object>"].set_property(
                    "material.color", "color", obstacle_rgb
                )
                sheet[f"obstacles/{j}/ring/<object>"].set_property(
                    "material.color", "color", obstacle_rgb
                )
            sheet["probe"].set_transform(state["probe_pose"])
    return animation, trail
