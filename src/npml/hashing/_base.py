"""Common machinery of the binary encoders: bits, packed codes, validation."""

from __future__ import annotations

from abc import ABCMeta, abstractmethod

import numpy as np
from sklearn.base import BaseEstimator, ClassNamePrefixFeaturesOutMixin, TransformerMixin
from sklearn.utils import check_random_state
from sklearn.utils.validation import check_is_fitted, validate_data

from ._dask import check_dask_input, encode_blocks, is_dask_array
from ._index import pack_bits

__all__ = ["BaseBinaryEncoder"]


class BaseBinaryEncoder(
    ClassNamePrefixFeaturesOutMixin, TransformerMixin, BaseEstimator, metaclass=ABCMeta
):
    """Base class: ``fit`` learns projections, ``transform`` gives bits, ``encode`` packs them.

    Subclasses implement ``_fit(X, rng)`` and ``_project(X) -> (n, n_bits)`` real scores; a
    bit is 1 where its score is >= 0.
    """

    @abstractmethod
    def _fit(self, X: np.ndarray, rng: np.random.RandomState) -> None:
        """Learn the hash functions from validated X."""

    @abstractmethod
    def _project(self, X: np.ndarray) -> np.ndarray:
        """Real scores (n, n_bits) of validated X; a bit is ``score >= 0``."""

    def __sklearn_tags__(self):
        tags = super().__sklearn_tags__()
        tags.transformer_tags.preserves_dtype = []  # codes are uint8 bits, whatever X is
        return tags

    def _max_bits(self, n_samples: int, n_features: int) -> int | None:
        """Largest ``n_bits`` the method supports for this data (None: no limit)."""
        return None

    def fit(self, X, y=None):
        """Learn the hash functions from ``X`` of shape (n_samples, n_features).

        Parameters
        ----------
        X : array-like of shape (n_samples, n_features)
        y : ignored

        Returns
        -------
        self
        """
        self._validate_params()
        if is_dask_array(X):
            if not hasattr(self, "_fit_dask"):
                raise ValueError(
                    f"{type(self).__name__} cannot be fitted from a dask array; fit it on a "
                    "numpy sample, or use RandomHyperplaneLSH, LinearSpectralHashing, "
                    "PCAHashing or ITQ, which fit from dask arrays."
                )
            X = check_dask_input(self, X)
        else:
            X = validate_data(self, X, dtype=np.float64)
        limit = self._max_bits(*X.shape)
        if limit is not None and self.n_bits > limit:
            raise ValueError(
                f"{type(self).__name__} gives at most {limit} bits for data with "
                f"{X.shape[1]} feature(s); got n_bits={self.n_bits}."
            )
        rng = check_random_state(getattr(self, "random_state", None))
        if is_dask_array(X):
            self._fit_dask(X, rng)
        else:
            self._fit(X, rng)
        return self

    @property
    def _n_features_out(self) -> int:
        return self.n_bits

    def project(self, X) -> np.ndarray:
        """Real-valued scores of shape (n_samples, n_bits); a bit is ``score >= 0``."""
        check_is_fitted(self)
        X = validate_data(self, X, dtype=np.float64, reset=False)
        return self._project(X)

    def transform(self, X) -> np.ndarray:
        """Binary codes as 0/1 bits.

        Parameters
        ----------
        X : array-like of shape (n_samples, n_features)

        Returns
        -------
        bits : ndarray of shape (n_samples, n_bits), uint8
            A dask array (computed block by block) for a dask input.
        """
        if is_dask_array(X):
            check_is_fitted(self)
            return encode_blocks(self, X, packed=False)
        return (self.project(X) >= 0).astype(np.uint8)

    def encode(self, X) -> np.ndarray:
        """Packed codes, the input of :class:`HammingIndex`.

        Returns
        -------
        codes : ndarray of shape (n_samples, ceil(n_bits / 8)), uint8
            Bit j is bit ``j % 8`` (least significant first) of byte ``j // 8``.  A dask
            array for a dask input.
        """
        if is_dask_array(X):
            check_is_fitted(self)
            return encode_blocks(self, X, packed=True)
        return pack_bits(self.transform(X))
