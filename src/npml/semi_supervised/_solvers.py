"""Block conjugate gradients for the label-propagation systems (several right-hand sides).

``block_pcg`` solves ``A X = B`` for a sparse symmetric positive definite A and all columns
of B at once, Jacobi-preconditioned, each column with its own CG recurrence; the columns
share each sparse product, so A is read once per iteration whatever the number of classes.

Where the time goes (100k-point k-NN graphs, 1% labels, one core): the iteration is bound
by memory traffic, not arithmetic.  Two changes made it 2-3x cheaper than scipy's sparse
product plus numpy updates (measured on the swiss-roll system, 131 iterations: 2.25 s CPU
with scipy, 0.88 s here):

* the unknowns are renumbered by reverse Cuthill-McKee before the solve, so the rows of P
  that a row of A gathers sit close together in memory (a k-NN graph's natural order is
  random: every gather was a cache miss);
* with numba (extra ``fast``) compiled loops do the reductions and the residual,
  preconditioner and direction updates in two passes, without the temporaries of the numpy
  expressions.  The sparse product itself stays scipy's ``csr_matvecs``: compiled
  row-major, column-major and weight-free (0/1 graph) versions were all measured slower.

For the label-propagation systems (``off_diagonal``, at most 4 columns) the preconditioner
is symmetric SOR applied with Eisenstat's trick (``_ssor``): an iteration then costs two
triangular sweeps that read the graph once, and there are 2.4x fewer of them (10^5-point
swiss roll, 3 columns: 39 iterations and 0.27 s against Jacobi's 95 and 0.53 s; 10-D moons,
one column: 31 and 0.15 s against 76 and 0.24 s).

Without numba the Jacobi recurrence runs on scipy/numpy (same iterates up to rounding).
Measured on the 99k-unknown system of 100k overlapping 10-D blobs
(``make_blobs(centers=10, cluster_std=3)``, 10-NN graph, 1% labels): 61 iterations to a
relative residual of 1e-6 (85 to 1e-9) with every label identical to the exact solve.
Smoothed-aggregation algebraic multigrid (pyamg) needed 8 iterations but cost about 3x as
much in all on the same system (4 s of set-up; a V-cycle costs about 4 sparse products), so
it is not used.
"""

from __future__ import annotations

import warnings

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import reverse_cuthill_mckee
from sklearn.exceptions import ConvergenceWarning

from ..utils import check_option
from ._ssor import ssor_pcg

try:
    from numba import njit

    HAVE_NUMBA = True
except ImportError:  # pragma: no cover - exercised only without numba
    HAVE_NUMBA = False

__all__ = ["HAVE_NUMBA", "block_pcg"]

#: Systems below this many unknowns are solved without the renumbering (it cannot pay).
_REORDER_MIN = 5_000


def _safe_div(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.divide(a, b, out=np.zeros_like(a), where=b > 0)


if HAVE_NUMBA:

    @njit(cache=True, nogil=True)
    def _column_dots(P, Q, out):  # pragma: no cover - compiled
        n, m = P.shape
        out[:] = 0.0
        for i in range(n):
            for j in range(m):
                out[j] += P[i, j] * Q[i, j]

    @njit(cache=True, nogil=True)
    def _shifted_column_dots(P, Q, diag, out):  # pragma: no cover - compiled
        # Q = diag P - Q (the product of diag(d) - W from W P); out_j = p_j^T q_j
        n, m = P.shape
        out[:] = 0.0
        for i in range(n):
            for j in range(m):
                q = diag[i] * P[i, j] - Q[i, j]
                Q[i, j] = q
                out[j] += P[i, j] * q

    @njit(cache=True, nogil=True)
    def _residual_update(R, Q, inv, alpha, rz, rr):  # pragma: no cover - compiled
        # R -= alpha Q; rz_j = r_j^T M^{-1} r_j; rr_j = ||r_j||^2
        n, m = R.shape
        rz[:] = 0.0
        rr[:] = 0.0
        for i in range(n):
            for j in range(m):
                r = R[i, j] - alpha[j] * Q[i, j]
                R[i, j] = r
                rz[j] += r * r * inv[i]
                rr[j] += r * r

    @njit(cache=True, nogil=True)
    def _direction_update(X, P, R, inv, alpha, beta):  # pragma: no cover - compiled
        # X += alpha P (the step of this iteration), then P = M^{-1} R + beta P
        n, m = X.shape
        for i in range(n):
            for j in range(m):
                X[i, j] += alpha[j] * P[i, j]
                P[i, j] = R[i, j] * inv[i] + beta[j] * P[i, j]


def _apply(A, X, shift):
    """``A X``, or ``diag(shift) X - A X`` where A holds only the off-diagonal part."""
    Q = A @ X
    return Q if shift is None else shift[:, None] * X - Q


def _pcg_numba(A, B, inv, target2, maxiter, shift):
    m = B.shape[1]
    X = B * inv[:, None]
    R = B - _apply(A, X, shift)
    P = R * inv[:, None]
    rz = np.einsum("ij,ij->j", R, P)
    rr = np.einsum("ij,ij->j", R, R)
    pq = np.empty(m)
    it = 0
    while it < maxiter and not np.all(rr <= target2):
        Q = A @ P  # scipy's csr_matvecs: faster than every compiled loop tried
        if shift is None:
            _column_dots(P, Q, pq)
        else:
            _shifted_column_dots(P, Q, shift, pq)
        alpha = _safe_div(rz, pq)
        rz_old = rz
        rz = np.empty(m)
        _residual_update(R, Q, inv, alpha, rz, rr)
        beta = _safe_div(rz, rz_old)
        _direction_update(X, P, R, inv, alpha, beta)
        it += 1
    return X, np.sqrt(rr), it


def _pcg_numpy(A, B, inv, target2, maxiter, shift):
    inv = inv[:, None]
    X = B * inv
    R = B - _apply(A, X, shift)
    Z = R * inv
    P = Z.copy()
    rz = np.einsum("ij,ij->j", R, Z)
    rr = np.einsum("ij,ij->j", R, R)
    it = 0
    while it < maxiter and not np.all(rr <= target2):
        Q = _apply(A, P, shift)
        alpha = _safe_div(rz, np.einsum("ij,ij->j", P, Q))
        X += alpha * P
        R -= alpha * Q
        np.multiply(R, inv, out=Z)
        rz_new = np.einsum("ij,ij->j", R, Z)
        rr = np.einsum("ij,ij->j", R, R)
        beta = _safe_div(rz_new, rz)
        rz = rz_new
        P *= beta
        P += Z
        it += 1
    return X, np.sqrt(rr), it


def block_pcg(
    A: sp.csr_matrix,
    B: np.ndarray,
    diag: np.ndarray,
    rtol: float,
    maxiter: int,
    *,
    reorder: bool | None = None,
    compiled: bool | None = None,
    off_diagonal: bool = False,
    preconditioner: str = "auto",
) -> tuple[np.ndarray, int]:
    """Preconditioned conjugate gradients on all columns of ``B`` at once.

    Parameters
    ----------
    A : sparse matrix of shape (n, n)
        The symmetric positive definite system matrix, or (``off_diagonal=True``) the
        symmetric W, without diagonal, of the system ``diag(diag) - W``.
    B : ndarray of shape (n, m)
    diag : ndarray of shape (n,)
        The diagonal of the system matrix (the preconditioner), > 0.
    rtol : float
        Stop when every column's residual norm is below ``rtol`` times its right-hand side's.
    maxiter : int
    reorder : bool or None, default=None
        Renumber the unknowns by reverse Cuthill-McKee for memory locality (``None``: from
        5,000 unknowns on).  The solution is returned in the original order either way.
    compiled : bool or None, default=None
        Use the numba loops (``None``: when numba is installed).
    off_diagonal : bool, default=False
        ``A`` is W of the system ``diag(diag) - W`` (a graph Laplacian-like matrix): the
        diagonal is applied in the compiled pass that follows each product, so the system
        matrix is never assembled (its assembly cost 0.05-0.1 s at 10^5 unknowns).
    preconditioner : {"auto", "jacobi", "ssor"}, default="auto"
        ``"ssor"``: symmetric SOR with Eisenstat's trick (``_ssor``; compiled,
        ``off_diagonal`` only): 2.4x fewer iterations than Jacobi on k-NN graphs at the
        cost of one product each.  ``"auto"``: SSOR where it applies and ``B`` has at most
        4 columns (above that it was measured no faster: 10^5 blobs, 9 columns, 0.55-0.73 s
        against Jacobi's 0.55-0.66 s), Jacobi otherwise.

    Returns
    -------
    X : ndarray of shape (n, m)
        Jacobi: started from the Jacobi step ``B / diag``; SSOR: from zero.
    n_iter : int
        Iterations run.  A ``ConvergenceWarning`` is issued when ``maxiter`` is reached
        before ``rtol``.
    """
    preconditioner = check_option(preconditioner, "preconditioner", ("auto", "jacobi", "ssor"))
    A = sp.csr_matrix(A, dtype=np.float64)
    B = np.ascontiguousarray(B, dtype=np.float64)
    inv = 1.0 / np.asarray(diag, dtype=np.float64)
    n = A.shape[0]
    if reorder is None:
        reorder = n >= _REORDER_MIN
    if compiled is None:
        compiled = HAVE_NUMBA
    perm = None
    if reorder:
        perm = reverse_cuthill_mckee(A, symmetric_mode=True)
        A = A[perm][:, perm]
        B, inv = B[perm], inv[perm]
    A.sort_indices()  # neighbouring gathers in increasing address order
    bnorm = np.linalg.norm(B, axis=0)
    target2 = (rtol * bnorm) ** 2
    if preconditioner == "auto":
        preconditioner = "ssor" if compiled and off_diagonal and B.shape[1] <= 4 else "jacobi"
    if preconditioner == "ssor":
        if not (compiled and off_diagonal):
            raise ValueError(
                "preconditioner='ssor' needs the compiled path (numba) and off_diagonal=True; "
                "use preconditioner='jacobi'."
            )
        X, rnorm, it = ssor_pcg(A, B, 1.0 / inv, rtol, maxiter)
    else:
        solve = _pcg_numba if compiled else _pcg_numpy
        shift = 1.0 / inv if off_diagonal else None  # after the renumbering
        X, rnorm, it = solve(A, B, inv, target2, maxiter, shift)
    if perm is not None:
        out = np.empty_like(X)
        out[perm] = X
        X = out
    if not np.all(rnorm**2 <= target2):
        worst = float(np.max(_safe_div(rnorm, bnorm)))
        warnings.warn(
            f"conjugate gradients stopped at max_iter={maxiter} before reaching a relative "
            f"residual of {rtol:g} (reached {worst:.3g}); the graph may be badly conditioned "
            "(near-duplicate points with huge affinities): raise max_iter.",
            ConvergenceWarning,
            stacklevel=3,
        )
    return X, it
