"""The rl section of the report: each experiment's metrics on its quick setting."""

import numpy as np
import pytest

from npml.experiments import run_experiment


def _run(key):
    return run_experiment(f"rl/{key}", quick=True, seed=0)


def test_klstd_lqr_bounded_recursion_beats_the_printed_one():
    m, result = _run("klstd-lqr")
    rows = np.array(m["rows"], float)
    # eqs. (10)-(11) as printed lose accuracy; the ALD-coordinate recursion does not
    assert rows[:, 4].min() < 0.5 * rows[:, 3].min()
    assert rows[:, 4].min() < 1.5 * rows[:, 5].min()
    assert m["stream_rows"][-1][2] < m["stream_rows"][0][2]  # more data helps it
    # the cost table's ratios are timings (the page's business; a loaded machine moves them)
    assert all(np.isfinite(r[4]) and r[4] > 0 for r in m["cost_rows"])
    assert {c.agrees for c in result.comparisons} >= {True, False}


def test_klstd_gym_against_monte_carlo_values():
    m, result = _run("klstd-gym")
    by = {(r[0], r[1]): r[3] for r in m["rows"]}
    for env_id in ("Pendulum-v1", "MountainCarContinuous-v0"):
        assert by[(env_id, "batch LSTD, same dictionary")] < 0.5
        assert np.isfinite(by[(env_id, "ALD coordinates (npml)")])
    assert len(result.comparisons) == 2


def test_laplacian_sparsification_reports_spread_over_seeds():
    m, result = _run("laplacian-sparsification")
    assert m["n_seeds"] >= 2
    rows = m["rows"]
    assert len(rows) == len(m["caps"]) * len(m["rules"])
    assert all(r[2] > 0 and r[3] >= 0 for r in rows)
    assert len(result.comparisons) == 2


def test_pg_variance_cells_and_verdicts():
    m, result = _run("pg-variance")
    exact = np.asarray(m["exact"])
    assert np.linalg.norm(exact) > 0
    cell = next(c for c in m["cells"] if c["noise"] == 0.0 and c["episodes"] == 20)
    G = {k: np.asarray(v) for k, v in cell["grads"].items()}
    var = {k: G[k].var(0).sum() for k in G}
    # without reward noise even the exact Q cannot reduce the variance much; the
    # all-action gradient (no score-function noise) does
    assert var["oracle"] > 0.5 * var["mc"]
    assert var["all-action"] < 0.05 * var["mc"]
    assert cell["share"] == 0.0  # no reward noise added (the process noise is in both)
    noisy = next(c for c in m["cells"] if c["noise"] == max(m["noises"]))
    assert noisy["share"] > 0.2
    assert len(result.comparisons) == 3


def test_pg_learning_curves():
    m, result = _run("pg-learning")
    for curves in m["curves"].values():
        c = np.asarray(curves)
        assert c.shape == (m["n_seeds"], m["n_iter"] + 1)
    assert np.all(np.asarray(m["curves"]["Monte-Carlo (eq. 3)"])[:, 0] < m["J_opt"])
    assert len(result.comparisons) >= 3


def test_gibbs_exploration_rows():
    m, result = _run("gibbs-exploration")
    assert len(m["rows"]) == 5
    assert result.comparisons[0].agrees is not None


def test_pg_gym_reads_the_benchmark_files(tmp_path, monkeypatch):
    import json

    monkeypatch.setenv("NPML_BENCH_RESULTS", str(tmp_path))
    m, result = _run("pg-gym")
    assert m["sources"] == {"npml": None, "stable-baselines3": None}
    assert "No benchmark results" in result.summary
    run = {
        "task": "pendulum-swingup",
        "method": "mc",
        "seed": 0,
        "budget": 600,
        "steps": [200, 400, 600],
        "mean_return": [-1500.0, -300.0, -150.0],
        "solved_at": -200.0,
    }
    (tmp_path / "rl_learning.json").write_text(
        json.dumps(
            {
                "command": "python bench/bench_rl.py",
                "date": "2026-01-01",
                "machine": "x",
                "runs": {"pendulum-swingup/mc/0": run},
            }
        )
    )
    m, result = _run("pg-gym")
    assert m["sources"]["npml"]["date"] == "2026-01-01"
    assert m["runs"][0]["runs"][0]["hit"] == 600
    assert "2026-01-01" in result.summary
    assert m["files"][0]["file"] == "rl_learning.json"
    assert result.tables[0].rows[0][6] == "600 (1/1 seeds)"  # steps to reach -200
    # the oracle of the threshold: -200 cannot be reached from hanging down
    opt = m["swingup_optimum"]
    assert -400 < opt["greedy_return"] < -250 and opt["dp_value"] < -250
    reach = next(c for c in result.comparisons if "can be reached" in c.quantity)
    assert reach.agrees is False
    # a peer measured with the zoo's settings: labelled, judged at the zoo's budget
    peer = {
        "task": "mountaincar",
        "method": "sac",
        "seed": 0,
        "budget": 60000,
        "steps": [999 * (i + 1) for i in range(60)],
        "episode_return": [-30.0] * 5 + [93.0] * 55,
        "hyperparameters": "zoo",
    }
    (tmp_path / "rl_peers_zoo.json").write_text(
        json.dumps(
            {
                "command": "python bench/bench_rl_peers.py --hyperparameters zoo",
                "date": "2026-01-02",
                "machine": "x",
                "runs": {"mountaincar/sac/0": peer},
            }
        )
    )
    m, result = _run("pg-gym")
    row = next(r for r in result.tables[0].rows if r[1] == "sac (zoo)")
    assert "zoo hyperparameters" in row[2] and "2026-01-02" in row[2]
    assert row[6] == "14,985 (1/1 seeds)"  # the 10-episode running mean reaches 90
    zoo = next(c for c in result.comparisons if c.quantity.startswith("mountaincar: SAC"))
    assert zoo.agrees is True  # 93 against the zoo's 94.7 after 50k
    side = result.tables[1]
    assert side.columns[2:4] == ["pendulum-swingup (to -200)", "pendulum-swingup (to -400)"]
    assert [r[:2] for r in side.rows] == [
        ["mc, 0k steps", "npml"],
        ["sac (zoo)", "stable-baselines3"],
    ]
    assert side.rows[1][2] == "—" and side.rows[1][4] == "14,985 (1/1 seeds)"
    run["mean_return"] = [-1500.0, -900.0, -700.0]  # never reaches it: said so
    (tmp_path / "rl_learning.json").write_text(
        json.dumps({"command": "c", "date": "d", "machine": "x", "runs": {"a": run}})
    )
    m, result = _run("pg-gym")
    assert result.tables[0].rows[0][6] == "not within 600 steps (0/1 seeds)"
    assert result.tables[2].rows[0][:4] == ["npml", "rl_learning.json", "d", "c"]


def test_manifold_maze():
    m, result = _run("manifold-maze")
    assert len(m["rows"]) == 2 and all(r[1] < 0.5 for r in m["rows"])
    assert result.comparisons


def test_maze_online_solves_the_maze_with_the_graph_and_checks_the_oracle():
    m, result = _run("maze-online")
    # the task can show the effect: the exact value drives every start around the wall
    assert m["oracle"]["exact optimal value"][0] == 1.0
    for rows in m["results"].values():
        assert len(rows) == m["rounds"] * m["n_seeds"]
        assert all(-1 <= r[4] <= 1 for r in rows)
        assert rows[-1][3] > rows[0][3] or rows[-1][2] > rows[0][2]  # the data grew
    last = {k: v[-1] for k, v in m["results"].items()}
    graph, eu_wide = (
        last["graph, rule (2), temporal edges"],
        last["Euclidean Gaussian, same nodes, scale 0.1"],
    )
    assert graph[8] >= 0.8  # look-ahead control on the learned graph value
    assert eu_wide[8] <= 0.3  # the wide Euclidean kernel leaks value through the wall
    assert graph[4] > 0.95  # the learned value follows the exact one
    assert [c.agrees for c in result.comparisons] == [True, True]


def test_pg_gym_verdict_against_peers_is_chosen_by_the_numbers():
    from npml.experiments.rl import _versus_peers

    def entry(method, source, hits, budget):
        runs = [{"hits": {"-200": None, "-400": hits}, "budget": budget, "source": source}]
        return {"task": "pendulum-swingup", "method": method, "runs": runs}

    ours = [["pendulum-swingup", "mc", "npml", 1, 0, "0/1", "", -900.0, -900.0]]
    peers = [["pendulum-swingup", "sac", "sb3", 1, 0, "1/1", "", -350.0, -350.0]]
    far = _versus_peers(
        [entry("mc", "npml", None, 200_000), entry("sac", "sb3", 5_000, 20_000)],
        "pendulum-swingup",
        ours,
        peers,
    )
    assert "far behind" in far and "40x" in far
    near = _versus_peers(
        [entry("mc", "npml", 10_000, 200_000), entry("sac", "sb3", 5_000, 20_000)],
        "pendulum-swingup",
        ours,
        peers,
    )
    assert "needs 2.0x the steps" in near
    none = _versus_peers(
        [entry("mc", "npml", None, 200_000), entry("sac", "sb3", None, 20_000)],
        "pendulum-swingup",
        ours,
        peers,
    )
    assert none.endswith("npml behind")


def test_pg_gym_shows_the_tracking_task_with_its_oracle(tmp_path, monkeypatch):
    import json

    monkeypatch.setenv("NPML_BENCH_RESULTS", str(tmp_path))
    run = {
        "task": "wam-track",
        "method": "mc",
        "seed": 0,
        "budget": 200_000,  # the task's budget: no "12k steps" suffix
        "steps": [4000, 8000, 12000],
        "mean_return": [-90.0, -40.0, -7.0],
        "solved_at": -8.0,
    }
    (tmp_path / "rl_learning_wam_track.json").write_text(
        json.dumps(
            {
                "command": "python bench/bench_rl.py --tasks wam-track",
                "date": "2026-01-03",
                "machine": "x",
                "runs": {"wam-track/mc/0": run},
            }
        )
    )
    m, result = _run("pg-gym")
    ref = m["wam_track_reference"]
    assert ref["pd"] > -8 and ref["zero"] < -40 and ref["in_class"] > -8
    row = result.tables[0].rows[0]
    assert row[:2] == ["wam-track", "mc"] and row[6] == "12,000 (1/1 seeds)"
    judged = next(c for c in result.comparisons if c.quantity.startswith("wam-track: npml's"))
    assert judged.agrees is True  # the median final return (-46) beats zero torque (-49)
    assert result.tables[1].columns[2:] == ["wam-track (to -8)"]
    run["mean_return"] = [-90.0, -80.0, -70.0]  # worse than holding still: said so
    (tmp_path / "rl_learning_wam_track.json").write_text(
        json.dumps({"command": "c", "date": "d", "machine": "x", "runs": {"a": run}})
    )
    m, result = _run("pg-gym")
    judged = next(c for c in result.comparisons if c.quantity.startswith("wam-track: npml's"))
    assert judged.agrees is False


def test_pg_gym_shows_the_ball_task_with_its_oracle(tmp_path, monkeypatch):
    import json

    monkeypatch.setenv("NPML_BENCH_RESULTS", str(tmp_path))
    run = {
        "task": "wam-ball",
        "method": "gp-baseline",
        "seed": 0,
        "budget": 36_000,
        "steps": [12_000, 24_000, 36_000],
        "mean_return": [-1700.0, -600.0, -230.0],
        "solved_at": -240.0,
    }
    path = tmp_path / "rl_learning_wam_ball.json"
    path.write_text(
        json.dumps(
            {
                "command": "python bench/bench_rl.py --tasks wam-ball",
                "date": "2026-12-24",
                "machine": "x",
                "runs": {"wam-ball/gp-baseline/0": run},
            }
        )
    )
    m, result = _run("pg-gym")
    ref = m["wam_ball_reference"]
    assert ref["pd"] > -240 and ref["in_class"] > -240 and ref["zero"] < -1000
    assert 0 < ref["pd_mean_distance"] < 0.1 and ref["pd_mean_swing"] >= 0
    row = result.tables[0].rows[0]
    assert row[:2] == ["wam-ball", "gp-baseline, 36k steps"] and row[6] == "36,000 (1/1 seeds)"
    judged = next(c for c in result.comparisons if c.quantity.startswith("wam-ball: npml's"))
    assert judged.agrees is True  # the median final return (-810) beats zero torque
    assert "hanging" in judged.report and "-240 on WAMBallCircle" in result.tables[0].note
    assert result.tables[1].columns[2:] == ["wam-ball (to -240)"]
    run["mean_return"] = [-1900.0, -2000.0, -2100.0]  # worse than zero torque: said so
    path.write_text(json.dumps({"command": "c", "date": "d", "machine": "x", "runs": {"a": run}}))
    m, result = _run("pg-gym")
    judged = next(c for c in result.comparisons if c.quantity.startswith("wam-ball: npml's"))
    assert judged.agrees is False


def _npml_run(task: str, method: str, seed: int, ret: list, steps: list) -> dict:
    """One npml run as bench/bench_rl.py records it (200k-step budget, the task's threshold)."""
    from npml.rl.tasks import TASKS

    return {
        "task": task,
        "method": method,
        "seed": seed,
        "budget": 200_000,
        "steps": steps,
        "mean_return": ret,
        "solved_at": TASKS[task].solved_at,
    }


def test_pg_gym_sets_the_log_gain_ball_task_beside_the_linear_one(tmp_path, monkeypatch):
    import json

    monkeypatch.setenv("NPML_BENCH_RESULTS", str(tmp_path))

    def run(task, seed, ret):
        return _npml_run(task, "mc", seed, ret, [12_000, 24_000, 36_000, 48_000])

    files = {
        "rl_learning_wam_ball.json": {
            "wam-ball/mc/0": run("wam-ball", 0, [-1700.0, -500.0, -230.0, -220.0]),
            "wam-ball/mc/1": run("wam-ball", 1, [-1700.0, -2000.0, -1900.0, -1800.0]),
        },
        "rl_learning_wam_ball_log.json": {
            "wam-ball-log/mc/0": run("wam-ball-log", 0, [-1500.0, -900.0, -300.0, -200.0]),
            "wam-ball-log/mc/1": run("wam-ball-log", 1, [-1500.0, -600.0, -250.0, -235.0]),
        },
    }
    for name, runs in files.items():
        (tmp_path / name).write_text(
            json.dumps({"command": "c", "date": "d", "machine": "x", "runs": runs})
        )
    m, result = _run("pg-gym")
    assert {"wam_ball_reference"} <= set(m) and "wam_ball_fast_reference" not in m
    rows = {(r[0], r[1]): r for r in result.tables[0].rows}
    assert rows[("wam-ball-log", "mc")][5] == "2/2" and rows[("wam-ball", "mc")][5] == "1/2"
    assert rows[("wam-ball-log", "mc")][2] == "npml (rl_learning_wam_ball_log.json)"
    cols = result.tables[1].columns[2:]
    assert cols == ["wam-ball (to -240)", "wam-ball-log (to -240)"]
    judged = next(c for c in result.comparisons if c.quantity.startswith("wam-ball-log: npml's"))
    assert judged.agrees is True
    side = next(c for c in result.comparisons if c.quantity.startswith("wam-ball: log-"))
    assert side.agrees is None
    assert "mc: linear final -1108 [-1504, -712], 1/2 reach -240, median step 36,000" in side.ours
    assert "log final -414 [-440, -388], 2/2 reach" in side.ours
    assert "0/2 end below -480, 0/2 fall below their start" in side.ours
    assert "1/2 end below -480, 1/2 fall below their start; log" in side.ours


def test_pg_gym_shows_the_fast_ball_task_with_its_own_oracle(tmp_path, monkeypatch):
    import json

    monkeypatch.setenv("NPML_BENCH_RESULTS", str(tmp_path))
    run = {
        "task": "wam-ball-fast",
        "method": "gp-baseline",
        "seed": 0,
        "budget": 200_000,
        "steps": [12_000, 24_000, 36_000],
        "mean_return": [-1700.0, -900.0, -450.0],
        "solved_at": -954.0,
    }
    (tmp_path / "rl_learning_wam_ball_fast.json").write_text(
        json.dumps({"command": "c", "date": "d", "machine": "x", "runs": {"a": run}})
    )
    m, result = _run("pg-gym")
    assert "wam_ball_reference" not in m
    ref = m["wam_ball_fast_reference"]  # at 0.62 s per revolution: about -477
    assert -600 < ref["pd"] < -400 and ref["zero"] < -1500
    assert ref["tracking"] > -40  # its oracle: the ball steered through the string
    assert result.tables[1].columns[2:] == ["wam-ball-fast (to -954)", "wam-ball-fast (to -480)"]
    assert result.tables[1].rows[0][2:] == ["24,000 (1/1 seeds)", "36,000 (1/1 seeds)"]
    judged = next(c for c in result.comparisons if c.quantity.startswith("wam-ball-fast: npml"))
    assert judged.agrees is True and "stiffness 10, 10, 100 N/m" in judged.report
    assert "PD law: Jacobian-transpose PD" in judged.report
    assert "the task's oracle, the ball steered through the string" in judged.report


def test_pg_gym_sets_the_fast_log_gain_task_beside_the_linear_one(tmp_path, monkeypatch):
    import json

    monkeypatch.setenv("NPML_BENCH_RESULTS", str(tmp_path))

    def run(task, seed, ret):
        return _npml_run(task, "mc", seed, ret, [12_000, 24_000, 36_000, 48_000])

    runs = {
        "wam-ball-fast/mc/0": run("wam-ball-fast", 0, [-1900.0, -1000.0, -900.0, -850.0]),
        "wam-ball-fast/mc/1": run("wam-ball-fast", 1, [-1900.0, -2100.0, -2200.0, -2200.0]),
        "wam-ball-fast-log/mc/0": run("wam-ball-fast-log", 0, [-830.0, -600.0, -470.0, -460.0]),
        "wam-ball-fast-log/mc/1": run("wam-ball-fast-log", 1, [-830.0, -700.0, -600.0, -500.0]),
    }
    (tmp_path / "rl_learning_wam_ball_fast.json").write_text(
        json.dumps({"command": "c", "date": "d", "machine": "x", "runs": runs})
    )
    m, result = _run("pg-gym")
    # one oracle for both tasks, computed once
    assert "wam_ball_fast_reference" in m and "wam_ball_reference" not in m
    cols = result.tables[1].columns[2:]
    assert cols == [
        "wam-ball-fast (to -954)",
        "wam-ball-fast (to -480)",
        "wam-ball-fast-log (to -954)",
        "wam-ball-fast-log (to -480)",
    ]
    side = next(c for c in result.comparisons if c.quantity.startswith("wam-ball-fast: log-"))
    assert side.agrees is None and "from k = 3, 3, 3 N/m" in side.quantity
    assert "negative stiffness" in side.report
    # the linear runs: 1 of 2 reach -954, none -480; the log runs: both -954 at once, 1 -480
    # (finals: the mean of the last 3 iterations)
    assert "mc: linear final -1542 [-1854, -1229], 1/2 reach -954, median step 36,000" in side.ours
    assert "0/2 reach -480, 1/2 end below -1908, 1/2 fall below their start; log" in side.ours
    assert "log final -555 [-578, -532], 2/2 reach -954, median step 12,000" in side.ours
    assert "1/2 reach -480 (median step 36,000)" in side.ours
    assert side.ours.endswith("0/2 end below -1908, 0/2 fall below their start")
    # the slow pair's comparison is not made without its tasks
    assert not any(c.quantity.startswith("wam-ball: log-") for c in result.comparisons)
    assert not any("weighted alike" in c.quantity for c in result.comparisons)


def test_pg_gym_sets_the_all_steps_methods_beside_their_gamma_t_ones(tmp_path, monkeypatch):
    import json

    monkeypatch.setenv("NPML_BENCH_RESULTS", str(tmp_path))

    def run(method, seed, ret):
        return _npml_run("wam-track", method, seed, ret, [4_000, 8_000, 12_000, 16_000])

    runs = {
        "a": run("mc", 0, [-50.0, -30.0, -20.0, -19.0]),
        "b": run("mc-all-steps", 0, [-50.0, -20.0, -9.0, -7.0]),
        "c": run("gp-baseline-all-steps", 0, [-50.0, -20.0, -9.0, -7.0]),  # no gamma^t twin
    }
    (tmp_path / "rl_learning_wam_track.json").write_text(
        json.dumps({"command": "c", "date": "d", "machine": "x", "runs": runs})
    )
    _, result = _run("pg-gym")
    (side,) = [c for c in result.comparisons if "weighted alike" in c.quantity]
    assert side.quantity.startswith("wam-track: mc with every step") and side.agrees is None
    assert side.ours.startswith("gamma^t: final -23 [-23, -23], 0/1 reach -8")
    assert "all steps: final -12 [-12, -12], 1/1 reach -8, median step 16,000" in side.ours


def test_pg_gym_shows_the_steering_task_beside_the_pd_class(tmp_path, monkeypatch):
    import json

    monkeypatch.setenv("NPML_BENCH_RESULTS", str(tmp_path))

    def run(task, method, seed, ret):
        return _npml_run(task, method, seed, ret, [12_000, 24_000, 36_000, 48_000])

    runs = {
        "a": run("wam-ball-fast-steer", "mc-all-steps", 0, [-390.0, -120.0, -40.0, -30.0]),
        "b": run("wam-ball-fast-steer", "mc-all-steps", 1, [-400.0, -200.0, -60.0, -36.0]),
        "c": run("wam-ball-fast-steer", "mc", 0, [-390.0, -650.0, -660.0, -600.0]),
        "d": run("wam-ball-fast", "mc", 0, [-1900.0, -1000.0, -600.0, -470.0]),
    }
    (tmp_path / "rl_learning_wam_ball_fast_steer.json").write_text(
        json.dumps({"command": "c", "date": "d", "machine": "x", "runs": runs})
    )
    m, result = _run("pg-gym")  # quick: one episode per oracle, seed 0
    cls = m["wam_ball_steering_reference"]
    start = cls["start"]["wam-ball-fast-steer"]
    assert (
        cls["in_class"]["steering"] > -39 and start["steering"] < cls["in_class"]["steering"] - 30
    )
    assert start["gains"] == pytest.approx([0.3, 0.3, 0.3])
    assert cls["in_class"]["gains"] == [0.0, 2.0, 2.0]
    # one oracle for both fast tasks
    assert "wam_ball_fast_reference" in m and "wam_ball_reference" not in m
    cols = result.tables[1].columns[2:]
    assert cols[-2:] == ["wam-ball-fast-steer (to -39)", "wam-ball-fast-steer (to -480)"]
    (steer,) = [
        c for c in result.comparisons if c.quantity.startswith("wam-ball-fast-steer: a learner")
    ]
    # finals are the means of the last 3 iterations: -63 and -99 (median -81)
    assert steer.agrees is False and "reaches -39" in steer.quantity
    assert steer.ours.startswith("npml -81.0 (best median final) | mc: final -637")
    assert "the class at hand-found gains (0, 2, 2)" in steer.report
    assert "at the learner's start (0.3, 0.3, 0.3)" in steer.report
    assert "mc-all-steps: final -81 [-90, -72], 2/2 reach -39, median step 48,000" in steer.ours
    assert "the PD-on-the-ball class at best -690.0 (wam-ball-fast)" in steer.ours
    # not judged as a TrackingPolicy task; its all-steps run set beside its gamma^t one
    assert not any(c.quantity.startswith("wam-ball-fast-steer: npml's") for c in result.comparisons)
    assert any(
        c.quantity.startswith("wam-ball-fast-steer: mc with every") for c in result.comparisons
    )
