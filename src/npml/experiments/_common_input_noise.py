"""Shared models and helpers of the input-noise reproductions (report §4).

The models (one protocol for every data set and figure):

* **GP**: ``StandardScaler`` + scikit-learn ``GaussianProcessRegressor`` with an ARD RBF
  kernel times an amplitude plus white noise, ``normalize_y=True``; hyperparameters by the
  marginal likelihood (:func:`npml.input_noise.fit_gp_hyperparameters`: scikit-learn's
  objective, start and optimiser with a fast exact gradient).
* **NN**: ``StandardScaler`` + scikit-learn ``MLPRegressor`` (tanh, L-BFGS, at most
  :data:`NN_MAX_ITER` iterations) on a standardised target; the hidden layers and the weight
  decay are chosen from :data:`NN_GRID` inside each training split, on a held-out
  :data:`NN_VALIDATION` of it, and the chosen network is refitted on the whole split.
* **+H**: eq. (19), ``g(x) - 1/2 tr(Sigma H_g(x))`` with the exact Hessian trace of the
  fitted model and ``Sigma = sigma^2 I``.
* **SIMEX-GP**: λ ∈ {½, 1, 3⁄2, 2}, 3 replicates, quadratic extrapolant, the GP's
  hyperparameters reused.  **NIGP**: from the GP's hyperparameters, input noise learned.

This module's name starts with ``_common`` so that the result cache fingerprints it with
every experiment that uses it.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable, Sequence

import numpy as np
from sklearn.compose import TransformedTargetRegressor
from sklearn.exceptions import ConvergenceWarning
from sklearn.gaussian_process import GaussianProcessRegressor
from sklearn.gaussian_process.kernels import RBF
from sklearn.gaussian_process.kernels import ConstantKernel as C
from sklearn.model_selection import train_test_split
from sklearn.multioutput import MultiOutputRegressor
from sklearn.neural_network import MLPRegressor
from sklearn.pipeline import Pipeline, make_pipeline
from sklearn.preprocessing import StandardScaler

from ..input_noise import (
    HessianCorrectedRegressor,
    NIGPRegressor,
    SIMEXRegressor,
    fit_gp_hyperparameters,
)
from ._registry import Context

__all__ = [
    "METHODS",
    "NN_GRID",
    "NN_MAX_ITER",
    "NN_VALIDATION",
    "blas_threads",
    "fit_methods",
    "fmt_pct",
    "gp_template",
    "make_nn",
    "relative_gain",
    "rmse",
    "run_cells",
    "select_nn",
]

METHODS = ("GP", "GP+H", "NN", "NN+H", "SIMEX-GP", "NIGP")

#: The neural network's candidate hidden layers and weight decays (scikit-learn ``alpha``).
NN_GRID: dict[str, tuple] = {"hidden_layer_sizes": ((20, 20), (50, 50)), "alpha": (0.01, 1.0)}
#: L-BFGS iterations of every network fit (selection and final fit alike).
NN_MAX_ITER = 500
#: Fraction of each training split held out to choose the network.
NN_VALIDATION = 0.25


# ----------------------------------------------------------------------------- models
def gp_template(X: np.ndarray, y: np.ndarray, *, noise_bounds=(1e-6, 10.0)) -> Pipeline:
    """An unfitted ``StandardScaler`` + GP whose hyperparameters were learned on (X, y).

    The kernel is ``C * RBF(ARD) + White``, learned by the marginal likelihood of the
    standardised inputs and target; the GP has ``optimizer=None``, so fitting the template
    (or a clone, as the meta-estimators do) only factorises the kernel matrix.
    """
    Z = StandardScaler().fit_transform(X)
    learned = fit_gp_hyperparameters(
        C(1.0) * RBF(np.ones(X.shape[1])), Z, y, noise_level=0.1, noise_level_bounds=noise_bounds
    )
    return make_pipeline(
        StandardScaler(),
        GaussianProcessRegressor(learned.kernel, normalize_y=True, optimizer=None),
    )


def make_nn(hidden_layer_sizes: Sequence[int], alpha: float, seed: int):
    """The NN baseline: standardised inputs and target, tanh MLP trained by L-BFGS."""
    return TransformedTargetRegressor(
        make_pipeline(
            StandardScaler(),
            MLPRegressor(
                hidden_layer_sizes=tuple(hidden_layer_sizes),
                activation="tanh",
                solver="lbfgs",
                alpha=alpha,
                max_iter=NN_MAX_ITER,
                random_state=seed,
            ),
        ),
        transformer=StandardScaler(),
    )


def select_nn(X: np.ndarray, y: np.ndarray, seed: int) -> dict:
    """Choose the network from :data:`NN_GRID` on a held-out part of (X, y).

    Returns ``{"hidden_layer_sizes", "alpha", "scores"}``: the chosen candidate and the
    validation RMSE of every candidate (in grid order, sizes outer).
    """
    Xa, Xv, ya, yv = train_test_split(X, y, test_size=NN_VALIDATION, random_state=seed)
    scores, best = [], None
    for hidden in NN_GRID["hidden_layer_sizes"]:
        for alpha in NN_GRID["alpha"]:
            pred = make_nn(hidden, alpha, seed).fit(Xa, ya).predict(Xv)
            score = rmse(pred, yv)
            scores.append(score)
            if best is None or score < best[0]:
                best = (score, hidden, alpha)
    return {"hidden_layer_sizes": list(best[1]), "alpha": best[2], "scores": scores}


def fit_methods(
    X: np.ndarray,
    y: np.ndarray,
    sigma: float,
    seed: int,
    *,
    methods: Sequence[str] = METHODS,
    simex_b: int = 3,
    nigp_iter: int = 50,
) -> tuple[dict[str, Callable], dict]:
    """Fit the methods on (X noisy, y); return ``{name: predict}`` and facts about the fits.

    GP and GP+H share one fitted GP (+H only adds the correction), and so do NN and NN+H;
    SIMEX-GP and NIGP start from that GP's hyperparameters instead of learning their own.
    """
    preds: dict[str, Callable] = {}
    info: dict = {}
    template = gp_template(X, y)
    gph = HessianCorrectedRegressor(template, input_noise=sigma).fit(X, y)
    preds["GP"], preds["GP+H"] = gph.estimator_.predict, gph.predict
    info["gp_correction"] = gph.correction
    if "NN" in methods or "NN+H" in methods:
        choice = select_nn(X, y, seed)
        nn = make_nn(choice["hidden_layer_sizes"], choice["alpha"], seed)
        nnh = HessianCorrectedRegressor(nn, input_noise=sigma).fit(X, y)
        preds["NN"], preds["NN+H"] = nnh.estimator_.predict, nnh.predict
        info["nn"] = choice
        info["nn_correction"] = nnh.correction
    if "SIMEX-GP" in methods:
        sim = SIMEXRegressor(template, input_noise=sigma, n_replicates=simex_b, random_state=seed)
        preds["SIMEX-GP"] = sim.fit(X, y).predict
    if "NIGP" in methods:
        scaler, gp = gph.estimator_[0], gph.estimator_[-1]
        nigp = NIGPRegressor(
            gp.kernel_.k1,
            input_noise=np.atleast_1d(sigma) / scaler.scale_,
            n_iter=1,
            fit_initial_gp=False,
            initial_noise=float(gp.kernel_.k2.noise_level),
            max_optimizer_iter=nigp_iter,
            random_state=seed,
        )
        model = make_pipeline(scaler, nigp if y.ndim == 1 else MultiOutputRegressor(nigp))
        preds["NIGP"] = model.fit(X, y).predict
    return preds, info


def rmse(a, b) -> float:
    return float(np.sqrt(np.mean((np.asarray(a) - np.asarray(b)) ** 2)))


def _quietly(fn, *args):
    """Run one cell with warnings of L-BFGS iteration limits silenced (worker processes
    do not inherit the runner's filters)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ConvergenceWarning)
        return fn(*args)


def _one_thread(fn, *args):
    with blas_threads(1):
        return _quietly(fn, *args)


def blas_threads(n: int):
    """Cap BLAS threads at ``n`` for every BLAS loaded by now.

    A cap set before scipy's own OpenBLAS is loaded does not reach it; on a busy machine an
    uncapped BLAS spinning on two threads made these fits ten times slower.
    """
    from threadpoolctl import threadpool_limits

    return threadpool_limits(max(1, n))


def run_cells(ctx: Context, fn, jobs: list[tuple], desc: str) -> list:
    """Run ``fn(*job)`` for every job, on ``ctx.n_jobs`` processes (one BLAS thread each)."""
    if ctx.n_jobs > 1 and len(jobs) > 1:
        from joblib import Parallel, delayed

        out = Parallel(n_jobs=ctx.n_jobs, return_as="generator_unordered")(
            delayed(_one_thread)(fn, *job) for job in jobs
        )
        return list(ctx.progress(out, desc, total=len(jobs)))
    with blas_threads(1):  # the cells are small: one thread is the fastest
        return list(ctx.progress((_quietly(fn, *job) for job in jobs), desc, total=len(jobs)))


def relative_gain(base, corrected) -> np.ndarray:
    """``1 - corrected / base``: the fraction of the base model's error that +H removes."""
    return 1.0 - np.asarray(corrected, float) / np.asarray(base, float)


def fmt_pct(x: float) -> str:
    return f"{100 * x:+.1f}%"
