"""The report's JOG step written the way a Matlab user would port it to numpy (the baseline).

This is the users' starting point, kept deliberately close to the report's text and free of
Pinocchio: per step

1. a loop of D-H matrix products T_i^0 = T_{i-1}^0 T_i^{i-1} (eq. 4, Table 2) and the
   end-effector compensation T_e^13;
2. geometric Jacobians built column by column from the z axes and origins of the D-H frames,
   ``J_i = [z_{i-1} x (O_k - O_{i-1}); z_{i-1}]``, for the end effector and each extremal
   frame (dh_4, dh_6, dh_8, dh_10, dh_13 for 13 DoF);
3. the developed-view Jacobian of eq. (21), ``J_bar = dF/dX [[I, 0], [0, -S(z)]] J``, with
   ``np.cross`` for the rate of the z axis (omega x z);
4. ``np.linalg.pinv`` of the 4 x n Jacobian (eq. 11);
5. the objective gradient of eq. (23)-(29) with Python loops over points and obstacles;
6. the null-space term of eq. (11): ``qdot = J^+ xdot + (I - J^+ J) k0 dw/dq``.

The obstacle terms follow :class:`robin_pin.Objective`: with ``margin=0`` the report's
``1/2 w k1 (d^2 - r^2)`` inside the circle; with a margin m > 0 the C1 form that starts at
r_m = r + m, ``-1/2 w k1 (r_m^2 - d^2)^2 / (r_m^2 - r^2)`` (zero with zero slope at r_m).

It has no damping, no joint limits and no error feedback: with those inactive (and the
controller's ``feedback_gain=0``) its ``qdot`` equals :class:`robin_pin.JogController`'s,
which ``tests/test_benchmarks.py`` checks. Everything is re-derived here from the report and
READING-NOTES (not imported from robin_pin) so the comparison is of two implementations.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

HALF_PI = math.pi / 2


def dh_table(params: dict, cells: int = 3) -> list[tuple[float, float, float]]:
    """(d, a, alpha) of each joint: Table 2 rows 1-7 and the 2-DoF snake cells (rows 8-)."""
    rows = [
        (0.0, 0.0, HALF_PI),
        (params["L1"], 0.0, -HALF_PI),
        (params["L2"], 0.0, -HALF_PI),
        (0.0, 0.0, HALF_PI),
        (params["L3"], 0.0, -HALF_PI),
        (0.0, 0.0, HALF_PI),
        (params["L4"], 0.0, HALF_PI),
    ]
    lengths = [params["L5"], *[params["L6"]] * (cells - 2), params["L7"]]
    for k, length in enumerate(lengths):
        rows.append((0.0, 0.0, HALF_PI))
        # the last cell ends on dh_n; its length L7 is in the end-effector compensation
        rows.append((0.0, length, -HALF_PI) if k < len(lengths) - 1 else (0.0, 0.0, 0.0))
    return rows


def extremal_indices(n: int) -> list[int]:
    """D-H frame numbers of the extremal points (eq. 22): 4, 6, 8, ..., n - 3, n."""
    return [4, 6, *range(8, n - 2, 2), n]


def dh(theta, d, a, alpha):
    """T_i^{i-1} (eq. 4)."""
    ct, st = np.cos(theta), np.sin(theta)
    ca, sa = np.cos(alpha), np.sin(alpha)
    return np.array(
        [
            [ct, -st * ca, st * sa, a * ct],
            [st, ct * ca, -ct * sa, a * st],
            [0.0, sa, ca, d],
            [0.0, 0.0, 0.0, 1.0],
        ]
    )


def wrap(dl, R):
    """An arc-length difference the short way round the pipe, in [-pi R, pi R)."""
    return (dl + math.pi * R) % (2 * math.pi * R) - math.pi * R


class MatlabStyleJog:
    """The report's developed-view JOG with null-space optimisation, in plain numpy.

    ``params``: the robot's lengths L1..L7 [m] and ``pipe_radius`` R [m] (as
    :func:`robin_pin.default_parameters`); ``obstacles``: objects with ``l``, ``z``,
    ``radius``, ``weight`` (e.g. :class:`robin_pin.Inlet`); the weights, margin
    and gain as :class:`robin_pin.JogController` takes them.
    """

    def __init__(
        self,
        params: dict,
        obstacles: Sequence = (),
        h_star: float = 0.08,
        *,
        cells: int = 3,
        height_weights: float | Sequence[float] = 1.0,
        obstacle_weights: float | Sequence[float] = 1.0,
        margin: float = 0.02,
        null_space_gain: float = 1.0,
    ) -> None:
        self.R = float(params["pipe_radius"])
        self.L7 = float(params["L7"])
        self.table = dh_table(params, cells)
        self.n = len(self.table)
        self.points = extremal_indices(self.n)
        P = len(self.points)
        self.k2 = np.broadcast_to(np.asarray(height_weights, dtype=float), (P,)).copy()
        self.k1 = np.broadcast_to(np.asarray(obstacle_weights, dtype=float), (P,)).copy()
        self.obstacles = [(o.l, o.z, o.radius, o.weight) for o in obstacles]
        self.h_star = float(h_star)
        self.margin = float(margin)
        self.k0 = float(null_space_gain)
        # T_e^13 as printed in Table 2
        self.Te = np.array(
            [
                [0.0, 0.0, 1.0, self.L7],
                [1.0, 0.0, 0.0, 0.0],
                [0.0, 1.0, 0.0, 0.0],
                [0.0, 0.0, 0.0, 1.0],
            ]
        )

    # -- kinematics (eq. 4-5) -----------------------------------------------------------
    def forward(self, q):
        """[T_0^0, T_1^0, ..., T_n^0] and T_e^0."""
        T = np.eye(4)
        frames = [T]
        for i in range(self.n):
            d, a, alpha = self.table[i]
            T = T @ dh(q[i], d, a, alpha)
            frames.append(T)
        return frames, T @ self.Te

    def geometric_jacobian(self, frames, origin, k):
        """6 x n Jacobian of a point at ``origin`` moved by joints 1..k (frame 0)."""
        J = np.zeros((6, self.n))
        for i in range(k):
            z = frames[i][0:3, 2]
            o = frames[i][0:3, 3]
            J[0:3, i] = np.cross(z, origin - o)
            J[3:6, i] = z
        return J

    # -- developed view (eq. 19-21) -----------------------------------------------------
    def developed_view(self, O):
        """(l, z, h) of a point and d(l, z, h)/dO (3 x 3), the first rows of eq. (20)."""
        R = self.R
        x, y = O[0], O[1]
        rho = math.sqrt(x * x + y * y)
        F = np.array([R * math.atan2(y, x), O[2], rho - R])
        G = np.array(
            [
                [-R * y / rho**2, R * x / rho**2, 0.0],
                [0.0, 0.0, 1.0],
                [x / rho, y / rho, 0.0],
            ]
        )
        return F, G

    def developed_view_jacobian(self, T, J):
        """J_bar (4 x n) of the frame T (eq. 21)."""
        O = T[0:3, 3]
        zax = T[0:3, 2]
        x, y = O[0], O[1]
        zx, zy, zz = zax
        rho = math.sqrt(x * x + y * y)
        _, G = self.developed_view(O)
        # alpha = atan2(zz, c), c = (-y zx + x zy) / rho
        c = (-y * zx + x * zy) / rho
        n2 = zz * zz + c * c
        dc_dO = np.array([zy / rho - c * x / rho**2, -zx / rho - c * y / rho**2, 0.0])
        dc_dz = np.array([-y / rho, x / rho, 0.0])
        dz_dz = np.array([0.0, 0.0, 1.0])
        dFdX = np.zeros((4, 6))
        dFdX[0:3, 0:3] = G
        dFdX[3, 0:3] = -zz * dc_dO / n2
        dFdX[3, 3:6] = (c * dz_dz - zz * dc_dz) / n2
        # dX/dt = [v; omega x z]: the second block of eq. (21), column by column
        Jv = J[0:3, :]
        Jz = np.cross(J[3:6, :].T, zax).T
        return dFdX @ np.vstack([Jv, Jz])

    # -- objective gradient (eq. 23-29) -------------------------------------------------
    def objective_gradient(self, frames):
        """dw/dq (n,) of eq. (30), with Python loops over points and obstacles."""
        R, n = self.R, self.n
        P = len(self.points)
        F, dF = [], []
        for i in range(P):
            k = self.points[i]
            O = frames[k][0:3, 3]
            Jk = self.geometric_jacobian(frames, O, k)
            Fi, Gi = self.developed_view(O)
            F.append(Fi)
            dF.append(Gi @ Jk[0:3, :])  # d(l, z, h)/dq, 3 x n
        grad = np.zeros(n)
        # w2 (eq. 23, 24): heights
        for i in range(P):
            grad = grad - self.k2[i] * (F[i][2] - self.h_star) * dF[i][2, :]
        for l_j, z_j, r_j, w_j in self.obstacles:
            reach2 = (r_j + self.margin) ** 2
            # w1 (eq. 25, 26): points inside the circle
            for i in range(P):
                dl = wrap(F[i][0] - l_j, R)
                dz = F[i][1] - z_j
                d2 = dl * dl + dz * dz
                if d2 < reach2:
                    s = self.slope(d2, reach2, r_j)
                    grad = grad + w_j * self.k1[i] * s * (dl * dF[i][0, :] + dz * dF[i][1, :])
            # w3 (eq. 27-29): links whose closest point is on the segment and inside
            for i in range(P - 1):
                sl = wrap(F[i + 1][0] - F[i][0], R)
                sz = F[i + 1][1] - F[i][1]
                al = wrap(F[i][0] - l_j, R)
                az = F[i][1] - z_j
                L2 = sl * sl + sz * sz
                k = -(al * sl + az * sz) / L2 if L2 > 0 else 0.0
                if k < 0.0 or k > 1.0:
                    continue
                Xl = al + k * sl
                Xz = az + k * sz
                link2 = Xl * Xl + Xz * Xz
                if link2 < reach2:
                    s = self.slope(link2, reach2, r_j)
                    dX = (1 - k) * dF[i][0:2, :] + k * dF[i + 1][0:2, :]
                    grad = grad + w_j * self.k1[i] * s * (Xl * dX[0, :] + Xz * dX[1, :])
        return grad

    def slope(self, d2, reach2, r):
        """d f / d(d^2) of an active obstacle term: 1 (report), or the C1 margin form's."""
        if self.margin == 0.0:
            return 1.0
        return 2.0 * (reach2 - d2) / (reach2 - r * r)

    # -- the step (eq. 11) --------------------------------------------------------------
    def qdot(self, q, xdot):
        """qdot = J^+ xdot + (I - J^+ J) k0 dw/dq for xdot = [dl, dz, dh, dalpha]."""
        frames, Te = self.forward(q)
        J = self.geometric_jacobian(frames, Te[0:3, 3], self.n)
        Jbar = self.developed_view_jacobian(Te, J)
        Jpinv = np.linalg.pinv(Jbar)
        grad = self.objective_gradient(frames)
        return Jpinv @ xdot + (np.eye(self.n) - Jpinv @ Jbar) @ (self.k0 * grad)

    def step(self, q, xdot, dt):
        """q + qdot dt."""
        return q + self.qdot(q, xdot) * dt
