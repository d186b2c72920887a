"""Exact models of the ball on the string, the oracles of the learned forward model (Figure 3).

The report's Figure 3 moves a ball hanging on a 20 cm string along a horizontal circle with
an on-line forward GP from the arm's joints to the ball.  Before a learned model is blamed
for a poor result, the same local inversion is run with the *exact* forward model of the
task:

* :class:`HangingBallModel` — the quasi-static ball, straight below the flange: exact when
  the flange moves slowly (24 s per revolution: centripetal acceleration 0.07% of g);
* :class:`ConicalPendulumModel` — the steady state of a ball whirled on a string: when the
  flange circles a vertical axis at a constant angular speed, the ball runs on a circle
  with the string at a fixed angle from the vertical.  The flange position then fixes the
  ball position (on the branch of solutions where the ball is on the flange's side of the
  axis), so a forward model of the joint angles alone can be exact once the motion is
  steady.

Steady state, for a ball of mass ``m`` at radius ``s`` turning at ``omega`` with linear
drag ``b`` (``beta = b / m``): the string of length ``L`` drops ``h = L / sqrt(1 + s^2
kappa^2)``, ``kappa^2 = (omega^4 + beta^2 omega^2) / g^2``, and the flange sits
``s (1 - h omega^2 / g)`` from the axis on the ball's radius, ``h beta omega s / g`` ahead
of it along the motion.  :func:`conical_pendulum_orbit` gives these numbers and which
branch of solutions the orbit lies on; :func:`prescribed_pivot_orbit` checks in MuJoCo
whether the orbit is *stable* (a steady orbit on the middle branch is a saddle: no periodic
flange motion holds the ball there).  :func:`string_pivot` inverts the ball's dynamics for
any motion, not only a steady orbit: where the top of a taut string must be for the ball to
have a given acceleration (on the steady orbit, the flange circle above).
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import brentq

from ..utils import check_array_arg, check_scalar_arg
from ._simulation import KinematicModel, _vector

__all__ = [
    "ConicalPendulumModel",
    "HangingBallModel",
    "conical_pendulum_orbit",
    "prescribed_pivot_orbit",
    "string_pivot",
]

GRAVITY = 9.81


class HangingBallModel:
    """Quasi-static forward model of the ball: ``f(q) = flange(q) - (0, 0, L)``.

    Parameters
    ----------
    model : KinematicModel
        The arm's kinematics.
    string_length : float, default=0.20
        ``L`` (m), flange to ball centre.
    """

    def __init__(self, model: KinematicModel, string_length: float = 0.20):
        self.model = model
        self.string_length = check_scalar_arg(
            string_length, "string_length", low=0.0, include_low=False
        )
        self.joint_limits = model.joint_limits
        self.n_joints = model.n_joints
        self._drop = np.array([0.0, 0.0, self.string_length])

    def position_and_jacobian(self, q) -> tuple[np.ndarray, np.ndarray]:
        """Ball position (3,) and its Jacobian (3, n_joints) at posture ``q`` (n_joints,)."""
        return self._position_and_jacobian(_vector(q, "q", self.n_joints))

    def _position_and_jacobian(self, q) -> tuple[np.ndarray, np.ndarray]:
        # unchecked: the inverse kinematics' hot path
        p, J = self.model._position_and_jacobian(q)
        return p - self._drop, J


def _orbit_terms(s, omega, L, beta, g):
    """Drop h, radial and tangential flange offsets for ball radius ``s`` (arrays)."""
    kappa2 = (omega**4 + (beta * omega) ** 2) / g**2
    h = L / np.sqrt(1.0 + s * s * kappa2)
    radial = s * (1.0 - h * omega**2 / g)
    ahead = h * beta * abs(omega) * s / g
    return h, radial, ahead


def conical_pendulum_orbit(
    ball_radius: float,
    angular_speed: float,
    *,
    string_length: float = 0.20,
    drag: float = 0.02,
    ball_mass: float = 0.1,
    gravity: float = GRAVITY,
) -> dict:
    """The steady circular orbit of a ball whirled on a string, and its branch.

    Parameters
    ----------
    ball_radius : float
        Radius (m) of the ball's horizontal circle.
    angular_speed : float
        Revolution rate (rad/s).
    string_length, drag, ball_mass, gravity : float
        ``L`` (m), linear drag (N s/m), ball mass (kg), ``g`` (m/s^2).

    Returns
    -------
    orbit : dict
        ``flange_radius`` (m, signed: negative when the flange is on the far side of the
        axis from the ball), ``flange_radial`` and ``flange_ahead`` (m, the flange's
        offset from the axis along the ball's radius and along its motion),
        ``lead_angle`` (rad the flange runs ahead of the ball), ``drop`` (m the ball
        hangs below the flange), ``string_angle`` (rad from the vertical), ``branch``
        (``"inner"``, ``"middle"`` or ``"outer"``: the three solution branches of a
        pendulum driven above its natural frequency, the first two with the flange on the
        far side of the axis; ``"only"`` below it) and ``fold_radius`` (ball radius where
        the inner and middle branches meet; ``nan`` below the natural frequency).
    """
    s = check_scalar_arg(ball_radius, "ball_radius", low=0.0)
    omega = check_scalar_arg(angular_speed, "angular_speed", low=0.0)
    L = check_scalar_arg(string_length, "string_length", low=0.0, include_low=False)
    b = check_scalar_arg(drag, "drag", low=0.0)
    m = check_scalar_arg(ball_mass, "ball_mass", low=0.0, include_low=False)
    g = check_scalar_arg(gravity, "gravity", low=0.0, include_low=False)
    beta = b / m
    h, radial, ahead = _orbit_terms(s, omega, L, beta, g)
    drive = L * omega**2 / g  # (omega / omega_0)^2
    fold = float("nan")
    if drive > 1.0:
        # d(radial)/ds = 0 on the far-side branch (drag neglected): cos^3 phi = 1 / drive
        cos_phi = drive ** (-1.0 / 3.0)
        fold = float(np.tan(np.arccos(cos_phi)) * g / omega**2)
    if radial >= 0:
        branch = "outer" if drive > 1.0 else "only"
    else:
        branch = "inner" if s <= fold else "middle"
    return {
        "flange_radius": float(np.sign(radial) * np.hypot(radial, ahead)),
        "flange_radial": float(radial),
        "flange_ahead": float(ahead),
        "lead_angle": float(np.arctan2(ahead, abs(radial))),
        "drop": float(h),
        "string_angle": float(np.arccos(h / L)),
        "branch": branch,
        "fold_radius": fold,
    }


class ConicalPendulumModel:
    """Steady-state forward model of the ball when the flange circles a vertical axis.

    For the flange at ``p`` circling the vertical axis through ``centre`` at
    ``angular_speed`` (counter-clockwise seen from above for a positive speed), the ball's
    steady position on the branch where it is on the flange's side of the axis (the only
    branch below the pendulum's natural frequency, the outer one above it).  A model of the
    joint angles alone, exact on a steady orbit.

    Parameters
    ----------
    model : KinematicModel
    centre : array-like of shape (3,)
        A point on the axis (only x and y are used).
    angular_speed : float
        rad/s; may be changed between calls (a speed ramp).
    string_length, drag, ball_mass, gravity : float
        As in :func:`conical_pendulum_orbit`.
    """

    def __init__(
        self,
        model: KinematicModel,
        centre,
        angular_speed: float,
        *,
        string_length: float = 0.20,
        drag: float = 0.02,
        ball_mass: float = 0.1,
        gravity: float = GRAVITY,
    ):
        self.model = model
        self.centre = check_array_arg(centre, "centre", shape=(3,))
        self.angular_speed = check_scalar_arg(angular_speed, "angular_speed")
        self.string_length = check_scalar_arg(
            string_length, "string_length", low=0.0, include_low=False
        )
        self.beta = check_scalar_arg(drag, "drag", low=0.0) / check_scalar_arg(
            ball_mass, "ball_mass", low=0.0, include_low=False
        )
        self.gravity = check_scalar_arg(gravity, "gravity", low=0.0, include_low=False)
        self.joint_limits = model.joint_limits
        self.n_joints = model.n_joints

    def _solve(self, p: np.ndarray):
        """Ball position (3,) and its derivative (3, 3) in the flange position ``p``."""
        L, g, beta = self.string_length, self.gravity, self.beta
        w = float(self.angular_speed)
        aw = abs(w)
        sign = 1.0 if w >= 0 else -1.0
        d = p[:2] - self.centre[:2]
        rho = float(np.hypot(d[0], d[1]))
        kappa2 = (aw**4 + (beta * aw) ** 2) / g**2
        drive = L * aw**2 / g
        lo = float(np.sqrt(drive**2 - 1.0) / np.sqrt(kappa2)) if drive > 1.0 else 0.0

        def gap(s):
            _, radial, ahead = _orbit_terms(s, aw, L, beta, g)
            return np.hypot(radial, ahead) - rho

        s = lo if gap(lo) >= 0 else brentq(gap, lo, rho + L, xtol=1e-12)
        # the orbit's terms and their derivatives in s
        h = L / np.sqrt(1.0 + s * s * kappa2)
        dh = -h * s * kappa2 / (1.0 + s * s * kappa2)
        A = s * (1.0 - h * aw**2 / g)
        B = h * beta * aw * s / g
        dA = 1.0 - (aw**2 / g) * (h + s * dh)
        dB = (beta * aw / g) * (h + s * dh)
        r2 = A * A + B * B
        drho_ds = (A * dA + B * dB) / np.sqrt(r2) if r2 > 0 else 1.0
        ds = 1.0 / drho_ds if drho_ds > 1e-12 else 0.0
        lag = sign * np.arctan2(B, A)  # the ball trails the flange
        dlag = sign * (A * dB - B * dA) / r2 if r2 > 0 else 0.0
        u = d / rho if rho > 1e-12 else np.array([1.0, 0.0])
        v = np.array([-u[1], u[0]])
        cb, sb = np.cos(-lag), np.sin(-lag)
        e = np.array([cb * u[0] - sb * u[1], sb * u[0] + cb * u[1]])  # ball direction
        f = np.array([-e[1], e[0]])
        ball = np.array([self.centre[0] + s * e[0], self.centre[1] + s * e[1], p[2] - h])
        # d ball / d(rho, flange angle), then d(rho, angle) / d(p_x, p_y)
        d_rho = np.concatenate([ds * (e - s * dlag * f), [-dh * ds]])
        d_ang = np.concatenate([s * f, [0.0]])
        D = np.zeros((3, 3))
        D[:, :2] = np.outer(d_rho, u) + (np.outer(d_ang, v) / rho if rho > 1e-12 else 0.0)
        D[2, 2] = 1.0
        return ball, D

    def ball_position(self, p) -> np.ndarray:
        """Steady ball position (3,) for the flange at ``p`` (3,)."""
        return self._solve(_vector(p, "p", 3))[0]

    def position_and_jacobian(self, q) -> tuple[np.ndarray, np.ndarray]:
        """Steady ball position (3,) and its Jacobian (3, n_joints) at posture ``q``.

        The flange Jacobian chained with the exact derivative of the steady orbit (implicit
        differentiation of the flange radius in the ball radius).

        Parameters
        ----------
        q : array-like of shape (n_joints,)
        """
        return self._position_and_jacobian(_vector(q, "q", self.n_joints))

    def _position_and_jacobian(self, q) -> tuple[np.ndarray, np.ndarray]:
        # unchecked: the inverse kinematics' hot path
        p, J = self.model._position_and_jacobian(q)
        b, D = self._solve(p)
        return b, D @ J


def _string_pivot(b, v, a, L, beta, g):
    """Unchecked :func:`string_pivot` on arrays of shape (..., 3): the controllers' hot path."""
    # Newton on the ball: a = (T / m) u - g e_z - beta v, so u is along a + g e_z + beta v
    f = a + beta * v
    f[..., 2] += g
    # scaled before the norm: overflow-scale accelerations still give a direction
    big = np.max(np.abs(f), axis=-1, keepdims=True)
    f = f / np.where(big > 0, big, 1.0)
    norm = np.linalg.norm(f, axis=-1, keepdims=True)
    # free fall (no pull wanted): the string's direction is undefined; keep it vertical
    u = np.where(big * norm > 1e-9, f / np.where(norm > 0, norm, 1.0), [0.0, 0.0, 1.0])
    return b + L * u


def string_pivot(
    ball_position,
    ball_velocity,
    ball_acceleration,
    *,
    string_length: float = 0.20,
    drag: float = 0.02,
    ball_mass: float = 0.1,
    gravity: float = GRAVITY,
) -> np.ndarray:
    """Where the top of a taut string must be for the ball to move as given.

    The inverse of the ball's dynamics: a string can only pull along itself, so Newton's law
    ``m a = T u - m g e_z - b v`` (``u``: the unit vector from the ball to the pivot,
    ``T >= 0`` the tension, ``b`` the linear drag) puts ``u`` along ``a + g e_z + (b / m)
    v`` and the pivot at ``position + L u``.  On a steady horizontal circle (``a`` the
    centripetal acceleration) this is the flange circle of :func:`conical_pendulum_orbit`,
    at the ball's phase; with a ball-error feedback in ``a`` it is the flange command of a
    controller that steers the ball through the string (``npml.rl.tasks``'s fast-circle
    oracle).  Where ``a + g e_z + (b / m) v`` vanishes (free fall: no pull wanted) the string
    is taken vertical.

    Parameters
    ----------
    ball_position, ball_velocity, ball_acceleration : array-like of shape (3,) or (n, 3)
        The ball's motion (m, m/s, m/s^2), one row per instant.
    string_length, drag, ball_mass, gravity : float
        ``L`` (m), linear drag (N s/m), ball mass (kg), ``g`` (m/s^2), as in
        :func:`conical_pendulum_orbit`.

    Returns
    -------
    pivot : ndarray of the shape of ``ball_position``
        The string's top (m).
    """
    b = check_array_arg(ball_position, "ball_position", ndim=(1, 2))
    if b.shape[-1] != 3:
        raise ValueError(f"ball_position must have 3 columns (x, y, z); got shape {b.shape}.")
    v = check_array_arg(ball_velocity, "ball_velocity", shape=b.shape)
    a = check_array_arg(ball_acceleration, "ball_acceleration", shape=b.shape)
    L = check_scalar_arg(string_length, "string_length", low=0.0, include_low=False)
    beta = check_scalar_arg(drag, "drag", low=0.0) / check_scalar_arg(
        ball_mass, "ball_mass", low=0.0, include_low=False
    )
    g = check_scalar_arg(gravity, "gravity", low=0.0, include_low=False)
    return _string_pivot(b, v, a, L, beta, g)


def prescribed_pivot_orbit(
    ball_radius: float,
    period: float,
    duration: float = 30.0,
    *,
    perturbation: float = 1e-3,
    string_length: float = 0.20,
    ball_mass: float = 0.1,
    ball_radius_geom: float = 0.025,
    drag: float = 0.02,
    timestep: float = 0.002,
    sample_every: float = 0.1,
) -> dict:
    """Is the steady orbit stable?  Move the pivot exactly on it and watch the ball.

    The string's top is a kinematically driven (mocap) pivot moved along the steady flange
    circle of :func:`conical_pendulum_orbit`; the ball starts on its steady orbit, displaced
    outwards by ``perturbation``.  A stable orbit keeps the ball there; on an unstable one
    the ball leaves for another orbit.

    Parameters
    ----------
    ball_radius : float
        The ball's circle (m).
    period : float
        Seconds per revolution.
    duration : float, default=30.0
        Simulated seconds.
    perturbation : float, default=1e-3
        Initial outward displacement of the ball (m).
    string_length, ball_mass, ball_radius_geom, drag, timestep : float
        The string and ball of :func:`npml.sim.wam_spec` (``ball="tendon"``).
    sample_every : float, default=0.1
        Sampling interval (s) of the returned series.

    Returns
    -------
    result : dict
        ``orbit`` (the steady orbit), ``t`` (s), ``radius`` (m, the ball's distance from
        the axis), ``error`` (m, distance from where the steady orbit has the ball).
    """
    import mujoco

    from ._models import _add_ball

    R = check_scalar_arg(ball_radius, "ball_radius", low=0.0, include_low=False)
    period = check_scalar_arg(period, "period", low=0.0, include_low=False)
    duration = check_scalar_arg(duration, "duration", low=0.0, include_low=False)
    perturbation = check_scalar_arg(perturbation, "perturbation")
    ball_radius_geom = check_scalar_arg(
        ball_radius_geom, "ball_radius_geom", low=0.0, include_low=False
    )
    timestep = check_scalar_arg(timestep, "timestep", low=0.0, include_low=False)
    sample_every = check_scalar_arg(sample_every, "sample_every", low=0.0, include_low=False)
    omega = 2 * np.pi / period
    orbit = conical_pendulum_orbit(
        R, omega, string_length=string_length, drag=drag, ball_mass=ball_mass
    )
    spec = mujoco.MjSpec()
    spec.option.timestep = timestep
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    pivot = spec.worldbody.add_body(name="link0", mocap=True)
    pivot.add_site(name="ee")
    _add_ball(spec, "tendon", string_length, ball_mass, ball_radius_geom, 1, drag)
    m = spec.compile()
    d = mujoco.MjData(m)
    radial, ahead, h = orbit["flange_radial"], orbit["flange_ahead"], orbit["drop"]
    d.qpos[:3] = [R + perturbation, 0.0, -h]
    d.qpos[3:7] = [1.0, 0.0, 0.0, 0.0]
    d.qvel[:3] = [0.0, R * omega, 0.0]
    every = max(1, round(sample_every / timestep))
    n = round(duration / timestep)
    T, rad, err = [], [], []
    for k in range(n):
        t = d.time + timestep
        c, sn = np.cos(omega * t), np.sin(omega * t)
        d.mocap_pos[0] = [radial * c - ahead * sn, radial * sn + ahead * c, 0.0]
        mujoco.mj_step(m, d)
        if (k + 1) % every == 0:
            th = omega * d.time
            ball = d.qpos[:3]
            T.append(d.time)
            rad.append(float(np.hypot(ball[0], ball[1])))
            err.append(float(np.linalg.norm(ball - [R * np.cos(th), R * np.sin(th), -h])))
    return {"orbit": orbit, "t": np.array(T), "radius": np.array(rad), "error": np.array(err)}
