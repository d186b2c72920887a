"""Stochastic policies with analytic log-probability gradients (report §2.2).

Every policy keeps its parameters as one flat vector ``theta`` (get it, set it, step along a
gradient of the same shape) and gives, for a batch of states and actions,

* ``sample(S, random_state)`` — actions, for :func:`npml.rl.collect_rollouts`;
* ``log_prob(S, A)`` and ``log_prob_gradient(S, A)`` — the score ``d log pi(a|s) / d theta``
  of shape (n, n_params), what the likelihood-ratio gradient (eq. 3) multiplies;
* ``mean(S)`` and, for the Gaussian ones, ``mean_jacobian(S)`` — ``d mu(s) / d theta`` of
  shape (n, n_actions, n_params), what the all-action gradient needs.

Policies:

* :class:`LinearGaussianPolicy` — ``a = W phi(s) + std e``, linear in features ``phi`` (the
  state itself by default, or :class:`RBFFeatures`); the controller ``c(s, theta_c)`` of eq. (1).
* :class:`RBFNetworkPolicy` — ``a = sum_j w_j exp(-|s - c_j|^2 / 2 sigma_j^2) + std e`` with
  weights, centres and widths all learned (a nonlinear controller).
* :class:`SoftmaxPolicy` — discrete actions, ``pi(a|s) ∝ exp(w_a^T phi(s) / temperature)``.

The exploration std is not part of ``theta`` (eq. 1 sets it from the GP's variance instead);
``sample``, ``log_prob`` and ``log_prob_gradient`` take an optional per-state ``std``.
"""

from __future__ import annotations

import numpy as np
from sklearn.utils import check_random_state

from ..utils import check_array_arg, check_int_arg, check_scalar_arg

__all__ = [
    "LinearGaussianPolicy",
    "RBFFeatures",
    "RBFNetworkPolicy",
    "SoftmaxPolicy",
]

_LOG_2PI = float(np.log(2 * np.pi))


def _rng(random_state) -> np.random.Generator:
    if isinstance(random_state, np.random.Generator):
        return random_state
    return np.random.default_rng(check_random_state(random_state).randint(2**31))


class RBFFeatures:
    """Gaussian radial-basis features ``phi_j(s) = exp(-|(s - c_j) / w|^2 / 2)`` (+ bias).

    Parameters
    ----------
    centers : array-like of shape (n_centers, n_states)
    widths : float or array-like of shape (n_states,)
        Width per state dimension (shared by all centres).
    bias : bool, default=True
        Append a constant feature 1.
    normalize : bool, default=False
        Divide the RBF part by its sum (a normalised RBF network: smooth, bounded).
    """

    def __init__(self, centers, widths, *, bias: bool = True, normalize: bool = False):
        self.centers = check_array_arg(centers, "centers", ndim=2)
        w = check_array_arg(np.atleast_1d(widths), "widths", ndim=1)
        if w.size == 1:
            w = np.full(self.centers.shape[1], float(w[0]))
        if w.shape != (self.centers.shape[1],) or np.any(w <= 0):
            raise ValueError(
                "widths must be positive, one per state dimension (the columns of centers, "
                f"{self.centers.shape[1]}); "
                f"got {np.atleast_1d(widths).tolist()}."
            )
        self.widths = w
        self.bias = bool(bias)
        self.normalize = bool(normalize)

    @classmethod
    def grid(
        cls,
        low,
        high,
        n_per_dim,
        *,
        overlap: float = 1.0,
        bias: bool = True,
        normalize: bool = False,
    ) -> RBFFeatures:
        """Centres on a regular grid of the box ``[low, high]``, widths = ``overlap`` x spacing.

        Parameters
        ----------
        low, high : array-like of shape (n_states,)
        n_per_dim : int or array-like of int, shape (n_states,)
        overlap : float, default=1.0
        """
        low = check_array_arg(np.atleast_1d(low), "low", ndim=1)
        high = check_array_arg(np.atleast_1d(high), "high", shape=(low.size,))
        if np.any(high <= low):
            raise ValueError("high must exceed low in every dimension.")
        n = np.broadcast_to(np.asarray(n_per_dim), low.shape).astype(int)
        if np.any(n < 1):
            raise ValueError(f"n_per_dim must be >= 1; got {n_per_dim!r}.")
        axes = [
            np.linspace(lo, hi, k) if k > 1 else np.array([(lo + hi) / 2])
            for lo, hi, k in zip(low, high, n, strict=True)
        ]
        centers = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, low.size)
        spacing = (high - low) / np.maximum(n - 1, 1)
        overlap = check_scalar_arg(overlap, "overlap", low=0.0, include_low=False)
        return cls(centers, overlap * spacing, bias=bias, normalize=normalize)

    @property
    def n_features(self) -> int:
        return self.centers.shape[0] + int(self.bias)

    @property
    def n_states(self) -> int:
        return self.centers.shape[1]

    def transform(self, S) -> np.ndarray:
        """Features of the states ``S`` (n, n_states), shape (n, n_features)."""
        S = check_array_arg(np.atleast_2d(S), "S", shape=(None, self.n_states))
        Z = (S[:, None, :] - self.centers[None]) / self.widths
        Phi = np.exp(-0.5 * np.einsum("nmd,nmd->nm", Z, Z))
        if self.normalize:
            Phi = Phi / np.maximum(Phi.sum(1, keepdims=True), 1e-300)
        if self.bias:
            Phi = np.hstack([Phi, np.ones((S.shape[0], 1))])
        return Phi

    __call__ = transform

    def __repr__(self) -> str:
        return (
            f"RBFFeatures(n_centers={self.centers.shape[0]}, n_states={self.n_states}, "
            f"bias={self.bias}, normalize={self.normalize})"
        )


class _GaussianPolicy:
    """Shared machinery: ``a ~ N(mu_theta(s), diag(std^2))``."""

    n_actions: int

    def _check_std(self, std) -> np.ndarray:
        s = np.atleast_1d(check_array_arg(std, "std", ndim=(0, 1)))
        if np.any(s <= 0):
            raise ValueError(f"std must be > 0; got {np.atleast_1d(std).tolist()}.")
        if s.size not in (1, self.n_actions):
            raise ValueError(f"std must be a scalar or have {self.n_actions} entries.")
        return np.broadcast_to(s, (self.n_actions,)).copy()

    def _std_for(self, n: int, std) -> np.ndarray:
        """Exploration std per state and action dimension, shape (n, n_actions)."""
        if std is None:
            return np.broadcast_to(self.std_, (n, self.n_actions))
        s = check_array_arg(np.asarray(std, float), "std", ndim=(0, 1, 2))
        if np.any(s <= 0):
            raise ValueError("std must be > 0 everywhere.")
        if s.ndim == 1 and s.size == n and n != self.n_actions:
            s = s[:, None]
        try:
            return np.broadcast_to(s, (n, self.n_actions))
        except ValueError:
            raise ValueError(
                f"std must broadcast to (n_states_given={n}, n_actions={self.n_actions}); "
                f"got shape {s.shape}."
            ) from None

    def _check_SA(self, S, A):
        S = self._check_S(S)
        # squares of entries above 1e150 overflow: refused rather than a -inf log-density
        S = check_array_arg(S, "S", max_abs=1e150)
        A = check_array_arg(A, "A", ndim=(1, 2), max_abs=1e150)
        A = A.reshape(S.shape[0], -1) if A.size == S.shape[0] * self.n_actions else A
        if A.shape != (S.shape[0], self.n_actions):
            raise ValueError(
                f"A must have shape ({S.shape[0]}, {self.n_actions}) (one action per row of "
                f"S); got A {np.shape(A)} for S {S.shape}."
            )
        return S, A

    @property
    def std_(self) -> np.ndarray:
        return self._std

    @property
    def std(self):
        return self._std if self._std.size > 1 else float(self._std[0])

    @std.setter
    def std(self, value) -> None:
        self._std = self._check_std(value)

    def sample(self, S, random_state=None, *, std=None) -> np.ndarray:
        """Actions ``mu(s) + std * e`` for each state, shape (n, n_actions)."""
        mu = self.mean(S)
        sd = self._std_for(mu.shape[0], std)
        return mu + sd * _rng(random_state).standard_normal(mu.shape)

    def log_prob(self, S, A, *, std=None) -> np.ndarray:
        """``log pi(a | s)`` of each pair, shape (n,)."""
        S, A = self._check_SA(S, A)
        sd = self._std_for(S.shape[0], std)
        z = (A - self.mean(S)) / sd
        return -0.5 * (z**2).sum(1) - np.log(sd).sum(1) - 0.5 * self.n_actions * _LOG_2PI

    def log_prob_gradient(self, S, A, *, std=None) -> np.ndarray:
        """The score ``d log pi(a | s) / d theta`` of each pair, shape (n, n_params)."""
        S, A = self._check_SA(S, A)
        sd = self._std_for(S.shape[0], std)
        resid = (A - self.mean(S)) / sd**2
        return np.einsum("np,npk->nk", resid, self.mean_jacobian(S))

    @property
    def n_params(self) -> int:
        return self.theta.size

    def copy(self):
        """An independent copy (same parameters)."""
        import copy

        return copy.deepcopy(self)

    def with_theta(self, theta):
        """A copy with parameters ``theta``."""
        out = self.copy()
        out.theta = theta
        return out

    def _check_theta(self, theta) -> np.ndarray:
        return check_array_arg(theta, "theta", shape=(self.n_params,))


class LinearGaussianPolicy(_GaussianPolicy):
    """``a = W phi(s) + std * e``, ``e ~ N(0, I)``: a controller linear in its features.

    Parameters
    ----------
    gain : array-like of shape (n_actions, n_features)
        ``W``; with ``features=None`` the features are the state itself, so ``W`` is a state
        feedback gain ``K`` of shape (n_actions, n_states).
    std : float or array-like of shape (n_actions,), default=0.1
        Exploration standard deviation.
    features : RBFFeatures, callable or None, default=None
        ``phi``: a :class:`RBFFeatures` or any callable ``phi(S) -> (n, n_features)``.

    Attributes
    ----------
    theta : ndarray of shape (n_actions * n_features,)
        ``W`` flattened (row-major).
    """

    def __init__(self, gain, std=0.1, *, features=None):
        self.gain = check_array_arg(np.atleast_2d(gain), "gain", ndim=2).copy()
        self.n_actions = self.gain.shape[0]
        self.features = features
        self.std = std

    def __repr__(self) -> str:
        f = "identity" if self.features is None else repr(self.features)
        return (
            f"LinearGaussianPolicy(n_actions={self.n_actions}, n_features={self.gain.shape[1]}, "
            f"std={np.round(self._std, 4).tolist()}, features={f})"
        )

    @property
    def theta(self) -> np.ndarray:
        return self.gain.ravel().copy()

    @theta.setter
    def theta(self, value) -> None:
        self.gain = self._check_theta(value).reshape(self.gain.shape).copy()

    def _check_S(self, S) -> np.ndarray:
        S = check_array_arg(np.atleast_2d(S), "S", ndim=2)
        if self.features is None and S.shape[1] != self.gain.shape[1]:
            raise ValueError(
                f"S must have {self.gain.shape[1]} columns (the gain's n_states); "
                f"got shape {S.shape}."
            )
        return S

    def phi(self, S) -> np.ndarray:
        """The features ``phi(s)`` of each state, shape (n, n_features)."""
        S = self._check_S(S)
        if self.features is None:
            return S
        Phi = np.asarray(self.features(S), float)
        if Phi.shape != (S.shape[0], self.gain.shape[1]):
            raise ValueError(
                f"features returned shape {Phi.shape}; the gain needs "
                f"({S.shape[0]}, {self.gain.shape[1]})."
            )
        return Phi

    def mean(self, S) -> np.ndarray:
        """``mu(s) = W phi(s)``, shape (n, n_actions)."""
        return self.phi(S) @ self.gain.T

    def mean_jacobian(self, S) -> np.ndarray:
        """``d mu(s) / d theta``, shape (n, n_actions, n_params)."""
        Phi = self.phi(S)
        n, m = Phi.shape
        J = np.zeros((n, self.n_actions, self.n_actions * m))
        for k in range(self.n_actions):
            J[:, k, k * m : (k + 1) * m] = Phi
        return J

    def log_prob_gradient(self, S, A, *, std=None) -> np.ndarray:
        S, A = self._check_SA(S, A)
        sd = self._std_for(S.shape[0], std)
        Phi = self.phi(S)
        resid = (A - Phi @ self.gain.T) / sd**2
        return (resid[:, :, None] * Phi[:, None, :]).reshape(S.shape[0], -1)


class RBFNetworkPolicy(_GaussianPolicy):
    """``a = sum_j w_j exp(-|s - c_j|^2 / (2 sigma_j^2)) + b + std * e``, all learned.

    Parameters
    ----------
    centers : array-like of shape (n_units, n_states)
        Initial centres ``c_j``.
    widths : float or array-like of shape (n_units,)
        Initial widths ``sigma_j`` (learned as ``log sigma_j``).
    n_actions : int, default=1
    weights : array-like of shape (n_actions, n_units) or None
        Initial output weights ``w`` (``None``: zeros).
    std : float or array-like of shape (n_actions,), default=0.1
    learn_centers, learn_widths : bool, default=True
        Whether the centres and widths are part of ``theta``.

    Attributes
    ----------
    theta : ndarray
        ``[w.ravel(), b, c.ravel() (if learned), log sigma (if learned)]``.
    """

    def __init__(
        self,
        centers,
        widths=1.0,
        *,
        n_actions=1,
        weights=None,
        std=0.1,
        learn_centers=True,
        learn_widths=True,
    ):
        # squared distances to centres above 1e150 would overflow
        self.centers = check_array_arg(centers, "centers", ndim=2, max_abs=1e150).copy()
        m = self.centers.shape[0]
        w = np.atleast_1d(check_array_arg(widths, "widths", ndim=(0, 1)))
        w = np.full(m, float(w[0])) if w.size == 1 else w
        if w.shape != (m,) or np.any(w <= 0):
            raise ValueError(f"widths must be positive: a scalar or one per centre ({m}).")
        self.log_widths = np.log(w)
        self.n_actions = check_int_arg(n_actions, "n_actions", low=1)
        self.weights = (
            np.zeros((self.n_actions, m))
            if weights is None
            else check_array_arg(weights, "weights", shape=(self.n_actions, m)).copy()
        )
        self.offset = np.zeros(self.n_actions)
        self.learn_centers = bool(learn_centers)
        self.learn_widths = bool(learn_widths)
        self.std = std

    def __repr__(self) -> str:
        return (
            f"RBFNetworkPolicy(n_units={self.centers.shape[0]}, n_states="
            f"{self.centers.shape[1]}, n_actions={self.n_actions}, "
            f"std={np.round(self._std, 4).tolist()}, learn_centers={self.learn_centers}, "
            f"learn_widths={self.learn_widths})"
        )

    @property
    def theta(self) -> np.ndarray:
        parts = [self.weights.ravel(), self.offset]
        if self.learn_centers:
            parts.append(self.centers.ravel())
        if self.learn_widths:
            parts.append(self.log_widths)
        return np.concatenate(parts)

    @theta.setter
    def theta(self, value) -> None:
        v = self._check_theta(value)
        m, d, p = self.centers.shape[0], self.centers.shape[1], self.n_actions
        i = 0
        self.weights = v[i : i + p * m].reshape(p, m).copy()
        i += p * m
        self.offset = v[i : i + p].copy()
        i += p
        if self.learn_centers:
            self.centers = v[i : i + m * d].reshape(m, d).copy()
            i += m * d
        if self.learn_widths:
            self.log_widths = v[i : i + m].copy()

    def _check_S(self, S) -> np.ndarray:
        S = check_array_arg(np.atleast_2d(S), "S", ndim=2, max_abs=1e150)
        if S.shape[1] != self.centers.shape[1]:
            raise ValueError(
                f"S must have {self.centers.shape[1]} columns, as the policy's centers; got "
                f"shape {S.shape}."
            )
        return S

    def _units(self, S):
        S = self._check_S(S)
        diff = S[:, None, :] - self.centers[None]  # (n, m, d)
        inv = np.exp(-2 * self.log_widths)  # 1 / sigma^2
        d2 = np.einsum("nmd,nmd->nm", diff, diff)
        return S, diff, d2, inv, np.exp(-0.5 * d2 * inv)

    def mean(self, S) -> np.ndarray:
        _, _, _, _, Phi = self._units(S)
        return Phi @ self.weights.T + self.offset

    def mean_jacobian(self, S) -> np.ndarray:
        S, diff, d2, inv, Phi = self._units(S)
        n, (m, d), p = S.shape[0], self.centers.shape, self.n_actions
        blocks = []
        Jw = np.zeros((n, p, p * m))
        for k in range(p):
            Jw[:, k, k * m : (k + 1) * m] = Phi
        blocks += [Jw, np.broadcast_to(np.eye(p), (n, p, p))]
        if self.learn_centers:
            # d mu_k / d c_j = w_kj phi_j (s - c_j) / sigma_j^2
            g = (Phi * inv)[:, :, None] * diff  # (n, m, d)
            blocks.append(np.einsum("km,nmd->nkmd", self.weights, g).reshape(n, p, m * d))
        if self.learn_widths:
            # d mu_k / d log sigma_j = w_kj phi_j |s - c_j|^2 / sigma_j^2
            blocks.append(np.einsum("km,nm->nkm", self.weights, Phi * d2 * inv))
        return np.concatenate(blocks, axis=2)


class SoftmaxPolicy:
    """Discrete actions: ``pi(a | s) = softmax_a(W phi(s) / temperature)``.

    Parameters
    ----------
    n_actions : int
    n_features : int
        Length of ``phi(s)`` (the state dimension when ``features=None``).
    features : RBFFeatures, callable or None, default=None
    weights : array-like of shape (n_actions, n_features) or None
        ``None``: zeros (uniform policy).
    temperature : float, default=1.0

    Attributes
    ----------
    theta : ndarray of shape (n_actions * n_features,)
    """

    def __init__(self, n_actions, n_features, *, features=None, weights=None, temperature=1.0):
        self.n_actions = check_int_arg(n_actions, "n_actions", low=2)
        n_features = check_int_arg(n_features, "n_features", low=1)
        self.features = features
        self.weights = (
            np.zeros((self.n_actions, n_features))
            if weights is None
            else check_array_arg(weights, "weights", shape=(self.n_actions, n_features)).copy()
        )
        self.temperature = check_scalar_arg(temperature, "temperature", low=0.0, include_low=False)

    def __repr__(self) -> str:
        return (
            f"SoftmaxPolicy(n_actions={self.n_actions}, n_features={self.weights.shape[1]}, "
            f"temperature={self.temperature:g})"
        )

    @property
    def theta(self) -> np.ndarray:
        return self.weights.ravel().copy()

    @theta.setter
    def theta(self, value) -> None:
        v = check_array_arg(value, "theta", shape=(self.weights.size,))
        self.weights = v.reshape(self.weights.shape).copy()

    @property
    def n_params(self) -> int:
        return self.weights.size

    copy = _GaussianPolicy.copy
    with_theta = _GaussianPolicy.with_theta

    def phi(self, S) -> np.ndarray:
        S = check_array_arg(np.atleast_2d(S), "S", ndim=2)
        Phi = S if self.features is None else np.asarray(self.features(S), float)
        if Phi.shape != (S.shape[0], self.weights.shape[1]):
            raise ValueError(
                f"the features of S have shape {Phi.shape}; the weights need "
                f"({S.shape[0]}, {self.weights.shape[1]})."
            )
        return Phi

    def probabilities(self, S) -> np.ndarray:
        """``pi(a | s)`` for every action, shape (n, n_actions)."""
        logits = self.phi(S) @ self.weights.T / self.temperature
        logits -= logits.max(1, keepdims=True)
        P = np.exp(logits)
        return P / P.sum(1, keepdims=True)

    def _check_A(self, A, n: int) -> np.ndarray:
        A = np.asarray(A)
        if A.dtype.kind == "f" and np.all(np.isfinite(A)) and np.all(A == np.round(A)):
            A = A.astype(np.int64)
        if A.ndim == 2 and A.shape[1] == 1:  # a column of actions
            A = A[:, 0]
        if A.dtype.kind not in "iu" or A.shape != (n,):
            raise ValueError(
                f"A must hold {n} integer actions, one per row of S, shape ({n},); got "
                f"{np.shape(A)} {A.dtype}."
            )
        if A.size and (A.min() < 0 or A.max() >= self.n_actions):
            raise ValueError(f"actions must lie in [0, {self.n_actions}).")
        return A

    def sample(self, S, random_state=None) -> np.ndarray:
        """One action per state, integers of shape (n,)."""
        P = self.probabilities(S)
        u = _rng(random_state).random((P.shape[0], 1))
        return np.minimum((P.cumsum(1) < u).sum(1), self.n_actions - 1).astype(np.int64)

    def mean(self, S) -> np.ndarray:
        """The most probable action of each state (for a greedy evaluation), shape (n,)."""
        return self.probabilities(S).argmax(1)

    def log_prob(self, S, A) -> np.ndarray:
        P = self.probabilities(S)
        A = self._check_A(A, P.shape[0])
        return np.log(np.maximum(P[np.arange(P.shape[0]), A], 1e-300))

    def log_prob_gradient(self, S, A) -> np.ndarray:
        """``(e_a - pi(.|s)) phi(s)^T / temperature`` flattened, shape (n, n_params)."""
        Phi = self.phi(S)
        P = self.probabilities(S)
        A = self._check_A(A, P.shape[0])
        E = -P
        E[np.arange(P.shape[0]), A] += 1.0
        return (E[:, :, None] * Phi[:, None, :]).reshape(P.shape[0], -1) / self.temperature
