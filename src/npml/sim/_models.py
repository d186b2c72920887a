"""MuJoCo models of the report's arms, built in code with ``mujoco.MjSpec`` (report §3).

Nothing is downloaded and nothing needs a display: every model is assembled from numbers in
this module and compiled by MuJoCo.

**Barrett WAM, 7 DoF** (:func:`wam_spec`).  The kinematics are Barrett's standard DH table
(the one :class:`npml.robotics.BarrettWAM` uses): body ``link{j}`` carries joint ``j`` as a
hinge about its local z axis at its origin, and its frame is the DH frame ``j - 1`` turned by
``theta_j``; the next body sits at ``(a_j, 0, d_j)`` turned by ``Rx(alpha_j)``.  With all
joints at zero the site ``ee`` is exactly the DH flange of ``BarrettWAM.forward_kinematics``.

Per-link masses, centres of mass and full inertia tensors are the figures of the SimuRLacra
project's ``wam_7dof_base.xml`` (BSD-3-Clause, (c) 2020 F. Muratore, Honda Research Institute
Europe GmbH and TU Darmstadt; K. Plöger, P. Klink).  Only the numbers are used.  Its body
frames are the DH frames above, up to a shift along the joint axis (the shoulder-yaw frame
0.184 m below the shoulder, the upper-arm frame 0.505 m along the upper arm, the palm frame
0.06 m past the wrist); the centres of mass are moved by those shifts, the inertia tensors
(same axes) are unchanged.

Joint limits are Barrett's (as in ``BarrettWAM``).  Torque limits are Barrett's mechanical
joint limits (motor current limits times the transmission ratios, as tabulated by the
open-source OWD driver): 82.1, 109.5, 65.2, 31.2, 12.4, 12.4, 2.2 N m.  Joint friction loss
0.1 N m (SimuRLacra).  Armature (reflected rotor inertia) is Barrett's rotor inertia times the
square of each joint's transmission ratio, rounded; viscous damping is our choice (a small
value of the same order as the motors' viscous friction): the report gives neither.

**The second arm** (:func:`source_arm_spec`): the report's transfer source is a simulated
8-DoF Sarcos Master arm, whose model is not public.  Ours is a 7-DoF stand-in of a different
build (mirrored shoulder, 10 cm base offset, 45 cm upper arm, 40 cm forearm, 6 cm elbow
offsets; :data:`SOURCE_ARM_DH`), dynamic, with masses and inertias computed by MuJoCo from
aluminium-density capsule links.

**The ball on a 20 cm string** (``ball="tendon"``): a free sphere joined to the end effector
by a spatial tendon whose length is limited to ``[0, string_length]`` — a one-sided
constraint, so the string can go slack.  ``ball="chain"`` is the cross-check: a chain of
capsules with ball joints hanging from the end effector, the sphere at its end (MuJoCo 4
removed the ``composite``/cable elements).  Neither the ball nor the string collides with
the arm.
"""

from __future__ import annotations

import numpy as np

from ..robotics import BarrettWAM
from ..utils import check_array_arg, check_int_arg, check_option, check_scalar_arg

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
    "arm_spec",
    "source_arm_spec",
    "wam_spec",
]

#: Barrett's standard DH table (alpha, a, d) of the 7-DoF WAM: ``BarrettWAM``'s, one source.
WAM_DH = BarrettWAM.DH.copy()
#: Joint limits (rad), Barrett's: ``BarrettWAM``'s.
WAM_JOINT_LIMITS = BarrettWAM.JOINT_LIMITS.copy()
#: Mechanical joint torque limits (N m).
WAM_TORQUE_LIMITS = np.array([82.1, 109.5, 65.2, 31.2, 12.4, 12.4, 2.2])
#: Reflected rotor inertia (kg m^2): rotor inertia times transmission ratio squared, rounded.
WAM_ARMATURE = np.array([0.16, 0.14, 0.05, 0.03, 0.003, 0.003, 3e-4])
#: Viscous joint damping (N m s/rad), our choice.
WAM_DAMPING = np.array([1.0, 1.0, 0.5, 0.5, 0.05, 0.05, 0.01])
#: Joint friction loss (N m), SimuRLacra's.
WAM_FRICTION_LOSS = 0.1

# SimuRLacra's per-link inertial figures: mass (kg), centre of mass (m, in its body frame),
# full inertia (Ixx Iyy Izz Ixy Ixz Iyz, kg m^2).
_SIMURLACRA = [
    (
        10.76768767,
        (-0.00443422, -0.00066489, -0.12189039),
        (0.50739925, 0.46298222, 0.11328369, 0.00012485, -0.00213041, 0.00068555),
    ),
    (
        3.87493756,
        (-0.00236983, -0.01542114, 0.03105614),
        (0.02140958, 0.01558906, 0.01377875, 0.00002461, -0.00027172, -0.00181920),
    ),
    (
        1.80228141,
        (-0.03825858, 0.00003309, -0.20750770),
        (0.06276039, 0.06656967, 0.00689512, -0.00000738, -0.00614574, -0.00001767),
    ),
    (
        2.40016804,
        (0.00498512, -0.13271662, -0.00022942),
        (0.01491672, 0.00780497, 0.01968956, -0.00150604, -0.00001741, -0.00002109),
    ),
    (
        0.12376019,
        (0.00008921, 0.00435824, -0.00511217),
        (0.01118871, 0.01120112, 0.00007582, 0.00000005, 0.00000020, -0.00000359),
    ),
    (
        0.41797364,
        (-0.00012262, -0.02468336, -0.01703194),
        (0.00055516, 0.00045358, 0.00024367, -0.00000074, -0.00000061, -0.00004590),
    ),
    (
        0.06864753,
        (-0.00007974, -0.00323552, -0.00016313),
        (0.00003773, 0.00007408, 0.00003806, 0.0, -0.00000019, 0.0),
    ),
]
# Where SimuRLacra's body frame j sits along joint j's axis, relative to our DH-based frame.
_SIMURLACRA_AXIAL_SHIFT = (-0.184, 0.0, 0.505, 0.0, 0.0, 0.0, 0.06)

#: Per-link (mass, centre of mass in the link frame, full inertia) of the WAM in our frames.
WAM_INERTIALS = [
    (m, tuple(np.add(c, (0.0, 0.0, s))), inertia)
    for (m, c, inertia), s in zip(_SIMURLACRA, _SIMURLACRA_AXIAL_SHIFT, strict=True)
]

#: DH table of the stand-in source arm of the transfer experiments (7 DoF).
SOURCE_ARM_DH = np.array(
    [
        [np.pi / 2, 0.0, 0.10],
        [-np.pi / 2, 0.0, 0.0],
        [np.pi / 2, 0.06, 0.45],
        [-np.pi / 2, -0.06, 0.0],
        [np.pi / 2, 0.0, 0.40],
        [-np.pi / 2, 0.0, 0.0],
        [np.pi / 2, 0.0, 0.10],
    ]
)
SOURCE_ARM_JOINT_LIMITS = np.array(
    [[-2.5, 2.5], [-2, 2], [-2.5, 2.5], [-0.9, 2.8], [-2, 2], [-1.5, 1.5], [-2.5, 2.5]]
)
SOURCE_ARM_TORQUE_LIMITS = np.array([120.0, 120.0, 60.0, 60.0, 15.0, 15.0, 5.0])

_LINK_RGBA = (0.75, 0.75, 0.78, 1.0)
_JOINT_RGBA = (0.25, 0.25, 0.28, 1.0)


def _rx_quat(alpha: float) -> list[float]:
    return [float(np.cos(alpha / 2)), float(np.sin(alpha / 2)), 0.0, 0.0]


def _visual(body, **kw) -> None:
    """A geom that is seen but neither collides nor adds mass (unless ``mass`` is given)."""
    kw.setdefault("mass", 0.0)
    body.add_geom(contype=0, conaffinity=0, group=1, **kw)


def _per_joint(value, name: str, n: int) -> np.ndarray:
    """A non-negative scalar or per-joint vector of shape (n,), broadcast to (n,)."""
    arr = check_array_arg(value, name, ndim=(0, 1))
    if arr.ndim == 1 and arr.shape[0] != n:
        raise ValueError(f"{name} must be a number or have shape ({n},); got shape {arr.shape}.")
    if np.any(arr < 0):
        raise ValueError(f"{name} must be non-negative; got {value!r}.")
    return np.broadcast_to(arr, (n,))


def arm_spec(
    dh,
    joint_limits,
    torque_limits,
    *,
    name: str = "arm",
    inertials=None,
    damping=0.0,
    armature=0.0,
    frictionloss: float = 0.0,
    link_radius: float = 0.04,
    link_density: float = 2700.0,
    timestep: float = 0.002,
):
    """An ``MjSpec`` of a serial arm of hinge joints given by a standard DH table.

    Body ``link{j}`` (j = 1..n) carries hinge ``joint{j}`` about its z axis; its frame is DH
    frame ``j - 1`` turned by the joint angle.  The site ``ee`` is the DH flange.  Each joint
    has a torque actuator ``motor{j}`` limited to ``±torque_limits[j]``.

    Parameters
    ----------
    dh : array-like of shape (n_links, 3)
        ``(alpha, a, d)`` per joint (rad, m).
    joint_limits : array-like of shape (n_links, 2)
        Joint ranges (rad).
    torque_limits : array-like of shape (n_links,)
        Actuator torque limits (N m).
    name : str
        Model name.
    inertials : list of (mass, com (3,), fullinertia (6,)) or None
        Explicit inertial properties per link; ``None`` lets MuJoCo compute them from the
        link capsules at ``link_density``.
    damping, armature : float or array-like of shape (n_links,)
        Joint viscous damping (N m s/rad) and armature (kg m^2).
    frictionloss : float
        Dry joint friction (N m).
    link_radius : float
        Radius of the link capsules (m).
    link_density : float
        Density used when ``inertials`` is None (kg/m^3).
    timestep : float
        Simulation step (s).

    Returns
    -------
    spec : mujoco.MjSpec
    """
    import mujoco

    # a DH entry beyond 1e3 (a kilometre, a thousand radians) is a unit mistake, and
    # MuJoCo would fail inside with a message of its own
    dh = check_array_arg(dh, "dh", ndim=2, max_abs=1e3)
    n = dh.shape[0]
    if dh.shape[1] != 3:
        raise ValueError(f"dh must have shape (n_links, 3); got {dh.shape}.")
    limits = check_array_arg(joint_limits, "joint_limits", shape=(n, 2))
    if not np.all(limits[:, 0] < limits[:, 1]):
        raise ValueError("joint_limits must have lower < upper in every row.")
    tau = check_array_arg(torque_limits, "torque_limits", shape=(n,))
    if not np.all(tau > 0):
        raise ValueError("torque_limits must be positive.")
    damping = _per_joint(damping, "damping", n)
    armature = _per_joint(armature, "armature", n)
    frictionloss = check_scalar_arg(frictionloss, "frictionloss", low=0.0)
    link_radius = check_scalar_arg(link_radius, "link_radius", low=0.0, include_low=False)
    link_density = check_scalar_arg(link_density, "link_density", low=0.0, include_low=False)
    timestep = check_scalar_arg(timestep, "timestep", low=0.0, include_low=False)
    if inertials is not None and len(inertials) != n:
        raise ValueError(f"inertials must give {n} links; got {len(inertials)}.")

    spec = mujoco.MjSpec()
    spec.modelname = name
    spec.compiler.degree = False
    spec.option.timestep = timestep
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.worldbody.add_light(pos=[0.6, -1.0, 2.5], dir=[-0.3, 0.5, -1.0], diffuse=[0.8] * 3)
    spec.worldbody.add_geom(
        name="floor",
        type=mujoco.mjtGeom.mjGEOM_PLANE,
        size=[1.5, 1.5, 0.05],
        pos=[0.0, 0.0, -0.9],
        rgba=[0.85, 0.87, 0.9, 1.0],
        contype=0,
        conaffinity=0,
    )
    _visual(
        spec.worldbody,
        type=mujoco.mjtGeom.mjGEOM_CYLINDER,
        size=[0.08, 0.45, 0.0],
        pos=[0.0, 0.0, -0.45],
        rgba=list(_JOINT_RGBA),
    )
    parent = spec.worldbody
    pos, quat = [0.0, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0]
    for j in range(n):
        alpha, a, d = dh[j]
        body = parent.add_body(name=f"link{j + 1}", pos=pos, quat=quat)
        if inertials is not None:
            mass, com, full = inertials[j]
            body.explicitinertial = True
            body.mass = float(mass)
            body.ipos = list(com)
            body.fullinertia = list(full)
        body.add_joint(
            name=f"joint{j + 1}",
            type=mujoco.mjtJoint.mjJNT_HINGE,
            axis=[0.0, 0.0, 1.0],
            range=list(limits[j]),
            limited=mujoco.mjtLimited.mjLIMITED_TRUE,
            damping=float(damping[j]),
            armature=float(armature[j]),
            frictionloss=frictionloss,
        )
        mass_kw = {"mass": 0.0} if inertials is not None else {"density": link_density}
        _add_link_geoms(body, a, d, link_radius, j, mass_kw)
        pos, quat = [float(a), 0.0, float(d)], _rx_quat(alpha)
        parent = body
    parent.add_site(name="ee", pos=pos, quat=quat, size=[0.01, 0, 0], rgba=[0.9, 0.2, 0.2, 1])
    for j in range(n):
        spec.add_actuator(
            name=f"motor{j + 1}",
            target=f"joint{j + 1}",
            trntype=mujoco.mjtTrn.mjTRN_JOINT,
            ctrllimited=mujoco.mjtLimited.mjLIMITED_TRUE,
            ctrlrange=[-float(tau[j]), float(tau[j])],
            gear=[1.0, 0, 0, 0, 0, 0],
        )
    return spec


def _add_link_geoms(body, a: float, d: float, radius: float, j: int, mass_kw: dict) -> None:
    import mujoco

    r = radius * (0.75 if j >= 4 else 1.0)  # the wrist is slimmer
    # joint housing
    body.add_geom(
        type=mujoco.mjtGeom.mjGEOM_SPHERE,
        size=[1.15 * r, 0, 0],
        rgba=list(_JOINT_RGBA),
        contype=0,
        conaffinity=0,
        group=1,
        **mass_kw,
    )
    length = float(np.hypot(a, d))
    if length > 1e-9:
        body.add_geom(
            type=mujoco.mjtGeom.mjGEOM_CAPSULE,
            fromto=[0.0, 0.0, 0.0, float(a), 0.0, float(d)],
            size=[r, 0, 0],
            rgba=list(_LINK_RGBA),
            contype=0,
            conaffinity=0,
            group=1,
            **mass_kw,
        )


def _add_ball(
    spec,
    kind: str,
    string_length: float,
    ball_mass: float,
    ball_radius: float,
    n_segments: int,
    ball_damping: float,
) -> None:
    import mujoco

    ee_body = spec.body(f"link{len(spec.joints)}")
    if kind == "tendon":
        ball = spec.worldbody.add_body(name="ball", pos=[0.0, 0.0, -1.0])
        ball.add_freejoint(name="ball_free")
        # air drag, linear (our choice): the free joint's damping acts on world velocities
        spec.joints[-1].damping = [ball_damping, 0.0, 0.0]
        ball.add_geom(
            name="ball_geom",
            type=mujoco.mjtGeom.mjGEOM_SPHERE,
            size=[ball_radius, 0, 0],
            mass=ball_mass,
            rgba=[0.95, 0.55, 0.1, 1.0],
            contype=0,
            conaffinity=0,
        )
        ball.add_site(name="ball_site", size=[0.005, 0, 0])
        tendon = spec.add_tendon(
            name="string",
            limited=mujoco.mjtLimited.mjLIMITED_TRUE,
            range=[0.0, string_length],
            width=0.003,
            rgba=[0.2, 0.2, 0.2, 1.0],
            # a stiff limit: two time steps, critically damped
            solref_limit=[2 * spec.option.timestep, 1.0],
            solimp_limit=[0.99, 0.999, 0.001, 0.5, 2.0],
        )
        tendon.wrap_site("ee")
        tendon.wrap_site("ball_site")
        return
    # a chain of capsules hanging from the flange, each segment with a ball joint
    seg = string_length / n_segments
    site = spec.site("ee")
    parent = ee_body.add_body(name="string0", pos=list(site.pos), quat=list(site.quat))
    # the chain hangs along the flange's z axis at the start; reset turns it downwards
    for i in range(n_segments):
        body = parent if i == 0 else parent.add_body(name=f"string{i}", pos=[0.0, 0.0, seg])
        body.add_joint(
            name=f"string_joint{i}",
            type=mujoco.mjtJoint.mjJNT_BALL,
            damping=1e-6,
            armature=1e-6,
        )
        body.add_geom(
            type=mujoco.mjtGeom.mjGEOM_CAPSULE,
            fromto=[0.0, 0.0, 0.0, 0.0, 0.0, seg],
            size=[0.002, 0, 0],
            mass=1e-3 / n_segments,
            rgba=[0.2, 0.2, 0.2, 1.0],
            contype=0,
            conaffinity=0,
        )
        parent = body
    end = parent.add_body(name="ball", pos=[0.0, 0.0, seg])
    end.add_geom(
        name="ball_geom",
        type=mujoco.mjtGeom.mjGEOM_SPHERE,
        size=[ball_radius, 0, 0],
        mass=ball_mass,
        rgba=[0.95, 0.55, 0.1, 1.0],
        contype=0,
        conaffinity=0,
    )
    end.add_site(name="ball_site", size=[0.005, 0, 0])


def wam_spec(
    *,
    ball: str | None = None,
    string_length: float = 0.20,
    ball_mass: float = 0.1,
    ball_radius: float = 0.025,
    n_segments: int = 10,
    ball_damping: float = 0.02,
    timestep: float = 0.002,
):
    """The dynamic 7-DoF Barrett WAM, optionally with a ball on a string at the flange.

    Parameters
    ----------
    ball : {None, "tendon", "chain"}, default=None
        ``"tendon"``: a free ball held by a length-limited spatial tendon (the string can go
        slack); ``"chain"``: a chain of ``n_segments`` capsules with ball joints.
    string_length : float, default=0.20
        String length (m), the report's 20 cm.
    ball_mass, ball_radius : float
        The ball (kg, m); the report does not give them.
    n_segments : int, default=10
        Segments of the ``"chain"`` string.
    ball_damping : float, default=0.02
        Linear air drag on the free ball (N s/m; ``"tendon"`` only), our choice: a damping
        ratio of about 0.014 for the 20 cm pendulum, so a swing decays over some seconds.
    timestep : float, default=0.002
        Simulation step (s): the 500 Hz control rate.

    Returns
    -------
    spec : mujoco.MjSpec
        Joints ``joint1..joint7`` (qpos 0..6), actuators ``motor1..motor7``, site ``ee``;
        with a ball, body ``ball`` and site ``ball_site`` (and tendon ``string``).
    """
    kind = None if ball is None else check_option(ball, "ball", ("tendon", "chain"))
    string_length = check_scalar_arg(string_length, "string_length", low=0.0, include_low=False)
    ball_mass = check_scalar_arg(ball_mass, "ball_mass", low=0.0, include_low=False)
    ball_radius = check_scalar_arg(ball_radius, "ball_radius", low=0.0, include_low=False)
    n_segments = check_int_arg(n_segments, "n_segments", low=1)
    ball_damping = check_scalar_arg(ball_damping, "ball_damping", low=0.0)
    spec = arm_spec(
        WAM_DH,
        WAM_JOINT_LIMITS,
        WAM_TORQUE_LIMITS,
        name="barrett_wam" if kind is None else f"barrett_wam_ball_{kind}",
        inertials=WAM_INERTIALS,
        damping=WAM_DAMPING,
        armature=WAM_ARMATURE,
        frictionloss=WAM_FRICTION_LOSS,
        link_radius=0.045,
        timestep=timestep,
    )
    if kind is not None:
        _add_ball(spec, kind, string_length, ball_mass, ball_radius, n_segments, ball_damping)
    return spec


def source_arm_spec(*, timestep: float = 0.002):
    """The 7-DoF stand-in for the report's Sarcos Master arm (transfer source, §3.4).

    A different geometry from the WAM (:data:`SOURCE_ARM_DH`), masses and inertias from
    aluminium capsule links, viscous damping 0.5 N m s/rad, armature 0.02 kg m^2.

    Returns
    -------
    spec : mujoco.MjSpec
    """
    return arm_spec(
        SOURCE_ARM_DH,
        SOURCE_ARM_JOINT_LIMITS,
        SOURCE_ARM_TORQUE_LIMITS,
        name="source_arm",
        damping=0.5,
        armature=0.02,
        frictionloss=0.05,
        link_radius=0.035,
        timestep=timestep,
    )
