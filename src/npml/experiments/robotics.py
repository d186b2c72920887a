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
from sklearn.base import clone

from ..robotics import (
    BarrettWAM,
    ForwardModelIK,
    JointKernelSupportIK,
    StructuredOutputGPIK,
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
_IK_EVERY = {"analytic": 1, "FWGP": 5, "FWGP-200": 5, "JKSE": 10, "SOGP": 10}


def _sim_parts(ball=None):
    """The simulated WAM (optionally with the ball), the controller's model and computed
    torque."""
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
        # 200 points with the hyperparameters FWGP learned on its 31 (set below)
        "FWGP-200": None,
    }
    ref = TaskReference("figure_eight", period=period)
    duration = period * n_rev + 0.5
    results, fit_s = {}, {}
    sim, kin, ctrl = _sim_parts()
    # every run starts at rest at HOME; the first 0.5 s (reaching the curve) is not scored
    runs = [("analytic", DampedLeastSquaresIK(kin))] + [(k, None) for k in models]
    for key, ik in ctx.progress(runs, "figure-eight tracking"):
        if ik is None:
            if key == "FWGP-200":
                gp = clone(models["FWGP"].forward_model_).set_params(
                    kernel=models["FWGP"].forward_model_.kernel_, optimizer=None
                )
                models[key] = ForwardModelIK(gp, joint_bounds=limits)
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
        interval_ms = 1000.0 / r["ik_rate_hz"]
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
                r["ik_ms_median"] * r["ik_rate_hz"] / 500.0,
                "yes" if r["ik_ms_median"] < interval_ms else "no",
            ]
        )
    learned = {k: R[k]["rms_mm"] for k in ("JKSE", "SOGP", "FWGP")}
    best = min(learned, key=learned.get)
    fw, an = R["FWGP"]["rms_mm"], R["analytic"]["rms_mm"]
    slow = [
        k
        for k in ("JKSE", "SOGP", "FWGP", "FWGP-200")
        if R[k]["ik_ms_median"] >= 1000.0 / R[k]["ik_rate_hz"]
    ]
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
                "Median searches longer than their interval: " + ", ".join(slow) + "."
                if slow
                else "Every model's median search fits its interval (50 or 100 Hz; the 99th "
                "percentiles do not all: see the table)."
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
                    "search per 2 ms tick (ms)",
                    "median fits its interval",
                ],
                rows,
                note=f"Training data: motor babbling, random joint targets every 0.5 s in a "
                f"box of ±{BABBLE_SPREAD} rad around a hand-picked home posture (largest "
                f"recorded joint step between samples {m['babble_max_joint_step']:.3f} rad), "
                "random subsets of the sizes shown; FWGP-200 reuses the hyperparameters FWGP "
                "learned on its 31. The searches (L-BFGS-B on eq. 12 from the previous "
                "answer) run at 50 Hz (JKSE, structured-output GP) or 100 Hz (forward GPs) "
                "with the joint target interpolated at 500 Hz. Times on a shared 2-core "
                "machine, single-threaded.",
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


def _settling(per_s: np.ndarray, final_s: float) -> tuple[float, float]:
    """(final RMS level, seconds until the per-second RMS stays near it).

    ``per_s`` is the RMS error of each second (mm); the final level is the RMS of the last
    ``final_s`` seconds, and the error has settled once every later second stays below
    ``max(2 * level, level + 5 mm)``.
    """
    n_final = max(1, round(final_s))
    level = float(np.sqrt(np.mean(per_s[-n_final:] ** 2)))
    above = np.nonzero(per_s > max(2.0 * level, level + 5.0))[0]
    return level, float(above[-1] + 1) if above.size else 0.0
