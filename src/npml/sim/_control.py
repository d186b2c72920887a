"""Joint controllers and task-space inverse kinematics for the fixed-rate loop (report §3).

The report's tracking controller has three parts (§3.1): a model, a local optimisation that
turns a task-space target into a joint target (inverse kinematics, ``f^{-1}``), and a joint
controller on all joints.  Here:

* :class:`ComputedTorqueController` — ``tau = M(q)(qdd_d + Kp e + Kd e') + h(q, qd)`` from
  the arm model's inverse dynamics (MuJoCo's ``mj_inverse`` on a separate model of the arm,
  which does not know about a ball on a string);
* :class:`PDController` — ``tau = Kp e + Kd e'`` plus, by default, the model's gravity
  torques (the simpler option);
* :class:`DampedLeastSquaresIK` — the analytical task-space controller, the baseline: from
  the previous joint target, damped least-squares steps
  ``dq = J^T (J J^T + lambda^2 I)^{-1} (x_d - f(q))`` with the simulator model's Jacobian;
* :class:`LearnedIK` — any learned inverse model of :mod:`npml.robotics` (JKSE, the
  structured-output GP, FWGP) answering ``argmin_q E(x_d, q)`` from the previous joint
  target (eq. 12).

Every inverse-kinematics object has ``solve(x, q) -> q_new``.
"""

from __future__ import annotations

import numpy as np

from ..utils import check_array_arg, check_int_arg, check_scalar_arg
from ._simulation import KinematicModel

__all__ = [
    "ComputedTorqueController",
    "DampedLeastSquaresIK",
    "LearnedIK",
    "PDController",
]


def _solve_spd3(A: np.ndarray, lam2: float, b: np.ndarray) -> np.ndarray:
    """``(A + lam2 I)^-1 b`` for a symmetric 3 x 3 ``A`` and ``b`` of shape (3,) or (3, k)
    (Cramer's rule: no LAPACK call overhead on the loop's hot path; falls back to LAPACK
    when nearly singular)."""
    a, bb, c = A[0, 0] + lam2, A[0, 1], A[0, 2]
    d, e, f = A[1, 1] + lam2, A[1, 2], A[2, 2] + lam2
    c00, c01, c02 = d * f - e * e, c * e - bb * f, bb * e - c * d
    det = a * c00 + bb * c01 + c * c02
    scale = abs(a) * abs(d) * abs(f)
    if not det > 1e-12 * scale:
        return np.linalg.solve(A + lam2 * np.eye(3), b)
    c11, c12, c22 = a * f - c * c, bb * c - a * e, a * d - bb * bb
    x0, x1, x2 = b[0], b[1], b[2]
    return (
        np.array(
            [
                c00 * x0 + c01 * x1 + c02 * x2,
                c01 * x0 + c11 * x1 + c12 * x2,
                c02 * x0 + c12 * x1 + c22 * x2,
            ]
        )
        / det
    )


def _gains(value, name: str, n: int) -> np.ndarray:
    g = np.broadcast_to(check_array_arg(value, name, ndim=(0, 1)), (n,)).astype(float)
    if np.any(g < 0):
        raise ValueError(f"{name} must be non-negative; got {value!r}.")
    return g


class ComputedTorqueController:
    """Computed torque: the model's inverse dynamics of a PD-corrected acceleration.

    Parameters
    ----------
    model : KinematicModel
        The controller's model of the arm.
    kp, kd : float or array-like of shape (n_joints,), default=(2500, 100)
        Gains in acceleration units (1/s^2, 1/s); the defaults give a critically damped
        error with a 50 rad/s (8 Hz) bandwidth on every joint.
    """

    def __init__(self, model: KinematicModel, *, kp=2500.0, kd=100.0):
        self.model = model
        n = model.n_joints
        self.kp = _gains(kp, "kp", n)
        self.kd = _gains(kd, "kd", n)

    def __call__(self, q, qd, q_des, qd_des, qdd_des=None) -> np.ndarray:
        """Joint torques (n_joints,) for the current state and the joint target."""
        a = self.kp * (q_des - q) + self.kd * (qd_des - qd)
        if qdd_des is not None:
            a = a + qdd_des
        return self.model.inverse_dynamics(q, qd, a)


class PDController:
    """Joint PD control, with the model's gravity torques added by default.

    Parameters
    ----------
    model : KinematicModel or None
        For gravity compensation; ``None`` gives plain PD.
    kp, kd : float or array-like of shape (n_joints,)
        Gains (N m/rad, N m s/rad). Defaults: the WAM's (stiff shoulder, soft wrist).
    """

    WAM_KP = np.array([900.0, 900.0, 400.0, 300.0, 40.0, 40.0, 6.0])
    WAM_KD = np.array([40.0, 40.0, 15.0, 12.0, 1.2, 1.2, 0.15])

    def __init__(self, model: KinematicModel | None, *, kp=None, kd=None):
        self.model = model
        n = 7 if model is None else model.n_joints
        self.kp = _gains(self.WAM_KP if kp is None else kp, "kp", n)
        self.kd = _gains(self.WAM_KD if kd is None else kd, "kd", n)

    def __call__(self, q, qd, q_des, qd_des, qdd_des=None) -> np.ndarray:
        """Joint torques (n_joints,)."""
        tau = self.kp * (q_des - q) + self.kd * (qd_des - qd)
        if self.model is not None:
            tau = tau + self.model.gravity(q)
        return tau


class DampedLeastSquaresIK:
    """Local inversion of a forward model by damped least squares (Levenberg-Marquardt).

    The analytical task-space controller when ``model`` is the simulator's model of the arm
    (the baseline); with a learned forward model (:class:`npml.robotics.ForwardModelIK`)
    or a model of the ball on the string (:mod:`npml.sim` ``HangingBallModel``,
    ``ConicalPendulumModel``) it is the local inversion of FWGP's energy
    ``E(x, q) = ||x - f(q)||^2`` (report eq. 15) started from the current posture: each step
    minimises the linearised energy plus a damping term and a pull back to the posture the
    search started from,

    ``dq = argmin ||x - f(q) - J dq||^2 + lambda^2 ||dq||^2 + w^2 ||q + dq - q_0||^2``,

    over the ``active_joints`` only (the others stay where they are).  With ``home`` the
    step also moves a fraction ``home_gain`` of the way back to ``home`` inside the null
    space of ``J`` (the damped pseudo-inverse's projector), so that a periodic target does
    not let the redundant joints drift over many revolutions.

    Parameters
    ----------
    model : object with ``position_and_jacobian(q) -> (x (3,), J (3, n_joints))``
        :class:`KinematicModel`, a learned forward model or a ball model.
    damping : float, default=1e-3
        ``lambda`` (m): bounds the step where ``J`` is nearly singular (or, for a learned
        model, where it is poorly known).
    n_iter : int, default=2
        Steps per call (one target per control tick moves the target by well under a
        millimetre, so two steps from the previous answer converge).
    active_joints : array-like of int or None, default=None
        Indices of the joints the search may move (None: all).
    posture_weight : float, default=0.0
        ``w`` (m/rad): the pull towards the start posture ``q_0`` of the call.
    joint_limits : array-like of shape (n_joints, 2) or None, default=None
        Limits the answer is clipped to; None takes ``model.joint_limits`` where the
        model has them.
    home : array-like of shape (n_joints,) or None, default=None
        The posture the redundant joints are pulled to (None: no pull).
    home_gain : float, default=0.01
        Fraction of the way to ``home`` moved per step in the null space (0.01 at 100 Hz:
        a one-second time constant).
    """

    def __init__(
        self,
        model,
        *,
        damping: float = 1e-3,
        n_iter: int = 2,
        active_joints=None,
        posture_weight: float = 0.0,
        joint_limits=None,
        home=None,
        home_gain: float = 0.01,
    ):
        if not callable(getattr(model, "position_and_jacobian", None)):
            raise ValueError(
                f"model must have position_and_jacobian(q) -> (x, J); got {type(model).__name__}."
            )
        self.model = model
        self.damping = check_scalar_arg(damping, "damping", low=0.0)
        self.n_iter = check_int_arg(n_iter, "n_iter", low=1)
        self.posture_weight = check_scalar_arg(posture_weight, "posture_weight", low=0.0)
        limits = getattr(model, "joint_limits", None) if joint_limits is None else joint_limits
        if limits is not None:
            limits = check_array_arg(limits, "joint_limits", ndim=2)
            if limits.shape[1] != 2 or not np.all(limits[:, 0] < limits[:, 1]):
                raise ValueError(
                    f"joint_limits must have shape (n_joints, 2) with lower < upper; got "
                    f"shape {limits.shape}."
                )
        self.joint_limits = limits
        self.home = None if home is None else check_array_arg(home, "home", ndim=1)
        self.home_gain = check_scalar_arg(home_gain, "home_gain", low=0.0, high=1.0)
        if active_joints is None:
            self.active_joints = None
        else:
            idx = np.asarray(active_joints)
            if idx.ndim != 1 or idx.size == 0 or not np.issubdtype(idx.dtype, np.integer):
                raise ValueError(
                    f"active_joints must be a non-empty list of joint indices; got "
                    f"{active_joints!r}."
                )
            if limits is not None and (idx.min() < 0 or idx.max() >= limits.shape[0]):
                raise ValueError(
                    f"active_joints must index the {limits.shape[0]} joints; got {active_joints!r}."
                )
            self.active_joints = np.unique(idx)

    def solve(self, x, q) -> np.ndarray:
        """Joint target (n_joints,) reaching ``x`` (3,), starting from posture ``q``."""
        q = np.array(q, dtype=float)
        q0 = q.copy()
        lam2, w2 = self.damping**2, self.posture_weight**2
        act = self.active_joints
        lim = self.joint_limits
        for _ in range(self.n_iter):
            p, J = self.model.position_and_jacobian(q)
            if act is not None:
                J = J[:, act]
            r = x - p
            back = None
            if self.home is not None:
                back = self.home_gain * (self.home - q)
                back = back if act is None else back[act]
            if w2 == 0.0 and J.shape[0] == 3:
                # 3 x 3 system: dq = J^T (J J^T + lambda^2 I)^-1 r, and the pull home with
                # what the task would see removed, z - J^T (J J^T + lambda^2 I)^-1 J z
                if back is None:
                    dq = J.T @ _solve_spd3(J @ J.T, lam2, r)
                else:
                    sol = _solve_spd3(J @ J.T, lam2, np.stack([r, J @ back], axis=1))
                    dq = J.T @ (sol[:, 0] - sol[:, 1]) + back
                back = None
            elif w2 == 0.0:
                dq = J.T @ np.linalg.solve(J @ J.T + lam2 * np.eye(J.shape[0]), r)
            else:
                pull = (q - q0) if act is None else (q - q0)[act]
                A = J.T @ J + (lam2 + w2) * np.eye(J.shape[1])
                dq = np.linalg.solve(A, J.T @ r - w2 * pull)
            if back is not None:
                A = J @ J.T + lam2 * np.eye(J.shape[0])
                dq = dq + back - J.T @ np.linalg.solve(A, J @ back)
            if act is None:
                q = q + dq
            else:
                q[act] += dq
            if lim is not None:
                q = np.minimum(np.maximum(q, lim[:, 0]), lim[:, 1])
        return q


class LearnedIK:
    """A learned inverse model of :mod:`npml.robotics` as the loop's inverse kinematics.

    Parameters
    ----------
    model : fitted JointKernelSupportIK, StructuredOutputGPIK or ForwardModelIK
    max_iter : int or None, default=None
        Iterations of each warm-started search (None: the model's ``max_search_iter``).
    """

    def __init__(self, model, *, max_iter: int | None = None):
        self.model = model
        self.max_iter = None if max_iter is None else check_int_arg(max_iter, "max_iter", low=1)

    def solve(self, x, q) -> np.ndarray:
        """Joint target (n_joints,) for ``x`` (3,), searched from posture ``q``."""
        return self.model.solve(x, q, max_iter=self.max_iter)
