"""HashingNearestNeighbors against exact scikit-learn neighbours; X=None, n_jobs, bounds."""

import numpy as np
import pytest
from sklearn.datasets import load_digits
from sklearn.neighbors import NearestNeighbors

from npml.hashing import ITQ, HashingNearestNeighbors, PCAHashing


def test_full_reranking_is_exact():
    X = load_digits().data
    exact = NearestNeighbors(n_neighbors=6).fit(X)
    approx = HashingNearestNeighbors(PCAHashing(16), n_neighbors=6, n_candidates=len(X)).fit(X)
    d0, _i0 = exact.kneighbors(X[:50])
    d1, _i1 = approx.kneighbors(X[:50])
    np.testing.assert_allclose(d1, d0, rtol=1e-12)
    # Hamming-only neighbours are returned as Hamming distances.
    ham = HashingNearestNeighbors(ITQ(32, random_state=0), n_neighbors=3, n_candidates=0)
    dist, ind = ham.fit(X).kneighbors(X[:4])
    assert np.all(dist[:, 0] == 0) and ind.shape == (4, 3)


@pytest.mark.parametrize("index", ["flat", "multi-index"])
@pytest.mark.parametrize("n_candidates", [0, 40, 10**6])
def test_kneighbors_without_X_excludes_each_point_like_scikit_learn(rng, n_candidates, index):
    X = load_digits().data[:400]
    k = 5
    model = HashingNearestNeighbors(
        PCAHashing(16), n_neighbors=k, n_candidates=n_candidates, index=index
    ).fit(X)
    dist, ind = model.kneighbors()
    assert dist.shape == ind.shape == (400, k)
    assert not np.any(ind == np.arange(400)[:, None])  # never its own neighbour
    # the same as querying each point and dropping itself (the Hamming search is exact)
    dq, iq = model.kneighbors(X, n_neighbors=k + 1)
    for j in range(400):
        keep = iq[j] != j
        if keep.all():  # equal codes crowded the point itself out: drop the last one
            keep[-1] = False
        np.testing.assert_array_equal(ind[j], iq[j][keep])
        np.testing.assert_array_equal(dist[j], dq[j][keep])
    if n_candidates >= len(X):  # full re-ranking: scikit-learn's own answer
        d0, _ = NearestNeighbors(n_neighbors=k).fit(X).kneighbors()
        np.testing.assert_allclose(dist, d0, rtol=1e-12)


def test_duplicates_still_exclude_the_point_itself():
    X = np.repeat(np.arange(10.0)[:, None], 3, axis=0) * np.ones((1, 4))  # triplicates
    model = HashingNearestNeighbors(PCAHashing(2), n_neighbors=2, n_candidates=30).fit(X)
    dist, ind = model.kneighbors()
    assert not np.any(ind == np.arange(30)[:, None])
    np.testing.assert_array_equal(dist, 0.0)  # its two copies
    np.testing.assert_array_equal(ind // 3, np.arange(30)[:, None] // 3 * np.ones((1, 2)))


def test_n_neighbors_and_n_candidates_are_bounded():
    X = load_digits().data[:10]
    model = HashingNearestNeighbors(PCAHashing(8), n_neighbors=3, n_candidates=10**8).fit(X)
    _dist, ind = model.kneighbors(X[:2])  # n_candidates clamped to the 10 training points
    assert ind.shape == (2, 3)
    assert model.kneighbors(X[:2], n_neighbors=10)[1].shape == (2, 10)
    with pytest.raises(ValueError, match="n_samples_fit"):
        model.kneighbors(X[:2], n_neighbors=11)
    with pytest.raises(ValueError, match="n_samples_fit - 1"):
        model.kneighbors(n_neighbors=10)
    for bad in (0, 2.5, True):
        with pytest.raises(ValueError, match="n_neighbors"):
            model.kneighbors(X[:2], n_neighbors=bad)


def test_n_jobs_and_deprecated_n_threads():
    X = load_digits().data[:300]
    base = HashingNearestNeighbors(ITQ(16, random_state=0), n_neighbors=4).fit(X)
    par = HashingNearestNeighbors(ITQ(16, random_state=0), n_neighbors=4, n_jobs=-1).fit(X)
    for a, b in zip(base.kneighbors(X[:20]), par.kneighbors(X[:20]), strict=True):
        np.testing.assert_array_equal(a, b)
    old = HashingNearestNeighbors(ITQ(16, random_state=0), n_neighbors=4, n_threads=2)
    with pytest.warns(FutureWarning, match="n_threads"):
        old.fit(X)
    assert old.index_.n_jobs == 2
    assert old.get_params()["n_threads"] == 2  # stored verbatim
    with pytest.raises(ValueError, match="n_jobs"):
        HashingNearestNeighbors(n_jobs=0).fit(X)


def test_multi_index_gives_the_flat_answers(monkeypatch):
    import npml.hashing._multi_index as mih

    monkeypatch.setattr(mih, "_MIN_TAIL", 0)  # tables even for this small set
    X = load_digits().data
    flat = HashingNearestNeighbors(ITQ(32, random_state=0), n_neighbors=8, n_candidates=60)
    multi = HashingNearestNeighbors(
        ITQ(32, random_state=0), n_neighbors=8, n_candidates=60, index="multi-index"
    )
    flat.fit(X)
    multi.fit(X)
    assert multi.index_.n_tables_ > 0
    for a, b in zip(flat.kneighbors(X[:100]), multi.kneighbors(X[:100]), strict=True):
        np.testing.assert_array_equal(a, b)
    with pytest.raises(ValueError, match="index"):
        HashingNearestNeighbors(index="hnsw").fit(X)
