"""Task-space reference trajectories and the analytical tracking controller (report §3).

The report tracks a figure eight (Figure 2, 5), a horizontal circle (Figure 3) and a trefoil
knot (Figure 4-5) with the end effector.  The analytical controller is the baseline every
learned model is compared with: resolved-rate inverse kinematics with the exact Jacobian
(damped least squares), started from the current posture so that it stays on the branch of
solutions closest to it — the same "closest to the current configuration" rule the learned
models follow.
"""

from __future__ import annotations

import numpy as np

from ..utils import check_array_arg, check_int_arg, check_scalar_arg

__all__ = ["analytic_ik", "circle", "figure_eight", "trefoil_knot"]

_DEFAULT_CENTRE = (0.45, 0.0, 0.30)


def _frame(plane: str) -> tuple[np.ndarray, np.ndarray]:
    axes = {"x": np.array([1.0, 0, 0]), "y": np.array([0, 1.0, 0]), "z": np.array([0, 0, 1.0])}
    if (
        not isinstance(plane, str)
        or len(plane) != 2
        or plane[0] not in axes
        or plane[1] not in axes
        or plane[0] == plane[1]
    ):
        raise ValueError(f"plane must name two different axes such as 'yz'; got {plane!r}.")
    return axes[plane[0]], axes[plane[1]]


def figure_eight(
    n_points: int = 200, *, centre=_DEFAULT_CENTRE, size: float = 0.15, plane: str = "yz"
) -> np.ndarray:
    """A figure eight (lemniscate of Gerono) ``size`` wide and ``size / 2`` tall.

    Parameters
    ----------
    n_points : int
        Points over one period (the last point precedes the first).
    centre : array-like of shape (3,)
        Centre in metres.
    size : float
        Width in metres.
    plane : str
        The two axes spanning the figure, first the wide one.

    Returns
    -------
    X : ndarray of shape (n_points, 3)
    """
    n_points = check_int_arg(n_points, "n_points", low=1)
    centre = check_array_arg(centre, "centre", shape=(3,))
    size = check_scalar_arg(size, "size", low=0.0)
    e1, e2 = _frame(plane)
    t = np.linspace(0.0, 2 * np.pi, n_points, endpoint=False)
    a = size / 2
    return np.asarray(centre) + a * np.sin(t)[:, None] * e1 + (a / 2) * np.sin(2 * t)[:, None] * e2


def circle(
    n_points: int = 200, *, centre=_DEFAULT_CENTRE, radius: float = 0.10, plane: str = "xy"
) -> np.ndarray:
    """A circle of ``radius`` metres (horizontal by default), shape (n_points, 3)."""
    n_points = check_int_arg(n_points, "n_points", low=1)
    centre = check_array_arg(centre, "centre", shape=(3,))
    radius = check_scalar_arg(radius, "radius", low=0.0)
    e1, e2 = _frame(plane)
    t = np.linspace(0.0, 2 * np.pi, n_points, endpoint=False)
    return np.asarray(centre) + radius * (np.cos(t)[:, None] * e1 + np.sin(t)[:, None] * e2)


def trefoil_knot(n_points: int = 300, *, centre=_DEFAULT_CENTRE, scale: float = 0.03) -> np.ndarray:
    """The trefoil knot ``(sin t + 2 sin 2t, cos t - 2 cos 2t, -sin 3t)`` times ``scale``."""
    n_points = check_int_arg(n_points, "n_points", low=1)
    centre = check_array_arg(centre, "centre", shape=(3,))
    scale = check_scalar_arg(scale, "scale", low=0.0)
    t = np.linspace(0.0, 2 * np.pi, n_points, endpoint=False)
    knot = np.stack([np.sin(t) + 2 * np.sin(2 * t), np.cos(t) - 2 * np.cos(2 * t), -np.sin(3 * t)])
    return np.asarray(centre) + scale * knot.T


def analytic_ik(
    robot,
    X,
    q_start,
    *,
    damping: float = 1e-3,
    n_steps: int = 50,
    tol: float = 1e-7,
) -> np.ndarray:
    """Resolved-rate inverse kinematics with the exact model, target after target.

    For each target the posture moves by damped least-squares steps
    ``dq = J^T (J J^T + damping^2 I)^{-1} (x - f(q))`` (clipped to the joint limits) until the
    error is below ``tol`` metres; the next target starts from the result.

    Parameters
    ----------
    robot : object with ``forward_kinematics``, ``jacobian`` and ``joint_limits``
    X : array-like of shape (n, 3)
        Targets in metres.
    q_start : array-like of shape (n_joints,)
        The current posture.
    damping : float
    n_steps : int
        Maximum steps per target.
    tol : float

    Returns
    -------
    Q : ndarray of shape (n, n_joints)
    """
    for attr in ("forward_kinematics", "jacobian", "joint_limits"):
        if not hasattr(robot, attr):
            raise ValueError(
                f"robot must have forward_kinematics, jacobian and joint_limits (a DHArm); "
                f"{type(robot).__name__} has no {attr}."
            )
    X = np.atleast_2d(check_array_arg(X, "X", ndim=(1, 2)))
    if X.shape[1] != 3:
        raise ValueError(f"X must hold 3-D positions (shape (n, 3)); got shape {X.shape}.")
    lo, hi = robot.joint_limits[:, 0], robot.joint_limits[:, 1]
    q = check_array_arg(q_start, "q_start", shape=(lo.size,)).copy()
    damping = check_scalar_arg(damping, "damping", low=0.0)
    n_steps = check_int_arg(n_steps, "n_steps", low=1)
    tol = check_scalar_arg(tol, "tol", low=0.0)
    out = np.empty((X.shape[0], q.size))
    for i, x in enumerate(X):
        for _ in range(n_steps):
            err = x - robot.forward_kinematics(q)[0]
            if np.linalg.norm(err) < tol:
                break
            J = robot.jacobian(q)[0]
            dq = J.T @ np.linalg.solve(J @ J.T + damping**2 * np.eye(3), err)
            q = np.clip(q + dq, lo, hi)
        out[i] = q
    return out
