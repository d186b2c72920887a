"""The gymnasium environments of the simulated WAM."""

import numpy as np
import pytest

gym = pytest.importorskip("gymnasium")
pytest.importorskip("npml.sim")  # before mujoco's first import: npml.sim picks EGL headless

from gymnasium.utils.env_checker import check_env  # noqa: E402

import npml.envs  # noqa: E402, F401
from npml.envs._wam import render_available  # noqa: E402

IDS = ["npml/WAMReach-v0", "npml/WAMTrack-v0", "npml/WAMBallCircle-v0"]


@pytest.mark.parametrize("env_id", IDS)
def test_env_passes_gymnasiums_checker(env_id):
    env = gym.make(env_id)
    check_env(env.unwrapped, skip_render_check=True)
    env.close()


@pytest.mark.parametrize("env_id", IDS)
def test_seeded_rollouts_are_identical(env_id):
    def rollout(seed):
        env = gym.make(env_id)
        obs, _ = env.reset(seed=seed)
        env.action_space.seed(seed)
        out = [obs]
        for _ in range(20):
            obs, r, *_ = env.step(env.action_space.sample())
            out.append(np.append(obs, r))
        env.close()
        return np.concatenate(out)

    a, b, c = rollout(3), rollout(3), rollout(4)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)


def test_zero_action_holds_the_arm_against_gravity():
    env = gym.make("npml/WAMReach-v0")
    obs, _ = env.reset(seed=0)
    q0 = obs[:7].copy()
    for _ in range(100):  # one second
        obs, *_ = env.step(np.zeros(7, dtype=np.float32))
    # gravity compensation: the arm drifts only by friction and damping effects
    assert np.abs(obs[:7] - q0).max() < 0.05


def test_reach_reward_is_the_negative_distance_to_the_target():
    env = gym.make("npml/WAMReach-v0", torque_penalty=0.0)
    obs, info = env.reset(seed=1)
    obs, reward, *_, info = env.step(np.zeros(7, dtype=np.float32))
    ee, target = obs[14:17], obs[17:20]
    assert reward == pytest.approx(-np.linalg.norm(ee - target))
    assert info["distance"] == pytest.approx(-reward)


def test_track_reference_choice_and_bad_options():
    for ref in ("figure_eight", "circle", "trefoil"):
        env = gym.make("npml/WAMTrack-v0", reference=ref)
        env.reset(seed=0)
        env.close()
    with pytest.raises(ValueError, match="shape"):
        gym.make("npml/WAMTrack-v0", reference="square")
    from npml.envs._wam import WAMReachEnv

    with pytest.raises(ValueError, match="render_mode"):
        WAMReachEnv(render_mode="human")
    with pytest.raises(ValueError, match="frame_skip"):
        WAMReachEnv(frame_skip=0)


def test_ball_env_keeps_the_string_length():
    env = gym.make("npml/WAMBallCircle-v0", period=0.62)
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    for _ in range(200):
        env.step(rng.uniform(-0.3, 0.3, 7).astype(np.float32))
        assert env.unwrapped.sim.string_length() < 0.20 + 2e-3


def test_render_gives_an_image_or_a_clear_error():
    env = gym.make("npml/WAMBallCircle-v0", render_mode="rgb_array", width=64, height=48)
    env.reset(seed=0)
    if render_available():
        img = env.render()
        assert img.shape == (48, 64, 3) and img.dtype == np.uint8 and img.std() > 0
    else:
        with pytest.raises(RuntimeError, match="OpenGL"):
            env.render()
    env.close()


def test_ball_env_circle_radius():
    # default: the 20 cm radius (the reading the fast setting can follow); the target
    # observation lies on that circle
    for radius in (None, 0.10):
        kw = {} if radius is None else {"radius": radius}
        env = gym.make("npml/WAMBallCircle-v0", **kw)
        obs, _ = env.reset(seed=0)
        target = obs[20:23]
        centre = np.array(env.unwrapped.CENTRE)
        expected = 0.20 if radius is None else radius
        assert np.hypot(*(target - centre)[:2]) == pytest.approx(expected, abs=1e-9)
        env.close()
    with pytest.raises(ValueError, match="radius"):
        gym.make("npml/WAMBallCircle-v0", radius=0.0)
