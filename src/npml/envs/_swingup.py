"""Pendulum swing-up: gymnasium's ``Pendulum-v1`` started hanging down.

``Pendulum-v1`` starts uniformly in angle, so many episodes begin near the top and the
return mixes balancing with swinging up.  ``npml/PendulumSwingUp-v0`` starts every episode
at the bottom (``theta = pi``, at rest, with a small jitter), the classic swing-up task:
same dynamics, reward, torque limit (2) and 200 steps.
"""

from __future__ import annotations

import numpy as np
from gymnasium.envs.classic_control.pendulum import PendulumEnv

from ..utils import check_scalar_arg

__all__ = ["PendulumSwingUpEnv"]


class PendulumSwingUpEnv(PendulumEnv):
    """``Pendulum-v1`` whose episodes start hanging down (``theta = pi +- jitter``, at rest).

    Parameters
    ----------
    jitter : float, default=0.05
        Half-width (rad) of the uniform start-angle jitter around the bottom.
    """

    def __init__(self, render_mode=None, g: float = 10.0, jitter: float = 0.05):
        g = check_scalar_arg(g, "g", low=0.0, include_low=False)
        jitter = check_scalar_arg(jitter, "jitter", low=0.0)
        super().__init__(render_mode=render_mode, g=g)
        self.jitter = jitter

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed, options=options)
        theta = np.pi + self.np_random.uniform(-self.jitter, self.jitter)
        self.state = np.array([theta, 0.0])
        return self._get_obs(), {}
