"""The hashing section's experiments on their quick setting: metrics and judged verdicts."""

import numpy as np
import pytest

from npml.experiments import run_experiment
from npml.experiments.hashing import (
    ANCHORED,
    LITERAL,
    METHODS,
    kernel_neighbour_relevance,
    retrieval_scores,
)
from npml.hashing import pack_bits


def assert_judged(result):
    for c in result.comparisons:
        assert c.agrees is None or (c.if_agrees and c.if_differs), c.quantity
        assert c.remark, c.quantity


def test_retrieval_scores_by_hand():
    # database distances 0, 1, 1, 2 to the query; ties by index
    db = pack_bits(np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]], dtype=np.uint8))
    q = pack_bits(np.array([[0, 0, 0]], dtype=np.uint8))
    rel = np.array([[False, True, False, True]])
    sc = retrieval_scores(db, q, 3, rel)
    # ranking 0, 1, 2, 3: relevant at ranks 2 and 4 -> AP = (1/2 + 2/4) / 2
    assert sc["mAP"] == pytest.approx(0.5)
    assert sc["P@r2"] == pytest.approx(0.5)
    assert sc["recall@100"] == pytest.approx(1.0)
    # ties broken by index: swapping the tied items 1 and 2 changes the AP
    rel2 = np.array([[False, False, True, True]])
    assert retrieval_scores(db, q, 3, rel2)["mAP"] == pytest.approx((1 / 3 + 2 / 4) / 2)


def test_retrieval_scores_agree_with_brute_force_ranking(rng):
    bits = rng.integers(0, 2, size=(300, 24)).astype(np.uint8)
    qbits = rng.integers(0, 2, size=(7, 24)).astype(np.uint8)
    rel = rng.random((7, 300)) < 0.1
    sc = retrieval_scores(pack_bits(bits), pack_bits(qbits), 24, rel)
    aps, r100 = [], []
    for j in range(7):
        dist = np.abs(bits.astype(int) - qbits[j].astype(int)).sum(1)
        order = sorted(range(300), key=lambda i: (dist[i], i))
        hits, ap = 0, 0.0
        for rank, i in enumerate(order, 1):
            if rel[j, i]:
                hits += 1
                ap += hits / rank
        aps.append(ap / rel[j].sum())
        r100.append(sum(rel[j, i] for i in order[:100]) / rel[j].sum())
    assert sc["mAP"] == pytest.approx(np.mean(aps))
    assert sc["recall@100"] == pytest.approx(np.mean(r100))


def test_kernel_neighbour_relevance_marks_the_k_largest_kernel_values(rng):
    from sklearn.gaussian_process.kernels import RBF

    Xdb, Xq = rng.normal(size=(50, 3)), rng.normal(size=(4, 3))
    rel = kernel_neighbour_relevance(RBF(1.0), Xq, Xdb, 5)
    d = ((Xq[:, None] - Xdb[None]) ** 2).sum(2)
    for j in range(4):
        assert set(np.flatnonzero(rel[j])) == set(np.argsort(d[j])[:5])


def test_figure_10():
    m, result = run_experiment("hashing/figure-10", quick=True)
    assert m["purity"] > 0.9 and m["completeness"] > 0.8
    assert abs(m["eigenvalues"][0] - 1.0) < 1e-9  # the trivial eigenvector, dropped
    assert m["projections"].shape == (3, 2) and m["code"].shape == (450,)
    (cmp,) = result.comparisons
    assert cmp.agrees == (m["purity"] > 0.9 and m["completeness"] > 0.9)
    assert_judged(result)
    assert "figure10" in result.figures


def test_retrieval():
    m, result = run_experiment("hashing/retrieval", quick=True)
    rows = {(r[0], r[1], int(r[2])): r[3:] for r in m["rows"]}
    assert len(m["sets"]) == 3
    for (_, _, _), scores in rows.items():
        assert all(0.0 <= s <= 1.0 for s in scores)
    for name in m["sets"]:
        d = m["sizes"][name][2]
        for b in m["bits"]:
            expected = {x for x in METHODS if not (x in ("PCAH", "ITQ") and b > d)}
            expected -= {"linear SH"} if b > d - 1 else set()
            assert {k[1] for k in rows if k[0] == name and k[2] == b} == expected
        b = max(m["bits"])
        klsh, anchored, literal = (rows[(name, x, b)][0] for x in ("KLSH", ANCHORED, LITERAL))
        assert anchored >= 0.8 * klsh, (name, anchored, klsh)
        if name.startswith("load_digits"):  # the collapse the issue found (0.185 vs 0.626)
            assert literal < 0.5 * klsh
    verdicts = {c.quantity: c.agrees for c in result.comparisons}
    assert all(v for q, v in verdicts.items() if ANCHORED in q)
    assert verdicts[f"{m['sets'][0]}: {LITERAL} keeps KLSH's quality"] is False
    assert_judged(result)
    for c in result.comparisons:  # the wording follows the verdict
        if LITERAL in c.quantity and c.agrees is False:
            assert "concentric" in c.remark


def test_klsh_cost():
    m, result = run_experiment("hashing/klsh-cost", quick=True)
    rows = {(int(r[0]), r[1]): r for r in m["rows"]}
    for b in (32, 64):
        assert rows[(b, "KLSH")][2] == 300
        assert rows[(b, ANCHORED)][2] == rows[(b, LITERAL)][2] == b
        assert all(rows[(b, v)][3] > 0 for v in ("KLSH", ANCHORED, LITERAL))
    rec = m["recall"]
    assert rec["KLSH"] > 0.3
    assert rec[ANCHORED] >= 0.8 * rec["KLSH"]
    assert rec[LITERAL] < 0.6 * rec["KLSH"]
    verdicts = {c.quantity: c.agrees for c in result.comparisons}
    assert verdicts[f"recall of true kernel neighbours, {ANCHORED} against KLSH"] is True
    assert verdicts[f"recall of true kernel neighbours, {LITERAL} against KLSH"] is False
    assert_judged(result)


def test_compiled_and_numpy_retrieval_scores_agree(rng, monkeypatch):
    import npml.experiments.hashing as H

    for n_bits in (8, 64, 72, 256):
        db = pack_bits(rng.integers(0, 2, size=(500, n_bits)).astype(np.uint8))
        q = pack_bits(rng.integers(0, 2, size=(9, n_bits)).astype(np.uint8))
        rel = rng.random((9, 500)) < 0.2
        rel[0] = False  # a query without relevant items scores 0
        fast = retrieval_scores(db, q, n_bits, rel)
        with monkeypatch.context() as m:
            m.setattr(H, "_scores_compiled", None)
            plain = retrieval_scores(db, q, n_bits, rel)
        assert fast == pytest.approx(plain, rel=1e-12)
