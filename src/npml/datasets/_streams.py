"""Long, time-correlated streams of the kind an on-line learner meets on a robot.

The on-line GP of the report learns from trajectories: inputs densely sampled in time,
drifting (a random walk explores new ground), periodic (a tracking task repeats), or both.
These generators give such streams with a known noise-free target, for tests, benchmarks
and the report reproduction alike.
"""

from __future__ import annotations

import numpy as np
from sklearn.utils import Bunch, check_random_state

__all__ = ["STREAM_KINDS", "make_stream"]

#: Stream kinds and the RBF length scale that suits each.
STREAM_KINDS = {"random_walk": 1.0, "time_series": 5.0, "circle": 1.0, "wam": 0.5}


def _smooth_target(X: np.ndarray) -> np.ndarray:
    d = X.shape[1]
    if d == 1:
        return np.sin(X[:, 0]) + 0.5 * np.cos(2.0 * X[:, 0])
    out = np.sin(X[:, 0]) * np.cos(X[:, 1])
    if d > 2:
        out = out + 0.5 * np.sin(X[:, 2:] + np.arange(d - 2)).sum(1) / np.sqrt(d - 2)
    return out


def make_stream(
    kind: str,
    n_samples: int,
    *,
    n_features: int = 2,
    noise: float = 0.05,
    random_state=None,
) -> Bunch:
    """A time-ordered regression stream with correlated inputs.

    Parameters
    ----------
    kind : {"random_walk", "time_series", "circle", "wam"}
        ``"random_walk"``: ``x_t = x_{t-1} + 0.01 N(0, I)`` in ``n_features`` dimensions and a
        smooth target of all coordinates (drift: the walk keeps reaching new ground).
        ``"time_series"``: one input, time, 200 samples per unit (the target has periods 50
        and 23).  ``"circle"``: a periodic 3-D trajectory, 2000 samples per lap.  ``"wam"``:
        the first four joints of a Barrett WAM swing with incommensurate periods of 4 to 9 s
        sampled at 500 Hz around a slowly drifting posture; the target is the end effector's
        x coordinate in metres (forward kinematics, as in the report's Figure 3).
    n_samples : int
    n_features : int, default=2
        Dimension of the random walk (other kinds have 1, 3 and 4 inputs).
    noise : float, default=0.05
        Standard deviation of the Gaussian noise on the target.
    random_state : int, RandomState instance or None, default=None

    Returns
    -------
    stream : Bunch
        ``data`` (n_samples, d) inputs in time order, ``target`` (n_samples,) noisy targets,
        ``truth`` (n_samples,) noise-free targets, ``length_scale`` a suitable RBF length
        scale.

    Examples
    --------
    >>> s = make_stream("random_walk", 1000, n_features=3, random_state=0)
    >>> s.data.shape, s.target.shape
    ((1000, 3), (1000,))
    """
    if kind not in STREAM_KINDS:
        raise ValueError(f"kind must be one of {sorted(STREAM_KINDS)}; got {kind!r}.")
    if int(n_samples) < 1:
        raise ValueError(f"n_samples must be a positive integer; got {n_samples!r}.")
    if kind == "random_walk" and int(n_features) < 1:
        raise ValueError(f"n_features must be a positive integer; got {n_features!r}.")
    if not (np.isfinite(noise) and noise >= 0):
        raise ValueError(f"noise must be a finite non-negative number; got {noise!r}.")
    n = int(n_samples)
    rng = check_random_state(random_state)
    t = np.arange(n, dtype=float)
    if kind == "random_walk":
        X = np.cumsum(0.01 * rng.standard_normal((n, int(n_features))), axis=0)
        truth = _smooth_target(X)
    elif kind == "time_series":
        X = (t / 200.0)[:, None]
        truth = np.sin(2 * np.pi * X[:, 0] / 50.0) + 0.5 * np.sin(2 * np.pi * X[:, 0] / 23.0)
    elif kind == "circle":
        w = 2 * np.pi * t / 2000.0
        X = np.stack([2 * np.cos(w), 2 * np.sin(w), np.sin(2 * w)], axis=1)
        truth = _smooth_target(X)
    else:
        from ..robotics import BarrettWAM

        wam = BarrettWAM()
        lo, hi = wam.JOINT_LIMITS[:4, 0], wam.JOINT_LIMITS[:4, 1]
        mid, half = (lo + hi) / 2, (hi - lo) / 2
        secs = t / 500.0
        periods = np.array([9.0, 7.3, 5.1, 4.2])
        phase = rng.uniform(0, 2 * np.pi, 4)
        drift = 0.15 * half * np.sin(2 * np.pi * secs[:, None] / 300.0 + phase)
        q = np.zeros((n, 7))
        q[:, :4] = mid + drift + 0.3 * half * np.sin(2 * np.pi * secs[:, None] / periods + phase)
        X = q[:, :4]
        truth = wam.forward_kinematics(q)[:, 0]
    y = truth + noise * rng.standard_normal(n)
    return Bunch(data=X, target=y, truth=truth, length_scale=STREAM_KINDS[kind])
