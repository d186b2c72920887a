"""Gymnasium environments of the simulated Barrett WAM (report §3).

* ``npml/WAMReach-v0`` — bring the flange to a random target in front of the arm.
* ``npml/WAMTrack-v0`` — follow a moving task-space reference with the flange (figure
  eight, circle or trefoil knot: ``reference=``).
* ``npml/WAMBallCircle-v0`` — move a ball hanging on a 20 cm string (a length-limited tendon)
  along a horizontal circle of radius 20 cm (24 s per revolution by default; 0.62 s is the
  report's fast setting: ``period=0.62``).

All three use joint-torque actions: an action in ``[-1, 1]^7`` is scaled by the WAM's torque
limits and added to the model's gravity torques (``gravity_compensation=True``, the default;
set False for raw torques).  The physics runs at 2 ms; one environment step is
``frame_skip`` physics steps (default 5: 100 Hz).  Observations: joint angles and
velocities, flange (and ball) position, the target and, for the moving references, its
velocity.  Rewards are negative distances (m) minus a small torque penalty.  Resets are
seeded (``reset(seed=...)``) and everything is deterministic under a seed.  Rendering:
``render_mode="rgb_array"`` through MuJoCo's offscreen renderer where an OpenGL context can
be made (headless: EGL); elsewhere ``render`` raises a ``RuntimeError`` that says so.
"""

from __future__ import annotations

from typing import ClassVar

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from ..sim import ArmSimulation, KinematicModel, TaskReference, render_available, wam_spec
from ..sim._simulation import _gl_problem
from ..utils import check_int_arg, check_option, check_scalar_arg

__all__ = ["WAMBallCircleEnv", "WAMReachEnv", "WAMTrackEnv", "render_available"]

#: The posture every episode starts near (flange near (0.45, 0, 0.30) m).
HOME_POSTURE = np.array([0.0, 0.25, 0.0, 2.25, 0.0, -0.8, 0.0])


class _WAMEnv(gym.Env):
    metadata: ClassVar[dict] = {"render_modes": ["rgb_array"], "render_fps": 50}

    def __init__(
        self,
        *,
        ball: str | None = None,
        frame_skip: int = 5,
        gravity_compensation: bool = True,
        start_noise: float = 0.05,
        torque_penalty: float = 1e-3,
        render_mode: str | None = None,
        width: int = 480,
        height: int = 360,
    ):
        if render_mode is not None:
            check_option(render_mode, "render_mode", self.metadata["render_modes"])
        self.render_mode = render_mode
        self.frame_skip = check_int_arg(frame_skip, "frame_skip", low=1)
        self.gravity_compensation = bool(gravity_compensation)
        self.start_noise = check_scalar_arg(start_noise, "start_noise", low=0.0)
        self.torque_penalty = check_scalar_arg(torque_penalty, "torque_penalty", low=0.0)
        self.width = check_int_arg(width, "width", low=16)
        self.height = check_int_arg(height, "height", low=16)
        self.sim = ArmSimulation(wam_spec(ball=ball).compile())
        self.arm = KinematicModel(wam_spec().compile())
        self.dt = self.sim.dt * self.frame_skip
        self.metadata = {**self.metadata, "render_fps": round(1.0 / self.dt)}
        n = self.sim.n_joints
        self.action_space = spaces.Box(-1.0, 1.0, shape=(n,), dtype=np.float32)
        size = self._obs_size()
        self.observation_space = spaces.Box(-np.inf, np.inf, shape=(size,), dtype=np.float64)
        self._renderer = None
        self._t = 0.0

    # -- to be defined by each task
    def _obs_size(self) -> int:
        raise NotImplementedError

    def _new_task(self) -> None:
        raise NotImplementedError

    def _target(self) -> np.ndarray:
        raise NotImplementedError

    def _tracked(self) -> np.ndarray:
        return self.sim.ee_position()

    def _task_obs(self) -> list[np.ndarray]:
        return [self._target()]

    # -- shared
    def _obs(self) -> np.ndarray:
        parts = [self.sim.q, self.sim.qd, self.sim.ee_position()]
        if self.sim.has_ball:
            parts.append(self.sim.ball_position())
        parts.extend(self._task_obs())
        return np.concatenate(parts).astype(np.float64)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        n = self.sim.n_joints
        lo, hi = self.sim.joint_limits[:, 0], self.sim.joint_limits[:, 1]
        q = np.clip(HOME_POSTURE + self.np_random.uniform(-1, 1, n) * self.start_noise, lo, hi)
        self.sim.reset(q)
        self._t = 0.0
        self._new_task()
        return self._obs(), self._info()

    def _info(self) -> dict:
        return {"distance": float(np.linalg.norm(self._tracked() - self._target()))}

    def step(self, action):
        a = np.clip(np.asarray(action, dtype=float), -1.0, 1.0)
        tau = a * self.sim.torque_limits
        for _ in range(self.frame_skip):
            full = tau + self.arm.gravity(self.sim.q) if self.gravity_compensation else tau
            self.sim.step(full)
        self._t += self.dt
        if not np.all(np.isfinite(self.sim.data.qpos)):
            raise FloatingPointError("the simulation diverged")
        dist = float(np.linalg.norm(self._tracked() - self._target()))
        reward = -dist - self.torque_penalty * float(a @ a)
        return self._obs(), reward, False, False, self._info()

    def render(self):
        if self.render_mode is None:
            gym.logger.warn("render() called without render_mode; pass render_mode='rgb_array'.")
            return None
        if self._renderer is None:
            import mujoco

            try:
                problem = _gl_problem()
                if problem is not None:
                    raise RuntimeError(problem)
                self._renderer = mujoco.Renderer(self.sim.model, self.height, self.width)
            except Exception as exc:
                raise RuntimeError(
                    "rgb_array rendering needs an OpenGL context, and none could be made here "
                    f"({type(exc).__name__}: {exc}). Headless Linux: install Mesa's EGL "
                    "(Debian: libegl1, libgl1) and set MUJOCO_GL=egl before importing "
                    "mujoco; or MUJOCO_GL=osmesa with libosmesa6."
                ) from exc
            self._camera = _camera()
        self._renderer.update_scene(self.sim.data, camera=self._camera)
        return self._renderer.render()

    def close(self):
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None


def _camera():
    import mujoco

    cam = mujoco.MjvCamera()
    cam.lookat[:] = (0.3, 0.0, 0.15)
    cam.distance = 1.9
    cam.azimuth = 135.0
    cam.elevation = -20.0
    return cam


class WAMReachEnv(_WAMEnv):
    """Reach a random target with the WAM's flange (joint-torque actions).

    Parameters
    ----------
    target_radius : float, default=0.15
        Targets are drawn uniformly in a cube of this half-width (m) around (0.45, 0, 0.30).
    success_distance : float, default=0.01
        ``info["is_success"]`` when the flange is this close (m).
    frame_skip, gravity_compensation, start_noise, torque_penalty, render_mode, width, height
        As described in the module.
    """

    def __init__(self, *, target_radius: float = 0.15, success_distance: float = 0.01, **kw):
        self.target_radius = check_scalar_arg(target_radius, "target_radius", low=0.0)
        self.success_distance = check_scalar_arg(success_distance, "success_distance", low=0.0)
        self._goal = np.array([0.45, 0.0, 0.30])
        super().__init__(**kw)

    def _obs_size(self) -> int:
        return 7 + 7 + 3 + 3

    def _new_task(self) -> None:
        self._goal = np.array([0.45, 0.0, 0.30]) + self.np_random.uniform(
            -self.target_radius, self.target_radius, 3
        )

    def _target(self) -> np.ndarray:
        return self._goal.copy()

    def _info(self) -> dict:
        info = super()._info()
        info["is_success"] = info["distance"] < self.success_distance
        return info


class WAMTrackEnv(_WAMEnv):
    """Follow a moving task-space reference with the WAM's flange (joint-torque actions).

    Parameters
    ----------
    reference : {"figure_eight", "circle", "trefoil"}, default="figure_eight"
    period : float, default=4.0
        Seconds per revolution of the reference.
    random_phase : bool, default=True
        Start each episode at a random phase of the reference (drawn from the seed).
    frame_skip, gravity_compensation, start_noise, torque_penalty, render_mode, width, height
        As described in the module.
    """

    def __init__(
        self,
        *,
        reference: str = "figure_eight",
        period: float = 4.0,
        random_phase: bool = True,
        **kw,
    ):
        self.reference = TaskReference(reference, period=period)
        self.random_phase = bool(random_phase)
        self._phase = 0.0
        super().__init__(**kw)

    def _obs_size(self) -> int:
        return 7 + 7 + 3 + 3 + 3

    def _new_task(self) -> None:
        self._phase = float(self.np_random.uniform(0, self.reference.period)) * self.random_phase

    def _target(self) -> np.ndarray:
        return self.reference.position(self._phase + self._t)

    def _task_obs(self) -> list[np.ndarray]:
        return [self._target(), self.reference.velocity(self._phase + self._t)]


class WAMBallCircleEnv(_WAMEnv):
    """Move a ball on a 20 cm string along a horizontal 20 cm circle (report Figure 3).

    The ball hangs from the flange on a spatial tendon limited to 0.20 m (the string can go
    slack).  The target runs round a horizontal circle centred at (0.45, 0, 0.10) m, 20 cm
    below the flange's home height.  Its radius defaults to 0.20 m: the report's "20 cm
    circle" read as a radius, because at the report's fast setting (0.62 s per revolution) a
    ball on a 20 cm string cannot be held on a 10 cm-radius circle (that steady orbit is a
    saddle; see :func:`npml.sim.prescribed_pivot_orbit`), while the 20 cm one is stable.

    Parameters
    ----------
    period : float, default=24.0
        Seconds per revolution (the report's slow setting; 0.62 is its fast one).
    radius : float, default=0.20
        Radius of the circle (m).
    frame_skip, gravity_compensation, start_noise, torque_penalty, render_mode, width, height
        As described in the module.
    """

    CENTRE = (0.45, 0.0, 0.10)

    def __init__(self, *, period: float = 24.0, radius: float = 0.20, **kw):
        radius = check_scalar_arg(radius, "radius", low=0.0, include_low=False)
        self.reference = TaskReference("circle", period=period, centre=self.CENTRE, size=radius)
        super().__init__(ball="tendon", **kw)

    def _obs_size(self) -> int:
        return 7 + 7 + 3 + 3 + 3 + 3

    def _new_task(self) -> None:
        pass

    def _tracked(self) -> np.ndarray:
        return self.sim.ball_position()

    def _target(self) -> np.ndarray:
        return self.reference.position(self._t)

    def _task_obs(self) -> list[np.ndarray]:
        return [self._target(), self.reference.velocity(self._t)]
