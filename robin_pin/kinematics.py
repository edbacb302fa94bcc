"""Thin, checked helpers on top of Pinocchio's kinematics (report eq. 4-5, 16-17).

Every Jacobian here is a 6 x n frame Jacobian ``[linear velocity of the frame origin;
angular velocity]`` expressed in frame 0 (Pinocchio's ``LOCAL_WORLD_ALIGNED``).
"""

from __future__ import annotations

import ctypes
from collections.abc import Sequence

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from robin_pin.checks import real_array
from robin_pin.core import core
from robin_pin.exceptions import ConfigurationError, FrameError

LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


def as_vector(values: object, size: int, name: str = "q") -> np.ndarray:
    """``values`` as a float array of shape ``(size,)`` (maybe not finite: see
    :func:`check_vector`), or a ConfigurationError (also for bool, string, complex or record
    values: :func:`robin_pin.checks.real_array`)."""
    array = real_array(name, values, ConfigurationError)
    if array.shape != (size,):
        raise ConfigurationError(f"{name} must have shape ({size},), got shape {array.shape}")
    return array


def check_vector(values: object, size: int, name: str = "q") -> np.ndarray:
    """``values`` as a finite float array of shape ``(size,)``, or a ConfigurationError."""
    array = as_vector(values, size, name)
    if not np.isfinite(array).all():
        i = int(np.flatnonzero(~np.isfinite(array))[0])
        raise ConfigurationError(f"{name}[{i}] = {float(array[i])!r} is not finite")
    return array


def cross(a: npt.ArrayLike, b: npt.ArrayLike) -> np.ndarray:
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


#: Offsets of a placement's rotation (column-major) and translation in Pinocchio's SE3.
_ROTATION, _TRANSLATION = 0, 9


def placement_table(data: pin.Data) -> np.ndarray | None:
    """``data.oMf`` as a live array ``(nframes, 12)`` [rotation column-major (9),
    translation (3)] that follows every kinematics pass, read in place (no copy), or None
    when this Pinocchio build lays the placements out otherwise (then read them one by one).

    Valid as long as ``data`` lives (the array keeps no reference to it: keep ``data``).
    """
    placements = data.oMf
    count = len(placements)
    start = placements[0].rotation.ctypes.data
    stride = placements[1].rotation.ctypes.data - start if count > 1 else 96
    for i in range(count):
        m = placements[i]
        if (
            m.rotation.ctypes.data != start + i * stride
            or m.translation.ctypes.data != start + i * stride + 8 * _TRANSLATION
            or not m.rotation.flags.f_contiguous
        ):
            return None
    if stride % 8 or stride < 96:
        return None
    width = stride // 8
    buffer = (ctypes.c_double * (width * (count - 1) + 12)).from_address(start)
    # numpy's stubs do not list ctypes arrays among the buffers frombuffer takes
    flat = np.frombuffer(buffer, dtype=float)  # type: ignore[call-overload]
    table = np.lib.stride_tricks.as_strided(flat, shape=(count, 12), strides=(stride, 8))
    for i in range(count):  # the same numbers as the placements
        m = placements[i]
        if not (
            np.array_equal(table[i, :9], m.rotation.ravel(order="F"))
            and np.array_equal(table[i, 9:], m.translation)
        ):
            return None
    table.flags.writeable = False
    return table


def support_mask(model: pin.Model, frame_ids: Sequence[int]) -> np.ndarray:
    """Which velocity coordinates move each frame, shape ``(len(frame_ids), nv)`` bool: the
    joints supporting the frame's parent joint."""
    mask = np.zeros((len(frame_ids), model.nv), dtype=bool)
    for row, i in enumerate(frame_ids):
        for joint in model.supports[model.frames[i].parentJoint][1:]:  # [0] is the universe
            start = model.joints[joint].idx_v
            mask[row, start : start + model.joints[joint].nv] = True
    return mask


#: Frame Jacobians (F, 6, nv) (LOCAL_WORLD_ALIGNED: [v of the origin; omega] in frame 0) of frames
#: with ``origins`` (F, 3) in frame 0 [m], from the columns (v; omega) of ``joint_jacobians`` (6,
#: nv) (Pinocchio's ``data.J``, world frame): v + omega x O and omega for the columns that
#: ``support`` (F, nv) bool marks, zero elsewhere (what ``pin.getFrameJacobian(...,
#: LOCAL_WORLD_ALIGNED)`` gives, without a call per frame). (compiled: src/robin_core)
lwa_jacobians = core.lwa_jacobians
