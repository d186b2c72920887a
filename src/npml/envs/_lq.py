"""The linear-quadratic task of :mod:`npml.rl` as a gymnasium environment (the oracle).

``npml/LinearQuadratic-v0``: ``s' = A s + B a + w``, reward ``-(s^T Q s + a^T R a)`` (plus
optional reward noise), start ``s_0 ~ N(0, start_std^2 I)``, 30 steps.  The underlying
:class:`npml.rl.LinearQuadraticTask` (``env.unwrapped.task``) gives the exact values, returns
and gradients of linear Gaussian policies, so any learner run on this environment can be
checked against the truth.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np

from ..rl import LinearQuadraticTask
from ..utils import check_array_arg, check_scalar_arg

__all__ = ["LinearQuadraticEnv"]


class LinearQuadraticEnv(gym.Env):
    """Gymnasium view of :class:`npml.rl.LinearQuadraticTask`.

    Parameters
    ----------
    task : LinearQuadraticTask or None
        ``None``: the default damped point mass (2 states, 1 action).
    start_std : float, default=1.0
        Standard deviation of the start state.
    action_bound : float, default=10.0
        Actions are clipped to ``[-action_bound, action_bound]`` (the box gymnasium needs;
        large enough not to bind for stabilising policies).
    """

    metadata = {"render_modes": []}  # noqa: RUF012 (gymnasium's convention)

    def __init__(
        self,
        task: LinearQuadraticTask | None = None,
        start_std: float = 1.0,
        action_bound: float = 10.0,
    ):
        if task is not None and not isinstance(task, LinearQuadraticTask):
            raise ValueError(
                f"task must be a LinearQuadraticTask or None; got {type(task).__name__}."
            )
        self.task = LinearQuadraticTask() if task is None else task
        self.start_std = check_scalar_arg(start_std, "start_std", low=0.0)
        action_bound = check_scalar_arg(action_bound, "action_bound", low=0.0, include_low=False)
        d, p = self.task.n_states, self.task.n_actions
        # finite bounds far outside what a stabilising policy visits (gymnasium asks for them)
        self.observation_space = gym.spaces.Box(-1e3, 1e3, (d,), np.float64)
        self.action_space = gym.spaces.Box(-action_bound, action_bound, (p,), np.float64)
        self._s = np.zeros(d)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self._s = self.start_std * self.np_random.standard_normal(self.task.n_states)
        return self._s.copy(), {}

    def step(self, action):
        t = self.task
        a = np.clip(
            check_array_arg(action, "action", shape=(t.n_actions,)),
            self.action_space.low,
            self.action_space.high,
        )
        s = self._s
        r = -(s @ t.Q @ s + a @ t.R @ a)
        if t.reward_noise_std:
            r += t.reward_noise_std * self.np_random.standard_normal()
        w = t.noise_std * self.np_random.standard_normal(t.n_states)
        self._s = t.A @ s + t.B @ a + w
        return self._s.copy(), float(r), False, False, {}
