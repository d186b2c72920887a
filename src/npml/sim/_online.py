"""On-line learning of a forward model inside the tracking loop (report §3.3, Figure 3).

:class:`OnlineForwardLearner` is a ``track`` callback: every few control ticks it samples the
arm's joint angles and the position of the tracked point (the ball on the string, or the
flange), and now and then hands a training pair to the model's ``partial_fit``.

A ball on a string is a lightly damped pendulum.  A raw sample of its position contains the
free swing, which no function of the joint angles can explain; an on-line model that
follows the swing moves the arm at the swing's frequency one update later and pumps it (a
delayed feedback around a resonance).  With ``phase`` (the reference's phase as a function
of time) the learner trains on *phase-locked averages* instead: each pair is the mean of the
samples of the last ``window`` seconds whose reference phase lies within
``phase_tolerance`` behind the current one.  On a slow reference these are the samples of
the last ``phase_tolerance / angular speed`` seconds (choose it as one pendulum period and
the free swing averages out); on a fast periodic one they are the samples taken at the same
point of the last few revolutions, so the steady periodic motion is kept and what does not
repeat is averaged down.  Joint angles and positions are averaged alike, so a pair stays
consistent for a locally linear map.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

from ..utils import check_int_arg, check_option, check_scalar_arg

__all__ = ["OnlineForwardLearner"]


class OnlineForwardLearner:
    """Feed a forward model on line from the control loop (a ``track`` ``on_tick`` callback).

    Parameters
    ----------
    model : estimator with ``partial_fit(X, y)``
        For example :class:`npml.robotics.ForwardModelIK` with a
        :class:`~npml.gaussian_process.SparseOnlineGPRegressor`; it receives positions
        ``X`` of shape (n, 3) and joint angles ``y`` of shape (n, n_joints).
    point : {"ball", "ee"}, default="ball"
        What is learned: the ball's or the flange's position.
    sample_every : int, default=5
        Sample every this many ticks (5: 100 Hz at a 2 ms tick).
    fit_every : int, default=50
        Hand a pair to ``partial_fit`` every this many ticks (a multiple of
        ``sample_every``).
    batch : int, default=1
        Pairs per ``partial_fit`` call (the model changes every ``batch * fit_every``
        ticks).
    phase : callable ``t -> float`` or None, default=None
        The reference's phase (rad) at simulated time ``t``; None trains on the raw
        samples.
    window : float, default=3.0
        Seconds of samples kept for the phase-locked averages.
    phase_tolerance : float or callable ``t -> float``, default=0.235
        Width (rad) of the phase interval averaged (0.235 rad: one 0.9 s pendulum period
        on a 24 s revolution); a callable gives it as a function of time (for a reference
        whose speed changes).
    record_every : int, default=500
        Record the basis size every this many ticks (where the model has ``n_basis_``).

    Attributes
    ----------
    times_ : list of float
        Simulated times of the basis-size records (s).
    basis_sizes_ : list of int
        ``model.forward_model_.n_basis_`` (or ``model.n_basis_``) at those times.
    fit_times_ : list of float
        Wall time (s) of every ``partial_fit`` call.
    n_averaged_ : list of int
        Samples in each averaged pair.
    """

    def __init__(
        self,
        model,
        *,
        point: str = "ball",
        sample_every: int = 5,
        fit_every: int = 50,
        batch: int = 1,
        phase: Callable[[float], float] | None = None,
        window: float = 3.0,
        phase_tolerance: float = 0.235,
        record_every: int = 500,
    ):
        if not callable(getattr(model, "partial_fit", None)):
            raise ValueError(f"model must have partial_fit; got {type(model).__name__}.")
        self.model = model
        self.point = check_option(point, "point", ("ball", "ee"))
        self.sample_every = check_int_arg(sample_every, "sample_every", low=1)
        self.fit_every = check_int_arg(fit_every, "fit_every", low=1)
        if self.fit_every % self.sample_every:
            raise ValueError(
                f"fit_every ({fit_every}) must be a multiple of sample_every ({sample_every})."
            )
        self.batch = check_int_arg(batch, "batch", low=1)
        if phase is not None and not callable(phase):
            raise ValueError("phase must be a callable t -> phase (rad) or None.")
        self.phase = phase
        self.window = check_scalar_arg(window, "window", low=0.0, include_low=False)
        self.phase_tolerance = (
            phase_tolerance
            if callable(phase_tolerance)
            else check_scalar_arg(phase_tolerance, "phase_tolerance", low=0.0, include_low=False)
        )
        self.record_every = check_int_arg(record_every, "record_every", low=1)
        self.times_: list[float] = []
        self.basis_sizes_: list[int] = []
        self.fit_times_: list[float] = []
        self.n_averaged_: list[int] = []
        self._ring = None
        self._pending_x: list[np.ndarray] = []
        self._pending_q: list[np.ndarray] = []

    def _ring_for(self, n_joints: int, dt: float):
        size = max(1, round(self.window / (dt * self.sample_every)))
        self._ring = {
            "phase": np.full(size, np.nan),
            "q": np.zeros((size, n_joints)),
            "x": np.zeros((size, 3)),
            "k": 0,
        }
        return self._ring

    def _basis_size(self) -> int:
        inner = getattr(self.model, "forward_model_", self.model)
        return int(getattr(inner, "n_basis_", -1))

    def __call__(self, tick: int, sim, q_des) -> None:
        """Sample, average and learn (called by ``track`` after every physics step)."""
        if tick % self.record_every == 0:
            self.times_.append(sim.time)
            self.basis_sizes_.append(self._basis_size())
        if tick % self.sample_every:
            return
        x = sim.ball_position() if self.point == "ball" else sim.ee_position()
        q = sim.q
        if self.phase is not None:
            ring = self._ring or self._ring_for(sim.n_joints, sim.dt)
            i = ring["k"] % ring["phase"].size
            ring["phase"][i], ring["q"][i], ring["x"][i] = self.phase(sim.time), q, x
            ring["k"] += 1
        if tick % self.fit_every:
            return
        if self.phase is not None:
            ring = self._ring
            tol = self.phase_tolerance
            tol = float(tol(sim.time)) if callable(tol) else tol
            behind = np.mod(ring["phase"][i] - ring["phase"], 2 * np.pi)
            sel = behind <= tol  # nan (unfilled) compares False
            q, x = ring["q"][sel].mean(0), ring["x"][sel].mean(0)
            self.n_averaged_.append(int(sel.sum()))
        self._pending_x.append(x)
        self._pending_q.append(q)
        if len(self._pending_x) < self.batch:
            return
        X, Q = np.array(self._pending_x), np.array(self._pending_q)
        self._pending_x.clear()
        self._pending_q.clear()
        c0 = time.perf_counter()
        self.model.partial_fit(X, Q)
        self.fit_times_.append(time.perf_counter() - c0)
