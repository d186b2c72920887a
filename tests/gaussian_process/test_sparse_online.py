"""SparseOnlineGPRegressor against the exact GP and its own invariants."""

import itertools
import pickle

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from sklearn.exceptions import NotFittedError
from sklearn.gaussian_process import GaussianProcessRegressor
from sklearn.gaussian_process import kernels as K

import npml.gaussian_process._sparse_online as sogp_module
from npml.gaussian_process import SparseOnlineGPRegressor
from npml.gaussian_process._fast_stream import HAVE_NUMBA
from npml.gaussian_process._numpy_loop import NumpyLoop


@pytest.fixture(params=["compiled", "numpy"])
def path(request):
    """Run a test through the compiled (numba) loop and through the numpy loop."""
    if request.param == "compiled" and not HAVE_NUMBA:
        pytest.skip("numba is not installed")
    return request.param


def _loop(kernel, path):
    """The compiled loop covers radial kernels only; others always run the numpy loop."""
    from npml.kernels import describe_kernel

    return path if describe_kernel(kernel).is_radial else "auto"


def _sinc(rng, n, noise=0.05):
    X = rng.uniform(-6, 6, size=(n, 1))
    return X, np.sinc(X[:, 0] / np.pi) + noise * rng.standard_normal(n)


@pytest.mark.parametrize(
    "kernel",
    [
        K.ConstantKernel(1.3) * K.RBF([0.9, 1.7]),
        K.Matern(1.2, nu=1.5) + K.ConstantKernel(0.5),
        K.RationalQuadratic(1.0, alpha=0.8) * K.DotProduct(0.3),
        K.PairwiseKernel(gamma=0.5, metric="laplacian"),  # no fast path: sklearn fallback
    ],
    ids=repr,
)
def test_reproduces_the_exact_gp_posterior(rng, kernel, path):
    X = rng.uniform(-3, 3, size=(30, 2))
    y = np.sin(X[:, 0]) * np.cos(X[:, 1]) + 0.1 * rng.standard_normal(30)
    exact = GaussianProcessRegressor(kernel, alpha=0.05, optimizer=None).fit(X, y)
    sogp = SparseOnlineGPRegressor(
        kernel, alpha=0.05, capacity=30, tol=0.0, loop=_loop(kernel, path)
    ).fit(X, y)
    assert sogp.n_basis_ == 30
    Xt = rng.uniform(-3, 3, size=(15, 2))
    m0, s0 = exact.predict(Xt, return_std=True)
    m1, s1 = sogp.predict(Xt, return_std=True)
    np.testing.assert_allclose(m1, m0, rtol=1e-8, atol=1e-10)
    np.testing.assert_allclose(s1, s0, rtol=1e-8, atol=1e-10)
    _, c0 = exact.predict(Xt, return_cov=True)
    _, c1 = sogp.predict(Xt, return_cov=True)
    np.testing.assert_allclose(c1, c0, rtol=1e-8, atol=1e-10)


def test_multi_target_shares_one_basis_and_matches_exact_gp(rng, path):
    X = rng.uniform(-2, 2, size=(25, 3))
    Y = np.stack([X.sum(1), np.sin(X[:, 0]), X[:, 1] * X[:, 2]], axis=1)
    kernel = K.RBF([1.0, 1.5, 0.8])
    exact = GaussianProcessRegressor(kernel, alpha=0.01, optimizer=None).fit(X, Y)
    sogp = SparseOnlineGPRegressor(kernel, alpha=0.01, capacity=100, tol=0.0, loop=path)
    sogp.fit(X, Y)
    Xt = rng.uniform(-2, 2, size=(6, 3))
    m0, s0 = exact.predict(Xt, return_std=True)
    m1, s1 = sogp.predict(Xt, return_std=True)
    assert m1.shape == (6, 3) and s1.shape == (6, 3) and sogp.alpha_.shape == (25, 3)
    np.testing.assert_allclose(m1, m0, rtol=1e-8, atol=1e-10)
    np.testing.assert_allclose(s1, s0, rtol=1e-8, atol=1e-10)
    # A single-column target predicts 1-D, like scikit-learn.
    assert SparseOnlineGPRegressor().fit(X, Y[:, :1]).predict(Xt).shape == (6,)


@pytest.mark.parametrize("capacity", [1, 5, 20])
def test_basis_never_exceeds_capacity_and_stays_consistent(rng, capacity, path):
    X, y = _sinc(rng, 400)
    gp = SparseOnlineGPRegressor(K.RBF(0.7), alpha=0.01, capacity=capacity, tol=1e-4, loop=path)
    for start in range(0, 400, 37):
        gp.partial_fit(X[start : start + 37], y[start : start + 37])
        assert gp.n_basis_ <= capacity
    B = gp.basis_vectors_
    assert B.shape == (gp.n_basis_, 1)
    np.testing.assert_allclose(gp.Q_, np.linalg.inv(K.RBF(0.7)(B)), rtol=1e-6, atol=1e-8)
    np.testing.assert_array_equal(gp.C_, gp.C_.T)
    assert gp.n_samples_seen_ == 400


def test_sparse_gp_tracks_sinc_close_to_the_exact_gp(rng):
    X, y = _sinc(rng, 600)
    kernel = K.ConstantKernel(1.0) * K.RBF(1.0)
    Xt = np.linspace(-6, 6, 200)[:, None]
    truth = np.sinc(Xt[:, 0] / np.pi)
    exact = GaussianProcessRegressor(kernel, alpha=0.05**2, optimizer=None).fit(X, y)
    sogp = SparseOnlineGPRegressor(kernel, alpha=0.05**2, capacity=20).fit(X, y)
    rmse_exact = np.sqrt(np.mean((exact.predict(Xt) - truth) ** 2))
    rmse_sparse = np.sqrt(np.mean((sogp.predict(Xt) - truth) ** 2))
    assert sogp.n_basis_ <= 20
    assert rmse_sparse < 0.03 and rmse_sparse < 2 * rmse_exact + 0.01


@pytest.mark.parametrize("loop", ["compiled", "numpy"])
@pytest.mark.parametrize("deletion", ["kl", "oldest"])
@settings(max_examples=25, deadline=None)
@given(cuts=st.lists(st.integers(1, 149), max_size=6, unique=True))
def test_any_batch_split_gives_the_same_model(loop, deletion, cuts):
    if loop == "compiled" and not HAVE_NUMBA:
        pytest.skip("numba is not installed")
    rng = np.random.default_rng(3)
    X, y = _sinc(rng, 150)
    kw = dict(kernel=K.RBF(0.8), alpha=0.01, capacity=12, tol=1e-3, deletion=deletion, loop=loop)
    one = SparseOnlineGPRegressor(**kw).fit(X, y)
    many = SparseOnlineGPRegressor(**kw)
    bounds = [0, *sorted(cuts), 150]
    for a, b in itertools.pairwise(bounds):
        many.partial_fit(X[a:b], y[a:b])
    Xt = np.linspace(-6, 6, 17)[:, None]
    np.testing.assert_array_equal(one.basis_vectors_, many.basis_vectors_)
    if loop == "compiled":
        np.testing.assert_array_equal(one.predict(Xt), many.predict(Xt))
    else:
        # The numpy loop re-triangularises the covariance factor at the end of each batch
        # (an LQ factorisation): the same posterior, rounded differently.
        np.testing.assert_allclose(one.predict(Xt), many.predict(Xt), rtol=1e-12, atol=1e-14)


@pytest.mark.skipif(not HAVE_NUMBA, reason="numba is not installed")
@pytest.mark.parametrize(
    "kernel",
    [
        K.ConstantKernel(1.3) * K.RBF([1.0, 2.0, 0.7]),
        K.Matern(1.5, nu=0.5),
        K.Matern(1.5, nu=1.5),
        K.Matern(1.5, nu=2.5) * K.ConstantKernel(0.7),
        K.Matern(1.5, nu=np.inf),
        K.RationalQuadratic(1.2, alpha=0.6),
    ],
    ids=repr,
)
@pytest.mark.parametrize("deletion", ["kl", "oldest"])
def test_compiled_loop_matches_the_numpy_loop(rng, kernel, deletion):
    X = rng.uniform(-3, 3, size=(800, 3))
    Y = np.stack([np.sin(X).sum(1), X[:, 0] * X[:, 1]], axis=1)
    Xt = rng.uniform(-3, 3, size=(40, 3))
    out = []
    for loop in ("compiled", "numpy"):
        gp = SparseOnlineGPRegressor(kernel, alpha=0.05, capacity=30, deletion=deletion, loop=loop)
        gp.fit(X, Y)
        out.append((gp.predict(Xt, return_std=True), np.sort(gp.basis_vectors_, axis=0)))
    (m0, s0), b0 = out[0]
    (m1, s1), b1 = out[1]
    np.testing.assert_array_equal(b0, b1)  # the same basis vectors were chosen
    np.testing.assert_allclose(m0, m1, rtol=1e-8, atol=1e-9)
    np.testing.assert_allclose(s0, s1, rtol=1e-8, atol=1e-9)


def test_pickle_round_trip_gives_identical_predictions(rng, tmp_path, path):
    X, y = _sinc(rng, 200)
    gp = SparseOnlineGPRegressor(K.Matern(1.0, nu=2.5), alpha=0.01, capacity=25, loop=path)
    gp.fit(X, y)
    file = tmp_path / "model.pkl"
    file.write_bytes(pickle.dumps(gp))
    back = pickle.loads(file.read_bytes())
    Xt = rng.uniform(-6, 6, size=(30, 1))
    for a, b in zip(
        gp.predict(Xt, return_std=True), back.predict(Xt, return_std=True), strict=True
    ):
        np.testing.assert_array_equal(a, b)
    # ...and it keeps learning identically.
    X2, y2 = _sinc(rng, 50)
    np.testing.assert_array_equal(
        gp.partial_fit(X2, y2).predict(Xt), back.partial_fit(X2, y2).predict(Xt)
    )


def test_long_iid_stream_stays_healthy(rng, path):
    # The benchmark runs the full million; the test runs a shorter stream at capacity 50
    # (shorter still through the slow numpy loop).
    n = 30_000 if path == "compiled" else 4_000
    X = rng.uniform(-10, 10, size=(n, 2))
    y = np.sin(X[:, 0]) + np.cos(X[:, 1]) + 0.1 * rng.standard_normal(n)
    gp = SparseOnlineGPRegressor(K.RBF(1.5), alpha=0.01, capacity=50, tol=1e-6, loop=path).fit(X, y)
    _assert_healthy(gp, K.RBF(1.5), rng.uniform(-12, 12, size=(500, 2)))
    C = gp.C_
    np.testing.assert_array_equal(C, C.T)


def _assert_healthy(gp, kernel, Xt):
    """Factor consistent with the basis, covariance positive definite, std positive."""
    B = gp.basis_vectors_
    L = gp.gram_cholesky_
    Kb = kernel(B)
    np.testing.assert_allclose(L @ L.T, Kb, atol=1e-12)
    R = gp.whitened_cov_sqrt_
    assert np.all(np.isfinite(R)) and np.all(np.diag(R) > 0)
    assert np.all(np.isfinite(gp.whitened_mean_))
    # Posterior covariance at the basis, L S L^T = (L R)(L R)^T: positive semi-definite.
    LR = L @ R
    assert np.linalg.eigvalsh(LR @ LR.T).min() > -1e-12 * np.abs(Kb).max()
    mean, std = gp.predict(Xt, return_std=True)
    assert np.all(np.isfinite(mean)) and np.all(std > 0)


def test_oldest_deletion_keeps_a_sliding_window(rng, path):
    X = np.linspace(0, 10, 101)[:, None]
    y = np.sin(X[:, 0])
    gp = SparseOnlineGPRegressor(
        K.RBF(0.3), capacity=10, tol=0.0, deletion="oldest", loop=path
    ).fit(X, y)
    np.testing.assert_allclose(np.sort(gp.basis_vectors_[:, 0]), X[-10:, 0])


def test_hyperparameter_learning_is_bounded_and_reproducible(rng):
    X, y = _sinc(rng, 800, noise=0.1)
    kw = dict(
        kernel=K.ConstantKernel(1.0) * K.RBF(3.0),
        alpha=0.5,
        capacity=20,
        optimizer="fmin_l_bfgs_b",
        n_optimizer_samples=150,
        random_state=0,
    )
    a = SparseOnlineGPRegressor(**kw).fit(X, y)
    b = SparseOnlineGPRegressor(**kw).fit(X, y)
    assert a.kernel_ == b.kernel_ and a.noise_variance_ == b.noise_variance_
    # The learned noise is near the true 0.1**2, and learning beats the poor initial guess.
    assert 0.003 < a.noise_variance_ < 0.03
    fixed = SparseOnlineGPRegressor(**{**kw, "optimizer": None}).fit(X, y)
    assert fixed.kernel_ == kw["kernel"] and fixed.noise_variance_ == 0.5
    Xt = np.linspace(-6, 6, 100)[:, None]
    truth = np.sinc(Xt[:, 0] / np.pi)
    err = [np.mean((m.predict(Xt) - truth) ** 2) for m in (a, fixed)]
    assert err[0] < err[1]


# ----------------------------------------------------------------------- bad input
@pytest.mark.parametrize(
    ("params", "message"),
    [
        ({"alpha": 0.0}, "alpha"),
        ({"alpha": -1.0}, "alpha"),
        ({"capacity": 0}, "capacity"),
        ({"tol": -0.1}, "tol"),
        ({"deletion": "random"}, "deletion"),
        ({"kernel": "rbf"}, "kernel"),
        ({"forgetting": 0.0}, "forgetting"),
        ({"forgetting": 1.5}, "forgetting"),
        ({"loop": "fast"}, "loop"),
    ],
)
def test_invalid_parameters_raise_value_error(params, message):
    with pytest.raises(ValueError, match=message):
        SparseOnlineGPRegressor(**params).fit(np.zeros((3, 1)), np.zeros(3))


@pytest.mark.parametrize(
    ("X", "y", "message"),
    [
        (np.array([[np.nan], [1.0]]), np.zeros(2), "NaN"),
        (np.array([[np.inf], [1.0]]), np.zeros(2), "infinity"),
        (np.zeros((2, 1)), np.array([0.0, np.nan]), "NaN"),
        (np.zeros(3), np.zeros(3), "2D array"),
        (np.zeros((0, 2)), np.zeros(0), "0 sample"),
        (np.zeros((3, 2)), np.zeros(4), "inconsistent"),
    ],
)
def test_bad_input_raises_a_clear_value_error(X, y, message):
    with pytest.raises(ValueError, match=message):
        SparseOnlineGPRegressor().fit(X, y)


def test_failed_partial_fit_leaves_the_model_exactly_as_it_was(rng, monkeypatch, path):
    X, y = _sinc(rng, 60)
    gp = SparseOnlineGPRegressor(K.RBF(1.0), capacity=10, loop=path).fit(X, y)
    Xt = np.linspace(-6, 6, 11)[:, None]
    before = gp.predict(Xt, return_std=True)
    state = pickle.dumps(gp)
    bad_batches = [
        (np.zeros((4, 2)), np.zeros(4), "features"),  # feature count differs from the first fit
        (np.array([[1.0], [np.nan]]), np.zeros(2), "NaN"),
        (np.zeros((3, 1)), np.zeros((3, 2)), "target"),
        (np.zeros((0, 1)), np.zeros(0), "0 sample"),
    ]
    for Xb, yb, message in bad_batches:
        with pytest.raises(ValueError, match=message):
            gp.partial_fit(Xb, yb)
    # A numerical breakdown half-way through a batch (injected after 4 absorbed rows) is
    # rolled back too.
    import npml.gaussian_process._fast_stream as fast

    if path == "numpy":
        # Short batches run _updates.observe, long ones NumpyLoop.step: both fail.
        calls = []
        real_step, real_observe = NumpyLoop.step, sogp_module.observe

        def failing_step(self, *args, **kwargs):
            calls.append(1)
            if len(calls) % 5 == 0:
                raise FloatingPointError("injected")
            return real_step(self, *args, **kwargs)

        def failing_observe(*args, **kwargs):
            calls.append(1)
            if len(calls) % 5 == 0:
                raise FloatingPointError("injected")
            return real_observe(*args, **kwargs)

        monkeypatch.setattr(NumpyLoop, "step", failing_step)
        monkeypatch.setattr(sogp_module, "observe", failing_observe)
        with pytest.raises(ValueError, match="unchanged"):
            gp.partial_fit(np.tile(X, (2, 1)), np.tile(y, 2))  # 120 rows: NumpyLoop
        calls.clear()
    else:
        real_run = fast.run_stream

        def failing_run(state, X, Y, start, *args):
            real_run(state, X[:4], Y[:4], start, *args)
            return fast.STATUS_ERROR, 4

        monkeypatch.setattr(fast, "run_stream", failing_run)
    with pytest.raises(ValueError, match="unchanged"):
        gp.partial_fit(X[:10], y[:10])
    after = gp.predict(Xt, return_std=True)
    for a, b in zip(before, after, strict=True):
        np.testing.assert_array_equal(a, b)
    assert pickle.dumps(gp) == state


def test_predict_before_fit_and_bad_prediction_input(rng):
    with pytest.raises(NotFittedError):
        SparseOnlineGPRegressor().predict(np.zeros((2, 1)))
    with pytest.raises(AttributeError, match="after fit"):
        SparseOnlineGPRegressor().basis_vectors_
    gp = SparseOnlineGPRegressor().fit(*_sinc(rng, 20))
    with pytest.raises(ValueError, match="features"):
        gp.predict(np.zeros((2, 3)))
    with pytest.raises(ValueError, match="NaN"):
        gp.predict(np.array([[np.nan]]))
    with pytest.raises(ValueError, match="pick one"):
        gp.predict(np.zeros((2, 1)), return_std=True, return_cov=True)


def test_failed_first_partial_fit_leaves_the_model_unfitted(rng, monkeypatch):
    def failing_step(*args, **kwargs):
        raise FloatingPointError("injected")

    monkeypatch.setattr(sogp_module, "observe", failing_step)  # batches < 16 rows
    gp = SparseOnlineGPRegressor(loop="numpy")
    with pytest.raises(ValueError, match="unchanged"):
        gp.partial_fit(*_sinc(rng, 5))
    assert not hasattr(gp, "n_features_in_") and not hasattr(gp, "kernel_")
    with pytest.raises(NotFittedError):
        gp.predict(np.zeros((1, 1)))
