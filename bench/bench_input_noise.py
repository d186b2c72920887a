"""Benchmark: what the input-noise corrections cost, against their base models.

On the Table 1 data (one 80/20 split, noisy training inputs, as in `npml reproduce
input-noise`), median fit and predict times over --repeats runs of:
  GP (scikit-learn GaussianProcessRegressor, ARD RBF, learned) and GP+H,
  NN (scikit-learn MLPRegressor, 2x20 tanh) and NN+H,
  SIMEX-GP (5 lambdas x 3 replicates, hyperparameters learned once) and NIGP,
with the ratio of each to its base model (GP+H, SIMEX-GP, NIGP to GP; NN+H to NN).
GP+H and NN+H fit exactly their base model (plus validation); the correction is paid at
prediction time (one exact Hessian per test point).

Run:  python bench/bench_input_noise.py [--repeats 3]
Writes bench/results/input_noise.json.
"""

from __future__ import annotations

import argparse
import json
import sys
import warnings
from pathlib import Path

import numpy as np
from sklearn.exceptions import ConvergenceWarning
from sklearn.model_selection import train_test_split
from sklearn.pipeline import make_pipeline

from npml.experiments.input_noise import TABLE1, _nn, _scaled_gp, _table1_data
from npml.input_noise import HessianCorrectedRegressor, NIGPRegressor, SIMEXRegressor

OUT = Path(__file__).parent / "results"
sys.path.insert(0, str(Path(__file__).parent))
from _timing import median_time  # noqa: E402


def bench(name, repeats):
    loader, sigma, _, _ = TABLE1[name]
    X, y = _table1_data(loader, 0)
    if y.ndim == 2:
        y = y[:, 0]  # the x coordinate: one target keeps NIGP comparable
    Xtr, Xte, ytr, yte = train_test_split(X, y, test_size=0.2, random_state=0)
    Xn = Xtr + sigma * np.random.default_rng(0).standard_normal(Xtr.shape)
    d = X.shape[1]
    rows = {}
    gp, t = median_time(lambda: _scaled_gp(d).fit(Xn, ytr), repeats)
    _, tp = median_time(lambda: gp.predict(Xte), repeats)
    rows["GP"] = (t, tp)
    gph, t = median_time(
        lambda: HessianCorrectedRegressor(_scaled_gp(d), input_noise=sigma).fit(Xn, ytr), repeats
    )
    _, tp = median_time(lambda: gph.predict(Xte), repeats)
    rows["GP+H"] = (t, tp)
    nn, t = median_time(lambda: _nn(0).fit(Xn, ytr), repeats)
    _, tp = median_time(lambda: nn.predict(Xte), repeats)
    rows["NN"] = (t, tp)
    nnh, t = median_time(
        lambda: HessianCorrectedRegressor(_nn(0), input_noise=sigma).fit(Xn, ytr), repeats
    )
    _, tp = median_time(lambda: nnh.predict(Xte), repeats)
    rows["NN+H"] = (t, tp)
    sim, t = median_time(
        lambda: SIMEXRegressor(
            _scaled_gp(d), input_noise=sigma, n_replicates=3, random_state=0
        ).fit(Xn, ytr),
        repeats,
    )
    _, tp = median_time(lambda: sim.predict(Xte), repeats)
    rows["SIMEX-GP"] = (t, tp)
    nigp, t = median_time(
        lambda: make_pipeline(
            *_scaled_gp(d)[:1], NIGPRegressor(n_iter=1, max_optimizer_iter=50, random_state=0)
        ).fit(Xn, ytr),
        repeats,
    )
    _, tp = median_time(lambda: nigp.predict(Xte), repeats)
    rows["NIGP"] = (t, tp)
    models = {"GP": gp, "GP+H": gph, "NN": nn, "NN+H": nnh, "SIMEX-GP": sim, "NIGP": nigp}
    base = {"GP+H": "GP", "NN+H": "NN", "SIMEX-GP": "GP", "NIGP": "GP"}
    out = []
    for m, (tf, tp) in rows.items():
        b = base.get(m, m)
        rmse = float(np.sqrt(np.mean((models[m].predict(Xte) - yte) ** 2)))
        out.append(
            {
                "method": m,
                "fit_s": tf,
                "predict_s": tp,
                "base": b,
                "rmse": rmse,
                "fit_ratio": tf / rows[b][0],
                "predict_ratio": tp / rows[b][1],
            }
        )
        print(
            f"{name:26s} {m:9s} fit {tf:8.3f}s ({tf / rows[b][0]:6.1f}x {b})  "
            f"predict {tp * 1e3:8.2f}ms ({tp / rows[b][1]:6.1f}x {b})  rmse {rmse:.4g}",
            flush=True,
        )
    return {"n_train": len(Xtr), "n_test": len(Xte), "d": d, "rows": out}


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    warnings.simplefilter("ignore", ConvergenceWarning)
    results = {name: bench(name, args.repeats) for name in TABLE1}
    OUT.mkdir(exist_ok=True)
    (OUT / "input_noise.json").write_text(
        json.dumps(
            {"benchmark": "input_noise", "repeats": args.repeats, "results": results}, indent=1
        )
    )


if __name__ == "__main__":
    main()
