"""A linear-quadratic control task whose policy values are known exactly.

``s' = A s + B a + w``, ``w ~ N(0, Sigma_w)``, reward ``r = -(s^T Q s + a^T R a)``, linear
policies ``a = K s + e`` with Gaussian exploration ``e ~ N(0, Sigma_a)``.  The value of such a
policy is the quadratic ``V(s) = -s^T P s - c`` with

    P = Q + K^T R K + gamma (A + B K)^T P (A + B K)              (a discrete Lyapunov equation)
    c = (tr(R Sigma_a) + gamma tr(P Sigma_n)) / (1 - gamma),    Sigma_n = B Sigma_a B^T + Sigma_w,

which makes it the oracle for the value-function learners of :mod:`npml.rl` (the report's
RL experiments use robot simulators whose values are unknown).
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import solve_discrete_are, solve_discrete_lyapunov
from sklearn.utils import check_random_state

from ..utils import check_array_arg, check_int_arg, check_same_length, check_scalar_arg

__all__ = ["LinearQuadraticTask"]


class LinearQuadraticTask:
    """Discrete-time linear dynamics with quadratic costs (a damped 2-D point mass by default).

    Parameters
    ----------
    A, B : array-like of shape (d, d) and (d, p) or None
        Dynamics; ``None`` gives a point mass (position, velocity) with time step 0.1 and
        light damping, pushed by a force.
    Q, R : array-like of shape (d, d) and (p, p) or None
        State and action costs (identity and 0.1 I by default).
    noise_std : float, default=0.01
        Standard deviation of the process noise w (isotropic).
    discount : float, default=0.95
    reward_noise_std : float, default=0.0
        Standard deviation of zero-mean Gaussian noise added to each observed reward (it
        changes no expected value: it only makes returns noisier, for variance studies).
    """

    def __init__(
        self,
        A=None,
        B=None,
        Q=None,
        R=None,
        *,
        noise_std=0.01,
        discount=0.95,
        reward_noise_std=0.0,
    ):
        dt = 0.1
        self.A = (
            np.array([[1.0, dt], [0.0, 0.95]]) if A is None else check_array_arg(A, "A", ndim=2)
        )
        if self.A.shape[0] != self.A.shape[1]:
            raise ValueError(f"A must be square (n_states, n_states); got shape {self.A.shape}.")
        self.B = np.array([[0.0], [dt]]) if B is None else check_array_arg(B, "B", ndim=2)
        d, p = self.B.shape
        if d != self.A.shape[0] and B is None:
            raise ValueError(
                f"A must have shape ({d}, {d}) to match the default B {self.B.shape}; got "
                f"{self.A.shape} (pass B too)."
            )
        if d != self.A.shape[0]:
            raise ValueError(
                f"B must have shape (n_states, n_actions) with n_states={self.A.shape[0]} rows "
                f"(as A); got B {self.B.shape} for A {self.A.shape}."
            )
        self.Q = np.eye(d) if Q is None else check_array_arg(Q, "Q", shape=(d, d))
        self.R = 0.1 * np.eye(p) if R is None else check_array_arg(R, "R", shape=(p, p))
        self.noise_std = check_scalar_arg(noise_std, "noise_std", low=0.0)
        self.discount = check_scalar_arg(
            discount, "discount", low=0.0, high=1.0, include_high=False
        )
        self.reward_noise_std = check_scalar_arg(reward_noise_std, "reward_noise_std", low=0.0)

    def __repr__(self) -> str:
        return (
            f"LinearQuadraticTask(n_states={self.n_states}, n_actions={self.n_actions}, "
            f"noise_std={self.noise_std:g}, discount={self.discount:g}, "
            f"reward_noise_std={self.reward_noise_std:g})"
        )

    def _gain(self, K) -> np.ndarray:
        K = check_array_arg(K, "K", ndim=(1, 2))
        if K.size != self.n_actions * self.n_states:
            raise ValueError(
                f"K must have shape ({self.n_actions}, {self.n_states}) (n_actions, n_states); "
                f"got {K.shape}."
            )
        return K.reshape(self.n_actions, self.n_states)

    @property
    def n_states(self) -> int:
        return self.A.shape[0]

    @property
    def n_actions(self) -> int:
        return self.B.shape[1]

    def value_matrix(self, K, action_std: float = 0.0) -> tuple[np.ndarray, float]:
        """``(P, c)`` of the exact value ``V(s) = -s^T P s - c`` of the policy ``a = K s + e``."""
        K = self._gain(K)
        action_std = check_scalar_arg(action_std, "action_std", low=0.0)
        closed = self.A + self.B @ K
        if np.max(np.abs(np.linalg.eigvals(np.sqrt(self.discount) * closed))) >= 1:
            raise ValueError(
                "the discounted closed loop A + B K of this gain K is unstable: V is infinite; "
                "pass a stabilising K."
            )
        P = solve_discrete_lyapunov(np.sqrt(self.discount) * closed.T, self.Q + K.T @ self.R @ K)
        Sa = action_std**2 * np.eye(self.n_actions)
        Sn = self.B @ Sa @ self.B.T + self.noise_std**2 * np.eye(self.n_states)
        c = (np.trace(self.R @ Sa) + self.discount * np.trace(P @ Sn)) / (1 - self.discount)
        return P, float(c)

    def finite_horizon_values(
        self, K, *, horizon: int, action_std: float = 0.0
    ) -> tuple[np.ndarray, np.ndarray]:
        """``(P_t, c_t)`` for t = 0..horizon: ``V_t(s) = -s^T P_t s - c_t`` with H - t steps left.

        ``P_H = 0``, ``P_t = Q + K^T R K + gamma (A + B K)^T P_{t+1} (A + B K)``,
        ``c_t = tr(R Sigma_a) + gamma (tr(P_{t+1} Sigma_n) + c_{t+1})``.

        Returns
        -------
        P : ndarray of shape (horizon + 1, n_states, n_states)
        c : ndarray of shape (horizon + 1,)
        """
        K = self._gain(K)
        horizon = check_int_arg(horizon, "horizon", low=1)
        action_std = check_scalar_arg(action_std, "action_std", low=0.0)
        closed = self.A + self.B @ K
        Sa = action_std**2 * np.eye(self.n_actions)
        Sn = self.B @ Sa @ self.B.T + self.noise_std**2 * np.eye(self.n_states)
        stage = self.Q + K.T @ self.R @ K
        P = np.zeros((horizon + 1, self.n_states, self.n_states))
        c = np.zeros(horizon + 1)
        for t in range(horizon - 1, -1, -1):
            P[t] = stage + self.discount * closed.T @ P[t + 1] @ closed
            c[t] = np.trace(self.R @ Sa) + self.discount * (np.trace(P[t + 1] @ Sn) + c[t + 1])
        if not (np.all(np.isfinite(P)) and np.all(np.isfinite(c))):
            raise ValueError(
                f"the values overflow over horizon={horizon}: the closed loop A + B K of this "
                "gain K grows too fast, or A, B, Q, R are too large; rescale them."
            )
        return P, c

    def action_value(self, S, A, steps, K, *, horizon: int, action_std: float = 0.0) -> np.ndarray:
        """Exact finite-horizon ``Q_t(s, a)``: reward now, then the policy until the horizon.

        ``Q_t(s, a) = r(s, a) + gamma E[V_{t+1}(A s + B a + w)]``.

        Parameters
        ----------
        S : array-like of shape (n, n_states)
        A : array-like of shape (n, n_actions)
        steps : array-like of int, shape (n,)
            Time index t of each pair (0 <= t < horizon).
        K, horizon, action_std
            The policy ``a = K s + action_std e`` followed afterwards, and the horizon.

        Returns
        -------
        Q : ndarray of shape (n,)
        """
        # squares of entries above 1e150 overflow
        S = check_array_arg(S, "S", shape=(None, self.n_states), max_abs=1e150)
        A = check_array_arg(A, "A", shape=(None, self.n_actions), max_abs=1e150)
        check_same_length(S=S, A=A)
        steps = np.asarray(steps)
        if steps.shape != (S.shape[0],) or steps.dtype.kind not in "iu":
            raise ValueError("steps must hold one integer time index per row of S.")
        P, c = self.finite_horizon_values(K, horizon=horizon, action_std=action_std)
        if steps.size and (steps.min() < 0 or steps.max() >= horizon):
            raise ValueError(f"steps must lie in [0, horizon={horizon}).")
        r = -(np.einsum("ni,ij,nj->n", S, self.Q, S) + np.einsum("ni,ij,nj->n", A, self.R, A))
        m = S @ self.A.T + A @ self.B.T
        Pn = P[steps + 1]
        ev = (
            -np.einsum("ni,nij,nj->n", m, Pn, m)
            - self.noise_std**2 * np.einsum("nii->n", Pn)
            - c[steps + 1]
        )
        return r + self.discount * ev

    def expected_return(
        self, K, *, horizon: int, action_std: float = 0.0, start_std: float = 1.0
    ) -> float:
        """Exact ``J = E[sum_{t<H} gamma^t r_t]`` from starts ``s_0 ~ N(0, start_std^2 I)``.

        The finite-horizon value is ``-s^T P_0 s - c_0`` with ``P_H = 0``,
        ``P_t = Q + K^T R K + gamma (A + B K)^T P_{t+1} (A + B K)`` and
        ``c_t = tr(R Sigma_a) + gamma (tr(P_{t+1} Sigma_n) + c_{t+1})``.
        """
        start_std = check_scalar_arg(start_std, "start_std", low=0.0)
        P, c = self.finite_horizon_values(K, horizon=horizon, action_std=action_std)
        return float(-(start_std**2) * np.trace(P[0]) - c[0])

    def expected_return_gradient(
        self, K, *, horizon: int, action_std: float = 0.0, start_std: float = 1.0, eps: float = 1e-5
    ) -> np.ndarray:
        """``dJ/dK`` of :meth:`expected_return` by central differences of the closed form.

        Returns
        -------
        grad : ndarray of shape (n_actions, n_states)
        """
        K = self._gain(K)
        eps = check_scalar_arg(eps, "eps", low=0.0, include_low=False)
        grad = np.empty_like(K)
        for idx in np.ndindex(*K.shape):
            step = np.zeros_like(K)
            step[idx] = eps
            hi = self.expected_return(
                K + step, horizon=horizon, action_std=action_std, start_std=start_std
            )
            lo = self.expected_return(
                K - step, horizon=horizon, action_std=action_std, start_std=start_std
            )
            grad[idx] = (hi - lo) / (2 * eps)
        return grad

    def optimal_gain(self) -> np.ndarray:
        """The optimal linear policy ``K*`` of the discounted infinite-horizon problem.

        From the discrete algebraic Riccati equation of ``(sqrt(gamma) A, sqrt(gamma) B)``:
        ``K* = -(R + gamma B^T P B)^{-1} gamma B^T P A``.
        """
        g = self.discount
        P = solve_discrete_are(np.sqrt(g) * self.A, np.sqrt(g) * self.B, self.Q, self.R)
        return -np.linalg.solve(self.R + g * self.B.T @ P @ self.B, g * self.B.T @ P @ self.A)

    def value(self, S, K, action_std: float = 0.0) -> np.ndarray:
        """Exact values of states ``S`` (n, d) under ``a = K s + e``."""
        P, c = self.value_matrix(K, action_std)
        S = check_array_arg(np.atleast_2d(S), "S", shape=(None, self.n_states), max_abs=1e150)
        return -np.einsum("ni,ij,nj->n", S, P, S) - c

    def rollouts(
        self,
        K,
        *,
        n_episodes: int,
        horizon: int,
        action_std: float = 0.0,
        start_std: float = 1.0,
        random_state=None,
    ):
        """Transitions of ``n_episodes`` episodes of ``horizon`` steps from random starts.

        Returns
        -------
        S, A, R, S_next : ndarrays of shapes (n, d), (n, p), (n,), (n, d)
            ``n = n_episodes * horizon`` transitions in time order.
        """
        rng = (
            random_state
            if isinstance(random_state, np.random.Generator)
            else check_random_state(random_state)
        )
        K = self._gain(K)
        n_episodes = check_int_arg(n_episodes, "n_episodes", low=1)
        horizon = check_int_arg(horizon, "horizon", low=1)
        action_std = check_scalar_arg(action_std, "action_std", low=0.0)
        start_std = check_scalar_arg(start_std, "start_std", low=0.0)
        S, Acts, Rw, Sn = [], [], [], []
        for _ in range(n_episodes):
            s = rng.normal(scale=start_std, size=self.n_states)
            for _ in range(horizon):
                a = K @ s + action_std * rng.standard_normal(self.n_actions)
                r = -(s @ self.Q @ s + a @ self.R @ a)
                if self.reward_noise_std:
                    r += self.reward_noise_std * rng.standard_normal()
                s_next = (
                    self.A @ s + self.B @ a + self.noise_std * rng.standard_normal(self.n_states)
                )
                S.append(s)
                Acts.append(a)
                Rw.append(r)
                Sn.append(s_next)
                s = s_next
        return np.array(S), np.array(Acts), np.array(Rw), np.array(Sn)
