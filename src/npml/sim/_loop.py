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

import math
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
    ramp_in : float, default=0.0
        Seconds over which the curve grows from its centre to full size (a smooth cosine
        blend), so that a run started at rest near the centre is not asked to jump onto
        the curve.
    start_period : float or None, default=None
        With ``speed_ramp``: the period at the start; the revolution rate ``1 / period``
        blends smoothly (cosine) from ``1 / start_period`` to ``1 / period`` between the
        two times of ``speed_ramp``.
    speed_ramp : (float, float) or None, default=None
        Start and end (s) of the speed ramp.

    Notes
    -----
    Without ramps, sampled at ``t = k * period / n`` the curves equal ``figure_eight(n)``,
    ``circle(n)`` and ``trefoil_knot(n)`` of :mod:`npml.robotics` with the same arguments.
    The phase (rad) is the integral of ``2 pi / period(t)``, in closed form.
    """

    def __init__(
        self,
        shape: str = "figure_eight",
        *,
        period: float = 4.0,
        centre=_DEFAULT_CENTRE,
        size: float | None = None,
        plane: str | None = None,
        ramp_in: float = 0.0,
        start_period: float | None = None,
        speed_ramp: tuple[float, float] | None = None,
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
        self.ramp_in = check_scalar_arg(ramp_in, "ramp_in", low=0.0)
        if (start_period is None) != (speed_ramp is None):
            raise ValueError("start_period and speed_ramp must be given together (or neither).")
        self.start_period = (
            None
            if start_period is None
            else check_scalar_arg(start_period, "start_period", low=0.0, include_low=False)
        )
        if speed_ramp is not None:
            ramp = check_array_arg(speed_ramp, "speed_ramp", shape=(2,))
            if not (0.0 <= ramp[0] < ramp[1]):
                raise ValueError(
                    f"speed_ramp must be (start, end) with 0 <= start < end; got {speed_ramp!r}."
                )
            speed_ramp = (float(ramp[0]), float(ramp[1]))
        self.speed_ramp = speed_ramp

    def _unit_curve(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The curve at unit size around the origin and its derivative in the phase."""
        e1, e2 = self._e1, self._e2
        if self.shape == "figure_eight":
            g = 0.5 * np.sin(s)[:, None] * e1 + 0.25 * np.sin(2 * s)[:, None] * e2
            dg = 0.5 * np.cos(s)[:, None] * e1 + 0.5 * np.cos(2 * s)[:, None] * e2
        elif self.shape == "circle":
            g = np.cos(s)[:, None] * e1 + np.sin(s)[:, None] * e2
            dg = -np.sin(s)[:, None] * e1 + np.cos(s)[:, None] * e2
        else:
            g = np.stack(
                [np.sin(s) + 2 * np.sin(2 * s), np.cos(s) - 2 * np.cos(2 * s), -np.sin(3 * s)],
                axis=1,
            )
            dg = np.stack(
                [np.cos(s) + 4 * np.cos(2 * s), -np.sin(s) + 4 * np.sin(2 * s), -3 * np.cos(3 * s)],
                axis=1,
            )
        return g, dg

    def _rate(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Revolutions per second at ``t`` and revolutions completed since ``t = 0``."""
        f1 = 1.0 / self.period
        if self.speed_ramp is None:
            return np.full_like(t, f1), f1 * t
        f0 = 1.0 / self.start_period
        a, b = self.speed_ramp
        T = b - a
        tau = np.clip(t - a, 0.0, T)
        w = 0.5 - 0.5 * np.cos(np.pi * tau / T)
        # integral of the cosine blend over [a, a + tau], then the final rate beyond b
        integral = tau / 2 - T / (2 * np.pi) * np.sin(np.pi * tau / T)
        revs = f0 * t + (f1 - f0) * (integral + np.maximum(t - b, 0.0))
        return f0 + (f1 - f0) * w, revs

    def _scale(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Size and its time derivative at ``t`` (the ramp-in)."""
        if self.ramp_in <= 0:
            return np.full_like(t, self.size), np.zeros_like(t)
        T = self.ramp_in
        tau = np.clip(t, 0.0, T)
        inside = (t > 0) & (t < T)
        w = 0.5 - 0.5 * np.cos(np.pi * tau / T)
        dw = np.where(inside, 0.5 * np.pi / T * np.sin(np.pi * tau / T), 0.0)
        return self.size * w, self.size * dw

    def phase(self, t) -> np.ndarray:
        """Phase (rad) along the curve at ``t``, shape of ``t``."""
        t = np.asarray(t, dtype=float)
        return 2 * np.pi * self._rate(t)[1]

    def angular_speed(self, t) -> np.ndarray:
        """Phase rate ``d phase / dt`` (rad/s) at ``t``, shape of ``t``."""
        t = np.asarray(t, dtype=float)
        return 2 * np.pi * self._rate(t)[0]

    def _position_scalar(self, t: float) -> np.ndarray:
        """``position`` at one time without array overhead (the loop's hot path)."""
        f1 = 1.0 / self.period
        if self.speed_ramp is None:
            revs = f1 * t
        else:
            f0 = 1.0 / self.start_period
            a, b = self.speed_ramp
            T = b - a
            tau = min(max(t - a, 0.0), T)
            integral = tau / 2 - T / (2 * math.pi) * math.sin(math.pi * tau / T)
            revs = f0 * t + (f1 - f0) * (integral + max(t - b, 0.0))
        size = self.size
        if self.ramp_in > 0:
            tau = min(max(t, 0.0), self.ramp_in)
            size *= 0.5 - 0.5 * math.cos(math.pi * tau / self.ramp_in)
        s = 2 * math.pi * revs
        e1, e2 = self._e1, self._e2
        if self.shape == "figure_eight":
            return self.centre + size * (0.5 * math.sin(s) * e1 + 0.25 * math.sin(2 * s) * e2)
        if self.shape == "circle":
            return self.centre + size * (math.cos(s) * e1 + math.sin(s) * e2)
        knot = np.array(
            [math.sin(s) + 2 * math.sin(2 * s), math.cos(s) - 2 * math.cos(2 * s), -math.sin(3 * s)]
        )
        return self.centre + size * knot

    def _evaluate(self, t) -> tuple[np.ndarray, np.ndarray, bool]:
        t = np.asarray(t, dtype=float)
        tt = np.atleast_1d(t)
        rate, revs = self._rate(tt)
        g, dg = self._unit_curve(2 * np.pi * revs)
        a, da = self._scale(tt)
        x = self.centre + a[:, None] * g
        v = da[:, None] * g + (a * 2 * np.pi * rate)[:, None] * dg
        return x, v, t.ndim == 0

    def position(self, t) -> np.ndarray:
        """``x_d(t)``, shape (n, 3) for an array of times, (3,) for one time."""
        if isinstance(t, float | int) and not isinstance(t, bool):
            return self._position_scalar(float(t))
        x, _, one = self._evaluate(t)
        return x[0] if one else x

    def velocity(self, t) -> np.ndarray:
        """``dx_d/dt``, shape as :meth:`position`."""
        _, v, one = self._evaluate(t)
        return v[0] if one else v


@dataclass
class TrackingLog:
    """What :func:`track` recorded, one row per recorded control tick (arrays).

    ``t`` (s), ``x_des`` (the target at ``t``), ``ee`` (flange), ``q`` (measured joint
    angles), ``q_des`` (joint target), ``tau`` (commanded torques) and ``ball`` (where the
    model has one) are sampled every ``record_every`` ticks; ``ik_time`` holds the wall time
    (s) of every inverse-kinematics call and ``max_target_step`` the largest change of the
    joint target between two control ticks (rad), over the whole run.
    """

    t: np.ndarray
    x_des: np.ndarray
    ee: np.ndarray
    q: np.ndarray
    q_des: np.ndarray
    tau: np.ndarray
    ik_time: np.ndarray
    ball: np.ndarray | None = None
    max_target_step: float = float("nan")
    extra: dict = field(default_factory=dict)

    def errors_mm(self, point: str = "ee", start: float = 0.0) -> np.ndarray:
        """Task-space error (mm) of the flange or the ball from ``start`` seconds on."""
        point = check_option(point, "point", ("ee", "ball"))
        if point == "ball" and self.ball is None:
            raise ValueError("this run has no ball: use point='ee'.")
        P = self.ee if point == "ee" else self.ball
        sel = self.t >= start
        return 1000.0 * np.linalg.norm(P[sel] - self.x_des[sel], axis=1)

    def summary(self, point: str = "ee", start: float = 0.0) -> dict:
        """RMS and max error (mm), joint jerk, largest joint-target step, IK time per call."""
        err = self.errors_mm(point, start)
        dt = float(self.t[1] - self.t[0]) if len(self.t) > 1 else 1.0
        sel = self.t >= start
        step = self.max_target_step
        if not np.isfinite(step):
            step = float(np.abs(np.diff(self.q_des[sel], axis=0)).max())
        return {
            "rms_mm": float(np.sqrt(np.mean(err**2))),
            "max_mm": float(err.max()),
            "jerk_rms": joint_jerk(self.q[sel], dt),
            "max_joint_step_rad": float(step),
            "ik_ms_median": float(1000 * np.median(self.ik_time)),
            "ik_ms_p99": float(1000 * np.quantile(self.ik_time, 0.99)),
        }


def joint_jerk(Q: np.ndarray, dt: float) -> float:
    """RMS over time of the joint-space jerk norm (rad/s^3) by third finite differences.

    Parameters
    ----------
    Q : ndarray of shape (n_samples, n_joints)
        Joint angles sampled every ``dt`` seconds.
    dt : float

    Returns
    -------
    jerk : float
    """
    if Q.shape[0] < 4:
        return 0.0
    d3 = np.diff(Q, n=3, axis=0) / dt**3
    return float(np.sqrt(np.mean(np.sum(d3**2, axis=1))))


def _evaluate_all(target: Callable, T: np.ndarray) -> np.ndarray:
    """``target`` at every time of ``T``: one vectorised call where the callable allows."""
    try:
        X = np.asarray(target(T), dtype=float)
        if X.shape == (T.size, 3):
            return X
    except (TypeError, ValueError):
        pass
    return np.array([np.asarray(target(float(t)), dtype=float) for t in T]).reshape(-1, 3)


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
    record_every: int = 1,
) -> TrackingLog:
    """Run the control loop at the simulation's rate (one physics step per tick).

    Every ``ik_every`` ticks the inverse kinematics is asked for the joint posture that
    reaches the target of the *end* of the coming interval, searched from the previous
    answer; in between, the joint target moves linearly towards it (its velocity is the
    joint controller's velocity target), so the controller runs at the full rate while the
    inverse model runs at ``1 / (ik_every * dt)`` Hz.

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
        inverse model maps joints to the ball).  The log evaluates it once, vectorised,
        at the recorded times when it accepts an array of times.
    duration : float
        Simulated seconds.
    q_start : array-like of shape (n_joints,) or None
        First joint target (default: the arm's current posture).
    ik_every : int, default=1
        Solve the inverse kinematics every ``ik_every`` ticks; 1 is the full control rate.
    on_tick : callable ``(tick, sim, q_des) -> None`` or None
        Called after every physics step (on-line learning sees the new state here).
    max_joint_speed : float, default=3.0
        Joint targets move at most this fast (rad/s), a safety limit of the controller.
    record_every : int, default=1
        Record every this many ticks (long runs: 5 records at 100 Hz).

    Returns
    -------
    log : TrackingLog
    """
    duration = check_scalar_arg(duration, "duration", low=0.0, include_low=False)
    ik_every = check_int_arg(ik_every, "ik_every", low=1)
    record_every = check_int_arg(record_every, "record_every", low=1)
    max_joint_speed = check_scalar_arg(
        max_joint_speed, "max_joint_speed", low=0.0, include_low=False
    )
    n = sim.n_joints
    dt = sim.dt
    n_ticks = round(duration / dt)
    q_goal = sim.q if q_start is None else check_array_arg(q_start, "q_start", shape=(n,))
    q_goal = np.array(q_goal, dtype=float)
    lo, hi = sim.joint_limits[:, 0], sim.joint_limits[:, 1]
    max_step = max_joint_speed * dt * ik_every
    n_rec = (n_ticks + record_every - 1) // record_every
    T = np.empty(n_rec)
    EE = np.empty((n_rec, 3))
    Q = np.empty((n_rec, n))
    QD = np.empty((n_rec, n))
    TAU = np.empty((n_rec, n))
    IKT = np.zeros((n_ticks + ik_every - 1) // ik_every)
    BALL = np.empty((n_rec, 3)) if sim.has_ball else None
    qd_des = np.zeros(n)
    clock = time.perf_counter
    t0 = sim.time
    interval = dt * ik_every
    largest = 0.0
    data = sim.data
    qpos, qvel = data.qpos, data.qvel
    site_xpos = data.site_xpos
    ee_site, ball_site = sim._site, sim._ball_site
    for k in range(n_ticks):
        phase = k % ik_every
        if phase == 0:
            # the target for the end of this interval, searched from the last answer
            t = sim.time - t0
            x_d = np.asarray(target(t + interval), dtype=float)
            c0 = clock()
            q_new = ik.solve(x_d, q_goal)
            IKT[k // ik_every] = clock() - c0
            step = np.minimum(np.maximum(q_new - q_goal, -max_step), max_step)
            q_new = np.minimum(np.maximum(q_goal + step, lo), hi)
            qd_des = (q_new - q_goal) / interval
            largest = max(largest, float(np.abs(qd_des).max()) * dt)
            q_goal = q_new
        q_des = q_goal - qd_des * (dt * (ik_every - 1 - phase))
        q, qd = qpos[:n].copy(), qvel[:n].copy()
        tau = controller(q, qd, q_des, qd_des)
        if k % record_every == 0:
            r = k // record_every
            T[r] = sim.time - t0
            EE[r], Q[r], QD[r], TAU[r] = site_xpos[ee_site], q, q_des, tau
            if BALL is not None:
                BALL[r] = site_xpos[ball_site]
        sim.step(tau)
        if on_tick is not None:
            on_tick(k, sim, q_des)
    sim.check_state()
    return TrackingLog(
        T, _evaluate_all(target, T), EE, Q, QD, TAU, IKT, BALL, max_target_step=largest
    )


def track(*args, **kwargs) -> TrackingLog:
    from threadpoolctl import threadpool_limits

    # every matrix here is tiny: BLAS threads only spin (measured 30x slower searches on
    # a loaded 2-core machine), so the loop runs single-threaded
    with threadpool_limits(limits=1):
        return _track(*args, **kwargs)


track.__doc__ = _track.__doc__
