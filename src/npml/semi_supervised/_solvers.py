"""Block conjugate gradients for the label-propagation systems (several right-hand sides).

``block_pcg`` solves ``A X = B`` for a sparse symmetric positive definite A and all columns
of B at once, Jacobi-preconditioned, each column with its own CG recurrence; the columns
share each sparse product, so A is read once per iteration whatever the number of classes.
Measured on the 99k-unknown system of 100k overlapping 10-D blobs
(``make_blobs(centers=10, cluster_std=3)``, 10-NN graph, 1% labels): 61 iterations to a
relative residual of 1e-6 (85 to 1e-9) with every label identical to the exact solve.
Smoothed-aggregation algebraic multigrid (pyamg) needed 8 iterations but cost about 3x as
much in all on the same system (4 s of set-up; a V-cycle costs about 4 sparse products), so
it is not used: k-NN graphs of data in several dimensions are well-conditioned enough for
Jacobi.  A numba version of the iteration was measured slower than scipy's sparse product.
"""

from __future__ import annotations

import warnings

import numpy as np
import scipy.sparse as sp
from sklearn.exceptions import ConvergenceWarning

__all__ = ["block_pcg"]


def _safe_div(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.divide(a, b, out=np.zeros_like(a), where=b > 0)


def block_pcg(
    A: sp.csr_matrix,
    B: np.ndarray,
    diag: np.ndarray,
    rtol: float,
    maxiter: int,
) -> tuple[np.ndarray, int]:
    """Jacobi-preconditioned conjugate gradients on all columns of ``B`` at once.

    Parameters
    ----------
    A : sparse matrix of shape (n, n), symmetric positive definite
    B : ndarray of shape (n, m)
    diag : ndarray of shape (n,)
        The diagonal of A (the preconditioner), > 0.
    rtol : float
        Stop when every column's residual norm is below ``rtol`` times its right-hand side's.
    maxiter : int

    Returns
    -------
    X : ndarray of shape (n, m)
        Started from the Jacobi step ``B / diag``.
    n_iter : int
        Iterations run.  A ``ConvergenceWarning`` is issued when ``maxiter`` is reached
        before ``rtol``.
    """
    A = sp.csr_matrix(A, dtype=np.float64)
    B = np.asarray(B, dtype=np.float64)
    inv = (1.0 / np.asarray(diag, dtype=np.float64))[:, None]
    X = B * inv
    R = B - A @ X
    Z = R * inv
    P = Z.copy()
    rz = np.einsum("ij,ij->j", R, Z)
    bnorm = np.linalg.norm(B, axis=0)
    target = rtol * bnorm
    rnorm = np.linalg.norm(R, axis=0)
    it = 0
    while it < maxiter and not np.all(rnorm <= target):
        Q = A @ P
        alpha = _safe_div(rz, np.einsum("ij,ij->j", P, Q))
        X += alpha * P
        R -= alpha * Q
        np.multiply(R, inv, out=Z)
        rz_new = np.einsum("ij,ij->j", R, Z)
        rnorm = np.sqrt(np.einsum("ij,ij->j", R, R))
        beta = _safe_div(rz_new, rz)
        rz = rz_new
        P *= beta
        P += Z
        it += 1
    if not np.all(rnorm <= target):
        worst = float(np.max(_safe_div(rnorm, bnorm)))
        warnings.warn(
            f"conjugate gradients stopped at max_iter={maxiter} before reaching a relative "
            f"residual of {rtol:g} (reached {worst:.3g}); the graph may be badly conditioned "
            "(near-duplicate points with huge affinities): raise max_iter.",
            ConvergenceWarning,
            stacklevel=3,
        )
    return X, it
