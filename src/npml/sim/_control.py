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
    """The analytical task-space controller: damped least squares with the model's Jacobian.

    Parameters
    ----------
    model : KinematicModel
    damping : float, default=1e-3
        ``lambda`` (m).
    n_iter : int, default=2
        Steps per call (one target per control tick moves the target by well under a
        millimetre, so two steps from the previous answer converge).
    """

    def __init__(self, model: KinematicModel, *, damping: float = 1e-3, n_iter: int = 2):
        self.model = model
        self.damping = check_scalar_arg(damping, "damping", low=0.0)
        self.n_iter = check_int_arg(n_iter, "n_iter", low=1)
        self._lo, self._hi = model.joint_limits[:, 0], model.joint_limits[:, 1]

    def solve(self, x, q) -> np.ndarray:
        """Joint target (n_joints,) reaching ``x`` (3,), starting from posture ``q``."""
        q = np.array(q, dtype=float)
        lam2 = self.damping**2 * np.eye(3)
        for _ in range(self.n_iter):
            p, J = self.model.position_and_jacobian(q)
            dq = J.T @ np.linalg.solve(J @ J.T + lam2, x - p)
            q = np.clip(q + dq, self._lo, self._hi)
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
