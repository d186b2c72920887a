"""The input-noise section (report §4) on its quick setting: each experiment's metrics."""

import numpy as np
import pytest

from npml.experiments import run_experiment
from npml.experiments.input_noise import METHODS, NN_GRID
from npml.experiments.input_noise_table import TABLE1_METHODS, TABLE1_SETS

pytestmark = pytest.mark.filterwarnings("ignore::sklearn.exceptions.ConvergenceWarning")


def _worded(result):
    for c in result.comparisons:
        assert c.worded and c.remark, c.quantity


def test_figure_6_quick():
    m, result = run_experiment("input-noise/figure-6", quick=True)
    levels = m["levels"]
    for fname in m["functions"]:
        R = m["rmse"][fname]
        assert set(R) == {*METHODS, "GP correction error", "NN correction error"}
        # The GP's correction term tracks the exact one at the largest noise level.
        assert np.median(R["GP correction error"][-1]) < 0.8
        for meth in METHODS:
            assert R[meth].shape == (len(levels), m["n_seeds"])
            assert np.all(np.isfinite(R[meth]))
            # A +H run can break down where the fitted model curves on a scale below the
            # noise (the page counts these); the base models and the GP+H stay accurate.
            if meth != "NN+H":
                assert np.all(np.median(R[meth], 1) < 0.3), meth
        o = m["oracle"][fname]
        # The oracle can show the effect: the exact correction of the exact noise average
        # is closer to f than the average itself, more so for more noise.
        assert np.all(o["ideal"] < o["smoothed"])
        assert np.all(np.diff(o["smoothed"] - o["ideal"]) > 0)
        # At the largest noise the correction helps the GP (medians over seeds).
        assert np.median(R["GP+H"][-1]) < np.median(R["GP"][-1])
    assert sum(m["nn_choices"].values()) == len(m["functions"]) * len(levels) * m["n_seeds"]
    assert "figure6" in result.figures
    _worded(result)


def test_figure_6_dims_quick():
    m, result = run_experiment("input-noise/figure-6-dims", quick=True)
    S = m["scores"]
    shape = (len(m["dims"]), len(m["levels"]), m["n_seeds"])
    for key, v in S.items():
        assert v.shape == shape and np.all(np.isfinite(v)), key
    # The oracle's gain does not depend on the dimension (analytic noise average).
    ideal_gain = 1 - S["ideal"] / S["smoothed"]
    np.testing.assert_allclose(ideal_gain, ideal_gain.flat[0], rtol=1e-9)
    assert ideal_gain.flat[0] > 0.5
    # In 1-D the GP's correction term is close to the exact one and removes error.
    assert S["GP correction error"][0].max() < 0.5
    assert np.all(S["GP+H"][0] < S["GP"][0])
    _worded(result)


def test_figures_7_8_quick():
    m, result = run_experiment("input-noise/figures-7-8", quick=True)
    r = {name: v for name, v in m["rows"]}
    assert r["SIMEX-GP (quadratic)"] < r["GP (φ₀)"]
    assert r["GP+H"] < r["GP (φ₀)"]
    assert m["curves"].shape == (6, 300) and np.all(np.diff(m["curves"][:, 150]) < 0)
    assert np.all(m["std"] >= 0)
    assert m["oracle_eq19"] < m["smoothed"]
    _worded(result)


def test_table_1_quick():
    m, result = run_experiment("input-noise/table-1", quick=True)
    assert set(m["sets"]) == set(TABLE1_SETS)
    assert m["sets"]["cpu7"]["dim"] == 7 and m["sets"]["cpu6"]["dim"] == 6
    grid = {
        f"{h}, α={a:g}" for h in map(tuple, NN_GRID["hidden_layer_sizes"]) for a in NN_GRID["alpha"]
    }
    for key, block in m["sets"].items():
        R = block["rmse"]
        refs = {"linear", "estperf"} if key == "cpu7" else {"linear"}
        assert set(R) == set(TABLE1_METHODS) | refs
        for meth, v in R.items():
            assert np.all(np.isfinite(v)) and np.all(v > 0), (key, meth)
        # The correction is a small change on these sets (the report's finding).
        assert 0.8 < R["GP+H"][0] / R["GP"][0] < 1.2, key
        assert set(block["nn"]) <= grid
    # estperf is a model of the target (RMSE 41 over all 209 rows; the target's std is 160).
    assert 15 < m["sets"]["cpu7"]["rmse"]["estperf"][0] < 80
    assert len(result.tables[0].rows) == len(TABLE1_SETS)
    _worded(result)
