"""The robotics section's experiments on their quick settings (metrics asserted)."""

import numpy as np
import pytest

pytest.importorskip("npml.sim")
pytest.importorskip("matplotlib")

from npml.experiments import run_experiment


def _worded(result):
    return result.comparisons and all(c.worded for c in result.comparisons)


@pytest.fixture(scope="module")
def fig2():
    return run_experiment("robotics/fig2-figure-eight", quick=True)


@pytest.fixture(scope="module")
def fig3():
    return run_experiment("robotics/fig3-ball-circle", quick=True)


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
        assert r["max_joint_step_rad"] <= 3.0 * 0.002 + 1e-9  # the speed limit holds
        assert r["ik_ms_median"] > 0 and r["jerk_rms"] > 0
    assert _worded(result) and "figure_eight" in result.figures


def test_fig3_task_check_and_oracle(fig3):
    m, result = fig3
    o10, o20 = m["orbits"]
    # a 10 cm-radius circle at 0.62 s is a saddle: the ball leaves it even with the exact
    # flange motion; the 20 cm one holds
    assert o10["branch"] == "middle" and o10["drift_mm"] > 30.0
    assert o20["branch"] == "outer" and o20["drift_mm"] < 10.0
    runs = m["runs"]
    # the same controller with the exact ball model tracks both speeds
    assert runs["slow-oracle"]["rms_ball_final_mm"] < 2.0
    assert runs["fast-oracle"]["rms_ball_final_mm"] < 5.0
    assert abs(runs["fast-oracle"]["ee_radius_final_mm"] - o20["flange_radius_mm"]) < 5.0
    for key, run in runs.items():
        if not run.get("diverged"):
            # the string never stretches beyond the soft limit's slack (a runaway ball
            # pulls harder)
            assert run["max_string_mm"] < (
                203.0 if key in ("slow-oracle", "fast-oracle", "slow-phase") else 210.0
            )
    assert _worded(result) and "ball_circle" in result.figures


def test_fig3_on_line_forward_model(fig3):
    m, _ = fig3
    runs = m["runs"]
    slow, raw, fast = runs["slow-phase"], runs["slow-raw"], runs["fast-phase"]
    # phase-locked averages: the ball near the slow circle after three revolutions (the
    # full setting's four minutes bring it to about a millimetre), a basis of the
    # report's size
    assert slow["rms_ball_final_mm"] < 30.0
    assert 15 <= slow["n_basis_final"] <= m["gp"]["capacity"]
    per_s = np.asarray(slow["per_second_rms_mm"])
    assert np.sqrt(np.mean(per_s[-24:] ** 2)) < np.sqrt(np.mean(per_s[6:30] ** 2))  # learning
    assert slow["partial_fit_ms"] > 0 and slow["ik_ms_median"] > 0
    # raw samples pump the swing
    assert raw.get("diverged") or raw["rms_ball_final_mm"] > 3 * slow["rms_ball_final_mm"]
    # the fast run is measured whatever it does; its basis stays within the capacity
    assert fast.get("diverged") or fast["rms_ball_final_mm"] > 0
    assert np.all(np.asarray(fast["basis"]) <= m["gp"]["capacity"])


def test_fig3_handover_from_the_exact_model(fig3):
    m, result = fig3
    hands = m["handovers"]
    assert [h["gp_params"]["length_scale"] for h in hands] == [1.0, 0.1]
    for h in hands:
        # before the handover the exact model drives the ball onto the fast orbit
        assert h["rms_ball_before_mm"] < 5.0
        c = h["check"]
        assert c["n_postures"] >= 8  # one revolution's postures, every 50 ms
        # the learned model is compared with the exact one on the orbit: finite numbers,
        # and the gain along the circle of the right sign (the data fix that direction)
        assert c["prediction_mm"] > 0 and np.isfinite(c["radial_gain"])
        assert 0 < c["tangential_gain"] < 2
        assert h.get("diverged") or h["rms_ball_after_mm"] > 0
    # the shorter length scale resolves the steep map along the small orbit better
    assert hands[1]["check"]["prediction_mm"] < hands[0]["check"]["prediction_mm"]
    assert any("handover" in c.quantity for c in result.comparisons)


def test_fig3_rendered_frames(fig3):
    from npml.experiments.robotics_ball import _unpng
    from npml.sim import render_available

    m, result = fig3
    frames = m["runs"]["fast-oracle"]["frames"] + m["runs"]["slow-phase"]["frames"]
    if not render_available():
        assert frames == [] and "ball_frames" not in result.figures
        return
    assert len(frames) == 5 and "ball_frames" in result.figures
    for text in frames:
        im = _unpng(text)
        assert im.shape[:2] == (240, 320) and im.std() > 0  # a picture, not a blank


def test_fig4_alignment_of_the_dynamic_arms():
    m, result = run_experiment("robotics/fig4-alignment", quick=True)
    assert max(m["analytic_rms_mm"].values()) < 1.0  # both analytical controllers track
    assert m["direct_mm"] < 10.0  # direct alignment, J = 4: under a centimetre
    assert m["rough_mm"] > 3 * m["direct_mm"]  # rough: not point by point ...
    assert m["rough_mean_gap_mm"] < 1.0  # ... but the right mean and spread
    assert np.all(np.abs(np.asarray(m["rough_std_ratio"]) - 1) < 0.25)
    sweep = [s["position_mm"] for s in m["sweep"]]
    assert sweep[-1] < 0.1 and sweep[0] > sweep[3]  # J = 7 is exact; J = 1 is not
    assert _worded(result)


def test_fig5_transfer_in_the_loop():
    m, result = run_experiment("robotics/fig5-transfer", quick=True)
    assert m["procrustes_disparity"] < 0.1  # 5c: a figure eight of the right shape
    runs = m["runs"]
    frozen = runs["babbling + transfer, frozen (5a)"]
    online = runs["babbling + transfer, learning on (5b)"]
    assert not frozen["diverged"] and not online["diverged"]
    # 5b: learning on after the transfer tracks accurately, better than frozen (5a)
    assert online["final_mm"] < 5.0 and online["final_mm"] < frozen["final_mm"]
    assert online["partial_fit_ms"] > 0 and frozen["partial_fit_ms"] is None
    assert _worded(result)
