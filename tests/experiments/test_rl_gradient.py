"""rl/pg-variance-gym: the Monte-Carlo reference against the closed-form gradient of the
linear-quadratic task, the nested-roll-out oracle Q (its numpy simulators step for step
against gymnasium, its Q against the closed form), and the metrics on the quick setting."""

import re

import numpy as np
import pytest

from npml.experiments import run_experiment
from npml.experiments.rl_gradient import (
    _ROWS,
    _oracle_limit,
    _policy_mean,
    _state_grid,
    batch_simulator,
    collect,
    exact_q_batches,
    fixed_policy,
    mc_reference,
    nested_returns,
)
from npml.rl import LinearGaussianPolicy, LinearQuadraticTask, Transitions

# a wide exploration std: the score's noise scales as 1 / std, so the reference is precise
# from a few thousand episodes (at std 0.3 it would need tens of thousands)
_K, _STD, _H = np.array([[-0.5, -0.5]]), 2.0, 30


def test_reference_reproduces_the_closed_form_gradient_through_gymnasium():
    # the oracle: npml/LinearQuadratic-v0 run through collect_rollouts (vectorised), the
    # reference's estimate against the exact dJ/dK of the closed-form expected return
    task = LinearQuadraticTask()
    policy = LinearGaussianPolicy(_K, _STD)
    data = collect(
        "npml/LinearQuadratic-v0",
        _H,
        policy,
        4000,
        np.random.default_rng(0),
        fixed_length=True,
    )
    assert data.n_episodes == 4000 and np.all(data.episode_lengths == _H)
    ref = mc_reference(policy, data, task.discount)
    exact = task.expected_return_gradient(_K, horizon=_H, action_std=_STD).ravel()
    z = (ref["grad"] - exact) / ref["se"]
    assert np.all(np.abs(z) < 4.0), z
    # precise enough to mean something: a relative standard error near 0.13
    assert ref["floor"] < 0.05
    # the per-step baseline lowers the variance of eq. (3)'s per-episode term
    assert ref["mc_episode_var"] > ref["floor"] * ref["n_episodes"]


def test_reference_standard_error_is_calibrated():
    # over independent references, the squared error against the exact gradient matches
    # the batch-means estimate of it (the floor the page shows)
    task = LinearQuadraticTask()
    policy = LinearGaussianPolicy(_K, _STD)
    exact = task.expected_return_gradient(_K, horizon=_H, action_std=_STD).ravel()
    rng = np.random.default_rng(1)
    err2, se2 = [], []
    for _ in range(40):
        S, A, R, _ = task.rollouts(
            _K, n_episodes=100, horizon=_H, action_std=_STD, random_state=rng
        )
        ref = mc_reference(policy, Transitions.from_arrays(S, A, R, episode_length=_H), 0.95)
        err2.append(np.sum((ref["grad"] - exact) ** 2))
        se2.append(np.sum(ref["se"] ** 2))
    assert 0.6 < np.mean(err2) / np.mean(se2) < 1.6


def test_fixed_policy_is_the_task_class_and_deterministic():
    from npml.rl.tasks import TASKS

    for task, key in (
        ("Pendulum-v1", "pendulum-swingup"),
        ("MountainCarContinuous-v0", "mountaincar"),
    ):
        a, b = fixed_policy(task), fixed_policy(task)
        assert type(a) is type(TASKS[key].make_policy())
        assert a.n_params == TASKS[key].make_policy().n_params
        np.testing.assert_array_equal(a.theta, b.theta)
        assert np.abs(a.theta).max() > 0  # not the zero (untrained) policy


@pytest.mark.parametrize(
    ("env_id", "task"),
    [
        ("npml/PendulumSwingUp-v0", "Pendulum-v1"),
        ("MountainCarContinuous-v0", "MountainCarContinuous-v0"),
    ],
)
def test_batch_simulator_matches_gymnasium_step_for_step(env_id, task):
    # from the environment's own state, the numpy step reproduces gymnasium's next state,
    # observation and termination bit for bit (the reward to 1e-14); the observation maps
    # back to the state to float32 rounding
    import gymnasium as gym

    import npml.envs  # noqa: F401

    policy = fixed_policy(task)
    sim = batch_simulator(env_id)
    env = gym.make(env_id, max_episode_steps=400).unwrapped
    rng = np.random.default_rng(3)
    X, A, Xn, O, R, T, obs_before = [], [], [], [], [], [], []
    for ep in range(6):
        obs, _ = env.reset(seed=ep)
        for _ in range(400):
            # wide noise: MountainCar's force is clipped often, both branches are checked
            a = (policy.mean(obs[None].astype(float)) + 1.5 * rng.standard_normal((1, 1)))[0]
            X.append(np.array(env.state, dtype=env.state.dtype))
            obs_before.append(np.asarray(obs, float))
            A.append(a)
            obs, r, term, _, _ = env.step(a.astype(np.float32))
            Xn.append(np.array(env.state))
            O.append(np.asarray(obs, float))
            R.append(r)
            T.append(term)
            if term:
                break
    env.close()
    A, Xn, O, R, T = map(np.array, (A, Xn, O, R, T))
    # MountainCar's reset state is float64 (later float32): step 0 is not float32 arithmetic
    first = np.array([x.dtype == np.float64 for x in X]) & (task != "Pendulum-v1")
    Xs = np.array([np.asarray(x, float) for x in X])
    if task != "Pendulum-v1":
        Xs = Xs.astype(np.float32)
    got_X, got_O, got_R, got_T = sim.step(Xs, A)
    keep = ~first
    np.testing.assert_array_equal(np.asarray(got_X, float)[keep], Xn[keep].astype(float))
    np.testing.assert_array_equal(got_O[keep], O[keep])
    # the reward to the last bit but for rare one-ulp differences (gymnasium squares a
    # scalar, numpy an array: x ** 2 through pow or a product); it does not feed back
    np.testing.assert_allclose(got_R[keep], R[keep], rtol=1e-14, atol=0)
    np.testing.assert_array_equal(got_T, T)
    np.testing.assert_allclose(got_O[first], O[first], atol=1e-6)
    if task == "MountainCarContinuous-v0":
        assert T.sum() >= 1 and first.sum() == 6  # a termination was checked too
        assert np.mean(np.abs(A) > 1) > 0.1  # and the clipped force
    # observation -> state: exact for MountainCar after step 0, float32 rounding otherwise
    back = sim.state(np.array(obs_before))
    if task == "Pendulum-v1":
        dth = (back[:, 0] - Xs[:, 0] + np.pi) % (2 * np.pi) - np.pi
        assert np.abs(dth).max() < 1e-6 and np.abs(back[:, 1] - Xs[:, 1]).max() < 1e-5
    else:
        np.testing.assert_array_equal(back[keep], Xs[keep])
        assert np.abs(back[first] - Xs[first]).max() < 1e-7


def test_policy_mean_for_many_states_is_the_policy_mean():
    for task in ("Pendulum-v1", "MountainCarContinuous-v0"):
        policy = fixed_policy(task)
        S = _state_grid(task)
        fast = _policy_mean(policy)
        assert fast != policy.mean  # the grid's factorised path
        np.testing.assert_allclose(fast(S), policy.mean(S), rtol=1e-10, atol=1e-12)


def test_nested_returns_match_the_closed_form_q_of_the_linear_quadratic_task():
    # the oracle of the oracle: the nested Monte-Carlo Q through the numpy simulator of
    # npml/LinearQuadratic-v0 against LinearQuadraticTask.action_value
    task = LinearQuadraticTask()
    policy = LinearGaussianPolicy(_K, 0.5)
    sim = batch_simulator("npml/LinearQuadratic-v0")
    rng = np.random.default_rng(2)
    S = rng.standard_normal((6, 2))
    A = rng.standard_normal((6, 1))
    steps = np.array([0, 5, 12, 20, 28, 29])
    R = nested_returns(
        sim, policy, S, A, steps, horizon=_H, discount=task.discount, n_rollouts=3000, rng=rng
    )
    exact = task.action_value(S, A, steps, _K, horizon=_H, action_std=0.5)
    z = (R.mean(1) - exact)[:-1] / (R[:-1].std(1, ddof=1) / np.sqrt(R.shape[1]))
    assert np.all(np.abs(z) < 4.0), z
    # the last step has no future: Q is the reward itself, without noise
    np.testing.assert_allclose(R[-1], exact[-1], rtol=1e-12)


@pytest.mark.parametrize("reward_noise, low, high", [(0.0, 0.9, 1.1), (20.0, 0.0, 0.6)])
def test_exact_q_batches_show_the_effect_where_the_return_is_noisy(reward_noise, low, high):
    # the sweep's measure on the linear-quadratic task, where the answer is known: with no
    # reward noise the return after (s_t, a_t) varies little given the pair (process noise
    # 0.01) and the exact Q keeps about eq. (3)'s variance; with reward noise large against
    # the return's spread Q(s_t, a_t) in place of G_t removes most of it (40 batches: over
    # seeds 100-400, x1.00 +- 0.04 without reward noise, x0.19-0.48 with it; 12 batches
    # spread about +-0.3)
    task = LinearQuadraticTask(reward_noise_std=reward_noise)
    policy = LinearGaussianPolicy(_K, 0.5)
    rngs = [np.random.default_rng(100 + i) for i in range(40)]
    out = exact_q_batches(
        "npml/LinearQuadratic-v0",
        policy,
        horizon=_H,
        discount=task.discount,
        n_episodes=10,
        rngs=rngs,
        fixed_length=True,
        env_kwargs={"task": task},
    )
    assert out["mc"].shape == out["oracle"].shape == (40, 2) and out["k"] == 16
    ratio = _oracle_limit(out["oracle"], out["mc"], out["noise"], out["k"])
    assert low < ratio < high, ratio
    # the nested Q sees the environment's noise: its per-pair spread grows with it
    assert np.all(out["noise"] > 0)


@pytest.fixture(scope="module")
def quick():
    return run_experiment("rl/pg-variance-gym", quick=True, seed=0)


def test_pg_variance_gym_quick_metrics(quick):
    m, result = quick
    assert set(m["tasks"]) == {"Pendulum-v1", "MountainCarContinuous-v0"}
    for t in m["tasks"].values():
        ref = t["reference"]
        assert np.linalg.norm(ref["grad"]) > 0 and 0 < ref["floor"] < 1
        assert len(t["cells"]) == len(m["episodes"])
        for cell in t["cells"]:
            G = {k: np.asarray(v) for k, v in cell["grads"].items()}
            assert set(G) == set(_ROWS)
            assert all(g.shape == (m["reps"], t["n_params"]) for g in G.values())
            assert all(np.all(np.isfinite(g)) for g in G.values())
        # a baseline (here the GP's, or the integral against it) removes most of eq. (3)'s
        # variance: the score times V(s) dominates it on both tasks
        G = {k: np.asarray(v) for k, v in t["cells"][-1]["grads"].items()}
        var = {k: G[k].var(0).sum() for k in G}
        assert var["mc-cf"] < 0.5 * var["mc"]
        assert var["all-action"] < 0.5 * var["mc"]
        # the oracle rows: eq. (4) with the nested Monte-Carlo Q, at the oracle roll-out
        # counts only; the variant's GP cannot go flat in the action
        with_oracle = [c for c in t["cells"] if "oracle" in c]
        assert [c["episodes"] for c in with_oracle] == m["oracle_episodes"]
        for cell in with_oracle:
            O = {k: np.asarray(v) for k, v in cell["oracle"].items()}
            assert set(O) == {f"oracle-mc-{k}" for k in m["oracle_k"]} | {"noise"}
            assert all(O[k].shape == (m["reps"], t["n_params"]) for k in O if k != "noise")
            assert O["noise"].shape == (m["reps"],) and np.all(O["noise"] > 0)
            assert all(np.all(np.isfinite(g)) for g in O.values())
        assert t["length_scales_a1"][-1] <= 1.0 + 1e-9
        # the exploration-std sweep (quick: one std), the same batches for every row
        (sw,) = t["std_sweep"]
        assert sw["std"] != t["std"] and sw["k"] == 16
        assert all(sw[k].shape == (m["reps"], t["n_params"]) for k in ("mc", "step", "oracle"))
        assert sw["noise"].shape == (m["reps"],) and np.all(sw["noise"] > 0)
        assert sw["estimators"]["gp"].shape == (m["reps"], t["n_params"])
        assert 0.3 <= sw["action_length_scale"] <= 10.0 + 1e-9
        # and a policy the Monte-Carlo learner trained (quick: one iteration), at the
        # task's std, measured on the same kind of batches
        tr = t["trained"]
        assert tr["std"] == t["std"] and tr["k"] == 16 and tr["training_steps"] > 0
        assert tr["mc"].shape == (m["reps"], t["n_params"]) and np.isfinite(tr["training_return"])
        assert np.all(np.isfinite(tr["oracle"])) and np.all(tr["noise"] > 0)
    # per task: the oracle check, eq. (4), GP against MC, the sweep, the trained policy and
    # eq. (4) at the swept std where the exact Q lowers the variance beyond the spread
    assert 5 * len(m["tasks"]) <= len(result.comparisons) <= 6 * len(m["tasks"])
    trained = [c for c in result.comparisons if c.quantity.startswith("at a policy the Monte")]
    assert len(trained) == len(m["tasks"]) and all(c.agrees is not None for c in trained)
    assert len(result.tables) == len(m["tasks"]) + 1
    sweep = result.tables[-1]
    # the task's own std, the swept one and the trained policy
    assert len(sweep.rows) == 3 * len(m["tasks"])
    assert all(0 < r[5] < 3 and 0 < r[7] < 3 for r in sweep.rows)
    assert sorted(r[1] for r in sweep.rows if r[0] == "Pendulum-v1") == [0.25, 2.0, 2.0]
    assert sum(r[2].startswith("MC-trained policy") for r in sweep.rows) == len(m["tasks"])
    # the intervals are finite numbers in a sensible range, also from the quick page's 3
    # batches (a resample of one batch repeated has no spread: left out)
    for r in sweep.rows:
        lo, hi = (float(v) for v in re.fullmatch(r"(-?[\d.]+)-(-?[\d.]+)", r[6]).groups())
        assert -10 < lo <= hi < 10
    assert "pg_variance_gym" in result.figures
