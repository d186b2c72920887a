"""Kernel LSTD: recursion against batch solves and the exact LQR value function."""

import pickle

import numpy as np
import pytest
from sklearn.gaussian_process.kernels import RBF

from npml.rl import KernelLSTD, KernelRLSTD, LinearQuadraticTask, batch_lstd

K_GAIN = np.array([[-1.0, -1.5]])


def _data(rng, n_episodes=20, horizon=50, action_std=0.1, **kw):
    task = LinearQuadraticTask(**kw)
    S, _, R, S_next = task.rollouts(
        K_GAIN, n_episodes=n_episodes, horizon=horizon, action_std=action_std, random_state=rng
    )
    return task, S, R, S_next


def test_lqr_value_satisfies_the_bellman_equation(rng):
    task = LinearQuadraticTask()
    s = rng.normal(size=(5, 2))
    # Monte-Carlo check of V(s) = E[r + gamma V(s')] at a few states
    for x in s:
        a = K_GAIN @ x + 0.2 * rng.standard_normal((20000, 1))
        r = -(x @ task.Q @ x + (a @ task.R * a).sum(1))
        nxt = (task.A @ x)[None] + a @ task.B.T + task.noise_std * rng.standard_normal((20000, 2))
        rhs = np.mean(r + task.discount * task.value(nxt, K_GAIN, 0.2))
        assert abs(task.value(x[None], K_GAIN, 0.2)[0] - rhs) < 0.02 * abs(rhs) + 0.02
    with pytest.raises(ValueError, match="unstable"):
        task.value_matrix(np.array([[5.0, 5.0]]))


def test_fixed_dictionary_recursion_equals_batch_lstd(rng):
    _, S, R, S_next = _data(rng, n_episodes=5, horizon=40)
    basis = S[::10]
    kernel = RBF(0.7)
    terminal = np.zeros(len(S), bool)
    terminal[39::40] = True  # episode ends
    model = KernelLSTD(kernel, discount=0.9, basis=basis, regularization=1e-3)
    for s in range(0, len(S), 37):  # uneven batches
        model.partial_fit(S[s : s + 37], R[s : s + 37], S_next[s : s + 37], terminal[s : s + 37])
    w = batch_lstd(
        kernel, basis, S, R, S_next, discount=0.9, terminal=terminal, regularization=1e-3
    )
    np.testing.assert_allclose(model.weights_, w, rtol=1e-7, atol=1e-8 * np.abs(w).max())


def _reference_growing(kernel, S, R, S_next, discount, threshold, cap):
    """Slow reference: accumulate the bordered A and b explicitly, invert at the end."""
    D, A, b = [], np.zeros((0, 0)), np.zeros(0)
    for s, r, s2 in zip(S, R, S_next, strict=True):
        if D:
            u = kernel(s[None], np.array(D))[0]
            u2 = kernel(s2[None], np.array(D))[0]
            Kd = kernel(np.array(D))
            delta = kernel(s[None])[0, 0] - u @ np.linalg.solve(Kd, u)
        else:
            u = u2 = np.zeros(0)
            delta = np.inf
        v = u - discount * u2
        if delta > threshold and len(D) < cap:
            us = kernel(s[None])[0, 0]
            vs = us - discount * kernel(s[None], s2[None])[0, 0]
            m = len(D)
            A2 = np.zeros((m + 1, m + 1))
            A2[:m, :m] = A + np.outer(u, v)
            A2[:m, m] = u * vs
            A2[m, :m] = us * v
            A2[m, m] = us * vs
            A, b = A2, np.append(b + u * r, us * r)
            D.append(s)
        else:
            A = A + np.outer(u, v)
            b = b + u * r
    return np.array(D), A, b


def test_growing_dictionary_follows_eqs_10_and_11(rng):
    _, S, R, S_next = _data(rng, n_episodes=3, horizon=60)
    kernel = RBF(0.5)
    model = KernelLSTD(kernel, discount=0.9, ald_threshold=0.002, max_basis=12).fit(S, R, S_next)
    D, A, b = _reference_growing(kernel, S, R, S_next, 0.9, 0.002, 12)
    assert model.n_basis_ == len(D) == 12  # capacity reached: rank-one updates afterwards
    np.testing.assert_array_equal(model.basis_, D)
    np.testing.assert_allclose(model.C_ @ A, np.eye(len(D)), atol=1e-6)
    np.testing.assert_allclose(
        model.weights_, np.linalg.solve(A, b), rtol=1e-6, atol=1e-8 * np.abs(model.weights_).max()
    )


def test_value_of_a_linear_policy_matches_the_exact_lqr_value(rng):
    task, S, R, S_next = _data(rng, n_episodes=60, horizon=60)
    grid = rng.normal(scale=0.7, size=(300, 2))
    exact = task.value(grid, K_GAIN, action_std=0.1)
    online = KernelLSTD(RBF(1.0), discount=task.discount, ald_threshold=1e-3, max_basis=200).fit(
        S, R, S_next
    )
    # exact LSTD on the dictionary that ALD chose: close to the true value function
    fixed = KernelLSTD(RBF(1.0), discount=task.discount, basis=online.basis_).fit(S, R, S_next)
    err = fixed.predict(grid) - exact
    assert np.sqrt(np.mean(err**2)) < 0.25 * np.std(exact)
    # the one-pass recursion of eqs. (10)-(11) forgets earlier transitions' features on new
    # dictionary elements: less accurate, but it must still follow the value's shape
    assert np.corrcoef(online.predict(grid), exact)[0, 1] > 0.6


def test_partial_fit_is_atomic_and_models_pickle(rng):
    _, S, R, S_next = _data(rng, n_episodes=2, horizon=30)
    model = KernelLSTD(RBF(0.5), discount=0.9).fit(S, R, S_next)
    before = model.predict(S[:10])
    with pytest.raises(ValueError, match="same number of transitions"):
        model.partial_fit(S[:5], R[:4], S_next[:5])
    with pytest.raises(ValueError, match="NaN"):
        model.partial_fit(np.full((3, 2), np.nan), R[:3], S_next[:3])
    with pytest.raises(ValueError, match="features"):
        model.partial_fit(S[:3, :1], R[:3], S_next[:3, :1])
    np.testing.assert_array_equal(model.predict(S[:10]), before)
    again = pickle.loads(pickle.dumps(model))
    np.testing.assert_array_equal(again.predict(S[:10]), before)
    again.partial_fit(S[:5], R[:5], S_next[:5])
    model.partial_fit(S[:5], R[:5], S_next[:5])
    np.testing.assert_array_equal(again.predict(S[:10]), model.predict(S[:10]))


def test_bad_parameters_and_unfitted_model():
    from sklearn.exceptions import NotFittedError

    S = np.zeros((3, 2))
    for kw, msg in [
        ({"discount": 1.0}, "discount"),
        ({"max_basis": 0}, "max_basis"),
        ({"ald_threshold": -1}, "ald_threshold"),
        ({"kernel": "rbf"}, "kernel"),
    ]:
        with pytest.raises(ValueError, match=msg):
            KernelLSTD(**kw).fit(S, np.zeros(3), S)
    with pytest.raises(NotFittedError):
        KernelLSTD().predict(S)
    with pytest.raises(ValueError, match="S is empty"):
        KernelLSTD().fit(np.zeros((0, 2)), np.zeros(0), np.zeros((0, 2)))
    with pytest.raises(ValueError, match="terminal must hold booleans"):
        KernelLSTD().fit(S, np.zeros(3), S, terminal=["no", "yes", "no"])
    with pytest.raises(ValueError, match="R contains NaN"):
        KernelLSTD().fit(S, [0.0, np.nan, 0.0], S)
    # a huge capacity allocates nothing up front: buffers grow with the dictionary
    big = KernelLSTD(max_basis=10**6).fit(S + np.arange(3)[:, None], np.zeros(3), S)
    assert big._state["C"].shape[0] <= 64


def test_deleting_a_dictionary_state_is_exact(rng):
    _, S, R, S_next = _data(rng, n_episodes=4, horizon=50)
    kernel = RBF(0.5)
    model = KernelLSTD(kernel, discount=0.9, ald_threshold=1e-3, max_basis=15).fit(S, R, S_next)
    st = {k: (v.copy() if isinstance(v, np.ndarray) else v) for k, v in model._state.items()}
    m = st["m"]
    A = np.linalg.inv(st["C"][:m, :m])
    b = st["b"][:m].copy()
    np.testing.assert_allclose(
        st["C"][:m, :m] @ b, st["w"][:m], rtol=1e-6, atol=1e-9 * np.abs(st["w"][:m]).max()
    )
    KernelLSTD._delete(st, 4)
    keep = np.r_[0:4, 5:m]
    np.testing.assert_allclose(
        st["C"][: m - 1, : m - 1] @ A[np.ix_(keep, keep)], np.eye(m - 1), atol=1e-6
    )
    Kd = kernel(model.basis_[keep])
    np.testing.assert_allclose(st["Kinv"][: m - 1, : m - 1] @ Kd, np.eye(m - 1), atol=1e-6)
    np.testing.assert_allclose(
        st["w"][: m - 1],
        np.linalg.solve(A[np.ix_(keep, keep)], b[keep]),
        rtol=1e-6,
        atol=1e-9 * np.abs(b).max(),
    )
    with pytest.raises(ValueError, match="replacement"):
        KernelLSTD(replacement="random").fit(S, R, S_next)


def _steep_stream(rng, n=3000):
    """1-D states, discount 0: V = r, flat except for a steep step near s = 0.8."""
    S = rng.uniform(0, 1, size=(n, 1))
    R = np.tanh((S[:, 0] - 0.8) / 0.03)
    return S, R, S.copy()


@pytest.mark.parametrize("learner", [KernelLSTD, KernelRLSTD])
@pytest.mark.parametrize("graph", ["knn", "esig"])
def test_laplacian_rules_move_the_dictionary_to_where_the_value_is_steep(learner, graph, rng):
    S, R, Sn = _steep_stream(rng)
    kw = {
        "kernel": RBF(0.05),
        "discount": 0.0,
        "ald_threshold": 1e-3,
        "max_basis": 12,
        "graph": graph,
        "graph_neighbors": 3 if graph == "knn" else 1,
    }
    first = learner(**kw).fit(S, R, Sn)
    swapped = learner(replacement="laplacian", **kw).fit(S, R, Sn)

    def near_step(model):
        return int(np.sum(np.abs(model.basis_[:, 0] - 0.8) < 0.1))

    # ALD alone keeps the first novel states, spread over [0, 1]; the Laplacian importance
    # is largest where neighbouring values differ: at the step
    assert near_step(swapped) > near_step(first)
    # the admission test is the same criterion, as a gate: checked against the formula
    st = swapped._state
    x = np.array([0.79])
    u = RBF(0.05)(x[None], swapped.basis_)[0]
    mu, mu_x = swapped._importance(st, x, u)
    from npml.rl import proximity_graph

    P = np.vstack([swapped.basis_, x[None]])
    adj = proximity_graph(P, graph, kw["graph_neighbors"])
    f = RBF(0.05)(P, swapped.basis_) @ swapped.weights_
    brute = (np.where(adj, RBF(0.05)(P), 0.0) * (f[:, None] - f[None, :]) ** 2).sum(1)
    np.testing.assert_allclose(np.r_[mu, mu_x], brute, rtol=1e-8, atol=1e-12)
    gate = learner(admission="laplacian", admission_quantile=0.5, **kw)
    assert gate._admit(st, x, u) == (mu_x >= np.quantile(mu, 0.5))
    # (whether that makes the value more precise is measured, not assumed: npml reproduce
    # rl/laplacian-sparsification; fewer states are then left for the flat regions)


def test_rlstd_equals_batch_lstd_on_its_own_features(rng):
    """The recursion is exact for the features it stores (ALD coordinates, zero-padded)."""
    _, S, R, S_next = _data(rng, n_episodes=3, horizon=60)
    kernel = RBF(0.5)
    model = KernelRLSTD(
        kernel, discount=0.9, ald_threshold=0.01, max_basis=30, regularization=1e-3
    ).fit(S, R, S_next)
    # replay: the dictionary as it grew, and each transition's features at its time
    D, feats = [], []
    for s, s2 in zip(S, S_next, strict=True):
        for x in (s, s2):
            if not D:
                D.append(x)
                continue
            Kd = kernel(np.array(D))
            k = kernel(x[None], np.array(D))[0]
            if kernel(x[None])[0, 0] - k @ np.linalg.solve(Kd, k) > 0.01 and len(D) < 30:
                D.append(x)
        Dm = np.array(D)
        Kinv = np.linalg.inv(kernel(Dm))
        feats.append((Kinv @ kernel(s[None], Dm)[0], Kinv @ kernel(s2[None], Dm)[0]))
    m = len(D)
    assert m == model.n_basis_
    A = 1e-3 * np.eye(m)
    b = np.zeros(m)
    for (a, a2), r in zip(feats, R, strict=True):
        a = np.r_[a, np.zeros(m - a.size)]
        a2 = np.r_[a2, np.zeros(m - a2.size)]
        A += np.outer(a, a - 0.9 * a2)
        b += a * r
    theta = np.linalg.solve(A, b)
    np.testing.assert_allclose(model.theta_, theta, rtol=1e-5, atol=1e-6 * np.abs(theta).max())


def test_rlstd_approaches_batch_lstd_as_the_ald_threshold_shrinks(rng):
    task, S, R, S_next = _data(rng, n_episodes=40, horizon=60)
    grid = rng.normal(scale=0.7, size=(300, 2))
    kernel = RBF(1.0)
    gaps = []
    for thr in (0.1, 0.01, 1e-3):
        model = KernelRLSTD(kernel, discount=task.discount, ald_threshold=thr).fit(S, R, S_next)
        w = batch_lstd(
            kernel, model.basis_, S, R, S_next, discount=task.discount, regularization=1e-6
        )
        batch = kernel(grid, model.basis_) @ w
        gaps.append(np.sqrt(np.mean((model.predict(grid) - batch) ** 2)) / np.std(batch))
    assert gaps[-1] < gaps[0] and gaps[-1] < 0.25  # the rest: the ridges differ
    # and it beats the printed recursion of eqs. (10)-(11) on the exact value
    exact = task.value(grid, K_GAIN, action_std=0.1)
    printed = KernelLSTD(kernel, discount=task.discount, ald_threshold=1e-3).fit(S, R, S_next)
    ours = KernelRLSTD(kernel, discount=task.discount, ald_threshold=1e-3).fit(S, R, S_next)
    assert np.sqrt(np.mean((ours.predict(grid) - exact) ** 2)) < 0.5 * np.sqrt(
        np.mean((printed.predict(grid) - exact) ** 2)
    )


def test_transitions_input_clone_and_repr(rng):
    from sklearn.base import clone

    from npml.rl import Transitions

    _, S, R, S_next = _data(rng, n_episodes=2, horizon=30)
    t = Transitions.from_arrays(S, np.zeros((len(S), 1)), R, S_next, episode_length=30)
    a = KernelRLSTD(RBF(0.5), discount=0.9).fit(t)
    b = KernelRLSTD(RBF(0.5), discount=0.9).fit(S, R, S_next)  # truncation still bootstraps
    np.testing.assert_allclose(a.predict(S[:5]), b.predict(S[:5]))
    c = clone(KernelLSTD(RBF(0.5), max_basis=7))
    assert c.get_params()["max_basis"] == 7 and "max_basis=7" in repr(c)


def test_proximity_graphs_against_brute_force(rng):
    from npml.rl import proximity_graph

    X = rng.normal(size=(40, 2))
    D = np.linalg.norm(X[:, None] - X[None], axis=-1)
    np.fill_diagonal(D, np.inf)
    r = D.min(1)
    sig = proximity_graph(X, "esig", 1)
    brute = D <= r[:, None] + r[None, :]
    np.fill_diagonal(brute, False)
    np.testing.assert_array_equal(sig, brute)
    knn = proximity_graph(X, "knn", 1)
    assert np.all(sig[knn])  # the nearest-neighbour graph is inside the SIG
    assert np.array_equal(sig, sig.T) and np.array_equal(knn, knn.T)
