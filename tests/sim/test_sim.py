"""The MuJoCo models, the string, the controllers and the control loop."""

import numpy as np
import pytest

sim_pkg = pytest.importorskip("npml.sim")

from npml.robotics import BarrettWAM, DHArm, circle, figure_eight, trefoil_knot  # noqa: E402
from npml.sim import (  # noqa: E402
    SOURCE_ARM_DH,
    SOURCE_ARM_JOINT_LIMITS,
    WAM_TORQUE_LIMITS,
    ArmSimulation,
    ComputedTorqueController,
    DampedLeastSquaresIK,
    KinematicModel,
    PDController,
    TaskReference,
    arm_spec,
    make_simulation,
    motor_babbling,
    track,
    wam_spec,
)

HOME = np.array([0.0, 0.25, 0.0, 2.25, 0.0, -0.8, 0.0])


@pytest.fixture(scope="module")
def wam_model():
    return KinematicModel(wam_spec().compile())


def test_wam_kinematics_match_the_dh_oracle(wam_model):
    wam = BarrettWAM()
    rng = np.random.default_rng(0)
    Q = rng.uniform(wam.joint_limits[:, 0], wam.joint_limits[:, 1], size=(40, 7))
    np.testing.assert_allclose(
        wam_model.forward_kinematics(Q), wam.forward_kinematics(Q), atol=1e-12
    )
    for q in Q[:10]:
        np.testing.assert_allclose(wam_model.jacobian(q), wam.jacobian(q)[0], atol=1e-12)


def test_simulation_readings_are_fresh_after_a_step():
    # after every step the flange position belongs to the new joint angles (no stale mj_step)
    sim = make_simulation()
    sim.reset(HOME)
    wam = BarrettWAM()
    for _ in range(50):
        sim.step(np.full(7, 5.0))
        np.testing.assert_allclose(sim.ee_position(), wam.forward_kinematics(sim.q)[0], atol=1e-12)
        np.testing.assert_allclose(sim.ee_jacobian(), wam.jacobian(sim.q)[0], atol=1e-12)


def test_source_arm_kinematics_match_its_dh_table():
    arm = DHArm(SOURCE_ARM_DH, SOURCE_ARM_JOINT_LIMITS)
    km = KinematicModel(make_simulation("source").model)
    rng = np.random.default_rng(1)
    Q = rng.uniform(-1, 1, size=(20, 7))
    np.testing.assert_allclose(km.forward_kinematics(Q), arm.forward_kinematics(Q), atol=1e-12)


def test_wam_model_carries_the_published_masses_limits_and_torques():
    m = wam_spec().compile()
    # SimuRLacra's per-link masses (kg)
    masses = [10.76768767, 3.87493756, 1.80228141, 2.40016804, 0.12376019, 0.41797364, 0.06864753]
    np.testing.assert_allclose(m.body_mass[1:], masses, rtol=1e-12)
    np.testing.assert_allclose(m.actuator_ctrlrange[:, 1], WAM_TORQUE_LIMITS)
    np.testing.assert_allclose(m.jnt_range, BarrettWAM.JOINT_LIMITS)
    # torques are clipped to the limits
    sim = ArmSimulation(m)
    sim.step(np.full(7, 1e6))
    np.testing.assert_allclose(sim.data.ctrl, WAM_TORQUE_LIMITS)
    np.testing.assert_allclose(sim.data.actuator_force, WAM_TORQUE_LIMITS)


def test_inverse_dynamics_against_mujocos_forward_dynamics():
    import mujoco

    spec = arm_spec(
        sim_pkg.WAM_DH,
        BarrettWAM.JOINT_LIMITS,
        np.full(7, 1e4),
        inertials=sim_pkg.WAM_INERTIALS,
        damping=0.3,
        armature=0.01,
    )
    m = spec.compile()
    km = KinematicModel(m)
    d = mujoco.MjData(m)
    rng = np.random.default_rng(2)
    for _ in range(5):
        q, qd, a = HOME + rng.normal(0, 0.2, 7), rng.normal(0, 1, 7), rng.normal(0, 3, 7)
        tau = km.inverse_dynamics(q, qd, a)
        d.qpos[:], d.qvel[:], d.ctrl[:] = q, qd, tau
        mujoco.mj_forward(m, d)
        np.testing.assert_allclose(d.qacc, a, atol=1e-8)


@pytest.mark.parametrize("kind", ["tendon", "chain"])
def test_ball_on_a_string_swings_with_the_pendulum_period(kind, wam_model):
    sim = make_simulation(ball=kind)
    sim.reset(HOME)
    # hold the arm still and give the ball a small sideways push
    adr = sim.model.jnt_dofadr[7]
    sim.data.qvel[adr] = 0.05
    ctrl = ComputedTorqueController(wam_model)
    xs, ts = [], []
    for _ in range(2500):
        sim.step(ctrl(sim.q, sim.qd, HOME, np.zeros(7)))
        rel = sim.ball_position() - sim.ee_position()
        xs.append(
            rel[0] if kind == "tendon" else np.linalg.norm(rel[:2]) * np.sign(rel[0] + rel[1])
        )
        ts.append(sim.time)
        assert sim.string_length() <= 0.20 + 1e-3  # never longer than the string
    xs, ts = np.array(xs), np.array(ts)
    up = np.where((xs[:-1] < 0) & (xs[1:] >= 0))[0]
    period = np.median(np.diff(ts[up]))
    expected = 2 * np.pi * np.sqrt(0.20 / 9.81)
    assert period == pytest.approx(expected, rel=0.02)


def test_string_goes_slack_when_the_ball_is_thrown_up():
    sim = make_simulation(ball="tendon")
    sim.reset(HOME)
    adr = sim.model.jnt_dofadr[7]
    sim.data.qvel[adr + 2] = 1.5  # upwards
    lengths = []
    ctrl = PDController(KinematicModel(wam_spec().compile()))
    for _ in range(200):
        sim.step(ctrl(sim.q, sim.qd, HOME, np.zeros(7)))
        lengths.append(sim.string_length())
    assert min(lengths) < 0.15  # slack: the ball flew towards the flange
    assert max(lengths) <= 0.20 + 2e-3


def test_reference_matches_the_sampled_curves():
    n = 50
    t = np.arange(n) * 4.0 / n
    np.testing.assert_allclose(
        TaskReference("figure_eight", period=4.0).position(t), figure_eight(n), atol=1e-12
    )
    np.testing.assert_allclose(
        TaskReference("circle", period=4.0).position(t), circle(n), atol=1e-12
    )
    np.testing.assert_allclose(
        TaskReference("trefoil", period=4.0).position(t), trefoil_knot(n), atol=1e-12
    )
    ref = TaskReference("trefoil", period=2.0)
    h = 1e-6
    fd = (ref.position(0.3 + h) - ref.position(0.3 - h)) / (2 * h)
    np.testing.assert_allclose(ref.velocity(0.3), fd, atol=1e-6)


@pytest.mark.parametrize("controller", ["ct", "pd"])
def test_analytical_controller_tracks_the_figure_eight(controller, wam_model):
    ref = TaskReference("figure_eight", period=4.0)
    wam = BarrettWAM()
    from npml.robotics import analytic_ik

    q0 = analytic_ik(wam, ref.position(0.0)[None], HOME, n_steps=300)[0]
    sim = make_simulation()
    sim.reset(q0)
    ctrl = ComputedTorqueController(wam_model) if controller == "ct" else PDController(wam_model)
    log = track(sim, DampedLeastSquaresIK(wam_model), ctrl, ref.position, 4.0)
    s = log.summary(start=0.5)
    assert s["rms_mm"] < 1.0 and s["max_mm"] < 2.0
    assert s["max_joint_step_rad"] < 1e-3


def test_babbling_moves_every_joint_inside_the_box(wam_model):
    sim = make_simulation()
    sim.reset(HOME)
    X, Q = motor_babbling(
        sim,
        ComputedTorqueController(wam_model),
        5.0,
        rng=np.random.default_rng(0),
        spread=0.3,
        mode="targets",
    )
    assert X.shape == (500, 3) and Q.shape == (500, 7)
    assert np.all(Q.std(0) > 0.03)
    assert np.all(np.abs(Q - HOME) < 0.3 + 0.05)
    np.testing.assert_allclose(X, BarrettWAM().forward_kinematics(Q), atol=1e-12)
    sim.reset(HOME)
    _, Qw = motor_babbling(
        sim, PDController(wam_model), 2.0, rng=np.random.default_rng(0), mode="walk"
    )
    assert np.all(np.ptp(Qw, axis=0) > 0.01)


def test_bad_arguments_are_refused():
    with pytest.raises(ValueError, match="ball"):
        wam_spec(ball="rope")
    with pytest.raises(ValueError, match="string_length"):
        wam_spec(ball="tendon", string_length=-1)
    with pytest.raises(ValueError, match="shape"):
        TaskReference("square")
    with pytest.raises(ValueError, match="period"):
        TaskReference(period=0)
    sim = make_simulation()
    with pytest.raises(ValueError, match="q"):
        sim.reset(np.zeros(3))
    with pytest.raises(ValueError, match="arm"):
        make_simulation("sarcos")
    with pytest.raises(AttributeError, match="ball"):
        sim.ball_position()
