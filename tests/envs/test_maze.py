"""npml/Maze-v0: gymnasium's checker, the walls, and the exact optimal value."""

import gymnasium as gym
import numpy as np
from gymnasium.utils.env_checker import check_env

import npml.envs  # noqa: F401
from npml.envs import MazeEnv


def test_maze_passes_gymnasium_checks_and_walls_block():
    env = gym.make("npml/Maze-v0")
    check_env(env.unwrapped)
    m = MazeEnv()
    p = np.array([[0.42, 0.3]])
    # moving right into the wall leaves the point where it was
    np.testing.assert_allclose(m.next_positions(p, [[1.0, 0.0]]), p)
    np.testing.assert_allclose(m.next_positions(p, [[-1.0, 0.0]]), p - [[0.05, 0.0]])
    assert env.spec.max_episode_steps == 200


def test_optimal_value_is_the_shortest_path_around_the_wall():
    m = MazeEnv()
    left, right = np.array([[0.4, 0.1]]), np.array([[0.6, 0.1]])
    # close in the plane, far along the maze: around the wall's top (y = 0.75)
    d_left = m.geodesic_distance(left)[0]
    d_right = m.geodesic_distance(right)[0]
    assert d_right < 0.25 and d_left > 1.1
    # a greedy walk on the exact value reaches the goal in about the predicted steps
    acts = np.array([[1, 0], [-1, 0], [0, 1], [0, -1], [1, 1], [1, -1], [-1, 1], [-1, -1]], float)
    s, taken = left[0], 0
    while taken < 200 and not m.at_goal(s[None])[0]:
        nxt = m.next_positions(np.repeat(s[None], len(acts), 0), acts)
        s = nxt[np.argmin(m.geodesic_distance(nxt))]
        taken += 1
    assert m.at_goal(s[None])[0]
    assert abs(taken - (-m.optimal_value(left)[0])) <= 3


def test_optimal_value_matches_breadth_first_search_on_the_true_dynamics(rng):
    """Exact value iteration (BFS: unit costs, deterministic moves) on the env's own step."""
    m = MazeEnv()
    acts = np.array([[i, j] for i in (-1, 0, 1) for j in (-1, 0, 1) if i or j], float)
    for start in m.sample_free(6, rng):
        key = lambda p: tuple(np.rint(p / 1e-9).astype(np.int64))  # noqa: E731
        frontier, seen, steps = start[None], {key(start)}, 0
        while not m.at_goal(frontier).any():
            nxt = m.next_positions(np.repeat(frontier, 8, 0), np.tile(acts, (len(frontier), 1)))
            new = []
            for p in nxt:
                if key(p) not in seen:
                    seen.add(key(p))
                    new.append(p)
            frontier, steps = np.array(new), steps + 1
            assert steps < 100
        # the start's lattice can be off the goal's by up to one step of the oracle's grid
        assert abs(steps + m.optimal_value(start[None])[0]) <= 1, (start, steps)
