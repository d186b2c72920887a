"""Report reproduction, section ``robotics``: Figure 3, the ball on a 20 cm string (§3.3).

The simulated WAM of :mod:`npml.sim` carries a ball on a 20 cm string (a length-limited
tendon).  A sparse on-line GP forward model from the joints to the ball, learned while
tracking and inverted locally from the current posture (damped least squares on eq. 15),
moves the ball along a horizontal circle, slowly (24 s per revolution) and fast (0.62 s).
Before the learned model is judged, the task and the controller are checked: the steady
orbits of a whirled ball and their stability (a prescribed-pivot simulation), and the same
controller driven by the exact model of the ball (the oracle).
"""

from __future__ import annotations

import time

import numpy as np

from ..gaussian_process import SparseOnlineGPRegressor
from ..robotics import ForwardModelIK
from ._registry import Comparison, Context, Result, Table, experiment
from .robotics import HOME, _settling, _sim_parts

# ---------------------------------------------------------------------------------------
# Figure 3: the ball on a 20 cm string, forward GP learned on line
# ---------------------------------------------------------------------------------------
#: The ball's circle: horizontal, centred 20 cm below the flange's home height, radius 20 cm
#: (the report's "20 cm circle" read as a radius: at 0.62 s per revolution a 10 cm-radius
#: orbit is a saddle, measured below by the prescribed-pivot check).
BALL_CIRCLE = {"centre": (0.45, 0.0, 0.10), "radius": 0.20}
#: One GP setting for both speeds (the report: "the same parameter setting").
BALL_GP = {"signal_var": 0.1, "length_scale": 1.0, "alpha": 1e-3, "capacity": 30, "tol": 1e-3}
#: The seed: gentle babbling of joints 1-4 (the wrist stays at HOME throughout).
BALL_SEED = {"seconds": 10.0, "spread": 0.2, "hold": 1.0}
#: Joints the local inversion moves (the wrist is held: its small flange motions only
#: shake the ball); the inversion runs at 100 Hz, the computed torque at 500 Hz.
BALL_JOINTS = [0, 1, 2, 3]
#: The redundant joints are pulled back to HOME in the null space (1 s time constant), or
#: over hundreds of revolutions the elbow swivels towards the joint limits.
BALL_IK = {"damping": 1e-2, "n_iter": 1, "ik_every": 5, "home_gain": 0.01}
#: The ball's pendulum period (s), 2 pi sqrt(L / g).
PENDULUM_PERIOD = 2 * np.pi * np.sqrt(0.20 / 9.81)
#: Phase-locked averaging of the training pairs: the phase interval (rad behind the current
#: reference phase) is what the reference covers in one pendulum period (0.235 rad on the
#: 24 s revolution), at most an eighth of a revolution (faster references average the same
#: point of the last few revolutions instead).
MAX_PHASE_TOLERANCE = np.pi / 4
#: Length scales (rad) of the handover check: the report's one setting and a tenfold
#: shorter one (the fast orbit spans only a few hundredths of a radian in joint space).
HANDOVER_LENGTH_SCALES = (1.0, 0.1)
#: Reference protocol: the circle grows from its centre in 6 s at the slow speed; the fast
#: setting then speeds up smoothly from 24 s to 0.62 s per revolution.
RAMP_IN, SPEED_RAMP_START = 6.0, 8.0


def _ball_reference(speed, ramp: float):
    """The ball's reference: "slow" (24 s), "fast" (speeding up to 0.62 s) or a constant
    period (s) reached after the ramp-in."""
    from ..sim import TaskReference

    c, r = BALL_CIRCLE["centre"], BALL_CIRCLE["radius"]
    if speed == "slow" or not isinstance(speed, str):
        period = 24.0 if speed == "slow" else float(speed)
        return TaskReference("circle", period=period, centre=c, size=r, ramp_in=RAMP_IN)
    return TaskReference(
        "circle",
        period=0.62,
        centre=c,
        size=r,
        ramp_in=RAMP_IN,
        start_period=24.0,
        speed_ramp=(SPEED_RAMP_START, SPEED_RAMP_START + ramp),
    )


def _steady_flange(ref, t: np.ndarray) -> np.ndarray:
    """Where the flange of the exact steady orbit is when the ball is on the target."""
    from ..sim import conical_pendulum_orbit

    c = np.asarray(BALL_CIRCLE["centre"])
    out = np.empty((t.size, 3))
    for i, ti in enumerate(t):
        x = ref.position(ti)
        d = x[:2] - c[:2]
        s = float(np.hypot(*d))
        o = conical_pendulum_orbit(s, float(ref.angular_speed(ti)))
        u = d / s if s > 1e-9 else np.array([1.0, 0.0])
        v = np.array([-u[1], u[0]])
        out[i, :2] = c[:2] + o["flange_radial"] * u + o["flange_ahead"] * v
        out[i, 2] = x[2] + o["drop"]
    return out


#: Seed motions already simulated, by (seed, experiment key, stream).
_SEED_CACHE: dict[tuple, tuple[np.ndarray, np.ndarray]] = {}


def _ball_run(
    ctx: Context,
    speed,
    learner_kind: str,
    duration: float,
    ramp: float,
    frames: int = 0,
    seed_stream: str = "ball-seed",
    handover: float | None = None,
    gp_params: dict | None = None,
) -> dict:
    """One tracking run: ``learner_kind`` "phase" (on-line GP on phase-locked averages),
    "raw" (on-line GP on raw samples) or "oracle" (the exact steady-state model); ``speed``
    "slow", "fast" or a constant period (s).

    ``handover`` (s, with "phase"): the exact model drives until then while the on-line GP
    learns from the motion it produces; from then on the GP drives (and keeps learning).
    At the handover the GP is compared with the exact model on the last revolution's
    postures (prediction error, and the ball's response to the joint motions that move it
    radially and along the circle).  ``gp_params`` overrides entries of ``BALL_GP``."""
    from sklearn.gaussian_process.kernels import RBF
    from sklearn.gaussian_process.kernels import ConstantKernel as C

    from ..sim import (
        ConicalPendulumModel,
        DampedLeastSquaresIK,
        HangingBallModel,
        OnlineForwardLearner,
        joint_jerk,
        motor_babbling,
        render_available,
        track,
    )

    sim, kin, ctrl = _sim_parts(ball="tendon")
    ref = _ball_reference(speed, ramp)
    seed_s = 0.0
    learner = None

    def exact_model():
        if speed == "slow":
            return HangingBallModel(kin), ref.position
        m = ConicalPendulumModel(kin, BALL_CIRCLE["centre"], 2 * np.pi / 24.0)

        def target(t, _m=m):
            if np.ndim(t) == 0:  # the exact model follows the reference's speed
                _m.angular_speed = float(ref.angular_speed(t))
            return ref.position(t)

        return m, target

    if learner_kind == "oracle":
        model, target = exact_model()
    else:
        seed_s = BALL_SEED["seconds"]
        # the same seed motion for every run but the repeats: simulated once (MuJoCo is
        # deterministic, so a rerun would give the same samples)
        cache_key = (ctx.seed, ctx.key, seed_stream)
        if cache_key not in _SEED_CACHE:
            sim.reset(HOME)
            spread = np.zeros(7)
            spread[BALL_JOINTS] = BALL_SEED["spread"]
            _SEED_CACHE[cache_key] = motor_babbling(
                sim,
                ctrl,
                seed_s,
                rng=ctx.rng(seed_stream),
                spread=spread,
                hold=BALL_SEED["hold"],
                point="ball",
            )
        Xb, Qb = _SEED_CACHE[cache_key]
        g = {**BALL_GP, **(gp_params or {})}
        gp = SparseOnlineGPRegressor(
            C(g["signal_var"], "fixed") * RBF(g["length_scale"], "fixed"),
            alpha=g["alpha"],
            capacity=g["capacity"],
            tol=g["tol"],
        )
        model = ForwardModelIK(gp, joint_bounds=kin.joint_limits).partial_fit(Xb, Qb)
        phase = (lambda t: float(ref.phase(t))) if learner_kind == "phase" else None
        # phase-locked: one averaged pair every 0.1 s, five per update; raw: every sample
        # (100 Hz), ten per update (the report's "partial_fit every few ticks")
        learner = OnlineForwardLearner(
            model,
            phase=phase,
            phase_tolerance=lambda t: min(
                float(ref.angular_speed(t)) * PENDULUM_PERIOD, MAX_PHASE_TOLERANCE
            ),
            fit_every=50 if phase else 5,
            batch=5 if phase else 10,
        )
        target = ref.position
    ik_kw = {
        "damping": BALL_IK["damping"],
        "n_iter": BALL_IK["n_iter"],
        "active_joints": BALL_JOINTS,
        "joint_limits": kin.joint_limits,
        "home": HOME,
        "home_gain": BALL_IK["home_gain"],
    }
    ik = DampedLeastSquaresIK(model, **ik_kw)
    orbit_q: list[np.ndarray] = []
    check: dict = {}
    if handover is not None:
        exact, target = exact_model()
        learned_ik, exact_ik = ik, DampedLeastSquaresIK(exact, **ik_kw)
        last_rev = float(2 * np.pi / ref.angular_speed(handover))

        class _Handover:
            """The exact model's inversion until ``handover``, the GP's from then on."""

            def solve(self, x, q):
                if sim.time < handover:
                    return exact_ik.solve(x, q)
                if not check:  # the GP against the exact model, just before it drives
                    check.update(_model_check(model, exact, orbit_q))
                return learned_ik.solve(x, q)

        ik = _Handover()
    # frames of the last revolution (a film strip of the arm with the ball)
    n_ticks = round(duration / sim.dt)
    period_ticks = round(float(2 * np.pi / ref.angular_speed(duration)) / sim.dt)
    shot_ticks = set()
    if frames and render_available():
        shot_ticks = {n_ticks - 1 - i * period_ticks // frames for i in range(frames)}
    images: dict[int, np.ndarray] = {}

    def on_tick(k, s, q_des):
        if learner is not None:
            learner(k, s, q_des)
        if handover is not None and k % 25 == 0 and handover - last_rev <= s.time < handover:
            orbit_q.append(s.q.copy())
        if k in shot_ticks:
            images[k] = s.render(320, 240)

    sim.reset(HOME)
    cpu0 = time.process_time()
    diverged = None
    try:
        log = track(
            sim,
            ik,
            ctrl,
            target,
            duration,
            ik_every=BALL_IK["ik_every"],
            record_every=5,
            on_tick=on_tick,
        )
    except (FloatingPointError, ValueError) as exc:  # a runaway model or a broken update
        diverged = f"{type(exc).__name__}: {exc}"
        log = None
    cpu = time.process_time() - cpu0
    out = {
        "speed": speed,
        "learner": learner_kind,
        "duration": duration,
        "seed_seconds": seed_s,
        "cpu_s": cpu,
        "diverged": diverged,
    }
    if handover is not None:
        out["handover_s"] = handover
        out["gp_params"] = {**BALL_GP, **(gp_params or {})}
        out["check"] = dict(check)
    if learner is not None:
        out["basis_t"] = np.asarray(learner.times_) + seed_s
        out["basis"] = np.asarray(learner.basis_sizes_)
        out["n_basis_final"] = int(learner.basis_sizes_[-1]) if learner.basis_sizes_ else 0
        out["partial_fit_ms"] = float(1000 * np.median(learner.fit_times_ or [np.nan]))
    if log is None:
        return out
    eb = log.errors_mm("ball")
    rate = round(1.0 / (log.t[1] - log.t[0]))
    whole = len(eb) // rate * rate
    per_s = np.sqrt(np.mean(eb[:whole].reshape(-1, rate) ** 2, axis=1))
    final_s = {"slow": 24.0, "fast": 10.0}.get(speed, None) if isinstance(speed, str) else None
    final_s = min(max(float(speed), 10.0) if final_s is None else final_s, duration / 2)
    level, settle = _settling(per_s, final_s)
    final = log.t >= duration - final_s
    flange = _steady_flange(ref, log.t[final][::10])
    ee_err = 1000 * np.linalg.norm(log.ee[final][::10] - flange, axis=1)
    c = np.asarray(BALL_CIRCLE["centre"])
    radius_ee = np.hypot(*(log.ee[final][:, :2] - c[:2]).T)
    periods = 2 * np.pi / ref.angular_speed(np.arange(per_s.size) + 0.5)
    # lost for good: the start of the last stretch above 5 cm that lasts to the end
    good = np.nonzero(per_s <= 50.0)[0]
    lost_from = good[-1] + 1 if good.size else 0
    bad = np.arange(lost_from, per_s.size)
    out.update(
        {
            "per_second_rms_mm": per_s,
            "per_second_period_s": periods,
            "rms_ball_final_mm": level,
            "max_ball_final_mm": float(eb[final].max()),
            "settle_s": settle + seed_s,
            "settled": bool(settle <= duration - final_s),
            "rms_ee_final_mm": float(np.sqrt(np.mean(ee_err**2))),
            "ee_radius_final_mm": float(1000 * radius_ee.mean()),
            "ee_radius_exact_mm": float(1000 * np.hypot(*(flange[:, :2] - c[:2]).T).mean()),
            "breakdown_period_s": float(periods[bad[0]]) if bad.size else None,
            "ik_ms_median": float(1000 * np.median(log.ik_time)),
            "ik_ms_p99": float(1000 * np.quantile(log.ik_time, 0.99)),
            "jerk_rms": joint_jerk(log.q[final], float(log.t[1] - log.t[0])),
            "max_joint_step_rad": float(log.max_target_step),
            "max_string_mm": float(1000 * np.max(np.linalg.norm(log.ball - log.ee, axis=1))),
            "ball_path": log.ball[final][:: max(1, final.sum() // 400)],
            "ee_path": log.ee[final][:: max(1, final.sum() // 400)],
            "realtime_factor_cpu": duration / cpu,
            "frames": [_png(images[k]) for k in sorted(images)],
        }
    )
    if handover is not None:
        before = (log.t >= handover - 10.0) & (log.t < handover)
        after = (log.t >= handover) & (log.t < handover + 10.0)
        out["rms_ball_before_mm"] = float(np.sqrt(np.mean(eb[before] ** 2)))
        out["rms_ball_after_mm"] = float(np.sqrt(np.mean(eb[after] ** 2)))
    return out


def _model_check(model, exact, postures: list[np.ndarray]) -> dict:
    """The learned forward model against the exact one at ``postures`` (on the orbit).

    For each posture: the distance between the two predictions of the ball (mm), and the
    gains of the learned model along the joint motions that move the exact model's ball by
    a unit step radially (away from the circle's centre) and along the circle (1: right).
    """
    c = np.asarray(BALL_CIRCLE["centre"])
    err, radial, tangential = [], [], []
    for q in postures:
        xe, Je = exact.position_and_jacobian(q)
        xl, Jl = model.position_and_jacobian(q)
        Je, Jl = Je[:, BALL_JOINTS], Jl[:, BALL_JOINTS]
        u = np.r_[(xe - c)[:2], 0.0]
        u /= np.linalg.norm(u)
        v = np.array([-u[1], u[0], 0.0])
        err.append(1000 * float(np.linalg.norm(xl - xe)))
        radial.append(float(u @ Jl @ np.linalg.pinv(Je) @ u))
        tangential.append(float(v @ Jl @ np.linalg.pinv(Je) @ v))
    return {
        "n_postures": len(postures),
        "prediction_mm": float(np.sqrt(np.mean(np.square(err)))) if err else None,
        "radial_gain": float(np.median(radial)) if radial else None,
        "tangential_gain": float(np.median(tangential)) if tangential else None,
    }


def _png(image: np.ndarray) -> str:
    """An RGB frame as base64 PNG text (metrics are JSON; a raw frame is 230k numbers)."""
    import base64
    import io

    from matplotlib.image import imsave

    buf = io.BytesIO()
    imsave(buf, np.asarray(image, dtype=np.uint8), format="png")
    return base64.b64encode(buf.getvalue()).decode("ascii")


def _unpng(text: str) -> np.ndarray:
    import base64
    import io

    from matplotlib.image import imread

    return imread(io.BytesIO(base64.b64decode(text)), format="png")


#: Simulated seconds per run (quick, full); the report: 4 minutes slow, 20 minutes fast.
_BALL_DURATIONS = {
    "quick": {
        "slow": 72.0,
        "raw": 16.0,
        "fast": 40.0,
        "ramp": 20.0,
        "pivot": 20.0,
        "sweep": (),
        "sweep_s": 24.0,
        "slow_repeats": 0,
        "repeat_s": 48.0,
    },
    "full": {
        "slow": 240.0,
        "raw": 48.0,
        "fast": 1200.0,
        "ramp": 60.0,
        "pivot": 40.0,
        "sweep": (12.0, 6.0, 3.0, 1.5),
        "sweep_s": 90.0,
        "slow_repeats": 2,
        "repeat_s": 120.0,
    },
}


@experiment(
    "robotics",
    "fig3-ball-circle",
    title="Figure 3: a ball on a 20 cm string moved along a horizontal circle by an on-line "
    "forward GP",
    reproduces="Report §3.3, Figure 3 (after Bócsi, Hennig, Csató & Peters, ICRA 2012): the "
    "simulated WAM carries a ball on a 20 cm string; a sparse on-line GP forward model from "
    "the joints to the ball, learned while tracking and inverted locally from the current "
    "posture, moves the ball on a horizontal 20 cm circle, slowly (24 s per revolution) and "
    "fast (0.62 s); the same controller with the exact model of the ball is the oracle.",
)
def figure_three(ctx: Context) -> dict:
    from ..sim import prescribed_pivot_orbit

    D = _BALL_DURATIONS["quick" if ctx.quick else "full"]
    # can the task show the effect at all? the steady orbits at 0.62 s and their stability
    orbits = []
    for radius in (0.10, 0.20):
        r = prescribed_pivot_orbit(radius, 0.62, D["pivot"])
        o = r["orbit"]
        orbits.append(
            {
                "radius_m": radius,
                "branch": o["branch"],
                "flange_radius_mm": 1000 * o["flange_radius"],
                "lead_deg": float(np.degrees(o["lead_angle"])),
                "drop_mm": 1000 * o["drop"],
                "string_angle_deg": float(np.degrees(o["string_angle"])),
                "fold_radius_mm": 1000 * o["fold_radius"],
                "drift_mm": 1000 * float(r["error"][-1]),
                "final_radius_mm": 1000 * float(r["radius"][-1]),
            }
        )
    # the oracles run the same protocol, the fast one to 30 s after its speed ramp
    fast_oracle = min(D["fast"], SPEED_RAMP_START + D["ramp"] + 30.0)
    plan = [
        ("slow", "oracle", min(D["slow"], 48.0), 0),
        ("fast", "oracle", fast_oracle, 4),
        ("slow", "phase", D["slow"], 1),
        ("slow", "raw", D["raw"], 0),
        ("fast", "phase", D["fast"], 0),
    ]
    runs = {}
    for speed, kind, dur, frames in ctx.progress(plan, "ball on a string"):
        runs[f"{speed}-{kind}"] = _ball_run(ctx, speed, kind, dur, D["ramp"], frames)
    # can a forward model of the joints alone hold the fast orbit at all? the exact model
    # drives while the on-line GP learns from the steady orbit it produces, then the GP
    # takes over (the report's setting, and a tenfold shorter length scale)
    handovers = []
    t_hand = SPEED_RAMP_START + D["ramp"] + (30.0 if not ctx.quick else 10.0)
    for ls in ctx.progress(HANDOVER_LENGTH_SCALES, "handover"):
        run = _ball_run(
            ctx,
            "fast",
            "phase",
            t_hand + 10.0,
            D["ramp"],
            handover=t_hand,
            gp_params={"length_scale": ls},
        )
        handovers.append(
            {
                k: run.get(k)
                for k in (
                    "gp_params",
                    "handover_s",
                    "duration",
                    "check",
                    "rms_ball_before_mm",
                    "rms_ball_after_mm",
                    "rms_ball_final_mm",
                    "n_basis_final",
                    "diverged",
                    "per_second_rms_mm",
                    "seed_seconds",
                )
            }
        )
    # the slow on-line run again from other seed motions: how much the result depends on
    # the 10 s of babbling it starts from
    repeats = []
    for i in ctx.progress(range(D["slow_repeats"]), "slow repeats"):
        run = _ball_run(
            ctx, "slow", "phase", D["repeat_s"], D["ramp"], seed_stream=f"ball-seed-{i}"
        )
        repeats.append(
            {
                "rms_ball_final_mm": None if run.get("diverged") else run["rms_ball_final_mm"],
                "n_basis_final": run.get("n_basis_final"),
                "settle_s": run.get("settle_s") if run.get("settled") else None,
            }
        )
    # where does on-line learning stop coping? constant speeds between the two settings
    sweep = []
    for period in ctx.progress(D["sweep"], "speed sweep"):
        dur = RAMP_IN + D["sweep_s"]
        row = {"period": period, "duration": dur}
        for kind in ("phase", "oracle"):
            # the exact model needs no learning time: a shorter run suffices
            d = dur if kind == "phase" else RAMP_IN + min(D["sweep_s"], 30.0)
            run = _ball_run(ctx, period, kind, d, D["ramp"])
            row[kind] = None if run.get("diverged") else run["rms_ball_final_mm"]
        sweep.append(row)
    return {
        "runs": runs,
        "handovers": handovers,
        "slow_repeats": repeats,
        "sweep": sweep,
        "sweep_s": D["sweep_s"],
        "repeat_s": D["repeat_s"],
        "orbits": orbits,
        "gp": BALL_GP,
        "seed": BALL_SEED,
        "ik": BALL_IK,
        "circle": BALL_CIRCLE,
        "speed_ramp_s": D["ramp"],
        "pendulum_period_s": PENDULUM_PERIOD,
        "max_phase_tolerance": MAX_PHASE_TOLERANCE,
    }


def _fmt_run(run: dict, key: str, fmt: str = "{:.1f}") -> str:
    v = run.get(key)
    return "-" if v is None else fmt.format(v)


@figure_three.render
def _(m: dict, ctx: Context) -> Result:
    import matplotlib.pyplot as plt

    runs = m["runs"]
    c = np.asarray(m["circle"]["centre"])
    r0 = m["circle"]["radius"]
    th = np.linspace(0, 2 * np.pi, 200)
    names = {
        "slow-oracle": "slow, exact model (oracle)",
        "fast-oracle": "fast, exact model (oracle)",
        "slow-phase": "slow, on-line GP",
        "slow-raw": "slow, on-line GP on raw samples",
        "fast-phase": "fast, on-line GP",
    }
    colours = {
        "slow-oracle": "0.55",
        "fast-oracle": "0.25",
        "slow-phase": "tab:green",
        "slow-raw": "tab:purple",
        "fast-phase": "tab:red",
    }
    fig, axes = plt.subplots(1, 5, figsize=(21, 4.2), layout="constrained")
    for ax, keys in zip(axes[:2], (["slow-phase"], ["fast-phase", "fast-oracle"]), strict=True):
        ax.plot(
            (c[0] + r0 * np.cos(th)) * 100,
            (c[1] + r0 * np.sin(th)) * 100,
            "k--",
            lw=1,
            label="desired circle",
        )
        for key in keys:
            run = runs[key]
            if "ball_path" not in run:
                continue
            B, E = np.asarray(run["ball_path"]), np.asarray(run["ee_path"])
            tag = "exact model" if key.endswith("oracle") else "on-line GP"
            ax.plot(
                B[:, 0] * 100,
                B[:, 1] * 100,
                color="tab:orange" if "phase" in key else "0.4",
                lw=1,
                label=f"ball ({tag})",
            )
            ax.plot(
                E[:, 0] * 100,
                E[:, 1] * 100,
                color="tab:blue" if "phase" in key else "0.7",
                lw=1,
                label=f"end effector ({tag})",
            )
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_xlabel("x (cm)")
        ax.set_ylabel("y (cm)")
        speed = keys[0].split("-")[0]
        per = "24 s" if speed == "slow" else "0.62 s"
        ax.set_title(f"{speed}: {per} per revolution, final window", fontsize=9)
        ax.legend(fontsize=6, loc="upper left", bbox_to_anchor=(0.0, -0.18), ncol=2)
    for key, run in runs.items():
        if "per_second_rms_mm" not in run:
            continue
        e = np.asarray(run["per_second_rms_mm"])
        axes[2].semilogy(
            np.arange(len(e)) + 0.5 + run["seed_seconds"],
            np.maximum(e, 0.1),
            color=colours[key],
            lw=1,
            label=names[key],
        )
    for h, ls in zip(m.get("handovers", []), ("--", ":"), strict=False):
        if h.get("per_second_rms_mm") is None:
            continue
        e = np.asarray(h["per_second_rms_mm"])
        axes[2].semilogy(
            np.arange(len(e)) + 0.5 + h["seed_seconds"],
            np.maximum(e, 0.1),
            color="tab:brown",
            ls=ls,
            lw=1,
            label=f"fast, exact model, GP (ℓ = {h['gp_params']['length_scale']:g} rad) "
            f"from {h['handover_s'] + h['seed_seconds']:.0f} s",
        )
    axes[2].set_xlabel("interaction time (s; on-line runs include the 10 s seed)")
    axes[2].set_ylabel("ball error, RMS per second (mm)")
    axes[2].legend(fontsize=6, loc="upper right")
    for key in ("slow-phase", "slow-raw", "fast-phase"):
        run = runs[key]
        if "basis" in run:
            axes[3].step(
                np.asarray(run["basis_t"]),
                np.asarray(run["basis"]),
                where="post",
                color=colours[key],
                label=names[key],
            )
    axes[3].axhspan(20, 25, color="tab:green", alpha=0.12, label="report, slow: 20-25")
    axes[3].axhspan(13, 15, color="tab:red", alpha=0.12, label="report, fast: 13-15")
    axes[3].set_xlabel("interaction time (s)")
    axes[3].set_ylabel("basis vectors")
    axes[3].legend(fontsize=6, loc="lower right")
    # ball error against the speed: the sweep at constant speed plus the two settings
    sweep = m["sweep"]
    s_runs = {"slow": runs["slow-phase"], "fast": runs["fast-phase"]}
    o_runs = {"slow": runs["slow-oracle"], "fast": runs["fast-oracle"]}
    periods = [24.0] + [w["period"] for w in sweep] + [0.62]

    def _rms(run):
        return None if run.get("diverged") else run.get("rms_ball_final_mm")

    learned = [_rms(s_runs["slow"])] + [w["phase"] for w in sweep] + [_rms(s_runs["fast"])]
    exact = [_rms(o_runs["slow"])] + [w["oracle"] for w in sweep] + [_rms(o_runs["fast"])]
    for vals, col, lab in ((learned, "tab:red", "on-line GP"), (exact, "0.3", "exact model")):
        pts = [(p, v) for p, v in zip(periods, vals, strict=True) if v is not None]
        axes[4].loglog(*zip(*pts, strict=True), "o-", color=col, label=lab)
    axes[4].axvline(m["pendulum_period_s"], color="0.6", ls=":", label="pendulum period")
    axes[4].set_xlabel("seconds per revolution")
    axes[4].set_ylabel("ball RMS, final window (mm)")
    axes[4].invert_xaxis()
    axes[4].legend(fontsize=6, loc="upper left")
    figures = {"ball_circle": fig}
    frames = runs["fast-oracle"].get("frames") or []
    still = runs["slow-phase"].get("frames") or []
    shots = list(still) + list(frames)
    if shots:
        f2, axs = plt.subplots(
            1, len(shots), figsize=(2.6 * len(shots), 2.3), layout="constrained", squeeze=False
        )
        for i, (ax, im) in enumerate(zip(axs[0], shots, strict=True)):
            ax.imshow(_unpng(im) if isinstance(im, str) else np.asarray(im, dtype=np.uint8))
            ax.set_axis_off()
            ax.set_title(
                "slow, on-line GP (end)"
                if i < len(still)
                else f"fast, exact model: {i - len(still) + 1}/{len(frames)} of the last "
                "revolution",
                fontsize=7,
            )
        figures["ball_frames"] = f2
    render_note = (
        "Rendered frames of the arm with the ball are shown (MuJoCo offscreen, EGL)."
        if shots
        else "No offscreen OpenGL context on this machine: no rendered frames."
    )
    rows = []
    for key, run in runs.items():
        rows.append(
            [
                names[key],
                f"{run['seed_seconds'] + run['duration']:.0f}",
                "diverged"
                if run.get("diverged")
                # settling onto a level of centimetres is no tracking: say so
                else (
                    f"no (level {run['rms_ball_final_mm']:.0f} mm)"
                    if run["rms_ball_final_mm"] > 50.0
                    else (f"{run['settle_s']:.0f}" if run["settled"] else "no")
                ),
                _fmt_run(run, "rms_ball_final_mm"),
                _fmt_run(run, "max_ball_final_mm", "{:.0f}"),
                _fmt_run(run, "rms_ee_final_mm"),
                _fmt_run(run, "ee_radius_final_mm", "{:.0f}"),
                _fmt_run(run, "ee_radius_exact_mm", "{:.0f}"),
                run.get("n_basis_final", "-"),
                _fmt_run(run, "partial_fit_ms", "{:.2f}"),
                _fmt_run(run, "ik_ms_median", "{:.3f}"),
                _fmt_run(run, "ik_ms_p99", "{:.2f}"),
                _fmt_run(run, "jerk_rms", "{:.0f}"),
                _fmt_run(run, "max_string_mm", "{:.1f}"),
                _fmt_run(run, "realtime_factor_cpu", "{:.0f}"),
            ]
        )
    orbit_rows = [
        [
            f"{o['radius_m'] * 100:.0f}",
            o["branch"],
            f"{o['flange_radius_mm']:.1f}",
            f"{o['lead_deg']:.1f}",
            f"{o['drop_mm']:.0f}",
            f"{o['string_angle_deg']:.0f}",
            f"{o['fold_radius_mm']:.0f}",
            f"{o['drift_mm']:.1f}",
            f"{o['final_radius_mm']:.0f}",
        ]
        for o in m["orbits"]
    ]
    o10, o20 = m["orbits"]
    s, sr, f = runs["slow-phase"], runs["slow-raw"], runs["fast-phase"]
    so, fo = runs["slow-oracle"], runs["fast-oracle"]

    def ok(run, limit=20.0):
        return not run.get("diverged") and run.get("rms_ball_final_mm", np.inf) < limit

    def ball(run):
        if run.get("diverged"):
            return "diverged"
        return f"{run['rms_ball_final_mm']:.1f} mm"

    saddle = o10["drift_mm"] > 10 * max(o20["drift_mm"], 1.0)
    reps = m.get("slow_repeats", [])
    counts = [s.get("n_basis_final", 0)] + [
        r["n_basis_final"] for r in reps if r["n_basis_final"] is not None
    ]
    median_count = float(np.median(counts))
    repeat_note = (
        f" (other seed motions, {m.get('repeat_s', 0):.0f} s: "
        + ", ".join(
            "diverged"
            if r["rms_ball_final_mm"] is None
            else f"{r['rms_ball_final_mm']:.1f} mm, {r['n_basis_final']} basis vectors"
            for r in reps
        )
        + ")"
        if reps
        else ""
    )
    held = [p for p, v in zip(periods, learned, strict=True) if v is not None and v < 10.0]
    lost = [p for p, v in zip(periods, learned, strict=True) if v is None or v >= 10.0]
    worst_exact = max(v for v in exact if v is not None)
    speed_note = (
        f"At constant speeds the on-line model holds the ball within 1 cm down to "
        f"{min(held):g} s per revolution"
        + (f" and loses it from {max(lost):g} s on" if lost else "")
        + f"; the exact model holds it at every speed tried (at most {worst_exact:.1f} mm). "
        if held
        else f"The on-line model holds the ball within 1 cm at none of the speeds tried; the "
        f"exact model at all of them (at most {worst_exact:.1f} mm). "
    )
    sweep_rows = [
        [f"{p:g}", "-" if v is None else f"{v:.1f}", "-" if e is None else f"{e:.1f}"]
        for p, v, e in zip(periods, learned, exact, strict=True)
    ]
    summary = (
        f"At 0.62 s per revolution a ball on a 20 cm string cannot follow a circle of radius "
        f"10 cm: that steady orbit lies on the {o10['branch']} branch, and with the string's "
        f"top moved exactly along it the ball drifts {o10['drift_mm']:.0f} mm off (to a "
        f"{o10['final_radius_mm']:.0f} mm orbit); on a 20 cm-radius circle it stays within "
        f'{o20["drift_mm"]:.1f} mm, so we read the report\'s "20 cm circle" as that radius. '
        f"With the exact model of the ball, the same controller keeps the ball at "
        f"{ball(so)} RMS (slow) and {ball(fo)} (fast). Learned on line: slow {ball(s)} "
        f"after {s['seed_seconds'] + s['duration']:.0f} s of interaction with "
        f"{s.get('n_basis_final', 0)} basis vectors; fast {ball(f)} after "
        f"{f['seed_seconds'] + f['duration']:.0f} s with {f.get('n_basis_final', 0)}. "
        + speed_note
        + render_note
    )
    fb = f.get("breakdown_period_s")
    hands = m.get("handovers", [])
    hand_rows = [
        [
            f"{h['gp_params']['length_scale']:g}",
            f"{h['handover_s']:.0f}",
            _fmt_run(h, "rms_ball_before_mm"),
            "diverged" if h.get("diverged") else _fmt_run(h, "rms_ball_after_mm"),
            _fmt_run(h["check"], "prediction_mm"),
            _fmt_run(h["check"], "radial_gain", "{:.2f}"),
            _fmt_run(h["check"], "tangential_gain", "{:.2f}"),
            h.get("n_basis_final", "-"),
        ]
        for h in hands
    ]

    def _held(h):
        return not h.get("diverged") and h["rms_ball_after_mm"] < 20.0

    hand_fails = bool(hands) and not any(_held(h) for h in hands)
    hand_text = "; ".join(
        f"length scale {h['gp_params']['length_scale']:g} rad: ball "
        f"{h['rms_ball_before_mm']:.1f} mm under the exact model, "
        + ("diverged" if h.get("diverged") else f"{h['rms_ball_after_mm']:.0f} mm")
        + " in the 10 s after the GP takes over (on the orbit: prediction off by "
        f"{h['check']['prediction_mm']:.0f} mm, radial gain {h['check']['radial_gain']:.1f}, "
        f"gain along the circle {h['check']['tangential_gain']:.2f}; exact: 1 and 1)"
        for h in hands
    )
    tables = []
    if hands:
        tables.append(
            Table(
                "Handover at 0.62 s per revolution: the exact model drives (through the "
                "24 s to 0.62 s speed ramp) while the on-line GP learns from the motion it "
                "produces; then the GP drives and keeps learning.  At the handover the GP "
                "is compared with the exact model at the last revolution's postures",
                [
                    "GP length scale (rad)",
                    "handover (s)",
                    "ball RMS, last 10 s before (mm)",
                    "ball RMS, first 10 s after (mm)",
                    "GP prediction vs exact, on the orbit (mm RMS)",
                    "GP gain, radial (exact: 1)",
                    "GP gain, along the circle (exact: 1)",
                    "basis vectors, end",
                ],
                hand_rows,
                note="Gain: the GP's predicted ball motion along the direction in which the "
                "exact model's joint motion (least-squares, joints 1-4) moves the ball by one "
                "unit.  Other settings as in the first table.",
            )
        )
    if hands:
        worst = max(np.inf if h.get("diverged") else h["rms_ball_after_mm"] for h in hands)
        best = min(np.inf if h.get("diverged") else h["rms_ball_after_mm"] for h in hands)
        summary += (
            f" Handed the fast orbit by the exact model (ball within "
            f"{max(h['rms_ball_before_mm'] for h in hands):.1f} mm), the on-line GP trained "
            f"on it loses the ball as soon as it drives ({best:.0f}-{worst:.0f} mm over the "
            "next 10 s, at both length scales tried): a forward model of the joints alone, "
            "fed one small orbit, does not determine the ball's response across the circle."
            if hand_fails
            else " Handed the fast orbit by the exact model, the on-line GP holds it "
            f"({best:.1f} mm at best over the next 10 s)."
        )
    return Result(
        summary=summary,
        figures=figures,
        tables=[
            Table(
                "Ball on a 20 cm string following a horizontal circle of radius 20 cm: "
                "computed torque at 500 Hz, local inversion (damped least squares over joints "
                "1-4) at 100 Hz; final window: last revolution (slow) or last 10 s (fast)",
                [
                    "run",
                    "interaction (s)",
                    "error settled after (s)",
                    "ball RMS, final (mm)",
                    "ball max, final (mm)",
                    "end effector RMS vs exact steady flange path (mm)",
                    "end-effector circle radius (mm)",
                    "exact steady radius (mm)",
                    "basis vectors",
                    "partial_fit per call (ms)",
                    "inversion median (ms)",
                    "inversion p99 (ms)",
                    "joint jerk RMS, final (rad/s³)",
                    "longest string (mm)",
                    "simulated s per CPU s",
                ],
                rows,
                note="One GP setting for every run: "
                + ", ".join(f"{k} {v}" for k, v in m["gp"].items())
                + f"; seed: {m['seed']['seconds']:.0f} s of babbling of joints 1-4 (±"
                f"{m['seed']['spread']} rad, a new target every {m['seed']['hold']} s), "
                "counted in the interaction time. On-line GP: one training pair every 0.1 s, "
                "the average of the samples of the last 3 s taken at the same reference phase "
                f"(within what the reference covers in one {m['pendulum_period_s']:.2f} s "
                f"pendulum period, at most {m['max_phase_tolerance']:.2f} rad); raw samples: "
                "every 10 ms. The "
                f"fast reference speeds up from 24 s to 0.62 s per revolution over "
                f"{m['speed_ramp_s']:.0f} s. Air drag 0.02 N s/m on the ball. The full "
                "setting runs the report's 4 (slow) and 20 (fast) minutes of tracking; the "
                "oracles, the raw-sample run and the quick setting are capped (durations in "
                "the table).",
            ),
            Table(
                "Ball RMS over the final window against the speed: the on-line GP and the "
                "exact model with the same controller (24 s and 0.62 s: the runs above; the "
                f"others at constant speed for {m['sweep_s']:.0f} s (exact model: "
                f"{min(m['sweep_s'], 30.0):.0f} s) after the 6 s ramp-in)",
                ["s per revolution", "on-line GP (mm; - : diverged)", "exact model (mm)"],
                sweep_rows,
            ),
            Table(
                "Steady orbits of the ball at 0.62 s per revolution, and their stability "
                "with the string's top driven exactly along the steady flange circle",
                [
                    "ball circle radius (cm)",
                    "branch",
                    "flange circle radius (mm, negative: far side)",
                    "flange lead (deg)",
                    "ball below flange (mm)",
                    "string from vertical (deg)",
                    "fold radius (mm)",
                    "drift after the check (mm)",
                    "ball's final radius (mm)",
                ],
                orbit_rows,
                note="Driven above its natural frequency (0.90 s) the pendulum has three "
                "steady orbits for a given flange circle; the middle one, between the fold "
                "and the free conical orbit, is a saddle.",
            ),
            *tables,
        ],
        comparisons=[
            Comparison.judged(
                "which 20 cm circle the fast setting can follow",
                "a horizontal 20 cm circle, fast: one revolution in 0.62 s",
                f"radius 10 cm: drift {o10['drift_mm']:.0f} mm ({o10['branch']} branch); "
                f"radius 20 cm: {o20['drift_mm']:.1f} mm",
                saddle,
                if_agrees="Only the 20 cm-radius reading is a stable orbit, so every run "
                "uses it; a 10 cm-radius circle at this speed cannot be held by any periodic "
                "motion of the flange.",
                if_differs="Both readings are stable orbits here; the 20 cm radius is used.",
            ),
            Comparison.judged(
                "the controller with the exact model (oracle)",
                "(not in the report: our check of the controller)",
                f"slow {ball(so)}, fast {ball(fo)}",
                ok(so, 5.0) and ok(fo, 5.0),
                if_agrees="The controller tracks both settings with the exact model, so what "
                "the learned runs miss is the model's doing.",
                if_differs="Even the exact model does not bring the ball onto the circle: "
                "the controller, not the learning, limits these runs.",
            ),
            Comparison.judged(
                "slow circle learned on line",
                "ball on the circle after 4 minutes of interaction",
                f"ball RMS {ball(s)} after {s['seed_seconds'] + s['duration']:.0f} s"
                + repeat_note
                + "; "
                + (
                    f"settled after {s['settle_s']:.0f} s"
                    if s.get("settled")
                    else "still fluctuating at the end"
                ),
                ok(s, 10.0)
                and all(
                    r["rms_ball_final_mm"] is not None and r["rms_ball_final_mm"] < 10.0
                    for r in reps
                ),
                if_agrees="The on-line forward GP brings the ball onto the slow circle (within "
                "a centimetre RMS over the last revolution, from every seed motion tried) in "
                "the report's four minutes; the settling time is in the table.",
                if_differs="The on-line forward GP does not bring the ball within a "
                "centimetre of the slow circle in this interaction time.",
            ),
            Comparison.judged(
                "basis vectors, slow",
                "20-25",
                ", ".join(str(n) for n in counts)
                + (" (seed motions)" if len(counts) > 1 else "")
                + f"; capacity {m['gp']['capacity']}",
                16 <= median_count < m["gp"]["capacity"],
                if_agrees="The basis size is the report's, within a few vectors.",
                if_differs="The basis size differs from the report's (or fills the capacity).",
            ),
            Comparison.judged(
                "training on raw samples (partial_fit every few ticks)",
                "the report's on-line learning (its filtering, if any, is not described)",
                f"raw samples: ball {ball(sr)}; phase-locked averages: {ball(s)}",
                not ok(sr, 3 * max(s.get("rms_ball_final_mm", 1.0), 3.0)),
                if_agrees="Raw samples carry the ball's free swing into the model: the arm "
                "answers the swing one update later and pumps it (a delayed loop around a "
                "pendulum with 1.4% damping); averaging the samples over one swing period at "
                "the same phase of the reference removes it.",
                if_differs="Raw samples work as well as the phase-locked averages here.",
            ),
            Comparison.judged(
                "fast circle learned on line",
                "ball on the circle, end effector on a smaller circle, after 20 minutes; "
                "13-15 basis vectors",
                f"ball {ball(f)} after {f['seed_seconds'] + f['duration']:.0f} s, "
                f"{f.get('n_basis_final', 0)} basis vectors"
                + (f"; above 5 cm for good from a period of {fb:.2f} s on" if fb else ""),
                ok(f, 20.0),
                if_agrees="The on-line forward GP also brings the ball onto the fast circle.",
                if_differs="Not reproduced in our capped interaction time. The exact model "
                "tracks the same protocol, so the controller is not the cause; "
                + (
                    f"the learned model loses the ball for good (error above 5 cm from then "
                    f"on) once the reference is at {fb:.2f} s per revolution, on its way from "
                    "24 s to 0.62 s: while the speed changes, the ball's steady response to "
                    "the flange's circle changes with it, and the model, fed from a lagging, "
                    "barely damped ball, falls behind."
                    if fb
                    else "the error stays above 2 cm."
                ),
            ),
            Comparison.judged(
                "a forward GP of the joints alone at 0.62 s per revolution (handover from "
                "the exact model)",
                "(not in the report: our check of the model class)",
                hand_text or "not run",
                not hand_fails,
                if_agrees="Trained on the exact controller's steady orbit, the GP holds the "
                "ball once it drives: the representation suffices and the failure above "
                "lies in learning from the model's own motion.",
                if_differs="Even trained on line on the exact controller's steady orbit, "
                "the GP loses the ball within seconds of taking over, so the failure is "
                "the model's, not the learning loop's: the training pairs all lie on one "
                "small flange circle (a few hundredths of a radian in joint space), which "
                "fixes how the ball moves along the circle but not how it moves across it; "
                "the GP's guess of the radial gain is off by the factor in the table, and "
                "with the long length scale it also flattens the steep map along the circle "
                "(a 2 cm flange circle carries a 20 cm ball circle).",
            ),
        ],
    )
