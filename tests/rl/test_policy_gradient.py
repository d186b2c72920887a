"""Policy gradients: score functions, returns and estimates against the exact LQR gradient."""

import numpy as np
import pytest
from sklearn.base import clone

from npml.rl import (
    GibbsExplorationPolicy,
    GPPolicyGradient,
    LinearGaussianPolicy,
    LinearQuadraticTask,
    SoftmaxPolicy,
    Transitions,
    returns_to_go,
)

GAIN = np.array([[-0.5, -0.5]])
H = 20


def _batch(task, n, seed, std=0.3):
    S, A, R, _ = task.rollouts(GAIN, n_episodes=n, horizon=H, action_std=std, random_state=seed)
    return Transitions.from_arrays(S, A, R, episode_length=H)


def test_returns_to_go_and_score_function(rng):
    R = rng.normal(size=12)
    G = returns_to_go(R, 4, 0.9)
    for ep in range(3):
        for t in range(4):
            r = R[4 * ep + t : 4 * ep + 4]
            assert np.isclose(G[4 * ep + t], np.sum(0.9 ** np.arange(r.size) * r))
    policy = LinearGaussianPolicy(GAIN, 0.3)
    S, A = rng.normal(size=(5, 2)), rng.normal(size=(5, 1))

    def logp(K):
        return -0.5 * ((A - S @ K.T) ** 2).sum(1) / 0.3**2

    eps = 1e-6
    fd = np.stack(
        [(logp(GAIN + eps * e[None]) - logp(GAIN - eps * e[None])) / (2 * eps) for e in np.eye(2)],
        axis=1,
    )
    np.testing.assert_allclose(policy.log_prob_gradient(S, A), fd, rtol=1e-6)


def test_expected_return_and_action_values_match_monte_carlo():
    task = LinearQuadraticTask()
    R = task.rollouts(GAIN, n_episodes=3000, horizon=H, action_std=0.3, random_state=0)[2]
    G = returns_to_go(R, H, task.discount)[::H]
    exact = task.expected_return(GAIN, horizon=H, action_std=0.3)
    assert abs(G.mean() - exact) < 4 * G.std() / np.sqrt(G.size)
    # Q_t(s, a): a fixed first action, then the policy, against many roll-outs
    rng = np.random.default_rng(1)
    s0, a0, t0 = np.array([0.7, -0.4]), np.array([0.2]), 5
    rets = []
    for _ in range(4000):
        s, a, ret = s0.copy(), a0.copy(), 0.0
        for k in range(H - t0):
            ret += task.discount**k * -(s @ task.Q @ s + a @ task.R @ a)
            s = task.A @ s + task.B @ a + task.noise_std * rng.standard_normal(2)
            a = GAIN @ s + 0.3 * rng.standard_normal(1)
        rets.append(ret)
    q = task.action_value(s0[None], a0[None], np.array([t0]), GAIN, horizon=H, action_std=0.3)
    assert abs(q[0] - np.mean(rets)) < 4 * np.std(rets) / np.sqrt(len(rets))


@pytest.mark.parametrize("baseline", [None, "mean", "step", "crossfit"])
def test_monte_carlo_gradient_is_unbiased(baseline):
    task = LinearQuadraticTask()
    exact = task.expected_return_gradient(GAIN, horizon=H, action_std=0.3).ravel()
    policy = LinearGaussianPolicy(GAIN, 0.3)
    est = GPPolicyGradient("mc", baseline=baseline, discount=task.discount, capacity=60)
    n_batches = 12 if baseline == "crossfit" else 30
    G = np.array([est.gradient(policy, _batch(task, 60, b)) for b in range(n_batches)])
    se = G.std(0, ddof=1) / np.sqrt(len(G))
    assert np.all(np.abs(G.mean(0) - exact) < 4 * se + 1e-9)


def test_step_baseline_is_the_other_episodes_mean_at_the_same_step(rng):
    # episodes of different lengths: brute force over the samples against the estimator
    task = LinearQuadraticTask()
    policy = LinearGaussianPolicy(GAIN, 0.3)
    S, A, R, _ = task.rollouts(GAIN, n_episodes=4, horizon=H, action_std=0.3, random_state=3)
    lengths = [H, 7, H, 12]
    keep = np.concatenate([np.arange(H) < n for n in lengths])
    episode = np.repeat(np.arange(4), lengths)
    data = Transitions.from_arrays(S[keep], A[keep], R[keep], episode=episode)
    G = data.returns_to_go(task.discount)
    ep, step = data.episode_index(), data.step
    base = np.array(
        [
            np.mean(G[(step == step[i]) & (ep != ep[i])])
            if np.any((step == step[i]) & (ep != ep[i]))
            else 0.0
            for i in range(len(data))
        ]
    )
    # steps 12-19: only episodes 0 and 2 reach them, each the other's baseline
    late = step >= 12
    np.testing.assert_allclose(base[late & (ep == 0)], G[late & (ep == 2)])
    score = policy.log_prob_gradient(data.states, data.actions)
    w = data.step_discounts(task.discount)
    for state_discount in (True, False):
        est = GPPolicyGradient(
            "mc", baseline="step", discount=task.discount, state_discount=state_discount
        )
        weight = w if state_discount else 1.0
        np.testing.assert_allclose(
            est.gradient(policy, data), (weight * (G - base)) @ score / 4, rtol=1e-12
        )
    # a step only one episode reached has no other episode: baseline 0 there
    one = Transitions.from_arrays(S[:H], A[:H], R[:H], episode_length=H)
    g1 = GPPolicyGradient("mc", baseline="step", discount=task.discount).gradient(policy, one)
    g0 = GPPolicyGradient("mc", baseline=None, discount=task.discount).gradient(policy, one)
    np.testing.assert_allclose(g1, g0)


def test_oracle_q_gives_the_gradient_and_the_all_action_gradient_has_low_variance():
    task = LinearQuadraticTask()
    exact = task.expected_return_gradient(GAIN, horizon=H, action_std=0.3).ravel()
    policy = LinearGaussianPolicy(GAIN, 0.3)

    def q(S, A, steps):
        return task.action_value(S, A, steps, GAIN, horizon=H, action_std=0.3)

    oracle = GPPolicyGradient("oracle", q_function=q, discount=task.discount)
    mc = GPPolicyGradient("mc", discount=task.discount)
    aa = GPPolicyGradient("all-action", discount=task.discount, capacity=80)
    go, gm, ga = [], [], []
    for b in range(8):
        d = _batch(task, 20, 100 + b)
        go.append(oracle.gradient(policy, d))
        gm.append(mc.gradient(policy, d))
        ga.append(aa.gradient(policy, d))
    go, gm, ga = map(np.array, (go, gm, ga))
    assert np.all(np.abs(go.mean(0) - exact) < 4 * go.std(0, ddof=1) / np.sqrt(8) + 1e-9)
    # no score-function noise: the all-action estimate is far less spread than eq. (3)
    assert np.var(ga, 0).sum() < 0.05 * np.var(gm, 0).sum()
    # and it points the right way
    assert np.mean(ga @ exact) > 0


def test_all_action_integral_matches_sampling():
    """E_a Q_GP(s, a) and its derivative in closed form against Monte-Carlo over a."""
    task = LinearQuadraticTask()
    policy = LinearGaussianPolicy(GAIN, 0.3)
    est = GPPolicyGradient("gp", discount=task.discount, capacity=60)
    est.gradient(policy, _batch(task, 10, 3))
    q = est.q_function_(policy)
    s = np.array([[0.3, -0.2]])
    Zs = (s - est._s_scale[0]) / est._s_scale[1]
    closed = est._integrated(est.q_model_, est._q_scale, Zs, 1, grad=False)[0]
    rng = np.random.default_rng(0)
    a = policy.mean(s) + 0.3 * rng.standard_normal((20000, 1))
    assert abs(closed - q(np.repeat(s, len(a), 0), a).mean()) < 1e-2 * abs(closed) + 1e-2
    dq = est._integrated(est.q_model_, est._q_scale, Zs, 1, grad=True)[0, 0]
    h = 1e-4  # shift the policy mean by h std: d/dm E[Q]
    up = q(np.repeat(s, len(a), 0), a + h * 0.3).mean()
    dn = q(np.repeat(s, len(a), 0), a - h * 0.3).mean()
    assert abs(dq - (up - dn) / (2 * h)) < 1e-3 * max(abs(dq), 1.0)


def test_gp_baseline_reduces_the_variance_and_exploration_follows_the_gp():
    task = LinearQuadraticTask()
    policy = LinearGaussianPolicy(GAIN, 0.3)
    plain, based = [], []
    for b in range(5):
        d = _batch(task, 10, b)
        plain.append(GPPolicyGradient("mc", discount=task.discount).gradient(policy, d))
        est = GPPolicyGradient("mc", baseline="gp", discount=task.discount, capacity=80)
        based.append(est.gradient(policy, d))
    assert np.var(based, 0).sum() < 0.2 * np.var(plain, 0).sum()
    S = d.states
    near = est.exploration_std(S[:5])
    far = est.exploration_std(S[:5] + 10.0)
    assert np.all(far > near)


def test_bayesian_quadrature_formula():
    """Model 1 of Ghavamzadeh & Engel written out on a tiny batch."""
    task = LinearQuadraticTask()
    policy = LinearGaussianPolicy(GAIN, 0.3)
    d = _batch(task, 6, 9)
    g = GPPolicyGradient("bq", discount=task.discount, bq_noise=0.1).gradient(policy, d)
    score = policy.log_prob_gradient(d.states, d.actions)
    U = np.array([score[d.episode_index() == i].sum(0) for i in range(6)])
    Rp = d.episode_returns(task.discount)
    G = U.T @ U / 6
    G += 1e-6 * np.trace(G) / 2 * np.eye(2)
    F = U @ np.linalg.solve(G, U.T)
    K = (1 + F) ** 2
    c = np.linalg.solve(K + 0.1 * np.mean(np.diag(K)) * np.eye(6), 1 + np.diag(F))
    np.testing.assert_allclose(g, (Rp[:, None] * U).T @ c, rtol=1e-8)


@pytest.mark.parametrize("discrete", [False, True])
def test_bayesian_quadrature_model_2_is_shrunk_path_reinforce(discrete):
    """Model 2's mean, written out, and its identity with the path REINFORCE gradient."""
    task = LinearQuadraticTask()
    M = 12
    if discrete:
        rng = np.random.default_rng(4)
        policy = SoftmaxPolicy(3, 2, weights=rng.normal(size=(3, 2)))
        S = rng.normal(size=(M * 5, 2))
        A = policy.sample(S, random_state=5)
        R = -np.sum(S**2, 1) - (A - 1.0) ** 2
        d = Transitions.from_arrays(S, A, R, episode_length=5)
    else:
        policy = LinearGaussianPolicy(GAIN, 0.3)
        d = _batch(task, M, 3)
    est = GPPolicyGradient("bq2", discount=task.discount, bq_noise=0.2)
    g = est.gradient(policy, d)
    score = policy.log_prob_gradient(d.states, d.actions)
    U = np.array([score[d.episode_index() == i].sum(0) for i in range(M)])
    y = d.episode_returns(task.discount)
    G = U.T @ U / M
    G += 1e-6 * np.trace(G) / G.shape[0] * np.eye(G.shape[0])
    K = U @ np.linalg.solve(G, U.T)
    s2 = 0.2 * np.mean(np.diag(K))
    np.testing.assert_allclose(g, U.T @ np.linalg.solve(K + s2 * np.eye(M), y), rtol=1e-8)
    # K = M * projection: the mean is REINFORCE's (1/M) sum_i y_i u_i times M / (M + s2)
    np.testing.assert_allclose(g, U.T @ y / (M + s2), rtol=1e-4)


def test_action_length_scale_bounds_reach_the_gp_and_are_validated():
    task = LinearQuadraticTask()
    policy = LinearGaussianPolicy(GAIN, 0.3)
    d = _batch(task, 8, 2)
    est = GPPolicyGradient("gp", action_length_scale_bounds=(0.3, 1.0), capacity=60)
    est.gradient(policy, d)
    ls = np.asarray(est.q_model_.kernel_.k2.length_scale)
    assert 0.3 <= ls[-1] <= 1.0  # the action's length scale stays inside its bounds
    fresh = GPPolicyGradient("gp", action_length_scale_bounds=(0.3, 1.0))
    assert fresh.default_regressor(2, 1).kernel.k2.length_scale[-1] == pytest.approx(0.7)
    assert GPPolicyGradient().default_regressor(2, 1).kernel.k2.length_scale[-1] == 2.0
    for bad in [(1.0,), (1.0, 0.5), (0.0, 1.0), (0.3, np.nan), "wide"]:
        with pytest.raises(ValueError, match="action_length_scale_bounds"):
            GPPolicyGradient("gp", action_length_scale_bounds=bad).gradient(policy, d)


def test_conventions_clone_repr_and_bad_input():
    est = GPPolicyGradient("mc", baseline="crossfit", n_folds=3)
    assert clone(est).get_params() == est.get_params()
    assert repr(est) == "GPPolicyGradient(baseline='crossfit', estimator='mc', n_folds=3)"
    policy = LinearGaussianPolicy(GAIN, 0.3)
    S, A, R = np.zeros((10, 2)), np.zeros((10, 1)), np.zeros(10)
    with pytest.raises(ValueError, match="whole episodes"):
        GPPolicyGradient("mc").gradient(policy, S, A, R, 3)
    with pytest.raises(ValueError, match="estimator"):
        GPPolicyGradient("td").gradient(policy, S, A, R, 5)
    R_nan = R.copy()
    R_nan[3] = np.nan
    with pytest.raises(ValueError, match="R contains NaN"):
        GPPolicyGradient("mc").gradient(policy, S, A, R_nan, 5)
    with pytest.raises(ValueError, match="std"):
        LinearGaussianPolicy(GAIN, 0.0)
    with pytest.raises(ValueError, match="std"):
        LinearGaussianPolicy(GAIN, np.nan)
    with pytest.raises(ValueError, match="no Q model"):
        GPPolicyGradient().exploration_std(S)
    with pytest.raises(ValueError, match="q_function"):
        GPPolicyGradient("oracle").gradient(policy, S, A, R, 5)
    with pytest.raises(ValueError, match="shape"):
        policy.log_prob_gradient(np.zeros((4, 3)), np.zeros((4, 1)))


def test_gibbs_exploration_follows_eq_2():
    def q(S, A):  # a value that prefers larger actions, negative like a cost
        return -5.0 + 2.0 * A[:, 0]

    S = np.array([[0.5, -0.2], [0.0, 1.0]])
    pol = GibbsExplorationPolicy(q, GAIN, beta=3.0, sigma_e=0.3, n_candidates=9, width=2.0)
    A, P = pol.candidates(S)
    c = S[0] @ GAIN[0]
    a = c + np.linspace(-2, 2, 9) * 0.3
    Qs = q(None, a[:, None])
    E = (Qs - Qs.min()) * np.exp(-0.5 * ((a - c) / 0.3) ** 2)
    ref = np.exp(3.0 * E) / np.exp(3.0 * E).sum()
    np.testing.assert_allclose(A[0], a)
    np.testing.assert_allclose(P[0], ref, rtol=1e-12)
    assert (P[0] * (A[0] - c)).sum() > 0
    flat = GibbsExplorationPolicy(q, GAIN, beta=0.0, n_candidates=9).candidates(S)[1]
    np.testing.assert_allclose(flat, 1 / 9)
    draws = GibbsExplorationPolicy(
        q, GAIN, beta=3.0, sigma_e=0.3, n_candidates=9, width=2.0
    ).sample(np.repeat(S[:1], 20000, 0), random_state=0)
    freq = np.array([(np.isclose(draws[:, 0], x)).mean() for x in A[0]])
    np.testing.assert_allclose(freq, P[0], atol=0.015)
    # a policy as the controller gives the same distribution as its gain
    P2 = GibbsExplorationPolicy(
        q, LinearGaussianPolicy(GAIN, 0.3), beta=3.0, sigma_e=0.3, n_candidates=9, width=2.0
    ).candidates(S)[1]
    np.testing.assert_allclose(P2, P)
    with pytest.raises(ValueError, match="one action dimension"):
        GibbsExplorationPolicy(q, np.zeros((2, 2)))
    with pytest.raises(ValueError, match="sigma_e"):
        GibbsExplorationPolicy(q, GAIN, sigma_e=np.nan)
    with pytest.raises(ValueError, match="non-finite"):
        GibbsExplorationPolicy(lambda S, A: np.full(len(A), np.nan), GAIN).candidates(S)


def test_exact_gradient_and_optimal_gain(rng):
    task = LinearQuadraticTask()
    K = task.optimal_gain()
    best = np.trace(task.value_matrix(K)[0])
    for _ in range(10):  # every nearby gain has a larger cost-to-go
        other = K + 0.05 * rng.standard_normal(K.shape)
        assert np.trace(task.value_matrix(other)[0]) > best
    with pytest.raises(ValueError, match="K must have shape"):
        task.expected_return(np.zeros(3), horizon=5)


def test_reused_q_model_keeps_learning_across_batches():
    task = LinearQuadraticTask()
    policy = LinearGaussianPolicy(GAIN, 0.3)
    est = GPPolicyGradient("gp", baseline="gp", discount=task.discount, reuse=True, capacity=60)
    for b in range(3):
        est.gradient(policy, _batch(task, 5, b))
    assert est.q_model_.n_samples_seen_ == 3 * 5 * H
    from sklearn.gaussian_process import GaussianProcessRegressor

    batch_only = GPPolicyGradient("gp", regressor=GaussianProcessRegressor(), reuse=True)
    with pytest.raises(ValueError, match="partial_fit"):
        batch_only.gradient(policy, _batch(task, 2, 0))
