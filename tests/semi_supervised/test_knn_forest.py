"""The random-projection forest search against brute force, on dense and sparse rows."""

import numpy as np
import pytest
import scipy.sparse as sp

from npml.semi_supervised import knn_graph, make_propagation_workload
from npml.semi_supervised._knn_forest import HAVE_NUMBA, forest_knn

pytestmark = pytest.mark.skipif(not HAVE_NUMBA, reason="the forest search needs numba")


def _brute(D, k):
    d2 = np.array([((D - row) ** 2).sum(1) for row in D])
    np.fill_diagonal(d2, np.inf)
    return np.sort(d2, 1)[:, :k], d2


def _recall(ind, D, k):
    true_d2, d2 = _brute(D, k)
    # a found neighbour counts if it is within the k-th exact distance (ties count)
    found = np.take_along_axis(d2, ind, 1)
    return float(np.mean(found <= true_d2[:, -1:] + 1e-12))


def test_one_leaf_holding_every_row_is_the_exact_search():
    rng = np.random.RandomState(0)
    X = rng.normal(size=(120, 5))
    ind, d2, _ = forest_knn(X, 7, n_trees=1, leaf_size=200, max_iter=0, random_state=0)
    true_d2, full = _brute(X, 7)
    np.testing.assert_allclose(d2, true_d2, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(np.take_along_axis(full, ind, 1), d2, rtol=1e-12)
    assert (ind != np.arange(120)[:, None]).all()


@pytest.mark.parametrize("kind", ["blobs", "moons-10d", "swiss-roll"])
def test_recall_on_dense_workloads(kind):
    X, _, _ = make_propagation_workload(kind, 3000, random_state=2)
    ind, d2, rounds = forest_knn(X, 10, random_state=0)
    assert rounds >= 1
    assert _recall(ind, X, 10) > 0.9
    # reported distances are the true ones, ascending, one entry per neighbour
    np.testing.assert_allclose(d2, ((X[:, None, :] - X[ind]) ** 2).sum(-1), rtol=1e-10)
    assert (np.diff(d2, axis=1) >= 0).all()
    assert all(np.unique(r).size == 10 for r in ind)


def test_sparse_rows_agree_with_their_dense_copy():
    X, y, _ = make_propagation_workload("text", 1500, random_state=3)
    ind, d2, _ = forest_knn(X, 10, random_state=0)
    D = X.toarray()
    np.testing.assert_allclose(
        d2, np.array([((D[ind[i]] - D[i]) ** 2).sum(1) for i in range(len(D))]), atol=1e-12
    )
    assert _recall(ind, D, 10) > 0.5
    # the neighbours are of the row's own topic about as often as the exact ones
    _, full = _brute(D, 10)
    exact = np.argsort(full, 1)[:, :10]
    assert np.mean(y[ind] == y[:, None]) > np.mean(y[exact] == y[:, None]) - 0.02


def test_duplicates_and_a_degenerate_cloud():
    rng = np.random.RandomState(1)
    X = np.repeat(rng.normal(size=(30, 3)), 20, axis=0)  # 20 copies of each of 30 points
    ind, d2, _ = forest_knn(X, 5, random_state=0)
    assert (ind != np.arange(600)[:, None]).all()
    np.testing.assert_array_equal(d2, 0.0)  # each point's copies are at distance 0
    same = np.zeros((600, 3))  # every row identical: splits are degenerate
    ind, d2, _ = forest_knn(same, 4, random_state=0)
    np.testing.assert_array_equal(d2, 0.0)
    assert all(np.unique(r).size == 4 for r in ind)


def test_far_from_the_origin_and_seeded():
    rng = np.random.RandomState(2)
    X = rng.normal(size=(800, 4)) * 1e-3 + 1e6  # no cancellation in the dense distances
    ind, d2, _ = forest_knn(X, 6, random_state=5)
    assert _recall(ind, X, 6) > 0.9
    again = forest_knn(X, 6, random_state=5)
    np.testing.assert_array_equal(ind, again[0])
    np.testing.assert_array_equal(d2, again[1])


def test_knn_graph_with_the_forest_is_symmetric_and_close_to_exact():
    X, _, _ = make_propagation_workload("mixture", 2000, random_state=1)
    W = knn_graph(X, 10, algorithm="rp_forest", random_state=0)
    E = knn_graph(X, 10, algorithm="kd_tree")
    assert (W != W.T).nnz == 0 and W.diagonal().sum() == 0
    assert W.multiply(E).nnz / E.nnz > 0.9
    Ws = knn_graph(sp.csr_matrix(X), 10, algorithm="rp_forest", random_state=0)
    assert (Ws != Ws.T).nnz == 0


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"n_neighbors": 0}, "n_neighbors"),
        ({"n_neighbors": 50}, "n_neighbors"),
        ({"n_neighbors": 3, "n_trees": -1}, "n_trees"),
        ({"n_neighbors": 3, "leaf_size": 1}, "leaf_size"),
        ({"n_neighbors": 3, "max_iter": -2}, "max_iter"),
        ({"n_neighbors": 3, "delta": -0.1}, "delta"),
    ],
)
def test_bad_arguments_are_named(kwargs, match):
    X = np.random.RandomState(0).normal(size=(50, 3))
    with pytest.raises(ValueError, match=match):
        forest_knn(X, **kwargs)


@pytest.mark.parametrize("sparse", [False, True])
def test_incremental_exploration_stops_at_a_fixed_point_of_neighbours_neighbours(sparse):
    # The exploration skips paths p -> j -> q of two edges that were both there a round
    # earlier.  If that skipping were wrong, a run stopped by "nothing changed" could
    # leave a neighbour's neighbour closer than a row's k-th neighbour: check none is.
    kind = "text" if sparse else "blobs"
    X, _, _ = make_propagation_workload(kind, 800, random_state=4)
    k = 6
    ind, d2, rounds = forest_knn(
        X, k, n_trees=1, leaf_size=8, max_iter=200, delta=0.0, random_state=1
    )
    assert rounds < 200  # it converged
    D = X.toarray() if sparse else X
    _, full = _brute(D, k)
    for p in range(len(D)):
        nn2 = np.setdiff1d(ind[ind[p]].ravel(), np.append(ind[p], p))
        assert nn2.size == 0 or full[p, nn2].min() >= d2[p, -1] - 1e-12


def test_sparse_defaults_hold_on_a_wider_vocabulary_than_they_were_tuned_on():
    # 10,000 words and 20 topics (the defaults were chosen on 2,000 words and 10 topics):
    # neighbour distances are nearly uniform there, and a forest of 4 trees of 20 rows put
    # 89-90% of neighbours in the row's class against 94.5% for the exact graph.
    from npml.semi_supervised._graphs import _sparse_exact_knn
    from npml.semi_supervised._workloads import _text

    X, y = _text(4000, np.random.RandomState(7), n_topics=20, vocab=10_000)
    ind, _ = _sparse_exact_knn(X, 11, 1)
    exact = np.mean(y[ind[:, 1:]] == y[:, None])
    for seed in range(2):
        found, _, _ = forest_knn(X, 10, random_state=seed)
        assert np.mean(y[found] == y[:, None]) > exact - 0.01
