"""Benchmark: simulation speed of the WAM with the ball on a string (report §3).

Steps the dynamic 7-DoF WAM of ``npml.sim`` with the 20 cm string (tendon model, and the
capsule-chain cross-check) at a 2 ms step under a computed-torque controller holding a
posture, on one core, and reports steps per second and the real-time factor (simulated
seconds per wall second; the issue's target: >= 20x).  Also the bare physics step without a
controller.  Medians of ``--repeats`` runs.

Run:  python bench/bench_sim.py [--repeats 5] [--seconds 10]
Writes bench/results/sim.json.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
from threadpoolctl import threadpool_limits

from npml.sim import ComputedTorqueController, KinematicModel, make_simulation, wam_spec

OUT = Path(__file__).parent / "results"
HOME = np.array([0.0, 0.25, 0.0, 2.25, 0.0, -0.8, 0.0])


def run(ball, seconds: float, controlled: bool) -> float:
    sim = make_simulation(ball=ball)
    sim.reset(HOME)
    ctrl = ComputedTorqueController(KinematicModel(wam_spec().compile()))
    n = round(seconds / sim.dt)
    zero = np.zeros(7)
    t0 = time.perf_counter()
    if controlled:
        for _ in range(n):
            sim.step(ctrl(sim.q, sim.qd, HOME, zero))
    else:  # constant holding torque (gravity at HOME): the physics step alone
        sim.step(ctrl.model.gravity(HOME), n_steps=n)
    return time.perf_counter() - t0


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--seconds", type=float, default=10.0)
    args = parser.parse_args()
    rows = []
    with threadpool_limits(limits=1):
        for ball in (None, "tendon", "chain"):
            for controlled in (False, True):
                times = [run(ball, args.seconds, controlled) for _ in range(args.repeats)]
                wall = float(np.median(times))
                rows.append(
                    {
                        "model": f"WAM + {ball} string" if ball else "WAM",
                        "controller": "computed torque (python)" if controlled else "none",
                        "steps_per_s": args.seconds / 0.002 / wall,
                        "real_time_factor": args.seconds / wall,
                    }
                )
    for r in rows:
        print(
            f"{r['model']:22s} {r['controller']:26s} {r['steps_per_s']:9.0f} steps/s "
            f"{r['real_time_factor']:6.1f}x real time"
        )
    OUT.mkdir(exist_ok=True)
    (OUT / "sim.json").write_text(
        json.dumps(
            {"benchmark": "sim", "repeats": args.repeats, "seconds": args.seconds, "rows": rows},
            indent=1,
        )
    )


if __name__ == "__main__":
    main()
