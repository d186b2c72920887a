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
``"cartpole"`` (``CartPole-v1``, discrete actions, solved at 475), ``"wam-reach"``
(``npml/WAMReach-v0``, the simulated Barrett WAM bringing its flange to a random target with
joint torques; "solved" at -10, twice the return of a hand-tuned Jacobian-transpose PD
controller, :func:`wam_reach_reference`), ``"lq"`` (``npml/LinearQuadratic-v0``, the oracle).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from ._learner import PolicyGradientLearner
from ._policies import LinearGaussianPolicy, RBFFeatures, SoftmaxPolicy
from ._policy_gradient import GPPolicyGradient

__all__ = [
    "METHODS",
    "TASKS",
    "ReachFeatures",
    "TaskSetup",
    "first_step_reaching",
    "make_learner",
    "wam_reach_reference",
]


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
        if self.env_id == "npml/WAMReach-v0":
            # torques along J(q)^T (target - flange): the policy class holds the Jacobian-
            # transpose P controller; a small std (2% of the torque limits: random torques at
            # 100 Hz push the undamped arm away, -55 at std 0.02 and -85 at 0.05 against -47
            # for zero torque); joint-velocity features made learning worse (their gradient
            # is mostly noise at this batch size)
            f = ReachFeatures()
            return LinearGaussianPolicy(np.zeros((7, f.n_features)), std=0.02, features=f)
        if self.env_id == "npml/LinearQuadratic-v0":
            return LinearGaussianPolicy(np.array([[-0.2, -0.2]]), std=0.3)
        raise ValueError(f"no policy set-up for {self.env_id!r}")


def _with_bias(S):
    S = np.atleast_2d(S)
    return np.hstack([S, np.ones((S.shape[0], 1))])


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


def wam_reach_reference(n_episodes: int = 10, *, kp: float = 400.0, kd: float = 5.0) -> dict:
    """Returns on ``npml/WAMReach-v0`` of two fixed controllers: the oracle of the WAM task.

    ``"pd"``: the Jacobian-transpose PD controller ``tau = J^T kp e - kd qd`` (hand-tuned);
    ``"zero"``: zero torque (the gravity-compensated arm holds still).  Episodes seeded
    ``0 .. n_episodes - 1``.

    Returns
    -------
    dict
        ``{"pd": mean return, "zero": mean return, "pd_final_distance": mean final distance
        (m)}``.
    """
    import gymnasium as gym

    from .. import envs  # noqa: F401  (registers npml/WAMReach-v0)

    env = gym.make("npml/WAMReach-v0")
    sim = env.unwrapped.sim
    lim = sim.torque_limits
    out = {"pd": [], "zero": [], "pd_final_distance": []}
    for rule in ("pd", "zero"):
        for seed in range(int(n_episodes)):
            obs, _ = env.reset(seed=seed)
            total, done, info = 0.0, False, {}
            while not done:
                if rule == "pd":
                    tau = sim.ee_jacobian().T @ (kp * (obs[17:20] - obs[14:17])) - kd * obs[7:14]
                    a = np.clip(tau / lim, -1.0, 1.0)
                else:
                    a = np.zeros(7)
                obs, r, term, trunc, info = env.step(a)
                total += float(r)
                done = term or trunc
            out[rule].append(total)
            if rule == "pd":
                out["pd_final_distance"].append(info["distance"])
    env.close()
    return {k: float(np.mean(v)) for k, v in out.items()}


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
    "wam-reach": TaskSetup(
        # learning rate: 0.002 kept every seed stable (3 of 3; 0.005 diverged on 2 of 5)
        "npml/WAMReach-v0",
        150_000,
        -10.0,
        10,
        learning_rate=0.002,
        discount=0.98,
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
