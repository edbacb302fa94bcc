"""How the 3D safety layer makes a planned joint velocity safe (steps 3-4 of
:mod:`robin_pin.safety`): the compiled damper check and distances, the least change in the
null space (Hildreth's method), the largest share of the task motion the null space can
make safe (bisection), the task motion alone scaled, a halt."""

from __future__ import annotations

import numpy as np

from robin_pin.core import core
from robin_pin.safety.settings import BISECTION_TOLERANCE, RATE_TOLERANCE

#: max |qdot - previous| / (acceleration dt), 0 for an unknown ``previous`` ((0,)). (compiled:
#: src/robin_core)
_excess = core._excess


#: The null-space projector N = F - J_f^T (J_f J_f^T)^+ J_f (n, n) of the task Jacobian ``jac`` (m,
#: n) over the ``free`` joints (F = diag(free), J_f = J F): J N = 0, and N v is the least change in
#: the null space (unweighted, like the objective's null-space term: the joint weights shape the
#: task motion only). Singular task directions are dropped (:func:`robin_pin.solver.damped_inverse`
#: without damping). (compiled: src/robin_core)
_null_projector = core._null_projector


def _feasible(qdot, A, bound, q, limits, dt) -> bool:
    """qdot meets the dampers and the velocity limits and keeps q within its limits."""
    lower, upper, vmax = limits
    if A.shape[0] and np.any(A @ qdot < bound - RATE_TOLERANCE):
        return False
    if np.any(np.abs(qdot) > vmax * (1 + 1e-9)):
        return False
    step = q + qdot * dt
    return not (np.any(step > upper + 1e-12) or np.any(step < lower - 1e-12))


def _null_fix(qdot, N, A, bound, lam):
    """qdot + delta with delta the least change in the null space (delta = N y) that meets
    every damper A (qdot + delta) >= bound (:func:`_least_change`, warm-started from and
    updating the multipliers ``lam`` (k,)), or None."""
    G = A @ N
    delta = _least_change(G, bound - A @ qdot, lam)
    current = qdot + N @ delta
    if np.any(A @ current < bound - 1e-7):
        return None
    return current


#: The least-norm y (n,) with G y >= need (k,), by Hildreth's dual coordinate ascent on the
#: multipliers ``lam`` (k,) >= 0 (updated in place: a warm start for a similar problem; it
#: converges for any consistent set, redundant rows included); stops when no row is violated by
#: more than 1e-9, when a sweep changes y by less than 1e-12 (an inconsistent set stalls), or after
#: 200 sweeps (the caller checks the result). (compiled: src/robin_core)
_least_change = core._least_change


def _resolve(qdot, jac, free, A, bound, q, limits, dt):
    """(safe qdot, task scale s, index of the binding damper): the least null-space change
    of the planned qdot, then of its task part alone (the objective's null-space motion
    dropped), then the largest share s in [0, 1] of the task part that the null space can
    make safe (bisection), then the task part alone scaled to the dampers, then a halt."""
    N = _null_projector(jac, free)
    task = qdot - N @ qdot
    binding = int(np.argmin(A @ qdot - bound))

    lam = np.zeros(A.shape[0])  # the multipliers, carried from one attempt to the next

    def attempt(base):
        candidate = _null_fix(base, N, A, bound, lam)
        ok = candidate is not None and _feasible(candidate, A, bound, q, limits, dt)
        return candidate if ok else None

    for base in (qdot, task):
        best = attempt(base)
        if best is not None:
            return best, 1.0, -1
    best, lo, hi = attempt(0.0 * task), 0.0, 1.0
    if best is not None:
        while hi - lo > BISECTION_TOLERANCE:
            middle = 0.5 * (lo + hi)
            candidate = attempt(middle * task)
            if candidate is None:
                hi = middle
            else:
                best, lo = candidate, middle
        return best, lo, binding
    scale = 1.0  # the null space cannot keep clear: the task motion alone, scaled
    for rate, need in zip(A @ task, bound, strict=True):
        if rate < need - RATE_TOLERANCE:
            scale = min(scale, need / rate) if rate < 0.0 else 0.0
    scale = max(scale, 0.0)
    if _feasible(scale * task, A, bound, q, limits, dt):
        return scale * task, scale, binding
    return np.zeros_like(qdot), 0.0, binding


#: Writes into ``work`` (pairs, 10) the distance, the witness points on the first and second body
#: (6) and the normal (3) of every pair (``pairs`` (P, 4): kind, first, second, group). The bodies
#: (B, 7 + n: a, b, radius in their frame, then their levers) are placed by the rows ``rows`` of
#: the placement ``table`` (K, 12) [rotation column-major, translation]; ``pair_state`` (P, 2)
#: holds each pair's allowance and slack. A pair farther than ``far`` beyond its allowance by the
#: bound of its bounding spheres keeps that bound (a lower bound, with no witness). (compiled:
#: src/robin_core)
_pair_distances = core._pair_distances


#: The rate rows (distance rate per joint velocity) of every pair into ``out`` (pairs, n).
_rate_rows = core._rate_rows


#: The velocity dampers of one step (module doc, steps 1-3), written into the buffers: the
#: distances (``work``), rows A (k, n) and bounds (k,) of the dampers within the influence zone and
#: their pair indices ``active``, the smallest distance per group (``state``: the last q (n,), the
#: group minima (4,), the bodies' motion (B,)). ``settings``: influence, approach speed, far, the
#: joints' acceleration limits (n,). d_s = the pair's allowance + the approach speed at
#: ``previous_qdot`` ((0,): unknown) times (T / 2 + dt), T the stopping time within the
#: acceleration limits. Far pairs are skipped while the joints' motion since the last call (the
#: bodies' levers bound each one's displacement per radian of each joint) cannot have brought them
#: near (:func:`_pair_distances`). Returns k, the pair with the smallest distance beyond its
#: allowance and whether ``qdot`` violates a damper. (compiled: src/robin_core)
_check = core._check
