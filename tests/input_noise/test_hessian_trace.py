"""The trace path tr(Sigma H) against the full Hessian and against finite differences."""

import numpy as np
import pytest
from sklearn.compose import TransformedTargetRegressor
from sklearn.gaussian_process import GaussianProcessRegressor
from sklearn.gaussian_process import kernels as K
from sklearn.neural_network import MLPRegressor
from sklearn.pipeline import make_pipeline
from sklearn.preprocessing import StandardScaler
from sklearn.utils.estimator_checks import check_regressor_multioutput

from npml.gaussian_process import SparseOnlineGPRegressor, kernel_derivatives
from npml.input_noise import (
    HessianCorrectedRegressor,
    NIGPRegressor,
    kernel_hessian_trace,
    model_hessian,
    model_hessian_trace,
)

D = 3
KERNELS = {
    "rbf-iso": K.RBF(0.9),
    "rbf-ard": K.RBF([0.7, 1.3, 2.0]),
    "matern0.5-iso": K.Matern(1.1, nu=0.5),
    "matern0.5-ard": K.Matern([0.8, 1.5, 1.2], nu=0.5),
    "matern1.5-ard": K.Matern([0.8, 1.5, 1.2], nu=1.5),
    "matern2.5-iso": K.Matern(1.4, nu=2.5),
    "matern2.5-ard": K.Matern([0.6, 1.0, 1.9], nu=2.5),
    "matern-inf-ard": K.Matern([0.6, 1.0, 1.9], nu=np.inf),
    "rq-iso": K.RationalQuadratic(1.2, alpha=0.7),
    "rq-ard-as-sum": K.RationalQuadratic(0.9, alpha=2.5) + K.RBF([1.0, 0.5, 2.0]),
    "const*rbf+white": K.ConstantKernel(2.5) * K.RBF([0.7, 1.3, 2.0]) + K.WhiteKernel(0.1),
    "rbf*const+matern": K.RBF(1.1) * K.ConstantKernel(0.4) + K.Matern(0.9, nu=1.5),
    "const*(rbf+rq)": K.ConstantKernel(1.7) * (K.RBF(1.0) + K.RationalQuadratic(1.5, 1.0)),
    # Fallback nodes (full Hessian of the node):
    "rbf*matern": K.RBF([1.0, 0.8, 1.2]) * K.Matern(1.3, nu=2.5),
    "dot**2+rbf": K.DotProduct(0.5) ** 2 + K.RBF(1.0),
    "dot+const": K.DotProduct(1.0) + K.ConstantKernel(0.3),
}


def _sigmas(rng):
    A = rng.standard_normal((D, D))
    return {
        "full": 0.05 * A @ A.T,
        "diag": np.diag([0.04, 0.01, 0.09]),
        "rank1": 0.1 * np.outer(A[0], A[0]),
        "zero": np.zeros((D, D)),
    }


def _fd_trace(f, X, Sigma, h=1e-3):
    """sum_k lambda_k v_k^T H v_k by central second differences along Sigma's eigenvectors."""
    w, V = np.linalg.eigh(Sigma)
    out = 0.0
    for lam, v in zip(w, V.T, strict=True):
        if lam <= 0:
            continue
        e = h * v
        out = out + lam * (f(X + e) - 2 * f(X) + f(X - e)) / h**2
    return out


@pytest.mark.parametrize("name", sorted(KERNELS))
def test_kernel_trace_matches_full_hessian_and_finite_differences(rng, name):
    kernel = KERNELS[name]
    X = rng.uniform(-1.5, 1.5, size=(7, D))
    Y = rng.uniform(-1.5, 1.5, size=(5, D))
    for label, S in _sigmas(rng).items():
        T = kernel_hessian_trace(kernel, X, Y, S)
        assert T.shape == (7, 5)
        _, _, H = kernel_derivatives(kernel, X, Y, order=2)
        full = np.einsum("ab,nmab->nm", S, H)
        np.testing.assert_allclose(T, full, rtol=1e-10, atol=1e-12, err_msg=label)
        # WhiteKernel contributes nothing between distinct point sets; k(X, Y) = kernel(X, Y).
        fd = _fd_trace(lambda Z: kernel(Z, Y), X, S)
        np.testing.assert_allclose(T, fd, rtol=2e-4, atol=2e-6, err_msg=label)


@pytest.mark.parametrize(
    "kernel",
    [
        K.RBF([0.7, 1.3, 2.0]),
        K.Matern(1.1, nu=0.5),
        K.Matern([0.8, 1.5, 1.2], nu=1.5),
        K.Matern([0.6, 1.0, 1.9], nu=2.5),
        K.RationalQuadratic(1.2, alpha=0.7),
    ],
    ids=lambda k: repr(k),
)
def test_fused_profiles_equal_the_generic_profile_path(rng, kernel):
    from npml.input_noise import radial_hessian_trace
    from npml.input_noise._hessian_trace import _radial_kind
    from npml.kernels import describe_kernel, radial_profile

    X = rng.uniform(-1.5, 1.5, size=(6, D))
    Y = np.vstack([X[:2], rng.uniform(-1.5, 1.5, size=(4, D))])  # r = 0 included
    S = _sigmas(rng)["full"]
    name, extra = _radial_kind(kernel)
    desc = describe_kernel(kernel)
    fused = radial_hessian_trace(name, kernel.length_scale, X, Y, S, extra=extra)
    generic = radial_hessian_trace(
        lambda r2, order: radial_profile(desc.code, r2, desc.extra, order),
        kernel.length_scale,
        X,
        Y,
        S,
    )
    np.testing.assert_allclose(fused, generic, rtol=1e-12, atol=1e-14)
    with pytest.raises(ValueError, match=r"profile='gauss' is not a valid option"):
        radial_hessian_trace("gauss", 1.0, X, Y, S)


def test_matern_half_at_a_centre_uses_the_documented_zero_convention():
    kernel = K.Matern(1.0, nu=0.5)
    Y = np.array([[0.2, -0.1, 0.4]])
    S = np.eye(D) * 0.1
    T = kernel_hessian_trace(kernel, Y, Y, S)
    _, _, H = kernel_derivatives(kernel, Y, Y, order=2)
    assert T[0, 0] == 0.0 == np.einsum("ab,nmab->nm", S, H)[0, 0]


def _data(rng, n=70, n_out=1):
    X = rng.uniform(-2, 2, size=(n, D))
    Y = np.stack(
        [np.sin(X[:, 0] * (t + 1)) * np.cos(X[:, 1]) + X[:, 2] ** 2 for t in range(n_out)], 1
    )
    Y += 0.05 * rng.standard_normal(Y.shape)
    return X, (Y[:, 0] if n_out == 1 else Y)


def _mlp(activation, layers=(9, 6)):
    return MLPRegressor(
        hidden_layer_sizes=layers,
        activation=activation,
        solver="lbfgs",
        max_iter=200,
        random_state=0,
    )


MODELS = {
    "gpr-normalized": lambda: GaussianProcessRegressor(
        K.ConstantKernel(1.5) * K.RBF([1.0, 0.7, 1.4]) + K.WhiteKernel(0.01),
        normalize_y=True,
        optimizer=None,
    ),
    "gpr-matern": lambda: GaussianProcessRegressor(
        K.Matern([1.0, 0.7, 1.4], nu=1.5), alpha=1e-2, optimizer=None
    ),
    "sogp": lambda: SparseOnlineGPRegressor(K.Matern([1.0, 1.3, 0.9], nu=2.5), capacity=30),
    "nigp": lambda: NIGPRegressor(
        K.ConstantKernel(1.0, "fixed") * K.RBF([1.5, 1.5, 1.5], "fixed"),
        n_iter=1,
        random_state=0,
    ),
    "mlp-tanh": lambda: _mlp("tanh"),
    "mlp-logistic-deep": lambda: _mlp("logistic", (6, 5, 4)),
    "mlp-identity": lambda: _mlp("identity"),
    "pipeline-gp": lambda: make_pipeline(
        StandardScaler(), GaussianProcessRegressor(K.RBF(1.0), alpha=1e-2, optimizer=None)
    ),
    "ttr-mlp": lambda: TransformedTargetRegressor(
        make_pipeline(StandardScaler(), _mlp("tanh")), transformer=StandardScaler()
    ),
}


@pytest.mark.filterwarnings("ignore::sklearn.exceptions.ConvergenceWarning")
@pytest.mark.parametrize("name", sorted(MODELS))
def test_model_trace_matches_full_hessian_and_finite_differences(rng, name):
    X, y = _data(rng)
    model = MODELS[name]().fit(X * 1.5 + 0.5, y * 2 + 1)  # exercises the chain rule
    Xt = rng.uniform(-2, 2, size=(6, D)) * 1.5 + 0.5
    for label, S in _sigmas(rng).items():
        T = model_hessian_trace(model, Xt, S)
        assert T.shape == (6, 1)
        full = np.einsum("ab,nabt->nt", S, model_hessian(model, Xt))
        np.testing.assert_allclose(T, full, rtol=1e-9, atol=1e-12, err_msg=label)
        fd = _fd_trace(lambda Z: model.predict(Z).reshape(len(Z), -1), Xt, S)
        np.testing.assert_allclose(T, fd, rtol=3e-4, atol=3e-5, err_msg=label)


@pytest.mark.filterwarnings("ignore::sklearn.exceptions.ConvergenceWarning")
@pytest.mark.parametrize("name", ["gpr-normalized", "mlp-tanh", "ttr-mlp"])
def test_multi_output_trace(rng, name):
    X, Y = _data(rng, n_out=3)
    model = MODELS[name]().fit(X, Y)
    Xt = rng.uniform(-2, 2, size=(5, D))
    S = _sigmas(rng)["full"]
    T = model_hessian_trace(model, Xt, S)
    assert T.shape == (5, 3)
    np.testing.assert_allclose(
        T, np.einsum("ab,nabt->nt", S, model_hessian(model, Xt)), rtol=1e-9, atol=1e-12
    )


@pytest.mark.filterwarnings("ignore::sklearn.exceptions.ConvergenceWarning")
def test_corrected_prediction_is_base_minus_half_trace_for_every_target_shape(rng):
    X, Y = _data(rng, n_out=3)
    S = _sigmas(rng)["full"]
    Xt = rng.uniform(-2, 2, size=(5, D))
    for target in (Y, Y[:, :1], Y[:, 0]):
        model = HessianCorrectedRegressor(MODELS["gpr-normalized"](), input_noise=S)
        model.fit(X, target)
        base = model.estimator_.predict(Xt)
        full = np.einsum("ab,nabt->nt", S, model_hessian(model.estimator_, Xt))
        pred = model.predict(Xt)
        assert pred.shape == base.shape
        np.testing.assert_allclose(pred, base - 0.5 * full.reshape(base.shape), rtol=1e-10)
        zero = HessianCorrectedRegressor(MODELS["gpr-normalized"](), input_noise=0.0)
        np.testing.assert_array_equal(zero.fit(X, target).predict(Xt), base)


@pytest.mark.filterwarnings("ignore::sklearn.exceptions.ConvergenceWarning")
@pytest.mark.parametrize("noise", [0.0, 0.3])
def test_default_gp_passes_the_multioutput_check(noise):
    # Issue 10: the default GP failed with "cannot reshape array of size 55 into (11,1)".
    check_regressor_multioutput(
        "HessianCorrectedRegressor", HessianCorrectedRegressor(input_noise=noise)
    )
