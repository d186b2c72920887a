"""Both label-propagation variants: iterations against their closed forms and peers."""

import numpy as np
import pytest
import scipy.sparse as sp
from sklearn.datasets import make_moons
from sklearn.neighbors import NearestNeighbors
from sklearn.semi_supervised import LabelPropagation as SkLabelPropagation

from npml.semi_supervised import (
    LabelPropagation,
    knn_graph,
    make_propagation_workload,
    rbf_graph,
    resolve_knn_algorithm,
    sparse_exact_cost,
)
from npml.semi_supervised._solvers import HAVE_NUMBA


def _two_gaussians(rng, n=60):
    X = rng.normal(size=(n, 2))
    X[: n // 2] += 2.0
    y = np.full(n, -1)
    y[[0, 1, 2]] = 0
    y[[n - 3, n - 2]] = 1
    return X, y


def _dense_closed_forms(X, y, gamma):
    W = rbf_graph(X, gamma)
    L, U = y >= 0, y < 0
    YL = np.eye(2)[y[L]]
    d = W.sum(1)
    A = np.linalg.solve(np.diag(d[U]) - W[np.ix_(U, U)], W[np.ix_(U, L)])
    PT = (W / d[:, None]).T
    s = PT[U].sum(1)
    return {
        ("zhu", False): A @ YL,
        ("zhu", True): A @ YL,
        ("zhu-ghahramani", False): np.diag(d[U]) @ A @ np.diag(1 / d[L]) @ YL,
        ("zhu-ghahramani", True): np.linalg.solve(
            np.diag(s) - PT[np.ix_(U, U)], PT[np.ix_(U, L)] @ YL
        ),
    }, U


@pytest.mark.parametrize("variant", ["zhu", "zhu-ghahramani"])
@pytest.mark.parametrize("normalize", [False, True])
def test_closed_form_and_iteration_agree_with_the_dense_solution(rng, variant, normalize):
    X, y = _two_gaussians(rng)
    ref, U = _dense_closed_forms(X, y, gamma=1.0)
    expected = ref[(variant, normalize)]
    expected = expected / expected.sum(1, keepdims=True)
    for method in ("closed-form", "iterative"):
        lp = LabelPropagation(
            "rbf",
            gamma=1.0,
            variant=variant,
            normalize=normalize,
            method=method,
            max_iter=100000,
            tol=1e-13,
        ).fit(X, y)
        np.testing.assert_allclose(lp.label_distributions_[U], expected, atol=1e-9)


def test_normalisation_changes_the_zhu_ghahramani_labels_but_not_zhu(rng):
    X, y = _two_gaussians(rng)
    ref, _ = _dense_closed_forms(X, y, gamma=1.0)
    np.testing.assert_allclose(ref[("zhu", False)], ref[("zhu", True)])
    a = ref[("zhu-ghahramani", False)].argmax(1)
    b = ref[("zhu-ghahramani", True)].argmax(1)
    assert (a != b).any()  # the parenthesised step matters for T = P^T


def test_zhu_matches_scikit_learn_on_the_same_graph(rng):
    X, y = make_moons(150, noise=0.1, random_state=0)
    y_part = np.full(150, -1)
    y_part[::15] = y[::15]
    W = knn_graph(X, 8, weights="rbf").toarray()

    def kernel(A, B):
        return W if A.shape == B.shape and np.array_equal(A, B) else rbf_graph(A, 1.0, B)

    ours = LabelPropagation(kernel, variant="zhu").fit(X, y_part)
    theirs = SkLabelPropagation(kernel=kernel, max_iter=100000, tol=1e-12).fit(X, y_part)
    np.testing.assert_allclose(ours.label_distributions_, theirs.label_distributions_, atol=1e-6)


def test_unreachable_components_are_unknown_not_class_zero():
    X = np.array([[0.0], [0.1], [0.2], [10.0], [10.1]])
    y = np.array([1, -1, 0, -1, -1])
    lp = LabelPropagation(n_neighbors=1).fit(X, y)
    assert lp.transduction_.tolist()[3:] == [-1, -1]
    np.testing.assert_array_equal(lp.label_distributions_[3:], 0.0)
    assert lp.transduction_[0] == 1 and lp.transduction_[2] == 0


def test_knn_graph_is_symmetric_sparse_without_self_loops(rng):
    X = rng.normal(size=(300, 5))
    X[10] = X[11]  # a duplicate must not become a self-loop
    W = knn_graph(X, 6)
    assert sp.issparse(W) and (W != W.T).nnz == 0 and W.diagonal().sum() == 0
    nn = NearestNeighbors(n_neighbors=7).fit(X).kneighbors(X, return_distance=False)
    for i in (0, 50, 299):
        assert set(nn[i][nn[i] != i][:6]) <= set(W[i].indices)


def test_class_mass_normalisation_and_moons_accuracy():
    X, y = make_moons(400, noise=0.08, random_state=1)
    y_part = np.full(400, -1)
    idx = np.concatenate([np.flatnonzero(y == 0)[:3], np.flatnonzero(y == 1)[:3]])
    y_part[idx] = y[idx]
    for cmn in (False, True):
        lp = LabelPropagation(n_neighbors=10, class_mass_normalization=cmn).fit(X, y_part)
        assert (lp.transduction_ == y).mean() > 0.95
        assert (lp.predict(X) == y).mean() > 0.95


def test_bad_input():
    X = np.zeros((5, 2))
    with pytest.raises(ValueError, match="no labelled sample"):
        LabelPropagation().fit(X, np.full(5, -1))
    with pytest.raises(ValueError, match="variant"):
        LabelPropagation(variant="other").fit(X, np.array([0, 1, -1, -1, -1]))


@pytest.mark.parametrize("variant", ["zhu", "zhu-ghahramani"])
def test_iterative_solver_path_matches_the_direct_one(rng, monkeypatch, variant):
    import npml.semi_supervised._label_propagation as mod

    X, y = make_moons(400, noise=0.1, random_state=2)
    y_part = np.full(400, -1)
    y_part[::20] = y[::20]
    direct = LabelPropagation(n_neighbors=8, variant=variant).fit(X, y_part)
    assert direct.n_iter_ == 1  # sparse LU
    monkeypatch.setattr(mod, "_DIRECT_MAX", 10)
    krylov = LabelPropagation(n_neighbors=8, variant=variant).fit(X, y_part)
    assert krylov.n_iter_ > 1
    # the default stopping rule (relative residual 1e-5): same labels, scores to ~1e-4
    np.testing.assert_array_equal(krylov.transduction_, direct.transduction_)
    np.testing.assert_allclose(krylov.label_distributions_, direct.label_distributions_, atol=1e-4)
    monkeypatch.setattr(mod, "_CG_RTOL", 1e-13)
    tight = LabelPropagation(n_neighbors=8, variant=variant).fit(X, y_part)
    np.testing.assert_allclose(tight.label_distributions_, direct.label_distributions_, atol=1e-9)


def _block_graph(rng):
    """Three components: labels of one class, of two classes, and none."""
    sizes = (25, 30, 10)
    blocks = []
    for m in sizes:
        B = rng.random((m, m)) * (rng.random((m, m)) < 0.4)
        B = np.triu(B, 1) + np.triu(B, 1).T
        B += np.diag(np.ones(m - 1), 1) + np.diag(np.ones(m - 1), -1)  # connected
        blocks.append(B)
    W = sp.block_diag(blocks).toarray()
    y = np.full(W.shape[0], -1)
    y[[0, 3, 7]] = 1  # component 0: class 1 only
    y[[25, 26]] = 0
    y[[40, 54]] = 2  # component 1: classes 0 and 2
    return W, y


@pytest.mark.parametrize("variant", ["zhu", "zhu-ghahramani"])
@pytest.mark.parametrize("normalize", [False, True])
def test_component_shortcut_matches_the_dense_solution(rng, monkeypatch, variant, normalize):
    import npml.semi_supervised._label_propagation as mod

    W, y = _block_graph(rng)
    n = W.shape[0]
    X = np.arange(n, dtype=float)[:, None]
    L = y >= 0
    U = ~L
    U[55:] = False  # the unlabelled component
    YL = (y[L][:, None] == np.array([0, 1, 2])[None, :]).astype(float)
    d = W.sum(1)
    P = W / d[:, None]
    T = P if variant == "zhu" else P.T
    diag = T[U].sum(1) if (variant == "zhu-ghahramani" and normalize) else np.ones(U.sum())
    ref = np.linalg.solve(np.diag(diag) - T[np.ix_(U, U)], T[np.ix_(U, L)] @ YL)
    ref /= ref.sum(1, keepdims=True)
    monkeypatch.setattr(mod, "_CG_RTOL", 1e-12)  # the exact answer, not the default stop
    for direct_max in (10**6, 5):  # sparse LU, then block CG
        monkeypatch.setattr(mod, "_DIRECT_MAX", direct_max)
        lp = LabelPropagation(lambda A, B: W, variant=variant, normalize=normalize).fit(X, y)
        np.testing.assert_allclose(lp.label_distributions_[U], ref, atol=1e-8)
        np.testing.assert_array_equal(lp.label_distributions_[55:], 0.0)
        assert (lp.transduction_[:25] == 1).all() and (lp.transduction_[55:] == -1).all()


def test_block_pcg_matches_a_direct_solve_and_reports_failure(rng):
    from scipy.sparse.linalg import spsolve
    from sklearn.exceptions import ConvergenceWarning

    from npml.semi_supervised._solvers import block_pcg

    X = rng.normal(size=(400, 3))
    W = knn_graph(X, 6, weights="rbf")
    d = np.asarray(W.sum(1)).ravel()
    A = (sp.diags(d * 1.01) - W).tocsr()  # a grounded Laplacian: SPD
    B = rng.normal(size=(400, 4))
    B[:, 2] = 0.0  # an all-zero column converges at once
    G, it = block_pcg(A, B, A.diagonal(), 1e-12, maxiter=2000)
    assert 0 < it < 2000
    np.testing.assert_allclose(G, spsolve(A.tocsc(), B), rtol=1e-8, atol=1e-10)
    with pytest.warns(ConvergenceWarning, match="max_iter=2"):
        _, it = block_pcg(A, B, A.diagonal(), 1e-12, maxiter=2)
    assert it == 2


def test_nn_descent_graph_is_close_to_the_exact_one(rng):
    pytest.importorskip("pynndescent")
    centres = rng.normal(scale=3.0, size=(5, 8))
    X = centres[rng.integers(0, 5, 3000)] + rng.normal(size=(3000, 8))
    exact = knn_graph(X, 10, weights="rbf", gamma=0.1)
    approx = knn_graph(X, 10, weights="rbf", gamma=0.1, algorithm="nn_descent", random_state=0)
    again = knn_graph(X, 10, weights="rbf", gamma=0.1, algorithm="nn_descent", random_state=0)
    assert (approx != again).nnz == 0  # reproducible under a seed
    assert (approx != approx.T).nnz == 0 and approx.diagonal().sum() == 0
    shared = exact.multiply(approx > 0)
    assert shared.nnz / exact.nnz > 0.9
    # every edge carries the exact float64 weight of its pair
    coo = approx.tocoo()
    np.testing.assert_allclose(
        coo.data, np.exp(-0.1 * ((X[coo.row] - X[coo.col]) ** 2).sum(1)), rtol=1e-12
    )
    with pytest.raises(ValueError, match="algorithm="):
        knn_graph(X, 10, algorithm="annoy")


def test_label_propagation_with_nn_descent_matches_the_exact_graph():
    pytest.importorskip("pynndescent")
    X, y = make_moons(2000, noise=0.08, random_state=3)
    y_part = np.full(2000, -1)
    y_part[::100] = y[::100]
    exact = LabelPropagation(n_neighbors=10).fit(X, y_part)
    approx = LabelPropagation(n_neighbors=10, knn_algorithm="nn_descent", random_state=0).fit(
        X, y_part
    )
    assert (approx.transduction_ == exact.transduction_).mean() > 0.99
    assert (approx.transduction_ == y).mean() > 0.97


# ---------------------------------------------------------------- issue 10 §2 / issue 13
def _blobs_partial(n, seed=0, frac=0.02):
    from sklearn.datasets import make_blobs

    X, y = make_blobs(n, n_features=10, centers=10, cluster_std=3.0, random_state=seed)
    lab = np.random.default_rng(seed).random(n) < frac
    y_part = np.where(lab, y, -1)
    return X, y, y_part


def test_conjugate_gradients_stay_few_on_overlapping_classes(monkeypatch):
    # Overlapping blobs (the case where propagation used to cost twice the graph): CG on the
    # 10-class system needs a bounded number of iterations and gives the LU's labels.
    import npml.semi_supervised._label_propagation as mod

    X, _, y_part = _blobs_partial(4000)
    direct = LabelPropagation(n_neighbors=10).fit(X, y_part)
    monkeypatch.setattr(mod, "_DIRECT_MAX", 10)
    krylov = LabelPropagation(n_neighbors=10).fit(X, y_part)
    assert 0 < krylov.n_iter_ <= 150
    assert (krylov.transduction_ == direct.transduction_).mean() > 0.999


def test_callable_kernel_returning_float32(rng):
    X, y = _two_gaussians(rng)

    def k64(A, B):
        return rbf_graph(A, 1.0, B)

    def k32(A, B):
        return rbf_graph(A, 1.0, B).astype(np.float32)

    for method in ("closed-form", "iterative"):
        a = LabelPropagation(k64, method=method).fit(X, y)
        b = LabelPropagation(k32, method=method).fit(X, y)
        np.testing.assert_allclose(b.label_distributions_, a.label_distributions_, atol=1e-5)
        assert b.label_distributions_.dtype == np.float64
        np.testing.assert_array_equal(b.predict(X), a.predict(X))


def test_iterative_method_warns_at_max_iter(rng):
    from sklearn.exceptions import ConvergenceWarning

    X, y = _two_gaussians(rng)
    with pytest.warns(ConvergenceWarning, match="max_iter=3"):
        lp = LabelPropagation("rbf", gamma=1.0, method="iterative", max_iter=3).fit(X, y)
    assert lp.n_iter_ == 3
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error", ConvergenceWarning)
        LabelPropagation("rbf", gamma=1.0, method="iterative", max_iter=100000).fit(X, y)


def test_conjugate_gradients_warn_at_max_iter(monkeypatch):
    from sklearn.exceptions import ConvergenceWarning

    import npml.semi_supervised._label_propagation as mod

    X, _, y_part = _blobs_partial(600)
    monkeypatch.setattr(mod, "_DIRECT_MAX", 10)
    with pytest.warns(ConvergenceWarning, match="max_iter=2"):
        lp = LabelPropagation(n_neighbors=10, max_iter=2).fit(X, y_part)
    assert lp.n_iter_ == 2


def test_sparse_input_gives_the_dense_result(rng):
    X, y = make_moons(300, noise=0.08, random_state=4)
    X = np.hstack([X, np.zeros((300, 3))])  # sparse-friendly: some all-zero columns
    y_part = np.full(300, -1)
    y_part[::30] = y[::30]
    dense = LabelPropagation(n_neighbors=8).fit(X, y_part)
    for fmt in (sp.csr_matrix, sp.csc_matrix):
        sparse = LabelPropagation(n_neighbors=8).fit(fmt(X), y_part)
        np.testing.assert_allclose(
            sparse.label_distributions_, dense.label_distributions_, atol=1e-10
        )
        X_new = X[:40] + 0.01
        np.testing.assert_allclose(sparse.predict_proba(fmt(X_new)), dense.predict_proba(X_new))
    # the k-NN graph of sparse rows equals the dense one
    assert (knn_graph(sp.csr_matrix(X), 8) != knn_graph(X, 8)).nnz == 0


def test_sparse_text_like_data_propagates():
    # tf-idf-like rows: two topics over a 500-word vocabulary, 5% labels
    r = np.random.default_rng(7)
    n, V = 600, 500
    topic = np.repeat([0, 1], n // 2)
    probs = np.full((2, V), 0.2 / V)
    probs[0, :250] += 0.8 / 250
    probs[1, 250:] += 0.8 / 250
    rows, cols = [], []
    for i in range(n):
        words = r.choice(V, size=20, p=probs[topic[i]])
        rows += [i] * 20
        cols += words.tolist()
    X = sp.csr_matrix((np.ones(len(rows)), (rows, cols)), shape=(n, V))
    X.sum_duplicates()
    from sklearn.preprocessing import normalize

    X = normalize(X)
    y_part = np.where(r.random(n) < 0.05, topic, -1)
    y_part[[0, n - 1]] = topic[[0, n - 1]]
    lp = LabelPropagation(n_neighbors=10).fit(X, y_part)
    assert (lp.transduction_ == topic).mean() > 0.95


def test_predict_uses_the_index_built_in_fit(rng, monkeypatch):
    from scipy.spatial import cKDTree
    from sklearn.neighbors import NearestNeighbors

    import npml.semi_supervised._label_propagation as lp_module

    X, y = make_moons(200, noise=0.05, random_state=0)
    y_part = np.full(200, -1)
    y_part[::20] = y[::20]
    lp = LabelPropagation(n_neighbors=5).fit(X, y_part)
    assert isinstance(lp.nn_index_, cKDTree)  # dense, few features
    index = lp.nn_index_

    def no_refit(*args, **kwargs):
        raise AssertionError("predict_proba must not build a neighbour index")

    monkeypatch.setattr(NearestNeighbors, "fit", no_refit)
    monkeypatch.setattr(lp_module, "cKDTree", no_refit)
    P1 = lp.predict_proba(X[:30] + 0.01)
    P2 = lp.predict_proba(X[:30] + 0.01)
    assert lp.nn_index_ is index
    np.testing.assert_array_equal(P1, P2)
    # the same sum over the k nearest training points, by brute force
    d = ((X[:30, None, :] + 0.01 - X[None, :, :]) ** 2).sum(-1)
    ind = np.argsort(d, 1)[:, :5]
    ref = lp.label_distributions_[ind].sum(1)
    np.testing.assert_allclose(P1, ref / ref.sum(1, keepdims=True))


def test_callable_kernel_at_predict_time_follows_scikit_learn():
    X, y = make_moons(150, noise=0.1, random_state=0)
    y_part = np.full(150, -1)
    y_part[::15] = y[::15]
    X_new = np.random.default_rng(1).uniform(-1, 2, size=(17, 2))
    calls = []

    def kernel(A, B):
        calls.append((A.shape[0], B.shape[0]))
        return (
            rbf_graph(A, 2.0, B)
            if A.shape != B.shape or not np.array_equal(A, B)
            else (rbf_graph(A, 2.0))
        )

    ours = LabelPropagation(kernel).fit(X, y_part)
    calls.clear()
    P = ours.predict_proba(X_new)
    assert calls == [(150, 17)]  # kernel(X_train, X_new), then transposed
    theirs = SkLabelPropagation(kernel=kernel, max_iter=100000, tol=1e-12).fit(X, y_part)
    np.testing.assert_allclose(P, theirs.predict_proba(X_new), atol=1e-6)


def test_auto_picks_an_approximate_search_above_the_measured_size(monkeypatch):
    pytest.importorskip("pynndescent")
    import npml.semi_supervised._graphs as graphs

    one = "rp_forest" if graphs.HAVE_NUMBA else "nn_descent"
    assert graphs.resolve_knn_algorithm("auto", 10**5, 10) == one
    assert graphs.resolve_knn_algorithm("auto", 10**5, 10, n_jobs=2) == "nn_descent"
    assert graphs.resolve_knn_algorithm("auto", 10**5, 2) == "exact"  # low-D: the tree
    assert graphs.resolve_knn_algorithm("auto", 1000, 50) == "exact"
    with pytest.raises(ValueError, match="n_jobs"):
        graphs.resolve_knn_algorithm("auto", 10**5, 10, n_jobs=0)
    X, _, _ = _blobs_partial(1500)
    monkeypatch.setattr(graphs, "NN_DESCENT_MIN_SAMPLES", 1000)
    auto = knn_graph(X, 10, algorithm="auto", random_state=3)
    same = knn_graph(X, 10, algorithm=one, random_state=3)
    assert (auto != same).nnz == 0


def test_n_jobs_gives_the_same_graph_and_model():
    X, _, y_part = _blobs_partial(1200)
    W1 = knn_graph(X, 10, n_jobs=1)
    W2 = knn_graph(X, 10, n_jobs=2)
    assert (W1 != W2).nnz == 0
    a = LabelPropagation(n_neighbors=10, n_jobs=1).fit(X, y_part)
    b = LabelPropagation(n_neighbors=10, n_jobs=-1).fit(X, y_part)
    np.testing.assert_array_equal(a.transduction_, b.transduction_)
    with pytest.raises(ValueError, match="n_jobs"):
        LabelPropagation(n_jobs=0).fit(X, y_part)


def test_failed_fit_leaves_the_model_as_it_was(rng):
    X, y = _two_gaussians(rng)
    lp = LabelPropagation("rbf", gamma=1.0).fit(X, y)
    before = lp.label_distributions_.copy()

    def bad_kernel(A, B):
        return np.full((A.shape[0], B.shape[0]), np.nan)

    lp.set_params(kernel=bad_kernel)
    with pytest.raises(ValueError, match="NaN"):
        lp.fit(X, y)
    np.testing.assert_array_equal(lp.label_distributions_, before)


def test_auto_uses_an_approximate_search_for_large_sparse_input():
    pytest.importorskip("pynndescent")
    import npml.semi_supervised._graphs as graphs

    large = "rp_forest" if graphs.HAVE_NUMBA else "nn_descent"
    assert graphs.resolve_knn_algorithm("auto", 20_000, 2000, sparse=True) == large
    assert graphs.resolve_knn_algorithm("auto", 5_000, 2000, sparse=True) == "exact"
    assert graphs.resolve_knn_algorithm("auto", 10**5, 10) == large
    assert graphs.resolve_knn_algorithm("kd_tree", 10**6, 3) == "kd_tree"


# ---------------------------------------------------------------- exact sparse search, CG
def _sparse_rows_with_duplicates(rng, n=400, d=300):
    X = sp.random(n, d, density=0.03, random_state=np.random.RandomState(0), format="csr")
    X = X.toarray()
    X[10:20] = X[5]  # a block of duplicates: ties at distance 0
    X[30] = 0.0  # an empty row
    X[40:45, :] = 0.0
    X[40:45, :3] = 1.0  # identical rows sharing columns with nobody else
    return sp.csr_matrix(X)


@pytest.mark.parametrize("n_jobs", [1, 2])
def test_sparse_exact_search_matches_brute_force(rng, n_jobs):
    from npml.semi_supervised._graphs import HAVE_NUMBA, _sparse_exact_knn

    if not HAVE_NUMBA:
        pytest.skip("the inverted-index search needs numba")
    X = _sparse_rows_with_duplicates(rng)
    D = X.toarray()
    true_d2 = ((D[:, None, :] - D[None, :, :]) ** 2).sum(-1)
    k = 8
    ind, d2 = _sparse_exact_knn(X, k, n_jobs)
    # the k smallest distances of every row (index sets differ only within ties)
    np.testing.assert_allclose(d2, np.sort(true_d2, 1)[:, :k], atol=1e-12)
    np.testing.assert_allclose(np.take_along_axis(true_d2, ind, 1), d2, atol=1e-12)
    assert (np.diff(d2, axis=1) >= -1e-12).all()
    for i in range(X.shape[0]):
        assert np.unique(ind[i]).size == k


def test_sparse_knn_graph_equals_the_brute_force_graph():
    X, _, _ = make_propagation_workload("text", 1500, random_state=4)
    exact = knn_graph(X, 10, weights="rbf", gamma=1.0)  # auto: inverted index (with numba)
    brute = knn_graph(X, 10, weights="rbf", gamma=1.0, algorithm="brute")  # scikit-learn
    assert ((exact > 0) != (brute > 0)).nnz == 0
    np.testing.assert_allclose(exact.toarray(), brute.toarray(), atol=1e-12)
    assert (knn_graph(X, 10) != (brute > 0)).nnz == 0


def test_sparse_auto_rule_follows_the_exact_cost():
    pytest.importorskip("pynndescent")
    import npml.semi_supervised._graphs as graphs

    X, _, _ = make_propagation_workload("text", 2000, random_state=0)
    cost = sparse_exact_cost(X)
    df = np.bincount(X.indices, minlength=X.shape[1]).astype(float)
    assert cost == pytest.approx((df**2).sum() / 2000 + 2000)
    if graphs.HAVE_NUMBA:
        limit = graphs.SPARSE_EXACT_MAX_COST
        assert resolve_knn_algorithm("auto", 10**5, 2000, sparse=True, exact_cost=limit) == (
            "exact"
        )
        assert resolve_knn_algorithm("auto", 50, 2000, sparse=True, exact_cost=2 * limit) == (
            "rp_forest"
        )


def test_block_pcg_paths_agree_on_an_ill_conditioned_system(rng):
    # duplicates (huge degree ratios) and weakly linked clusters; the renumbered compiled
    # path, the numpy path and a direct solve must agree
    from scipy.sparse.linalg import spsolve

    from npml.semi_supervised._solvers import HAVE_NUMBA, block_pcg

    X = np.vstack([rng.normal(size=(3000, 3)), rng.normal(size=(3000, 3)) + 6.0])
    X[100:400] = X[100]  # 300 duplicates
    W = knn_graph(X, 8, weights="rbf", gamma=0.5)
    W = W + sp.csr_matrix(([1e-6, 1e-6], ([0, 3500], [3500, 0])), shape=W.shape)  # weak link
    d = np.asarray(W.sum(1)).ravel()
    ground = np.zeros(W.shape[0])
    ground[rng.choice(W.shape[0], 30, replace=False)] = d.mean()  # labelled neighbours
    A = (sp.diags(d + ground) - W).tocsr()
    B = rng.random((W.shape[0], 3))
    ref = spsolve(A.tocsc(), B)
    variants = [(False, False), (True, False)] + ([(False, True), (True, True)] * HAVE_NUMBA)
    for reorder, compiled in variants:
        G, it = block_pcg(A, B, A.diagonal(), 1e-11, 5000, reorder=reorder, compiled=compiled)
        assert 0 < it < 5000
        np.testing.assert_allclose(G, ref, rtol=1e-6, atol=1e-9)
    if HAVE_NUMBA:  # SSOR (Eisenstat) on the off-diagonal form, 1, 3 and 5 (two chunks) columns
        Woff = (sp.diags(A.diagonal()) - A).tocsr()
        Woff.eliminate_zeros()
        jacobi_its = block_pcg(A, B, A.diagonal(), 1e-11, 5000, preconditioner="jacobi")[1]
        for cols in (slice(0, 1), slice(0, 3), slice(None)):
            Bc = np.hstack([B, B[:, :2]])[:, cols]
            refc = np.hstack([ref, ref[:, :2]])[:, cols]
            G, it = block_pcg(
                Woff, Bc, A.diagonal(), 1e-11, 5000, off_diagonal=True, preconditioner="ssor"
            )
            assert 0 < it < jacobi_its  # fewer iterations than Jacobi on the same system
            np.testing.assert_allclose(G, refc, rtol=1e-6, atol=1e-9)


@pytest.mark.skipif(not HAVE_NUMBA, reason="the SSOR sweeps are compiled (numba)")
@pytest.mark.parametrize("m", [1, 2, 4])
def test_ssor_pcg_on_a_connectivity_graph_meets_the_true_residual(rng, m):
    # 0/1 weights take the weight-free sweeps; the true residual |b - A x| must meet rtol
    # (CG stops on the split residual C^-1 r, then checks r itself)
    from npml.semi_supervised._ssor import ssor_pcg

    X = rng.normal(size=(2000, 2))
    W = knn_graph(X, 6)  # connectivity: all weights one
    assert np.all(W.data == 1.0)
    W.sort_indices()
    d = np.asarray(W.sum(1)).ravel()
    d[rng.choice(2000, 20, replace=False)] += 3.0  # grounded: SPD
    B = rng.random((2000, m))
    B[:, 0] = 0.0  # a zero column stays zero
    for rtol in (1e-4, 1e-9):
        G, rnorm, _ = ssor_pcg(W, B, d, rtol, 5000)
        res = np.linalg.norm(B - (d[:, None] * G - W @ G), axis=0)
        np.testing.assert_allclose(res, rnorm, rtol=1e-6, atol=1e-12)
        assert (res <= rtol * np.linalg.norm(B, axis=0) + 1e-300).all()
        np.testing.assert_array_equal(G[:, 0], 0.0)
    Wt = W.copy()
    Wt.data = Wt.data * 1.0000001  # the weighted sweeps: same solution up to that change
    G2, _, _ = ssor_pcg(Wt, B, d, 1e-9, 5000)
    np.testing.assert_allclose(G2, G, rtol=1e-4, atol=1e-8)
    with pytest.raises(ValueError, match="preconditioner"):
        from npml.semi_supervised._solvers import block_pcg

        block_pcg(W, B, d, 1e-6, 100, preconditioner="sor")


def _check_knn_graph_against_brute_force(X, W, k):
    """Tie-robust oracle of the symmetric k-NN graph ``max(W0, W0^T)``.

    With ties the neighbour *sets* are not unique, so check what is: the k smallest
    distances of every row of W are the brute-force k smallest (the point's own k-NN are
    in its row, and a reverse neighbour closer than the k-th would be one of them), and
    every other entry (i, j) of row i is a reverse edge: j's k-th distance reaches i.
    """
    D = X.toarray() if sp.issparse(X) else X
    nn = NearestNeighbors(n_neighbors=k + 1, algorithm="brute").fit(D)
    dist, _ = nn.kneighbors(D)
    true = np.sqrt(np.maximum(((D[:, None, :] - D[None, :, :]) ** 2).sum(-1), 0.0))
    np.fill_diagonal(true, np.inf)  # a duplicate point is a neighbour, the point itself not
    kth = np.sort(true, 1)[:, k - 1]
    assert (W != W.T).nnz == 0 and W.diagonal().sum() == 0
    np.testing.assert_array_equal(W.data, 1.0)
    for i in range(D.shape[0]):
        cols = W[i].indices
        d_row = np.sort(true[i, cols])
        np.testing.assert_allclose(d_row[:k], dist[i, 1:], atol=1e-9)  # self dropped
        extra = cols[true[i, cols] > kth[i] + 1e-9]
        assert (true[i, extra] <= kth[extra] + 1e-9).all()


@pytest.mark.parametrize("n_jobs", [1, 2])
@pytest.mark.parametrize("kind", ["dense-kd", "dense-wide", "sparse"])
def test_exact_knn_graph_paths_match_brute_force_with_duplicates_and_ties(rng, kind, n_jobs):
    # integer grid coordinates: many exactly tied distances, plus duplicated rows
    if kind == "dense-kd":  # cKDTree (up to 16 features)
        X = rng.integers(0, 4, size=(240, 3)).astype(float)
    elif kind == "dense-wide":  # scikit-learn's blocked brute force (> 16 features)
        X = rng.integers(0, 2, size=(240, 20)).astype(float)
    else:  # the inverted-index scan (with numba), else scikit-learn's sparse brute force
        X = (rng.integers(0, 3, size=(240, 30)) * (rng.random((240, 30)) < 0.2)).astype(float)
    X[5] = X[6]
    X[7] = X[6]
    if kind == "sparse":
        X = sp.csr_matrix(X)
    k = 6
    W = knn_graph(X, k, algorithm="auto", n_jobs=n_jobs)
    assert resolve_knn_algorithm("auto", 240, X.shape[1], sparse=sp.issparse(X)) == "exact"
    _check_knn_graph_against_brute_force(X, W, k)


def test_conjugate_gradients_with_many_classes_match_the_direct_solve(monkeypatch):
    # T = P solves one column fewer by CG (the rows sum to one): check 10 classes and 2
    import npml.semi_supervised._label_propagation as mod

    for kind, n_classes in (("blobs", 10), ("moons-10d", 2)):
        X, _, y_part = make_propagation_workload(kind, 1500, label_fraction=0.03, random_state=3)
        direct = LabelPropagation(n_neighbors=8).fit(X, y_part)
        monkeypatch.setattr(mod, "_DIRECT_MAX", 10)
        monkeypatch.setattr(mod, "_CG_RTOL", 1e-12)
        krylov = LabelPropagation(n_neighbors=8).fit(X, y_part)
        monkeypatch.undo()
        assert krylov.n_iter_ > 1 and direct.classes_.size == n_classes
        np.testing.assert_allclose(
            krylov.label_distributions_, direct.label_distributions_, atol=1e-9
        )
        np.testing.assert_allclose(krylov.label_distributions_.sum(1), 1.0, atol=1e-12)


def test_symmetric_knn_matrix_matches_a_dense_maximum(rng):
    from npml.semi_supervised._graphs import _symmetric_knn_matrix

    n, k = 300, 7
    cols = np.stack([rng.choice(np.delete(np.arange(n), i), k, replace=False) for i in range(n)])
    w = rng.random((n, k))
    D = np.zeros((n, n))
    D[np.repeat(np.arange(n), k), cols.ravel()] = w.ravel()
    cols0, w0 = cols.copy(), w.copy()
    W = _symmetric_knn_matrix(cols, w)
    assert W.has_sorted_indices and (W != W.T).nnz == 0
    np.testing.assert_array_equal(W.toarray(), np.maximum(D, D.T))
    np.testing.assert_array_equal(cols, cols0)  # the inputs are not sorted in place
    np.testing.assert_array_equal(w, w0)
