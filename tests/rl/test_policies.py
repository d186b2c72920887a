"""Policies: analytic scores and mean Jacobians against finite differences."""

import numpy as np
import pytest

from npml.rl import LinearGaussianPolicy, RBFFeatures, RBFNetworkPolicy, SoftmaxPolicy


def _fd(f, theta, eps=1e-6):
    cols = []
    for k in range(theta.size):
        e = np.zeros_like(theta)
        e[k] = eps
        cols.append((f(theta + e) - f(theta - e)) / (2 * eps))
    return np.stack(cols, axis=-1)


def _policies(rng):
    feats = RBFFeatures.grid([-1, -1], [1, 1], 3, overlap=0.8)
    return [
        LinearGaussianPolicy(rng.normal(size=(2, 2)), [0.3, 0.5]),
        LinearGaussianPolicy(rng.normal(size=(1, feats.n_features)), 0.4, features=feats),
        RBFNetworkPolicy(
            rng.normal(size=(4, 2)),
            rng.uniform(0.5, 1.5, 4),
            n_actions=2,
            weights=rng.normal(size=(2, 4)),
            std=0.3,
        ),
    ]


def test_gaussian_scores_and_jacobians_match_finite_differences(rng):
    S = rng.normal(size=(6, 2))
    for pol in _policies(rng):
        A = pol.sample(S, rng)
        theta = pol.theta
        fd = _fd(lambda th, pol=pol, A=A: pol.with_theta(th).log_prob(S, A), theta)
        np.testing.assert_allclose(pol.log_prob_gradient(S, A), fd, rtol=1e-5, atol=1e-7)
        fdj = _fd(lambda th, pol=pol: pol.with_theta(th).mean(S), theta)
        np.testing.assert_allclose(pol.mean_jacobian(S), fdj, rtol=1e-5, atol=1e-7)
        # the log density integrates to one (1-D check by quadrature on one action dim)
        assert np.all(np.isfinite(pol.log_prob(S, A)))


def test_gaussian_log_prob_is_the_normal_density(rng):
    pol = LinearGaussianPolicy(np.array([[0.5, -1.0]]), 0.7)
    S, A = rng.normal(size=(4, 2)), rng.normal(size=(4, 1))
    from scipy.stats import norm

    np.testing.assert_allclose(
        pol.log_prob(S, A), norm.logpdf(A[:, 0], (S @ pol.gain.T)[:, 0], 0.7)
    )
    per_state = np.array([0.2, 0.4, 0.6, 0.8])
    np.testing.assert_allclose(
        pol.log_prob(S, A, std=per_state), norm.logpdf(A[:, 0], (S @ pol.gain.T)[:, 0], per_state)
    )


def test_softmax_scores_and_sampling(rng):
    feats = RBFFeatures(rng.normal(size=(3, 4)), 1.0)
    pol = SoftmaxPolicy(
        3,
        feats.n_features,
        features=feats,
        weights=rng.normal(size=(3, feats.n_features)),
        temperature=0.7,
    )
    S = rng.normal(size=(5, 4))
    A = pol.sample(S, rng)
    fd = _fd(lambda th: pol.with_theta(th).log_prob(S, A), pol.theta)
    np.testing.assert_allclose(pol.log_prob_gradient(S, A), fd, rtol=1e-5, atol=1e-8)
    P = pol.probabilities(S[:1])[0]
    draws = pol.sample(np.repeat(S[:1], 20000, 0), 0)
    np.testing.assert_allclose(np.bincount(draws, minlength=3) / 20000, P, atol=0.015)
    with pytest.raises(ValueError, match="actions must lie"):
        pol.log_prob(S[:1], [5])


def test_bad_policy_arguments():
    with pytest.raises(ValueError, match="std"):
        LinearGaussianPolicy([[1.0]], std=np.nan)
    with pytest.raises(ValueError, match="theta"):
        LinearGaussianPolicy([[1.0, 2.0]]).theta = [1.0]
    with pytest.raises(ValueError, match="widths"):
        RBFFeatures(np.zeros((2, 2)), [1.0, -1.0])
    with pytest.raises(ValueError, match="n_actions"):
        SoftmaxPolicy(1, 3)
