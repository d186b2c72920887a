"""Gymnasium environments of npml, registered under ``npml/...`` when this package is imported.

``import npml.envs`` needs the ``sim`` extra (gymnasium; MuJoCo for the robot arms)::

    import gymnasium as gym
    import npml.envs  # noqa: F401  (registers the environments)

    env = gym.make("npml/Maze-v0")

Environments know physics and reward only; learners read roll-outs through
:mod:`npml.rl`, and controllers and learned models are separate objects that a control loop
composes.
"""

from __future__ import annotations

try:
    import gymnasium
except ImportError as exc:  # pragma: no cover - exercised only without the extra
    raise ImportError(
        "npml.envs needs gymnasium: install npml with the 'sim' extra (pip install 'npml[sim]')."
    ) from exc

__all__ = [
    "ENVIRONMENTS",
    "LinearQuadraticEnv",
    "MazeEnv",
    "PendulumSwingUpEnv",
    "register_environments",
]

#: id -> (entry point, max_episode_steps).  Each family adds its environments here.
ENVIRONMENTS: dict[str, tuple[str, int | None]] = {}

# --- reinforcement learning (npml.rl, report §2) ---
ENVIRONMENTS["npml/Maze-v0"] = ("npml.envs._maze:MazeEnv", 200)
ENVIRONMENTS["npml/LinearQuadratic-v0"] = ("npml.envs._lq:LinearQuadraticEnv", 30)
ENVIRONMENTS["npml/PendulumSwingUp-v0"] = ("npml.envs._swingup:PendulumSwingUpEnv", 200)

# The simulated Barrett WAM (report §3; MuJoCo): 100 Hz steps (frame_skip 5 at 2 ms).
ENVIRONMENTS.update(
    {
        "npml/WAMReach-v0": ("npml.envs._wam:WAMReachEnv", 300),
        "npml/WAMTrack-v0": ("npml.envs._wam:WAMTrackEnv", 800),
        "npml/WAMBallCircle-v0": ("npml.envs._wam:WAMBallCircleEnv", 2400),
    }
)


def register_environments() -> None:
    """Register every environment of :data:`ENVIRONMENTS` with gymnasium (idempotent)."""
    for env_id, (entry_point, max_steps) in ENVIRONMENTS.items():
        if env_id not in gymnasium.registry:
            gymnasium.register(id=env_id, entry_point=entry_point, max_episode_steps=max_steps)


register_environments()

from ._lq import LinearQuadraticEnv  # noqa: E402  (after the registry, which they do not need)
from ._maze import MazeEnv  # noqa: E402
from ._swingup import PendulumSwingUpEnv  # noqa: E402
