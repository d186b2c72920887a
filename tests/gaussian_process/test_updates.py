"""The per-step maths of the sparse on-line GP against closed forms on explicit matrices."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from sklearn.gaussian_process import kernels as K

from npml.gaussian_process._updates import (
    REDUNDANCY_FLOOR,
    carlson_update,
    delete_basis_vector,
    deletion_scores,
    grow,
    move_to_end,
    new_state,
    observe,
    redundant_basis_vector,
    refresh_diagonals,
    swap_adjacent,
)

KERNEL = K.ConstantKernel(1.5) * K.RBF(0.8)
NOISE = 0.1


def _stream(X, y, size, tol=0.0, state=None):
    st_ = new_state(size, X.shape[1], 1) if state is None else state
    for i, x in enumerate(X):
        kx = np.zeros(st_.size)
        kx[: st_.n] = KERNEL(x[None], st_.B[: st_.n])[0]
        observe(st_, x, np.atleast_1d(y[i]), kx, float(KERNEL.diag(x[None])[0]), NOISE, tol, i)
    return st_


def _dense(st_):
    """(B, alpha, C, Q, S) of the state in Csató–Opper's variables."""
    n = st_.n
    L = np.tril(st_.L[:n, :n])
    R = np.tril(st_.R[:n, :n])
    W = np.linalg.inv(L)
    S = R @ R.T
    return (
        st_.B[:n].copy(),
        W.T @ st_.m[:n, 0],
        W.T @ (S - np.eye(n)) @ W,
        W.T @ W,
        S,
    )


def test_full_updates_give_the_exact_gp_posterior(rng):
    X = np.sort(rng.uniform(-3, 3, size=(12, 1)), axis=0)
    y = np.sin(X[:, 0])
    st_ = _stream(X, y, size=16)
    assert st_.n == 12
    B, alpha, C, _, _ = _dense(st_)
    Kb = KERNEL(B)
    A = np.linalg.inv(Kb + NOISE * np.eye(len(B)))
    order = st_.birth[: st_.n]
    np.testing.assert_allclose(alpha, A @ y[order], rtol=1e-8, atol=1e-10)
    np.testing.assert_allclose(C, -A, rtol=1e-7, atol=1e-9)
    np.testing.assert_allclose(
        np.tril(st_.L[:12, :12]) @ np.tril(st_.L[:12, :12]).T, Kb, atol=1e-14
    )
    # The square root keeps a strictly positive diagonal (positive definite by construction).
    assert np.all(np.diag(st_.R)[:12] > 0)


@settings(max_examples=60, deadline=None)
@given(
    n=st.integers(1, 12),
    seed=st.integers(0, 2**31 - 1),
    log_sigma2=st.floats(-10, 2),
    scale=st.floats(1e-6, 1e3),
)
def test_carlson_update_is_the_kalman_covariance_update(n, seed, log_sigma2, scale):
    rng = np.random.default_rng(seed)
    R = np.tril(rng.standard_normal((n, n)))
    R[np.diag_indices(n)] = np.abs(R.diagonal()) + 0.1
    a = scale * rng.standard_normal(n)
    sigma2 = 10.0**log_sigma2
    S = R @ R.T
    Sa = S @ a
    beta_ref = sigma2 + a @ Sa
    Rn = np.asfortranarray(R.copy())
    beta, g = carlson_update(Rn, R.T @ a, sigma2)
    assert beta == pytest.approx(beta_ref, rel=1e-10)
    np.testing.assert_allclose(g, Sa, rtol=1e-9, atol=1e-12 * np.abs(Sa).max())
    expected = S - np.outer(Sa, Sa) / beta_ref
    np.testing.assert_allclose(Rn @ Rn.T, expected, atol=1e-10 * np.abs(S).max())
    assert np.all(np.triu(Rn, 1) == 0.0) and np.all(np.diag(Rn) > 0)


def test_deletion_matches_the_reference_formulas(rng):
    X = rng.uniform(-3, 3, size=(9, 2))
    st_ = _stream(X, np.cos(X).sum(1), size=12)
    B, alpha, C, Q, _ = _dense(st_)
    j = 4
    a, c, q = alpha[j], C[j, j], Q[j, j]
    Cs = np.delete(C[:, j], j)
    Qs = np.delete(Q[:, j], j)
    Cr = np.delete(np.delete(C, j, 0), j, 1)
    Qr = np.delete(np.delete(Q, j, 0), j, 1)
    alpha_ref = np.delete(alpha, j) - a * (Qs + Cs) / (q + c)
    C_ref = Cr + np.outer(Qs, Qs) / q - np.outer(Qs + Cs, Qs + Cs) / (q + c)
    Q_ref = Qr - np.outer(Qs, Qs) / q
    delete_basis_vector(st_, j)
    B2, alpha2, C2, Q2, _ = _dense(st_)
    np.testing.assert_array_equal(B2, np.delete(B, j, 0))  # order of the others is kept
    np.testing.assert_allclose(alpha2, alpha_ref, rtol=1e-8, atol=1e-10)
    np.testing.assert_allclose(C2, C_ref, rtol=1e-8, atol=1e-10)
    np.testing.assert_allclose(Q2, Q_ref, rtol=1e-8, atol=1e-10)
    # The factor is the Cholesky factor of the smaller Gram matrix.
    L2 = np.tril(st_.L[:8, :8])
    np.testing.assert_allclose(L2 @ L2.T, KERNEL(B2), atol=1e-14)
    # The freed slot is the identity in L and R and zero in m.
    assert st_.L[8, 8] == st_.R[8, 8] == 1.0 and np.all(st_.m[8] == 0)
    assert np.count_nonzero(st_.L[8]) == np.count_nonzero(st_.R[:, 8]) == 1


def test_sparse_update_equals_full_update_then_removing_the_new_point(rng):
    X = rng.uniform(-3, 3, size=(8, 2))
    y = np.sin(X).sum(1)
    st_ = _stream(X, y, size=10)
    x_new = np.array([0.3, -0.4])
    y_new = np.array([0.7])
    kx = np.zeros(10)
    kx[:8] = KERNEL(x_new[None], st_.B[:8])[0]
    kxx = float(KERNEL.diag(x_new[None])[0])
    sparse = st_.copy()
    assert not observe(sparse, x_new, y_new, kx, kxx, NOISE, tol=0.99, stamp=99)
    both = st_.copy()
    assert observe(both, x_new, y_new, kx, kxx, NOISE, tol=0.0, stamp=99)
    delete_basis_vector(both, both.n - 1)
    for a, b in zip(_dense(sparse), _dense(both), strict=True):
        np.testing.assert_allclose(a, b, rtol=1e-9, atol=1e-11)


def test_swapping_basis_vectors_keeps_the_posterior(rng):
    X = rng.uniform(-3, 3, size=(7, 2))
    st_ = _stream(X, X.sum(1), size=8)
    B, alpha, C, Q, _ = _dense(st_)
    swap_adjacent(st_, 2)
    B2, alpha2, C2, Q2, _ = _dense(st_)
    perm = [0, 1, 3, 2, 4, 5, 6]
    np.testing.assert_array_equal(B2, B[perm])
    np.testing.assert_allclose(alpha2, alpha[perm], rtol=1e-9, atol=1e-11)
    np.testing.assert_allclose(C2, C[np.ix_(perm, perm)], rtol=1e-9, atol=1e-11)
    np.testing.assert_allclose(Q2, Q[np.ix_(perm, perm)], rtol=1e-9, atol=1e-11)
    for M in (st_.L, st_.R):
        assert np.all(np.triu(M[:7, :7], 1) == 0.0) and np.all(np.diag(M)[:7] > 0)


@pytest.mark.parametrize("j", [0, 3, 10, 18])
def test_moving_a_basis_vector_to_the_end_equals_the_adjacent_swaps(rng, j):
    X = rng.uniform(-3, 3, size=(20, 2))
    st_ = _stream(X, np.sin(X).sum(1), size=21)
    assert st_.n == 20
    B, alpha, C, Q, _ = _dense(st_)
    by_swaps = st_.copy()
    for i in range(j, 19):
        swap_adjacent(by_swaps, i)
    move_to_end(st_, j)
    perm = [*range(j), *range(j + 1, 20), j]
    B2, alpha2, C2, Q2, _ = _dense(st_)
    np.testing.assert_array_equal(B2, B[perm])
    np.testing.assert_allclose(alpha2, alpha[perm], rtol=1e-8, atol=1e-10)
    np.testing.assert_allclose(C2, C[np.ix_(perm, perm)], rtol=1e-8, atol=1e-9)
    np.testing.assert_allclose(Q2, Q[np.ix_(perm, perm)], rtol=1e-8, atol=1e-9)
    for name in ("L", "R", "m"):
        np.testing.assert_allclose(getattr(st_, name), getattr(by_swaps, name), atol=1e-12)
    for M in (st_.L, st_.R):
        assert np.all(np.triu(M[:20, :20], 1) == 0.0) and np.all(np.diag(M)[:20] > 0)


def test_kl_scores_oldest_rule_and_incremental_diagonals(rng):
    X = rng.uniform(-3, 3, size=(6, 1))
    st_ = _stream(X, X[:, 0] ** 2, size=8)
    _, alpha, C, Q, _ = _dense(st_)
    np.testing.assert_allclose(st_.qdiag[:6], np.diag(Q), rtol=1e-8)
    np.testing.assert_allclose(st_.pdiag[:6], np.diag(Q + C), rtol=1e-8)
    kl = alpha**2 / np.diag(Q + C)
    np.testing.assert_allclose(np.exp(deletion_scores(st_, "kl")), kl, rtol=1e-7)
    # Forgetting discounts each score by forgetting ** (time since the vector was last seen).
    age = 10 - st_.seen[:6]
    np.testing.assert_allclose(
        np.exp(deletion_scores(st_, "kl", now=10, forgetting=0.5)), kl * 0.5**age, rtol=1e-7
    )
    assert np.argmin(deletion_scores(st_, "oldest")) == np.flatnonzero(st_.birth[:6] == 0)[0]
    delete_basis_vector(st_, 2)
    _, alpha, C, Q, _ = _dense(st_)
    np.testing.assert_allclose(st_.qdiag[:5], np.diag(Q), rtol=1e-8)
    np.testing.assert_allclose(st_.pdiag[:5], np.diag(Q + C), rtol=1e-8)
    st_.qdiag[:5] *= 1.5
    st_.pdiag[:5] *= 0.5
    refresh_diagonals(st_)
    np.testing.assert_allclose(st_.qdiag[:5], np.diag(Q), rtol=1e-10)
    np.testing.assert_allclose(st_.pdiag[:5], np.diag(Q + C), rtol=1e-10)


def test_grow_keeps_the_posterior(rng):
    X = rng.uniform(-3, 3, size=(7, 3))
    st_ = _stream(X, X.sum(1), size=8)
    big = grow(st_, 20)
    for a, b in zip(_dense(st_), _dense(big), strict=True):
        np.testing.assert_array_equal(a, b)
    assert np.all(big.L[7:, 7:] == np.eye(13))


def test_numerically_dependent_points_are_projected_and_redundant_vectors_named():
    # A duplicate has novelty exactly zero: projected, never added.
    X = np.array([[0.0], [1.0], [1.0]])
    st_ = _stream(X, np.ones(3), size=4)
    assert st_.n == 2
    # A point that makes a basis vector numerically dependent: its neighbour is named.
    st_ = _stream(np.array([[0.0], [0.01]]), np.ones(2), size=4)
    assert st_.n == 2 and redundant_basis_vector(st_) == -1
    st_.qdiag[1] = 2.0 / (REDUNDANCY_FLOOR * st_.kdiag[1])
    assert redundant_basis_vector(st_) == 1


def test_observe_refuses_non_finite_quantities_without_writing(rng):
    st_ = _stream(rng.normal(size=(3, 1)), np.ones(3), size=4)
    before = st_.copy()
    x = np.zeros(1)
    kx = np.zeros(4)
    kx[:3] = KERNEL(x[None], st_.B[:3])[0]
    with pytest.raises(FloatingPointError):
        observe(st_, x, np.array([np.inf]), kx, 1.5, NOISE, 0.0)
    kx[0] = np.nan
    with pytest.raises(FloatingPointError):
        observe(st_, x, np.array([0.0]), kx, 1.5, NOISE, 0.0)
    for name in ("B", "L", "R", "m", "qdiag", "pdiag", "kdiag", "birth"):
        np.testing.assert_array_equal(getattr(st_, name), getattr(before, name))
    assert st_.n == before.n and st_.n_changes == before.n_changes
