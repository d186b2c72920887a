"""Transfer learning between robots by linear alignment of PCA subspaces (report §3.4, eqs. 17-18).

Both data sets (rows ``d = (q, x)``: joint angles and end-effector positions, or any robot
data) are standardised (centred, each column divided by its standard deviation) and
projected on their first ``J`` principal components, ``s = B_s (d^s - mu_s)`` and
``t = B_t (d^t - mu_t)``.  A linear map ``t = A s`` (eq. 17) between the latent spaces is
then found in one of two ways:

* ``method="direct"`` — paired data (the same task run on both robots, row i of one set
  corresponding to row i of the other): least squares, eq. (18),
  ``A = Sigma_ts Sigma_ss^{-1}`` (the report writes the transposed, row-vector form
  ``Sigma_ss^{-1} Sigma_ts``).
* ``method="rough"`` — no correspondence, sets of any sizes: the Gaussian distributions of
  the latent points are matched (minimum KL divergence), ``Sigma_tt = A Sigma_ss A^T``,
  solved by ``A = U_t Lambda_t^{1/2} Lambda_s^{-1/2} U_s^T``.  The solution is determined
  only up to an orthogonal factor; this one maps the source's principal axes on the
  target's, with the sign of each axis fixed by the third moment (skewness) of the data
  along it, so that the choice does not depend on the arbitrary signs of an eigen-solver.

A source point is transferred by ``d^t = mu_t + B_t^+ A B_s (d^s - mu_s)`` (``B^+``: the PCA
reconstruction), which ``predict`` returns in the target's original units.
"""

from __future__ import annotations

from numbers import Integral
from typing import ClassVar

import numpy as np
from sklearn.base import BaseEstimator, MultiOutputMixin, RegressorMixin
from sklearn.utils._param_validation import Interval, StrOptions
from sklearn.utils.validation import check_array, check_is_fitted, validate_data

from ..utils import check_array_arg

__all__ = ["LinearTaskAlignment"]


def _pca(D: np.ndarray, J: int):
    """Standardise and take the first J principal axes; returns mean, scale, axes, variances."""
    mean = D.mean(0)
    scale = D.std(0)
    scale = np.where(scale > 0, scale, 1.0)
    Z = (D - mean) / scale
    cov = Z.T @ Z / Z.shape[0]  # the same normalisation as the scaling: unit total
    evals, evecs = np.linalg.eigh(cov)
    order = np.argsort(evals)[::-1][:J]
    B = evecs[:, order].T  # (J, d)
    # Deterministic signs: the largest-magnitude loading of each axis is positive.
    flip = np.sign(B[np.arange(J), np.argmax(np.abs(B), axis=1)])
    B *= np.where(flip == 0, 1.0, flip)[:, None]
    return mean, scale, B, np.maximum(evals[order], 0.0)


class LinearTaskAlignment(MultiOutputMixin, RegressorMixin, BaseEstimator):
    """Map one robot's data onto another's through a linear map between PCA subspaces.

    Parameters
    ----------
    n_components : int, default=3
        The common latent dimension ``J`` (at most the smaller data dimension).
    method : {"direct", "rough"}, default="direct"
        ``"direct"``: paired rows, least squares (eq. 18). ``"rough"``: unpaired sets,
        matching the latent Gaussian distributions; ``y`` may then have any number of rows.

    Attributes
    ----------
    A_ : ndarray of shape (n_components, n_components)
        The latent map ``t = A s``.
    source_mean_, source_scale_, target_mean_, target_scale_ : ndarray
        Standardisation of each data set.
    source_components_ : ndarray of shape (n_components, n_features_in_)
    target_components_ : ndarray of shape (n_components, n_targets)
    source_variances_, target_variances_ : ndarray of shape (n_components,)
        Variances along the kept principal axes (standardised units).
    explained_variance_ratio_ : tuple of float
        Share of the (standardised) variance kept by the J axes, source then target.
    n_features_in_ : int

    Examples
    --------
    >>> import numpy as np
    >>> from npml.robotics import LinearTaskAlignment
    >>> rng = np.random.default_rng(0)
    >>> S = rng.normal(size=(200, 4))
    >>> T = S @ rng.normal(size=(4, 5)) + 1.0
    >>> model = LinearTaskAlignment(n_components=4).fit(S, T)
    >>> bool(np.allclose(model.predict(S), T))
    True
    """

    _parameter_constraints: ClassVar[dict] = {
        "n_components": [Interval(Integral, 1, None, closed="left")],
        "method": [StrOptions({"direct", "rough"})],
    }

    def __init__(self, n_components=3, *, method="direct"):
        self.n_components = n_components
        self.method = method

    def __sklearn_tags__(self):
        tags = super().__sklearn_tags__()
        tags.target_tags.multi_output = True
        tags.target_tags.single_output = True
        tags.regressor_tags.poor_score = True  # "rough" ignores the pairing by design
        return tags

    def fit(self, X, y):
        """Fit the alignment of the source data ``X`` to the target data ``y``.

        Parameters
        ----------
        X : array-like of shape (n_samples, n_source_features)
            Source-task data.
        y : array-like of shape (n_target_samples, n_target_features) or (n_target_samples,)
            Target-task data: paired with ``X`` row by row for ``method="direct"``
            (``n_target_samples == n_samples``), any number of rows for ``"rough"``.

        Returns
        -------
        self
        """
        self._validate_params()
        if self.method == "direct":
            X, y = validate_data(self, X, y, multi_output=True, y_numeric=True)
        else:
            X = validate_data(self, X)
            y = check_array(y, ensure_2d=False, input_name="y")
        # magnitudes whose covariances would overflow are refused; string arrays, which
        # scikit-learn passes through as y, too
        X = check_array_arg(X, "X", ndim=2, max_abs=1e150)
        y = check_array_arg(y, "y", ndim=(1, 2), max_abs=1e150)
        self._y_1d = y.ndim == 1
        T = y.reshape(y.shape[0], -1).astype(float)
        J = self.n_components
        limit = min(X.shape[1], T.shape[1])
        if J > limit:
            raise ValueError(
                f"n_components={J} exceeds the smaller data dimension ({limit}); choose at "
                f"most {limit}."
            )
        if X.shape[0] < 2 or T.shape[0] < 2:
            raise ValueError(
                "each data set needs at least 2 samples to estimate covariances; got "
                f"n_samples = {min(X.shape[0], T.shape[0])}."
            )
        self.source_mean_, self.source_scale_, Bs, self.source_variances_ = _pca(X, J)
        self.target_mean_, self.target_scale_, Bt, self.target_variances_ = _pca(T, J)
        S = ((X - self.source_mean_) / self.source_scale_) @ Bs.T
        Tl = ((T - self.target_mean_) / self.target_scale_) @ Bt.T
        if self.method == "direct":
            # least squares t = A s over the pairs: A = Sigma_ts Sigma_ss^{-1}
            A_T, *_ = np.linalg.lstsq(S, Tl, rcond=None)
            self.A_ = A_T.T
        else:
            # In the PCA bases both latent covariances are diagonal (U = I), so
            # A = Lambda_t^{1/2} Lambda_s^{-1/2}, axis signs matched by skewness.
            lam_s = np.where(self.source_variances_ > 0, self.source_variances_, 1.0)
            ratio = np.sqrt(self.target_variances_ / lam_s)
            sign = np.sign(self._skew(Tl)) * np.sign(self._skew(S))
            self.A_ = np.diag(ratio * np.where(sign == 0, 1.0, sign))
        self.source_components_, self.target_components_ = Bs, Bt
        total_s = X.shape[1] if X.shape[1] else 1
        total_t = T.shape[1] if T.shape[1] else 1
        self.explained_variance_ratio_ = (
            float(self.source_variances_.sum() / total_s),
            float(self.target_variances_.sum() / total_t),
        )
        self.n_targets_ = T.shape[1]
        return self

    @staticmethod
    def _skew(L: np.ndarray) -> np.ndarray:
        return (L**3).mean(0)

    def transform_latent(self, X) -> np.ndarray:
        """Latent source coordinates mapped into the target's latent space, ``A B_s (d - mu_s)``.

        Parameters
        ----------
        X : array-like of shape (n_samples, n_source_features)

        Returns
        -------
        T : ndarray of shape (n_samples, n_components)
        """
        check_is_fitted(self)
        X = validate_data(self, X, reset=False)
        S = ((X - self.source_mean_) / self.source_scale_) @ self.source_components_.T
        return S @ self.A_.T

    def predict(self, X) -> np.ndarray:
        """Transfer source points into the target's original units.

        Parameters
        ----------
        X : array-like of shape (n_samples, n_source_features)

        Returns
        -------
        D : ndarray of shape (n_samples, n_target_features) (or (n_samples,) for 1-D y)
        """
        Tl = self.transform_latent(X)
        out = self.target_mean_ + (Tl @ self.target_components_) * self.target_scale_
        return out.ravel() if self._y_1d else out
