"""npml.rl.tasks: the benchmark set-ups, the WAM reaching features and its oracle."""

import gymnasium as gym
import numpy as np
import pytest

import npml.envs  # noqa: F401
from npml.rl.tasks import (
    BALL_ORACLES,
    TASKS,
    ReachFeatures,
    TrackingPolicy,
    make_learner,
    wam_ball_reference,
    wam_ball_tracking_reference,
    wam_reach_reference,
    wam_track_reference,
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


def _track_observations(n_seeds=3):
    env = gym.make("npml/WAMTrack-v0")
    rng = np.random.default_rng(1)
    obs = []
    for seed in range(n_seeds):
        o, _ = env.reset(seed=seed)
        for _ in range(25):  # off the home posture, moving
            o, *_ = env.step(rng.uniform(-0.3, 0.3, 7))
        obs.append(o)
    return np.array(obs), env.unwrapped.sim.torque_limits


def test_tracking_policy_is_the_jacobian_transpose_law_with_feed_forward():
    S, lim = _track_observations()
    rng = np.random.default_rng(2)
    k, f = rng.normal(size=3), rng.normal(size=3)
    pol = TrackingPolicy(k, f, std=0.02, scale=1000.0, velocity_scale=100.0, damping=5.0)
    mu = pol.mean(S)
    assert mu.shape == (3, 7)
    km = KinematicModel(wam_spec().compile())
    for s, m in zip(S, mu, strict=True):
        q, qd, e, v = s[:7], s[7:14], s[17:20] - s[14:17], s[20:23]
        # oracle: the Jacobian by central differences of forward kinematics
        J = np.empty((3, 7))
        for j in range(7):
            d = np.zeros(7)
            d[j] = 1e-6
            J[:, j] = (km.forward_kinematics(q + d) - km.forward_kinematics(q - d)) / 2e-6
        tau = J.T @ (1000.0 * k * e + 100.0 * f * v) - 5.0 * qd
        np.testing.assert_allclose(m, tau / lim, rtol=1e-5, atol=1e-8)
    # the mean Jacobian and the score against finite differences in theta
    theta = pol.theta
    A = pol.sample(S, rng)
    cols_mu, cols_lp = [], []
    for k in range(theta.size):
        d = np.zeros_like(theta)
        d[k] = 1e-6
        hi, lo = pol.with_theta(theta + d), pol.with_theta(theta - d)
        cols_mu.append((hi.mean(S) - lo.mean(S)) / 2e-6)
        cols_lp.append((hi.log_prob(S, A) - lo.log_prob(S, A)) / 2e-6)
    np.testing.assert_allclose(pol.mean_jacobian(S), np.stack(cols_mu, -1), rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(
        pol.log_prob_gradient(S, A), np.stack(cols_lp, -1), rtol=1e-4, atol=1e-3
    )


def test_tracking_policy_refuses_bad_input():
    with pytest.raises(ValueError, match=r"^k must"):
        TrackingPolicy(np.zeros((3, 3)))
    with pytest.raises(ValueError, match=r"^f contains"):
        TrackingPolicy(f=np.full(3, np.nan))
    with pytest.raises(ValueError, match="scale"):
        TrackingPolicy(scale=0.0)
    with pytest.raises(ValueError, match="velocity_scale"):
        TrackingPolicy(velocity_scale=-1.0)
    with pytest.raises(ValueError, match="damping"):
        TrackingPolicy(damping=-1.0)
    with pytest.raises(ValueError, match=r"^std must"):
        TrackingPolicy(std=0.0)
    pol = TrackingPolicy()
    with pytest.raises(ValueError, match="23-dimensional"):
        pol.mean(np.zeros((2, 20)))
    with pytest.raises(ValueError, match="S"):
        pol.mean(np.full((1, 23), np.inf))
    with pytest.raises(ValueError, match="theta"):
        pol.theta = np.zeros(5)
    bad = ({"n_episodes": 0}, {"kp": -1.0}, {"kd": np.nan}, {"in_class_k": "x"})
    for kw in bad:
        (name,) = kw
        with pytest.raises(ValueError, match=rf"^{name} must"):
            wam_track_reference(**kw)


def test_wam_track_oracle_pd_beats_holding_still():
    ref = wam_track_reference(3)
    assert ref["pd"] > 1.5 * TASKS["wam-track"].solved_at  # the threshold is reachable
    assert ref["in_class"] > TASKS["wam-track"].solved_at  # ... by the learner's class
    assert ref["pd"] > ref["zero"] + 20
    assert ref["pd_mean_distance"] < 0.005


def test_wam_track_learner_improves_over_a_short_budget():
    lr = make_learner("wam-track", "mc", seed=0)
    lr.learn(40_000)  # 10 iterations of 5 episodes of 800 steps
    r = np.asarray(lr.history_["mean_return"])
    assert lr.history_["steps"][-1] == 40_000
    # the stiffness learned is attractive, and the return improves
    assert np.all(lr.policy_.k > 0)
    assert r[-3:].mean() > r[:3].mean() + 15


def _ball_observations(n_seeds=3):
    env = gym.make("npml/WAMBallCircle-v0")
    rng = np.random.default_rng(3)
    obs = []
    for seed in range(n_seeds):
        o, _ = env.reset(seed=seed)
        for _ in range(40):  # off the home posture, the ball swinging
            o, *_ = env.step(rng.uniform(-0.3, 0.3, 7))
        obs.append(o)
    return np.array(obs), env.unwrapped.sim.torque_limits


def test_ball_tracking_policy_acts_on_the_ball_error_through_the_flange_jacobian():
    S, lim = _ball_observations()
    assert S.shape == (3, 26)
    rng = np.random.default_rng(4)
    k, f = rng.normal(size=3), rng.normal(size=3)
    pol = TrackingPolicy(k, f, scale=10.0, velocity_scale=10.0, damping=1.0, layout="ball")
    assert pol.n_states == 26 and TrackingPolicy().n_states == 23
    mu = pol.mean(S)
    assert mu.shape == (3, 7)
    km = KinematicModel(wam_spec().compile())
    for s, m in zip(S, mu, strict=True):
        q, qd, e, v = s[:7], s[7:14], s[20:23] - s[17:20], s[23:26]
        assert np.linalg.norm(s[17:20] - s[14:17]) > 0.05  # the ball is not the flange
        # oracle: the flange's Jacobian by central differences of forward kinematics
        J = np.empty((3, 7))
        for j in range(7):
            d = np.zeros(7)
            d[j] = 1e-6
            J[:, j] = (km.forward_kinematics(q + d) - km.forward_kinematics(q - d)) / 2e-6
        tau = J.T @ (10.0 * k * e + 10.0 * f * v) - 1.0 * qd
        np.testing.assert_allclose(m, tau / lim, rtol=1e-5, atol=1e-8)
    theta = pol.theta
    cols = []
    for i in range(theta.size):
        d = np.zeros_like(theta)
        d[i] = 1e-6
        cols.append((pol.with_theta(theta + d).mean(S) - pol.with_theta(theta - d).mean(S)) / 2e-6)
    np.testing.assert_allclose(pol.mean_jacobian(S), np.stack(cols, -1), rtol=1e-5, atol=1e-6)
    assert pol.with_theta(theta).layout == "ball"


def test_ball_tracking_policy_and_oracle_refuse_bad_input():
    with pytest.raises(ValueError, match=r"^layout="):
        TrackingPolicy(layout="bal")
    with pytest.raises(ValueError, match=r"^layout="):
        TrackingPolicy(layout=None)
    pol = TrackingPolicy(layout="ball")
    with pytest.raises(ValueError, match="26-dimensional WAMBallCircle"):
        pol.mean(np.zeros((2, 23)))  # a WAMTrack observation
    with pytest.raises(ValueError, match="23-dimensional WAMTrack"):
        TrackingPolicy().mean(np.zeros((2, 26)))
    bad = ({"n_episodes": 0}, {"kp": -1.0}, {"kv": -1.0}, {"kd": np.nan}, {"in_class_k": "x"})
    for kw in bad:
        (name,) = kw
        with pytest.raises(ValueError, match=rf"^{name} must"):
            wam_ball_reference(**kw)


def test_wam_ball_oracle_pd_beats_holding_still():
    ref = wam_ball_reference(1)  # deterministic: one seeded episode of each (about 5 s)
    assert ref["pd"] > TASKS["wam-ball"].solved_at  # the threshold is reachable
    assert ref["in_class"] > TASKS["wam-ball"].solved_at  # ... by the learner's class
    assert ref["pd"] > ref["zero"] + 500
    assert ref["pd_mean_distance"] < 0.1


def test_wam_ball_learner_improves_over_a_short_budget():
    lr = make_learner("wam-ball", "mc", seed=0)
    assert lr.policy.layout == "ball" and lr.policy.n_states == 26
    lr.learn(24_000)  # 2 iterations of 5 episodes of 2400 steps
    r = np.asarray(lr.history_["mean_return"])
    assert lr.history_["steps"] == [12_000, 24_000]
    # from the sagging arm (k = 0: about -1700) towards the oracle's -118
    assert r[-1] > r[0] + 500


def test_log_gains_keep_the_stiffness_positive_with_the_chain_rule_score():
    S, _ = _ball_observations()
    rng = np.random.default_rng(5)
    k, f = np.exp(rng.normal(size=3)), rng.normal(size=3)
    kw = {"scale": 10.0, "velocity_scale": 10.0, "damping": 1.0, "layout": "ball"}
    lin = TrackingPolicy(k, f, **kw)
    pol = TrackingPolicy(k, f, gains="log", **kw)
    # the same gains give the same law; theta holds log k
    np.testing.assert_allclose(pol.k, k, rtol=1e-14)
    np.testing.assert_allclose(pol.theta, np.r_[np.log(k), f])
    np.testing.assert_allclose(pol.mean(S), lin.mean(S), rtol=1e-12, atol=1e-15)
    # d mu / d log k = k d mu / d k; the score against finite differences in theta
    np.testing.assert_allclose(
        pol.mean_jacobian(S)[..., :3], lin.mean_jacobian(S)[..., :3] * k, rtol=1e-12, atol=1e-15
    )
    theta = pol.theta
    A = pol.sample(S, rng)
    cols_mu, cols_lp = [], []
    for i in range(theta.size):
        d = np.zeros_like(theta)
        d[i] = 1e-6
        hi, lo = pol.with_theta(theta + d), pol.with_theta(theta - d)
        assert hi.gains == "log"
        cols_mu.append((hi.mean(S) - lo.mean(S)) / 2e-6)
        cols_lp.append((hi.log_prob(S, A) - lo.log_prob(S, A)) / 2e-6)
    np.testing.assert_allclose(pol.mean_jacobian(S), np.stack(cols_mu, -1), rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(
        pol.log_prob_gradient(S, A), np.stack(cols_lp, -1), rtol=1e-4, atol=1e-3
    )
    # any finite theta: a positive, finite stiffness (and a finite score)
    for t in (-1e6, -800.0, -50.0, 0.0, 50.0, 700.0, 1e6):
        p = pol.with_theta(np.r_[t, -t, t, f])
        assert np.all(p.k > 0) and np.all(np.isfinite(p.k))
        assert np.all(np.isfinite(p.mean_jacobian(S)))
    # the default start and the refusals
    assert np.all(TrackingPolicy(gains="log").k == 1.0)
    assert np.all(TrackingPolicy().k == 0.0) and TrackingPolicy().gains == "linear"
    with pytest.raises(ValueError, match=r"^k must be > 0"):
        TrackingPolicy(np.array([1.0, 0.0, 1.0]), gains="log")
    with pytest.raises(ValueError, match=r"^gains="):
        TrackingPolicy(gains="exp")
    assert "gains='log'" in repr(pol) and "gains" not in repr(lin)


def test_wam_ball_log_task_starts_from_a_small_positive_stiffness():
    base, log = TASKS["wam-ball"], TASKS["wam-ball-log"]
    for name in ("env_id", "total_steps", "solved_at", "episodes_per_iter", "learning_rate"):
        assert getattr(base, name) == getattr(log, name)
    pol = log.make_policy()
    assert pol.gains == "log" and pol.layout == "ball"
    np.testing.assert_allclose(pol.k, 0.3)
    np.testing.assert_allclose(pol.theta[:3], np.log(0.3))
    assert np.all(pol.f == 0.0)
    # the linear task is unchanged: k = 0, theta = [k, f]
    lin = base.make_policy()
    assert lin.gains == "linear" and np.all(lin.theta == 0.0)
    with pytest.raises(ValueError, match="policy_kwargs"):
        type(base)("npml/WAMReach-v0", 1, 0.0, 1, policy_kwargs=(("gains", "log"),)).make_policy()


def test_wam_ball_fast_task_runs_the_fast_circle():
    setup = TASKS["wam-ball-fast"]
    env = setup.make_env()
    assert env.unwrapped.reference.period == 0.62
    assert TASKS["wam-ball"].make_env().unwrapped.reference.period == 24.0
    lr = make_learner("wam-ball-fast", "mc", seed=0)
    assert lr.env.unwrapped.reference.period == 0.62
    assert make_learner("wam-ball", "mc", seed=0).env == "npml/WAMBallCircle-v0"
    with pytest.raises(ValueError, match=r"^period must"):
        wam_ball_reference(1, period=0.0)


def test_wam_ball_fast_log_task_is_the_fast_circle_with_the_log_task_s_policy():
    fast, log, slow_log = TASKS["wam-ball-fast"], TASKS["wam-ball-fast-log"], TASKS["wam-ball-log"]
    for name in ("env_id", "total_steps", "solved_at", "episodes_per_iter", "learning_rate"):
        assert getattr(fast, name) == getattr(log, name)
    assert log.env_kwargs == fast.env_kwargs
    assert log.policy_kwargs[:2] == slow_log.policy_kwargs
    assert log.make_env().unwrapped.reference.period == 0.62
    pol = make_learner("wam-ball-fast-log", "mc", seed=0).policy
    assert pol.gains == "log" and pol.layout == "ball"
    np.testing.assert_allclose(pol.k, 0.3)
    # the feed-forward's unit scaled to the target's speed; the rest of the ball's set-up kept
    assert pol.velocity_scale == 0.25 and fast.make_policy().velocity_scale == 10.0
    assert pol.scale == 10.0 and pol.damping == 1.0
    assert BALL_ORACLES["wam-ball-fast-log"] == BALL_ORACLES["wam-ball-fast"]
    assert BALL_ORACLES["wam-ball-fast-log"] is not BALL_ORACLES["wam-ball-fast"]


def test_wam_ball_tracking_oracle_follows_the_fast_circle():
    # one seeded episode of each law on the fast circle: the PD law on the ball holds it
    # near the centre, 0.2 m off; steered through the string it runs on the circle, the
    # flange on the small steady circle of the outer branch
    ref = wam_ball_reference(1, **BALL_ORACLES["wam-ball-fast"])
    assert ref["pd_mean_distance"] > 0.15
    # seed 0: 1.9 mm and -19 (aiming at the current phase instead of one step ahead: 19 mm)
    assert ref["tracking_mean_distance"] < 0.006
    assert ref["tracking"] > -40 and ref["tracking"] > ref["pd"] + 400
    assert ref["steady_flange_radius"] == pytest.approx(0.0199, abs=1e-4)
    assert abs(ref["tracking_mean_flange_radius"] - ref["steady_flange_radius"]) < 0.003


def test_wam_ball_tracking_oracle_follows_the_slow_circle():
    # the same law on the slow circle: the ball hangs under the flange (the steady flange
    # circle is the ball's own) and follows the target better than the PD law's -118
    slow = wam_ball_tracking_reference(1, period=24.0)  # seed 0: -12, 0.7 mm
    assert slow["tracking"] > -30 and slow["tracking_mean_distance"] < 0.003
    assert abs(slow["tracking_mean_flange_radius"] - 0.2) < 0.005


def test_wam_ball_tracking_oracle_refuses_bad_input():
    for name in ("n_episodes", "period", "kp", "kv", "kd", "ball_kp", "ball_kd", "ramp"):
        with pytest.raises(ValueError, match=rf"^{name} must"):
            wam_ball_tracking_reference(**{name: -1})
        with pytest.raises(ValueError, match=rf"^{name} must"):
            wam_ball_tracking_reference(**{name: np.nan})
    with pytest.raises(ValueError, match=r"^tracking must"):
        wam_ball_reference(1, tracking="yes")


def test_all_steps_methods_weight_every_step_alike():
    from npml.rl.tasks import GAUSSIAN_ONLY, METHODS

    for name, base in (("mc-all-steps", "mc"), ("gp-baseline-all-steps", "gp-baseline")):
        est = make_learner("wam-ball-fast-log", name, seed=0).estimator
        ref = make_learner("wam-ball-fast-log", base, seed=0).estimator
        assert est.state_discount is False and ref.state_discount is True
        # otherwise the same estimator: its other parameters as the gamma^t method's
        assert {**est.get_params(), "state_discount": True} == ref.get_params()
        assert METHODS[name][1] == METHODS[base][1]
        assert (name in GAUSSIAN_ONLY) == (base in GAUSSIAN_ONLY)
