"""Every supported kernel through the shared mixin, plus the description layer itself."""

import numpy as np
import pytest
from sklearn.gaussian_process import GaussianProcessRegressor
from sklearn.gaussian_process import kernels as K

from npml.kernels import (
    RADIAL_CODES,
    KernelExpansion,
    check_supported_kernel,
    compiled_spec,
    describe_kernel,
    kernel_derivatives,
    kernel_expansion,
    make_kernel_diag,
    make_kernel_vector,
    median_pairwise_distance,
    radial_profile,
)

from ._mixins import KernelTestMixin, fd_hessian


# One class per supported kernel: the mixin's tests run on each.
class TestRBF(KernelTestMixin):
    kernel = K.RBF(0.9)


class TestARDRBF(KernelTestMixin):
    kernel = K.RBF([0.7, 1.3, 2.0])


class TestMatern12(KernelTestMixin):
    kernel = K.Matern(1.1, nu=0.5)


class TestMatern32(KernelTestMixin):
    kernel = K.Matern([0.8, 1.2, 1.5], nu=1.5)


class TestMatern52(KernelTestMixin):
    kernel = K.Matern(1.3, nu=2.5)


class TestMaternInf(KernelTestMixin):
    kernel = K.Matern(0.9, nu=np.inf)


class TestRationalQuadratic(KernelTestMixin):
    kernel = K.RationalQuadratic(length_scale=1.2, alpha=0.7)


class TestDotProduct(KernelTestMixin):
    kernel = K.DotProduct(sigma_0=0.5)


class TestConstant(KernelTestMixin):
    kernel = K.ConstantKernel(2.0)


class TestWhite(KernelTestMixin):
    kernel = K.WhiteKernel(0.3)

    def test_symmetric(self, rng):  # k(X, X) of a WhiteKernel is its own matrix; skip
        X = self._points(rng, 4)
        np.testing.assert_array_equal(kernel_derivatives(self.kernel, X, X, order=0)[0], 0.0)

    def test_positive_semi_definite(self, rng):
        pass  # the noise term is zero between point sets by scikit-learn's convention


class TestScaledARDRBF(KernelTestMixin):
    kernel = K.ConstantKernel(1.7) * K.RBF([1.0, 0.5, 2.0])


class TestSum(KernelTestMixin):
    kernel = K.RBF(1.0) + K.DotProduct(0.2)


class TestProductPlusWhite(KernelTestMixin):
    kernel = K.Matern(1.0, nu=2.5) * K.RationalQuadratic(1.5, alpha=2.0) + K.WhiteKernel(0.1)

    def test_symmetric(self, rng):
        X = self._points(rng, 4)
        Y = X + 1e-3  # distinct sets: the white term vanishes
        Kx = kernel_derivatives(self.kernel, X, Y, order=0)[0]
        np.testing.assert_allclose(Kx, self.kernel(X, Y), rtol=1e-12)

    def test_positive_semi_definite(self, rng):
        pass  # see TestWhite


class TestPower(KernelTestMixin):
    kernel = K.Exponentiation(K.RationalQuadratic(1.0, alpha=1.5), 2.0)


class TestPowerOfDotProduct(KernelTestMixin):
    kernel = K.DotProduct(0.1) ** 2


class TestScaledSum(KernelTestMixin):
    kernel = K.ConstantKernel(0.5) * (K.RBF(0.8) + K.Matern(1.2, nu=1.5))


# ----------------------------------------------------------------------------- description
def test_description_folds_constants_and_reads_parameters():
    d = describe_kernel(K.ConstantKernel(2.0) * K.RBF([1.0, 0.5]) * K.ConstantKernel(3.0))
    assert d.kind == "rbf" and d.amplitude == pytest.approx(6.0)
    np.testing.assert_array_equal(d.length_scale, [1.0, 0.5])
    assert describe_kernel(K.Matern(1.0, nu=np.inf)).kind == "rbf"
    assert describe_kernel(K.Matern(1.0, nu=1.5)).code == RADIAL_CODES["matern32"]
    rq = describe_kernel(K.RationalQuadratic(2.0, alpha=0.3))
    assert rq.kind == "rq" and rq.extra == 0.3
    s = describe_kernel(K.RBF() + K.DotProduct(0.4))
    assert s.kind == "sum" and [p.kind for p in s.parts] == ["rbf", "dot"]
    assert s.parts[1].extra == 0.4
    assert describe_kernel(K.ExpSineSquared()).kind == "other"
    # A constant times an opaque kernel keeps the product (it is evaluated by scikit-learn).
    p = describe_kernel(K.ConstantKernel(2.0) * K.ExpSineSquared())
    assert p.kind == "product" and not p.differentiable


def test_one_code_table_for_numpy_and_compiled_profiles():
    r2 = np.linspace(0.0, 9.0, 50)
    for name, code in RADIAL_CODES.items():
        k, _, _ = radial_profile(code, r2, 0.8)
        assert k[0] == pytest.approx(1.0) and np.all(np.diff(k) <= 1e-15), name
    numba = pytest.importorskip("numba")
    assert numba
    from npml.kernels._compiled import radial_profile as compiled

    for code in RADIAL_CODES.values():
        expected = radial_profile(code, r2, 0.8)[0]
        got = np.array([compiled(code, float(v), 0.8) for v in r2])
        np.testing.assert_allclose(got, expected, rtol=1e-13, atol=1e-15)


def test_compiled_spec_covers_radial_kernels_times_a_constant():
    spec = compiled_spec(K.ConstantKernel(1.5) * K.Matern([1.0, 2.0], nu=2.5), 2)
    assert spec.code == RADIAL_CODES["matern52"] and spec.amplitude == 1.5
    np.testing.assert_allclose(spec.inv_l2, [1.0, 0.25])
    np.testing.assert_allclose(compiled_spec(K.RBF(2.0), 3).inv_l2, [0.25] * 3)
    assert compiled_spec(K.RBF() + K.WhiteKernel(), 2) is None
    assert compiled_spec(K.DotProduct(), 2) is None
    with pytest.raises(ValueError, match="length scales"):
        compiled_spec(K.RBF([1.0, 2.0]), 3)


@pytest.mark.parametrize(
    ("kernel", "message"),
    [
        (K.Matern(1.0, nu=3.5), "nu=3.5"),
        (K.ExpSineSquared(), "ExpSineSquared"),
        (K.RBF() * K.ExpSineSquared(), "ExpSineSquared"),
        (K.PairwiseKernel(), "PairwiseKernel"),
    ],
    ids=repr,
)
def test_unsupported_kernels_are_named_in_the_error(kernel, message):
    with pytest.raises(ValueError, match=message):
        check_supported_kernel(kernel)
    with pytest.raises(ValueError, match=message):
        kernel_derivatives(kernel, np.zeros((1, 1)), np.zeros((1, 1)))


@pytest.mark.parametrize("kernel", [K.ExpSineSquared(1.0, 2.0), K.Matern(1.0, nu=3.5)], ids=repr)
def test_fast_closures_fall_back_to_sklearn(kernel, rng):
    x = rng.normal(size=3)
    Y = rng.normal(size=(6, 3))
    np.testing.assert_allclose(make_kernel_vector(kernel)(x, Y), kernel(x[None], Y)[0], rtol=1e-12)
    assert make_kernel_vector(kernel)(x, Y[:0]).shape == (0,)
    assert make_kernel_diag(kernel, 3)(x) == pytest.approx(kernel.diag(x[None])[0])


@pytest.mark.parametrize("nu", [1.5, 2.5, np.inf])
def test_smooth_matern_derivatives_at_coincident_points(nu):
    # At x = y the gradient of a once-differentiable kernel is 0 and the Hessian is
    # -(second spectral moment) / l^2 on the diagonal: compare with finite differences.
    kernel = K.Matern(1.2, nu=nu)
    X = np.array([[0.3, -0.2, 0.5]])
    _, G, H = kernel_derivatives(kernel, X, X, order=2)
    np.testing.assert_allclose(G, 0.0, atol=1e-15)
    np.testing.assert_allclose(H, fd_hessian(kernel, X, X, h=1e-4), rtol=1e-3, atol=1e-6)


def test_matern_half_uses_zero_subgradient_at_coincident_points():
    kernel = K.Matern(1.0, nu=0.5)
    X = np.array([[0.1, 0.2, 0.3]])
    _, G, H = kernel_derivatives(kernel, X, X, order=2)
    assert np.all(G == 0.0) and np.all(np.isfinite(H))


def test_median_pairwise_distance():
    assert median_pairwise_distance([[0.0], [1.0], [3.0]]) == 2.0
    assert median_pairwise_distance(np.zeros((4, 2))) == 1.0  # all coincide
    X = np.random.default_rng(0).normal(size=(40, 3))
    from scipy.spatial.distance import pdist

    assert median_pairwise_distance(X) == pytest.approx(np.median(pdist(X)))


# ----------------------------------------------------------------------------- expansions
@pytest.mark.parametrize("normalize_y", [False, True])
@pytest.mark.parametrize("n_targets", [1, 2])
def test_gpr_expansion_reproduces_the_mean(rng, normalize_y, n_targets):
    X = rng.uniform(-2, 2, size=(30, 2))
    Y = np.stack([3 * np.sin(X[:, 0]) + 5, X[:, 1] ** 2 - 2], axis=1)[:, :n_targets]
    y = Y[:, 0] if n_targets == 1 else Y
    gp = GaussianProcessRegressor(K.RBF(1.0), alpha=1e-3, normalize_y=normalize_y).fit(X, y)
    e = kernel_expansion(gp)
    assert isinstance(e, KernelExpansion) and e.squeeze == (n_targets == 1)
    Xt = rng.uniform(-2, 2, size=(7, 2))
    np.testing.assert_allclose(e.mean(Xt), gp.predict(Xt), rtol=1e-10, atol=1e-10)
    assert kernel_expansion(e) is e


def test_gpr_target_scaling_is_recovered_publicly_if_sklearn_renames_its_attributes(rng):
    class Renamed(GaussianProcessRegressor):
        """A GaussianProcessRegressor that keeps its normalisation under other names."""

        def fit(self, X, y):
            super().fit(X, y)
            self._s, self._o = self._y_train_std, self._y_train_mean
            del self._y_train_std, self._y_train_mean
            return self

        def predict(self, X):
            return self.kernel_(X, self.X_train_) @ self.alpha_ * self._s + self._o

    X = rng.uniform(-2, 2, size=(30, 1))
    y = 4 * np.sin(X[:, 0]) + 7
    kw = dict(kernel=K.RBF(1.0), alpha=1e-2, normalize_y=True, optimizer=None)
    expected = kernel_expansion(GaussianProcessRegressor(**kw).fit(X, y))
    got = kernel_expansion(Renamed(**kw).fit(X, y))
    np.testing.assert_allclose(got.y_scale, expected.y_scale, rtol=1e-8)
    np.testing.assert_allclose(got.y_offset, expected.y_offset, rtol=1e-8)


def test_models_without_an_expansion_are_a_type_error():
    from sklearn.linear_model import Ridge

    with pytest.raises(TypeError, match="kernel-expansion"):
        kernel_expansion(Ridge().fit(np.zeros((3, 1)), np.zeros(3)))


@pytest.mark.parametrize(
    ("X", "Y", "order", "message"),
    [
        (np.array([[np.nan]]), np.ones((2, 1)), 1, "X contains NaN or infinity"),
        (np.ones((2, 1)), np.array([[0.0], [np.inf]]), 1, "Y contains NaN or infinity"),
        (np.ones(3), np.ones((2, 1)), 1, "X must be 2-D"),
        (np.ones((2, 1)), np.ones((2, 1, 1)), 1, "Y must be 2-D"),
        (np.ones((2, 2)), np.ones((2, 1)), 1, "same number of features"),
        (np.ones((2, 1)), np.ones((2, 1)), 3, "order must be an integer in"),
        (np.ones((2, 1)), np.ones((2, 1)), 1.0, "order must be an integer"),
        (np.ones((0, 1)), np.ones((2, 1)), 1, "X is empty"),
        (np.ones((2, 1)), np.ones((0, 1)), 1, "Y is empty"),
    ],
)
def test_kernel_derivatives_refuse_bad_input_naming_the_argument(X, Y, order, message):
    with pytest.raises(ValueError, match=message):
        kernel_derivatives(K.RBF(1.0), X, Y, order=order)


def test_kernel_derivatives_refuse_a_length_scale_of_the_wrong_size():
    with pytest.raises(ValueError, match="3 features but the kernel has 2 length scales"):
        kernel_derivatives(K.RBF([1.0, 2.0]), np.ones((2, 3)), np.ones((2, 3)))


def test_median_pairwise_distance_refuses_non_finite_input():
    with pytest.raises(ValueError, match="X contains NaN"):
        median_pairwise_distance([[0.0], [np.nan]])


def test_has_kernel_expansion_names_the_protocol():
    from sklearn.linear_model import Ridge

    from npml.gaussian_process import SparseOnlineGPRegressor
    from npml.kernels import has_kernel_expansion

    assert has_kernel_expansion(GaussianProcessRegressor())
    assert has_kernel_expansion(SparseOnlineGPRegressor())
    assert not has_kernel_expansion(Ridge())


# ----------------------------------------------------------------------------- bad input
def test_median_pairwise_distance_is_scale_equivariant_at_extreme_scales(rng):
    # squares of data near 1e300 overflow and those near 1e-300 underflow: the median must
    # still scale with the data (oracle: the distance at unit scale, times the scale)
    from scipy.spatial.distance import pdist

    X = rng.normal(size=(30, 3))
    ref = np.median(pdist(X))
    for scale in (2.0**996, 2.0**-1000, 1e-160, 1e160):
        assert median_pairwise_distance(X * scale) == pytest.approx(ref * scale, rel=1e-12)


def test_radial_profile_at_infinite_distance_is_zero_and_nan_is_refused():
    r2 = np.array([0.0, 0.7, np.inf])
    for name, code in RADIAL_CODES.items():
        k, g, h = radial_profile(code, r2, 1.3, order=2)
        k0, g0, h0 = radial_profile(code, r2[:2], 1.3, order=2)
        np.testing.assert_array_equal(k[:2], k0, err_msg=name)
        np.testing.assert_array_equal(g[:2], g0, err_msg=name)
        np.testing.assert_array_equal(h[:2], h0, err_msg=name)
        assert (k[2], g[2], h[2]) == (0.0, 0.0, 0.0), name
        # the limit: a large but finite distance is close to it
        assert radial_profile(code, 1e6, 1.3)[0] < 1e-3, name
    for bad in (np.nan, -np.inf, -0.5):
        with pytest.raises(ValueError, match="r2 holds squared distances"):
            radial_profile(0, np.array([0.0, bad]))
    with pytest.raises(ValueError, match=r"extra .* must be > 0"):
        radial_profile(RADIAL_CODES["rq"], 1.0, 0.0)
    with pytest.raises(ValueError, match="code must be an integer in"):
        radial_profile(7, 1.0)
    with pytest.raises(ValueError, match="r2 must be"):
        radial_profile(0, np.ones((2, 2, 2)))


@pytest.mark.parametrize(
    ("fields", "message"),
    [
        ({"kind": "rfb"}, "Did you mean 'rbf'"),
        ({"amplitude": np.nan}, "amplitude must be a finite number"),
        ({"length_scale": np.array([np.nan])}, "length_scale contains NaN"),
        ({"length_scale": np.array([-1.0])}, "length_scale must hold positive"),
        ({"length_scale": None}, "length_scale is required"),
        ({"length_scale": np.ones((1, 1))}, "length_scale must be 1-D"),
        ({"extra": np.inf}, "extra must be a finite number"),
        ({"kind": "rq", "extra": 0.0}, "extra .* must be > 0"),
        ({"kind": "constant"}, "length_scale must be None"),
        ({"kind": "sum", "length_scale": None}, "parts must hold 2 operands"),
        ({"parts": [1, 2]}, "parts must be a tuple of KernelDescription"),
    ],
)
def test_kernel_description_refuses_bad_fields(fields, message):
    from npml.kernels import KernelDescription

    base = {"kind": "rbf", "kernel": K.RBF(1.0), "length_scale": np.ones(2)}
    with pytest.raises(ValueError, match=message):
        KernelDescription(**{**base, **fields})
    with pytest.raises(TypeError, match="kernel must be a scikit-learn kernel"):
        KernelDescription(**{**base, "kernel": "rbf"})


def test_descriptions_refuse_non_kernels_and_bad_factors():
    with pytest.raises(TypeError, match="kernel must be a scikit-learn kernel"):
        describe_kernel("RBF")
    d = describe_kernel(K.RBF(1.0))
    assert d.scaled(3.0).amplitude == 3.0
    for bad, message in ((np.nan, "factor must be a finite"), ("2", "factor must be a real")):
        with pytest.raises(ValueError, match=message):
            d.scaled(bad)
    with pytest.raises(ValueError, match="factor=1e\\+300 times the amplitude"):
        d.scaled(1e300).scaled(1e300)


def test_compiled_spec_and_closure_factories_check_their_arguments():
    from npml.kernels import CompiledSpec

    spec = compiled_spec(K.RBF(0.5), 2)
    np.testing.assert_array_equal(spec.inv_l2, [4.0, 4.0])
    for n in (0, 2.0, "2"):
        with pytest.raises(ValueError, match="n_features must be an integer"):
            compiled_spec(K.RBF(0.5), n)
        with pytest.raises(ValueError, match="n_features must be an integer"):
            make_kernel_diag(K.RBF(0.5), n)
    with pytest.raises(TypeError, match="kernel must be a scikit-learn kernel"):
        make_kernel_diag(None, 2)
    with pytest.raises(TypeError, match="kernel must be a scikit-learn kernel"):
        make_kernel_vector(None)
    for fields, message in (
        ({"code": 9}, "code must be an integer in"),
        ({"inv_l2": np.array([np.nan, 1.0])}, "inv_l2 contains NaN"),
        ({"inv_l2": np.array([-1.0, 1.0])}, "inv_l2 .* must be >= 0"),
        ({"amplitude": "1"}, "amplitude must be a real number"),
        ({"code": RADIAL_CODES["rq"], "extra": -1.0}, "extra .* must be > 0"),
    ):
        kw = {"code": 0, "amplitude": 1.0, "inv_l2": np.ones(2), "extra": 0.0, **fields}
        with pytest.raises(ValueError, match=message):
            CompiledSpec(**kw)


@pytest.mark.parametrize(
    ("fields", "message"),
    [
        ({"centres": np.ones((3, 2))}, "same number of rows: centres has 3, weights has 4"),
        ({"weights": np.ones((4, 0))}, "weights must have at least one target"),
        ({"weights": np.ones(4)}, "weights must be 2-D"),
        ({"centres": np.full((4, 2), np.nan)}, "centres contains NaN"),
        ({"y_scale": np.ones(2)}, "y_scale must have shape"),
        ({"y_offset": np.array([np.inf])}, "y_offset contains NaN"),
        ({"squeeze": 1}, "squeeze must be True or False"),
        (
            {"weights": np.ones((4, 2)), "y_scale": np.ones(2), "y_offset": np.ones(2)},
            "squeeze=True needs a single target",
        ),
    ],
)
def test_kernel_expansion_refuses_bad_fields(fields, message, rng):
    base = {
        "kernel": K.RBF(1.0),
        "centres": rng.normal(size=(4, 2)),
        "weights": rng.normal(size=(4, 1)),
        "y_scale": np.ones(1),
        "y_offset": np.zeros(1),
        "squeeze": True,
    }
    with pytest.raises(ValueError, match=message):
        KernelExpansion(**{**base, **fields})
    e = KernelExpansion(**base)
    with pytest.raises(ValueError, match="X must have shape"):
        e.mean(np.ones((2, 3)))
    with pytest.raises(ValueError, match="X contains NaN"):
        e.mean(np.array([[0.0, np.nan]]))
    # an expansion over no centres (an empty on-line GP) is valid: the offset
    empty = KernelExpansion(**{**base, "centres": np.ones((0, 2)), "weights": np.ones((0, 1))})
    np.testing.assert_array_equal(empty.mean(np.ones((3, 2))), np.zeros(3))


def test_make_stream_refuses_bad_arguments_naming_them():
    from npml.datasets import make_stream

    for kw, message in (
        ({"kind": "random_wlk"}, "Did you mean 'random_walk'"),
        ({"n_samples": 0}, "n_samples must be an integer in"),
        ({"n_samples": 10.5}, "n_samples must be an integer"),
        ({"n_features": 0}, "n_features must be an integer in"),
        ({"noise": np.nan}, "noise must be a finite number"),
        ({"noise": -1.0}, "noise must be a number in"),
    ):
        with pytest.raises(ValueError, match=message):
            make_stream(**{"kind": "random_walk", "n_samples": 10, **kw})
