"""Compiled (numba) streaming loop of the sparse on-line GP, for the common kernels.

The maths is exactly that of :mod:`._updates` (same state layout: slots, upper triangles,
zero rows at free slots); only the execution differs.  A numpy step makes ~60 library
calls of about a microsecond each, so at k = 200 Python overhead, not the O(k^2) work,
dominates.  Here a whole batch runs in one compiled call: kernel row, both symmetric
matrix-vector products, the full or sparse update, the KL scores and the deletion.  It
returns to Python only when the buffers must grow, when ``Q`` is due for its periodic
refresh, or on a numerical breakdown.

Covered kernels: ``RBF`` (isotropic or ARD), ``Matern`` with nu in {0.5, 1.5, 2.5, inf} and
``RationalQuadratic``, each optionally multiplied by a ``ConstantKernel``.  Everything else
uses the numpy path.  numba is optional (the ``fast`` extra); without it the numpy path
runs, with identical results up to round-off.
"""

from __future__ import annotations

import math

import numpy as np
from sklearn.gaussian_process import kernels as K

try:  # numba is an optional accelerator
    from numba import njit

    HAVE_NUMBA = True
except ImportError:  # pragma: no cover - exercised only without numba
    HAVE_NUMBA = False

__all__ = [
    "HAVE_NUMBA",
    "STATUS_DONE",
    "STATUS_ERROR",
    "STATUS_GROW",
    "STATUS_REFRESH",
    "kernel_spec",
    "run_stream",
]

STATUS_DONE, STATUS_GROW, STATUS_REFRESH, STATUS_ERROR = 0, 1, 2, 3

# Radial profile codes (see _kernels._radial_profile for the formulas).
_RBF, _M05, _M15, _M25, _RQ = 0, 1, 2, 3, 4


def kernel_spec(kernel: K.Kernel, n_features: int):
    """``(code, amplitude, inv_l2, extra)`` if the compiled loop covers ``kernel``, else None."""
    amp = 1.0
    base = kernel
    if type(kernel) is K.Product:
        k1, k2 = kernel.k1, kernel.k2
        if type(k1) is K.ConstantKernel:
            amp, base = float(k1.constant_value), k2
        elif type(k2) is K.ConstantKernel:
            amp, base = float(k2.constant_value), k1
        else:
            return None
    kind = type(base)
    extra = 0.0
    if kind is K.RBF:
        code = _RBF
    elif kind is K.Matern:
        nu = float(base.nu)
        codes = {0.5: _M05, 1.5: _M15, 2.5: _M25}
        if np.isinf(nu):
            code = _RBF
        elif nu in codes:
            code = codes[nu]
        else:
            return None
    elif kind is K.RationalQuadratic:
        code, extra = _RQ, float(base.alpha)
    else:
        return None
    ls = np.broadcast_to(np.asarray(base.length_scale, dtype=float), (n_features,))
    return code, amp, np.ascontiguousarray(1.0 / ls**2), extra


if HAVE_NUMBA:

    @njit(cache=True, inline="always")
    def _profile(code, r2, extra):
        if code == 0:
            return math.exp(-0.5 * r2)
        if code == 4:
            return (1.0 + r2 / (2.0 * extra)) ** (-extra)
        r = math.sqrt(r2)
        if code == 1:
            return math.exp(-r)
        if code == 2:
            t = math.sqrt(3.0) * r
            return (1.0 + t) * math.exp(-t)
        t = math.sqrt(5.0) * r
        return (1.0 + t + (5.0 / 3.0) * r2) * math.exp(-t)

    # Re-association lets LLVM vectorise the reductions; NaN/inf semantics are kept (the
    # loop checks for a numerical breakdown), so no "fast" flags beyond these.
    _FM = {"reassoc", "contract"}

    @njit(cache=True, fastmath=_FM)
    def _symv_pair(C, Q, x, Cx, Qx):
        """Cx = C x and Qx = Q x for matrices stored in their upper triangles."""
        S = x.shape[0]
        for i in range(S):
            Cx[i] = 0.0
            Qx[i] = 0.0
        for j in range(S):
            xj = x[j]
            cj = 0.0
            qj = 0.0
            for i in range(j):
                cij = C[i, j]
                qij = Q[i, j]
                Cx[i] += cij * xj
                Qx[i] += qij * xj
                cj += cij * x[i]
                qj += qij * x[i]
            Cx[j] += cj + C[j, j] * xj
            Qx[j] += qj + Q[j, j] * xj

    @njit(cache=True, fastmath=_FM)
    def _syr(M, a, v):
        """M += a v v^T on the upper triangle."""
        S = v.shape[0]
        for j in range(S):
            avj = a * v[j]
            if avj != 0.0:
                for i in range(j + 1):
                    M[i, j] += avj * v[i]

    @njit(cache=True, fastmath=_FM)
    def _syr_pair(C, a, u, Q, b, v):
        """C += a u u^T and Q += b v v^T on the upper triangles, in one pass."""
        S = u.shape[0]
        for j in range(S):
            auj = a * u[j]
            bvj = b * v[j]
            for i in range(j + 1):
                C[i, j] += auj * u[i]
                Q[i, j] += bvj * v[i]

    @njit(cache=True, fastmath=_FM)
    def _delete(alpha, C, Q, used, counters, j, tmpq, tmpw):
        S = used.shape[0]
        m = alpha.shape[1]
        for i in range(S):
            if i <= j:
                tmpq[i] = Q[i, j]
                tmpw[i] = C[i, j]
            else:
                tmpq[i] = Q[j, i]
                tmpw[i] = C[j, i]
        qj = tmpq[j]
        c = tmpw[j]
        tmpq[j] = 0.0
        tmpw[j] = 0.0
        for i in range(S):
            tmpw[i] += tmpq[i]
        den = max(qj + c, 1e-300)
        for t in range(m):
            a = alpha[j, t] / den
            for i in range(S):
                alpha[i, t] -= tmpw[i] * a
        inv_q = 1.0 / qj
        inv_d = 1.0 / den
        for col in range(S):
            uq = tmpq[col]
            uw = tmpw[col]
            if uq != 0.0 or uw != 0.0:
                for i in range(col + 1):
                    C[i, col] += uq * inv_q * tmpq[i] - uw * inv_d * tmpw[i]
                    Q[i, col] -= uq * inv_q * tmpq[i]
        for i in range(j):
            C[i, j] = 0.0
            Q[i, j] = 0.0
        for i in range(j, S):
            C[j, i] = 0.0
            Q[j, i] = 0.0
        for t in range(m):
            alpha[j, t] = 0.0
        used[j] = False
        counters[0] -= 1
        counters[1] += 1

    @njit(cache=True, fastmath=_FM)
    def _stream(
        B,
        alpha,
        C,
        Q,
        Kb,
        used,
        birth,
        counters,
        X,
        Y,
        start,
        code,
        amp,
        inv_l2,
        extra,
        noise,
        tol,
        gamma_floor,
        capacity,
        oldest,
        refresh_every,
        stamp0,
    ):
        S, d = B.shape
        m = alpha.shape[1]
        kx = np.empty(S)
        Ck = np.empty(S)
        Qk = np.empty(S)
        tmpq = np.empty(S)
        tmpw = np.empty(S)
        q = np.empty(m)
        kxx = amp
        for row in range(start, X.shape[0]):
            if counters[0] == S and S < capacity + 1:
                return STATUS_GROW, row
            x = X[row]
            for i in range(S):
                if used[i]:
                    r2 = 0.0
                    for a in range(d):
                        t = B[i, a] - x[a]
                        r2 += t * t * inv_l2[a]
                    kx[i] = amp * _profile(code, r2, extra)
                else:
                    kx[i] = 0.0
            _symv_pair(C, Q, kx, Ck, Qk)
            var = kxx
            gamma = kxx
            for i in range(S):
                var += kx[i] * Ck[i]
                gamma -= kx[i] * Qk[i]
            if var < 0.0:
                var = 0.0
            denom = noise + var
            r = -1.0 / denom
            qsum = 0.0
            for t in range(m):
                mean = 0.0
                for i in range(S):
                    mean += kx[i] * alpha[i, t]
                q[t] = (Y[row, t] - mean) / denom
                qsum += q[t]
            if not (math.isfinite(denom) and math.isfinite(gamma) and math.isfinite(qsum)):
                return STATUS_ERROR, row
            before = counters[1]
            if gamma > tol * kxx and gamma > gamma_floor * kxx:
                f = 0
                while used[f]:
                    f += 1
                Ck[f] = 1.0
                Qk[f] = -1.0
                for t in range(m):
                    for i in range(S):
                        alpha[i, t] += Ck[i] * q[t]
                _syr_pair(C, r, Ck, Q, 1.0 / gamma, Qk)
                for i in range(S):
                    Kb[i, f] = kx[i]
                    Kb[f, i] = kx[i]
                Kb[f, f] = kxx
                for a in range(d):
                    B[f, a] = x[a]
                used[f] = True
                birth[f] = stamp0 + row
                counters[0] += 1
                counters[1] += 1
                if counters[0] > capacity:
                    best = -1
                    best_score = np.inf
                    for i in range(S):
                        if used[i]:
                            if oldest:
                                score = float(birth[i])
                            else:
                                num = 0.0
                                for t in range(m):
                                    num += alpha[i, t] * alpha[i, t]
                                score = num / (Q[i, i] + C[i, i])
                            if score < best_score:
                                best_score = score
                                best = i
                    _delete(alpha, C, Q, used, counters, best, tmpq, tmpw)
            else:
                g = gamma if gamma > 0.0 else 0.0
                eta = 1.0 / (1.0 + g * r)
                for i in range(S):
                    Ck[i] += Qk[i]
                for t in range(m):
                    qe = q[t] * eta
                    for i in range(S):
                        alpha[i, t] += Ck[i] * qe
                _syr(C, r * eta, Ck)
            if counters[1] // refresh_every != before // refresh_every:
                return STATUS_REFRESH, row + 1
        return STATUS_DONE, X.shape[0]


def run_stream(
    state, X, Y, start, spec, noise, tol, gamma_floor, capacity, oldest, refresh_every, stamp0
):
    """Run the compiled loop from row ``start``; returns ``(status, next_row)``."""
    code, amp, inv_l2, extra = spec
    counters = np.array([state.n_basis, state.n_changes], dtype=np.int64)
    status, row = _stream(
        state.B,
        state.alpha,
        state.C,
        state.Q,
        state.K,
        state.used,
        state.birth,
        counters,
        X,
        Y,
        start,
        code,
        amp,
        inv_l2,
        extra,
        noise,
        tol,
        gamma_floor,
        capacity,
        oldest,
        refresh_every,
        stamp0,
    )
    state.n_basis, state.n_changes = int(counters[0]), int(counters[1])
    state._mask = None
    return status, row
