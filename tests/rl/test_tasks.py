"""npml.rl.tasks: the benchmark set-ups, the WAM reaching features and its oracle."""

import gymnasium as gym
import numpy as np
import pytest

import npml.envs  # noqa: F401
from npml.rl.tasks import (
    TASKS,
    ReachFeatures,
    make_learner,
    wam_reach_reference,
)
from npml.sim import KinematicModel, wam_spec


def test_reach_features_are_the_jacobian_transpose_of_the_error():
    env = gym.make("npml/WAMReach-v0")
    rng = np.random.default_rng(0)
    obs = []
    for seed in range(3):
        o, _ = env.reset(seed=seed)
        for _ in range(20):  # off the home posture
            o, *_ = env.step(rng.uniform(-0.3, 0.3, 7))
        obs.append(o)
    S = np.array(obs)
    F = ReachFeatures(scale=100.0)(S)
    assert F.shape == (3, 8) and np.all(F[:, 7] == 1.0)
    km = KinematicModel(wam_spec().compile())
    lim = env.unwrapped.sim.torque_limits
    for s, f in zip(S, F, strict=True):
        q, e = s[:7], s[17:20] - s[14:17]
        # oracle: the Jacobian by central differences of forward kinematics
        J = np.empty((3, 7))
        for j in range(7):
            d = np.zeros(7)
            d[j] = 1e-6
            J[:, j] = (km.forward_kinematics(q + d) - km.forward_kinematics(q - d)) / 2e-6
        np.testing.assert_allclose(f[:7], 100.0 * (J.T @ e) / lim, rtol=1e-5, atol=1e-9)
    with pytest.raises(ValueError, match="20-dimensional"):
        ReachFeatures()(np.zeros((2, 19)))


def test_wam_reach_oracle_pd_beats_holding_still():
    ref = wam_reach_reference(3)
    assert ref["pd"] > 2 * TASKS["wam-reach"].solved_at  # the threshold is reachable
    assert ref["pd"] > ref["zero"] + 20
    assert ref["pd_final_distance"] < 0.01


def test_wam_reach_learner_runs_and_records_its_curve():
    lr = make_learner("wam-reach", "mc", seed=0)
    lr.learn(3000)  # one iteration of 10 episodes of 300 steps
    assert lr.history_["steps"] == [3000]
    assert np.isfinite(lr.history_["mean_return"][0])
    assert lr.policy_.gain.shape == (7, 8)
