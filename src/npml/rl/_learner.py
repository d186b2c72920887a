"""The policy-search loop on a gymnasium environment (report §2.2 in use).

:class:`PolicyGradientLearner` alternates roll-outs and gradient steps:

1. collect ``episodes_per_iter`` episodes with the current policy and the chosen
   exploration — ``"fixed"`` (the policy's own std), ``"gp-variance"`` (eq. 1: the std of
   each state from the GP of Q, ``sqrt(lambda var_GP(s, c(s)))``, clipped to
   ``[min_std, max_std]``) or ``"gibbs"`` (eq. 2: actions drawn from the Gibbs policy
   around the controller's action, guided by the last GP of Q);
2. estimate the gradient with a :class:`~npml.rl.GPPolicyGradient`;
3. take an Adam step on ``theta`` (scale-free steps, the same settings on every task).

``learn(total_steps)`` returns ``self`` and records the learning curve (environment steps,
mean undiscounted episode return of each batch) in ``history_``.  With the Gibbs policy the
actions are not drawn from the Gaussian policy, so the likelihood-ratio estimators do not
apply: the gradient is then the all-action one (the Gaussian integrated against the GP of
Q, which needs no on-policy actions).
"""

from __future__ import annotations

from numbers import Integral, Real
from typing import ClassVar

import numpy as np
from sklearn.base import clone
from sklearn.utils import check_random_state

from ..utils import check_int_arg
from ..utils._sklearn_compat import HasMethods, Interval, StrOptions
from ._base import ParamsMixin
from ._data import Transitions, collect_rollouts
from ._policy_gradient import GibbsExplorationPolicy, GPPolicyGradient

__all__ = ["PolicyGradientLearner"]


class _Exploring:
    """The behaviour policy of one iteration (a policy with per-state std or Gibbs)."""

    def __init__(self, learner, policy, estimator):
        self.learner, self.policy, self.estimator = learner, policy, estimator

    def sample(self, S, random_state=None):
        lr = self.learner
        if lr.exploration == "fixed" or not hasattr(self.estimator, "q_model_"):
            return self.policy.sample(S, random_state)
        if lr.exploration == "gp-variance":
            return self.policy.sample(S, random_state, std=self.std(S))
        gibbs = GibbsExplorationPolicy(
            self.estimator.q_function_(self.policy),
            self.policy,
            beta=lr.gibbs_beta,
            sigma_e=float(np.mean(self.policy.std_)),
            n_candidates=21,
            normalize=True,
        )
        return gibbs.sample(S, random_state)

    def std(self, S):
        lr = self.learner
        sd = self.estimator.exploration_std(S)
        # lambda of eq. (1) chosen scale-free: on the last batch's states the mean std equals
        # the policy's own (times exploration_scale), so eq. (1) redistributes exploration
        # towards uncertain states rather than changing its overall amount
        ref = getattr(lr, "_sd_reference", None) or float(np.mean(sd)) or 1.0
        base = float(np.mean(self.policy.std_)) * lr.exploration_scale
        return np.clip(base * sd / ref, lr.min_std, lr.max_std)[:, None]


class PolicyGradientLearner(ParamsMixin):
    """Policy-gradient learning on a gymnasium environment with GP-based estimators.

    Parameters
    ----------
    env : gymnasium.Env, vector env or str
        The task (an id is made with ``gymnasium.make``).
    policy : LinearGaussianPolicy, RBFNetworkPolicy or SoftmaxPolicy
        The initial policy (copied; the learned one is ``policy_``).
    estimator : GPPolicyGradient or None, default=None
        ``None``: ``GPPolicyGradient("mc", baseline="mean")``.
    exploration : {"fixed", "gp-variance", "gibbs"}, default="fixed"
    exploration_scale : float, default=1.0
        Eq. (1)'s lambda, scale-free: the eq. (1) std of each state is
        ``exploration_scale * policy std * sd_GP(s) / mean sd_GP`` (mean over the previous
        batch's states), so on average it explores as much as the policy's own std.
    min_std, max_std : float, default=0.05, 2.0
        Bounds of the eq. (1) exploration std.
    gibbs_beta : float, default=5.0
        Inverse temperature of eq. (2) (on Q normalised per state).
    episodes_per_iter : int, default=10
    learning_rate : float, default=0.05
        Adam step size on ``theta``.
    reset_hook : callable or None, default=None
        ``on_reset`` of :func:`~npml.rl.collect_rollouts`.
    random_state : int, RandomState instance or None, default=None

    Attributes
    ----------
    policy_ : the learned policy
    history_ : dict of lists
        ``steps`` (environment steps so far), ``mean_return`` (mean undiscounted return of
        the iteration's episodes), ``grad_norm``.
    n_steps_ : int
    """

    _parameter_constraints: ClassVar[dict] = {
        "env": "no_validation",
        "policy": [HasMethods(["sample", "log_prob_gradient"])],
        "estimator": [None, HasMethods(["gradient"])],
        "exploration": [StrOptions({"fixed", "gp-variance", "gibbs"})],
        "exploration_scale": [Interval(Real, 0, None, closed="neither")],
        "min_std": [Interval(Real, 0, None, closed="neither")],
        "max_std": [Interval(Real, 0, None, closed="neither")],
        "gibbs_beta": [Interval(Real, 0, None, closed="left")],
        "episodes_per_iter": [Interval(Integral, 1, None, closed="left")],
        "learning_rate": [Interval(Real, 0, None, closed="neither")],
        "reset_hook": [None, callable],
        "random_state": ["random_state"],
    }

    def __init__(
        self,
        env,
        policy,
        *,
        estimator=None,
        exploration="fixed",
        exploration_scale=1.0,
        min_std=0.05,
        max_std=2.0,
        gibbs_beta=5.0,
        episodes_per_iter=10,
        learning_rate=0.05,
        reset_hook=None,
        random_state=None,
    ):
        self.env = env
        self.policy = policy
        self.estimator = estimator
        self.exploration = exploration
        self.exploration_scale = exploration_scale
        self.min_std = min_std
        self.max_std = max_std
        self.gibbs_beta = gibbs_beta
        self.episodes_per_iter = episodes_per_iter
        self.learning_rate = learning_rate
        self.reset_hook = reset_hook
        self.random_state = random_state

    def learn(self, total_steps: int):
        """Learn for about ``total_steps`` environment steps (whole iterations).

        Returns
        -------
        self
        """
        self._validate_params()
        total_steps = check_int_arg(total_steps, "total_steps", low=1)
        if self.exploration != "fixed" and not hasattr(self.policy, "mean_jacobian"):
            raise ValueError("GP-guided exploration needs a Gaussian policy.")
        rs = check_random_state(self.random_state)
        rng = np.random.default_rng(rs.randint(2**31))
        if not hasattr(self, "policy_"):
            self.policy_ = self.policy.copy()
            self.history_ = {"steps": [], "mean_return": [], "grad_norm": []}
            self.n_steps_ = 0
            self._adam = (np.zeros(self.policy_.n_params), np.zeros(self.policy_.n_params), 0)
            est = (
                GPPolicyGradient("mc", baseline="mean")
                if self.estimator is None
                else clone(self.estimator)
            )
            if self.exploration == "gibbs" and est.estimator not in ("all-action",):
                est.set_params(estimator="all-action")
            self.estimator_ = est
        env = self.env
        if isinstance(env, str):
            import gymnasium as gym

            from .. import envs  # noqa: F401

            env = gym.make(env)
        goal = self.n_steps_ + int(total_steps)
        while self.n_steps_ < goal:
            behaviour = _Exploring(self, self.policy_, self.estimator_)
            data = collect_rollouts(
                env,
                behaviour,
                n_episodes=int(self.episodes_per_iter),
                random_state=rng,
                on_reset=self.reset_hook,
            )
            std = None
            if self.exploration == "gp-variance" and hasattr(self.estimator_, "q_model_"):
                std = behaviour.std(data.states)
            grad = self.estimator_.gradient(self.policy_, data, std=std)
            if self.exploration == "gp-variance":
                self._sd_reference = float(np.mean(self.estimator_.exploration_std(data.states)))
            self._step(grad)
            self.n_steps_ += len(data)
            self.history_["steps"].append(self.n_steps_)
            self.history_["mean_return"].append(float(data.episode_returns(1.0).mean()))
            self.history_["grad_norm"].append(float(np.linalg.norm(grad)))
        return self

    def _step(self, grad: np.ndarray) -> None:
        m, v, t = self._adam
        t += 1
        b1, b2 = 0.9, 0.999
        m = b1 * m + (1 - b1) * grad
        v = b2 * v + (1 - b2) * grad**2
        step = self.learning_rate * (m / (1 - b1**t)) / (np.sqrt(v / (1 - b2**t)) + 1e-8)
        self.policy_.theta = self.policy_.theta + step  # ascent: J is maximised
        self._adam = (m, v, t)

    def evaluate(self, n_episodes: int = 10, *, random_state=None, deterministic=True) -> float:
        """Mean undiscounted return of the learned policy (its mean action if deterministic)."""
        pol = self.policy_

        def act(S, rng):
            return pol.mean(S) if deterministic else pol.sample(S, rng)

        data: Transitions = collect_rollouts(
            self.env,
            act,
            n_episodes=n_episodes,
            random_state=random_state,
            on_reset=self.reset_hook,
        )
        return float(data.episode_returns(1.0).mean())
