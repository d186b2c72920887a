"""Ready-made learning set-ups on gymnasium tasks: the workloads of ``bench/bench_rl*.py``.

Each task names an environment, a policy that suits it, a step budget and the return that
counts as solved; each method names an estimator and an exploration rule of
:class:`~npml.rl.PolicyGradientLearner`.  The benchmark scripts and the report page use
these, so the numbers on the page come from the code a user can run::

    from npml.rl.tasks import make_learner
    learner = make_learner("pendulum-swingup", "gp-baseline", seed=0).learn(40_000)
    learner.history_["mean_return"]

Tasks: ``"pendulum-swingup"`` (``npml/PendulumSwingUp-v0``: Pendulum-v1 started hanging
down, solved at -200), ``"mountaincar"`` (``MountainCarContinuous-v0``, solved at 90),
``"cartpole"`` (``CartPole-v1``, discrete actions, solved at 475), ``"lq"``
(``npml/LinearQuadratic-v0``, the oracle).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ._learner import PolicyGradientLearner
from ._policies import LinearGaussianPolicy, RBFFeatures, SoftmaxPolicy
from ._policy_gradient import GPPolicyGradient

__all__ = ["METHODS", "TASKS", "TaskSetup", "first_step_reaching", "make_learner"]


@dataclass(frozen=True)
class TaskSetup:
    """A task of the benchmark: environment id, budget, threshold and policy settings."""

    env_id: str
    total_steps: int
    solved_at: float
    episodes_per_iter: int
    discrete: bool = False
    learning_rate: float = 0.05
    discount: float = 0.99

    def make_policy(self):
        """A fresh policy suited to the task (zero weights: no prior knowledge)."""
        if self.env_id == "npml/PendulumSwingUp-v0":
            # observations (cos theta, sin theta, theta_dot): a 5 x 5 x 7 RBF grid; a wide
            # exploration std (the torque limit is 2) learned fastest of {0.5, 1, 2}
            f = RBFFeatures.grid([-1, -1, -8], [1, 1, 8], [5, 5, 7], overlap=1.0)
            return LinearGaussianPolicy(np.zeros((1, f.n_features)), std=2.0, features=f)
        if self.env_id == "MountainCarContinuous-v0":
            f = RBFFeatures.grid([-1.2, -0.07], [0.6, 0.07], [6, 6], overlap=1.0)
            return LinearGaussianPolicy(np.zeros((1, f.n_features)), std=0.7, features=f)
        if self.env_id == "CartPole-v1":
            return SoftmaxPolicy(2, 5, features=_with_bias)
        if self.env_id == "npml/LinearQuadratic-v0":
            return LinearGaussianPolicy(np.array([[-0.2, -0.2]]), std=0.3)
        raise ValueError(f"no policy set-up for {self.env_id!r}")


def _with_bias(S):
    S = np.atleast_2d(S)
    return np.hstack([S, np.ones((S.shape[0], 1))])


TASKS: dict[str, TaskSetup] = {
    "pendulum-swingup": TaskSetup(
        "npml/PendulumSwingUp-v0", 40_000, -200.0, 10, learning_rate=0.02, discount=0.98
    ),
    "mountaincar": TaskSetup(
        "MountainCarContinuous-v0", 60_000, 90.0, 3, learning_rate=0.05, discount=0.99
    ),
    "cartpole": TaskSetup(
        "CartPole-v1", 50_000, 475.0, 10, discrete=True, learning_rate=0.05, discount=0.99
    ),
    "lq": TaskSetup(
        "npml/LinearQuadratic-v0", 6_000, float("nan"), 10, learning_rate=0.05, discount=0.95
    ),
}

#: method -> (GPPolicyGradient arguments, exploration rule)
METHODS: dict[str, tuple[dict, str]] = {
    "mc": ({"estimator": "mc", "baseline": "mean"}, "fixed"),
    "gp": ({"estimator": "gp"}, "fixed"),
    "gp-baseline": ({"estimator": "mc", "baseline": "crossfit"}, "fixed"),
    "gp-variance": ({"estimator": "mc", "baseline": "crossfit"}, "gp-variance"),
    "gibbs": ({"estimator": "all-action"}, "gibbs"),
    "all-action": ({"estimator": "all-action"}, "fixed"),
    "bq": ({"estimator": "bq"}, "fixed"),
}

#: Methods that need a Gaussian (continuous-action) policy.
GAUSSIAN_ONLY = frozenset({"gp", "gp-baseline", "gp-variance", "gibbs", "all-action"})


def make_learner(task: str, method: str, seed: int, *, capacity: int = 100):
    """A :class:`~npml.rl.PolicyGradientLearner` for ``task`` and ``method``.

    Parameters
    ----------
    task : str
        A key of :data:`TASKS`.
    method : str
        A key of :data:`METHODS`.
    seed : int
    capacity : int, default=100
        Basis vectors of the GP of Q.

    Returns
    -------
    PolicyGradientLearner
    """
    if task not in TASKS:
        raise ValueError(f"task={task!r} is unknown; choose one of {sorted(TASKS)}.")
    if method not in METHODS:
        raise ValueError(f"method={method!r} is unknown; choose one of {sorted(METHODS)}.")
    setup = TASKS[task]
    if setup.discrete and method in GAUSSIAN_ONLY:
        raise ValueError(f"method {method!r} needs continuous actions; {task} has discrete ones.")
    kwargs, exploration = METHODS[method]
    est = GPPolicyGradient(discount=setup.discount, capacity=capacity, random_state=seed, **kwargs)
    return PolicyGradientLearner(
        setup.env_id,
        setup.make_policy(),
        estimator=est,
        exploration=exploration,
        episodes_per_iter=setup.episodes_per_iter,
        learning_rate=setup.learning_rate,
        random_state=seed,
    )


def first_step_reaching(steps, returns, threshold: float, window: int = 1):
    """The first environment step at which the mean of the last ``window`` returns reaches
    ``threshold``, or ``None`` if it never does.

    Parameters
    ----------
    steps, returns : array-like of shape (n,)
        A learning curve (cumulative steps, return at that point).
    threshold : float
    window : int, default=1
    """
    steps = np.asarray(steps, float)
    returns = np.asarray(returns, float)
    if returns.size == 0:
        return None
    w = max(1, int(window))
    run = np.convolve(returns, np.ones(w) / w, mode="full")[: returns.size]
    run[: w - 1] = -np.inf
    hit = np.flatnonzero(run >= threshold)
    return None if hit.size == 0 else int(steps[hit[0]])
