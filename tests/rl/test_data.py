"""Transitions and roll-out collection from gymnasium environments."""

import gymnasium as gym
import numpy as np
import pytest

import npml.envs  # noqa: F401
from npml.rl import LinearGaussianPolicy, SoftmaxPolicy, Transitions, collect_rollouts


def test_from_arrays_returns_and_episode_bookkeeping(rng):
    R = rng.normal(size=10)
    ep = np.array([0, 0, 0, 1, 1, 2, 2, 2, 2, 2])
    term = np.zeros(10, bool)
    term[4] = True
    t = Transitions.from_arrays(
        rng.normal(size=(10, 2)), rng.normal(size=(10, 1)), R, episode=ep, terminated=term
    )
    assert t.n_episodes == 3 and list(t.episode_lengths) == [3, 2, 5]
    assert list(t.step) == [0, 1, 2, 0, 1, 0, 1, 2, 3, 4]
    assert list(t.truncated) == [False, False, True, False, False] + [False] * 4 + [True]
    G = t.returns_to_go(0.9)
    for start, length in zip(t.starts, t.episode_lengths, strict=True):
        for k in range(length):
            r = R[start + k : start + length]
            assert np.isclose(G[start + k], np.sum(0.9 ** np.arange(r.size) * r))
    np.testing.assert_allclose(t.episode_returns(1.0), [R[:3].sum(), R[3:5].sum(), R[5:].sum()])
    sub = t.select_episodes([0, 2])
    assert sub.n_episodes == 2 and len(sub) == 8
    both = Transitions.concatenate([t, sub])
    assert both.n_episodes == 5 and len(both) == 18


def test_bad_transitions_name_the_argument():
    S = np.zeros((4, 2))
    with pytest.raises(ValueError, match="rewards contains NaN"):
        Transitions.from_arrays(S, np.zeros((4, 1)), [0, np.nan, 0, 0])
    with pytest.raises(ValueError, match="terminated must hold booleans"):
        Transitions.from_arrays(S, np.zeros((4, 1)), np.zeros(4), terminated=["no"] * 4)
    with pytest.raises(ValueError, match="one row per transition"):
        Transitions.from_arrays(S, np.zeros((3, 1)), np.zeros(4))
    with pytest.raises(ValueError, match="must end its episode"):
        Transitions(
            S,
            np.zeros((4, 1)),
            np.zeros(4),
            S,
            [True, False, False, False],
            np.zeros(4, bool),
            np.zeros(4, int),
        )


def test_collect_from_pendulum_swingup_starts_at_the_bottom():
    pol = LinearGaussianPolicy(np.zeros((1, 3)), 0.5)
    t = collect_rollouts("npml/PendulumSwingUp-v0", pol, n_episodes=2, random_state=0)
    assert t.n_episodes == 2 and list(t.episode_lengths) == [200, 200]
    assert np.all(t.states[t.starts, 0] < -0.99)  # cos(theta) = -1: hanging down
    assert t.truncated.sum() == 2 and not t.terminated.any()
    # next states continue the episode
    np.testing.assert_allclose(t.next_states[:199], t.states[1:200])


def test_discrete_actions_terminations_and_vector_envs():
    pol = SoftmaxPolicy(2, 4)
    single = collect_rollouts("CartPole-v1", pol, n_episodes=4, random_state=1)
    assert single.discrete and single.actions.dtype.kind == "i"
    assert single.terminated.sum() == 4  # a random policy drops the pole
    vec = gym.make_vec("CartPole-v1", num_envs=3)
    t = collect_rollouts(vec, pol, n_episodes=6, random_state=2)
    assert t.n_episodes == 6 and t.terminated.sum() == 6
    # every recorded transition is a real step: consecutive within an episode
    inside = np.r_[t.episode[1:] == t.episode[:-1], False]
    np.testing.assert_allclose(t.next_states[inside], t.states[1:][inside[:-1]])
    vec.close()


def test_step_budget_cuts_the_last_episode():
    pol = LinearGaussianPolicy(np.zeros((2, 2)), 0.5)
    t = collect_rollouts("npml/Maze-v0", pol, n_steps=250, random_state=0)
    assert len(t) == 250 and t.truncated[-1]
    with pytest.raises(ValueError, match="n_episodes or n_steps"):
        collect_rollouts("npml/Maze-v0", pol)


def test_rollouts_from_the_simulated_wam():
    """The robotics family's MuJoCo arm (npml/WAMReach-v0): 7 torques, 300-step episodes."""
    pytest.importorskip("mujoco")
    from npml.rl import KernelRLSTD

    env = gym.make("npml/WAMReach-v0")

    def act(S, rng):
        return rng.uniform(-0.3, 0.3, size=(len(S), 7))

    data = collect_rollouts(env, act, n_episodes=2, random_state=0)
    assert data.n_states == 20 and data.n_actions == 7 and data.n_episodes == 2
    assert list(data.episode_lengths) == [300, 300] and data.truncated.sum() == 2
    inner = data.episode[1:] == data.episode[:-1]  # consecutive steps of one episode chain
    np.testing.assert_array_equal(data.states[1:][inner], data.next_states[:-1][inner])
    V = KernelRLSTD(discount=0.9, max_basis=50).fit(data)
    assert np.all(np.isfinite(V.predict(data.states[:10])))
