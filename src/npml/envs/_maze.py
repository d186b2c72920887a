"""A 2-D continuous maze with walls: ``npml/Maze-v0`` (report §2.3).

A point moves in the unit square by steps of at most ``step_size`` in each coordinate; a
move that would end inside a wall or outside the square leaves it where it was.  Every
step costs 1 until the point is within ``goal_radius`` of the goal, so the optimal value is
minus the number of steps along the shortest path around the walls: two states on either
side of a wall are close in the plane but far in value — the discontinuity that §2.3's
shortest-path kernel is for.  :meth:`MazeEnv.optimal_value` gives that value (Dijkstra on
a fine grid), the oracle of ``npml reproduce rl``.

Default layout: one wall ``[0.45, 0.55] x [0, 0.75]`` rising from the bottom, the goal at
(0.9, 0.1) on its right, episodes starting at (0.1, 0.1) on its left (``start="fixed"``) or
anywhere free (``start="uniform"``); 200 steps.
"""

from __future__ import annotations

from collections.abc import Sequence

import gymnasium as gym
import numpy as np

from ..utils import (
    check_array_arg,
    check_int_arg,
    check_option,
    check_same_length,
    check_scalar_arg,
)

__all__ = ["MazeEnv"]

_WALLS = ((0.45, 0.0, 0.55, 0.75),)


class MazeEnv(gym.Env):
    """Point robot in a unit square with rectangular walls, reward -1 per step.

    Parameters
    ----------
    walls : sequence of (x0, y0, x1, y1)
        Axis-aligned wall rectangles.
    goal : (float, float), default=(0.9, 0.1)
    goal_radius : float, default=0.1
    step_size : float, default=0.05
        Largest move per coordinate; actions in ``[-1, 1]^2`` are scaled by it.
    start : {"fixed", "uniform"}, default="fixed"
    start_position : (float, float), default=(0.1, 0.1)
    action_noise : float, default=0.0
        Std of Gaussian noise added to the (scaled) move.
    """

    metadata = {"render_modes": []}  # noqa: RUF012 (gymnasium's convention)

    def __init__(
        self,
        walls: Sequence[Sequence[float]] = _WALLS,
        goal: Sequence[float] = (0.9, 0.1),
        goal_radius: float = 0.1,
        step_size: float = 0.05,
        start: str = "fixed",
        start_position: Sequence[float] = (0.1, 0.1),
        action_noise: float = 0.0,
    ):
        self.start = check_option(start, "start", ("fixed", "uniform"))
        w = check_array_arg(walls, "walls", ndim=(1, 2), allow_empty=True)
        # one rectangle may come as a flat (4,) row; no walls (size 0) is an open maze
        w = (
            w.reshape(0, 4)
            if w.size == 0
            else check_array_arg(np.atleast_2d(w), "walls", shape=(None, 4))
        )
        if np.any(w[:, 2] <= w[:, 0]) or np.any(w[:, 3] <= w[:, 1]):
            raise ValueError("walls must be rectangles (x0, y0, x1, y1) with x1 > x0, y1 > y0.")
        self.walls = w
        self.goal = check_array_arg(goal, "goal", shape=(2,))
        self.goal_radius = check_scalar_arg(goal_radius, "goal_radius", low=0.0, include_low=False)
        self.step_size = check_scalar_arg(
            step_size, "step_size", low=0.0, high=1.0, include_low=False
        )
        self.start_position = check_array_arg(start_position, "start_position", shape=(2,))
        self.action_noise = check_scalar_arg(action_noise, "action_noise", low=0.0)
        self.observation_space = gym.spaces.Box(0.0, 1.0, (2,), np.float64)
        self.action_space = gym.spaces.Box(-1.0, 1.0, (2,), np.float64)
        self._p = self.start_position.copy()
        self._value_cache: tuple | None = None

    def _points(self, P, name: str = "P") -> np.ndarray:
        # a batch of positions; an empty batch is valid (the experiments step live subsets)
        return check_array_arg(P, name, shape=(None, 2), allow_empty=True)

    def in_wall(self, P) -> np.ndarray:
        """Which of the points ``P`` (n, 2) lie inside a wall, shape (n,)."""
        return self._in_wall(self._points(P))

    def _in_wall(self, P: np.ndarray) -> np.ndarray:
        w = self.walls
        inside = (
            (P[:, None, 0] >= w[None, :, 0])
            & (P[:, None, 0] <= w[None, :, 2])
            & (P[:, None, 1] >= w[None, :, 1])
            & (P[:, None, 1] <= w[None, :, 3])
        )
        return inside.any(axis=1)

    def sample_free(self, n: int, rng: np.random.Generator) -> np.ndarray:
        """``n`` points drawn uniformly from the free space, shape (n, 2)."""
        # the cap keeps a mistyped size from allocating gigabytes (2n candidates at a time)
        n = check_int_arg(n, "n", low=0, high=10**7)
        if not isinstance(rng, np.random.Generator):
            raise ValueError(
                f"rng must be a numpy Generator (np.random.default_rng(seed)); got "
                f"{type(rng).__name__}."
            )
        out = np.zeros((0, 2))
        while len(out) < n:
            P = rng.uniform(size=(2 * n, 2))
            out = np.vstack([out, P[~self._in_wall(P)]])
        return out[:n]

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        if self.start == "uniform":
            while True:
                p = self.np_random.uniform(size=2)
                far = np.linalg.norm(p - self.goal) > self.goal_radius
                if far and not self._in_wall(p[None])[0]:
                    break
            self._p = p
        else:
            self._p = self.start_position.copy()
        return self._p.copy(), {}

    def next_positions(self, P, A) -> np.ndarray:
        """The noise-free dynamics: where moves ``A`` (n, 2) take points ``P`` (n, 2)."""
        P, A = self._points(P), self._points(A, "A")
        check_same_length(P=P, A=A)
        return self._next(P, A)

    def _next(self, P: np.ndarray, A: np.ndarray) -> np.ndarray:
        new = P + self.step_size * np.clip(A, -1.0, 1.0)
        ok = np.all((new >= 0.0) & (new <= 1.0), axis=1) & ~self._in_wall(new)
        return np.where(ok[:, None], new, P)

    def at_goal(self, P) -> np.ndarray:
        """Which points ``P`` (n, 2) lie in the goal region, shape (n,)."""
        return self._at_goal(self._points(P))

    def _at_goal(self, P: np.ndarray) -> np.ndarray:
        return np.linalg.norm(P - self.goal, axis=1) <= self.goal_radius

    def step(self, action):
        a = check_array_arg(action, "action", shape=(2,))
        if self.action_noise:
            a = a + self.action_noise * self.np_random.standard_normal(2) / self.step_size
        self._p = self._next(self._p[None], a[None])[0]
        done = bool(self._at_goal(self._p[None])[0])
        return self._p.copy(), -1.0, done, False, {}

    # ------------------------------------------------------------------ the oracle
    def geodesic_distance(self, P, grid: int = 201) -> np.ndarray:
        """Max-norm length of the shortest path from each point of ``P`` (n, 2) to the goal.

        The agent's moves change each coordinate by at most ``step_size``, so the number of
        steps to the goal is this length over ``step_size``.  Dijkstra on a ``grid x grid``
        lattice of the free space with 8-neighbour edges (exact up to the lattice spacing).
        """
        import scipy.sparse as sp
        from scipy.sparse.csgraph import dijkstra

        P = self._points(P)
        # grid**2 lattice cells: the cap keeps a mistyped size from allocating gigabytes
        grid = check_int_arg(grid, "grid", low=2, high=4001)
        if self._value_cache is None or self._value_cache[0] != grid:
            xs = np.linspace(0.0, 1.0, grid)
            cells = np.stack(np.meshgrid(xs, xs, indexing="ij"), -1).reshape(-1, 2)
            free = ~self._in_wall(cells)
            index = -np.ones(len(cells), int)
            index[free] = np.arange(free.sum())
            ij = np.arange(grid * grid).reshape(grid, grid)
            rows, cols, w = [], [], []
            for dx, dy in [(1, 0), (0, 1), (1, 1), (1, -1)]:
                j0, j1 = max(0, -dy), grid - max(0, dy)
                a = ij[0 : grid - dx, j0:j1].ravel()
                b = ij[dx:grid, j0 + dy : j1 + dy].ravel()
                ok = free[a] & free[b]
                rows.append(index[a[ok]])
                cols.append(index[b[ok]])
                # a move changes each coordinate by at most step_size: path length in the
                # max-norm, so a diagonal lattice edge is as long as a straight one
                w.append(np.full(ok.sum(), 1.0 / (grid - 1)))
            G = sp.coo_matrix(
                (np.concatenate(w), (np.concatenate(rows), np.concatenate(cols))),
                shape=(free.sum(), free.sum()),
            ).tocsr()
            goal_cells = np.flatnonzero(
                free & (np.linalg.norm(cells - self.goal, axis=1) <= self.goal_radius)
            )
            dist = dijkstra(G, directed=False, indices=index[goal_cells], min_only=True)
            # a free point on a wall's edge can round to a wall cell: use the nearest free one
            from scipy.ndimage import distance_transform_edt

            _, (ni, nj) = distance_transform_edt(~free.reshape(grid, grid), return_indices=True)
            nearest = index[ij[ni, nj]]
            self._value_cache = (grid, dist, nearest)
        _, dist, nearest = self._value_cache
        i = np.clip(np.rint(P[:, 0] * (grid - 1)).astype(int), 0, grid - 1)
        j = np.clip(np.rint(P[:, 1] * (grid - 1)).astype(int), 0, grid - 1)
        return dist[nearest[i, j]]

    def optimal_value(self, P, discount: float = 1.0) -> np.ndarray:
        """Value of the shortest-path policy: ``-sum_{t<T} gamma^t``, T = steps to the goal.

        ``T = ceil(geodesic distance / step_size)``, up to the lattice spacing.
        """
        discount = check_scalar_arg(discount, "discount", low=0.0, high=1.0)
        # the tolerance keeps a whole number of steps (a sum of lattice edges) from rounding up
        T = np.ceil(self.geodesic_distance(P) / self.step_size - 1e-6)
        if discount == 1.0:
            return -T
        return -(1 - discount**T) / (1 - discount)
