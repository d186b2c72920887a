"""The pure per-step mathematics of the Csató–Opper sparse on-line GP.

The posterior after t observations is represented on a set of basis vectors (BV)
``b_1 .. b_k`` (Csató & Opper, "Sparse on-line Gaussian processes", Neural Computation 14,
2002)::

    mean(x)      = k_B(x)^T alpha
    cov(x, x')   = k(x, x') + k_B(x)^T C k_B(x')
    Q            = K_B^{-1}   (inverse Gram matrix of the basis)

Storage layout (why it looks the way it does)
---------------------------------------------
The state lives in fixed, Fortran-ordered buffers of ``size`` slots.  A slot is either used
(holds a basis vector) or free (its row and column of ``C``, ``Q`` and ``K`` are exactly zero).
A new basis vector is written into a free slot and a deleted one simply zeroes its slot, so
no matrix is ever copied or re-indexed on the hot path.  Zero padding makes every rank-one
update a single in-place BLAS call over the whole buffer: numpy's
``C += r * np.outer(s, s)`` allocates a k x k temporary and is about twenty times slower at
k = 200.  ``C`` and ``Q`` are symmetric, and only their **upper triangles are kept current**
(BLAS ``dsymv``, ``dsyr`` and ``dsyr2`` read and write one triangle, halving the memory
traffic); use :func:`full` to read one as a whole matrix.  Buffers grow geometrically up
to ``capacity + 1`` slots (one spare for the point that is added before the least
informative one is removed).

Everything here is a plain function of an explicit :class:`SOGPState`; the estimator in
``_sparse_online.py`` only validates, streams and exposes it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.linalg import LinAlgError, blas, cho_factor, cho_solve

__all__ = [
    "GAMMA_FLOOR",
    "SOGPState",
    "delete_basis_vector",
    "deletion_scores",
    "full",
    "grow",
    "new_state",
    "refresh_inverse_gram",
    "update",
]

#: Relative novelty below which a point is never added, whatever ``tol`` says: adding a
#: point whose novelty is at round-off level would put ~1/eps entries into Q.
GAMMA_FLOOR = 1e-12

_dsyr = blas.dsyr
_dsyr2 = blas.dsyr2
_dsymv = blas.dsymv
_isfinite = math.isfinite


def full(M: np.ndarray) -> np.ndarray:
    """The symmetric matrix whose upper triangle ``M`` stores."""
    U = np.triu(M)
    return U + np.triu(U, 1).T


def _column(M: np.ndarray, j: int) -> np.ndarray:
    """Column ``j`` of the symmetric matrix stored in the upper triangle of ``M``."""
    return np.concatenate((M[:j, j], M[j, j:]))


@dataclass
class SOGPState:
    """Explicit state of a sparse on-line GP with ``n_targets`` outputs sharing one basis.

    Attributes
    ----------
    B : ndarray of shape (size, n_features)
        Basis-vector inputs; rows of free slots are garbage and never read unmasked.
    alpha : ndarray of shape (size, n_targets)
        Mean coefficients (zero at free slots).
    C : ndarray of shape (size, size), Fortran order
        Posterior covariance correction, upper triangle current (zero at free slots).
    Q : ndarray of shape (size, size), Fortran order
        Inverse Gram matrix of the basis, upper triangle current (zero at free slots).
    K : ndarray of shape (size, size), Fortran order
        Gram matrix of the basis, kept to recompute ``Q`` against drift.
    used : ndarray of shape (size,), bool
        Which slots hold a basis vector.
    birth : ndarray of shape (size,), int64
        Stream index at which each slot's basis vector arrived (for "oldest" deletion).
    n_changes : int
        Number of additions and deletions so far (drives the periodic refresh of ``Q``).
    """

    B: np.ndarray
    alpha: np.ndarray
    C: np.ndarray
    Q: np.ndarray
    K: np.ndarray
    used: np.ndarray
    birth: np.ndarray
    n_changes: int = 0
    n_basis: int = 0
    _mask: np.ndarray = field(default=None, repr=False)

    @property
    def size(self) -> int:
        return self.used.shape[0]

    def copy(self) -> SOGPState:
        return SOGPState(
            self.B.copy(),
            self.alpha.copy(),
            self.C.copy(order="F"),
            self.Q.copy(order="F"),
            self.K.copy(order="F"),
            self.used.copy(),
            self.birth.copy(),
            self.n_changes,
            self.n_basis,
            None if self._mask is None else self._mask.copy(),
        )

    @property
    def mask(self) -> np.ndarray:
        """``used`` as float64 (1.0 / 0.0), to zero kernel values at free slots."""
        if self._mask is None:
            self._mask = self.used.astype(float)
        return self._mask


def new_state(size: int, n_features: int, n_targets: int) -> SOGPState:
    """An empty state with ``size`` free slots."""
    return SOGPState(
        B=np.zeros((size, n_features)),
        alpha=np.zeros((size, n_targets)),
        C=np.zeros((size, size), order="F"),
        Q=np.zeros((size, size), order="F"),
        K=np.zeros((size, size), order="F"),
        used=np.zeros(size, dtype=bool),
        birth=np.zeros(size, dtype=np.int64),
    )


def grow(state: SOGPState, size: int) -> SOGPState:
    """Return a state with ``size >= state.size`` slots holding the same posterior."""
    old = state.size
    out = new_state(size, state.B.shape[1], state.alpha.shape[1])
    out.B[:old] = state.B
    out.alpha[:old] = state.alpha
    out.C[:old, :old] = state.C
    out.Q[:old, :old] = state.Q
    out.K[:old, :old] = state.K
    out.used[:old] = state.used
    out.birth[:old] = state.birth
    out.n_changes = state.n_changes
    out.n_basis = state.n_basis
    return out


def update(
    state: SOGPState,
    x: np.ndarray,
    y: np.ndarray,
    kx: np.ndarray,
    kxx: float,
    noise: float,
    tol: float,
    stamp: int = 0,
) -> int:
    """Absorb one observation ``(x, y)`` into ``state`` in place (Gaussian likelihood).

    Parameters
    ----------
    state : SOGPState
        Modified in place.  Nothing is written if a ``FloatingPointError`` is raised.
    x : ndarray of shape (n_features,)
    y : ndarray of shape (n_targets,)
    kx : ndarray of shape (state.size,)
        ``k(b_i, x)`` for used slots and exactly 0 for free slots.
    kxx : float
        Prior variance ``k(x, x)``.
    noise : float
        Observation-noise variance sigma_0^2 (> 0).
    tol : float
        Relative novelty tolerance: the basis grows only if ``gamma > tol * k(x, x)``.
    stamp : int, default=0
        Stream index stored with a new basis vector.

    Returns
    -------
    slot : int
        The slot of the new basis vector (full update), or -1 for a sparse update that kept
        the basis unchanged.  A full update needs a free slot: grow the state first.
    """
    C, Q = state.C, state.Q
    Ck = _dsymv(1.0, C, kx)
    Qk = _dsymv(1.0, Q, kx)
    mean = kx @ state.alpha
    var = kxx + kx @ Ck
    if var < 0.0:  # round-off only: the posterior variance is non-negative
        var = 0.0
    denom = noise + var
    q = (y - mean) / denom
    r = -1.0 / denom
    gamma = kxx - kx @ Qk
    if not (_isfinite(denom) and _isfinite(gamma) and _isfinite(q.sum())):
        raise FloatingPointError(
            "non-finite quantities in the sparse on-line GP update; the kernel "
            "hyperparameters or the noise variance are probably extreme"
        )
    if gamma > tol * kxx and gamma > GAMMA_FLOOR * kxx:
        f = int(np.argmin(state.used))
        if state.used[f]:
            raise RuntimeError("no free slot: call grow() before a full update")
        s = Ck
        s[f] = 1.0
        e = Qk
        e[f] = -1.0
        state.alpha += s[:, None] * q
        _dsyr(r, s, a=C, overwrite_a=1)
        _dsyr(1.0 / gamma, e, a=Q, overwrite_a=1)
        Kb = state.K
        Kb[:, f] = kx
        Kb[f, :] = kx
        Kb[f, f] = kxx
        state.B[f] = x
        state.used[f] = True
        state.birth[f] = stamp
        state._mask = None
        state.n_basis += 1
        state.n_changes += 1
        return f
    # Sparse update: project the new point onto the current basis (Q unchanged).
    eta = 1.0 / (1.0 + max(gamma, 0.0) * r)
    s = Ck + Qk
    state.alpha += s[:, None] * (q * eta)
    _dsyr(r * eta, s, a=C, overwrite_a=1)
    return -1


def deletion_scores(state: SOGPState, rule: str = "kl") -> np.ndarray:
    """Score of each slot; the basis vector with the lowest score is deleted first.

    ``"kl"`` is Csató & Opper's score ``sum_out alpha_i^2 / (Q_ii + C_ii)`` (the KL loss of
    removing b_i, to first order); ``"oldest"`` is the arrival index (a sliding window, for
    non-stationary targets).  Free slots score ``+inf``.
    """
    if rule == "oldest":
        s = state.birth.astype(float)
    else:
        a = state.alpha
        num = np.square(a[:, 0]) if a.shape[1] == 1 else np.einsum("ij,ij->i", a, a)
        den = state.Q.diagonal() + state.C.diagonal()
        den += ~state.used  # free slots: avoid 0/0 (they are set to inf below)
        s = num / den
    s[~state.used] = np.inf
    return s


def delete_basis_vector(state: SOGPState, j: int) -> None:
    """Remove the basis vector in slot ``j`` in place, with the KL-optimal correction.

    With ``a = alpha_j``, ``c = C_jj``, ``q = Q_jj`` and ``C*``, ``Q*`` the j-th columns
    without their j-th entry (REFERENCE §1; Csató & Opper 2002, eq. 3.17)::

        alpha <- alpha - (Q* + C*) a / (q + c)
        C     <- C + Q* Q*^T / q - (Q* + C*)(Q* + C*)^T / (q + c)
        Q     <- Q - Q* Q*^T / q
    """
    C, Q = state.C, state.Q
    a = state.alpha[j].copy()
    c = C[j, j]
    qj = Q[j, j]
    Qs = _column(Q, j)
    Qs[j] = 0.0
    w = _column(C, j)
    w += Qs
    w[j] = 0.0
    state.alpha -= w[:, None] * (a / (qj + c))
    # C += Qs Qs^T / q - w w^T / (q + c) as one symmetric rank-2 update:
    # with u = Qs/sqrt(q), v = w/sqrt(q + c): u u^T - v v^T = ((u+v)(u-v)^T + (u-v)(u+v)^T)/2.
    u = Qs * (1.0 / math.sqrt(qj))
    v = w * (1.0 / math.sqrt(max(qj + c, 1e-300)))
    _dsyr2(0.5, u + v, u - v, a=C, overwrite_a=1)
    _dsyr(-1.0, u, a=Q, overwrite_a=1)
    # Free slots must read as zero through dsymv, which only looks at the upper triangle;
    # the Gram matrix K is only read at used slots and needs no clearing.
    C[:j, j] = 0.0
    C[j, j:] = 0.0
    Q[:j, j] = 0.0
    Q[j, j:] = 0.0
    state.alpha[j] = 0.0
    state.used[j] = False
    state._mask = None
    state.n_basis -= 1
    state.n_changes += 1


def refresh_inverse_gram(state: SOGPState, jitter: float = 0.0) -> bool:
    """Recompute ``Q = K_B^{-1}`` from the stored Gram matrix.

    Rank-one updates of ``Q`` accumulate round-off; an O(k^3) refresh every O(k) basis
    changes keeps it the inverse of the Gram matrix at an amortised O(k^2) per change.
    (``C`` needs no re-symmetrisation: only its upper triangle is ever stored.)
    Returns False (and keeps the updated ``Q``) if the Gram matrix is numerically singular.
    """
    idx = np.flatnonzero(state.used)
    if idx.size == 0:
        return True
    Kb = state.K[np.ix_(idx, idx)]
    if jitter:
        Kb[np.diag_indices_from(Kb)] += jitter
    try:
        factor = cho_factor(Kb, lower=True, check_finite=False)
    except LinAlgError:
        return False
    inv = cho_solve(factor, np.eye(idx.size), check_finite=False)
    if not np.all(np.isfinite(inv)):
        return False
    inv = 0.5 * (inv + inv.T)
    state.Q[np.ix_(idx, idx)] = inv
    return True
