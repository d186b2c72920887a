"""Policies of the simulated WAM's tasks: the Jacobian-transpose laws the learners tune.

* :class:`ReachFeatures` — features of ``npml/WAMReach-v0`` observations, ``J(q)^T e``, for
  a :class:`~npml.rl.LinearGaussianPolicy` (the Jacobian-transpose P controller);
* :class:`TrackingPolicy` — the task-space impedance with feed-forward of
  ``npml/WAMTrack-v0`` and, on the ball's error, of ``npml/WAMBallCircle-v0``.

Both read the flange's Jacobian from the WAM's kinematic model at the observed joint angles.
Re-exported by :mod:`npml.rl.tasks`.
"""

from __future__ import annotations

from functools import lru_cache
from typing import ClassVar

import numpy as np

from ..utils import check_array_arg, check_option, check_scalar_arg
from ._policies import _GaussianPolicy

__all__ = ["ReachFeatures", "TrackingPolicy"]


@lru_cache(maxsize=1)
def _wam_kinematics():
    from ..sim import KinematicModel, wam_spec

    return KinematicModel(wam_spec().compile())


class ReachFeatures:
    """Features of ``npml/WAMReach-v0`` observations: ``[J(q)^T e * scale / tau_max, 1]``.

    ``e`` is the target minus the flange position (m), ``J(q)`` the flange's position
    Jacobian at the observed joint angles and ``tau_max`` the WAM's torque limits, so that a
    gain matrix ``c I`` on the first seven features is the Jacobian-transpose controller
    ``tau = c scale J^T e`` in the environment's normalised torque actions.

    Parameters
    ----------
    scale : float, default=100.0
        Stiffness (N/m) that a unit gain stands for.
    """

    n_features = 8

    def __init__(self, scale: float = 100.0):
        self.scale = float(scale)

    def __call__(self, S) -> np.ndarray:
        """Features of observations ``S`` of shape (n, 20) (or (20,)), shape (n, 8)."""
        S = np.atleast_2d(np.asarray(S, float))
        if S.shape[1] != 20:
            raise ValueError(f"S must hold 20-dimensional WAMReach observations; got {S.shape}.")
        km = _wam_kinematics()
        lim = km.model.actuator_ctrlrange[:, 1]
        E = S[:, 17:20] - S[:, 14:17]
        out = np.ones((S.shape[0], 8))
        for i in range(S.shape[0]):
            out[i, :7] = km._jacobian(S[i, :7]).T @ E[i]
        out[:, :7] *= self.scale / lim
        return out

    def __repr__(self) -> str:
        return f"ReachFeatures(scale={self.scale:g})"


class TrackingPolicy(_GaussianPolicy):
    """Gaussian policy of ``npml/WAMTrack-v0`` (and, with ``layout="ball"``, of
    ``npml/WAMBallCircle-v0``): a learned task-space Jacobian-transpose law.

    ``a = diag(1 / tau_max) (J(q)^T (scale K e + velocity_scale F v_ref) - damping qd)
    + std * noise``, where ``e`` is the reference minus the flange position (m; minus the
    ball's with ``layout="ball"``), ``v_ref``
    the reference's velocity (m/s; the feed-forward), ``qd`` the joint velocities, ``J(q)``
    the flange's position Jacobian at the observed joint angles and ``tau_max`` the WAM's
    torque limits.  The learned parameters are the diagonal task-space gains
    ``K = diag(k)`` and ``F = diag(f)``, ``theta = [k, f]`` (6 entries; ``[log k, f]`` with
    ``gains="log"``); ``k = c (1, 1, 1)``
    is the Jacobian-transpose PD controller of stiffness ``c scale`` N/m.  The joint damping
    is fixed, not learned.

    Why this class, measured on this task (800-step episodes of a gravity-compensated
    7-joint arm that nothing damps): a linear policy ``W phi(s)`` on the features
    ``J^T e``, ``J^T v_ref`` and a bias (as :class:`ReachFeatures` does for reaching), 7 x 15
    gains all at +-0.002 (one Adam step) returned -600 against -49 for zero torque (the
    bias column alone -174): constant torques and mixed joint terms drive the arm's
    4-dimensional null space.  Full 3 x 3 task-space gains without damping went to -500
    after one step of any learning rate tried (an off-diagonal or negative stiffness of
    10 N/m makes the undamped arm unstable); with damping 5 they learned, but one seed of
    three still diverged at learning rate 0.01.  Diagonal gains on a damped arm keep the
    law a passive impedance for every positive ``k``.

    Parameters
    ----------
    k : array-like of shape (3,) or None, default=None
        Stiffness gains along x, y, z (zeros if None; ones with ``gains="log"``, which
        needs them > 0).
    f : array-like of shape (3,) or None, default=None
        Feed-forward gains along x, y, z (zeros if None).
    std : float or array-like of shape (7,), default=0.02
        Exploration std in normalised torque units (2% of the torque limits).
    scale : float, default=1000.0
        Stiffness (N/m) a unit entry of ``k`` stands for.
    velocity_scale : float, default=100.0
        Gain (N s/m) a unit entry of ``f`` stands for.
    damping : float, default=5.0
        Fixed joint damping (N m s/rad), the ``kd`` of the hand-tuned oracle's range.
    layout : {"track", "ball"}, default="track"
        Which observation the policy reads.  ``"track"``: ``npml/WAMTrack-v0`` (23 entries;
        the tracked point is the flange, slots 14:17, the reference 17:20 and its velocity
        20:23).  ``"ball"``: ``npml/WAMBallCircle-v0`` (26 entries; the tracked point is the
        ball, slots 17:20, the target 20:23 and its velocity 23:26), so that ``e`` is the
        target minus the ball while ``J(q)`` stays the flange's Jacobian (the torques act on
        the arm; the ball follows through the string).
    gains : {"linear", "log"}, default="linear"
        How ``theta`` holds the stiffness.  ``"linear"``: ``theta = [k, f]``.  ``"log"``:
        ``theta = [log k, f]``, ``k = exp(theta[:3])``, so every step of the learner keeps
        the stiffness positive (the law a passive impedance); the score then carries the
        chain rule's factor ``k``.  ``theta[:3]`` is clipped to ``[-700, 700]`` before the
        exponential (``k`` stays positive and finite for any finite ``theta``; the
        gradient is zero beyond the clip).  The feed-forward gains stay linear.
    """

    n_actions = 7
    #: layout -> (tracked slice, target slice, target-velocity slice, n_states, env name)
    _LAYOUTS: ClassVar[dict] = {
        "track": (slice(14, 17), slice(17, 20), slice(20, 23), 23, "WAMTrack"),
        "ball": (slice(17, 20), slice(20, 23), slice(23, 26), 26, "WAMBallCircle"),
    }
    _GAINS = ("linear", "log")
    #: bound of ``|log k|`` with ``gains="log"``: exp stays positive and finite
    _LOG_CLIP = 700.0

    def __init__(
        self,
        k=None,
        f=None,
        *,
        std=0.02,
        scale: float = 1000.0,
        velocity_scale: float = 100.0,
        damping: float = 5.0,
        layout: str = "track",
        gains: str = "linear",
    ):
        self.layout = check_option(layout, "layout", self._LAYOUTS)
        self.gains = check_option(gains, "gains", self._GAINS)
        if k is None:
            k = np.ones(3) if self.gains == "log" else np.zeros(3)
        self.k = check_array_arg(k, "k", shape=(3,))
        self.f = np.zeros(3) if f is None else check_array_arg(f, "f", shape=(3,)).copy()
        self.scale = check_scalar_arg(scale, "scale", low=0.0, include_low=False)
        self.velocity_scale = check_scalar_arg(
            velocity_scale, "velocity_scale", low=0.0, include_low=False
        )
        self.damping = check_scalar_arg(damping, "damping", low=0.0)
        self.std = std

    def __repr__(self) -> str:
        return (
            f"TrackingPolicy(k={np.round(self.k, 4).tolist()}, f={np.round(self.f, 4).tolist()}, "
            f"std={np.round(self._std, 4).tolist()}, scale={self.scale:g}, "
            f"velocity_scale={self.velocity_scale:g}, damping={self.damping:g}, "
            f"layout={self.layout!r}"
            + (f", gains={self.gains!r})" if self.gains != "linear" else ")")
        )

    @property
    def k(self) -> np.ndarray:
        """The stiffness gains (with ``gains="log"`` positive, and computed from
        ``theta``: a copy, changed by setting ``k`` or ``theta``)."""
        if self.gains == "log":
            return np.exp(np.clip(self._log_k, -self._LOG_CLIP, self._LOG_CLIP))
        return self._k

    @k.setter
    def k(self, value) -> None:
        k = check_array_arg(value, "k", shape=(3,)).copy()
        if self.gains == "log":
            if np.any(k <= 0):
                raise ValueError(f"k must be > 0 with gains='log'; got {k.tolist()}.")
            self._log_k = np.log(k)
        else:
            self._k = k

    @property
    def n_states(self) -> int:
        """Length of the observations the layout reads (23 or 26)."""
        return self._LAYOUTS[self.layout][3]

    @property
    def theta(self) -> np.ndarray:
        return np.concatenate([self._log_k if self.gains == "log" else self._k, self.f])

    @theta.setter
    def theta(self, value) -> None:
        t = check_array_arg(value, "theta", shape=(6,))
        if self.gains == "log":
            self._log_k = t[:3].copy()
        else:
            self._k = t[:3].copy()
        self.f = t[3:].copy()

    def _check_S(self, S) -> np.ndarray:
        S = np.atleast_2d(check_array_arg(S, "S", ndim=(1, 2)))
        n, name = self._LAYOUTS[self.layout][3:]
        if S.shape[1] != n:
            what = "ball, target" if self.layout == "ball" else "reference"
            raise ValueError(
                f"S must hold {n}-dimensional {name} observations (q, qd, flange, {what}, "
                f"{what.split()[-1]} velocity); got shape {S.shape}."
            )
        return S

    def _terms(self, S):
        """Per (checked) state: ``diag(1/tau_max) J^T`` (n, 7, 3), the scaled error and
        feed-forward (n, 3) each, and ``1 / tau_max`` (7,)."""
        km = _wam_kinematics()
        inv = 1.0 / km.model.actuator_ctrlrange[:, 1]
        JT = np.empty((S.shape[0], 7, 3))
        for i in range(S.shape[0]):
            JT[i] = km._jacobian(S[i, :7]).T * inv[:, None]
        tracked, target, velocity = self._LAYOUTS[self.layout][:3]
        E = (S[:, target] - S[:, tracked]) * self.scale
        V = S[:, velocity] * self.velocity_scale
        return JT, E, V, inv

    def mean(self, S) -> np.ndarray:
        """Mean action of each state, shape (n, 7)."""
        S = self._check_S(S)
        JT, E, V, inv = self._terms(S)
        mu = np.einsum("njm,nm->nj", JT, E * self.k + V * self.f)
        return mu - self.damping * S[:, 7:14] * inv

    def mean_jacobian(self, S) -> np.ndarray:
        """``d mu(s) / d theta``, shape (n, 7, 6)."""
        JT, E, V, _ = self._terms(self._check_S(S))
        if self.gains == "log":
            # chain rule: d k / d log k = k inside the clip, 0 beyond it
            inside = np.abs(self._log_k) < self._LOG_CLIP
            E = E * np.where(inside, self.k, 0.0)
        return np.concatenate([JT * E[:, None, :], JT * V[:, None, :]], axis=2)
