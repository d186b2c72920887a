"""Report reproduction, section ``robotics``: transfer between two arms (§3.4, Figures 4-5).

Both arms are dynamic (:mod:`npml.sim`): the 7-DoF stand-in for the report's Sarcos Master
(no public model exists) and the Barrett WAM, each under computed torque at 500 Hz with its
analytical task-space controller (damped least squares on its own model, joints 1-4, the
wrist held).  Figure 4 aligns their trefoil data (eqs. 17-18); Figure 5 uses the alignment:
a transferred figure eight (5c) and a forward GP trained on 3 s of babbling plus
transferred points, frozen (5a) or learning on while tracking (5b).
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from ..gaussian_process import SparseOnlineGPRegressor
from ..robotics import ForwardModelIK
from ._registry import Comparison, Context, Result, Table, experiment
from .robotics import _settling

# ---------------------------------------------------------------------------------------
# §3.4: transfer learning between two arms (both dynamic, in the 500 Hz loop)
# ---------------------------------------------------------------------------------------
#: Joints 1-4 move in the transfer experiments (the wrist is held); data rows are
#: (q1..q4, x, y, z).
_TRANSFER_JOINTS = [0, 1, 2, 3]
_SOURCE_CENTRE = np.array([0.50, 0.0, 0.50])
_TARGET_CENTRE = np.array([0.45, 0.0, 0.30])
#: Where each arm rests before reaching the trefoil (wrist: the WAM's home wrist, the
#: source arm's zero).
_SOURCE_REST = np.array([0.0, -0.8, 0.0, 1.6, 0.0, 0.0, 0.0])
_TARGET_REST = np.array([0.0, 0.8, 0.0, 1.6, 0.0, -0.8, 0.0])
_TREFOIL_PERIOD = 20.0
_EIGHT = {"period": 8.0, "size": 0.10, "revolutions": 2}


def _arm_parts(arm: str):
    from ..sim import ComputedTorqueController, KinematicModel, make_simulation

    sim = make_simulation(arm)
    kin = KinematicModel(sim.model)  # no ball: the arm model is the simulated one
    return sim, kin, ComputedTorqueController(kin)


def _reach(kin, x, q0, n_steps: int = 300) -> np.ndarray:
    """Joint posture (7,) reaching ``x`` from ``q0`` by damped least squares (joints 1-4)."""
    from ..sim import DampedLeastSquaresIK

    return DampedLeastSquaresIK(kin, n_iter=n_steps, active_joints=_TRANSFER_JOINTS).solve(x, q0)


def _analytic_run(arm: str, ref, duration: float, q0, every: int = 50):
    """An arm tracks ``ref`` with its analytical controller in the loop; rows (q1..q4, x)
    every ``every`` ticks (10 Hz)."""
    from ..sim import DampedLeastSquaresIK, track

    sim, kin, ctrl = _arm_parts(arm)
    q_start = _reach(kin, ref.position(0.0), q0)
    sim.reset(q_start)
    # (the redundant joint is pulled back to the start posture, so it does not drift)
    ik = DampedLeastSquaresIK(kin, active_joints=_TRANSFER_JOINTS, home=q_start)
    # the analytical controller at 100 Hz (the joint target interpolated at 500 Hz)
    log = track(sim, ik, ctrl, ref.position, duration, ik_every=5, record_every=every)
    D = np.hstack([log.q[:, _TRANSFER_JOINTS], log.ee])
    return D, log, q_start


@lru_cache(maxsize=2)
def _trefoil_data(duration: float):
    """Both dynamic arms track the trefoil knot at the same speed: paired rows."""
    from ..sim import TaskReference

    refs = {
        "source": TaskReference("trefoil", period=_TREFOIL_PERIOD, centre=_SOURCE_CENTRE),
        "wam": TaskReference("trefoil", period=_TREFOIL_PERIOD, centre=_TARGET_CENTRE),
    }
    Ds, log_s, qs = _analytic_run("source", refs["source"], duration, _SOURCE_REST)
    Dt, log_t, qt = _analytic_run("wam", refs["wam"], duration, _TARGET_REST)
    errs = {
        "source": log_s.summary(start=1.0)["rms_mm"],
        "wam": log_t.summary(start=1.0)["rms_mm"],
    }
    return Ds, Dt, qs, qt, errs


def _rmse_mm(A, B):
    return float(1000 * np.sqrt(np.mean(np.sum((A - B) ** 2, axis=1))))


@experiment(
    "robotics",
    "fig4-alignment",
    title="Transfer between two arms: direct and rough alignment of PCA subspaces",
    reproduces="Report §3.4, eqs. (17)-(18), Figure 4: the dynamic source arm (a 7-DoF "
    "stand-in for the Sarcos Master) and the dynamic WAM track a trefoil knot with their "
    "analytical controllers at 500 Hz for one minute; the source data (joints, positions) "
    "are mapped onto the WAM's by direct (paired) and rough (distribution) alignment.",
)
def figure_four(ctx: Context) -> dict:
    from ..robotics import LinearTaskAlignment

    duration = 20.0 if ctx.quick else 60.0  # the report: one minute
    Ds, Dt, _, _, track_err = _trefoil_data(duration)
    sweep = []
    for J in ctx.progress(range(1, 8), "alignment vs latent dimension"):
        model = LinearTaskAlignment(J).fit(Ds, Dt)
        P = model.predict(Ds)
        sweep.append(
            {
                "J": J,
                "source_var": float(model.explained_variance_ratio_[0]),
                "target_var": float(model.explained_variance_ratio_[1]),
                "position_mm": _rmse_mm(P[:, 4:], Dt[:, 4:]),
                "joint_rad": float(np.sqrt(np.mean((P[:, :4] - Dt[:, :4]) ** 2))),
            }
        )
    J = 4
    direct = LinearTaskAlignment(J).fit(Ds, Dt)
    perm = ctx.rng("unpair").permutation(len(Ds))
    rough = LinearTaskAlignment(J, method="rough").fit(Ds[perm], Dt)  # pairing destroyed
    Pd, Pr = direct.predict(Ds), rough.predict(Ds)
    return {
        "duration": duration,
        "n_points": len(Ds),
        "analytic_rms_mm": track_err,
        "sweep": sweep,
        "J": J,
        "direct_mm": _rmse_mm(Pd[:, 4:], Dt[:, 4:]),
        "direct_joint_rad": float(np.sqrt(np.mean((Pd[:, :4] - Dt[:, :4]) ** 2))),
        "rough_mm": _rmse_mm(Pr[:, 4:], Dt[:, 4:]),
        "rough_mean_gap_mm": float(1000 * np.linalg.norm(Pr[:, 4:].mean(0) - Dt[:, 4:].mean(0))),
        "rough_std_ratio": Pr[:, 4:].std(0) / Dt[:, 4:].std(0),
        "direct_std_ratio": Pd[:, 4:].std(0) / Dt[:, 4:].std(0),
        "source": Ds,
        "target": Dt,
        "direct": Pd,
        "rough": Pr,
    }


@figure_four.render
def _(m: dict, ctx: Context) -> Result:
    import matplotlib.pyplot as plt

    Ds, Dt = np.asarray(m["source"]), np.asarray(m["target"])
    fig = plt.figure(figsize=(12, 4.2), layout="constrained")
    for i, (name, key) in enumerate([("direct alignment", "direct"), ("rough alignment", "rough")]):
        P = np.asarray(m[key])
        ax = fig.add_subplot(1, 2, i + 1, projection="3d")
        shifted = (Ds[:, 4:] - _SOURCE_CENTRE + _TARGET_CENTRE) * 100
        ax.plot(*shifted.T, color="tab:red", lw=0.8, label="source (shifted to the WAM's centre)")
        ax.plot(*(Dt[:, 4:] * 100).T, color="tab:blue", lw=1.2, label="target (WAM)")
        ax.plot(*(P[:, 4:] * 100).T, "--", color="tab:green", lw=1.2, label="transferred")
        ax.set_xlabel("x (cm)")
        ax.set_ylabel("y (cm)")
        ax.set_zlabel("z (cm)")
        ax.set_title(f"{name}: position RMSE {_rmse_mm(P[:, 4:], Dt[:, 4:]):.1f} mm", fontsize=9)
        ax.legend(fontsize=7, loc="upper left")
    rows = [
        [s["J"], "direct", s["source_var"], s["target_var"], s["position_mm"], s["joint_rad"]]
        for s in m["sweep"]
    ]
    rows.append(
        [
            m["J"],
            "rough (unpaired)",
            m["sweep"][m["J"] - 1]["source_var"],
            m["sweep"][m["J"] - 1]["target_var"],
            m["rough_mm"],
            "-",
        ]
    )
    sr = np.asarray(m["rough_std_ratio"])
    kept = m["sweep"][m["J"] - 1]
    direct_ok = m["direct_mm"] < 10.0
    rough_stats = m["rough_mean_gap_mm"] < 1.0 and bool(np.all((sr > 0.8) & (sr < 1.25)))
    rough_inaccurate = m["rough_mm"] > 3 * m["direct_mm"]
    return Result(
        summary=(
            f"Both dynamic arms tracked the trefoil knot for {m['duration']:.0f} s with their "
            f"analytical controllers (flange RMS {m['analytic_rms_mm']['source']:.2f} mm "
            f"source, {m['analytic_rms_mm']['wam']:.2f} mm WAM), {m['n_points']} paired "
            f"rows at 10 Hz. With a {m['J']}-dimensional latent space (variance kept "
            f"{kept['source_var']:.3f} / {kept['target_var']:.3f}) direct alignment maps the "
            f"source's data onto the WAM's with a position RMSE of {m['direct_mm']:.2f} mm; "
            f"rough alignment, without correspondences, misses by {m['rough_mm']:.0f} mm "
            f"point by point while matching the mean (gap {m['rough_mean_gap_mm']:.1e} mm) "
            "and the spread (std ratios " + ", ".join(f"{r:.2f}" for r in sr) + ")."
        ),
        figures={"alignment": fig},
        tables=[
            Table(
                "Transfer error of the source data against the paired WAM data, by latent "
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
                note="Source: a 7-DoF stand-in of our own build for the Sarcos Master (no "
                "public model), dynamic; both arms move joints 1-4 (wrist held), trefoil at "
                f"{_TREFOIL_PERIOD:.0f} s per revolution; data rows (4 joint angles, "
                "3-D flange position).",
            )
        ],
        comparisons=[
            Comparison.judged(
                "direct alignment transfers accurately",
                "Figures 4a-b: transferred points on the target's (no number given)",
                f"{m['direct_mm']:.2f} mm position RMSE at J = {m['J']}",
                direct_ok,
                if_agrees="Claims (1) and (2) hold: J = 4 of 7 keeps almost all the variance "
                "and a linear latent map suffices.",
                if_differs="The direct alignment leaves errors above a centimetre.",
            ),
            Comparison.judged(
                "rough alignment: inaccurate, but the right mean and variance",
                "Figure 4c (no number given)",
                f"{m['rough_mm']:.0f} mm RMSE; mean gap {m['rough_mean_gap_mm']:.1e} mm; std "
                "ratios " + ", ".join(f"{r:.2f}" for r in sr),
                rough_stats and rough_inaccurate,
                if_agrees="As the report says: the points land elsewhere, the distribution "
                "(mean, spread) is the target's.",
                if_differs="The rough alignment does not behave as described (see the numbers).",
            ),
        ],
    )


class _JointPlayback:
    """An inverse-kinematics stand-in that plays a joint trajectory back in time (4 joints
    at 10 Hz, linearly interpolated; the other joints stay where they are)."""

    def __init__(self, Q: np.ndarray, rate: float, interval: float):
        self.Q, self.rate, self.interval, self.t = Q, rate, interval, 0.0

    def solve(self, x, q):
        self.t += self.interval
        s = min(self.t * self.rate, len(self.Q) - 1.0)
        i = int(s)
        w = s - i
        out = np.array(q, dtype=float)
        out[_TRANSFER_JOINTS] = (1 - w) * self.Q[i] + w * self.Q[min(i + 1, len(self.Q) - 1)]
        return out


class _FourJointForward:
    """A forward model of joints 1-4 seen as a model of all 7 (wrist columns zero)."""

    def __init__(self, model, joint_limits):
        self.model, self.joint_limits = model, joint_limits

    def position_and_jacobian(self, q):
        x, J = self.model.position_and_jacobian(np.asarray(q)[_TRANSFER_JOINTS])
        full = np.zeros((3, len(q)))
        full[:, _TRANSFER_JOINTS] = J
        return x, full


#: The on-line forward GP of the WAM's flange (joints 1-4) for Figures 5a-b.
FLANGE_GP = {"signal_var": 0.1, "length_scale": 1.0, "alpha": 1e-4, "capacity": 50, "tol": 1e-3}


@experiment(
    "robotics",
    "fig5-transfer",
    title="Using the transfer: a figure eight drawn by the source arm, and a forward model "
    "learned from 3 s of babbling plus transferred points, frozen or learning on",
    reproduces="Report §3.4, Figure 5: (c) the source arm draws a figure eight with its "
    "analytical controller, the joint trajectory is transferred through the trefoil "
    "alignment and the dynamic WAM follows it; (a) 3 s of quasi-random WAM movement plus "
    "rough-transferred trefoil points train the sparse on-line forward GP, which then "
    "tracks the figure eight frozen; (b) the same with learning continued while tracking "
    "(500 Hz loop); against the report's 20 s to 4 min of on-line learning without transfer.",
)
def figure_five(ctx: Context) -> dict:
    from scipy.spatial import procrustes
    from sklearn.gaussian_process.kernels import RBF
    from sklearn.gaussian_process.kernels import ConstantKernel as C

    from ..robotics import LinearTaskAlignment
    from ..sim import (
        DampedLeastSquaresIK,
        OnlineForwardLearner,
        TaskReference,
        joint_jerk,
        motor_babbling,
        track,
    )

    Ds, Dt, qs, qt, _ = _trefoil_data(20.0 if ctx.quick else 60.0)
    direct = LinearTaskAlignment(4).fit(Ds, Dt)
    T8 = _EIGHT["period"] * (1 if ctx.quick else _EIGHT["revolutions"])
    # 5c: the source arm draws a figure eight inside its trefoil with its analytical
    # controller; its joint trajectory goes through the alignment to the WAM, which plays it
    # back in the loop
    ref_s = TaskReference(
        "figure_eight", period=_EIGHT["period"], centre=_SOURCE_CENTRE, size=_EIGHT["size"]
    )
    D8s, _, _ = _analytic_run("source", ref_s, T8, qs[:7])
    Q8t = direct.predict(D8s)[:, :4]
    sim, kin, ctrl = _arm_parts("wam")
    q_play = qt.copy()
    q_play[_TRANSFER_JOINTS] = Q8t[0]
    sim.reset(q_play)
    log = track(sim, _JointPlayback(Q8t, 10.0, 0.002), ctrl, lambda t: np.zeros(3), T8)
    drawn = log.ee[::50][: len(D8s)]
    # the desired eight: what the WAM's analytical controller tracks, started from the same
    # posture as its trefoil
    ref_t = TaskReference(
        "figure_eight", period=_EIGHT["period"], centre=_TARGET_CENTRE, size=_EIGHT["size"]
    )
    D8t, _, _ = _analytic_run("wam", ref_t, T8, qt)
    desired = D8t[:, 4:][: len(drawn)]
    _, _, disparity = procrustes(desired, drawn)
    rmse_8 = _rmse_mm(drawn, desired)

    # 5a/5b: 3 s of quasi-random movement of the WAM, rough alignment of the source's trefoil
    # data onto it, a forward GP trained on both; then the figure eight, learning stopped
    # (5a) or continued while tracking (5b); without transfer as the baseline
    q_start = _reach(kin, ref_t.position(0.0), qt)
    sim.reset(q_start)
    spread = np.zeros(7)
    spread[_TRANSFER_JOINTS] = 0.3
    Xb, Qb = motor_babbling(
        sim, ctrl, 3.0, rng=ctx.rng("burn-in"), spread=spread, mode="walk", walk_step=0.01
    )
    Db = np.hstack([Qb[:, _TRANSFER_JOINTS], Xb])
    Dx = LinearTaskAlignment(4, method="rough").fit(Ds, Db).predict(Ds)
    consistency_mm = float(
        np.median(
            1000
            * np.linalg.norm(
                kin.forward_kinematics(np.hstack([Dx[:, :4], np.tile(qt[4:], (len(Dx), 1))]))
                - Dx[:, 4:],
                axis=1,
            )
        )
    )
    g = FLANGE_GP
    long_s = 24.0 if ctx.quick else 120.0
    T_ab = _EIGHT["period"] * _EIGHT["revolutions"]
    runs = {}
    plan = [
        ("babbling only, frozen", Db, False, T_ab),
        ("babbling + transfer, frozen (5a)", np.vstack([Db, Dx]), False, T_ab),
        ("babbling + transfer, learning on (5b)", np.vstack([Db, Dx]), True, T_ab),
        ("babbling only, learning on", Db, True, long_s),
    ]
    order = ctx.rng("order")
    for name, D, online, duration in ctx.progress(plan, "forward GP with transfer"):
        gp = SparseOnlineGPRegressor(
            C(g["signal_var"], "fixed") * RBF(g["length_scale"], "fixed"),
            alpha=g["alpha"],
            capacity=g["capacity"],
            tol=g["tol"],
        )
        fm = ForwardModelIK(gp).partial_fit(
            *(lambda P: (P[:, 4:], P[:, :4]))(D[order.permutation(len(D))])
        )
        model = _FourJointForward(fm, kin.joint_limits)
        ik = DampedLeastSquaresIK(
            model,
            damping=1e-2,
            n_iter=1,
            active_joints=_TRANSFER_JOINTS,
            joint_limits=kin.joint_limits,
            home=q_start,
        )
        learner = None
        if online:

            class _Four:
                def partial_fit(self, X, Q, _fm=fm):
                    _fm.partial_fit(X, Q[:, _TRANSFER_JOINTS])

                @property
                def forward_model_(self, _fm=fm):
                    return _fm.forward_model_

            learner = OnlineForwardLearner(_Four(), point="ee", fit_every=5, batch=10)
        ref = TaskReference(
            "figure_eight", period=_EIGHT["period"], centre=_TARGET_CENTRE, size=_EIGHT["size"]
        )
        sim.reset(q_start)
        diverged = None
        try:
            lg = track(
                sim, ik, ctrl, ref.position, duration, ik_every=5, record_every=5, on_tick=learner
            )
        except (FloatingPointError, ValueError) as exc:
            diverged = f"{type(exc).__name__}: {exc}"
            runs[name] = {"diverged": diverged, "points": len(D), "online": online}
            continue
        err = lg.errors_mm("ee")
        per_rev = [
            float(
                np.sqrt(
                    np.mean(
                        err[(lg.t >= k * _EIGHT["period"]) & (lg.t < (k + 1) * _EIGHT["period"])]
                        ** 2
                    )
                )
            )
            for k in range(int(duration // _EIGHT["period"]))
        ]
        per_s = np.sqrt(np.mean(err[: len(err) // 100 * 100].reshape(-1, 100) ** 2, axis=1))
        _, settle = _settling(per_s, _EIGHT["period"])
        runs[name] = {
            "points": len(D),
            "online": online,
            "duration": duration,
            "per_revolution_mm": per_rev,
            "per_second_mm": per_s,
            "final_mm": per_rev[-1],
            "first_mm": per_rev[0],
            "settle_s": 3.0 + settle,
            "settled": bool(settle <= duration - _EIGHT["period"]),
            "jerk_rms": joint_jerk(lg.q, float(lg.t[1] - lg.t[0])),
            "ik_ms_median": float(1000 * np.median(lg.ik_time)),
            "partial_fit_ms": float(1000 * np.median(learner.fit_times_)) if learner else None,
            "n_basis": int(fm.forward_model_.n_basis_),
            "path": lg.ee[lg.t >= duration - _EIGHT["period"]][::10],
            "diverged": None,
        }
    return {
        "figure_eight_rmse_mm": rmse_8,
        "procrustes_disparity": float(disparity),
        "drawn": drawn,
        "desired": desired,
        "eight_reference": ref_t.position(np.linspace(0, _EIGHT["period"], 200)),
        "rough_consistency_mm": consistency_mm,
        "n_burn_in": len(Db),
        "n_transferred": len(Dx),
        "runs": runs,
        "gp": FLANGE_GP,
        "eight": _EIGHT,
    }


@figure_five.render
def _(m: dict, ctx: Context) -> Result:
    import matplotlib.pyplot as plt

    runs = m["runs"]
    fig, axes = plt.subplots(1, 3, figsize=(16, 4.2), layout="constrained")
    desired, drawn = np.asarray(m["desired"]), np.asarray(m["drawn"])
    axes[0].plot(
        desired[:, 1] * 100,
        desired[:, 2] * 100,
        "k--",
        lw=1,
        label="desired (WAM's analytical controller)",
    )
    axes[0].plot(
        drawn[:, 1] * 100,
        drawn[:, 2] * 100,
        color="tab:blue",
        label="WAM playing the transferred trajectory",
    )
    axes[0].set_aspect("equal", adjustable="datalim")
    axes[0].set_xlabel("y (cm)")
    axes[0].set_ylabel("z (cm)")
    axes[0].set_title(
        f"Figure 5c: RMSE {m['figure_eight_rmse_mm']:.1f} mm, Procrustes "
        f"disparity {m['procrustes_disparity']:.3f}",
        fontsize=9,
    )
    axes[0].legend(fontsize=7, loc="upper left", bbox_to_anchor=(0, -0.15))
    E = np.asarray(m["eight_reference"])
    axes[1].plot(E[:, 1] * 100, E[:, 2] * 100, "k--", lw=1, label="desired")
    colours = ["0.6", "tab:orange", "tab:green", "tab:purple"]
    for (name, run), col in zip(runs.items(), colours, strict=True):
        if run.get("diverged"):
            continue
        P = np.asarray(run["path"])
        axes[1].plot(P[:, 1] * 100, P[:, 2] * 100, color=col, lw=1, label=name)
        e = np.asarray(run["per_second_mm"])
        axes[2].semilogy(
            3.0 + np.arange(len(e)) + 0.5, np.maximum(e, 0.05), color=col, lw=1, label=name
        )
    axes[1].set_aspect("equal", adjustable="datalim")
    axes[1].set_xlabel("y (cm)")
    axes[1].set_ylabel("z (cm)")
    axes[1].set_title("Figures 5a-b: the WAM with the forward GP, last revolution", fontsize=9)
    axes[1].legend(fontsize=6, loc="upper left", bbox_to_anchor=(0, -0.15))
    axes[2].set_xlabel("interaction time (s, including the 3 s burn-in)")
    axes[2].set_ylabel("flange error, RMS per second (mm)")
    axes[2].legend(fontsize=6, loc="upper right")
    rows = []
    for name, run in runs.items():
        if run.get("diverged"):
            rows.append([name, run["points"], "diverged"] + ["-"] * 7)
            continue
        rows.append(
            [
                name,
                run["points"],
                run["first_mm"],
                run["final_mm"],
                f"{run['settle_s']:.0f}" if run["settled"] else "no",
                run["duration"],
                run["n_basis"],
                run["jerk_rms"],
                run["ik_ms_median"],
                "-" if run["partial_fit_ms"] is None else run["partial_fit_ms"],
            ]
        )
    fa = runs["babbling + transfer, frozen (5a)"]
    fb = runs["babbling + transfer, learning on (5b)"]
    f0 = runs["babbling only, frozen"]
    fl = runs["babbling only, learning on"]

    def final(run):
        return np.inf if run.get("diverged") else run["final_mm"]

    transfer_helps = final(fa) < final(f0)
    b_accurate = final(fb) < 5.0
    b_better = final(fb) < final(fa)
    learn_time = fl.get("settle_s") if fl.get("settled") else None
    in_report_range = learn_time is not None and 20.0 <= learn_time <= 240.0
    return Result(
        summary=(
            f"Figure 5c: the WAM playing the source arm's transferred figure eight draws it "
            f"{m['figure_eight_rmse_mm']:.1f} mm (RMS) from the desired one, shape disparity "
            f"{m['procrustes_disparity']:.3f} after translation, rotation and scaling. "
            f"Figures 5a-b: after {m['n_burn_in'] / 100:.0f} s of quasi-random movement "
            f"({m['n_burn_in']} samples) and {m['n_transferred']} rough-transferred trefoil "
            f"points, the frozen forward GP tracks the figure eight with "
            f"{final(fa):.1f} mm RMS in its last revolution ({final(f0):.1f} mm without the "
            f"transferred points); learning on while tracking, {final(fb):.1f} mm. Without "
            "transfer, on-line learning "
            + (
                f"settles after {learn_time:.0f} s."
                if learn_time is not None
                else f"has not settled after {fl.get('duration', 0) + 3:.0f} s."
            )
        ),
        figures={"transfer": fig},
        tables=[
            Table(
                "The WAM tracking the figure eight (10 cm, 8 s per revolution) with a sparse "
                "on-line forward GP of its flange (joints 1-4), in the 500 Hz loop",
                [
                    "training",
                    "points before tracking",
                    "first revolution RMS (mm)",
                    "last revolution RMS (mm)",
                    "settled after (s)",
                    "tracked (s)",
                    "basis vectors",
                    "joint jerk RMS (rad/s³)",
                    "inversion median (ms)",
                    "partial_fit (ms)",
                ],
                rows,
                note="GP: "
                + ", ".join(f"{k} {v}" for k, v in m["gp"].items())
                + "; burn-in: a random walk of joints 1-4 for 3 s; the rough-transferred "
                f"points lie {m['rough_consistency_mm']:.0f} mm (median) from where the WAM's "
                "kinematics put their joint angles (the rough alignment matches only means "
                "and covariances). Learning on: a raw sample every 10 ms, ten per update.",
            )
        ],
        comparisons=[
            Comparison.judged(
                "figure eight through the transferred trajectory",
                "Figure 5c: a recognisable figure eight (no number given)",
                f"RMSE {m['figure_eight_rmse_mm']:.1f} mm, disparity "
                f"{m['procrustes_disparity']:.3f}",
                m["procrustes_disparity"] < 0.1,
                if_agrees="The transferred joint trajectory draws a figure eight of the right "
                "shape; its size and place differ from the desired one by the RMSE shown.",
                if_differs="The transferred trajectory does not draw a recognisable figure eight.",
            ),
            Comparison.judged(
                "3 s of babbling plus transferred points (learning stopped)",
                "Figure 5a: an imperfect but usable figure eight",
                f"{final(fa):.1f} mm with the transferred points, {final(f0):.1f} mm without",
                transfer_helps,
                if_agrees="The transferred points improve the 3 s model.",
                if_differs="The rough-transferred points do not improve on the 3 s babbling "
                "model here: they match the target's distribution but not its kinematics "
                f"({m['rough_consistency_mm']:.0f} mm off), and the frozen model's error is "
                "dominated by them.",
            ),
            Comparison.judged(
                "learning continued after the transfer",
                "Figure 5b: an accurate figure eight after 3 s of learning and the transfer",
                f"{final(fb):.1f} mm in the last revolution",
                b_accurate and b_better,
                if_agrees="Learning on while tracking turns the transferred start into "
                "accurate tracking.",
                if_differs="Learning on does not make the tracking accurate within the run.",
            ),
            Comparison.judged(
                "on-line learning without transfer",
                "20 s to 4 minutes",
                (f"settled after {learn_time:.0f} s" if learn_time is not None else "not settled")
                + f"; first revolution {fl.get('first_mm', float('nan')):.1f} mm, last "
                f"{fl.get('final_mm', float('nan')):.1f} mm",
                in_report_range,
                if_agrees="Within the report's range.",
                if_differs=(
                    "Faster than the report's: 3 s of random-walk babbling of joints 1-4 "
                    "already give a forward model that tracks this figure eight within a few "
                    "millimetres from the first revolution, and learning on refines it."
                    if learn_time is not None and learn_time < 20.0
                    else "Slower than the report's: the error is still falling at the end "
                    "of the run."
                ),
            ),
        ],
    )
