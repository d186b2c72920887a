"""Report reproduction, section ``rl``: GP-based approximate reinforcement learning (§2).

Every estimate is checked against an oracle: the linear-quadratic task (values, returns,
action values and gradients in closed form), large-sample Monte-Carlo values on Pendulum and
MountainCar, and shortest-path values of a maze with a wall.  Experiments:

* ``klstd-lqr`` (§2.5, eqs. 7-11): the one-pass recursion of eqs. (10)-(11) as printed,
  npml's bounded one-pass alternative (kernel RLS-TD in ALD coordinates) and batch LSTD
  against the exact value; cost per transition against the dictionary size.
* ``klstd-gym`` (§7's "larger real-life systems"): the same learners on Pendulum and
  MountainCar with a fixed policy, against large-sample Monte-Carlo values.
* ``laplacian-sparsification`` (§2.5.1, eq. 9): ALD alone against the Laplacian criterion as
  an admission test and as a replacement rule, on k-NN and eSIG graphs, over several seeds.
* ``pg-variance`` (§2.2.2, eqs. 3-4): mean squared error, angle, variance and paired bias of
  gradient estimates against the exact gradient, by number of roll-outs and return noise.
  Its off-LQ counterpart, ``pg-variance-gym`` (Pendulum and MountainCar against a
  large-sample Monte-Carlo reference), lives in :mod:`npml.experiments.rl_gradient`.
* ``pg-learning`` (§2.1-2.2, eqs. 1-4): learning curves on the linear-quadratic oracle.
* ``gibbs-exploration`` (§2.2.1, eq. 2): the exact value of the actions Gibbs exploration picks.
* ``pg-gym`` (§2.2 on gymnasium tasks and the simulated WAM, peers): learning curves measured
  by ``bench/bench_rl.py`` and stable-baselines3 (SB3 defaults or rl-baselines3-zoo's tuned
  settings) by ``bench/bench_rl_peers.py`` (too long for the page's time budget: the page
  reads their results files, with date and command), steps to each threshold side by side,
  and two oracles computed here: the best swing-up return from hanging down (dynamic
  programming) and a Jacobian-transpose PD controller on WAMReach.
* ``manifold-maze`` (§2.3, eqs. 5-6): the shortest-path GP against the Euclidean GP on a
  value function with a wall; ``maze-online``: the graph grown on line with temporal edges
  and both new-point rules, its features inside kernel-based Q-iteration (and LSPI) on
  ``npml/Maze-v0``, against Euclidean features and the exact optimal value.

Every compute function runs with one BLAS thread (see
:func:`npml.experiments._common_rl.experiment`).
"""

from __future__ import annotations

import copy
import json
import os
import time
import warnings
from pathlib import Path

import numpy as np
from sklearn.gaussian_process.kernels import RBF

from ..rl import (
    GPPolicyGradient,
    KernelLSTD,
    KernelRLSTD,
    LinearGaussianPolicy,
    LinearQuadraticTask,
    Transitions,
    batch_lstd,
)
from ._common_rl import _PG_ROWS, _pg_stats, _reinforce, experiment
from ._registry import Comparison, Context, Result, Table

_GAIN = np.array([[-1.0, -1.5]])
_ACTION_STD = 0.1


def _rel_rmse(pred, exact) -> float:
    return float(np.sqrt(np.mean((pred - exact) ** 2)) / np.std(exact))


# ============================================================================ §2.5 on LQ
@experiment(
    "rl",
    "klstd-lqr",
    title="One-pass kernel LSTD: eqs. (10)-(11) as printed, the bounded ALD-coordinate "
    "recursion, and batch LSTD, against the exact value",
    reproduces="Report §2.5 (eqs. 7-8, the sparsified kernel LSVA) and §2.5.2 (eqs. 10-11, "
    "the one-pass O(nk^2) update): value-function error of a linear policy on a "
    "linear-quadratic task with a closed-form value, by dictionary size and stream length.",
)
def klstd_lqr(ctx: Context) -> dict:
    task = LinearQuadraticTask()
    rng = ctx.rng("data")
    n_episodes = 30 if ctx.quick else 100
    S, _, R, S_next = task.rollouts(
        _GAIN, n_episodes=n_episodes, horizon=60, action_std=_ACTION_STD, random_state=rng
    )
    grid = rng.normal(scale=0.7, size=(500, 2))
    exact = task.value(grid, _GAIN, _ACTION_STD)
    kernel = RBF(1.0)
    rows = []
    thresholds = [0.1, 0.01, 1e-3] if ctx.quick else [0.3, 0.1, 0.03, 0.01, 1e-3]
    for thr in ctx.progress(thresholds, "ALD thresholds"):
        t0 = time.perf_counter()
        printed = KernelLSTD(kernel, discount=task.discount, ald_threshold=thr, max_basis=400)
        printed.fit(S, R, S_next)
        t_printed = time.perf_counter() - t0
        t0 = time.perf_counter()
        rls = KernelRLSTD(kernel, discount=task.discount, ald_threshold=thr, max_basis=400)
        rls.fit(S, R, S_next)
        t_rls = time.perf_counter() - t0
        w = batch_lstd(
            kernel, rls.basis_, S, R, S_next, discount=task.discount, regularization=1e-6
        )
        rows.append(
            [
                thr,
                printed.n_basis_,
                rls.n_basis_,
                _rel_rmse(printed.predict(grid), exact),
                _rel_rmse(rls.predict(grid), exact),
                _rel_rmse(kernel(grid, rls.basis_) @ w, exact),
                1e6 * t_printed / len(S),
                1e6 * t_rls / len(S),
            ]
        )
    # longer streams: does either recursion improve with more data?
    lengths = [1500, 6000] if ctx.quick else [1500, 6000, 24000]
    stream_rows = []
    Sl, _, Rl, Snl = task.rollouts(
        _GAIN,
        n_episodes=lengths[-1] // 60,
        horizon=60,
        action_std=_ACTION_STD,
        random_state=ctx.rng("long"),
    )
    for n in ctx.progress(lengths, "stream lengths"):
        a = KernelLSTD(kernel, discount=task.discount, ald_threshold=0.01).fit(
            Sl[:n], Rl[:n], Snl[:n]
        )
        b = KernelRLSTD(kernel, discount=task.discount, ald_threshold=0.01).fit(
            Sl[:n], Rl[:n], Snl[:n]
        )
        stream_rows.append(
            [n, _rel_rmse(a.predict(grid), exact), _rel_rmse(b.predict(grid), exact)]
        )
    # cost per transition against the dictionary size (fixed dictionaries)
    sizes = [25, 50, 100, 200] if ctx.quick else [25, 50, 100, 200, 400]
    n_time = 1000 if ctx.quick else 3000
    Sx, _, Rx, Snx = task.rollouts(
        _GAIN, n_episodes=n_time // 50, horizon=50, action_std=_ACTION_STD, random_state=rng
    )
    cost_rows = []
    for m in ctx.progress(sizes, "cost per update"):
        basis = rng.normal(scale=0.7, size=(m, 2))
        t0 = time.perf_counter()
        KernelLSTD(kernel, discount=task.discount, basis=basis).fit(Sx, Rx, Snx)
        per = (time.perf_counter() - t0) / len(Sx)
        t0 = time.perf_counter()
        KernelRLSTD(kernel, discount=task.discount, basis=basis).fit(Sx, Rx, Snx)
        per_rls = (time.perf_counter() - t0) / len(Sx)
        A = 1e-6 * np.eye(m)
        n_solve = 100
        t0 = time.perf_counter()
        for t in range(n_solve):  # the naive alternative: update A, re-solve A w = b
            u = kernel(Sx[t][None], basis)[0]
            A += np.outer(u, u - task.discount * kernel(Snx[t][None], basis)[0])
            np.linalg.solve(A, u)
        per_solve = (time.perf_counter() - t0) / n_solve
        cost_rows.append([m, 1e6 * per, 1e6 * per_rls, 1e6 * per_solve, per_solve / per])
    mm = np.array([r[0] for r in cost_rows], float)
    big = mm >= 100
    slopes = [
        float(
            np.polyfit(
                np.log(mm[big]), np.log([r[c] for r, b in zip(cost_rows, big, strict=True) if b]), 1
            )[0]
        )
        for c in (1, 2)
    ]
    return {
        "rows": rows,
        "stream_rows": stream_rows,
        "cost_rows": cost_rows,
        "slope": slopes[0],
        "slope_rls": slopes[1],
        "n_transitions": len(S),
    }


@klstd_lqr.render
def _(m: dict, ctx: Context) -> Result:
    import matplotlib.pyplot as plt

    rows, cost = np.array(m["rows"], float), np.array(m["cost_rows"], float)
    fig, axes = plt.subplots(1, 2, figsize=(11, 4), layout="constrained")
    axes[0].plot(rows[:, 1], rows[:, 3], "o-", label="one pass, eqs. (10)-(11) as printed")
    axes[0].plot(rows[:, 2], rows[:, 4], "s-", label="one pass, ALD coordinates (npml)")
    axes[0].plot(rows[:, 2], rows[:, 5], "^--", label="batch LSTD on the same dictionary")
    axes[0].set_xlabel("dictionary size m")
    axes[0].set_ylabel("value RMSE / std of the true value")
    axes[0].set_yscale("log")
    axes[0].legend(fontsize=8)
    axes[0].set_title("Value error against the exact LQR value")
    axes[1].loglog(cost[:, 0], cost[:, 1], "o-", label="eqs. (10)-(11) recursion")
    axes[1].loglog(cost[:, 0], cost[:, 2], "s-", label="ALD-coordinate recursion")
    axes[1].loglog(cost[:, 0], cost[:, 3], "^--", label="update A, re-solve")
    axes[1].set_xticks(cost[:, 0], [str(int(v)) for v in cost[:, 0]])
    axes[1].xaxis.set_minor_locator(plt.NullLocator())
    axes[1].set_xlabel("dictionary size m")
    axes[1].set_ylabel("time per transition (µs)")
    axes[1].legend(fontsize=8)
    axes[1].set_title(f"Cost per transition (slopes {m['slope']:.2f}, {m['slope_rls']:.2f})")
    best_printed = float(rows[:, 3].min())
    best_rls = float(rows[:, 4].min())
    best_batch = float(rows[:, 5].min())
    stream = m["stream_rows"]
    printed_improves = stream[-1][1] < 0.8 * stream[0][1]
    return Result(
        summary=(
            f"On {m['n_transitions']} transitions of a linear policy, the recursion of eqs. "
            f"(10)-(11) as printed reaches a value RMSE of {best_printed:.3f} of the value's "
            f"spread at best; npml's one-pass recursion in ALD coordinates reaches "
            f"{best_rls:.3f}, batch LSTD on the same dictionary {best_batch:.3f}. Longer "
            f"streams ({stream[0][0]} to {stream[-1][0]} transitions) take the printed "
            f"recursion from {stream[0][1]:.3f} to {stream[-1][1]:.3f} and the ALD-coordinate "
            f"one from {stream[0][2]:.3f} to {stream[-1][2]:.3f}. Both cost O(m²) per "
            f"transition (log-log slopes {m['slope']:.2f} and {m['slope_rls']:.2f} for "
            f"m ≥ 100), {m['cost_rows'][-1][4]:.0f}× less than re-solving at m = "
            f"{int(cost[-1, 0])}."
        ),
        figures={"klstd": fig},
        tables=[
            Table(
                "Value-function error (RMSE over 500 states / std of the true value) by ALD "
                "threshold",
                [
                    "ALD threshold",
                    "m (eqs. 10-11)",
                    "m (ALD coords)",
                    "eqs. (10)-(11)",
                    "ALD coordinates (npml)",
                    "batch LSTD, same dictionary",
                    "µs / transition (10-11)",
                    "µs / transition (ALD coords)",
                ],
                m["rows"],
            ),
            Table(
                "Stream length (ALD threshold 0.01)",
                ["transitions", "eqs. (10)-(11)", "ALD coordinates"],
                m["stream_rows"],
            ),
            Table(
                "Cost per transition on a fixed dictionary",
                [
                    "m",
                    "eqs. (10)-(11) (µs)",
                    "ALD coords (µs)",
                    "update + re-solve (µs)",
                    "ratio re-solve / (10-11)",
                ],
                m["cost_rows"],
            ),
        ],
        comparisons=[
            Comparison.judged(
                "cost per step reduced to O(k²)",
                "§2.5.2: from O(n³) to O(n k²)",
                f"log-log slope {m['slope']:.2f} of time per transition against m",
                m["slope"] < 2.3,
                if_agrees="The time per transition grows like m² once the products dominate "
                "Python overhead, as the report says.",
                if_differs="The time per transition grows faster than m² on this machine.",
            ),
            Comparison.judged(
                "the one-pass update of eqs. (10)-(11) gives an accurate value function",
                "§2.5.2 / §7: fast on-line updates to validate on larger systems (no number)",
                f"eqs. (10)-(11): {best_printed:.3f}; batch LSTD on the same dictionary: "
                f"{best_batch:.3f} (relative RMSE)",
                best_printed < 2 * best_batch,
                if_agrees="The printed recursion is within a factor 2 of batch LSTD.",
                if_differs="The printed recursion is far less accurate than batch LSTD on its "
                "own dictionary: when a state joins, A is bordered with the current "
                "transition only, while every earlier transition also has a large kernel "
                "value on the new state; the new weight is the TD error amplified by 1/v*. "
                + (
                    "More data helps it somewhat."
                    if printed_improves
                    else "More data does not fix it: additions keep happening late in the stream."
                ),
            ),
            Comparison.judged(
                "a one-pass O(m²) learner can match batch LSTD",
                "§2.5.2's aim: on-line updates at O(nk²) cost (no number)",
                f"ALD-coordinate recursion {best_rls:.3f} against batch {best_batch:.3f}",
                best_rls < 1.5 * best_batch,
                if_agrees="Representing states by their ALD projection coefficients (kernel "
                "RLS, Engel et al.) bounds the approximation by the ALD threshold: one pass "
                "at O(m²) per transition matches batch LSTD. This is npml's fix, not the "
                "report's equations.",
                if_differs="Even the ALD-coordinate recursion is worse than batch LSTD here.",
            ),
        ],
    )


# ============================================================================ §2.5 on gym
def _pendulum_policy(S):
    # a damped, noisy controller: the value is smooth but not quadratic
    return -0.3 * np.asarray(S)[:, 2:3]


def _mc_values(
    env_id, internal, policy_std, policy_mean, gamma, n_rollouts, horizon, rng, set_state
):
    """Large-sample Monte-Carlo value of each start state (the oracle off the LQ task)."""
    import gymnasium as gym

    import npml.envs  # noqa: F401

    env = gym.make(env_id).unwrapped
    out = np.zeros(len(internal))
    se = np.zeros(len(internal))
    disc = gamma ** np.arange(horizon)
    for i, x in enumerate(internal):
        rets = []
        for _ in range(n_rollouts):
            env.reset(seed=int(rng.integers(2**31)))
            obs = set_state(env, x)
            ret = np.zeros(horizon)
            for t in range(horizon):
                a = policy_mean(obs[None])[0] + policy_std * rng.standard_normal(1)
                obs, r, term, _, _ = env.step(a.astype(np.float32))
                ret[t] = r
                if term:
                    break
            rets.append(ret @ disc)
        out[i] = np.mean(rets)
        se[i] = np.std(rets, ddof=1) / np.sqrt(n_rollouts)
    return out, se


def _set_pendulum(env, x):
    env.state = np.array(x, float)
    return env._get_obs()


def _set_mountaincar(env, x):
    env.state = np.array(x, float)
    return np.array(env.state, dtype=np.float32)


def _mountaincar_policy(S):
    # push along the velocity: an energy-pumping controller that often reaches the flag
    return np.where(np.asarray(S)[:, 1:2] >= 0, 1.0, -1.0)


@experiment(
    "rl",
    "klstd-gym",
    title="Kernel LSTD on Pendulum and MountainCar against large-sample Monte-Carlo values",
    reproduces="Report §2.5.2 and §7 ('validate the fast on-line updates from eq. (11) for "
    "larger real-life systems'): value of a fixed noisy policy learned in one pass from "
    "gymnasium roll-outs, against Monte-Carlo values from many roll-outs per test state.",
)
def klstd_gym(ctx: Context) -> dict:
    from ..rl import collect_rollouts

    rows = []
    specs = [
        (
            "Pendulum-v1",
            _pendulum_policy,
            0.5,
            0.9,
            RBF([0.5, 0.5, 2.0]),
            _set_pendulum,
            lambda S: np.c_[np.arctan2(S[:, 1], S[:, 0]), S[:, 2]],
        ),
        (
            "MountainCarContinuous-v0",
            _mountaincar_policy,
            0.3,
            0.95,
            RBF([0.15, 0.015]),
            _set_mountaincar,
            lambda S: S,
        ),
    ]
    n_train = 20 if ctx.quick else 60
    n_test = 15 if ctx.quick else 40
    n_mc = 8 if ctx.quick else 25
    for env_id, mean_fn, std, gamma, kernel, set_state, to_internal in ctx.progress(specs, "tasks"):
        rng = ctx.rng(env_id)

        def act(S, r, mean_fn=mean_fn, std=std):
            return mean_fn(S) + std * r.standard_normal((len(S), 1))

        horizon = 200 if env_id.startswith("Pendulum") else 400
        import gymnasium as gym

        env = gym.wrappers.TimeLimit(gym.make(env_id).unwrapped, horizon)
        data = collect_rollouts(env, act, n_episodes=n_train, random_state=rng)
        test_idx = rng.choice(len(data), size=n_test, replace=False)
        test_states = data.states[test_idx]
        mc_horizon = int(np.ceil(np.log(1e-3) / np.log(gamma)))
        exact, se = _mc_values(
            env_id, to_internal(test_states), std, mean_fn, gamma, n_mc, mc_horizon, rng, set_state
        )
        for name, model in [
            ("eqs. (10)-(11) as printed", KernelLSTD(kernel, discount=gamma, ald_threshold=1e-2)),
            ("ALD coordinates (npml)", KernelRLSTD(kernel, discount=gamma, ald_threshold=1e-2)),
        ]:
            t0 = time.perf_counter()
            model.fit(data)
            sec = time.perf_counter() - t0
            rows.append(
                [
                    env_id,
                    name,
                    model.n_basis_,
                    _rel_rmse(model.predict(test_states), exact),
                    1e6 * sec / len(data),
                ]
            )
            if name.startswith("ALD"):
                w = batch_lstd(
                    kernel,
                    model.basis_,
                    data.states,
                    data.rewards,
                    data.next_states,
                    discount=gamma,
                    terminal=data.terminated,
                    regularization=1e-6,
                )
                rows.append(
                    [
                        env_id,
                        "batch LSTD, same dictionary",
                        model.n_basis_,
                        _rel_rmse(kernel(test_states, model.basis_) @ w, exact),
                        None,
                    ]
                )
        # the oracle's own noise: its standard errors relative to the values' spread
        rows.append(
            [
                env_id,
                "(Monte-Carlo oracle's standard error)",
                None,
                float(np.sqrt(np.mean(se**2)) / np.std(exact)),
                None,
            ]
        )
    return {"rows": rows, "n_train": n_train, "n_test": n_test, "n_mc": n_mc}


@klstd_gym.render
def _(m: dict, ctx: Context) -> Result:
    rows = m["rows"]
    by = {(r[0], r[1]): r[3] for r in rows}
    comps = []
    for env_id in ("Pendulum-v1", "MountainCarContinuous-v0"):
        printed = by[(env_id, "eqs. (10)-(11) as printed")]
        ald = by[(env_id, "ALD coordinates (npml)")]
        batch = by[(env_id, "batch LSTD, same dictionary")]
        comps.append(
            Comparison.judged(
                f"one-pass value learning on {env_id}",
                "§7: validate the on-line updates of eq. (11) on larger systems (no number)",
                f"relative RMSE: eqs. (10)-(11) {printed:.3f}, ALD coordinates {ald:.3f}, "
                f"batch LSTD {batch:.3f}",
                ald <= printed,
                if_agrees="The bounded recursion is at least as accurate as the printed one.",
                if_differs="Here the printed recursion is the more accurate one.",
            )
        )
    return Result(
        summary=(
            f"Values of a fixed noisy policy learned in one pass from {m['n_train']} "
            f"episodes, against Monte-Carlo values of {m['n_test']} test states "
            f"({m['n_mc']} roll-outs each): "
            + "; ".join(f"{r[0]} {r[1]}: {r[3]:.3f}" for r in rows if r[2] is not None)
            + "."
        ),
        tables=[
            Table(
                "Value RMSE relative to the spread of the Monte-Carlo values",
                ["task", "learner", "dictionary size", "relative RMSE", "µs per transition"],
                rows,
                note="The oracle row is the Monte-Carlo values' own standard error "
                "relative to their spread: errors below it cannot be told apart.",
            )
        ],
        comparisons=comps,
    )


# ============================================================================ §2.5.1
@experiment(
    "rl",
    "laplacian-sparsification",
    title="Dictionary selection for kernel LSTD: ALD alone, Laplacian admission and "
    "replacement, k-NN and eSIG graphs, over several seeds",
    reproduces="Report §2.5.1, eq. (9): the graph-Laplacian importance "
    "mu(s_i) = sum_j A_ij (f(s_i) - f(s_j))^2 decides inclusion (admission) or dropping "
    "(replacement) of dictionary states; graphs by k nearest neighbours and by the extended "
    "sphere of influence; value error against the exact LQR value, its spread over seeds.",
)
def laplacian_sparsification(ctx: Context) -> dict:
    task = LinearQuadraticTask()
    seeds = range(2 if ctx.quick else 4)
    caps = [10, 20] if ctx.quick else [10, 20, 40]
    rules = {
        "ALD only": {},
        "Laplacian admission, k-NN": {"admission": "laplacian", "graph": "knn"},
        "Laplacian admission, eSIG": {
            "admission": "laplacian",
            "graph": "esig",
            "graph_neighbors": 1,
        },
        "Laplacian replacement, k-NN": {"replacement": "laplacian", "graph": "knn"},
        "Laplacian replacement, eSIG": {
            "replacement": "laplacian",
            "graph": "esig",
            "graph_neighbors": 1,
        },
    }
    err = {(c, r): [] for c in caps for r in rules}
    grid_rng = ctx.rng("grid")
    grid = grid_rng.normal(scale=0.7, size=(500, 2))
    exact = task.value(grid, _GAIN, _ACTION_STD)
    jobs = [(s, c, r) for s in seeds for c in caps for r in rules]
    data = {}
    for s in seeds:
        data[s] = task.rollouts(
            _GAIN,
            n_episodes=25 if ctx.quick else 50,
            horizon=60,
            action_std=_ACTION_STD,
            random_state=ctx.rng(f"seed{s}"),
        )
    for s, c, r in ctx.progress(jobs, "seeds x sizes x rules"):
        S, _, R, Sn = data[s]
        model = KernelRLSTD(
            RBF(1.0), discount=task.discount, ald_threshold=1e-3, max_basis=c, **rules[r]
        ).fit(S, R, Sn)
        w = batch_lstd(
            RBF(1.0), model.basis_, S, R, Sn, discount=task.discount, regularization=1e-6
        )
        err[(c, r)].append(_rel_rmse(RBF(1.0)(grid, model.basis_) @ w, exact))
    rows = []
    for c in caps:
        for r in rules:
            e = np.array(err[(c, r)])
            rows.append(
                [
                    c,
                    r,
                    float(np.median(e)),
                    float(np.std(e)),
                    float(np.percentile(e, 75) - np.percentile(e, 25)),
                ]
            )
    return {"rows": rows, "n_seeds": len(seeds), "caps": caps, "rules": list(rules)}


@laplacian_sparsification.render
def _(m: dict, ctx: Context) -> Result:
    import matplotlib.pyplot as plt

    rows = m["rows"]
    tab = {(r[0], r[1]): r for r in rows}
    fig, ax = plt.subplots(figsize=(8, 4), layout="constrained")
    for i, rule in enumerate(m["rules"]):
        med = [tab[(c, rule)][2] for c in m["caps"]]
        sd = [tab[(c, rule)][3] for c in m["caps"]]
        ax.errorbar(
            np.array(m["caps"]) * (1 + 0.03 * (i - 2)),
            med,
            yerr=sd,
            marker="o",
            capsize=3,
            label=rule,
        )
    ax.set_xscale("log")
    ax.set_xticks(m["caps"], [str(c) for c in m["caps"]])
    ax.set_xlabel("dictionary size")
    ax.set_ylabel("value RMSE / std (median ± std over seeds)")
    ax.legend(fontsize=7)
    ax.set_title("LSTD on the chosen dictionary, linear-quadratic task")
    wins_precise = sum(
        min(tab[(c, r)][2] for r in m["rules"] if r != "ALD only") < tab[(c, "ALD only")][2]
        for c in m["caps"]
    )
    wins_stable = sum(
        min(tab[(c, r)][3] for r in m["rules"] if r != "ALD only") < tab[(c, "ALD only")][3]
        for c in m["caps"]
    )
    n = len(m["caps"])
    return Result(
        summary=(
            f"Over {m['n_seeds']} seeds, the best Laplacian rule is more precise than ALD alone "
            f"(median relative RMSE of LSTD on the chosen dictionary) at {wins_precise} of {n} "
            f"dictionary sizes and more stable (smaller spread over seeds) at {wins_stable} of "
            f"{n}."
        ),
        figures={"laplacian": fig},
        tables=[
            Table(
                "Value RMSE relative to the std of the true value (LSTD on the chosen "
                "dictionary), over seeds",
                ["dictionary size", "selection", "median", "std over seeds", "interquartile range"],
                rows,
                note="eSIG: npml's reading, the sphere-of-influence graph of order 1 "
                "(nearest-neighbour balls that intersect); k-NN: 5 neighbours. "
                "Learner: the ALD-coordinate recursion (KernelRLSTD).",
            )
        ],
        comparisons=[
            Comparison.judged(
                "Laplacian sparsification gives more precise value functions",
                "§2.5.1: 'more precise when compared to the results of the classical methods'",
                f"best Laplacian rule better in {wins_precise} of {n} sizes",
                wins_precise > n / 2,
                if_agrees="Holds at most dictionary sizes on this task.",
                if_differs="Not on this task: on a smooth quadratic value the criterion puts "
                "states where V is steep, which is not where the error is largest.",
            ),
            Comparison.judged(
                "... and more stable ones",
                "§2.5.1: 'the new functions are more stable'",
                f"smaller spread over seeds in {wins_stable} of {n} sizes",
                wins_stable > n / 2,
                if_agrees="The spread over seeds is smaller with a Laplacian rule at most sizes.",
                if_differs="The spread over seeds is not smaller with the Laplacian rules here.",
            ),
        ],
    )


# ============================================================================ §2.2.2
_PG_GAIN = np.array([[-0.5, -0.5]])
_PG_STD, _PG_H = 0.3, 30


@experiment(
    "rl",
    "pg-variance",
    title="Policy-gradient estimates: Monte-Carlo, GP action values, GP baselines, all-action "
    "and Bayesian quadrature against the exact gradient",
    reproduces="Report §2.2.2, eqs. (3)-(4), measured as the Bayesian policy gradient papers "
    "do: mean squared error and angle of the estimate against the true gradient (closed form "
    "on the linear-quadratic task), against the number of roll-outs, over many repetitions, "
    "for several levels of return noise; variance and paired bias.",
)
def pg_variance(ctx: Context) -> dict:
    from ..gaussian_process import SparseOnlineGPRegressor

    policy = LinearGaussianPolicy(_PG_GAIN, _PG_STD)
    noises = [0.0, 5.0] if ctx.quick else [0.0, 2.0, 5.0, 10.0]
    episodes = [5, 20] if ctx.quick else [5, 10, 20, 40]
    reps = 4 if ctx.quick else 12
    out = {"noises": noises, "episodes": episodes, "reps": reps, "cells": []}
    base = LinearQuadraticTask()
    exact = base.expected_return_gradient(_PG_GAIN, horizon=_PG_H, action_std=_PG_STD).ravel()
    out["exact"] = exact
    pilot_rng = ctx.rng("pilot")
    for noise in ctx.progress(noises, "return noise"):
        task = LinearQuadraticTask(reward_noise_std=noise)
        # GP hyperparameters by marginal likelihood once per noise level, on a pilot batch
        pilot = Transitions.from_arrays(
            *task.rollouts(
                _PG_GAIN, n_episodes=30, horizon=_PG_H, action_std=_PG_STD, random_state=pilot_rng
            )[:3],
            episode_length=_PG_H,
        )
        fit = GPPolicyGradient("gp", discount=task.discount, random_state=ctx.seed_for("gp"))
        fit.gradient(policy, pilot)
        reg = SparseOnlineGPRegressor(
            fit.q_model_.kernel_, alpha=fit.q_model_.noise_variance_, capacity=150, tol=1e-3
        )
        share = _noise_share(task, noise, pilot_rng)

        def q_exact(S, A, steps, task=task):
            return task.action_value(S, A, steps, _PG_GAIN, horizon=_PG_H, action_std=_PG_STD)

        g = task.discount
        ests = {
            "mc": GPPolicyGradient("mc", discount=g),
            "mc-mean": GPPolicyGradient("mc", baseline="mean", discount=g),
            "oracle": GPPolicyGradient("oracle", q_function=q_exact, discount=g),
            "gp": GPPolicyGradient("gp", regressor=reg, discount=g),
            "gp-cf": GPPolicyGradient("gp", baseline="crossfit", regressor=reg, discount=g),
            "mc-cf": GPPolicyGradient("mc", baseline="crossfit", regressor=reg, discount=g),
            "all-action": GPPolicyGradient("all-action", regressor=reg, discount=g),
            "bq": GPPolicyGradient("bq", discount=g),
            "bq2": GPPolicyGradient("bq2", discount=g),
        }
        ls = np.asarray(fit.q_model_.kernel_.k2.length_scale, float)
        for n in episodes:
            grads = {k: [] for k in _PG_ROWS}
            for rep in range(reps):
                data = Transitions.from_arrays(
                    *task.rollouts(
                        _PG_GAIN,
                        n_episodes=n,
                        horizon=_PG_H,
                        action_std=_PG_STD,
                        random_state=ctx.rng(f"{noise}-{n}-{rep}"),
                    )[:3],
                    episode_length=_PG_H,
                )
                for k, est in ests.items():
                    grads[k].append(est.gradient(policy, data))
                grads["reinforce"].append(_reinforce(policy, data, g))
            out["cells"].append(
                {
                    "noise": noise,
                    "episodes": n,
                    "share": share,
                    "length_scales": ls,
                    "grads": {k: np.array(v) for k, v in grads.items()},
                }
            )
    return out


def _noise_share(task, noise, rng) -> float:
    """Share of the return's variance that is reward noise (Monte-Carlo, 400 episodes)."""
    clean = LinearQuadraticTask(reward_noise_std=0.0)
    R = clean.rollouts(
        _PG_GAIN, n_episodes=400, horizon=_PG_H, action_std=_PG_STD, random_state=rng
    )[2].reshape(400, _PG_H)
    ret = R @ (task.discount ** np.arange(_PG_H))
    noise_var = noise**2 * np.sum(task.discount ** (2 * np.arange(_PG_H)))
    return float(noise_var / (noise_var + ret.var()))


@pg_variance.render
def _(m: dict, ctx: Context) -> Result:
    import matplotlib.pyplot as plt

    exact = np.asarray(m["exact"])
    stats = {}
    for cell in m["cells"]:
        mc = np.asarray(cell["grads"]["mc"])
        for k in _PG_ROWS:
            stats[(cell["noise"], cell["episodes"], k)] = _pg_stats(
                np.asarray(cell["grads"][k]), exact, mc
            )
    shares = {c["noise"]: c["share"] for c in m["cells"]}
    noises, episodes = m["noises"], m["episodes"]
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.5), layout="constrained")
    hi = noises[-1]
    for k, label in _PG_ROWS.items():
        axes[0].loglog(episodes, [stats[(hi, n, k)]["mse"] for n in episodes], "o-", label=label)
    axes[0].set_xticks(episodes, [str(n) for n in episodes])
    axes[0].xaxis.set_minor_locator(plt.NullLocator())
    axes[0].set_xlabel("roll-outs per estimate")
    axes[0].set_ylabel("MSE / ||true gradient||²")
    axes[0].set_title(
        f"Return noise σ = {hi:g} per step ({100 * shares[hi]:.0f}% of the return variance)",
        fontsize=9,
    )
    n0 = episodes[min(1, len(episodes) - 1)]
    for k in ("mc", "oracle", "gp", "mc-cf", "all-action"):
        ratio = [stats[(z, n0, k)]["var"] / stats[(z, n0, "mc")]["var"] for z in noises]
        axes[1].plot([100 * shares[z] for z in noises], ratio, "o-", label=_PG_ROWS[k])
    axes[1].set_yscale("log")
    axes[1].set_xlabel("reward noise, % of the return's variance")
    axes[1].set_ylabel("variance / variance of eq. (3)")
    axes[1].set_title(f"Variance ratio against return noise ({n0} roll-outs)", fontsize=9)
    fig.legend(*axes[0].get_legend_handles_labels(), loc="outside lower center", ncol=3, fontsize=7)
    rows = []
    for z in noises:
        for n in episodes:
            for k, label in _PG_ROWS.items():
                s = stats[(z, n, k)]
                rows.append(
                    [
                        z,
                        n,
                        label,
                        s["mse"],
                        s["var"],
                        s["bias"],
                        s["bias_z"],
                        s["paired"],
                        s["angle"],
                    ]
                )
    # verdicts on the noisiest setting with the most roll-outs
    nN = episodes[-1]
    v_mc = stats[(hi, nN, "mc")]["var"]
    v_gp = stats[(hi, nN, "gp")]["var"]
    v_or = stats[(hi, nN, "oracle")]["var"]
    v_or0 = stats[(noises[0], nN, "oracle")]["var"] / stats[(noises[0], nN, "mc")]["var"]
    v_cf = stats[(hi, nN, "mc-cf")]["var"]
    # the baseline over every cell: variance ratio and the largest |bias| / SE
    cf_ratios = [
        stats[(z, n, "mc-cf")]["var"] / stats[(z, n, "mc")]["var"] for z in noises for n in episodes
    ]
    cf_z = max(stats[(z, n, "mc-cf")]["bias_z"] for z in noises for n in episodes)
    cf_half = sum(r < 0.5 for r in cf_ratios)
    v_cf0 = stats[(noises[0], nN, "mc-cf")]["var"] / stats[(noises[0], nN, "mc")]["var"]
    aa = stats[(hi, nN, "all-action")]
    aa0 = stats[(noises[0], nN, "all-action")]
    bq, rf = stats[(hi, nN, "bq")], stats[(hi, nN, "reinforce")]
    bq2 = stats[(hi, nN, "bq2")]
    return Result(
        summary=(
            f"With {nN} roll-outs and return noise at {100 * shares[hi]:.0f}% of the return's "
            f"variance, the GP action values of eq. (4) change the gradient's variance by "
            f"×{v_gp / v_mc:.2f} against Monte-Carlo returns, the exact Q at the sampled "
            f"actions ×{v_or / v_mc:.2f}; without reward noise the exact Q gives ×{v_or0:.2f}"
            + (
                " (the variance is then the score times V(s), which only a baseline removes). "
                if v_or0 > 0.8
                else ". "
            )
            + f"The "
            f"cross-fitted GP baseline gives ×{v_cf0:.2f} without reward noise and "
            f"×{v_cf / v_mc:.2f} at the highest noise (largest |bias|/SE over all cells "
            f"{cf_z:.1f}); npml's all-action gradient has MSE {aa0['mse']:.2f} without reward "
            f"noise (MC {stats[(noises[0], nN, 'mc')]['mse']:.1f}) at relative bias "
            f"{aa0['bias']:.2f} and mean angle {aa0['angle']:.0f}°, and {aa['mse']:.2f} (MC "
            f"{stats[(hi, nN, 'mc')]['mse']:.1f}, angle {aa['angle']:.0f}°) at the highest."
        ),
        figures={"pg_variance": fig},
        tables=[
            Table(
                f"Gradient estimates over {m['reps']} independent batches per cell, relative to "
                "the exact gradient (finite differences of the closed-form expected return)",
                [
                    "reward noise σ",
                    "roll-outs",
                    "estimator",
                    "MSE",
                    "variance",
                    "|bias|",
                    "max |bias| / SE",
                    "|paired diff. to eq. 3|",
                    "mean angle (°)",
                ],
                rows,
                note="Linear Gaussian policy a = K s + 0.3 e, K = [-0.5, -0.5], horizon 30, "
                "discount 0.95; all normalised by ||true gradient||². GP of Q on (standardised s, "
                "(a - Ks)/0.3): ARD RBF, hyperparameters by marginal likelihood once per noise "
                "level on a pilot batch, sparse on-line GP with 150 basis vectors. 'Paired' is "
                "the mean difference to eq. (3) on the same roll-outs.",
            )
        ],
        comparisons=[
            Comparison.judged(
                "GP action values reduce the variance of the policy gradient",
                "§2.2.2: 'the variance of the estimation can be significantly reduced'",
                f"variance ×{v_gp / v_mc:.2f} (eq. 4) and ×{v_or / v_mc:.2f} (exact Q) against "
                "eq. (3)",
                v_gp < 0.5 * v_mc,
                if_agrees="With enough return noise, eq. (4) halves the variance or better.",
                if_differs=(
                    "Eq. (4) as stated does not. Without reward noise even the exact Q at the "
                    f"sampled actions gives ×{v_or0:.2f}: the variance is the score times V(s), "
                    "which only a baseline removes. "
                    + (
                        f"With this much return noise the exact Q does reach ×{v_or / v_mc:.2f}"
                        ", so the claim can hold; the GP's estimate of Q is what falls short."
                        if v_or < 0.5 * v_mc
                        else "Even with this much return noise the exact Q does not halve it."
                    )
                ),
            ),
            Comparison.judged(
                "a GP baseline fitted on other episodes removes variance without bias",
                "npml's reading of §2.2.2 (the GP as a baseline; not in the report)",
                f"variance ratio below 0.5 in {cf_half} of {len(cf_ratios)} cells "
                f"(×{v_cf0:.2f} without reward noise, {nN} roll-outs); "
                f"largest |bias|/SE {cf_z:.1f}",
                cf_half > len(cf_ratios) / 2 and cf_z < 3.5,
                if_agrees="Cross-fitting makes the baseline independent of each episode's "
                "actions, so the estimate stays unbiased while the variance drops.",
                if_differs="The cross-fitted baseline does not both halve the variance in most "
                "cells and stay unbiased here (with much reward noise the GP of the baseline "
                "is itself noisy).",
            ),
            Comparison.judged(
                "Bayesian quadrature beats Monte-Carlo on gradient MSE",
                "Ghavamzadeh & Engel 2007 (not the report): BQ has lower MSE than MC for "
                "few sample paths",
                f"MSE: BQ {bq['mse']:.1f}, REINFORCE on path returns {rf['mse']:.1f}; "
                f"BQ Model 2 {bq2['mse']:.1f} (with the Fisher matrix of the same paths its "
                "mean is REINFORCE's shrunk by M/(M+σ²))",
                bq["mse"] < rf["mse"],
                if_agrees="BQ (quadratic Fisher kernel) is more accurate than the path-return "
                "Monte-Carlo estimate it replaces.",
                if_differs="Not here: with a time-varying state distribution and the Fisher "
                "information estimated from the same few paths, the quadratic Fisher kernel "
                "does not help.",
            ),
        ],
    )


# ============================================================================ §2.1-2.2
def _lq_learning(ctx: Context, methods: dict, seeds, n_iter: int):
    from ..rl import PolicyGradientLearner
    from ..rl.tasks import METHODS

    task = LinearQuadraticTask()
    H, std = 30, 0.3
    curves = {}
    jobs = [(name, s) for name in methods for s in seeds]
    for name, seed in ctx.progress(jobs, "learning runs"):
        kwargs, exploration = METHODS[methods[name][0]]
        est = GPPolicyGradient(
            discount=task.discount,
            capacity=60,
            reuse=methods[name][1],
            random_state=ctx.seed_for(name),
            **kwargs,
        )
        learner = PolicyGradientLearner(
            "npml/LinearQuadratic-v0",
            LinearGaussianPolicy(np.array([[-0.2, -0.2]]), std),
            estimator=est,
            exploration=exploration,
            episodes_per_iter=10,
            learning_rate=0.05,
            random_state=ctx.seed_for(f"{name}-{seed}"),
        )
        J = [task.expected_return(learner.policy.gain, horizon=H, action_std=std)]
        for _ in range(n_iter):
            learner.learn(1)  # one iteration of 10 episodes
            try:
                J.append(task.expected_return(learner.policy_.gain, horizon=H, action_std=std))
            except ValueError:
                J.append(float("nan"))
        curves.setdefault(name, []).append(J)
    # the oracle row: the same Adam steps on the exact gradient (what the step size allows)
    K = np.array([[-0.2, -0.2]])
    m1, v1 = np.zeros_like(K), np.zeros_like(K)
    J = [task.expected_return(K, horizon=H, action_std=std)]
    for t in range(1, n_iter + 1):
        g = task.expected_return_gradient(K, horizon=H, action_std=std)
        m1, v1 = 0.9 * m1 + 0.1 * g, 0.999 * v1 + 0.001 * g**2
        K = K + 0.05 * (m1 / (1 - 0.9**t)) / (np.sqrt(v1 / (1 - 0.999**t)) + 1e-8)
        J.append(task.expected_return(K, horizon=H, action_std=std))
    curves[_EXACT_GRADIENT] = [J] * len(seeds)
    J_opt = task.expected_return(task.optimal_gain(), horizon=H, action_std=std)
    return {k: np.array(v) for k, v in curves.items()}, float(J_opt)


_EXACT_GRADIENT = "exact gradient (oracle), same Adam steps"


@experiment(
    "rl",
    "pg-learning",
    title="Policy-gradient learning on the linear-quadratic oracle: Monte-Carlo, GP action "
    "values, GP baseline, GP-variance (eq. 1) and Gibbs (eq. 2) exploration",
    reproduces="Report §2.1-2.2 (eqs. 1-4 inside the learning loop): exact expected return "
    "of the linear Gaussian policy along Adam steps, median and quartiles over seeds, "
    "against the optimal LQR return; §2.1's re-use of the GP across iterations.",
)
def pg_learning(ctx: Context) -> dict:
    methods = {
        "Monte-Carlo (eq. 3)": ("mc", False),
        "GP action values (eq. 4)": ("gp", False),
        "cross-fitted GP baseline": ("gp-baseline", False),
        "GP-variance exploration (eq. 1), GP baseline": ("gp-variance", False),
        "Gibbs exploration (eq. 2), all-action gradient": ("gibbs", False),
    }
    if not ctx.quick:
        methods["GP action values, GP re-used (§2.1)"] = ("gp", True)
    seeds = range(2 if ctx.quick else 5)
    n_iter = 3 if ctx.quick else 10
    curves, J_opt = _lq_learning(ctx, methods, seeds, n_iter)
    return {
        "curves": curves,
        "J_opt": J_opt,
        "steps_per_iter": 300,
        "n_iter": n_iter,
        "n_seeds": len(seeds),
    }


@pg_learning.render
def _(m: dict, ctx: Context) -> Result:
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 4.5), layout="constrained")
    steps = np.arange(m["n_iter"] + 1) * m["steps_per_iter"]
    rows = []
    J0 = None
    for name, c in m["curves"].items():
        c = np.asarray(c, float)
        med = np.nanmedian(c, 0)
        lo, hi = np.nanpercentile(c, 25, 0), np.nanpercentile(c, 75, 0)
        ax.plot(steps, med, label=name)
        ax.fill_between(steps, lo, hi, alpha=0.15)
        J0 = float(np.nanmedian(c[:, 0]))
        gap = (np.nanmedian(c[:, -1]) - J0) / (m["J_opt"] - J0)
        rows.append([name, J0, float(np.nanmedian(c[:, -1])), float(gap)])
    ax.axhline(m["J_opt"], color="k", ls="--", lw=1, label="optimal linear policy")
    ax.set_xlabel("environment steps")
    ax.set_ylabel("exact expected return (median, quartiles)")
    ax.legend(fontsize=7, loc="lower right")
    ax.set_title(f"Linear-quadratic task, {m['n_seeds']} seeds")
    gap = {r[0]: r[3] for r in rows}
    mc = gap["Monte-Carlo (eq. 3)"]
    gp = gap["GP action values (eq. 4)"]
    base = gap["cross-fitted GP baseline"]
    var = gap["GP-variance exploration (eq. 1), GP baseline"]
    gib = gap["Gibbs exploration (eq. 2), all-action gradient"]
    comps = [
        Comparison.judged(
            "GP-based gradients learn faster than Monte-Carlo ones",
            "§2.2: lower-variance GP gradients (no learning curve given)",
            f"share of the gap to the optimum closed: MC {100 * mc:.0f}%, eq. (4) "
            f"{100 * gp:.0f}%, GP baseline {100 * base:.0f}%",
            max(gp, base) > mc,
            if_agrees="A GP-based estimate closes more of the gap than Monte-Carlo returns.",
            if_differs="Monte-Carlo returns learn as fast as the GP-based estimates here.",
            note=(
                "The exact gradient with the same Adam steps closes "
                f"{100 * gap[_EXACT_GRADIENT]:.0f}%: "
                "what the step size and iteration count allow; a method below 0% moved "
                "away from the optimum (its gradient noise exceeds the signal at 10 "
                "episodes per step)."
                if _EXACT_GRADIENT in gap
                else ""
            ),
        ),
        Comparison.judged(
            "exploring where the GP is uncertain (eq. 1) helps",
            "§2.2.1: the GP variance sets the exploration radius",
            f"gap closed: GP-variance {100 * var:.0f}%, fixed exploration {100 * base:.0f}% "
            "(same estimator)",
            var > base,
            if_agrees="Exploration scaled by the GP's variance learns faster than fixed "
            "exploration with the same estimator.",
            if_differs="Not faster than fixed exploration with the same estimator here.",
        ),
        Comparison.judged(
            "Gibbs exploration (eq. 2) inside the loop",
            "§2.2.1: the GP mean steers size and direction of exploration",
            f"gap closed: Gibbs {100 * gib:.0f}%, Monte-Carlo {100 * mc:.0f}%",
            gib > mc,
            if_agrees="Learning with Gibbs exploration (and the all-action gradient it "
            "needs) beats Monte-Carlo policy gradients.",
            if_differs="Learning with Gibbs exploration does not beat Monte-Carlo here.",
        ),
    ]
    reuse_key = "GP action values, GP re-used (§2.1)"
    if reuse_key in gap:
        comps.append(
            Comparison.judged(
                "re-using the GP model across policy updates",
                "§2.1: re-use of the training data and of the model (no number given)",
                f"gap closed: re-used {100 * gap[reuse_key]:.0f}%, refitted {100 * gp:.0f}%",
                gap[reuse_key] >= gp,
                if_agrees="Streaming each batch into one GP learns at least as fast as "
                "refitting, at a lower cost.",
                if_differs="The returns change with the policy, so the streamed GP mixes old and "
                "new targets; refitting learns faster, re-use is cheaper.",
            )
        )
    return Result(
        summary=(
            f"After {m['n_iter']} iterations of 10 episodes (median of {m['n_seeds']} seeds), "
            + ", ".join(f"{r[0]} closes {100 * r[3]:.0f}%" for r in rows)
            + " of the gap to the optimal linear policy's return."
        ),
        figures={"pg_learning": fig},
        tables=[
            Table(
                "Exact expected return before and after learning (medians over seeds)",
                ["method", "start", "end", "share of the gap closed"],
                rows,
                note=f"Optimal linear policy return {m['J_opt']:.3f}; Adam steps of "
                "0.05 on K; the GP methods use a sparse on-line GP of 60 basis "
                "vectors with hyperparameters learned on the first batch.",
            )
        ],
        comparisons=comps,
    )


# ============================================================================ §2.2.1
@experiment(
    "rl",
    "gibbs-exploration",
    title="Gibbs exploration around the controller, guided by the GP action values",
    reproduces="Report §2.2.1, eq. (2): exploratory actions drawn from "
    "pi(a|s) ∝ exp(beta Q_GP(s, a) exp(-|a - c(s)|^2 / 2 sigma_e^2)) against Gaussian "
    "exploration of the same width; the exact action value of each explored action (LQR).",
)
def gibbs_exploration(ctx: Context) -> dict:
    from ..rl import GibbsExplorationPolicy

    task = LinearQuadraticTask()
    gain, std, horizon = np.array([[-0.5, -0.5]]), 0.3, 30
    policy = LinearGaussianPolicy(gain, std)
    rng = ctx.rng("data")
    S, A, R, _ = task.rollouts(
        gain, n_episodes=20 if ctx.quick else 40, horizon=horizon, action_std=std, random_state=rng
    )
    est = GPPolicyGradient(
        "gp", discount=task.discount, capacity=100, random_state=ctx.seed_for("gp")
    )
    est.gradient(policy, S, A, R, horizon)  # fits the GP of Q
    q_gp = est.q_function_(policy)
    P, c = task.value_matrix(gain, std)

    def q_exact(Sx, Ax):  # r(s, a) + gamma E[V(s')] under the same policy afterwards
        nxt = Sx @ task.A.T + Ax @ task.B.T
        r = -(np.einsum("ni,ij,nj->n", Sx, task.Q, Sx) + np.einsum("ni,ij,nj->n", Ax, task.R, Ax))
        ev = -np.einsum("ni,ij,nj->n", nxt, P, nxt) - task.noise_std**2 * np.trace(P) - c
        return r + task.discount * ev

    states = rng.normal(scale=0.7, size=(200 if ctx.quick else 500, 2))
    base = q_exact(states, states @ gain.T)
    gauss = states @ gain.T + std * rng.standard_normal((len(states), 1))
    rows = [
        [
            "Gaussian, std 0.3",
            float(np.mean(q_exact(states, gauss) - base)),
            float(np.mean(np.abs(gauss - states @ gain.T))),
        ]
    ]
    for beta in ctx.progress([0.3, 1.0, 3.0, 10.0], "inverse temperatures"):
        pol = GibbsExplorationPolicy(q_gp, gain, beta=beta, sigma_e=std)
        a = pol.sample(states, random_state=rng)
        rows.append(
            [
                f"Gibbs, beta {beta:g}",
                float(np.mean(q_exact(states, a) - base)),
                float(np.mean(np.abs(a - states @ gain.T))),
            ]
        )
    return {"rows": rows}


@gibbs_exploration.render
def _(m: dict, ctx: Context) -> Result:
    import matplotlib.pyplot as plt

    rows = m["rows"]
    fig, ax = plt.subplots(figsize=(6.5, 4), layout="constrained")
    ax.bar(range(len(rows)), [r[1] for r in rows], color=["0.6"] + ["tab:blue"] * (len(rows) - 1))
    ax.set_xticks(range(len(rows)), [r[0] for r in rows], fontsize=8)
    ax.axhline(0, color="k", lw=0.8)
    ax.set_ylabel("mean exact Q(s, a) - Q(s, c(s))")
    ax.set_title("Value of the explored actions relative to the controller's")
    best = max(rows[1:], key=lambda r: r[1])
    return Result(
        summary=(
            f"Exploring with Gaussian noise changes the exact action value by {rows[0][1]:+.3f} "
            f"per step on average (relative to the controller's action); Gibbs exploration "
            f"guided by the GP of Q gives {best[1]:+.3f} at its best ({best[0]}), at a mean "
            f"distance of {best[2]:.2f} from the controller's action against {rows[0][2]:.2f}."
        ),
        figures={"gibbs": fig},
        tables=[
            Table(
                "Exact action value of the explored actions, averaged over random states",
                ["exploration", "mean Q(s, a) - Q(s, c(s))", "mean |a - c(s)|"],
                rows,
                note="Q_GP: sparse on-line GP fitted to the returns of the roll-outs of "
                "K = [-0.5, -0.5]; eq. (2)'s energy uses Q_GP shifted to be non-negative "
                "per state (the formula assumes Q >= 0).",
            )
        ],
        comparisons=[
            Comparison.judged(
                "Gibbs exploration steers exploration towards better actions",
                "§2.2.1: the GP mean influences 'both the size and the direction of the "
                "exploration step' (no number given)",
                f"best Gibbs {best[1]:+.3f} vs Gaussian {rows[0][1]:+.3f}",
                best[1] > rows[0][1],
                if_agrees="The explored actions are better than Gaussian exploration's.",
                if_differs="The explored actions are not better than Gaussian exploration's.",
            )
        ],
    )


# ============================================================================ gym + peers
def _bench_dir() -> Path:
    env = os.environ.get("NPML_BENCH_RESULTS")
    if env:
        return Path(env)
    return Path(__file__).resolve().parents[3] / "bench" / "results"


def _load(pattern: str) -> list[dict]:
    """Every results file matching ``pattern`` (several runs of a benchmark may coexist)."""
    out = []
    for path in sorted(_bench_dir().glob(pattern)):
        try:
            out.append(json.loads(path.read_text()))
        except (OSError, ValueError):
            continue
    return out


#: Pendulum swing-up's -200 (the issue's target) lies above the best return possible from
#: hanging down (about -300, :func:`_swingup_optimum`): -400 is the second threshold there.
#: The fast ball circle's -954 (twice its oracle's return) lies below holding the ball at the
#: circle's centre (0.2 m off the target for 2400 steps: -480): -480 is its second threshold.
_EXTRA_THRESHOLDS = {
    "pendulum-swingup": (-400.0,),
    "wam-ball-fast": (-480.0,),
    "wam-ball-fast-log": (-480.0,),
    # the PD class's best on the fast circle, to set the steering class beside it
    "wam-ball-fast-steer": (-480.0,),
}


def _thresholds(task: str) -> tuple[float, ...]:
    from ..rl.tasks import TASKS

    return (TASKS[task].solved_at, *_EXTRA_THRESHOLDS.get(task, ()))


@experiment(
    "rl",
    "pg-gym",
    title="Learning on gymnasium tasks: npml's GP-based policy gradients beside "
    "stable-baselines3 PPO, SAC and DQN",
    reproduces="Report §2 ('real-life problems', §7 'larger real-life robotic systems'): "
    "learning curves (median and quartiles over seeds) on Pendulum swing-up, "
    "MountainCarContinuous, CartPole and the simulated WAM's reaching, tracking and "
    "ball-on-a-string tasks (slow, with linear or log-parameterised stiffness, and fast, with "
    "the PD class or a class that steers the ball through the string), and "
    "environment steps to reach -200 / 90 / 475 / -10 / -8 / -240 / -954 / -39, "
    "from bench/bench_rl.py and "
    "bench/bench_rl_peers.py "
    "(too long for the page's budget), beside rl-baselines3-zoo's published numbers.",
)
def pg_gym(ctx: Context) -> dict:
    from ..rl.tasks import TASKS, first_step_reaching

    out: dict = {"sources": {}, "files": []}
    curves: dict = {}
    for label, pattern, key in (
        ("npml", "rl_learning*.json", "mean_return"),
        ("stable-baselines3", "rl_peers*.json", "episode_return"),
    ):
        paths = sorted(_bench_dir().glob(pattern))
        recs = _load(pattern)
        if not recs:
            out["sources"][label] = None
            continue
        out["sources"][label] = {
            "date": ", ".join(sorted({str(r.get("date")) for r in recs})),
            "command": "; ".join(str(r.get("command")) for r in recs),
            "machine": ", ".join(sorted({str(r.get("machine")) for r in recs})),
            "versions": recs[0].get("versions", {}),
        }
        seen = set()
        for path, rec in zip(paths, recs, strict=False):
            out["files"].append(
                {
                    "source": label,
                    "file": path.name,
                    "date": str(rec.get("date")),
                    "command": str(rec.get("command")),
                    "methods": sorted(
                        {f"{r['method']} on {r['task']}" for r in rec["runs"].values()}
                    ),
                    "n_runs": len(rec["runs"]),
                }
            )
            for run in rec["runs"].values():
                if run["task"] not in TASKS:
                    continue
                # peers: SB3's defaults (files before --hyperparameters) or the zoo's
                hp = None if label == "npml" else run.get("hyperparameters", "default")
                ident = (label, hp, run["task"], run["method"], run["seed"], run["budget"])
                if ident in seen:  # the same run in two results files: count it once
                    continue
                seen.add(ident)
                window = 10 if key == "episode_return" else 1
                hit = first_step_reaching(
                    run["steps"], run[key], TASKS[run["task"]].solved_at, window
                )
                hits = {
                    f"{thr:g}": first_step_reaching(run["steps"], run[key], thr, window)
                    for thr in _thresholds(run["task"])
                }
                method = run["method"] if hp is None else f"{run['method']} ({hp})"
                if run["budget"] != TASKS[run["task"]].total_steps:
                    method = f"{method}, {run['budget'] // 1000}k steps"
                curves.setdefault((run["task"], method), []).append(
                    {
                        "steps": run["steps"],
                        "ret": run[key],
                        "hit": hit,
                        "hits": hits,
                        "budget": run["budget"],
                        "source": label,
                        "file": path.name,
                        "date": str(rec.get("date")),
                        "algo": run["method"],
                        "hyperparameters": hp,
                    }
                )
    out["runs"] = [{"task": t, "method": mth, "runs": v} for (t, mth), v in curves.items()]
    if any(t == "wam-reach" for t, _ in curves):
        # the WAM task's oracle: a hand-tuned Jacobian-transpose PD controller and zero
        # torque (deterministic, 10 seeded episodes, about 2 s)
        from ..rl.tasks import wam_reach_reference

        out["wam_reference"] = wam_reach_reference(10)
    if any(t == "wam-track" for t, _ in curves):
        # the tracking task's oracle: a hand-tuned Jacobian-transpose PD controller with
        # feed-forward, and zero torque (deterministic, 10 seeded episodes, about 3 s)
        from ..rl.tasks import wam_track_reference

        out["wam_track_reference"] = wam_track_reference(10)
    from ..rl.tasks import BALL_ORACLES

    for key in {_WAM_ORACLES[t][0] for t, _ in curves if t in BALL_ORACLES}:
        # the ball tasks' oracle: a hand-tuned Jacobian-transpose PD controller on the ball's
        # error, zero torque and an in-class policy (deterministic; 2400-step episodes, about
        # 5 s per seed for all three: 1 seed on the quick page, else 10); one per period; on
        # the fast circle also the ball steered through the string, its oracle there
        from ..rl.tasks import wam_ball_reference

        task = next(t for t in BALL_ORACLES if _WAM_ORACLES[t][0] == key)
        out[key] = wam_ball_reference(1 if ctx.quick else 10, **BALL_ORACLES[task])
    if any(TASKS[t].steering for t, _ in curves):
        # the steering class's hand-found gains and its start, without exploration
        # (deterministic; about 2.4 s per episode: 1 on the quick page, else 10 each)
        from ..rl.tasks import wam_ball_steering_reference

        n = 1 if ctx.quick else 10
        starts = {}
        for task in sorted({t for t, _ in curves if TASKS[t].steering}):
            p = TASKS[task].make_policy()
            starts[task] = wam_ball_steering_reference(
                n, ball_kp=p.ball_kp, ball_kd=p.ball_kd, mass=p.mass
            )
        out["wam_ball_steering_reference"] = {
            "in_class": wam_ball_steering_reference(n),
            "start": starts,
        }
    if any(t == "pendulum-swingup" for t, _ in curves):
        # is -200 reachable from hanging down at all?  (about 5 s; 1.5 s on the quick grid)
        out["swingup_optimum"] = _swingup_optimum(*((101, 81, 9) if ctx.quick else (151, 121, 11)))
    return out


def _swingup_optimum(n_theta: int, n_vel: int, n_torque: int, n_episodes: int = 5) -> dict:
    """The best return of Pendulum swing-up from hanging down: the oracle of its threshold.

    Finite-horizon dynamic programming (200 steps, Pendulum-v1's dynamics and reward) on a
    periodic ``n_theta`` x ``n_vel`` grid of (angle, velocity) with bilinear interpolation and
    ``n_torque`` torques in [-2, 2]; then the greedy policy of those values is run in
    ``npml/PendulumSwingUp-v0`` itself, an *achieved* return (a lower bound on the optimum).
    """
    import gymnasium as gym

    from .. import envs  # noqa: F401

    th = np.linspace(-np.pi, np.pi, n_theta, endpoint=False)
    vel = np.linspace(-8.0, 8.0, n_vel)
    torques = np.linspace(-2.0, 2.0, n_torque)
    d_th, d_v = th[1] - th[0], vel[1] - vel[0]

    def wrap(t):
        return (t + np.pi) % (2 * np.pi) - np.pi

    def step(t, v, u):  # Pendulum-v1: g = 10, m = l = 1, dt = 0.05, |v| <= 8
        v2 = np.clip(v + (15.0 * np.sin(t) + 3.0 * u) * 0.05, -8.0, 8.0)
        return t + v2 * 0.05, v2

    def cost(t, v, u):
        return wrap(t) ** 2 + 0.1 * v**2 + 0.001 * u**2

    def interp(V, t, v):
        x = (wrap(t) + np.pi) / d_th
        i0 = np.floor(x).astype(int)
        fx = x - i0
        i0 %= n_theta
        i1 = (i0 + 1) % n_theta
        y = np.clip((v + 8.0) / d_v, 0.0, n_vel - 1 - 1e-9)
        j0 = np.floor(y).astype(int)
        fy = y - j0
        j1 = np.minimum(j0 + 1, n_vel - 1)
        return (
            (1 - fx) * (1 - fy) * V[i0, j0]
            + fx * (1 - fy) * V[i1, j0]
            + (1 - fx) * fy * V[i0, j1]
            + fx * fy * V[i1, j1]
        )

    T, W = np.meshgrid(th, vel, indexing="ij")
    nexts = [step(T, W, u) for u in torques]
    rewards = [-cost(T, W, u) for u in torques]
    values = [np.zeros_like(T)]  # values[k]: best return of the last k steps
    for _ in range(200):
        V = values[-1]
        values.append(np.max([r + interp(V, *nx) for r, nx in zip(rewards, nexts, strict=True)], 0))
    env = gym.make("npml/PendulumSwingUp-v0")
    achieved = []
    for seed in range(n_episodes):
        env.reset(seed=seed)
        total = 0.0
        for k in range(200):
            t, v = env.unwrapped.state
            q = [-cost(t, v, u) + float(interp(values[199 - k], *step(t, v, u))) for u in torques]
            total += float(env.step(np.array([torques[int(np.argmax(q))]]))[1])
        achieved.append(total)
    env.close()
    return {
        "dp_value": float(interp(values[200], np.pi, 0.0)),
        "greedy_return": float(np.mean(achieved)),
        "grid": [n_theta, n_vel, n_torque],
    }


#: rl-baselines3-zoo's benchmark table (deterministic evaluation of the final policy, random
#: starts on Pendulum-v1): (task, algorithm) -> (training steps, return, tolerance).  The
#: tolerance is the table's spread where REFERENCE gives one, else 10% of the return.
_ZOO_TABLE = {
    ("pendulum-swingup", "sac"): (20_000, -157.0, 89.0),
    ("pendulum-swingup", "ppo"): (100_000, -172.0, 17.2),
    ("mountaincar", "sac"): (50_000, 94.7, 9.5),
    ("mountaincar", "ppo"): (20_000, 88.3, 8.8),
    ("cartpole", "ppo"): (100_000, 500.0, 50.0),
    ("cartpole", "dqn"): (50_000, 500.0, 50.0),
}

_REFERENCE = {
    "pendulum-swingup": "rl-baselines3-zoo, Pendulum-v1 (random starts): SAC −157 after "
    "20k steps, PPO −172 after 100k",
    "mountaincar": "rl-baselines3-zoo: SAC 94.7 after 50k steps, PPO 88.3 after 20k",
    "cartpole": "rl-baselines3-zoo: PPO 500 after 100k steps, DQN 500 after 50k",
    "wam-reach": "no published number (npml's simulated WAM); oracle: a hand-tuned "
    "Jacobian-transpose PD controller",
    "wam-track": "no published number (npml's simulated WAM); oracle: a hand-tuned "
    "Jacobian-transpose PD controller with feed-forward",
    "wam-ball": "no published number (npml's simulated WAM, the report's slow ball-on-a-string "
    "circle); oracle: a hand-tuned Jacobian-transpose PD controller on the ball's error",
    "wam-ball-log": "no published number (wam-ball with the stiffness log-parameterised, so "
    "it stays positive); oracle: the wam-ball one",
    "wam-ball-fast": "no published number (the report's fast ball-on-a-string circle, 0.62 s "
    "per revolution); oracle: the ball steered through the string (a model-based inverse of "
    "the string pendulum, the flange tracked by a Jacobian-transpose PD law)",
    "wam-ball-fast-log": "no published number (wam-ball-fast with the stiffness "
    "log-parameterised); oracle: the wam-ball-fast one",
    "wam-ball-fast-steer": "no published number (the fast circle with a policy class that "
    "steers the ball through the string: the oracle's law read from observations, three "
    "gains learned from 0.3); oracle: the wam-ball-fast one",
}

#: WAM tasks -> (metrics key of their oracle, label of its line in the figure)
_WAM_ORACLES = {
    "wam-reach": ("wam_reference", "PD oracle"),
    "wam-track": ("wam_track_reference", "PD + feed-forward oracle"),
    "wam-ball": ("wam_ball_reference", "PD-on-the-ball oracle"),
    "wam-ball-log": ("wam_ball_reference", "PD-on-the-ball oracle"),
    "wam-ball-fast": ("wam_ball_fast_reference", "ball-through-the-string oracle (0.62 s)"),
    "wam-ball-fast-log": ("wam_ball_fast_reference", "ball-through-the-string oracle (0.62 s)"),
    "wam-ball-fast-steer": (
        "wam_ball_fast_reference",
        "ball-through-the-string oracle (0.62 s)",
    ),
}


def _best_npml_final(rows: list, task: str) -> float:
    """The best median final return of npml's learners on ``task`` in the steps table
    (column 7), NaN if none ran."""
    return max(
        (r[7] for r in rows if r[0] == task and r[2].startswith("npml")), default=float("nan")
    )


def _smoothed(r: dict) -> tuple[np.ndarray, np.ndarray]:
    """A run's curve: npml's per-iteration means as they are, a peer's episode returns as
    the running mean of 10 episodes (fewer at the start)."""
    st, y = np.asarray(r["steps"], float), np.asarray(r["ret"], float)
    if r["source"] != "npml" and len(y):
        c = np.cumsum(y)
        n = np.arange(1, len(y) + 1)
        run = c / n
        run[10:] = (c[10:] - c[:-10]) / 10
        y = run
    return st, y


def _at_step(r: dict, step: float) -> float:
    """A run's (smoothed) return at the last point at or before ``step``."""
    st, y = _smoothed(r)
    i = np.searchsorted(st, step, side="right") - 1
    return float(y[i]) if i >= 0 else float("nan")


def _reach_text(runs: list[dict], threshold: str | None = None) -> str:
    hits = [
        h
        for r in runs
        if (h := (r["hit"] if threshold is None else r.get("hits", {}).get(threshold))) is not None
    ]
    if len(hits) * 2 > len(runs):  # the median run reached it
        return f"{np.median(hits):,.0f} ({len(hits)}/{len(runs)} seeds)"
    if hits:
        return (
            f"{len(hits)} of {len(runs)} seeds, by {max(hits):,.0f}; median run: not within "
            f"{runs[0]['budget']:,}"
        )
    return f"not within {runs[0]['budget']:,} steps (0/{len(runs)} seeds)"


def _median_hit(runs: list[dict], threshold: str) -> float | None:
    """Median first step reaching ``threshold`` when most seeds reach it, else None."""
    hits = [r.get("hits", {}).get(threshold) for r in runs]
    hits = [h for h in hits if h is not None]
    return float(np.median(hits)) if len(hits) * 2 > len(runs) else None


def _versus_peers(entries: list[dict], task: str, ours: list, peers: list) -> str:
    """One sentence comparing npml's methods with the peers on ``task``, chosen by the
    numbers: steps to the first threshold a peer reaches, else final returns."""
    for thr in (f"{t:g}" for t in _thresholds(task)):
        best: dict = {}
        for e in entries:
            if e["task"] != task:
                continue
            side = "npml" if e["runs"][0]["source"] == "npml" else "peer"
            hit = _median_hit(e["runs"], thr)
            budget = max(r["budget"] for r in e["runs"])
            cur = best.get(side)
            if hit is not None and (cur is None or cur[1] is None or hit < cur[1]):
                best[side] = (e["method"], hit, budget)
            elif hit is None and (cur is None or (cur[1] is None and budget > cur[2])):
                best[side] = (e["method"], None, budget)
        peer, npml = best.get("peer"), best.get("npml")
        if peer is None or peer[1] is None or npml is None:
            continue
        if npml[1] is None:
            return (
                f"{task}: {peer[0]} reaches {thr} after {peer[1]:,.0f} steps (median seed); no "
                f"npml method does within {npml[2]:,} steps ({npml[2] / peer[1]:.0f}x as many) "
                + (
                    "— npml is far behind the peers"
                    if npml[2] >= 5 * peer[1]
                    else "— npml is behind"
                )
            )
        ratio = npml[1] / peer[1]
        return (
            f"{task}: {npml[0]} (npml) reaches {thr} after {npml[1]:,.0f} steps, {peer[0]} after "
            f"{peer[1]:,.0f} ("
            + (
                f"npml needs {ratio:.1f}x the steps)"
                if ratio > 1
                else f"npml is {1 / ratio:.1f}x faster)"
            )
        )
    top_ours = max(ours, key=lambda r: r[7])
    top_peer = max(peers, key=lambda r: r[7])
    return (
        f"{task}: no peer reaches a threshold; final return: best npml ({top_ours[1]}) "
        f"{top_ours[7]:.0f}, best peer ({top_peer[1]}) {top_peer[7]:.0f} — npml "
        + ("ahead" if top_ours[7] >= top_peer[7] else "behind")
    )


def _ball_summary(runs: list[dict], threshold: float, extra: tuple[float, ...] = ()) -> str:
    """Median final return (quartiles), seeds reaching ``threshold`` (median step), seeds
    reaching each ``extra`` threshold, seeds ending below twice ``threshold`` and seeds whose
    return fell below their first iteration's (a controller worse than the start: a negative
    stiffness), of one learner's runs."""
    final = np.array([np.nanmean(np.asarray(r["ret"], float)[-3:]) for r in runs])
    worse = sum(bool(np.min(r["ret"][1:], initial=np.inf) < r["ret"][0]) for r in runs)
    hits = [r["hit"] for r in runs if r["hit"] is not None]
    q1, med, q3 = np.percentile(final, [25, 50, 75])
    reach = f", median step {np.median(hits):,.0f}" if hits else ""
    for thr in extra:
        more = [r["hits"].get(f"{thr:g}") for r in runs]
        more = [h for h in more if h is not None]
        reach += f", {len(more)}/{len(runs)} reach {thr:g}"
        reach += f" (median step {np.median(more):,.0f})" if more else ""
    return (
        f"final {med:.0f} [{q1:.0f}, {q3:.0f}], {len(hits)}/{len(runs)} reach {threshold:g}"
        f"{reach}, {int(np.sum(final < 2 * threshold))}/{len(runs)} end below "
        f"{2 * threshold:g}, {worse}/{len(runs)} fall below their start"
    )


def _npml_runs(entries: list[dict]) -> dict:
    """(task, method) -> runs, of npml's learners only."""
    return {
        (e["task"], e["method"]): e["runs"] for e in entries if e["runs"][0]["source"] == "npml"
    }


#: ball tasks with linear stiffness -> (the same task with log-parameterised stiffness, why
#: the log task was made: the report column of their side-by-side comparison)
_GAIN_PAIRS = {
    "wam-ball": (
        "wam-ball-log",
        "a linear stiffness went negative on 2 of 5 seeds of each learner (the arm then "
        "pushes the ball away and the run fails)",
    ),
    "wam-ball-fast": (
        "wam-ball-fast-log",
        "with linear gains one seed of 3 of each learner stepped to a negative stiffness "
        "(k_y = -2.56 for the GP baseline; MC ended at -2202)",
    ),
}


def _gains_comparison(entries: list[dict], linear: str = "wam-ball") -> Comparison:
    """A ball task with linear stiffness against its log-parameterised twin
    (:data:`_GAIN_PAIRS`): the same npml learners, side by side."""
    from ..rl.tasks import TASKS

    log, why = _GAIN_PAIRS[linear]
    by = _npml_runs(entries)
    methods = sorted({mth for t, mth in by if ((linear, mth) in by) and t == log})
    thr = TASKS[linear].solved_at
    extra = _EXTRA_THRESHOLDS.get(linear, ())
    start = TASKS[log].make_policy()
    k0 = ", ".join(f"{v:g}" for v in start.k * start.scale)
    parts = [
        f"{mth}: linear {_ball_summary(by[(linear, mth)], thr, extra)}; log "
        f"{_ball_summary(by[(log, mth)], thr, extra)}"
        for mth in methods
    ]
    return Comparison(
        f"{linear}: log-parameterised stiffness ({log}, k = exp(theta) > 0, from "
        f"k = {k0} N/m) against linear ({linear}, from k = 0), same learners, budget and "
        "learning rate",
        why,
        " | ".join(parts) if parts else "no learner ran on both tasks",
        None,
        "Final: mean return of the last 3 iterations, median [quartiles] over seeds; 'end "
        "below' twice the threshold: runs that failed or had not learned within the budget; "
        "'fall below their start': runs whose return went below their first iteration's at "
        "some iteration (with linear gains a stiffness gone negative, the arm pushing the "
        "ball away; log gains stay positive, and there it is a gain shrunk towards zero).",
    )


def _steering_comparison(m: dict, rows: list, task: str) -> Comparison:
    """The fast circle learned in a class that can follow it (a steering task), beside the
    PD class's best on the same circle and the simulator-reading oracle."""
    from ..rl.tasks import TASKS

    thr = TASKS[task].solved_at
    by = _npml_runs(m["runs"])
    parts = [
        f"{mth}: {_ball_summary(runs, thr, _EXTRA_THRESHOLDS.get(task, ()))}"
        for (t, mth), runs in sorted(by.items())
        if t == task
    ]
    best = _best_npml_final(rows, task)
    # the PD-on-the-ball class on the same circle, linear or log gains: its best task
    pd = [(_best_npml_final(rows, t), t) for t in ("wam-ball-fast", "wam-ball-fast-log")]
    pd_best, pd_task = max(((v, t) for v, t in pd if np.isfinite(v)), default=(np.nan, ""))
    ref = m.get(_WAM_ORACLES[task][0], {})
    cls = m.get("wam_ball_steering_reference", {})
    claim = "§3, Fig. 3c: on the fast circle 'the ball on the tracked trajectory' (FWGP)"
    if "tracking" in ref:
        claim += f"; the simulator-reading oracle here {ref['tracking']:.1f}"
    if cls:
        g = ", ".join(f"{v:g}" for v in cls["in_class"]["gains"])
        claim += (
            f"; the class at hand-found gains ({g}) {cls['in_class']['steering']:.1f} "
            f"({1000 * cls['in_class']['steering_mean_distance']:.1f} mm)"
        )
        if task in cls["start"]:
            st = cls["start"][task]
            g0 = ", ".join(f"{v:g}" for v in st["gains"])
            claim += f", at the learner's start ({g0}) {st['steering']:.1f}"
    return Comparison.judged(
        f"{task}: a learner whose class can follow the fast circle (BallSteeringPolicy, "
        f"gains [ball_kp, ball_kd, mass]) reaches {thr:g}, twice the oracle's return",
        claim,
        f"npml {best:.1f} (best median final) | "
        + " | ".join(parts)
        + (
            f" | the PD-on-the-ball class at best {pd_best:.1f} ({pd_task})"
            if np.isfinite(pd_best)
            else ""
        ),
        bool(np.isfinite(best) and best > thr),
        if_agrees="In a class that holds the string's inverse model, policy-gradient "
        "learning tunes the gains to follow the fast circle, which no gains of the PD law on "
        "the ball can (its best holds the ball near the centre, about -480).",
        if_differs="The learner does not reach the threshold within the budget, although "
        "its class can (the hand-found gains above).",
    )


#: suffix of the methods that weight every step alike (``state_discount=False``)
_ALL_STEPS = "-all-steps"


def _all_steps_comparisons(entries: list[dict]) -> list[Comparison]:
    """Per task, each npml method run both with the ``gamma^t`` step weights (npml's
    default) and with every step weighted alike (``<method>-all-steps``), side by side."""
    from ..rl.tasks import TASKS

    by = _npml_runs(entries)
    out = []
    for (task, method), runs in sorted(by.items()):
        if not method.endswith(_ALL_STEPS) or (task, method[: -len(_ALL_STEPS)]) not in by:
            continue
        base = method[: -len(_ALL_STEPS)]
        thr, extra = TASKS[task].solved_at, _EXTRA_THRESHOLDS.get(task, ())
        out.append(
            Comparison(
                f"{task}: {base} with every step weighted alike against gamma^t step weights",
                "eqs. (3)-(4) as printed weight every step alike; npml's default weights step t "
                "by gamma^t (unbiased for the discounted return from the start, which on long "
                "episodes is their first 1 / (1 - gamma) steps)",
                f"gamma^t: {_ball_summary(by[(task, base)], thr, extra)}; all steps: "
                f"{_ball_summary(runs, thr, extra)}",
                None,
                "Same learner, seeds, budget and learning rate; final: mean return of the last 3 "
                "iterations, median [quartiles] over seeds.",
            )
        )
    return out


@pg_gym.render
def _(m: dict, ctx: Context) -> Result:
    import matplotlib.pyplot as plt

    from ..rl.tasks import TASKS

    src = m["sources"]
    if not m.get("runs"):
        return Result(
            summary="No benchmark results found: run python bench/bench_rl.py and "
            "python bench/bench_rl_peers.py (the page reads bench/results/rl_learning*.json "
            "and rl_peers*.json); the curves are absent from this page.",
            comparisons=[
                Comparison(
                    "learning on gymnasium tasks",
                    "§2, §7",
                    "absent",
                    None,
                    "Benchmark results files missing.",
                )
            ],
        )
    tasks = [t for t in TASKS if any(r["task"] == t for r in m["runs"])]
    fig, axes = plt.subplots(
        1, len(tasks), figsize=(5 * len(tasks), 4.6), layout="constrained", squeeze=False
    )
    rows = []
    for ax, task in zip(axes[0], tasks, strict=True):
        for entry in m["runs"]:
            if entry["task"] != task:
                continue
            runs = entry["runs"]
            budget = runs[0]["budget"]
            grid = np.linspace(0, budget, 41)[1:]
            # each run's curve on a common step grid (last value so far)
            Y = np.array([[_at_step(r, g) for g in grid] for r in runs])
            first = runs[0]
            name = f"{entry['method']} ({'npml' if first['source'] == 'npml' else 'SB3'})"
            with warnings.catch_warnings():  # grid points before a run's first episode
                warnings.simplefilter("ignore", RuntimeWarning)
                med = np.nanmedian(Y, 0)
                lo, hi = np.nanpercentile(Y, 25, 0), np.nanpercentile(Y, 75, 0)
                best = float(np.nanmax(med))
            ax.plot(grid, med, label=name, ls="-" if first["source"] == "npml" else "--")
            ax.fill_between(grid, lo, hi, alpha=0.12)
            hits = [r["hit"] for r in runs if r["hit"] is not None]
            final = [np.nanmean(np.asarray(r["ret"], float)[-3:]) for r in runs]
            reach = _reach_text(runs)
            files = ", ".join(sorted({r["file"] for r in runs}))
            if first["source"] == "npml":
                source = f"npml ({files})"
            else:
                dates = ", ".join(sorted({r["date"] for r in runs}))
                source = (
                    f"stable-baselines3, {first['hyperparameters']} hyperparameters, measured "
                    f"by bench/bench_rl_peers.py on {dates} ({files})"
                )
            rows.append(
                [
                    task,
                    entry["method"],
                    source,
                    len(runs),
                    budget,
                    f"{len(hits)}/{len(runs)}",
                    reach,
                    float(np.median(final)),
                    best,
                ]
            )
        ax.axhline(TASKS[task].solved_at, color="k", ls=":", lw=0.8, label="threshold")
        oracle_key, oracle_label = _WAM_ORACLES.get(task, (None, ""))
        if oracle_key in m:
            # the fast circle's oracle steers the ball through the string (its PD law on the
            # ball does not track that circle); the other tasks' is their PD law
            oracle = m[oracle_key].get("tracking", m[oracle_key]["pd"])
            ax.axhline(oracle, color="g", ls=":", lw=0.8, label=oracle_label)
            ax.axhline(m[oracle_key]["zero"], color="r", ls=":", lw=0.8, label="zero torque")
        ax.set_title(task, fontsize=9)
        ax.set_xlabel("environment steps")
        ax.set_ylabel("return (median, quartiles)")
        # below the axes: the curves fill the whole plot area
        ax.legend(fontsize=6, loc="upper center", bbox_to_anchor=(0.5, -0.16), ncol=2)
    labels = []
    for label, s in src.items():
        if s is None:
            labels.append(f"{label}: results absent")
        else:
            labels.append(f"{label}: measured by `{s['command']}` on {s['date']} ({s['machine']})")
    comps = []
    verdicts = []
    for task in tasks:
        ours = [r for r in rows if r[0] == task and r[2].startswith("npml")]
        peers = [r for r in rows if r[0] == task and not r[2].startswith("npml")]
        best_ours = max((r[7] for r in ours), default=float("nan"))
        best_peer = max((r[7] for r in peers), default=float("nan"))
        if ours and peers:
            verdicts.append(_versus_peers(m["runs"], task, ours, peers))
        comps.append(
            Comparison(
                f"{task}: final return, best npml method against best peer",
                _REFERENCE.get(task, ""),
                f"npml {best_ours:.1f}; "
                + (f"stable-baselines3 {best_peer:.1f}" if peers else "stable-baselines3: absent")
                + " (same environment; budgets in the table)",
                None,
                "Not like-for-like with the zoo numbers (deterministic evaluation, tuned "
                "budgets, random starts on Pendulum-v1); ours are training-episode returns.",
            )
        )
        solved = [r for r in ours if not r[5].startswith("0/")]
        comps.append(
            Comparison.judged(
                f"{task}: an npml method reaches the threshold {TASKS[task].solved_at:g}",
                "§2: GP-based RL for real-life problems (no number given)",
                "npml "
                + ", ".join(f"{r[1]} {r[5]}" for r in ours)
                + "; stable-baselines3 "
                + (", ".join(f"{r[1]} {r[5]} (best {r[8]:.0f})" for r in peers) or "absent"),
                bool(solved),
                if_agrees="At least one npml method reaches the threshold within the budget.",
                if_differs="No npml method reaches it within the budget (linear-in-features "
                "policies with likelihood-ratio gradients); the peers' rows show what the budget "
                "allows.",
            )
        )
    # our peer measurements against the zoo's published numbers, at the zoo's budget
    for entry in m["runs"]:
        runs = entry["runs"]
        r0 = runs[0]
        if r0["source"] == "npml" or r0["hyperparameters"] != "zoo":
            continue
        ref = _ZOO_TABLE.get((entry["task"], r0["algo"]))
        if ref is None:
            continue
        steps, value, tol = ref
        what = f"{entry['task']}: {r0['algo'].upper()} (zoo hyperparameters) after {steps:,} steps"
        zoo = f"rl-baselines3-zoo {value:g} after {steps:,} steps (deterministic evaluation)"
        if r0["budget"] < steps:
            last = float(np.median([_at_step(r, r0["budget"]) for r in runs]))
            comps.append(
                Comparison(
                    what,
                    zoo,
                    f"ours {last:.1f} after {r0['budget']:,} (npml's budget; median of "
                    f"{len(runs)} seeds)",
                    None,
                    "Our budget is shorter than the zoo's: no like-for-like number.",
                )
            )
            continue
        ours = float(np.median([_at_step(r, steps) for r in runs]))
        if entry["task"] == "pendulum-swingup":
            # the zoo starts Pendulum-v1 anywhere; from hanging down the bar is the optimum
            opt = m.get("swingup_optimum", {}).get("greedy_return", float("nan"))
            comps.append(
                Comparison.judged(
                    what + ", from hanging down",
                    zoo + " from random starts: not the same start; judged against the "
                    f"swing-up optimum {opt:.0f} (dynamic programming) instead",
                    f"ours {ours:.1f} (median of {len(runs)} seeds, running mean of 10 "
                    "training episodes)",
                    ours >= 1.25 * opt,
                    if_agrees="Within 25% of the best return possible from hanging down, as "
                    "the zoo's number is near-optimal from random starts: the peer is set up "
                    "as the zoo intends.",
                    if_differs="More than 25% below the best return possible from hanging "
                    "down: our peer does worse than the zoo's near-optimal number suggests.",
                )
            )
            continue
        comps.append(
            Comparison.judged(
                what,
                zoo,
                f"ours {ours:.1f} (median of {len(runs)} seeds, running mean of 10 training "
                "episodes)",
                ours >= value - tol,
                if_agrees=f"Our measured peer is within {tol:g} of the zoo's number or better, "
                "so the peer rows are a fair stand-in for the published setting.",
                if_differs=f"Our measured peer is more than {tol:g} below the zoo's number "
                "(training episodes with exploration, and on Pendulum a start hanging down, "
                "are harder than the zoo's deterministic evaluation from random starts).",
            )
        )
    if "swingup_optimum" in m:
        opt = m["swingup_optimum"]
        comps.append(
            Comparison.judged(
                "pendulum-swingup: the target -200 can be reached from hanging down",
                "issue 12's goal: env steps to reach -200 on Pendulum swing-up",
                f"best return possible: dynamic programming {opt['dp_value']:.0f} on a "
                f"{opt['grid'][0]} x {opt['grid'][1]} grid with {opt['grid'][2]} torques, "
                f"its greedy policy achieves {opt['greedy_return']:.0f} in the environment",
                max(opt["dp_value"], opt["greedy_return"]) >= -200,
                if_agrees="-200 is within reach from hanging down.",
                if_differs="-200 lies above the best return possible from hanging down (the "
                "pendulum must swing several times at torque 2 before it is up): 'not within "
                "N steps' at -200 says nothing about a method; the -400 column compares them.",
            )
        )
    if "wam_reference" in m:
        ref = m["wam_reference"]
        best = _best_npml_final(rows, "wam-reach")
        comps.append(
            Comparison.judged(
                "wam-reach: npml's best learner against zero torque (the arm holding still)",
                f"oracle: Jacobian-transpose PD {ref['pd']:.1f} (final distance "
                f"{1000 * ref['pd_final_distance']:.1f} mm), zero torque {ref['zero']:.1f}",
                f"npml {best:.1f} (median final training return)",
                best > ref["zero"],
                if_agrees="The learner improves on holding still, though its training "
                "returns (with exploration noise) stay well below the PD controller's.",
                if_differs="The learner does not beat holding still within the budget: its "
                "exploration noise costs more than its learned torques gain (the PD row shows "
                "the task can be solved by a policy in the learner's class).",
            )
        )
    if "wam_track_reference" in m:
        ref = m["wam_track_reference"]
        best = _best_npml_final(rows, "wam-track")
        comps.append(
            Comparison.judged(
                "wam-track: npml's best learner against zero torque (the arm holding still "
                "while the reference moves on)",
                f"oracle: Jacobian-transpose PD + feed-forward {ref['pd']:.1f} (mean tracking "
                f"distance {1000 * ref['pd_mean_distance']:.1f} mm over each episode's second "
                f"half), zero torque {ref['zero']:.1f}; a policy in the learner's class "
                f"(TrackingPolicy, stiffness 2000 N/m, no exploration) {ref['in_class']:.1f}",
                f"npml {best:.1f} (median final training return)",
                best > ref["zero"],
                if_agrees="The learner improves on holding still, though its training "
                "returns (with exploration noise) stay well below the PD + feed-forward "
                "controller's.",
                if_differs="The learner does not beat holding still within the budget: its "
                "exploration noise costs more than its learned torques gain (the in-class "
                "return shows the task can be solved by a policy in the learner's class).",
            )
        )
    from ..rl.tasks import BALL_ORACLES

    for task in (t for t in tasks if t in BALL_ORACLES and _WAM_ORACLES[t][0] in m):
        if TASKS[task].steering:  # its class is not TrackingPolicy: its own comparison
            comps.append(_steering_comparison(m, rows, task))
            continue
        ref = m[_WAM_ORACLES[task][0]]
        best = _best_npml_final(rows, task)
        k_in = BALL_ORACLES[task].get("in_class_k", (2.0, 2.0, 10.0))
        steered = (
            "; the task's oracle, the ball steered through the string (the flange on the "
            f"string's top for the ball's wanted acceleration) {ref['tracking']:.1f} (mean "
            f"ball distance {1000 * ref['tracking_mean_distance']:.0f} mm)"
            if "tracking" in ref
            else ""
        )
        comps.append(
            Comparison.judged(
                f"{task}: npml's best learner against zero torque (the arm sagging under the "
                "ball's weight, which the gravity compensation leaves out)",
                f"{'PD law' if steered else 'oracle'}: Jacobian-transpose PD on the ball's "
                f"error {ref['pd']:.1f} (mean ball "
                f"distance {1000 * ref['pd_mean_distance']:.0f} mm over each episode's second "
                f"half, the ball swinging {1000 * ref['pd_mean_swing']:.0f} mm off the "
                f"flange and hanging {1000 * ref['pd_mean_sag']:.0f} mm low), zero torque "
                f"{ref['zero']:.1f}; a policy in the learner's class "
                "(TrackingPolicy on the ball, stiffness "
                + ", ".join(f"{10 * k:g}" for k in k_in)
                + " N/m, no exploration) "
                f"{ref['in_class']:.1f}" + steered,
                f"npml {best:.1f} (median final training return)",
                best > ref["zero"],
                if_agrees="The learner improves on holding still, though its training "
                "returns (with exploration noise) stay below the hand-tuned controller's; "
                "stiffer horizontal gains than the oracle's pump the string pendulum's swing.",
                if_differs="The learner does not beat zero torque within the budget (the "
                "in-class return shows the task can be solved by a policy in the learner's "
                "class).",
            )
        )
    for linear, (log, _) in _GAIN_PAIRS.items():
        if {linear, log} <= set(tasks):
            comps.append(_gains_comparison(m["runs"], linear))
    comps += _all_steps_comparisons(m["runs"])
    # steps to reach each threshold, one row per method, tasks side by side
    cols = [(t, f"{thr:g}") for t in tasks for thr in _thresholds(t)]
    methods: dict = {}
    for entry in m["runs"]:
        src_name = "npml" if entry["runs"][0]["source"] == "npml" else "stable-baselines3"
        cells = methods.setdefault((entry["method"], src_name), {})
        for t, thr in cols:
            if entry["task"] == t:
                cells[(t, thr)] = _reach_text(entry["runs"], thr)
    side = [[mth, s] + [cells.get(c, "—") for c in cols] for (mth, s), cells in methods.items()]
    return Result(
        summary=(
            "Learning curves from the benchmark scripts. "
            + "; ".join(labels)
            + ". "
            + ("; ".join(verdicts) + ". " if verdicts else "")
            + "(A cached page keeps the files it read; --no-cache re-reads them.)"
        ),
        figures={"pg_gym": fig},
        tables=[
            Table(
                "Environment steps to reach the threshold and final return",
                [
                    "task",
                    "method",
                    "source (results file)",
                    "seeds",
                    "step budget",
                    "seeds reaching",
                    "env steps to reach (median run)",
                    "median final return",
                    "best median return",
                ],
                rows,
                note="Thresholds: -200 on Pendulum swing-up (from hanging down), 90 on "
                "MountainCarContinuous, 475 on CartPole, -10 on WAMReach (twice the return of "
                "the hand-tuned PD controller), -8 on WAMTrack (twice the return of the "
                "hand-tuned PD + feed-forward controller), -240 on WAMBallCircle (twice the "
                "return of the hand-tuned PD controller on the ball's error; wam-ball-log is "
                "the same task with log-parameterised stiffness), -954 on the fast circle "
                "(wam-ball-fast, 0.62 s per revolution: twice the return of the PD law on the "
                "ball, which does not track that circle; -480 is the ball held at the circle's "
                "centre; its oracle steers the ball through the string; wam-ball-fast-log: "
                "log-parameterised stiffness, whose start already returns about -830), -39 on "
                "wam-ball-fast-steer (the fast circle learned in BallSteeringPolicy, the "
                "oracle's string-pivot law on observations: twice the oracle's return). "
                "npml: mean "
                "return of each "
                "iteration's training episodes; stable-baselines3: running mean of 10 training "
                "episodes, with SB3's "
                "default or rl-baselines3-zoo's tuned hyperparameters as labelled. A task with "
                "no peer row had no peer run in bench/results.",
            ),
            Table(
                "Environment steps to reach the threshold, tasks side by side",
                ["method", "source"] + [f"{t} (to {thr})" for t, thr in cols],
                side,
                note="Median over seeds of the first step at which the (smoothed) training "
                "return reaches the threshold; 'not within N' where the median seed never "
                "does; '—': not run on that task. Pendulum swing-up: -200 is above the best "
                "return possible from hanging down (dynamic programming: "
                + (
                    f"{m['swingup_optimum']['dp_value']:.0f}, its greedy policy achieves "
                    f"{m['swingup_optimum']['greedy_return']:.0f} in the environment"
                    if "swingup_optimum" in m
                    else "not computed"
                )
                + "), so no method can reach it; -400 compares the methods.",
            ),
            Table(
                "Results files read (each measured by the command shown, on the date shown)",
                ["source", "file", "date", "command", "runs", "methods"],
                [
                    [
                        f["source"],
                        f["file"],
                        f["date"],
                        f["command"],
                        f["n_runs"],
                        ", ".join(f["methods"]),
                    ]
                    for f in m.get("files", [])
                ],
                note="A results file with fewer runs than its command's --seeds holds the "
                "runs that finished (a peer's run takes 1-45 minutes on this machine).",
            ),
        ],
        comparisons=comps,
    )


# ============================================================================ §2.3
def _maze():
    from ..envs import MazeEnv

    return MazeEnv()


@experiment(
    "rl",
    "manifold-maze",
    title="Shortest-path kernel GP against the Euclidean GP on a value function with a wall",
    reproduces="Report §2.3, eqs. (5)-(6): the value function -(path length to the goal) of "
    "npml/Maze-v0 is discontinuous across the wall; a GP with the Gaussian kernel of "
    "shortest paths along the epsilon-graph of the visited states, against a GP with the "
    "Euclidean RBF kernel (hyperparameters by marginal likelihood).",
)
def manifold_maze(ctx: Context) -> dict:
    from sklearn.gaussian_process import GaussianProcessRegressor
    from sklearn.gaussian_process.kernels import ConstantKernel, WhiteKernel

    from ..rl import ShortestPathGPRegressor

    maze = _maze()
    rng = ctx.rng("data")

    def value(P):
        return -maze.geodesic_distance(P)

    n = 300 if ctx.quick else 600
    X, Xval, Xte = maze.sample_free(n, rng), maze.sample_free(300, rng), maze.sample_free(2000, rng)
    y = value(X) + 0.01 * rng.standard_normal(len(X))
    yte = value(Xte)
    band = (np.abs(Xte[:, 0] - 0.5) < 0.15) & (Xte[:, 1] < 0.75)
    rbf = GaussianProcessRegressor(
        ConstantKernel(1.0) * RBF(0.2) + WhiteKernel(1e-3), normalize_y=True
    ).fit(X, y)
    best, grid_rows = None, []
    for eps in ctx.progress([0.08] if ctx.quick else [0.06, 0.08, 0.1], "shortest-path GP grid"):
        for ls in (0.2, 0.4):
            for amp in (0.1,) if ctx.quick else (0.1, 1.0):
                mdl = ShortestPathGPRegressor(epsilon=eps, length_scale=ls, amplitude=amp)
                mdl.fit(X, y)
                err = float(np.sqrt(np.mean((mdl.predict(Xval) - value(Xval)) ** 2)))
                grid_rows.append([eps, ls, amp, mdl.n_components_, mdl.psd_correction_, err])
                if best is None or err < best[0]:
                    best = (err, mdl)
    sp_gp = best[1]
    rows = []
    g = np.linspace(0, 1, 80)
    P = np.stack(np.meshgrid(g, g, indexing="ij"), -1).reshape(-1, 2)
    panels = {"true value": value(P)}
    for name, model in [
        ("Euclidean RBF GP (scikit-learn)", rbf),
        ("shortest-path kernel GP (eq. 5)", sp_gp),
    ]:
        e = model.predict(Xte) - yte
        rows.append([name, float(np.sqrt(np.mean(e**2))), float(np.sqrt(np.mean(e[band] ** 2)))])
        panels[name] = model.predict(P)
    return {
        "rows": rows,
        "grid_rows": grid_rows,
        "n": len(X),
        "psd": float(sp_gp.psd_correction_),
        "amplitude": float(sp_gp.amplitude),
        "panels": panels,
        "wall": maze.in_wall(P),
    }


@manifold_maze.render
def _(m: dict, ctx: Context) -> Result:
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(13, 4), layout="constrained")
    wall = np.asarray(m["wall"], bool)
    im = None
    for ax, (title, Z) in zip(axes, m["panels"].items(), strict=True):
        Z = np.where(wall, np.nan, np.asarray(Z, float)).reshape(80, 80)
        im = ax.imshow(Z.T, origin="lower", extent=(0, 1, 0, 1), vmin=-1.3, vmax=0, cmap="viridis")
        ax.set_title(title, fontsize=9)
        ax.set_xlabel("x")
        ax.set_ylabel("y")
    fig.colorbar(im, ax=axes, shrink=0.8, label="value (−path length)")
    rows = m["rows"]
    rbf_band, sp_band = rows[0][2], rows[1][2]
    return Result(
        summary=(
            f"On {m['n']} noisy samples of a value function with a wall, the shortest-path "
            f"kernel GP reaches a test RMSE of {rows[1][1]:.3f} ({sp_band:.3f} within 0.15 of "
            f"the wall) against {rows[0][1]:.3f} ({rbf_band:.3f}) for the Euclidean RBF GP. "
            f"The graph kernel is not positive semi-definite: its kernel matrix needed a "
            f"diagonal shift of {m['psd']:.3f} (amplitude {m['amplitude']:g})."
        ),
        figures={"maze": fig},
        tables=[
            Table(
                "Test RMSE of the value function (2000 states; band: |x - 0.5| < 0.15, "
                "below the wall's end)",
                ["model", "RMSE", "RMSE near the wall"],
                rows,
            ),
            Table(
                "Shortest-path GP validation grid",
                [
                    "epsilon",
                    "length scale",
                    "amplitude",
                    "graph components",
                    "PSD shift",
                    "validation RMSE",
                ],
                m["grid_rows"],
            ),
        ],
        comparisons=[
            Comparison.judged(
                "a manifold kernel represents value functions with discontinuities better",
                "§2.3 (no number given)",
                f"near the wall: shortest-path GP {sp_band:.3f}, Euclidean GP {rbf_band:.3f}",
                sp_band < rbf_band,
                if_agrees="Near the wall the graph GP is more accurate: paths do not cross it.",
                if_differs="Near the wall the graph GP is not more accurate here: the diagonal "
                "shift that makes the non-PSD graph kernel usable acts as extra noise everywhere, "
                "while the Euclidean GP adapts its length scale to the jump.",
                note=f"Over the whole square: shortest-path GP {rows[1][1]:.3f}, Euclidean "
                f"{rows[0][1]:.3f}.",
            )
        ],
    )


# the eight compass moves: with them the max-norm path length of MazeEnv.geodesic_distance
# is the number of steps (four axis moves would make it an L1 length the oracle does not give)
_MAZE_ACTIONS = np.array([[i, j] for i in (-1.0, 0.0, 1.0) for j in (-1.0, 0.0, 1.0) if i or j])


def _greedy_control(maze, q_values, starts, max_steps=150) -> tuple[np.ndarray, np.ndarray]:
    """Act greedily on ``q_values(S) -> (n, n_actions)`` from every start at once.

    Returns whether each start reached the goal within ``max_steps`` and its step count.
    """
    S = np.array(starts, float)
    done = maze.at_goal(S)
    steps = np.zeros(len(S), int)
    for _ in range(max_steps):
        live = np.flatnonzero(~done)
        if live.size == 0:
            break
        a = np.argmax(q_values(S[live]), axis=1)
        S[live] = maze.next_positions(S[live], _MAZE_ACTIONS[a])
        steps[live] += 1
        done[live] = maze.at_goal(S[live])
    return done, steps


def _lookahead_q(maze, V, gamma):
    """``Q(s, a) = -1 + gamma V(s')`` through the maze's dynamics (``V = 0`` at the goal)."""
    k = len(_MAZE_ACTIONS)

    def q(S):
        nxt = maze.next_positions(np.repeat(S, k, 0), np.tile(_MAZE_ACTIONS, (len(S), 1)))
        v = np.where(maze.at_goal(nxt), 0.0, V(nxt))
        return (-1.0 + gamma * v).reshape(len(S), k)

    return q


@experiment(
    "rl",
    "maze-online",
    title="§2.3 on line: the shortest-path graph grown from exploration, inside value "
    "iteration on npml/Maze-v0",
    reproduces="Report §2.3, eqs. (5)-(6) and new-point rules (1)-(2): the epsilon-graph grows "
    "with each batch of exploration, with temporal edges between consecutive states; its "
    "shortest-path Gaussian features carry Q in kernel-based Q-iteration (and, as a check, "
    "least-squares policy iteration), against Euclidean Gaussian features on the same nodes; "
    "value accuracy against the maze's exact optimal value and greedy control from starts "
    "behind the wall, over several seeds.",
)
def maze_online(ctx: Context) -> dict:
    import gymnasium as gym

    from ..envs import MazeEnv
    from ..rl import (
        KernelBasedQIteration,
        LeastSquaresPolicyIteration,
        OnlineShortestPathGraph,
        RBFFeatures,
        collect_rollouts,
    )

    seeds = range(1 if ctx.quick else 3)
    rounds = 2
    per_round = 2000 if ctx.quick else 3000
    gamma = 0.95
    ls = 0.05
    horizon = 150
    maze = MazeEnv()
    test = maze.sample_free(300, ctx.rng("test"))
    exact = maze.optimal_value(test, gamma)
    band = (np.abs(test[:, 0] - 0.5) < 0.15) & (test[:, 1] < 0.8)
    starts = maze.sample_free(400, ctx.rng("starts"))
    starts = starts[starts[:, 0] < 0.4][: 20 if ctx.quick else 40]
    opt_steps = np.ceil(maze.geodesic_distance(starts) / maze.step_size - 1e-6)

    # the oracle: value iteration on a fine lattice (Dijkstra: the maze is deterministic),
    # then greedy control with the same 8 moves and horizon must reach the goal
    oracle = {}
    for name, V in (
        ("exact optimal value", lambda X: maze.optimal_value(X, gamma)),
        ("exact path length", lambda X: -maze.geodesic_distance(X)),
    ):
        ok, st = _greedy_control(maze, _lookahead_q(maze, V, gamma), starts, horizon)
        oracle[name] = [
            float(ok.mean()),
            float(np.mean(st[ok] / opt_steps[ok])) if ok.any() else None,
        ]

    # name: (graph with temporal edges?, new-point rule or None for Euclidean features,
    # length scale, learner); the rule only changes how states reach the nodes, so the
    # variants share the two graphs (with and without temporal edges)
    variants = {
        "graph, rule (1), temporal edges": (True, "nearest", ls, "kbq"),
        "graph, rule (2), temporal edges": (True, "kernel", ls, "kbq"),
        "graph, rule (2), no temporal edges": (False, "kernel", ls, "kbq"),
        "graph, rule (2), temporal edges, scale 0.1": (True, "kernel", 2 * ls, "kbq"),
        "Euclidean Gaussian, same nodes": (True, None, ls, "kbq"),
        "Euclidean Gaussian, same nodes, scale 0.1": (True, None, 2 * ls, "kbq"),
        "graph, rule (2), temporal edges, LSPI": (True, "kernel", ls, "lspi"),
    }
    if ctx.quick:  # the CI setting keeps the rows the verdicts read
        del variants["graph, rule (2), no temporal edges"]
        del variants["graph, rule (2), temporal edges, LSPI"]
    results = {v: [] for v in variants}

    def explore(S, rng):
        return _MAZE_ACTIONS[rng.integers(len(_MAZE_ACTIONS), size=len(S))]

    jobs = [(seed, r) for seed in seeds for r in range(rounds)]
    graphs: dict = {}
    parts: list = []
    env = gym.wrappers.TimeLimit(MazeEnv(start="uniform"), 100)
    for seed, r in ctx.progress(jobs, "seeds x rounds"):
        if r == 0:
            rng = ctx.rng(f"explore{seed}")
            graphs = {
                t: OnlineShortestPathGraph(
                    0.09, node_spacing=0.07, normalize=True, temporal_edges=t
                )
                for t in (True, False)
            }
            parts = []
        batch = collect_rollouts(env, explore, n_steps=per_round, random_state=rng)
        parts.append(batch)
        data = Transitions.concatenate(parts)
        for g in graphs.values():
            g.partial_fit(batch)  # the graph grows with the new batch only
        for v, (temporal, rule, width, learner) in variants.items():
            g = graphs[temporal]
            if rule is None:
                feats = RBFFeatures(g.nodes_, width, bias=False, normalize=True)
            else:
                feats = copy.copy(g).set_params(rule=rule, length_scale=width)
            if learner == "kbq":
                model = KernelBasedQIteration(
                    feats, _MAZE_ACTIONS, discount=gamma, prior_value=-1.0 / (1.0 - gamma)
                ).fit(data)
            else:
                model = LeastSquaresPolicyIteration(
                    feats,
                    _MAZE_ACTIONS,
                    discount=gamma,
                    n_iter=8,
                    regularization=1e-2,
                    prior_value=-1.0 / (1.0 - gamma),
                ).fit(data)

            def V(X, model=model):
                return model.q_values(X).max(1)

            pred = V(test)
            ok_q, st_q = _greedy_control(maze, model.q_values, starts, horizon)
            ok_v, st_v = _greedy_control(maze, _lookahead_q(maze, V, gamma), starts, horizon)
            results[v].append(
                [
                    seed,
                    r,
                    len(data),
                    g.n_nodes_,
                    float(np.corrcoef(pred, exact)[0, 1]),
                    float(np.sqrt(np.mean((pred - exact)[band] ** 2))),
                    float(ok_q.mean()),
                    float(np.mean(st_q[ok_q] / opt_steps[ok_q])) if ok_q.any() else None,
                    float(ok_v.mean()),
                    float(np.mean(st_v[ok_v] / opt_steps[ok_v])) if ok_v.any() else None,
                    model.n_iter_,
                    float(np.sqrt(np.mean((pred - exact) ** 2))),
                ]
            )
    return {
        "results": results,
        "rounds": rounds,
        "n_seeds": len(seeds),
        "n_starts": len(starts),
        "horizon": horizon,
        "oracle": oracle,
    }


@maze_online.render
def _(m: dict, ctx: Context) -> Result:
    import matplotlib.pyplot as plt

    res = {k: np.asarray(v, dtype=float) for k, v in m["results"].items()}
    fig, axes = plt.subplots(1, 3, figsize=(14, 4), layout="constrained")
    rows = []
    for name, a in res.items():
        steps = sorted(set(a[:, 2]))
        for ax, col in zip(axes, (4, 5, 8), strict=True):
            ax.plot(steps, [np.median(a[a[:, 2] == s, col]) for s in steps], "o-", label=name)
        last = a[a[:, 1] == a[:, 1].max()]
        look = last[:, 8]
        ratio = last[:, 9][np.isfinite(last[:, 9])]
        rows.append(
            [
                name,
                int(np.median(last[:, 3])),
                float(np.median(last[:, 4])),
                float(np.median(last[:, 11])),
                float(np.median(last[:, 5])),
                float(np.mean(last[:, 6])),
                float(np.mean(look)),
                f"{np.min(look):.2f}-{np.max(look):.2f}",
                float(np.median(ratio)) if ratio.size else None,
                int(np.max(last[:, 10])),
            ]
        )
    for name, (succ, ratio) in m["oracle"].items():
        rows.append([f"(oracle) {name}", None, 1.0, 0.0, 0.0, None, succ, "", ratio, None])
    axes[0].set_ylabel("corr(max_a Q, optimal V)")
    axes[1].set_ylabel("value RMSE near the wall (steps)")
    axes[2].set_ylabel("look-ahead success (share of starts)")
    axes[1].set_yscale("log")
    for ax in axes:
        ax.set_xlabel("exploration steps so far")
    axes[2].set_ylim(-0.05, 1.05)
    fig.legend(*axes[0].get_legend_handles_labels(), loc="outside lower center", ncol=3, fontsize=8)
    fig.suptitle(f"npml/Maze-v0, median over {m['n_seeds']} seed(s)", fontsize=10)
    tab = {r[0]: r for r in rows}
    g1 = tab["graph, rule (1), temporal edges"]
    g2 = tab["graph, rule (2), temporal edges"]
    g2w = tab["graph, rule (2), temporal edges, scale 0.1"]
    g2n = tab.get("graph, rule (2), no temporal edges")
    eu = tab["Euclidean Gaussian, same nodes"]
    euw = tab["Euclidean Gaussian, same nodes, scale 0.1"]
    orc = m["oracle"]["exact optimal value"][0]
    return Result(
        summary=(
            f"Greedy control on the exact optimal value (value iteration on a 201 x 201 "
            f"lattice) reaches the goal from {100 * orc:.0f}% of {m['n_starts']} starts behind "
            f"the wall within {m['horizon']} steps with the same 8 moves: the task can show "
            "the effect. With the graph grown on line from random exploration, over "
            f"{m['n_seeds']} seed(s), look-ahead control on the learned value: "
            + "; ".join(
                f"{r[0]}: {100 * r[6]:.0f}% (value correlation {r[2]:.2f}, near-wall RMSE "
                f"{r[4]:.2f})"
                for r in rows
                if not r[0].startswith("(oracle)")
            )
            + "."
        ),
        figures={"maze_online": fig},
        tables=[
            Table(
                "After the last round (medians over seeds; success: mean over seeds)",
                [
                    "features / learner",
                    "nodes",
                    "corr(max_a Q, V*)",
                    "value RMSE",
                    "RMSE near the wall",
                    "greedy-on-Q success",
                    "look-ahead success",
                    "range over seeds",
                    "look-ahead steps / optimal",
                    "sweeps",
                ],
                rows,
                note="Random exploration (8 compass moves) from uniform starts, 100-step "
                "episodes, two rounds; the graph grows with each round's batch. Graph: "
                "epsilon 0.09 (below the wall's 0.1 thickness), nodes 0.07 apart, length "
                "scale 0.05 (path length or Euclidean; 0.1 where named), features normalised "
                "to sum to one. Learner: kernel-based "
                "Q-iteration (npml.rl.KernelBasedQIteration: each action's weights are the "
                "feature-weighted average of sampled backups, a contraction), discount 0.95, "
                "unseen weights at -1/(1-gamma); the LSPI row uses the same graph features "
                "(8 sweeps, ridge 0.01). Greedy-on-Q: the learner's own argmax; look-ahead: "
                "-1 + gamma max_a Q(s') through the maze's known dynamics. Oracle rows: the "
                "same look-ahead on the exact value. Rule (2) as npml reads it: the "
                "kernel-weighted mean (weights normalised) of path lengths over nearby "
                "nodes.",
            )
        ],
        comparisons=[
            Comparison.judged(
                "shortest-path features represent the value across the wall better",
                "§2.3: manifold kernels for discontinuous value functions (no number)",
                f"near-wall RMSE at scale 0.05: graph rule (1) {g1[4]:.2f}, rule (2) "
                f"{g2[4]:.2f}, Euclidean {eu[4]:.2f}; at 0.1: graph rule (2) {g2w[4]:.2f}, "
                f"Euclidean {euw[4]:.2f}",
                min(g1[4], g2[4]) < eu[4] and g2w[4] < euw[4],
                if_agrees="At both widths the graph features keep the wall better: the value "
                "on either side is learned separately.",
                if_differs="Not at both widths: the Euclidean features are about as accurate "
                "near the wall at one of them (a width below the wall's thickness leaks "
                "little).",
            ),
            Comparison.judged(
                "the learned value drives the agent around the wall",
                "§2.3 (learning, not only representing; no number)",
                f"look-ahead success at scale 0.05: graph rule (2) {100 * g2[6]:.0f}%, rule "
                f"(1) {100 * g1[6]:.0f}%, Euclidean {100 * eu[6]:.0f}%; at 0.1: graph rule "
                f"(2) {100 * g2w[6]:.0f}%, Euclidean {100 * euw[6]:.0f}% (oracle "
                f"{100 * orc:.0f}%)",
                g2[6] >= eu[6] - 0.05 and g2w[6] > euw[6] + 0.2,
                if_agrees="Greedy control on the graph-based value (rule 2) reaches the goal "
                "at least as often as on the Euclidean one at the narrow width and far more "
                "often at the wider one: the Euclidean value leaks through the wall as its "
                "width approaches the wall's thickness, the graph's does not.",
                if_differs="Greedy control on the graph features is not at least as good at "
                "the narrow width and clearly better at the wider one.",
                note=f"Rule (1) reaches {100 * g1[6]:.0f}% against rule (2)'s "
                f"{100 * g2[6]:.0f}%: rule (1) sends a state through its nearest node only, "
                "so the value is flat within a node's cell and look-ahead can stall on those "
                "plateaus."
                + (
                    f" Without temporal edges rule (2) reaches {100 * g2n[6]:.0f}%."
                    if g2n is not None
                    else ""
                ),
            ),
        ],
    )
