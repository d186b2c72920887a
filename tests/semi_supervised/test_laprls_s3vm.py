"""LapRLS against kernel ridge; the linear S3VM against its objective and supervised SVM."""

import numpy as np
import pytest
import scipy.sparse as sp
from sklearn.datasets import make_moons
from sklearn.gaussian_process.kernels import RBF
from sklearn.kernel_ridge import KernelRidge

from npml.semi_supervised import LaplacianRLS, LinearS3VM
from npml.semi_supervised._s3vm import l2svm_objective


def _partial(y, per_class, rng):
    out = np.full(y.shape, -1)
    for c in np.unique(y):
        idx = rng.choice(np.flatnonzero(y == c), size=per_class, replace=False)
        out[idx] = y[idx]
    return out


def test_laprls_without_intrinsic_term_is_kernel_ridge(rng):
    X = rng.normal(size=(60, 3))
    y = (X[:, 0] > 0).astype(int)
    y_part = _partial(y, 10, rng)
    lab = y_part >= 0
    model = LaplacianRLS(RBF(1.5), gamma_ambient=0.05, gamma_intrinsic=0.0).fit(X, y_part)
    kr = KernelRidge(alpha=0.05 * lab.sum(), kernel=RBF(1.5)).fit(
        X[lab], np.where(y[lab] == 1, 1.0, -1.0)
    )
    np.testing.assert_allclose(model.decision_function(X), kr.predict(X), rtol=1e-8, atol=1e-10)
    np.testing.assert_allclose(model.dual_coef_[~lab], 0.0, atol=1e-12)


def test_laprls_uses_the_manifold_on_two_moons():
    X, y = make_moons(300, noise=0.05, random_state=0)
    y_part = _partial(y, 2, np.random.default_rng(0))
    sup = LaplacianRLS(RBF(0.5), gamma_ambient=1e-2, gamma_intrinsic=0.0).fit(X, y_part)
    semi = LaplacianRLS(RBF(0.5), gamma_ambient=1e-4, gamma_intrinsic=1e4, n_neighbors=8).fit(
        X, y_part
    )
    acc_sup, acc_semi = (sup.predict(X) == y).mean(), (semi.predict(X) == y).mean()
    assert acc_semi > 0.95 and acc_semi > acc_sup


def test_laprls_multiclass_one_vs_rest(rng):
    X = np.vstack([rng.normal(loc=c, size=(40, 2)) for c in ([0, 0], [5, 0], [0, 5])])
    y = np.repeat([3, 7, 9], 40)
    model = LaplacianRLS().fit(X, _partial(y, 5, rng))
    assert model.decision_function(X).shape == (120, 3)
    assert (model.predict(X) == y).mean() > 0.95


def test_s3vm_training_step_is_the_optimum_of_its_objective(rng):
    X = rng.normal(size=(50, 4))
    t = np.where(X[:, 0] + 0.3 * rng.normal(size=50) > 0, 1.0, -1.0)
    c = np.full(50, 0.01)
    from npml.semi_supervised._s3vm import _train

    wb = _train(X, t, c, 1e-2, np.zeros(5), 500)
    _, g = l2svm_objective(wb, X, t, c, 1e-2)
    assert np.abs(g).max() < 1e-6
    # the analytic gradient matches finite differences away from the optimum
    z = rng.normal(size=5)
    h = 1e-6
    fd = [
        (
            l2svm_objective(z + h * e, X, t, c, 1e-2)[0]
            - l2svm_objective(z - h * e, X, t, c, 1e-2)[0]
        )
        / (2 * h)
        for e in np.eye(5)
    ]
    np.testing.assert_allclose(l2svm_objective(z, X, t, c, 1e-2)[1], fd, rtol=1e-6, atol=1e-8)


def test_s3vm_finds_the_low_density_gap_and_keeps_the_balance(rng):
    # Two elongated clusters; the two labelled points per class sit so that the supervised
    # boundary is tilted, while the gap between the clusters is vertical.
    X = np.vstack(
        [
            rng.normal([-2, 0], [0.5, 2.0], size=(150, 2)),
            rng.normal([2, 0], [0.5, 2.0], size=(150, 2)),
        ]
    )
    y = np.repeat([0, 1], 150)
    y_part = np.full(300, -1)
    lo0, hi1 = np.argmin(X[:150, 1]), 150 + np.argmax(X[150:, 1])
    y_part[[lo0, 0, hi1, 151]] = y[[lo0, 0, hi1, 151]]
    sup = LinearS3VM(lambda_u=0.0).fit(X, y_part)
    semi = LinearS3VM(lambda_u=1.0).fit(X, y_part)
    acc_sup = (sup.predict(X) == y).mean()
    acc_semi = (semi.predict(X) == y).mean()
    assert acc_semi >= acc_sup and acc_semi > 0.95
    unl = y_part == -1
    assert abs((semi.transduction_[unl] == 1).mean() - 0.5) <= 1.0 / unl.sum() + 1e-12
    # sparse input gives the same model
    semi_sp = LinearS3VM(lambda_u=1.0).fit(sp.csr_matrix(X), y_part)
    np.testing.assert_allclose(semi_sp.coef_, semi.coef_, rtol=1e-6, atol=1e-8)


def test_bad_input():
    X = np.zeros((6, 2))
    for est in (LaplacianRLS(), LinearS3VM()):
        with pytest.raises(ValueError, match="no labelled"):
            est.fit(X, np.full(6, -1))
        with pytest.raises(ValueError, match="at least 2 classes"):
            est.fit(X, np.array([1, 1, -1, -1, -1, -1]))
