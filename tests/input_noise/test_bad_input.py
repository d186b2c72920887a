"""Bad and extreme input (issue 10 §5): clear errors, never NaN out."""

import numpy as np
import pytest
from sklearn.gaussian_process import GaussianProcessRegressor
from sklearn.gaussian_process import kernels as K

from npml.input_noise import (
    HessianCorrectedRegressor,
    NIGPRegressor,
    SIMEXRegressor,
    check_input_noise,
    extrapolate,
)

BIG = 2.0**996  # about 6.7e299: squares overflow float64
SMALL = 2.0**-996


def _data(n=30):
    rng = np.random.default_rng(0)
    X = rng.uniform(-1, 1, size=(n, 2))
    return X, np.sin(2 * X[:, 0]) + 0.3 * X[:, 1]


# ------------------------------------------------------------------------- extrapolate
@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"kind": "quadratc"}, "Did you mean 'quadratic'"),
        ({"kind": "cubic"}, "not a valid option"),
        ({"values": [[1.0, 2.0], [np.nan, 1.0], [2.0, 2.0]]}, "values contains NaN"),
        ({"values": [[1.0, 2.0], [np.inf, 1.0], [2.0, 2.0]]}, "values contains NaN"),
        ({"lambdas": [0.0, 1.0, np.nan]}, "lambdas contains NaN"),
        ({"lambdas": [0.0, 1.0, 1.0]}, "at least 3 distinct"),
        ({"lambdas": [0.0, 1.0], "kind": "linear", "values": [[1.0]]}, "1 rows"),
        ({"values": np.ones((2, 2))}, "2 rows but lambdas has 3"),
        ({"values": np.ones((3, 2, 2))}, "1-D or 2-D"),
        ({"at": np.nan}, "at must be a finite number"),
        ({"kind": "rational", "at": -5.0}, "pole"),
        ({"lambdas": "abc"}, "string"),
    ],
)
def test_extrapolate_refuses_bad_input_naming_the_argument(kwargs, message):
    args = {"lambdas": [0.0, 1.0, 2.0], "values": [[1.0, 2.0], [1.5, 2.5], [2.5, 3.0]]}
    args.update(kwargs)
    with pytest.raises(ValueError, match=message):
        extrapolate(**args)


@pytest.mark.parametrize("kind", ["quadratic", "linear", "rational"])
def test_extrapolate_is_exact_on_its_own_model_at_any_scale(kind):
    lam = np.array([0.0, 0.5, 1.0, 1.5, 2.0])
    if kind == "quadratic":
        curve, target = 3 - 2 * lam + 0.5 * lam**2, 3 + 2 + 0.5
    elif kind == "linear":
        curve, target = 3 - 2 * lam, 5.0
    else:
        c = np.geomspace(2.0, 200.0, 80)[10]  # on the profile grid: recovered exactly
        curve, target = 1 + 2 / (c + lam), 1 + 2 / (c - 1)
    for scale in (1.0, 1e300, 1e-300):
        out = extrapolate(lam, scale * curve, kind)
        assert isinstance(out, float)
        assert out == pytest.approx(scale * target, rel=1e-9)
        col = extrapolate(lam, np.stack([scale * curve, -scale * curve], 1), kind)
        np.testing.assert_allclose(col, [scale * target, -scale * target], rtol=1e-9)


# ------------------------------------------------------------------------ input noise
def test_input_noise_whose_variance_overflows_is_refused():
    with pytest.raises(ValueError, match="overflows float64; rescale X and input_noise"):
        check_input_noise(1e200, 2)
    with pytest.raises(ValueError, match="overflows"):
        check_input_noise([1.0, 1e200], 2)
    with pytest.raises(ValueError, match="input_noise must be 0-D or 1-D or 2-D"):
        check_input_noise(np.ones((2, 2, 2)), 2)
    with pytest.raises(ValueError, match="input_noise contains NaN"):
        check_input_noise([0.1, np.nan], 2)
    # Huge but representable covariances are fine (checked in relative terms).
    S = check_input_noise(np.diag([1e300, 2e300]), 2)
    np.testing.assert_array_equal(S, np.diag([1e300, 2e300]))


# ------------------------------------------------------------------ extreme-scale data
def _gp():
    return GaussianProcessRegressor(
        K.ConstantKernel(1.0) * K.RBF(1.0) + K.WhiteKernel(0.1), normalize_y=True, random_state=0
    )


@pytest.mark.filterwarnings("ignore::sklearn.exceptions.ConvergenceWarning")
@pytest.mark.parametrize("scale", [BIG, SMALL])
def test_targets_of_extreme_scale_give_the_scaled_unit_prediction(scale):
    X, y = _data()
    Xt = X[:6] + 0.05
    models = {
        "GP+H": lambda: HessianCorrectedRegressor(_gp(), input_noise=0.2),
        "SIMEX": lambda: SIMEXRegressor(_gp(), input_noise=0.2, n_replicates=2, random_state=0),
        "NIGP": lambda: NIGPRegressor(n_iter=1, max_optimizer_iter=20, random_state=0),
    }
    for name, make in models.items():
        mean0, std0 = make().fit(X, y).predict(Xt, return_std=True)
        mean, std = make().fit(X, y * scale).predict(Xt, return_std=True)
        assert np.all(np.isfinite(mean)) and np.all(np.isfinite(std)), name
        # Power-of-two scales are exact: the same model, in other units.
        np.testing.assert_allclose(mean, mean0 * scale, rtol=1e-9, err_msg=name)
        np.testing.assert_allclose(std, std0 * scale, rtol=1e-7, err_msg=name)


@pytest.mark.filterwarnings("ignore::sklearn.exceptions.ConvergenceWarning")
@pytest.mark.parametrize("scale", [BIG, SMALL])
def test_nigp_with_inputs_of_extreme_scale_is_the_unit_model_in_other_units(scale):
    X, y = _data()
    unit = NIGPRegressor(n_iter=1, max_optimizer_iter=20, random_state=0).fit(X, y)
    big = NIGPRegressor(n_iter=1, max_optimizer_iter=20, random_state=0).fit(X * scale, y)
    for a, b in zip(
        unit.predict(X[:5] + 0.05, return_std=True),
        big.predict((X[:5] + 0.05) * scale, return_std=True),
        strict=True,
    ):
        assert np.all(np.isfinite(b))
        np.testing.assert_allclose(b, a, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(
        big.kernel_.k2.length_scale, unit.kernel_.k2.length_scale * scale, rtol=1e-12
    )
    with np.errstate(over="ignore"):
        expected = unit.input_noise_variance_ * np.float64(scale) ** 2
    np.testing.assert_allclose(big.input_noise_variance_, expected, rtol=1e-12)
    # A user kernel in the units of X is rescaled with the data.
    k = K.ConstantKernel(1.0) * K.RBF([0.8, 1.2])
    a = NIGPRegressor(k, n_iter=1, max_optimizer_iter=20, random_state=0).fit(X, y)
    b = NIGPRegressor(
        K.ConstantKernel(1.0) * K.RBF([0.8 * scale, 1.2 * scale], (1e-5 * scale, 1e5 * scale)),
        n_iter=1,
        max_optimizer_iter=20,
        random_state=0,
    ).fit(X * scale, y)
    np.testing.assert_allclose(b.predict(X[:5] * scale), a.predict(X[:5]), rtol=1e-9)


def test_nigp_refuses_what_it_cannot_rescale_or_evaluate():
    X, y = _data()
    with pytest.raises(ValueError, match="DotProduct"):
        NIGPRegressor(K.DotProduct() + K.RBF(1.0), n_iter=1).fit(X * BIG, y)
    # Length scales of 1 on data spread over 1e300: every entry of K is exp(-inf).
    with pytest.raises(ValueError, match="far from the scale of X"):
        NIGPRegressor(K.RBF(1.0, "fixed"), n_iter=1, fit_initial_gp=False, random_state=0).fit(
            X * 1e300, y
        )
    with pytest.raises(ValueError, match="one standard deviation per feature"):
        NIGPRegressor(input_noise=[0.1, 0.2, 0.3]).fit(X, y)
    with pytest.raises(ValueError, match=">= 0"):
        NIGPRegressor(input_noise=[0.1, -0.2]).fit(X, y)


@pytest.mark.filterwarnings("ignore::sklearn.exceptions.ConvergenceWarning")
@pytest.mark.filterwarnings("ignore::RuntimeWarning")  # scikit-learn's GP fit on such data
def test_a_correction_that_overflows_is_refused_not_returned_as_nan():
    X, y = _data()
    model = HessianCorrectedRegressor(_gp(), input_noise=1e150).fit(X * 1e300, y)
    with pytest.raises(ValueError, match="correction overflows"):
        model.predict(X[:3] * 1e300)


# ------------------------------------------------------------ Hessians and their traces
def test_hessian_functions_refuse_bad_points_and_noise():
    from npml.input_noise import kernel_hessian_trace, model_hessian, model_hessian_trace

    X, y = _data()
    gp = GaussianProcessRegressor(K.RBF(1.0), alpha=1e-2, optimizer=None).fit(X, y)
    for fn in (model_hessian, lambda m, Z: model_hessian_trace(m, Z, 0.1)):
        with pytest.raises(ValueError, match="X contains NaN"):
            fn(gp, [[np.nan, 0.0]])
        with pytest.raises(ValueError, match="X has 3 features, but the model was fitted"):
            fn(gp, np.zeros((2, 3)))
        with pytest.raises(ValueError, match="X must be 2-D"):
            fn(gp, np.zeros(2))
    with pytest.raises(ValueError, match="input_noise has 3 standard deviations"):
        model_hessian_trace(gp, X[:2], [0.1, 0.1, 0.1])
    with pytest.raises(ValueError, match="positive semi-definite"):
        model_hessian_trace(gp, X[:2], [[1.0, 2.0], [2.0, 1.0]])
    with pytest.raises(ValueError, match="Sigma must have shape"):
        kernel_hessian_trace(K.RBF(1.0), X, X, np.eye(3))
    with pytest.raises(ValueError, match="X and Y must have the same number of features"):
        kernel_hessian_trace(K.RBF(1.0), X, np.zeros((4, 3)), np.eye(2))
    with pytest.raises(ValueError, match="not implemented for kernel"):
        kernel_hessian_trace(K.ExpSineSquared(), X, X, np.eye(2))


# ------------------------------------------------------------------- failed fits
def test_a_failed_fit_leaves_the_models_as_they_were(monkeypatch):
    import npml.input_noise._nigp as nigp_module

    X, y = _data()
    Xt = X[:5] + 0.05
    nigp = NIGPRegressor(n_iter=1, max_optimizer_iter=10, random_state=0).fit(X, y)
    gph = HessianCorrectedRegressor(
        GaussianProcessRegressor(K.RBF(1.0), alpha=1e-2, optimizer=None), input_noise=0.2
    ).fit(X, y)
    before = (nigp.predict(Xt, return_std=True), gph.predict(Xt), gph.input_noise_cov_.copy())

    def broken(*args, **kwargs):
        raise RuntimeError("optimiser failed")

    monkeypatch.setattr(nigp_module, "fit_gp_hyperparameters", broken)
    monkeypatch.setattr(GaussianProcessRegressor, "fit", broken)
    with pytest.raises(RuntimeError):
        nigp.fit(X * 3.0, y * 10.0)
    with pytest.raises(RuntimeError):
        gph.set_params(input_noise=0.5).fit(X * 3.0, y * 10.0)
    np.testing.assert_array_equal(nigp.predict(Xt, return_std=True)[0], before[0][0])
    np.testing.assert_array_equal(nigp.predict(Xt, return_std=True)[1], before[0][1])
    np.testing.assert_array_equal(gph.predict(Xt), before[1])
    np.testing.assert_array_equal(gph.input_noise_cov_, before[2])
