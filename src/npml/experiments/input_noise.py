"""Report reproduction, section ``input-noise`` (report §4: eq. 19–21, Figures 6–8, Table 1).

Protocol shared by every experiment: input noise is added to the *training* inputs only;
models are scored at clean test inputs against the noise-free target (synthetic data) or the
recorded target (real data).  The noise level is the standard deviation in the raw units of
the features, as in Table 1's "Noise (σ)" column.
"""

from __future__ import annotations

import time
import warnings

import numpy as np
from joblib import Parallel, delayed
from sklearn.compose import TransformedTargetRegressor
from sklearn.exceptions import ConvergenceWarning
from sklearn.gaussian_process import GaussianProcessRegressor
from sklearn.gaussian_process.kernels import RBF, WhiteKernel
from sklearn.gaussian_process.kernels import ConstantKernel as C
from sklearn.model_selection import train_test_split
from sklearn.multioutput import MultiOutputRegressor
from sklearn.neural_network import MLPRegressor
from sklearn.pipeline import make_pipeline
from sklearn.preprocessing import StandardScaler
from threadpoolctl import threadpool_limits

from ..datasets import (
    load_auto_mpg,
    load_boston,
    load_concrete,
    load_cpu_performance,
    make_wam_kinematics,
)
from ..input_noise import (
    HessianCorrectedRegressor,
    NIGPRegressor,
    SIMEXRegressor,
    extrapolate,
)
from ._registry import Comparison, Context, Result, Table, experiment

METHODS = ["GP", "GP+H", "NN", "NN+H", "SIMEX-GP", "NIGP"]


def _gp(d: int, restarts: int = 0, seed: int = 0) -> GaussianProcessRegressor:
    return GaussianProcessRegressor(
        C(1.0) * RBF(np.ones(d)) + WhiteKernel(0.1, noise_level_bounds=(1e-6, 1e1)),
        normalize_y=True,
        n_restarts_optimizer=restarts,
        random_state=seed,
    )


def _scaled_gp(d: int, seed: int = 0):
    return make_pipeline(StandardScaler(), _gp(d, seed=seed))


def _nn(seed: int, hidden=(20, 20)):
    return TransformedTargetRegressor(
        make_pipeline(
            StandardScaler(),
            MLPRegressor(
                hidden_layer_sizes=hidden,
                activation="tanh",
                solver="lbfgs",
                alpha=1.0,
                max_iter=2000,
                random_state=seed,
            ),
        ),
        transformer=StandardScaler(),
    )


def _fit_all(X, y, sigma, seed, *, simex_b=3, nigp_iter=100, methods=METHODS):
    """Fit every method on (X noisy, y); return {name: predict function} and fit seconds.

    GP and GP+H share one fitted GP (GP+H only adds the correction), and so do NN and NN+H;
    NIGP starts from that GP's hyperparameters instead of refitting a GP of its own.
    """
    d = X.shape[1]
    preds, secs = {}, {}
    t0 = time.perf_counter()
    gph = HessianCorrectedRegressor(_scaled_gp(d, seed), input_noise=sigma).fit(X, y)
    secs["GP"] = secs["GP+H"] = time.perf_counter() - t0
    preds["GP"] = gph.estimator_.predict
    preds["GP+H"] = gph.predict
    t0 = time.perf_counter()
    nnh = HessianCorrectedRegressor(_nn(seed), input_noise=sigma).fit(X, y)
    secs["NN"] = secs["NN+H"] = time.perf_counter() - t0
    preds["NN"] = nnh.estimator_.predict
    preds["NN+H"] = nnh.predict
    if "SIMEX-GP" in methods:
        t0 = time.perf_counter()
        sim = SIMEXRegressor(
            _scaled_gp(d, seed), input_noise=sigma, n_replicates=simex_b, random_state=seed
        ).fit(X, y)
        secs["SIMEX-GP"] = time.perf_counter() - t0
        preds["SIMEX-GP"] = sim.predict
    if "NIGP" in methods:
        t0 = time.perf_counter()
        scaler, gp = gph.estimator_[0], gph.estimator_[-1]
        sd = np.atleast_1d(sigma) / scaler.scale_
        nigp = NIGPRegressor(
            gp.kernel_.k1,
            input_noise=sd,
            n_iter=1,
            fit_initial_gp=False,
            initial_noise=float(gp.kernel_.k2.noise_level),
            max_optimizer_iter=nigp_iter,
            random_state=seed,
        )
        model = make_pipeline(scaler, nigp if y.ndim == 1 else MultiOutputRegressor(nigp))
        model.fit(X, y)
        secs["NIGP"] = time.perf_counter() - t0 + secs["GP"]
        preds["NIGP"] = model.predict
    return preds, secs


def _rmse(a, b) -> float:
    return float(np.sqrt(np.mean((np.asarray(a) - np.asarray(b)) ** 2)))


# ----------------------------------------------------------------------------- Figure 6
FUNCTIONS = {
    "sinc(x/π)": (lambda x: np.sinc(x / np.pi), (-5.0, 5.0)),
    "sin(2x)·exp(−x²/8)": (lambda x: np.sin(2 * x) * np.exp(-(x**2) / 8), (-4.0, 4.0)),
}


def _figure6_job(fname, sigma, seed, n, seed0):
    """One (function, noise level, seed) cell of Figure 6, in a worker with one BLAS thread."""
    with threadpool_limits(1), warnings.catch_warnings():
        warnings.simplefilter("ignore", ConvergenceWarning)
        f, (lo, hi) = FUNCTIONS[fname]
        rng = np.random.default_rng([seed0, 1000 + seed])
        x = rng.uniform(lo, hi, n)
        X = (x + sigma * rng.standard_normal(n))[:, None]
        y = f(x) + 0.05 * rng.standard_normal(n)
        grid = np.linspace(lo + 0.5, hi - 0.5, 300)[:, None]
        preds, _ = _fit_all(X, y, sigma, seed, nigp_iter=60)
        return fname, sigma, {m: _rmse(p(grid), f(grid[:, 0])) for m, p in preds.items()}


@experiment(
    "input-noise",
    "figure-6",
    title="Test error against input-noise level on 1-D functions",
    reproduces="Report §4.1 Figure 6 (and §4.2): RMSE against input-noise standard "
    "deviation for GP, GP+H, NN, NN+H, SIMEX-GP and NIGP (mean and band over seeds).",
)
def figure_6(ctx: Context) -> Result:
    import matplotlib.pyplot as plt

    levels = [0.2, 0.5, 0.8] if ctx.quick else [0.0, 0.2, 0.4, 0.6, 0.8, 1.0]
    seeds = 2 if ctx.quick else 6
    funcs = dict(list(FUNCTIONS.items())[:1]) if ctx.quick else FUNCTIONS
    n = 120 if ctx.quick else 250
    results = {}
    jobs = [(f, s, k) for f in funcs for s in levels for k in range(seeds)]
    runner = Parallel(n_jobs=1 if ctx.quick else 2, return_as="generator_unordered")
    out = runner(delayed(_figure6_job)(f, s, k, n, ctx.seed) for f, s, k in jobs)
    for fname, sigma, rmses in ctx.progress(out, "Figure 6", total=len(jobs)):
        for m, r in rmses.items():
            results.setdefault((fname, m, sigma), []).append(r)
    fig, axes = plt.subplots(1, len(funcs), figsize=(6 * len(funcs), 4), squeeze=False)
    rows = []

    def stat(fname, m, q):
        return np.array([np.quantile(results[(fname, m, s)], q) for s in levels])

    for ax, fname in zip(axes[0], funcs, strict=True):
        for m in METHODS:
            med = stat(fname, m, 0.5)
            ax.plot(levels, med, "o-", label=m)
            ax.fill_between(levels, stat(fname, m, 0.25), stat(fname, m, 0.75), alpha=0.15)
            rows.append([fname, m, *[float(v) for v in med]])
        ax.set_xlabel("input-noise standard deviation σ")
        ax.set_ylabel("test RMSE (clean inputs), median and quartiles")
        ax.set_title(fname)
        ax.legend(fontsize=8)
    fig.tight_layout()

    def median_of(fname, m):
        return stat(fname, m, 0.5)

    # Runs where the second-order correction broke down (the fitted length scale fell below
    # the noise level, so the Taylor expansion of eq. 19 no longer holds).
    blowups = sum(
        int(np.sum(np.array(results[(fn, "GP+H", s)]) > 10 * np.array(results[(fn, "GP", s)])))
        for fn in funcs
        for s in levels
    )
    n_runs = len(funcs) * len(levels) * seeds
    wins_gp = sum(int(np.sum(median_of(fn, "GP+H") <= median_of(fn, "GP") + 1e-12)) for fn in funcs)
    total = len(funcs) * len(levels)
    f0 = next(iter(funcs))
    gain = median_of(f0, "GP") - median_of(f0, "GP+H")
    grows = bool(gain[-1] > gain[0])
    return Result(
        summary=(
            f"GP+H is at least as good as the GP in {wins_gp} of {total} (function, noise "
            f"level) cells, by the median over {seeds} seeds; on {f0} its advantage "
            f"{'grows' if grows else 'does not grow'} with the noise level "
            f"(from {gain[0]:.4f} to {gain[-1]:.4f} RMSE). The correction broke down "
            f"(RMSE > 10× the GP's) in {blowups} of {n_runs} runs: where the fitted length "
            "scale falls below the input-noise level the second-order expansion of eq. (19) "
            "does not hold, so medians and quartiles are shown."
        ),
        figures={"figure6": fig},
        tables=[
            Table(
                "Mean test RMSE per noise level σ",
                ["function", "method", *[f"σ={s}" for s in levels]],
                rows,
            )
        ],
        comparisons=[
            Comparison(
                "Hessian-corrected versions almost always better than the standard GP",
                "claimed (Figure 6, §4.1)",
                f"GP+H ≤ GP in {wins_gp}/{total} cells",
                bool(wins_gp >= 0.75 * total),
            ),
            Comparison(
                "improvement larger for larger input-noise variance",
                "claimed (§4.1)",
                f"gain {gain[0]:.4f} → {gain[-1]:.4f} on {f0}",
                grows,
            ),
        ],
        metrics={
            "levels": levels,
            "rmse": {f"{k[0]}|{k[1]}|{k[2]}": v for k, v in results.items()},
        },
    )


# -------------------------------------------------------------------------- Figures 7-8
@experiment(
    "input-noise",
    "figures-7-8",
    title="Probabilistic SIMEX on sinc(x/π) with input-noise variance 0.8",
    reproduces="Report §4.2, eqs. (20)–(21), Figures 7 and 8: the per-λ curves φ_λ for "
    "λ ∈ {0, ½, 1, 3⁄2, 2, 5⁄2}, the extrapolated φ₋₁ and the true function; the extrapolation "
    "of one test point as a function of λ.",
)
def figures_7_8(ctx: Context) -> Result:
    import matplotlib.pyplot as plt

    rng = ctx.rng(7)
    n = 200 if ctx.quick else 400
    var = 0.8
    x = rng.uniform(-6, 6, n)
    X = (x + np.sqrt(var) * rng.standard_normal(n))[:, None]
    y = np.sinc(x / np.pi) + 0.05 * rng.standard_normal(n)
    grid = np.linspace(-5.5, 5.5, 300)[:, None]
    truth = np.sinc(grid[:, 0] / np.pi)
    lambdas = [0.5, 1.0, 1.5, 2.0, 2.5]
    b = 3 if ctx.quick else 8
    simex = SIMEXRegressor(
        _gp(1), input_noise=np.sqrt(var), lambdas=lambdas, n_replicates=b, random_state=ctx.seed
    ).fit(X, y)
    curves, stds = simex.predict_curves(grid, return_std=True)
    mean, std = simex.predict(grid, return_std=True)
    rows = [["GP (φ₀)", _rmse(curves[0], truth)]]
    # The same simulated fits extrapolated three ways (eq. 21 leaves the extrapolant open).
    for kind in ("quadratic", "linear", "rational"):
        rows.append([f"SIMEX-GP ({kind})", _rmse(extrapolate(simex.lambdas_, curves, kind), truth)])
    gph = HessianCorrectedRegressor(_gp(1), input_noise=np.sqrt(var)).fit(X, y)
    rows.append(["GP+H", _rmse(gph.predict(grid), truth)])
    nigp = NIGPRegressor(random_state=ctx.seed).fit(X, y)
    rows.append(["NIGP", _rmse(nigp.predict(grid), truth)])

    fig, axes = plt.subplots(1, 2, figsize=(12, 4.2), gridspec_kw={"width_ratios": [2, 1]})
    ax = axes[0]
    ax.plot(X[:, 0], y, ".", color="0.8", ms=3, label="training data (noisy inputs)")
    for i, _ in enumerate(simex.lambdas_):
        ax.plot(
            grid[:, 0],
            curves[i],
            color="tab:blue",
            lw=0.8,
            alpha=0.4 + 0.1 * i,
            label="φ_λ, λ = 0 … 5/2" if i == 0 else None,
        )
    ax.plot(grid[:, 0], mean, color="tab:red", lw=2, label="φ₋₁ (quadratic extrapolation)")
    ax.fill_between(
        grid[:, 0],
        mean - 2 * std,
        mean + 2 * std,
        color="tab:red",
        alpha=0.12,
        label="± 2σ (extrapolated variance)",
    )
    ax.plot(grid[:, 0], truth, "k", lw=1.5, label="sinc(x/π)")
    ax.set_xlabel("x")
    ax.legend(fontsize=8)
    ax.set_title("Figure 8: SIMEX-GP, input-noise variance Σ = 0.8")
    w = int(np.argmin(np.abs(grid[:, 0])))  # the test point w* = 0 (the peak)
    lam = simex.lambdas_
    axes[1].errorbar(
        lam, curves[:, w], yerr=2 * stds[:, w], fmt="o", color="tab:blue", label="φ_λ(w*) ± 2σ"
    )
    ll = np.linspace(-1, lam[-1], 100)
    coef = np.polyfit(lam, curves[:, w], 2)
    axes[1].plot(ll, np.polyval(coef, ll), "--", color="tab:red", label="quadratic fit")
    axes[1].plot([-1], [mean[w]], "s", color="tab:red", ms=8, label="φ₋₁(w*)")
    axes[1].axhline(truth[w], color="k", lw=1, label="true value")
    axes[1].set_xlabel("λ")
    axes[1].set_title("Figure 7 (right): extrapolation at w* = 0")
    axes[1].legend(fontsize=8)
    fig.tight_layout()
    better = rows[1][1] < rows[0][1]
    return Result(
        summary=(
            f"With input-noise variance 0.8, the GP fitted to the noisy inputs (φ₀) has RMSE "
            f"{rows[0][1]:.4f} to the true sinc; quadratic SIMEX extrapolation to λ = −1 gives "
            f"{rows[1][1]:.4f}. The per-λ curves flatten as λ grows, and the extrapolation "
            "restores part of the peak, as in the report's Figure 8."
        ),
        figures={"figures7-8": fig},
        tables=[Table("RMSE to sinc(x/π) on [−5.5, 5.5]", ["model", "RMSE"], rows)],
        comparisons=[
            Comparison(
                "SIMEX extrapolation improves on the GP fitted to noisy inputs",
                "shown qualitatively (Figure 8)",
                f"{rows[0][1]:.4f} → {rows[1][1]:.4f}",
                better,
            )
        ],
        metrics={"rows": rows},
    )


# ------------------------------------------------------------------------------ Table 1
# name: (loader, noise sigma, report's GP, GP+H, NN, NN+H, report's set size)
TABLE1 = {
    "Boston housing ($1000s)": (load_boston, 0.1, (2.2271, 2.2271, 3.4819, 3.4819), 506),
    "Concrete (MPa)": (load_concrete, 1.0, (4.1281, 4.1280, 6.1865, 6.1864), 1030),
    "Barrett WAM 1 (mm)": ("wam", 0.01, (2.9272, 2.9242, 2.8726, 2.8488), 1000),
    "Barrett WAM 2 (mm)": ("wam", 0.1, (13.707, 13.731, 12.439, 9.3524), 1000),
    "CPU performance": (load_cpu_performance, 5.0, (17.762, 17.763, 16.846, 16.846), 209),
    "Auto MPG (mpg)": (load_auto_mpg, 3.0, (4.0301, 4.0322, 2.2990, 2.2988), 301),
}


def _table1_data(loader, seed):
    if loader == "wam":
        d = make_wam_kinematics(1000, random_state=seed)
        return d.data, d.target
    d = loader()
    return d.data, d.target


def _table1_job(name, split, seed0, cap, quick):
    """One (data set, split) cell of Table 1; runs in a worker process with one BLAS thread."""
    with threadpool_limits(1):
        loader, sigma, _, _ = TABLE1[name]
        X, y = _table1_data(loader, seed0)
        seed = seed0 + split
        Xtr, Xte, ytr, yte = train_test_split(X, y, test_size=0.2, random_state=seed)
        if cap is not None and len(Xtr) > cap:
            Xtr, ytr = Xtr[:cap], ytr[:cap]
        rng = np.random.default_rng([seed0, 5000 + split])
        Xn = Xtr + sigma * rng.standard_normal(Xtr.shape)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ConvergenceWarning)
            preds, secs = _fit_all(
                Xn, ytr, sigma, seed, simex_b=2 if quick else 3, nigp_iter=30 if quick else 50
            )
        return name, {m: _rmse(p(Xte), yte) for m, p in preds.items()}, secs


@experiment(
    "input-noise",
    "table-1",
    title="Real-world data sets with noisy training inputs",
    reproduces="Report §4.1 Table 1: test RMSE of GP, GP+H, NN and NN+H (plus SIMEX-GP and "
    "NIGP) on Boston housing, Concrete, CPU performance, Auto MPG and two simulated Barrett "
    "WAM sets.",
)
def table_1(ctx: Context) -> Result:
    n_splits = 1 if ctx.quick else 10
    cap = 200 if ctx.quick else None  # quick mode: subsample the training split
    rows, comparisons, metrics = [], [], {}
    jobs = [(name, s) for name in TABLE1 for s in range(n_splits)]
    scores, timing = {}, {}
    runner = Parallel(n_jobs=1 if ctx.quick else 2, return_as="generator_unordered")
    results = runner(
        delayed(_table1_job)(name, split, ctx.seed, cap, ctx.quick) for name, split in jobs
    )
    for name, split_scores, split_secs in ctx.progress(results, "Table 1", total=len(jobs)):
        for m in split_scores:
            scores.setdefault((name, m), []).append(split_scores[m])
            timing.setdefault((name, m), []).append(split_secs[m])
    for name, (loader, sigma, paper, _size) in TABLE1.items():
        X, _ = _table1_data(loader, ctx.seed)
        ours = {
            m: (float(np.mean(scores[(name, m)])), float(np.std(scores[(name, m)])))
            for m in METHODS
        }
        rows.append(
            [
                name,
                *[f"{ours[m][0]:.4g} ± {ours[m][1]:.2g}" for m in METHODS],
                *[f"{v:.5g}" for v in paper],
                sigma,
                X.shape[1],
                X.shape[0],
            ]
        )
        metrics[name] = {
            "ours": ours,
            "paper": dict(zip(METHODS[:4], paper, strict=True)),
            "sigma": sigma,
            "n": X.shape[0],
            "fit_seconds": {m: float(np.mean(timing[(name, m)])) for m in METHODS},
        }
        h_gp = ours["GP+H"][0] <= ours["GP"][0]
        h_nn = ours["NN+H"][0] <= ours["NN"][0]
        rel = [ours[m][0] / p - 1 for m, p in zip(METHODS[:4], paper, strict=True)]
        note = (
            f"Ours are {np.mean(rel) * 100:+.0f}% relative to the report on average. "
            + (
                "Our Auto MPG uses the 392 rows of ISLR's Auto (the report lists 301). "
                if "Auto" in name
                else ""
            )
            + (
                "The report's exact splits, noise draws and network sizes are not given, so "
                "absolute numbers differ; the comparison of +H against its base is like for "
                "like."
            )
        )
        comparisons.append(
            Comparison(
                f"{name}: does +H change the base model's error?",
                f"GP {paper[0]} → GP+H {paper[1]}; NN {paper[2]} → NN+H {paper[3]}",
                f"GP {ours['GP'][0]:.4g} → {ours['GP+H'][0]:.4g}; NN {ours['NN'][0]:.4g} → "
                f"{ours['NN+H'][0]:.4g}",
                None,
                note
                + (" +H helped the GP." if h_gp else " +H did not help the GP.")
                + (" +H helped the NN." if h_nn else " +H did not help the NN."),
            )
        )
    protocol = (
        f"{n_splits} random 80/20 split(s) per data set"
        + (f", training part capped at {cap} rows (quick mode)" if cap else "")
        + "; Gaussian noise of standard deviation σ (raw feature units; rad for the WAM) "
        "added to every training input, test inputs clean; features standardised with the "
        "noisy training statistics; GP: ARD RBF + white noise, hyperparameters by marginal "
        "likelihood; NN: 2×20 tanh MLP, L-BFGS, weight decay 1, standardised target; +H: "
        "eq. (19) with Σ = σ²I through the exact model Hessian; SIMEX-GP: λ ∈ {½, 1, 3⁄2, 2}, "
        "quadratic extrapolant, GP hyperparameters learned once at λ = 0; NIGP: ARD, input "
        "noise learned. WAM: the first four joint angles of the DH model → end-effector "
        "position in mm (joints 5–7 at 0), RMSE pooled over x, y, z."
    )
    return Result(
        summary=(
            "Test RMSE (mean ± std over splits) beside the report's Table 1. As in the report, "
            "the Hessian correction changes little on these multi-dimensional sets. "
            "Protocol: " + protocol
        ),
        tables=[
            Table(
                "Table 1: test RMSE (ours: mean ± std; report: single numbers)",
                [
                    *["data set"],
                    *[f"{m} (ours)" for m in METHODS],
                    *[f"{m} (report)" for m in METHODS[:4]],
                    "noise σ",
                    "dim",
                    "n",
                ],
                rows,
            )
        ],
        comparisons=comparisons,
        metrics=metrics,
    )
