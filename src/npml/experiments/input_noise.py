"""Report reproduction, section ``input-noise``: Figure 6 (1-D and 1–8 dimensions) and
Figures 7–8 (report §4, eq. 19–21).  Table 1 is in :mod:`npml.experiments.input_noise_table`.

Protocol shared by every experiment: input noise is added to the *training* inputs only;
models are scored at clean test inputs against the noise-free target (artificial data and
the simulated WAM) or the recorded target (real data).  The noise level is the standard
deviation in the raw units of the features, as in Table 1's "Noise (σ)" column.  The models
are those of :mod:`npml.experiments._common_input_noise` (re-exported here, public, so that
``bench/bench_input_noise.py`` times exactly the workloads of the page).
"""

from __future__ import annotations

import numpy as np

from ..input_noise import (
    HessianCorrectedRegressor,
    NIGPRegressor,
    SIMEXRegressor,
    extrapolate,
)
from ._common_input_noise import (
    METHODS,
    NN_GRID,
    NN_MAX_ITER,
    NN_VALIDATION,
    blas_threads,
    fit_methods,
    fmt_pct,
    gp_template,
    make_nn,
    relative_gain,
    rmse,
    run_cells,
    select_nn,
)
from ._registry import Comparison, Context, Result, Table, experiment

__all__ = [
    "FUNCTIONS_1D",
    "METHODS",
    "NN_GRID",
    "NN_MAX_ITER",
    "NN_VALIDATION",
    "additive_sines",
    "fit_methods",
    "gp_template",
    "make_nn",
    "select_nn",
]


# ----------------------------------------------------------------------------- Figure 6
def _sinc(x):
    return np.sinc(x / np.pi)


def _wave(x):
    return np.sin(2 * x) * np.exp(-(x**2) / 8)


#: Figure 6's 1-D functions: name -> (f, domain).
FUNCTIONS_1D = {
    "sinc(x/π)": (_sinc, (-5.0, 5.0)),
    "sin(2x)·exp(−x²/8)": (_wave, (-4.0, 4.0)),
}
_GH_Z, _GH_W = np.polynomial.hermite_e.hermegauss(60)
_GH_W = _GH_W / _GH_W.sum()


def _smoothed(f, x: np.ndarray, sigma: float) -> tuple[np.ndarray, np.ndarray]:
    """The oracle: ``g*(x) = E f(x + sigma Z)`` and its exact second-order correction
    ``g* - sigma^2/2 g*''`` (Gauss–Hermite quadrature; ``f''`` by central differences)."""
    pts = x[:, None] + sigma * _GH_Z[None, :]
    g = (f(pts) * _GH_W).sum(1)
    h = 1e-3
    d2 = ((f(pts + h) - 2 * f(pts) + f(pts - h)) / h**2 * _GH_W).sum(1)
    return g, g - 0.5 * sigma**2 * d2


def _figure6_job(fname: str, sigma: float, seed: int, n: int):
    f, (lo, hi) = FUNCTIONS_1D[fname]
    rng = np.random.default_rng(seed)
    x = rng.uniform(lo, hi, n)
    X = (x + sigma * rng.standard_normal(n))[:, None]
    y = f(x) + 0.05 * rng.standard_normal(n)
    grid = np.linspace(lo + 0.5, hi - 0.5, 300)[:, None]
    preds, info = fit_methods(X, y, sigma, seed, nigp_iter=60)
    truth = f(grid[:, 0])
    scores = {m: rmse(p(grid), truth) for m, p in preds.items()}
    # How far each model's correction term is from the exact one of the noise average.
    smoothed, ideal = _smoothed(f, grid[:, 0], sigma)
    exact = smoothed - ideal
    scale = float(np.sqrt(np.mean(exact**2)))
    for b in ("GP", "NN"):
        err = rmse(info[f"{b.lower()}_correction"](grid), exact)
        scores[f"{b} correction error"] = err / scale if scale > 0 else 0.0
    return fname, sigma, scores, info["nn"]


@experiment(
    "input-noise",
    "figure-6",
    title="Test error against input-noise level on 1-D functions",
    reproduces="Report §4.1 Figure 6 (and §4.2): RMSE against the input-noise standard "
    "deviation for GP, GP+H, NN, NN+H, SIMEX-GP and NIGP (median and quartiles over seeds), "
    "with the exact noise-averaged function as the oracle of what eq. (19) can recover.",
)
def figure_6(ctx: Context) -> dict:
    levels = [0.2, 0.5, 0.8] if ctx.quick else [0.0, 0.2, 0.4, 0.6, 0.8, 1.0]
    n_seeds = 2 if ctx.quick else 6
    funcs = list(FUNCTIONS_1D)[:1] if ctx.quick else list(FUNCTIONS_1D)
    n = 120 if ctx.quick else 250
    jobs = [
        (f, s, ctx.seed_for(f"{f}/{s}/{k}"), n)
        for f in funcs
        for s in levels
        for k in range(n_seeds)
    ]
    cells = run_cells(ctx, _figure6_job, jobs, "Figure 6")
    keys = (*METHODS, "GP correction error", "NN correction error")
    table = {f: {m: np.zeros((len(levels), n_seeds)) for m in keys} for f in funcs}
    filled = {(f, s): 0 for f in funcs for s in levels}
    choices: dict[str, int] = {}
    for fname, sigma, scores, nn in cells:
        i = levels.index(sigma)
        k = filled[(fname, sigma)]
        filled[(fname, sigma)] += 1
        for m, v in scores.items():
            table[fname][m][i, k] = v
        key = f"{tuple(nn['hidden_layer_sizes'])}, α={nn['alpha']:g}"
        choices[key] = choices.get(key, 0) + 1
    oracle = {}
    for fname in funcs:
        f, (lo, hi) = FUNCTIONS_1D[fname]
        grid = np.linspace(lo + 0.5, hi - 0.5, 300)
        truth = f(grid)
        sm, ideal = zip(*(_smoothed(f, grid, s) for s in levels), strict=True)
        oracle[fname] = {
            "smoothed": np.array([rmse(g, truth) for g in sm]),
            "ideal": np.array([rmse(g, truth) for g in ideal]),
        }
    return {
        "levels": levels,
        "n_train": n,
        "n_seeds": n_seeds,
        "functions": funcs,
        "rmse": table,
        "oracle": oracle,
        "nn_choices": choices,
    }


@figure_6.render
def _(m: dict, ctx: Context) -> Result:
    import matplotlib.pyplot as plt

    levels, funcs = np.asarray(m["levels"]), m["functions"]
    fig, axes = plt.subplots(1, len(funcs), figsize=(6.2 * len(funcs), 4.4), squeeze=False)
    rows = []
    for ax, fname in zip(axes[0], funcs, strict=True):
        R = m["rmse"][fname]
        for meth in METHODS:
            med = np.median(R[meth], axis=1)
            ax.plot(levels, med, "o-", ms=3, label=meth)
            ax.fill_between(
                levels, np.quantile(R[meth], 0.25, 1), np.quantile(R[meth], 0.75, 1), alpha=0.12
            )
            rows.append([fname, meth, *[f"{v:.4f}" for v in med]])
        o = m["oracle"][fname]
        pos = levels > 0  # the oracles are exact (zero) without noise: off a log axis
        ax.plot(
            levels[pos], o["smoothed"][pos], "k:", lw=1.2, label="oracle: E f(x+ε) (no correction)"
        )
        ax.plot(
            levels[pos], o["ideal"][pos], "k--", lw=1.2, label="oracle: exact eq. (19) on E f(x+ε)"
        )
        rows.append([fname, "oracle E f(x+ε)", *[f"{v:.4f}" for v in o["smoothed"]]])
        rows.append([fname, "oracle eq. (19)", *[f"{v:.4f}" for v in o["ideal"]]])
        ax.set_xlabel("input-noise standard deviation σ")
        ax.set_ylabel("test RMSE at clean inputs (median, quartiles)")
        ax.set_title(fname)
        ax.set_yscale("log")
        # Breakdowns of single runs would stretch the axis by decades: cut the bands.
        top = max(float(np.median(R[meth], 1).max()) for meth in METHODS)
        ax.set_ylim(top=5 * top)
    handles, labels = axes[0, 0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=4, fontsize=8, frameon=False)
    fig.tight_layout(rect=(0, 0.12, 1, 1))

    noisy = levels > 0
    cells = {"GP": 0, "NN": 0}
    wins = {"GP": 0, "NN": 0}
    for fname in funcs:
        R = m["rmse"][fname]
        for base in ("GP", "NN"):
            gp_m = np.median(R[base], 1)[noisy]
            h_m = np.median(R[f"{base}+H"], 1)[noisy]
            wins[base] += int(np.sum(h_m <= gp_m))
            cells[base] += int(noisy.sum())
    cerr = {
        b: float(
            np.median(
                np.concatenate([m["rmse"][fn][f"{b} correction error"][noisy] for fn in funcs])
            )
        )
        for b in ("GP", "NN")
    }
    f0 = funcs[0]
    gain = np.median(m["rmse"][f0]["GP"], 1) - np.median(m["rmse"][f0]["GP+H"], 1)
    gain_n = gain[noisy]
    grows = (
        bool(np.corrcoef(levels[noisy], gain_n)[0, 1] > 0.5)
        if noisy.sum() > 2
        else bool(gain_n[-1] > gain_n[0])
    )
    ideal_gain = m["oracle"][f0]["smoothed"] - m["oracle"][f0]["ideal"]
    blowups = {
        b: sum(int(np.sum(m["rmse"][fn][f"{b}+H"] > 3 * m["rmse"][fn][b])) for fn in funcs)
        for b in ("GP", "NN")
    }
    n_runs = len(funcs) * len(levels) * m["n_seeds"]
    choice_text = ", ".join(f"{k}: {v}" for k, v in sorted(m["nn_choices"].items()))
    comparisons = [
        Comparison.judged(
            "Hessian-corrected GP better than the standard GP",
            "“almost always better” (Figure 6, §4.1)",
            f"GP+H ≤ GP in {wins['GP']}/{cells['GP']} noisy (function, σ) cells (medians)",
            wins["GP"] >= 0.75 * cells["GP"],
            if_agrees="As in the report, the correction helps the GP at almost every noise level.",
            if_differs="Unlike the report, the correction does not help the GP at most noise "
            "levels here; the oracle curves show how much a perfect second-order correction "
            "could gain on these functions.",
        ),
        Comparison.judged(
            "Hessian-corrected NN better than the standard NN",
            "“almost always better” (Figure 6, §4.1)",
            f"NN+H ≤ NN in {wins['NN']}/{cells['NN']} noisy cells (medians)",
            wins["NN"] >= 0.75 * cells["NN"],
            if_agrees="The correction also helps the cross-validated network.",
            if_differs="For the cross-validated network the correction helps in fewer than "
            "three quarters of the cells.",
            note=f"Median error of the correction term against the exact one (relative RMSE, "
            f"noisy cells): GP {100 * cerr['GP']:.0f}%, NN {100 * cerr['NN']:.0f}%.",
        ),
        Comparison.judged(
            "improvement larger for larger input-noise variance",
            "claimed (§4.1)",
            f"GP − GP+H on {f0}: {gain_n[0]:.4f} at σ={levels[noisy][0]:g} → "
            f"{gain_n[-1]:.4f} at σ={levels[-1]:g}; exact correction: "
            f"{ideal_gain[noisy][0]:.4f} → {ideal_gain[-1]:.4f}",
            grows,
            if_agrees="The gain of the correction grows with the noise level, as claimed.",
            if_differs="The gain does not grow steadily with the noise level: at large σ "
            "the fitted GP is too smooth (or too rough) for a second-order correction.",
        ),
    ]
    return Result(
        summary=(
            f"{len(funcs)} function(s), {len(levels)} noise levels, {m['n_seeds']} seeds, "
            f"{m['n_train']} training points with noisy inputs. GP+H ≤ GP in {wins['GP']} of "
            f"{cells['GP']} noisy cells and NN+H ≤ NN in {wins['NN']} of {cells['NN']} (by the "
            f"median over seeds). The dashed oracle is the exact noise-averaged function "
            f"E f(x+ε) corrected by eq. (19): the most a perfect learner plus the correction "
            f"could reach. The correction broke down (RMSE > 3× the base model's) in "
            f"{blowups['GP']} of {n_runs} GP runs and {blowups['NN']} of {n_runs} NN runs: "
            "where the fitted model curves on a scale below the noise level the second-order "
            "expansion of eq. (19) does not hold, so medians and quartiles are shown. "
            f"Networks chosen by validation: {choice_text}."
        ),
        figures={"figure6": fig},
        tables=[
            Table(
                "Median test RMSE per noise level σ",
                ["function", "method", *[f"σ={s:g}" for s in levels]],
                rows,
            )
        ],
        comparisons=comparisons,
    )


# --------------------------------------------------------------- Figure 6, several dims
#: The multi-dimensional function: f(x) = sqrt(2/d) sum_k sin(omega x_k + phi_k) on
#: [-pi, pi]^d (unit variance in every dimension).  With noise N(0, sigma^2 I) its
#: noise average is exactly exp(-sigma^2 omega^2 / 2) f, and eq. (19) applied to that
#: average gives exp(-s)(1 + s) f with s = sigma^2 omega^2 / 2: the oracle.
OMEGA = 1.5


def additive_sines(X: np.ndarray) -> np.ndarray:
    """``sqrt(2/d) sum_k sin(1.5 x_k + 0.7 k)``, shape (n,)."""
    d = X.shape[1]
    return np.sqrt(2.0 / d) * np.sin(OMEGA * X + 0.7 * np.arange(d)).sum(1)


def _multid_job(d: int, sigma: float, seed: int, n: int, n_test: int, margin: float):
    rng = np.random.default_rng(seed)
    x = rng.uniform(-np.pi, np.pi, size=(n, d))
    X = x + sigma * rng.standard_normal((n, d))
    y = additive_sines(x) + 0.05 * rng.standard_normal(n)
    Xt = rng.uniform(-np.pi + margin, np.pi - margin, size=(n_test, d))
    truth = additive_sines(Xt)
    preds, info = fit_methods(X, y, sigma, seed, methods=("GP", "GP+H", "NN", "NN+H"))
    s = 0.5 * sigma**2 * OMEGA**2
    exact_correction = -s * np.exp(-s) * truth  # 1/2 tr(Sigma H) of the noise average
    out = {m: rmse(p(Xt), truth) for m, p in preds.items()}
    out["smoothed"] = rmse(np.exp(-s) * truth, truth)
    out["ideal"] = rmse(np.exp(-s) * (1 + s) * truth, truth)
    scale = float(np.sqrt(np.mean(exact_correction**2)))
    out["GP correction error"] = rmse(info["gp_correction"](Xt), exact_correction) / scale
    out["NN correction error"] = rmse(info["nn_correction"](Xt), exact_correction) / scale
    return d, sigma, out


@experiment(
    "input-noise",
    "figure-6-dims",
    title="The Hessian correction in 1 to 8 dimensions",
    reproduces="Report §4.1 (Figure 6 'one and multi-dimensional functions'; the "
    "explanation of Table 1): GP, GP+H, NN and NN+H on a smooth function in d = 1–8 "
    "dimensions at three noise levels, with the exact noise average as the oracle.",
)
def figure_6_dims(ctx: Context) -> dict:
    dims = [1, 4] if ctx.quick else [1, 2, 4, 8]
    levels = [0.4] if ctx.quick else [0.2, 0.4, 0.6]
    n_seeds = 1 if ctx.quick else 3
    n = 150 if ctx.quick else 400
    n_test, margin = 400, 2 * max(levels)
    jobs = [
        (d, s, ctx.seed_for(f"{d}/{s}/{k}"), n, n_test, margin)
        for d in dims
        for s in levels
        for k in range(n_seeds)
    ]
    cells = run_cells(ctx, _multid_job, jobs, "Figure 6, d dims")
    keys = [
        "GP",
        "GP+H",
        "NN",
        "NN+H",
        "smoothed",
        "ideal",
        "GP correction error",
        "NN correction error",
    ]
    out = {k: np.zeros((len(dims), len(levels), n_seeds)) for k in keys}
    filled: dict[tuple, int] = {}
    for d, sigma, scores in cells:
        i, j = dims.index(d), levels.index(sigma)
        k = filled.get((i, j), 0)
        filled[(i, j)] = k + 1
        for key in keys:
            out[key][i, j, k] = scores[key]
    return {"dims": dims, "levels": levels, "n_train": n, "n_seeds": n_seeds, "scores": out}


@figure_6_dims.render
def _(m: dict, ctx: Context) -> Result:
    import matplotlib.pyplot as plt

    dims, levels, S = np.asarray(m["dims"]), m["levels"], m["scores"]
    gain = {b: relative_gain(S[b], S[f"{b}+H"]) for b in ("GP", "NN")}
    ideal_gain = relative_gain(S["smoothed"], S["ideal"])
    fig, axes = plt.subplots(2, len(levels), figsize=(4.6 * len(levels), 7.2), squeeze=False)
    rows = []
    for j, sigma in enumerate(levels):
        ax = axes[0, j]
        for b, color in (("GP", "tab:blue"), ("NN", "tab:orange")):
            g = gain[b][:, j]
            ax.plot(dims, 100 * np.median(g, 1), "o-", color=color, label=f"{b}+H vs {b}")
            ax.fill_between(
                dims,
                100 * np.quantile(g, 0.25, 1),
                100 * np.quantile(g, 0.75, 1),
                color=color,
                alpha=0.15,
            )
        ax.plot(dims, 100 * np.median(ideal_gain[:, j], 1), "k--", label="oracle (exact eq. 19)")
        ax.axhline(0, color="0.6", lw=0.8)
        ax.set_xscale("log", base=2)
        ax.set_xticks(dims, [str(d) for d in dims])
        ax.set_title(f"σ = {sigma:g}")
        ax.set_xlabel("input dimension d")
        ax.set_ylabel("error removed by +H (% of base RMSE)")
        ax = axes[1, j]
        for meth, style, color in (
            ("GP", "o-", "tab:blue"),
            ("GP+H", "s--", "tab:blue"),
            ("NN", "o-", "tab:orange"),
            ("NN+H", "s--", "tab:orange"),
        ):
            ax.plot(dims, np.median(S[meth][:, j], 1), style, color=color, ms=4, label=meth)
        ax.plot(dims, np.median(S["smoothed"][:, j], 1), "k:", label="oracle E f(x+ε)")
        ax.plot(dims, np.median(S["ideal"][:, j], 1), "k--", label="oracle eq. (19)")
        ax.set_xscale("log", base=2)
        ax.set_xticks(dims, [str(d) for d in dims])
        ax.set_yscale("log")
        ax.set_xlabel("input dimension d")
        ax.set_ylabel("test RMSE (f has unit variance)")
        for i, d in enumerate(dims):
            rows.append(
                [
                    int(d),
                    sigma,
                    *[f"{np.median(S[k][i, j]):.4f}" for k in ("GP", "GP+H", "NN", "NN+H")],
                    f"{np.median(S['smoothed'][i, j]):.4f}",
                    f"{np.median(S['ideal'][i, j]):.4f}",
                    f"{np.median(S['GP correction error'][i, j]):.2f}",
                    f"{np.median(S['NN correction error'][i, j]):.2f}",
                ]
            )
    axes[0, 0].legend(fontsize=8, loc="best")
    axes[1, 0].legend(fontsize=7, ncol=2, loc="best")
    fig.tight_layout()

    def trend(b):
        g = np.median(gain[b], axis=2)  # (dims, levels)
        return g[0], g[-1]

    first, last = trend("GP")
    shrinks = int(np.sum(last < first))
    nn_first, nn_last = trend("NN")
    nn_shrinks = int(np.sum(nn_last < nn_first))
    oi = np.median(ideal_gain, axis=2)
    cerr = np.median(S["GP correction error"], axis=2)
    L = len(levels)
    comparisons = [
        Comparison.judged(
            "the gain of +H shrinks with the input dimension (GP)",
            "argued (§4.1): in high dimensions the fitted models are closer to linear, so "
            "the correction does less (Table 1)",
            f"GP+H removes {fmt_pct(first.mean())[1:]} of the GP's error at d={dims[0]} and "
            f"{fmt_pct(last.mean())[1:]} at d={dims[-1]} (mean over σ); smaller at "
            f"d={dims[-1]} for {shrinks}/{L} noise levels",
            shrinks > L / 2,
            if_agrees="As the report argues, the gain shrinks with the dimension at a fixed "
            "number of training points.",
            if_differs="The gain does not shrink with the dimension here.",
            note=(
                f"The oracle (exact correction of the exact noise average) removes "
                f"{100 * oi[0].mean():.0f}% at d={dims[0]} and {100 * oi[-1].mean():.0f}% at "
                f"d={dims[-1]}: the task offers the same gain in every dimension, so any "
                f"change comes from the fitted model. The GP's correction term is off by "
                f"{100 * cerr[0].mean():.0f}% of the exact one at d={dims[0]} and "
                f"{100 * cerr[-1].mean():.0f}% at d={dims[-1]} (relative RMSE)."
            ),
        ),
        Comparison.judged(
            "the gain of +H shrinks with the input dimension (NN)",
            "argued (§4.1)",
            f"NN+H removes {fmt_pct(nn_first.mean())[1:]} at d={dims[0]} and "
            f"{fmt_pct(nn_last.mean())[1:]} at d={dims[-1]}; smaller for {nn_shrinks}/{L} "
            "levels",
            nn_shrinks > L / 2,
            if_agrees="The network shows the same trend.",
            if_differs="The network does not show the trend.",
        ),
    ]
    return Result(
        summary=(
            f"f(x) = √(2/d) Σ_k sin(1.5 x_k + 0.7k) on [−π, π]^d, {m['n_train']} training "
            f"points with noisy inputs (σ per coordinate), {m['n_seeds']} seeds, test points "
            "in the interior. The top row shows the fraction of the base model's error that "
            "the correction removes, with the oracle: eq. (19) applied exactly to the exact "
            "noise average exp(−σ²ω²/2) f, which does not depend on d."
        ),
        figures={"figure6_dims": fig},
        tables=[
            Table(
                "Median test RMSE (and the correction term's error relative to the exact one)",
                [
                    "d",
                    "σ",
                    "GP",
                    "GP+H",
                    "NN",
                    "NN+H",
                    "oracle E f(x+ε)",
                    "oracle eq. (19)",
                    "GP corr. err.",
                    "NN corr. err.",
                ],
                rows,
            )
        ],
        comparisons=comparisons,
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
def figures_7_8(ctx: Context) -> dict:
    with blas_threads(ctx.n_jobs):
        return _figures_7_8(ctx)


def _figures_7_8(ctx: Context) -> dict:
    rng = ctx.rng("data")
    n = 200 if ctx.quick else 400
    var = 0.8
    x = rng.uniform(-6, 6, n)
    X = (x + np.sqrt(var) * rng.standard_normal(n))[:, None]
    y = _sinc(x) + 0.05 * rng.standard_normal(n)
    grid = np.linspace(-5.5, 5.5, 300)[:, None]
    truth = _sinc(grid[:, 0])
    b = 3 if ctx.quick else 8
    template = gp_template(X, y)
    simex = SIMEXRegressor(
        template,
        input_noise=np.sqrt(var),
        lambdas=[0.5, 1.0, 1.5, 2.0, 2.5],
        n_replicates=b,
        random_state=ctx.seed_for("simex"),
    ).fit(X, y)
    curves, stds = simex.predict_curves(grid, return_std=True)
    mean, std = simex.predict(grid, return_std=True)
    rows = [["GP (φ₀)", rmse(curves[0], truth)]]
    # The same simulated fits extrapolated three ways (eq. 21 leaves the extrapolant open).
    for kind in ("quadratic", "linear", "rational"):
        rows.append([f"SIMEX-GP ({kind})", rmse(extrapolate(simex.lambdas_, curves, kind), truth)])
    gph = HessianCorrectedRegressor(template, input_noise=np.sqrt(var)).fit(X, y)
    rows.append(["GP+H", rmse(gph.predict(grid), truth)])
    nigp = NIGPRegressor(random_state=ctx.seed_for("nigp")).fit(X, y)
    rows.append(["NIGP", rmse(nigp.predict(grid), truth)])
    smoothed, oracle = _smoothed(_sinc, grid[:, 0], np.sqrt(var))
    return {
        "n": n,
        "replicates": b,
        "X": X[:, 0],
        "y": y,
        "grid": grid[:, 0],
        "truth": truth,
        "lambdas": simex.lambdas_,
        "curves": curves,
        "curve_stds": stds,
        "mean": mean,
        "std": std,
        "rows": rows,
        "oracle_eq19": rmse(oracle, truth),
        "smoothed": rmse(smoothed, truth),
    }


@figures_7_8.render
def _(m: dict, ctx: Context) -> Result:
    import matplotlib.pyplot as plt

    grid, curves, lam = m["grid"], m["curves"], m["lambdas"]
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.4), gridspec_kw={"width_ratios": [2, 1]})
    ax = axes[0]
    ax.plot(m["X"], m["y"], ".", color="0.8", ms=3, label="training data (noisy inputs)")
    for i in range(len(lam)):
        ax.plot(
            grid,
            curves[i],
            color="tab:blue",
            lw=0.8,
            alpha=0.4 + 0.1 * i,
            label="φ_λ, λ = 0 … 5/2" if i == 0 else None,
        )
    mean, std = m["mean"], m["std"]
    ax.plot(grid, mean, color="tab:red", lw=2, label="φ₋₁ (quadratic extrapolation)")
    ax.fill_between(
        grid,
        mean - 2 * std,
        mean + 2 * std,
        color="tab:red",
        alpha=0.12,
        label="± 2σ (extrapolated variance)",
    )
    ax.plot(grid, m["truth"], "k", lw=1.5, label="sinc(x/π)")
    ax.set_xlabel("x")
    ax.set_ylabel("y")
    ax.set_ylim(-0.7, 1.6)
    ax.legend(fontsize=8, ncol=3, loc="upper center")
    ax.set_title("Figure 8: SIMEX-GP, input-noise variance Σ = 0.8")
    w = int(np.argmin(np.abs(grid)))  # the test point w* = 0 (the peak)
    axes[1].errorbar(
        lam,
        curves[:, w],
        yerr=2 * m["curve_stds"][:, w],
        fmt="o",
        color="tab:blue",
        label="φ_λ(w*) ± 2σ",
    )
    ll = np.linspace(-1, lam[-1], 100)
    coef = np.polyfit(lam, curves[:, w], 2)
    axes[1].plot(ll, np.polyval(coef, ll), "--", color="tab:red", label="quadratic fit")
    axes[1].plot([-1], [mean[w]], "s", color="tab:red", ms=8, label="φ₋₁(w*)")
    axes[1].axhline(m["truth"][w], color="k", lw=1, label="true value")
    axes[1].set_xlabel("λ (extra noise, in units of Σ)")
    axes[1].set_ylabel("prediction at w* = 0")
    axes[1].set_title("Figure 7 (right): extrapolation at w* = 0")
    axes[1].legend(fontsize=8, loc="lower left")
    fig.tight_layout()
    rows = m["rows"]
    r = {row[0]: row[1] for row in rows}
    phi0, quad = r["GP (φ₀)"], r["SIMEX-GP (quadratic)"]
    peak = curves[:, w]
    flattens = bool(np.all(np.diff(peak) < 0))
    table_rows = [[name, f"{v:.4f}"] for name, v in rows] + [
        ["oracle: E f(x+ε) (a perfect fit to the noisy inputs)", f"{m['smoothed']:.4f}"],
        ["oracle: exact eq. (19) on E f(x+ε)", f"{m['oracle_eq19']:.4f}"],
    ]
    return Result(
        summary=(
            f"With input-noise variance 0.8 ({m['n']} points, {m['replicates']} replicates per "
            f"λ), the GP fitted to the noisy inputs (φ₀) has RMSE {phi0:.4f} to the true sinc; "
            f"quadratic SIMEX extrapolation to λ = −1 gives {quad:.4f}, GP+H "
            f"{r['GP+H']:.4f} and NIGP {r['NIGP']:.4f}. The peak value φ_λ(0) "
            f"{'falls' if flattens else 'does not fall steadily'} as λ grows."
        ),
        figures={"figures7-8": fig},
        tables=[Table("RMSE to sinc(x/π) on [−5.5, 5.5]", ["model", "RMSE"], table_rows)],
        comparisons=[
            Comparison.judged(
                "SIMEX extrapolation improves on the GP fitted to noisy inputs",
                "shown qualitatively (Figure 8)",
                f"{phi0:.4f} → {quad:.4f}",
                quad < phi0,
                if_agrees="As in Figure 8, the extrapolated curve is closer to the truth.",
                if_differs="Unlike Figure 8, the extrapolation does not improve on φ₀ here.",
            ),
            Comparison.judged(
                "the curves φ_λ flatten as λ grows",
                "shown (Figures 7–8)",
                "φ_λ(0): " + ", ".join(f"{v:.3f}" for v in peak),
                flattens,
                if_agrees="More simulated noise flattens the peak, which the extrapolation "
                "inverts.",
                if_differs="The peak does not fall steadily with λ: the replicates are too "
                "few to average out the simulated noise.",
            ),
        ],
    )
