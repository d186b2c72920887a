"""Compiled (numba) streaming loop of the sparse on-line GP, for the common kernels.

The mathematics is exactly that of :mod:`._updates` (same state, same steps in the same
order); only the execution differs.  A numpy step makes dozens of library calls of a few
microseconds each, so at k = 200 the overhead, not the O(k^2) work, dominates.  Here a whole
batch runs in one compiled call: kernel row, triangular solves, the Carlson square-root
update, the deletion scores, the swaps and the removal.  It returns to Python only when the
buffers must grow, when the score diagonals are due for their periodic recomputation, or
when a row reads or writes a non-finite value (the estimator then discards the copy of the
state that the batch ran on).

Layout (why the loops look the way they do): the Fortran-ordered ``L``, ``R`` and ``m`` of
the state are passed transposed, as C-ordered views, so that a column of ``L`` or ``R`` is a
contiguous row here.  Inner loops run over the whole leading block ``0 .. n-1`` rather than
over the triangle only: the entries outside the triangle are exact zeros (so the results are
unchanged) and LLVM vectorises a loop with a fixed start far better than one starting at a
moving index (measured: about 3x faster at k = 200, for twice the flops).

Covered kernels: those :func:`npml.kernels.compiled_spec` describes (radial kernels times
an optional constant).  Everything else uses the numpy path.  numba is optional (the
``fast`` extra); without it the numpy path runs, with identical results up to round-off.
"""

from __future__ import annotations

import math

import numpy as np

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
    "RowStepper",
    "run_stream",
]

STATUS_DONE, STATUS_GROW, STATUS_REFRESH, STATUS_ERROR = 0, 1, 2, 3


if HAVE_NUMBA:
    from ..kernels._compiled import radial_profile as _profile

    # Re-association and contraction let LLVM vectorise the reductions; NaN/inf semantics are
    # kept (every row is checked before and after it writes), so no "fast" flags beyond these.
    _FM = {"reassoc", "contract", "nsz", "arcp"}

    @njit(cache=True, fastmath=_FM)
    def _forward(LT, n, b, out):
        """out[:n] = L^{-1} b[:n] (column-oriented: LT[j] is column j of L)."""
        for i in range(n):
            out[i] = b[i]
        for j in range(n):
            col = LT[j]
            v = out[j] / col[j]
            for i in range(n):  # entries above the diagonal are zero
                out[i] -= col[i] * v
            out[j] = v

    @njit(cache=True, fastmath=_FM)
    def _inverse_diagonal(LT, n, v):
        """(K_B^{-1})_vv = ||L^{-1} e_v||^2, O((n - v)^2) (_updates.inverse_diagonal_entry)."""
        z = np.zeros(n)
        z[v] = 1.0
        s = 0.0
        for j in range(v, n):
            col = LT[j]
            zj = z[j] / col[j]
            s += zj * zj
            for i in range(j + 1, n):
                z[i] -= col[i] * zj
        return s

    @njit(cache=True, fastmath=_FM)
    def _back(LT, n, Win, Wout, r):
        """Wout[c, :n] = L^{-T} Win[c, :n] for c < r (dot form over columns of L).

        Four columns per pass share the loads of the solution vector; the 4 x 4 diagonal
        block is then solved directly.
        """
        for c in range(r):
            for i in range(n):
                Wout[c, i] = 0.0
        j = n - 1
        while j >= 3:
            c0 = LT[j]
            c1 = LT[j - 1]
            c2 = LT[j - 2]
            c3 = LT[j - 3]
            for c in range(r):
                out = Wout[c]
                d0 = 0.0
                d1 = 0.0
                d2 = 0.0
                d3 = 0.0
                for i in range(n):  # out[i] is still zero for i <= j
                    o = out[i]
                    d0 += c0[i] * o
                    d1 += c1[i] * o
                    d2 += c2[i] * o
                    d3 += c3[i] * o
                w = Win[c]
                x0 = (w[j] - d0) / c0[j]
                x1 = (w[j - 1] - d1 - c1[j] * x0) / c1[j - 1]
                x2 = (w[j - 2] - d2 - c2[j] * x0 - c2[j - 1] * x1) / c2[j - 2]
                x3 = (w[j - 3] - d3 - c3[j] * x0 - c3[j - 1] * x1 - c3[j - 2] * x2) / c3[j - 3]
                out[j] = x0
                out[j - 1] = x1
                out[j - 2] = x2
                out[j - 3] = x3
            j -= 4
        while j >= 0:
            col = LT[j]
            for c in range(r):
                out = Wout[c]
                s = 0.0
                for i in range(n):
                    s += col[i] * out[i]
                out[j] = (Win[c, j] - s) / col[j]
            j -= 1

    @njit(cache=True, fastmath=_FM)
    def _phi(RT, n, a, phi, G):
        """phi[:n] = R^T a and G[:n] = R phi = S a, in one pass over R; returns |phi|^2."""
        tot = 0.0
        for i in range(n):
            G[i] = 0.0
        for j in range(n):
            col = RT[j]
            p = 0.0
            for i in range(n):
                p += col[i] * a[i]
            phi[j] = p
            tot += p * p
            for i in range(n):
                G[i] += col[i] * p
        return tot

    @njit(cache=True, fastmath=_FM)
    def _carlson(RT, n, phi, sigma2, G):
        """Carlson update of R in place for a given phi; G = R_old phi; returns beta.

        Four columns per pass: the running sum G is loaded and stored once per pass.
        """
        rho = sigma2
        for i in range(n):
            G[i] = 0.0
        j = n - 1
        while j >= 3:
            p0 = phi[j]
            p1 = phi[j - 1]
            p2 = phi[j - 2]
            p3 = phi[j - 3]
            r1 = rho + p0 * p0
            r2 = r1 + p1 * p1
            r3 = r2 + p2 * p2
            r4 = r3 + p3 * p3
            nu0 = math.sqrt(rho / r1)
            nu1 = math.sqrt(r1 / r2)
            nu2 = math.sqrt(r2 / r3)
            nu3 = math.sqrt(r3 / r4)
            pi0 = p0 / math.sqrt(rho * r1)
            pi1 = p1 / math.sqrt(r1 * r2)
            pi2 = p2 / math.sqrt(r2 * r3)
            pi3 = p3 / math.sqrt(r3 * r4)
            c0 = RT[j]
            c1 = RT[j - 1]
            c2 = RT[j - 2]
            c3 = RT[j - 3]
            for i in range(n):
                g = G[i]
                a0 = c0[i]
                c0[i] = nu0 * a0 - pi0 * g
                g += p0 * a0
                a1 = c1[i]
                c1[i] = nu1 * a1 - pi1 * g
                g += p1 * a1
                a2 = c2[i]
                c2[i] = nu2 * a2 - pi2 * g
                g += p2 * a2
                a3 = c3[i]
                c3[i] = nu3 * a3 - pi3 * g
                g += p3 * a3
                G[i] = g
            rho = r4
            j -= 4
        while j >= 0:
            p = phi[j]
            rho_new = rho + p * p
            nu = math.sqrt(rho / rho_new)
            pi = p / math.sqrt(rho * rho_new)
            col = RT[j]
            for i in range(n):
                r = col[i]
                col[i] = nu * r - pi * G[i]
                G[i] += p * r
            rho = rho_new
            j -= 1
        return rho

    @njit(cache=True)
    def _swap(LT, RT, mT, B, qd, pd, kd, birth, seen, n, i):
        """Swap basis vectors i and i+1 (see _updates.swap_adjacent)."""
        i1 = i + 1
        for c in range(i1 + 1):  # rows i, i+1 of L
            t = LT[c, i]
            LT[c, i] = LT[c, i1]
            LT[c, i1] = t
        x = LT[i, i]
        y = LT[i1, i]
        r = math.hypot(x, y)
        c = x / r
        s = y / r
        ci = LT[i]
        ci1 = LT[i1]
        for row in range(i, n):
            u = ci[row]
            v = ci1[row]
            ci[row] = c * u + s * v
            ci1[row] = s * u - c * v
        ci1[i] = 0.0
        for t in range(mT.shape[0]):
            u = mT[t, i]
            v = mT[t, i1]
            mT[t, i] = c * u + s * v
            mT[t, i1] = s * u - c * v
        for col in range(i1 + 1):  # rows i, i+1 of R
            u = RT[col, i]
            v = RT[col, i1]
            RT[col, i] = c * u + s * v
            RT[col, i1] = s * u - c * v
        x = RT[i, i]
        y = RT[i1, i]
        r = math.hypot(x, y)
        c = x / r
        s = y / r
        ri = RT[i]
        ri1 = RT[i1]
        for row in range(i, n):
            u = ri[row]
            v = ri1[row]
            ri[row] = c * u + s * v
            ri1[row] = s * u - c * v
        ri1[i] = 0.0
        if ri1[i1] < 0.0:
            for row in range(i1, n):
                ri1[row] = -ri1[row]
        for a in range(B.shape[1]):
            t = B[i, a]
            B[i, a] = B[i1, a]
            B[i1, a] = t
        t = qd[i]
        qd[i] = qd[i1]
        qd[i1] = t
        t = pd[i]
        pd[i] = pd[i1]
        pd[i1] = t
        t = kd[i]
        kd[i] = kd[i1]
        kd[i1] = t
        tb = birth[i]
        birth[i] = birth[i1]
        birth[i1] = tb
        tb = seen[i]
        seen[i] = seen[i1]
        seen[i1] = tb

    @njit(cache=True, fastmath=_FM)
    def _delete(LT, RT, mT, B, qd, pd, kd, birth, seen, counters, j, marginal, phi, G, Win, Wout):
        """Remove basis vector j (see _updates.delete_basis_vector)."""
        n = counters[0]
        for i in range(j, n - 1):
            _swap(LT, RT, mT, B, qd, pd, kd, birth, seen, n, i)
        last = n - 1
        delta = LT[last, last]
        rho = RT[last, last]
        for c in range(last):
            phi[c] = RT[c, last]  # R's last row
        for c in range(last, n):
            phi[c] = 0.0
        if marginal:
            sigma = rho * rho
            for i in range(last):
                G[i] = 0.0
            for c in range(last):  # G = R_top r
                rc = phi[c]
                sigma += rc * rc
                col = RT[c]
                for i in range(last):
                    G[i] += col[i] * rc
            for i in range(last):
                Win[0, i] = LT[i, last]
                Win[1, i] = G[i]
            _back(LT, last, Win, Wout, 2)
            for i in range(last):
                v = -Wout[0, i] / delta
                pd[i] -= v * (2.0 * Wout[1, i] + sigma * v)
        else:
            beta = _carlson(RT, last, phi, rho * rho, G)
            for t in range(mT.shape[0]):
                f = mT[t, last] / beta
                mt = mT[t]
                for i in range(last):
                    mt[i] -= G[i] * f
            for i in range(last):
                Win[0, i] = LT[i, last]
                Win[1, i] = G[i] - LT[i, last] * (beta / delta)
            _back(LT, last, Win, Wout, 2)
            for i in range(last):
                pd[i] -= Wout[1, i] * Wout[1, i] / beta
        for i in range(last):
            w0 = Wout[0, i] / delta
            qd[i] -= w0 * w0
        S = LT.shape[0]
        for i in range(S):
            LT[last, i] = 0.0
            LT[i, last] = 0.0
            RT[last, i] = 0.0
            RT[i, last] = 0.0
        LT[last, last] = 1.0
        RT[last, last] = 1.0
        for t in range(mT.shape[0]):
            mT[t, last] = 0.0
        qd[last] = 0.0
        pd[last] = 0.0
        kd[last] = 0.0
        counters[0] = last
        counters[1] += 1

    @njit(cache=True)
    def _log_score(num, den, age, log_forgetting):
        """log of the KL score num/den discounted by forgetting**age (see _updates)."""
        if not den > 0.0:
            return np.inf
        if num <= 0.0:
            return -np.inf
        return math.log(num / den) + age * log_forgetting

    @njit(cache=True, fastmath=_FM)
    def _row(
        B,
        LT,
        RT,
        mT,
        qd,
        pd,
        kd,
        birth,
        seen,
        counters,
        x,
        y,
        kx,
        kxx,
        now,
        noise,
        thr,
        floor,
        capacity,
        oldest,
        log_forgetting,
        a,
        phi,
        G,
        Win,
        Wout,
        mu,
    ):
        """Absorb one observation, given its kernel row (see _updates.observe).

        Returns False if a quantity it reads is not finite (then nothing is written) or
        if what it wrote is not (then the caller discards the state: the estimator streams
        every batch on a copy).
        """
        n = counters[0]
        d = B.shape[1]
        nt = mT.shape[0]
        _forward(LT, n, kx, a)
        gamma = kxx
        for i in range(n):
            gamma -= a[i] * a[i]
        ok = math.isfinite(gamma)
        for t in range(nt):
            s = 0.0
            mt = mT[t]
            for i in range(n):
                s += a[i] * mt[i]
            mu[t] = s
            ok = ok and math.isfinite(s) and math.isfinite(y[t])
        if not ok:
            return False
        near = -1  # the nearest basis vector is seen now
        if n > 0:
            near = 0
            for i in range(1, n):
                if kx[i] > kx[near]:
                    near = i
        beta_s = noise + _phi(RT, n, a, phi, G)  # G = S a
        for t in range(nt):  # refuse an innovation that overflows (nothing written yet)
            if not math.isfinite((y[t] - mu[t]) / beta_s):
                return False
        add = gamma > thr * kxx
        score = add and n + 1 > capacity and not oldest
        # One back substitution: s = L^{-T} S a, e = L^{-T} a, alpha = L^{-T} m.
        for i in range(n):
            Win[0, i] = G[i]
        r = 1
        if add:
            for i in range(n):
                Win[1, i] = a[i]
            r = 2
        if score:
            for t in range(nt):
                mt = mT[t]
                for i in range(n):
                    Win[2 + t, i] = mt[i]
            r = 2 + nt
        _back(LT, n, Win, Wout, r)
        victim = -1
        delta = 0.0
        beta = beta_s
        if add:
            delta = math.sqrt(gamma)
            beta = beta_s + gamma
            inv_g = 1.0 / gamma
            redundant = False
            for i in range(n):
                q = qd[i] + Wout[1, i] * Wout[1, i] * inv_g
                if q * kd[i] * floor > 1.0:
                    redundant = True
            if not redundant and n + 1 > capacity:
                if oldest:
                    victim = 0
                    for i in range(1, n):
                        if birth[i] < birth[victim]:
                            victim = i
                else:
                    # Scores after the full update, from quantities of the current state.
                    victim = 0
                    best_score = np.inf
                    for i in range(n + 1):
                        num = 0.0
                        if i < n:
                            sf = Wout[0, i] - Wout[1, i]
                            for t in range(nt):
                                al = Wout[2 + t, i] + sf * (y[t] - mu[t]) / beta
                                num += al * al
                            e = Wout[1, i]
                            den = pd[i] + e * e * inv_g - sf * sf / beta
                            age = 0 if i == near else now - seen[i]
                        else:
                            for t in range(nt):
                                al = (y[t] - mu[t]) / beta
                                num += al * al
                            den = inv_g - 1.0 / beta
                            age = 0
                        sc = _log_score(num, den, age, log_forgetting)
                        if sc < best_score:
                            best_score = sc
                            victim = i
                if not oldest and victim < n:
                    # A swap must not make the basis more redundant (_updates.observe): x
                    # stays out unless it is more novel than the victim's discounted
                    # leave-one-out novelty.
                    e = Wout[1, victim]
                    q = _inverse_diagonal(LT, n, victim) + e * e * inv_g
                    age = 0 if victim == near else now - seen[victim]
                    if gamma * q * kd[victim] < kxx * math.exp(age * log_forgetting):
                        victim = n
                if victim == n:
                    add = False  # full update then removing x is the sparse update
        if near >= 0:
            seen[near] = now
        if add:  # append x: the bordered Cholesky factor, a fresh N(0, 1) coordinate
            inv_g = 1.0 / gamma
            for i in range(n):
                LT[i, n] = a[i]
                e = Wout[1, i]
                sf = Wout[0, i] - e
                qd[i] += e * e * inv_g
                pd[i] += e * e * inv_g - sf * sf / beta
            LT[n, n] = delta
            qd[n] = inv_g
            pd[n] = inv_g - 1.0 / beta
            for c in range(d):
                B[n, c] = x[c]
            kd[n] = kxx
            birth[n] = now
            seen[n] = now
            phi[n] = delta
            _carlson(RT, n + 1, phi, noise, G)
            for t in range(nt):
                f = (y[t] - mu[t]) / beta
                mt = mT[t]
                for i in range(n):
                    mt[i] += G[i] * f
                mt[n] = delta * f
            n += 1
            counters[0] = n
            counters[1] += 1
            # Numerically dependent vectors leave first (_updates.redundant_basis_vector).
            while counters[0] > 1:
                worst = 0
                worst_ratio = 0.0
                for i in range(counters[0]):
                    ratio = qd[i] * kd[i]
                    if ratio > worst_ratio:
                        worst_ratio = ratio
                        worst = i
                if worst_ratio * floor <= 1.0:
                    break
                _delete(
                    LT,
                    RT,
                    mT,
                    B,
                    qd,
                    pd,
                    kd,
                    birth,
                    seen,
                    counters,
                    worst,
                    False,
                    phi,
                    G,
                    Win,
                    Wout,
                )
                victim = -1
            n = counters[0]
            if n > capacity:
                if victim < 0:
                    if oldest:
                        victim = 0
                        for i in range(1, n):
                            if birth[i] < birth[victim]:
                                victim = i
                    else:
                        for t in range(nt):
                            mt = mT[t]
                            for i in range(n):
                                Win[2 + t, i] = mt[i]
                        _back(LT, n, Win[2:], Wout[2:], nt)
                        victim = 0
                        best_score = np.inf
                        for i in range(n):
                            num = 0.0
                            for t in range(nt):
                                num += Wout[2 + t, i] * Wout[2 + t, i]
                            sc = _log_score(num, pd[i], now - seen[i], log_forgetting)
                            if sc < best_score:
                                best_score = sc
                                victim = i
                # Csató–Opper's removal for the point just added (their sparse update),
                # the moment-matching one for any other (see _updates).
                _delete(
                    LT,
                    RT,
                    mT,
                    B,
                    qd,
                    pd,
                    kd,
                    birth,
                    seen,
                    counters,
                    victim,
                    oldest or victim != n - 1,
                    phi,
                    G,
                    Win,
                    Wout,
                )
        else:  # sparse update: the projection of (x, y) onto the basis
            _carlson(RT, n, phi, noise, G)
            for t in range(nt):
                f = (y[t] - mu[t]) / beta_s
                mt = mT[t]
                for i in range(n):
                    mt[i] += G[i] * f
            for i in range(n):
                pd[i] -= Wout[0, i] * Wout[0, i] / beta_s
        return _committed_ok(LT, RT, mT, counters[0])

    @njit(cache=True, fastmath=_FM)
    def _committed_ok(LT, RT, mT, n):
        """What a step wrote is finite and the factors keep a positive diagonal (O(n))."""
        for i in range(n):
            if not (LT[i, i] > 0.0 and RT[i, i] > 0.0):  # also False for NaN
                return False
            if not (math.isfinite(LT[i, i]) and math.isfinite(RT[i, i])):
                return False
            for t in range(mT.shape[0]):
                if not math.isfinite(mT[t, i]):
                    return False
        if n > 0:
            for i in range(n):  # the newest Cholesky row (the only one an addition writes)
                if not math.isfinite(LT[i, n - 1]):
                    return False
        return True

    @njit(cache=True, fastmath=_FM)
    def _stream(
        B,
        LT,
        RT,
        mT,
        qd,
        pd,
        kd,
        birth,
        seen,
        counters,
        X,
        Y,
        start,
        code,
        amp,
        inv_l2,
        extra,
        noise,
        thr,
        floor,
        capacity,
        oldest,
        log_forgetting,
        refresh_every,
        stamp0,
    ):
        S, d = B.shape
        nt = mT.shape[0]
        kx = np.zeros(S)
        a = np.zeros(S)
        phi = np.zeros(S)
        G = np.zeros(S)
        Win = np.zeros((nt + 2, S))
        Wout = np.zeros((nt + 2, S))
        mu = np.zeros(nt)
        kxx = amp
        for row in range(start, X.shape[0]):
            n = counters[0]
            if n == S and S < capacity + 1:
                return STATUS_GROW, row
            x = X[row]
            for i in range(n):
                r2 = 0.0
                for c in range(d):
                    t = B[i, c] - x[c]
                    r2 += t * t * inv_l2[c]
                kx[i] = amp * _profile(code, r2, extra)
            before = counters[1]
            if not _row(
                B,
                LT,
                RT,
                mT,
                qd,
                pd,
                kd,
                birth,
                seen,
                counters,
                x,
                Y[row],
                kx,
                kxx,
                stamp0 + row,
                noise,
                thr,
                floor,
                capacity,
                oldest,
                log_forgetting,
                a,
                phi,
                G,
                Win,
                Wout,
                mu,
            ):
                return STATUS_ERROR, row
            if counters[1] // refresh_every != before // refresh_every:
                return STATUS_REFRESH, row + 1
        return STATUS_DONE, X.shape[0]


def run_stream(
    state,
    X,
    Y,
    start,
    spec,
    noise,
    thr,
    floor,
    capacity,
    oldest,
    log_forgetting,
    refresh_every,
    stamp0,
):
    """Run the compiled loop from row ``start``; returns ``(status, next_row)``."""
    counters = np.array([state.n, state.n_changes], dtype=np.int64)
    status, row = _stream(
        state.B,
        state.L.T,
        state.R.T,
        state.m.T,
        state.qdiag,
        state.pdiag,
        state.kdiag,
        state.birth,
        state.seen,
        counters,
        X,
        Y,
        start,
        spec.code,
        spec.amplitude,
        spec.inv_l2,
        spec.extra,
        noise,
        thr,
        floor,
        capacity,
        oldest,
        log_forgetting,
        refresh_every,
        stamp0,
    )
    state.n, state.n_changes = int(counters[0]), int(counters[1])
    return status, row


class RowStepper:
    """Compiled steps for a Python loop over rows (kernels the compiled loop does not cover).

    The kernel row is computed in Python (:func:`npml.kernels.make_kernel_vector`); the
    rest of the step is the compiled ``_row``, the same code the compiled loop runs.
    """

    def __init__(self, state, noise, thr, floor, capacity, oldest, log_forgetting):
        self.params = (noise, thr, floor, capacity, oldest, log_forgetting)
        self._alloc(state.size, state.m.shape[1])

    def _alloc(self, size: int, n_targets: int) -> None:
        self.size = size
        self.a = np.zeros(size)
        self.phi = np.zeros(size)
        self.G = np.zeros(size)
        self.Win = np.zeros((n_targets + 2, size))
        self.Wout = np.zeros((n_targets + 2, size))
        self.mu = np.zeros(n_targets)
        self.counters = np.zeros(2, dtype=np.int64)

    def step(self, state, x, y, kx, kxx, now) -> bool:
        """One observation; False if a quantity it reads or writes is not finite."""
        if state.size != self.size:
            self._alloc(state.size, state.m.shape[1])
        c = self.counters
        c[0], c[1] = state.n, state.n_changes
        ok = _row(
            state.B,
            state.L.T,
            state.R.T,
            state.m.T,
            state.qdiag,
            state.pdiag,
            state.kdiag,
            state.birth,
            state.seen,
            c,
            x,
            y,
            kx,
            kxx,
            now,
            *self.params,
            self.a,
            self.phi,
            self.G,
            self.Win,
            self.Wout,
            self.mu,
        )
        state.n, state.n_changes = int(c[0]), int(c[1])
        return bool(ok)
