"""Checked public calls and unchecked hot paths of npml.sim (issue 10 §5).

The per-tick public calls (kinematics, controllers, inverse kinematics, the physics step,
the on-line learner) validate their arguments; the control loop calls their unchecked
internal versions so that its speed does not change.  Here: the loop really takes the
unchecked path, the two paths give identical answers, and the refusals name the argument.
The battery of ``tests/test_bad_inputs.py`` sweeps the bad values themselves.
"""

import numpy as np
import pytest

pytest.importorskip("npml.sim")

from npml.sim import (
    ArmSimulation,
    ComputedTorqueController,
    ConicalPendulumModel,
    DampedLeastSquaresIK,
    HangingBallModel,
    KinematicModel,
    OnlineForwardLearner,
    PDController,
    TaskReference,
    joint_jerk,
    make_simulation,
    motor_babbling,
    track,
    wam_spec,
)

HOME = np.array([0.0, 0.25, 0.0, 2.25, 0.0, -0.8, 0.0])


@pytest.fixture(scope="module")
def kin():
    return KinematicModel(wam_spec().compile())


class _Recorder:
    def __init__(self):
        self.n = 0

    def partial_fit(self, X, Q):
        self.n += len(X)
        return self


def _refuse(*args, **kwargs):
    raise AssertionError("the loop called a checked public method")


@pytest.mark.parametrize("controller", ["ct", "pd"])
def test_the_loop_takes_the_unchecked_paths(kin, monkeypatch, controller):
    # every checked public per-tick call fails: track and motor_babbling must not use them
    for cls, name in [
        (KinematicModel, "position_and_jacobian"),
        (KinematicModel, "inverse_dynamics"),
        (KinematicModel, "gravity"),
        (KinematicModel, "jacobian"),
        (HangingBallModel, "position_and_jacobian"),
        (DampedLeastSquaresIK, "solve"),
        (ComputedTorqueController, "__call__"),
        (PDController, "__call__"),
        (ArmSimulation, "step"),
        (OnlineForwardLearner, "__call__"),
    ]:
        monkeypatch.setattr(cls, name, _refuse)
    ctrl = ComputedTorqueController(kin) if controller == "ct" else PDController(kin)
    sim = make_simulation(ball="tendon")
    sim.reset(HOME)
    ik = DampedLeastSquaresIK(HangingBallModel(kin), active_joints=[0, 1, 2, 3])
    ref = TaskReference("circle", period=8.0, centre=(0.45, 0.0, 0.1), ramp_in=0.2)
    learner = OnlineForwardLearner(_Recorder(), sample_every=5, fit_every=10)
    log = track(sim, ik, ctrl, ref.position, 0.2, ik_every=2, on_tick=learner)
    assert log.t.size == 100 and learner.model.n == 10
    assert np.all(np.isfinite(log.ee))
    sim.reset(HOME)
    X, Q = motor_babbling(sim, ctrl, 0.1, rng=np.random.default_rng(0), hold=0.05)
    assert X.shape == (10, 3) and np.all(np.isfinite(Q))


def test_checked_and_unchecked_paths_agree(kin):
    rng = np.random.default_rng(1)
    lim = kin.joint_limits
    ball = ConicalPendulumModel(kin, (0.45, 0.0, 0.1), 2 * np.pi / 0.62)
    ct, pd = ComputedTorqueController(kin), PDController(kin)
    ik = DampedLeastSquaresIK(kin, home=HOME)
    for _ in range(5):
        q, qd, q_des, qd_des = (rng.uniform(lim[:, 0], lim[:, 1]) for _ in range(4))
        for public, private in [
            (kin.position_and_jacobian(q), kin._position_and_jacobian(q)),
            (ball.position_and_jacobian(q), ball._position_and_jacobian(q)),
            ((kin.gravity(q),), (kin._gravity(q),)),
            ((kin.inverse_dynamics(q, qd, q_des),), (kin._inverse_dynamics(q, qd, q_des),)),
            ((ct(q, qd, q_des, qd_des),), (ct._torques(q, qd, q_des, qd_des),)),
            ((pd(q, qd, q_des, qd_des),), (pd._torques(q, qd, q_des, qd_des),)),
        ]:
            for a, b in zip(public, private, strict=True):
                np.testing.assert_array_equal(a, b)
        x = kin.forward_kinematics(q_des)
        np.testing.assert_array_equal(ik.solve(x, q), ik._solve(x, q))
        # public calls accept lists (converted), the answer is the same
        np.testing.assert_array_equal(ik.solve(list(x), list(q)), ik._solve(x, q))
    # stepping: the same torques through step and _step give the same state
    a, b = make_simulation(), make_simulation()
    a.reset(HOME)
    b.reset(HOME)
    tau = kin.gravity(HOME) + 0.5
    a.step(tau, n_steps=3)
    b._step(tau, 3)
    np.testing.assert_array_equal(a.data.qpos, b.data.qpos)


@pytest.mark.parametrize(
    ("call", "message"),
    [
        (lambda k: PDController(k)(np.full(7, np.nan), HOME, HOME, HOME), r"^q contains NaN"),
        (lambda k: ComputedTorqueController(k)(HOME, HOME, HOME[:6], HOME), r"^q_des must"),
        (lambda k: ComputedTorqueController(k)(HOME, HOME, HOME, HOME, "a"), r"^qdd_des"),
        (lambda k: k.inverse_dynamics(HOME, HOME, HOME[None]), r"^qdd must"),
        (lambda k: k.forward_kinematics(np.ones((2, 6))), r"^q must hold 7"),
        (lambda k: DampedLeastSquaresIK(k).solve([0.4, 0.0], HOME), r"^x must have shape"),
        (lambda k: DampedLeastSquaresIK(k, damping=0.0), r"^damping must be"),
        (lambda k: DampedLeastSquaresIK(k, home=HOME[:4]), r"^home must have shape"),
        (lambda k: make_simulation().step([0.0] * 7, n_steps=0), r"^n_steps must"),
        (lambda k: make_simulation().step(np.full(7, np.inf)), r"^tau contains NaN or inf"),
        (lambda k: TaskReference().position(float("nan")), r"^t must be a finite time"),
        (lambda k: TaskReference().velocity([[0.0]]), r"^t must be 0-D or 1-D"),
        (lambda k: joint_jerk(np.ones(5), 0.01), r"^Q must be 2-D"),
        (lambda k: joint_jerk(np.ones((5, 2)), 0.0), r"^dt must be"),
    ],
    ids=[
        "pd-nan",
        "ct-short",
        "ct-qdd-string",
        "id-ndim",
        "fk-joints",
        "dls-x",
        "dls-damping0",
        "dls-home",
        "step-n0",
        "step-inf",
        "ref-nan",
        "ref-2d",
        "jerk-1d",
        "jerk-dt",
    ],
)
def test_refusals_name_the_argument(kin, call, message):
    with pytest.raises(ValueError, match=message):
        call(kin)


def test_joint_jerk_is_exact_and_does_not_overflow():
    rng = np.random.default_rng(0)
    Q = np.cumsum(rng.normal(size=(50, 3)), axis=0)
    dt = 0.01
    # oracle: the third finite difference written out term by term
    d3 = (Q[3:] - 3 * Q[2:-1] + 3 * Q[1:-2] - Q[:-3]) / dt**3
    want = np.sqrt(np.mean(np.sum(d3**2, axis=1)))
    assert joint_jerk(Q, dt) == pytest.approx(want, rel=1e-12)
    # squares of 1e290 overflow; the scaled sum does not, and the jerk is homogeneous
    assert joint_jerk(Q * 1e290, dt) == pytest.approx(1e290 * want, rel=1e-12)
    assert joint_jerk(Q[:3], dt) == 0.0
    with pytest.raises(ValueError, match="overflows"):
        joint_jerk(Q * 1e300, 1e-6)


def test_summary_start_after_the_run_names_start(kin):
    sim = make_simulation()
    sim.reset(HOME)
    ref = TaskReference("circle", centre=(0.45, 0.0, 0.3))
    log = track(sim, DampedLeastSquaresIK(kin), PDController(kin), ref.position, 0.02)
    assert np.isfinite(log.summary(start=0.01)["rms_mm"])
    with pytest.raises(ValueError, match=r"start=5\.0 is after the last record"):
        log.summary(start=5.0)
    with pytest.raises(ValueError, match="start must be"):
        log.errors_mm(start=-1.0)


def test_env_step_names_the_action():
    gym = pytest.importorskip("gymnasium")
    from npml.envs import register_environments

    register_environments()
    env = gym.make("npml/WAMReach-v0")
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"^action contains NaN"):
        env.unwrapped.step(np.full(7, np.nan))
    with pytest.raises(ValueError, match=r"^action must have shape \(7,\)"):
        env.unwrapped.step(np.zeros(6))
    obs, reward, *_ = env.unwrapped.step(np.zeros(7, dtype=np.float32))
    assert np.all(np.isfinite(obs)) and np.isfinite(reward)
    env.close()


@pytest.mark.parametrize("cls", [ComputedTorqueController, PDController])
@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_controllers_refuse_a_bad_entry_of_any_joint_by_name(kin, cls, bad):
    # every joint and every argument is caught and named, also where a zero gain would
    # hide the entry from the torques
    ctrl = cls(kin, kp=np.r_[100.0, 0.0, 100.0, 100.0, 10.0, 10.0, 0.0], kd=0.0)
    names = ["q", "qd", "q_des", "qd_des", "qdd_des"]
    for i, name in enumerate(names):
        for j in range(7):
            args = [HOME.copy(), np.zeros(7), HOME.copy(), np.zeros(7), np.zeros(7)]
            args[i][j] = bad
            with pytest.raises(ValueError, match=rf"^{name} contains NaN"):
                ctrl(*args)
    # huge but finite entries are valid input: no RuntimeWarning from the fast check
    assert ctrl(HOME * 1e200, np.zeros(7), HOME * 1e200, np.zeros(7)).shape == (7,)
