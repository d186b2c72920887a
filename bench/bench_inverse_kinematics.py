"""Benchmark: learned inverse kinematics on the simulated Barrett WAM (report §3.2-3.3).

Times the fit and the per-target search of JKSE, the structured-output GP and the forward
GP at the report's data sizes (8456 / 200 / 31 points) against the analytical controller
(resolved rate with the exact Jacobian) on the same figure eight, and the tracking error of
each (exact kinematics of the answers).  Medians of ``--repeats`` runs; one process, one
machine.

Run:  python bench/bench_inverse_kinematics.py [--repeats 5] [--targets 200]
Writes bench/results/inverse_kinematics.json.
"""

from __future__ import annotations

import argparse
import json
import warnings
from pathlib import Path

import numpy as np

from _timing import median_time
from npml.robotics import (
    BarrettWAM,
    ForwardModelIK,
    JointKernelSupportIK,
    StructuredOutputGPIK,
    analytic_ik,
    figure_eight,
)

OUT = Path(__file__).parent / "results"


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--targets", type=int, default=200)
    args = parser.parse_args()
    warnings.simplefilter("ignore")  # GP optimiser convergence notes on noise-free data
    wam = BarrettWAM(active_joints=4)
    X = figure_eight(args.targets)
    start = analytic_ik(wam, X[:1], np.array([0.0, 0.8, 0.0, 1.6]), n_steps=300)[0]
    Q_ref, t_ref = median_time(lambda: analytic_ik(wam, X, start), args.repeats)
    rng = np.random.default_rng(0)
    rows = [
        {
            "model": "analytical controller",
            "points": 0,
            "fit_s": 0.0,
            "ms_per_target": 1000 * t_ref / len(X),
            "rmse_mm": float(
                1000 * np.sqrt(np.mean(np.sum((wam.forward_kinematics(Q_ref) - X) ** 2, 1)))
            ),
        }
    ]
    setups = [
        ("JKSE", JointKernelSupportIK, 8456, 0.05),
        ("structured-output GP", StructuredOutputGPIK, 200, 0.05),
        ("forward GP", ForwardModelIK, 31, 0.10),
    ]
    for name, cls, n, spread in setups:
        Qd = Q_ref[rng.integers(0, len(Q_ref), n)] + rng.normal(scale=spread, size=(n, 4))
        Xd = wam.forward_kinematics(Qd)
        model, t_fit = median_time(
            lambda cls=cls, Xd=Xd, Qd=Qd: cls(joint_bounds=wam.joint_limits).fit(Xd, Qd),
            args.repeats,
        )
        P, t_track = median_time(
            lambda m=model: m.predict_trajectory(X, q_start=start), args.repeats
        )
        err = 1000 * np.linalg.norm(wam.forward_kinematics(P) - X, axis=1)
        rows.append(
            {
                "model": name,
                "points": n,
                "fit_s": t_fit,
                "ms_per_target": 1000 * t_track / len(X),
                "rmse_mm": float(np.sqrt(np.mean(err**2))),
            }
        )
    for r in rows:
        print(
            f"{r['model']:24s} {r['points']:5d} points  fit {r['fit_s']:7.3f} s  "
            f"{r['ms_per_target']:7.3f} ms/target  RMSE {r['rmse_mm']:.3g} mm "
            f"({r['ms_per_target'] / rows[0]['ms_per_target']:.1f}x the analytical cost)"
        )
    OUT.mkdir(exist_ok=True)
    (OUT / "inverse_kinematics.json").write_text(
        json.dumps(
            {"benchmark": "inverse_kinematics", "repeats": args.repeats, "rows": rows}, indent=1
        )
    )


if __name__ == "__main__":
    main()
