"""Csató–Opper sparse on-line Gaussian process regression (scikit-learn estimator)."""

from __future__ import annotations

import warnings
from numbers import Integral, Real
from typing import ClassVar

import numpy as np
from scipy.linalg import solve_triangular
from sklearn.base import BaseEstimator, MultiOutputMixin, RegressorMixin
from sklearn.gaussian_process import GaussianProcessRegressor
from sklearn.gaussian_process.kernels import RBF, Kernel, WhiteKernel
from sklearn.gaussian_process.kernels import ConstantKernel as C
from sklearn.utils import check_random_state
from sklearn.utils.validation import check_is_fitted, validate_data

from ..kernels import (
    KernelExpansion,
    compiled_spec,
    describe_kernel,
    make_kernel_diag,
    make_kernel_vector,
)
from ..utils._sklearn_compat import Interval, StrOptions, validate_params
from . import _fast_stream
from ._numpy_loop import NumpyLoop
from ._updates import (
    NOVELTY_FLOOR,
    REDUNDANCY_FLOOR,
    SOGPState,
    grow,
    new_state,
    observe,
    refresh_diagonals,
)

__all__ = ["MIN_NOISE_RATIO", "SparseOnlineGPRegressor"]

_MIN_BUFFER = 16
#: Batches of at least this many rows run the numpy loop with a general covariance square
#: root (``_numpy_loop``: cheaper steps, one O(k^3) re-triangularisation per batch); shorter
#: ones, a one-row ``partial_fit`` in a control loop included, the triangular steps of
#: ``_updates.observe``.  The two agree to round-off.
_GENERAL_MIN_ROWS = 16

#: Lower bound of the learned noise variance relative to the variance of the targets
#: (``optimizer`` set): a signal-to-noise ratio of at most 1e6, where projecting a point
#: at the novelty floor still costs less than 1e-4 of the exact GP's precision.
MIN_NOISE_RATIO = 1e-6


def _default_kernel() -> Kernel:
    return C(1.0, constant_value_bounds="fixed") * RBF(1.0, length_scale_bounds="fixed")


class SparseOnlineGPRegressor(MultiOutputMixin, RegressorMixin, BaseEstimator):
    """Sparse on-line Gaussian process regression (Csató & Opper, 2002).

    The posterior is kept on at most ``capacity`` basis vectors.  Each observation costs
    O(k^2) time for k basis vectors and the model needs O(k^2) memory, however long the
    stream.  A new input whose novelty ``gamma = k(x, x) - k_B(x)^T K_B^{-1} k_B(x)`` (the
    approximate-linear-dependence test) is below ``tol * k(x, x)`` is projected onto the
    current basis; otherwise it becomes a basis vector, and when the basis exceeds
    ``capacity`` one is removed with the KL-optimal correction.  Several targets share one
    basis.

    The posterior is stored in whitened coordinates: the Cholesky factor of the basis Gram
    matrix and a triangular square root of the posterior covariance, updated by
    orthogonal and square-root steps (derivation in :mod:`npml.gaussian_process._updates`).
    The covariance is positive definite by construction, every predictive standard
    deviation is positive, and a point whose novelty is at round-off level (a duplicate, a
    point of a dense grid) is always projected rather than added, so long, densely
    sampled, time-correlated streams (a robot's trajectory) stay healthy.

    With ``capacity >= n_samples`` and ``tol=0`` the model is the exact GP posterior of
    :class:`~sklearn.gaussian_process.GaussianProcessRegressor` with ``optimizer=None``, up
    to the projection of numerically dependent points (measured: at most 5e-7 of
    ``max|y|`` and of the prior std on dense grids with duplicates).

    Parameters
    ----------
    kernel : sklearn.gaussian_process.kernels.Kernel, default=None
        Prior covariance of the latent function.  ``None`` means
        ``ConstantKernel(1.0, "fixed") * RBF(1.0, "fixed")``.  Radial kernels (RBF,
        Matern with nu in {0.5, 1.5, 2.5, inf}, RationalQuadratic), optionally times a
        constant, run in the compiled loop; any other scikit-learn kernel works, more
        slowly.
    alpha : float, default=1e-2
        Variance of the Gaussian observation noise, as in scikit-learn's
        ``GaussianProcessRegressor`` (there it is often a tiny jitter; here it is a real noise
        level, and must be > 0).
    capacity : int, default=100
        Maximum number of basis vectors.
    tol : float, default=1e-4
        Novelty tolerance relative to ``k(x, x)``; 0 keeps every new point that is not
        numerically dependent on the basis (relative novelty above ``NOVELTY_FLOOR``,
        about 1e-12).  Published implementations use 1e-6 to 1e-4.
    deletion : {"kl", "oldest"}, default="kl"
        Which basis vector leaves when the basis is over capacity: the lowest KL score
        ``alpha_i^2 / (Q_ii + C_ii)`` of Csató & Opper, discounted by ``forgetting`` (default),
        or the oldest one (a sliding window of basis vectors).  The point just added is
        removed with Csató–Opper's correction (which makes it their sparse update); any
        other vector with the moment-matching one, which keeps the exact marginal posterior
        of the remaining basis values (Csató–Opper's correction distorts the posterior when
        the removed vector is informative, as a sliding window's oldest vector is).
    forgetting : float in (0, 1], default=0.9985
        Discount of a basis vector's KL score per observation since it was last the nearest
        basis vector to an input (``deletion="kl"`` only).  Without it (1.0) the KL rule
        lags under drift: a fresh vector's score holds one observation and loses against
        vectors backed by thousands, so few basis vectors survive in a new region.  The
        discount is the KL score after back-to-prior forgetting of the information the
        vector has not refreshed; it leaves the posterior itself untouched.  At capacity a
        novel point replaces the KL rule's victim only if it is more novel (relative to
        ``k(x, x)``) than the victim is given the other basis vectors, that leave-one-out
        novelty discounted the same way: a swap must not leave the basis more redundant
        (without this rule, on a periodic trajectory at a capacity that barely covers it,
        the basis bunched behind the current point: 3.1x the error of a same-budget
        sliding-window exact GP).  0.9985
        (a half-life of about 460 observations) was chosen from measurements on drifting,
        periodic and robot-arm streams (``bench/bench_sogp_forgetting.py``; recent RMSE
        against the sliding window, the worst of 8 checkpoints over 2e5 updates at capacity
        20: circle 1.51x, 0.81x, 0.56x for 0.998, 0.9985, 0.999; robot arm 0.21x, 0.17x,
        1.76x); for trajectories that revisit a region only after many more observations
        than that, use a value closer to 1.
    optimizer : {"fmin_l_bfgs_b"} or None, default=None
        ``None`` keeps the kernel hyperparameters and ``alpha`` fixed.  Otherwise, before
        streaming, they are learned by maximising the exact marginal likelihood of a
        ``GaussianProcessRegressor(kernel + WhiteKernel(alpha))`` on at most
        ``n_optimizer_samples`` rows of the first batch (a random subsample drawn with
        ``random_state`` when the batch is larger).  The learned ``WhiteKernel`` level becomes
        ``noise_variance_``; it is bounded below by ``MIN_NOISE_RATIO`` times the variance of
        the targets, a noise level the update absorbs.
    n_optimizer_samples : int, default=500
        Bound on the subsample used to learn hyperparameters.
    n_restarts_optimizer : int, default=0
        Restarts of the marginal-likelihood optimiser (from random log-uniform points).
    random_state : int, RandomState instance or None, default=None
        Seeds the subsample and the optimiser restarts; unused when ``optimizer=None``.
    loop : {"auto", "compiled", "numpy"}, default="auto"
        How the stream runs.  ``"compiled"`` needs numba (the ``fast`` extra): a radial
        kernel streams a whole batch in one compiled call; any other kernel gets compiled
        steps in a Python loop over rows (its kernel rows computed with numpy).
        ``"numpy"`` is the pure numpy/BLAS loop.  ``"auto"`` is ``"compiled"`` where numba
        is installed, else ``"numpy"``.  All give the same model up to round-off.

    Attributes
    ----------
    kernel_ : Kernel
        The kernel used (learned hyperparameters when ``optimizer`` is set).
    noise_variance_ : float
        The observation-noise variance used.
    basis_vectors_ : ndarray of shape (n_basis, n_features)
        The basis vectors (in storage order, which is deterministic).
    alpha_ : ndarray of shape (n_basis,) or (n_basis, n_targets)
        Mean coefficients: ``mean(x) = k(x, basis_vectors_) @ alpha_``.
    C_ : ndarray of shape (n_basis, n_basis)
        Covariance correction: ``cov(x, x') = k(x, x') + k_B(x) @ C_ @ k_B(x')``.
    Q_ : ndarray of shape (n_basis, n_basis)
        Inverse Gram matrix of the basis vectors.
    gram_cholesky_ : ndarray of shape (n_basis, n_basis)
        Lower Cholesky factor ``L`` of the basis Gram matrix.
    whitened_mean_ : ndarray of shape (n_basis,) or (n_basis, n_targets)
        Posterior mean of ``u = L^{-1} f_B``.
    whitened_cov_sqrt_ : ndarray of shape (n_basis, n_basis)
        Lower-triangular ``R`` with positive diagonal: ``R @ R.T`` is the posterior
        covariance of ``u`` (prior: the identity).
    n_basis_ : int
        Number of basis vectors.
    n_samples_seen_ : int
        Observations absorbed so far.
    n_features_in_ : int
        Number of input features.

    See Also
    --------
    sklearn.gaussian_process.GaussianProcessRegressor : the exact (O(n^3)) GP.

    References
    ----------
    L. Csató and M. Opper. Sparse on-line Gaussian processes. Neural Computation,
    14(3):641–668, 2002.

    N. A. Carlson. Fast triangular formulation of the square root filter. AIAA Journal,
    11(9):1259–1265, 1973.

    Examples
    --------
    >>> import numpy as np
    >>> from npml.gaussian_process import SparseOnlineGPRegressor
    >>> rng = np.random.default_rng(0)
    >>> X = rng.uniform(-5, 5, size=(500, 1))
    >>> y = np.sinc(X[:, 0]) + 0.05 * rng.standard_normal(500)
    >>> gp = SparseOnlineGPRegressor(capacity=20, alpha=0.05**2).fit(X, y)
    >>> gp.n_basis_
    20
    >>> bool(abs(gp.predict([[0.0]])[0] - 1.0) < 0.1)
    True
    """

    _parameter_constraints: ClassVar[dict] = {
        "kernel": [None, Kernel],
        "alpha": [Interval(Real, 0, None, closed="neither")],
        "capacity": [Interval(Integral, 1, None, closed="left")],
        "tol": [Interval(Real, 0, 1, closed="left")],
        "deletion": [StrOptions({"kl", "oldest"})],
        "optimizer": [None, StrOptions({"fmin_l_bfgs_b"})],
        "n_optimizer_samples": [Interval(Integral, 2, None, closed="left")],
        "n_restarts_optimizer": [Interval(Integral, 0, None, closed="left")],
        "random_state": ["random_state"],
        "forgetting": [Interval(Real, 0, 1, closed="right")],
        "loop": [StrOptions({"auto", "compiled", "numpy"})],
    }

    def __init__(
        self,
        kernel=None,
        *,
        alpha=1e-2,
        capacity=100,
        tol=1e-4,
        deletion="kl",
        optimizer=None,
        n_optimizer_samples=500,
        n_restarts_optimizer=0,
        random_state=None,
        forgetting=0.9985,
        loop="auto",
    ):
        self.kernel = kernel
        self.alpha = alpha
        self.capacity = capacity
        self.tol = tol
        self.deletion = deletion
        self.optimizer = optimizer
        self.n_optimizer_samples = n_optimizer_samples
        self.n_restarts_optimizer = n_restarts_optimizer
        self.random_state = random_state
        self.forgetting = forgetting
        self.loop = loop

    # ------------------------------------------------------------------ pickling
    def __getstate__(self):
        state = super().__getstate__()
        state.pop("_fast", None)  # closures are rebuilt on demand
        return state

    def __setstate__(self, state):
        if _is_legacy(state.get("_state")):
            state["_state"] = _from_legacy_state(state["_state"])
        super().__setstate__(state)

    # ------------------------------------------------------------------ fitting
    def fit(self, X, y):
        """Stream all rows of ``(X, y)`` in order into a fresh model.

        Parameters
        ----------
        X : array-like of shape (n_samples, n_features)
        y : array-like of shape (n_samples,) or (n_samples, n_targets)

        Returns
        -------
        self : SparseOnlineGPRegressor
        """
        validate_params(self)
        X, y = validate_data(self, X, y, multi_output=True, y_numeric=True, reset=True)
        self._forget()
        self._initialise(X, y)
        try:
            self._stream_atomic(X, y)
        except ValueError:
            self._forget()
            raise
        return self

    def partial_fit(self, X, y):
        """Continue the stream with the rows of ``(X, y)``.

        Any split of a stream into ``partial_fit`` batches gives the same model as one
        ``fit`` over the whole stream (with ``optimizer=None``).  If this call raises, the
        model is left exactly as it was.

        Parameters
        ----------
        X : array-like of shape (n_samples, n_features)
        y : array-like of shape (n_samples,) or (n_samples, n_targets)

        Returns
        -------
        self : SparseOnlineGPRegressor
        """
        first = not hasattr(self, "_state")
        if first:
            validate_params(self)
        X, y = validate_data(self, X, y, multi_output=True, y_numeric=True, reset=first)
        if first:
            self._initialise(X, y)
        else:
            n_targets = 1 if y.ndim == 1 else y.shape[1]
            if n_targets != self._n_targets:
                raise ValueError(
                    f"y has {n_targets} target(s) but the model was fitted with "
                    f"{self._n_targets}; keep the number of targets fixed across partial_fit."
                )
        try:
            self._stream_atomic(X, y)
        except ValueError:
            if first:  # back to unfitted, as the model was before this call
                self._forget()
                self.__dict__.pop("n_features_in_", None)
            raise
        return self

    def _forget(self) -> None:
        """Drop the fitted state (the model becomes unfitted)."""
        for name in (
            "_state",
            "_fast",
            "kernel_",
            "noise_variance_",
            "n_samples_seen_",
            "_n_targets",
            "_y_1d",
        ):
            self.__dict__.pop(name, None)

    def _initialise(self, X: np.ndarray, y: np.ndarray) -> None:
        kernel = _default_kernel() if self.kernel is None else self.kernel
        noise = float(self.alpha)
        if self.optimizer is not None:
            kernel, noise = self._learn_hyperparameters(kernel, noise, X, y)
        self.kernel_ = kernel
        self.noise_variance_ = noise
        self._n_targets = 1 if y.ndim == 1 else y.shape[1]
        self._y_1d = y.ndim == 1 or y.shape[1] == 1
        size = min(self.capacity + 1, _MIN_BUFFER)
        self._state = new_state(size, X.shape[1], self._n_targets)
        self.n_samples_seen_ = 0

    def _learn_hyperparameters(self, kernel, noise, X, y):
        rng = check_random_state(self.random_state)
        n = X.shape[0]
        rows = np.arange(n)
        if n > self.n_optimizer_samples:
            rows = np.sort(rng.choice(n, size=self.n_optimizer_samples, replace=False))
        var = float(np.mean(np.var(y[rows].reshape(len(rows), -1), axis=0)))
        floor = MIN_NOISE_RATIO * (var if var > 0 else 1.0)
        gpr = GaussianProcessRegressor(
            kernel + WhiteKernel(max(noise, floor), noise_level_bounds=(floor, max(1e5, floor))),
            alpha=1e-10,
            optimizer=self.optimizer,
            n_restarts_optimizer=self.n_restarts_optimizer,
            random_state=rng,
        )
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # convergence chatter from L-BFGS-B bounds
            gpr.fit(X[rows], y[rows])
        learned = gpr.kernel_
        return learned.k1, max(float(learned.k2.noise_level), floor)

    def _fast_functions(self):
        fast = self.__dict__.get("_fast")
        if fast is None:
            d = self._state.B.shape[1]
            desc = describe_kernel(self.kernel_)
            fast = (make_kernel_vector(desc), make_kernel_diag(desc, d), desc)
            self._fast = fast
        return fast

    def _engine(self, n_features: int):
        """``("stream", spec)``, ``("rows", None)`` (compiled steps) or ``("numpy", None)``."""
        if self.loop == "numpy":
            return "numpy", None
        if not _fast_stream.HAVE_NUMBA:
            if self.loop == "compiled":
                raise ValueError(
                    "loop='compiled' needs numba (the 'fast' extra: pip install npml[fast]); "
                    "use loop='auto' or loop='numpy'."
                )
            return "numpy", None
        spec = compiled_spec(self._fast_functions()[2], n_features)
        return ("stream", spec) if spec is not None else ("rows", None)

    def _stream_atomic(self, X: np.ndarray, y: np.ndarray) -> None:
        # Every step is checked before and after it writes (_updates.check_committed); the
        # batch runs on a copy that replaces the state only when all its rows succeeded, so
        # a refused batch (its last row or a one-row partial_fit included) changes nothing.
        state = self._state.copy()
        try:
            # Overflow and NaN are detected by the checks (and refused), not warned about.
            with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
                state = self._stream(state, X, y)
            _check_state(state)
        except FloatingPointError as exc:
            raise ValueError(
                f"numerical breakdown while absorbing the batch ({exc}); the model is "
                "unchanged. Check the inputs, the kernel hyperparameters and the noise "
                "variance alpha."
            ) from exc
        self._state = state
        self.n_samples_seen_ += X.shape[0]

    def _stream(self, st: SOGPState, X: np.ndarray, y: np.ndarray) -> SOGPState:
        Y = np.asfortranarray(y.reshape(X.shape[0], -1), dtype=float)
        refresh_every = max(4 * self.capacity, 64)
        engine, spec = self._engine(X.shape[1])
        if engine == "stream":
            return self._stream_compiled(st, X, Y, spec, refresh_every)
        return self._stream_rows(st, X, Y, refresh_every, compiled=engine == "rows")

    def _stream_compiled(self, st, X, Y, spec, refresh_every) -> SOGPState:
        X = np.ascontiguousarray(X, dtype=float)
        Y = np.ascontiguousarray(Y, dtype=float)
        max_size = self.capacity + 1
        thr = max(float(self.tol), NOVELTY_FLOOR)
        log_forgetting = float(np.log(self.forgetting))
        row = 0
        while row < X.shape[0]:
            status, row = _fast_stream.run_stream(
                st,
                X,
                Y,
                row,
                spec,
                float(self.noise_variance_),
                thr,
                REDUNDANCY_FLOOR,
                self.capacity,
                self.deletion == "oldest",
                log_forgetting,
                refresh_every,
                self.n_samples_seen_,
            )
            if status == _fast_stream.STATUS_GROW:
                st = grow(st, min(max_size, 2 * st.size))
            elif status == _fast_stream.STATUS_REFRESH:
                refresh_diagonals(st)
            elif status == _fast_stream.STATUS_ERROR:
                raise FloatingPointError(f"non-finite quantities at row {row} of the batch")
        return st

    def _stream_rows(self, st, X, Y, refresh_every, compiled: bool) -> SOGPState:
        """A Python loop over rows: numpy kernel rows, compiled or numpy steps."""
        # Each step makes BLAS calls on O(k)-sized data: a threaded BLAS only adds
        # synchronisation (measured 20x slower on a busy 2-core machine), so one thread.
        with _blas_controller().limit(limits=1, user_api="blas"):
            return self._stream_rows_1(st, X, Y, refresh_every, compiled)

    def _stream_rows_1(self, st, X, Y, refresh_every, compiled: bool) -> SOGPState:
        kvec, kdiag, _ = self._fast_functions()
        noise, tol, capacity = self.noise_variance_, float(self.tol), self.capacity
        rule = self.deletion
        forgetting = float(self.forgetting)
        stamp = self.n_samples_seen_
        max_size = capacity + 1
        stepper = None
        if compiled:
            Y = np.ascontiguousarray(Y)
            thr = max(tol, NOVELTY_FLOOR)
            stepper = _fast_stream.RowStepper(
                st,
                noise,
                thr,
                REDUNDANCY_FLOOR,
                capacity,
                rule == "oldest",
                float(np.log(forgetting)),
            )
        elif X.shape[0] >= _GENERAL_MIN_ROWS:
            stepper = NumpyLoop(
                st, noise, max(tol, NOVELTY_FLOOR), REDUNDANCY_FLOOR, capacity, rule, forgetting
            )
        general = isinstance(stepper, NumpyLoop)
        kx = np.zeros(st.size)
        for i in range(X.shape[0]):
            x = X[i]
            if st.n == st.size and st.size < max_size:
                if general:
                    st = grow(stepper.finish(), min(max_size, 2 * st.size))
                    stepper.replace_state(st)
                else:
                    st = grow(st, min(max_size, 2 * st.size))
            if kx.shape[0] != st.size:
                kx = np.zeros(st.size)
            n = st.n
            kx[:n] = kvec(x, st.B[:n])
            kx[n:] = 0.0  # after a deletion the tail holds stale values
            before = st.n_changes
            if general:
                stepper.step(x, Y[i], kx, kdiag(x), stamp + i)
            elif not compiled:
                observe(
                    st, x, Y[i], kx, kdiag(x), noise, tol, stamp + i, capacity, rule, forgetting
                )
            elif not stepper.step(st, x, Y[i], kx, kdiag(x), stamp + i):
                raise FloatingPointError(f"non-finite quantities at row {i} of the batch")
            if st.n_changes // refresh_every != before // refresh_every:
                if general:
                    stepper.refresh_diagonals()
                else:
                    refresh_diagonals(st)
        return stepper.finish() if general else st

    # ------------------------------------------------------------------ prediction
    def kernel_expansion(self) -> KernelExpansion:
        """The posterior mean as a kernel expansion over the basis vectors.

        Returns
        -------
        KernelExpansion
            ``mean(x) = k(x, basis_vectors_) @ alpha_`` (unit scale, zero offset).
        """
        check_is_fitted(self)
        a = self._alpha()
        return KernelExpansion(
            self.kernel_,
            self.basis_vectors_,
            a,
            np.ones(self._n_targets),
            np.zeros(self._n_targets),
            self._y_1d,
        )

    def predict(self, X, return_std=False, return_cov=False):
        """Posterior mean (and std or covariance of the latent function) at ``X``.

        Parameters
        ----------
        X : array-like of shape (n_samples, n_features)
        return_std : bool, default=False
            Also return the posterior standard deviation of the latent function (without
            the observation noise, as scikit-learn's ``GaussianProcessRegressor``).
        return_cov : bool, default=False
            Also return the joint posterior covariance.

        Returns
        -------
        y_mean : ndarray of shape (n_samples,) or (n_samples, n_targets)
        y_std : ndarray of shape (n_samples,) or (n_samples, n_targets), optional
        y_cov : ndarray of shape (n_samples, n_samples) or (n_samples, n_samples, n_targets),
            optional
        """
        if return_std and return_cov:
            raise ValueError("return_std and return_cov cannot both be True; pick one.")
        check_is_fitted(self)
        X = validate_data(self, X, reset=False)
        st = self._state
        n = st.n
        if n:
            A = solve_triangular(
                st.L[:n, :n], self.kernel_(st.B[:n], X), lower=True, check_finite=False
            )
        else:
            A = np.zeros((0, X.shape[0]))
        mean = A.T @ st.m[:n]
        if self._y_1d:
            mean = mean[:, 0]
        if not (return_std or return_cov):
            return mean
        V = st.R[:n, :n].T @ A  # posterior part: |R^T a|^2
        if return_cov:
            cov = self.kernel_(X) - A.T @ A + V.T @ V
            if not self._y_1d:
                cov = np.repeat(cov[:, :, None], self._n_targets, axis=2)
            return mean, cov
        # var = gamma(x) + |R^T a|^2; the novelty gamma is non-negative (clamped against
        # round-off), the second term is a sum of squares.
        gamma = np.maximum(self.kernel_.diag(X) - np.einsum("ij,ij->j", A, A), 0.0)
        std = np.sqrt(gamma + np.einsum("ij,ij->j", V, V))
        if not self._y_1d:
            std = np.repeat(std[:, None], self._n_targets, axis=1)
        return mean, std

    # ------------------------------------------------------------------ fitted views
    def _view(self, name: str) -> SOGPState:
        if "_state" not in self.__dict__:
            raise AttributeError(f"{name} is available after fit or partial_fit")
        return self._state

    def _alpha(self) -> np.ndarray:
        st = self._state
        n = st.n
        return solve_triangular(st.L[:n, :n].T, st.m[:n], lower=False, check_finite=False)

    def _inverse_factor(self) -> np.ndarray:
        n = self._state.n
        return solve_triangular(self._state.L[:n, :n], np.eye(n), lower=True, check_finite=False)

    @property
    def basis_vectors_(self) -> np.ndarray:
        st = self._view("basis_vectors_")
        return st.B[: st.n].copy()

    @property
    def alpha_(self) -> np.ndarray:
        self._view("alpha_")
        a = self._alpha()
        return a[:, 0] if self._y_1d else a

    @property
    def C_(self) -> np.ndarray:
        st = self._view("C_")
        W = self._inverse_factor()  # L^{-1}
        V = st.R[: st.n, : st.n].T @ W
        C = V.T @ V - W.T @ W
        return 0.5 * (C + C.T)

    @property
    def Q_(self) -> np.ndarray:
        self._view("Q_")
        W = self._inverse_factor()
        Q = W.T @ W
        return 0.5 * (Q + Q.T)

    @property
    def gram_cholesky_(self) -> np.ndarray:
        st = self._view("gram_cholesky_")
        return np.tril(st.L[: st.n, : st.n])

    @property
    def whitened_mean_(self) -> np.ndarray:
        st = self._view("whitened_mean_")
        m = st.m[: st.n].copy()
        return m[:, 0] if self._y_1d else m

    @property
    def whitened_cov_sqrt_(self) -> np.ndarray:
        st = self._view("whitened_cov_sqrt_")
        return np.tril(st.R[: st.n, : st.n])

    @property
    def n_basis_(self) -> int:
        return self._view("n_basis_").n


_BLAS: list = []


def _blas_controller():
    """A cached ``threadpoolctl.ThreadpoolController`` (building one inspects libraries)."""
    if not _BLAS:
        from threadpoolctl import ThreadpoolController

        _BLAS.append(ThreadpoolController())
    return _BLAS[0]


def _check_state(st: SOGPState) -> None:
    """Last line of defence before a batch is committed (O(n) checks)."""
    n = st.n
    if n == 0:
        return
    ok = (
        np.isfinite(st.m[:n]).all()
        and np.all(np.diag(st.R)[:n] > 0)
        and np.all(np.diag(st.L)[:n] > 0)
        and np.isfinite(st.L[n - 1, :n]).all()
    )
    if not ok:
        raise FloatingPointError("the updated state is not finite")


def _is_legacy(old) -> bool:
    return old is not None and not hasattr(old, "R")


def _from_legacy_state(old) -> SOGPState:
    """Convert a pickled state of the former (alpha, C, Q) parametrisation.

    ``L = chol(K_B)``, ``m = L^T alpha`` and ``R = chol(I + L^T C L)``; the slots in use are
    compacted into Cholesky order.
    """
    used = np.asarray(old.used, dtype=bool)
    idx = np.flatnonzero(used)
    idx = idx[np.argsort(old.birth[idx], kind="stable")]
    n = idx.size
    B = old.B[idx]
    Kb = old.K[np.ix_(idx, idx)]
    Cf = np.triu(old.C) + np.triu(old.C, 1).T
    Cb = Cf[np.ix_(idx, idx)]
    st = new_state(max(n + 1, 2), B.shape[1], old.alpha.shape[1])
    if n:
        L = np.linalg.cholesky(Kb)
        S = np.eye(n) + L.T @ Cb @ L
        st.L[:n, :n] = L
        st.R[:n, :n] = np.linalg.cholesky(0.5 * (S + S.T))
        st.m[:n] = L.T @ old.alpha[idx]
        st.B[:n] = B
        st.kdiag[:n] = np.diag(Kb)
        st.birth[:n] = st.seen[:n] = old.birth[idx]
        st.n = n
        refresh_diagonals(st)
    st.n_changes = int(getattr(old, "n_changes", 0))
    return st
