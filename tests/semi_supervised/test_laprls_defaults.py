"""LapRLS defaults on the classic demonstration, and the all-labelled objective."""

import warnings

import numpy as np
import pytest
from sklearn.datasets import make_moons
from sklearn.gaussian_process.kernels import RBF

from npml.semi_supervised import LaplacianRLS, knn_graph


def _one_label_per_class(y, rng):
    y_part = np.full(y.shape, -1)
    for c in (0, 1):
        i = rng.choice(np.flatnonzero(y == c))
        y_part[i] = c
    return y_part


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_defaults_solve_two_moons_from_one_label_per_class(seed):
    X, y = make_moons(400, noise=0.05, random_state=seed)
    rng = np.random.default_rng(100 + seed)
    pairs = [_one_label_per_class(y, rng) for _ in range(4)]
    # and the hardest places: the two tips and the two inner ends of the moons
    for pick in (np.argmin, np.argmax):
        y_part = np.full(400, -1)
        for c in (0, 1):
            idx = np.flatnonzero(y == c)
            i = idx[pick(X[idx, 0])]
            y_part[i] = c
        pairs.append(y_part)
    for y_part in pairs:
        model = LaplacianRLS().fit(X, y_part)
        assert (model.transduction_ == y).mean() == 1.0
        assert (model.predict(X) == y).mean() == 1.0


def _heat_knn_laplacian(X, k):
    """The unnormalised Laplacian of the symmetric heat-kernel k-NN graph, from scratch."""
    n = len(X)
    D2 = ((X[:, None, :] - X[None, :, :]) ** 2).sum(-1)
    np.fill_diagonal(D2, np.inf)
    nbr = np.argsort(D2, 1)[:, :k]
    mask = np.zeros((n, n), bool)
    mask[np.repeat(np.arange(n), k), nbr.ravel()] = True
    mask |= mask.T
    t = 1.0 / np.median(D2[np.arange(n)[:, None], nbr])
    W = np.where(mask, np.exp(-t * np.where(mask, D2, 0.0)), 0.0)
    return np.diag(W.sum(1)) - W


def test_all_labelled_objective_keeps_the_intrinsic_term(rng):
    X = rng.normal(size=(70, 2))
    y = (X[:, 0] + 0.3 * np.sin(3 * X[:, 1]) > 0).astype(int)
    kernel = RBF(0.7)
    gA, gI, k = 1e-2, 100.0, 6
    model = LaplacianRLS(kernel, gamma_ambient=gA, gamma_intrinsic=gI, n_neighbors=k).fit(X, y)
    # Belkin et al. (2006), eq. 35 with J = I, l = n: alpha = (K + gA n I + gI/n L K)^-1 Y
    n = len(X)
    K = kernel(X)
    L = _heat_knn_laplacian(X, k)
    np.testing.assert_allclose(
        L,
        knn_graph(X, k, weights="rbf").toarray() * -1
        + np.diag(knn_graph(X, k, weights="rbf").toarray().sum(1)),
        atol=1e-12,
    )
    Y = np.where(y == 1, 1.0, -1.0)
    alpha = np.linalg.solve(K + gA * n * np.eye(n) + gI * n / n**2 * L @ K, Y)
    np.testing.assert_allclose(model.dual_coef_[:, 0], alpha, rtol=1e-8, atol=1e-10)
    # the solution is a stationary point of the objective (an independent check of eq. 35)
    f = K @ alpha

    def objective(a):
        fa = K @ a
        return np.mean((Y - fa) ** 2) + gA * a @ K @ a + gI / n**2 * fa @ L @ fa

    e = np.eye(n)
    h = 1e-6
    grad = np.array([(objective(alpha + h * v) - objective(alpha - h * v)) / (2 * h) for v in e])
    assert np.abs(grad).max() < 1e-6 * max(1.0, np.abs(f).max())
    # gamma_I = 100 is not gamma_I = 0 when every point is labelled
    plain = LaplacianRLS(kernel, gamma_ambient=gA, gamma_intrinsic=0.0, n_neighbors=k).fit(X, y)
    assert np.abs(plain.dual_coef_ - model.dual_coef_).max() > 1e-3


def test_fit_targets_is_the_public_multi_column_fit(rng):
    X, y = make_moons(120, noise=0.1, random_state=0)
    y_part = np.full(120, -1)
    y_part[::12] = y[::12]
    lab = y_part >= 0
    T = np.zeros((120, 3))
    T[lab, 0] = np.where(y[lab] == 1, 1.0, -1.0)
    T[lab, 1] = -T[lab, 0]
    T[lab, 2] = rng.normal(size=lab.sum())
    multi = LaplacianRLS().fit_targets(X, T, lab)
    assert multi.decision_function(X).shape == (120, 3)
    assert not hasattr(multi, "classes_")
    single = LaplacianRLS().fit(X, y_part)
    np.testing.assert_allclose(multi.decision_function(X)[:, 0], single.decision_function(X))
    np.testing.assert_allclose(multi.decision_function(X)[:, 1], -single.decision_function(X))
    with pytest.raises(ValueError, match="labelled has no True"):
        LaplacianRLS().fit_targets(X, T, np.zeros(120, bool))
    with pytest.raises(ValueError, match="shape"):
        LaplacianRLS().fit_targets(X, T[:10], lab)
    with pytest.raises(ValueError, match="labelled must hold booleans"):
        LaplacianRLS().fit_targets(X, T, np.where(lab, "y", "n"))


def test_transduction_and_the_deprecated_alias():
    X, y = make_moons(200, noise=0.05, random_state=1)
    y_part = np.full(200, -1)
    idx = [*np.flatnonzero(y == 0)[:2], *np.flatnonzero(y == 1)[:2]]
    y_part[idx] = y[idx]
    model = LaplacianRLS().fit(X, y_part)
    np.testing.assert_array_equal(model.transduction_[idx], y[idx])
    unl = y_part == -1
    np.testing.assert_array_equal(model.transduction_[unl], model.predict(X[unl]))
    with pytest.warns(FutureWarning, match="X_train_"):
        np.testing.assert_array_equal(model.X_fit_, model.X_train_)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        model.X_train_
