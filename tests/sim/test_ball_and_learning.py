"""The exact ball models (oracles of Figure 3), ramped references, the generalised local
inversion, the decimated loop and the on-line learner, each against an independent check."""

import numpy as np
import pytest

pytest.importorskip("npml.sim")

from sklearn.gaussian_process.kernels import RBF
from sklearn.gaussian_process.kernels import ConstantKernel as C

from npml.gaussian_process import SparseOnlineGPRegressor
from npml.robotics import BarrettWAM, ForwardModelIK
from npml.sim import (
    ComputedTorqueController,
    ConicalPendulumModel,
    DampedLeastSquaresIK,
    HangingBallModel,
    KinematicModel,
    OnlineForwardLearner,
    TaskReference,
    conical_pendulum_orbit,
    make_simulation,
    prescribed_pivot_orbit,
    render_available,
    string_pivot,
    track,
    wam_spec,
)

HOME = np.array([0.0, 0.25, 0.0, 2.25, 0.0, -0.8, 0.0])
CENTRE = (0.45, 0.0, 0.10)
FAST = 2 * np.pi / 0.62


@pytest.fixture(scope="module")
def kin():
    return KinematicModel(wam_spec().compile())


# ------------------------------------------------------------------ steady orbits
@pytest.mark.parametrize(
    "radius, omega, drag", [(0.2, FAST, 0.02), (0.1, FAST, 0.2), (0.15, 3.0, 0.05)]
)
def test_orbit_satisfies_newtons_law_on_the_ball(radius, omega, drag):
    # independent check: string tension along (flange - ball), drag against the velocity,
    # gravity; the sum must be the centripetal force of the circle
    m, L, g = 0.1, 0.2, 9.81
    o = conical_pendulum_orbit(radius, omega, drag=drag, ball_mass=m)
    ball = np.array([radius, 0.0, 0.0])
    flange = np.array([o["flange_radial"], o["flange_ahead"], o["drop"]])
    d = flange - ball
    assert np.linalg.norm(d) == pytest.approx(L, rel=1e-12)  # the string is taut, 20 cm
    tension = m * g * L / o["drop"]  # its vertical part carries the weight
    force = tension * d / L + np.array([0.0, -drag * omega * radius, -m * g])
    np.testing.assert_allclose(force, [-m * omega**2 * radius, 0.0, 0.0], atol=1e-12)


def test_orbit_branches_and_the_fold():
    # slow: one branch, the ball hangs under the flange
    o = conical_pendulum_orbit(0.2, 2 * np.pi / 24)
    assert o["branch"] == "only" and np.isnan(o["fold_radius"])
    assert o["flange_radius"] == pytest.approx(0.2, rel=2e-3) and o["drop"] == pytest.approx(
        0.2, rel=1e-3
    )
    # fast: the far-side branch has a fold where the flange radius is extreme (drag-free)
    s = np.linspace(1e-3, 0.17, 20001)
    rho = np.array([conical_pendulum_orbit(r, FAST, drag=0.0)["flange_radius"] for r in s])
    fold = conical_pendulum_orbit(0.1, FAST, drag=0.0)["fold_radius"]
    assert s[np.argmin(rho)] == pytest.approx(fold, abs=2e-4)
    assert conical_pendulum_orbit(0.05, FAST)["branch"] == "inner"
    assert conical_pendulum_orbit(0.10, FAST)["branch"] == "middle"
    assert conical_pendulum_orbit(0.20, FAST)["branch"] == "outer"
    with pytest.raises(ValueError, match="ball_radius"):
        conical_pendulum_orbit(-0.1, FAST)


def test_prescribed_pivot_shows_the_saddle_and_the_stable_orbit():
    # the simulator itself is the oracle: driven exactly along the steady flange circle,
    # the ball stays on the outer orbit and leaves the middle one
    stable = prescribed_pivot_orbit(0.20, 0.62, 12.0)
    saddle = prescribed_pivot_orbit(0.10, 0.62, 12.0)
    assert stable["error"][-1] < 0.01
    assert saddle["error"][-1] > 0.03 and saddle["radius"][-1] < 0.08


@pytest.mark.parametrize(
    "radius, omega, drag",
    [(0.2, FAST, 0.02), (0.1, FAST, 0.2), (0.15, -3.0, 0.05), (0.2, 2 * np.pi / 24, 0.02)],
)
def test_string_pivot_on_a_circle_is_the_steady_flange_circle(radius, omega, drag):
    # independent: conical_pendulum_orbit's closed form (whose stability the MuJoCo run of
    # prescribed_pivot_orbit checks), the flange ahead of the ball along its motion
    th = np.linspace(0.0, 2 * np.pi, 7)
    e_r = np.stack([np.cos(th), np.sin(th), 0 * th], 1)
    e_t = np.sign(omega) * np.stack([-np.sin(th), np.cos(th), 0 * th], 1)
    b = radius * e_r
    p = string_pivot(b, abs(omega) * radius * e_t, -(omega**2) * b, drag=drag)
    o = conical_pendulum_orbit(radius, abs(omega), drag=drag)
    want = o["flange_radial"] * e_r + o["flange_ahead"] * e_t + [0.0, 0.0, o["drop"]]
    np.testing.assert_allclose(p, want, atol=1e-12)
    # one instant as a vector: the same row
    np.testing.assert_allclose(
        string_pivot(b[2], e_t[2], b[2], drag=drag),
        string_pivot(b[2:3], e_t[2:3], b[2:3], drag=drag)[0],
        rtol=1e-15,
    )


def test_string_pivot_is_newtons_law_on_the_ball():
    # the defining equation: a taut string of length L pulls along itself, m a = T u - m g
    # e_z - b v with T >= 0; for any motion, and vertical where no pull is wanted
    rng = np.random.default_rng(3)
    m, L, g, drag = 0.3, 0.5, 9.0, 0.06
    b, v, a = rng.normal(size=(3, 20, 3)) * [[[1.0]], [[2.0]], [[8.0]]]
    p = string_pivot(b, v, a, string_length=L, drag=drag, ball_mass=m, gravity=g)
    d = p - b
    np.testing.assert_allclose(np.linalg.norm(d, axis=1), L, rtol=1e-12)
    T = m * np.linalg.norm(a + drag / m * v + [0.0, 0.0, g], axis=1)  # the tension
    np.testing.assert_allclose(
        T[:, None] * d / L - m * g * np.array([0.0, 0.0, 1.0]) - drag * v, m * a, atol=1e-12
    )
    free = string_pivot(
        b, v, -drag / m * v - [0.0, 0.0, g], string_length=L, drag=drag, ball_mass=m, gravity=g
    )
    np.testing.assert_allclose(free, b + np.array([0.0, 0.0, L]), atol=1e-12)
    with pytest.raises(ValueError, match=r"^ball_velocity must"):
        string_pivot(b, v[:-1], a)
    with pytest.raises(ValueError, match=r"^ball_position must"):
        string_pivot(b[:, :2], v[:, :2], a[:, :2])


def test_string_pivot_drives_the_ball_along_a_prescribed_motion():
    # direct simulation: a mocap pivot moved by string_pivot along a wanted ball motion (an
    # ellipse, not a steady orbit: the string's tilt changes through each turn) moves the
    # MuJoCo ball along it
    import mujoco

    from npml.sim._models import _add_ball

    spec = mujoco.MjSpec()
    spec.option.timestep = 0.002
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.worldbody.add_body(name="link0", mocap=True).add_site(name="ee")
    _add_ball(spec, "tendon", 0.20, 0.1, 0.025, 1, 0.02)
    model = spec.compile()
    A, B, w = 0.15, 0.08, 6.0

    def motion(t):
        s, c = np.sin(w * t), np.cos(w * t)
        return (
            np.array([A * s, B * (1 - c), 0.0]),
            np.array([A * w * c, B * w * s, 0.0]),
            np.array([-A * w * w * s, B * w * w * c, 0.0]),
        )

    def worst_error(pivot):
        d = mujoco.MjData(model)
        b, v, _ = motion(0.0)
        d.qpos[:3], d.qpos[3:7], d.qvel[:3] = b, [1.0, 0.0, 0.0, 0.0], v
        d.mocap_pos[0] = pivot(*motion(0.0))
        mujoco.mj_forward(model, d)
        err = []
        for _ in range(1000):  # 2 s
            d.mocap_pos[0] = pivot(*motion(d.time + 0.002))
            mujoco.mj_step(model, d)
            err.append(np.linalg.norm(d.qpos[:3] - motion(d.time)[0]))
        return max(err)

    # mm on an ellipse 30 cm across at up to 0.9 m/s (a free swing of a few mm grows from
    # the tendon limit's compliance: nothing damps it but the drag); the pivot straight
    # above the wanted ball misses it by centimetres
    assert worst_error(string_pivot) < 0.01
    assert worst_error(lambda b, v, a: b + np.array([0.0, 0.0, 0.2])) > 0.05


# ------------------------------------------------------------------ exact ball models
def test_hanging_model_matches_the_ball_of_an_arm_at_rest(kin):
    sim = make_simulation(ball="tendon")
    q = HOME + np.array([0.2, -0.1, 0.1, 0.2, 0.0, 0.0, 0.0])
    sim.reset(q)
    ctrl = ComputedTorqueController(kin)
    for _ in range(500):
        sim.step(ctrl(sim.q, sim.qd, q, np.zeros(7)))
    x, J = HangingBallModel(kin).position_and_jacobian(sim.q)
    np.testing.assert_allclose(x, sim.ball_position(), atol=2e-3)
    np.testing.assert_allclose(J, kin.jacobian(sim.q), atol=1e-12)


@pytest.mark.parametrize("omega", [2 * np.pi / 24, FAST, -FAST])
def test_conical_model_jacobian_and_round_trip(kin, omega):
    model = ConicalPendulumModel(kin, CENTRE, omega)
    q = np.array([0.05, 0.3, 0.0, 2.0, 0.0, -0.8, 0.0])
    _, J = model.position_and_jacobian(q)
    p = kin.forward_kinematics(q)
    D = np.empty((3, 3))
    for i in range(3):
        e = np.zeros(3)
        e[i] = 1e-6
        D[:, i] = (model.ball_position(p + e) - model.ball_position(p - e)) / 2e-6
    np.testing.assert_allclose(J, D @ kin.jacobian(q), atol=1e-7)
    # round trip: the flange of the steady orbit of a ball at 20 cm gives that ball back
    o = conical_pendulum_orbit(0.2, abs(omega))
    flange = np.array(
        [CENTRE[0] + o["flange_radial"], np.sign(omega) * o["flange_ahead"], CENTRE[2] + o["drop"]]
    )
    np.testing.assert_allclose(
        model.ball_position(flange), [CENTRE[0] + 0.2, 0.0, CENTRE[2]], atol=1e-9
    )


def test_oracle_controller_keeps_the_ball_on_the_fast_circle(kin):
    ref = TaskReference(
        "circle",
        period=0.62,
        centre=CENTRE,
        size=0.2,
        ramp_in=3.0,
        start_period=24.0,
        speed_ramp=(4.0, 16.0),
    )
    model = ConicalPendulumModel(kin, CENTRE, 2 * np.pi / 24)

    def target(t):
        if np.ndim(t) == 0:
            model.angular_speed = float(ref.angular_speed(t))
        return ref.position(t)

    sim = make_simulation(ball="tendon")
    sim.reset(HOME)
    ik = DampedLeastSquaresIK(model, active_joints=[0, 1, 2, 3])
    log = track(sim, ik, ComputedTorqueController(kin), target, 30.0, ik_every=5, record_every=5)
    assert np.sqrt(np.mean(log.errors_mm("ball", start=24.0) ** 2)) < 10.0
    # the flange runs on the small steady circle (about 2 cm), the ball on the 20 cm one
    r = np.hypot(*(log.ee[log.t > 24.0][:, :2] - CENTRE[:2]).T)
    assert 0.01 < r.mean() < 0.035


# ------------------------------------------------------------------ references
def test_ramped_reference_velocity_and_phase():
    ref = TaskReference(
        "circle",
        period=0.62,
        centre=CENTRE,
        size=0.2,
        ramp_in=2.0,
        start_period=24.0,
        speed_ramp=(3.0, 9.0),
    )
    t = np.linspace(0.1, 12.0, 57)
    h = 1e-6
    np.testing.assert_allclose(
        ref.velocity(t), (ref.position(t + h) - ref.position(t - h)) / (2 * h), atol=1e-5
    )
    # the phase is the integral of the angular speed (trapezoid on a fine grid)
    grid = np.linspace(0.0, 12.0, 200001)
    w = ref.angular_speed(grid)
    integral = np.concatenate([[0.0], np.cumsum((w[1:] + w[:-1]) / 2 * np.diff(grid))])
    np.testing.assert_allclose(ref.phase(grid[::20000]), integral[::20000], atol=1e-6)
    assert ref.angular_speed(20.0) == pytest.approx(2 * np.pi / 0.62)
    assert ref.angular_speed(1.0) == pytest.approx(2 * np.pi / 24.0)
    np.testing.assert_allclose(ref.position(0.0), CENTRE, atol=1e-15)  # grows from the centre
    # the loop's scalar fast path is the vectorised curve
    for shape in ("figure_eight", "circle", "trefoil"):
        r = TaskReference(shape, period=3.0, ramp_in=2.0, start_period=10.0, speed_ramp=(1, 4))
        for ti in (0.0, 0.5, 1.7, 3.9, 7.2):
            np.testing.assert_allclose(r.position(ti), r.position(np.array([ti]))[0], atol=1e-14)
    with pytest.raises(ValueError, match="together"):
        TaskReference("circle", start_period=24.0)
    with pytest.raises(ValueError, match="speed_ramp"):
        TaskReference("circle", start_period=24.0, speed_ramp=(5.0, 1.0))


# ------------------------------------------------------------------ local inversion
def test_damped_least_squares_step_is_the_regularised_least_squares_solution(kin):
    q0 = HOME + 0.05
    x = kin.forward_kinematics(q0) + np.array([0.01, -0.02, 0.015])
    act = [0, 1, 2, 3]
    lam, w = 0.05, 0.2
    ik = DampedLeastSquaresIK(kin, damping=lam, posture_weight=w, n_iter=2, active_joints=act)
    q = ik.solve(x, q0)
    np.testing.assert_array_equal(q[4:], q0[4:])  # the wrist is held
    # oracle: the second step by stacked least squares (lstsq), from the first step's answer
    q1 = q0.copy()
    p, J = kin.position_and_jacobian(q0)
    q1[act] += np.linalg.lstsq(
        np.vstack([J[:, act], lam * np.eye(4), w * np.eye(4)]),
        np.concatenate([x - p, np.zeros(8)]),
        rcond=None,
    )[0]
    p, J = kin.position_and_jacobian(q1)
    rhs = np.concatenate([x - p, np.zeros(4), -w * (q1 - q0)[act]])
    q2 = q1.copy()
    q2[act] += np.linalg.lstsq(
        np.vstack([J[:, act], lam * np.eye(4), w * np.eye(4)]), rhs, rcond=None
    )[0]
    np.testing.assert_allclose(q, q2, atol=1e-12)
    with pytest.raises(ValueError, match="active_joints"):
        DampedLeastSquaresIK(kin, active_joints=[9])
    with pytest.raises(ValueError, match="position_and_jacobian"):
        DampedLeastSquaresIK(object())


def test_forward_gp_jacobian_matches_finite_differences():
    wam = BarrettWAM()
    rng = np.random.default_rng(0)
    Q = HOME + rng.normal(0, 0.2, size=(80, 7))
    gp = SparseOnlineGPRegressor(C(0.1, "fixed") * RBF(1.0, "fixed"), alpha=1e-4, capacity=40)
    model = ForwardModelIK(gp).fit(wam.forward_kinematics(Q), Q)
    q = HOME + 0.03
    x, J = model.position_and_jacobian(q)
    np.testing.assert_allclose(
        x, model.forward_model_.predict(q[None])[0] + model.x_mean_, atol=1e-12
    )
    D = np.empty((3, 7))
    for i in range(7):
        e = np.zeros(7)
        e[i] = 1e-6
        D[:, i] = (
            model.position_and_jacobian(q + e)[0] - model.position_and_jacobian(q - e)[0]
        ) / 2e-6
    np.testing.assert_allclose(J, D, atol=1e-6)
    with pytest.raises(ValueError, match="finite joint angles"):
        model.position_and_jacobian(np.zeros(3))


# ------------------------------------------------------------------ the loop and the learner
def test_decimated_log_and_speed_limit(kin):
    ref = TaskReference("figure_eight", period=4.0)
    sim = make_simulation()
    sim.reset(HOME)
    log = track(
        sim,
        DampedLeastSquaresIK(kin),
        ComputedTorqueController(kin),
        ref.position,
        1.0,
        ik_every=5,
        record_every=10,
        max_joint_speed=0.5,
    )
    assert log.t.shape == (50,) and log.q.shape == (50, 7) and log.ik_time.shape == (100,)
    np.testing.assert_allclose(log.t, np.arange(50) * 0.02, atol=1e-9)
    np.testing.assert_allclose(log.x_des, ref.position(log.t), atol=1e-15)
    assert 0 < log.max_target_step <= 0.5 * 0.002 + 1e-12
    with pytest.raises(ValueError, match="ball"):
        log.errors_mm("ball")


class _Recorder:
    def __init__(self):
        self.X, self.Q = [], []

    def partial_fit(self, X, Q):
        self.X.append(np.array(X))
        self.Q.append(np.array(Q))


def test_learner_phase_locked_average_matches_brute_force(kin):
    ref = TaskReference("circle", period=0.62, centre=CENTRE, size=0.2)
    rec = _Recorder()
    learner = OnlineForwardLearner(
        rec,
        point="ee",
        sample_every=5,
        fit_every=50,
        batch=1,
        window=2.0,
        phase=lambda t: float(ref.phase(t)),
        phase_tolerance=0.5,
    )
    seen = []

    def on_tick(k, s, q_des):
        if k % 5 == 0:
            seen.append((s.time, ref.phase(s.time), s.q, s.ee_position()))
        learner(k, s, q_des)

    sim = make_simulation()
    sim.reset(HOME)
    ik = DampedLeastSquaresIK(kin, active_joints=[0, 1, 2, 3])
    track(sim, ik, ComputedTorqueController(kin), ref.position, 3.0, ik_every=5, on_tick=on_tick)
    assert len(rec.X) == 30
    # brute force: the pair handed over at tick 1450 (the 30th) averages the samples of the
    # last 2 s whose phase is within 0.5 rad behind the current one
    T, P, Qs, Xs = (np.array(v) for v in zip(*seen, strict=True))
    now = len(T) - 1 - (len(T) - 1) % 10  # the last sample on a fit tick
    last = np.arange(max(0, now - 199), now + 1)  # 2 s of samples at 100 Hz
    sel = last[np.mod(P[now] - P[last], 2 * np.pi) <= 0.5]
    np.testing.assert_allclose(rec.X[-1][0], Xs[sel].mean(0), atol=1e-12)
    np.testing.assert_allclose(rec.Q[-1][0], Qs[sel].mean(0), atol=1e-12)
    assert learner.n_averaged_[-1] == sel.size > 5  # several revolutions at the same phase


def test_learner_raw_batches_and_bad_arguments():
    rec = _Recorder()
    learner = OnlineForwardLearner(rec, point="ee", sample_every=5, fit_every=5, batch=4)
    sim = make_simulation()
    sim.reset(HOME)
    for k in range(200):
        sim.step(np.zeros(7))
        learner(k, sim, None)
    assert len(rec.X) == 10 and rec.X[0].shape == (4, 3) and rec.Q[0].shape == (4, 7)
    with pytest.raises(ValueError, match="multiple"):
        OnlineForwardLearner(rec, sample_every=5, fit_every=7)
    with pytest.raises(ValueError, match="partial_fit"):
        OnlineForwardLearner(object())
    with pytest.raises(ValueError, match="point"):
        OnlineForwardLearner(rec, point="hand")


def test_render_gives_an_image_or_says_why():
    sim = make_simulation(ball="tendon")
    sim.reset(HOME)
    if render_available():
        img = sim.render(64, 48)
        assert img.shape == (48, 64, 3) and img.dtype == np.uint8 and img.std() > 0
    else:
        with pytest.raises(RuntimeError, match="OpenGL"):
            sim.render(64, 48)


def test_home_pull_stays_in_the_null_space_and_stops_the_drift(kin):
    q0 = HOME + 0.05
    x = kin.forward_kinematics(q0) + np.array([0.003, -0.002, 0.001])
    act = [0, 1, 2, 3]
    plain = DampedLeastSquaresIK(kin, damping=1e-4, n_iter=1, active_joints=act)
    pulled = DampedLeastSquaresIK(
        kin, damping=1e-4, n_iter=1, active_joints=act, home=HOME, home_gain=0.5
    )
    d = pulled.solve(x, q0) - plain.solve(x, q0)
    assert np.linalg.norm(d) > 1e-3  # the pull moves the joints ...
    assert np.linalg.norm(kin.jacobian(q0) @ d) < 1e-6  # ... where the flange does not see it
    # chained along a periodic target, plain damped least squares drifts along the
    # self-motion of the arm; the pull keeps the posture near home
    ref = TaskReference("circle", period=1.0, centre=(0.45, 0.0, 0.30), size=0.15)
    plain = DampedLeastSquaresIK(kin, active_joints=act)
    pulled = DampedLeastSquaresIK(kin, active_joints=act, home=HOME)
    qa = qb = DampedLeastSquaresIK(kin, n_iter=200, active_joints=act).solve(
        ref.position(0.0), HOME
    )
    for t in np.arange(1, 6001) * 0.01:  # 60 revolutions at 100 Hz
        qa, qb = plain.solve(ref.position(t), qa), pulled.solve(ref.position(t), qb)
    assert np.linalg.norm(kin.forward_kinematics(qb) - ref.position(60.0)) < 1e-3
    assert np.abs(qb - HOME).max() < 0.6 < np.abs(qa - HOME).max()
