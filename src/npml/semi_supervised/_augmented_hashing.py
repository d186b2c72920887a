"""Augmented hashing for semi-supervised scenarios (report §6.1; Bodó & Csató 2014)."""

from __future__ import annotations

from numbers import Integral
from typing import ClassVar

import numpy as np
from sklearn.base import BaseEstimator, TransformerMixin, clone
from sklearn.svm import SVC
from sklearn.utils import check_random_state
from sklearn.utils._param_validation import HasMethods, Interval, StrOptions
from sklearn.utils.validation import check_is_fitted, validate_data

from ..hashing import LinearSpectralHashing, pack_bits
from ._laprls import LaplacianRLS
from ._s3vm import LinearS3VM
from ._validation import check_partial_labels

__all__ = ["AugmentedHashing", "class_similarity", "spectral_code_matrix"]


def class_similarity(X, y, classes, kind: str = "centers") -> np.ndarray:
    """Similarities A (k x k, zero diagonal, non-negative) between the labelled classes.

    ``"centers"``: dot products of the class centres (clipped at 0).  ``"svm-margin"``: for
    each pair of classes a linear SVM on their labelled points, and the inverse squared
    margin ``||w||^2`` (a small margin = similar, hard-to-separate classes).
    """
    k = len(classes)
    A = np.zeros((k, k))
    if kind == "centers":
        C = np.array([X[y == c].mean(0) for c in classes])
        A = np.clip(C @ C.T, 0.0, None)
    else:
        for i in range(k):
            for j in range(i + 1, k):
                m = (y == classes[i]) | (y == classes[j])
                svm = SVC(kernel="linear", C=1.0).fit(X[m], y[m] == classes[i])
                A[i, j] = A[j, i] = float(np.sum(svm.coef_**2))
    np.fill_diagonal(A, 0.0)
    return A


def spectral_code_matrix(A: np.ndarray) -> np.ndarray:
    """Data-dependent ECOC matrix: ``min tr(C^T L C)`` s.t. ``C^T 1 = 0``, ``C^T C = I``.

    The solution is the eigenvectors of ``L = D - A`` after the constant one, thresholded to
    +-1; constant columns and duplicate columns (also duplicates up to a global sign, which
    define the same binary problem) are removed.

    Returns
    -------
    M : ndarray of shape (k, s), entries in {-1, +1}, s <= k - 1
    """
    L = np.diag(A.sum(1)) - A
    w, V = np.linalg.eigh(L)
    cols = []
    for v in V[:, np.argsort(w)[1:]].T:
        c = np.where(v >= 0, 1, -1)
        if np.all(c == c[0]):
            continue
        if c[0] < 0:
            c = -c  # canonical sign, so duplicates up to sign compare equal
        if not any(np.array_equal(c, d) for d in cols):
            cols.append(c)
    return np.array(cols, dtype=int).T.reshape(len(A), len(cols))


class AugmentedHashing(TransformerMixin, BaseEstimator):
    """Unsupervised base codes extended by semi-supervised ECOC bits (report §6.1).

    1. ``base_encoder`` (default linear spectral hashing) is fitted on all points.
    2. A data-dependent coding matrix comes from the class similarities (``similarity``) by
       :func:`spectral_code_matrix`; ``code="random"`` uses a random +-1 code book instead,
       without any check (as scikit-learn's ``OutputCodeClassifier``), for comparison.
    3. One semi-supervised binary classifier per column (LapRLS or LinearS3VM), trained on
       the labelled points relabelled by the column plus all unlabelled points, gives one
       extra bit: ``decision_function(x) > 0``.

    The code of a point is its base bits followed by the ECOC bits (``transform``; ``encode``
    packs them for :class:`npml.hashing.HammingIndex`).

    Parameters
    ----------
    base_encoder : npml encoder, default=None
        ``None``: ``LinearSpectralHashing(32, shift="min")``.
    similarity : {"centers", "svm-margin"}, default="centers"
    classifier : {"laprls", "s3vm"} or estimator, default="laprls"
    code : {"spectral", "random"}, default="spectral"
    n_random_bits : int, default=9
        Columns of the random code book (``code="random"``).
    random_state : int, RandomState instance or None, default=None

    Attributes
    ----------
    base_encoder_ : fitted encoder
    code_matrix_ : ndarray of shape (n_classes, n_ecoc_bits)
    classifiers_ : list of fitted classifiers, one per column
        (empty for ``classifier="laprls"``, whose columns share one solve in ``laprls_``)
    classes_ : ndarray of shape (n_classes,)
    n_bits_ : int
        Base bits + ECOC bits.
    """

    _parameter_constraints: ClassVar[dict] = {
        "base_encoder": [None, HasMethods(["fit", "transform"])],
        "similarity": [StrOptions({"centers", "svm-margin"})],
        "classifier": [StrOptions({"laprls", "s3vm"}), HasMethods(["fit", "decision_function"])],
        "code": [StrOptions({"spectral", "random"})],
        "n_random_bits": [Interval(Integral, 1, None, closed="left")],
        "random_state": ["random_state"],
    }

    def __init__(
        self,
        base_encoder=None,
        *,
        similarity="centers",
        classifier="laprls",
        code="spectral",
        n_random_bits=9,
        random_state=None,
    ):
        self.base_encoder = base_encoder
        self.similarity = similarity
        self.classifier = classifier
        self.code = code
        self.n_random_bits = n_random_bits
        self.random_state = random_state

    def __sklearn_tags__(self):
        tags = super().__sklearn_tags__()
        tags.transformer_tags.preserves_dtype = []  # codes are uint8 bits
        tags.target_tags.required = True
        return tags

    def fit(self, X, y):
        """Fit the base codes on X and one classifier per ECOC column (y = -1: unlabelled)."""
        self._validate_params()
        X, y = validate_data(self, X, y)
        lab, self.classes_ = check_partial_labels(y, "AugmentedHashing")
        base = (
            LinearSpectralHashing(min(32, X.shape[1] - 1), shift="min")
            if self.base_encoder is None
            else clone(self.base_encoder)
        )
        self.base_encoder_ = base.fit(X)
        k = self.classes_.size
        if self.code == "spectral":
            A = class_similarity(X[lab], y[lab], self.classes_, self.similarity)
            self.class_similarity_ = A
            M = spectral_code_matrix(A)
        else:
            rng = check_random_state(self.random_state)
            M = np.where(rng.random_sample((k, self.n_random_bits)) < 0.5, -1, 1)
        self.code_matrix_ = M
        row = {c: i for i, c in enumerate(self.classes_)}
        self.classifiers_ = []
        targets = []
        for col in M.T:
            target = np.full(y.shape, -1)
            target[lab] = [int(col[row[c]] > 0) for c in y[lab]]
            targets.append(target)
        if self.classifier == "laprls":
            # One shared LapRLS system for every column (it depends on X and the labelled
            # set only): a single O(n^3) solve instead of one per bit.
            T = np.column_stack(targets).astype(float) * 2 - 1 if targets else None
            if T is not None:
                T[~lab] = 0.0
                shared = LaplacianRLS()
                shared._solve(X, T, lab)
                self.laprls_ = shared
        else:
            for target in targets:
                if np.unique(target[lab]).size < 2:  # a constant column (random code book)
                    self.classifiers_.append(None)
                    continue
                clf = LinearS3VM() if self.classifier == "s3vm" else clone(self.classifier)
                self.classifiers_.append(clf.fit(X, target))
        self.n_bits_ = int(getattr(self.base_encoder_, "n_bits", 0)) + M.shape[1]
        return self

    def transform(self, X):
        """Base bits followed by ECOC bits, shape (n_samples, n_bits), uint8."""
        check_is_fitted(self)
        X = validate_data(self, X, reset=False)
        base = self.base_encoder_.transform(X)
        if hasattr(self, "laprls_"):
            F = self.laprls_.kernel_(X, self.laprls_.X_fit_) @ self.laprls_.dual_coef_
            return np.hstack([base, (F > 0).astype(np.uint8)]).astype(np.uint8)
        extra = (
            np.column_stack(
                [
                    np.zeros(X.shape[0], np.uint8)
                    if clf is None
                    else (np.asarray(clf.decision_function(X)) > 0).astype(np.uint8)
                    for clf in self.classifiers_
                ]
            )
            if self.classifiers_
            else np.zeros((X.shape[0], 0), np.uint8)
        )
        return np.hstack([base, extra]).astype(np.uint8)

    def encode(self, X):
        """Packed codes for :class:`npml.hashing.HammingIndex`."""
        return pack_bits(self.transform(X))
