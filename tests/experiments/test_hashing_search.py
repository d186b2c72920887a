"""The hashing search experiments on their quick settings: exactness and structure.

No assertion on timings (the machine may be shared); the numbers are checked for sanity and
the exact methods for exactness.
"""

import numpy as np
import pytest

from npml.experiments import run_experiment
from npml.experiments._registry import SECTION_MODULES, experiments_for

pytest.importorskip("faiss")
pytest.importorskip("numba")


def test_registered_after_the_encoder_experiments():
    assert SECTION_MODULES["hashing"].index("npml.experiments.hashing_search") == 1
    keys = [e.key for e in experiments_for("hashing")]
    assert keys[-2:] == ["search-speed", "ann-recall"]


def test_search_speed_quick():
    m, result = run_experiment("hashing/search-speed", quick=True)
    flat, mih, growth = m["flat"], m["mih"], m["growth"]
    assert {r["bits"] for r in flat["rows"]} == {64, 128, 256}
    assert {r["mode"] for r in flat["rows"]} == {"batch", "single"}
    for r in flat["rows"]:
        assert r["same_distances"]  # npml's scan finds FAISS's distances
        assert r["npml_ms"] > 0 and r["faiss_ms"] > 0 and np.isfinite(r["ratio"])
        assert r["npml_q1_ms"] <= r["npml_ms"] <= r["npml_q3_ms"]
    assert all(v > 1e8 for v in flat["limit"].values())  # codes per second per core
    assert flat["load"]["loadavg"] >= 0
    assert mih["same_as_flat"] and mih["fallback_queries"] <= 100
    by_method = {}
    for r in mih["rows"]:
        by_method.setdefault(r["method"], []).append(r)
    for name in ("npml HammingIndex (scan)", "npml HammingMultiIndex"):
        assert all(r["recall"] == 1.0 and r["exact"] for r in by_method[name])
    multihash = [r for name, rs in by_method.items() if "MultiHash" in name for r in rs]
    assert multihash and all(0 <= r["recall"] <= 1 for r in multihash)
    nflip0 = next(r for r in multihash if "nflip 0" in r["method"])
    nflip2 = next(r for r in multihash if "nflip 2" in r["method"])
    assert nflip2["recall"] >= nflip0["recall"]  # more flips, more neighbours found
    assert len(growth["rows"]) == 3 and growth["slope_mih"] < growth["slope_flat"]
    assert result.figures and len(result.tables) == 4
    assert all(c.worded for c in result.comparisons)
    exact = next(c for c in result.comparisons if "returns the scan's answer" in c.quantity)
    assert exact.agrees is True


def test_ann_recall_quick():
    m, result = run_experiment("hashing/ann-recall", quick=True)
    rows = m["rows"]
    curves = {}
    for name, setting, recall, qps in rows:
        assert 0 <= recall <= 1 and qps > 0
        curves.setdefault(name, []).append((setting, recall))
    for enc in ("ITQ 64", "LSH 128"):
        scan = curves[f"npml {enc} + scan + re-rank"]
        multi = curves[f"npml {enc} + multi-index + re-rank"]
        assert scan == multi  # the same exact candidates, so the same recall
        recalls = [r for _, r in scan]
        assert recalls == sorted(recalls) and recalls[-1] > recalls[0]
    assert max(r for _, r in curves["FAISS IndexHNSWFlat (M = 32)"]) > 0.9
    assert all(c.worded for c in result.comparisons)
    assert all(c.agrees for c in result.comparisons[:2])
