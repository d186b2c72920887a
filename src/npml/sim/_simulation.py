"""A thin, fast wrapper around one MuJoCo arm model: state, kinematics, stepping.

MuJoCo's ``mj_step`` leaves positions and Jacobians one step stale (they are computed for
the state *before* the integration).  :class:`ArmSimulation` therefore steps with the split
``mj_step2`` (integrate, with the controls just set) followed by ``mj_step1`` (positions,
velocities and sensors of the *new* state), so every reading between two steps belongs to
the current state at no extra cost.
"""

from __future__ import annotations

import numpy as np

from ..utils import check_array_arg, check_option, check_scalar_arg

__all__ = ["ArmSimulation", "KinematicModel", "render_available"]


def _gl_problem() -> str | None:
    """Why no offscreen context can be tried safely here (None: try it)."""
    import os

    try:
        from mujoco.rendering.classic import gl_context
    except ImportError:  # older layouts: let the renderer try
        return None
    backend = getattr(gl_context, "GLContext", None)
    name = getattr(backend, "__module__", "")
    if backend is None:
        return "MuJoCo's OpenGL back end is disabled (MUJOCO_GL)"
    headless = not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))
    if name.endswith("glfw") and headless:
        # GLFW without a display aborts the process instead of raising
        return (
            "MuJoCo chose the GLFW back end but there is no display (mujoco was imported "
            "before npml.sim could choose EGL, or MUJOCO_GL=glfw)"
        )
    return None


def render_available() -> bool:
    """True where MuJoCo can make an offscreen OpenGL context (so ``rgb_array`` works)."""
    if _gl_problem() is not None:
        return False
    try:
        import mujoco

        m = mujoco.MjModel.from_xml_string("<mujoco><worldbody/></mujoco>")
        with mujoco.Renderer(m, 16, 16):
            pass
    except Exception:
        return False
    return True


class KinematicModel:
    """Forward kinematics, Jacobian and inverse dynamics of an arm model, at any posture.

    A separate ``MjData`` of the arm (without the ball), so that a controller can evaluate
    its *model* (for example the analytical controller at a commanded posture, or computed
    torque) without touching the simulated state.

    Parameters
    ----------
    model : mujoco.MjModel
        An arm model from :func:`npml.sim.wam_spec` (``ball=None``) or
        :func:`npml.sim.source_arm_spec`, compiled.
    """

    def __init__(self, model):
        import mujoco

        self._mj = mujoco
        self.model = model
        self.data = mujoco.MjData(model)
        self.n_joints = model.nu
        self._site = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, "ee")
        self._jacp = np.zeros((3, model.nv))
        self.joint_limits = model.jnt_range[: self.n_joints].copy()
        self.torque_limits = model.actuator_ctrlrange[:, 1].copy()

    def _set(self, q) -> None:
        self.data.qpos[: self.n_joints] = q
        self._mj.mj_kinematics(self.model, self.data)

    def forward_kinematics(self, q) -> np.ndarray:
        """Flange position (m) of each posture, shape (n, 3) (or (3,) for one posture)."""
        Q = np.asarray(q, dtype=float)
        one = Q.ndim == 1
        Q = np.atleast_2d(Q)
        out = np.empty((Q.shape[0], 3))
        for i, row in enumerate(Q):
            self._set(row)
            out[i] = self.data.site_xpos[self._site]
        return out[0] if one else out

    def jacobian(self, q) -> np.ndarray:
        """Position Jacobian of the flange, shape (3, n_joints), at one posture ``q``."""
        self._set(q)
        self._mj.mj_comPos(self.model, self.data)
        self._mj.mj_jacSite(self.model, self.data, self._jacp, None, self._site)
        return self._jacp[:, : self.n_joints].copy()

    def position_and_jacobian(self, q) -> tuple[np.ndarray, np.ndarray]:
        """Flange position (3,) and Jacobian (3, n_joints) at one posture."""
        J = self.jacobian(q)
        return self.data.site_xpos[self._site].copy(), J

    def inverse_dynamics(self, q, qd, qdd) -> np.ndarray:
        """Joint torques (n_joints,) that give accelerations ``qdd`` at ``(q, qd)``.

        MuJoCo's ``mj_inverse`` of the arm model: inertia, Coriolis, gravity and the
        joints' passive damping (dry friction is not compensated).
        """
        d = self.data
        n = self.n_joints
        d.qpos[:n], d.qvel[:n], d.qacc[:n] = q, qd, qdd
        self._mj.mj_inverse(self.model, d)
        return d.qfrc_inverse[:n].copy()

    def gravity(self, q) -> np.ndarray:
        """Gravity torques (n_joints,) at ``q``."""
        n = self.n_joints
        return self.inverse_dynamics(q, np.zeros(n), np.zeros(n))


class ArmSimulation:
    """A simulated arm (and, for the ball models, a ball on a string).

    Parameters
    ----------
    model : mujoco.MjModel
        A compiled model from :func:`npml.sim.wam_spec` or :func:`npml.sim.source_arm_spec`.
        The first ``model.nu`` joints are the arm's, each driven by one torque actuator.

    Attributes
    ----------
    model, data : mujoco.MjModel, mujoco.MjData
    n_joints : int
    joint_limits : ndarray of shape (n_joints, 2)
    torque_limits : ndarray of shape (n_joints,)
    has_ball : bool
    dt : float
        The simulation step (s).

    Examples
    --------
    >>> import numpy as np
    >>> from npml.sim import ArmSimulation, wam_spec
    >>> sim = ArmSimulation(wam_spec(ball="tendon").compile())
    >>> sim.reset(np.array([0.0, 0.6, 0.0, 1.8, 0.0, 0.3, 0.0]))
    >>> bool(np.isclose(sim.string_length(), 0.20))
    True
    """

    def __init__(self, model):
        import mujoco

        self._mj = mujoco
        self.model = model
        self.data = mujoco.MjData(model)
        self.n_joints = model.nu
        self.dt = float(model.opt.timestep)
        n = self.n_joints
        self.joint_limits = model.jnt_range[:n].copy()
        self.torque_limits = model.actuator_ctrlrange[:, 1].copy()
        self._site = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, "ee")
        self._ball_site = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, "ball_site")
        self._ball_body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "ball")
        self.has_ball = self._ball_site >= 0
        self._free_ball = (
            self.has_ball and model.njnt > n and (model.jnt_type[n] == mujoco.mjtJoint.mjJNT_FREE)
        )
        self._jacp = np.zeros((3, model.nv))
        self._velbuf = np.zeros(6)
        self.reset()

    # ------------------------------------------------------------------ state
    def reset(self, q=None, qd=None) -> None:
        """Put the arm at ``q`` (default zeros) with velocities ``qd``; the ball at rest,
        hanging straight below the flange on a taut string."""
        n = self.n_joints
        q = np.zeros(n) if q is None else check_array_arg(q, "q", shape=(n,))
        qd = np.zeros(n) if qd is None else check_array_arg(qd, "qd", shape=(n,))
        mj, m, d = self._mj, self.model, self.data
        mj.mj_resetData(m, d)
        d.qpos[:n], d.qvel[:n] = q, qd
        mj.mj_kinematics(m, d)
        if self.has_ball:
            L = self.string_rest_length
            ee = d.site_xpos[self._site].copy()
            if self._free_ball:
                adr = m.jnt_qposadr[n]
                d.qpos[adr : adr + 3] = ee - (0.0, 0.0, L)
                d.qpos[adr + 3 : adr + 7] = (1.0, 0.0, 0.0, 0.0)
            else:
                self._hang_chain()
        d.qvel[n:] = 0.0
        mj.mj_forward(m, d)

    def _hang_chain(self) -> None:
        """Turn the first chain joint so the capsule string hangs straight down."""
        m, d = self.model, self.data
        n = self.n_joints
        # the chain starts along the flange's z axis; rotate it onto -z (world)
        R = d.site_xmat[self._site].reshape(3, 3)
        down_local = R.T @ np.array([0.0, 0.0, -1.0])
        z = np.array([0.0, 0.0, 1.0])
        axis = np.cross(z, down_local)
        s, c = np.linalg.norm(axis), float(z @ down_local)
        angle = float(np.arctan2(s, c))
        axis = axis / s if s > 1e-12 else np.array([1.0, 0.0, 0.0])
        quat = np.concatenate([[np.cos(angle / 2)], np.sin(angle / 2) * axis])
        adr = m.jnt_qposadr[n]
        d.qpos[adr : adr + 4] = quat
        for j in range(n + 1, m.njnt):
            a = m.jnt_qposadr[j]
            d.qpos[a : a + 4] = (1.0, 0.0, 0.0, 0.0)

    @property
    def string_rest_length(self) -> float:
        """The string's length (m): the tendon's limit, or the chain's length."""
        m = self.model
        if not self.has_ball:
            raise AttributeError("this model has no ball on a string")
        if self._free_ball:
            return float(m.tendon_range[0, 1])
        # chain: segment offsets down to the ball
        body = self._ball_body
        total = 0.0
        while m.body(body).name != "string0":  # string0 sits at the flange
            total += float(np.linalg.norm(m.body_pos[body]))
            body = m.body_parentid[body]
        return total

    @property
    def time(self) -> float:
        """Simulated time (s)."""
        return float(self.data.time)

    @property
    def q(self) -> np.ndarray:
        """Joint angles (n_joints,)."""
        return self.data.qpos[: self.n_joints].copy()

    @property
    def qd(self) -> np.ndarray:
        """Joint velocities (n_joints,)."""
        return self.data.qvel[: self.n_joints].copy()

    def ee_position(self) -> np.ndarray:
        """Flange position (3,) of the current state."""
        return self.data.site_xpos[self._site].copy()

    def ee_jacobian(self) -> np.ndarray:
        """Position Jacobian (3, n_joints) of the flange at the current state."""
        self._mj.mj_jacSite(self.model, self.data, self._jacp, None, self._site)
        return self._jacp[:, : self.n_joints].copy()

    def ee_velocity(self) -> np.ndarray:
        """Flange linear velocity (3,)."""
        return self.ee_jacobian() @ self.qd

    def ball_position(self) -> np.ndarray:
        """Ball centre (3,)."""
        if not self.has_ball:
            raise AttributeError("this model has no ball on a string")
        return self.data.site_xpos[self._ball_site].copy()

    def ball_velocity(self) -> np.ndarray:
        """Ball linear velocity (3,) in the world frame."""
        if not self.has_ball:
            raise AttributeError("this model has no ball on a string")
        self._mj.mj_objectVelocity(
            self.model, self.data, self._mj.mjtObj.mjOBJ_BODY, self._ball_body, self._velbuf, 0
        )
        return self._velbuf[3:].copy()

    def string_length(self) -> float:
        """Distance (m) from the flange to the ball centre."""
        return float(np.linalg.norm(self.ball_position() - self.ee_position()))

    # ------------------------------------------------------------------ stepping
    def step(self, tau, n_steps: int = 1) -> None:
        """Apply joint torques ``tau`` (clipped to the limits) for ``n_steps`` steps."""
        mj, m, d = self._mj, self.model, self.data
        lim = self.torque_limits
        d.ctrl[:] = np.minimum(np.maximum(tau, -lim), lim)  # what the motors can give
        for _ in range(n_steps):
            mj.mj_step2(m, d)
            mj.mj_step1(m, d)

    def render(self, width: int = 320, height: int = 240) -> np.ndarray:
        """An RGB image (height, width, 3) of the current state from a fixed camera.

        Needs an offscreen OpenGL context (headless Linux: EGL); raises ``RuntimeError``
        where none can be made (see :func:`npml.envs.render_available`).
        """
        problem = _gl_problem()
        if problem is not None:  # GLFW without a display aborts instead of raising
            raise RuntimeError(f"no offscreen OpenGL context for rendering ({problem}).")
        mj = self._mj
        cam = mj.MjvCamera()
        cam.lookat[:] = (0.35, 0.0, 0.2)
        cam.distance, cam.azimuth, cam.elevation = 1.5, 135.0, -15.0
        try:
            with mj.Renderer(self.model, int(height), int(width)) as r:
                r.update_scene(self.data, camera=cam)
                return r.render().copy()
        except Exception as exc:  # no GL context: say so plainly
            raise RuntimeError(f"no offscreen OpenGL context for rendering ({exc}).") from exc

    def check_state(self) -> None:
        """Raise ``FloatingPointError`` if the simulation diverged (NaN or huge state)."""
        if not (np.all(np.isfinite(self.data.qpos)) and np.all(np.abs(self.data.qvel) < 1e4)):
            raise FloatingPointError(f"the simulation diverged at t = {self.time:.3f} s")


def make_simulation(arm: str = "wam", *, ball: str | None = None, timestep: float = 0.002):
    """An :class:`ArmSimulation` of the WAM (optionally with a ball) or the source arm.

    Parameters
    ----------
    arm : {"wam", "source"}
    ball : {None, "tendon", "chain"}
        WAM only.
    timestep : float

    Returns
    -------
    sim : ArmSimulation
    """
    from ._models import source_arm_spec, wam_spec

    arm = check_option(arm, "arm", ("wam", "source"))
    timestep = check_scalar_arg(timestep, "timestep", low=0.0, include_low=False)
    if arm == "source":
        if ball is not None:
            raise ValueError("ball must be None for the source arm; only the WAM carries one.")
        return ArmSimulation(source_arm_spec(timestep=timestep).compile())
    return ArmSimulation(wam_spec(ball=ball, timestep=timestep).compile())
