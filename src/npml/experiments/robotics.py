"""Report reproduction, section ``robotics``: learned tracking control on a simulated WAM (§3).

The arm is the dynamic 7-DoF Barrett WAM of :mod:`npml.sim` (MuJoCo; Barrett's DH
kinematics, SimuRLacra's inertias, Barrett's torque limits), controlled at 500 Hz: every
2 ms tick an inverse model turns the task-space target into a joint target (searched from
the previous one, eq. 12) and a computed-torque controller turns that into motor torques.
Training data come from **motor babbling** (random joint targets inside a box around a
hand-picked home posture, all 7 joints, executed by the simulated arm and recorded as
measured): nothing the learned models see comes from the analytical solution, so they must
resolve the arm's redundancy themselves.  The analytical controller (damped least squares
with the simulator's Jacobian) is the baseline.
"""

from __future__ import annotations

import time

import numpy as np

from ..gaussian_process import SparseOnlineGPRegressor
from ..robotics import (
    BarrettWAM,
    ForwardModelIK,
    JointKernelSupportIK,
    StructuredOutputGPIK,
    analytic_ik,
    figure_eight,
)
from ._registry import Comparison, Context, Result, Table, experiment

#: Hand-picked home posture (flange near (0.456, 0, 0.30) m), the centre of the babbling.
HOME = np.array([0.0, 0.25, 0.0, 2.25, 0.0, -0.8, 0.0])
#: Half-width (rad) of the babbling box around HOME, every joint.
BABBLE_SPREAD = 0.3
#: The report's training-set sizes (§3.3) and ours where they differ.
REPORT_SIZES = {"JKSE": 8456, "SOGP": 200, "FWGP": 31}
_NAMES = {
    "analytic": "analytical controller (damped least squares, simulator Jacobian)",
    "JKSE": "joint kernel support estimation (one-class SVM)",
    "SOGP": "structured-output GP",
    "FWGP": "forward GP",
    "FWGP-200": "forward GP, 200 points (ours)",
}
#: Each model's inverse-kinematics rate: a search per tick where it fits, else every k ticks
#: (the joint target is interpolated in between).
_IK_EVERY = {"analytic": 1, "FWGP": 1, "FWGP-200": 1, "JKSE": 10, "SOGP": 10}


def _sim_parts(ball=None):
    from ..sim import ComputedTorqueController, KinematicModel, make_simulation, wam_spec

    model = KinematicModel(wam_spec().compile())
    return make_simulation(ball=ball), model, ComputedTorqueController(model)


def _babble(ctx: Context, seconds: float, stream: str):
    from ..sim import motor_babbling

    sim, _, ctrl = _sim_parts()
    sim.reset(HOME)
    return motor_babbling(
        sim, ctrl, seconds, rng=ctx.rng(stream), spread=BABBLE_SPREAD, mode="targets", hold=0.5
    )


def _forward_gp():
    from sklearn.gaussian_process import GaussianProcessRegressor
    from sklearn.gaussian_process.kernels import RBF, WhiteKernel
    from sklearn.gaussian_process.kernels import ConstantKernel as C

    kernel = C(0.1, (1e-4, 1e2)) * RBF(np.ones(7), (1e-2, 1e2)) + WhiteKernel(1e-6, (1e-8, 1e-2))
    return GaussianProcessRegressor(kernel, normalize_y=True, random_state=0)


def _path_summary(log, start: float) -> dict:
    s = log.summary(start=start)
    s["path"] = log.ee[log.t >= start][::10]
    return s


# ---------------------------------------------------------------------------------------
# Figure 2: the three learned inverse models in the 500 Hz loop
# ---------------------------------------------------------------------------------------
@experiment(
    "robotics",
    "fig2-figure-eight",
    title="Tracking the figure eight in the 500 Hz loop with learned inverse kinematics "
    "(JKSE, SOGP, FWGP)",
    reproduces="Report §3.2-3.3, eqs. (12)-(16), Figure 2: the three energy-based inverse "
    "models drive the simulated 7-DoF Barrett WAM through a computed-torque controller at "
    "500 Hz along a 15 cm figure eight, trained on motor babbling, with the report's data "
    "sizes (JKSE 8456 points, structured-output GP 200, forward GP 31), against the "
    "analytical controller.",
)
def figure_two(ctx: Context) -> dict:
    from ..sim import DampedLeastSquaresIK, LearnedIK, TaskReference, track

    period = 4.0
    n_rev = 1
    sizes = dict(REPORT_SIZES)
    if ctx.quick:
        sizes["JKSE"] = 1000
    sizes["FWGP-200"] = 200
    X, Q = _babble(ctx, 15.0 if ctx.quick else 90.0, "babbling")
    babble_step = float(np.abs(np.diff(Q, axis=0)).max())
    rng = ctx.rng("subsets")
    limits = BarrettWAM().joint_limits
    models = {
        # widths chosen on babbling data from {0.5, 2, 8} (JKSE gamma) and {0.3, 0.5, 1}
        # (SOGP length scale): the report gives none
        "JKSE": JointKernelSupportIK(gamma=0.5, nu=0.5, joint_bounds=limits),
        "SOGP": StructuredOutputGPIK(length_scale=1.0, joint_bounds=limits),
        "FWGP": ForwardModelIK(joint_bounds=limits),
        # the default forward GP without optimiser restarts (time budget)
        "FWGP-200": ForwardModelIK(_forward_gp(), joint_bounds=limits),
    }
    ref = TaskReference("figure_eight", period=period)
    duration = period * n_rev + 0.5
    results, fit_s = {}, {}
    sim, kin, ctrl = _sim_parts()
    # every run starts at rest at HOME; the first 0.5 s (reaching the curve) is not scored
    runs = [("analytic", DampedLeastSquaresIK(kin))] + [(k, None) for k in models]
    for key, ik in ctx.progress(runs, "figure-eight tracking"):
        if ik is None:
            idx = rng.choice(len(X), size=min(sizes[key], len(X)), replace=False)
            t0 = time.perf_counter()
            models[key].fit(X[idx], Q[idx])
            fit_s[key] = time.perf_counter() - t0
            ik = LearnedIK(models[key], max_iter=20)
        sim.reset(HOME)
        log = track(
            sim, ik, ctrl, lambda t: ref.position(t - 0.5), duration, ik_every=_IK_EVERY[key]
        )
        results[key] = _path_summary(log, 0.5)
        results[key]["ik_rate_hz"] = 500.0 / _IK_EVERY[key]
    return {
        "results": results,
        "fit_s": fit_s,
        "sizes": sizes,
        "n_babbling": len(X),
        "babbling_seconds": len(X) / 100.0,
        "babble_max_joint_step": babble_step,
        "desired": ref.position(np.linspace(0, period, 200, endpoint=False)),
        "period": period,
        "n_revolutions": n_rev,
    }


@figure_two.render
def _(m: dict, ctx: Context) -> Result:
    import matplotlib.pyplot as plt

    R = m["results"]
    keys = ["analytic", "JKSE", "SOGP", "FWGP", "FWGP-200"]
    fig, axes = plt.subplots(
        1, 4, figsize=(15, 3.6), sharex=True, sharey=True, layout="constrained"
    )
    X8 = np.asarray(m["desired"])
    for ax, key in zip(axes, ["JKSE", "SOGP", "FWGP", "analytic"], strict=True):
        P = np.asarray(R[key]["path"])
        ax.plot(X8[:, 1] * 100, X8[:, 2] * 100, "k--", lw=1, label="desired")
        ax.plot(P[:, 1] * 100, P[:, 2] * 100, color="tab:blue", lw=1.2, label="flange")
        n = m["sizes"].get(key, 0)
        label = f"{key} ({n} points)" if key != "analytic" else "analytical controller"
        ax.set_title(f"{label}\nRMS {R[key]['rms_mm']:.2f} mm", fontsize=9)
        ax.set_xlabel("y (cm)")
        ax.set_aspect("equal")
    axes[0].set_ylabel("z (cm)")
    axes[0].legend(fontsize=7, loc="lower left")
    fig.suptitle("Figure 2: 15 cm figure eight, simulated WAM at 500 Hz (flange path)")
    rows = []
    for key in keys:
        r = R[key]
        n = m["sizes"].get(key, "-")
        per_tick = r["ik_ms_median"] * 500.0 / r["ik_rate_hz"] / 1.0
        rows.append(
            [
                _NAMES[key],
                REPORT_SIZES.get(key, "-") if key != "FWGP-200" else "-",
                n,
                r["rms_mm"],
                r["max_mm"],
                r["jerk_rms"],
                r["max_joint_step_rad"],
                r["ik_rate_hz"],
                r["ik_ms_median"],
                r["ik_ms_p99"],
                "yes" if r["ik_ms_median"] < 2.0 else "no",
            ]
        )
        del per_tick
    learned = {k: R[k]["rms_mm"] for k in ("JKSE", "SOGP", "FWGP")}
    best = min(learned, key=learned.get)
    fw, an = R["FWGP"]["rms_mm"], R["analytic"]["rms_mm"]
    slow = [k for k in ("JKSE", "SOGP", "FWGP", "FWGP-200") if R[k]["ik_ms_median"] >= 2.0]
    return Result(
        summary=(
            f"On {m['n_babbling']} motor-babbling samples ({m['babbling_seconds']:.0f} s at "
            f"100 Hz, all 7 joints, no analytical solution), tracking a 15 cm figure eight "
            f"with the simulated WAM at 500 Hz: the forward GP (31 points) reaches "
            f"{fw:.2f} mm RMS, JKSE ({m['sizes']['JKSE']} points) "
            f"{R['JKSE']['rms_mm']:.1f} mm, the structured-output GP (200) "
            f"{R['SOGP']['rms_mm']:.1f} mm; the analytical controller {an:.2f} mm, and the "
            f"forward GP with 200 points {R['FWGP-200']['rms_mm']:.2f} mm. "
            + (
                "Median searches too slow for the 2 ms tick: " + ", ".join(slow) + "."
                if slow
                else "Every model's median search fits the 2 ms tick (the 99th percentiles "
                "do not all: see the table)."
            )
        ),
        figures={"figure_eight": fig},
        tables=[
            Table(
                "Flange error along the figure eight in the simulated loop (500 Hz physics "
                "and control, computed torque; first 0.5 s not scored)",
                [
                    "inverse model",
                    "report points",
                    "our points",
                    "RMS (mm)",
                    "max (mm)",
                    "joint jerk RMS (rad/s³)",
                    "largest joint-target step per tick (rad)",
                    "IK rate (Hz)",
                    "search median (ms)",
                    "search p99 (ms)",
                    "search fits 2 ms",
                ],
                rows,
                note=f"Training data: motor babbling, random joint targets every 0.5 s in a "
                f"box of ±{BABBLE_SPREAD} rad around a hand-picked home posture (largest "
                f"recorded joint step between samples {m['babble_max_joint_step']:.3f} rad), "
                "random subsets of the sizes shown. JKSE and the structured-output GP search "
                "at 50 Hz (the joint target is interpolated at 500 Hz) because their searches "
                "take longer than a tick. Times on a shared 2-core machine, single-threaded.",
            )
        ],
        comparisons=[
            Comparison.judged(
                "which learned model tracks best",
                "FWGP slightly better than JKSE and SOGP, near the analytical controller's "
                "precision, with far fewer points (8456 / 200 / 31)",
                f"best: {best}; RMS FWGP {fw:.2f} mm, JKSE {R['JKSE']['rms_mm']:.1f} mm, "
                f"SOGP {R['SOGP']['rms_mm']:.1f} mm; analytical {an:.2f} mm",
                best == "FWGP",
                if_agrees="The ranking agrees. On babbling data the gap is far larger than "
                "'slightly': the joint-density models answer with a weighted compromise of "
                "nearby training postures in a 10-D space, while the forward GP inverts a "
                "smooth model of the kinematics.",
                if_differs="The ranking differs from the report's on babbling data.",
            ),
            Comparison.judged(
                "forward GP near the analytical controller",
                "FWGP 'ultimately will lead to the precision of the analytical controller'",
                f"FWGP 31 points {fw:.2f} mm, 200 points {R['FWGP-200']['rms_mm']:.2f} mm; "
                f"analytical {an:.2f} mm",
                R["FWGP-200"]["rms_mm"] < 2 * an + 0.5,
                if_agrees="With more points the forward GP comes within a factor of two "
                "(plus half a millimetre) of the analytical controller in the same loop.",
                if_differs="Even with 200 points the forward GP stays well above the "
                "analytical controller's error in the loop.",
            ),
        ],
    )


# ---------------------------------------------------------------------------------------
# Figure 3: the ball on a 20 cm string, forward GP learned on line
# ---------------------------------------------------------------------------------------
#: The circle the ball follows: horizontal, radius 10 cm (20 cm across), 20 cm below the
#: flange's home height.
BALL_CIRCLE = {"centre": (0.45, 0.0, 0.10), "radius": 0.10}
#: One hyperparameter setting for both speeds (the report: "the same parameter setting").
BALL_GP = {"signal_var": 0.01, "length_scale": 1.0, "alpha": 1e-5, "capacity": 30, "tol": 1e-3}


def _ball_run(ctx: Context, period: float, duration: float, stream: str) -> dict:
    from sklearn.gaussian_process.kernels import RBF
    from sklearn.gaussian_process.kernels import ConstantKernel as C

    from ..sim import TaskReference, motor_babbling, track

    sim, _, ctrl = _sim_parts(ball="tendon")
    sim.reset(HOME)
    # a short, gentle babbling seeds the model (2 s; slow targets do not set the ball
    # swinging), then the model learns on line while the ball is tracked
    Xb, Qb = motor_babbling(sim, ctrl, 2.0, rng=ctx.rng(stream), spread=0.1, hold=1.0, point="ball")
    g = BALL_GP
    gp = SparseOnlineGPRegressor(
        C(g["signal_var"], "fixed") * RBF(g["length_scale"], "fixed"),
        alpha=g["alpha"],
        capacity=g["capacity"],
        tol=g["tol"],
    )
    model = ForwardModelIK(gp, joint_bounds=sim.joint_limits)
    model.partial_fit(Xb, Qb)
    ref = TaskReference(
        "circle", period=period, centre=BALL_CIRCLE["centre"], size=BALL_CIRCLE["radius"]
    )
    basis, fit_times = [], []
    learn_every = 5  # 100 Hz updates

    def on_tick(k, s, q_des):
        if k % learn_every == 0:
            t0 = time.perf_counter()
            model.partial_fit(s.ball_position()[None], s.q[None])
            fit_times.append(time.perf_counter() - t0)
        if k % 250 == 0:
            basis.append(model.forward_model_.n_basis_)

    class _IK:
        def solve(self, x, q):
            return model.solve(x, q, max_iter=5)

    log = track(
        sim, _IK(), ctrl, ref.position, duration, ik_every=5, on_tick=on_tick, max_joint_speed=0.4
    )
    eb, ee_r = (
        log.errors_mm("ball"),
        1000 * np.linalg.norm(log.ee[:, :2] - np.asarray(BALL_CIRCLE["centre"][:2]), axis=1),
    )
    sec = round(1 / sim.dt)
    per_s = np.sqrt(np.mean(eb[: len(eb) // sec * sec].reshape(-1, sec) ** 2, axis=1))
    final = slice(len(eb) - min(len(eb), int(period * sec)) if period < duration else 0, None)
    # the error has settled when the per-second RMS stays within 25% of its final level
    level = float(np.sqrt(np.mean(eb[final] ** 2)))
    above = np.nonzero(per_s > 1.25 * max(level, 1.0))[0]
    settle = float(above[-1] + 1) if above.size else 0.0
    image = _render_still(sim)
    ee_err = 1000 * np.linalg.norm(log.ee[final][:, :2] - log.x_des[final][:, :2], axis=1)
    return {
        "period": period,
        "duration": duration,
        "rms_ball_final_mm": level,
        "rms_ee_final_xy_mm": float(np.sqrt(np.mean(ee_err**2))),
        "ee_radius_final_mm": float(np.mean(ee_r[final])),
        "settle_s": settle,
        "settled": bool(settle < duration - period),
        "per_second_rms_mm": per_s,
        "basis": np.array(basis),
        "n_basis_final": int(model.forward_model_.n_basis_),
        "partial_fit_ms": float(1000 * np.median(fit_times)),
        "ik_ms_median": float(1000 * np.median(log.ik_time)),
        "ball_path": log.ball[final][::10],
        "ee_path": log.ee[final][::10],
        "max_string_mm": float(1000 * np.max(np.linalg.norm(log.ball - log.ee, axis=1))),
        "image": image,
    }


def _render_still(sim):
    from ..envs._wam import _camera, render_available

    if not render_available():
        return None
    import mujoco

    with mujoco.Renderer(sim.model, 240, 320) as r:
        r.update_scene(sim.data, camera=_camera())
        return r.render()


@experiment(
    "robotics",
    "fig3-ball-circle",
    title="Figure 3: a ball on a 20 cm string moved along a horizontal circle by an on-line "
    "forward GP",
    reproduces="Report §3.3, Figure 3 (after Bócsi, Hennig, Csató & Peters, ICRA 2012): the "
    "simulated WAM carries a ball on a 20 cm string; a sparse on-line GP forward model from "
    "the joints to the ball, learned while tracking and inverted locally from the current "
    "posture, moves the ball on a horizontal 20 cm circle, slowly (24 s per revolution) and "
    "fast (0.62 s).",
)
def figure_three(ctx: Context) -> dict:
    slow_s, fast_s = (8.0, 4.0) if ctx.quick else (48.0, 30.0)
    runs = {}
    for name, period, dur in ctx.progress(
        [("slow", 24.0, slow_s), ("fast", 0.62, fast_s)], "ball on a string"
    ):
        runs[name] = _ball_run(ctx, period, dur, name)
    return {"runs": runs, "gp": BALL_GP, "circle": BALL_CIRCLE}


@figure_three.render
def _(m: dict, ctx: Context) -> Result:
    import matplotlib.pyplot as plt

    runs = m["runs"]
    c = np.asarray(m["circle"]["centre"])
    r0 = m["circle"]["radius"]
    th = np.linspace(0, 2 * np.pi, 200)
    fig, axes = plt.subplots(1, 4, figsize=(16, 3.8), layout="constrained")
    for ax, name in zip(axes[:2], ["slow", "fast"], strict=True):
        run = runs[name]
        ax.plot(
            (c[0] + r0 * np.cos(th)) * 100,
            (c[1] + r0 * np.sin(th)) * 100,
            "k--",
            lw=1,
            label="desired circle",
        )
        B, E = np.asarray(run["ball_path"]), np.asarray(run["ee_path"])
        ax.plot(B[:, 0] * 100, B[:, 1] * 100, color="tab:orange", lw=1, label="ball")
        ax.plot(E[:, 0] * 100, E[:, 1] * 100, color="tab:blue", lw=1, label="end effector")
        ax.set_aspect("equal")
        ax.set_xlabel("x (cm)")
        ax.set_ylabel("y (cm)")
        ax.set_title(f"{name}: {run['period']} s per revolution (last revolution)", fontsize=9)
        ax.legend(fontsize=7, loc="upper right")
    for name, color in (("slow", "tab:green"), ("fast", "tab:red")):
        run = runs[name]
        e = np.asarray(run["per_second_rms_mm"])
        axes[2].semilogy(np.arange(len(e)) + 0.5, e, color=color, label=name)
        b = np.asarray(run["basis"])
        axes[3].plot(np.arange(len(b)) * 0.5, b, color=color, label=name)
    axes[2].set_xlabel("interaction time (s)")
    axes[2].set_ylabel("ball error, RMS per second (mm)")
    axes[2].legend(fontsize=8)
    axes[3].set_xlabel("interaction time (s)")
    axes[3].set_ylabel("basis vectors")
    axes[3].legend(fontsize=8)
    figures = {"ball_circle": fig}
    still = runs["slow"]["image"]
    if still is not None:
        f2, ax2 = plt.subplots(figsize=(4.5, 3.4), layout="constrained")
        ax2.imshow(np.asarray(still, dtype=np.uint8))
        ax2.set_axis_off()
        ax2.set_title("the simulated WAM with the ball (end of the slow run)", fontsize=9)
        figures["ball_still"] = f2
    s, f = runs["slow"], runs["fast"]
    rows = [
        [
            name,
            run["period"],
            run["duration"],
            run["settle_s"] if run["settled"] else "no",
            run["rms_ball_final_mm"],
            run["rms_ee_final_xy_mm"],
            run["ee_radius_final_mm"],
            run["n_basis_final"],
            run["partial_fit_ms"],
            run["ik_ms_median"],
            run["max_string_mm"],
        ]
        for name, run in (("slow", s), ("fast", f))
    ]
    render_note = (
        "A rendered still of the arm is shown (MuJoCo offscreen, EGL)."
        if still is not None
        else "No offscreen OpenGL context on this machine: no rendered still."
    )
    return Result(
        summary=(
            f"Slow circle (24 s per revolution): after {s['duration']:.0f} s of interaction "
            f"the ball's RMS error over the last revolution is {s['rms_ball_final_mm']:.0f} mm "
            f"with {s['n_basis_final']} basis vectors; fast circle (0.62 s): "
            f"{f['rms_ball_final_mm']:.0f} mm after {f['duration']:.0f} s with "
            f"{f['n_basis_final']} basis vectors. " + render_note
        ),
        figures=figures,
        tables=[
            Table(
                "Ball on a 20 cm string following a horizontal circle of radius 10 cm; "
                "forward GP learned on line (100 Hz updates), searched at 100 Hz, control at "
                "500 Hz",
                [
                    "setting",
                    "s per revolution",
                    "interaction (s)",
                    "error settled after (s)",
                    "ball RMS, last revolution (mm)",
                    "end effector xy error (mm)",
                    "end-effector circle radius (mm)",
                    "basis vectors",
                    "partial_fit (ms)",
                    "search (ms)",
                    "longest string (mm)",
                ],
                rows,
                note="Same GP hyperparameters for both speeds: "
                + ", ".join(f"{k} {v}" for k, v in m["gp"].items())
                + ". Seeded by 2 s of gentle babbling. The string is a length-limited "
                "tendon (slack allowed); the ball has light air drag.",
            )
        ],
        comparisons=[
            Comparison.judged(
                "slow circle learned on line",
                "4 minutes of interaction; ball on the circle; 20-25 basis vectors",
                f"ball RMS {s['rms_ball_final_mm']:.0f} mm after {s['duration']:.0f} s; "
                f"{s['n_basis_final']} basis vectors",
                s["rms_ball_final_mm"] < 20.0,
                if_agrees="The ball follows the circle within 2 cm.",
                if_differs="Our on-line forward model does not bring the ball onto the "
                "circle in this interaction time: the error stays above 2 cm.",
            ),
            Comparison.judged(
                "fast circle learned on line",
                "20 minutes of interaction; ball on the circle, end effector on a smaller "
                "circle; 13-15 basis vectors",
                f"ball RMS {f['rms_ball_final_mm']:.0f} mm after {f['duration']:.0f} s; "
                f"{f['n_basis_final']} basis vectors",
                f["rms_ball_final_mm"] < 20.0,
                if_agrees="The ball follows the fast circle within 2 cm.",
                if_differs="Not reproduced in our (much shorter) interaction time: the "
                "ball's error stays above 2 cm.",
            ),
        ],
    )


# ---------------------------------------------------------------------------------------
# §3.4: transfer learning between two arms
# ---------------------------------------------------------------------------------------
_Q_REST = np.array([0.0, 0.8, 0.0, 1.6])

#: The source robot.  The report's source is a simulated 8-DoF Sarcos Master arm, whose
#: kinematic model is not public; ours is a second 7-link arm of a different build (mirrored
#: shoulder, longer upper arm, 10 cm base offset, other elbow offsets), joints 1-4 moving.
_SOURCE_DH = [
    [np.pi / 2, 0.0, 0.10],
    [-np.pi / 2, 0.0, 0.0],
    [np.pi / 2, 0.06, 0.45],
    [-np.pi / 2, -0.06, 0.0],
    [np.pi / 2, 0.0, 0.40],
    [-np.pi / 2, 0.0, 0.0],
    [np.pi / 2, 0.0, 0.10],
]
_SOURCE_LIMITS = [[-2.5, 2.5], [-2, 2], [-2.5, 2.5], [-0.9, 2.8], [-2, 2], [-1.5, 1.5], [-2.5, 2.5]]
_SOURCE_CENTRE = np.array([0.50, 0.0, 0.50])
_TARGET_CENTRE = np.array([0.45, 0.0, 0.30])


def _transfer_data(n_points: int):
    """Both arms track the trefoil knot with their analytical controllers (paired rows)."""
    from ..robotics import DHArm, trefoil_knot

    source = DHArm(_SOURCE_DH, _SOURCE_LIMITS, active_joints=4)
    target = BarrettWAM(active_joints=4)
    Ks = trefoil_knot(n_points, centre=_SOURCE_CENTRE)
    Kt = trefoil_knot(n_points, centre=_TARGET_CENTRE)
    qs = analytic_ik(source, Ks[:1], np.array([0.0, -0.8, 0.0, 1.6]), n_steps=400)[0]
    qt = analytic_ik(target, Kt[:1], _Q_REST, n_steps=400)[0]
    Qs, Qt = analytic_ik(source, Ks, qs), analytic_ik(target, Kt, qt)
    return source, target, np.hstack([Qs, Ks]), np.hstack([Qt, Kt])


def _rmse_mm(A, B):
    return float(1000 * np.sqrt(np.mean(np.sum((A - B) ** 2, axis=1))))


@experiment(
    "robotics",
    "fig4-alignment",
    title="Transfer between two arms: direct and rough alignment of PCA subspaces",
    reproduces="Report §3.4, eqs. (17)-(18), Figure 4: both arms track a trefoil knot with "
    "their analytical controllers for one minute; source data (joints, positions) are "
    "mapped onto the target's by direct (paired) and rough (distribution) alignment.",
)
def figure_four(ctx: Context) -> Result:
    import matplotlib.pyplot as plt

    from ..robotics import LinearTaskAlignment

    n = 300 if ctx.quick else 600  # one minute at 5 or 10 Hz
    _, _, Ds, Dt = _transfer_data(n)
    rows = []
    for J in ctx.progress(range(1, 8), "alignment vs latent dimension"):
        model = LinearTaskAlignment(J).fit(Ds, Dt)
        P = model.predict(Ds)
        rows.append(
            [
                J,
                "direct",
                model.explained_variance_ratio_[0],
                model.explained_variance_ratio_[1],
                _rmse_mm(P[:, 4:], Dt[:, 4:]),
                float(np.sqrt(np.mean((P[:, :4] - Dt[:, :4]) ** 2))),
            ]
        )
    J = 4
    direct = LinearTaskAlignment(J).fit(Ds, Dt)
    perm = ctx.rng(40).permutation(n)
    rough = LinearTaskAlignment(J, method="rough").fit(Ds[perm], Dt)  # pairing destroyed
    Pd, Pr = direct.predict(Ds), rough.predict(Ds)
    mean_gap = float(1000 * np.linalg.norm(Pr[:, 4:].mean(0) - Dt[:, 4:].mean(0)))
    std_ratio = (Pr[:, 4:].std(0) / Dt[:, 4:].std(0)).tolist()
    rows.append(
        [
            J,
            "rough (unpaired)",
            rough.explained_variance_ratio_[0],
            rough.explained_variance_ratio_[1],
            _rmse_mm(Pr[:, 4:], Dt[:, 4:]),
            float(np.sqrt(np.mean((Pr[:, :4] - Dt[:, :4]) ** 2))),
        ]
    )
    fig = plt.figure(figsize=(12, 4))
    for i, (name, P) in enumerate([("direct alignment", Pd), ("rough alignment", Pr)]):
        ax = fig.add_subplot(1, 2, i + 1, projection="3d")
        ax.plot(
            *(Ds[:, 4:] - _SOURCE_CENTRE + _TARGET_CENTRE).T,
            color="tab:red",
            lw=0.8,
            label="source (shifted to the target's centre)",
        )
        ax.plot(*Dt[:, 4:].T, color="tab:blue", lw=1.2, label="target")
        ax.plot(*P[:, 4:].T, "--", color="tab:green", lw=1.2, label="transferred")
        ax.set_title(f"{name}: RMSE {_rmse_mm(P[:, 4:], Dt[:, 4:]):.1f} mm")
        ax.legend(fontsize=7, loc="upper left")
    direct_mm = rows[J - 1][4]
    return Result(
        summary=(
            f"With a 4-dimensional latent space (source/target variance kept "
            f"{rows[J - 1][2]:.3f} / {rows[J - 1][3]:.3f}), direct alignment transfers the "
            f"source arm's trefoil data onto the Barrett WAM's with a position RMSE of "
            f"{direct_mm:.2f} mm; rough alignment, without correspondences, misses by "
            f"{rows[-1][4]:.0f} mm point by point but reproduces the mean (gap "
            f"{mean_gap:.1e} mm) and the spread (std ratios "
            + ", ".join(f"{r:.2f}" for r in std_ratio)
            + ")."
        ),
        figures={"alignment": fig},
        tables=[
            Table(
                "Transfer error of the source data against the paired target data, by latent "
                "dimension J",
                [
                    "J",
                    "method",
                    "source variance kept",
                    "target variance kept",
                    "position RMSE (mm)",
                    "joint RMSE (rad)",
                ],
                rows,
                note="Source: a second 7-link arm of our own build (the Sarcos Master model is "
                "not public), joints 1-4 moving; data rows are (4 joint angles, 3-D position).",
            )
        ],
        comparisons=[
            Comparison(
                "direct alignment transfers accurately",
                "Figures 4a-b: transferred points on the target (no number given)",
                f"{direct_mm:.2f} mm RMSE at J = 4",
                direct_mm < 10.0,
                "Claim (1), small information loss of the dimensionality reduction: "
                "J = 4 of 7 keeps all but a fraction of a percent of the variance.",
            ),
            Comparison(
                "rough alignment: inaccurate, but correct mean and variance",
                "Figure 4c (no number given)",
                f"{rows[-1][4]:.0f} mm RMSE; mean gap {mean_gap:.1e} mm; std ratios "
                + ", ".join(f"{r:.2f}" for r in std_ratio),
                mean_gap < 1.0 and all(0.8 < r < 1.25 for r in std_ratio),
            ),
        ],
        metrics={"rows": rows, "rough_mean_gap_mm": mean_gap, "rough_std_ratio": std_ratio},
    )


@experiment(
    "robotics",
    "fig5-transfer",
    title="Using the transfer: a figure eight drawn by the source arm, and a forward model "
    "learned from 3 s of babbling",
    reproduces="Report §3.4, Figure 5c (a figure eight tracked by the source arm, transferred "
    "through the trefoil alignment and followed by the WAM) and Figures 5a-b (3 s of "
    "quasi-random movement plus transferred points to train the on-line forward GP).",
)
def figure_five(ctx: Context) -> Result:
    import matplotlib.pyplot as plt
    from scipy.spatial import procrustes
    from sklearn.gaussian_process.kernels import RBF

    from ..robotics import LinearTaskAlignment

    n = 150 if ctx.quick else 600
    source, target, Ds, Dt = _transfer_data(n)
    direct = LinearTaskAlignment(4).fit(Ds, Dt)
    # 5c: the source arm draws a figure eight inside its trefoil; the WAM follows the
    # transferred joint trajectory.
    X8s = figure_eight(120, centre=_SOURCE_CENTRE, size=0.10)
    q8 = analytic_ik(source, X8s[:1], Ds[0, :4], n_steps=400)[0]
    Q8s = analytic_ik(source, X8s, q8)
    Q8t = direct.predict(np.hstack([Q8s, X8s]))[:, :4]
    drawn = target.forward_kinematics(Q8t)
    desired = figure_eight(120, centre=_TARGET_CENTRE, size=0.10)
    _, _, disparity = procrustes(desired, drawn)
    rmse_8 = _rmse_mm(drawn, desired)
    # 5a: 3 s of babbling at 100 Hz from the first trefoil posture (random walks of three
    # step sizes: how much of the workspace 3 s cover), then rough alignment of the source's
    # trefoil data onto the babbling data, as extra forward-model training points.
    X8 = figure_eight(80, centre=_TARGET_CENTRE, size=0.10)
    q_start = analytic_ik(target, X8[:1], Dt[0, :4], n_steps=400)[0]
    rows, consistency = [], {}
    for step in ctx.progress([0.003, 0.01, 0.03], "forward GP with transfer"):
        rng = ctx.rng(41)
        q = Dt[0, :4].copy()
        Qb = np.empty((300, 4))
        for i in range(300):
            q = np.clip(
                q + rng.normal(scale=step, size=4) + 0.02 * (Dt[0, :4] - q),
                target.joint_limits[:, 0],
                target.joint_limits[:, 1],
            )
            Qb[i] = q
        Db = np.hstack([Qb, target.forward_kinematics(Qb)])
        Dx = LinearTaskAlignment(4, method="rough").fit(Ds, Db).predict(Ds)
        consistency[step] = float(
            np.median(
                1000 * np.linalg.norm(target.forward_kinematics(Dx[:, :4]) - Dx[:, 4:], axis=1)
            )
        )
        training = {
            "babbling only": Db,
            "+ rough-transferred trefoil": np.vstack([Db, Dx]),
            "+ direct-transferred trefoil": np.vstack([Db, direct.predict(Ds)]),
        }
        for name, D in training.items():
            sogp = SparseOnlineGPRegressor(RBF(np.full(4, 0.5)), alpha=1e-4, capacity=50)
            model = ForwardModelIK(sogp, joint_bounds=target.joint_limits)
            order = np.random.default_rng(0).permutation(len(D))
            model.partial_fit(D[order, 4:], D[order, :4])
            P = model.predict_trajectory(X8, q_start=q_start)
            rows.append([step, name, len(D), _rmse_mm(target.forward_kinematics(P), X8)])
    fig, axes = plt.subplots(1, 2, figsize=(11, 4), layout="constrained")
    axes[0].plot(desired[:, 1] * 100, desired[:, 2] * 100, "k--", lw=1, label="desired")
    axes[0].plot(
        drawn[:, 1] * 100,
        drawn[:, 2] * 100,
        color="tab:blue",
        label="WAM following the transferred trajectory",
    )
    axes[0].set_aspect("equal")
    axes[0].set_xlabel("y (cm)")
    axes[0].set_ylabel("z (cm)")
    axes[0].set_title(f"Figure 5c: RMSE {rmse_8:.1f} mm, Procrustes disparity {disparity:.3f}")
    axes[0].legend(fontsize=8)
    steps = sorted({r[0] for r in rows})
    for k, name in enumerate(
        ["babbling only", "+ rough-transferred trefoil", "+ direct-transferred trefoil"]
    ):
        vals = [r[3] for r in rows if r[1] == name]
        axes[1].bar(np.arange(len(steps)) + 0.27 * (k - 1), vals, width=0.27, label=name)
    axes[1].set_xticks(range(len(steps)), [f"{s} rad steps" for s in steps])
    axes[1].set_yscale("log")
    axes[1].set_ylabel("figure-eight tracking RMSE (mm)")
    axes[1].set_title("Figures 5a-b: forward GP after 3 s of babbling")
    axes[1].legend(fontsize=8)
    small = {r[1]: r[3] for r in rows if r[0] == steps[0]}
    base, with_rough = small["babbling only"], small["+ rough-transferred trefoil"]
    helped = sum(
        {r[1]: r[3] for r in rows if r[0] == s}["+ rough-transferred trefoil"]
        < {r[1]: r[3] for r in rows if r[0] == s}["babbling only"]
        for s in steps
    )
    return Result(
        summary=(
            f"A figure eight drawn by the source arm and transferred through the trefoil "
            f"alignment is followed by the WAM with an RMSE of {rmse_8:.1f} mm to the desired "
            f"figure (shape disparity after translation, rotation and scaling: "
            f"{disparity:.3f}). After 3 s of babbling in small steps ({steps[0]} rad) the "
            f"forward GP tracks with {base:.1f} mm RMSE and with {with_rough:.1f} mm once the "
            f"rough-transferred trefoil points are added; the rough transfer helps in "
            f"{helped} of {len(steps)} babbling regimes; the direct-transferred (paired) points "
            f"bring the small-step model to {small['+ direct-transferred trefoil']:.1f} mm."
        ),
        figures={"transfer": fig},
        tables=[
            Table(
                "Forward GP (sparse on-line, 50 basis points) trained on 3 s of "
                "babbling with and without transferred points",
                ["training data", "points", "figure-eight RMSE (mm)"],
                rows,
            )
        ],
        comparisons=[
            Comparison(
                "figure eight through the transferred trajectory",
                "Figure 5c: a recognisable figure eight (no number given)",
                f"RMSE {rmse_8:.1f} mm, disparity {disparity:.3f}",
                disparity < 0.1,
            ),
            Comparison(
                "transfer speeds up forward-model learning",
                "Figure 5a: an imperfect but usable figure eight after 3 s plus transferred points",
                f"babbling only {base:.1f} mm; with rough transfer {with_rough:.1f} mm",
                with_rough < base,
                "The rough alignment matches only means and covariances, so its "
                "points are not kinematically consistent on the target arm; whether "
                "they help depends on how poor the 3 s model is.",
            ),
        ],
        metrics={
            "figure_eight_rmse_mm": rmse_8,
            "procrustes_disparity": disparity,
            "rows": rows,
            "rough_consistency_mm": consistency,
        },
    )
