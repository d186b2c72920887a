"""Kernel least-squares temporal differences with sparsification (report §2.5, eqs. 7-11).

The value of a fixed policy is approximated as ``V(s) = sum_j w_j k(d_j, s)`` over a
dictionary ``D = {d_1..d_m}`` of visited states (eq. 7).  LSTD solves ``A w = b`` with

    A = sum_t phi_t (phi_t - gamma phi'_t)^T,   b = sum_t phi_t r_t,          (eq. 8)

``phi_t = k(D, s_t)``, ``phi'_t = k(D, s_{t+1})`` (zero after a terminal transition); the
report's 1/n factors cancel in ``w``.  npml keeps ``C = A^{-1}`` and ``w`` and never ``A``:

* A transition whose state is (approximately) linearly dependent on the dictionary in the
  kernel's feature space — approximate linear dependence (ALD): ``delta = k(s, s) -
  k_D(s)^T K_D^{-1} k_D(s) <= ald_threshold`` — is a rank-one update ``A + u v^T`` with
  ``u = phi_t``, ``v = phi_t - gamma phi'_t``: Sherman-Morrison, O(m^2).
* A new state joins the dictionary.  Earlier transitions' features on it were never stored,
  so (as in the report) A is bordered with the current transition only:
  ``[[A + u v^T, v* u], [u* v^T, u* v*]]`` with ``u* = k(s_t, s_t)`` and
  ``v* = k(s_t, s_t) - gamma k(s_t, s_{t+1})``, whose inverse is eq. (10),

      C' = [[C, -C u / u*], [-v^T C / v*, (1 + v^T C u) / (u* v*)]],

  and the weights follow eq. (11): ``w' = [w; (r_t - v^T w) / v*]`` — the new weight is the
  temporal-difference error of the transition divided by v*.  (We checked eq. 10 by
  multiplying it out: ``A' C' = I``.)  O(m^2) as well.

So a stream of n transitions costs O(n m^2) instead of the O(n m^3) of re-solving (the
report's "from O(n^3) to O(nk^2)").  With a fixed dictionary (``basis=...``) and a ridge
``A_0 = regularization * I`` the recursion equals batch LSTD exactly.
"""

from __future__ import annotations

from numbers import Integral, Real

import numpy as np
from sklearn.exceptions import NotFittedError
from sklearn.gaussian_process.kernels import RBF, Kernel
from sklearn.utils.validation import check_array

from ..kernels import make_kernel_diag, make_kernel_vector

__all__ = ["KernelLSTD", "batch_lstd"]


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
    basis : ndarray of shape (m, d)
    S, S_next : ndarray of shape (n, d)
    R : ndarray of shape (n,)
    discount : float
    terminal : ndarray of bool, shape (n,), or None
    regularization : float

    Returns
    -------
    w : ndarray of shape (m,)
    """
    Phi = kernel(np.asarray(S, float), basis)
    Phi_next = kernel(np.asarray(S_next, float), basis)
    if terminal is not None:
        Phi_next[np.asarray(terminal, bool)] = 0.0
    A = Phi.T @ (Phi - discount * Phi_next) + regularization * np.eye(len(basis))
    return np.linalg.solve(A, Phi.T @ np.asarray(R, float))


class KernelLSTD:
    """On-line kernel LSTD policy evaluation with ALD sparsification, O(m^2) per transition.

    Not a scikit-learn estimator: it learns from transitions ``(s, r, s', terminal)``, not
    from ``(X, y)`` pairs; otherwise it follows the conventions (parameters stored verbatim,
    trailing-underscore state, ``partial_fit`` that leaves the model unchanged on failure).

    Parameters
    ----------
    kernel : Kernel or None, default=None
        A scikit-learn kernel; ``None`` means ``RBF(1.0)``.
    discount : float, default=0.95
        The discount factor gamma in [0, 1).
    ald_threshold : float, default=1e-2
        A state joins the dictionary when its ALD residual ``delta`` exceeds this.
    max_basis : int, default=300
        Dictionary capacity; once full, every transition is a rank-one update.
    basis : array-like of shape (m, d) or None, default=None
        A fixed dictionary instead of ALD growth (then the recursion is exact batch LSTD
        with the ridge ``regularization``).
    regularization : float, default=1e-6
        Ridge ``A_0 = regularization * I`` of a fixed dictionary (unused while growing:
        the bordered updates keep A invertible).
    replacement : {None, "laplacian"}, default=None
        What happens to a novel state once the dictionary is full: ``None`` absorbs it as a
        rank-one update; ``"laplacian"`` (§2.5.1) scores every dictionary state and the
        newcomer by the graph-Laplacian importance ``mu(d_i) = sum_j A_ij (f(d_i) -
        f(d_j))^2`` over their ``graph_neighbors`` nearest dictionary states (``A_ij`` the
        kernel, ``f`` the current value estimate) and, if the newcomer scores higher, swaps
        it for the least important state: flat regions of V keep few states, steep ones many.
        Removing a state deletes its row and column of A exactly (Schur complement of C).
    graph_neighbors : int, default=5
        Neighbours of each state in the importance graph.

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
        replacement=None,
        graph_neighbors=5,
    ):
        self.kernel = kernel
        self.discount = discount
        self.ald_threshold = ald_threshold
        self.max_basis = max_basis
        self.basis = basis
        self.regularization = regularization
        self.replacement = replacement
        self.graph_neighbors = graph_neighbors

    # ------------------------------------------------------------------ validation
    def _check_params(self) -> None:
        if self.kernel is not None and not isinstance(self.kernel, Kernel):
            raise ValueError(f"kernel must be a scikit-learn Kernel or None; got {self.kernel!r}.")
        if not (isinstance(self.discount, Real) and 0 <= self.discount < 1):
            raise ValueError(f"discount must be in [0, 1); got {self.discount!r}.")
        if not (isinstance(self.ald_threshold, Real) and self.ald_threshold >= 0):
            raise ValueError(f"ald_threshold must be >= 0; got {self.ald_threshold!r}.")
        if not (isinstance(self.max_basis, Integral) and self.max_basis >= 1):
            raise ValueError(f"max_basis must be a positive integer; got {self.max_basis!r}.")
        if not (isinstance(self.regularization, Real) and self.regularization > 0):
            raise ValueError(f"regularization must be > 0; got {self.regularization!r}.")
        if self.replacement not in (None, "laplacian"):
            raise ValueError(f"replacement must be None or 'laplacian'; got {self.replacement!r}.")
        if not (isinstance(self.graph_neighbors, Integral) and self.graph_neighbors >= 1):
            raise ValueError(f"graph_neighbors must be >= 1; got {self.graph_neighbors!r}.")

    def _check_transitions(self, S, R, S_next, terminal):
        S = check_array(S, input_name="S")
        S_next = check_array(S_next, input_name="S_next")
        R = check_array(R, ensure_2d=False, input_name="R").astype(float).ravel()
        if not (S.shape == S_next.shape and R.shape[0] == S.shape[0]):
            raise ValueError(
                f"S {S.shape}, R {R.shape} and S_next {S_next.shape} must describe the same "
                "number of transitions with the same state dimension."
            )
        if hasattr(self, "n_features_in_") and S.shape[1] != self.n_features_in_:
            raise ValueError(
                f"states have {S.shape[1]} features; the model was fitted with "
                f"{self.n_features_in_}."
            )
        if terminal is None:
            terminal = np.zeros(S.shape[0], dtype=bool)
        terminal = np.asarray(terminal, dtype=bool).ravel()
        if terminal.shape[0] != S.shape[0]:
            raise ValueError("terminal must hold one flag per transition.")
        return S.astype(float), R, S_next.astype(float), terminal

    # ------------------------------------------------------------------ learning
    def fit(self, S, R, S_next, terminal=None):
        """Learn from scratch on a batch of transitions (in order).

        Parameters
        ----------
        S : array-like of shape (n, n_features)
            States.
        R : array-like of shape (n,)
            Rewards.
        S_next : array-like of shape (n, n_features)
            Next states.
        terminal : array-like of bool, shape (n,), or None
            Transitions that end an episode (no bootstrap from ``S_next``).

        Returns
        -------
        self
        """
        for name in (
            "basis_",
            "weights_",
            "C_",
            "n_basis_",
            "n_transitions_",
            "n_features_in_",
            "_state",
        ):
            self.__dict__.pop(name, None)
        return self.partial_fit(S, R, S_next, terminal)

    def partial_fit(self, S, R, S_next, terminal=None):
        """Absorb more transitions, O(n_basis^2) each; a failure leaves the model unchanged.

        Parameters
        ----------
        S, R, S_next, terminal
            As in :meth:`fit`.

        Returns
        -------
        self
        """
        self._check_params()
        S, R, S_next, terminal = self._check_transitions(S, R, S_next, terminal)
        if S.shape[0] == 0:
            raise ValueError("no transitions given (0 rows).")
        state = (
            self._initial_state(S.shape[1])
            if not hasattr(self, "_state")
            else {k: (v.copy() if isinstance(v, np.ndarray) else v) for k, v in self._state.items()}
        )
        kvec = make_kernel_vector(self._kernel)
        kdiag = make_kernel_diag(self._kernel, S.shape[1])
        for t in range(S.shape[0]):
            self._step(state, kvec, kdiag, S[t], R[t], S_next[t], terminal[t])
        if not np.all(np.isfinite(state["w"][: state["m"]])):
            raise ValueError(
                "numerical breakdown (non-finite weights); the model is unchanged. "
                "Raise ald_threshold or check the kernel's length scale."
            )
        self._state = state
        m = state["m"]
        self.n_features_in_ = S.shape[1]
        self.n_basis_ = m
        self.n_transitions_ = state["n"]
        self.basis_ = state["D"][:m]
        self.weights_ = state["w"][:m]
        self.C_ = state["C"][:m, :m]
        return self

    @property
    def _kernel(self) -> Kernel:
        return RBF(1.0) if self.kernel is None else self.kernel

    def _initial_state(self, d: int) -> dict:
        if self.basis is not None:
            D = check_array(self.basis, input_name="basis").astype(float)
            if D.shape[1] != d:
                raise ValueError(f"basis has {D.shape[1]} features; the states have {d}.")
            m = D.shape[0]
            return {
                "D": D.copy(),
                "m": m,
                "fixed": True,
                "n": 0,
                "C": np.eye(m) / self.regularization,
                "w": np.zeros(m),
                "Kinv": None,
                "b": np.zeros(m),
            }
        cap = int(self.max_basis)
        return {
            "D": np.zeros((cap, d)),
            "m": 0,
            "fixed": False,
            "n": 0,
            "C": np.zeros((cap, cap)),
            "w": np.zeros(cap),
            "Kinv": np.zeros((cap, cap)),
            "b": np.zeros(cap),
        }

    def _step(self, st: dict, kvec, kdiag, s, r, s_next, terminal) -> None:
        m, D, gamma = st["m"], st["D"], float(self.discount)
        st["n"] += 1
        u = kvec(s, D[:m]) if m else np.zeros(0)
        u_next = np.zeros(m) if (terminal or m == 0) else kvec(s_next, D[:m])
        v = u - gamma * u_next
        C, w, b = st["C"], st["w"], st["b"]
        if (
            not st["fixed"]
            and m == C.shape[0]
            and self.replacement == "laplacian"
            and (gone := self._replace(st, kvec, kdiag, s, u)) >= 0
        ):
            # the dictionary lost state `gone` (the others moved up): drop its features
            keep = np.r_[0:gone, gone + 1 : m]
            m = st["m"]
            u, u_next = u[keep], u_next[keep]
            v = u - gamma * u_next
        if not st["fixed"] and m < C.shape[0]:
            kss = kdiag(s)
            Kinv = st["Kinv"]
            a = Kinv[:m, :m] @ u
            delta = kss - u @ a
            if delta > self.ald_threshold:
                u_star = kss
                v_star = kss - (0.0 if terminal else gamma * float(kvec(s, s_next[None])[0]))
                if abs(v_star) > 1e-12 * max(kss, 1e-300):
                    Cu = C[:m, :m] @ u
                    vC = v @ C[:m, :m]
                    corner = (1.0 + vC @ u) / (u_star * v_star)
                    C[:m, m] = -Cu / u_star
                    C[m, :m] = -vC / v_star
                    C[m, m] = corner
                    w[m] = (r - v @ w[:m]) / v_star  # eq. (11)
                    b[:m] += u * r
                    b[m] = u_star * r
                    # K_D^{-1} grows by the same block inversion (used by the ALD test)
                    Kinv[:m, :m] += np.outer(a, a) / delta
                    Kinv[:m, m] = -a / delta
                    Kinv[m, :m] = -a / delta
                    Kinv[m, m] = 1.0 / delta
                    D[m] = s
                    st["m"] = m + 1
                    return
        if m == 0:
            return
        Cm = C[:m, :m]
        Cu = Cm @ u
        vC = v @ Cm
        denom = 1.0 + vC @ u
        if abs(denom) < 1e-12:
            return  # a (numerically) singular update: skip rather than blow up
        Cm -= np.outer(Cu, vC) / denom
        w[:m] += Cu * ((r - v @ w[:m]) / denom)
        b[:m] += u * r

    def _replace(self, st: dict, kvec, kdiag, s, u) -> int:
        """§2.5.1: swap the least important dictionary state for s if s is more important.

        ``u = k(D, s)``.  Returns the index of the removed state (the caller then adds s by
        the usual ALD/bordered step), or -1 when nothing was removed.
        """
        m, D = st["m"], st["D"]
        delta = kdiag(s) - u @ (st["Kinv"][:m, :m] @ u)
        if delta <= self.ald_threshold:
            return -1  # not novel: a plain rank-one update
        kern = self._kernel
        Kd = kern(D[:m])
        f = Kd @ st["w"][:m]
        f_s = u @ st["w"][:m]
        k = min(int(self.graph_neighbors), m - 1)
        if k < 1:
            return -1
        d2 = np.square(D[:m, None, :] - D[None, :m, :]).sum(-1)
        np.fill_diagonal(d2, np.inf)
        nbr = np.argpartition(d2, k - 1, axis=1)[:, :k]
        rows = np.arange(m)[:, None]
        mu = (Kd[rows, nbr] * np.square(f[:, None] - f[nbr])).sum(1)
        ns = np.argpartition(np.square(D[:m] - s).sum(1), k - 1)[:k]
        mu_s = float((u[ns] * np.square(f_s - f[ns])).sum())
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
        """Estimated values ``V(s)`` (eq. 7).

        Parameters
        ----------
        S : array-like of shape (n, n_features)

        Returns
        -------
        V : ndarray of shape (n,)
        """
        if not hasattr(self, "weights_"):
            raise NotFittedError(
                "This KernelLSTD instance is not fitted yet; call fit or partial_fit first."
            )
        S = check_array(S, input_name="S")
        if S.shape[1] != self.n_features_in_:
            raise ValueError(
                f"S has {S.shape[1]} features; the model was fitted with {self.n_features_in_}."
            )
        return self._kernel(S.astype(float), self.basis_) @ self.weights_
