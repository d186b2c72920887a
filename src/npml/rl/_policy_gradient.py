"""Policy gradients with a GP action-value estimate (report §2.2, eqs. 1, 3 and 4).

For a stochastic policy ``pi_theta(a | s)`` the likelihood-ratio estimate of the gradient of
``J = E[sum_t gamma^t r_t]`` from N roll-outs is

    g = (1/N) sum_tau sum_t gamma^t grad log pi(a_t | s_t) * (Q_t - b(s_t)),

with ``Q_t`` one of (``estimator=``):

* ``"mc"`` — the discounted return-to-go ``G_t`` (eq. 3);
* ``"gp"`` — the posterior mean of a GP fitted to the pairs ``((s_t, a_t), G_t)`` (eq. 4);
* ``"oracle"`` — a known ``Q(s, a)`` (``q_function=``; the exact Q of the linear-quadratic
  task): the best any action-value estimate evaluated at the sampled actions can do.

npml's extensions, not in the report (stated as such on the page):

* ``"all-action"`` — the Gaussian policy integrated against the GP in closed form,
  ``(1/N) sum_t gamma^t d/dtheta E_{a ~ pi(.|s_t)}[Q_GP(s_t, a)]``: no score-function noise
  at all (the "expected" / all-action policy gradient; with a product kernel over states
  and actions the integral of a Gaussian against the RBF action kernel is Gaussian again).
* ``"bq"`` — Bayesian quadrature, Model 1 of Ghavamzadeh & Engel (NIPS 2007): a GP on
  ``R(xi) grad log P(xi)`` over whole paths with the quadratic Fisher kernel
  ``(1 + u_i^T G^-1 u_j)^2``, posterior mean ``Y (K + s^2 I)^-1 z``, ``z_i = 1 + u_i^T G^-1
  u_i``, G the Fisher information estimated from the paths' scores ``u``.
* ``"bq2"`` — Bayesian quadrature, Model 2 of the same paper: a GP on the path return
  ``R(xi)`` alone with the Fisher kernel ``u_i^T G^-1 u_j``, integrated against
  ``grad P(xi)``: posterior mean ``U (K + s^2 I)^-1 y`` (the integral of the kernel against
  ``grad P`` is ``u_i`` itself).  With G estimated from the same M paths, ``K = M Pi`` for
  the projection Pi onto the scores' span, and the mean reduces exactly to the path
  REINFORCE gradient ``(1/M) sum_i R(xi_i) u_i`` (no baseline) shrunk by ``M / (M + s^2)``
  (a test checks the identity): Model 2 can only beat Monte-Carlo with a Fisher matrix
  known or estimated from other paths.

Baselines ``b(s)`` (``baseline=``): ``"mean"`` (the batch's mean return: a constant,
unbiased), ``"step"`` (the mean return-to-go at the same step ``t`` of the *other* episodes,
leave one episode out: a time-dependent baseline, independent of each episode's actions, so
unbiased; 0 at a step no other episode reached), ``"gp"`` (``V_GP(s) = E_a Q_GP(s, a)``
from the same GP: biased, it is fitted on the same actions) and ``"crossfit"`` (``V_GP``
from GPs fitted on the *other* episodes, in ``n_folds`` folds: independent of each episode's
actions, so unbiased).

The GP of Q reads ``z = [(s - mean_s) / std_s, (a - mu(s)) / std]`` — the state standardised,
the action as the exploration noise in units of the policy's std — with an ARD RBF kernel
(one length scale per state and per action dimension, the action ones bounded to
[0.3, 10] std so the fit cannot declare the action irrelevant) and standardised targets.
The report's eqs. (3)-(4) omit the ``gamma^t`` weight; without it the estimate is biased
for the discounted objective, so npml includes it (``state_discount=False``: as printed).

The exploration rule of eq. (1), ``sigma^2 = lambda var_GP(s, c(s))``, is
:meth:`GPPolicyGradient.exploration_std`; the Gibbs exploration of eq. (2) is
:class:`GibbsExplorationPolicy`.
"""

from __future__ import annotations

from numbers import Integral, Real
from typing import Any, ClassVar

import numpy as np
from sklearn.base import clone
from sklearn.gaussian_process.kernels import RBF, ConstantKernel, Product, Sum, WhiteKernel

from ..gaussian_process import SparseOnlineGPRegressor
from ..utils import check_array_arg, check_int_arg, check_scalar_arg
from ..utils._sklearn_compat import HasMethods, Interval, StrOptions
from ._base import ParamsMixin
from ._data import Transitions, returns_to_go

__all__ = [
    "GPPolicyGradient",
    "GibbsExplorationPolicy",
    "returns_to_go",
]


def _rbf_expansion(model) -> tuple[np.ndarray, np.ndarray, float, np.ndarray]:
    """``(basis, weights, amplitude, length_scales)`` of a GP mean ``sum_i w_i k(x, b_i)``.

    Needs a fitted SparseOnlineGPRegressor, or a GaussianProcessRegressor without
    ``normalize_y``, whose kernel is ``[ConstantKernel *] RBF [+ WhiteKernel]``.
    """
    k = model.kernel_
    if isinstance(k, Sum) and isinstance(k.k2, WhiteKernel):
        k = k.k1
    if isinstance(k, Product) and isinstance(k.k1, ConstantKernel) and isinstance(k.k2, RBF):
        amp, rbf = float(k.k1.constant_value), k.k2
    elif isinstance(k, RBF):
        amp, rbf = 1.0, k
    else:
        raise ValueError(
            "the closed forms (all-action gradient, GP baselines) need a Q model whose kernel "
            f"is ConstantKernel * RBF; got {k!r}."
        )
    if hasattr(model, "basis_vectors_"):
        B, w = model.basis_vectors_, np.ravel(model.alpha_)
    elif hasattr(model, "X_train_") and not getattr(model, "normalize_y", False):
        B, w = model.X_train_, np.ravel(model.alpha_)
    else:
        raise ValueError("the Q model must expose its kernel expansion (basis and weights).")
    ls = np.broadcast_to(np.asarray(rbf.length_scale, float), (B.shape[1],))
    return B, w, amp, ls


class GPPolicyGradient(ParamsMixin):
    """Likelihood-ratio policy gradients with Monte-Carlo, GP or exact action values.

    Parameters
    ----------
    estimator : {"gp", "mc", "all-action", "bq", "bq2", "oracle"}, default="gp"
        See the module docstring: eq. (4), eq. (3), the closed-form all-action gradient,
        Bayesian quadrature (Ghavamzadeh & Engel; Model 1 or 2), or a known ``q_function``.
    regressor : regressor or None, default=None
        The GP of Q (cloned per fit).  ``None``: a sparse on-line GP (Csató–Opper,
        ``capacity`` basis vectors) with ``ConstantKernel * RBF`` (ARD over state and action
        inputs) whose hyperparameters are fitted by marginal likelihood on a subsample.
    discount : float, default=0.95
    state_discount : bool, default=True
        Weight step t by ``gamma^t`` (unbiased for the discounted objective); ``False`` is
        eqs. (3)-(4) as printed.
    baseline : {None, "mean", "step", "gp", "crossfit"}, default=None
    n_folds : int, default=2
        Folds (by episode) of the cross-fitted baseline.
    reuse : bool, default=False
        §2.1's re-use of the model: keep the GP between calls and stream each new batch into
        it with ``partial_fit`` (targets standardised with the first batch's mean and
        spread; needs a regressor with ``partial_fit``).
    capacity : int, default=200
        Basis vectors of the default GP.
    action_length_scale_bounds : (float, float), default=(0.3, 10.0)
        Bounds of the default GP's action length scales, in policy stds (``0 < low <
        high``): above 10 stds Q_GP is nearly flat in the action and eq. (4) loses the
        action's signal; ``(0.3, 1.0)`` forces the GP to resolve the action within one std.
        The fit starts at 2 stds, or at 0.7 of ``high`` when that is less.
    bq_noise : float, default=0.1
        Bayesian quadrature: noise variance relative to the mean diagonal of the kernel.
    q_function : callable or None, default=None
        ``q_function(S, A, steps) -> Q`` for ``estimator="oracle"``.
    hyperparameters : {"first", "every"}, default="first"
        When the default GP learns its kernel hyperparameters: on the first fit only (then
        kept fixed, which makes later fits a single O(n m^2) pass), or on every fit.
    random_state : int, RandomState instance or None, default=0
        Seeds the default GP's hyperparameter subsample.

    Attributes
    ----------
    q_model_ : fitted regressor
        The GP of Q of the last call (estimators "gp"/"all-action", baseline "gp"; with
        baseline "crossfit" alone, the last fold's GP).
    gradient_ : ndarray of shape (n_params,)
        The last estimate (also returned by :meth:`gradient`).

    Examples
    --------
    >>> import numpy as np
    >>> from npml.rl import GPPolicyGradient, LinearGaussianPolicy, LinearQuadraticTask
    >>> task = LinearQuadraticTask()
    >>> policy = LinearGaussianPolicy([[-0.5, -0.5]], std=0.3)
    >>> S, A, R, _ = task.rollouts(policy.gain, n_episodes=10, horizon=30, action_std=0.3,
    ...                            random_state=0)
    >>> g = GPPolicyGradient("mc", baseline="mean").gradient(policy, S, A, R, 30)
    >>> g.shape
    (2,)
    """

    _parameter_constraints: ClassVar[dict] = {
        "estimator": [StrOptions({"gp", "mc", "all-action", "bq", "bq2", "oracle"})],
        "regressor": [None, HasMethods(["fit", "predict"])],
        "discount": [Interval(Real, 0, 1, closed="left")],
        "state_discount": ["boolean"],
        "baseline": [None, StrOptions({"mean", "step", "gp", "crossfit"})],
        "n_folds": [Interval(Integral, 2, None, closed="left")],
        "reuse": ["boolean"],
        "capacity": [Interval(Integral, 1, None, closed="left")],
        "action_length_scale_bounds": [tuple, list],
        "bq_noise": [Interval(Real, 0, None, closed="neither")],
        "q_function": [None, callable],
        "hyperparameters": [StrOptions({"first", "every"})],
        "random_state": ["random_state"],
    }

    def __init__(
        self,
        estimator="gp",
        *,
        regressor=None,
        discount=0.95,
        state_discount=True,
        baseline=None,
        n_folds=2,
        reuse=False,
        capacity=200,
        action_length_scale_bounds=(0.3, 10.0),
        bq_noise=0.1,
        q_function=None,
        hyperparameters="first",
        random_state=0,
    ):
        self.estimator = estimator
        self.regressor = regressor
        self.discount = discount
        self.state_discount = state_discount
        self.baseline = baseline
        self.n_folds = n_folds
        self.reuse = reuse
        self.capacity = capacity
        self.action_length_scale_bounds = action_length_scale_bounds
        self.bq_noise = bq_noise
        self.q_function = q_function
        self.hyperparameters = hyperparameters
        self.random_state = random_state

    # ------------------------------------------------------------------ the Q model
    def default_regressor(self, n_states: int, n_actions: int) -> SparseOnlineGPRegressor:
        """The default GP of Q on ``z = [standardised s, (a - mu(s)) / std]``."""
        n_states = check_int_arg(n_states, "n_states", low=1)
        n_actions = check_int_arg(n_actions, "n_actions", low=1)
        learned = self.__dict__.get("_learned_kernel")
        if learned is not None and self.hyperparameters == "first":
            kernel, noise = learned
            return SparseOnlineGPRegressor(
                kernel, alpha=noise, capacity=self.capacity, tol=1e-3, optimizer=None
            )
        lo, hi = self._action_bounds()
        bounds = np.array([(1e-2, 1e2)] * n_states + [(lo, hi)] * n_actions)
        start = float(np.clip(2.0, lo, 0.7 * hi))
        kernel = ConstantKernel(1.0, (1e-3, 1e3)) * RBF(
            np.r_[np.ones(n_states), start * np.ones(n_actions)], length_scale_bounds=bounds
        )
        return SparseOnlineGPRegressor(
            kernel,
            alpha=0.1,
            capacity=self.capacity,
            tol=1e-3,
            optimizer="fmin_l_bfgs_b",
            n_optimizer_samples=200,
            random_state=self.random_state,
        )

    def _action_bounds(self) -> tuple[float, float]:
        b = self.action_length_scale_bounds
        if not isinstance(b, (tuple, list)) or len(b) != 2:
            raise ValueError(
                f"action_length_scale_bounds must be a pair (low, high) of policy stds; got {b!r}."
            )
        lo = check_scalar_arg(b[0], "action_length_scale_bounds[0]", low=0.0, include_low=False)
        hi = check_scalar_arg(b[1], "action_length_scale_bounds[1]", low=lo, include_low=False)
        return float(lo), float(hi)

    def _inputs(self, policy, S, A, std) -> np.ndarray:
        mean, scale = self._s_scale
        sd = policy._std_for(S.shape[0], std)
        return np.hstack([(S - mean) / scale, (A - policy.mean(S)) / sd])

    def _new_model(self, d: int, p: int):
        model = self.default_regressor(d, p) if self.regressor is None else clone(self.regressor)
        if self.reuse and not hasattr(model, "partial_fit"):
            raise ValueError("reuse=True needs a regressor with partial_fit (an on-line GP).")
        return model

    def _remember(self, model) -> None:
        """Keep the default GP's learned hyperparameters (``hyperparameters="first"``)."""
        if self.regressor is None and "_learned_kernel" not in self.__dict__:
            self._learned_kernel = (model.kernel_, float(model.noise_variance_))

    def _fit_q(self, policy, S, A, G, std) -> tuple[Any, tuple[float, float]]:
        """Fit (or, with reuse, update) the GP of Q on these pairs; returns (model, y-scale)."""
        if self.reuse and hasattr(self, "q_model_"):
            Z = self._inputs(policy, S, A, std)
            mean, scale = self._q_scale
            self.q_model_.partial_fit(Z, (G - mean) / scale)
            return self.q_model_, self._q_scale
        if not (self.reuse and hasattr(self, "_s_scale")):
            self._s_scale = (S.mean(0), np.where(S.std(0) > 0, S.std(0), 1.0))
        Z = self._inputs(policy, S, A, std)
        mean, scale = float(np.mean(G)), float(np.std(G)) or 1.0
        model = self._new_model(S.shape[1], A.shape[1]).fit(Z, (G - mean) / scale)
        self._remember(model)
        return model, (mean, scale)

    @staticmethod
    def _q_values(model, yscale, Z) -> np.ndarray:
        return yscale[0] + yscale[1] * np.asarray(model.predict(Z)).ravel()

    @staticmethod
    def _integrated(model, yscale, Zs: np.ndarray, p: int, grad: bool):
        """``E_a Q_GP(s, a)`` under the policy (``grad=False``) or its derivative with respect
        to the policy mean in units of std, shape (n, p) (``grad=True``).

        With ``u = (a - mu0(s)) / std ~ N(m, I)`` and the RBF action factor
        ``exp(-|u - b|^2 / 2 l^2)``: ``E = prod_k (l_k^2 / (l_k^2 + 1))^(1/2)
        exp(-(m_k - b_k)^2 / (2 (l_k^2 + 1)))``, evaluated (with its m-derivative) at m = 0.
        """
        B, w, amp, ls = _rbf_expansion(model)
        d = Zs.shape[1]
        ls_s, ls_a = ls[:d], ls[d:]
        diff = (Zs[:, None, :] - B[None, :, :d]) / ls_s
        Ks = np.exp(-0.5 * np.einsum("nmd,nmd->nm", diff, diff))
        v = ls_a**2 + 1.0
        Ia = np.prod(np.sqrt(ls_a**2 / v)) * np.exp(-0.5 * ((B[:, d:] ** 2) / v).sum(1))
        Kw = Ks * (amp * w * Ia)[None, :]
        if not grad:
            return yscale[0] + yscale[1] * Kw.sum(1)
        return yscale[1] * Kw @ (B[:, d:] / v)

    # ------------------------------------------------------------------ the estimate
    def _data(self, data, A, R, episode_length) -> Transitions:
        if isinstance(data, Transitions):
            if A is not None or R is not None or episode_length is not None:
                raise ValueError("pass either a Transitions or the arrays S, A, R, episode_length.")
            return data
        if A is None or R is None or episode_length is None:
            raise ValueError(
                "gradient needs a Transitions, or the arrays S, A, R and episode_length."
            )
        # named as the caller passed them: data (the states S), A, R
        S = check_array_arg(data, "data", ndim=2)
        A = check_array_arg(A, "A", ndim=(1, 2), dtype=None if _is_int(A) else np.float64)
        R = check_array_arg(R, "R", ndim=1)
        L = check_int_arg(episode_length, "episode_length", low=1)
        if not (S.shape[0] == A.shape[0] == R.shape[0]) or S.shape[0] % L:
            raise ValueError(
                f"data ({S.shape[0]} rows), A ({A.shape[0]}) and R ({R.shape[0]}) must hold "
                f"whole episodes of episode_length={L} steps, one row per step."
            )
        return Transitions.from_arrays(S, A, R, episode_length=L)

    def gradient(self, policy, data, A=None, R=None, episode_length=None, *, std=None):
        """The policy-gradient estimate from the roll-outs of ``policy``.

        Parameters
        ----------
        policy : LinearGaussianPolicy, RBFNetworkPolicy or SoftmaxPolicy
            The policy that generated the roll-outs (its ``theta`` is differentiated).
        data : Transitions or array-like of shape (n, n_states)
            The roll-outs, or the states ``S`` of consecutive equal-length episodes (then
            ``A``, ``R`` and ``episode_length`` are needed too).
        A, R, episode_length : optional
            Actions (n, n_actions), rewards (n,) and the episode length, with array ``S``.
        std : array-like, optional
            Per-state exploration std used when acting (eq. 1), if not the policy's own.

        Returns
        -------
        grad : ndarray of shape (n_params,)
        """
        try:
            grad = self._gradient(policy, data, A, R, episode_length, std)
        except ValueError as exc:
            if isinstance(data, Transitions) or not str(exc).startswith("S "):
                raise
            # the policy names its input S; the caller passed it as data
            raise ValueError(f"data (the states S) do not fit the policy: {exc}") from None
        if not np.all(np.isfinite(grad)):
            raise ValueError(
                "the policy gradient is not finite: the states (data), actions A or rewards R "
                "are at a scale where the computation overflows; rescale them."
            )
        return grad

    def _gradient(self, policy, data, A, R, episode_length, std):
        self._validate_params()
        self._action_bounds()
        if not (hasattr(policy, "log_prob_gradient") and hasattr(policy, "n_params")):
            raise ValueError(
                "policy must be an npml.rl policy (LinearGaussianPolicy, RBFNetworkPolicy, "
                f"SoftmaxPolicy) with log_prob_gradient; got {type(policy).__name__}."
            )
        data = self._data(data, A, R, episode_length)
        discrete = not hasattr(policy, "mean_jacobian")
        if discrete and (
            self.estimator in ("gp", "all-action") or self.baseline in ("gp", "crossfit")
        ):
            raise ValueError(
                f"estimator={self.estimator!r} / baseline={self.baseline!r} need a Gaussian "
                "policy (continuous actions); use 'mc', 'bq' or 'bq2' with a SoftmaxPolicy."
            )
        if self.estimator == "oracle" and self.q_function is None:
            raise ValueError("estimator='oracle' needs q_function=callable(S, A, steps).")
        gamma = float(self.discount)
        S = data.states
        Aa = data.actions if data.discrete else data.actions.reshape(len(data), -1)
        G = data.returns_to_go(gamma)
        weight = data.step_discounts(gamma) if self.state_discount else np.ones(len(data))
        n_ep = data.n_episodes
        if self.estimator in ("bq", "bq2"):
            grad = self._bq(policy, data, Aa, std, model=1 if self.estimator == "bq" else 2)
            self.gradient_ = grad
            return grad
        needs_q = self.estimator in ("gp", "all-action") or self.baseline == "gp"
        if needs_q:
            model, ys = self._fit_q(policy, S, Aa, G, std)
            self.q_model_, self._q_scale = model, ys
        base = np.zeros(len(data))
        if self.baseline == "mean":
            base[:] = G.mean()
        elif self.baseline == "step":
            base = _step_baseline(data.step, data.episode_index(), G)
        elif self.baseline == "gp":
            Zs = (S - self._s_scale[0]) / self._s_scale[1]
            base = self._integrated(self.q_model_, self._q_scale, Zs, Aa.shape[1], grad=False)
        elif self.baseline == "crossfit":
            base = self._crossfit_baseline(policy, data, Aa, G, std)
        if self.estimator == "all-action":
            Zs = (S - self._s_scale[0]) / self._s_scale[1]
            dq = self._integrated(self.q_model_, self._q_scale, Zs, Aa.shape[1], grad=True)
            sd = policy._std_for(len(data), std)
            J = policy.mean_jacobian(S)
            grad = np.einsum("n,np,npk->k", weight, dq / sd, J) / n_ep
            self.gradient_ = grad
            return grad
        if self.estimator == "mc":
            Q = G
        elif self.estimator == "gp":
            Q = self._q_values(self.q_model_, self._q_scale, self._inputs(policy, S, Aa, std))
        else:
            Q = check_array_arg(
                np.ravel(self.q_function(S, Aa, data.step)),
                "q_function(S, A, steps)",
                shape=(len(data),),
            )
        score = (
            policy.log_prob_gradient(S, Aa)
            if discrete or std is None
            else policy.log_prob_gradient(S, Aa, std=std)
        )
        grad = (weight * (Q - base)) @ score / n_ep
        self.gradient_ = grad
        return grad

    def _crossfit_baseline(self, policy, data: Transitions, A, G, std) -> np.ndarray:
        """``V_GP(s_t)`` from GPs fitted on the episodes of the other folds."""
        k = int(self.n_folds)
        if data.n_episodes < k:
            raise ValueError(
                f"baseline='crossfit' needs at least n_folds={k} episodes; got {data.n_episodes}."
            )
        fold = data.episode_index() % k
        base = np.zeros(len(data))
        S = data.states
        needs_q = self.estimator in ("gp", "all-action")
        saved = {a: getattr(self, a) for a in ("_s_scale",) if needs_q and hasattr(self, a)}
        for f in range(k):
            train = fold != f
            self._s_scale = (S[train].mean(0), np.where(S[train].std(0) > 0, S[train].std(0), 1.0))
            sd = std
            if std is not None and np.ndim(std) > 0 and np.shape(std)[0] == len(data):
                sd = np.asarray(std)[train]
            Z = self._inputs(policy, S[train], A[train], sd)
            mean, scale = float(G[train].mean()), float(G[train].std()) or 1.0
            model = (
                self.default_regressor(S.shape[1], A.shape[1])
                if self.regressor is None
                else clone(self.regressor)
            ).fit(Z, (G[train] - mean) / scale)
            self._remember(model)
            Zs = (S[~train] - self._s_scale[0]) / self._s_scale[1]
            base[~train] = self._integrated(model, (mean, scale), Zs, A.shape[1], grad=False)
            last = (model, (mean, scale), self._s_scale)
        if saved:  # the main GP of Q (estimator "gp" / "all-action") stays the model of record
            self.__dict__.update(saved)
        else:  # otherwise the last fold's GP serves eq. (1) and the Gibbs policy
            self.q_model_, self._q_scale, self._s_scale = last
        return base

    def _bq(self, policy, data: Transitions, A, std, model: int = 1) -> np.ndarray:
        """Bayesian quadrature, Model 1 (quadratic Fisher kernel) or 2 (Fisher kernel)."""
        score = (
            policy.log_prob_gradient(data.states, A)
            if std is None
            else (policy.log_prob_gradient(data.states, A, std=std))
        )
        idx = data.episode_index()
        M = data.n_episodes
        U = np.zeros((M, score.shape[1]))
        np.add.at(U, idx, score)  # path scores u(xi) = sum_t grad log pi(a_t | s_t)
        Rp = data.episode_returns(float(self.discount))
        Gf = U.T @ U / M
        Gf[np.diag_indices_from(Gf)] += 1e-6 * max(np.trace(Gf) / Gf.shape[0], 1e-12)
        F = U @ np.linalg.solve(Gf, U.T)
        if model == 2:
            # GP on R(xi) with k = u^T G^-1 u': the mean gradient is U^T (K + s^2 I)^-1 y
            noise = float(self.bq_noise) * max(float(np.mean(np.diag(F))), 1e-12)
            return U.T @ np.linalg.solve(F + noise * np.eye(M), Rp)
        K = (1.0 + F) ** 2
        z = 1.0 + np.diag(F)
        noise = float(self.bq_noise) * float(np.mean(np.diag(K)))
        c = np.linalg.solve(K + noise * np.eye(M), z)
        return (Rp[:, None] * U).T @ c

    def exploration_std(self, S, A=None, scale: float = 1.0, policy=None) -> np.ndarray:
        """Eq. (1): exploration std ``sqrt(lambda var_GP(s, c(s)))`` from the last Q model.

        Parameters
        ----------
        S : array-like of shape (n, n_states)
        A : ignored
            Kept for compatibility: the GP reads the action as the deviation from the
            controller's, which is zero at ``c(s)``.
        scale : float
            lambda (> 0).
        policy : ignored

        Returns
        -------
        std : ndarray of shape (n,)
        """
        if not hasattr(self, "q_model_"):
            raise ValueError("no Q model yet: call gradient (estimator='gp') first.")
        scale = check_scalar_arg(scale, "scale", low=0.0, include_low=False)
        S = check_array_arg(np.atleast_2d(S), "S", shape=(None, self._s_scale[0].size))
        p = self.q_model_.n_features_in_ - S.shape[1]
        Z = np.hstack([(S - self._s_scale[0]) / self._s_scale[1], np.zeros((S.shape[0], p))])
        _, sd = self.q_model_.predict(Z, return_std=True)
        return np.sqrt(scale) * np.ravel(sd) * self._q_scale[1]

    def q_function_(self, policy):
        """``Q_GP(S, A)`` of the last Q model, as a callable (for eq. 2's Gibbs policy)."""
        if not hasattr(self, "q_model_"):
            raise ValueError("no Q model yet: call gradient (estimator='gp') first.")
        model, ys = self.q_model_, self._q_scale
        frozen = policy.copy()

        def q(S, A):
            S = np.atleast_2d(np.asarray(S, float))
            A = np.asarray(A, float).reshape(S.shape[0], -1)
            return self._q_values(model, ys, self._inputs(frozen, S, A, None))

        return q


class GibbsExplorationPolicy:
    """Eq. (2): explore with ``pi(a | s) ∝ exp(beta E(s, a))`` around the controller's action.

    ``E(s, a) = Q~(s, a) exp(-||a - c(s)||^2 / (2 sigma_e^2))`` with ``c(s)`` the controller
    and ``Q~`` the action-value model shifted to be non-negative over the candidate actions of
    each state: the report's multiplicative penalty assumes ``Q >= 0`` — with costs
    (``Q < 0``) it would favour the actions *farthest* from ``c(s)``.  Actions are drawn
    from a grid of ``n_candidates`` values within ``width * sigma_e`` of ``c(s)`` (one action
    dimension).  ``beta`` is an inverse temperature on ``E`` in units of the per-state range
    of ``Q`` over the grid when ``normalize=True`` (so one ``beta`` fits any reward scale).

    Parameters
    ----------
    q_model : callable
        ``q_model(S, A) -> Q`` for arrays of shapes (n, n_states), (n, 1).
    controller : array-like of shape (1, n_states), or a policy with ``mean(S)``
        ``c(s)``: a linear gain ``K`` (``c(s) = K s``) or any npml Gaussian policy.
    beta : float, default=1.0
        Inverse temperature: 0 samples the grid uniformly, large values take the argmax.
    sigma_e : float, default=0.3
    n_candidates : int, default=41
    width : float, default=3.0
    normalize : bool, default=False
        Divide ``Q~`` by its per-state range over the grid.
    """

    def __init__(
        self,
        q_model,
        controller,
        *,
        beta=1.0,
        sigma_e=0.3,
        n_candidates=41,
        width=3.0,
        normalize=False,
    ):
        if not callable(q_model):
            raise ValueError(f"q_model must be callable(S, A) -> Q; got {q_model!r}.")
        self.q_model = q_model
        if hasattr(controller, "log_prob_gradient"):  # an npml policy (arrays have .mean too)
            if getattr(controller, "n_actions", 1) != 1:
                raise ValueError("GibbsExplorationPolicy supports one action dimension.")
            self.controller = controller
            self.gain = None
        else:
            gain = check_array_arg(np.atleast_2d(controller), "gain", ndim=2)
            if gain.shape[0] != 1:
                raise ValueError("GibbsExplorationPolicy supports one action dimension.")
            self.gain = gain
            self.controller = None
        self.beta = check_scalar_arg(beta, "beta", low=0.0)
        self.sigma_e = check_scalar_arg(sigma_e, "sigma_e", low=0.0, include_low=False)
        self.n_candidates = check_int_arg(n_candidates, "n_candidates", low=2)
        self.width = check_scalar_arg(width, "width", low=0.0, include_low=False)
        self.normalize = bool(normalize)

    def _c(self, S) -> np.ndarray:
        if self.controller is not None:
            return np.asarray(self.controller.mean(S), float).reshape(-1)
        if S.shape[1] != self.gain.shape[1]:
            raise ValueError(
                f"S must have {self.gain.shape[1]} columns (the gain's); got shape {S.shape}."
            )
        return S @ self.gain[0]

    def candidates(self, S) -> tuple[np.ndarray, np.ndarray]:
        """Candidate actions (n, n_candidates) and their probabilities (n, n_candidates)."""
        S = check_array_arg(np.atleast_2d(S), "S", ndim=2)
        c = self._c(S)
        offsets = np.linspace(-self.width, self.width, self.n_candidates) * self.sigma_e
        A = c[:, None] + offsets[None, :]
        n, m = A.shape
        Q = np.asarray(self.q_model(np.repeat(S, m, axis=0), A.reshape(-1, 1)), float)
        if Q.size != n * m or not np.all(np.isfinite(Q)):
            raise ValueError(
                "q_model must return one finite value per (state, action) pair; got "
                + (
                    "non-finite values at these states S (check the scale of S and the model)"
                    if Q.size == n * m
                    else f"{Q.size} values for {n * m}"
                )
                + "."
            )
        Q = Q.reshape(n, m)
        Q = Q - Q.min(axis=1, keepdims=True)  # the shift that eq. (2) needs (Q >= 0)
        if self.normalize:
            Q = Q / np.maximum(Q.max(axis=1, keepdims=True), 1e-300)
        E = Q * np.exp(-0.5 * (offsets / self.sigma_e) ** 2)[None, :]
        logits = self.beta * E
        logits -= logits.max(axis=1, keepdims=True)
        P = np.exp(logits)
        return A, P / P.sum(axis=1, keepdims=True)

    def sample(self, S, random_state=None) -> np.ndarray:
        """One action per state, shape (n, 1)."""
        rng = (
            random_state
            if isinstance(random_state, np.random.Generator)
            else np.random.default_rng(random_state)
        )
        A, P = self.candidates(S)
        u = rng.random((A.shape[0], 1))
        j = np.minimum((P.cumsum(axis=1) < u).sum(axis=1), A.shape[1] - 1)
        return A[np.arange(A.shape[0]), j][:, None]


def _is_int(A) -> bool:
    # discrete (SoftmaxPolicy) actions stay integer indices
    return np.asarray(A).dtype.kind in "iu"


def _step_baseline(step: np.ndarray, episode: np.ndarray, G: np.ndarray) -> np.ndarray:
    """Leave-one-episode-out mean of the returns-to-go ``G`` at each sample's step, shape
    (n,): for a sample of episode ``i`` at step ``t``, the mean of ``G`` over the other
    episodes' samples at step ``t`` (0 where no other episode reached ``t``)."""
    H = int(step.max()) + 1
    total = np.bincount(step, G, minlength=H)
    count = np.bincount(step, minlength=H)
    # an episode visits each step once, so leaving it out removes one sample and its G
    others = count[step] - 1
    return np.where(others > 0, (total[step] - G) / np.maximum(others, 1), 0.0)
