"""The learning loop and the benchmark set-ups of npml.rl.tasks."""

import numpy as np
import pytest

from npml.rl import (
    GPPolicyGradient,
    LinearGaussianPolicy,
    LinearQuadraticTask,
    PolicyGradientLearner,
)
from npml.rl.tasks import TASKS, first_step_reaching, make_learner


def _lq_learner(K0):
    """Cross-fitted Monte-Carlo PG on the LQ task from gain ``K0``, 6000 steps, seed 0."""
    return PolicyGradientLearner(
        "npml/LinearQuadratic-v0",
        LinearGaussianPolicy(K0, 0.3),
        estimator=GPPolicyGradient("mc", baseline="crossfit", capacity=40),
        episodes_per_iter=20,
        learning_rate=0.05,
        random_state=0,
    ).learn(6000)


def test_learning_on_the_lq_oracle_improves_the_exact_return():
    task = LinearQuadraticTask()
    K0 = np.array([[-0.2, -0.2]])
    learner = _lq_learner(K0)
    J0 = task.expected_return(K0, horizon=30, action_std=0.3)
    J1 = task.expected_return(learner.policy_.gain, horizon=30, action_std=0.3)
    assert J1 > J0
    assert learner.history_["steps"][-1] == learner.n_steps_ >= 6000
    # repeatable: the same seed gives the same policy
    again = _lq_learner(K0)
    np.testing.assert_allclose(again.policy_.theta, learner.policy_.theta)


@pytest.mark.parametrize("method", ["gp-variance", "gibbs"])
def test_gp_guided_exploration_runs_in_the_loop(method):
    learner = make_learner("lq", method, seed=1, capacity=30).learn(900)
    assert len(learner.history_["mean_return"]) == 3
    assert hasattr(learner.estimator_, "q_model_")  # the GP that guided the exploration


def test_task_setups_and_threshold_steps():
    assert set(TASKS) >= {"pendulum-swingup", "mountaincar", "cartpole", "lq"}
    assert first_step_reaching([10, 20, 30], [-300, -150, -100], -200) == 20
    assert first_step_reaching([10, 20, 30], [-300, -150, -100], -200, window=2) == 30
    assert first_step_reaching([10, 20], [-300, -250], -200) is None
    with pytest.raises(ValueError, match="continuous actions"):
        make_learner("cartpole", "gp", 0)
    with pytest.raises(ValueError, match="task="):
        make_learner("pong", "mc", 0)
