"""SSOR-preconditioned conjugate gradients with Eisenstat's trick, for ``diag(d) - W`` systems.

The label-propagation systems ``A = diag(d) - W`` (W a symmetric k-NN graph without
self-loops, restricted to the unlabelled points) are solved by ``block_pcg`` in
``_solvers``.  Jacobi-preconditioned CG needs about 95 iterations on a 10^5-point swiss
roll and 77 on 10-D moons (relative residual 1e-5); the symmetric SOR preconditioner

    M = (D/w - L) D^-1 (D/w - L^T),   L = strictly lower part of W,

cuts that to 37 and 30 at w = 1.3 (measured with scipy's ``cg`` on those systems; 42 and
35 at w = 1).  Applied naively M^-1 costs two triangular sweeps on top of the product
with A, twice the memory traffic of Jacobi's iteration.  Eisenstat's trick (Eisenstat
1981) runs CG on the split system ``C^-1 A C^-T y = C^-1 b`` with ``C = E D^-1/2``,
``E = D/w - L``: since ``A = E + E^T - (2/w - 1) D``,

    C^-1 A C^-T v = D^1/2 (t + E^-1 (u - (2/w - 1) D t)),   u = D^1/2 v,  t = E^-T u,

one backward sweep over the upper triangle and one forward sweep over the lower one, so an
iteration reads the graph once, as a product with A would.  W is read as a sorted CSR
matrix (row i's entries below the diagonal are a prefix of the row) and, when all its
weights are one (the connectivity graph ``knn_graph`` builds), without its weights.

Columns are solved four at a time (padded with zero columns, which stay zero): the sweeps
keep four accumulators in registers per row (one column at a time would read the graph's
indices once per column; a loop over a run-time number of columns measured 2-3x slower).

Stopping: the split residual is ``C^-1 r`` for the true residual ``r = b - A x``.  CG
stops on the split residual, then the true one is computed (half a product: ``r = C r^``)
and, while it is above ``rtol * |b|``, the split target is lowered by the ratio and CG
goes on, so the returned solution meets the same test as Jacobi's.
"""

from __future__ import annotations

import numpy as np

try:
    from numba import njit

    HAVE_NUMBA = True
except ImportError:  # pragma: no cover - exercised only without numba
    HAVE_NUMBA = False

__all__ = ["OMEGA", "ssor_pcg"]

#: Relaxation factor (0 < w < 2).  Measured iterations to 1e-5 on the 10^5-point swiss
#: roll / 10-D moons systems: w = 1.0: 42 / 35, 1.3: 37 / 30, 1.6: 38 / 30.
OMEGA = 1.3


if HAVE_NUMBA:

    @njit(cache=True, nogil=True)
    def _lower_ends(indptr, indices):  # pragma: no cover - compiled
        # mid[i]: the first entry of row i at or right of the diagonal (sorted indices)
        n = indptr.size - 1
        mid = np.empty(n, dtype=np.int64)
        for i in range(n):
            t = indptr[i]
            e = indptr[i + 1]
            while t < e and indices[t] < i:
                t += 1
            mid[i] = t
        return mid

    @njit(cache=True, nogil=True)
    def _backward(indptr, mid, indices, data, d, sq, w, c0, V, T):  # pragma: no cover
        # T = E^-T (D^1/2 V) on columns c0..c0+3: t_i = w (u_i + sum_{j>i} w_ij t_j) / d_i
        n = d.size
        for i in range(n - 1, -1, -1):
            a0 = a1 = a2 = a3 = 0.0
            if data is None:
                for t in range(mid[i], indptr[i + 1]):
                    j = indices[t]
                    a0 += T[j, c0]
                    a1 += T[j, c0 + 1]
                    a2 += T[j, c0 + 2]
                    a3 += T[j, c0 + 3]
            else:
                for t in range(mid[i], indptr[i + 1]):
                    j = indices[t]
                    x = data[t]
                    a0 += x * T[j, c0]
                    a1 += x * T[j, c0 + 1]
                    a2 += x * T[j, c0 + 2]
                    a3 += x * T[j, c0 + 3]
            h = w / d[i]
            s = sq[i]
            T[i, c0] = h * (s * V[i, c0] + a0)
            T[i, c0 + 1] = h * (s * V[i, c0 + 1] + a1)
            T[i, c0 + 2] = h * (s * V[i, c0 + 2] + a2)
            T[i, c0 + 3] = h * (s * V[i, c0 + 3] + a3)

    @njit(cache=True, nogil=True)
    def _forward(indptr, mid, indices, data, d, sq, w, c0, V, T, Y, Q, pq):  # pragma: no cover
        # Y = E^-1 (D^1/2 V - K D T), Q = D^1/2 (T + Y) (the split operator applied to V),
        # pq += V . Q per column
        n = d.size
        k = 2.0 / w - 1.0
        s0 = s1 = s2 = s3 = 0.0
        for i in range(n):
            a0 = a1 = a2 = a3 = 0.0
            if data is None:
                for t in range(indptr[i], mid[i]):
                    j = indices[t]
                    a0 += Y[j, c0]
                    a1 += Y[j, c0 + 1]
                    a2 += Y[j, c0 + 2]
                    a3 += Y[j, c0 + 3]
            else:
                for t in range(indptr[i], mid[i]):
                    j = indices[t]
                    x = data[t]
                    a0 += x * Y[j, c0]
                    a1 += x * Y[j, c0 + 1]
                    a2 += x * Y[j, c0 + 2]
                    a3 += x * Y[j, c0 + 3]
            h = w / d[i]
            s = sq[i]
            kd = k * d[i]
            y0 = h * (s * V[i, c0] - kd * T[i, c0] + a0)
            y1 = h * (s * V[i, c0 + 1] - kd * T[i, c0 + 1] + a1)
            y2 = h * (s * V[i, c0 + 2] - kd * T[i, c0 + 2] + a2)
            y3 = h * (s * V[i, c0 + 3] - kd * T[i, c0 + 3] + a3)
            Y[i, c0] = y0
            Y[i, c0 + 1] = y1
            Y[i, c0 + 2] = y2
            Y[i, c0 + 3] = y3
            q0 = s * (T[i, c0] + y0)
            q1 = s * (T[i, c0 + 1] + y1)
            q2 = s * (T[i, c0 + 2] + y2)
            q3 = s * (T[i, c0 + 3] + y3)
            Q[i, c0] = q0
            Q[i, c0 + 1] = q1
            Q[i, c0 + 2] = q2
            Q[i, c0 + 3] = q3
            s0 += V[i, c0] * q0
            s1 += V[i, c0 + 1] * q1
            s2 += V[i, c0 + 2] * q2
            s3 += V[i, c0 + 3] * q3
        pq[c0] += s0
        pq[c0 + 1] += s1
        pq[c0 + 2] += s2
        pq[c0 + 3] += s3

    @njit(cache=True, nogil=True)
    def _split_one(indptr, mid, indices, data, d, sq, w, V, T, Y, Q):  # pragma: no cover
        # the backward then forward sweep of one column (m = 1: two classes); returns V . Q
        n = d.size
        k = 2.0 / w - 1.0
        for i in range(n - 1, -1, -1):
            a = 0.0
            for t in range(mid[i], indptr[i + 1]):
                a += (1.0 if data is None else data[t]) * T[indices[t], 0]
            T[i, 0] = w / d[i] * (sq[i] * V[i, 0] + a)
        pq = 0.0
        for i in range(n):
            a = 0.0
            for t in range(indptr[i], mid[i]):
                a += (1.0 if data is None else data[t]) * Y[indices[t], 0]
            y = w / d[i] * (sq[i] * V[i, 0] - k * d[i] * T[i, 0] + a)
            Y[i, 0] = y
            q = sq[i] * (T[i, 0] + y)
            Q[i, 0] = q
            pq += V[i, 0] * q
        return pq

    @njit(cache=True, nogil=True)
    def _apply_split(indptr, mid, indices, data, d, sq, w, V, T, Y, Q, pq):  # pragma: no cover
        # Q = the split operator applied to V, pq = V . Q per column
        if V.shape[1] == 1:
            pq[0] = _split_one(indptr, mid, indices, data, d, sq, w, V, T, Y, Q)
            return
        pq[:] = 0.0
        for c0 in range(0, V.shape[1], 4):
            _backward(indptr, mid, indices, data, d, sq, w, c0, V, T)
            _forward(indptr, mid, indices, data, d, sq, w, c0, V, T, Y, Q, pq)

    @njit(cache=True, nogil=True)
    def _forward_solve(indptr, mid, indices, data, d, w, B, Y):  # pragma: no cover
        # Y = E^-1 B, column by column (once per solve: not unrolled)
        n, m = B.shape
        for c in range(m):
            for i in range(n):
                a = 0.0
                for t in range(indptr[i], mid[i]):
                    a += (1.0 if data is None else data[t]) * Y[indices[t], c]
                Y[i, c] = w * (B[i, c] + a) / d[i]

    @njit(cache=True, nogil=True)
    def _backward_solve(indptr, mid, indices, data, d, w, B, Y):  # pragma: no cover
        # Y = E^-T B
        n, m = B.shape
        for c in range(m):
            for i in range(n - 1, -1, -1):
                a = 0.0
                for t in range(mid[i], indptr[i + 1]):
                    a += (1.0 if data is None else data[t]) * Y[indices[t], c]
                Y[i, c] = w * (B[i, c] + a) / d[i]

    @njit(cache=True, nogil=True)
    def _lower_product(indptr, mid, indices, data, d, w, Z, out):  # pragma: no cover
        # out = E Z = (D/w - L) Z
        n, m = Z.shape
        for c in range(m):
            for i in range(n):
                a = 0.0
                for t in range(indptr[i], mid[i]):
                    a += (1.0 if data is None else data[t]) * Z[indices[t], c]
                out[i, c] = d[i] / w * Z[i, c] - a

    @njit(cache=True, nogil=True)
    def _updates(X, P, R, Q, alpha):  # pragma: no cover - compiled
        # X += alpha P; R -= alpha Q; returns |r_j|^2 per column
        n, m = X.shape
        rr = np.zeros(m)
        for i in range(n):
            for j in range(m):
                X[i, j] += alpha[j] * P[i, j]
                r = R[i, j] - alpha[j] * Q[i, j]
                R[i, j] = r
                rr[j] += r * r
        return rr

    @njit(cache=True, nogil=True)
    def _new_direction(P, R, beta):  # pragma: no cover - compiled
        n, m = P.shape
        for i in range(n):
            for j in range(m):
                P[i, j] = R[i, j] + beta[j] * P[i, j]


def _safe_div(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.divide(a, b, out=np.zeros_like(a), where=b > 0)


def ssor_pcg(
    W,
    B: np.ndarray,
    diag: np.ndarray,
    rtol: float,
    maxiter: int,
    *,
    omega: float = OMEGA,
) -> tuple[np.ndarray, np.ndarray, int]:
    """Solve ``(diag(diag) - W) X = B`` by SSOR-preconditioned CG (Eisenstat's trick).

    Parameters
    ----------
    W : CSR matrix of shape (n, n)
        Symmetric, no diagonal entries, sorted indices (``diag - W`` positive definite).
    B : ndarray of shape (n, m)
    diag : ndarray of shape (n,)
        > 0.
    rtol : float
        Stop when every column's true residual norm is below ``rtol`` times its
        right-hand side's.
    maxiter : int
        Iterations at most (all restarts of the split target together).
    omega : float, default=OMEGA
        SOR relaxation factor, in (0, 2).

    Returns
    -------
    X : ndarray of shape (n, m)
    rnorm : ndarray of shape (m,)
        True residual norms of the columns.
    n_iter : int
    """
    indptr = W.indptr.astype(np.int64)
    indices = W.indices.astype(np.int32)
    data = None if np.all(W.data == 1.0) else np.asarray(W.data, dtype=np.float64)
    d = np.asarray(diag, dtype=np.float64)
    n, m = B.shape
    mp = 1 if m == 1 else -(-m // 4) * 4
    Bp = np.zeros((n, mp))
    Bp[:, :m] = B
    mid = _lower_ends(indptr, indices)
    sq = np.sqrt(d)
    w = float(omega)
    # split right-hand side b^ = C^-1 b = D^1/2 E^-1 b; start from y = 0
    R = np.empty((n, mp))
    _forward_solve(indptr, mid, indices, data, d, w, Bp, R)
    R *= sq[:, None]
    bnorm = np.linalg.norm(Bp, axis=0)
    target2 = (rtol * bnorm) ** 2
    split_target2 = (rtol * np.linalg.norm(R, axis=0)) ** 2
    Y = np.zeros((n, mp))  # the split unknowns
    P = R.copy()
    T = np.empty((n, mp))
    Yw = np.empty((n, mp))
    Q = np.empty((n, mp))
    pq = np.empty(mp)
    rr = np.einsum("ij,ij->j", R, R)
    it = 0
    true2 = np.full(mp, np.inf)
    while True:
        while it < maxiter and not np.all(rr <= split_target2):
            _apply_split(indptr, mid, indices, data, d, sq, w, P, T, Yw, Q, pq)
            alpha = _safe_div(rr, pq)
            rr_new = _updates(Y, P, R, Q, alpha)
            _new_direction(P, R, _safe_div(rr_new, rr))
            rr = rr_new
            it += 1
        # the true residual r = C r^ = E D^-1/2 r^
        Z = R / sq[:, None]
        Rt = np.empty((n, mp))
        _lower_product(indptr, mid, indices, data, d, w, Z, Rt)
        true2 = np.einsum("ij,ij->j", Rt, Rt)
        bad = true2 > target2
        if not bad.any() or it >= maxiter:
            break
        # lower the split targets of the columns still above by their ratio (with a margin)
        ratio = _safe_div(target2[bad], true2[bad])
        split_target2[bad] = np.minimum(split_target2[bad], rr[bad]) * ratio * 0.25
    # x = C^-T y = E^-T D^1/2 y
    X = np.empty((n, mp))
    _backward_solve(indptr, mid, indices, data, d, w, Y * sq[:, None], X)
    return X[:, :m], np.sqrt(true2[:m]), it
