"""The scene around the robot: the pipe, its inlets, the developed view and its markers.

Everything is drawn under ``/meshcat/robin``, whose transform only shifts frame 0 (the
world, z_0 the pipe axis) so that the middle of the picture is at the origin of the orbit
camera. Around the robot (drawn by Pinocchio's visualizer, not here): the main pipe
(translucent cylinder of radius R along z_0), one branch cylinder per
:class:`~robin_pin.plant.Inlet` (its axis radial at phi0 = l / R, its radius
the obstacle radius) with the obstacle circle wrapped onto the pipe surface, and optionally
the h* band (a translucent cylinder of radius R + h*). Beside the pipe stands the developed
view: the unrolled surface, 2 pi R wide (l, to the right) and the pipe's length high (z, at
the same heights as the pipe), with the obstacle circles, the extremal points P_i and the
links P_i P_{i+1}, the probe with an arrow for its heading alpha, and the probe's trail. A
point, link or obstacle circle turns red while a point or link is inside an obstacle.
Lengths are in metres, angles in radians.

:class:`Scene` records meshcat commands on its nodes; it does not send them (the viewer's
channel does).
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from robin_pin.developed_view import developed_view, point_coordinates, wrap_l
from robin_pin.exceptions import SingularityError
from robin_pin.objective import Objective, ObjectiveTerms
from robin_pin.plant import Inlet
from robin_pin.viewer._meshcat import meshcat, mg
from robin_pin.viewer.geometry import annulus, homogeneous, link_transforms, rgb, rotation_y_to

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

#: The orbit camera's vertical field of view [rad] (meshcat's), the aspect ratio of the
#: picture fitted into it (the console's scene pane is about square, a plain page wider),
#: and the margin left round the picture (a factor on the field of view).
FIELD_OF_VIEW = math.radians(75.0)
FIT_ASPECT = 1.15
FIT_MARGIN = 1.05
#: How far round the pipe [rad] from the developed view's normal (x_0) the camera may look
#: at the pipe (beyond, it would see the developed view edge-on), and how far from above.
MAX_AZIMUTH = math.radians(40.0)
ELEVATION = math.radians(8.0)


def view_azimuth(angles: npt.ArrayLike) -> float:
    """The direction [rad] round the pipe axis (from x_0) from which to look at the pipe so
    that every inlet at ``angles`` [rad] (l / R) faces the camera as much as it can: the
    middle of the shortest arc that holds them all, within +-:data:`MAX_AZIMUTH`."""
    a = np.sort(np.mod(np.asarray(angles, dtype=float), 2.0 * math.pi))
    gaps = np.diff(np.append(a, a[0] + 2.0 * math.pi))
    widest = int(np.argmax(gaps))  # the arc starts after the widest gap, wraps round to it
    start = a[(widest + 1) % len(a)]
    middle = start + 0.5 * (2.0 * math.pi - gaps[widest])
    middle = (middle + math.pi) % (2.0 * math.pi) - math.pi
    return float(np.clip(middle, -MAX_AZIMUTH, MAX_AZIMUTH))


def fit_camera(target: np.ndarray, azimuth: float, corners: np.ndarray) -> np.ndarray:
    """The nearest camera position (frame 0, the orbit camera looking at the origin) that
    looks at point ``target`` from ``azimuth`` (round the z axis, from x_0, a little from
    above) and sees every point of ``corners`` (K, 3) within its field of view."""
    direction = np.array([math.cos(azimuth), math.sin(azimuth), 0.0])
    half = math.tan(0.5 * FIELD_OF_VIEW) / FIT_MARGIN
    for s in np.arange(0.2, 50.0, 0.02):
        camera = target + s * direction
        camera[2] = np.hypot(camera[0], camera[1]) * math.tan(ELEVATION)
        forward = -camera / np.linalg.norm(camera)
        right = np.cross(forward, [0.0, 0.0, 1.0])
        right /= np.linalg.norm(right)
        up = np.cross(right, forward)
        d = corners - camera
        depth = d @ forward
        if (depth > 0.05).all():
            x, y = (d @ right) / depth, (d @ up) / depth
            if np.abs(y).max() <= half and np.abs(x).max() <= FIT_ASPECT * half:
                return camera
    return camera


class Scene:
    """The pipe, the inlets and the developed view of a viewer, on the meshcat nodes of
    ``vis``.

    ``objective`` holds R and the obstacles (in the developed view) and measures the
    clearances drawn; ``point_ids`` and ``probe_id`` are the frames of the extremal points
    and the probe in ``model`` (placed with ``data``); ``h_star`` draws the band at R + h*
    when not None; ``pipe_length``, ``pipe_centre``, ``branch_length`` and ``view_gap``
    [m] lay it out (see :class:`~robin_pin.viewer.RobinViewer`); the trail keeps the last
    ``trail_length`` probe positions. :meth:`build` draws what never changes; :meth:`show`
    draws a configuration.
    """

    def __init__(
        self,
        vis: meshcat.Visualizer,
        model: pin.Model,
        data: pin.Data,
        objective: Objective,
        point_ids: list[int],
        probe_id: int,
        *,
        h_star: float | None,
        pipe_length: float,
        pipe_centre: float,
        branch_length: float,
        view_gap: float,
        trail_length: int,
    ) -> None:
        self.vis = vis
        self.root = vis["robin"]
        self.model, self.data = model, data
        self.objective = objective
        self.obstacles: tuple[Inlet, ...] = objective.obstacles
        self.point_ids, self.probe_id = point_ids, probe_id
        self.radius = objective.radius
        self.h_star = h_star
        self.pipe_length = pipe_length
        self.pipe_centre = pipe_centre
        self.branch_length = branch_length
        self.view_gap = view_gap
        #: Past probe positions (x, y, z, l, z), the newest last.
        self.trail: deque[np.ndarray] = deque(maxlen=trail_length)
        #: The colour last set on each recoloured node (by path); None or missing: unknown.
        self.colours: dict[str, int] = {}
        #: Whether the heading arrow was last made visible (None: unknown).
        self.heading_visible: bool | None = True

    # ------------------------------------------------------------------ layout

    @property
    def sheet_origin(self) -> np.ndarray:
        """Frame-0 position [m] of (l, z) = (0, 0) of the developed view; l runs along y_0."""
        return np.array([0.0, self.radius + self.view_gap + math.pi * self.radius, 0.0])

    def sheet_point(self, lz: npt.ArrayLike, lift: float = 0.0) -> np.ndarray:
        """Frame-0 positions (..., 3) [m] of developed-view points ``lz`` (..., 2) = (l, z),
        ``lift`` [m] in front of the sheet (towards +x_0)."""
        lz = np.asarray(lz, dtype=float)
        out = np.empty((*lz.shape[:-1], 3))
        out[..., 0] = lift
        out[..., 1] = self.sheet_origin[1] + lz[..., 0]
        out[..., 2] = lz[..., 1]
        return out

    def surface_point(self, lz: np.ndarray, lift: float = 0.0) -> np.ndarray:
        """Frame-0 positions of developed-view points wrapped onto the pipe surface."""
        phi = lz[..., 0] / self.radius
        rho = self.radius + lift
        return np.stack([rho * np.cos(phi), rho * np.sin(phi), lz[..., 1]], axis=-1)

    def centre(self) -> np.ndarray:
        """Frame-0 position [m] of the middle of the picture (pipe and developed view)."""
        left = -(self.radius + 0.45)
        right = self.sheet_origin[1] + math.pi * self.radius
        return np.array([0.0, 0.5 * (left + right), self.pipe_centre])

    def camera_position(self) -> np.ndarray:
        """Where the orbit camera stands (relative to the middle of the picture, frame-0
        axes): it looks at the pipe from :func:`view_azimuth` of the inlets (from x_0
        without inlets), and sees the pipe with the robot round it and the developed view
        within its field of view."""
        R, half, reach = self.radius, 0.5 * self.pipe_length, self.radius + 0.45
        centre = self.centre()
        axis = np.array([0.0, 0.0, self.pipe_centre]) - centre  # the pipe axis, mid-height
        angles = [o.l / R for o in self.obstacles]
        azimuth = view_azimuth(angles) if angles else 0.0
        # the pipe and what stands round it (the robot), at both ends; the sheet's corners
        turn = np.linspace(0.0, 2.0 * math.pi, 16, endpoint=False)
        ring = np.column_stack([reach * np.cos(turn), reach * np.sin(turn), np.zeros(16)])
        around = np.concatenate([axis + ring + [0.0, 0.0, dz] for dz in (-half, half)])
        sheet = self.sheet_point(np.array([0.0, self.pipe_centre])) - centre
        ends = np.array([[0.0, dl, dz] for dl in (-1.0, 1.0) for dz in (-1.0, 1.0)])
        corners = np.concatenate([around, sheet + ends * [0.0, math.pi * R, half]])
        return fit_camera(axis, azimuth, corners)

    # ------------------------------------------------------------------ static scene

    def build(self) -> None:
        """Draw what never changes: the camera, the pipe, the band, the sheet and its grid,
        the inlets, and the markers (points, links, probe) at the origin."""
        R, half = self.radius, 0.5 * self.pipe_length
        zc = self.pipe_centre
        centre = self.centre()
        self.root.set_transform(homogeneous(np.eye(3), -centre))
        for node in ("/Background", "/Grid", "/Axes"):
            self.vis[node].set_property("visible", False)
        # the orbit camera looks at the origin (the middle of the picture); it sees the
        # pipe from the side of the inlets (not one of them edge-on), and everything fits
        # into its field of view. Its position is in three.js axes (x, z, -y).
        camera = self.camera_position()
        self.vis["/Cameras/default/rotated/<object>"].set_property(
            "position", [float(camera[0]), float(camera[2]), float(-camera[1])]
        )

        along_z = rotation_y_to(np.array([0.0, 0.0, 1.0]), np.array([1.0, 0.0, 0.0]))
        pipe = self.root["pipe"]
        pipe["main"].set_object(
            mg.Cylinder(self.pipe_length, R),
            mg.MeshPhongMaterial(color=PIPE_COLOUR, opacity=0.3, transparent=True),
        )
        pipe["main"].set_transform(homogeneous(along_z, [0.0, 0.0, zc]))
        if self.h_star is not None and self.h_star > 0.0:
            pipe["band"].set_object(
                mg.Cylinder(self.pipe_length, R + self.h_star),
                mg.MeshLambertMaterial(color=BAND_COLOUR, opacity=0.12, transparent=True),
            )
            pipe["band"].set_transform(homogeneous(along_z, [0.0, 0.0, zc]))

        sheet = self.root["sheet"]
        # the unrolled surface: l in [-pi R, pi R], z over the pipe's length
        sheet["surface"].set_object(
            mg.Box([0.002, 2.0 * math.pi * R, self.pipe_length]),
            mg.MeshBasicMaterial(color=SHEET_COLOUR),
        )
        sheet["surface"].set_transform(homogeneous(np.eye(3), self.sheet_point([0.0, zc], -0.002)))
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
        probe["shaft"].set_transform(homogeneous(np.eye(3), [0.0, 0.5 * arrow, 0.0]))
        probe["head"].set_object(mg.Cylinder(0.15 * R, radiusTop=0.0, radiusBottom=0.06 * R), basic)
        probe["head"].set_transform(homogeneous(np.eye(3), [0.0, arrow + 0.075 * R, 0.0]))

    def _build_obstacle(self, j: int, obstacle: Inlet) -> None:
        """Inlet ``j``: its branch pipe, its circle on the pipe surface, and its disc and
        ring in the developed view."""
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
        rotation = rotation_y_to(radial, np.array([0.0, 0.0, 1.0]))
        centre = 0.5 * (inner + outer) * radial + np.array([0.0, 0.0, obstacle.z])
        branch.set_transform(homogeneous(rotation, centre))
        # the circle wrapped onto the pipe surface, as a thin ring
        width = 0.04 * R
        lz, faces = annulus((obstacle.l, obstacle.z), r - width, r + width)
        self._set_mesh(
            self.root[f"obstacles/{j}/circle"],
            mg.TriangularMeshGeometry(self.surface_point(lz, 0.003), faces),
            OBSTACLE_COLOUR,
        )
        # in the developed view: a filled disc and its ring, with the copies one turn away,
        # clipped to the sheet
        centre_l = float(wrap_l(obstacle.l, R))
        fill_v: list[np.ndarray] = []
        fill_f: list[np.ndarray] = []
        ring_v: list[np.ndarray] = []
        ring_f: list[np.ndarray] = []
        for shift in (-2.0 * math.pi * R, 0.0, 2.0 * math.pi * R):
            for vs, fs, (a, b, rings, lift) in (
                (fill_v, fill_f, (1e-4, r, 8, 0.002)),
                (ring_v, ring_f, (r - width, r + width, 1, 0.003)),
            ):
                v, f = annulus((centre_l + shift, obstacle.z), a, b, rings)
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
        """Give a node an unlit mesh of a colour (recoloured by :meth:`_set_colour`)."""
        node.set_object(geometry, mg.MeshBasicMaterial(color=colour))
        self.colours[node.path.lower()] = colour

    def _set_colour(self, node: meshcat.Visualizer, colour: int) -> None:
        """Recolour a node, sending a message only when its colour changes."""
        key = node.path.lower()
        if self.colours.get(key) != colour:
            node.set_property("color", [*rgb(colour), 1.0])
            self.colours[key] = colour

    # ------------------------------------------------------------------ per configuration

    def show(self, q: np.ndarray) -> ObjectiveTerms:
        """Draw configuration ``q`` (all but the robot), add the probe to the trail and
        return the objective terms."""
        state = self.state(q)
        self.draw(state)
        self.trail.append(state["trail_point"])
        self.draw_trail(np.array(self.trail))
        return state["terms"]

    def forget(self) -> None:
        """Forget what was set on the nodes (after recorded commands were discarded): every
        colour and the heading arrow are set again at the next frame."""
        self.colours.clear()
        self.heading_visible = None

    def state(self, q: np.ndarray) -> dict:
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
        links = link_transforms(
            self.sheet_point(lz[:-1], 0.004), self.sheet_point(ends, 0.004), normal
        )
        l, z, _ = point_coordinates(probe.translation, R)
        try:
            alpha: float | None = float(developed_view(probe, R)[3])
        except SingularityError:  # the probe's z axis is radial: no heading
            alpha = None
        heading = 0.0 if alpha is None else alpha
        direction = np.array([0.0, math.cos(heading), math.sin(heading)])
        probe_pose = homogeneous(
            rotation_y_to(direction, normal), self.sheet_point(np.array([l, z]), 0.006)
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
            "trail_point": np.concatenate([probe.translation, [l, z]]),
            "alpha": alpha,
            "point_in": point_in,
            "link_in": link_in,
            "obstacle_hit": obstacle_hit,
        }

    def draw(self, state: dict) -> None:
        """Place and colour the markers of a :meth:`state`."""
        sheet = self.root["sheet"]
        for i, (position, inside) in enumerate(
            zip(state["points"], state["point_in"], strict=True)
        ):
            node = sheet[f"points/{i}"]
            node.set_transform(homogeneous(np.eye(3), position))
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
        if visible != self.heading_visible:
            for part in ("shaft", "head"):
                sheet[f"probe/{part}"].set_property("visible", visible)
            self.heading_visible = visible

    def draw_trail(self, trail: np.ndarray) -> None:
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
