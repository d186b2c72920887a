"""Shared helpers of the ``rl`` section's reproductions (report §2).

:func:`experiment` (registration with one BLAS thread), and the policy-gradient estimators'
rows, REINFORCE on path returns and the accuracy statistics of ``pg-variance``
(:mod:`npml.experiments.rl`) and ``pg-variance-gym`` (:mod:`npml.experiments.rl_gradient`).

This module's name starts with ``_common`` so that the result cache fingerprints it with
every experiment that uses it.
"""

from __future__ import annotations

import functools

import numpy as np

from ..rl import Transitions
from ._registry import Context
from ._registry import experiment as _register


def experiment(section: str, key: str, *, title: str, reproduces: str):
    """:func:`~npml.experiments._registry.experiment`, computing with one BLAS thread.

    Every matrix here is small (dictionaries of a few hundred, GPs on a few thousand
    points): extra BLAS threads only spin, and on a loaded machine they made the section
    many times slower (measured: ``--jobs 1`` at a load of 6, 148 s wall against 20 s).
    """
    register = _register(section, key, title=title, reproduces=reproduces)

    def wrap(compute):
        @functools.wraps(compute)
        def single_threaded(ctx: Context):
            from threadpoolctl import threadpool_limits

            with threadpool_limits(1):
                return compute(ctx)

        return register(single_threaded)

    return wrap


_PG_ROWS = {
    "mc": "Monte-Carlo returns (eq. 3)",
    "mc-mean": "Monte-Carlo, mean-return baseline",
    "reinforce": "REINFORCE, path returns (BQ's like-for-like)",
    "oracle": "exact Q at the sampled actions (eq. 4, ideal)",
    "gp": "GP action values (eq. 4)",
    "gp-cf": "GP action values, cross-fitted GP baseline",
    "mc-cf": "Monte-Carlo, cross-fitted GP baseline",
    "all-action": "all-action gradient, GP (npml's extension)",
    "bq": "Bayesian quadrature, Model 1 (G&E 2007; extension)",
    "bq2": "Bayesian quadrature, Model 2 (= REINFORCE × M/(M+σ²) here)",
}


def _reinforce(policy, data: Transitions, discount: float) -> np.ndarray:
    score = policy.log_prob_gradient(data.states, data.actions)
    U = np.zeros((data.n_episodes, score.shape[1]))
    np.add.at(U, data.episode_index(), score)
    return (data.episode_returns(discount)[:, None] * U).mean(0)


def _pg_stats(G: np.ndarray, exact: np.ndarray, mc: np.ndarray) -> dict:
    n2 = float(exact @ exact)
    err = G - exact
    cos = G @ exact / np.maximum(np.linalg.norm(G, axis=1), 1e-300) / np.sqrt(n2)
    d = G - mc  # paired with the Monte-Carlo estimate of the same roll-outs
    bias = G.mean(0) - exact
    se = G.std(0, ddof=1) / np.sqrt(len(G)) if len(G) > 1 else np.full_like(exact, np.inf)
    return {
        "mse": float(np.mean((err**2).sum(1)) / n2),
        "var": float(G.var(0).sum() / n2),
        "bias": float(np.linalg.norm(bias) / np.sqrt(n2)),
        "bias_z": float(np.max(np.abs(bias) / np.maximum(se, 1e-300))),
        "paired": float(np.linalg.norm(d.mean(0)) / np.sqrt(n2)),
        "angle": float(np.degrees(np.arccos(np.clip(cos, -1, 1))).mean()),
    }
