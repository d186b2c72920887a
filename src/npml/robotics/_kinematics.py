"""Forward kinematics of the 7-DoF Barrett WAM from its standard DH parameters.

DH parameters (alpha, a, d) per joint and joint limits are Barrett's published values for
the 7-DoF wrist configuration (lengths in metres, angles in radians).
"""

from __future__ import annotations

import numpy as np

from ..utils import check_array_arg, check_int_arg, check_scalar_arg

__all__ = ["BarrettWAM", "DHArm", "dh_transform"]


def _dh(theta: np.ndarray, alpha: float, a: float, d: float) -> np.ndarray:
    # unchecked kernel of dh_transform (link_transforms validates q once per call)
    ct, st = np.cos(theta), np.sin(theta)
    ca, sa = np.cos(alpha), np.sin(alpha)
    T = np.zeros((theta.shape[0], 4, 4))
    T[:, 0, 0], T[:, 0, 1], T[:, 0, 2], T[:, 0, 3] = ct, -st * ca, st * sa, a * ct
    T[:, 1, 0], T[:, 1, 1], T[:, 1, 2], T[:, 1, 3] = st, ct * ca, -ct * sa, a * st
    T[:, 2, 1], T[:, 2, 2], T[:, 2, 3] = sa, ca, d
    T[:, 3, 3] = 1.0
    return T


def dh_transform(theta: np.ndarray, alpha: float, a: float, d: float) -> np.ndarray:
    """Standard DH link transforms ``Rz(theta) Tz(d) Tx(a) Rx(alpha)``.

    Parameters
    ----------
    theta : ndarray of shape (n,)
    alpha, a, d : float

    Returns
    -------
    T : ndarray of shape (n, 4, 4)
    """
    theta = check_array_arg(theta, "theta", ndim=1)
    alpha = check_scalar_arg(alpha, "alpha")
    a = check_scalar_arg(a, "a")
    d = check_scalar_arg(d, "d")
    return _dh(theta, alpha, a, d)


class DHArm:
    """A serial arm of revolute joints given by standard DH parameters.

    Parameters
    ----------
    dh : array-like of shape (n_links, 3)
        ``(alpha, a, d)`` of each joint (metres, radians).
    joint_limits : array-like of shape (n_links, 2)
        Lower and upper limits (rad).
    active_joints : int or None, default=None
        The first ``active_joints`` joints move; the others stay at 0. ``None``: all.

    Attributes
    ----------
    dh : ndarray of shape (n_links, 3)
    all_joint_limits : ndarray of shape (n_links, 2)
    joint_limits : ndarray of shape (n_joints, 2)
        Limits of the active joints.
    n_joints : int
        Number of active joints (the length of every ``q`` row).
    """

    def __init__(self, dh, joint_limits, active_joints: int | None = None):
        self.dh = check_array_arg(dh, "dh", ndim=2)
        if self.dh.shape[1] != 3:
            raise ValueError(f"dh must have shape (n_links, 3); got {self.dh.shape}.")
        n_links = self.dh.shape[0]
        self.all_joint_limits = check_array_arg(joint_limits, "joint_limits", shape=(n_links, 2))
        if not np.all(self.all_joint_limits[:, 0] <= self.all_joint_limits[:, 1]):
            raise ValueError("joint_limits must have lower <= upper in every row.")
        active = (
            n_links
            if active_joints is None
            else check_int_arg(active_joints, "active_joints", low=1, high=n_links)
        )
        self.n_links = n_links
        self.n_joints = active
        self.joint_limits = self.all_joint_limits[:active].copy()

    def _full(self, q) -> np.ndarray:
        q = np.atleast_2d(check_array_arg(q, "q", ndim=(1, 2)))
        if q.shape[1] != self.n_joints:
            raise ValueError(
                f"q must have {self.n_joints} joint angles per row; got shape {q.shape}."
            )
        full = np.zeros((q.shape[0], self.n_links))
        full[:, : self.n_joints] = q
        return full

    def link_transforms(self, q) -> np.ndarray:
        """Base-to-link transforms of every joint frame.

        Parameters
        ----------
        q : array-like of shape (n, n_joints) or (n_joints,)

        Returns
        -------
        T : ndarray of shape (n, n_links, 4, 4)
            Frames of all joints (inactive joints at 0).
        """
        q = self._full(q)
        out = np.empty((q.shape[0], self.n_links, 4, 4))
        T = np.broadcast_to(np.eye(4), (q.shape[0], 4, 4))
        for j, (alpha, a, d) in enumerate(self.dh):
            T = T @ _dh(q[:, j], alpha, a, d)
            out[:, j] = T
        return out

    def forward_kinematics(self, q) -> np.ndarray:
        """End-effector (flange) position in metres.

        Parameters
        ----------
        q : array-like of shape (n, n_joints) or (n_joints,)

        Returns
        -------
        x : ndarray of shape (n, 3)
        """
        return self.link_transforms(q)[:, -1, :3, 3]

    def jacobian(self, q) -> np.ndarray:
        """Position Jacobian ``d x / d q`` of the end effector.

        With standard DH, joint j turns about the z axis of frame j - 1 (the base frame for
        the first joint), so column j is ``z_{j-1} x (x - p_{j-1})``.

        Parameters
        ----------
        q : array-like of shape (n, n_joints) or (n_joints,)

        Returns
        -------
        J : ndarray of shape (n, 3, n_joints)
        """
        T = self.link_transforms(q)
        n = T.shape[0]
        z = np.empty((n, self.n_joints, 3))
        p = np.empty((n, self.n_joints, 3))
        z[:, 0], p[:, 0] = (0.0, 0.0, 1.0), 0.0
        z[:, 1:] = T[:, : self.n_joints - 1, :3, 2]
        p[:, 1:] = T[:, : self.n_joints - 1, :3, 3]
        tip = T[:, -1, :3, 3]
        return np.swapaxes(np.cross(z, tip[:, None, :] - p), 1, 2)


class BarrettWAM(DHArm):
    """Kinematic model of the 7-DoF Barrett WAM arm (Barrett's DH parameters and limits).

    Parameters
    ----------
    active_joints : int, default=7
        The first ``active_joints`` joints move; the others stay at 0 (the report's tracking
        experiments move the shoulder and elbow joints 1-4 and keep the wrist still).

    Attributes
    ----------
    dh : ndarray of shape (7, 3)
        ``(alpha, a, d)`` of each joint.
    joint_limits : ndarray of shape (n_joints, 2)
        Lower and upper limits (rad) of the active joints.
    n_joints : int
        Number of active joints (the length of every ``q`` row).
    """

    DH = np.array(
        [
            [-np.pi / 2, 0.0, 0.0],
            [np.pi / 2, 0.0, 0.0],
            [-np.pi / 2, 0.045, 0.55],
            [np.pi / 2, -0.045, 0.0],
            [-np.pi / 2, 0.0, 0.30],
            [np.pi / 2, 0.0, 0.0],
            [-np.pi / 2, 0.0, 0.0609],
        ]
    )
    JOINT_LIMITS = np.array(
        [
            [-2.6, 2.6],
            [-1.985, 1.985],
            [-2.8, 2.8],
            [-0.9, np.pi],
            [-4.8, 1.3],
            [-1.5707, 1.5707],
            [-2.95, 2.95],
        ]
    )

    def __init__(self, active_joints: int = 7):
        super().__init__(self.DH, self.JOINT_LIMITS, active_joints)
