"""A policy class that can follow the fast ball circle: the ball steered through its string.

:class:`~npml.rl.tasks.TrackingPolicy` with ``layout="ball"`` is a PD law on the ball's
error; on the report's fast circle (0.62 s per revolution) no gains of it follow the target
(its best, about -480, holds the ball near the circle's centre).  The fast circle's oracle,
:func:`~npml.rl.tasks.wam_ball_tracking_reference`, instead inverts the string pendulum: the
flange is sent to where the top of a taut string must be for the ball to have a wanted
acceleration.  :class:`BallSteeringPolicy` is that law as a Gaussian policy with learned
gains, read from observations alone:

* the ball's velocity, which the oracle reads from the simulator, is the difference of the
  last two ball positions, and the time (for the oracle's ramp-up) is the step count; both
  come from :func:`ball_history_observation`, gymnasium's own frame-stack and time-aware
  wrappers round the environment;
* the flange's Jacobian is the kinematic model's at the observed joint angles;
* the oracle's feed-forward through the task-space inertia ``(J M^-1 J^T)^-1`` (which needs
  the simulator's mass matrix) becomes a learned effective mass.

Measured with the oracle's other gains on seeds 0 and 1 of the fast circle (mean returns):
the observation-only law returns -39 and -43 with no inertia feed-forward, -23 and -22 with
an effective mass of 2 kg, -47 and -45 with 5 kg (the oracle: -17 to -25); without ball
damping -158 and -292; with neither, and no ramp-up, -589 and -590.
"""

from __future__ import annotations

import inspect
from functools import lru_cache

import numpy as np

from ..utils import check_array_arg, check_option, check_scalar_arg
from ._policies import _GaussianPolicy
from ._wam_policies import _wam_kinematics

__all__ = ["BallSteeringPolicy", "ball_history_observation"]

#: length of a ``npml/WAMBallCircle-v0`` observation
_BALL_OBS = 26


def ball_history_observation(env):
    """``env`` with the previous observation and the step count appended to each observation.

    ``gymnasium.wrappers.TimeAwareObservation(FlattenObservation(FrameStackObservation(env,
    2)))``: observations ``[previous (26), current (26), steps since reset (1)]``, 53 entries
    for ``npml/WAMBallCircle-v0``.  At reset the previous observation is the reset one (the
    frame stack pads with it), so a ball at rest reads a zero velocity.  What
    :class:`BallSteeringPolicy` reads.

    Parameters
    ----------
    env : gymnasium.Env
        A ``npml/WAMBallCircle-v0`` environment (``gymnasium.make`` of it).

    Returns
    -------
    gymnasium.Env
    """
    from gymnasium.wrappers import FlattenObservation, FrameStackObservation, TimeAwareObservation

    shape = getattr(getattr(env, "observation_space", None), "shape", None)
    if shape != (_BALL_OBS,):
        raise ValueError(
            "env must be a gymnasium environment with npml/WAMBallCircle-v0's "
            f"{_BALL_OBS}-dimensional observations; got observation shape {shape}."
        )
    return TimeAwareObservation(FlattenObservation(FrameStackObservation(env, 2)))


@lru_cache(maxsize=1)
def _ball_constants():
    """String length, drag per mass and gravity of the environment's ball, the circle's
    centre and the joints' rotor inertias: read from the defaults the environment builds its
    model with, not repeated here."""
    from ..envs._wam import WAMBallCircleEnv
    from ..sim import WAM_ARMATURE, wam_spec
    from ..sim._ball import GRAVITY

    ball = {k: p.default for k, p in inspect.signature(wam_spec).parameters.items()}
    beta = ball["ball_damping"] / ball["ball_mass"]
    centre = np.array(WAMBallCircleEnv.CENTRE)
    return ball["string_length"], beta, GRAVITY, centre, np.asarray(WAM_ARMATURE, float)


def _pivot(x, v, a, L, beta, g):
    """Pivot ``x + L u`` (``u`` along ``n = a + beta v + g e_z``) and ``d pivot / d a``.

    Arrays of shape (n, 3); the derivative has shape (n, 3, 3), ``L (I - u u^T) / |n|``, and
    is zero where no pull is wanted (``n = 0``: free fall keeps the string vertical)."""
    n = a + beta * v
    n[:, 2] += g
    # scaled before the norm (as npml.sim.string_pivot): huge gains still give a direction
    big = np.max(np.abs(n), axis=1)
    ok = big > 1e-9
    n = n / np.where(ok, big, 1.0)[:, None]
    norm = np.linalg.norm(n, axis=1)
    u = np.where(ok[:, None], n / np.where(ok, norm, 1.0)[:, None], [0.0, 0.0, 1.0])
    P = np.eye(3) - u[:, :, None] * u[:, None, :]
    inv = np.where(ok, 1.0 / np.where(ok, big * norm, 1.0), 0.0)
    return x + L * u, L * P * inv[:, None, None]


def _ramped_reference(r, dr, omega, t, ramp: float):
    """The circle's target grown from its centre over the first ``ramp`` seconds.

    ``r``, ``dr``: the target's offset from the centre and its velocity, shape (n, 3);
    ``omega``: the circle's angular rate and ``t``: the time, shape (n,).  The reference
    offset is ``w(t) r`` with the cosine blend ``w = (1 - cos(pi t / ramp)) / 2`` before
    ``ramp`` (1 after it, and always with ``ramp = 0``), so that a ball hanging at rest is
    not asked to jump onto the circle at once.  Returns the offset, its velocity and its
    acceleration (the circle's own acceleration is ``-omega^2 r``), each (n, 3): the
    reference of :func:`~npml.rl.tasks.wam_ball_tracking_reference` and of
    :class:`BallSteeringPolicy`."""
    w, dw, ddw = np.ones_like(t), np.zeros_like(t), np.zeros_like(t)
    if ramp > 0:
        on = t < ramp
        c, s = np.cos(np.pi * t[on] / ramp), np.sin(np.pi * t[on] / ramp)
        w[on], dw[on], ddw[on] = (
            0.5 - 0.5 * c,
            0.5 * np.pi / ramp * s,
            0.5 * (np.pi / ramp) ** 2 * c,
        )
    off = w[:, None] * r
    return (
        off,
        dw[:, None] * r + w[:, None] * dr,
        (ddw - w * omega**2)[:, None] * r + 2 * dw[:, None] * dr,
    )


def _steady_flange(q, omega):
    """Velocity and acceleration of the steady flange circle's point ``q`` (offset from the
    circle's axis, (n, 3)) turning about the vertical at ``omega`` ((n,)): each (n, 3)."""
    zero = np.zeros_like(omega)
    v = np.stack([-omega * q[:, 1], omega * q[:, 0], zero], 1)
    a = np.stack([-(omega**2) * q[:, 0], -(omega**2) * q[:, 1], zero], 1)
    return v, a


class BallSteeringPolicy(_GaussianPolicy):
    """Gaussian policy of ``npml/WAMBallCircle-v0`` that steers the ball through the string.

    The law of :func:`~npml.rl.tasks.wam_ball_tracking_reference` on the observations of
    :func:`ball_history_observation` (53 entries), with three learned gains
    ``[ball_kp, ball_kd, mass]`` (``theta``; with ``gains="log"`` their logarithms).  Per
    state:

    * the target's offset ``r`` from the circle's centre and its velocity ``v_t``, turned one
      step ahead at the circle's angular rate ``omega = (r x v_t)_z / |r|^2`` (the action is
      held for the step and the reward read at its end);
    * the reference ``x_ref = c + w r``, grown from the centre ``c`` over the first ``ramp``
      seconds by a cosine blend ``w(t)`` (``t``: the step count times ``dt``), with its
      velocity ``v_ref`` and acceleration ``a_ref``;
    * the ball's velocity ``v_b = (x_b - x_b') / dt`` from the last two positions, and its
      wanted acceleration ``a = a_ref + ball_kp (x_ref - x_b) + ball_kd (v_ref - v_b)``;
    * the pivot ``p = x_ref + L u``, ``u`` along ``a + (b / m_b) v_b + g e_z``
      (:func:`npml.sim.string_pivot`), and the steady flange circle's pivot ``p_0`` of
      ``a_ref`` with its velocity ``v_p`` and acceleration ``a_p`` (turning at ``omega``);
    * ``mu = diag(1 / tau_max) (J^T (kp (p - x_f) + kv (v_p - J qd) + mass a_p) - kd' qd)``,
      ``x_f`` the flange, ``J`` its position Jacobian at the observed joint angles and
      ``kd'`` the joint damping capped at each joint's rotor inertia over ``dt``.

    The action is ``mu + std * noise``.  ``mu`` is linear in ``mass`` and nonlinear in the
    ball gains (through the string's direction); :meth:`mean_jacobian` is exact.

    Parameters
    ----------
    ball_kp : float or None, default=None
        Ball-error stiffness of the wanted acceleration (1/s^2; the oracle's is 0: stiffer
        than the string's own pull, the loop through the arm pumps the swing); 0 if None
        (1 with ``gains="log"``).
    ball_kd : float or None, default=None
        Ball-error damping (1/s; the oracle's 2); 0 if None (1 with ``gains="log"``).
    mass : float or None, default=None
        Effective mass (kg) of the steady flange circle's acceleration feed-forward; 0 if
        None (1 with ``gains="log"``).
    gains : {"linear", "log"}, default="linear"
        How ``theta`` holds the gains.  ``"linear"``: ``theta = [ball_kp, ball_kd,
        mass]``.  ``"log"``: ``theta = [log ball_kp, log ball_kd, log mass]``, so that
        every step of the learner keeps the three gains positive, the ball pulled towards
        and damped along its reference (measured with linear gains from zero: a run whose
        first noisy steps made the ball damping negative ended at -748, the swing pumped,
        its gradient not leading back); the score carries the chain rule's factors.  The
        logarithms are clipped to ``[-700, 700]`` before the exponential (the gradient is
        zero beyond the clip).
    std : float or array-like of shape (7,), default=0.02
        Exploration std in normalised torque units.
    kp, kv, kd : float, default=2000.0, 40.0, 2.0
        Fixed flange stiffness (N/m), task-space damping (N s/m) and joint damping
        (N m s/rad): the oracle's.
    ramp : float, default=1.0
        Seconds over which the reference grows onto the circle (0: none).
    dt : float, default=0.01
        The environment's step (s): the ball velocity's difference quotient and the clock.
    """

    n_actions = 7
    n_states = 2 * _BALL_OBS + 1
    #: the step ahead the law aims at, in units of ``dt``
    _LEAD = 1.0
    _GAINS = ("linear", "log")
    #: bound of the log entries with ``gains="log"``: exp stays positive and finite
    _LOG_CLIP = 700.0

    def __init__(
        self,
        ball_kp: float | None = None,
        ball_kd: float | None = None,
        mass: float | None = None,
        *,
        gains: str = "linear",
        std=0.02,
        kp: float = 2000.0,
        kv: float = 40.0,
        kd: float = 2.0,
        ramp: float = 1.0,
        dt: float = 0.01,
    ):
        self.gains = check_option(gains, "gains", self._GAINS)
        log = self.gains == "log"
        default = 1.0 if log else 0.0
        values = []
        for name, v in (("ball_kp", ball_kp), ("ball_kd", ball_kd), ("mass", mass)):
            v = default if v is None else check_scalar_arg(v, name)
            if log and v <= 0:
                raise ValueError(f"{name} must be > 0 with gains='log'; got {v!r}.")
            values.append(v)
        self._theta = np.log(values) if log else np.array(values)
        self.kp = check_scalar_arg(kp, "kp", low=0.0)
        self.kv = check_scalar_arg(kv, "kv", low=0.0)
        self.kd = check_scalar_arg(kd, "kd", low=0.0)
        self.ramp = check_scalar_arg(ramp, "ramp", low=0.0)
        self.dt = check_scalar_arg(dt, "dt", low=0.0, include_low=False)
        self.std = std

    def __repr__(self) -> str:
        return (
            f"BallSteeringPolicy(ball_kp={self.ball_kp:.4g}, ball_kd={self.ball_kd:.4g}, "
            f"mass={self.mass:.4g}, std={np.round(self._std, 4).tolist()}, kp={self.kp:g}, "
            f"kv={self.kv:g}, kd={self.kd:g}, ramp={self.ramp:g}, dt={self.dt:g}"
            + (f", gains={self.gains!r})" if self.gains != "linear" else ")")
        )

    def _values(self) -> np.ndarray:
        """``[ball_kp, ball_kd, mass]`` from ``theta``."""
        if self.gains == "log":
            return np.exp(np.clip(self._theta, -self._LOG_CLIP, self._LOG_CLIP))
        return self._theta

    @property
    def ball_kp(self) -> float:
        return float(self._values()[0])

    @property
    def ball_kd(self) -> float:
        return float(self._values()[1])

    @property
    def mass(self) -> float:
        return float(self._values()[2])

    @property
    def theta(self) -> np.ndarray:
        return self._theta.copy()

    @theta.setter
    def theta(self, value) -> None:
        self._theta = check_array_arg(value, "theta", shape=(3,)).copy()

    def _check_S(self, S) -> np.ndarray:
        S = np.atleast_2d(check_array_arg(S, "S", ndim=(1, 2)))
        if S.shape[1] != self.n_states:
            raise ValueError(
                f"S must hold {self.n_states}-dimensional observations of "
                "ball_history_observation(npml/WAMBallCircle-v0) (previous observation, "
                f"current one, step count); got shape {S.shape}. Wrap the environment with "
                "npml.rl.tasks.ball_history_observation."
            )
        return S

    def _terms(self, S):
        """Per (checked) state: ``diag(1/tau_max) J^T`` (n, 7, 3), the task-space force
        without the mass term (n, 3), ``d p / d a`` (n, 3, 3), the ball-error terms ``x_ref -
        x_b`` and ``v_ref - v_b`` (n, 3) each, ``a_p`` (n, 3) and the damping torque in torque
        units (n, 7)."""
        L, beta, g, centre, armature = _ball_constants()
        km = _wam_kinematics()
        inv = 1.0 / km.model.actuator_ctrlrange[:, 1]
        prev, cur = S[:, :_BALL_OBS], S[:, _BALL_OBS : 2 * _BALL_OBS]
        q, qd, flange, ball = cur[:, :7], cur[:, 7:14], cur[:, 14:17], cur[:, 17:20]
        r0, v0 = cur[:, 20:23] - centre, cur[:, 23:26]
        rr = np.einsum("ij,ij->i", r0[:, :2], r0[:, :2])
        omega = np.where(
            rr > 0, (r0[:, 0] * v0[:, 1] - r0[:, 1] * v0[:, 0]) / np.where(rr > 0, rr, 1.0), 0.0
        )
        lead = self._LEAD * self.dt
        c, s = np.cos(omega * lead), np.sin(omega * lead)

        def turn(x):
            return np.stack([c * x[:, 0] - s * x[:, 1], s * x[:, 0] + c * x[:, 1], x[:, 2]], 1)

        off, v_ref, a_ref = _ramped_reference(
            turn(r0), turn(v0), omega, S[:, -1] * self.dt + lead, self.ramp
        )
        x_ref = centre + off
        v_ball = (ball - prev[:, 17:20]) / self.dt
        e, de = x_ref - ball, v_ref - v_ball
        g0 = self._values()
        a = a_ref + g0[0] * e + g0[1] * de
        p, D = _pivot(x_ref, v_ball, a, L, beta, g)
        v_p, a_p = _steady_flange(_pivot(x_ref, v_ref, a_ref, L, beta, g)[0] - centre, omega)
        JT = np.empty((S.shape[0], 7, 3))
        Jqd = np.empty((S.shape[0], 3))
        for i in range(S.shape[0]):
            J = km._jacobian(q[i])
            JT[i] = J.T * inv[:, None]
            Jqd[i] = J @ qd[i]
        F = self.kp * (p - flange) + self.kv * (v_p - Jqd)
        # joint damping held for a step is stable only below 2 I / dt: capped at I / dt
        damp = np.minimum(self.kd, armature / lead) * qd * inv
        return JT, F, D, e, de, a_p, damp

    def mean(self, S) -> np.ndarray:
        """Mean action of each state, shape (n, 7)."""
        JT, F, _, _, _, a_p, damp = self._terms(self._check_S(S))
        return np.einsum("njm,nm->nj", JT, F + self.mass * a_p) - damp

    def mean_jacobian(self, S) -> np.ndarray:
        """``d mu(s) / d theta``, shape (n, 7, 3)."""
        JT, _, D, e, de, a_p, _ = self._terms(self._check_S(S))
        dp = self.kp * np.stack([np.einsum("nij,nj->ni", D, e), np.einsum("nij,nj->ni", D, de)], 2)
        out = np.concatenate([np.einsum("njm,nmk->njk", JT, dp), JT @ a_p[:, :, None]], axis=2)
        if self.gains == "log":
            # chain rule: d g / d log g = g inside the clip, 0 beyond it
            out *= np.where(np.abs(self._theta) < self._LOG_CLIP, self._values(), 0.0)
        return out
