"""Report reproduction, section ``input-noise``: Table 1 (report §4.1) on seven data sets.

The models and the protocol are those of :mod:`npml.experiments._common_input_noise`; the
data sets and splits are public here (:data:`TABLE1_SETS`, :func:`table1_split`) for
``bench/bench_input_noise.py``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from sklearn.linear_model import LinearRegression
from sklearn.model_selection import train_test_split

from ..datasets import (
    load_auto_mpg,
    load_boston,
    load_concrete,
    load_cpu_performance,
    make_wam_kinematics,
)
from ._common_input_noise import (
    METHODS,
    NN_GRID,
    NN_MAX_ITER,
    NN_VALIDATION,
    fit_methods,
    fmt_pct,
    rmse,
    run_cells,
)
from ._registry import Comparison, Context, Result, Table, experiment

__all__ = ["TABLE1_METHODS", "TABLE1_SETS", "Table1Set", "table1_data", "table1_split"]


# ------------------------------------------------------------------------------ Table 1
@dataclass(frozen=True)
class Table1Set:
    """One row of Table 1: our data, the noise level and the report's numbers."""

    key: str
    title: str
    sigma: float
    report: tuple[float, float, float, float]  # GP, GP+H, NN, NN+H
    report_dim: int
    report_size: int
    like_for_like: bool
    note: str


TABLE1_SETS: dict[str, Table1Set] = {
    s.key: s
    for s in (
        Table1Set(
            "boston",
            "Boston housing ($1000s)",
            0.1,
            (2.2271, 2.2271, 3.4819, 3.4819),
            13,
            506,
            True,
            "MASS Boston, 13 features, as in the report.",
        ),
        Table1Set(
            "concrete",
            "Concrete (MPa)",
            1.0,
            (4.1281, 4.1280, 6.1865, 6.1864),
            8,
            1030,
            True,
            "Yeh's concrete data (modeldata), 8 features, as in the report.",
        ),
        Table1Set(
            "wam1",
            "Barrett WAM 1 (mm)",
            0.01,
            (2.9272, 2.9242, 2.8726, 2.8488),
            4,
            1000,
            True,
            "Our WAM data are simulated (npml.robotics.BarrettWAM: joints 1–4 uniform over the "
            "middle half of their range → end-effector position, RMSE pooled over x, y, z); the "
            "report does not describe its WAM data.",
        ),
        Table1Set(
            "wam2",
            "Barrett WAM 2 (mm)",
            0.1,
            (13.707, 13.731, 12.439, 9.3524),
            4,
            1000,
            True,
            "Simulated as for WAM 1, with ten times the input noise.",
        ),
        Table1Set(
            "cpu7",
            "CPU performance (7 inputs, with estperf)",
            5.0,
            (17.762, 17.763, 16.846, 16.846),
            7,
            209,
            True,
            "MASS cpus: the 6 machine features plus estperf, the published linear estimate of "
            "the target — the report's 7 input dimensions. estperf leaks the target (it is a "
            "model of it), so this row is like for like, not an honest task.",
        ),
        Table1Set(
            "cpu6",
            "CPU performance (6 features, honest)",
            5.0,
            (17.762, 17.763, 16.846, 16.846),
            7,
            209,
            False,
            "The 6 machine features only (estperf dropped); the report's numbers are for its "
            "7-input set, so they are shown for reference, not compared.",
        ),
        Table1Set(
            "auto",
            "Auto MPG (mpg)",
            3.0,
            (4.0301, 4.0322, 2.2990, 2.2988),
            7,
            301,
            True,
            "ISLR Auto: 392 rows (the report lists 301), 7 numeric features.",
        ),
    )
}

#: Methods of Table 1 (NIGP's n×n inverse per optimiser step for each of the three WAM
#: outputs does not fit the section's time budget; bench/bench_input_noise.py times it).
TABLE1_METHODS = ("GP", "GP+H", "NN", "NN+H", "SIMEX-GP")


def table1_data(key: str, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """The inputs and targets of Table 1's set ``key`` (``seed`` draws the simulated WAM)."""
    if key in ("wam1", "wam2"):
        d = make_wam_kinematics(1000, random_state=seed)
    elif key == "cpu7":
        d = load_cpu_performance(include_estimate=True)
    else:
        loader = {
            "boston": load_boston,
            "concrete": load_concrete,
            "cpu6": load_cpu_performance,
            "auto": load_auto_mpg,
        }[key]
        d = loader()
    return d.data, d.target


def table1_split(key: str, split_seed: int, noise_seed: int, *, data_seed: int = 0, cap=None):
    """One 80/20 split of set ``key`` with Gaussian noise on the training inputs.

    Returns ``(X_noisy, y_train, X_test, y_test, sigma)``; ``cap`` keeps the first ``cap``
    training rows (the quick setting).
    """
    X, y = table1_data(key, data_seed)
    Xtr, Xte, ytr, yte = train_test_split(X, y, test_size=0.2, random_state=split_seed)
    if cap is not None and len(Xtr) > cap:
        Xtr, ytr = Xtr[:cap], ytr[:cap]
    sigma = TABLE1_SETS[key].sigma
    Xn = Xtr + sigma * np.random.default_rng(noise_seed).standard_normal(Xtr.shape)
    return Xn, ytr, Xte, yte, sigma


def _table1_job(key, split, split_seed, noise_seed, data_seed, model_seed, cap, quick):
    Xn, ytr, Xte, yte, sigma = table1_split(
        key, split_seed, noise_seed, data_seed=data_seed, cap=cap
    )
    preds, info = fit_methods(
        Xn, ytr, sigma, model_seed, methods=TABLE1_METHODS, simex_b=2 if quick else 3
    )
    scores = {m: rmse(p(Xte), yte) for m, p in preds.items()}
    # References: least squares on the noisy inputs, and (CPU, 7 inputs) the published
    # estimate estperf itself, which is the last input column.
    scores["linear"] = rmse(LinearRegression().fit(Xn, ytr).predict(Xte), yte)
    if key == "cpu7":
        scores["estperf"] = rmse(Xte[:, -1], yte)
    return key, split, scores, info["nn"]


@experiment(
    "input-noise",
    "table-1",
    title="Real-world data sets with noisy training inputs",
    reproduces="Report §4.1 Table 1: test RMSE of GP, GP+H, NN and NN+H (plus SIMEX-GP) on "
    "Boston housing, Concrete, CPU performance (the report's 7-input set and the honest "
    "6-feature set), Auto MPG and two simulated Barrett WAM sets.",
)
def table_1(ctx: Context) -> dict:
    n_splits = 1 if ctx.quick else 10
    cap = 200 if ctx.quick else None  # quick mode: subsample the training split
    data_seed = ctx.seed_for("wam")
    jobs = [
        (
            key,
            s,
            ctx.seed_for(f"split/{s}"),
            ctx.seed_for(f"noise/{key}/{s}"),
            data_seed,
            ctx.seed_for(f"model/{key}/{s}"),
            cap,
            ctx.quick,
        )
        for key in TABLE1_SETS
        for s in range(n_splits)
    ]
    cells = run_cells(ctx, _table1_job, jobs, "Table 1")
    out = {}
    for key in TABLE1_SETS:
        X, _ = table1_data(key, data_seed)
        out[key] = {
            "rmse": {
                m: np.full(n_splits, np.nan)
                for m in (*TABLE1_METHODS, "linear", *(["estperf"] if key == "cpu7" else []))
            },
            "nn": [None] * n_splits,
            "dim": X.shape[1],
            "n": X.shape[0],
        }
    for key, split, scores, nn in cells:
        for m, v in scores.items():
            out[key]["rmse"][m][split] = v
        out[key]["nn"][split] = f"{tuple(nn['hidden_layer_sizes'])}, α={nn['alpha']:g}"
    return {"n_splits": n_splits, "cap": cap, "sets": out}


def _reference_note(mean: dict, report_gp: float) -> str:
    """What the references reach on the same splits (worded by the numbers)."""
    text = f" Least squares on the same noisy inputs reaches {mean['linear']:.4g}"
    if "estperf" not in mean:
        return text + "."
    text += f", and the published estimate estperf alone {mean['estperf']:.4g}."
    best = min(mean[k] for k in (*TABLE1_METHODS, "linear"))
    if report_gp < mean["estperf"]:
        text += f" The report's {report_gp:.4g} is below the error of estperf itself on our splits"
        text += (
            f" (our best model: {best:.4g}), so its target, preprocessing or test sets must "
            "differ from ours (the report does not say)."
            if best > mean["estperf"]
            else "."
        )
    return text


def _h_effect(base: np.ndarray, corrected: np.ndarray) -> tuple[str, float]:
    """Classify the paired change from base to +H: 'helps', 'hurts' or 'no change'.

    A change counts if its mean is at least 1% of the base error and at least twice its
    standard error over the splits (with one split: the 1% rule alone).
    """
    base, corrected = np.asarray(base, float), np.asarray(corrected, float)
    rel = corrected / base - 1.0
    mean = float(rel.mean())
    se = float(rel.std(ddof=1) / np.sqrt(rel.size)) if rel.size > 1 else 0.0
    if abs(mean) < 0.01 or abs(mean) < 2 * se:
        return "no change", mean
    return ("helps" if mean < 0 else "hurts"), mean


def _report_effect(base: float, corrected: float) -> str:
    rel = corrected / base - 1.0
    return "no change" if abs(rel) < 0.01 else ("helps" if rel < 0 else "hurts")


@table_1.render
def _(m: dict, ctx: Context) -> Result:
    rows, comparisons = [], []
    unchanged = 0
    tol = 1.33  # "close to the report": within a factor 1.33 either way
    for key, spec in TABLE1_SETS.items():
        block = m["sets"][key]
        R = block["rmse"]
        mean = {k: float(np.mean(v)) for k, v in R.items()}
        sd = {k: float(np.std(v)) for k, v in R.items()}
        rows.append(
            [
                spec.title,
                *[f"{mean[k]:.4g} ± {sd[k]:.2g}" for k in (*TABLE1_METHODS, "linear")],
                *[f"{v:.5g}" for v in spec.report],
                f"{spec.sigma:g}",
                f"{block['dim']} ({spec.report_dim})",
                f"{block['n']} ({spec.report_size})",
            ]
        )
        rgp, rgph, rnn, rnnh = spec.report
        ratio_gp, ratio_nn = mean["GP"] / rgp, mean["NN"] / rnn
        ours_err = f"GP {mean['GP']:.4g} ± {sd['GP']:.2g}, NN {mean['NN']:.4g} ± {sd['NN']:.2g}"
        rep_err = f"GP {rgp:.5g}, NN {rnn:.5g}"
        if spec.like_for_like:
            close = 1 / tol <= ratio_gp <= tol and 1 / tol <= ratio_nn <= tol
            comparisons.append(
                Comparison.judged(
                    f"{spec.title}: test RMSE of GP and NN",
                    rep_err,
                    ours_err,
                    close,
                    if_agrees=f"Both within a factor {tol:g} of the report's numbers.",
                    if_differs=f"Ours are {ratio_gp:.2f}× (GP) and {ratio_nn:.2f}× (NN) the "
                    "report's.",
                    note=spec.note
                    + _reference_note(mean, rgp)
                    + " The report does not give its splits, noise draws or network sizes.",
                )
            )
        else:
            comparisons.append(
                Comparison(
                    f"{spec.title}: test RMSE of GP and NN",
                    rep_err + " (7 inputs)",
                    ours_err,
                    None,
                    spec.note + _reference_note(mean, rgp),
                )
            )
        eff_gp, d_gp = _h_effect(R["GP"], R["GP+H"])
        eff_nn, d_nn = _h_effect(R["NN"], R["NN+H"])
        rep_gp, rep_nn = _report_effect(rgp, rgph), _report_effect(rnn, rnnh)
        unchanged += int(eff_gp == "no change" and eff_nn == "no change")
        same = eff_gp == rep_gp and eff_nn == rep_nn
        comparisons.append(
            Comparison.judged(
                f"{spec.title}: effect of the Hessian correction",
                f"GP {fmt_pct(rgph / rgp - 1)} ({rep_gp}), NN {fmt_pct(rnnh / rnn - 1)} ({rep_nn})",
                f"GP {fmt_pct(d_gp)} ({eff_gp}), NN {fmt_pct(d_nn)} ({eff_nn})",
                same,
                if_agrees="+H has the same effect as in the report.",
                if_differs=f"The report's +H {rep_gp} for the GP and {rep_nn} for the NN; "
                f"ours {eff_gp} and {eff_nn}.",
                note="A change counts when its mean over the splits is at least 1% and twice "
                "its standard error.",
            )
        )
    n_sets = len(TABLE1_SETS)
    gp_changes = {
        spec.title: float(np.mean(m["sets"][k]["rmse"]["GP+H"] / m["sets"][k]["rmse"]["GP"]) - 1)
        for k, spec in TABLE1_SETS.items()
    }
    worst = max(gp_changes, key=lambda t: abs(gp_changes[t]))
    comparisons.insert(
        0,
        Comparison.judged(
            "the correction does little for the GP on these multi-dimensional sets",
            "“not as significant” as on the 1-D functions: GP+H within 0.3% of the GP on every set",
            f"largest mean change {fmt_pct(gp_changes[worst])} ({worst}); neither model "
            f"changed on {unchanged} of {n_sets} sets",
            abs(gp_changes[worst]) < 0.05,
            if_agrees="As in the report, GP+H is within 5% of the GP on every set.",
            if_differs="Unlike the report, the correction changes the GP's error by more than "
            "5% on some set.",
        ),
    )
    choices = {}
    for key in TABLE1_SETS:
        for c in m["sets"][key]["nn"]:
            choices[c] = choices.get(c, 0) + 1
    protocol = (
        f"{m['n_splits']} random 80/20 split(s) per data set"
        + (f", training part capped at {m['cap']} rows (quick mode)" if m["cap"] else "")
        + "; Gaussian noise of standard deviation σ (raw feature units; rad for the WAM) "
        "added to every training input, test inputs clean; features standardised with the "
        "noisy training statistics. GP: ARD RBF × amplitude + white noise, marginal "
        "likelihood. NN: tanh MLP (L-BFGS, at most "
        f"{NN_MAX_ITER} iterations, standardised target) whose hidden layers "
        f"{' or '.join(str(h) for h in NN_GRID['hidden_layer_sizes'])} and weight decay "
        f"{' or '.join(f'{a:g}' for a in NN_GRID['alpha'])} are chosen on a held-out "
        f"{NN_VALIDATION:.0%} of each training split, then refitted on the whole split "
        "(the same protocol for every data set and for Figure 6). +H: eq. (19) with "
        "Σ = σ²I through the exact Hessian trace. SIMEX-GP: λ ∈ {½, 1, 3⁄2, 2}, quadratic "
        "extrapolant, the GP's hyperparameters. Dimension and size columns: ours (report's)."
    )
    choice_text = ", ".join(f"{k}: {v}" for k, v in sorted(choices.items()))
    return Result(
        summary=(
            "Test RMSE (mean ± std over splits) beside the report's Table 1. +H leaves both "
            f"models unchanged (within 1%, or within twice the standard error) on {unchanged} "
            f"of {n_sets} sets. Networks chosen by validation (all splits): {choice_text}. "
            "Protocol: " + protocol
        ),
        tables=[
            Table(
                "Table 1: test RMSE (ours: mean ± std over splits; report: single numbers)",
                [
                    "data set",
                    *[f"{k} (ours)" for k in TABLE1_METHODS],
                    "linear regression (ours)",
                    *[f"{k} (report)" for k in METHODS[:4]],
                    "noise σ",
                    "dim",
                    "n",
                ],
                rows,
            )
        ],
        comparisons=comparisons,
    )
