"""Benchmark: simulation speed of the WAM (and the ball on a string) in the control loop.

Steps the dynamic 7-DoF WAM of ``npml.sim`` at a 2 ms step on one core and reports steps
per second and the real-time factor (simulated seconds per second; the issue's target with
the controller: >= 20x), by wall clock and by process CPU time (``time.process_time``, which
sees through the load of a shared machine).  Rows:

* the physics step alone (constant torques), WAM / WAM + tendon string / WAM + capsule chain;
* the Python computed-torque controller holding a posture (one ``mj_inverse`` per tick);
* ``track`` with the analytical controller at 500 Hz (figure eight, no ball);
* ``track`` with the ball: the exact steady-state ball model inverted at 100 Hz (Figure 3's
  oracle), and the on-line forward GP learning while tracking (Figure 3's learner);

and a per-tick breakdown of the controlled loop (physics, controller, inverse kinematics,
the rest).  Medians of ``--repeats`` runs.

Run:  python bench/bench_sim.py [--repeats 5] [--seconds 10]
Writes bench/results/sim.json.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
from sklearn.gaussian_process.kernels import RBF
from sklearn.gaussian_process.kernels import ConstantKernel as C
from threadpoolctl import threadpool_limits

from npml.gaussian_process import SparseOnlineGPRegressor
from npml.robotics import ForwardModelIK
from npml.sim import (
    ComputedTorqueController,
    ConicalPendulumModel,
    DampedLeastSquaresIK,
    KinematicModel,
    OnlineForwardLearner,
    TaskReference,
    make_simulation,
    motor_babbling,
    track,
    wam_spec,
)

OUT = Path(__file__).parent / "results"
HOME = np.array([0.0, 0.25, 0.0, 2.25, 0.0, -0.8, 0.0])
CENTRE = (0.45, 0.0, 0.10)


def _clocks():
    return time.perf_counter(), time.process_time()


def _since(start) -> tuple[float, float]:
    w, c = start
    return time.perf_counter() - w, time.process_time() - c


def physics(ball, seconds: float, controlled: bool):
    sim = make_simulation(ball=ball)
    sim.reset(HOME)
    ctrl = ComputedTorqueController(KinematicModel(wam_spec().compile()))
    n = round(seconds / sim.dt)
    zero = np.zeros(7)
    start = _clocks()
    if controlled:
        for _ in range(n):
            sim.step(ctrl(sim.q, sim.qd, HOME, zero))
    else:  # constant holding torque (gravity at HOME): the physics step alone
        sim.step(ctrl.model.gravity(HOME), n_steps=n)
    return _since(start)


def analytic_loop(seconds: float):
    kin = KinematicModel(wam_spec().compile())
    sim = make_simulation()
    sim.reset(HOME)
    ref = TaskReference("figure_eight", period=4.0)
    start = _clocks()
    track(sim, DampedLeastSquaresIK(kin), ComputedTorqueController(kin), ref.position, seconds)
    return _since(start)


def ball_loop(seconds: float, learned: bool):
    kin = KinematicModel(wam_spec().compile())
    ctrl = ComputedTorqueController(kin)
    sim = make_simulation(ball="tendon")
    sim.reset(HOME)
    ref = TaskReference("circle", period=24.0 if learned else 0.62, centre=CENTRE, size=0.2)
    learner = None
    if learned:
        spread = np.array([0.2, 0.2, 0.2, 0.2, 0, 0, 0])
        Xb, Qb = motor_babbling(
            sim, ctrl, 5.0, rng=np.random.default_rng(0), spread=spread, hold=1.0, point="ball"
        )
        gp = SparseOnlineGPRegressor(
            C(0.1, "fixed") * RBF(1.0, "fixed"), alpha=1e-3, capacity=30, tol=1e-3
        )
        model = ForwardModelIK(gp).partial_fit(Xb, Qb)
        learner = OnlineForwardLearner(model, phase=lambda t: float(ref.phase(t)), batch=5)
        sim.reset(HOME)
    else:
        model = ConicalPendulumModel(kin, CENTRE, 2 * np.pi / 0.62)
    ik = DampedLeastSquaresIK(
        model, damping=1e-2, n_iter=1, active_joints=[0, 1, 2, 3], joint_limits=kin.joint_limits
    )
    start = _clocks()
    track(sim, ik, ctrl, ref.position, seconds, ik_every=5, record_every=5, on_tick=learner)
    return _since(start)


def breakdown(n: int = 5000) -> dict:
    """Microseconds per tick of each part of the 500 Hz analytical loop (CPU time)."""
    kin = KinematicModel(wam_spec().compile())
    ctrl = ComputedTorqueController(kin)
    ik = DampedLeastSquaresIK(kin)
    sim = make_simulation(ball="tendon")
    sim.reset(HOME)
    zero = np.zeros(7)
    x = kin.forward_kinematics(HOME)
    tau = ctrl.model.gravity(HOME)
    parts = {}
    t = time.process_time()
    for _ in range(n):
        sim.step(tau)
    parts["physics step (mj_step2 + mj_step1, with the string)"] = time.process_time() - t
    t = time.process_time()
    for _ in range(n):
        ctrl(HOME, zero, HOME, zero)
    parts["computed torque (mj_inverse + Python)"] = time.process_time() - t
    t = time.process_time()
    for _ in range(n):
        ik.solve(x, HOME)
    parts["damped least squares, 2 steps (every tick at 500 Hz)"] = time.process_time() - t
    return {k: 1e6 * v / n for k, v in parts.items()}


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--seconds", type=float, default=10.0)
    args = parser.parse_args()
    s = args.seconds
    cases = []
    for ball in (None, "tendon", "chain"):
        for controlled in (False, True):
            label = f"WAM + {ball} string" if ball else "WAM"
            ctrl = "computed torque (python)" if controlled else "none (physics only)"
            cases.append((label, ctrl, lambda b=ball, c=controlled: physics(b, s, c)))
    cases += [
        ("WAM", "track: analytical IK 500 Hz + computed torque", lambda: analytic_loop(s)),
        (
            "WAM + tendon string",
            "track: exact ball model 100 Hz + computed torque",
            lambda: ball_loop(s, False),
        ),
        (
            "WAM + tendon string",
            "track: on-line forward GP 100 Hz + learner + CT",
            lambda: ball_loop(s, True),
        ),
    ]
    rows = []
    with threadpool_limits(limits=1):
        for model, controller, fn in cases:
            times = np.array([fn() for _ in range(args.repeats)])
            wall, cpu = np.median(times[:, 0]), np.median(times[:, 1])
            rows.append(
                {
                    "model": model,
                    "controller": controller,
                    "steps_per_s_wall": s / 0.002 / wall,
                    "real_time_factor_wall": s / wall,
                    "real_time_factor_cpu": s / cpu,
                }
            )
        parts = breakdown()
    for r in rows:
        print(
            f"{r['model']:22s} {r['controller']:50s} {r['steps_per_s_wall']:8.0f} steps/s  "
            f"{r['real_time_factor_wall']:6.1f}x real time (wall)  "
            f"{r['real_time_factor_cpu']:6.1f}x (CPU)"
        )
    print("per tick (CPU, microseconds):")
    for k, v in parts.items():
        print(f"  {k:55s} {v:6.1f}")
    OUT.mkdir(exist_ok=True)
    (OUT / "sim.json").write_text(
        json.dumps(
            {
                "benchmark": "sim",
                "repeats": args.repeats,
                "seconds": s,
                "rows": rows,
                "per_tick_us_cpu": parts,
            },
            indent=1,
        )
    )


if __name__ == "__main__":
    main()
