"""Benchmark peers: stable-baselines3 PPO, SAC and DQN on the tasks of ``bench_rl.py`` (§2.2).

Same environments (``npml/PendulumSwingUp-v0``, ``MountainCarContinuous-v0``, ``CartPole-v1``,
``npml/WAMReach-v0``), the step budgets of :mod:`npml.rl.tasks` (``--steps-scale`` scales
them), CPU, one thread.  The learning curve is the return of each training episode against
the environment steps so far (the measure ``bench_rl.py`` records for npml).  Needs the
``rl-peers`` extra (stable-baselines3 and torch; install torch first from the local CPU
wheel: ``pip install torch==2.13.0`` then ``pip install '.[rl-peers]'``).

Hyperparameters (``--hyperparameters``):

* ``default`` — stable-baselines3's defaults, one environment.
* ``zoo`` — the tuned settings of rl-baselines3-zoo (DLR-RM/rl-baselines3-zoo,
  ``hyperparams/ppo.yml``, ``sac.yml`` and ``dqn.yml``, read at commit 00128b5d for PPO/SAC
  and 019107eb for DQN), the settings behind the zoo's published benchmark table
  (Pendulum-v1: SAC -157 after 20k steps, PPO -172 after 100k; MountainCarContinuous-v0:
  SAC 94.7 after 50k, PPO 88.3 after 20k; CartPole-v1: PPO 500 after 100k, DQN 500 after
  50k).  Pendulum-v1's settings are used for the swing-up task (the same dynamics started
  hanging down).  The zoo's ``n_timesteps`` is *not* used: the budget is npml's.  A task
  without zoo settings (WAMReach) falls back to the defaults, recorded as such.

Run:  python bench/bench_rl_peers.py [--seeds 3] [--algos ppo sac]
                                    [--tasks pendulum-swingup mountaincar]
                                    [--hyperparameters default|zoo]
Writes ``--out`` (default bench/results/rl_peers.json) after every run; a file written by
the same setting (all arguments but ``--seeds`` and ``--out``) is resumed.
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
from timing_tools import same_setting

OUT = Path(__file__).parent / "results" / "rl_peers.json"


def _lin(initial: float):
    """The zoo's ``lin_<x>`` schedule: ``x`` times the remaining progress (1 -> 0)."""
    return lambda progress: progress * initial


#: (algo, task) -> zoo settings: ``n_envs`` and ``normalize`` (VecNormalize of observations
#: and rewards) are the zoo's environment settings, the rest the algorithm's arguments.
ZOO: dict[tuple[str, str], dict] = {
    ("sac", "pendulum-swingup"): {"learning_rate": 1e-3},
    ("sac", "mountaincar"): {
        "learning_rate": 3e-4,
        "buffer_size": 50_000,
        "batch_size": 512,
        "ent_coef": 0.1,
        "train_freq": 32,
        "gradient_steps": 32,
        "gamma": 0.9999,
        "tau": 0.01,
        "learning_starts": 0,
        "use_sde": True,
        "policy_kwargs": {"log_std_init": -3.67, "net_arch": [64, 64]},
    },
    ("ppo", "pendulum-swingup"): {
        "n_envs": 4,
        "n_steps": 1024,
        "gae_lambda": 0.95,
        "gamma": 0.9,
        "n_epochs": 10,
        "ent_coef": 0.0,
        "learning_rate": 1e-3,
        "clip_range": 0.2,
        "use_sde": True,
        "sde_sample_freq": 4,
    },
    ("ppo", "mountaincar"): {
        "normalize": True,
        "n_envs": 1,
        "batch_size": 256,
        "n_steps": 8,
        "gamma": 0.9999,
        "learning_rate": 7.77e-5,
        "ent_coef": 0.00429,
        "clip_range": 0.1,
        "n_epochs": 10,
        "gae_lambda": 0.9,
        "max_grad_norm": 5.0,
        "vf_coef": 0.19,
        "use_sde": True,
        "policy_kwargs": {"log_std_init": -3.29, "ortho_init": False},
    },
    ("ppo", "cartpole"): {
        "n_envs": 8,
        "n_steps": 32,
        "batch_size": 256,
        "gae_lambda": 0.8,
        "gamma": 0.98,
        "n_epochs": 20,
        "ent_coef": 0.0,
        "learning_rate": "lin_0.001",
        "clip_range": "lin_0.2",
    },
    ("dqn", "cartpole"): {
        "learning_rate": 2.5e-4,
        "batch_size": 512,
        "buffer_size": 100_000,
        "learning_starts": 0,
        "gamma": 0.99,
        "target_update_interval": 5000,
        "train_freq": 16,
        "gradient_steps": 4,
        "exploration_fraction": 0.06,
        "exploration_final_eps": 0.11,
    },
}


def settings(algo: str, task: str, hyperparameters: str) -> dict:
    """The settings a run uses (JSON-able: schedules as the zoo's ``"lin_<x>"`` strings)."""
    if hyperparameters == "zoo" and (algo, task) in ZOO:
        return dict(ZOO[(algo, task)])
    return {}


def _run(algo: str, task: str, seed: int, budget: int, hp: dict) -> dict:
    import torch
    from stable_baselines3 import DQN, PPO, SAC
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import VecNormalize

    import npml.envs  # noqa: F401  (registers npml/...)

    torch.set_num_threads(1)
    kw = dict(hp)
    n_envs = int(kw.pop("n_envs", 1))
    normalize = bool(kw.pop("normalize", False))
    for k, v in list(kw.items()):
        if isinstance(v, str) and v.startswith("lin_"):
            kw[k] = _lin(float(v[4:]))
    # make_vec_env wraps each copy in a Monitor, inside VecNormalize: the recorded returns
    # are the environment's own rewards
    env = make_vec_env(lambda: TASKS[task].make_env(), n_envs=n_envs, seed=seed)
    if normalize:
        # as rl-baselines3-zoo does: the reward normaliser discounts with the algorithm's gamma
        env = VecNormalize(env, gamma=float(kw.get("gamma", 0.99)))

    steps: list[int] = []
    returns: list[float] = []

    class _Record(BaseCallback):
        def _on_step(self) -> bool:
            for info in self.locals["infos"]:
                if "episode" in info:
                    steps.append(int(self.num_timesteps))
                    returns.append(float(info["episode"]["r"]))
            return True

    cls = {"ppo": PPO, "sac": SAC, "dqn": DQN}[algo]
    model = cls("MlpPolicy", env, seed=seed, device="cpu", verbose=0, **kw)
    model.learn(total_timesteps=budget, callback=_Record())
    env.close()
    return {"steps": steps, "episode_return": returns}


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--algos", nargs="+", default=["ppo", "sac"], choices=["ppo", "sac", "dqn"])
    ap.add_argument("--tasks", nargs="+", default=["pendulum-swingup", "mountaincar"])
    ap.add_argument("--steps-scale", type=float, default=1.0)
    ap.add_argument("--hyperparameters", choices=["default", "zoo"], default="default")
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
        "hyperparameters": args.hyperparameters,
        "note": "return of each training episode; "
        + (
            "rl-baselines3-zoo tuned hyperparameters"
            if args.hyperparameters == "zoo"
            else "SB3 default hyperparameters"
        ),
        "runs": {},
    }
    if args.out.exists():
        old = json.loads(args.out.read_text())
        if same_setting(ap, str(old.get("command", "")), args):
            record["runs"] = old.get("runs", {})
    args.out.parent.mkdir(parents=True, exist_ok=True)
    for task in args.tasks:
        budget = int(TASKS[task].total_steps * args.steps_scale)
        for algo in args.algos:
            # SAC needs continuous actions, DQN discrete ones
            if TASKS[task].discrete != (algo in ("ppo", "dqn")) and algo != "ppo":
                continue
            hp = settings(algo, task, args.hyperparameters)
            for seed in range(args.seeds):
                key = f"{task}/{algo}/{seed}"
                if key in record["runs"]:
                    continue
                t0 = time.perf_counter()
                run = _run(algo, task, seed, budget, hp)
                run.update(
                    task=task,
                    method=algo,
                    seed=seed,
                    budget=budget,
                    seconds=time.perf_counter() - t0,
                    solved_at=TASKS[task].solved_at,
                    hyperparameters="zoo" if hp else "default",
                    settings=hp,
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
