"""npml.rl.tasks.BallSteeringPolicy and ball_history_observation: the ball steered through
its string from observations alone, the policy class of ``wam-ball-fast-steer``."""

import gymnasium as gym
import numpy as np
import pytest

import npml.envs  # noqa: F401
from npml.envs._wam import WAMBallCircleEnv
from npml.rl.tasks import (
    TASKS,
    BallSteeringPolicy,
    ball_history_observation,
    make_learner,
    wam_ball_steering_reference,
    wam_ball_tracking_reference,
)
from npml.sim import WAM_ARMATURE, string_pivot


def _env(period=0.62):
    return ball_history_observation(gym.make("npml/WAMBallCircle-v0", period=period))


def _episode(pol, period=0.62, seed=0, steps=None, record=False):
    """Run the policy's mean; with ``record`` keep (observation, simulator quantities)."""
    env = _env(period)
    sim = env.unwrapped.sim
    o, _ = env.reset(seed=seed)
    total, done, dist, rec, n = 0.0, False, [], [], 0
    while not done and (steps is None or n < steps):
        if record:
            rec.append((o.copy(), sim.ee_jacobian().copy(), sim.time, sim.ball_velocity().copy()))
        o, r, term, trunc, info = env.step(np.clip(pol.mean(o)[0], -1.0, 1.0))
        total += float(r)
        dist.append(info["distance"])
        done, n = term or trunc, n + 1
    return total, np.asarray(dist), rec, env


def test_history_observation_holds_the_previous_observation_and_the_step_count():
    raw = gym.make("npml/WAMBallCircle-v0", period=0.62)
    env = ball_history_observation(gym.make("npml/WAMBallCircle-v0", period=0.62))
    assert env.observation_space.shape == (53,)
    o_raw, _ = raw.reset(seed=3)
    o, _ = env.reset(seed=3)
    # at reset the previous observation is the reset one: a ball at rest reads no velocity
    np.testing.assert_array_equal(o[:26], o_raw)
    np.testing.assert_array_equal(o[26:52], o_raw)
    assert o[52] == 0
    rng = np.random.default_rng(0)
    for k in range(1, 6):
        a = rng.uniform(-0.2, 0.2, 7)
        prev_raw = o_raw
        o_raw, *_ = raw.step(a)
        o, *_ = env.step(a)
        np.testing.assert_array_equal(o[:26], prev_raw)
        np.testing.assert_array_equal(o[26:52], o_raw)
        assert o[52] == k


def test_steering_policy_is_the_string_pivot_law_on_the_observation():
    # an independent re-computation at states of a real episode: the flange's Jacobian from
    # MuJoCo (not the kinematic model), the clock from the simulator, the reference from the
    # environment's own circle one step ahead, the pivot from npml.sim.string_pivot
    gains = np.array([3.0, 2.0, 1.5])
    pol = BallSteeringPolicy(*gains)
    _, _, rec, env = _episode(pol, steps=160, record=True)
    ref, centre = env.unwrapped.reference, np.array(WAMBallCircleEnv.CENTRE)
    lim = env.unwrapped.sim.torque_limits
    omega, dt = 2 * np.pi / 0.62, 0.01
    checked = 0
    for o, J, t_sim, v_true in rec[1::7]:
        cur, prev = o[26:52], o[:26]
        q_d, flange, ball = cur[7:14], cur[14:17], cur[17:20]
        t = t_sim + dt
        assert o[52] * dt == pytest.approx(t_sim, abs=1e-9)
        w = 0.5 - 0.5 * np.cos(np.pi * t) if t < 1.0 else 1.0
        dw = 0.5 * np.pi * np.sin(np.pi * t) if t < 1.0 else 0.0
        ddw = 0.5 * np.pi**2 * np.cos(np.pi * t) if t < 1.0 else 0.0
        r, dr = ref.position(t) - centre, ref.velocity(t)
        x_ref = centre + w * r
        v_ref = dw * r + w * dr
        a_ref = ddw * r + 2 * dw * dr - w * omega**2 * r
        v_ball = (ball - prev[17:20]) / dt
        # the difference quotient lags the simulator's velocity by half a step
        assert np.linalg.norm(v_ball - v_true) < 0.1 + 0.05 * np.linalg.norm(v_true)
        a = a_ref + gains[0] * (x_ref - ball) + gains[1] * (v_ref - v_ball)
        p = string_pivot(x_ref, v_ball, a)
        p0 = string_pivot(x_ref, v_ref, a_ref) - centre
        v_p = omega * np.array([-p0[1], p0[0], 0.0])
        a_p = -(omega**2) * np.array([p0[0], p0[1], 0.0])
        F = 2000.0 * (p - flange) + 40.0 * (v_p - J @ q_d) + gains[2] * a_p
        tau = J.T @ F - np.minimum(2.0, WAM_ARMATURE / dt) * q_d
        np.testing.assert_allclose(pol.mean(o)[0], tau / lim, rtol=1e-6, atol=1e-9)
        checked += 1
    assert checked > 20


@pytest.mark.parametrize("gains", ["linear", "log"])
def test_steering_policy_gradients_match_finite_differences(gains):
    pol = BallSteeringPolicy(1.5, 2.0, 3.0, gains=gains, std=0.05)
    _, _, rec, _ = _episode(pol, steps=300, record=True)
    S = np.array([r[0] for r in rec[::13]])
    rng = np.random.default_rng(1)
    A = pol.sample(S, rng)
    theta = pol.theta
    cols_mu, cols_lp = [], []
    for i in range(3):
        d = np.zeros(3)
        d[i] = 1e-6
        hi, lo = pol.with_theta(theta + d), pol.with_theta(theta - d)
        assert hi.gains == gains
        cols_mu.append((hi.mean(S) - lo.mean(S)) / 2e-6)
        cols_lp.append((hi.log_prob(S, A) - lo.log_prob(S, A)) / 2e-6)
    jac = pol.mean_jacobian(S)
    assert jac.shape == (len(S), 7, 3)
    scale = np.abs(jac).max()
    np.testing.assert_allclose(jac, np.stack(cols_mu, -1), rtol=1e-5, atol=1e-6 * scale)
    lp = np.stack(cols_lp, -1)
    np.testing.assert_allclose(
        pol.log_prob_gradient(S, A), lp, rtol=1e-4, atol=1e-4 * abs(lp).max()
    )
    lin = BallSteeringPolicy(1.5, 2.0, 3.0)
    if gains == "linear":
        # linear in the effective mass: the mean at two masses differs by the mass column
        m2 = pol.with_theta(theta + np.array([0.0, 0.0, 1.0]))
        np.testing.assert_allclose(m2.mean(S) - pol.mean(S), jac[..., 2], rtol=1e-9, atol=1e-12)
    else:
        # the same gains, the same law; theta holds their logarithms, d/d log g = g d/d g
        np.testing.assert_allclose(theta, np.log([1.5, 2.0, 3.0]))
        np.testing.assert_allclose(pol.mean(S), lin.mean(S), rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(jac, lin.mean_jacobian(S) * [1.5, 2.0, 3.0], rtol=1e-12)
        # any finite theta: positive, finite gains and a finite score
        for t in (-1e6, -800.0, 0.0, 700.0, 1e6):
            p = pol.with_theta([t, t, -t])
            assert min(p.ball_kp, p.ball_kd, p.mass) > 0
            assert np.isfinite([p.ball_kp, p.ball_kd, p.mass]).all()
            assert np.all(np.isfinite(p.mean_jacobian(S[:2])))


def test_steering_policy_follows_the_fast_and_the_slow_circle():
    # seed 0, the hand-found gains: -23 on the fast circle (3.9 mm over the second half;
    # the simulator-reading oracle -19), -12 on the slow one (the oracle -12.1)
    fast, d_fast, _, _ = _episode(BallSteeringPolicy(0.0, 2.0, 2.0))
    assert fast > TASKS["wam-ball-fast-steer"].solved_at and d_fast[1200:].mean() < 0.008
    slow, d_slow, _, _ = _episode(BallSteeringPolicy(0.0, 2.0, 2.0), period=24.0)
    assert slow > -20 and d_slow[1200:].mean() < 0.002
    # without ball damping and feed-forward mass the ball swings: -158 on seed 0
    start, _, _, _ = _episode(BallSteeringPolicy())
    assert start < fast - 60


def test_steering_task_wraps_the_fast_circle_and_learns_the_three_gains():
    setup = TASKS["wam-ball-fast-steer"]
    assert setup.steering and not TASKS["wam-ball-fast"].steering
    # solved at twice the simulator-reading oracle's return (-19.5 over its 10 episodes)
    assert setup.solved_at == -39.0
    lr = make_learner("wam-ball-fast-steer", "mc", seed=0)
    pol = lr.policy
    assert isinstance(pol, BallSteeringPolicy) and pol.gains == "log"
    # from small gains: their logarithms, so that they stay positive
    np.testing.assert_allclose(pol.theta, np.log([0.3, 0.3, 0.3]))
    assert pol.ball_kp == pytest.approx(0.3) and pol.std_[0] == 0.01
    assert lr.env.observation_space.shape == (53,)
    assert lr.env.unwrapped.reference.period == 0.62
    lr.episodes_per_iter = 1
    lr.learn(2400)  # one iteration of one 2400-step episode
    assert lr.history_["steps"] == [2400]
    assert lr.policy_.theta.shape == (3,) and np.all(np.isfinite(lr.policy_.theta))
    assert np.all(lr.policy_.theta != pol.theta) and lr.policy_.mass > 0
    ref = wam_ball_tracking_reference(1)
    assert ref["tracking"] > setup.solved_at


def test_steering_policy_and_wrapper_refuse_bad_input():
    for name in ("ball_kp", "ball_kd", "mass"):
        with pytest.raises(ValueError, match=rf"^{name} must"):
            BallSteeringPolicy(**{name: np.nan})
        with pytest.raises(ValueError, match=rf"^{name} must"):
            BallSteeringPolicy(**{name: [1.0, 2.0]})
    for name in ("ball_kp", "ball_kd", "mass"):
        with pytest.raises(ValueError, match=rf"^{name} must be > 0 with gains='log'"):
            BallSteeringPolicy(**{name: 0.0}, gains="log")
    with pytest.raises(ValueError, match=r"^gains="):
        BallSteeringPolicy(gains="exp")
    for name in ("kp", "kv", "kd", "ramp", "dt"):
        with pytest.raises(ValueError, match=rf"^{name} must"):
            BallSteeringPolicy(**{name: -1.0})
        with pytest.raises(ValueError, match=rf"^{name} must"):
            BallSteeringPolicy(**{name: np.inf})
    with pytest.raises(ValueError, match=r"^dt must"):
        BallSteeringPolicy(dt=0.0)
    with pytest.raises(ValueError, match=r"^std must"):
        BallSteeringPolicy(std=0.0)
    pol = BallSteeringPolicy()
    with pytest.raises(ValueError, match="ball_history_observation"):
        pol.mean(np.zeros((2, 26)))  # an unwrapped observation
    with pytest.raises(ValueError, match=r"^S contains NaN"):
        pol.mean(np.full((1, 53), np.nan))
    with pytest.raises(ValueError, match=r"^theta must"):
        pol.theta = np.zeros(4)
    with pytest.raises(ValueError, match=r"^env must"):
        ball_history_observation(gym.make("Pendulum-v1"))
    with pytest.raises(ValueError, match=r"^env must"):
        ball_history_observation("npml/WAMBallCircle-v0")
    assert repr(pol).startswith("BallSteeringPolicy(ball_kp=0, ball_kd=0, mass=0, std=")
    assert "gains" not in repr(pol) and "gains='log'" in repr(BallSteeringPolicy(gains="log"))
    # the oracle of the in-class return refuses bad input as well
    for name in ("n_episodes", "period"):
        with pytest.raises(ValueError, match=rf"^{name} must"):
            wam_ball_steering_reference(**{name: 0})
    with pytest.raises(ValueError, match=r"^ball_kd must"):
        wam_ball_steering_reference(1, ball_kd=np.inf)
