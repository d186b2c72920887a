"""Benchmark: learning curves of npml's GP-based policy gradients on gymnasium tasks (§2.2).

Monte-Carlo policy gradients (eq. 3, mean baseline), GP action values (eq. 4), the
cross-fitted GP baseline, eq. (1) GP-variance exploration against fixed exploration (same
estimator) and eq. (2) Gibbs exploration inside the loop (all-action gradient), each with
several seeds, on Pendulum swing-up, MountainCarContinuous and CartPole (Monte-Carlo and
Bayesian quadrature only: discrete actions).  The set-ups are :mod:`npml.rl.tasks`;
``mc-all-steps`` and ``gp-baseline-all-steps`` are ``mc`` and ``gp-baseline`` with every step
weighted alike instead of by ``gamma^t`` (``GPPolicyGradient(state_discount=False)``).

Run:  python bench/bench_rl.py [--seeds 5] [--tasks pendulum-swingup mountaincar cartpole]
                              [--methods mc gp gp-baseline gp-variance gibbs bq]
Writes bench/results/rl_learning.json after every run (partial results survive a stop);
``npml reproduce rl`` shows the curves with the date and command stored there.
"""

from __future__ import annotations

import argparse
import datetime
import json
import platform
import sys
import time
from pathlib import Path

import numpy as np

from npml.rl.tasks import GAUSSIAN_ONLY, TASKS, make_learner
from timing_tools import same_setting

OUT = Path(__file__).parent / "results" / "rl_learning.json"


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--tasks", nargs="+", default=["pendulum-swingup", "mountaincar", "cartpole"])
    ap.add_argument(
        "--methods", nargs="+", default=["mc", "gp", "gp-baseline", "gp-variance", "gibbs", "bq"]
    )
    ap.add_argument(
        "--steps-scale",
        type=float,
        default=1.0,
        help="multiply every task's step budget (for a quick look)",
    )
    ap.add_argument("--out", type=Path, default=OUT)
    args = ap.parse_args(argv)
    record = {
        "command": "python bench/bench_rl.py " + " ".join(argv or sys.argv[1:]),
        "date": datetime.date.today().isoformat(),
        "machine": f"{platform.machine()}, {platform.python_version()}",
        "note": "mean undiscounted return of each iteration's training episodes",
        "runs": {},
    }
    if args.out.exists():  # resume: keep finished runs of the same command
        old = json.loads(args.out.read_text())
        if same_setting(ap, str(old.get("command", "")), args):
            record["runs"] = old.get("runs", {})
            record["date"] = ", ".join(
                sorted({*str(old.get("date", "")).split(", "), record["date"]})
            )
    args.out.parent.mkdir(parents=True, exist_ok=True)
    for task in args.tasks:
        setup = TASKS[task]
        budget = int(setup.total_steps * args.steps_scale)
        for method in args.methods:
            if setup.discrete and method in GAUSSIAN_ONLY:
                continue
            for seed in range(args.seeds):
                key = f"{task}/{method}/{seed}"
                if key in record["runs"]:
                    continue
                t0 = time.perf_counter()
                learner = make_learner(task, method, seed).learn(budget)
                h = learner.history_
                record["runs"][key] = {
                    "task": task,
                    "method": method,
                    "seed": seed,
                    "budget": budget,
                    "steps": h["steps"],
                    "mean_return": h["mean_return"],
                    "seconds": time.perf_counter() - t0,
                    "solved_at": setup.solved_at,
                    # the learned parameters (a failed run's sign shows here)
                    "theta": learner.policy_.theta.tolist(),
                    "policy": repr(learner.policy_),
                }
                print(
                    f"{key}: final {np.mean(h['mean_return'][-3:]):.1f} "
                    f"in {time.perf_counter() - t0:.0f} s",
                    flush=True,
                )
                args.out.write_text(json.dumps(record, indent=1))


if __name__ == "__main__":
    main()
