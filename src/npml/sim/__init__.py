"""Physics simulation of the report's robots (MuJoCo, extra ``sim``).

Models built in code with ``mujoco.MjSpec`` (the Barrett WAM with Barrett's DH kinematics
and SimuRLacra's inertias, the stand-in source arm of the transfer experiments, the ball on
a 20 cm string), joint controllers (computed torque, PD), local inversion of any forward
model by damped least squares (the analytical task-space controller with the arm's own
model), exact models of the ball on the string (quasi-static and whirled), a fixed-rate
control loop in which learned models drive the arm, and an on-line learner that feeds a
forward model from that loop.
"""

import os as _os
import sys as _sys

# Offscreen rendering without a display: MuJoCo picks its GL back end when it is first
# imported, so choose EGL before that unless the user chose.
if _sys.platform.startswith("linux") and "MUJOCO_GL" not in _os.environ:
    if not (_os.environ.get("DISPLAY") or _os.environ.get("WAYLAND_DISPLAY")):
        _os.environ["MUJOCO_GL"] = "egl"

try:
    import mujoco as _mujoco  # noqa: F401
except ImportError as exc:  # pragma: no cover - exercised only without the extra
    raise ImportError(
        "npml.sim needs MuJoCo: install npml with the 'sim' extra (pip install 'npml[sim]')."
    ) from exc

from ._babbling import motor_babbling
from ._ball import (
    ConicalPendulumModel,
    HangingBallModel,
    conical_pendulum_orbit,
    prescribed_pivot_orbit,
    string_pivot,
)
from ._control import ComputedTorqueController, DampedLeastSquaresIK, LearnedIK, PDController
from ._loop import TaskReference, TrackingLog, joint_jerk, track
from ._models import (
    SOURCE_ARM_DH,
    SOURCE_ARM_JOINT_LIMITS,
    SOURCE_ARM_TORQUE_LIMITS,
    WAM_ARMATURE,
    WAM_DAMPING,
    WAM_DH,
    WAM_FRICTION_LOSS,
    WAM_INERTIALS,
    WAM_JOINT_LIMITS,
    WAM_TORQUE_LIMITS,
    arm_spec,
    source_arm_spec,
    wam_spec,
)
from ._online import OnlineForwardLearner
from ._simulation import ArmSimulation, KinematicModel, make_simulation, render_available

__all__ = [
    "SOURCE_ARM_DH",
    "SOURCE_ARM_JOINT_LIMITS",
    "SOURCE_ARM_TORQUE_LIMITS",
    "WAM_ARMATURE",
    "WAM_DAMPING",
    "WAM_DH",
    "WAM_FRICTION_LOSS",
    "WAM_INERTIALS",
    "WAM_JOINT_LIMITS",
    "WAM_TORQUE_LIMITS",
    "ArmSimulation",
    "ComputedTorqueController",
    "ConicalPendulumModel",
    "DampedLeastSquaresIK",
    "HangingBallModel",
    "KinematicModel",
    "LearnedIK",
    "OnlineForwardLearner",
    "PDController",
    "TaskReference",
    "TrackingLog",
    "arm_spec",
    "conical_pendulum_orbit",
    "joint_jerk",
    "make_simulation",
    "motor_babbling",
    "prescribed_pivot_orbit",
    "render_available",
    "source_arm_spec",
    "string_pivot",
    "track",
    "wam_spec",
]
