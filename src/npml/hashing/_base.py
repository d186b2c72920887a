"""Common machinery of the binary encoders: bits, packed codes, validation, safe scaling."""

from __future__ import annotations

import math
from abc import ABCMeta, abstractmethod

import numpy as np
from sklearn.base import BaseEstimator, ClassNamePrefixFeaturesOutMixin, TransformerMixin
from sklearn.utils import check_random_state
from sklearn.utils.validation import check_is_fitted, validate_data

from ..utils import check_array_arg, check_int_arg
from ..utils._sklearn_compat import validate_params
from ._dask import check_dask_input, encode_blocks, is_dask_array

__all__ = ["BaseBinaryEncoder", "pack_bits", "unpack_bits"]

# Data whose largest magnitude lies outside [2^-_EXP, 2^_EXP] is divided by a power of two
# at fit: second moments (X^T X, squared distances) then neither overflow nor underflow.
# Division by a power of two is exact, and every encoder's bits are invariant to a positive
# rescaling of the data, so the codes are those of the exactly representable rescaled data.
_EXP = 400
# Rows whose largest magnitude exceeds this are projected after an exact per-row rescaling
# (the sign of an affine score is invariant to it), so their products cannot overflow.
_ROW_BIG = 2.0**500


def pack_bits(bits) -> np.ndarray:
    """Pack 0/1 bits into codes, least significant bit first within each byte.

    Parameters
    ----------
    bits : array-like of shape (n_samples, n_bits)
        Zeros and ones (booleans or integers).

    Returns
    -------
    codes : ndarray of shape (n_samples, ceil(n_bits / 8)), uint8
        Bit j is bit ``j % 8`` of byte ``j // 8`` (the layout of :class:`HammingIndex`).
    """
    arr = check_array_arg(bits, "bits", ndim=2, dtype=None, allow_empty=True)
    if arr.dtype == bool:
        arr = arr.astype(np.uint8)
    elif arr.dtype.kind in "iuf":
        if arr.size and not np.all((arr == 0) | (arr == 1)):
            bad = arr[(arr != 0) & (arr != 1)].ravel()[0]
            raise ValueError(
                f"bits must hold only 0 and 1 (booleans or integers); found {bad!r}. Threshold "
                "real scores first, e.g. (scores >= 0)."
            )
        arr = arr.astype(np.uint8)
    else:
        raise ValueError(f"bits must hold 0/1 numbers or booleans; got dtype {arr.dtype}.")
    return np.packbits(arr, axis=1, bitorder="little")


def unpack_bits(codes, n_bits: int) -> np.ndarray:
    """Inverse of :func:`pack_bits`.

    Parameters
    ----------
    codes : array-like of shape (n_samples, n_bytes), uint8
        Packed codes with ``n_bytes >= ceil(n_bits / 8)``.
    n_bits : int
        Number of bits to unpack from each code (>= 1).

    Returns
    -------
    bits : ndarray of shape (n_samples, n_bits), uint8
    """
    n_bits = check_int_arg(n_bits, "n_bits", low=1)
    arr = check_array_arg(codes, "codes", ndim=2, dtype=None, allow_empty=True)
    if arr.dtype != np.uint8:
        if arr.dtype.kind not in "iu" or (arr.size and (arr.min() < 0 or arr.max() > 255)):
            raise ValueError(
                f"codes must be packed bytes (uint8, as returned by pack_bits or encode); got "
                f"dtype {arr.dtype}."
            )
        arr = arr.astype(np.uint8)
    need = -(-n_bits // 8)
    if arr.shape[1] < need:
        raise ValueError(
            f"codes of {arr.shape[1]} byte(s) hold at most {8 * arr.shape[1]} bits; n_bits="
            f"{n_bits} needs {need} bytes per code."
        )
    return np.unpackbits(arr, axis=1, count=n_bits, bitorder="little")


def power_of_two_scale(X: np.ndarray) -> float:
    """1.0 for data of ordinary magnitude, else the power of two that brings max|X| near 1."""
    big = max(float(X.max()), -float(X.min())) if X.size else 0.0  # no |X| copy
    if big == 0.0 or 2.0**-_EXP <= big <= 2.0**_EXP:
        return 1.0
    return math.ldexp(1.0, math.frexp(big)[1] - 1)  # max|X| / scale in [1, 2)


def affine_scores(X: np.ndarray, mean: np.ndarray, W: np.ndarray) -> np.ndarray:
    """``(X - mean) @ W`` in row blocks, without overflow to NaN for rows of extreme magnitude.

    Blocks keep the centred copy of X in cache.  Rows beyond 2^500 in magnitude are divided
    by a power of two first and their scores multiplied back, so their signs are exact and
    a score beyond the float range is returned as +-inf, never NaN.
    """
    n = X.shape[0]
    out = np.empty((n, W.shape[1]))
    centred = bool(np.any(mean))
    step = max(1024, (1 << 18) // max(X.shape[1], 1))
    for a in range(0, n, step):
        blk = X[a : a + step]
        if blk.size and max(float(blk.max()), -float(blk.min())) > _ROW_BIG:
            out[a : a + step] = _scaled_rows(blk, mean, W)
        elif centred:
            np.matmul(blk - mean, W, out=out[a : a + step])
        else:
            np.matmul(blk, W, out=out[a : a + step])
    return out


def _scaled_rows(X: np.ndarray, mean: np.ndarray, W: np.ndarray) -> np.ndarray:
    absmax = np.max(np.abs(X), axis=1)
    big = absmax > _ROW_BIG
    out = np.empty((X.shape[0], W.shape[1]))
    out[~big] = (X[~big] - mean) @ W
    s = np.ldexp(1.0, np.frexp(absmax[big])[1] - 1)[:, None]  # |row| / s in [1, 2)
    with np.errstate(over="ignore", under="ignore"):
        out[big] = ((X[big] / s - mean / s) @ W) * s
    return out


class BaseBinaryEncoder(
    ClassNamePrefixFeaturesOutMixin, TransformerMixin, BaseEstimator, metaclass=ABCMeta
):
    """Base class: ``fit`` learns projections, ``transform`` gives bits, ``encode`` packs them.

    Subclasses implement ``_fit(X, rng)`` and ``_project(X) -> (n, n_bits)`` real scores; a
    bit is 1 where its score is >= 0.  Data of extreme magnitude (max|X| beyond 2^±400) is
    divided by a power of two (``scale_``) before fitting and encoding; every encoder's bits
    are invariant to that rescaling, and for ordinary data ``scale_ = 1`` exactly.  A failed
    ``fit`` leaves the encoder as it was.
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

    def _scale_invariant(self) -> bool:
        """Whether the bits are invariant to a positive rescaling of the data."""
        return True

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
        state = dict(self.__dict__)
        try:
            return self._fit_checked(X)
        except BaseException:
            # atomic: a failed fit leaves every fitted attribute as it was
            self.__dict__.clear()
            self.__dict__.update(state)
            raise

    def _fit_checked(self, X):
        validate_params(self)
        if is_dask_array(X):
            if not hasattr(self, "_fit_dask"):
                raise ValueError(
                    f"{type(self).__name__} cannot be fitted from a dask array; fit it on a "
                    "numpy sample, or use RandomHyperplaneLSH, LinearSpectralHashing, "
                    "PCAHashing or ITQ, which fit from dask arrays."
                )
            X = check_dask_input(self, X)
            self.scale_ = 1.0
        else:
            X = validate_data(self, X, dtype=np.float64)
            self.scale_ = power_of_two_scale(X) if self._scale_invariant() else 1.0
            if self.scale_ != 1.0:
                X = X / self.scale_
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
        self._check_fitted_finite()
        return self

    def _check_fitted_finite(self) -> None:
        for name, value in vars(self).items():
            if name.endswith("_") and isinstance(value, np.ndarray) and value.dtype.kind == "f":
                if not np.all(np.isfinite(value)):
                    raise ValueError(
                        f"{type(self).__name__}.fit: the fitted {name} is not finite because X's "
                        "values are too large for its moments (dask input is not rescaled); "
                        "divide X by a constant (e.g. its largest magnitude) first."
                    )

    @property
    def _n_features_out(self) -> int:
        return self.n_bits

    def project(self, X) -> np.ndarray:
        """Real-valued scores of shape (n_samples, n_bits); a bit is ``score >= 0``.

        Parameters
        ----------
        X : array-like of shape (n_samples, n_features)
            Finite values.

        Returns
        -------
        scores : ndarray of shape (n_samples, n_bits), float64
            Never NaN (a score beyond the float range is +-inf with the right sign).
        """
        check_is_fitted(self)
        X = validate_data(self, X, dtype=np.float64, reset=False)
        scale = getattr(self, "scale_", 1.0)
        if scale != 1.0:
            X = X / scale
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
        return np.packbits(self.transform(X), axis=1, bitorder="little")
