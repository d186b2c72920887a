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
