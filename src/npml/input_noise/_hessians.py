"""Input-noise covariances, and exact input Hessians of fitted regressors.

``model_hessian(model, X)`` returns d^2 g / dx dx^T of a fitted regressor's prediction,
computed from the model itself (no finite differences):

* kernel-expansion models (scikit-learn ``GaussianProcessRegressor``, npml's GPs):
  :func:`npml.gaussian_process.predict_hessian`;
* scikit-learn ``MLPRegressor`` with a smooth activation (``tanh``, ``logistic``,
  ``identity``), any depth: second-order forward propagation through the weights;
* a ``Pipeline`` of ``StandardScaler`` steps followed by a supported model (chain rule with
  the diagonal scaling), and a ``TransformedTargetRegressor`` whose transformer is a
  ``StandardScaler`` (the Hessian scales with the target's standard deviation).
"""

from __future__ import annotations

import numpy as np
from sklearn.compose import TransformedTargetRegressor
from sklearn.neural_network import MLPRegressor
from sklearn.pipeline import Pipeline
from sklearn.preprocessing import StandardScaler
from sklearn.utils.validation import check_is_fitted

from ..gaussian_process import predict_hessian
from ..kernels import has_kernel_expansion
from ..utils import check_array_arg, check_int_arg

__all__ = [
    "check_hessian_support",
    "check_input_noise",
    "mlp_hessian",
    "model_hessian",
    "power_of_two_scale",
    "supports_hessian",
]

_BLOCK = 2_000_000  # entries of one (chunk, units, d, d) block


def check_input_noise(input_noise, n_features: int) -> np.ndarray:
    """Turn ``input_noise`` into a validated (n_features, n_features) covariance matrix.

    Parameters
    ----------
    input_noise : float, array-like of shape (n_features,) or (n_features, n_features)
        A scalar standard deviation (the same for every feature), a vector of per-feature
        standard deviations, or a full covariance matrix.
    n_features : int

    Returns
    -------
    Sigma : ndarray of shape (n_features, n_features)

    Raises
    ------
    ValueError
        For a negative or non-finite standard deviation, a vector of the wrong length, a
        matrix that is not square, symmetric and positive semi-definite, or a standard
        deviation whose square (the variance) overflows float64.
    """
    n_features = check_int_arg(n_features, "n_features", low=1)
    a = check_array_arg(input_noise, "input_noise", ndim=(0, 1, 2))
    if a.ndim == 0:
        if a < 0:
            raise ValueError(f"input_noise is a standard deviation and must be >= 0; got {a}.")
        S = np.eye(n_features) * _variance(a)
    elif a.ndim == 1:
        if a.shape[0] != n_features:
            raise ValueError(
                f"input_noise has {a.shape[0]} standard deviations but X has {n_features} "
                "features; give one per feature, a scalar, or a full covariance matrix."
            )
        if np.any(a < 0):
            raise ValueError("input_noise standard deviations must be >= 0.")
        S = np.diag(_variance(a))
    else:
        if a.shape != (n_features, n_features):
            raise ValueError(
                f"input_noise covariance has shape {a.shape}; expected "
                f"({n_features}, {n_features}) for {n_features} features."
            )
        scale = float(np.max(np.abs(a))) or 1.0
        if not np.allclose(a / scale, a.T / scale, rtol=1e-10, atol=1e-12):
            raise ValueError("input_noise covariance matrix must be symmetric.")
        w = np.linalg.eigvalsh(0.5 * (a + a.T) / scale)
        if w.min() < -1e-10 * max(1.0, abs(w).max()):
            raise ValueError(
                f"input_noise covariance matrix must be positive semi-definite; its smallest "
                f"eigenvalue is {w.min() * scale:.3g}."
            )
        S = 0.5 * (a + a.T)
    return S


def _variance(sd: np.ndarray) -> np.ndarray:
    with np.errstate(over="ignore"):
        var = np.square(sd)
    if not np.all(np.isfinite(var)):
        raise ValueError(
            f"input_noise standard deviation {float(np.max(sd)):.3g} squares to a variance "
            "that overflows float64; rescale X and input_noise together (for example to "
            "unit scale)."
        )
    return var


def check_points(model, X, name: str = "X") -> np.ndarray:
    """``X`` as a finite 2-D float array with the model's number of features.

    Entries above 1e150 in magnitude are refused: squared distances (and the Hessians'
    products of differences) of such points overflow float64.
    """
    X = check_array_arg(X, name, ndim=2, max_abs=1e150)
    n_in = getattr(model, "n_features_in_", None)
    if n_in is not None and X.shape[1] != n_in:
        raise ValueError(f"{name} has {X.shape[1]} features, but the model was fitted with {n_in}.")
    return X


def power_of_two_scale(a: np.ndarray, *, big: float = 1e100, small: float = 1e-100) -> float:
    """``2**k`` near ``max|a|`` if that magnitude is extreme (above ``big`` or below
    ``small``), else 1.0.

    Dividing by a power of two is exact in floating point, so data of ordinary scale are
    untouched and extreme data (whose squares overflow or underflow) can be brought to unit
    scale without rounding.
    """
    m = float(np.max(np.abs(a))) if np.size(a) else 0.0
    if m == 0.0 or small <= m <= big:
        return 1.0
    return float(2.0 ** np.round(np.log2(m)))


_ACTIVATIONS = {
    # name: (f, f', f'') as functions of the pre-activation z
    "identity": (lambda z: z, lambda z: np.ones_like(z), lambda z: np.zeros_like(z)),
    "tanh": (
        np.tanh,
        lambda z: 1.0 - np.tanh(z) ** 2,
        lambda z: -2.0 * np.tanh(z) * (1.0 - np.tanh(z) ** 2),
    ),
    "logistic": (
        lambda z: 1.0 / (1.0 + np.exp(-z)),
        lambda z: (s := 1.0 / (1.0 + np.exp(-z))) * (1.0 - s),
        lambda z: (s := 1.0 / (1.0 + np.exp(-z))) * (1.0 - s) * (1.0 - 2.0 * s),
    ),
}


def _check_mlp(mlp: MLPRegressor) -> None:
    if mlp.activation == "relu":
        raise ValueError(
            "an MLPRegressor with activation='relu' is piecewise linear: its Hessian is zero "
            "almost everywhere, so the Hessian correction would do nothing. Use a smooth "
            "activation ('tanh', 'logistic' or 'identity')."
        )
    if mlp.activation not in _ACTIVATIONS:
        raise ValueError(f"unsupported MLP activation {mlp.activation!r}.")


def mlp_hessian(mlp: MLPRegressor, X) -> np.ndarray:
    """Exact input Hessian of a fitted ``MLPRegressor``, from its weights.

    Second-order forward propagation: with ``J_l = dh_l/dx`` and ``T_l = d^2 h_l/dx^2``,
    ``z_l = h_{l-1} W_l + b_l``, ``h_l = s(z_l)``::

        dz = J_{l-1} W_l,  d2z = T_{l-1} W_l,
        J_l = s'(z) dz,    T_l = s''(z) dz dz^T + s'(z) d2z,

    and the (identity) output layer is linear.

    Parameters
    ----------
    mlp : fitted MLPRegressor with activation in {"tanh", "logistic", "identity"}
    X : array-like of shape (n_samples, n_features)

    Returns
    -------
    H : ndarray of shape (n_samples, n_features, n_features, n_outputs)
    """
    check_is_fitted(mlp, "coefs_")
    _check_mlp(mlp)
    X = check_points(mlp, X)
    f, df, d2f = _ACTIVATIONS[mlp.activation]
    n, d = X.shape
    widest = max(W.shape[1] for W in mlp.coefs_)
    chunk = max(1, _BLOCK // (widest * d * d))
    out = np.empty((n, d, d, mlp.coefs_[-1].shape[1]))
    for start in range(0, n, chunk):
        h = X[start : start + chunk]
        m = h.shape[0]
        J = np.broadcast_to(np.eye(d), (m, d, d)).copy()  # (m, units, d): dh/dx
        T = np.zeros((m, d, d, d))  # (m, units, d, d)
        last = len(mlp.coefs_) - 1
        for layer, (W, b) in enumerate(zip(mlp.coefs_, mlp.intercepts_, strict=True)):
            z = h @ W + b
            dz = np.einsum("mud,uv->mvd", J, W)
            d2z = np.einsum("muab,uv->mvab", T, W)
            if layer == last:  # identity output activation of a regressor
                T = d2z
                break
            s1, s2 = df(z), d2f(z)
            T = s2[:, :, None, None] * dz[:, :, :, None] * dz[:, :, None, :] + (
                s1[:, :, None, None] * d2z
            )
            J = s1[:, :, None] * dz
            h = f(z)
        out[start : start + m] = np.moveaxis(T, 1, -1)
    return out


def check_hessian_support(model) -> None:
    """Raise ``ValueError`` (saying why) unless :func:`model_hessian` can handle ``model``.

    Works on unfitted models, so a meta-estimator can refuse before a slow fit.
    """

    if isinstance(model, Pipeline):
        *pre, (_, last) = model.steps
        for name, step in pre:
            if not isinstance(step, StandardScaler):
                raise ValueError(
                    f"pipeline step {name!r} ({type(step).__name__}) is not a StandardScaler; "
                    "only StandardScaler steps before the model are supported."
                )
        check_hessian_support(last)
    elif isinstance(model, TransformedTargetRegressor):
        if model.func is not None or not (
            model.transformer is None or isinstance(model.transformer, StandardScaler)
        ):
            raise ValueError(
                "TransformedTargetRegressor is supported with a StandardScaler transformer only."
            )
        check_hessian_support(model.regressor)
    elif isinstance(model, MLPRegressor):
        _check_mlp(model)
    elif not has_kernel_expansion(model):
        raise ValueError(
            f"cannot compute an exact input Hessian of {type(model).__name__}; supported: "
            "GaussianProcessRegressor, npml GP models, MLPRegressor (smooth activation), "
            "and Pipelines / TransformedTargetRegressors of these with StandardScaler."
        )


def supports_hessian(model) -> bool:
    """Whether :func:`model_hessian` can differentiate ``model`` (unfitted is fine)."""
    try:
        check_hessian_support(model)
    except ValueError:
        return False
    return True


def model_hessian(model, X) -> np.ndarray:
    """Exact input Hessian of a fitted regressor's prediction.

    Parameters
    ----------
    model : fitted regressor
        See the module docstring for what is supported.
    X : array-like of shape (n_samples, n_features)

    Returns
    -------
    H : ndarray of shape (n_samples, n_features, n_features, n_outputs)
        Always with the trailing output axis (length 1 for a single target).
    """
    check_hessian_support(model)
    X = check_points(model, X)
    if isinstance(model, Pipeline):
        *pre, (_, last) = model.steps
        scale = np.ones(X.shape[1])
        Z = X
        for _, step in pre:
            Z = step.transform(Z)
            if step.scale_ is not None:
                scale = scale / step.scale_
        H = model_hessian(last, Z)
        return H * scale[None, :, None, None] * scale[None, None, :, None]
    if isinstance(model, TransformedTargetRegressor):
        check_is_fitted(model, "regressor_")
        t = model.transformer_
        H = model_hessian(model.regressor_, X)
        s = np.ones(H.shape[-1]) if t.scale_ is None else t.scale_
        return H * s
    if isinstance(model, MLPRegressor):
        return mlp_hessian(model, X)
    H = predict_hessian(model, X)
    return H[..., None] if H.ndim == 3 else H
