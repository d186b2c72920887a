"""Benchmark: kernel LSTD updates per second against re-solving, by dictionary size (§2.5.2).

Both one-pass learners are timed: ``KernelLSTD`` (eqs. 10-11) and ``KernelRLSTD`` (the
ALD-coordinate recursion, two extra O(m^2) products per transition).

npml's recursive update (Sherman-Morrison on C = A^{-1}, O(m^2)) against the direct
alternative that updates A and b and solves ``A w = b`` with LAPACK after every transition
(O(m^3)); the report's claim is the reduction from cubic to quadratic cost per step.  No
maintained Python library implements kernel LSTD, so the direct solve is the peer.  Fixed
dictionaries of m random states of the linear-quadratic task, RBF kernel, medians of
``--repeats`` runs, one process.

Run:  python bench/bench_klstd.py [--repeats 5] [--transitions 2000]
Writes bench/results/klstd.json.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
from sklearn.gaussian_process.kernels import RBF

from npml.rl import KernelLSTD, KernelRLSTD, LinearQuadraticTask
from timing_tools import median_time

OUT = Path(__file__).parent / "results"
#: Transitions timed for the (slow) update-and-solve peer.
N_DIRECT = 300


def _resolve_each_step(kernel, basis, S, R, S_next, discount):
    A = 1e-6 * np.eye(len(basis))
    b = np.zeros(len(basis))
    w = b
    for s, r, s2 in zip(S, R, S_next, strict=True):
        u = kernel(s[None], basis)[0]
        A += np.outer(u, u - discount * kernel(s2[None], basis)[0])
        b += u * r
        w = np.linalg.solve(A, b)
    return w


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--transitions", type=int, default=2000)
    args = parser.parse_args()
    task = LinearQuadraticTask()
    K = np.array([[-1.0, -1.5]])
    S, _, R, S_next = task.rollouts(
        K, n_episodes=args.transitions // 50, horizon=50, action_std=0.1, random_state=0
    )
    rng = np.random.default_rng(1)
    kernel = RBF(1.0)
    rows = []
    for m in (25, 50, 100, 200, 400):
        basis = rng.normal(scale=0.7, size=(m, 2))
        _, t_npml = median_time(
            lambda basis=basis: KernelLSTD(kernel, discount=task.discount, basis=basis).fit(
                S, R, S_next
            ),
            args.repeats,
        )
        _, t_rls = median_time(
            lambda basis=basis: KernelRLSTD(kernel, discount=task.discount, basis=basis).fit(
                S, R, S_next
            ),
            args.repeats,
        )
        _, t_direct = median_time(
            lambda basis=basis: _resolve_each_step(
                kernel, basis, S[:N_DIRECT], R[:N_DIRECT], S_next[:N_DIRECT], task.discount
            ),
            max(1, args.repeats // 2),
        )
        per_npml, per_direct = t_npml / len(S), t_direct / N_DIRECT
        rows.append(
            {
                "m": m,
                "npml_updates_per_s": 1 / per_npml,
                "npml_rlstd_updates_per_s": len(S) / t_rls,
                "direct_updates_per_s": 1 / per_direct,
                "speed_up": per_direct / per_npml,
            }
        )
        print(
            f"m = {m:4d}: npml {1 / per_npml:9.0f} updates/s (ALD coordinates "
            f"{len(S) / t_rls:9.0f}), update + solve "
            f"{1 / per_direct:8.0f} updates/s, speed-up {per_direct / per_npml:6.1f}x",
            flush=True,
        )
    mm = np.array([r["m"] for r in rows], float)
    tt = 1 / np.array([r["npml_updates_per_s"] for r in rows])
    slope = float(np.polyfit(np.log(mm[mm >= 100]), np.log(tt[mm >= 100]), 1)[0])
    print(f"log-log slope of npml's time per update for m >= 100: {slope:.2f}")
    OUT.mkdir(exist_ok=True)
    (OUT / "klstd.json").write_text(
        json.dumps(
            {"benchmark": "klstd", "repeats": args.repeats, "rows": rows, "slope": slope}, indent=1
        )
    )


if __name__ == "__main__":
    main()
