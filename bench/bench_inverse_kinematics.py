"""Benchmark: inverse kinematics of the 7-DoF Barrett WAM, learned models against peers.

Targets: 100 points of the 15 cm figure eight, each solved from the hand-picked home
posture (not chained), position only.  Solvers: roboticstoolbox-python's ``ikine_LM`` on a
``DHRobot`` built from Barrett's DH table (the model-based peer; optional, extra ``peers``),
npml's damped least squares with the exact model (``analytic_ik``), and the learned models
of ``npml.robotics`` (JKSE, structured-output GP, FWGP) trained on kinematic babbling
(uniform postures in a ±0.3 rad box around home; 2000 / 200 / 31 points), each searched
by L-BFGS-B on its energy; FWGP also by ``npml.sim.DampedLeastSquaresIK`` (50
Levenberg-Marquardt steps on eq. 15 with the GP's exact Jacobian).  Success: the
exact kinematics of the answer within 1 mm of the target.  Medians of ``--repeats`` runs of
the whole target set, solvers interleaved in one process.

Run:  python bench/bench_inverse_kinematics.py [--repeats 5]
Writes bench/results/inverse_kinematics.json.
"""

from __future__ import annotations

import argparse
import json
import time
import warnings
from pathlib import Path

import numpy as np
from threadpoolctl import threadpool_limits

from npml.robotics import (
    BarrettWAM,
    ForwardModelIK,
    JointKernelSupportIK,
    StructuredOutputGPIK,
    analytic_ik,
    figure_eight,
)
from npml.sim import DampedLeastSquaresIK

OUT = Path(__file__).parent / "results"
HOME = np.array([0.0, 0.25, 0.0, 2.25, 0.0, -0.8, 0.0])


def rtb_solver(wam):
    try:
        import roboticstoolbox as rtb
        from spatialmath import SE3
    except ImportError:
        return None
    links = [
        rtb.RevoluteDH(alpha=al, a=a, d=d, qlim=lim)
        for (al, a, d), lim in zip(wam.DH, wam.JOINT_LIMITS, strict=True)
    ]
    robot = rtb.DHRobot(links, name="WAM")
    mask = np.array([1, 1, 1, 0, 0, 0], dtype=float)  # position only

    def solve(x):
        sol = robot.ikine_LM(SE3(*x), q0=HOME, mask=mask, joint_limits=True)
        return np.asarray(sol.q, dtype=float)

    return solve


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--targets", type=int, default=100)
    args = parser.parse_args()
    warnings.simplefilter("ignore")
    wam = BarrettWAM()
    X = figure_eight(args.targets)
    rng = np.random.default_rng(0)
    Qd = HOME + rng.uniform(-0.3, 0.3, size=(3000, 7))
    Xd = wam.forward_kinematics(Qd)
    lim = wam.joint_limits
    solvers = {
        "npml damped least squares (exact model)": lambda x: analytic_ik(
            wam, x[None], HOME, n_steps=200
        )[0]
    }
    peer = rtb_solver(wam)
    if peer is not None:
        solvers["roboticstoolbox ikine_LM (exact model)"] = peer
    for name, model, n in [
        ("JKSE", JointKernelSupportIK(0.5, 0.5, joint_bounds=lim), 2000),
        ("structured-output GP", StructuredOutputGPIK(joint_bounds=lim), 200),
        ("FWGP", ForwardModelIK(joint_bounds=lim), 31),
    ]:
        model.fit(Xd[:n], Qd[:n])
        solvers[f"{name} ({n} babbling points)"] = lambda x, m=model: m.solve(x, HOME)
        if name == "FWGP":
            # the same forward GP inverted by damped least squares (Levenberg-Marquardt
            # steps on eq. 15), the local inversion of the simulated loop
            lm = DampedLeastSquaresIK(model, damping=1e-2, n_iter=50, joint_limits=lim)
            solvers[f"FWGP, damped least squares ({n} babbling points)"] = lambda x, s=lm: s.solve(
                x, HOME
            )
    times = {k: [] for k in solvers}
    answers = {}
    with threadpool_limits(limits=1):
        for _ in range(args.repeats):
            for name, solve in solvers.items():  # interleaved
                t0 = time.perf_counter()
                answers[name] = np.array([solve(x) for x in X])
                times[name].append(time.perf_counter() - t0)
    rows = []
    for name in solvers:
        err = 1000 * np.linalg.norm(wam.forward_kinematics(answers[name]) - X, axis=1)
        rows.append(
            {
                "solver": name,
                "ms_per_solve": 1000 * float(np.median(times[name])) / len(X),
                "success_rate": float(np.mean(err < 1.0)),
                "median_error_mm": float(np.median(err)),
                "max_error_mm": float(err.max()),
            }
        )
    for r in rows:
        print(
            f"{r['solver']:42s} {r['ms_per_solve']:8.3f} ms/solve  success {r['success_rate']:.2f}"
            f"  median error {r['median_error_mm']:.3g} mm  max {r['max_error_mm']:.3g} mm"
        )
    OUT.mkdir(exist_ok=True)
    (OUT / "inverse_kinematics.json").write_text(
        json.dumps(
            {"benchmark": "inverse_kinematics", "repeats": args.repeats, "rows": rows}, indent=1
        )
    )


if __name__ == "__main__":
    main()
