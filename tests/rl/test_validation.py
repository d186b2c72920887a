"""Bad input to npml.rl's public functions and classes: a ValueError naming the argument."""

import tracemalloc

import numpy as np
import pytest
from sklearn.gaussian_process.kernels import RBF

from npml.envs import MazeEnv
from npml.rl import (
    GibbsExplorationPolicy,
    GPPolicyGradient,
    KernelBasedQIteration,
    KernelLSTD,
    KernelRLSTD,
    LeastSquaresPolicyIteration,
    LinearGaussianPolicy,
    LinearQuadraticTask,
    OnlineShortestPathGraph,
    PolicyGradientLearner,
    RBFFeatures,
    SoftmaxPolicy,
    Transitions,
    batch_lstd,
    collect_rollouts,
    proximity_graph,
    returns_to_go,
)

GAIN = np.array([[-0.5, -0.5]])
S = np.zeros((6, 2))
_r = np.random.default_rng(0)
S6, A6, R6 = _r.normal(size=(6, 2)), _r.normal(size=(6, 1)), _r.normal(size=6)
NAN_LAST = np.r_[R6[:5], np.nan]
TR = Transitions.from_arrays(S6, _r.normal(size=(6, 2)), R6, S6)


def _lq_env():
    import gymnasium as gym

    return gym.make("npml/LinearQuadratic-v0")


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
        (lambda: batch_lstd(RBF(), S, S, np.ones(5), S, discount=0.9), "R has 5"),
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
            "A \\(5\\)",
        ),
        (
            lambda: PolicyGradientLearner(
                "npml/Maze-v0", LinearGaussianPolicy(np.zeros((2, 2))), exploration="wide"
            ).learn(10),
            "exploration",
        ),
        # issue 10 §5: NaN/inf in, NaN out, silently -- now refused, the argument named
        (
            lambda: GPPolicyGradient("mc").gradient(
                LinearGaussianPolicy(GAIN), S6, A6, NAN_LAST, 3
            ),
            "R contains NaN",
        ),
        (
            lambda: GPPolicyGradient("mc").gradient(
                LinearGaussianPolicy(GAIN), S6, A6, np.r_[R6[:5], np.inf], 3
            ),
            "R contains NaN or infinity",
        ),
        (
            lambda: GPPolicyGradient("mc").gradient(
                LinearGaussianPolicy(GAIN), np.r_[S6[:5], [[np.nan, 0]]], A6, R6, 3
            ),
            "data contains NaN",
        ),
        (
            lambda: GibbsExplorationPolicy(lambda s, a: np.full(len(a), np.nan), GAIN).sample(
                S6, random_state=0
            ),
            "q_model must return one finite value",
        ),
        (
            lambda: GibbsExplorationPolicy(lambda s, a: a[:3, 0], GAIN).sample(S6, random_state=0),
            "q_model must return one finite value",
        ),
        (lambda: returns_to_go([1.0, np.inf], 2, 0.9), "R contains NaN or infinity"),
        (lambda: LinearGaussianPolicy(GAIN).with_theta([np.nan, 0.0]), "theta contains NaN"),
        (
            lambda: KernelLSTD().fit(S6, R6, S6, terminal=["no", "yes"] * 3),
            "terminal must hold booleans",
        ),
        (
            lambda: KernelRLSTD().fit(S6, R6, S6, terminal=["no", "yes"] * 3),
            "terminal must hold booleans",
        ),
        (
            lambda: Transitions.from_arrays(S6, A6, R6, S6, terminated=["no", "yes"] * 3),
            "terminated must hold booleans",
        ),
        # wrong shapes: the argument and the shape it needs, not numpy's reshape message
        (
            lambda: GPPolicyGradient("mc").gradient(
                LinearGaussianPolicy(GAIN), np.zeros((6, 3)), A6, R6, 3
            ),
            "S must have 2 columns",
        ),
        (
            lambda: GPPolicyGradient("mc").gradient(
                LinearGaussianPolicy(GAIN), S6, A6, np.ones(5), 3
            ),
            "whole episodes",
        ),
        (
            lambda: GPPolicyGradient("mc").gradient("policy", S6, A6, R6, 3),
            "policy must be an npml.rl policy",
        ),
        (
            lambda: LinearGaussianPolicy(GAIN).log_prob(S6, np.zeros((5, 1))),
            "A must have shape \\(6, 1\\)",
        ),
        (lambda: LinearGaussianPolicy(GAIN).with_theta(np.zeros(5)), "theta must have shape"),
        (lambda: SoftmaxPolicy(2, 2).log_prob(np.zeros((4, 2)), [0, 1, 0.5, 0]), "integer actions"),
        (lambda: KernelLSTD().fit(S6, np.ones(5), S6), "same number of transitions"),
        (lambda: KernelLSTD().fit(S6, R6, S6).predict(np.zeros((3, 3))), "S has 3 features"),
        (lambda: KernelLSTD().fit(S6, R6, S6, terminal=[True] * 5), "one flag per transition"),
        (lambda: KernelLSTD(basis=np.zeros((3, 3))).fit(S6, R6, S6), "basis has 3 features"),
        (lambda: Transitions.from_arrays(S6, A6, np.ones(5), S6), "one row per transition"),
        (
            lambda: LinearQuadraticTask().value(np.zeros((3, 2)), np.zeros((2, 2))),
            "K must have shape",
        ),
        (
            lambda: collect_rollouts(_lq_env(), lambda s, r: np.zeros((len(s), 3)), n_steps=5),
            "policy must return one finite action of 1 value",
        ),
        (
            lambda: collect_rollouts(
                _lq_env(), lambda s, r: np.full((len(s), 1), np.nan), n_steps=5
            ),
            "policy must return one finite action",
        ),
        (
            lambda: KernelBasedQIteration(lambda s: np.ones((3, 2)), np.eye(2)).fit(TR),
            "features must map 6 states",
        ),
        (lambda: KernelBasedQIteration(lambda s: s, np.eye(2)).fit(TR), "non-negative"),
        (
            lambda: KernelBasedQIteration(lambda s: np.abs(s), np.eye(3)).fit(TR),
            "actions have dimension 3",
        ),
        (
            lambda: (
                KernelBasedQIteration(lambda s: np.abs(s), np.eye(2))
                .fit(TR)
                .q_values(np.zeros((2, 3)))
            ),
            "features must map 2 states to an array of shape \\(2, 2\\)",
        ),
        (
            lambda: LeastSquaresPolicyIteration(
                lambda s: np.full((len(s), 2), np.nan), np.eye(2)
            ).fit(TR),
            "features returned NaN",
        ),
        (lambda: OnlineShortestPathGraph(rule="nearset").partial_fit(S6), "rule"),
        (lambda: OnlineShortestPathGraph().partial_fit(S6, episode=[0] * 5), "episode"),
        (
            lambda: OnlineShortestPathGraph().partial_fit(S6).transform(np.zeros((2, 3))),
            "X must have shape",
        ),
        (
            lambda: PolicyGradientLearner(
                "npml/LinearQuadratic-v0", LinearGaussianPolicy(GAIN)
            ).learn(0),
            "total_steps",
        ),
        (lambda: MazeEnv(walls=[[0, 0, 1]]), "walls must have shape"),
        (lambda: MazeEnv(walls=[[0.5, 0, 0.4, 1]]), "x1 > x0"),
        (lambda: MazeEnv(goal=(np.nan, 0.0)), "goal contains NaN"),
        (lambda: MazeEnv(step_size=np.nan), "step_size"),
        (lambda: MazeEnv(start="random"), "start='random' is not a valid option"),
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


def test_a_huge_max_basis_is_not_allocated_up_front(rng):
    # max_basis bounds the dictionary; buffers grow with it (a 10^6 cap must not be 8 TB)
    S1 = rng.normal(size=(40, 2))
    for cls in (KernelLSTD, KernelRLSTD):
        tracemalloc.start()
        try:
            model = cls(RBF(0.5), discount=0.9, max_basis=10**6).fit(S1, np.ones(40), S1)
            peak = tracemalloc.get_traced_memory()[1]
        finally:
            tracemalloc.stop()
        assert peak < 20e6, (cls.__name__, peak)
        assert 0 < model.n_basis_ <= 40
