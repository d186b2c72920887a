"""Augmented hashing for semi-supervised scenarios (report §6.1; Bodó & Csató 2014)."""

from __future__ import annotations

from numbers import Integral
from typing import ClassVar

import numpy as np
from sklearn.base import clone
from sklearn.svm import SVC
from sklearn.utils import check_random_state
from sklearn.utils._param_validation import HasMethods, Interval, StrOptions
from sklearn.utils.validation import validate_data

from ..hashing import BaseBinaryEncoder, LinearSpectralHashing
from ..utils import check_array_arg, check_option, check_same_length
from ._laprls import LaplacianRLS
from ._s3vm import LinearS3VM
from ._validation import check_partial_labels

__all__ = ["AugmentedHashing", "class_similarity", "spectral_code_matrix"]


def class_similarity(X, y, classes, kind: str = "centers") -> np.ndarray:
    """Similarities A (k x k, zero diagonal, non-negative) between the labelled classes.

    ``"centers"``: dot products of the class centres (clipped at 0).  ``"svm-margin"``: for
    each pair of classes a linear SVM on their labelled points, and the inverse squared
    margin ``||w||^2`` (a small margin = similar, hard-to-separate classes).

    Parameters
    ----------
    X : array-like of shape (n_labelled, n_features)
    y : array-like of shape (n_labelled,)
    classes : array-like of shape (k,)
        Every class must occur in ``y``.
    kind : {"centers", "svm-margin"}, default="centers"

    Returns
    -------
    A : ndarray of shape (k, k)
    """
    kind = check_option(kind, "kind", ("centers", "svm-margin"))
    X = check_array_arg(X, "X", ndim=2)
    # labels of any type (numbers or strings), as in scikit-learn
    y = check_array_arg(y, "y", ndim=1, dtype=None)
    check_same_length(X=X, y=y)
    classes = check_array_arg(classes, "classes", ndim=1, dtype=None)
    missing = [c for c in classes.tolist() if not np.any(y == c)]
    if missing:
        raise ValueError(f"classes {missing} do not occur in y; pass the classes of y only.")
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
    A = check_array_arg(A, "A", ndim=2)
    if A.shape[0] != A.shape[1]:
        raise ValueError(f"A must be a square similarity matrix; got shape {A.shape}.")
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


class AugmentedHashing(BaseBinaryEncoder):
    """Unsupervised base codes extended by semi-supervised ECOC bits (report §6.1).

    1. ``base_encoder`` (default linear spectral hashing) is fitted on all points.
    2. A data-dependent coding matrix comes from the class similarities (``similarity``) by
       :func:`spectral_code_matrix`; ``code="random"`` uses a random +-1 code book instead,
       without any check (as scikit-learn's ``OutputCodeClassifier``), for comparison.
    3. One semi-supervised binary classifier per column (LapRLS or LinearS3VM), trained on
       the labelled points relabelled by the column plus all unlabelled points, gives one
       extra bit: ``decision_function(x) > 0``.  LapRLS fits every column with one shared
       solve (:meth:`LaplacianRLS.fit_targets`).

    The code of a point is its base bits followed by the ECOC bits (``transform``; ``encode``
    packs them for :class:`npml.hashing.HammingIndex`), as for every
    :class:`npml.hashing.BaseBinaryEncoder`; ``project`` gives the real scores (the base
    encoder's, then the classifiers' decision values).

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
    n_jobs : int or None, default=None
        Threads of LapRLS's k-NN graph (scikit-learn's meaning).

    Attributes
    ----------
    base_encoder_ : fitted encoder
    code_matrix_ : ndarray of shape (n_classes, n_ecoc_bits)
    classifiers_ : list of fitted classifiers, one per column
        (empty for ``classifier="laprls"``, whose columns share one fit in ``laprls_``)
    laprls_ : LaplacianRLS
        The shared multi-column LapRLS (``classifier="laprls"`` with at least one column).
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
        "n_jobs": [None, Integral],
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
        n_jobs=None,
    ):
        self.base_encoder = base_encoder
        self.similarity = similarity
        self.classifier = classifier
        self.code = code
        self.n_random_bits = n_random_bits
        self.random_state = random_state
        self.n_jobs = n_jobs

    def __sklearn_tags__(self):
        tags = super().__sklearn_tags__()
        tags.target_tags.required = True
        return tags

    @property
    def n_bits(self) -> int:
        """Code length of the fitted model (``n_bits_``), as the encoders name it."""
        return self.n_bits_

    @property
    def _n_features_out(self) -> int:
        return self.n_bits_

    def fit(self, X, y):
        """Fit the base codes on X and one classifier per ECOC column (y = -1: unlabelled).

        Parameters
        ----------
        X : array-like of shape (n_samples, n_features)
        y : array-like of shape (n_samples,)

        Returns
        -------
        self : AugmentedHashing
        """
        self._validate_params()
        X, y = validate_data(self, X, y, dtype=np.float64)
        self._fit(X, check_random_state(self.random_state), y=y)
        return self

    def _fit(self, X, rng, y=None):
        if y is None:
            raise ValueError("AugmentedHashing.fit needs y (class labels, -1 = unlabelled).")
        lab, classes = check_partial_labels(y, "AugmentedHashing")
        base = (
            LinearSpectralHashing(min(32, X.shape[1] - 1), shift="min")
            if self.base_encoder is None
            else clone(self.base_encoder)
        )
        base.fit(X)
        k = classes.size
        similarity = None
        if self.code == "spectral":
            similarity = class_similarity(X[lab], y[lab], classes, self.similarity)
            M = spectral_code_matrix(similarity)
        else:
            M = np.where(rng.random_sample((k, self.n_random_bits)) < 0.5, -1, 1)
        row = {c: i for i, c in enumerate(classes)}
        signs = M[np.array([row[c] for c in y[lab]], dtype=int)]  # (n_labelled, n_ecoc)
        classifiers, laprls = [], None
        if self.classifier == "laprls":
            if M.shape[1]:
                # One LapRLS system for every column (it depends on X and the labelled set
                # only): a single O(n^3) solve instead of one per bit.
                T = np.zeros((X.shape[0], M.shape[1]))
                T[lab] = signs
                laprls = LaplacianRLS(n_jobs=self.n_jobs).fit_targets(X, T, lab)
        else:
            for j in range(M.shape[1]):
                target = np.full(y.shape, -1)
                target[lab] = (signs[:, j] > 0).astype(int)
                if np.unique(target[lab]).size < 2:  # a constant column (random code book)
                    classifiers.append(None)
                    continue
                clf = LinearS3VM() if self.classifier == "s3vm" else clone(self.classifier)
                classifiers.append(clf.fit(X, target))
        self.base_encoder_ = base
        self.classes_ = classes
        if similarity is not None:
            self.class_similarity_ = similarity
        self.code_matrix_ = M
        self.classifiers_ = classifiers
        if laprls is not None:
            self.laprls_ = laprls
        else:
            self.__dict__.pop("laprls_", None)
        self.n_bits_ = int(getattr(base, "n_bits", 0)) + M.shape[1]

    def _base_scores(self, X):
        base = self.base_encoder_
        if hasattr(base, "project"):
            return np.asarray(base.project(X), dtype=float)
        return np.asarray(base.transform(X), dtype=float) * 2.0 - 1.0  # bit 1 -> +1

    def _project(self, X):
        base = self._base_scores(X)
        if hasattr(self, "laprls_"):
            F = self.laprls_.decision_function(X)
        elif self.classifiers_:
            F = np.column_stack(
                [
                    np.full(X.shape[0], -1.0)
                    if clf is None
                    else np.asarray(clf.decision_function(X), dtype=float)
                    for clf in self.classifiers_
                ]
            )
        else:
            F = np.zeros((X.shape[0], 0))
        # an ECOC bit is decision > 0: a zero score must give bit 0 under ``score >= 0``
        F = np.where(F > 0, F, np.minimum(F, -np.finfo(float).tiny))
        return np.hstack([base, F])
