"""Motor babbling: training data for learned models that owe nothing to the analytical model.

The simulated arm moves all its joints under a joint controller towards random joint targets
(or along a random walk of joint targets), inside the joint limits and, optionally, inside a
box around a home posture; the recorded pairs (flange or ball position, joint angles) are
what the arm *measured*.  No inverse kinematics is used anywhere, so the learned models must
resolve the arm's redundancy themselves (report §3.2: the energy minimised "from the
current posture").
"""

from __future__ import annotations

import numpy as np

from ..utils import check_array_arg, check_int_arg, check_option, check_scalar_arg

__all__ = ["motor_babbling"]


def _motor_babbling(
    sim,
    controller,
    duration: float,
    *,
    rng,
    q_home=None,
    spread=0.3,
    mode: str = "targets",
    hold: float = 0.5,
    walk_step: float = 0.02,
    record_every: int = 5,
    point: str = "ee",
) -> tuple[np.ndarray, np.ndarray]:
    """Move the simulated arm at random and record what it measured.

    Parameters
    ----------
    sim : ArmSimulation
        Reset to its start posture before the call (the babbling starts there).
    controller : callable ``(q, qd, q_des, qd_des) -> tau``
        Joint controller.
    duration : float
        Simulated seconds.
    rng : numpy.random.Generator
    q_home : array-like of shape (n_joints,) or None
        Centre of the babbling box (default: the start posture).
    spread : float or array-like of shape (n_joints,), default=0.3
        Half-width of the box (rad); targets are also clipped to the joint limits.
    mode : {"targets", "walk"}
        ``"targets"``: a new uniform random joint target every ``hold`` seconds, reached
        along a smooth (cosine) profile; ``"walk"``: the joint target takes a Gaussian step
        of ``walk_step`` rad per second**0.5 every tick, reflected at the box.
    hold : float, default=0.5
        Seconds per target (``"targets"``).
    walk_step : float, default=0.02
        Random-walk step scale (rad per tick at 500 Hz, scaled with the tick).
    record_every : int, default=5
        Record one sample every this many ticks (5: 100 Hz at a 2 ms step).
    point : {"ee", "ball"}
        What is recorded as the task position.

    Returns
    -------
    X : ndarray of shape (n_records, 3)
        Measured positions.
    Q : ndarray of shape (n_records, n_joints)
        Measured joint angles.
    """
    duration = check_scalar_arg(duration, "duration", low=0.0, include_low=False)
    mode = check_option(mode, "mode", ("targets", "walk"))
    point = check_option(point, "point", ("ee", "ball"))
    hold = check_scalar_arg(hold, "hold", low=0.0, include_low=False)
    walk_step = check_scalar_arg(walk_step, "walk_step", low=0.0)
    record_every = check_int_arg(record_every, "record_every", low=1)
    n, dt = sim.n_joints, sim.dt
    home = sim.q if q_home is None else check_array_arg(q_home, "q_home", shape=(n,))
    half = np.broadcast_to(check_array_arg(spread, "spread", ndim=(0, 1)), (n,))
    lo = np.maximum(home - half, sim.joint_limits[:, 0])
    hi = np.minimum(home + half, sim.joint_limits[:, 1])
    n_ticks = round(duration / dt)
    hold_ticks = max(1, round(hold / dt))
    step = walk_step * np.sqrt(dt / 0.002)
    q_des = sim.q
    start, goal = q_des.copy(), rng.uniform(lo, hi)
    X, Q = [], []
    for k in range(n_ticks):
        if mode == "targets":
            phase = (k % hold_ticks) / hold_ticks
            if k and phase == 0.0:
                start, goal = goal, rng.uniform(lo, hi)
            w = 0.5 - 0.5 * np.cos(np.pi * phase)
            dw = 0.5 * np.pi * np.sin(np.pi * phase) / (hold_ticks * dt)
            new = start + w * (goal - start)
            qd_des = dw * (goal - start)
        else:
            new = q_des + step * rng.standard_normal(n)
            new = np.where(new > hi, 2 * hi - new, new)
            new = np.where(new < lo, 2 * lo - new, new)
            new = np.clip(new, lo, hi)
            qd_des = (new - q_des) / dt
        q_des = new
        if k % record_every == 0:
            X.append(sim.ee_position() if point == "ee" else sim.ball_position())
            Q.append(sim.q)
        sim.step(controller(sim.q, sim.qd, q_des, qd_des))
    sim.check_state()
    return np.array(X), np.array(Q)


def motor_babbling(*args, **kwargs):
    from threadpoolctl import threadpool_limits

    # every matrix here is tiny: BLAS threads only spin (measured 30x slower searches on
    # a loaded 2-core machine), so the loop runs single-threaded
    with threadpool_limits(limits=1):
        return _motor_babbling(*args, **kwargs)


motor_babbling.__doc__ = _motor_babbling.__doc__
