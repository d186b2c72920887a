"""Section gp of the report reproduction: each experiment's metrics on the quick setting."""

import numpy as np
import pytest

from npml.experiments import run_experiment

pytest.importorskip("matplotlib")


def _verdicts(result):
    return {c.quantity: c.agrees for c in result.comparisons}


def test_sogp_sinc():
    m, result = run_experiment("gp/sogp-sinc", quick=True)
    rmse = {row[0]: row[2] for row in m["rows"]}
    assert rmse["exact GP (scikit-learn)"] < 0.05
    assert rmse["sparse on-line GP (k = 20)"] < 0.05
    assert m["rmse_ratio_k20"] < 3.0  # main's (alpha, C, Q) implementation: about 2.1 too
    assert len(m["basis"]) == 20
    assert "sinc" in result.figures


def test_sogp_capacity():
    m, result = run_experiment("gp/sogp-capacity", quick=True)
    acc = np.array(m["accuracy"])
    assert np.all(np.diff(acc[:, 1]) < 0.01)  # the error falls (up to noise) with k
    assert acc[-1, 1] < 1.5 * acc[-1, 3]  # k = 80 is close to the exact GP
    assert np.all(acc[2:, 1] < acc[2:, 2])  # better than subset of data from k = 20
    assert np.isfinite(m["slope"])  # a timing law: the page judges it, a test cannot (load)
    assert result.comparisons and result.comparisons[0].worded


def test_gp_derivatives():
    m, result = run_experiment("gp/gp-derivatives", quick=True)
    for _, fd_g, fd_h, true_g, true_h in m["rows"]:
        assert fd_g < 1e-5 and fd_h < 1e-3
        assert true_g < 0.1 and true_h < 0.5
    assert all(_verdicts(result).values())
    assert all(c.worded for c in result.comparisons)


def test_sogp_concrete():
    m, result = run_experiment("gp/sogp-concrete", quick=True)
    table = {row[0]: row for row in m["table"]}
    assert 4.0 < m["exact_rmse"] < 7.0  # MPa
    assert table[200][5] < 1.15
    assert all(row[1] < row[3] for row in m["table"])  # beats subset of data
    assert all(c.worded for c in result.comparisons)


def test_sogp_robot_stream():
    m, result = run_experiment("gp/sogp-robot-stream", quick=True)
    for rec in m["streams"].values():
        for name in ("KL + forgetting (default)", "oldest (sliding window)"):
            v = rec[name]
            assert v["refused"] == 0 and v["finite"]
            assert min(v["min_eig"]) > 0 and min(v["min_std"]) > 0
        default = rec["KL + forgetting (default)"]
        assert default["rmse"][-1] <= 1.25 * rec["window"][-1]
    drift = next(r for r in m["streams"].values() if r["kind"] == "time_series")
    assert drift["KL, no forgetting (Csató–Opper)"]["rmse"][-1] > 2 * drift["window"][-1]
    verdicts = _verdicts(result)
    assert verdicts["health on long correlated streams"]
    assert verdicts["default model vs same-budget sliding window, recent region"]
    assert all(c.worded for c in result.comparisons)
