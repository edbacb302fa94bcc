"""Thin, checked helpers on top of Pinocchio's kinematics (report eq. 4-5, 16-17).

Every Jacobian here is a 6 x n frame Jacobian ``[linear velocity of the frame origin;
angular velocity]`` expressed in frame 0 (Pinocchio's ``LOCAL_WORLD_ALIGNED``).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pinocchio as pin

from robin_pin.exceptions import ConfigurationError, FrameError

LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


def check_vector(values: object, size: int, name: str = "q") -> np.ndarray:
    """``values`` as a finite float array of shape ``(size,)``, or a ConfigurationError."""
    if getattr(values, "dtype", None) is not None and values.dtype.kind == "c":
        raise ConfigurationError(f"{name} must be real, got complex values {values!r}")
    try:
        array = np.asarray(values, dtype=float)
    except (TypeError, ValueError):
        raise ConfigurationError(f"{name} must be {size} real numbers, got {values!r}") from None
    if array.shape != (size,):
        raise ConfigurationError(f"{name} must have shape ({size},), got shape {array.shape}")
    if not np.isfinite(array).all():
        i = int(np.flatnonzero(~np.isfinite(array))[0])
        raise ConfigurationError(f"{name}[{i}] = {float(array[i])!r} is not finite")
    return array


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a x b over the last axis, broadcast (np.cross costs ~15 us a call under numpy 2)."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    return np.stack(
        [
            a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1],
            a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2],
            a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0],
        ],
        axis=-1,
    )


def frame_id(model: pin.Model, name: str) -> int:
    """The index of frame ``name``; a FrameError listing the model's frames otherwise."""
    if not isinstance(name, str) or not model.existFrame(name):
        names = ", ".join(frame.name for frame in model.frames)
        raise FrameError(f"model {model.name!r} has no frame {name!r}; frames: {names}")
    return model.getFrameId(name)


def frame_placements(
    model: pin.Model, data: pin.Data, q: np.ndarray, names: Sequence[str]
) -> list[pin.SE3]:
    """Placements ``T_k^0`` of the named frames at ``q`` (copies, frame 0 = world)."""
    ids = [frame_id(model, name) for name in names]
    pin.framesForwardKinematics(model, data, check_vector(q, model.nq))
    return [data.oMf[i].copy() for i in ids]


def frame_jacobians(
    model: pin.Model, data: pin.Data, q: np.ndarray, names: Sequence[str]
) -> np.ndarray:
    """Frame Jacobians J_k^0(q) of the named frames, shape ``(len(names), 6, nv)`` (eq. 5, 17)."""
    ids = [frame_id(model, name) for name in names]
    pin.computeJointJacobians(model, data, check_vector(q, model.nq))
    pin.updateFramePlacements(model, data)
    return np.stack([pin.getFrameJacobian(model, data, i, LWA) for i in ids])


def frame_jacobian_derivatives(
    model: pin.Model, data: pin.Data, q: np.ndarray, v: np.ndarray, names: Sequence[str]
) -> np.ndarray:
    """Time derivatives dJ_k^0/dt at ``(q, v)``, shape ``(len(names), 6, nv)`` (eq. 5, 17).

    ``[a; alpha] = dJ/dt v + J dv/dt`` with ``a`` the acceleration of the frame origin.
    """
    ids = [frame_id(model, name) for name in names]
    q = check_vector(q, model.nq)
    v = check_vector(v, model.nv, "v")
    pin.computeJointJacobiansTimeVariation(model, data, q, v)
    pin.updateFramePlacements(model, data)
    return np.stack([pin.getFrameJacobianTimeVariation(model, data, i, LWA) for i in ids])
