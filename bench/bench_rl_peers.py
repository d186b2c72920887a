"""Benchmark peers: stable-baselines3 PPO and SAC on the tasks of ``bench_rl.py`` (§2.2).

Same environments (``npml/PendulumSwingUp-v0``, ``MountainCarContinuous-v0``), same step
budgets (:mod:`npml.rl.tasks`), SB3's default hyperparameters, CPU, one thread.  The
learning curve is the return of each training episode against the environment steps so far
(the measure ``bench_rl.py`` records for npml).  Needs the ``rl-peers`` extra
(stable-baselines3 and torch; install torch first from the local CPU wheel:
``pip install torch==2.13.0`` then ``pip install '.[rl-peers]'``).

Run:  python bench/bench_rl_peers.py [--seeds 3] [--algos ppo sac]
                                    [--tasks pendulum-swingup mountaincar]
Writes bench/results/rl_peers.json after every run.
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

from npml.rl.tasks import TASKS

OUT = Path(__file__).parent / "results" / "rl_peers.json"


def _run(algo: str, task: str, seed: int, budget: int) -> dict:
    import gymnasium as gym
    import torch
    from stable_baselines3 import PPO, SAC
    from stable_baselines3.common.monitor import Monitor

    import npml.envs  # noqa: F401  (registers npml/...)

    torch.set_num_threads(1)
    env = Monitor(gym.make(TASKS[task].env_id))
    cls = {"ppo": PPO, "sac": SAC}[algo]
    model = cls("MlpPolicy", env, seed=seed, device="cpu", verbose=0)
    model.learn(total_timesteps=budget)
    returns = env.get_episode_rewards()
    steps = np.cumsum(env.get_episode_lengths()).tolist()
    env.close()
    return {"steps": steps, "episode_return": [float(r) for r in returns]}


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--algos", nargs="+", default=["ppo", "sac"])
    ap.add_argument("--tasks", nargs="+", default=["pendulum-swingup", "mountaincar"])
    ap.add_argument("--steps-scale", type=float, default=1.0)
    ap.add_argument("--out", type=Path, default=OUT)
    args = ap.parse_args(argv)
    import stable_baselines3
    import torch

    record = {
        "command": "python bench/bench_rl_peers.py " + " ".join(argv or sys.argv[1:]),
        "date": datetime.date.today().isoformat(),
        "machine": f"{platform.machine()}, {platform.python_version()}",
        "versions": {
            "stable_baselines3": stable_baselines3.__version__,
            "torch": torch.__version__,
        },
        "note": "return of each training episode; SB3 default hyperparameters",
        "runs": {},
    }
    if args.out.exists():
        old = json.loads(args.out.read_text())
        if old.get("command") == record["command"]:
            record["runs"] = old.get("runs", {})
    args.out.parent.mkdir(parents=True, exist_ok=True)
    for task in args.tasks:
        budget = int(TASKS[task].total_steps * args.steps_scale)
        for algo in args.algos:
            for seed in range(args.seeds):
                key = f"{task}/{algo}/{seed}"
                if key in record["runs"]:
                    continue
                t0 = time.perf_counter()
                run = _run(algo, task, seed, budget)
                run.update(
                    task=task,
                    method=algo,
                    seed=seed,
                    budget=budget,
                    seconds=time.perf_counter() - t0,
                    solved_at=TASKS[task].solved_at,
                )
                record["runs"][key] = run
                tail = run["episode_return"][-5:]
                print(
                    f"{key}: last {np.mean(tail) if tail else float('nan'):.1f} in "
                    f"{run['seconds']:.0f} s",
                    flush=True,
                )
                args.out.write_text(json.dumps(record, indent=1))


if __name__ == "__main__":
    main()
