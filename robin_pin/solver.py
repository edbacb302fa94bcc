"""The compiled numerical core of a JOG step: damped least squares with the null-space term
within the joint limits (report eq. 11), and the Newton correction of the step.

Plain arrays in and out (shapes in the docstrings), so that every task kind shares them.
"""

from __future__ import annotations

import math

import numpy as np

from robin_pin.kernel_cache import kernel

#: Gradient argument meaning "no null-space term".
NO_GRADIENT = np.zeros(0)


@kernel
def symmetric_eigen(matrix):  # pragma: no cover - compiled
    """Eigenvalues (m,) in ascending order and orthonormal eigenvectors (columns, (m, m)) of
    a small symmetric matrix, by cyclic Jacobi rotations: for the m x m Gram matrix of an
    m-row task (m <= ~10) much cheaper than LAPACK, and accurate to rounding."""
    m = matrix.shape[0]
    d = matrix.copy()
    v = np.eye(m)
    for _ in range(60):
        rotated = False
        for p in range(m - 1):
            for r in range(p + 1, m):
                apr = d[p, r]
                # negligible against both diagonal entries: zero (relative accuracy kept)
                if abs(apr) <= 1e-18 * math.sqrt(abs(d[p, p] * d[r, r])) or apr == 0.0:
                    d[p, r] = d[r, p] = 0.0
                    continue
                rotated = True
                theta = (d[r, r] - d[p, p]) / (2.0 * apr)
                t = 1.0 / (abs(theta) + math.sqrt(theta * theta + 1.0))
                if theta < 0.0:
                    t = -t
                c = 1.0 / math.sqrt(t * t + 1.0)
                s = t * c
                d[p, p] -= t * apr  # the rotation G^T d G that zeroes d[p, r]
                d[r, r] += t * apr
                d[p, r] = d[r, p] = 0.0
                for k in range(m):
                    if k != p and k != r:
                        dkp, dkr = d[k, p], d[k, r]
                        d[k, p] = d[p, k] = c * dkp - s * dkr
                        d[k, r] = d[r, k] = s * dkp + c * dkr
                for k in range(m):
                    vkp, vkr = v[k, p], v[k, r]
                    v[k, p], v[k, r] = c * vkp - s * vkr, s * vkp + c * vkr
        if not rotated:
            break
    values = np.empty(m)
    for k in range(m):
        values[k] = d[k, k]
    order = np.argsort(values)
    vectors = np.empty((m, m))
    for k in range(m):
        vectors[:, k] = v[:, order[k]]
    return values[order], vectors


@kernel
def _gram(jac, columns, metric, damping):  # pragma: no cover - compiled
    """J M J^T + lambda^2 I (m, m) over the joints ``columns``, M = diag(``metric``)."""
    m = jac.shape[0]
    gram = np.empty((m, m))
    for a in range(m):
        for b in range(a, m):
            total = 0.0
            for col in columns:
                total += jac[a, col] * jac[b, col] * metric[col]
            gram[a, b] = gram[b, a] = total
        gram[a, a] += damping * damping
    return gram


@kernel
def damped_inverse(jac, columns, metric, threshold, max_damping):  # pragma: no cover
    """(J M J^T + lambda^2 I)^-1 (m, m) over the joints ``columns``, with M = diag(``metric``),
    its sigma_min and lambda = max_damping sqrt(1 - (sigma_min / threshold)^2) below the
    threshold (else 0); an exactly singular direction with no damping is dropped."""
    m = jac.shape[0]
    values, vectors = symmetric_eigen(_gram(jac, columns, metric, 0.0))
    sigma_min = math.sqrt(max(values[0], 0.0))
    damping = 0.0
    if sigma_min < threshold:
        damping = max_damping * math.sqrt(1.0 - (sigma_min / threshold) ** 2)
    shifted = values  # + lambda^2, in place
    for k in range(m):
        shifted[k] += damping * damping
        if shifted[k] <= 0.0:
            shifted[k] = np.inf
    inverse = np.zeros((m, m))
    for a in range(m):
        for b in range(m):
            for k in range(m):
                inverse[a, b] += vectors[a, k] * vectors[b, k] / shifted[k]
    return inverse, sigma_min, damping


@kernel
def damped_solve(
    jac, free, fixed_qdot, command, gradient, vmax, threshold, max_damping, metric
):  # pragma: no cover - compiled
    """qdot = s J^+ v + beta (I - J^# J) g over the ``free`` joints, the others keeping
    ``fixed_qdot``. The task part uses the weighted least-norm inverse J^+ = M J^T (J M J^T
    + lambda^2 I)^-1, M = diag(``metric``) (n,) the inverse joint weights (ones: the
    report's eq. 11; a large entry makes that joint cheap, so it does more of the task);
    the null-space part the plain projector (J^# the unweighted damped inverse), so that
    the gradient g is followed as in eq. 11 whatever the weights. lambda = max_damping
    sqrt(1 - (sigma_min / threshold)^2) below the threshold (else 0), s <= 1 the largest
    scale of the task part within ``vmax``, beta in [0, 1] the largest share of the
    null-space part within it. ``jac`` (m, n), ``command`` v (m,), ``gradient`` g (n,) or
    (0,) for none. Returns qdot (n,), (J M J^T + lambda^2 I)^-1 (m, m), sigma_min, lambda,
    s, beta. Small loops throughout: m is the task dimension (5 for the JOG)."""
    m, n = jac.shape
    columns = np.flatnonzero(free)
    rhs = command.copy()
    for col in range(n):
        if not free[col]:
            for a in range(m):
                rhs[a] -= jac[a, col] * fixed_qdot[col]
    inverse, sigma_min, damping = damped_inverse(jac, columns, metric, threshold, max_damping)
    task = fixed_qdot.copy()
    weights = _times(inverse, rhs)
    for col in columns:
        task[col] = metric[col] * _column_dot(jac, col, weights)
    scale = 1.0
    for col in range(n):
        if abs(task[col]) * scale > vmax[col]:
            scale = vmax[col] / abs(task[col])
    task *= scale
    beta = 0.0
    if gradient.size == 0:
        return task, inverse, sigma_min, damping, scale, beta
    plain = inverse
    for col in columns:
        if metric[col] != 1.0:  # weighted: the null space needs the plain inverse
            plain = _unweighted(jac, columns, damping)
            if plain.size == 0:  # singular and undamped: drop that direction, as above
                plain = damped_inverse(jac, columns, np.ones(n), threshold, max_damping)[0]
            break
    moved = np.zeros(m)  # J_f g
    for col in columns:
        for a in range(m):
            moved[a] += jac[a, col] * gradient[col]
    weights = _times(plain, moved)
    projected = np.zeros(n)  # (I - J^# J) g on the free joints
    for col in columns:
        projected[col] = gradient[col] - _column_dot(jac, col, weights)
    beta = 1.0
    for col in columns:  # |task + beta null| <= vmax, |task| <= vmax already
        if projected[col] > 0.0:
            beta = min(beta, (vmax[col] - task[col]) / projected[col])
        elif projected[col] < 0.0:
            beta = min(beta, (vmax[col] + task[col]) / -projected[col])
    beta = max(beta, 0.0)
    for col in columns:  # task + beta null = qdot
        task[col] += beta * projected[col]
    return task, inverse, sigma_min, damping, scale, beta


@kernel
def _unweighted(jac, columns, damping):  # pragma: no cover - compiled
    """(J J^T + lambda^2 I)^-1 (m, m) over the joints ``columns`` by a Cholesky
    factorisation (the matrix is symmetric positive definite unless J is singular and
    lambda is 0: then (0, 0), and the caller falls back to the eigendecomposition)."""
    m = jac.shape[0]
    gram = _gram(jac, columns, np.ones(jac.shape[1]), damping)
    lower = np.zeros((m, m))
    for i in range(m):
        for j in range(i + 1):
            total = gram[i, j]
            for k in range(j):
                total -= lower[i, k] * lower[j, k]
            if i == j:
                if total <= 1e-14 * max(gram[i, i], 1e-300):
                    return np.zeros((0, 0))
                lower[i, i] = math.sqrt(total)
            else:
                lower[i, j] = total / lower[j, j]
    inverse_lower = np.zeros((m, m))  # L^-1, then (L L^T)^-1 = L^-T L^-1
    for i in range(m):
        inverse_lower[i, i] = 1.0 / lower[i, i]
        for j in range(i):
            total = 0.0
            for k in range(j, i):
                total -= lower[i, k] * inverse_lower[k, j]
            inverse_lower[i, j] = total / lower[i, i]
    out = np.zeros((m, m))
    for a in range(m):
        for b in range(m):
            total = 0.0
            for k in range(max(a, b), m):
                total += inverse_lower[k, a] * inverse_lower[k, b]
            out[a, b] = total
    return out


@kernel
def _times(matrix, vector):  # pragma: no cover - compiled
    """matrix (m, m) @ vector (m,) in a loop (BLAS costs more than it saves at m = 4)."""
    m = vector.size
    out = np.zeros(m)
    for a in range(m):
        for b in range(m):
            out[a] += matrix[a, b] * vector[b]
    return out


@kernel
def _column_dot(jac, col, weights):  # pragma: no cover - compiled
    """jac[:, col] . weights."""
    total = 0.0
    for a in range(weights.size):
        total += jac[a, col] * weights[a]
    return total


@kernel
def solve(
    q, jac, command, gradient, locked, lower, upper, vmax, dt, threshold, max_damping, metric
):  # pragma: no cover - compiled
    """:func:`damped_solve` within the position limits: a joint that would cross ``lower`` or
    ``upper`` (n,) [rad] in ``dt`` [s] is stopped at the limit and the remaining joints are
    re-solved (``locked`` (n,) bool never move; ``metric`` (n,) the inverse joint weights).
    Returns qdot (n,) [rad/s], q_next (n,)
    (clipped to the limits against rounding), the limited joints (n,) bool, the free joints
    of the last solve (n,) bool, its (J J^T + lambda^2 I)^-1, sigma_min, lambda, s, beta,
    the task motion J qdot dt (m,) the linear model promises, max |qdot| dt [rad], whether
    a joint is free (movable) and whether one is limited."""
    m, n = jac.shape
    fixed = locked.copy()
    limited = np.zeros(n, dtype=np.bool_)
    qdot = np.zeros(n)
    free = ~fixed
    inverse = np.zeros((m, m))
    sigma_min = damping = beta = 0.0
    scale = 1.0
    for attempt in range(n + 1):
        if attempt:
            free = ~fixed
        qdot, inverse, sigma_min, damping, scale, beta = damped_solve(
            jac, free, qdot, command, gradient, vmax, threshold, max_damping, metric
        )
        crossed = False
        for i in range(n):
            step = q[i] + qdot[i] * dt
            if (step > upper[i] or step < lower[i]) and free[i]:
                qdot[i] = (min(max(step, lower[i]), upper[i]) - q[i]) / dt
                fixed[i] = limited[i] = crossed = True
        if not crossed:
            break
    q_next = np.empty(n)
    promised = np.zeros(m)
    reach, movable, any_limited = 0.0, False, False
    for col in range(n):
        dq = qdot[col] * dt
        q_next[col] = min(max(q[col] + dq, lower[col]), upper[col])
        for a in range(m):
            promised[a] += jac[a, col] * dq
        reach = max(reach, abs(dq))
        movable |= free[col]
        any_limited |= limited[col]
    solved = (qdot, q_next, limited, free, inverse, sigma_min, damping, scale, beta, promised)
    return (*solved, reach, movable, any_limited)


@kernel
def correction(
    q, q_next, jac, free, inverse, residual, lower, upper, vlimit, dt, reach, metric
):  # pragma: no cover - compiled
    """One Newton correction of ``q_next`` (n,): + M J_f^T (J M J^T + lambda^2 I)^-1 residual
    on the ``free`` joints, with ``jac`` (m, n) and ``inverse`` (m, m) from the solve at
    ``q`` and ``residual`` (m,) the task motion still missing. A correction that would cross
    a position limit or move a joint faster than ``vlimit`` [rad/s] over ``dt`` is not
    applied. Returns the configuration (n,) and whether another correction is worth making
    (it was applied and |correction| ``reach`` > 1e-11, ``reach`` = max |qdot dt| of the
    solve)."""
    weights = _times(inverse, residual)
    corrected = q_next.copy()
    largest = 0.0
    for col in range(q.size):
        if free[col]:
            change = metric[col] * _column_dot(jac, col, weights)
            corrected[col] += change
            largest = max(largest, abs(change))
    for col in range(q.size):
        c = corrected[col]
        if c > upper[col] or c < lower[col] or abs(c - q[col]) > vlimit[col] * dt:
            return q_next, False
    # the Jacobian at q is reused: the next residual is about |change| |dq|
    return corrected, largest * reach > 1e-11
