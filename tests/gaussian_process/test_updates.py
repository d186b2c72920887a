"""The per-step update and deletion maths against closed forms on explicit matrices."""

import numpy as np
import pytest
from sklearn.gaussian_process import kernels as K

from npml.gaussian_process._updates import (
    delete_basis_vector,
    deletion_scores,
    full,
    grow,
    new_state,
    refresh_inverse_gram,
    update,
)

KERNEL = K.ConstantKernel(1.5) * K.RBF(0.8)
NOISE = 0.1


def _stream(X, y, size, tol=0.0, state=None):
    st = new_state(size, X.shape[1], 1) if state is None else state
    for i, x in enumerate(X):
        kx = KERNEL(x[None], st.B)[0] * st.mask
        update(st, x, np.atleast_1d(y[i]), kx, float(KERNEL.diag(x[None])[0]), NOISE, tol, i)
    return st


def _dense(st):
    u = st.used
    return st.B[u], st.alpha[u, 0], full(st.C)[np.ix_(u, u)], full(st.Q)[np.ix_(u, u)]


def test_full_updates_give_the_exact_gp_posterior(rng):
    X = np.sort(rng.uniform(-3, 3, size=(12, 1)), axis=0)
    y = np.sin(X[:, 0])
    st = _stream(X, y, size=16)
    B, alpha, C, Q = _dense(st)
    Kb = KERNEL(B)
    A = np.linalg.inv(Kb + NOISE * np.eye(len(B)))
    order = st.birth[st.used]  # stream index of each slot
    np.testing.assert_allclose(alpha, A @ y[order], rtol=1e-9, atol=1e-11)
    np.testing.assert_allclose(C, -A, rtol=1e-9, atol=1e-11)
    # Q = K^-1 is as accurate as the Gram matrix's conditioning allows.
    tol = 1e-13 * np.linalg.cond(Kb)
    np.testing.assert_allclose(Q, np.linalg.inv(Kb), rtol=tol, atol=tol)


def test_deletion_matches_the_reference_formulas(rng):
    X = rng.uniform(-3, 3, size=(9, 2))
    st = _stream(X, np.cos(X).sum(1), size=12)
    B, alpha, C, Q = _dense(st)
    j = 4
    slot = np.flatnonzero(st.used)[j]
    a, c, q = alpha[j], C[j, j], Q[j, j]
    Cs = np.delete(C[:, j], j)
    Qs = np.delete(Q[:, j], j)
    Cr = np.delete(np.delete(C, j, 0), j, 1)
    Qr = np.delete(np.delete(Q, j, 0), j, 1)
    alpha_ref = np.delete(alpha, j) - a * (Qs + Cs) / (q + c)
    C_ref = Cr + np.outer(Qs, Qs) / q - np.outer(Qs + Cs, Qs + Cs) / (q + c)
    Q_ref = Qr - np.outer(Qs, Qs) / q
    delete_basis_vector(st, slot)
    _, alpha2, C2, Q2 = _dense(st)
    np.testing.assert_allclose(alpha2, alpha_ref, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(C2, C_ref, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(Q2, Q_ref, rtol=1e-10, atol=1e-12)
    # Deleting from the exact inverse leaves the exact inverse of the smaller Gram matrix.
    np.testing.assert_allclose(Q2, np.linalg.inv(KERNEL(np.delete(B, j, 0))), rtol=1e-7)
    # The freed slot is all zeros in the triangles BLAS reads.
    assert not st.used[slot] and np.all(full(st.C)[slot] == 0) and np.all(full(st.Q)[slot] == 0)


def test_sparse_update_equals_full_update_then_removing_the_new_point(rng):
    X = rng.uniform(-3, 3, size=(8, 2))
    y = np.sin(X).sum(1)
    st = _stream(X, y, size=10)
    x_new = np.array([0.3, -0.4])
    y_new = np.array([0.7])
    kx = KERNEL(x_new[None], st.B)[0] * st.mask
    kxx = float(KERNEL.diag(x_new[None])[0])
    sparse = st.copy()
    assert update(sparse, x_new, y_new, kx, kxx, NOISE, tol=0.99, stamp=99) == -1
    both = st.copy()
    slot = update(both, x_new, y_new, kx.copy(), kxx, NOISE, tol=0.0, stamp=99)
    delete_basis_vector(both, slot)
    for a, b in zip(_dense(sparse), _dense(both), strict=True):
        np.testing.assert_allclose(a, b, rtol=1e-9, atol=1e-11)


def test_kl_scores_and_oldest_rule(rng):
    X = rng.uniform(-3, 3, size=(6, 1))
    st = _stream(X, X[:, 0] ** 2, size=8)
    _, alpha, C, Q = _dense(st)
    s = deletion_scores(st, "kl")
    np.testing.assert_allclose(s[st.used], alpha**2 / (np.diag(Q) + np.diag(C)))
    assert np.all(np.isinf(s[~st.used]))
    old = deletion_scores(st, "oldest")
    assert np.argmin(old) == np.flatnonzero(st.birth == 0)[0]


def test_refresh_restores_the_inverse_gram_and_grow_keeps_the_posterior(rng):
    X = rng.uniform(-3, 3, size=(7, 3))
    st = _stream(X, X.sum(1), size=8)
    exact = full(st.Q).copy()
    st.Q += 1e-3 * np.triu(np.ones_like(st.Q)) * st.mask[:, None] * st.mask[None, :]
    assert refresh_inverse_gram(st)
    np.testing.assert_allclose(full(st.Q), exact, rtol=1e-8, atol=1e-10)
    big = grow(st, 20)
    for a, b in zip(_dense(st), _dense(big), strict=True):
        np.testing.assert_array_equal(a, b)


def test_update_refuses_non_finite_quantities_without_writing(rng):
    st = _stream(rng.normal(size=(3, 1)), np.ones(3), size=4)
    before = st.copy()
    x = np.zeros(1)
    kx = KERNEL(x[None], st.B)[0] * st.mask
    with pytest.raises(FloatingPointError):
        update(st, x, np.array([np.inf]), kx, 1.5, NOISE, 0.0)
    for a, b in zip(_dense(st), _dense(before), strict=True):
        np.testing.assert_array_equal(a, b)
