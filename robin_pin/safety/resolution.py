"""How the 3D safety layer makes a planned joint velocity safe (steps 3-4 of
:mod:`robin_pin.safety`): the compiled damper check and distances, the least change in the
null space (Hildreth's method), the largest share of the task motion the null space can
make safe (bisection), the task motion alone scaled, a halt."""

from __future__ import annotations

from robin_pin.core import core

#: The null-space projector N = F - J_f^T (J_f J_f^T)^+ J_f (n, n) of the task Jacobian ``jac`` (m,
#: n) over the ``free`` joints (F = diag(free), J_f = J F): J N = 0, and N v is the least change in
#: the null space (unweighted, like the objective's null-space term: the joint weights shape the
#: task motion only). Singular task directions are dropped (:func:`robin_pin.solver.damped_inverse`
#: without damping). (compiled: src/robin_core)
_null_projector = core._null_projector


#: (safe qdot, task share s kept, index of the binding damper or -1): the least null-space
#: change of the planned qdot that meets every damper A qdot >= bound, then of its task part
#: alone (the objective's null-space motion dropped), then the largest share s in [0, 1] of
#: the task part that the null space can make safe (bisection to BISECTION_TOLERANCE), then
#: the task part alone scaled to the dampers, then a halt; ``limits`` (3, n): lower, upper
#: and velocity limits, kept (compiled: src/robin_core/resolution.cpp, shared with the
#: one-call step).
_resolve = core._resolve


#: (qdot, shortened): ``qdot`` within the joint acceleration limits of ``previous`` over dt,
#: the null-space change shortened first, the task change (direction kept) only if it alone
#: is too large, the whole change where the split would leave the velocity limits
#: (compiled: src/robin_core/resolution.cpp).
_limit_acceleration = core._limit_acceleration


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
