"""Report reproduction, section ``rl``: policy-gradient accuracy off the linear-quadratic task.

* ``pg-variance-gym`` (§2.2.2, eqs. 3-4): the gradient estimators of ``pg-variance`` on
  gymnasium tasks (Pendulum swing-up, MountainCarContinuous) with a fixed policy of the class
  the learning curves use, against a large-sample Monte-Carlo reference gradient (no closed
  form exists there): mean squared error, angle, variance and paired bias by number of
  roll-outs, over many repetitions.

The reference is eq. (3) with a per-step mean baseline cross-fitted between two halves of
the episodes (independent of each episode's actions, so unbiased), from thousands of
episodes; its own standard error comes from batch means and is shown on the page as the
floor it puts under every measured MSE.  :func:`mc_reference` is checked against the
closed-form gradient of :class:`~npml.rl.LinearQuadraticTask` in the tests.

A negative finding must survive its own oracle, so beside eq. (4) with the fitted GP stand
eq. (4) with the exact Q -- :func:`nested_returns`: K nested roll-outs from each sampled
(state, action) pair of the batch, through numpy copies of the environments' dynamics
(:func:`batch_simulator`, checked step for step against gymnasium, and against the closed
form of the linear-quadratic task) -- with its 1/K noise subtracted for the K -> infinity
limit, and the obvious variant: the GP's action length scale bounded by one policy std, so
that Q_GP cannot ignore the action.  The verdict on eq. (4) reads the oracle: where even the
exact Q does not (nearly) halve eq. (3)'s variance, the task cannot show the effect.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ..rl import GPPolicyGradient, Transitions
from ._common_rl import _PG_ROWS, _pg_stats, _reinforce, experiment
from ._registry import Comparison, Context, Result, Table

_EXTRA_ROWS = {
    "mc-step": "Monte-Carlo, cross-fitted per-step mean baseline (the reference's estimator)",
    "gp-a1": "GP action values, action length scale at most 1 policy std (eq. 4, variant)",
}

#: estimator key -> label, computed at every roll-out count: pg-variance's rows less the
#: closed-form oracle (none here), plus the reference's own estimator at the same number of
#: roll-outs and eq. (4) with a GP that cannot ignore the action
_ROWS = {
    k: _PG_ROWS.get(k) or _EXTRA_ROWS[k]
    for k in (
        "mc",
        "mc-mean",
        "mc-step",
        "reinforce",
        "gp",
        "gp-a1",
        "gp-cf",
        "mc-cf",
        "all-action",
        "bq",
        "bq2",
    )
}

#: nested roll-outs per (state, action) pair of the oracle rows: the first K of the largest
#: number's roll-outs make each smaller row, so the rows share their noise
_ORACLE_K = (4, 16)
_ORACLE_ROWS = {
    f"oracle-mc-{k}": f"exact Q by {k} nested roll-outs per pair (eq. 4, ideal)" for k in _ORACLE_K
}
_ORACLE_INF = "exact Q, nested noise subtracted (K → ∞; variance only)"

_SHORT = {
    "gp": "eq. (4)",
    "gp-a1": "eq. (4), action length scale ≤ 1 std",
    "gp-cf": "eq. (4) with a cross-fitted GP baseline",
    "mc-cf": "eq. (3) with a cross-fitted GP baseline",
    "all-action": "all-action",
}

#: task -> set-up: npml.rl.tasks key, horizon (steps), the hand-chosen mean action the
#: fixed policy is fitted to, the box its features are fitted on, and whether episodes all
#: last the horizon (then a vectorised environment collects them without bias)
_TASKS = {
    "Pendulum-v1": {
        "setup": "pendulum-swingup",
        "horizon": 100,
        "controller": "1.5 tanh(θ̇): pump energy along the angular velocity",
        "fixed_length": True,
    },
    "MountainCarContinuous-v0": {
        "setup": "mountaincar",
        "horizon": 200,
        "controller": "0.8 tanh(v / 0.01): push along the velocity",
        "fixed_length": False,
    },
}


#: exploration stds of the exact-Q sweep (beside the task's own, 2 and 0.7: the learning
#: curves'), and its batches per std (quick: the first std, the main table's repetitions):
#: a variance ratio from 12 batches spreads by about +-0.3 (LQ task, tests)
_SWEEP_STDS = {
    "Pendulum-v1": (0.25, 1.0, 4.0),
    "MountainCarContinuous-v0": (0.1, 1.5, 3.0),
}
_SWEEP_REPS = 24


def _controller(task: str, S: np.ndarray) -> np.ndarray:
    if task == "Pendulum-v1":  # observations (cos θ, sin θ, θ̇); torque limit 2
        return 1.5 * np.tanh(S[:, 2:3])
    return 0.8 * np.tanh(S[:, 1:2] / 0.01)  # (position, velocity); force limit 1


def _state_grid(task: str) -> np.ndarray:
    if task == "Pendulum-v1":
        th, v = np.meshgrid(np.linspace(-np.pi, np.pi, 41), np.linspace(-8, 8, 41))
        th, v = th.ravel(), v.ravel()
        return np.c_[np.cos(th), np.sin(th), v]
    x, v = np.meshgrid(np.linspace(-1.2, 0.6, 41), np.linspace(-0.07, 0.07, 41))
    return np.c_[x.ravel(), v.ravel()]


def fixed_policy(task: str):
    """The fixed policy of ``task``: the learning curves' policy class (``npml.rl.tasks``),
    its mean fitted by ridge regression on a state grid to a hand-chosen controller, with the
    task's exploration std.  Deterministic."""
    from ..rl.tasks import TASKS

    policy = TASKS[_TASKS[task]["setup"]].make_policy()
    S = _state_grid(task)
    Phi = policy.phi(S)
    W = np.linalg.solve(Phi.T @ Phi + 1e-3 * np.eye(Phi.shape[1]), Phi.T @ _controller(task, S))
    policy.gain = W.T.copy()
    return policy


def collect(
    env_id: str,
    horizon: int,
    policy,
    n_episodes: int,
    rng,
    *,
    fixed_length: bool,
    env_kwargs: dict | None = None,
):
    """``n_episodes`` episodes of at most ``horizon`` steps through gymnasium.

    Episodes that all run to the horizon are collected by a vectorised environment (copies
    stepped together); otherwise by one environment, episode after episode: taking the first
    ``n`` episodes to finish from copies run together would favour the short ones.
    ``env_kwargs`` go to ``gymnasium.make``.
    """
    import gymnasium as gym

    import npml.envs  # noqa: F401  (registers npml/...)

    from ..rl import collect_rollouts

    def limited(env):
        return gym.wrappers.TimeLimit(env.unwrapped, horizon)

    kw = dict(env_kwargs or {})
    if fixed_length:
        env = gym.make_vec(
            env_id,
            num_envs=min(n_episodes, 50),
            vectorization_mode="sync",
            wrappers=[limited],
            **kw,
        )
    else:
        env = limited(gym.make(env_id, **kw))
    try:
        return collect_rollouts(env, policy, n_episodes=n_episodes, random_state=rng)
    finally:
        env.close()


# ---------------------------------------------------------------------------- the oracle
# Eq. (4) with the exact Q needs Q(s_t, a_t) at every sampled pair of a batch: K nested
# roll-outs from that very state, the action a_t first, then the fixed policy to the
# horizon.  That is n H K (H + 1) / 2 environment steps per batch, so the dynamics are
# stepped here in numpy, all nested roll-outs of a batch together, with gymnasium's own
# arithmetic (float32 actions; MountainCar's float32 state): checked step for step against
# the gymnasium environments in the tests.


class _PendulumSim:
    """Pendulum-v1 (and npml/PendulumSwingUp-v0) dynamics on many states at once.

    The state is ``(theta, theta_dot)`` (float64, as gymnasium keeps it); the observation
    ``(cos theta, sin theta, theta_dot)`` in float32 maps back to it to float32 rounding
    (``theta = atan2(sin, cos)``, modulo 2 pi, which the dynamics do not see: about 1e-7 rad
    and 1e-6 rad/s).
    """

    def __init__(self, env):
        u = env.unwrapped
        self.g, self.m, self.l, self.dt = u.g, u.m, u.l, u.dt
        self.max_speed, self.max_torque = u.max_speed, u.max_torque

    @staticmethod
    def state(S: np.ndarray) -> np.ndarray:
        S = np.asarray(S, float)
        return np.c_[np.arctan2(S[:, 1], S[:, 0]), S[:, 2]]

    @staticmethod
    def observe(X: np.ndarray) -> np.ndarray:
        th = X[:, 0]
        obs = np.stack([np.cos(th), np.sin(th), X[:, 1]], 1).astype(np.float32)
        return obs.astype(float)

    def step(self, X, A, rng=None):
        th, thdot = X[:, 0], X[:, 1]
        u = np.clip(np.asarray(A)[:, 0].astype(np.float32), -self.max_torque, self.max_torque)
        g, m, l, dt = self.g, self.m, self.l, self.dt
        costs = ((th + np.pi) % (2 * np.pi) - np.pi) ** 2 + 0.1 * thdot**2 + 0.001 * (u**2)
        newthdot = thdot + (3 * g / (2 * l) * np.sin(th) + 3.0 / (m * l**2) * u) * dt
        newthdot = np.clip(newthdot, -self.max_speed, self.max_speed)
        Xn = np.stack([th + newthdot * dt, newthdot], 1)
        return Xn, self.observe(Xn), -np.asarray(costs, float), np.zeros(len(X), bool)


class _MountainCarSim:
    """MountainCarContinuous-v0 dynamics on many states at once, in gymnasium's float32.

    The state is the observation ``(position, velocity)`` (float32 after the first step;
    the reset state is float64, so at step 0 the observation rounds it, by at most 3e-8).
    Gymnasium's scalar code mixes float32 and Python floats: a clipped force is a Python
    float, so its term is summed in float64 before rounding; an unclipped one in float32.
    """

    def __init__(self, env):
        u = env.unwrapped
        self.lo_a, self.hi_a = u.min_action, u.max_action
        self.lo_x, self.hi_x, self.max_speed = u.min_position, u.max_position, u.max_speed
        self.goal_x, self.goal_v, self.power = u.goal_position, u.goal_velocity, u.power

    @staticmethod
    def state(S: np.ndarray) -> np.ndarray:
        return np.asarray(S, float).astype(np.float32)

    @staticmethod
    def observe(X: np.ndarray) -> np.ndarray:
        return X.astype(float)

    def step(self, X, A, rng=None):
        pos, vel = X[:, 0], X[:, 1]
        a = np.asarray(A)[:, 0].astype(np.float32)
        hill = 0.0025 * np.cos((3 * pos).astype(float))
        clipped = (a < self.lo_a) | (a > self.hi_a)
        free = a * self.power - hill.astype(np.float32)
        bound = (np.where(a > self.hi_a, self.hi_a, self.lo_a) * self.power - hill).astype(
            np.float32
        )
        vel = np.clip(vel + np.where(clipped, bound, free), -self.max_speed, self.max_speed)
        pos = np.clip(pos + vel, self.lo_x, self.hi_x)
        vel = np.where((pos == np.float32(self.lo_x)) & (vel < 0), np.float32(0), vel)
        term = (pos >= self.goal_x) & (vel >= self.goal_v)
        reward = np.where(term, 100.0, 0.0) - a.astype(float) ** 2 * 0.1
        Xn = np.stack([pos, vel], 1).astype(np.float32)
        return Xn, self.observe(Xn), reward, term


class _LinearQuadraticSim:
    """npml/LinearQuadratic-v0 on many states at once (the state is the observation)."""

    def __init__(self, env):
        self.task = env.unwrapped.task
        self.bound = np.asarray(env.unwrapped.action_space.high, float)

    @staticmethod
    def state(S: np.ndarray) -> np.ndarray:
        return np.array(S, float)

    @staticmethod
    def observe(X: np.ndarray) -> np.ndarray:
        return X

    def step(self, X, A, rng):
        t = self.task
        a = np.clip(np.asarray(A, float), -self.bound, self.bound)
        r = -(np.einsum("ni,ij,nj->n", X, t.Q, X) + np.einsum("ni,ij,nj->n", a, t.R, a))
        if t.reward_noise_std:
            r = r + t.reward_noise_std * rng.standard_normal(len(X))
        Xn = X @ t.A.T + a @ t.B.T + t.noise_std * rng.standard_normal(X.shape)
        return Xn, Xn, r, np.zeros(len(X), bool)


def batch_simulator(env_id: str, env_kwargs: dict | None = None):
    """The numpy simulator of ``env_id`` (Pendulum, MountainCarContinuous, LinearQuadratic),
    made with ``env_kwargs`` as ``gymnasium.make`` would."""
    import gymnasium as gym

    import npml.envs  # noqa: F401  (registers npml/...)

    env = gym.make(env_id, **dict(env_kwargs or {}))
    try:
        name = type(env.unwrapped).__name__
        sims = {
            "PendulumEnv": _PendulumSim,
            "PendulumSwingUpEnv": _PendulumSim,
            "Continuous_MountainCarEnv": _MountainCarSim,
            "LinearQuadraticEnv": _LinearQuadraticSim,
        }
        if name not in sims:
            raise ValueError(f"no batch simulator for {env_id!r} ({name})")
        return sims[name](env)
    finally:
        env.close()


def _grid_axes(centers: np.ndarray) -> list[np.ndarray] | None:
    """The axes of ``centers`` if they are a full grid in ``meshgrid(indexing="ij")``
    order (as :meth:`RBFFeatures.grid` lays them), else None."""
    axes = [np.unique(centers[:, d]) for d in range(centers.shape[1])]
    if np.prod([len(a) for a in axes]) != len(centers):
        return None
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, centers.shape[1])
    return axes if np.array_equal(grid, centers) else None


def _policy_mean(policy):
    """``policy.mean`` for many states.  For RBF features on a grid the Gaussian factorises
    over the state dimensions, so the mean is contracted one axis at a time (a few
    exponentials per dimension instead of one per centre); otherwise ``policy.mean``."""
    from ..rl import LinearGaussianPolicy, RBFFeatures

    f = getattr(policy, "features", None)
    if not (isinstance(policy, LinearGaussianPolicy) and isinstance(f, RBFFeatures)) or (
        f.normalize
    ):
        return policy.mean
    axes = _grid_axes(f.centers)
    if axes is None:
        return policy.mean
    m = f.centers.shape[0]
    shape = [len(a) for a in axes]
    W = [policy.gain[k, :m].reshape(shape) for k in range(policy.gain.shape[0])]
    b = policy.gain[:, m] if f.bias else np.zeros(policy.gain.shape[0])

    def mean(S):
        S = np.asarray(S, float)
        E = [
            np.exp(-0.5 * ((S[:, d, None] - a[None, :]) / f.widths[d]) ** 2)
            for d, a in enumerate(axes)
        ]
        out = np.empty((len(S), len(W)))
        for k, Wk in enumerate(W):
            T = E[-1] @ Wk.reshape(-1, shape[-1]).T  # (n, n_1 ... n_{D-1})
            for d in range(len(axes) - 2, -1, -1):
                T = np.einsum("nrk,nk->nr", T.reshape(len(S), -1, shape[d]), E[d])
            out[:, k] = T[:, 0] + b[k]
        return out

    return mean


def nested_returns(
    sim, policy, S, A, steps, *, horizon: int, discount: float, n_rollouts: int, rng
) -> np.ndarray:
    """Discounted returns of ``n_rollouts`` roll-outs from each pair ``(s_t, a_t)`` at step t.

    Each roll-out restores the state of observation ``s_t``, applies ``a_t``, then follows
    ``policy`` (its own exploration noise) for the remaining steps ``t+1 .. horizon-1`` or
    until the task terminates: ``sum_{j >= 0} discount^j r_{t+j}``, whose mean is ``Q_t(s_t,
    a_t)`` as the estimators' returns-to-go discount it.

    Returns
    -------
    R : ndarray of shape (n, n_rollouts)
    """
    S = np.asarray(S, float)
    A = np.asarray(A, float).reshape(len(S), -1)
    steps = np.asarray(steps, int)
    if steps.size and (steps.min() < 0 or steps.max() >= horizon):
        raise ValueError(f"steps must lie in [0, horizon={horizon}).")
    K = int(n_rollouts)
    X0 = sim.state(S)
    mean = _policy_mean(policy)
    pair = np.repeat(np.arange(len(S)), K)
    start = steps[pair]
    out = np.zeros(len(pair))
    X, obs = X0[:0], np.zeros((0, S.shape[1]))
    who, disc = np.zeros(0, int), np.zeros(0)
    for tau in range(horizon):
        new = np.flatnonzero(start == tau)
        act = np.zeros((0, A.shape[1]))
        if len(obs):
            act = mean(obs) + policy._std_for(len(obs), None) * rng.standard_normal(
                (len(obs), A.shape[1])
            )
        X = np.concatenate([X, X0[pair[new]]])
        act = np.concatenate([act, A[pair[new]]])
        who, disc = np.r_[who, new], np.r_[disc, np.ones(len(new))]
        if not len(who):
            continue
        X, obs, r, term = sim.step(X, act, rng)
        out[who] += disc * r
        disc = disc * discount
        keep = ~term
        X, obs, who, disc = X[keep], obs[keep], who[keep], disc[keep]
    return out.reshape(len(S), K)


def _step_baseline(data: Transitions, G: np.ndarray, fold: np.ndarray) -> np.ndarray:
    """Per-step mean of the returns-to-go of the *other* fold's episodes (0 where none)."""
    step = data.step
    H = int(step.max()) + 1
    base = np.zeros(len(data))
    for f in np.unique(fold):
        other = fold != f
        total = np.bincount(step[other], G[other], minlength=H)
        count = np.bincount(step[other], minlength=H)
        b = np.where(count > 0, total / np.maximum(count, 1), 0.0)
        base[fold == f] = b[step[fold == f]]
    return base


def episode_contributions(policy, data: Transitions, discount: float) -> np.ndarray:
    """Each episode's term of eq. (3) with the cross-fitted per-step baseline, (n_ep, n_params).

    ``sum_t gamma^t grad log pi(a_t | s_t) (G_t - b_t)``, ``b_t`` the mean return-to-go at
    step ``t`` of the episodes of the other fold (even / odd episodes): independent of the
    episode's own actions, so the mean over episodes is an unbiased gradient estimate.
    """
    G = data.returns_to_go(discount)
    idx = data.episode_index()
    base = _step_baseline(data, G, idx % 2)
    score = policy.log_prob_gradient(data.states, data.actions)
    U = np.zeros((data.n_episodes, score.shape[1]))
    np.add.at(U, idx, (data.step_discounts(discount) * (G - base))[:, None] * score)
    return U


def mc_reference(policy, data: Transitions, discount: float, n_batches: int = 20) -> dict:
    """The Monte-Carlo reference gradient and its standard error by batch means.

    Returns
    -------
    dict
        ``grad`` (n_params,), ``se`` (n_params,: standard error of each component, from the
        spread of ``n_batches`` consecutive batch means), ``floor`` (``sum se^2 /
        ||grad||^2``: the expected squared error of the reference relative to its squared
        norm, which every MSE measured against it carries on top), ``n_episodes``.
    """
    U = episode_contributions(policy, data, discount)
    grad = U.mean(0)
    k = min(int(n_batches), U.shape[0])
    means = np.array([b.mean(0) for b in np.array_split(U, k)])
    se = means.std(0, ddof=1) / np.sqrt(k)
    # eq. (3) without a baseline, per episode: its variance over n episodes is this / n
    G = data.returns_to_go(discount)
    score = policy.log_prob_gradient(data.states, data.actions)
    U0 = np.zeros_like(U)
    np.add.at(U0, data.episode_index(), (data.step_discounts(discount) * G)[:, None] * score)
    n2 = float(grad @ grad)
    return {
        "grad": grad,
        "se": se,
        "floor": float(np.sum(se**2) / n2),
        "n_episodes": int(U.shape[0]),
        "mc_episode_var": float(U0.var(0, ddof=1).sum() / n2),
    }


def _estimators(discount: float, reg, reg_a1) -> dict:
    g = discount
    return {
        "mc": GPPolicyGradient("mc", discount=g),
        "mc-mean": GPPolicyGradient("mc", baseline="mean", discount=g),
        "gp": GPPolicyGradient("gp", regressor=reg, discount=g),
        "gp-a1": GPPolicyGradient("gp", regressor=reg_a1, discount=g),
        "gp-cf": GPPolicyGradient("gp", baseline="crossfit", regressor=reg, discount=g),
        "mc-cf": GPPolicyGradient("mc", baseline="crossfit", regressor=reg, discount=g),
        "all-action": GPPolicyGradient("all-action", regressor=reg, discount=g),
        "bq": GPPolicyGradient("bq", discount=g),
        "bq2": GPPolicyGradient("bq2", discount=g),
    }


def _sparse_copy(fit: GPPolicyGradient):
    """The sparse on-line GP (150 basis vectors) with the hyperparameters ``fit`` learned."""
    from ..gaussian_process import SparseOnlineGPRegressor

    return SparseOnlineGPRegressor(
        fit.q_model_.kernel_, alpha=fit.q_model_.noise_variance_, capacity=150, tol=1e-3
    )


def oracle_gradients(
    policy, data: Transitions, returns: np.ndarray, discount: float, ks=_ORACLE_K
) -> dict:
    """Eq. (4) with the nested Monte-Carlo Q of each pair, for each K of ``ks``.

    ``returns`` (n, max K) are :func:`nested_returns` of the batch's pairs.  Besides the
    gradients, ``noise``: the nested noise's contribution to the estimate's covariance
    trace at K = 1, ``sum_i (gamma^t_i |score_i|)^2 s_i^2 / N^2`` with ``s_i^2`` the
    spread of pair i's nested returns (unbiased for it; at K it is this / K, since the
    pairs' noises are independent and of mean zero given the batch).
    """
    out = {}
    for k in ks:
        Q = returns[:, :k].mean(1)
        est = GPPolicyGradient("oracle", q_function=lambda S, A, t, Q=Q: Q, discount=discount)
        out[f"oracle-mc-{k}"] = est.gradient(policy, data)
    score = policy.log_prob_gradient(data.states, data.actions)
    w2 = data.step_discounts(discount) ** 2 * (score**2).sum(1)
    out["noise"] = float(w2 @ returns.var(1, ddof=1) / data.n_episodes**2)
    return out


def exact_q_batches(
    env_id: str,
    policy,
    *,
    horizon: int,
    discount: float,
    n_episodes: int,
    rngs,
    fixed_length: bool,
    env_kwargs: dict | None = None,
    n_rollouts: int = 16,
    estimators: dict | None = None,
) -> dict:
    """Eq. (3), eq. (3) with the cross-fitted per-step baseline and eq. (4) with the nested
    Monte-Carlo Q, on the same independent batches: one batch of ``n_episodes`` roll-outs
    of ``policy`` per generator of ``rngs``.

    What the exploration-std sweep of ``pg-variance-gym`` runs at each std: whether the exact
    Q at the sampled actions can lower eq. (3)'s variance on a task at all (the ratio is
    :func:`_oracle_limit` of the result; it needs no reference gradient).

    ``estimators`` (name -> an object with ``gradient(policy, data)``, e.g. a
    :class:`~npml.rl.GPPolicyGradient`) run on the same batches too.

    Returns
    -------
    dict
        ``mc``, ``step``, ``oracle`` (each (n_batches, n_params)), ``noise`` (n_batches,: the
        nested noise at K = 1, see :func:`oracle_gradients`), ``k`` (``n_rollouts``),
        ``mean_return`` (the mean discounted return of the batches' episodes) and
        ``estimators`` (name -> (n_batches, n_params)).
    """
    sim = batch_simulator(env_id, env_kwargs)
    mc, step, oracle, noise, ret = [], [], [], [], []
    extra: dict = {name: [] for name in estimators or {}}
    for rng in rngs:
        data = collect(
            env_id,
            horizon,
            policy,
            n_episodes,
            rng,
            fixed_length=fixed_length,
            env_kwargs=env_kwargs,
        )
        mc.append(GPPolicyGradient("mc", discount=discount).gradient(policy, data))
        for name, est in (estimators or {}).items():
            extra[name].append(est.gradient(policy, data))
        step.append(episode_contributions(policy, data, discount).mean(0))
        R = nested_returns(
            sim,
            policy,
            data.states,
            data.actions,
            data.step,
            horizon=horizon,
            discount=discount,
            n_rollouts=n_rollouts,
            rng=rng,
        )
        o = oracle_gradients(policy, data, R, discount, ks=(n_rollouts,))
        oracle.append(o[f"oracle-mc-{n_rollouts}"])
        noise.append(o["noise"])
        ret.append(float(data.episode_returns(discount).mean()))
    return {
        "mc": np.array(mc),
        "step": np.array(step),
        "oracle": np.array(oracle),
        "noise": np.array(noise),
        "k": int(n_rollouts),
        "mean_return": float(np.mean(ret)),
        "estimators": {name: np.array(v) for name, v in extra.items()},
    }


@experiment(
    "rl",
    "pg-variance-gym",
    title="Policy-gradient estimates on Pendulum and MountainCar against a large-sample "
    "Monte-Carlo reference gradient",
    reproduces="Report §2.2.2, eqs. (3)-(4), off the linear-quadratic task: mean squared "
    "error, angle, variance and paired bias of Monte-Carlo, GP action-value, GP-baseline, "
    "all-action and Bayesian-quadrature gradient estimates of a fixed policy on gymnasium's "
    "Pendulum (swing-up from the bottom) and MountainCarContinuous, by number of roll-outs, "
    "against eq. (3) from thousands of episodes; eq. (4) with the exact Q by nested "
    "roll-outs (the oracle) and with the GP's action length scale bounded by one std.",
)
def pg_variance_gym(ctx: Context) -> dict:
    from ..rl.tasks import TASKS, make_learner

    episodes = [5, 20] if ctx.quick else [5, 10, 20, 40]
    reps = 3 if ctx.quick else 12
    n_ref = 400 if ctx.quick else 4000
    n_pilot = 10 if ctx.quick else 20
    # the oracle rows' roll-out counts: n H K (H + 1) / 2 simulated steps per batch
    oracle_episodes = [5] if ctx.quick else episodes
    sweep_n = 5 if ctx.quick else 10
    n_batches = reps if ctx.quick else _SWEEP_REPS
    out = {
        "sweep_episodes": sweep_n,
        "sweep_reps": n_batches,
        "episodes": episodes,
        "reps": reps,
        "oracle_episodes": oracle_episodes,
        "oracle_k": list(_ORACLE_K),
        "tasks": {},
    }
    for task in ctx.progress(list(_TASKS), "tasks"):
        spec = _TASKS[task]
        setup = TASKS[spec["setup"]]
        g, H = setup.discount, spec["horizon"]
        policy = fixed_policy(task)

        def run(n, stream, setup=setup, H=H, policy=policy, spec=spec):
            return collect(
                setup.env_id, H, policy, n, ctx.rng(stream), fixed_length=spec["fixed_length"]
            )

        ref_data = run(n_ref, f"{task}-reference")
        ref = mc_reference(policy, ref_data, g)
        # GP hyperparameters by marginal likelihood once per task, on a pilot batch; the
        # variant's GP on the same batch with the action length scale bounded by 1 std
        pilot = run(n_pilot, f"{task}-pilot")
        fit = GPPolicyGradient("gp", discount=g, random_state=ctx.seed_for(f"{task}-gp"))
        fit.gradient(policy, pilot)
        fit_a1 = GPPolicyGradient(
            "gp",
            discount=g,
            action_length_scale_bounds=(0.3, 1.0),
            random_state=ctx.seed_for(f"{task}-gp"),
        )
        fit_a1.gradient(policy, pilot)
        ests = _estimators(g, _sparse_copy(fit), _sparse_copy(fit_a1))
        sim = batch_simulator(setup.env_id)
        cells = []
        for n in ctx.progress(episodes, f"{task} roll-outs"):
            grads = {k: [] for k in _ROWS}
            oracle = {k: [] for k in [*_ORACLE_ROWS, "noise"]} if n in oracle_episodes else None
            for rep in range(reps):
                data = run(n, f"{task}-{n}-{rep}")
                for k, est in ests.items():
                    grads[k].append(est.gradient(policy, data))
                grads["reinforce"].append(_reinforce(policy, data, g))
                grads["mc-step"].append(episode_contributions(policy, data, g).mean(0))
                if oracle is not None:
                    R = nested_returns(
                        sim,
                        policy,
                        data.states,
                        data.actions,
                        data.step,
                        horizon=H,
                        discount=g,
                        n_rollouts=max(_ORACLE_K),
                        rng=ctx.rng(f"{task}-{n}-{rep}-oracle"),
                    )
                    for k, v in oracle_gradients(policy, data, R, g).items():
                        oracle[k].append(v)
            cell = {"episodes": n, "grads": {k: np.array(v) for k, v in grads.items()}}
            if oracle is not None:
                cell["oracle"] = {k: np.array(v) for k, v in oracle.items()}
            cells.append(cell)

        # the obvious variant of the fixed policy: other exploration stds, eq. (3), eq. (4)
        # with the exact Q and with the GP (its hyperparameters fitted on a pilot batch at
        # that std, as above) on the same batches; no reference: variance ratios only
        def exact_q_entry(pol, key, setup=setup, H=H, g=g, spec=spec, task=task):
            pilot = collect(
                setup.env_id,
                H,
                pol,
                n_pilot,
                ctx.rng(f"{key}-pilot"),
                fixed_length=spec["fixed_length"],
            )
            fit_s = GPPolicyGradient("gp", discount=g, random_state=ctx.seed_for(f"{task}-gp"))
            fit_s.gradient(pol, pilot)
            gp_s = GPPolicyGradient("gp", regressor=_sparse_copy(fit_s), discount=g)
            res = exact_q_batches(
                setup.env_id,
                pol,
                horizon=H,
                discount=g,
                n_episodes=sweep_n,
                rngs=[ctx.rng(f"{key}-{rep}") for rep in range(n_batches)],
                fixed_length=spec["fixed_length"],
                estimators={"gp": gp_s},
            )
            ls_s = np.asarray(fit_s.q_model_.kernel_.k2.length_scale, float)
            std = float(np.ravel(pol.std)[0])
            return {"std": std, **res, "action_length_scale": float(ls_s[-1])}

        sweep = []
        for std in ctx.progress(
            _SWEEP_STDS[task][:1] if ctx.quick else _SWEEP_STDS[task], f"{task} exploration std"
        ):
            swept = fixed_policy(task)
            swept.std = std
            sweep.append(exact_q_entry(swept, f"{task}-std-{std:g}"))
        # and a policy not shaped by hand: the learning curves' Monte-Carlo learner after
        # its task's budget (one seed; quick: one iteration), at the task's exploration std
        budget = setup.episodes_per_iter if ctx.quick else setup.total_steps
        learner = make_learner(spec["setup"], "mc", seed=ctx.seed_for(f"{task}-trained"))
        learner.learn(budget)
        trained = exact_q_entry(learner.policy_, f"{task}-trained")
        trained["training_steps"] = int(learner.n_steps_)
        trained["training_return"] = float(np.mean(learner.history_["mean_return"][-3:]))
        returns = ref_data.episode_returns(g)
        out["tasks"][task] = {
            "env_id": setup.env_id,
            "horizon": H,
            "discount": g,
            "std": float(np.ravel(policy.std)[0]),
            "n_params": int(policy.n_params),
            "controller": spec["controller"],
            "reference": ref,
            "ref_return": float(returns.mean()),
            "ref_return_se": float(returns.std(ddof=1) / np.sqrt(len(returns))),
            "ref_terminated": float(ref_data.terminated.sum() / ref_data.n_episodes),
            "ref_mean_length": float(ref_data.episode_lengths.mean()),
            "length_scales": np.asarray(fit.q_model_.kernel_.k2.length_scale, float),
            "length_scales_a1": np.asarray(fit_a1.q_model_.kernel_.k2.length_scale, float),
            "cells": cells,
            "std_sweep": sweep,
            "trained": trained,
        }
    return out


class _Swept(NamedTuple):
    """One exploration std of the sweep on the page: the exact Q's and the GP's variance
    ratios against eq. (3) (with 90% intervals) and the per-step baseline's; ``n_main`` the
    main table's roll-out count for the learning curves' std, 0 for a swept one."""

    std: float
    ret: float
    exact: float
    exact_lo: float
    exact_hi: float
    step: float
    n_main: int
    gp: float
    gp_lo: float
    gp_hi: float
    action_ls: float
    #: where a swept row's batches come from (the table's "batches from" column)
    label: str = "sweep"


def _swept_row(sw: dict, label: str = "sweep") -> _Swept:
    """A page row of one exact-Q entry (a swept std, or the trained policy): eq. (4) with
    the exact Q, with the GP and eq. (3) with the per-step baseline, against eq. (3)."""
    G3, G4, nz = (np.asarray(sw[k], float) for k in ("mc", "oracle", "noise"))
    v3 = G3.var(0, ddof=1).sum()
    Ggp = np.asarray(sw["estimators"]["gp"], float)
    return _Swept(
        sw["std"],
        sw["mean_return"],
        _oracle_limit(G4, G3, nz, sw["k"]),
        *_ratio_interval(G4, G3, less=nz / sw["k"]),
        np.asarray(sw["step"]).var(0, ddof=1).sum() / v3,
        0,
        Ggp.var(0, ddof=1).sum() / v3,
        *_ratio_interval(Ggp, G3),
        sw["action_length_scale"],
        label,
    )


def _trained_comparison(task: str, r: _Swept) -> Comparison:
    """Eq. (4) with the exact Q (and the GP) at a policy the learner trained, not one shaped
    by hand: can the task show the variance reduction there?"""
    return Comparison.judged(
        f"at a policy the Monte-Carlo learner trained on {task}, the exact Q (nearly) halves "
        "eq. (3)'s variance",
        "§2.2.2: 'the variance of the estimation can be significantly reduced' (eq. 4 "
        "against eq. 3), at a policy not shaped by hand",
        f"{r.label}, std {r.std:g}: exact Q ×{r.exact:.2f} ({r.exact_lo:.2f}-"
        f"{r.exact_hi:.2f}), eq. (4) with the GP ×{r.gp:.2f} ({r.gp_lo:.2f}-{r.gp_hi:.2f}; "
        f"action length scale {r.action_ls:.2f} policy std), per-step baseline ×{r.step:.2g}, "
        "same batches (90% intervals)",
        r.exact <= 0.6,
        if_agrees="At the trained policy the task can show the effect; the GP's ratio beside "
        "it says how much of it eq. (4) as fitted keeps.",
        if_differs="At the trained policy too the exact Q does not halve eq. (3)'s variance: "
        "the dynamics are deterministic, so the return after (s_t, a_t) varies only through "
        "the later exploration noise, which a trained policy's mean does not change.",
    )


def _ratio_interval(
    A: np.ndarray, B: np.ndarray, n_boot: int = 2000, less: np.ndarray | None = None
) -> tuple[float, float]:
    """90% bootstrap interval (over repetitions, paired) of ``var(A) / var(B)``; with
    ``less`` (one value per repetition), of ``(var(A) - mean(less)) / var(B)``."""
    rng = np.random.default_rng(0)
    r = len(A)
    idx = rng.integers(r, size=(n_boot, r))
    va = A[idx].var(1, ddof=1).sum(-1)
    if less is not None:
        va = va - np.asarray(less)[idx].mean(1)
    vb = B[idx].var(1, ddof=1).sum(-1)
    # a resample of one repetition over and over has no spread (few reps), though rounding
    # may leave it a variance of 1e-30: relative to the typical resample's
    ok = vb > 1e-9 * np.median(vb)
    q = np.quantile(va[ok] / vb[ok], [0.05, 0.95])
    return float(q[0]), float(q[1])


def _oracle_limit(G: np.ndarray, mc: np.ndarray, noise: np.ndarray, k: int) -> float:
    """Eq. (4) with the exact Q, K -> infinity: the variance of the K-roll-out oracle ``G``
    less its nested noise (``noise / k`` per repetition), over eq. (3)'s on the same
    batches (both ddof 1)."""
    v = G.var(0, ddof=1).sum() - float(np.mean(noise)) / k
    return float(v / mc.var(0, ddof=1).sum())


def _noise_levels(G: np.ndarray, mc: np.ndarray, ref: np.ndarray, floor: float) -> tuple:
    """What ``|bias|`` and ``|paired diff.|`` (relative to ``||ref||``) would be with no bias
    at all: ``sqrt(tr cov / reps (+ the reference's floor))``."""
    r, n2 = len(G), float(ref @ ref)
    bias = np.sqrt(G.var(0, ddof=1).sum() / n2 / r + floor)
    paired = np.sqrt((G - mc).var(0, ddof=1).sum() / n2 / r)
    return float(bias), float(paired)


@pg_variance_gym.render
def _(m: dict, ctx: Context) -> Result:
    import matplotlib.pyplot as plt

    episodes, tasks = m["episodes"], m["tasks"]
    nN = episodes[-1]
    fig, axes = plt.subplots(1, len(tasks), figsize=(12, 4.8), layout="constrained")
    axes = np.atleast_1d(axes)
    tables, comps, parts, sweep_rows = [], [], [], []
    for ax, (task, t) in zip(axes, tasks.items(), strict=True):
        ref = np.asarray(t["reference"]["grad"])
        floor = float(t["reference"]["floor"])
        v1 = float(t["reference"]["mc_episode_var"])
        n_ref = t["reference"]["n_episodes"]
        stats, grads, noise = {}, {}, {}
        for cell in t["cells"]:
            n = cell["episodes"]
            mc = np.asarray(cell["grads"]["mc"])
            cell_rows = [(k, cell["grads"][k]) for k in _ROWS]
            if "oracle" in cell:
                cell_rows += [(k, cell["oracle"][k]) for k in _ORACLE_ROWS]
            for k, G in cell_rows:
                G = np.asarray(G)
                grads[(n, k)] = G
                stats[(n, k)] = _pg_stats(G, ref, mc)
                stats[(n, k)]["bias_noise"], stats[(n, k)]["paired_noise"] = _noise_levels(
                    G, mc, ref, floor
                )
            if "oracle" in cell:
                noise[n] = np.asarray(cell["oracle"]["noise"], float)
        # the oracle at K -> infinity: its variance over eq. (3)'s, per oracle roll-out count
        kmax = max(_ORACLE_K)
        r_inf = {
            n: _oracle_limit(grads[(n, f"oracle-mc-{kmax}")], grads[(n, "mc")], nz, kmax)
            for n, nz in noise.items()
        }
        for k, label in _ROWS.items():
            style = "s--" if k == "gp" else "o-"  # eq. (4) lies on eq. (3): dashed to show both
            ax.loglog(episodes, [stats[(n, k)]["mse"] for n in episodes], style, label=label)
        n_or = sorted(noise)
        for k, marker in zip(_ORACLE_ROWS, "x*", strict=False):
            mse = [stats[(n, k)]["mse"] for n in n_or]
            ax.loglog(n_or, mse, marker, color="k", ms=8, ls="none", label=_ORACLE_ROWS[k])
        ax.axhline(1.0, color="0.5", lw=1, label="the zero vector's MSE (1)")
        ax.loglog(
            episodes,
            [v1 / n + floor for n in episodes],
            "k--",
            lw=1,
            label="eq. (3) expected: its per-episode variance (reference's episodes) / n",
        )
        ax.axhline(floor, color="k", ls=":", lw=1, label="reference's own error (MSE floor)")
        ax.set_xticks(episodes, [str(n) for n in episodes])
        ax.xaxis.set_minor_locator(plt.NullLocator())
        ax.set_xlabel("roll-outs per estimate")
        ax.set_ylabel("MSE / ||reference gradient||²")
        ax.set_title(
            f"{task}: {t['horizon']} steps, {t['n_params']} parameters, reference {n_ref} episodes",
            fontsize=8,
        )
        rows = []

        def row(n, k, label, stats=stats, floor=floor):
            s = stats[(n, k)]
            keys = ("var", "bias", "bias_noise", "paired", "paired_noise")
            return [n, label, s["mse"], s["mse"] - floor, s["angle"], *(s[q] for q in keys)]

        for n in episodes:
            rows += [row(n, k, label) for k, label in _ROWS.items()]
            if n in noise:
                rows += [row(n, k, label) for k, label in _ORACLE_ROWS.items()]
                v_inf = r_inf[n] * stats[(n, "mc")]["var"]
                rows.append([n, _ORACLE_INF, None, None, None, v_inf, *[None] * 4])
        ls = np.asarray(t["length_scales"], float)
        ls1 = np.asarray(t["length_scales_a1"], float)
        tables.append(
            Table(
                f"{task} ({t['env_id']}, {t['horizon']} steps, discount {t['discount']:g}): "
                f"gradient estimates over {m['reps']} independent batches per roll-out count, "
                f"against eq. (3) from {n_ref} episodes",
                [
                    "roll-outs",
                    "estimator",
                    "MSE",
                    "MSE − floor",
                    "mean angle (°)",
                    "variance",
                    "|bias|",
                    "|bias| if unbiased",
                    "|paired diff. to eq. 3|",
                    "|paired diff.| if unbiased",
                ],
                rows,
                note=f"Fixed policy: the learning curves' policy class for this task "
                f"(LinearGaussianPolicy on RBF features, std {t['std']:g}), its mean fitted to "
                f"{t['controller']}; mean discounted return {t['ref_return']:.2f} ± "
                f"{t['ref_return_se']:.2f}, {100 * t['ref_terminated']:.0f}% of the episodes "
                f"terminated (mean length {t['ref_mean_length']:.0f} steps). Reference: eq. (3) "
                f"from {n_ref} episodes with a per-step mean baseline cross-fitted between "
                f"even and odd episodes (unbiased); its relative standard error (batch means, "
                f"20 batches) is {np.sqrt(floor):.3f}, so every MSE carries a floor of "
                f"{floor:.4f} ('MSE − floor' subtracts it) and every angle about "
                f"{np.degrees(np.arctan(np.sqrt(floor))):.0f}°. All normalised by "
                "||reference||²; variance as in pg-variance (over repetitions, ddof 0). "
                "'|bias|' is the mean estimate's distance to the reference; 'if unbiased' is "
                "what it would be from the spread over repetitions (and the reference's "
                "error) alone. 'Paired' is the mean difference to eq. (3) on the same "
                "roll-outs, free of the reference's error but not of eq. (3)'s noise. GP of Q: "
                f"ARD RBF, length scales {np.round(ls, 2).tolist()} (state dims, then the "
                "action in std units; 10 is the upper bound), fitted once on a pilot batch, "
                "sparse on-line GP with 150 basis vectors; the variant's GP on the same pilot "
                f"batch with the action length scale bounded by 1 std: "
                f"{np.round(ls1, 2).tolist()}. Exact Q (at "
                f"{', '.join(map(str, n_or))} roll-outs, same batches): Q(s_t, a_t) at every "
                "sampled pair as the mean of K nested roll-outs from that very state (restored "
                "from the observation, to float32 rounding), a_t first, then the fixed policy "
                "to the horizon, discounted as the returns-to-go; their noise adds a variance "
                "∝ 1/K, which the 'K → ∞' row subtracts (estimated from each pair's spread of "
                "nested returns).",
            )
        )
        # verdicts at the most roll-outs; the oracle's at its most (for unbiased estimates
        # from independent episodes a variance ratio does not depend on the roll-out count)
        G = {k: grads[(nN, k)] for k in _ROWS}
        v = {k: stats[(nN, k)]["var"] for k in _ROWS}
        lo, hi = _ratio_interval(G["gp"], G["mc"])
        lo1, hi1 = _ratio_interval(G["gp-a1"], G["mc"])
        r_gp, r_a1, r_base = v["gp"] / v["mc"], v["gp-a1"] / v["mc"], v["mc-step"] / v["mc"]
        flat = ls[-1] >= 5.0  # the GP's action length scale, in units of the policy's std
        nO = n_or[-1]
        r_or = {k: stats[(nO, k)]["var"] / stats[(nO, "mc")]["var"] for k in _ORACLE_ROWS}
        lo_inf, hi_inf = _ratio_interval(
            grads[(nO, f"oracle-mc-{kmax}")], grads[(nO, "mc")], less=noise[nO] / kmax
        )
        rinf = r_inf[nO]
        shows = rinf <= 0.6  # the exact Q (nearly) halves eq. (3)'s variance
        comps.append(
            Comparison.judged(
                f"the exact Q at the sampled actions (nearly) halves eq. (3)'s variance on "
                f"{task}: can the task show the effect?",
                "§2.2.2's premise for eq. (4): Q(s, a) in place of the return lowers the variance",
                f"{nO} roll-outs, {m['reps']} batches: variance "
                + ", ".join(f"×{r_or[f'oracle-mc-{k}']:.2f} with K = {k}" for k in _ORACLE_K)
                + f" nested roll-outs per pair, ×{rinf:.2f} (90% bootstrap interval "
                f"{lo_inf:.2f}-{hi_inf:.2f}) with the nested noise subtracted (K → ∞), "
                "against eq. (3) on the same batches; 'nearly halves': ×0.6 or less",
                shows,
                if_agrees="The exact Q (nearly) halves eq. (3)'s variance with this fixed "
                "policy: the task can show the effect, so the verdict on eq. (4) measures the "
                "GP.",
                if_differs=f"Even the exact Q keeps ×{rinf:.2f} of eq. (3)'s variance: the "
                "noise of the return after (s_t, a_t), the only part that Q(s_t, a_t) in place "
                "of G_t removes, "
                + (
                    f"is {100 * (1 - rinf):.0f}% of it"
                    if rinf < 1
                    else "is no measurable part of it"
                )
                + (
                    f", while a per-step baseline alone leaves ×{r_base:.2g} (the score "
                    "times V(s) carries most of it)"
                    if r_base < 0.5
                    else ""
                )
                + ". With this fixed policy the task cannot show the effect, whatever the "
                "estimate of Q: a verdict on eq. (4) here is no evidence against the claim.",
            )
        )
        # the exploration-std sweep: the exact Q's and the GP's ratios at other stds of the
        # same policy (the learning curves' std from the main table, at nO roll-outs)
        step_o = stats[(nO, "mc-step")]["var"] / stats[(nO, "mc")]["var"]
        gp_o = stats[(nO, "gp")]["var"] / stats[(nO, "mc")]["var"]
        gp_oi = _ratio_interval(grads[(nO, "gp")], grads[(nO, "mc")])
        swept = [
            _Swept(
                t["std"], t["ref_return"], rinf, lo_inf, hi_inf, step_o, nO, gp_o, *gp_oi, ls[-1]
            )
        ]
        swept += [_swept_row(sw) for sw in t.get("std_sweep", [])]
        swept.sort(key=lambda r: r.std)
        trained = None
        if "trained" in t:
            tr = t["trained"]
            trained = _swept_row(
                tr,
                f"MC-trained policy ({tr['training_steps']:,} steps; training return "
                f"{tr['training_return']:.0f} over its last 3 iterations)",
            )
        sweep_rows += [
            [
                task,
                r.std,
                "the learning curves' (main table)" if r.n_main else r.label,
                r.n_main or m["sweep_episodes"],
                r.ret,
                r.exact,
                f"{r.exact_lo:.2f}-{r.exact_hi:.2f}",
                r.gp,
                f"{r.gp_lo:.2f}-{r.gp_hi:.2f}",
                r.action_ls,
                r.step,
            ]
            for r in swept + ([trained] if trained else [])
        ]
        if len(swept) > 1:
            best = min(swept, key=lambda r: r.exact)
            lowered = [r for r in swept if r.exact_hi < 1.0]  # beyond the spread over batches
            steps = [r.step for r in swept]
            comps.append(
                Comparison.judged(
                    f"some exploration std of the fixed policy lets the exact Q (nearly) halve "
                    f"eq. (3)'s variance on {task}",
                    "the obvious variant of the check above: is its ratio a property of the "
                    "policy's exploration noise?",
                    "exact Q (K → ∞) against eq. (3), same batches (90% intervals): "
                    + ", ".join(
                        f"std {r.std:g} ×{r.exact:.2f} ({r.exact_lo:.2f}-{r.exact_hi:.2f})"
                        for r in swept
                    ),
                    best.exact <= 0.6,
                    if_agrees=f"At std {best.std:g} the exact Q keeps ×{best.exact:.2f} of eq. "
                    "(3)'s variance: with that exploration noise the task can show the effect "
                    "(eq. (4) with the GP there: the next row and the sweep table).",
                    if_differs="At no exploration std tried does the exact Q halve eq. (3)'s "
                    f"variance (best ×{best.exact:.2f}, at std {best.std:g})"
                    + (
                        "; it lowers it beyond the spread over batches at std "
                        + ", ".join(f"{r.std:g} (by {100 * (1 - r.exact):.0f}%)" for r in lowered)
                        if lowered
                        else ""
                    )
                    + ". The dynamics are deterministic: the return after (s_t, a_t) varies "
                    "only through the later exploration noise, the one part Q(s_t, a_t) in "
                    "place of G_t removes; a per-step baseline alone leaves "
                    f"×{min(steps):.2g}-×{max(steps):.2g} across the stds.",
                )
            )
            if lowered:
                r = min(lowered, key=lambda r: r.exact)
                comps.append(
                    Comparison.judged(
                        f"eq. (4) with the GP lowers eq. (3)'s variance on {task} where the "
                        "exact Q does",
                        "§2.2.2: 'the variance of the estimation can be significantly reduced' "
                        "(eq. 4 against eq. 3), tested where the task can show a reduction",
                        f"std {r.std:g}: eq. (4) with the GP ×{r.gp:.2f} "
                        f"({r.gp_lo:.2f}-{r.gp_hi:.2f}; its action length scale "
                        f"{r.action_ls:.2f} policy std), the exact Q "
                        f"×{r.exact:.2f} ({r.exact_lo:.2f}-{r.exact_hi:.2f}), same batches",
                        r.gp_hi < 1.0,
                        if_agrees="The fitted GP's Q lowers the variance beyond the spread over "
                        f"batches too, by {100 * (1 - r.gp):.0f}% against the exact Q's "
                        f"{100 * (1 - r.exact):.0f}%.",
                        if_differs="The exact Q lowers the variance there, but eq. (4) with the "
                        f"fitted GP does not beyond the spread over batches (×{r.gp:.2f}): the "
                        "GP's Q is the limit.",
                    )
                )
        if trained is not None:
            comps.append(_trained_comparison(task, trained))
        q4 = f"GP action values reduce the gradient's variance on {task}"
        r4 = (
            "§2.2.2: 'the variance of the estimation can be significantly reduced' "
            "(eq. 4 against eq. 3)"
        )
        o4 = (
            f"{nN} roll-outs: variance ×{r_gp:.2f} (90% bootstrap interval over "
            f"repetitions {lo:.2f}-{hi:.2f}) for eq. (4) against eq. (3); GP action "
            f"length scale {ls[-1]:.1f} policy std; bounded by 1 std ({ls1[-1]:.2f}): "
            f"×{r_a1:.2f} ({lo1:.2f}-{hi1:.2f}); exact Q ({nO} roll-outs, K → ∞) "
            f"×{rinf:.2f}"
        )
        if shows or hi < 0.5:
            comps.append(
                Comparison.judged(
                    q4,
                    r4,
                    o4,
                    hi < 0.5,
                    if_agrees="Eq. (4) with the GP fitted on the same roll-outs at least halves "
                    "the variance of eq. (3), beyond the spread over repetitions.",
                    if_differs="Eq. (4) as stated does not halve the variance of eq. (3) here"
                    + (
                        f" (it lowers it by {100 * (1 - r_gp):.0f}%, beyond the spread over "
                        "repetitions, but not by the factor the claim suggests)"
                        if hi < 1
                        else ""
                    )
                    + f"; the exact Q does (×{rinf:.2f}), so the GP is the limit"
                    + (
                        f": its action length scale is {ls[-1]:.1f} policy std (the bound is "
                        "10), so Q_GP(s, a) is close to V(s) and the score times V(s) remains"
                        if flat
                        else ""
                    )
                    + f"; with the action length scale bounded by 1 std, ×{r_a1:.2f}"
                    + (", which halves it." if hi1 < 0.5 else ", still short of half."),
                )
            )
        else:
            # not a verdict: the exact Q itself does not halve the variance, so no estimate of
            # Q in its place can show the claim on this task (no like-for-like test)
            comps.append(
                Comparison(
                    q4,
                    r4,
                    o4,
                    None,
                    f"No verdict: eq. (4) gives ×{r_gp:.2f}, but the exact Q gives ×{rinf:.2f} "
                    "too, so with this fixed policy the task cannot show the effect and this is "
                    "no evidence for or against the claim"
                    + (
                        f" (the fitted GP also all but ignores the action: length scale "
                        f"{ls[-1]:.1f} policy std, the bound is 10; bounded by 1 std it gives "
                        f"×{r_a1:.2f})."
                        if flat
                        else f" (with the action length scale bounded by 1 std: ×{r_a1:.2f})."
                    ),
                )
            )
        best_gp = min(
            ("gp", "gp-a1", "gp-cf", "mc-cf", "all-action"), key=lambda k: stats[(nN, k)]["mse"]
        )
        best_mc = min(("mc", "mc-mean", "mc-step"), key=lambda k: stats[(nN, k)]["mse"])
        mse_gp, mse_mc = stats[(nN, best_gp)]["mse"], stats[(nN, best_mc)]["mse"]
        comps.append(
            Comparison.judged(
                f"a GP-based estimator beats the best Monte-Carlo one on {task}",
                "npml's reading of §2.2.2 (GP baselines, the all-action gradient; the report "
                "compares with plain eq. 3 only)",
                f"{nN} roll-outs, MSE: best GP-based ({_ROWS[best_gp]}) {mse_gp:.3f}, best "
                f"Monte-Carlo ({_ROWS[best_mc]}) {mse_mc:.3f}; floor {floor:.4f}",
                mse_gp < mse_mc,
                if_agrees="Using the GP for a baseline or integrating the policy against it "
                "gives a lower MSE than every Monte-Carlo estimate with a baseline tried.",
                if_differs="A Monte-Carlo estimate with a simple baseline is at least as "
                "accurate as every GP-based estimate here.",
                note="The per-step baseline is the reference's estimator, but on batches "
                "independent of the reference's episodes: the reference (unbiased) does not "
                "favour it. An MSE of 1 is that of the zero vector.",
            )
        )
        # eq. (3)'s variance against its prediction v1 / n (the 1/n law), ddof 1
        ratios = [grads[(n, "mc")].var(0, ddof=1).sum() / (ref @ ref) * n / v1 for n in episodes]
        aa = stats[(nN, "all-action")]
        n_better = sum(stats[(nN, k)]["mse"] < 1.0 for k in _ROWS)
        # the squared bias's share of the MSE: |bias|^2 less what noise alone gives, per
        # GP-based estimator (an estimate: it can come out negative, shown as 0)
        gp_keys = ("gp", "gp-a1", "gp-cf", "mc-cf", "all-action")
        shares = {
            k: max(stats[(nN, k)]["bias"] ** 2 - stats[(nN, k)]["bias_noise"] ** 2, 0.0)
            / stats[(nN, k)]["mse"]
            for k in gp_keys
        }
        dominated = [k for k in gp_keys if shares[k] > 0.5]
        parts.append(
            f"{task} ({t['horizon']} steps, {t['n_params']} parameters; reference from "
            f"{n_ref} episodes, relative standard error {np.sqrt(floor):.3f}, MSE floor "
            f"{floor:.4f}): with {nN} roll-outs, relative MSE of eq. (3) "
            f"{stats[(nN, 'mc')]['mse']:.2f} (its variance over the 1/n prediction from the "
            f"reference's episodes: {', '.join(f'{r:.2f}' for r in ratios)} at "
            f"{', '.join(map(str, episodes))} roll-outs), with a mean baseline "
            f"{stats[(nN, 'mc-mean')]['mse']:.2f}, with the reference's per-step baseline "
            f"{stats[(nN, 'mc-step')]['mse']:.2f}, eq. (4) {stats[(nN, 'gp')]['mse']:.2f}, "
            f"cross-fitted GP baseline {stats[(nN, 'mc-cf')]['mse']:.2f}, all-action "
            f"{aa['mse']:.2f} (|bias| {aa['bias']:.2f} against {aa['bias_noise']:.2f} from "
            f"noise alone), BQ {stats[(nN, 'bq')]['mse']:.2f}; variance against eq. (3): "
            f"eq. (4) ×{r_gp:.2f}, with the action length scale bounded by 1 std "
            f"×{r_a1:.2f}, the exact Q by nested roll-outs ({nO} roll-outs) "
            + ", ".join(f"×{r_or[f'oracle-mc-{k}']:.2f} at K = {k}" for k in _ORACLE_K)
            + f", ×{rinf:.2f} at K → ∞; "
            + (
                f"{n_better} of {len(_ROWS)} estimators beat the zero vector (MSE 1)"
                if n_better
                else "no estimator beats the zero vector (MSE 1)"
            )
            + "; squared bias (against the reference, less its noise level) as a share of "
            "the MSE: "
            + ", ".join(f"{_SHORT[k]} {100 * shares[k]:.0f}%" for k in gp_keys)
            + (
                f" (bias dominates: {', '.join(_SHORT[k] for k in dominated)})"
                if dominated
                else " (variance dominates every GP-based estimate)"
            )
        )
    fig.legend(*axes[0].get_legend_handles_labels(), loc="outside lower center", ncol=3, fontsize=7)
    if sweep_rows:
        tables.append(
            Table(
                "Eq. (4) with the exact Q against the fixed policy's exploration std",
                [
                    "task",
                    "exploration std",
                    "batches from",
                    "roll-outs per batch",
                    "mean discounted return",
                    "exact-Q variance / eq. (3)'s (K → ∞)",
                    "90% bootstrap interval",
                    "eq. (4) GP's variance / eq. (3)'s",
                    "90% bootstrap interval ",
                    "GP action length scale (policy std)",
                    "per-step baseline's variance / eq. (3)'s",
                ],
                sweep_rows,
                note=f"The same fixed policy (mean fitted to the hand-chosen controller) with "
                f"other exploration stds; {m.get('sweep_reps', m['reps'])} independent "
                "batches per swept std (the main table's row: its own), eq. (3), "
                "eq. (3) with the cross-fitted per-step baseline and eq. (4) with the exact Q "
                "(16 nested roll-outs per pair, their noise subtracted) and with the GP "
                "(hyperparameters fitted on a pilot batch at that std, as in the main table) "
                "on the same batches. "
                "A variance ratio needs no reference gradient. The learning curves' std is "
                "the main table's row (its largest oracle roll-out count). Where the exact Q "
                "keeps about ×1, no estimate of Q at the sampled actions can lower eq. (3)'s "
                "variance with that policy.",
            )
        )
    return Result(
        summary="; ".join(parts) + ".",
        figures={"pg_variance_gym": fig},
        tables=tables,
        comparisons=comps,
    )
