"""Kernel least-squares temporal differences with sparsification (report §2.5, eqs. 7-11).

The value of a fixed policy is approximated as ``V(s) = sum_j w_j k(d_j, s)`` over a
dictionary ``D = {d_1..d_m}`` of visited states (eq. 7).  LSTD solves ``A w = b`` with

    A = sum_t phi_t (phi_t - gamma phi'_t)^T,   b = sum_t phi_t r_t,          (eq. 8)

``phi_t = k(D, s_t)``, ``phi'_t = k(D, s_{t+1})`` (zero after a terminal transition); the
report's 1/n factors cancel in ``w``.  Two one-pass learners keep ``C = A^{-1}`` and never
``A``, both O(m^2) per transition:

:class:`KernelLSTD` — the report's recursion, as printed.
  A transition whose state is (approximately) linearly dependent on the dictionary in the
  kernel's feature space — approximate linear dependence (ALD): ``delta = k(s, s) -
  k_D(s)^T K_D^{-1} k_D(s) <= ald_threshold`` — is a rank-one update ``A + u v^T`` with
  ``u = phi_t``, ``v = phi_t - gamma phi'_t`` (Sherman-Morrison).  A new state joins the
  dictionary and A is bordered with the current transition only, ``[[A + u v^T, v* u],
  [u* v^T, u* v*]]`` (``u* = k(s_t, s_t)``, ``v* = k(s_t, s_t) - gamma k(s_t, s_{t+1})``),
  whose inverse is eq. (10); the weights follow eq. (11), ``w' = [w; (r_t - v^T w) / v*]``.
  (Checked by multiplying out: ``A' C' = I``.)  Its approximation is not bounded: the new
  row of A sees only later transitions, while earlier ones have large kernel values on the
  new state too.

:class:`KernelRLSTD` — npml's bounded alternative (Engel, Mannor & Meir's kernel RLS in the
  ALD coordinates, used for TD as in their GPTD): every state is represented by its
  projection coefficients ``a(s) = K_D^{-1} k_D(s)`` on the dictionary, and LSTD runs on
  these features.  When a state joins, earlier transitions get coordinate 0 on it — exact up
  to their ALD residual (``<= ald_threshold``), since they were linearly dependent on the
  older dictionary — so A is padded with the ridge on the new coordinate: the ALD residuals
  and that ridge are its only approximations.

Both accept :class:`~npml.rl.Transitions` or arrays.  §2.5.1's Laplacian criterion
``mu(d_i) = sum_j A_ij (f(d_i) - f(d_j))^2`` on a k-nearest-neighbour or extended
sphere-of-influence graph of the dictionary can gate new states (``admission="laplacian"``)
and, once the dictionary is full, swap them for less important ones
(``replacement="laplacian"``).  With a fixed dictionary (``basis=...``) and a ridge
``A_0 = regularization * I`` both recursions equal batch LSTD exactly.
"""

from __future__ import annotations

from numbers import Integral, Real
from typing import ClassVar

import numpy as np
from sklearn.exceptions import NotFittedError
from sklearn.gaussian_process.kernels import RBF, Kernel

from ..kernels import make_kernel_diag, make_kernel_vector
from ..utils import check_array_arg, check_bool_array_arg, check_same_length, check_scalar_arg
from ..utils._sklearn_compat import Interval, StrOptions
from ._base import ParamsMixin
from ._data import Transitions
from ._proximity import proximity_graph

__all__ = ["KernelLSTD", "KernelRLSTD", "batch_lstd"]

#: Dictionary buffers start this large and double (never max_basis^2 up front).
_INITIAL_BUFFER = 32


def _terminal(terminal, n: int) -> np.ndarray:
    if terminal is None:
        return np.zeros(n, dtype=bool)
    t = _column(terminal, "terminal")
    t = check_bool_array_arg(t, "terminal")
    if t.shape[0] != n:
        raise ValueError(f"terminal must hold one flag per transition ({n}); got {t.shape[0]}.")
    return t


def _column(x, name: str):
    # a 1-D array, or a column (n, 1) of one; a row (1, n) or a matrix is a mistake
    x = np.asarray(x) if not isinstance(x, str) else x
    if np.ndim(x) == 2 and np.shape(x)[1] == 1:
        return x[:, 0]
    if np.ndim(x) != 1:
        raise ValueError(f"{name} must be 1-D, shape (n,) (or a column (n, 1)); got {np.shape(x)}.")
    return x


def batch_lstd(
    kernel: Kernel,
    basis,
    S,
    R,
    S_next,
    *,
    discount: float,
    terminal=None,
    regularization: float = 0.0,
) -> np.ndarray:
    """Batch LSTD weights on a fixed dictionary: ``(A + reg I)^{-1} b`` of eq. (8).

    Parameters
    ----------
    kernel : Kernel
    basis : array-like of shape (m, d)
    S, S_next : array-like of shape (n, d)
    R : array-like of shape (n,)
    discount : float in [0, 1)
    terminal : array-like of bool, shape (n,), or None
    regularization : float >= 0

    Returns
    -------
    w : ndarray of shape (m,)
    """
    if not isinstance(kernel, Kernel):
        raise ValueError(f"kernel must be a scikit-learn Kernel; got {kernel!r}.")
    basis = check_array_arg(basis, "basis", ndim=2)
    S = check_array_arg(S, "S", ndim=2)
    S_next = check_array_arg(S_next, "S_next", ndim=2)
    R = check_array_arg(_column(R, "R"), "R", ndim=1)
    if not (S.shape[1] == S_next.shape[1] == basis.shape[1]):
        raise ValueError(
            f"S {S.shape}, S_next {S_next.shape} and basis {basis.shape} must have the same "
            "number of columns (the state dimension)."
        )
    check_same_length(S=S, R=R, S_next=S_next)
    discount = check_scalar_arg(discount, "discount", low=0.0, high=1.0, include_high=False)
    regularization = check_scalar_arg(regularization, "regularization", low=0.0)
    Phi = kernel(S, basis)
    Phi_next = kernel(S_next, basis)
    Phi_next[_terminal(terminal, S.shape[0])] = 0.0
    A = Phi.T @ (Phi - discount * Phi_next) + regularization * np.eye(len(basis))
    return np.linalg.solve(A, Phi.T @ R)


class _SparseTD(ParamsMixin):
    """What both one-pass learners share: parameters, validation, buffers, prediction."""

    _parameter_constraints: ClassVar[dict] = {
        "kernel": [None, Kernel],
        "discount": [Interval(Real, 0, 1, closed="left")],
        "ald_threshold": [Interval(Real, 0, None, closed="left")],
        "max_basis": [Interval(Integral, 1, None, closed="left")],
        "basis": [None, "array-like"],
        "regularization": [Interval(Real, 0, None, closed="neither")],
        "admission": [StrOptions({"ald", "laplacian"})],
        "replacement": [None, StrOptions({"laplacian"})],
        "graph": [StrOptions({"knn", "esig"})],
        "graph_neighbors": [Interval(Integral, 1, None, closed="left")],
        "admission_quantile": [Interval(Real, 0, 1, closed="both")],
    }

    _fitted = ("basis_", "weights_", "C_", "n_basis_", "n_transitions_", "n_features_in_", "_state")

    # ------------------------------------------------------------------ inputs
    def _transitions(self, S, R, S_next, terminal):
        if isinstance(S, Transitions):
            if R is not None or S_next is not None or terminal is not None:
                raise ValueError("pass either a Transitions or the arrays S, R, S_next.")
            # a time limit (truncated) still bootstraps: only terminated transitions do not
            S, R, S_next, terminal = S.states, S.rewards, S.next_states, S.terminated
        elif R is None or S_next is None:
            raise ValueError("give a Transitions, or the arrays S, R and S_next.")
        S = check_array_arg(S, "S", ndim=2)
        if hasattr(self, "n_features_in_") and S.shape[1] != self.n_features_in_:
            raise ValueError(
                f"states have {S.shape[1]} features; the model was fitted with "
                f"{self.n_features_in_}."
            )
        S_next = check_array_arg(S_next, "S_next", ndim=2)
        R = check_array_arg(_column(R, "R"), "R", ndim=1)
        if not (S.shape == S_next.shape and R.shape[0] == S.shape[0]):
            raise ValueError(
                f"S {S.shape}, R {R.shape} and S_next {S_next.shape} must describe the same "
                "number of transitions with the same state dimension."
            )
        return S, R, S_next, _terminal(terminal, S.shape[0])

    @property
    def _kernel(self) -> Kernel:
        return RBF(1.0) if self.kernel is None else self.kernel

    # ------------------------------------------------------------------ learning
    def fit(self, S, R=None, S_next=None, terminal=None):
        """Learn from scratch on a batch of transitions (in order).

        Parameters
        ----------
        S : Transitions or array-like of shape (n, n_features)
            The transitions, or their states.
        R : array-like of shape (n,)
            Rewards (with array ``S``).
        S_next : array-like of shape (n, n_features)
            Next states (with array ``S``).
        terminal : array-like of bool, shape (n,), or None
            Transitions that end in a terminal state (no bootstrap from ``S_next``).

        Returns
        -------
        self
        """
        saved = {k: self.__dict__[k] for k in self._fitted if k in self.__dict__}
        for name in self._fitted:
            self.__dict__.pop(name, None)
        try:
            return self.partial_fit(S, R, S_next, terminal)
        except Exception:
            self.__dict__.update(saved)  # a failed fit leaves the model as it was
            raise

    def partial_fit(self, S, R=None, S_next=None, terminal=None):
        """Absorb more transitions, O(n_basis^2) each; a failure leaves the model unchanged.

        Parameters
        ----------
        S, R, S_next, terminal
            As in :meth:`fit`.

        Returns
        -------
        self
        """
        self._validate_params()
        S, R, S_next, terminal = self._transitions(S, R, S_next, terminal)
        state = (
            self._initial_state(S.shape[1])
            if not hasattr(self, "_state")
            else {k: (v.copy() if isinstance(v, np.ndarray) else v) for k, v in self._state.items()}
        )
        kvec = make_kernel_vector(self._kernel)
        kdiag = make_kernel_diag(self._kernel, S.shape[1])
        for t in range(S.shape[0]):
            self._step(state, kvec, kdiag, S[t], R[t], S_next[t], terminal[t])
        m = state["m"]
        if not np.all(np.isfinite(state["w"][:m])):
            raise ValueError(
                "numerical breakdown (non-finite weights); the model is unchanged. "
                "Raise ald_threshold or regularization, or check the kernel's length scale."
            )
        self._state = state
        self.n_features_in_ = S.shape[1]
        self.n_basis_ = m
        self.n_transitions_ = state["n"]
        self.basis_ = state["D"][:m].copy()
        self.weights_ = self._weights(state)
        self.C_ = state["C"][:m, :m].copy()
        return self

    def _weights(self, st: dict) -> np.ndarray:
        return st["w"][: st["m"]].copy()

    def _initial_state(self, d: int) -> dict:
        if self.basis is not None:
            D = check_array_arg(self.basis, "basis", ndim=2)
            if D.shape[1] != d:
                raise ValueError(f"basis has {D.shape[1]} features; the states have {d}.")
            m = D.shape[0]
            kern = self._kernel
            return {
                "D": D.copy(),
                "m": m,
                "fixed": True,
                "n": 0,
                "C": np.eye(m) / self.regularization,
                "w": np.zeros(m),
                "Kinv": np.linalg.pinv(kern(D)) if isinstance(self, KernelRLSTD) else None,
                "b": np.zeros(m),
            }
        size = min(int(self.max_basis), _INITIAL_BUFFER)
        return {
            "D": np.zeros((size, d)),
            "m": 0,
            "fixed": False,
            "n": 0,
            "C": np.zeros((size, size)),
            "w": np.zeros(size),
            "Kinv": np.zeros((size, size)),
            "b": np.zeros(size),
        }

    @staticmethod
    def _grow(st: dict, cap: int) -> None:
        """Double the buffers (up to ``cap``) when the dictionary fills them."""
        size = st["C"].shape[0]
        if st["m"] < size or size >= cap:
            return
        new = min(2 * size, cap)
        for key in ("C", "Kinv"):
            big = np.zeros((new, new))
            big[:size, :size] = st[key]
            st[key] = big
        for key in ("w", "b"):
            st[key] = np.r_[st[key], np.zeros(new - size)]
        st["D"] = np.vstack([st["D"], np.zeros((new - size, st["D"].shape[1]))])

    def _full(self, st: dict) -> bool:
        return st["m"] >= int(self.max_basis)

    def _novelty(self, st: dict, kdiag, s, u) -> tuple[float, np.ndarray]:
        m = st["m"]
        a = st["Kinv"][:m, :m] @ u
        return float(kdiag(s) - u @ a), a

    def _grow_kinv(self, st: dict, s, a: np.ndarray, delta: float) -> None:
        """K_D^{-1} grows by the block inversion (used by the ALD test)."""
        m = st["m"]
        Kinv = st["Kinv"]
        Kinv[:m, :m] += np.outer(a, a) / delta
        Kinv[:m, m] = -a / delta
        Kinv[m, :m] = -a / delta
        Kinv[m, m] = 1.0 / delta
        st["D"][m] = s

    # ------------------------------------------------------------------ §2.5.1
    def _importance(self, st: dict, s, u) -> tuple[np.ndarray, float]:
        """Laplacian importance of the dictionary states and of s on their joint graph."""
        m, D = st["m"], st["D"][: st["m"]]
        w = self._weights(st)
        kern = self._kernel
        K = np.empty((m + 1, m + 1))
        K[:m, :m] = kern(D)
        K[m, :m] = K[:m, m] = u
        K[m, m] = 1.0
        f = np.r_[K[:m, :m] @ w, u @ w]
        P = np.vstack([D, s[None]])
        adj = proximity_graph(P, self.graph, self.graph_neighbors)
        Wt = np.where(adj, K, 0.0)
        mu = (Wt * np.square(f[:, None] - f[None, :])).sum(1)
        return mu[:m], float(mu[m])

    def _admit(self, st: dict, s, u) -> bool:
        """``admission="laplacian"``: an ALD-novel state must also be important enough."""
        if self.admission == "ald" or st["m"] <= self.graph_neighbors:
            return True
        mu, mu_s = self._importance(st, s, u)
        return mu_s >= float(np.quantile(mu, self.admission_quantile))

    def _replace(self, st: dict, s, u) -> int:
        """Swap the least important dictionary state for s if s is more important.

        Returns the index of the removed state, or -1 when nothing was removed.
        """
        if st["m"] <= self.graph_neighbors:
            return -1
        mu, mu_s = self._importance(st, s, u)
        j = int(np.argmin(mu))
        if mu_s <= mu[j]:
            return -1
        self._delete(st, j)
        return j

    @staticmethod
    def _delete(st: dict, j: int) -> None:
        """Remove dictionary state j: exact deletion of row/column j of A and of K_D."""
        m = st["m"]
        C, Kinv, w, b, D = st["C"], st["Kinv"], st["w"], st["b"], st["D"]
        keep = np.r_[0:j, j + 1 : m]
        # (A without row/col j)^{-1} = C_kk - C_kj C_jk / C_jj  (Schur complement of C)
        Ck = C[np.ix_(keep, keep)] - np.outer(C[keep, j], C[j, keep]) / C[j, j]
        Kk = Kinv[np.ix_(keep, keep)] - np.outer(Kinv[keep, j], Kinv[j, keep]) / Kinv[j, j]
        m1 = m - 1
        C[:m1, :m1] = Ck
        Kinv[:m1, :m1] = Kk
        b[:m1] = b[keep]
        D[:m1] = D[keep]
        w[:m1] = C[:m1, :m1] @ b[:m1]
        C[m1, :], C[:, m1], Kinv[m1, :], Kinv[:, m1] = 0.0, 0.0, 0.0, 0.0
        w[m1] = b[m1] = 0.0
        st["m"] = m1

    # ------------------------------------------------------------------ prediction
    def predict(self, S) -> np.ndarray:
        """Estimated values ``V(s) = sum_j weights_j k(basis_j, s)`` (eq. 7).

        Parameters
        ----------
        S : array-like of shape (n, n_features)

        Returns
        -------
        V : ndarray of shape (n,)
        """
        if not hasattr(self, "weights_"):
            raise NotFittedError(
                f"This {type(self).__name__} instance is not fitted yet; call fit or "
                "partial_fit first."
            )
        S = check_array_arg(S, "S", ndim=2)
        if S.shape[1] != self.n_features_in_:
            raise ValueError(
                f"S has {S.shape[1]} features; the model was fitted with {self.n_features_in_}."
            )
        if self.n_basis_ == 0:
            return np.zeros(S.shape[0])
        return self._kernel(S, self.basis_) @ self.weights_


class KernelLSTD(_SparseTD):
    """On-line kernel LSTD with ALD sparsification: the report's eqs. (10)-(11).

    Follows scikit-learn's conventions (``get_params``/``set_params``/``clone``, declared
    parameter constraints checked in ``fit``, atomic ``partial_fit``, pickling) but learns
    from transitions, not ``(X, y)``, so it is not a scikit-learn estimator.

    Parameters
    ----------
    kernel : Kernel or None, default=None
        A scikit-learn kernel; ``None`` means ``RBF(1.0)``.
    discount : float, default=0.95
        The discount factor gamma in [0, 1).
    ald_threshold : float, default=1e-2
        A state is novel when its ALD residual ``delta`` exceeds this.
    max_basis : int, default=300
        Dictionary capacity (buffers grow as needed; nothing of size max_basis^2 is
        allocated up front).
    basis : array-like of shape (m, d) or None, default=None
        A fixed dictionary instead of ALD growth (then the recursion is exact batch LSTD
        with the ridge ``regularization``).
    regularization : float, default=1e-6
        Ridge ``A_0 = regularization * I`` of a fixed dictionary.
    admission : {"ald", "laplacian"}, default="ald"
        ``"laplacian"`` (§2.5.1): a novel state joins only if its Laplacian importance is at
        least the ``admission_quantile`` quantile of the dictionary's.
    replacement : {None, "laplacian"}, default=None
        Once the dictionary is full: ``None`` absorbs novel states as rank-one updates;
        ``"laplacian"`` swaps a more important newcomer for the least important state
        (removal deletes its row and column of A exactly: Schur complement of C).
    graph : {"knn", "esig"}, default="knn"
        The importance graph: ``graph_neighbors`` nearest neighbours, or the extended
        sphere-of-influence graph of order ``graph_neighbors`` (see
        :func:`npml.rl.proximity_graph`).
    graph_neighbors : int, default=5
        Neighbours (k-NN) or sphere-of-influence order (eSIG; 1 is Toussaint's SIG).
    admission_quantile : float, default=0.25

    Attributes
    ----------
    basis_ : ndarray of shape (n_basis_, n_features)
    weights_ : ndarray of shape (n_basis_,)
    C_ : ndarray of shape (n_basis_, n_basis_)
        The inverse of the LSTD matrix A.
    n_basis_ : int
    n_transitions_ : int
    n_features_in_ : int

    Examples
    --------
    >>> import numpy as np
    >>> from npml.rl import KernelLSTD
    >>> rng = np.random.default_rng(0)
    >>> S = rng.uniform(-1, 1, size=(500, 1))
    >>> S_next = np.clip(S + rng.normal(scale=0.1, size=S.shape), -1, 1)
    >>> model = KernelLSTD(discount=0.9).fit(S, np.ones(500), S_next)
    >>> bool(abs(model.predict([[0.0]])[0] - 10.0) < 0.5)   # V = 1 / (1 - 0.9)
    True
    """

    def __init__(
        self,
        kernel=None,
        *,
        discount=0.95,
        ald_threshold=1e-2,
        max_basis=300,
        basis=None,
        regularization=1e-6,
        admission="ald",
        replacement=None,
        graph="knn",
        graph_neighbors=5,
        admission_quantile=0.25,
    ):
        self.kernel = kernel
        self.discount = discount
        self.ald_threshold = ald_threshold
        self.max_basis = max_basis
        self.basis = basis
        self.regularization = regularization
        self.admission = admission
        self.replacement = replacement
        self.graph = graph
        self.graph_neighbors = graph_neighbors
        self.admission_quantile = admission_quantile

    def _step(self, st: dict, kvec, kdiag, s, r, s_next, terminal) -> None:
        m, gamma = st["m"], float(self.discount)
        st["n"] += 1
        D = st["D"]
        u = kvec(s, D[:m]) if m else np.zeros(0)
        u_next = np.zeros(m) if (terminal or m == 0) else kvec(s_next, D[:m])
        if not st["fixed"]:
            delta, a = self._novelty(st, kdiag, s, u) if m else (float(kdiag(s)), u)
            novel = delta > self.ald_threshold
            if novel and self._full(st) and self.replacement == "laplacian":
                gone = self._replace(st, s, u)
                if gone >= 0:  # the others moved up: drop the removed state's features
                    keep = np.r_[0:gone, gone + 1 : m]
                    m = st["m"]
                    u, u_next = u[keep], u_next[keep]
                    delta, a = self._novelty(st, kdiag, s, u)
                    novel = delta > self.ald_threshold
            if novel and not self._full(st) and self._admit(st, s, u):
                self._grow(st, int(self.max_basis))
                if self._border(st, kvec, kdiag, s, r, s_next, terminal, u, u_next, a, delta):
                    return
        m = st["m"]
        if m == 0:
            return
        v = u - gamma * u_next
        C, w, b = st["C"], st["w"], st["b"]
        Cm = C[:m, :m]
        Cu = Cm @ u
        vC = v @ Cm
        denom = 1.0 + vC @ u
        if abs(denom) < 1e-12:
            return  # a (numerically) singular update: skip rather than blow up
        Cm -= np.outer(Cu, vC) / denom
        w[:m] += Cu * ((r - v @ w[:m]) / denom)
        b[:m] += u * r

    def _border(self, st, kvec, kdiag, s, r, s_next, terminal, u, u_next, a, delta) -> bool:
        """Eqs. (10)-(11): s joins the dictionary, A bordered with this transition."""
        m, gamma = st["m"], float(self.discount)
        C, w, b = st["C"], st["w"], st["b"]
        kss = float(kdiag(s))
        v = u - gamma * u_next
        u_star = kss
        v_star = kss - (0.0 if terminal else gamma * float(kvec(s, s_next[None])[0]))
        if abs(v_star) <= 1e-12 * max(kss, 1e-300):
            return False
        Cu = C[:m, :m] @ u
        vC = v @ C[:m, :m]
        C[:m, m] = -Cu / u_star
        C[m, :m] = -vC / v_star
        C[m, m] = (1.0 + vC @ u) / (u_star * v_star)
        w[m] = (r - v @ w[:m]) / v_star  # eq. (11)
        b[:m] += u * r
        b[m] = u_star * r
        self._grow_kinv(st, s, a, delta)
        st["m"] = m + 1
        return True


class KernelRLSTD(_SparseTD):
    """One-pass kernel LSTD in the ALD coordinates of the dictionary: a bounded approximation.

    Each state ``s`` is represented by ``a(s) = K_D^{-1} k_D(s)``, the coefficients of its
    projection on the dictionary's feature-space span, and recursive LSTD runs on these
    features (``A = reg I + sum_t a_t (a_t - gamma a'_t)^T``), O(m^2) per transition.  A
    novel state (ALD residual above ``ald_threshold``) joins the dictionary *before* the
    transition is absorbed — both ``s_t`` and ``s_{t+1}`` are tested — and the earlier
    transitions keep coordinate 0 on it, which is exact up to their ALD residuals: the only
    approximation is the one ALD bounds (Engel, Mannor & Meir, "The kernel recursive
    least-squares algorithm", IEEE TSP 2004; its TD form is their GPTD, ICML 2005).

    Parameters
    ----------
    kernel, discount, ald_threshold, max_basis, basis, regularization,
    admission, replacement, graph, graph_neighbors, admission_quantile
        As in :class:`KernelLSTD`; ``regularization`` is the ridge of every coordinate
        (default 1e-3).

    Attributes
    ----------
    basis_ : ndarray of shape (n_basis_, n_features)
    weights_ : ndarray of shape (n_basis_,)
        Kernel weights: ``V(s) = k(s, basis_) @ weights_``.
    theta_ : ndarray of shape (n_basis_,)
        The LSTD solution in the ALD coordinates (``weights_ = K_D^{-1} theta_``).
    C_ : ndarray of shape (n_basis_, n_basis_)
        The inverse of A (in the ALD coordinates).
    n_basis_, n_transitions_, n_features_in_ : int

    Examples
    --------
    >>> import numpy as np
    >>> from npml.rl import KernelRLSTD
    >>> rng = np.random.default_rng(0)
    >>> S = rng.uniform(-1, 1, size=(500, 1))
    >>> S_next = np.clip(S + rng.normal(scale=0.1, size=S.shape), -1, 1)
    >>> model = KernelRLSTD(discount=0.9).fit(S, np.ones(500), S_next)
    >>> bool(abs(model.predict([[0.0]])[0] - 10.0) < 0.5)
    True
    """

    _fitted = (*_SparseTD._fitted, "theta_")

    def __init__(
        self,
        kernel=None,
        *,
        discount=0.95,
        ald_threshold=1e-2,
        max_basis=300,
        basis=None,
        regularization=1e-3,
        admission="ald",
        replacement=None,
        graph="knn",
        graph_neighbors=5,
        admission_quantile=0.25,
    ):
        self.kernel = kernel
        self.discount = discount
        self.ald_threshold = ald_threshold
        self.max_basis = max_basis
        self.basis = basis
        self.regularization = regularization
        self.admission = admission
        self.replacement = replacement
        self.graph = graph
        self.graph_neighbors = graph_neighbors
        self.admission_quantile = admission_quantile

    def _weights(self, st: dict) -> np.ndarray:
        m = st["m"]
        return st["Kinv"][:m, :m] @ st["w"][:m]

    def partial_fit(self, S, R=None, S_next=None, terminal=None):
        super().partial_fit(S, R, S_next, terminal)
        self.theta_ = self._state["w"][: self.n_basis_].copy()
        return self

    partial_fit.__doc__ = _SparseTD.partial_fit.__doc__

    def _maybe_add(self, st: dict, kvec, kdiag, x) -> None:
        if st["fixed"]:
            return
        m = st["m"]
        u = kvec(x, st["D"][:m]) if m else np.zeros(0)
        delta, a = self._novelty(st, kdiag, x, u) if m else (float(kdiag(x)), u)
        if delta <= self.ald_threshold:
            return
        if self._full(st):
            if self.replacement != "laplacian" or self._replace(st, x, u) < 0:
                return
            m = st["m"]
            u = kvec(x, st["D"][:m])
            delta, a = self._novelty(st, kdiag, x, u)
            if delta <= self.ald_threshold:
                return
        elif not self._admit(st, x, u):
            return
        self._grow(st, int(self.max_basis))
        m = st["m"]
        self._grow_kinv(st, x, a, delta)
        # earlier transitions have coordinate 0 on the new state: pad A with the ridge
        st["C"][m, :m] = st["C"][:m, m] = 0.0
        st["C"][m, m] = 1.0 / self.regularization
        st["w"][m] = st["b"][m] = 0.0
        st["m"] = m + 1

    def _step(self, st: dict, kvec, kdiag, s, r, s_next, terminal) -> None:
        st["n"] += 1
        gamma = float(self.discount)
        self._maybe_add(st, kvec, kdiag, s)
        if not terminal:
            self._maybe_add(st, kvec, kdiag, s_next)
        m = st["m"]
        if m == 0:
            return
        D, Kinv = st["D"][:m], st["Kinv"][:m, :m]
        a = Kinv @ kvec(s, D)
        a_next = np.zeros(m) if terminal else Kinv @ kvec(s_next, D)
        h = a - gamma * a_next
        C, w, b = st["C"], st["w"], st["b"]
        Cm = C[:m, :m]
        Ca = Cm @ a
        hC = h @ Cm
        denom = 1.0 + hC @ a
        if abs(denom) < 1e-12:
            return
        w[:m] += Ca * ((r - h @ w[:m]) / denom)
        Cm -= np.outer(Ca, hC) / denom
        b[:m] += a * r
