"""Shortest-path GP: graph distances, the out-of-sample rule, and the wall it sees."""

import pickle

import numpy as np
import pytest

from npml.rl import ShortestPathGPRegressor


def test_paths_on_a_line_are_the_distances_along_it(rng):
    x = np.sort(rng.uniform(0, 1, 50))
    gp = ShortestPathGPRegressor(epsilon=0.2).fit(x[:, None], np.sin(x))
    assert gp.n_components_ == 1
    np.testing.assert_allclose(gp.paths_, np.abs(x[:, None] - x[None, :]), atol=1e-12)
    # a new point joins the graph like a training point: on a line, the distance along it
    np.testing.assert_allclose(gp._cross_paths(np.array([[0.5]]))[0], np.abs(0.5 - x), atol=1e-12)
    # beyond epsilon of every node: the report's rule (1), through the nearest node alone
    far = gp._cross_paths(np.array([[2.0]]))[0]
    np.testing.assert_allclose(far, (2.0 - x[-1]) + gp.paths_[-1], atol=1e-12)
    sq = ShortestPathGPRegressor(epsilon=0.2, edge_weight="squared").fit(x[:, None], x)
    step = np.diff(x) ** 2
    assert np.isclose(sq.paths_[0, -1], step.sum())  # consecutive hops are the shortest


def test_components_do_not_share_information():
    X = np.r_[np.linspace(0, 1, 20), np.linspace(5, 6, 20)][:, None]
    y = np.r_[np.ones(20), -np.ones(20)]
    gp = ShortestPathGPRegressor(epsilon=0.2, length_scale=5.0).fit(X, y)
    assert gp.n_components_ == 2
    assert np.all(np.isinf(gp.paths_[:20, 20:]))
    mean, std = gp.predict(np.array([[0.5], [5.5]]), return_std=True)
    assert mean[0] > 0.9 and mean[1] < -0.9 and np.all(std >= 0)


def test_the_graph_kernel_follows_a_function_along_a_spiral():
    t = np.linspace(0, 4 * np.pi, 300)
    X = np.c_[t * np.cos(t), t * np.sin(t)] / 10
    y = np.sin(2 * t)  # smooth along the curve
    train, test = np.arange(0, 300, 2), np.arange(1, 300, 2)
    ours = ShortestPathGPRegressor(epsilon=0.15, length_scale=0.2).fit(X[train], y[train])
    assert ours.n_components_ == 1
    assert np.sqrt(np.mean((ours.predict(X[test]) - y[test]) ** 2)) < 0.1


def test_psd_projection_and_persistence(rng):
    X = rng.uniform(size=(80, 2))
    gp = ShortestPathGPRegressor(epsilon=0.3, length_scale=0.2).fit(X, X[:, 0])
    assert gp.psd_correction_ >= 0.0
    again = pickle.loads(pickle.dumps(gp))
    np.testing.assert_array_equal(again.predict(X[:5]), gp.predict(X[:5]))
    with pytest.raises(ValueError, match="edge_weight"):
        ShortestPathGPRegressor(edge_weight="cubic").fit(X, X[:, 0])


# ----------------------------------------------------------------- §2.3 on line
def _oracle_paths(graph):
    """All-pairs shortest paths of the graph's edges, recomputed from scratch (scipy)."""
    import scipy.sparse as sp
    from scipy.sparse.csgraph import shortest_path

    m = graph.n_nodes_
    e = np.array(sorted(graph._edges))
    w = np.linalg.norm(graph.nodes_[e[:, 0]] - graph.nodes_[e[:, 1]], axis=1)
    G = sp.coo_matrix((w, (e[:, 0], e[:, 1])), shape=(m, m)).tocsr()
    return shortest_path(G, directed=False)


def test_the_incremental_paths_equal_dijkstra_on_a_long_correlated_stream(rng):
    from npml.rl import OnlineShortestPathGraph

    # a random walk (a robot's trajectory), in three batches, with temporal edges
    walk = np.cumsum(rng.normal(scale=0.03, size=(1500, 2)), axis=0)
    g = OnlineShortestPathGraph(0.08, node_spacing=0.04, temporal_edges=True)
    for part in np.array_split(walk, 3):
        g.partial_fit(part)
    assert g.n_nodes_ > 50 and g.n_edges_ == len(g._edges)
    np.testing.assert_allclose(g.paths_, _oracle_paths(g), atol=1e-9)
    # every node is within node_spacing of ... itself; every state within it of a node
    d = np.linalg.norm(walk[:, None] - g.nodes_[None], axis=2).min(1)
    assert d.max() <= 0.04 + 1e-12


def test_temporal_edges_join_what_epsilon_alone_leaves_apart():
    from npml.rl import OnlineShortestPathGraph

    steps = np.array([[0.0, 0.0], [0.2, 0.0], [0.4, 0.0]])  # consecutive, 0.2 > epsilon
    with_t = OnlineShortestPathGraph(0.1, node_spacing=0.01).partial_fit(steps)
    without = OnlineShortestPathGraph(0.1, node_spacing=0.01, temporal_edges=False).partial_fit(
        steps
    )
    np.testing.assert_allclose(with_t.paths_[0], [0.0, 0.2, 0.4])
    assert np.all(np.isinf(without.paths_[0, 1:]))
    # separate episodes are not joined in time
    split = OnlineShortestPathGraph(0.1, node_spacing=0.01).partial_fit(steps, episode=[0, 1, 1])
    assert np.isinf(split.paths_[0, 1]) and np.isclose(split.paths_[1, 2], 0.2)


def test_the_two_new_point_rules_against_their_formulas(rng):
    from npml.rl import OnlineShortestPathGraph

    X = rng.uniform(size=(300, 2))
    g = OnlineShortestPathGraph(0.15, node_spacing=0.05, rule="nearest").partial_fit(X)
    Q = rng.uniform(size=(20, 2))
    D = np.linalg.norm(Q[:, None] - g.nodes_[None], axis=2)
    i = D.argmin(1)
    # rule (1): through the nearest node
    np.testing.assert_allclose(g.path_lengths(Q), D[np.arange(20), i][:, None] + g.paths_[i])
    # rule (2): kernel-weighted (normalised) mean over the 8 nearest nodes within 2 epsilon
    g.set_params(rule="kernel")
    order = np.argsort(D, axis=1)[:, :8]
    want = np.empty((20, g.n_nodes_))
    for q in range(20):
        d = D[q, order[q]]
        w = np.exp(-0.5 * (d / 0.15) ** 2) * ((d <= 0.3) | (np.arange(8) == 0))
        w /= w.sum()
        want[q] = w @ (g.paths_[order[q]] + d[:, None])
    np.testing.assert_allclose(g.path_lengths(Q), want, rtol=1e-10)
    F = g.set_params(normalize=True).transform(Q)
    np.testing.assert_allclose(F.sum(1), 1.0)


def test_kernel_based_q_iteration_is_exact_value_iteration_on_tabular_features():
    """One-hot features of a deterministic chain: the averager is exact Q-iteration."""
    from npml.rl import KernelBasedQIteration, Transitions

    n, gamma = 8, 0.9  # states 0..7 on a line, goal 7; actions -1, +1 (walls at the ends)
    S, A, R, Sn, T = [], [], [], [], []
    for s in range(n - 1):
        for a in (-1, 1):
            s2 = min(max(s + a, 0), n - 1)
            S.append([s]), A.append([a]), R.append(-1.0), Sn.append([s2]), T.append(s2 == n - 1)
    data = Transitions.from_arrays(
        np.array(S, float), np.array(A, float), R, np.array(Sn, float), terminated=T
    )

    def onehot(X):
        return np.eye(n)[np.rint(X[:, 0]).astype(int)]

    model = KernelBasedQIteration(onehot, [[-1.0], [1.0]], discount=gamma, tol=1e-12).fit(data)
    steps = (n - 1) - np.arange(n - 1)  # steps to the goal
    v_exact = -(1 - gamma**steps) / (1 - gamma)
    np.testing.assert_allclose(model.value(np.arange(n - 1.0)[:, None]), v_exact, atol=1e-9)
    assert np.all(model.predict(np.arange(n - 1.0)[:, None]) == 1.0)  # always right
    # a contraction: the fixed point does not depend on the start
    again = KernelBasedQIteration(
        onehot, [[-1.0], [1.0]], discount=gamma, tol=1e-12, prior_value=-50
    ).fit(data)
    seen = model.coverage_ > 0  # the goal has no outgoing transitions: its weight stays prior
    assert seen.sum() == 2 * (n - 1)
    np.testing.assert_allclose(again.weights_[seen], model.weights_[seen], atol=1e-8)
    assert np.all(again.weights_[~seen] == -50)


def test_value_learners_follow_the_parameter_conventions(rng):
    import pickle

    from sklearn.base import clone

    from npml.rl import (
        KernelBasedQIteration,
        LeastSquaresPolicyIteration,
        OnlineShortestPathGraph,
        Transitions,
    )

    S = rng.uniform(size=(300, 2))
    A = rng.choice([-1.0, 1.0], size=(300, 1))
    Sn = np.clip(S + 0.05 * np.c_[A, np.zeros(300)], 0, 1)
    data = Transitions.from_arrays(S, A, -np.ones(300), Sn)
    graph = OnlineShortestPathGraph(0.1, node_spacing=0.05, normalize=True).partial_fit(S)
    for cls in (KernelBasedQIteration, LeastSquaresPolicyIteration):
        model = cls(graph, [[-1.0], [1.0]], discount=0.9)
        assert "discount=0.9" in repr(model)
        twin = clone(model)
        assert twin.get_params()["discount"] == 0.9 and not hasattr(twin, "weights_")
        model.fit(data)
        again = pickle.loads(pickle.dumps(model))
        np.testing.assert_array_equal(again.q_values(S[:5]), model.q_values(S[:5]))
        before = model.q_values(S[:5])
        with pytest.raises(ValueError):  # a failed fit leaves the model as it was
            model.set_params(discount=2.0).fit(data)
        np.testing.assert_array_equal(model.q_values(S[:5]), before)
