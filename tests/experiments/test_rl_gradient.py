"""rl/pg-variance-gym: the Monte-Carlo reference against the closed-form gradient of the
linear-quadratic task, and the experiment's metrics on its quick setting."""

import numpy as np
import pytest

from npml.experiments import run_experiment
from npml.experiments.rl_gradient import _ROWS, collect, fixed_policy, mc_reference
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
    assert len(result.comparisons) == 2 * len(m["tasks"])
    assert len(result.tables) == len(m["tasks"])
    assert "pg_variance_gym" in result.figures
