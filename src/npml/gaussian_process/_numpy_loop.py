r"""The numpy loop of the sparse on-line GP: the steps of :mod:`._updates` in O(n^2) BLAS calls.

:func:`._updates.observe` keeps the square root ``R`` of the whitened posterior covariance
``S = R R^T`` lower triangular, which the compiled loop does at no cost but which in numpy
takes several whole-matrix passes per step (the Carlson sweep is a cumulative sum over the
columns) and an O(n^3) re-triangularisation per deletion.  This loop keeps the same
posterior (``m``, ``S``, ``L``, the diagonals, the same decisions) with ``R`` a *general*
``n x c`` matrix, ``c >= n`` columns, and returns it to triangular form (an LQ
factorisation, :meth:`NumpyLoop.finish`) once per batch:

* **Measurement update.**  ``S' = R (I - phi phi^T / beta) R^T`` with ``phi = R^T a`` and
  ``beta = sigma^2 + |phi|^2``.  ``I - phi phi^T / beta = (I - c phi phi^T)^2`` for
  ``c = 1 / (beta + sqrt(sigma^2 beta))``, so ``R' = R - c (R phi) phi^T``: one rank-one
  update (BLAS ``dger``).  ``I - c phi phi^T`` has the eigenvalues 1 and
  ``sqrt(sigma^2 / beta) > 0``, so ``S'`` is a Gram matrix, positive semi-definite by
  construction, and ``|R'| <= |R|`` (no growth).
* **Full update.**  The new whitened coordinate is independent ``N(0, 1)``: ``R`` gains a
  row and a column with a one at their crossing, then the measurement update runs.
* **Deletion of b_j.**  The diagonals follow closed forms (``K_B^{-1}`` loses ``b_j`` by a
  Schur complement; see :meth:`NumpyLoop.delete`).  Csató–Opper's conditioning on
  ``w_j = 0`` (``w = K_B^{-1} f_B = L^{-T} u``) is a measurement of ``z^T u`` with
  ``z = L^{-1} e_j`` and no noise: the rank-one update above with ``sigma^2 = 0``.  Then
  ``b_j`` is moved to the end as in :func:`._updates.move_to_end`: its row of ``L`` goes
  last and ``n - 1 - j`` Givens rotations of adjacent columns (BLAS ``drot``, O(n) each)
  restore the triangle; the same rotations act on the whitened coordinates (rows of ``m``
  and ``R``), and the last coordinate is dropped (the marginal of the rest).  ``R`` does not
  need its triangle back, so a deletion is O(n (n - j + c)).
* **Columns.**  Each deletion leaves ``R`` one column wider than it is tall; when the
  buffer's columns run out an LQ factorisation compacts ``R`` back to ``n x n`` (O(n^3),
  once per ``EXTRA_COLUMNS`` deletions).

Every quantity that enters a write is checked finite first (O(n) dot products), so a step
that raises ``FloatingPointError`` has either written nothing or is discarded with the
batch's copy of the state by the estimator.  The compiled loop and this one agree to
round-off (``tests/gaussian_process``).
"""

from __future__ import annotations

import math

import numpy as np
from scipy.linalg import blas

from ._updates import (
    SOGPState,
    _keeps_out,
    append_basis_row,
    deletion_scores,
    inverse_diagonal_entry,
    redundant_basis_vector,
)

__all__ = ["EXTRA_COLUMNS", "NumpyLoop"]

#: Spare columns of the general square root: an LQ compaction every that many deletions.
EXTRA_COLUMNS = 64

_dtrsv = blas.dtrsv
_dgemv = blas.dgemv
_dger = blas.dger
_drot = blas.drot
_dtrsm = blas.dtrsm
_isfinite = math.isfinite
_sqrt = math.sqrt


class NumpyLoop:
    """Streams observations into a :class:`SOGPState` with numpy/BLAS calls only.

    Parameters
    ----------
    st : SOGPState
        Modified in place; its ``R`` is valid again only after :meth:`finish`.
    noise, thr, capacity, rule, forgetting
        As in :func:`._updates.observe` (``thr`` is ``max(tol, NOVELTY_FLOOR)``).
    """

    def __init__(
        self,
        st: SOGPState,
        noise: float,
        thr: float,
        redundancy: float,
        capacity: int | None,
        rule: str,
        forgetting: float,
    ) -> None:
        self.noise, self.thr, self.redundancy = float(noise), float(thr), float(redundancy)
        self.capacity, self.rule, self.forgetting = capacity, rule, float(forgetting)
        self.log_forgetting = math.log(self.forgetting)
        self._load(st)

    # ------------------------------------------------------------------------- buffers
    def _load(self, st: SOGPState) -> None:
        self.st = st
        n, size = st.n, st.size
        self.R = np.zeros((size, size + EXTRA_COLUMNS), order="F")
        self.R[:n, :n] = np.tril(st.R[:n, :n])
        self.c = n
        self.Rflat = self.R.reshape(-1, order="F")  # a view: strided rows for drot
        if not st.m.flags.f_contiguous:
            st.m = np.asfortranarray(st.m)
        self.mflat = st.m.reshape(-1, order="F")  # a view (Fortran order): rows for drot
        self.rhs = np.zeros((size, 2 + st.m.shape[1]), order="F")
        self.phi = np.zeros(self.R.shape[1])
        self.ones = np.ones(st.m.shape[1])

    def finish(self) -> SOGPState:
        """Write the triangular square root back into the state and return it."""
        st = self.st
        self._compact()
        R = st.R
        R.fill(0.0)
        np.fill_diagonal(R, 1.0)
        R[: st.n, : st.n] = self.R[: st.n, : st.n]
        return st

    def replace_state(self, st: SOGPState) -> None:
        """Continue on ``st`` (a grown copy of the finished state)."""
        self._load(st)

    def _compact(self) -> None:
        """LQ factorisation: ``R <- [T, 0]`` with ``T T^T = R R^T``, ``T`` lower, diag >= 0."""
        n, c = self.st.n, self.c
        if n == 0:
            self.R[:, :c] = 0.0
            self.c = 0
            return
        U = np.linalg.qr(self.R[:n, :c].T, mode="r")  # R^T = Z U, so R = U^T Z^T
        sign = np.where(np.diagonal(U) < 0.0, -1.0, 1.0)
        self.R[:, :c] = 0.0
        self.R[:n, :n] = U.T * sign
        self.c = n

    # ------------------------------------------------------------------------- one step
    def step(self, x: np.ndarray, y: np.ndarray, kx: np.ndarray, kxx: float, stamp: int) -> None:
        """Absorb ``(x, y)``; ``kx`` is the kernel row (zero beyond ``n``), ``kxx = k(x, x)``.

        The same decisions and posterior as :func:`._updates.observe`.
        """
        st = self.st
        n = st.n
        if self.c == self.R.shape[1]:
            self._compact()  # a free column for a full update
        L, R, m = st.L, self.R, st.m
        noise = self.noise
        a = _dtrsv(L, kx, lower=1)
        gamma = kxx - float(a @ a)
        mu = a @ m
        # Sums of a few entries (one per target): a dot product is the cheapest reduction.
        if not _isfinite(gamma + float(mu @ self.ones) + float(y @ self.ones)):
            raise FloatingPointError(
                "non-finite kernel values, mean or target in the sparse on-line GP update; the "
                "kernel hyperparameters are probably extreme"
            )
        near = int(kx[:n].argmax()) if n else -1
        # Only the c used columns (a leading column block is contiguous: no copy); phi gets
        # one spare entry for the column a full update adds.
        c = self.c
        phi = self.phi
        phi[c] = 0.0
        if c:
            _dgemv(1.0, R[:, :c], a, y=phi[:c], overwrite_y=1, trans=1)  # R^T a
            g = _dgemv(1.0, R[:, :c], phi[:c])  # S a (zero beyond n)
        else:
            g = np.zeros(st.size)
        p2 = float(phi[:c] @ phi[:c])  # entries beyond c are stale
        beta_s = noise + p2
        resid = (y - mu) / beta_s
        if not _isfinite(float(resid @ self.ones) + p2):
            raise FloatingPointError("non-finite innovation: the target is out of range")
        capacity = self.capacity
        s = None
        if gamma > self.thr * kxx:
            full = capacity is not None and n + 1 > capacity
            if self._full_update(x, y, a, g, phi, gamma, mu, beta_s, kxx, stamp, near, full):
                return
            s = self._s
        # Sparse update: the projection of (x, y) onto the basis.
        if near >= 0:
            st.seen[near] = stamp
        if s is None:
            s = _dtrsv(L, g, lower=1, trans=1)  # L^{-T} S a
        if not _isfinite(float(s @ s)):
            raise FloatingPointError("the update wrote non-finite values")
        if c:
            _dger(-1.0 / (beta_s + _sqrt(noise * beta_s)), g, phi[:c], a=R[:, :c], overwrite_a=1)
        m += g[:, None] * resid
        st.pdiag -= s * s / beta_s

    def _full_update(self, x, y, a, g, phi, gamma, mu, beta_s, kxx, stamp, near, full) -> bool:
        """Add ``x`` as a basis vector (and delete over capacity); False: do a sparse update."""
        st = self.st
        n, rule = st.n, self.rule
        L, R, m = st.L, self.R, st.m
        score = full and rule == "kl"
        rhs = self.rhs
        rhs[:, 0] = g
        rhs[:, 1] = a
        width = 2
        if score:
            width += m.shape[1]
            rhs[:, 2:width] = m
        W = _dtrsm(1.0, L, rhs[:, :width], lower=1, trans_a=1)
        s_sp, e = W[:n, 0], W[:n, 1]
        delta = _sqrt(gamma)
        beta = beta_s + gamma
        inc = e * e / gamma
        qd = st.qdiag[:n] + inc
        redundant = bool((qd * st.kdiag[:n] * self.redundancy > 1.0).any())
        sf = s_sp - e  # L_ext^{-T} S_ext a_ext, old coordinates (the new one is 1)
        victim = -1
        if not redundant and full:
            f = (y - mu) / beta
            if rule == "oldest":
                victim = int(st.birth[:n].argmin()) if n else 0
            else:
                # The KL scores after the full update (see _updates._kl_log_scores).
                ft = f[0] if m.shape[1] == 1 else f
                num = np.empty(n + 1)
                if m.shape[1] == 1:
                    al = W[:n, 2] + sf * ft
                    np.multiply(al, al, out=num[:n])
                    num[n] = ft * ft
                else:
                    al = W[:n, 2:] + sf[:, None] * f
                    np.einsum("ij,ij->i", al, al, out=num[:n])
                    num[n] = float(f @ f)
                pd = np.empty(n + 1)
                np.subtract(st.pdiag[:n] + inc, sf * sf / beta, out=pd[:n])
                pd[n] = 1 / gamma - 1 / beta
                ls = np.log(num / pd)  # (the estimator silences divide and invalid)
                if not pd.min() > 0.0:
                    ls[~(pd > 0.0)] = np.inf  # P_ii > 0 exactly: a round-off value loses
                if self.log_forgetting < 0.0:
                    age = stamp - st.seen[:n]
                    if near >= 0:
                        age[near] = 0
                    ls[:n] += age * self.log_forgetting
                victim = int(ls.argmin())
                if victim < n and _keeps_out(
                    gamma,
                    kxx,
                    inverse_diagonal_entry(L, n, victim) + inc[victim],
                    st.kdiag[victim],
                    0 if victim == near else stamp - st.seen[victim],
                    self.log_forgetting,
                ):
                    victim = n
            if victim == n:
                self._s = W[:, 0]  # L^{-T} S a, for the sparse update
                return False  # the full update then removing x is the sparse update
        if not _isfinite(float(sf @ sf) + float(s_sp @ s_sp)):
            raise FloatingPointError("the update wrote non-finite values")
        if near >= 0:
            st.seen[near] = stamp
        c = self.c
        resid = (y - mu) / beta
        append_basis_row(st, x, a, kxx, gamma, beta, qd, inc - sf * sf / beta, stamp)
        # The new coordinate: a row and a column of R with a one at their crossing.
        R[n, c] = 1.0
        phi[c] = delta
        g[n] = delta
        _dger(
            -1.0 / (beta + _sqrt(self.noise * beta)),
            g,
            phi[: c + 1],
            a=R[:, : c + 1],
            overwrite_a=1,
        )
        m += g[:, None] * resid
        st.n = n + 1
        st.n_changes += 1
        self.c = c + 1
        j = redundant_basis_vector(st)
        while j >= 0:
            self.delete(j, marginal=False)
            victim = -1
            j = redundant_basis_vector(st)
        if self.capacity is not None and st.n > self.capacity:
            if victim < 0:
                victim = int(np.argmin(self._scores(stamp)))
            marginal = rule == "oldest" or victim != st.n - 1
            self.delete(victim, marginal=marginal)
        if not bool(np.isfinite(m[: st.n]).all()):
            raise FloatingPointError("the update wrote non-finite values")
        return True

    def _scores(self, stamp: int) -> np.ndarray:
        return deletion_scores(self.st, self.rule, stamp, self.forgetting)

    # ------------------------------------------------------------------------- deletion
    def delete(self, j: int, marginal: bool) -> None:
        """Remove basis vector ``j`` (see the module docstring).

        ``marginal=False`` first conditions on its expansion coefficient ``w_j = 0``
        (Csató–Opper's removal); the diagonals then follow from ``K_B^{-1}`` losing ``b_j``:
        with ``q = K_B^{-1} e_j`` and ``N = K_B^{-1} - q q^T / q_j`` (whose restriction is
        the new inverse), ``diag(N Sigma N) = pdiag - 2 q h / q_j + q^2 (q^T Sigma q) / q_j^2``
        where ``Sigma = L S L^T`` is the posterior covariance at the basis and ``h = K_B^{-1}
        Sigma q``.
        """
        st = self.st
        n, size = st.n, st.size
        L, R, m = st.L, self.R, st.m
        ej = np.zeros(size)
        ej[j] = 1.0
        z = _dtrsv(L, ej, lower=1)  # L^{-1} e_j
        q = _dtrsv(L, z, lower=1, trans=1)  # K_B^{-1} e_j
        t = _dgemv(1.0, R, z, trans=1)  # R^T z
        if not marginal:
            # Condition on w_j = z^T u = 0: a noise-free measurement update.
            g = _dgemv(1.0, R, t)
            beta = float(t @ t)
            s = _dtrsv(L, g, lower=1, trans=1)
            m -= g[:, None] * ((z @ m) / beta)
            _dger(-1.0 / beta, g, t, a=R, overwrite_a=1)
            st.pdiag -= s * s / beta
            t = _dgemv(1.0, R, z, trans=1)  # zero up to round-off
        qjj = q[j]
        h = _dtrsv(L, _dgemv(1.0, R, t), lower=1, trans=1)
        st.pdiag -= (2.0 * h - q * (float(t @ t) / qjj)) * (q / qjj)
        st.qdiag -= q * q / qjj
        # Move b_j to the end: its row of L last, Givens rotations restore the triangle.
        perm = np.r_[np.arange(j), np.arange(j + 1, n), j]
        if j < n - 1:
            L[:n, :n] = L[perm, :n]
            c, Rf, mf, t_ = self.c, self.Rflat, self.mflat, m.shape[1]
            for i in range(j, n - 1):
                i1 = i + 1
                xv, yv = L[i, i], L[i, i1]
                r = math.hypot(xv, yv)
                if r == 0.0:
                    continue
                cs, sn = xv / r, yv / r
                _drot(L[i:n, i], L[i:n, i1], cs, sn, overwrite_x=1, overwrite_y=1)
                L[i, i1] = 0.0
                _drot(Rf, Rf, cs, sn, c, i, size, i1, size, overwrite_x=1, overwrite_y=1)
                _drot(mf, mf, cs, sn, t_, i, size, i1, size, overwrite_x=1, overwrite_y=1)
            # Positive diagonal: a column of L and its whitened coordinate change sign.
            neg = np.flatnonzero(np.diagonal(L)[j : n - 1] < 0.0) + j
            if neg.size:
                L[:, neg] *= -1.0
                R[neg] *= -1.0
                m[neg] *= -1.0
            for arr in (st.B, st.qdiag, st.pdiag, st.kdiag, st.birth, st.seen):
                arr[:n] = arr[perm]
        last = n - 1
        # Drop the last coordinate (the marginal of the others) and free the slot.
        L[last, :] = 0.0
        L[:, last] = 0.0
        L[last, last] = 1.0
        R[last, :] = 0.0
        m[last] = 0.0
        st.qdiag[last] = st.pdiag[last] = st.kdiag[last] = 0.0
        st.n = last
        st.n_changes += 1

    def refresh_diagonals(self) -> None:
        """:func:`._updates.refresh_diagonals` for the general square root."""
        st = self.st
        n = st.n
        if n == 0:
            return
        Wi = np.eye(st.size, n, order="F")
        Wi = _dtrsm(1.0, st.L, Wi, lower=1)[:n]  # L^{-1}[:, :n] restricted to n rows
        P = self.R[:n, : self.c].T @ Wi
        st.qdiag[:n] = np.einsum("ij,ij->j", Wi, Wi)
        st.pdiag[:n] = np.einsum("ij,ij->j", P, P)
