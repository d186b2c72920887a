"""Bad input to npml.rl's public functions and classes: a ValueError naming the argument."""

import numpy as np
import pytest
from sklearn.gaussian_process.kernels import RBF

from npml.rl import (
    GibbsExplorationPolicy,
    GPPolicyGradient,
    KernelLSTD,
    KernelRLSTD,
    LinearGaussianPolicy,
    LinearQuadraticTask,
    OnlineShortestPathGraph,
    PolicyGradientLearner,
    RBFFeatures,
    batch_lstd,
    proximity_graph,
    returns_to_go,
)

GAIN = np.array([[-0.5, -0.5]])
S = np.zeros((6, 2))


@pytest.mark.parametrize(
    "call, match",
    [
        (lambda: returns_to_go([1.0, np.nan], 2, 0.9), "R contains NaN"),
        (lambda: returns_to_go(np.ones(100), 120, 0.9), "episode_length=120"),
        (lambda: returns_to_go(np.ones(4), 2, 1.5), "discount"),
        (lambda: returns_to_go(np.ones(4), 0, 0.9), "episode_length"),
        (lambda: LinearGaussianPolicy(GAIN, std=np.nan), "std"),
        (lambda: LinearGaussianPolicy(GAIN, std=-1.0), "std"),
        (lambda: LinearGaussianPolicy([[np.inf, 0.0]]), "gain"),
        (lambda: GibbsExplorationPolicy(lambda s, a: a[:, 0], GAIN, sigma_e=np.nan), "sigma_e"),
        (lambda: GibbsExplorationPolicy(lambda s, a: a[:, 0], GAIN, beta=-1), "beta"),
        (lambda: GibbsExplorationPolicy("q", GAIN), "q_model"),
        (lambda: LinearQuadraticTask(noise_std=np.nan), "noise_std"),
        (lambda: LinearQuadraticTask(discount=1.0), "discount"),
        (lambda: LinearQuadraticTask(A=np.eye(3)), "A must have shape"),
        (lambda: LinearQuadraticTask().value(np.zeros((3, 3)), GAIN), "S must have shape"),
        (lambda: LinearQuadraticTask().rollouts(GAIN, n_episodes=0, horizon=5), "n_episodes"),
        (lambda: batch_lstd(RBF(), S, S, np.ones(5), S, discount=0.9), "R must have shape"),
        (lambda: batch_lstd("rbf", S, S, np.ones(6), S, discount=0.9), "kernel"),
        (lambda: KernelLSTD(discount=np.nan).fit(S, np.ones(6), S), "discount"),
        (lambda: KernelRLSTD(graph="ring").fit(S, np.ones(6), S), "graph"),
        (lambda: KernelRLSTD().fit(S, np.ones(6)), "S_next"),
        (lambda: KernelRLSTD().fit(S, np.ones(6), S, terminal=[0.5] * 6), "terminal"),
        (lambda: proximity_graph(S, "knm"), "kind='knm' is not a valid option"),
        (lambda: RBFFeatures.grid([0, 0], [1, 0], 3), "high must exceed low"),
        (lambda: OnlineShortestPathGraph(epsilon=-1).partial_fit(S), "epsilon"),
        (
            lambda: GPPolicyGradient(baseline="median").gradient(
                LinearGaussianPolicy(GAIN), S, np.zeros((6, 1)), np.zeros(6), 3
            ),
            "baseline",
        ),
        (
            lambda: GPPolicyGradient("gp").gradient(
                LinearGaussianPolicy(GAIN), S, np.zeros((5, 1)), np.zeros(6), 3
            ),
            "actions \\(5\\)",
        ),
        (
            lambda: PolicyGradientLearner(
                "npml/Maze-v0", LinearGaussianPolicy(np.zeros((2, 2))), exploration="wide"
            ).learn(10),
            "exploration",
        ),
    ],
)
def test_bad_input_names_the_argument(call, match):
    with pytest.raises(ValueError, match=match):
        call()


def test_a_failed_fit_leaves_the_model_as_it_was(rng):
    S1 = rng.normal(size=(50, 2))
    model = KernelRLSTD(RBF(0.5), discount=0.9).fit(S1, np.ones(50), S1)
    before = model.predict(S1[:5])
    with pytest.raises(ValueError):
        model.fit(S1, np.r_[np.ones(49), np.nan], S1)
    np.testing.assert_array_equal(model.predict(S1[:5]), before)
