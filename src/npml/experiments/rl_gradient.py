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
"""

from __future__ import annotations

import numpy as np

from ..rl import GPPolicyGradient, Transitions
from ._common_rl import _PG_ROWS, _pg_stats, _reinforce, experiment
from ._registry import Comparison, Context, Result, Table

#: estimator key -> label; pg-variance's rows less the exact-Q oracle (no closed form here),
#: plus the reference's own estimator at the same number of roll-outs
_ROWS = {
    k: _PG_ROWS.get(
        k, "Monte-Carlo, cross-fitted per-step mean baseline (the reference's estimator)"
    )
    for k in ("mc", "mc-mean", "mc-step", "reinforce", "gp", "gp-cf", "mc-cf", "all-action", "bq")
}

_SHORT = {
    "gp": "eq. (4)",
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


def collect(env_id: str, horizon: int, policy, n_episodes: int, rng, *, fixed_length: bool):
    """``n_episodes`` episodes of at most ``horizon`` steps through gymnasium.

    Episodes that all run to the horizon are collected by a vectorised environment (copies
    stepped together); otherwise by one environment, episode after episode: taking the first
    ``n`` episodes to finish from copies run together would favour the short ones.
    """
    import gymnasium as gym

    import npml.envs  # noqa: F401  (registers npml/...)

    from ..rl import collect_rollouts

    def limited(env):
        return gym.wrappers.TimeLimit(env.unwrapped, horizon)

    if fixed_length:
        env = gym.make_vec(
            env_id, num_envs=min(n_episodes, 50), vectorization_mode="sync", wrappers=[limited]
        )
    else:
        env = limited(gym.make(env_id))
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


def batch_simulator(env_id: str):
    """The numpy simulator of ``env_id`` (Pendulum, MountainCarContinuous, LinearQuadratic)."""
    import gymnasium as gym

    import npml.envs  # noqa: F401  (registers npml/...)

    env = gym.make(env_id)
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


def _policy_mean(policy):
    """``policy.mean`` for many states: for RBF features through one matrix product (the
    squared distances expanded), in blocks; otherwise ``policy.mean`` itself."""
    from ..rl import LinearGaussianPolicy, RBFFeatures

    f = getattr(policy, "features", None)
    if not (isinstance(policy, LinearGaussianPolicy) and isinstance(f, RBFFeatures)) or (
        f.normalize
    ):
        return policy.mean
    C = f.centers / f.widths
    c2 = (C**2).sum(1)
    m = C.shape[0]
    W = policy.gain[:, :m].T
    b = policy.gain[:, m] if f.bias else 0.0

    def mean(S):
        out = np.empty((len(S), policy.gain.shape[0]))
        for i in range(0, len(S), 8192):
            Z = S[i : i + 8192] / f.widths
            d2 = np.maximum((Z**2).sum(1)[:, None] - 2.0 * Z @ C.T + c2, 0.0)
            out[i : i + 8192] = np.exp(-0.5 * d2) @ W + b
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


def _estimators(discount: float, reg) -> dict:
    g = discount
    return {
        "mc": GPPolicyGradient("mc", discount=g),
        "mc-mean": GPPolicyGradient("mc", baseline="mean", discount=g),
        "gp": GPPolicyGradient("gp", regressor=reg, discount=g),
        "gp-cf": GPPolicyGradient("gp", baseline="crossfit", regressor=reg, discount=g),
        "mc-cf": GPPolicyGradient("mc", baseline="crossfit", regressor=reg, discount=g),
        "all-action": GPPolicyGradient("all-action", regressor=reg, discount=g),
        "bq": GPPolicyGradient("bq", discount=g),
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
    "against eq. (3) from thousands of episodes.",
)
def pg_variance_gym(ctx: Context) -> dict:
    from ..gaussian_process import SparseOnlineGPRegressor
    from ..rl.tasks import TASKS

    episodes = [5, 20] if ctx.quick else [5, 10, 20, 40]
    reps = 3 if ctx.quick else 12
    n_ref = 400 if ctx.quick else 4000
    n_pilot = 10 if ctx.quick else 20
    out = {"episodes": episodes, "reps": reps, "tasks": {}}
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
        # GP hyperparameters by marginal likelihood once per task, on a pilot batch
        fit = GPPolicyGradient("gp", discount=g, random_state=ctx.seed_for(f"{task}-gp"))
        fit.gradient(policy, run(n_pilot, f"{task}-pilot"))
        reg = SparseOnlineGPRegressor(
            fit.q_model_.kernel_, alpha=fit.q_model_.noise_variance_, capacity=150, tol=1e-3
        )
        ests = _estimators(g, reg)
        cells = []
        for n in ctx.progress(episodes, f"{task} roll-outs"):
            grads = {k: [] for k in _ROWS}
            for rep in range(reps):
                data = run(n, f"{task}-{n}-{rep}")
                for k, est in ests.items():
                    grads[k].append(est.gradient(policy, data))
                grads["reinforce"].append(_reinforce(policy, data, g))
                grads["mc-step"].append(episode_contributions(policy, data, g).mean(0))
            cells.append({"episodes": n, "grads": {k: np.array(v) for k, v in grads.items()}})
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
            "cells": cells,
        }
    return out


def _ratio_interval(A: np.ndarray, B: np.ndarray, n_boot: int = 2000) -> tuple[float, float]:
    """90% bootstrap interval (over repetitions, paired) of ``var(A) / var(B)``."""
    rng = np.random.default_rng(0)
    r = len(A)
    idx = rng.integers(r, size=(n_boot, r))
    va = A[idx].var(1).sum(-1)
    vb = B[idx].var(1).sum(-1)
    q = np.quantile(va / np.maximum(vb, 1e-300), [0.05, 0.95])
    return float(q[0]), float(q[1])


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
    tables, comps, parts = [], [], []
    for ax, (task, t) in zip(axes, tasks.items(), strict=True):
        ref = np.asarray(t["reference"]["grad"])
        floor = float(t["reference"]["floor"])
        v1 = float(t["reference"]["mc_episode_var"])
        n_ref = t["reference"]["n_episodes"]
        stats, grads = {}, {}
        for cell in t["cells"]:
            n = cell["episodes"]
            mc = np.asarray(cell["grads"]["mc"])
            for k in _ROWS:
                G = np.asarray(cell["grads"][k])
                grads[(n, k)] = G
                stats[(n, k)] = _pg_stats(G, ref, mc)
                stats[(n, k)]["bias_noise"], stats[(n, k)]["paired_noise"] = _noise_levels(
                    G, mc, ref, floor
                )
        for k, label in _ROWS.items():
            style = "s--" if k == "gp" else "o-"  # eq. (4) lies on eq. (3): dashed to show both
            ax.loglog(episodes, [stats[(n, k)]["mse"] for n in episodes], style, label=label)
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
        for n in episodes:
            for k, label in _ROWS.items():
                s = stats[(n, k)]
                rows.append(
                    [
                        n,
                        label,
                        s["mse"],
                        s["mse"] - floor,
                        s["angle"],
                        s["var"],
                        s["bias"],
                        s["bias_noise"],
                        s["paired"],
                        s["paired_noise"],
                    ]
                )
        ls = np.asarray(t["length_scales"], float)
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
                "sparse on-line GP with 150 basis vectors.",
            )
        )
        # verdicts at the most roll-outs
        G = {k: grads[(nN, k)] for k in _ROWS}
        v = {k: stats[(nN, k)]["var"] for k in _ROWS}
        lo, hi = _ratio_interval(G["gp"], G["mc"])
        r_gp = v["gp"] / v["mc"]
        flat = ls[-1] >= 5.0  # the GP's action length scale, in units of the policy's std
        best_gp = min(("gp", "gp-cf", "mc-cf", "all-action"), key=lambda k: stats[(nN, k)]["mse"])
        best_mc = min(("mc", "mc-mean", "mc-step"), key=lambda k: stats[(nN, k)]["mse"])
        mse_gp, mse_mc = stats[(nN, best_gp)]["mse"], stats[(nN, best_mc)]["mse"]
        comps.append(
            Comparison.judged(
                f"GP action values reduce the gradient's variance on {task}",
                "§2.2.2: 'the variance of the estimation can be significantly reduced' "
                "(eq. 4 against eq. 3)",
                f"{nN} roll-outs: variance ×{r_gp:.2f} (90% bootstrap interval over "
                f"repetitions {lo:.2f}-{hi:.2f}) for eq. (4) against eq. (3); GP action "
                f"length scale {ls[-1]:.1f} policy std",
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
                + (
                    ": the GP's Q barely depends on the action (its action length scale is "
                    "many policy stds), so Q_GP(s, a) is close to V(s) and the score times "
                    "V(s) remains, which only a baseline removes."
                    if flat
                    else "."
                ),
            )
        )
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
        gp_keys = ("gp", "gp-cf", "mc-cf", "all-action")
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
            f"noise alone), BQ {stats[(nN, 'bq')]['mse']:.2f}; "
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
    return Result(
        summary="; ".join(parts) + ".",
        figures={"pg_variance_gym": fig},
        tables=tables,
        comparisons=comps,
    )
