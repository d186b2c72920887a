"""npml/LinearQuadratic-v0 and npml/PendulumSwingUp-v0 as gymnasium environments."""

import gymnasium as gym
import numpy as np
from gymnasium.utils.env_checker import check_env

import npml.envs  # noqa: F401
from npml.rl import LinearGaussianPolicy, collect_rollouts


def test_lq_env_matches_the_task_and_passes_checks():
    env = gym.make("npml/LinearQuadratic-v0")
    check_env(env.unwrapped)
    task = env.unwrapped.task
    K = np.array([[-0.5, -0.5]])
    t = collect_rollouts(env, LinearGaussianPolicy(K, 0.3), n_episodes=3000, random_state=0)
    ret = t.episode_returns(task.discount)
    exact = task.expected_return(K, horizon=30, action_std=0.3)
    assert abs(ret.mean() - exact) < 4 * ret.std() / np.sqrt(ret.size)


def test_pendulum_swingup_passes_checks():
    env = gym.make("npml/PendulumSwingUp-v0")
    check_env(env.unwrapped, skip_render_check=True)  # rendering needs pygame
    obs, _ = env.reset(seed=0)
    assert obs[0] < -0.99 and abs(obs[2]) < 1e-12
