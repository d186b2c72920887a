"""Least-squares policy iteration over a finite action set (Lagoudakis & Parr, 2003).

The control loop in which §2.3's manifold features are used: ``Q(s, a) = phi(s)^T w_a`` with
one weight vector per action, evaluated by LSTD-Q on a batch of transitions
(``A = sum phi(s, a) (phi(s, a) - gamma phi(s', pi(s')))^T``) and improved greedily until
the policy stops changing.  ``phi`` is any feature map: the shortest-path features of
:class:`~npml.rl.OnlineShortestPathGraph`, or Euclidean RBF features on the same nodes — the
comparison of Sugiyama et al.'s "geodesic Gaussian kernels" (2008) and of the report's §2.3.

:class:`KernelBasedQIteration` is the stable alternative on the same features (Ormoneit &
Sen's kernel-based RL, 2002, on a dictionary): each action's weight on feature ``j`` is the
feature-weighted *average* of the sampled backups ``r + gamma max_a' Q(s', a')`` of the
transitions that took that action.  With features that are non-negative and sum to one the
backup is an averager, so the iteration is a ``gamma``-contraction in the max-norm and
converges for any data (LSPI's least-squares projection has no such guarantee, and its
greedy step oscillates on random-exploration data).
"""

from __future__ import annotations

from numbers import Integral, Real
from typing import ClassVar

import numpy as np
from sklearn.exceptions import NotFittedError

from ..utils import check_array_arg, check_scalar_arg
from ..utils._sklearn_compat import Interval
from ._base import ParamsMixin
from ._data import Transitions

__all__ = ["KernelBasedQIteration", "LeastSquaresPolicyIteration"]


def _features(features, S, n_features: int | None = None) -> np.ndarray:
    f = features.transform if hasattr(features, "transform") else features
    F = np.asarray(f(S), float)
    if F.ndim != 2 or F.shape[0] != len(S) or (n_features is not None and F.shape[1] != n_features):
        want = "n_features" if n_features is None else n_features
        raise ValueError(
            f"features must map {len(S)} states to an array of shape ({len(S)}, {want}); "
            f"got shape {F.shape}."
        )
    if not np.all(np.isfinite(F)):
        raise ValueError("features returned NaN or infinity; check the feature map.")
    return F


class LeastSquaresPolicyIteration(ParamsMixin):
    """LSPI with a finite set of (continuous-valued) actions.

    Parameters
    ----------
    features : callable or object with ``transform``
        ``phi(S) -> (n, n_features)``.
    actions : array-like of shape (n_actions, action_dim)
        The action set; recorded actions are mapped to the nearest one.
    discount : float, default=0.95
    n_iter : int, default=20
        Most policy-iteration sweeps (stops earlier when the greedy actions stop changing).
    regularization : float, default=1e-3
        Ridge on A.
    prior_value : float, default=0.0
        The value the ridge shrinks ``Q`` towards: ``Q(s, a) = prior_value + phi(s)^T w_a``.
        Pairs ``(s, a)`` the data barely covers get about ``prior_value``; with the default
        0 and negative rewards they look better than every visited action, and the greedy
        step of policy iteration chases them (optimism that no data corrects).  A
        pessimistic prior (e.g. ``min reward / (1 - discount)``, the value of never reaching
        a goal) removes that bias.

    Attributes
    ----------
    weights_ : ndarray of shape (n_actions, n_features)
    n_iter_ : int
    """

    _parameter_constraints: ClassVar[dict] = {
        "features": [callable],
        "actions": ["array-like"],
        "discount": [Interval(Real, 0, 1, closed="left")],
        "n_iter": [Interval(Integral, 1, None, closed="left")],
        "regularization": [Interval(Real, 0, None, closed="neither")],
        "prior_value": [Real],
    }

    def __init__(
        self,
        features,
        actions,
        *,
        discount=0.95,
        n_iter=20,
        regularization=1e-3,
        prior_value=0.0,
    ):
        self.features = features
        self.actions = actions
        self.discount = discount
        self.n_iter = n_iter
        self.regularization = regularization
        self.prior_value = prior_value

    def _validate_params(self) -> None:
        if not (callable(self.features) or hasattr(self.features, "transform")):
            raise ValueError("features must be callable(S) or have a transform method.")
        rest = {k: v for k, v in self._parameter_constraints.items() if k != "features"}
        from ..utils._sklearn_compat import validate_parameter_constraints

        params = {k: v for k, v in self.get_params(deep=False).items() if k != "features"}
        validate_parameter_constraints(rest, params, caller_name=type(self).__name__)
        check_scalar_arg(self.prior_value, "prior_value")  # finite (Real admits NaN/inf)

    def fit(self, data: Transitions):
        """Policy iteration on a batch of transitions.

        Parameters
        ----------
        data : Transitions
            Continuous actions (mapped to the nearest of ``actions``).

        Returns
        -------
        self
        """
        self._validate_params()
        if not isinstance(data, Transitions) or data.discrete:
            raise ValueError("data must be Transitions with continuous actions.")
        acts = check_array_arg(self.actions, "actions", ndim=2)
        if acts.shape[1] != data.n_actions:
            raise ValueError(
                f"actions have dimension {acts.shape[1]}; the data's actions {data.n_actions}."
            )
        k = acts.shape[0]
        a_idx = np.argmin(np.square(data.actions[:, None, :] - acts[None]).sum(-1), axis=1)
        Phi = _features(self.features, data.states)
        Phi_n = _features(self.features, data.next_states)
        Phi_n[data.terminated] = 0.0
        gamma = float(self.discount)
        m = Phi.shape[1]
        # A = sum_i phi(s_i, a_i) (phi(s_i, a_i) - gamma phi(s'_i, pi(s'_i)))^T in blocks of
        # m x m per action pair: k^2 small products instead of one sparse (k m)^2 one
        masks = [a_idx == a for a in range(k)]
        diag = [Phi[mk].T @ Phi[mk] for mk in masks]
        # Q = q0 + phi^T w: the Bellman equation for w has rewards r - q0 (terminal) and
        # r - (1 - gamma) q0 (otherwise), so the ridge shrinks Q towards q0
        q0 = float(self.prior_value)
        r = data.rewards - np.where(data.terminated, q0, (1.0 - gamma) * q0)
        b = np.concatenate([Phi[mk].T @ r[mk] for mk in masks])
        W = np.zeros((k, m))
        greedy = np.zeros(len(data), int)
        for it in range(int(self.n_iter)):
            A = np.zeros((k * m, k * m))
            for a in range(k):
                A[a * m : (a + 1) * m, a * m : (a + 1) * m] += diag[a]
                for a2 in range(k):
                    sel = masks[a] & (greedy == a2)
                    if sel.any():
                        A[a * m : (a + 1) * m, a2 * m : (a2 + 1) * m] -= gamma * (
                            Phi[sel].T @ Phi_n[sel]
                        )
            A[np.diag_indices_from(A)] += self.regularization
            W = np.linalg.solve(A, b).reshape(k, m)
            new = np.argmax(Phi_n @ W.T, axis=1)
            n_done = it + 1
            if np.array_equal(new, greedy) and it:
                break
            greedy = new
        # fitted state only now: a failure above leaves the model as it was
        self._acts, self.weights_, self.n_iter_ = acts, W, n_done
        return self

    def q_values(self, S) -> np.ndarray:
        """``Q(s, a)`` for every action, shape (n, n_actions)."""
        if not hasattr(self, "weights_"):
            raise NotFittedError("call fit first.")
        S = check_array_arg(np.atleast_2d(S), "S", ndim=2)
        F = _features(self.features, S, self.weights_.shape[1])
        return self.prior_value + F @ self.weights_.T

    def predict(self, S) -> np.ndarray:
        """Greedy actions, shape (n, action_dim)."""
        return self._acts[np.argmax(self.q_values(S), axis=1)]

    def sample(self, S, random_state=None) -> np.ndarray:
        """Greedy actions (so the learner can be passed to :func:`collect_rollouts`)."""
        return self.predict(S)


class KernelBasedQIteration(ParamsMixin):
    """Fitted Q-iteration with an averaging kernel over a feature dictionary.

    ``Q(s, a) = sum_j phi_j(s) w_aj`` with ``phi`` normalised to sum to one, and

        w_aj <- sum_{i: a_i = a} phi_j(s_i) y_i / sum_{i: a_i = a} phi_j(s_i),
        y_i = r_i + gamma max_a' Q(s'_i, a')    (0 after a terminal transition),

    iterated to its fixed point (a ``gamma``-contraction in the max-norm: every step is a
    convex combination of backups).  A feature no transition of action ``a`` touches keeps
    ``prior_value``.

    Parameters
    ----------
    features : callable or object with ``transform``
        ``phi(S) -> (n, n_features)``, non-negative (rows are normalised here).
    actions : array-like of shape (n_actions, action_dim)
        The action set; recorded actions are mapped to the nearest one.
    discount : float, default=0.95
    n_iter : int, default=1000
        Most sweeps.
    tol : float, default=1e-6
        Stop when no weight moves by more than ``tol``.
    prior_value : float, default=0.0
        Starting value, and the weight of features no data reaches.

    Attributes
    ----------
    weights_ : ndarray of shape (n_actions, n_features)
    n_iter_ : int
    coverage_ : ndarray of shape (n_actions, n_features)
        Summed feature weight of the transitions behind each weight.
    """

    _parameter_constraints: ClassVar[dict] = {
        "features": [callable],
        "actions": ["array-like"],
        "discount": [Interval(Real, 0, 1, closed="left")],
        "n_iter": [Interval(Integral, 1, None, closed="left")],
        "tol": [Interval(Real, 0, None, closed="left")],
        "prior_value": [Real],
    }

    def __init__(self, features, actions, *, discount=0.95, n_iter=1000, tol=1e-6, prior_value=0.0):
        self.features = features
        self.actions = actions
        self.discount = discount
        self.n_iter = n_iter
        self.tol = tol
        self.prior_value = prior_value

    _validate_params = LeastSquaresPolicyIteration._validate_params

    def _phi(self, S, n_features: int | None = None) -> np.ndarray:
        F = _features(self.features, S, n_features)
        if np.any(F < 0):
            raise ValueError("features must be non-negative (they are averaging weights).")
        return F / np.maximum(F.sum(axis=1, keepdims=True), 1e-300)

    def fit(self, data: Transitions):
        """Iterate the averaged Bellman backup on a batch of transitions.

        Parameters
        ----------
        data : Transitions
            Continuous actions (mapped to the nearest of ``actions``).

        Returns
        -------
        self
        """
        self._validate_params()
        if not isinstance(data, Transitions) or data.discrete:
            raise ValueError("data must be Transitions with continuous actions.")
        acts = check_array_arg(self.actions, "actions", ndim=2)
        if acts.shape[1] != data.n_actions:
            raise ValueError(
                f"actions have dimension {acts.shape[1]}; the data's actions {data.n_actions}."
            )
        k = acts.shape[0]
        a_idx = np.argmin(np.square(data.actions[:, None, :] - acts[None]).sum(-1), axis=1)
        F, Fn = self._phi(data.states), self._phi(data.next_states)
        m = F.shape[1]
        # per action a, M_a[j, i]: transition i's share of weight (a, j) (m x n in all)
        sels = [np.flatnonzero(a_idx == a) for a in range(k)]
        cover = np.stack([F[sel].sum(axis=0) for sel in sels])
        seen = cover > 1e-12
        Ms = [F[sel].T / np.maximum(c, 1e-300)[:, None] for sel, c in zip(sels, cover, strict=True)]
        q0 = float(self.prior_value)
        gamma = float(self.discount)
        alive = ~data.terminated
        W = np.full((k, m), q0)
        for it in range(int(self.n_iter)):
            v = (Fn @ W.T).max(axis=1)
            y = data.rewards + gamma * np.where(alive, v, 0.0)
            new = np.stack([M @ y[sel] for M, sel in zip(Ms, sels, strict=True)])
            new = np.where(seen, new, q0)
            delta = float(np.max(np.abs(new - W)))
            W = new
            n_done = it + 1
            if delta <= self.tol:
                break
        # fitted state only now: a failure above leaves the model as it was
        self._acts, self.weights_, self.coverage_, self.n_iter_ = acts, W, cover, n_done
        return self
        return self

    def q_values(self, S) -> np.ndarray:
        """``Q(s, a)`` for every action, shape (n, n_actions)."""
        if not hasattr(self, "weights_"):
            raise NotFittedError("call fit first.")
        S = check_array_arg(np.atleast_2d(S), "S", ndim=2)
        return self._phi(S, self.weights_.shape[1]) @ self.weights_.T

    def value(self, S) -> np.ndarray:
        """``max_a Q(s, a)``, shape (n,)."""
        return self.q_values(S).max(axis=1)

    predict = LeastSquaresPolicyIteration.predict
    sample = LeastSquaresPolicyIteration.sample
