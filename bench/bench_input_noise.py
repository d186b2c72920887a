"""Benchmark: what the input-noise corrections cost, as ratios to their base models.

Two workloads, one BLAS thread, every pair timed interleaved in the same process (medians
of --repeats runs, wall clock and CPU time):

1. Prediction cost of the Hessian correction on synthetic data of several kinds
   (d = 1, 4, 8 inputs; n = 1000 training points; 500 test points) for the kernels the
   trace path covers (ARD RBF, Matern 3/2 and 5/2, RationalQuadratic, a sum of two
   kernels, each times an amplitude plus white noise) and a tanh MLP: the corrected
   prediction (``HessianCorrectedRegressor.predict``, trace path) and the previous path
   (``model_hessian``: a full d x d Hessian per test point) against the base prediction.
2. The Table 1 workloads of ``npml reproduce input-noise`` (one 80/20 split per set, noisy
   training inputs, the page's models): GP hyperparameter learning by scikit-learn's
   ``GaussianProcessRegressor`` against ``npml.input_noise.fit_gp_hyperparameters`` (the
   same objective and optimiser, with a closed-form gradient), and fit / predict of GP+H,
   NN+H, SIMEX-GP and NIGP against their base models.

Run:  python bench/bench_input_noise.py [--repeats 5] [--quick]
Writes bench/results/input_noise.json.
"""

from __future__ import annotations

import argparse
import json
import time
import warnings
from pathlib import Path

import numpy as np
from sklearn.exceptions import ConvergenceWarning
from sklearn.gaussian_process import GaussianProcessRegressor
from sklearn.gaussian_process import kernels as K
from sklearn.neural_network import MLPRegressor
from sklearn.pipeline import make_pipeline
from sklearn.preprocessing import StandardScaler
from threadpoolctl import threadpool_limits

from npml.experiments.input_noise import gp_template, make_nn
from npml.experiments.input_noise_table import TABLE1_SETS, table1_split
from npml.input_noise import (
    HessianCorrectedRegressor,
    NIGPRegressor,
    SIMEXRegressor,
    fit_gp_hyperparameters,
    model_hessian,
)

OUT = Path(__file__).parent / "results"


def interleaved(fns: dict, repeats: int) -> dict:
    """Median wall and CPU seconds of each function, calls interleaved round by round."""
    wall = {k: [] for k in fns}
    cpu = {k: [] for k in fns}
    for _ in range(repeats):
        for k, fn in fns.items():
            w, c = time.perf_counter(), time.process_time()
            fn()
            wall[k].append(time.perf_counter() - w)
            cpu[k].append(time.process_time() - c)
    return {
        k: {"wall_s": float(np.median(wall[k])), "cpu_s": float(np.median(cpu[k]))} for k in fns
    }


def _full_hessian_prediction(model, X, S):
    """The previous +H path: a full Hessian per test point, then the trace."""
    H = model_hessian(model.estimator_, X)
    return model.estimator_.predict(X) - 0.5 * np.einsum("ab,nabt->n", S, H)


KERNELS = {
    "RBF (ARD)": lambda d: K.ConstantKernel(1.0) * K.RBF(np.ones(d)) + K.WhiteKernel(0.01),
    "Matern 3/2 (ARD)": lambda d: (
        K.ConstantKernel(1.0) * K.Matern(np.ones(d), nu=1.5) + K.WhiteKernel(0.01)
    ),
    "Matern 5/2 (ARD)": lambda d: (
        K.ConstantKernel(1.0) * K.Matern(np.ones(d), nu=2.5) + K.WhiteKernel(0.01)
    ),
    "RationalQuadratic": lambda d: (
        K.ConstantKernel(1.0) * K.RationalQuadratic(1.0, 1.0) + K.WhiteKernel(0.01)
    ),
    "RBF + Matern 5/2": lambda d: (
        K.ConstantKernel(1.0) * K.RBF(np.ones(d))
        + K.ConstantKernel(0.5) * K.Matern(2.0, nu=2.5)
        + K.WhiteKernel(0.01)
    ),
}


def _bench_model(name, base, X, y, Xt, repeats) -> dict:
    d = X.shape[1]
    S = np.eye(d) * 0.3**2
    model = HessianCorrectedRegressor(base, input_noise=0.3).fit(X, y)
    err = float(np.max(np.abs(model.predict(Xt) - _full_hessian_prediction(model, Xt, S))))
    t = interleaved(
        {
            "base": lambda: model.estimator_.predict(Xt),
            "trace": lambda: model.predict(Xt),
            "full": lambda: _full_hessian_prediction(model, Xt, S),
        },
        repeats,
    )
    row = {
        "workload": "prediction",
        "d": d,
        "n_train": len(X),
        "n_test": len(Xt),
        "model": name,
        "base_ms": 1e3 * t["base"]["wall_s"],
        "plus_h_ms": 1e3 * t["trace"]["wall_s"],
        "full_hessian_ms": 1e3 * t["full"]["wall_s"],
        "plus_h_ratio": t["trace"]["wall_s"] / t["base"]["wall_s"],
        "full_hessian_ratio": t["full"]["wall_s"] / t["base"]["wall_s"],
        "plus_h_ratio_cpu": t["trace"]["cpu_s"] / t["base"]["cpu_s"],
        "max_abs_difference": err,
    }
    print(
        f"d={d} {name:20s} base {row['base_ms']:7.2f} ms  +H {row['plus_h_ms']:7.2f} ms "
        f"({row['plus_h_ratio']:4.2f}x; cpu {row['plus_h_ratio_cpu']:4.2f}x)  full "
        f"Hessian {row['full_hessian_ratio']:6.1f}x  |diff| {err:.1e}",
        flush=True,
    )
    return row


def bench_prediction(repeats: int, quick: bool) -> list[dict]:
    rows = []
    n, n_test = (300, 200) if quick else (1000, 500)
    for d in (1, 4, 8):
        rng = np.random.default_rng(d)
        X = rng.uniform(-2, 2, size=(n, d))
        y = np.sin(2 * X).sum(1) / np.sqrt(d) + 0.05 * rng.standard_normal(n)
        Xt = rng.uniform(-2, 2, size=(n_test, d))
        models = {
            name: GaussianProcessRegressor(make(d), normalize_y=True, optimizer=None)
            for name, make in KERNELS.items()
        }
        models["MLP tanh (50, 50)"] = make_pipeline(
            StandardScaler(),
            MLPRegressor(
                hidden_layer_sizes=(50, 50),
                activation="tanh",
                solver="lbfgs",
                max_iter=200,
                random_state=0,
            ),
        )
        for name, base in models.items():
            rows.append(_bench_model(name, base, X, y, Xt, repeats))
    return rows


def _bench_set(key, repeats, quick) -> dict:
    Xn, ytr, Xte, yte, sigma = table1_split(key, 0, 1)
    if ytr.ndim == 2:
        ytr, yte = ytr[:, 0], yte[:, 0]  # the x coordinate: one target for every method
    d = Xn.shape[1]
    Z = StandardScaler().fit(Xn).transform(Xn)
    kernel = K.ConstantKernel(1.0) * K.RBF(np.ones(d))
    sk = GaussianProcessRegressor(
        kernel + K.WhiteKernel(0.1, noise_level_bounds=(1e-6, 10.0)), normalize_y=True
    )
    fits = interleaved(
        {
            "scikit-learn": lambda: sk.fit(Z, ytr),
            "npml": lambda: fit_gp_hyperparameters(kernel, Z, ytr),
        },
        max(1, repeats // 2) if not quick else 1,
    )
    ours = fit_gp_hyperparameters(kernel, Z, ytr)
    template = gp_template(Xn, ytr)
    gph = HessianCorrectedRegressor(template, input_noise=sigma).fit(Xn, ytr)
    nnh = HessianCorrectedRegressor(make_nn((50, 50), 1.0, 0), input_noise=sigma).fit(Xn, ytr)
    simex = SIMEXRegressor(template, input_noise=sigma, n_replicates=3, random_state=0)
    scaler, gp = gph.estimator_[0], gph.estimator_[-1]
    nigp = make_pipeline(
        scaler,
        NIGPRegressor(
            gp.kernel_.k1,
            input_noise=sigma / scaler.scale_,
            n_iter=1,
            fit_initial_gp=False,
            initial_noise=float(gp.kernel_.k2.noise_level),
            max_optimizer_iter=50,
            random_state=0,
        ),
    )
    fit_t = interleaved(
        {
            "GP": lambda: template.fit(Xn, ytr),
            "SIMEX-GP": lambda: simex.fit(Xn, ytr),
            "NIGP": lambda: nigp.fit(Xn, ytr),
        },
        1 if quick else 3,
    )
    pred_t = interleaved(
        {
            "GP": lambda: gph.estimator_.predict(Xte),
            "GP+H": lambda: gph.predict(Xte),
            "NN": lambda: nnh.estimator_.predict(Xte),
            "NN+H": lambda: nnh.predict(Xte),
            "SIMEX-GP": lambda: simex.predict(Xte),
            "NIGP": lambda: nigp.predict(Xte),
        },
        repeats,
    )
    row = {
        "workload": "table-1",
        "set": TABLE1_SETS[key].title,
        "n_train": len(Xn),
        "n_test": len(Xte),
        "d": d,
        "gp_learning_s": {k: v["wall_s"] for k, v in fits.items()},
        "gp_learning_ratio": fits["npml"]["wall_s"] / fits["scikit-learn"]["wall_s"],
        "log_marginal_likelihood": {
            "scikit-learn": float(sk.log_marginal_likelihood_value_),
            "npml": ours.log_marginal_likelihood,
        },
        "fit_s": {k: v["wall_s"] for k, v in fit_t.items()},
        "fit_ratio_to_gp": {k: v["wall_s"] / fit_t["GP"]["wall_s"] for k, v in fit_t.items()},
        "predict_ms": {k: 1e3 * v["wall_s"] for k, v in pred_t.items()},
        "predict_ratio": {
            "GP+H / GP": pred_t["GP+H"]["wall_s"] / pred_t["GP"]["wall_s"],
            "NN+H / NN": pred_t["NN+H"]["wall_s"] / pred_t["NN"]["wall_s"],
            "SIMEX-GP / GP": pred_t["SIMEX-GP"]["wall_s"] / pred_t["GP"]["wall_s"],
            "NIGP / GP": pred_t["NIGP"]["wall_s"] / pred_t["GP"]["wall_s"],
        },
        "predict_ratio_cpu": {
            "GP+H / GP": pred_t["GP+H"]["cpu_s"] / pred_t["GP"]["cpu_s"],
            "NN+H / NN": pred_t["NN+H"]["cpu_s"] / pred_t["NN"]["cpu_s"],
        },
        "gp_learning_cpu_s": {k: v["cpu_s"] for k, v in fits.items()},
        "rmse": {
            "GP": float(np.sqrt(np.mean((gph.estimator_.predict(Xte) - yte) ** 2))),
            "GP+H": float(np.sqrt(np.mean((gph.predict(Xte) - yte) ** 2))),
            "SIMEX-GP": float(np.sqrt(np.mean((simex.predict(Xte) - yte) ** 2))),
            "NIGP": float(np.sqrt(np.mean((nigp.predict(Xte) - yte) ** 2))),
        },
    }
    print(
        f"{row['set']:42s} GP learning: scikit-learn {fits['scikit-learn']['wall_s']:.2f} s, "
        f"npml {fits['npml']['wall_s']:.2f} s ({row['gp_learning_ratio']:.2f}x; LML "
        f"{row['log_marginal_likelihood']['scikit-learn']:.4f} vs "
        f"{row['log_marginal_likelihood']['npml']:.4f}) | predict GP+H/GP "
        f"{row['predict_ratio']['GP+H / GP']:.2f}x NN+H/NN "
        f"{row['predict_ratio']['NN+H / NN']:.2f}x | fit SIMEX/GP "
        f"{row['fit_ratio_to_gp']['SIMEX-GP']:.1f}x NIGP/GP "
        f"{row['fit_ratio_to_gp']['NIGP']:.1f}x",
        flush=True,
    )
    return row


def bench_table1(repeats: int, quick: bool) -> list[dict]:
    rows = []
    keys = ["concrete", "wam1"] if quick else list(TABLE1_SETS)
    for key in keys:
        rows.append(_bench_set(key, repeats, quick))
    return rows


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--quick", action="store_true", help="small sizes (a smoke test)")
    args = parser.parse_args()
    warnings.simplefilter("ignore", ConvergenceWarning)
    with threadpool_limits(1):
        prediction = bench_prediction(args.repeats, args.quick)
        table = bench_table1(args.repeats, args.quick)
    OUT.mkdir(exist_ok=True)
    (OUT / "input_noise.json").write_text(
        json.dumps(
            {
                "benchmark": "input_noise",
                "repeats": args.repeats,
                "quick": args.quick,
                "threads": 1,
                "prediction": prediction,
                "table1": table,
            },
            indent=1,
        )
    )


if __name__ == "__main__":
    main()
