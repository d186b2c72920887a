"""Augmented hashing: the spectral code matrix and the augmented codes."""

import numpy as np
from sklearn.datasets import load_digits

from npml.hashing import HammingIndex, LinearSpectralHashing
from npml.semi_supervised import AugmentedHashing, class_similarity, spectral_code_matrix


def test_spectral_code_matrix_solves_the_constrained_problem(rng):
    A = rng.uniform(size=(6, 6))
    A = A + A.T
    np.fill_diagonal(A, 0)
    M = spectral_code_matrix(A)
    assert M.shape[0] == 6 and 1 <= M.shape[1] <= 5
    assert set(np.unique(M)) <= {-1, 1}
    # no constant columns, no duplicates (also up to sign)
    assert np.all(np.abs(M.sum(0)) < 6)
    canon = {tuple(c * c[0]) for c in M.T}
    assert len(canon) == M.shape[1]
    # the real relaxation's first column is the Fiedler vector: two clear groups split apart
    B = np.zeros((4, 4))
    B[:2, :2] = B[2:, 2:] = 1.0
    B[0, 2] = B[2, 0] = 0.01
    np.fill_diagonal(B, 0)
    first = spectral_code_matrix(B)[:, 0]
    assert first[0] == first[1] and first[2] == first[3] and first[0] != first[2]


def test_class_similarities():
    X = np.array([[1.0, 0], [1.1, 0], [0, 1.0], [0, 1.2], [1.0, 1.0], [1.0, 1.1]])
    y = np.array([0, 0, 1, 1, 2, 2])
    A = class_similarity(X, y, np.array([0, 1, 2]), "centers")
    assert A[0, 1] == 0 and A[0, 2] > 0 and np.all(np.diag(A) == 0)
    S = class_similarity(X, y, np.array([0, 1, 2]), "svm-margin")
    assert np.allclose(S, S.T) and np.all(S[np.triu_indices(3, 1)] > 0)


def test_augmented_codes_improve_label_retrieval():
    X, y = load_digits(return_X_y=True)
    rng = np.random.default_rng(0)
    y_part = np.where(rng.random(len(y)) < 0.2, y, -1)
    base = LinearSpectralHashing(32)
    aug = AugmentedHashing(base, random_state=0).fit(X, y_part)
    bits = aug.transform(X)
    assert bits.shape == (len(X), 32 + aug.code_matrix_.shape[1]) == (len(X), aug.n_bits_)
    base_bits = base.fit(X).transform(X)
    np.testing.assert_array_equal(bits[:, :32], base_bits)

    def precision_at_10(codes):
        index = HammingIndex(codes.shape[1])
        from npml.hashing import pack_bits

        index.add(pack_bits(codes))
        _, ind = index.search(pack_bits(codes[:300]), 11)
        return float((y[ind[:, 1:]] == y[:300, None]).mean())

    assert precision_at_10(bits) > precision_at_10(base_bits)


def test_augmented_hashing_is_a_binary_encoder_built_on_the_public_laprls_fit():
    from npml.hashing import BaseBinaryEncoder, pack_bits
    from npml.semi_supervised import LaplacianRLS

    X, y = load_digits(return_X_y=True)
    X, y = X[:500], y[:500]
    y_part = np.where(np.random.default_rng(1).random(500) < 0.2, y, -1)
    base = LinearSpectralHashing(16)
    aug = AugmentedHashing(base).fit(X, y_part)
    assert isinstance(aug, BaseBinaryEncoder)
    assert aug.n_bits == aug.n_bits_ == 16 + aug.code_matrix_.shape[1]
    # the ECOC bits are the shared LapRLS fit of the +-1 code columns, decision > 0
    lab = y_part >= 0
    row = {c: i for i, c in enumerate(aug.classes_)}
    T = np.zeros((500, aug.code_matrix_.shape[1]))
    T[lab] = aug.code_matrix_[[row[c] for c in y_part[lab]]]
    ref = LaplacianRLS().fit_targets(X, T, lab).decision_function(X) > 0
    bits = aug.transform(X)
    np.testing.assert_array_equal(bits[:, 16:], ref.astype(np.uint8))
    np.testing.assert_array_equal(bits[:, :16], base.fit(X).transform(X))
    np.testing.assert_array_equal(bits, (aug.project(X) >= 0).astype(np.uint8))
    np.testing.assert_array_equal(aug.encode(X), pack_bits(bits))
    assert aug.get_feature_names_out().shape == (aug.n_bits_,)
