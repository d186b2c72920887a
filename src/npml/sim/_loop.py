"""Time-parametrised task-space references and the fixed-rate tracking loop (report §3).

:class:`TaskReference` gives the report's reference shapes (figure eight, circle, trefoil
knot; the same curves as :func:`npml.robotics.figure_eight` and friends) as functions of
time.  :func:`track` runs a simulated arm at a fixed control rate: every tick it reads the
state, asks the inverse kinematics for a joint target (starting from the previous target:
the report's "closest to the current configuration" rule), turns it into torques with the
joint controller, and steps the physics; an optional ``on_tick`` callback sees each tick
(for on-line learning).  Everything it measured comes back in a :class:`TrackingLog`.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from ..utils import check_array_arg, check_int_arg, check_option, check_scalar_arg

__all__ = ["TaskReference", "TrackingLog", "joint_jerk", "track"]

_DEFAULT_CENTRE = (0.45, 0.0, 0.30)
_AXES = {"x": (1.0, 0.0, 0.0), "y": (0.0, 1.0, 0.0), "z": (0.0, 0.0, 1.0)}


class TaskReference:
    """A periodic task-space reference ``x_d(t)`` with its velocity.

    Parameters
    ----------
    shape : {"figure_eight", "circle", "trefoil"}
    period : float
        Seconds per revolution.
    centre : array-like of shape (3,), default=(0.45, 0, 0.30)
    size : float or None
        Figure eight: width (default 0.15 m); circle: radius (default 0.10 m); trefoil:
        scale (default 0.03).
    plane : str or None
        The two axes of the figure eight (default ``"yz"``) or circle (default ``"xy"``).

    Notes
    -----
    Sampled at ``t = k * period / n`` the curves equal ``figure_eight(n)``, ``circle(n)``
    and ``trefoil_knot(n)`` of :mod:`npml.robotics` with the same arguments.
    """

    def __init__(
        self,
        shape: str = "figure_eight",
        *,
        period: float = 4.0,
        centre=_DEFAULT_CENTRE,
        size: float | None = None,
        plane: str | None = None,
    ):
        self.shape = check_option(shape, "shape", ("figure_eight", "circle", "trefoil"))
        self.period = check_scalar_arg(period, "period", low=0.0, include_low=False)
        self.centre = check_array_arg(centre, "centre", shape=(3,))
        default = {"figure_eight": 0.15, "circle": 0.10, "trefoil": 0.03}[self.shape]
        self.size = default if size is None else check_scalar_arg(size, "size", low=0.0)
        plane = (
            {"figure_eight": "yz", "circle": "xy", "trefoil": "xy"}[self.shape]
            if (plane is None)
            else plane
        )
        if (
            not isinstance(plane, str)
            or len(plane) != 2
            or plane[0] not in _AXES
            or plane[1] not in _AXES
            or plane[0] == plane[1]
        ):
            raise ValueError(f"plane must name two different axes such as 'yz'; got {plane!r}.")
        self.plane = plane
        self._e1, self._e2 = np.array(_AXES[plane[0]]), np.array(_AXES[plane[1]])

    def _curve(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Position and d/ds at phase ``s`` (rad), shapes (n, 3)."""
        c, e1, e2 = self.centre, self._e1, self._e2
        if self.shape == "figure_eight":
            a = self.size / 2
            x = c + a * np.sin(s)[:, None] * e1 + (a / 2) * np.sin(2 * s)[:, None] * e2
            dx = a * np.cos(s)[:, None] * e1 + a * np.cos(2 * s)[:, None] * e2
        elif self.shape == "circle":
            r = self.size
            x = c + r * (np.cos(s)[:, None] * e1 + np.sin(s)[:, None] * e2)
            dx = r * (-np.sin(s)[:, None] * e1 + np.cos(s)[:, None] * e2)
        else:
            k = self.size
            knot = np.stack(
                [np.sin(s) + 2 * np.sin(2 * s), np.cos(s) - 2 * np.cos(2 * s), -np.sin(3 * s)],
                axis=1,
            )
            dknot = np.stack(
                [np.cos(s) + 4 * np.cos(2 * s), -np.sin(s) + 4 * np.sin(2 * s), -3 * np.cos(3 * s)],
                axis=1,
            )
            x, dx = c + k * knot, k * dknot
        return x, dx

    def position(self, t) -> np.ndarray:
        """``x_d(t)``, shape (n, 3) for an array of times, (3,) for one time."""
        t = np.asarray(t, dtype=float)
        x, _ = self._curve(np.atleast_1d(2 * np.pi * t / self.period))
        return x[0] if t.ndim == 0 else x

    def velocity(self, t) -> np.ndarray:
        """``dx_d/dt``, shape as :meth:`position`."""
        t = np.asarray(t, dtype=float)
        _, dx = self._curve(np.atleast_1d(2 * np.pi * t / self.period))
        v = dx * (2 * np.pi / self.period)
        return v[0] if t.ndim == 0 else v


@dataclass
class TrackingLog:
    """What :func:`track` recorded, one row per control tick (arrays)."""

    t: np.ndarray
    x_des: np.ndarray
    ee: np.ndarray
    q: np.ndarray
    q_des: np.ndarray
    tau: np.ndarray
    ik_time: np.ndarray
    ball: np.ndarray | None = None
    extra: dict = field(default_factory=dict)

    def errors_mm(self, point: str = "ee", start: float = 0.0) -> np.ndarray:
        """Task-space error (mm) of the flange or the ball from ``start`` seconds on."""
        P = self.ee if point == "ee" else self.ball
        sel = self.t >= start
        return 1000.0 * np.linalg.norm(P[sel] - self.x_des[sel], axis=1)

    def summary(self, point: str = "ee", start: float = 0.0) -> dict:
        """RMS and max error (mm), joint jerk, largest joint-target step, IK time per tick."""
        err = self.errors_mm(point, start)
        dt = float(self.t[1] - self.t[0]) if len(self.t) > 1 else 1.0
        sel = self.t >= start
        return {
            "rms_mm": float(np.sqrt(np.mean(err**2))),
            "max_mm": float(err.max()),
            "jerk_rms": joint_jerk(self.q[sel], dt),
            "max_joint_step_rad": float(np.abs(np.diff(self.q_des[sel], axis=0)).max()),
            "ik_ms_median": float(1000 * np.median(self.ik_time)),
            "ik_ms_p99": float(1000 * np.quantile(self.ik_time, 0.99)),
        }


def joint_jerk(Q: np.ndarray, dt: float) -> float:
    """RMS over time of the joint-space jerk norm (rad/s^3) by third finite differences."""
    if Q.shape[0] < 4:
        return 0.0
    d3 = np.diff(Q, n=3, axis=0) / dt**3
    return float(np.sqrt(np.mean(np.sum(d3**2, axis=1))))


def _track(
    sim,
    ik,
    controller,
    target: Callable[[float], np.ndarray],
    duration: float,
    *,
    q_start=None,
    ik_every: int = 1,
    on_tick: Callable | None = None,
    max_joint_speed: float = 3.0,
) -> TrackingLog:
    """Run the control loop at the simulation's rate (one physics step per tick).

    Parameters
    ----------
    sim : ArmSimulation
        Already reset to its start state (``q_start`` defaults to its posture).
    ik : object with ``solve(x, q) -> q``
        Inverse kinematics (analytical or learned).
    controller : callable ``(q, qd, q_des, qd_des) -> tau``
        The joint controller.
    target : callable ``t -> x_d`` (3,)
        Task-space target at time ``t`` (for the flange, or for the ball when the
        inverse model maps joints to the ball).
    duration : float
        Simulated seconds.
    q_start : array-like of shape (n_joints,) or None
        First joint target (default: the arm's current posture).
    ik_every : int, default=1
        Solve the inverse kinematics every ``ik_every`` ticks (the joint target is held
        in between); 1 is the full control rate.
    on_tick : callable ``(tick, sim, q_des) -> None`` or None
        Called after every physics step (on-line learning sees the new state here).
    max_joint_speed : float, default=3.0
        Joint targets move at most this fast (rad/s), a safety limit of the controller.

    Returns
    -------
    log : TrackingLog
    """
    duration = check_scalar_arg(duration, "duration", low=0.0, include_low=False)
    ik_every = check_int_arg(ik_every, "ik_every", low=1)
    n = sim.n_joints
    dt = sim.dt
    n_ticks = round(duration / dt)
    q_des = sim.q if q_start is None else check_array_arg(q_start, "q_start", shape=(n,))
    lo, hi = sim.joint_limits[:, 0], sim.joint_limits[:, 1]
    max_step = max_joint_speed * dt * ik_every
    T = np.empty(n_ticks)
    Xd = np.empty((n_ticks, 3))
    EE = np.empty((n_ticks, 3))
    Q = np.empty((n_ticks, n))
    QD = np.empty((n_ticks, n))
    TAU = np.empty((n_ticks, n))
    IKT = np.zeros(n_ticks)
    BALL = np.empty((n_ticks, 3)) if sim.has_ball else None
    qd_des = np.zeros(n)
    clock = time.perf_counter
    t0 = sim.time
    q_goal = q_des.copy()
    for k in range(n_ticks):
        t = sim.time - t0
        if k % ik_every == 0:
            # the target for the end of this IK interval, searched from the last answer;
            # in between, the joint target moves linearly towards it
            x_d = np.asarray(target(t + dt * ik_every), dtype=float)
            c0 = clock()
            q_new = ik.solve(x_d, q_goal)
            IKT[k] = clock() - c0
            q_new = np.clip(q_goal + np.clip(q_new - q_goal, -max_step, max_step), lo, hi)
            qd_des = (q_new - q_goal) / (dt * ik_every)
            q_goal = q_new
        q_des = q_goal - qd_des * dt * (ik_every - 1 - k % ik_every)
        q, qd = sim.q, sim.qd
        tau = controller(q, qd, q_des, qd_des)
        T[k], Xd[k] = t, target(t)
        EE[k], Q[k], QD[k], TAU[k] = sim.ee_position(), q, q_des, tau
        if BALL is not None:
            BALL[k] = sim.ball_position()
        sim.step(tau)
        if on_tick is not None:
            on_tick(k, sim, q_des)
    sim.check_state()
    log = TrackingLog(T, Xd, EE, Q, QD, TAU, IKT[::ik_every].copy(), BALL)
    return log


def track(*args, **kwargs):
    from threadpoolctl import threadpool_limits

    # every matrix here is tiny: BLAS threads only spin (measured 30x slower searches on
    # a loaded 2-core machine), so the loop runs single-threaded
    with threadpool_limits(limits=1):
        return _track(*args, **kwargs)


track.__doc__ = _track.__doc__
