"""Ready-made learning set-ups on gymnasium tasks: the workloads of ``bench/bench_rl*.py``.

Each task names an environment, a policy that suits it, a step budget and the return that
counts as solved; each method names an estimator and an exploration rule of
:class:`~npml.rl.PolicyGradientLearner`.  The benchmark scripts and the report page use
these, so the numbers on the page come from the code a user can run::

    from npml.rl.tasks import make_learner
    learner = make_learner("pendulum-swingup", "gp-baseline", seed=0).learn(40_000)
    learner.history_["mean_return"]

Tasks: ``"pendulum-swingup"`` (``npml/PendulumSwingUp-v0``: Pendulum-v1 started hanging
down, solved at -200), ``"mountaincar"`` (``MountainCarContinuous-v0``, solved at 90),
``"cartpole"`` (``CartPole-v1``, discrete actions, solved at 475), ``"wam-reach"``
(``npml/WAMReach-v0``, the simulated Barrett WAM bringing its flange to a random target with
joint torques; "solved" at -10, twice the return of a hand-tuned Jacobian-transpose PD
controller, :func:`wam_reach_reference`), ``"wam-track"`` (``npml/WAMTrack-v0``, the WAM's
flange following a moving figure eight; a :class:`TrackingPolicy`, the task-space
Jacobian-transpose impedance with feed-forward; "solved" at -8, twice the return of a
hand-tuned Jacobian-transpose PD + feed-forward controller, :func:`wam_track_reference`),
``"wam-ball"`` (``npml/WAMBallCircle-v0``, the WAM moving a ball on a 20 cm string round a
slow 20 cm circle; a :class:`TrackingPolicy` on the ball's error, ``layout="ball"``;
"solved" at -240, twice the return of a hand-tuned Jacobian-transpose PD controller on the
ball's error, :func:`wam_ball_reference`), ``"wam-ball-log"`` (the same with the stiffness
log-parameterised, ``TrackingPolicy(gains="log")``, so that it stays positive),
``"wam-ball-fast"`` (the report's fast circle, 0.62 s per revolution, ``period=0.62``;
"solved" at -954, twice the return of the PD law on the ball's error, which does not track
that circle; its oracle steers the ball through the string,
:func:`wam_ball_tracking_reference`), ``"wam-ball-fast-log"`` (the fast circle with
``"wam-ball-log"``'s log-parameterised stiffness and start), ``"wam-ball-fast-steer"``
(the fast circle with a policy class that can follow it, :class:`BallSteeringPolicy`: the
oracle's string-pivot law on observations alone, three gains learned from 0.3, on the
environment wrapped by :func:`ball_history_observation`; "solved" at -39, twice the
oracle's return), ``"lq"``
(``npml/LinearQuadratic-v0``, the oracle).
"""

from __future__ import annotations

import inspect
from dataclasses import dataclass

import numpy as np

from ..utils import check_array_arg, check_int_arg, check_scalar_arg
from ._ball_steering import (
    BallSteeringPolicy,
    _ramped_reference,
    _steady_flange,
    ball_history_observation,
)
from ._learner import PolicyGradientLearner
from ._policies import LinearGaussianPolicy, RBFFeatures, SoftmaxPolicy
from ._policy_gradient import GPPolicyGradient
from ._wam_policies import ReachFeatures, TrackingPolicy

__all__ = [
    "BALL_ORACLES",
    "METHODS",
    "TASKS",
    "BallSteeringPolicy",
    "ReachFeatures",
    "TaskSetup",
    "TrackingPolicy",
    "ball_history_observation",
    "first_step_reaching",
    "make_learner",
    "wam_ball_reference",
    "wam_ball_steering_reference",
    "wam_ball_tracking_reference",
    "wam_reach_reference",
    "wam_track_reference",
]


@dataclass(frozen=True)
class TaskSetup:
    """A task of the benchmark: environment id, budget, threshold and policy settings."""

    env_id: str
    total_steps: int
    solved_at: float
    episodes_per_iter: int
    discrete: bool = False
    learning_rate: float = 0.05
    discount: float = 0.99
    #: keyword arguments of the environment (``gymnasium.make``), as (name, value) pairs
    env_kwargs: tuple = ()
    #: keyword arguments of the task's :class:`TrackingPolicy` beyond the set-up's own, as
    #: (name, value) pairs (the WAM tracking and ball tasks only)
    policy_kwargs: tuple = ()
    #: the ball steered through the string: a :class:`BallSteeringPolicy` on the
    #: environment wrapped by :func:`ball_history_observation` (ball tasks only)
    steering: bool = False

    def make_env(self):
        """The task's environment, ``gymnasium.make(env_id, **env_kwargs)`` (wrapped by
        :func:`ball_history_observation` with ``steering``)."""
        import gymnasium as gym

        from .. import envs  # noqa: F401  (registers the npml/* environments)

        env = gym.make(self.env_id, **dict(self.env_kwargs))
        return ball_history_observation(env) if self.steering else env

    def make_policy(self):
        """A fresh policy suited to the task (zero weights: no prior knowledge; the
        log-gain ball task starts from a small positive stiffness instead)."""
        kw = dict(self.policy_kwargs)
        if kw and self.env_id not in ("npml/WAMTrack-v0", "npml/WAMBallCircle-v0"):
            raise ValueError(f"policy_kwargs apply to the WAM tracking tasks; not {self.env_id}")
        if self.env_id == "npml/PendulumSwingUp-v0":
            # observations (cos theta, sin theta, theta_dot): a 5 x 5 x 7 RBF grid; a wide
            # exploration std (the torque limit is 2) learned fastest of {0.5, 1, 2}
            f = RBFFeatures.grid([-1, -1, -8], [1, 1, 8], [5, 5, 7], overlap=1.0)
            return LinearGaussianPolicy(np.zeros((1, f.n_features)), std=2.0, features=f)
        if self.env_id == "MountainCarContinuous-v0":
            f = RBFFeatures.grid([-1.2, -0.07], [0.6, 0.07], [6, 6], overlap=1.0)
            return LinearGaussianPolicy(np.zeros((1, f.n_features)), std=0.7, features=f)
        if self.env_id == "CartPole-v1":
            return SoftmaxPolicy(2, 5, features=_with_bias)
        if self.env_id == "npml/WAMReach-v0":
            # torques along J(q)^T (target - flange): the policy class holds the Jacobian-
            # transpose P controller; a small std (2% of the torque limits: random torques at
            # 100 Hz push the undamped arm away, -55 at std 0.02 and -85 at 0.05 against -47
            # for zero torque); joint-velocity features made learning worse (their gradient
            # is mostly noise at this batch size)
            f = ReachFeatures()
            return LinearGaussianPolicy(np.zeros((7, f.n_features)), std=0.02, features=f)
        if self.env_id == "npml/WAMTrack-v0":
            return TrackingPolicy(**kw)
        if self.env_id == "npml/WAMBallCircle-v0" and self.steering:
            return BallSteeringPolicy(**kw)
        if self.env_id == "npml/WAMBallCircle-v0":
            # the ball's error through the flange's Jacobian: the hand-tuned oracle wants
            # ~20 N/m and 1 N m s/rad (stiffer laws pump the ball's swing), so a unit gain is
            # 10 N/m, and the damping is the oracle's kd
            ball = {"layout": "ball", "scale": 10.0, "velocity_scale": 10.0, "damping": 1.0}
            return TrackingPolicy(**{**ball, **kw})
        if self.env_id == "npml/LinearQuadratic-v0":
            return LinearGaussianPolicy(np.array([[-0.2, -0.2]]), std=0.3)
        raise ValueError(f"no policy set-up for {self.env_id!r}")


def _with_bias(S):
    S = np.atleast_2d(S)
    return np.hstack([S, np.ones((S.shape[0], 1))])


def wam_reach_reference(n_episodes: int = 10, *, kp: float = 400.0, kd: float = 5.0) -> dict:
    """Returns on ``npml/WAMReach-v0`` of two fixed controllers: the oracle of the WAM task.

    ``"pd"``: the Jacobian-transpose PD controller ``tau = J^T kp e - kd qd`` (hand-tuned);
    ``"zero"``: zero torque (the gravity-compensated arm holds still).  Episodes seeded
    ``0 .. n_episodes - 1``.

    Returns
    -------
    dict
        ``{"pd": mean return, "zero": mean return, "pd_final_distance": mean final distance
        (m)}``.
    """

    def pd(obs, sim):
        tau = sim.ee_jacobian().T @ (kp * (obs[17:20] - obs[14:17])) - kd * obs[7:14]
        return tau / sim.torque_limits

    returns, traces = _controller_episodes(
        "npml/WAMReach-v0",
        {"pd": pd, "zero": lambda obs, sim: np.zeros(7)},
        int(n_episodes),
        trace=lambda obs, info: (info["distance"],),
    )
    out = {k: float(np.mean(v)) for k, v in returns.items()}
    out["pd_final_distance"] = float(np.mean([t[-1, 0] for t in traces["pd"]]))
    return out


def _controller_episodes(
    env_id: str, controllers: dict, n_episodes: int, trace=None, env_kwargs=None, wrap=None
):
    """Run fixed controllers on seeded episodes of a WAM task: the loop of the oracles.

    ``controllers`` maps a name to ``rule(obs, sim) -> torque action`` (clipped to [-1, 1]
    here); every controller gets the episodes seeded ``0 .. n_episodes - 1``, on
    ``gymnasium.make(env_id, **env_kwargs)`` (passed through ``wrap`` if given).  ``trace``,
    if given, maps ``(obs, info)`` after each step to a tuple of floats.  Returns
    ``{name: [episode returns]}`` and ``{name: [array (steps, n_traced) per episode]}``.
    """
    import gymnasium as gym

    from .. import envs  # noqa: F401  (registers the npml/WAM* environments)

    env = gym.make(env_id, **(env_kwargs or {}))
    env = env if wrap is None else wrap(env)
    sim = env.unwrapped.sim
    returns: dict[str, list] = {}
    traces: dict[str, list] = {}
    for name, rule in controllers.items():
        returns[name], traces[name] = [], []
        for seed in range(n_episodes):
            obs, _ = env.reset(seed=seed)
            total, done, steps = 0.0, False, []
            while not done:
                obs, r, term, trunc, info = env.step(np.clip(rule(obs, sim), -1.0, 1.0))
                total += float(r)
                if trace is not None:
                    steps.append(trace(obs, info))
                done = term or trunc
            returns[name].append(total)
            traces[name].append(np.asarray(steps, dtype=float))
    env.close()
    return returns, traces


def _pd_feed_forward(layout: str, K, kv: float, kd: float):
    """The oracles' Jacobian-transpose PD law with feed-forward, on the observation slots of
    ``TrackingPolicy``'s ``layout``: ``tau = J^T (K e + kv (v_ref - J qd)) - kd qd``, as a
    fraction of the torque limits (``e``: target minus tracked point; ``K`` scalar or (3,))."""
    tracked, target, velocity = TrackingPolicy._LAYOUTS[layout][:3]

    def rule(obs, sim):
        J = sim.ee_jacobian()
        e, v, qd = obs[target] - obs[tracked], obs[velocity], obs[7:14]
        return (J.T @ (K * e + kv * (v - J @ qd)) - kd * qd) / sim.torque_limits

    return rule


def wam_track_reference(
    n_episodes: int = 10,
    *,
    kp: float = 2000.0,
    kv: float = 40.0,
    kd: float = 2.0,
    in_class_k: float = 2.0,
) -> dict:
    """Returns on ``npml/WAMTrack-v0`` of two fixed controllers: the oracle of the task.

    ``"pd"``: the Jacobian-transpose PD controller with feed-forward
    ``tau = J^T (kp e + kv (v_ref - J qd)) - kd qd`` (``e``: reference minus flange,
    ``v_ref``: the reference's velocity; ``kv v_ref`` is the feed-forward term, ``-kv J qd``
    task-space damping); hand-tuned: of the gains tried (kp 1000-5000, kv 0-100, kd 2-5)
    these gave the best mean return over 5 episodes (-3.9).  ``"zero"``: zero torque (the
    gravity-compensated arm holds still while the reference moves on).  ``"in_class"``: the
    mean action of a :class:`TrackingPolicy` with ``k = in_class_k (1, 1, 1)`` and its
    default damping, a policy of the learner's class.  Episodes seeded
    ``0 .. n_episodes - 1``.

    Parameters
    ----------
    n_episodes : int, default=10
    kp, kv, kd : float
        Gains in N/m, N s/m and N m s/rad.
    in_class_k : float, default=2.0
        Stiffness gain of the in-class policy (2000 N/m at the default scale).

    Returns
    -------
    dict
        ``{"pd": mean return, "zero": mean return, "in_class": mean return,
        "pd_mean_distance": mean tracking distance of the PD controller over the second half
        of each episode (m)}``.
    """
    n_episodes = check_int_arg(n_episodes, "n_episodes", low=1)
    kp = check_scalar_arg(kp, "kp", low=0.0)
    kv = check_scalar_arg(kv, "kv", low=0.0)
    kd = check_scalar_arg(kd, "kd", low=0.0)
    policy = TrackingPolicy(np.full(3, check_scalar_arg(in_class_k, "in_class_k")))

    pd = _pd_feed_forward("track", kp, kv, kd)
    returns, traces = _controller_episodes(
        "npml/WAMTrack-v0",
        {
            "pd": pd,
            "zero": lambda obs, sim: np.zeros(7),
            "in_class": lambda obs, sim: policy.mean(obs)[0],
        },
        n_episodes,
        trace=lambda obs, info: (info["distance"],),
    )
    out = {k: float(np.mean(v)) for k, v in returns.items()}
    out["pd_mean_distance"] = float(np.mean([t[len(t) // 2 :, 0].mean() for t in traces["pd"]]))
    return out


def wam_ball_reference(
    n_episodes: int = 10,
    *,
    kp: float = 20.0,
    kp_z: float = 100.0,
    kv: float = 0.0,
    kd: float = 1.0,
    in_class_k=(2.0, 2.0, 10.0),
    period: float = 24.0,
    tracking: bool = False,
) -> dict:
    """Returns on ``npml/WAMBallCircle-v0`` of fixed controllers: the oracle of the ball task.

    ``"pd"``: the Jacobian-transpose PD controller with feed-forward on the ball's error
    ``tau = J^T (K e + kv (v_ref - J qd)) - kd qd``, ``K = diag(kp, kp, kp_z)`` (``e``:
    target minus ball, ``v_ref``: the target's velocity, ``J``: the flange's Jacobian).
    Hand-tuned on seeds 0 and 1.  Isotropic stiffness first (kp = kp_z 5-200 N/m, kv 0-150
    N s/m, kd 0.5-5 N m s/rad): the best was kp 20, kv 0, kd 1 (-181); kp 25 returned -236,
    kp 50 -220 to -640 and kp 100 or more -450 to -600, the ball swinging up to 20 cm round
    the flange (feedback on the ball through the arm pumps the string pendulum), while at
    kp 20 the ball hung 5 cm low (the gravity compensation leaves out its weight, and
    1 N / 20 N/m is 5 cm).  A stiffer vertical gain removes that sag without pumping the
    swing: of kp_z 20-200 with kp 10-40, kp 20 and kp_z 100 gave the best (-114, 4 cm mean
    ball distance; kp 25 fell off a cliff to -260 to -310, kv 5 or 20 returned -149, kd 2
    -188).  Over the 10 default episodes: -118 against -1917 for zero torque.
    ``"zero"``: zero torque (the arm sags away under the ball's weight).  ``"in_class"``:
    the mean action of the task's :class:`TrackingPolicy` (``layout="ball"``, 10 N/m per
    unit gain, damping 1) with ``k = in_class_k`` (the same law as ``"pd"`` at kv 0, up to
    clipping).  Episodes start from the seeds ``0 .. n_episodes - 1``.  ``period``: the
    circle's seconds per revolution (the environment's ``period``; 0.62 is the report's
    fast setting, task ``"wam-ball-fast"``; the default gains were tuned at 24 s).

    Parameters
    ----------
    n_episodes : int, default=10
    kp, kp_z, kv, kd : float
        Horizontal and vertical stiffness (N/m), task-space feed-forward and damping gain
        (N s/m) and joint damping (N m s/rad).
    in_class_k : float or array-like of shape (3,), default=(2, 2, 10)
        Stiffness gains of the in-class policy (20, 20 and 100 N/m).
    period : float, default=24.0
        Seconds per revolution of the target.
    tracking : bool, default=False
        Also run the ball steered through the string (:func:`wam_ball_tracking_reference`,
        its default gains, the same episodes and period): the fast circle's oracle.

    Returns
    -------
    dict
        ``{"pd": mean return, "zero": mean return, "in_class": mean return,
        "pd_mean_distance": mean ball-to-target distance of the PD controller over the
        second half of each episode (m), "pd_mean_swing": mean horizontal distance of the
        ball from the flange over the same half (m; 0 for a ball hanging still),
        "pd_mean_sag": mean height of the target above the ball over the same half (m)}``,
        and with ``tracking`` the entries of :func:`wam_ball_tracking_reference`.
    """
    n_episodes = check_int_arg(n_episodes, "n_episodes", low=1)
    K = np.array(
        [check_scalar_arg(kp, "kp", low=0.0)] * 2 + [check_scalar_arg(kp_z, "kp_z", low=0.0)]
    )
    kv = check_scalar_arg(kv, "kv", low=0.0)
    kd = check_scalar_arg(kd, "kd", low=0.0)
    period = check_scalar_arg(period, "period", low=0.0, include_low=False)
    if not isinstance(tracking, bool | np.bool_):
        raise ValueError(f"tracking must be True or False; got {tracking!r}.")
    policy = TASKS["wam-ball"].make_policy()
    k_in = check_array_arg(in_class_k, "in_class_k", ndim=(0, 1))
    if k_in.size not in (1, 3):
        raise ValueError(f"in_class_k must be a number or hold 3 gains; got shape {k_in.shape}.")
    policy.k = np.broadcast_to(k_in.ravel(), 3).copy()

    pd = _pd_feed_forward("ball", K, kv, kd)

    def trace(obs, info):
        # distance to the target, the ball's horizontal swing off the flange, its sag
        swing = float(np.linalg.norm(obs[17:19] - obs[14:16]))
        return info["distance"], swing, float(obs[22] - obs[19])

    returns, traces = _controller_episodes(
        "npml/WAMBallCircle-v0",
        {
            "pd": pd,
            "zero": lambda obs, sim: np.zeros(7),
            "in_class": lambda obs, sim: policy.mean(obs)[0],
        },
        n_episodes,
        trace=trace,
        env_kwargs={"period": period},
    )
    out = {k: float(np.mean(v)) for k, v in returns.items()}
    halves = np.array([t[len(t) // 2 :].mean(0) for t in traces["pd"]])
    for i, key in enumerate(("pd_mean_distance", "pd_mean_swing", "pd_mean_sag")):
        out[key] = float(halves[:, i].mean())
    if tracking:
        out.update(wam_ball_tracking_reference(n_episodes, period=period))
    return out


def wam_ball_tracking_reference(
    n_episodes: int = 10,
    *,
    period: float = 0.62,
    kp: float = 2000.0,
    kv: float = 40.0,
    kd: float = 2.0,
    ball_kp: float = 0.0,
    ball_kd: float = 2.0,
    ramp: float = 1.0,
) -> dict:
    """Returns on ``npml/WAMBallCircle-v0`` of the ball steered through the string: the
    oracle of the fast circle (task ``"wam-ball-fast"``).

    ``"tracking"``: a model-based inverse of the string pendulum with a Jacobian-transpose
    PD law on the *flange*.  The ball's wanted acceleration is the reference's plus a PD on
    the ball's error, ``a = a_ref + ball_kp (x_ref - x_ball) + ball_kd (v_ref - v_ball)``;
    the flange is commanded to where the top of a taut string must be for the ball to have
    it, ``p = x_ref + L u``, ``u`` along ``a + g e_z + (b / m) v_ball``
    (:func:`npml.sim.string_pivot`).  With no error ``p`` runs on the steady flange circle of
    :func:`npml.sim.conical_pendulum_orbit` at the target's phase (at 0.62 s per revolution
    a 2 cm circle on the ball's side of the axis, 8.6 cm above it: the outer branch, whose
    orbit is stable); a ball off the reference is pulled back by the string's tension
    (about ``T / (m L) = 113 /s^2`` on the fast circle), so ``ball_kp`` may stay 0 and
    ``ball_kd`` damps the free swing.  The flange follows ``p`` by the law of
    :func:`wam_track_reference` plus the steady circle's acceleration through the flange's
    task-space inertia, ``tau = J^T (kp (p - x) + kv (v_p - J qd) + (J M^-1 J^T)^-1 a_p) -
    kd qd`` (``v_p``, ``a_p``: the steady circle's velocity and acceleration; ``kd`` capped
    on each joint at its rotor inertia over the 10 ms step, since a larger damping held for
    a step makes the light wrist chatter at its torque limits).  The law aims one step ahead
    (the action is held for the step and the reward read at its end).  The reference is the
    target grown from the circle's centre over the first ``ramp`` seconds (a cosine blend at
    the target's phase), so that the ball hanging at rest is not asked to jump 20 cm to
    2 m/s at once.  Episodes seeded ``0 .. n_episodes - 1``.

    Hand-tuned at 0.62 s on seeds 0 and 1 (mean return).  The first law (``ball_kp`` 25,
    ``ball_kd`` 10, no damping cap, no inertia feed-forward, aiming at the current phase)
    returned -694 on seed 0: the wrist chattered at its torque limits and the ball never
    caught the circle.  With the cap, at ``ramp`` 3: ``ball_kd`` 0 -115 (the swing
    undamped, 33 mm mean distance), 1 -38, 2 -36.5, 3 -38 (2.8 mm), 5 -43, 8 -50; at
    ``ball_kd`` 3, aiming 0, 5 or 15 ms ahead instead of 10 -71 (19 mm), -51 or -58, and no
    inertia feed-forward -56 (the flange lags its circle); at ``ball_kd`` 2, ``ball_kp`` 10
    -49, 30 -232, 60 -587 (stiffer than the string's own pull, the loop through the arm
    pumps the swing), flange ``kp`` 1000 -79, 3000 -47, ``kv`` 20 or 80 -37 or -36,
    ``kd`` 1 or 5 -43 or -48.  ``ramp`` (with
    ``ball_kd`` 2) 0: -68, 0.25: -29 (-23 and -35), 0.5: -51 (-16 and -86: too short to
    catch the orbit every time), 0.75: -17, 1: -18.5, 1.5: -22, 2: -26, 3: -36.5, 4: -48
    (the ball is off the circle while the reference grows).  At ``ramp`` 1, ``ball_kd`` 1
    or 3 -26 or -19, ``ball_kp`` 3 -22, ``kv`` 80 -20.  Over the 10 default episodes at
    0.62 s: -19.5 (-17.1 to -24.9; 2.0 mm mean ball distance over the second half, the
    flange on a 20.2 mm circle against the steady orbit's 19.9 mm) against -477 for
    :func:`wam_ball_reference`'s PD law on the ball (195 mm); at 24 s -12.1 (0.7 mm)
    against its -118.

    Parameters
    ----------
    n_episodes : int, default=10
    period : float, default=0.62
        Seconds per revolution of the target (the environment's ``period``).
    kp, kv, kd : float
        Flange stiffness (N/m), task-space feed-forward and damping gain (N s/m) and joint
        damping (N m s/rad).
    ball_kp, ball_kd : float
        Ball-error stiffness (1/s^2) and damping (1/s) of the wanted acceleration.
    ramp : float, default=1.0
        Seconds over which the reference grows from the centre onto the circle (0: none).

    Returns
    -------
    dict
        ``{"tracking": mean return, "tracking_mean_distance": mean ball-to-target distance
        over the second half of each episode (m), "tracking_mean_flange_radius": mean
        distance of the flange from the circle's axis over the same half (m),
        "steady_flange_radius": that of the steady orbit (m, signed as in
        :func:`npml.sim.conical_pendulum_orbit`)}``.
    """
    from ..envs._wam import WAMBallCircleEnv
    from ..sim import conical_pendulum_orbit

    n_episodes = check_int_arg(n_episodes, "n_episodes", low=1)
    period = check_scalar_arg(period, "period", low=0.0, include_low=False)
    kp = check_scalar_arg(kp, "kp", low=0.0)
    kv = check_scalar_arg(kv, "kv", low=0.0)
    kd = check_scalar_arg(kd, "kd", low=0.0)
    ball_kp = check_scalar_arg(ball_kp, "ball_kp", low=0.0)
    ball_kd = check_scalar_arg(ball_kd, "ball_kd", low=0.0)
    ramp = check_scalar_arg(ramp, "ramp", low=0.0)
    centre = np.array(WAMBallCircleEnv.CENTRE)

    def trace(obs, info):
        return info["distance"], float(np.hypot(*(obs[14:16] - centre[:2])))

    rule = _ball_tracking(period, kp, kv, kd, ball_kp, ball_kd, ramp)
    returns, traces = _controller_episodes(
        "npml/WAMBallCircle-v0",
        {"tracking": rule},
        n_episodes,
        trace=trace,
        env_kwargs={"period": period},
    )
    halves = np.array([t[len(t) // 2 :].mean(0) for t in traces["tracking"]])
    return {
        "tracking": float(np.mean(returns["tracking"])),
        "tracking_mean_distance": float(halves[:, 0].mean()),
        "tracking_mean_flange_radius": float(halves[:, 1].mean()),
        "steady_flange_radius": conical_pendulum_orbit(0.20, 2 * np.pi / period)["flange_radius"],
    }


def wam_ball_steering_reference(
    n_episodes: int = 10,
    *,
    ball_kp: float = 0.0,
    ball_kd: float = 2.0,
    mass: float = 2.0,
    period: float = 0.62,
) -> dict:
    """Returns on ``npml/WAMBallCircle-v0`` of a fixed :class:`BallSteeringPolicy`: the
    in-class policy of task ``"wam-ball-fast-steer"``.

    The policy's mean action (no exploration) with gains ``ball_kp``, ``ball_kd``, ``mass``, on
    the environment wrapped by :func:`ball_history_observation`, episodes seeded ``0 ..
    n_episodes - 1``.  The default gains are the best found by hand on seeds 0 and 1 of the
    fast circle (the oracle's ball gains and a 2 kg feed-forward mass: -23 and -22; 0 and
    5 kg: -39 and -43, -47 and -45).

    Parameters
    ----------
    n_episodes : int, default=10
    ball_kp, ball_kd, mass : float, default=0.0, 2.0, 2.0
        The policy's gains (:class:`BallSteeringPolicy`, linear).
    period : float, default=0.62
        Seconds per revolution of the target.

    Returns
    -------
    dict
        ``{"steering": mean return, "steering_mean_distance": mean ball-to-target distance
        over the second half of each episode (m), "gains": [ball_kp, ball_kd, mass]}``.
    """
    n_episodes = check_int_arg(n_episodes, "n_episodes", low=1)
    period = check_scalar_arg(period, "period", low=0.0, include_low=False)
    policy = BallSteeringPolicy(ball_kp, ball_kd, mass)
    returns, traces = _controller_episodes(
        "npml/WAMBallCircle-v0",
        {"steering": lambda obs, sim: policy.mean(obs)[0]},
        n_episodes,
        trace=lambda obs, info: (info["distance"],),
        env_kwargs={"period": period},
        wrap=ball_history_observation,
    )
    return {
        "steering": float(np.mean(returns["steering"])),
        "steering_mean_distance": float(
            np.mean([t[len(t) // 2 :, 0].mean() for t in traces["steering"]])
        ),
        "gains": [policy.ball_kp, policy.ball_kd, policy.mass],
    }


def _ball_tracking(
    period: float, kp: float, kv: float, kd: float, ball_kp: float, ball_kd: float, ramp: float
):
    """The law of :func:`wam_ball_tracking_reference`: ``rule(obs, sim) -> action``."""
    import mujoco

    from ..envs._wam import WAMBallCircleEnv
    from ..sim import WAM_ARMATURE, wam_spec
    from ..sim._ball import GRAVITY, _string_pivot

    # the ball of the environment's model: read from npml.sim.wam_spec's defaults, which the
    # environment builds it with, rather than repeated here
    ball = {k: p.default for k, p in inspect.signature(wam_spec).parameters.items()}
    L, beta = ball["string_length"], ball["ball_damping"] / ball["ball_mass"]
    centre = np.array(WAMBallCircleEnv.CENTRE)
    omega = 2 * np.pi / period
    # the action is held for the environment's 10 ms step and the reward read at its end:
    # the law aims one step ahead (the target's phase then; 19 mm mean ball distance on the
    # fast circle aiming at the current phase, 2 mm one step ahead)
    lead = 0.01
    c, s = np.cos(omega * lead), np.sin(omega * lead)
    ahead = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    # joint damping held for a 10 ms step is stable only below 2 I / 10 ms: the wrist's
    # inertia (about its rotors', 3e-4 to 4e-3 kg m^2) caps it there, or the wrist chatters
    # at its torque limits, its velocities flipping sign every step
    kd = np.minimum(kd, WAM_ARMATURE / lead)
    om = np.array([omega])

    def rule(obs, sim):
        J = sim.ee_jacobian()
        qd, flange, ball = obs[7:14], obs[14:17], obs[17:20]
        # the target about the centre and its velocity, one step ahead
        r, dr = ahead @ (obs[20:23] - centre), ahead @ obs[23:26]
        t = np.array([sim.time + lead])
        off, v_ref, a_ref = (x[0] for x in _ramped_reference(r[None], dr[None], om, t, ramp))
        x_ref = centre + off
        v_ball = sim.ball_velocity()
        a = a_ref + ball_kp * (x_ref - ball) + ball_kd * (v_ref - v_ball)
        p = _string_pivot(x_ref, v_ball, a, L, beta, GRAVITY)
        # feed-forward: the steady flange circle's velocity and acceleration (it turns about
        # the centre), the latter through the flange's task-space inertia (J M^-1 J^T)^-1
        q = _string_pivot(x_ref, v_ref, a_ref, L, beta, GRAVITY) - centre
        v_p, a_p = (x[0] for x in _steady_flange(q[None], om))
        Jf = np.zeros((3, sim.model.nv))  # the ball's free joint: no part of the arm's
        Jf[:, :7] = J
        MJ = np.zeros_like(Jf)
        mujoco.mj_solveM(sim.model, sim.data, MJ, Jf)
        F = kp * (p - flange) + kv * (v_p - J @ qd) + np.linalg.solve(J @ MJ[:, :7].T, a_p)
        return (J.T @ F - kd * qd) / sim.torque_limits

    return rule


TASKS: dict[str, TaskSetup] = {
    "pendulum-swingup": TaskSetup(
        "npml/PendulumSwingUp-v0", 40_000, -200.0, 10, learning_rate=0.02, discount=0.98
    ),
    "mountaincar": TaskSetup(
        "MountainCarContinuous-v0", 60_000, 90.0, 3, learning_rate=0.05, discount=0.99
    ),
    "cartpole": TaskSetup(
        "CartPole-v1", 50_000, 475.0, 10, discrete=True, learning_rate=0.05, discount=0.99
    ),
    "wam-reach": TaskSetup(
        # learning rate: 0.002 kept every seed stable (3 of 3; 0.005 diverged on 2 of 5)
        "npml/WAMReach-v0",
        150_000,
        -10.0,
        10,
        learning_rate=0.002,
        discount=0.98,
    ),
    "wam-track": TaskSetup(
        # learning rate: 0.02 kept every seed stable over 100k steps (5 of 5, two dipped to
        # -340/-520 for a few iterations and recovered); 0.05 diverged on 2 of 5 (a negative
        # stiffness the gradient never leaves); 5 episodes of 800 steps per iteration
        "npml/WAMTrack-v0",
        200_000,
        -8.0,
        5,
        learning_rate=0.02,
        discount=0.98,
    ),
    "wam-ball": TaskSetup(
        # 200k steps: about 17 iterations of 5 episodes of 2400 steps (24 s: one
        # revolution), about 2 minutes a seed here.  Checked with mc on 100k steps (seed 0
        # unless said; from about -1740 at k = 0): discount 0.98 (wam-track's) learned at
        # learning rate 0.5 (-310) but not at 0.1 or 0.2 (a negative stiffness, about -2000:
        # the arm sags over seconds, beyond its 0.5 s horizon); 0.999 went negative at 0.3;
        # at 0.995, learning rate 0.2 reached -396 (seed 1: -415), 0.3 -280 (gp-baseline on
        # seed 2: -270), 0.5 -213 (gp-baseline -255), but at 0.5 seeds 1 and 2 went to a
        # negative stiffness, as seed 2 did at 0.2 (and at 0.3 with 10 episodes per
        # iteration); 0.3 is the compromise
        "npml/WAMBallCircle-v0",
        200_000,
        -240.0,
        5,
        learning_rate=0.3,
        discount=0.995,
    ),
    "wam-ball-log": TaskSetup(
        # wam-ball with log-parameterised stiffness (TrackingPolicy(gains="log"): k =
        # exp(theta[:3]) > 0 after every step; wam-ball went to a negative stiffness on 2 of 5
        # seeds of each learner); everything else as wam-ball.  k = 0 has no logarithm: the
        # start is k = 0.3 (3 N/m per axis; the mean policy returns -809 on seed 0 against
        # -1726 at k = 0, -1468 at 0.1 and -305 at 1).  Adam moves log k by about 0.3 an
        # iteration (x1.35), so from 0.1 (the first start tried: 0 of 5 seeds of either
        # learner reached -240 in 200k steps, still climbing) too little of the 17 iterations
        # was left to reach the oracle's 2 (20 N/m)
        "npml/WAMBallCircle-v0",
        200_000,
        -240.0,
        5,
        learning_rate=0.3,
        discount=0.995,
        policy_kwargs=(("gains", "log"), ("k", (0.3, 0.3, 0.3))),
    ),
    "wam-ball-fast": TaskSetup(
        # the report's fast setting, 0.62 s per revolution (the ball at 2 m/s); wam-ball's
        # learner otherwise (linear gains; chosen when log gains from 1 N/m learned too slowly,
        # before the 3 N/m start of wam-ball-log: a fast-circle run with those is not done).
        # "Solved" at -954, twice the PD law's -477 (wam_ball_reference(period=0.62), its gains
        # swept on seed 0: kp 0-80, kp_z 50-200, kv 0-30, kd 1-3; the laws of kp 6-10 and kv 0
        # returned -476 to -482 and stiffer or feed-forward laws worse: the ball held near the
        # circle's centre, 0.2 m off the target, which scores -480; the PD law does not track the
        # fast circle).  The task's oracle is the ball steered through the string instead
        # (wam_ball_tracking_reference: the flange on the string's top for the ball's wanted
        # acceleration, the steady orbit's 2 cm flange circle once caught): -19.5 over 10
        # episodes, 2 mm from the target; the threshold was set before it and is kept
        # (the learner's class, a PD law on the ball, cannot follow the fast circle)
        "npml/WAMBallCircle-v0",
        200_000,
        -954.0,
        5,
        learning_rate=0.3,
        discount=0.995,
        env_kwargs=(("period", 0.62),),
        policy_kwargs=(),
    ),
    "wam-ball-fast-log": TaskSetup(
        # wam-ball-fast with wam-ball-log's log-parameterised stiffness and start (k = 0.3,
        # 3 N/m per axis), everything else as wam-ball-fast but the feed-forward's unit.
        # That start already returns -830 on seed 0 (-1920 at k = 0; k = 1: -528, k = 3:
        # -891), above the -954 threshold: what this task can show is -480 (the PD law's
        # best, at about 10 N/m horizontally and 100 N/m vertically) and whether the
        # stiffness stays positive.  The target moves 39 times as fast as on the slow
        # circle, so a unit of f is 0.25 N s/m (10 / 39: the same force per unit as there);
        # at wam-ball's 10 the first runs (MC, 5 seeds) drove f to -1.9 .. -2.6 by noise
        # (Adam's steps are about the learning rate in every coordinate, and f's gradient
        # is noise there: +-1000 between batches of 10 episodes) and every seed ended below
        # its start (-876 to -1588), f = -2.6 alone returning -1230
        "npml/WAMBallCircle-v0",
        200_000,
        -954.0,
        5,
        learning_rate=0.3,
        discount=0.995,
        env_kwargs=(("period", 0.62),),
        policy_kwargs=(("gains", "log"), ("k", (0.3, 0.3, 0.3)), ("velocity_scale", 0.25)),
    ),
    "wam-ball-fast-steer": TaskSetup(
        # the fast circle with a policy class that can follow it: BallSteeringPolicy, the
        # oracle's string-pivot law on observations alone (ball velocity from the last two
        # positions, the clock from the step count), its three gains log-parameterised (all
        # positive: with linear gains from zero, a run whose first noisy steps made the
        # ball damping negative ended at -748).  "Solved" at -39, twice the oracle's -19.5
        # (wam_ball_tracking_reference); the class at hand-found gains (0, 2, 2) returns
        # -23 and -22 on seeds 0 and 1; the start, gains 0.3, -97 over seeds 0-4.
        # Exploration std 0.01 (the return's spread comes from the start states, not from
        # it: at (0, 2, 2) std 0.005 and 0.01 return -24.4 and -24.8).  With gamma^t the
        # gradient is that of the return discounted from the start, which the gains hardly
        # move (finite differences at the start, seeds 0-4: +0.9 for ball_kd x1.5 against
        # +21.5 undiscounted): the all-steps methods are the ones to try here, and even
        # they rarely tune the gains (the likelihood-ratio estimate's spread is 15-100
        # times the gradient at the start; README)
        "npml/WAMBallCircle-v0",
        200_000,
        -39.0,
        5,
        learning_rate=0.3,
        discount=0.995,
        env_kwargs=(("period", 0.62),),
        policy_kwargs=(
            ("gains", "log"),
            ("ball_kp", 0.3),
            ("ball_kd", 0.3),
            ("mass", 0.3),
            ("std", 0.01),
        ),
        steering=True,
    ),
    "lq": TaskSetup(
        "npml/LinearQuadratic-v0", 6_000, float("nan"), 10, learning_rate=0.05, discount=0.95
    ),
}

#: ball tasks -> the :func:`wam_ball_reference` arguments of their oracle (its environment's
#: period, and gains tuned for it; on the fast circle, where the PD law on the ball does not
#: track, also the ball steered through the string, the oracle there)
BALL_ORACLES: dict[str, dict] = {
    "wam-ball": {},
    "wam-ball-log": {},
    "wam-ball-fast": {
        "period": 0.62,
        "kp": 10.0,
        "kp_z": 100.0,
        "kd": 1.0,
        "in_class_k": (1.0, 1.0, 10.0),
        "tracking": True,
    },
}
BALL_ORACLES["wam-ball-fast-log"] = dict(BALL_ORACLES["wam-ball-fast"])
BALL_ORACLES["wam-ball-fast-steer"] = dict(BALL_ORACLES["wam-ball-fast"])

#: method -> (GPPolicyGradient arguments, exploration rule)
METHODS: dict[str, tuple[dict, str]] = {
    "mc": ({"estimator": "mc", "baseline": "mean"}, "fixed"),
    "gp": ({"estimator": "gp"}, "fixed"),
    "gp-baseline": ({"estimator": "mc", "baseline": "crossfit"}, "fixed"),
    "gp-variance": ({"estimator": "mc", "baseline": "crossfit"}, "gp-variance"),
    "gibbs": ({"estimator": "all-action"}, "gibbs"),
    "all-action": ({"estimator": "all-action"}, "fixed"),
    "bq": ({"estimator": "bq"}, "fixed"),
    # every step weighted alike (GPPolicyGradient(state_discount=False), eq. 3 as printed):
    # with gamma^t the gradient is that of the discounted return from the episode's start,
    # so on the 2400-step ball episodes at gamma 0.995 it sees the first 2 s and little of
    # the circle after them (on wam-ball-fast-log's start, 3 batches of 10 episodes: the
    # vertical stiffness's component +68, +131, +80 against -1.5, +4.7, +2.1 with gamma^t;
    # a finite difference of the undiscounted return, 5 episodes with common noise, +405)
    "mc-all-steps": ({"estimator": "mc", "baseline": "mean", "state_discount": False}, "fixed"),
    "gp-baseline-all-steps": (
        {"estimator": "mc", "baseline": "crossfit", "state_discount": False},
        "fixed",
    ),
}

#: Methods that need a Gaussian (continuous-action) policy.
GAUSSIAN_ONLY = frozenset(
    {"gp", "gp-baseline", "gp-variance", "gibbs", "all-action", "gp-baseline-all-steps"}
)


def make_learner(task: str, method: str, seed: int, *, capacity: int = 100):
    """A :class:`~npml.rl.PolicyGradientLearner` for ``task`` and ``method``.

    Parameters
    ----------
    task : str
        A key of :data:`TASKS`.
    method : str
        A key of :data:`METHODS`.
    seed : int
    capacity : int, default=100
        Basis vectors of the GP of Q.

    Returns
    -------
    PolicyGradientLearner
    """
    if task not in TASKS:
        raise ValueError(f"task={task!r} is unknown; choose one of {sorted(TASKS)}.")
    if method not in METHODS:
        raise ValueError(f"method={method!r} is unknown; choose one of {sorted(METHODS)}.")
    setup = TASKS[task]
    if setup.discrete and method in GAUSSIAN_ONLY:
        raise ValueError(f"method {method!r} needs continuous actions; {task} has discrete ones.")
    kwargs, exploration = METHODS[method]
    est = GPPolicyGradient(discount=setup.discount, capacity=capacity, random_state=seed, **kwargs)
    return PolicyGradientLearner(
        setup.make_env() if setup.env_kwargs or setup.steering else setup.env_id,
        setup.make_policy(),
        estimator=est,
        exploration=exploration,
        episodes_per_iter=setup.episodes_per_iter,
        learning_rate=setup.learning_rate,
        random_state=seed,
    )


def first_step_reaching(steps, returns, threshold: float, window: int = 1):
    """The first environment step at which the mean of the last ``window`` returns reaches
    ``threshold``, or ``None`` if it never does.

    Parameters
    ----------
    steps, returns : array-like of shape (n,)
        A learning curve (cumulative steps, return at that point).
    threshold : float
    window : int, default=1
    """
    steps = np.asarray(steps, float)
    returns = np.asarray(returns, float)
    if returns.size == 0:
        return None
    w = max(1, int(window))
    run = np.convolve(returns, np.ones(w) / w, mode="full")[: returns.size]
    run[: w - 1] = -np.inf
    hit = np.flatnonzero(run >= threshold)
    return None if hit.size == 0 else int(steps[hit[0]])
