"""The compiled numerical core of a JOG step: damped least squares with the null-space term
within the joint limits (report eq. 11), and the Newton correction of the step.

Plain arrays in and out (shapes in the docstrings), so that every task kind shares them.
"""

from __future__ import annotations

import numpy as np

from robin_pin.core import core

#: Gradient argument meaning "no null-space term".
NO_GRADIENT = np.zeros(0)


#: Eigenvalues (m,) in ascending order and orthonormal eigenvectors (columns, (m, m)) of a small
#: symmetric matrix, by cyclic Jacobi rotations: for the m x m Gram matrix of an m-row task (m <=
#: ~10) much cheaper than LAPACK, and accurate to rounding. (compiled: src/robin_core)
symmetric_eigen = core.symmetric_eigen


#: (J M J^T + lambda^2 I)^-1 (m, m) over the joints ``columns``, with M = diag(``metric``), its
#: sigma_min and lambda = max_damping sqrt(1 - (sigma_min / threshold)^2) below the threshold (else
#: 0); an exactly singular direction with no damping is dropped. (compiled: src/robin_core)
damped_inverse = core.damped_inverse


#: qdot = s J^+ v + beta (I - J^# J) g over the ``free`` joints, the others keeping ``fixed_qdot``.
#: The task part uses the weighted least-norm inverse J^+ = M J^T (J M J^T + lambda^2 I)^-1, M =
#: diag(``metric``) (n,) the inverse joint weights (ones: the report's eq. 11; a large entry makes
#: that joint cheap, so it does more of the task); the null-space part the plain projector (J^# the
#: unweighted damped inverse), so that the gradient g is followed as in eq. 11 whatever the
#: weights. lambda = max_damping sqrt(1 - (sigma_min / threshold)^2) below the threshold (else 0),
#: s <= 1 the largest scale of the task part within ``vmax``, beta in [0, 1] the largest share of
#: the null-space part within it. ``jac`` (m, n), ``command`` v (m,), ``gradient`` g (n,) or (0,)
#: for none. Returns qdot (n,), (J M J^T + lambda^2 I)^-1 (m, m), sigma_min, lambda, s, beta. Small
#: loops throughout: m is the task dimension (5 for the JOG). (compiled: src/robin_core)
damped_solve = core.damped_solve


#: (J J^T + lambda^2 I)^-1 (m, m) over the joints ``columns`` by a Cholesky factorisation (the
#: matrix is symmetric positive definite unless J is singular and lambda is 0: then (0, 0), and the
#: caller falls back to the eigendecomposition). (compiled: src/robin_core)
_unweighted = core._unweighted


#: :func:`damped_solve` within the position limits: a joint that would cross ``lower`` or ``upper``
#: (n,) [rad] in ``dt`` [s] is stopped at the limit and the remaining joints are re-solved
#: (``locked`` (n,) bool never move; ``metric`` (n,) the inverse joint weights). Returns qdot (n,)
#: [rad/s], q_next (n,) (clipped to the limits against rounding), the limited joints (n,) bool, the
#: free joints of the last solve (n,) bool, its (J J^T + lambda^2 I)^-1, sigma_min, lambda, s,
#: beta, the task motion J qdot dt (m,) the linear model promises, max |qdot| dt [rad], whether a
#: joint is free (movable) and whether one is limited. (compiled: src/robin_core)
solve = core.solve


#: One Newton correction of ``q_next`` (n,): + M J_f^T (J M J^T + lambda^2 I)^-1 residual on the
#: ``free`` joints, with ``jac`` (m, n) and ``inverse`` (m, m) from the solve at ``q`` and
#: ``residual`` (m,) the task motion still missing. A correction that would cross a position limit
#: or move a joint faster than ``vlimit`` [rad/s] over ``dt`` is not applied. Returns the
#: configuration (n,) and whether another correction is worth making (it was applied and
#: |correction| ``reach`` > 1e-11, ``reach`` = max |qdot dt| of the solve). (compiled:
#: src/robin_core)
correction = core.correction
