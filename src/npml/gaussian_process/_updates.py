r"""The per-step mathematics of the Csató–Opper sparse on-line GP, in a stable parametrisation.

Csató & Opper ("Sparse on-line Gaussian processes", Neural Computation 14, 2002) keep the
posterior on basis vectors (BV) ``b_1 .. b_n`` as::

    mean(x)    = k_B(x)^T alpha
    cov(x, x') = k(x, x') + k_B(x)^T C k_B(x'),        Q = K_B^{-1}

and update ``alpha``, ``C`` and ``Q`` by rank-one corrections.  ``Q`` and ``C`` are about as
ill-conditioned as ``K_B``, which on a robot's data (densely sampled, time-correlated inputs)
reaches 1e10 and beyond: the explicit inverse then loses every digit, the novelty test reads
round-off, and ``K_B + K_B C K_B`` stops being positive semi-definite.  This module keeps the
same posterior in factors that stay well conditioned.

Derivation
----------
**Whitened coordinates.**  Let ``K_B = L L^T`` be the Cholesky factor in basis order and
``u = L^{-1} f_B`` the whitened basis values: a priori ``u ~ N(0, I)``.  With
``a(x) = L^{-1} k_B(x)`` the prior process is ``f(x) = a(x)^T u + r(x)``, where the residual
``r`` is independent of ``u`` with variance ``gamma(x) = k(x, x) - |a(x)|^2`` (the novelty of
Csató–Opper and of the approximate-linear-dependence test).  The posterior is Gaussian on
``u`` with mean ``m`` and covariance ``S = R R^T`` (``R`` lower triangular with a positive
diagonal), and the residual keeps its prior::

    mean(x) = a^T m,        var(x) = gamma(x) + |R^T a|^2.

In Csató–Opper's variables ``alpha = L^{-T} m``, ``C = L^{-T}(S - I) L^{-1}``, ``Q = L^{-T}
L^{-1}``.  Nothing below forms ``L^{-1}`` explicitly: only triangular solves with ``L``.

**Observation (sparse update).**  Csató & Opper project ``(x, y)`` onto the basis: the
likelihood becomes ``y = a^T u + eps``, ``eps ~ N(0, sigma^2)``.  (Their factor
``eta = 1 / (1 + gamma r)`` is exactly what removes ``gamma`` from the innovation variance.)
That is a Kalman measurement update of ``(m, S)``: with ``phi = R^T a`` and
``beta = sigma^2 + |phi|^2``::

    m <- m + S a (y - a^T m) / beta,        S <- S - S a a^T S / beta.

The covariance is updated in square-root form (Carlson, 1973): with the suffix sums
``rho_j = sigma^2 + sum_{l >= j} phi_l^2`` (so ``rho_0 = beta``) and
``G_{>j} = sum_{l > j} phi_l R[:, l]``, the new factor is

    R'[:, j] = sqrt(rho_{j+1} / rho_j) R[:, j] - phi_j / sqrt(rho_j rho_{j+1}) G_{>j},

column by column from the last.  It is the Givens-rotation "array" update with the
rotations' products telescoped, so it is as stable as the orthogonal form.  ``R'`` is lower
triangular, its diagonal is ``R_jj sqrt(rho_{j+1}/rho_j) > 0`` (``rho`` are sums of
positive terms, never differences), so ``S' = R' R'^T`` is **positive definite by
construction**, whatever the round-off, and ``var(x) > 0`` for every ``x`` with
``k_B(x) != 0``.  The sweep also yields ``S a = G_{>=0}``.

**Full update (a new basis vector).**  Appending ``x`` as ``b_{n+1}`` extends the factor by
the row ``[a^T, sqrt(gamma)]`` (the Cholesky factor of the bordered Gram matrix), adds one
whitened coordinate ``u_{n+1} = r(x) / sqrt(gamma)`` which is ``N(0, 1)`` and independent
of ``u`` under the current posterior (the data so far saw ``f`` only through ``u``), so
``m <- [m; 0]``, ``R <- [[R, 0], [0, 1]]``, and then the measurement update above runs with
``a <- [a; sqrt(gamma)]``.  This is Csató–Opper's full update.

**Deletion.**  Csató & Opper's KL-optimal removal of ``b_j`` sets its expansion coefficient
to zero: in ``w = K_B^{-1} f_B`` (posterior mean ``alpha``, covariance ``P = Q + C``) the
posterior is *conditioned* on ``w_j = 0``; their formulas for ``alpha``, ``C``, ``Q`` are
this conditioning (``P <- P - P_{:j} P_{j:} / P_jj``) and the exact inverse of the smaller
Gram matrix.  If ``b_j`` is the last basis vector, ``w_j = u_n / L_nn``, so the removal is
"condition on ``u_n = 0``, then drop coordinate ``n``".  With ``R``'s last row
``[r^T, rho]``, conditioning is a Carlson update of the leading block with ``phi = r`` and
``sigma^2 = rho^2`` (positive: the diagonal of ``R``), and ``m_top -= S_{top,n} m_n / S_nn``
with ``S_{top,n} = R_top r``.  Removing a point right after adding it is then exactly the
sparse update.  The alternative is the moment-matching projection: keep the marginal
posterior of the remaining basis values, i.e. just drop coordinate ``n`` (``R_top`` is the
factor of the marginal because ``R`` is triangular).  Conditioning imposes ``w_j = 0`` as if
it had been observed, which distorts the posterior when ``w_j`` is well determined (an
informative vector); measured on a 7-D random walk with the oldest-first rule, the recent
RMSE was 2.8 with conditioning and 0.029 with the marginal.  The estimator removes the point
just added by conditioning (Csató–Opper's sparse update) and any other vector by the
marginal.  Any ``b_j`` is first moved to the end by adjacent swaps: swapping ``b_i`` and
``b_{i+1}`` permutes two rows of ``L`` and an orthogonal 2x2 reflection of columns
``(i, i+1)`` makes it triangular again; the same reflection acts on ``u`` (rows of ``m`` and
``R``), and a second reflection of two columns of ``R`` (which does not change ``R R^T``)
restores its triangle.  Everything is orthogonal or a Carlson step, O(n (n - j)) in all.

**Deletion scores and forgetting.**  The KL score of ``b_i`` is ``alpha_i^2 / P_ii``, the
squared z-score of its expansion coefficient.  Under drift it freezes the basis: a vector
added in a new region has the information of one observation, a vector in an old region
that of thousands, so the new one always scores lowest and leaves at once.  The remedy is
the score the vector would have under back-to-prior forgetting (``S <- f S + (1 - f) I``,
``m <- sqrt(f) m`` per observation) of the information it has not refreshed: for a vector
last seen (the nearest basis vector to an input) ``tau`` observations ago the score shrinks
by ``f ** tau``.  Only the choice of which vector leaves is affected: applying the forgetting
to the posterior itself was measured to cost accuracy on every stream (it discards
information that is still true), while discounting the score lets the basis follow the
trajectory and keeps periodic streams' far side.

**Swaps at capacity.**  When the basis is full, admitting a novel point means deleting
another vector.  The KL score is myopic about that trade: with little noise, a point's
single observation pins its coefficient down, so a fresh point often outscores vectors
elsewhere, and at a capacity that barely covers a periodic trajectory the basis bunched
behind the current point, leaving the rest of the lap uncovered (3.1x the error of a
same-budget sliding window).  So a novel point replaces the KL rule's
victim ``b_v`` only if its relative novelty ``gamma / k(x, x)`` exceeds the victim's
relative leave-one-out novelty ``1 / ((K_B^{-1})_vv k(b_v, b_v))`` (with the point added)
times the victim's forgetting discount ``forgetting ** tau_v``; otherwise the step is the
sparse update.  A swap then never leaves the basis more redundant than it was, while a
drifting input, whose points are novel and whose old vectors are discounted, still moves
the basis along.

**Which points become basis vectors.**  A point is added only if its novelty is above
``max(tol, NOVELTY_FLOOR) * k(x, x)``; otherwise it is projected (sparse update).  Adding a
point lowers the leave-one-out novelty ``1 / (K_B^{-1})_ii`` of its neighbours; a basis
vector whose leave-one-out novelty falls below ``REDUNDANCY_FLOOR * k(b_i, b_i)`` has become
numerically dependent on the others and is removed at once (the KL-optimal deletion below,
whatever the deletion rule).  That bounds the conditioning:
``lambda_min(K_B) >= 1 / tr(K_B^{-1}) >= REDUNDANCY_FLOOR * k_min / n``, so
``cond(K_B) <= n^2 / REDUNDANCY_FLOOR`` (for a stationary kernel).  The floors are tied to
the machine precision: a triangular solve with ``L`` has a forward error of about
``eps * cond(L) * |a|``, so the computed novelty carries an absolute error of about
``eps * cond(L) * k(x, x)``, and the entry floor must stay above it: ``eps^(2/3)`` does for
``cond(L)`` up to ``1 / sqrt(eps^(2/3))`` (about 3e5).  That bound is a worst case (a
basis whose every vector sits at the floor); in practice ``cond(L)`` stays far below it, and
the floors are set lower, from measurements: ``NOVELTY_FLOOR = eps^(2/3) / 40`` (9.2e-13)
and ``REDUNDANCY_FLOOR = NOVELTY_FLOOR / 10`` (a hysteresis, so that a vector is not removed
the moment a neighbour arrives at the entry floor).  Removing a dependent vector or
projecting a dependent point changes the mean by an amount that grows with the floor (the
part of ``k(., b_j)`` the other vectors do not span has norm ``sqrt(gamma_j)``); over 300
random 1-D grids with duplicates (noise variances 1e-2 to 1e-1) the largest error of exact
mode relative to scikit-learn was 3e-6 with both floors at ``eps^(2/3) / 4`` and 5e-7 with
the values above, and the long-stream health checks (1e5 to 1e6 updates, see
``bench/bench_sogp_streams.py``) hold with them.  A numerically dependent point (a
duplicate, a point of a dense grid) is always projected rather than added.

**Bookkeeping.**  ``diag(P)`` and ``diag(Q)`` are kept as vectors, updated with the exact
rank-one formulas of each step (``P -= s s^T / beta`` with ``s = L^{-T} S a``; insertion adds
``e e^T / gamma`` with ``e = L^{-T} a``; deletion removes the removed vector's column) and
recomputed from the factors every few hundred basis changes (:func:`refresh_diagonals`);
they only choose which vector leaves and which is numerically dependent, never enter the
posterior.  When a point is novel and the basis is full, the scores after the full update
are computed from the current state first; if the point itself would be removed, the step
is the sparse update (the same result, cheaper).

Storage
-------
All arrays have ``size`` slots; the first ``n`` hold the basis in Cholesky order.  ``L`` and
``R`` are Fortran-ordered with the identity in their unused trailing block (and zeros
elsewhere), so BLAS triangular routines may run on the whole buffer: a zero-padded kernel
row then gives zero-padded results.

Everything here is a plain function of an explicit :class:`SOGPState`; the estimator in
``_sparse_online.py`` validates, streams and exposes it, :mod:`._fast_stream` runs the
same steps compiled, and :mod:`._numpy_loop` runs them for long numpy batches with ``R``
kept general (not triangular) within the batch, which turns each step into a few BLAS-2
calls (short batches use :func:`observe` itself).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.linalg import blas, solve_triangular

__all__ = [
    "NOVELTY_FLOOR",
    "REDUNDANCY_FLOOR",
    "SOGPState",
    "carlson_update",
    "check_committed",
    "delete_basis_vector",
    "deletion_scores",
    "grow",
    "move_to_end",
    "new_state",
    "observe",
    "redundant_basis_vector",
    "refresh_diagonals",
    "swap_adjacent",
    "whitened",
]

#: Relative novelty below which a point never becomes a basis vector (see the module
#: docstring): machine epsilon to the power 2/3 over 40, about 9e-13.
NOVELTY_FLOOR = float(np.finfo(float).eps ** (2.0 / 3.0) / 40.0)
#: Relative leave-one-out novelty below which a basis vector is removed as numerically
#: dependent: a tenth of the entry floor (a hysteresis, see the module docstring).
REDUNDANCY_FLOOR = NOVELTY_FLOOR / 10.0

_dtrsv = blas.dtrsv
_dtrmv = blas.dtrmv
_dtrsm = blas.dtrsm
_isfinite = math.isfinite


@dataclass
class SOGPState:
    """Explicit state of a sparse on-line GP with ``n_targets`` outputs sharing one basis.

    Attributes
    ----------
    B : ndarray of shape (size, n_features)
        Basis-vector inputs in Cholesky order (rows ``>= n`` are unused).
    L : ndarray of shape (size, size), Fortran order
        Lower Cholesky factor of the basis Gram matrix (identity in the unused block).
    R : ndarray of shape (size, size), Fortran order
        Lower factor of the whitened posterior covariance ``S = R R^T`` (identity in the
        unused block).
    m : ndarray of shape (size, n_targets), Fortran order
        Whitened posterior mean (zero in unused rows).
    qdiag : ndarray of shape (size,)
        ``diag(K_B^{-1})``.
    pdiag : ndarray of shape (size,)
        ``diag(K_B^{-1} S_B K_B^{-1})`` where ``S_B`` is the posterior covariance at the basis:
        the denominator of the KL deletion score.
    kdiag : ndarray of shape (size,)
        ``k(b_i, b_i)``.
    birth : ndarray of shape (size,), int64
        Stream index at which each basis vector arrived (for "oldest" deletion).
    seen : ndarray of shape (size,), int64
        Stream index at which each basis vector was last the nearest one (largest kernel
        value) to an input, or arrived: the age its KL score is discounted by.
    n : int
        Number of basis vectors.
    n_changes : int
        Additions and deletions so far (drives :func:`refresh_diagonals`).
    """

    B: np.ndarray
    L: np.ndarray
    R: np.ndarray
    m: np.ndarray
    qdiag: np.ndarray
    pdiag: np.ndarray
    kdiag: np.ndarray
    birth: np.ndarray
    seen: np.ndarray
    n: int = 0
    n_changes: int = 0

    @property
    def size(self) -> int:
        return self.L.shape[0]

    def copy(self) -> SOGPState:
        return SOGPState(
            self.B.copy(),
            self.L.copy(order="F"),
            self.R.copy(order="F"),
            self.m.copy(order="F"),
            self.qdiag.copy(),
            self.pdiag.copy(),
            self.kdiag.copy(),
            self.birth.copy(),
            self.seen.copy(),
            self.n,
            self.n_changes,
        )


def new_state(size: int, n_features: int, n_targets: int) -> SOGPState:
    """An empty state with ``size`` free slots."""
    return SOGPState(
        B=np.zeros((size, n_features)),
        L=np.asfortranarray(np.eye(size)),
        R=np.asfortranarray(np.eye(size)),
        m=np.zeros((size, n_targets), order="F"),
        qdiag=np.zeros(size),
        pdiag=np.zeros(size),
        kdiag=np.zeros(size),
        birth=np.zeros(size, dtype=np.int64),
        seen=np.zeros(size, dtype=np.int64),
    )


def grow(state: SOGPState, size: int) -> SOGPState:
    """Return a state with ``size >= state.size`` slots holding the same posterior."""
    n = state.n
    out = new_state(size, state.B.shape[1], state.m.shape[1])
    out.B[:n] = state.B[:n]
    out.L[:n, :n] = state.L[:n, :n]
    out.R[:n, :n] = state.R[:n, :n]
    out.m[:n] = state.m[:n]
    for name in ("qdiag", "pdiag", "kdiag", "birth", "seen"):
        getattr(out, name)[:n] = getattr(state, name)[:n]
    out.n, out.n_changes = n, state.n_changes
    return out


# ----------------------------------------------------------------------------- square roots
def carlson_update(R: np.ndarray, phi: np.ndarray, sigma2: float) -> tuple[float, np.ndarray]:
    """Replace ``R`` (lower, n x n, in place) by the factor of ``R (I - phi phi^T/beta) R^T``.

    ``beta = sigma2 + |phi|^2``.  This is the square-root Kalman measurement update with
    ``phi = R^T a`` (see the module docstring).

    Returns
    -------
    beta : float
    g : ndarray of shape (n,)
        ``R phi`` for the factor before the update (``S a``).
    """
    n = phi.shape[0]
    rho = np.cumsum(np.concatenate(([sigma2], phi[::-1] * phi[::-1])))[::-1]
    nu = np.sqrt(rho[1:] / rho[:-1])
    pi = phi / np.sqrt(rho[1:] * rho[:-1])
    # Gsuf[:, j] = sum_{l >= j} phi_l R[:, l], accumulated from the last column.
    gsuf = np.cumsum((R * phi)[:, ::-1], axis=1)[:, ::-1]
    g = gsuf[:, 0].copy() if n else np.zeros(0)
    R *= nu
    if n > 1:
        R[:, :-1] -= gsuf[:, 1:] * pi[:-1]
    return float(rho[0]), g


def whitened(state: SOGPState, Kxb: np.ndarray) -> np.ndarray:
    """``A = L^{-1} k_B(X)^T`` of shape (n, n_points) for kernel rows ``Kxb`` (n_points, n)."""
    n = state.n
    return solve_triangular(state.L[:n, :n], Kxb.T, lower=True, check_finite=False)


# ----------------------------------------------------------------------------- one observation
def observe(
    state: SOGPState,
    x: np.ndarray,
    y: np.ndarray,
    kx: np.ndarray,
    kxx: float,
    noise: float,
    tol: float,
    stamp: int = 0,
    capacity: int | None = None,
    rule: str = "kl",
    forgetting: float = 1.0,
) -> bool:
    """Absorb one observation ``(x, y)`` into ``state`` in place (Gaussian likelihood).

    The whole step: the novelty test, the full or sparse update, the removal of basis
    vectors that became numerically dependent, and, over ``capacity``, the deletion that
    ``rule`` picks.  When the point just added would be the one deleted, the result is
    exactly Csató–Opper's sparse update, so that is what runs (it is cheaper).

    Parameters
    ----------
    state : SOGPState
        Modified in place.  Every quantity the step reads is checked to be finite before
        anything is written (a ``FloatingPointError`` then leaves ``state`` untouched), and
        what it wrote is checked after (:func:`check_committed`; a ``FloatingPointError``
        then means ``state`` must be discarded).
    x : ndarray of shape (n_features,)
    y : ndarray of shape (n_targets,)
    kx : ndarray of shape (state.size,)
        ``k(b_i, x)`` for the basis (first ``state.n`` entries) and exactly 0 after them.
    kxx : float
        Prior variance ``k(x, x)``.
    noise : float
        Observation-noise variance sigma^2 (> 0).
    tol : float
        Relative novelty tolerance: the basis grows only if ``gamma > tol * k(x, x)``.
    stamp : int, default=0
        Stream index of the observation.
    capacity : int or None, default=None
        Maximum number of basis vectors (None: no limit).
    rule : {"kl", "oldest"}, default="kl"
        Deletion rule, see :func:`deletion_scores`.
    forgetting : float, default=1.0
        Discount of the KL score per observation since a basis vector was last seen.

    Returns
    -------
    added : bool
        Whether ``x`` is a basis vector after the step.  A full update needs a free slot:
        grow the state first.
    """
    n = state.n
    L, R, m = state.L, state.R, state.m
    a = _dtrsv(L, kx, lower=1)
    gamma = kxx - float(a @ a)
    mu = a @ m
    if not (_isfinite(gamma) and np.isfinite(mu).all() and np.isfinite(y).all()):
        raise FloatingPointError(
            "non-finite kernel values, mean or target in the sparse on-line GP update; the "
            "kernel hyperparameters are probably extreme"
        )
    near = int(np.argmax(kx[:n])) if n else -1  # the nearest basis vector is seen now
    phi = _dtrmv(R, a, lower=1, trans=1)  # R^T a (zero beyond n)
    g = _dtrmv(R, phi, lower=1)  # S a
    beta_s = noise + float(phi @ phi)
    with np.errstate(over="ignore"):
        if not np.isfinite((y - mu) / beta_s).all():
            raise FloatingPointError("non-finite innovation: the target is out of range")
    add = bool(gamma > max(tol, NOVELTY_FLOOR) * kxx)
    score = add and capacity is not None and n + 1 > capacity and rule == "kl"
    # One back substitution with the current factor: s = L^{-T} S a, e = L^{-T} a, alpha.
    rhs = [g, a] + ([m[:, t] for t in range(m.shape[1])] if score else [])
    W = _dtrsm(1.0, L, np.asfortranarray(np.stack(rhs, axis=1)), lower=1, trans_a=1)
    s_sp = W[:n, 0]
    if add:
        if n == state.size:
            raise RuntimeError("no free slot: call grow() before a full update")
        e = W[:n, 1]
        delta = math.sqrt(gamma)
        beta = beta_s + gamma
        inc = e * e / gamma
        qd = state.qdiag[:n] + inc
        redundant = bool(np.any(qd * state.kdiag[:n] * REDUNDANCY_FLOOR > 1.0))
        sf = s_sp - e  # L_ext^{-T} S_ext a_ext, old coordinates (the new one is 1)
        victim = -1  # the vector to delete for capacity, when known before the update
        if not redundant and capacity is not None and n + 1 > capacity:
            f = (y - mu) / beta
            if rule == "oldest":
                victim = int(np.argmin(state.birth[:n])) if n else 0
            else:
                # Scores after the full update, from quantities of the current state.
                alpha = np.vstack((W[:n, 2:] + np.outer(sf, f), f))
                pd = np.append(state.pdiag[:n] + inc - sf * sf / beta, 1 / gamma - 1 / beta)
                age = stamp - np.append(state.seen[:n], stamp)
                if near >= 0:
                    age[near] = 0
                victim = int(np.argmin(_kl_log_scores(alpha, pd, age, forgetting)))
                if victim < n and _keeps_out(
                    gamma,
                    kxx,
                    inverse_diagonal_entry(L, n, victim) + inc[victim],
                    state.kdiag[victim],
                    age[victim],
                    math.log(forgetting),
                ):
                    victim = n
            if victim == n:
                add = False  # full update then removing x is the sparse update
        if near >= 0:
            state.seen[near] = stamp
        if add:
            resid = (y - mu) / beta
            append_basis_row(state, x, a, kxx, gamma, beta, qd, inc - sf * sf / beta, stamp)
            phi = phi.copy()
            phi[n] = delta
            carlson_update(R[: n + 1, : n + 1], phi[: n + 1], noise)
            m[:n] += g[:n, None] * resid
            m[n] = delta * resid
            state.n = n + 1
            state.n_changes += 1
            j = redundant_basis_vector(state)
            while j >= 0:
                delete_basis_vector(state, j)
                victim = -1
                j = redundant_basis_vector(state)
            if capacity is not None and state.n > capacity:
                if victim < 0:
                    victim = int(np.argmin(deletion_scores(state, rule, stamp, forgetting)))
                # Csató–Opper's removal for the point just added (their sparse update), the
                # moment-matching one for any other (see the module docstring).
                marginal = rule == "oldest" or victim != state.n - 1
                delete_basis_vector(state, victim, marginal=marginal)
            check_committed(state)
            return state.n > 0 and state.birth[state.n - 1] == stamp
    # Sparse update: the projection of (x, y) onto the basis.
    if near >= 0:
        state.seen[near] = stamp
    resid = (y - mu) / beta_s
    carlson_update(R[:n, :n], phi[:n], noise)
    m[:n] += g[:n, None] * resid
    state.pdiag[:n] -= s_sp * s_sp / beta_s
    check_committed(state)
    return False


def check_committed(state: SOGPState) -> None:
    """Raise ``FloatingPointError`` unless what a step wrote is finite and well formed.

    O(n): the whitened mean is finite, the diagonals of ``L`` and ``R`` are finite and
    positive, and the newest row of ``L`` is finite.  The estimator streams every batch on
    a copy of the state, so a step that fails here (after writing) is discarded whole.
    """
    n = state.n
    if n == 0:
        return
    dl = np.diagonal(state.L)[:n]
    dr = np.diagonal(state.R)[:n]
    ok = (
        bool(np.all(dl > 0) and np.all(dr > 0))
        and bool(np.isfinite(dl).all() and np.isfinite(dr).all())
        and bool(np.isfinite(state.m[:n]).all() and np.isfinite(state.L[n - 1, :n]).all())
    )
    if not ok:
        raise FloatingPointError("the update wrote non-finite values")


def append_basis_row(
    state: SOGPState,
    x: np.ndarray,
    a: np.ndarray,
    kxx: float,
    gamma: float,
    beta: float,
    qd: np.ndarray,
    dpdiag: np.ndarray,
    stamp: int,
) -> None:
    """Write the basis bookkeeping of a full update that appends ``x`` as vector ``n``.

    The bordered Cholesky row ``[a, sqrt(gamma)]`` of ``L``, the stored input, its prior
    variance, time stamps and the running diagonals (``qd``: diag of ``K_B^{-1}`` of the
    old vectors after the update; ``dpdiag``: the change of theirs of ``P``).  The
    covariance factor, the mean and ``state.n`` are the caller's (each loop keeps its own
    form of the square root).
    """
    n = state.n
    state.L[n, :n] = a[:n]
    state.L[n, n] = math.sqrt(gamma)
    state.B[n] = x
    state.kdiag[n] = kxx
    state.birth[n] = state.seen[n] = stamp
    state.qdiag[:n] = qd
    state.pdiag[:n] += dpdiag
    state.qdiag[n] = 1.0 / gamma
    state.pdiag[n] = 1.0 / gamma - 1.0 / beta


def inverse_diagonal_entry(L: np.ndarray, n: int, v: int) -> float:
    """``(K_B^{-1})_vv = ||L^{-1} e_v||^2`` from the Cholesky factor, O((n - v)^2).

    The swap test reads this entry exactly rather than from ``qdiag``: the running
    diagonal is updated by differences of numbers as large as ``1 / (novelty floor)``,
    and after 9e4 updates (2e4 at capacity) one entry was measured negative (-6 where the
    exact value is about 1e9), which made a swap test that trusted it keep every new point out for
    good (the model froze).  The test runs only when a point would replace a vector.
    """
    rhs = np.zeros(n - v)
    rhs[0] = 1.0
    z = _dtrsv(L[v:n, v:n], rhs, lower=1)
    return float(z @ z)


def _keeps_out(
    gamma: float, kxx: float, q: float, kdiag: float, age: int, log_forgetting: float
) -> bool:
    """Whether a novel point stays out instead of replacing the KL rule's victim.

    The swap goes ahead only if the point's relative novelty ``gamma / k(x, x)`` exceeds
    the victim's relative leave-one-out novelty ``1 / (q k(b, b))`` (``q`` its entry of
    ``K_B^{-1}`` with the point added) discounted by ``forgetting ** age`` like its score:
    a swap must not leave the basis more redundant than it was (see the module docstring).
    """
    return gamma * q * kdiag < kxx * math.exp(age * log_forgetting)


def _kl_log_scores(alpha, pdiag, age, forgetting):
    """Log of the discounted KL scores (see :func:`deletion_scores`)."""
    num = np.einsum("ij,ij->i", alpha, alpha)
    out = np.full(num.shape[0], np.inf)  # P_ii > 0 exactly; a round-off non-positive value
    ok = pdiag > 0
    with np.errstate(divide="ignore"):
        out[ok] = np.log(num[ok] / pdiag[ok])
    if forgetting < 1.0:
        out[ok] += age[ok] * math.log(forgetting)
    return out


def deletion_scores(
    state: SOGPState, rule: str = "kl", now: int = 0, forgetting: float = 1.0
) -> np.ndarray:
    """Score of each basis vector (shape (n,)); the lowest is deleted first.

    ``"kl"``: the log of Csató & Opper's score ``sum_out alpha_i^2 / (Q_ii + C_ii)`` (the
    KL loss of removing ``b_i``, to first order) times ``forgetting ** (now - seen_i)``;
    ``"oldest"``: the arrival index (a sliding window).
    """
    n = state.n
    if rule == "oldest":
        return state.birth[:n].astype(float)
    alpha = _dtrsm(1.0, state.L, state.m, lower=1, trans_a=1)[:n]
    return _kl_log_scores(alpha, state.pdiag[:n], now - state.seen[:n], forgetting)


def redundant_basis_vector(state: SOGPState) -> int:
    """The basis vector whose leave-one-out novelty is lowest, if below the floor, else -1.

    The leave-one-out novelty of ``b_i`` is ``1 / (K_B^{-1})_ii``.  Adding a point lowers it
    for its neighbours; a vector that becomes numerically dependent on the others is
    removed (with the KL-optimal correction) so that ``cond(K_B) <= n^2 / REDUNDANCY_FLOOR``.
    """
    n = state.n
    if n < 2:
        return -1
    ratio = state.qdiag[:n] * state.kdiag[:n]
    j = int(np.argmax(ratio))
    return j if ratio[j] * REDUNDANCY_FLOOR > 1.0 else -1


def swap_adjacent(state: SOGPState, i: int) -> None:
    """Swap basis vectors ``i`` and ``i + 1`` (same posterior, factors re-triangularised)."""
    L, R, m = state.L, state.R, state.m
    n, i1 = state.n, i + 1
    # Rows i, i+1 of L swap; a reflection of columns (i, i+1) zeroes the entry above the
    # diagonal.  Rows above i are zero in both columns.
    L[[i, i1], : i1 + 1] = L[[i1, i], : i1 + 1]
    x, y = L[i, i], L[i, i1]
    r = math.hypot(x, y)
    c, s = x / r, y / r
    u, v = L[i:n, i].copy(), L[i:n, i1].copy()
    L[i:n, i] = c * u + s * v
    L[i:n, i1] = s * u - c * v
    L[i, i1] = 0.0
    # The whitened coordinates see the same reflection: rows of m and R.
    u, v = m[i].copy(), m[i1].copy()
    m[i], m[i1] = c * u + s * v, s * u - c * v
    u, v = R[i, : i1 + 1].copy(), R[i1, : i1 + 1].copy()
    R[i, : i1 + 1] = c * u + s * v
    R[i1, : i1 + 1] = s * u - c * v
    # R R^T is unchanged by a reflection of two of R's columns: restore the triangle.
    x, y = R[i, i], R[i, i1]
    r = math.hypot(x, y)
    c, s = x / r, y / r
    u, v = R[i:n, i].copy(), R[i:n, i1].copy()
    R[i:n, i] = c * u + s * v
    R[i:n, i1] = s * u - c * v
    R[i, i1] = 0.0
    if R[i1, i1] < 0.0:
        R[i1:n, i1] *= -1.0
    for arr in (state.B, state.qdiag, state.pdiag, state.kdiag, state.birth, state.seen):
        arr[[i, i1]] = arr[[i1, i]]


def _lq_lower(M: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(T, Z)`` with ``M @ Z = T`` lower triangular with a non-negative diagonal, Z orthogonal."""
    Z, U = np.linalg.qr(M.T)  # M^T = Z U, so M Z = U^T
    sign = np.where(np.diagonal(U) < 0.0, -1.0, 1.0)
    return U.T * sign, Z * sign


def move_to_end(state: SOGPState, j: int) -> None:
    """Move basis vector ``j`` to the last position (same posterior, factors re-triangularised).

    The same result as the adjacent swaps ``j, j+1, ..., n-2`` (:func:`swap_adjacent`), by
    one orthogonal transformation of the trailing block: with the rows of ``L`` permuted,
    ``L_p[j:, j:] Z`` is made lower triangular (an LQ factorisation), ``Z^T`` acts on the
    whitened coordinates (rows of ``m`` and ``R``), and a second LQ factorisation of
    ``R[j:, j:]`` (a rotation of its columns, which leaves ``R R^T`` unchanged) restores its
    triangle.  O((n - j)^3) flops in LAPACK instead of O(n (n - j)) in Python-level steps.
    """
    n = state.n
    if j >= n - 1:
        return
    perm = np.r_[np.arange(j), np.arange(j + 1, n), j]
    L, R, m = state.L, state.R, state.m
    L[:n, :n] = L[perm, :n]
    T, Z = _lq_lower(L[j:n, j:n])
    L[j:n, j:n] = T
    # The whitened coordinates belong to the columns of L (not permuted): u' = Z^T u.
    m[j:n] = Z.T @ m[j:n]
    R[j:n, :n] = Z.T @ R[j:n, :n]
    T2, _ = _lq_lower(R[j:n, j:n])
    R[j:n, j:n] = T2
    for arr in (state.B, state.qdiag, state.pdiag, state.kdiag, state.birth, state.seen):
        arr[:n] = arr[perm]


def delete_basis_vector(state: SOGPState, j: int, marginal: bool = False) -> None:
    """Remove basis vector ``j`` in place.

    ``marginal=False`` is Csató–Opper's KL-optimal removal (condition on ``w_j = 0``);
    ``marginal=True`` keeps the exact marginal posterior of the remaining basis values (the
    moment-matching projection; see the module docstring).
    """
    if state.n - j > 8:
        move_to_end(state, j)  # one pair of QR factorisations in LAPACK
    else:
        for i in range(j, state.n - 1):
            swap_adjacent(state, i)
    L, R, m = state.L, state.R, state.m
    last = state.n - 1
    delta = L[last, last]
    lrow = L[last, :last]
    r = R[last, :last].copy()
    rho = R[last, last]
    W = np.zeros((state.size, 2), order="F")
    W[:last, 0] = lrow
    if marginal:
        # S_top = R_top R_top^T is already the marginal; only diag(P) changes.
        s = _dtrmv(R, np.concatenate((r, np.zeros(state.size - last))), lower=1)[:last]
        sigma = float(r @ r) + rho * rho
        W[:last, 1] = s
        W = _dtrsm(1.0, L, W, lower=1, trans_a=1)
        v = -W[:last, 0] / delta
        c = W[:last, 1]
        state.pdiag[:last] -= v * (2.0 * c + sigma * v)
    else:
        # Condition on u_last = 0: a Carlson update of the leading block with phi = r and
        # sigma^2 = rho^2 (R's last row is [r^T, rho]).
        beta, g = carlson_update(R[:last, :last], r, rho * rho)
        m[:last] -= g[:, None] * (m[last] / beta)
        W[:last, 1] = g - lrow * (beta / delta)
        W = _dtrsm(1.0, L, W, lower=1, trans_a=1)
        state.pdiag[:last] -= W[:last, 1] ** 2 / beta
    state.qdiag[:last] -= (W[:last, 0] / delta) ** 2
    # Free the slot: identity in L and R, zeros elsewhere.
    for M in (L, R):
        M[last, :] = 0.0
        M[:, last] = 0.0
        M[last, last] = 1.0
    m[last] = 0.0
    state.qdiag[last] = state.pdiag[last] = state.kdiag[last] = 0.0
    state.n = last
    state.n_changes += 1


def refresh_diagonals(state: SOGPState) -> None:
    """Recompute ``diag(K_B^{-1})`` and the KL denominators exactly from the factors.

    Their rank-one updates accumulate round-off (the entries reach ``1 / REDUNDANCY_FLOOR``);
    an O(n^3) recomputation every O(n) basis changes keeps them honest at an amortised
    O(n^2).  They only rank basis vectors for deletion: the posterior never reads them.
    """
    n = state.n
    if n == 0:
        return
    W = solve_triangular(state.L[:n, :n], np.eye(n), lower=True, check_finite=False)
    P = state.R[:n, :n].T @ W
    state.qdiag[:n] = np.einsum("ij,ij->j", W, W)
    state.pdiag[:n] = np.einsum("ij,ij->j", P, P)
