"""The ROBIN model: the description (xacro in ``description/``, the data package
``robin_description``) expanded in-process and loaded into Pinocchio.

Variants (report Tables 1 and 2):

- ``full``: 13 DoF (7 + 2 * ``cells``), Table 2 and the end-effector compensation T_e^13;
  ``dh_0`` is the world frame, its z axis the pipe axis.
- ``conventional``: Table 2 rows 1-7 alone, ``ee`` = ``dh_7``.
- ``alternative``: the snake of Table 1 alone (2 * ``cells`` DoF) on the base compensation
  T_0^b (``base``, identity by default), ``ee`` = ``dh_<n>``. Its cell lengths are named as in
  the full robot: Table 1's L2, L3, L4 are ``L5``, ``L6``, ``L7`` here, so that one parameter
  set describes one physical robot in every variant.
"""

from __future__ import annotations

import functools
import math
import numbers
import threading
import weakref
import xml.dom.minidom

import numpy as np
import pinocchio as pin
import xacro
from robin_description import SRDF_XACRO_PATH, XACRO_PATH

from robin_pin.checks import JOINT_LIMIT, JOINT_SPEED, LENGTH, POSITION, Range, real
from robin_pin.exceptions import ParameterError

#: Extremal points of the 13-DoF robot (eq. 22): origins of these D-H frames.
EXTREMAL_FRAMES: tuple[str, ...] = ("dh_4", "dh_6", "dh_8", "dh_10", "dh_13")


def extremal_frames(nq: int) -> tuple[str, ...]:
    """Extremal points of a full ROBIN with ``nq = 7 + 2 cells`` joints: the ends of L2, L3,
    L4 and of every snake cell but the last, and dh_n (eq. 22 for ``nq = 13``)."""
    cells = (nq - 7) // 2
    if nq < 9 or nq != 7 + 2 * cells:
        raise ParameterError(f"no ROBIN extremal points for nq = {nq}; pass points=(...)")
    return ("dh_4", "dh_6", *(f"dh_{8 + 2 * k}" for k in range(cells - 1)), f"dh_{nq}")


__all__ = [
    "EXTREMAL_FRAMES",
    "LENGTHS",
    "LIMITS",
    "MAX_CELLS",
    "PARAMETERS",
    "RANGES",
    "VARIANTS",
    "check_parameters",
    "default_parameters",
    "extremal_frames",
    "load",
    "loaded_pipe_radius",
    "srdf_string",
    "urdf_string",
]

VARIANTS: tuple[str, ...] = ("full", "conventional", "alternative")
LENGTHS: tuple[str, ...] = ("L1", "L2", "L3", "L4", "L5", "L6", "L7")
LIMITS: tuple[str, ...] = (
    "rail_limit",
    "arm_limit",
    "cell_limit",
    "rail_velocity",
    "arm_velocity",
    "cell_velocity",
)
#: Most 2-DoF snake cells :func:`load` builds (xacro expands them recursively).
MAX_CELLS = 20
#: Keyword parameters of :func:`load` besides ``variant`` (all but ``base`` are xacro args).
PARAMETERS: tuple[str, ...] = ("pipe_radius", *LENGTHS, *LIMITS, "cells", "base")
#: The accepted range of each numeric parameter (``docs/ranges.md``).
RANGES: dict[str, Range] = {
    "pipe_radius": LENGTH,
    **dict.fromkeys(LENGTHS, LENGTH),
    **dict.fromkeys(LIMITS[:3], JOINT_LIMIT),
    **dict.fromkeys(LIMITS[3:], JOINT_SPEED),
}
#: xacro keeps the arguments of the file it expands in a module global: one expansion at a
#: time, from any thread.
_XACRO = threading.Lock()
#: The xacro file of each kind of expansion.
_XACRO_FILES = {"urdf": XACRO_PATH, "srdf": SRDF_XACRO_PATH}
#: The pipe radius each robot :func:`load` returned was built for (:func:`loaded_pipe_radius`),
#: kept beside the ``pin.RobotWrapper``, not on it.
_PIPE_RADII: weakref.WeakKeyDictionary[pin.RobotWrapper, float] = weakref.WeakKeyDictionary()


@functools.cache
def default_parameters() -> dict[str, float]:
    """The defaults of the numeric xacro arguments, read from ``urdf/robin.urdf.xacro``."""
    doc = xml.dom.minidom.parse(XACRO_PATH)
    args = {
        node.getAttribute("name"): node.getAttribute("default")
        for node in doc.getElementsByTagName("xacro:arg")
    }
    out: dict[str, float] = {name: float(args[name]) for name in ("pipe_radius", *LENGTHS, *LIMITS)}
    out["cells"] = int(args["cells"])
    return out


def _base_mappings(base: object) -> dict[str, str]:
    try:
        matrix = base.homogeneous if isinstance(base, pin.SE3) else np.asarray(base, dtype=float)
    except (TypeError, ValueError):
        raise ParameterError(
            f"base must be a pin.SE3 or a finite (4, 4) matrix, got {base!r}"
        ) from None
    if matrix.shape != (4, 4) or not np.all(np.isfinite(matrix)):
        raise ParameterError(f"base must be a pin.SE3 or a finite (4, 4) matrix, got {base!r}")
    if np.abs(matrix[:3, 3]).max() > POSITION.upper:
        raise ParameterError(
            f"base translation {matrix[:3, 3].tolist()} is outside its range {POSITION} "
            "(each coordinate)"
        )
    rotation = matrix[:3, :3]
    if not np.allclose(rotation @ rotation.T, np.eye(3), atol=1e-9) or np.linalg.det(rotation) < 0:
        raise ParameterError(f"base rotation is not a rotation matrix: {rotation.tolist()}")
    rpy = pin.rpy.matrixToRpy(rotation)
    return {
        "base_xyz": " ".join(repr(float(x)) for x in matrix[:3, 3]),
        "base_rpy": " ".join(repr(float(x)) for x in rpy),
    }


def _mappings(variant: str, params: dict[str, object]) -> tuple[tuple[str, str], ...]:
    """Check the loader's keyword parameters; return them as sorted xacro mappings."""
    if variant not in VARIANTS:
        raise ParameterError(f"unknown variant {variant!r}; valid variants: {', '.join(VARIANTS)}")
    unknown = sorted(set(params) - set(PARAMETERS))
    if unknown:
        raise ParameterError(
            f"unknown parameter(s) {', '.join(map(repr, unknown))}; valid: {', '.join(PARAMETERS)}"
        )
    values = {**default_parameters()}
    mappings = {"variant": variant}
    for name, value in params.items():
        if name == "base":
            if variant != "alternative":
                raise ParameterError(
                    f"base applies to the alternative variant only (frame 0 of {variant!r} is "
                    "the world frame on the pipe axis)"
                )
            mappings.update(_base_mappings(value))
        elif name == "cells":
            if variant == "conventional":
                raise ParameterError("cells does not apply to the conventional variant")
            if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < 1:
                raise ParameterError(f"cells must be an integer >= 1, got {value!r}")
            if value > MAX_CELLS:  # type: ignore[operator]  # numbers.Integral has no __gt__
                raise ParameterError(f"cells must be at most {MAX_CELLS}, got {value!r}")
            values["cells"] = int(value)
        else:
            values[name] = real(name, value, within=RANGES[name])
    if variant != "alternative" and values["L1"] <= values["pipe_radius"]:
        raise ParameterError(
            f"L1 = {values['L1']!r} m must exceed pipe_radius = {values['pipe_radius']!r} m "
            "(joint 2 sits at distance L1 from the pipe axis)"
        )
    if values["rail_limit"] < math.pi:
        raise ParameterError(
            f"rail_limit = {values['rail_limit']!r} rad must be >= pi: the rail travel allows "
            "at least a full turn round the pipe"
        )
    mappings.update({name: repr(value) for name, value in values.items()})
    return tuple(sorted(mappings.items()))


def check_parameters(variant: str = "full", **params: object) -> None:
    """Raise ParameterError, naming the value, if :func:`load` would refuse these."""
    _mappings(variant, params)


@functools.lru_cache(maxsize=64)
def _expand(kind: str, mappings: tuple[tuple[str, str], ...]) -> str:
    try:
        with _XACRO:
            doc = xacro.process_file(_XACRO_FILES[kind], mappings=dict(mappings))
            return doc.toprettyxml(indent="  ")
    except xacro.XacroException as error:  # only reachable through the xacro checks themselves
        raise ParameterError(str(error)) from error


def urdf_string(variant: str = "full", **params: object) -> str:
    """The expanded URDF of ``variant`` with the given parameters (see :data:`PARAMETERS`).

    Lengths in [m], limits in [rad] and [rad/s]; ``base`` is a ``pin.SE3`` (alternative only).
    """
    return _expand("urdf", _mappings(variant, params))


def srdf_string(variant: str = "full", **params: object) -> str:
    """The expanded SRDF (``home`` posture, disabled collision pairs) of ``variant``."""
    return _expand("srdf", _mappings(variant, params))


@functools.lru_cache(maxsize=64)
def _build(mappings: tuple[tuple[str, str], ...]):
    urdf = _expand("urdf", mappings)
    srdf = _expand("srdf", mappings)
    model = pin.buildModelFromXML(urdf)
    collision = pin.buildGeomFromUrdfString(model, urdf, pin.GeometryType.COLLISION)
    visual = pin.buildGeomFromUrdfString(model, urdf, pin.GeometryType.VISUAL)
    collision.addAllCollisionPairs()
    pin.removeCollisionPairsFromXML(model, collision, srdf)
    pin.loadReferenceConfigurationsFromXML(model, srdf)
    return model, collision, visual


def _check_home(model: pin.Model, home: np.ndarray) -> None:
    """A ParameterError when the SRDF home posture is outside the joint limits (limits
    narrower than home)."""
    outside = np.flatnonzero((home < model.lowerPositionLimit) | (home > model.upperPositionLimit))
    if outside.size:
        joint = model.names[1 + int(outside[0])]
        raise ParameterError(
            f"the home posture has {joint} = {float(home[outside[0]]):.4g} rad, outside its "
            f"limits [{float(model.lowerPositionLimit[outside[0]]):.4g}, "
            f"{float(model.upperPositionLimit[outside[0]]):.4g}] rad: choose wider "
            "rail_limit / arm_limit / cell_limit"
        )


def load(variant: str = "full", **params: object) -> pin.RobotWrapper:
    """Load a ROBIN variant into a ``pin.RobotWrapper`` with collision and visual models.

    Keyword parameters (:data:`PARAMETERS`): ``pipe_radius`` and ``L1`` .. ``L7`` [m],
    ``rail_limit``, ``arm_limit``, ``cell_limit`` [rad] (symmetric position limits),
    ``rail_velocity``, ``arm_velocity``, ``cell_velocity`` [rad/s], ``cells`` (number of
    2-DoF snake cells, default 3) and ``base`` (``pin.SE3``, alternative only). The
    defaults are in :func:`default_parameters`. ``robot.q0`` is the SRDF ``home`` posture
    (also ``model.referenceConfigurations["home"]``); :func:`loaded_pipe_radius` gives the
    pipe radius it was built for. Repeated loads with the same parameters reuse one
    expansion and return independent copies.
    """
    mappings = _mappings(variant, params)
    model, collision, visual = _build(mappings)
    # clone(): the geometry objects and their shapes too (copy() would share the shapes)
    robot = pin.RobotWrapper(model.copy(), collision.clone(), visual.clone())
    robot.q0 = robot.model.referenceConfigurations["home"].copy()
    _check_home(robot.model, robot.q0)
    _PIPE_RADII[robot] = float(dict(mappings)["pipe_radius"])  # JogController checks it
    return robot


def loaded_pipe_radius(robot: object) -> float | None:
    """The ``pipe_radius`` [m] :func:`load` built ``robot`` for; None for a robot (or a
    ``pin.Model``) it did not return."""
    try:
        return _PIPE_RADII.get(robot)
    except TypeError:  # not weakly referable or not hashable: not one of load's robots
        return None
