"""The sparse on-line GP on the data it exists for: long, correlated, ill-conditioned streams."""

import pickle

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from sklearn.gaussian_process import GaussianProcessRegressor
from sklearn.gaussian_process import kernels as K

from npml.datasets import make_stream
from npml.gaussian_process import MIN_NOISE_RATIO, SparseOnlineGPRegressor
from npml.gaussian_process._fast_stream import HAVE_NUMBA

needs_numba = pytest.mark.skipif(not HAVE_NUMBA, reason="numba is not installed")
LOOPS = [pytest.param("compiled", marks=needs_numba), "numpy"]


def _assert_healthy(gp, kernel, Xt):
    """Factor consistent with the basis, covariance positive definite, std positive."""
    L = gp.gram_cholesky_
    Kb = kernel(gp.basis_vectors_)
    np.testing.assert_allclose(L @ L.T, Kb, atol=1e-12 * np.abs(Kb).max())
    R = gp.whitened_cov_sqrt_
    assert np.all(np.isfinite(R)) and np.all(np.diag(R) > 0)
    S = R @ R.T
    assert np.linalg.eigvalsh(S).min() > 0
    mean, std = gp.predict(Xt, return_std=True)
    assert np.all(np.isfinite(mean)) and np.all(std > 0)


def _window_gp(X, y, kernel, noise, k, span=10_000):
    """Exact GP on k points spread evenly over the last ``span`` rows (the same budget)."""
    idx = np.linspace(max(0, len(X) - span), len(X) - 1, k).astype(int)
    return GaussianProcessRegressor(kernel, alpha=noise, optimizer=None).fit(X[idx], y[idx])


def _rmse(a, b):
    return float(np.sqrt(np.mean((a - b) ** 2)))


# ----------------------------------------------------------------------------- the issue's case
@pytest.mark.parametrize("loop", LOOPS)
def test_the_13k_row_random_walk_of_the_issue(loop):
    rng = np.random.default_rng(0)
    X = np.cumsum(0.01 * rng.standard_normal((13348, 2)), axis=0)
    truth = np.sin(X[:, 0]) * np.cos(X[:, 1])
    y = truth + 0.05 * rng.standard_normal(len(X))
    gp = SparseOnlineGPRegressor(capacity=30, alpha=0.01, loop=loop).fit(X, y)
    mean, std = gp.predict(X[-3:], return_std=True)
    assert np.all(np.isfinite(mean)) and np.all(np.isfinite(gp.alpha_))
    _assert_healthy(gp, K.RBF(1.0), X[-2000:])
    # An exact GP on the same recent inputs keeps std >= 0.004; so does the sparse one.
    _, std = gp.predict(X[-2000:], return_std=True)
    assert std.min() > 1e-3
    assert _rmse(gp.predict(X[-2000:]), truth[-2000:]) < 0.01
    gp.partial_fit(X[:10] + 0.5, y[:10])  # later batches are accepted


# ----------------------------------------------------------------------------- health
STREAMS = [
    ("random_walk", 1, 30, 1e-2),
    ("random_walk", 3, 30, 1e-4),
    ("random_walk", 7, 100, 1e-2),
    ("time_series", 1, 30, 1e-2),
    ("circle", 3, 20, 1e-4),
    ("wam", 4, 50, 1e-4),
    ("random_walk", 2, 200, 1e-1),  # the issue's noise range runs to 1e-1
    ("circle", 3, 20, 1e-1),
]


@needs_numba
@pytest.mark.parametrize(("kind", "d", "capacity", "noise"), STREAMS)
@pytest.mark.parametrize("deletion", ["kl", "oldest"])
def test_correlated_streams_stay_healthy(kind, d, capacity, noise, deletion):
    s = make_stream(kind, 20_000, n_features=d, noise=np.sqrt(noise), random_state=1)
    kernel = K.RBF(s.length_scale)
    gp = SparseOnlineGPRegressor(kernel, alpha=noise, capacity=capacity, deletion=deletion)
    for start in range(0, 20_000, 2_500):  # batches, as a control loop would deliver them
        gp.partial_fit(s.data[start : start + 2_500], s.target[start : start + 2_500])
    assert gp.n_samples_seen_ == 20_000 and gp.n_basis_ <= capacity
    _assert_healthy(gp, kernel, s.data[-2000:])
    # Away from the data the std tends to the prior, never beyond it.
    _, std = gp.predict(s.data[-2000:] + 50.0, return_std=True)
    np.testing.assert_allclose(std, 1.0, atol=1e-6)


@pytest.mark.parametrize(("kind", "d"), [("random_walk", 2), ("circle", 3)])
def test_numpy_loop_is_healthy_on_correlated_streams(kind, d):
    s = make_stream(kind, 5_000, n_features=d, noise=0.01, random_state=2)
    kernel = K.ConstantKernel(0.8) * K.RBF(s.length_scale)
    gp = SparseOnlineGPRegressor(kernel, alpha=1e-4, capacity=25, loop="numpy").fit(
        s.data, s.target
    )
    _assert_healthy(gp, kernel, s.data[-1000:])


# ----------------------------------------------------------------------------- accuracy
@needs_numba
@pytest.mark.parametrize(
    ("kind", "d", "capacity"),
    [("random_walk", 7, 30), ("time_series", 1, 30), ("wam", 4, 50), ("circle", 3, 30)],
)
def test_recent_accuracy_is_at_least_that_of_a_sliding_window(kind, d, capacity):
    noise = 0.005 if kind == "wam" else 0.05
    s = make_stream(kind, 20_000, n_features=d, noise=noise, random_state=0)
    kernel = K.RBF(s.length_scale)
    recent, truth = s.data[-2000:], s.truth[-2000:]
    window = _rmse(_window_gp(s.data, s.target, kernel, noise**2, capacity).predict(recent), truth)
    gp = SparseOnlineGPRegressor(kernel, alpha=noise**2, capacity=capacity).fit(s.data, s.target)
    assert _rmse(gp.predict(recent), truth) <= 1.25 * window  # the default: KL + forgetting
    if kind in ("time_series", "wam"):  # a sliding window of basis vectors follows these too
        gp = SparseOnlineGPRegressor(kernel, alpha=noise**2, capacity=capacity, deletion="oldest")
        gp.fit(s.data, s.target)
        assert _rmse(gp.predict(recent), truth) <= 1.25 * window


@needs_numba
def test_no_churn_on_a_periodic_trajectory_at_a_tight_capacity():
    # 20 basis vectors for a lap of 13 length scales and little noise: before the swap rule
    # (_updates: a novel point replaces the KL victim only if it is more novel than the
    # victim's discounted leave-one-out novelty) the basis bunched behind the current point
    # and the error was 3-5x the window's (measured 0.21x with the rule at this length).
    s = make_stream("circle", 50_000, n_features=3, noise=0.01, random_state=0)
    kernel = K.RBF(s.length_scale)
    recent, truth = s.data[-2000:], s.truth[-2000:]
    window = _rmse(_window_gp(s.data, s.target, kernel, 1e-4, 20).predict(recent), truth)
    gp = SparseOnlineGPRegressor(kernel, alpha=1e-4, capacity=20).fit(s.data, s.target)
    assert _rmse(gp.predict(recent), truth) <= 1.25 * window


@needs_numba
def test_without_forgetting_the_kl_rule_freezes_under_drift():
    # The finding behind the default: the KL score of a fresh basis vector carries one
    # observation and loses against vectors backed by thousands, so the basis stays behind
    # the drifting input and the recent region is poorly covered.
    s = make_stream("time_series", 40_000, noise=0.05, random_state=0)
    kernel = K.RBF(s.length_scale)
    recent, truth = s.data[-2000:], s.truth[-2000:]
    window = _rmse(_window_gp(s.data, s.target, kernel, 0.0025, 30).predict(recent), truth)
    frozen = SparseOnlineGPRegressor(kernel, alpha=0.0025, capacity=30, forgetting=1.0)
    lagging = _rmse(frozen.fit(s.data, s.target).predict(recent), truth)
    default = SparseOnlineGPRegressor(kernel, alpha=0.0025, capacity=30).fit(s.data, s.target)
    ours = _rmse(default.predict(recent), truth)
    # Measured: 1.23x the window's error without forgetting, 0.050x with the default.
    assert lagging > window and lagging > 10 * ours
    assert ours < 0.25 * window


# ----------------------------------------------------------------------------- exact mode
def _exact_errors(X, y, kernel, noise, loop, Xt):
    exact = GaussianProcessRegressor(kernel, alpha=noise, optimizer=None).fit(X, y)
    gp = SparseOnlineGPRegressor(kernel, alpha=noise, capacity=len(X), tol=0.0, loop=loop)
    gp.fit(X, y)
    m0, s0 = exact.predict(Xt, return_std=True)
    m1, s1 = gp.predict(Xt, return_std=True)
    prior = np.sqrt(kernel.diag(Xt[:1])[0])
    return np.abs(m1 - m0).max() / np.abs(y).max(), np.abs(s1 - s0).max() / prior


def _ill_conditioned_cases():
    rng = np.random.default_rng(0)
    grid = np.linspace(0, 5, 150)[:, None]
    dups = np.repeat(np.linspace(0, 5, 30), 4)[:, None]
    g = np.linspace(-2, 2, 12)
    grid2 = np.array([[a, b] for a in g for b in g])
    clusters = np.concatenate(
        [c + 1e-3 * rng.standard_normal((20, 2)) for c in rng.uniform(-2, 2, (5, 2))]
    )
    return {
        "dense 1-D grid": (grid, np.sin(grid[:, 0]), K.RBF(1.0)),
        "duplicated inputs": (
            dups,
            np.sin(dups[:, 0]) + 0.1 * rng.standard_normal(120),
            K.RBF(1.0),
        ),
        "2-D grid": (grid2, np.sin(grid2[:, 0]) * np.cos(grid2[:, 1]), K.RBF(1.0)),
        "tight clusters": (
            clusters,
            np.sin(clusters[:, 0]) + clusters[:, 1],
            K.ConstantKernel(2.0) * K.Matern(0.7, nu=2.5),
        ),
    }


CASES = _ill_conditioned_cases()


@pytest.mark.parametrize("loop", LOOPS)
@pytest.mark.parametrize("case", sorted(CASES))
@pytest.mark.parametrize("noise", [1e-1, 1e-2])
def test_exact_mode_is_exact_on_ill_conditioned_data(case, noise, loop):
    X, y, kernel = CASES[case]
    rng = np.random.default_rng(5)
    inside = rng.uniform(X.min(0), X.max(0), size=(200, X.shape[1]))
    for Xt in (X, inside):
        dm, ds = _exact_errors(X, y, kernel, noise, loop, Xt)
        assert dm < 1e-6 and ds < 1e-6, (case, dm, ds)


@pytest.mark.parametrize("loop", LOOPS)
@settings(max_examples=30, deadline=None)
@given(
    n_unique=st.integers(2, 40),
    span=st.floats(0.05, 8.0),
    repeats=st.lists(st.integers(1, 4), min_size=40, max_size=40),
    log_noise=st.floats(-2.0, -1.0),
    seed=st.integers(0, 10_000),
)
def test_exact_mode_matches_sklearn_on_random_grids_with_duplicates(
    loop, n_unique, span, repeats, log_noise, seed
):
    if loop == "compiled" and not HAVE_NUMBA:
        pytest.skip("numba is not installed")
    rng = np.random.default_rng(seed)
    grid = np.sort(rng.uniform(0, span, n_unique))
    X = np.repeat(grid, repeats[:n_unique])[:, None]
    rng.shuffle(X)
    y = np.sin(2 * X[:, 0]) + 0.1 * rng.standard_normal(len(X))
    inside = np.linspace(grid[0], grid[-1], 100)[:, None]
    for Xt in (X, inside):
        dm, ds = _exact_errors(X, y, K.RBF(0.7), 10.0**log_noise, loop, Xt)
        assert dm < 1e-6 and ds < 1e-6


# ----------------------------------------------------------------------------- atomicity
@pytest.mark.parametrize("loop", LOOPS)
def test_a_batch_that_goes_non_finite_is_refused_even_at_its_last_row(rng, loop):
    X = rng.uniform(-3, 3, size=(200, 1))
    y = np.sin(X[:, 0])
    gp = SparseOnlineGPRegressor(K.RBF(1.0), capacity=10, loop=loop).fit(X, y)
    Xt = np.linspace(-3, 3, 13)[:, None]
    before = pickle.dumps(gp)
    ref = gp.predict(Xt, return_std=True)
    yb = np.sin(X[:20, 0])
    yb[-1] = 1e308  # finite input whose innovation overflows
    with pytest.raises(ValueError, match="unchanged"):
        gp.partial_fit(X[:20], yb)
    with pytest.raises(ValueError, match="unchanged"):
        gp.partial_fit(X[:1], [1e308])  # one-row partial_fit
    assert pickle.dumps(gp) == before
    for a, b in zip(ref, gp.predict(Xt, return_std=True), strict=True):
        np.testing.assert_array_equal(a, b)
    gp.partial_fit(X[:20], np.sin(X[:20, 0]))  # and it keeps learning


@pytest.mark.parametrize("loop", LOOPS)
@pytest.mark.parametrize("n_rows", [1, 5])
def test_a_step_that_writes_non_finite_values_is_refused_after_the_write(rng, loop, n_rows):
    # A finite but extreme state (one whitened-covariance entry of 1e200) passes every check
    # on what a step reads, and the Carlson update then writes NaN (inf / inf): only the
    # check after the write catches it.  The batch is refused and nothing changes.
    X = rng.uniform(-3, 3, size=(200, 1))
    gp = SparseOnlineGPRegressor(K.RBF(1.0), capacity=10, loop=loop).fit(X, np.sin(X[:, 0]))
    gp._state.R[0, 0] = 1e200
    before = pickle.dumps(gp)
    Xb = np.repeat(gp.basis_vectors_[:1], n_rows, axis=0)
    with pytest.raises(ValueError, match="unchanged"):
        gp.partial_fit(Xb, np.zeros(n_rows))
    assert pickle.dumps(gp) == before


# ----------------------------------------------------------------------------- hyperparameters
def test_learned_noise_stays_above_a_floor_the_update_absorbs():
    # scikit-learn's anisotropic-kernel test data: noise-free targets drive the learned
    # noise to its lower bound.
    rng = np.random.RandomState(0)
    X = rng.randn(50, 2)
    y = X[:, 0] + 0.1 * X[:, 1]
    kernel = K.ConstantKernel(1.0) * K.RBF([1.0, 1.0])
    # The learned kernel is nearly linear (length scales in the hundreds, amplitude ~300):
    # relative to k(x, x) every novelty is tiny, so exact mode (tol=0) is the fair test.
    gp = SparseOnlineGPRegressor(
        kernel, capacity=50, tol=0.0, optimizer="fmin_l_bfgs_b", random_state=0
    )
    gp.fit(X, y)
    assert gp.noise_variance_ >= MIN_NOISE_RATIO * y.var() * (1 - 1e-12)
    ls = gp.kernel_.k2.length_scale
    assert ls[1] > ls[0]  # the irrelevant direction gets the longer length scale
    Xt = rng.randn(20, 2)
    mean, std = gp.predict(Xt, return_std=True)
    assert np.all(np.isfinite(mean)) and np.all(std > 0)
    assert np.abs(mean - (Xt[:, 0] + 0.1 * Xt[:, 1])).max() < 0.1


def test_compiled_loop_without_numba_is_a_clear_error(monkeypatch):
    import npml.gaussian_process._fast_stream as fast

    monkeypatch.setattr(fast, "HAVE_NUMBA", False)
    with pytest.raises(ValueError, match="loop='compiled' needs numba"):
        SparseOnlineGPRegressor(loop="compiled").fit(np.zeros((3, 1)), np.zeros(3))
    # "auto" falls back to the numpy loop.
    SparseOnlineGPRegressor().fit(np.zeros((3, 1)), np.zeros(3))


@needs_numba
def test_kernels_outside_the_compiled_loop_get_compiled_steps(rng):
    X = rng.uniform(-3, 3, size=(300, 2))
    y = np.sin(X).sum(1)
    kernel = K.RBF(1.0) + K.DotProduct(0.3)  # not radial: compiled row steps
    a = SparseOnlineGPRegressor(kernel, capacity=20, loop="compiled").fit(X, y)
    b = SparseOnlineGPRegressor(kernel, capacity=20, loop="numpy").fit(X, y)
    np.testing.assert_array_equal(a.basis_vectors_, b.basis_vectors_)
    np.testing.assert_allclose(a.predict(X[:20]), b.predict(X[:20]), rtol=1e-10, atol=1e-12)


# ----------------------------------------------------------------------------- the two loops
@needs_numba
@pytest.mark.parametrize("deletion", ["kl", "oldest"])
@pytest.mark.parametrize("kind", ["random_walk", "circle"])
def test_numpy_loop_matches_the_compiled_loop_on_a_long_correlated_stream(
    kind, deletion, monkeypatch
):
    # Long enough for ~100 deletions; with 4 spare columns the numpy loop's general square
    # root is compacted by an LQ factorisation every 4 deletions, and batches of 1,500 rows
    # end with its re-triangularisation.
    import npml.gaussian_process._numpy_loop as numpy_loop

    monkeypatch.setattr(numpy_loop, "EXTRA_COLUMNS", 4)
    s = make_stream(kind, 6_000, n_features=3, noise=0.02, random_state=1)
    kernel = K.RBF(s.length_scale)
    out = []
    for loop in ("compiled", "numpy"):
        gp = SparseOnlineGPRegressor(kernel, alpha=4e-4, capacity=15, deletion=deletion, loop=loop)
        for start in range(0, 6_000, 1_500):
            gp.partial_fit(s.data[start : start + 1_500], s.target[start : start + 1_500])
        out.append((gp.predict(s.data[-500:], return_std=True), gp))
    (m0, s0), g0 = out[0]
    (m1, s1), g1 = out[1]
    assert g1._state.n_changes > 60
    np.testing.assert_array_equal(np.sort(g0.basis_vectors_, 0), np.sort(g1.basis_vectors_, 0))
    np.testing.assert_allclose(m1, m0, rtol=1e-7, atol=1e-8)
    np.testing.assert_allclose(s1, s0, rtol=1e-7, atol=1e-8)
    _assert_healthy(g1, kernel, s.data[-500:])


@pytest.mark.parametrize("loop", LOOPS)
@pytest.mark.parametrize("rows", [1, 32])
def test_a_drifted_running_inverse_diagonal_does_not_keep_new_points_out(loop, rows):
    # After 10^5 steps at capacity on a dense time series one running entry of
    # diag(K_B^-1) was measured negative, and a swap test that trusted it kept every new
    # point out: the model froze at the prior.  The test must read the exact entry.
    X = np.linspace(0.0, 60.0, 600)[:, None]
    gp = SparseOnlineGPRegressor(K.RBF(5.0), alpha=0.0025, capacity=20, loop=loop)
    gp.fit(X, np.sin(X[:, 0] / 3))
    state = gp._state
    state.qdiag[: state.n] = -1.0  # the drift that froze the model, on every vector
    Xn = np.linspace(61.0, 80.0, 32)[:, None]
    yn = np.sin(Xn[:, 0] / 3)
    if rows == 1:
        for i in range(len(Xn)):
            gp.partial_fit(Xn[i : i + 1], yn[i : i + 1])
    else:
        gp.partial_fit(Xn, yn)
    _, std = gp.predict(Xn[-5:], return_std=True)
    assert std.max() < 0.2  # the prior std is 1: new basis vectors were admitted
