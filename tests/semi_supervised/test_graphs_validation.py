"""Bad input to the semi-supervised non-estimator API: clear errors naming the argument."""

import numpy as np
import pytest
import scipy.sparse as sp

from npml.semi_supervised import (
    affinity_matrix,
    class_similarity,
    epsilon_graph,
    graph_laplacian,
    knn_graph,
    rbf_graph,
    spectral_code_matrix,
)


@pytest.fixture
def X(rng):
    return rng.normal(size=(50, 3))


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"weights": "rfb"}, r"weights='rfb'.*Did you mean 'rbf'"),
        ({"weights": None}, "weights"),
        ({"n_neighbors": 0}, "n_neighbors must be an integer in"),
        ({"n_neighbors": -3}, "n_neighbors"),
        ({"n_neighbors": 2.5}, "n_neighbors must be an integer"),
        ({"algorithm": "kdtree"}, r"algorithm='kdtree'.*Did you mean 'kd_tree'"),
        ({"gamma": 0.0}, "gamma must be a number in"),
        ({"gamma": np.nan}, "gamma must be a finite number"),
        ({"n_jobs": 0}, "n_jobs=0"),
    ],
)
def test_knn_graph_refuses_bad_options(X, kwargs, match):
    with pytest.raises(ValueError, match=match):
        knn_graph(X, **{"n_neighbors": 5, **kwargs})


@pytest.mark.parametrize("fn", [knn_graph, lambda X: epsilon_graph(X, 1.0), rbf_graph])
def test_graphs_refuse_non_finite_and_overflow_scale_data(X, fn):
    bad = X.copy()
    bad[3, 1] = np.nan
    with pytest.raises(ValueError, match="X contains NaN or infinity"):
        fn(bad)
    bad[3, 1] = np.inf
    with pytest.raises(ValueError, match="X contains NaN or infinity"):
        fn(bad)
    with pytest.raises(ValueError, match=r"magnitude .* rescale"):
        fn(X * 1e300)
    with pytest.raises(ValueError, match="X must be 2-D"):
        fn(X[:, 0])
    with pytest.raises(ValueError, match="X is empty"):
        fn(np.zeros((0, 3)))
    with pytest.raises(ValueError, match="X contains NaN"):
        fn(sp.csr_matrix(bad))


def test_large_but_safe_scale_gives_the_scaled_graph(X):
    # scale invariance of the connectivity graph where squares do not overflow
    assert (knn_graph(X * 1e100, 5) != knn_graph(X, 5)).nnz == 0


def test_other_graph_arguments(X):
    with pytest.raises(ValueError, match="radius must be a number in"):
        epsilon_graph(X, 0.0)
    with pytest.raises(ValueError, match="weights='heat'"):
        epsilon_graph(X, 1.0, weights="heat")
    with pytest.raises(ValueError, match="gamma must be a number"):
        rbf_graph(X, gamma=-1.0)
    with pytest.raises(ValueError, match="Y must have as many columns"):
        rbf_graph(X, 1.0, X[:, :2])
    with pytest.raises(ValueError, match="kernel='kn'"):
        affinity_matrix(X, "kn")
    with pytest.raises(ValueError, match="kernel must be"):
        affinity_matrix(X, 3)
    with pytest.raises(ValueError, match="must return a matrix of shape"):
        affinity_matrix(X, lambda A, B: np.ones((2, 2)))
    with pytest.raises(ValueError, match="negative, NaN or infinite"):
        affinity_matrix(X, lambda A, B: -np.ones((len(A), len(B))))


def test_graph_laplacian_refuses_bad_affinities(rng):
    W = rng.random((6, 6))
    W = W + W.T
    for bad, match in [
        (np.where(np.eye(6) > 0, np.nan, W), "W contains NaN"),
        (W[:, :5], "square"),
        (-W, "non-negative"),
        (W[0], "W must be 2-D"),
    ]:
        with pytest.raises(ValueError, match=match):
            graph_laplacian(bad)
    W_nan = sp.csr_matrix(W)
    W_nan.data[0] = np.nan
    with pytest.raises(ValueError, match="W contains NaN"):
        graph_laplacian(W_nan)
    with pytest.raises(ValueError, match="normalized must be True or False"):
        graph_laplacian(W, normalized="yes")
    # the good case against the definitions
    L = graph_laplacian(W, normalized=False)
    np.testing.assert_allclose(L, np.diag(W.sum(1)) - W)
    d = W.sum(1)
    np.testing.assert_allclose(
        graph_laplacian(sp.csr_matrix(W)), np.eye(6) - W / np.sqrt(np.outer(d, d))
    )


def test_class_similarity_and_code_matrix_arguments():
    X = np.array([[1.0, 0], [1.1, 0], [0, 1.0], [0, 1.2]])
    y = np.array([0, 0, 1, 1])
    with pytest.raises(ValueError, match=r"kind='x'"):
        class_similarity(X, y, np.array([0, 1]), kind="x")
    with pytest.raises(ValueError, match="same number of rows"):
        class_similarity(X, y[:3], np.array([0, 1]))
    with pytest.raises(ValueError, match=r"classes \[2\] do not occur"):
        class_similarity(X, y, np.array([0, 1, 2]))
    bad = X.copy()
    bad[0, 0] = np.inf
    with pytest.raises(ValueError, match="X contains NaN"):
        class_similarity(bad, y, np.array([0, 1]))
    with pytest.raises(ValueError, match="square"):
        spectral_code_matrix(np.ones((2, 3)))
    with pytest.raises(ValueError, match="A contains NaN"):
        spectral_code_matrix(np.full((3, 3), np.nan))
