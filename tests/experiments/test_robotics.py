"""The robotics section's experiments on their quick settings (metrics asserted)."""

import numpy as np
import pytest

pytest.importorskip("npml.sim")
pytest.importorskip("matplotlib")

from npml.experiments import run_experiment


@pytest.fixture(scope="module")
def fig2():
    return run_experiment("robotics/fig2-figure-eight", quick=True)


def test_fig2_learned_models_in_the_loop(fig2):
    m, result = fig2
    R = m["results"]
    assert set(R) == {"analytic", "JKSE", "SOGP", "FWGP", "FWGP-200"}
    assert m["sizes"]["SOGP"] == 200 and m["sizes"]["FWGP"] == 31
    # the analytical controller tracks within a millimetre in the dynamic loop
    assert R["analytic"]["rms_mm"] < 1.0
    # the forward GP (31 babbling points) beats the joint-density models, as in the report
    assert R["FWGP"]["rms_mm"] < min(R["JKSE"]["rms_mm"], R["SOGP"]["rms_mm"])
    assert R["FWGP-200"]["rms_mm"] < 2.0
    for r in R.values():
        assert r["max_mm"] >= r["rms_mm"] > 0
        assert r["max_joint_step_rad"] <= 3.0 * 0.002 * 10 + 1e-9  # the speed limit holds
        assert r["ik_ms_median"] > 0
    assert result.comparisons and all(c.worded for c in result.comparisons)
    assert "figure_eight" in result.figures


def test_fig3_ball_on_a_string_is_run_and_measured():
    m, result = run_experiment("robotics/fig3-ball-circle", quick=True)
    for name in ("slow", "fast"):
        run = m["runs"][name]
        assert run["period"] == (24.0 if name == "slow" else 0.62)
        assert run["rms_ball_final_mm"] > 0
        assert 1 <= run["n_basis_final"] <= m["gp"]["capacity"]
        # the string never stretches beyond 20 cm (plus solver tolerance)
        assert run["max_string_mm"] < 203.0
        assert np.all(np.diff(np.asarray(run["basis"])) >= -1)  # capacity bound: at most
    assert len(result.comparisons) == 2 and all(c.worded for c in result.comparisons)


def test_fig4_and_fig5_transfer():
    _, r4 = run_experiment("robotics/fig4-alignment", quick=True)
    rows = [r for r in r4.metrics["rows"] if r[1] == "direct"]
    assert rows[3][4] < 10.0  # direct alignment, J = 4: under a centimetre
    _, r5 = run_experiment("robotics/fig5-transfer", quick=True)
    assert r5.metrics["procrustes_disparity"] < 0.1
