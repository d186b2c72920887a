"""Roll-outs from any gymnasium environment, in one transitions container.

Every learner of :mod:`npml.rl` reads :class:`Transitions`: states, actions, rewards and
next states in time order, with gymnasium's two ways an episode ends kept apart —
``terminated`` (a terminal state: no value after it, no bootstrap) and ``truncated`` (a time
limit: the state still has a value, the return observed is cut short).  Episodes may have
any length; ``episode`` and ``step`` say where each transition sits.

:func:`collect_rollouts` runs a policy in a gymnasium environment (continuous or discrete
actions), or in a vectorised one (several copies stepped together, ``gymnasium.make_vec``),
and returns :class:`Transitions`.  gymnasium is imported only there (the ``sim`` extra); the
container itself needs numpy only.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from sklearn.utils import check_random_state

from ..utils import check_array_arg, check_bool_array_arg, check_int_arg, check_scalar_arg

__all__ = ["Transitions", "collect_rollouts", "returns_to_go"]


def _flags(value, name: str, n: int) -> np.ndarray:
    if value is None:
        return np.zeros(n, dtype=bool)
    arr = check_bool_array_arg(value, name)
    if arr.shape[0] != n:
        raise ValueError(f"{name} must hold one flag per transition ({n}); got {arr.shape[0]}.")
    return arr


@dataclass(frozen=True, eq=False)
class Transitions:
    """A batch of transitions ``(s_t, a_t, r_t, s_{t+1})`` in time order, grouped in episodes.

    Build it with :meth:`from_arrays` (arrays of your own) or :func:`collect_rollouts`
    (a gymnasium environment); the constructor checks shapes, finiteness and flags.

    Parameters
    ----------
    states : array-like of shape (n, n_states)
    actions : array-like of shape (n, n_actions) or (n,)
        Continuous actions (float, 2-D) or discrete ones (integers, 1-D).
    rewards : array-like of shape (n,)
    next_states : array-like of shape (n, n_states)
    terminated : array-like of bool, shape (n,)
        The transition reached a terminal state (its next state has no value).
    truncated : array-like of bool, shape (n,)
        The episode was cut by a time limit after this transition.
    episode : array-like of int, shape (n,)
        Episode index of each transition (non-decreasing, consecutive transitions of one
        episode share it).

    Attributes
    ----------
    step : ndarray of shape (n,)
        Time index of each transition within its episode.
    """

    states: np.ndarray
    actions: np.ndarray
    rewards: np.ndarray
    next_states: np.ndarray
    terminated: np.ndarray
    truncated: np.ndarray
    episode: np.ndarray

    def __post_init__(self) -> None:
        S = check_array_arg(self.states, "states", ndim=2, allow_empty=True)
        n = S.shape[0]
        raw = np.asarray(self.actions)
        if raw.dtype.kind in "iu" and raw.ndim == 1:
            A = raw.astype(np.int64)
        else:
            A = check_array_arg(raw, "actions", ndim=(1, 2), allow_empty=True)
            A = A.reshape(n, -1) if A.ndim == 1 else A
        R = check_array_arg(self.rewards, "rewards", ndim=1, allow_empty=True)
        Sn = check_array_arg(self.next_states, "next_states", ndim=2, allow_empty=True)
        if not (A.shape[0] == R.shape[0] == Sn.shape[0] == n):
            raise ValueError(
                f"states ({n}), actions ({A.shape[0]}), rewards ({R.shape[0]}) and next_states "
                f"({Sn.shape[0]}) must have one row per transition."
            )
        if Sn.shape[1] != S.shape[1]:
            raise ValueError(
                f"next_states have {Sn.shape[1]} features but states have {S.shape[1]}."
            )
        term = _flags(self.terminated, "terminated", n)
        trunc = _flags(self.truncated, "truncated", n)
        ep = np.asarray(self.episode)
        if ep.dtype.kind not in "iu" or ep.shape != (n,):
            raise ValueError(f"episode must hold one integer per transition ({n}).")
        if n and np.any(np.diff(ep) < 0):
            raise ValueError("episode ids must be non-decreasing (transitions in time order).")
        ends = term | trunc
        if n and np.any(ends[:-1] & (ep[1:] == ep[:-1])):
            raise ValueError("a transition flagged terminated/truncated must end its episode.")
        for name, value in (
            ("states", S),
            ("actions", A),
            ("rewards", R),
            ("next_states", Sn),
            ("terminated", term),
            ("truncated", trunc),
            ("episode", ep.astype(np.int64)),
        ):
            value.setflags(write=False)
            object.__setattr__(self, name, value)

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_arrays(
        cls,
        states,
        actions,
        rewards,
        next_states=None,
        *,
        episode_length: int | None = None,
        terminated=None,
        truncated=None,
        episode=None,
    ) -> Transitions:
        """Transitions from arrays.

        Parameters
        ----------
        states, actions, rewards, next_states
            As in the class; ``next_states=None`` takes each episode's next row as the next
            state, which needs ``episode_length`` or ``episode`` (the last transition of an
            episode then has itself as next state and should be ``terminated`` or
            ``truncated``).
        episode_length : int, optional
            Consecutive episodes of this many steps (the last one may be shorter); each
            episode's last transition is marked ``truncated`` unless ``terminated`` says
            otherwise.
        terminated, truncated, episode : array-like, optional

        Returns
        -------
        Transitions
        """
        S = check_array_arg(states, "states", ndim=2)
        n = S.shape[0]
        if episode is None:
            if episode_length is None:
                episode = np.zeros(n, dtype=np.int64)
            else:
                L = check_int_arg(episode_length, "episode_length", low=1)
                episode = np.arange(n) // L
        ep = np.asarray(episode)
        if ep.shape != (n,) or ep.dtype.kind not in "iu":
            raise ValueError(f"episode must hold one integer per transition ({n}).")
        last = np.r_[ep[1:] != ep[:-1], True]
        term = _flags(terminated, "terminated", n)
        if truncated is None:
            trunc = last & ~term
        else:
            trunc = _flags(truncated, "truncated", n)
        if next_states is None:
            Sn = np.vstack([S[1:], S[-1:]])
            Sn[last] = S[last]
        else:
            Sn = next_states
        return cls(S, actions, rewards, Sn, term, trunc, ep)

    @classmethod
    def concatenate(cls, parts: Sequence[Transitions]) -> Transitions:
        """One container from several, episodes renumbered in order."""
        parts = list(parts)
        if not parts:
            raise ValueError("parts is empty; pass at least one Transitions.")
        offset, eps = 0, []
        for p in parts:
            if not isinstance(p, Transitions):
                raise ValueError(f"parts must hold Transitions; got {type(p).__name__}.")
            _, inv = np.unique(p.episode, return_inverse=True)
            eps.append(inv + offset)
            offset += p.n_episodes
        return cls(
            np.vstack([p.states for p in parts]),
            np.concatenate([p.actions for p in parts]),
            np.concatenate([p.rewards for p in parts]),
            np.vstack([p.next_states for p in parts]),
            np.concatenate([p.terminated for p in parts]),
            np.concatenate([p.truncated for p in parts]),
            np.concatenate(eps),
        )

    # ------------------------------------------------------------------ views
    def __len__(self) -> int:
        return self.states.shape[0]

    def __repr__(self) -> str:
        return (
            f"Transitions(n={len(self)}, n_episodes={self.n_episodes}, "
            f"n_states={self.n_states}, actions={'discrete' if self.discrete else self.n_actions})"
        )

    @property
    def n_states(self) -> int:
        return self.states.shape[1]

    @property
    def discrete(self) -> bool:
        """True for integer (discrete) actions."""
        return self.actions.ndim == 1

    @property
    def n_actions(self) -> int:
        """Action dimension (1 for discrete actions)."""
        return 1 if self.discrete else self.actions.shape[1]

    @property
    def n_episodes(self) -> int:
        return int(np.unique(self.episode).size)

    @property
    def starts(self) -> np.ndarray:
        """Index of the first transition of each episode."""
        return np.flatnonzero(np.r_[True, self.episode[1:] != self.episode[:-1]])

    @property
    def episode_lengths(self) -> np.ndarray:
        return np.diff(np.r_[self.starts, len(self)])

    @property
    def step(self) -> np.ndarray:
        """Time index of each transition within its episode."""
        starts = self.starts
        return np.arange(len(self)) - np.repeat(starts, self.episode_lengths)

    @property
    def done(self) -> np.ndarray:
        return self.terminated | self.truncated

    def episode_index(self) -> np.ndarray:
        """Episode number 0..n_episodes-1 of each transition."""
        return np.repeat(np.arange(self.n_episodes), self.episode_lengths)

    def select_episodes(self, which) -> Transitions:
        """The transitions of episodes ``which`` (numbers 0..n_episodes-1, in order)."""
        which = check_array_arg(which, "which", ndim=1, dtype=None, allow_empty=True)
        if which.dtype == bool:
            which = np.flatnonzero(which)
        elif which.size and which.dtype.kind not in "iu":
            raise ValueError(
                f"which must be episode numbers (integers) or a boolean mask; got {which.dtype}."
            )
        which = np.unique(which.astype(np.int64))
        if which.size and (which[0] < 0 or which[-1] >= self.n_episodes):
            raise ValueError(f"which: episode numbers must lie in [0, {self.n_episodes}).")
        mask = np.isin(self.episode_index(), which)
        return Transitions(
            self.states[mask],
            self.actions[mask],
            self.rewards[mask],
            self.next_states[mask],
            self.terminated[mask],
            self.truncated[mask],
            self.episode[mask],
        )

    def returns_to_go(self, discount: float) -> np.ndarray:
        """Discounted return from each step to the end of its episode, shape (n,)."""
        discount = check_scalar_arg(discount, "discount", low=0.0, high=1.0)
        G = np.empty(len(self))
        acc = 0.0
        new = np.r_[self.episode[1:] != self.episode[:-1], True]
        for t in range(len(self) - 1, -1, -1):
            if new[t]:
                acc = 0.0
            acc = self.rewards[t] + discount * acc
            G[t] = acc
        return G

    def episode_returns(self, discount: float = 1.0) -> np.ndarray:
        """The (discounted) return of each episode, shape (n_episodes,)."""
        return self.returns_to_go(discount)[self.starts]

    def step_discounts(self, discount: float) -> np.ndarray:
        """``gamma ** step`` of each transition, shape (n,)."""
        discount = check_scalar_arg(discount, "discount", low=0.0, high=1.0)
        return discount ** self.step.astype(float)


def returns_to_go(R, episode_length: int, discount: float) -> np.ndarray:
    """Discounted returns-to-go ``G_t`` of consecutive episodes of ``episode_length`` steps.

    Parameters
    ----------
    R : array-like of shape (n,)
        Rewards in time order; ``n`` a multiple of ``episode_length``.
    episode_length : int
    discount : float in [0, 1]

    Returns
    -------
    G : ndarray of shape (n,)
    """
    R = check_array_arg(R, "R", ndim=1)
    L = check_int_arg(episode_length, "episode_length", low=1)
    check_scalar_arg(discount, "discount", low=0.0, high=1.0)
    if R.shape[0] % L:
        raise ValueError(
            f"R holds {R.shape[0]} rewards, not a whole number of episodes of "
            f"episode_length={L}; pass whole episodes."
        )
    return Transitions.from_arrays(
        np.zeros((R.shape[0], 1)), np.zeros(R.shape[0]), R, episode_length=L
    ).returns_to_go(discount)


# ---------------------------------------------------------------------- collection
def _as_env(env):
    if isinstance(env, str):
        import gymnasium as gym

        from .. import envs  # noqa: F401  (registers npml/...)

        return gym.make(env), True
    return env, False


def _act(policy, S: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    if hasattr(policy, "sample"):
        return np.asarray(policy.sample(S, random_state=rng))
    return np.asarray(policy(S, rng))


def _is_vector(env) -> bool:
    return hasattr(env, "num_envs") and hasattr(env, "single_action_space")


def collect_rollouts(
    env,
    policy: Any,
    *,
    n_episodes: int | None = None,
    n_steps: int | None = None,
    random_state=None,
    reset_options: dict | None = None,
    on_reset: Callable | None = None,
) -> Transitions:
    """Run ``policy`` in a gymnasium environment and record the transitions.

    Parameters
    ----------
    env : gymnasium.Env, gymnasium.vector.VectorEnv or str
        An environment, a vectorised one (``gymnasium.make_vec``; its copies are stepped
        together and their episodes recorded one after the other), or an id for
        ``gymnasium.make`` (``npml/...`` ids included; the environment is closed after).
    policy : object with ``sample(S, random_state=rng)`` or callable ``policy(S, rng)``
        Maps a batch of observations (n, n_states) to actions: (n, n_actions) floats, or
        (n,) integers for a discrete action space.  npml's policies qualify.
    n_episodes : int, optional
        Stop after this many complete episodes.
    n_steps : int, optional
        Stop after this many transitions (the last episode may be cut: it is then marked
        ``truncated``).  At least one of ``n_episodes`` and ``n_steps`` is needed.
    random_state : int, Generator or None
        Seeds the environment's resets and the policy's noise.
    reset_options : dict, optional
        Passed to ``env.reset(options=...)``.
    on_reset : callable, optional
        ``on_reset(env, obs, rng) -> obs`` after each reset of a plain environment, to set a
        start state (for example a pendulum hanging down); returns the observation to use.

    Returns
    -------
    Transitions
    """
    if n_episodes is None and n_steps is None:
        raise ValueError("give n_episodes or n_steps (or both) to say when to stop.")
    if n_episodes is not None:
        n_episodes = check_int_arg(n_episodes, "n_episodes", low=1)
    if n_steps is not None:
        n_steps = check_int_arg(n_steps, "n_steps", low=1)
    rng = (
        random_state
        if isinstance(random_state, np.random.Generator)
        else np.random.default_rng(check_random_state(random_state).randint(2**31))
    )
    env, owned = _as_env(env)
    try:
        if _is_vector(env):
            return _collect_vector(env, policy, n_episodes, n_steps, rng, reset_options)
        return _collect_single(env, policy, n_episodes, n_steps, rng, reset_options, on_reset)
    finally:
        if owned:
            env.close()


def _discrete(space) -> bool:
    # gymnasium's Discrete has ``n`` and an empty shape; Box has a shape and no ``n``
    return hasattr(space, "n") and tuple(getattr(space, "shape", ()) or ()) == ()


def _collect_single(env, policy, n_episodes, n_steps, rng, reset_options, on_reset):
    discrete = _discrete(env.action_space)
    n_act = int(np.prod(env.action_space.shape or (1,)))
    rec: dict[str, list] = {k: [] for k in ("s", "a", "r", "sn", "term", "trunc", "ep")}
    ep = 0
    total = 0
    while True:
        obs, _ = env.reset(seed=int(rng.integers(2**31)), options=reset_options)
        if on_reset is not None:
            obs = on_reset(env, obs, rng)
        obs = np.asarray(obs, float).ravel()
        while True:
            a = _act(policy, obs[None], rng).reshape(-1)
            if a.size != (1 if discrete else n_act) or not np.all(np.isfinite(a)):
                raise ValueError(
                    f"policy must return one finite action of {1 if discrete else n_act} "
                    f"value(s) per state (the action space {env.action_space}); got "
                    f"{np.array2string(a, threshold=6)}."
                )
            act = int(a[0]) if discrete else a.astype(env.action_space.dtype or float)
            nxt, r, term, trunc, _ = env.step(act)
            nxt = np.asarray(nxt, float).ravel()
            total += 1
            cut = n_steps is not None and total >= n_steps
            rec["s"].append(obs)
            rec["a"].append(int(a[0]) if discrete else a.astype(float))
            rec["r"].append(float(r))
            rec["sn"].append(nxt)
            rec["term"].append(bool(term))
            rec["trunc"].append(bool(trunc) or (cut and not term))
            rec["ep"].append(ep)
            obs = nxt
            if term or trunc or cut:
                break
        ep += 1
        if cut or (n_episodes is not None and ep >= n_episodes):
            break
    return Transitions(
        np.array(rec["s"]),
        np.array(rec["a"], dtype=np.int64 if discrete else float),
        np.array(rec["r"]),
        np.array(rec["sn"]),
        np.array(rec["term"]),
        np.array(rec["trunc"]),
        np.array(rec["ep"], dtype=np.int64),
    )


def _collect_vector(env, policy, n_episodes, n_steps, rng, reset_options):
    import gymnasium as gym

    mode = env.metadata.get("autoreset_mode", gym.vector.AutoresetMode.NEXT_STEP)
    if mode not in (gym.vector.AutoresetMode.NEXT_STEP, gym.vector.AutoresetMode.SAME_STEP):
        raise ValueError(
            f"vectorised environments with autoreset_mode={mode} are not supported; use "
            "NEXT_STEP (gymnasium's default) or SAME_STEP."
        )
    same_step = mode == gym.vector.AutoresetMode.SAME_STEP
    discrete = _discrete(env.single_action_space)
    k = env.num_envs
    obs, _ = env.reset(seed=int(rng.integers(2**31)), options=reset_options)
    obs = np.asarray(obs, float).reshape(k, -1)
    pending: list[dict[str, list]] = [_new_record() for _ in range(k)]
    finished: list[dict[str, list]] = []
    resetting = np.zeros(k, dtype=bool)
    total = 0

    def enough() -> bool:
        return (n_episodes is not None and len(finished) >= n_episodes) or (
            n_steps is not None and total >= n_steps
        )

    while not enough():
        a = _act(policy, obs, rng).reshape(k, -1)
        act = a[:, 0].astype(np.int64) if discrete else a.astype(env.single_action_space.dtype)
        nxt, r, term, trunc, info = env.step(act)
        nxt = np.asarray(nxt, float).reshape(k, -1)
        for i in range(k):
            if resetting[i]:  # NEXT_STEP: this step only reset copy i
                continue
            final = nxt[i]
            if same_step and (term[i] or trunc[i]):
                final = np.asarray(info["final_obs"][i], float).ravel()
            rec = pending[i]
            rec["s"].append(obs[i])
            rec["a"].append(int(a[i, 0]) if discrete else a[i].astype(float))
            rec["r"].append(float(r[i]))
            rec["sn"].append(final)
            rec["term"].append(bool(term[i]))
            rec["trunc"].append(bool(trunc[i]))
            total += 1
            if term[i] or trunc[i]:
                finished.append(rec)
                pending[i] = _new_record()
                if enough():
                    break
        resetting = (np.asarray(term) | np.asarray(trunc)) & (not same_step)
        obs = nxt
    if n_episodes is not None:
        finished = finished[:n_episodes]
    else:  # a step budget: keep the unfinished episodes too, cut (truncated)
        for rec in pending:
            if rec["s"]:
                rec["trunc"][-1] = rec["trunc"][-1] or not rec["term"][-1]
                finished.append(rec)
    eps = [np.full(len(rec["s"]), j, dtype=np.int64) for j, rec in enumerate(finished)]
    return Transitions(
        np.vstack([np.array(rec["s"]) for rec in finished]),
        np.concatenate(
            [np.array(rec["a"], dtype=np.int64 if discrete else float) for rec in finished]
        ),
        np.concatenate([np.array(rec["r"]) for rec in finished]),
        np.vstack([np.array(rec["sn"]) for rec in finished]),
        np.concatenate([np.array(rec["term"]) for rec in finished]),
        np.concatenate([np.array(rec["trunc"]) for rec in finished]),
        np.concatenate(eps),
    )


def _new_record() -> dict[str, list]:
    return {k: [] for k in ("s", "a", "r", "sn", "term", "trunc")}
