"""GP regression with a shortest-path (manifold) kernel (report §2.3, eqs. 5-6).

Value functions are discontinuous across obstacles: two states on either side of a wall are
close in Euclidean distance but far for the agent.  The report replaces the Euclidean
distance in a Gaussian kernel by the shortest-path distance along a neighbourhood graph of
the visited states,

    k_sp(x, x') = A exp(-SP(x, x')^2 / (2 l^2)),                                  (eq. 5)

with edges between training states closer than ``epsilon`` (eq. 6), weighted by their
distance (``edge_weight="distance"``, a geodesic estimate as in Isomap) or by its square (the
report's eq. 6 as printed, ``"squared"``).  A new point x* joins the graph like a training
state: ``SP(x*, x_j) = min_i d(x*, x_i) + P_ij`` over its (up to 8 nearest) nodes within
epsilon — the report's rule (1) uses the nearest node alone, which overestimates the path
to nodes behind x*, and is what remains when no node lies within epsilon.  Points in
different graph components get zero covariance.

A Gaussian of a graph distance is not positive semi-definite in general, so the diagonal of
the training kernel matrix is raised by its most negative eigenvalue (``psd_correction_``)
on top of the noise ``alpha`` — extra noise, consistent with the cross-covariances used in
prediction (projecting K on the PSD cone instead was measured far worse: the projected K no
longer matches k(x*, X)).  On 2-D data the correction is of the order of the amplitude
itself, which is the price of this kernel (see ``npml reproduce rl/manifold-maze``).
"""

from __future__ import annotations

from numbers import Integral, Real
from typing import ClassVar

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import shortest_path
from scipy.spatial import cKDTree
from sklearn.base import BaseEstimator, RegressorMixin
from sklearn.exceptions import NotFittedError
from sklearn.utils.validation import check_is_fitted, validate_data

from ..utils import check_array_arg
from ..utils._sklearn_compat import Interval, StrOptions
from ._base import ParamsMixin

__all__ = ["OnlineShortestPathGraph", "ShortestPathGPRegressor"]

#: Nearest graph nodes a new point may attach to (those within epsilon).
_ATTACH = 8


class ShortestPathGPRegressor(RegressorMixin, BaseEstimator):
    """GP regression whose kernel measures distance along the data's epsilon-graph.

    Parameters
    ----------
    epsilon : float, default=0.1
        Neighbourhood radius of the graph (eq. 6), in input units.
    length_scale : float, default=0.3
        ``l`` of eq. (5), in units of path length.
    amplitude : float, default=1.0
        ``A`` of eq. (5).
    alpha : float, default=1e-2
        Noise variance added to the kernel matrix's diagonal.
    edge_weight : {"distance", "squared"}, default="distance"
        Edge length: Euclidean distance, or its square as printed in eq. (6).

    Attributes
    ----------
    X_train_ : ndarray of shape (n_samples, n_features)
    paths_ : ndarray of shape (n_samples, n_samples)
        Shortest-path lengths between training points (inf across components).
    n_components_ : int
        Connected components of the graph.
    psd_correction_ : float
        Magnitude of the most negative eigenvalue of the kernel matrix, added to its
        diagonal (0 if it was PSD).
    dual_coef_ : ndarray of shape (n_samples,)
    n_features_in_ : int

    Examples
    --------
    >>> import numpy as np
    >>> from npml.rl import ShortestPathGPRegressor
    >>> t = np.linspace(0, 3 * np.pi, 200)
    >>> X = np.c_[t * np.cos(t), t * np.sin(t)] / 10       # a spiral
    >>> gp = ShortestPathGPRegressor(epsilon=0.1, length_scale=0.3).fit(X, np.sin(t))
    >>> bool(np.abs(gp.predict(X) - np.sin(t)).max() < 0.15)
    True
    """

    _parameter_constraints: ClassVar[dict] = {
        "epsilon": [Interval(Real, 0, None, closed="neither")],
        "length_scale": [Interval(Real, 0, None, closed="neither")],
        "amplitude": [Interval(Real, 0, None, closed="neither")],
        "alpha": [Interval(Real, 0, None, closed="neither")],
        "edge_weight": [StrOptions({"distance", "squared"})],
    }

    def __init__(
        self, epsilon=0.1, length_scale=0.3, amplitude=1.0, alpha=1e-2, edge_weight="distance"
    ):
        self.epsilon = epsilon
        self.length_scale = length_scale
        self.amplitude = amplitude
        self.alpha = alpha
        self.edge_weight = edge_weight

    def _edge(self, d: np.ndarray) -> np.ndarray:
        return d**2 if self.edge_weight == "squared" else d

    def _kernel(self, paths: np.ndarray) -> np.ndarray:
        with np.errstate(over="ignore"):
            return self.amplitude * np.exp(-0.5 * (paths / self.length_scale) ** 2)

    def fit(self, X, y):
        """Build the epsilon-graph of X, its shortest paths, and the GP on them.

        Parameters
        ----------
        X : array-like of shape (n_samples, n_features)
        y : array-like of shape (n_samples,)

        Returns
        -------
        self
        """
        self._validate_params()
        X, y = validate_data(self, X, y, y_numeric=True)
        y = y.astype(float)
        n = X.shape[0]
        tree = cKDTree(X)
        pairs = tree.query_pairs(self.epsilon, output_type="ndarray")
        d = np.linalg.norm(X[pairs[:, 0]] - X[pairs[:, 1]], axis=1) if len(pairs) else np.zeros(0)
        # a tiny floor keeps duplicate points connected (a zero entry is "no edge" in csgraph)
        w = np.maximum(self._edge(d), 1e-12)
        G = (
            sp.coo_matrix((w, (pairs[:, 0], pairs[:, 1])), shape=(n, n))
            if len(pairs)
            else (sp.coo_matrix((n, n)))
        )
        self.paths_ = shortest_path(G.tocsr(), method="D", directed=False)
        self.n_components_ = int(sp.csgraph.connected_components(G, directed=False)[0])
        K = self._kernel(self.paths_)
        self.psd_correction_ = max(0.0, -float(np.linalg.eigvalsh(K)[0]))
        K[np.diag_indices_from(K)] += self.alpha + self.psd_correction_
        self._y_mean = float(y.mean())
        self._L = np.linalg.cholesky(K)
        self.dual_coef_ = np.linalg.solve(self._L.T, np.linalg.solve(self._L, y - self._y_mean))
        self.X_train_ = X
        self._tree = tree
        return self

    def _cross_paths(self, X: np.ndarray) -> np.ndarray:
        """SP(x*, x_j) = min_i d(x*, x_i) + P_ij over the graph nodes x_i within epsilon.

        This is the shortest path once x* joins the graph by the rule of eq. (6); with no node
        within epsilon it is the report's rule (1), through the nearest node alone.
        """
        k = min(_ATTACH, self.X_train_.shape[0])
        dist, idx = self._tree.query(X, k=k)
        dist, idx = dist.reshape(len(X), k), idx.reshape(len(X), k)
        out = self._edge(dist[:, :1]) + self.paths_[idx[:, 0]]
        for j in range(1, k):
            near = dist[:, j] <= self.epsilon
            if not near.any():
                break
            cand = self._edge(dist[near, j : j + 1]) + self.paths_[idx[near, j]]
            out[near] = np.minimum(out[near], cand)
        return out

    def predict(self, X, return_std=False):
        """Posterior mean (and standard deviation) at X.

        Parameters
        ----------
        X : array-like of shape (n_samples, n_features)
        return_std : bool, default=False

        Returns
        -------
        mean : ndarray of shape (n_samples,)
        std : ndarray of shape (n_samples,), only with ``return_std=True``
        """
        check_is_fitted(self)
        X = validate_data(self, X, reset=False)
        Ks = self._kernel(self._cross_paths(X))
        mean = self._y_mean + Ks @ self.dual_coef_
        if not return_std:
            return mean
        v = np.linalg.solve(self._L, Ks.T)
        var = np.maximum(self.amplitude - (v**2).sum(0), 0.0)
        return mean, np.sqrt(var)


class OnlineShortestPathGraph(ParamsMixin):
    """§2.3 on line: the epsilon-graph of the visited states, grown with the data.

    States arrive in time order (:meth:`partial_fit` with :class:`~npml.rl.Transitions` or
    consecutive states).  A state farther than ``node_spacing`` from every node becomes a
    node; otherwise it is represented by its nearest node.  Edges join nodes closer than
    ``epsilon`` (eq. 6) and, with ``temporal_edges=True``, the nodes of consecutive states of
    an episode (the agent moved between them, so they are connected however far apart).
    All-pairs shortest paths ``paths_`` are kept up to date incrementally: O(m^2) per new
    node or edge for m nodes.

    A state x* outside the graph reaches node j by the report's rules:

    * ``rule="nearest"`` (1): ``SP(x*, x_j) = d(x*, x_i) + P_ij`` through the nearest node
      ``x_i`` (``d`` the edge length: distance, or its square as printed);
    * ``rule="kernel"`` (2): ``SP(x*, x_j) = sum_i k(x*, x_i) P_ij`` with ``k`` a Gaussian of
      width ``epsilon`` over the nodes within ``2 epsilon`` — npml normalises the weights to
      sum to one (the printed sum is not a distance otherwise) and adds ``d(x*, x_i)``
      averaged the same way.

    :meth:`transform` gives the features ``exp(-SP(x, x_j)^2 / (2 length_scale^2))``
    (eq. 5) over the nodes, for value learners (LSTD, LSPI) that need no PSD kernel; with
    ``normalize=True`` divided by their sum (a normalised RBF network: every state's
    features sum to one, so least-squares policy iteration stays stable where raw,
    overlapping features make it oscillate).

    Parameters
    ----------
    epsilon : float, default=0.08
    node_spacing : float, default=0.04
    length_scale : float, default=0.2
    edge_weight : {"distance", "squared"}, default="distance"
    temporal_edges : bool, default=True
    rule : {"nearest", "kernel"}, default="nearest"
    max_nodes : int, default=2000
    normalize : bool, default=False
        Features divided by their sum in :meth:`transform`.

    Attributes
    ----------
    nodes_ : ndarray of shape (n_nodes_, n_features)
    paths_ : ndarray of shape (n_nodes_, n_nodes_)
        Shortest-path lengths (inf between components).
    n_nodes_ : int
    n_edges_ : int
    """

    _parameter_constraints: ClassVar[dict] = {
        "epsilon": [Interval(Real, 0, None, closed="neither")],
        "node_spacing": [Interval(Real, 0, None, closed="left")],
        "length_scale": [Interval(Real, 0, None, closed="neither")],
        "edge_weight": [StrOptions({"distance", "squared"})],
        "temporal_edges": ["boolean"],
        "rule": [StrOptions({"nearest", "kernel"})],
        "max_nodes": [Interval(Integral, 1, None, closed="left")],
        "normalize": ["boolean"],
    }

    def __init__(
        self,
        epsilon=0.08,
        *,
        node_spacing=0.04,
        length_scale=0.2,
        edge_weight="distance",
        temporal_edges=True,
        rule="nearest",
        max_nodes=2000,
        normalize=False,
    ):
        self.epsilon = epsilon
        self.node_spacing = node_spacing
        self.length_scale = length_scale
        self.edge_weight = edge_weight
        self.temporal_edges = temporal_edges
        self.rule = rule
        self.max_nodes = max_nodes
        self.normalize = normalize

    def _edge(self, d):
        return d**2 if self.edge_weight == "squared" else d

    def _add_node(self, x) -> int:
        m = self._m
        if m == self._P.shape[0]:
            size = min(2 * m, int(self.max_nodes))
            P = np.full((size, size), np.inf)
            P[:m, :m] = self._P[:m, :m]
            self._P = P
            self._X = np.vstack([self._X, np.zeros((size - m, self._X.shape[1]))])
        self._X[m] = x
        self._P[m, m] = 0.0
        self._m = m + 1
        if m:
            d = np.linalg.norm(self._X[:m] - x, axis=1)
            near = np.flatnonzero(d < self.epsilon)
            for i in near:
                self._add_edge(int(i), m, float(d[i]))
        return m

    def _add_edge(self, i: int, j: int, d: float) -> None:
        if i == j:
            return
        w = max(self._edge(d), 1e-12)
        m = self._m
        P = self._P[:m, :m]
        if P[i, j] <= w:
            self._edges.add((min(i, j), max(i, j)))
            return
        # every path that can shorten goes through the new edge, in one direction or other
        via = np.minimum(
            P[:, i : i + 1] + w + P[j : j + 1, :], P[:, j : j + 1] + w + P[i : i + 1, :]
        )
        np.minimum(P, via, out=P)
        self._edges.add((min(i, j), max(i, j)))

    def _node_of(self, x) -> int:
        m = self._m
        if m:
            d = np.linalg.norm(self._X[:m] - x, axis=1)
            i = int(np.argmin(d))
            if d[i] <= self.node_spacing or m >= int(self.max_nodes):
                return i
        return self._add_node(x)

    def partial_fit(self, S, episode=None):
        """Add the states ``S`` (in time order) to the graph.

        Parameters
        ----------
        S : Transitions or array-like of shape (n, n_features)
            With a Transitions, each episode's states and its last next state are added,
            and consecutive ones are joined by temporal edges.
        episode : array-like of int, shape (n,), optional
            Episode ids of array ``S`` (consecutive states of one episode get temporal
            edges; ``None``: one episode).

        Returns
        -------
        self
        """
        from ._data import Transitions

        self._validate_params()
        if isinstance(S, Transitions):
            chunks = []
            ends = np.r_[S.starts[1:], len(S)]
            for a, b in zip(S.starts, ends, strict=True):
                chunks.append(np.vstack([S.states[a:b], S.next_states[b - 1 : b]]))
        else:
            # distances between entries above 1e150 would overflow
            X = check_array_arg(S, "S", ndim=2, max_abs=1e150)
            ep = (
                np.zeros(len(X))
                if episode is None
                else check_array_arg(episode, "episode", ndim=1, allow_empty=True)
            )
            if ep.shape != (len(X),):
                raise ValueError("episode must hold one id per row of S.")
            cut = np.flatnonzero(np.diff(ep) != 0) + 1
            chunks = np.split(X, cut)
        d = chunks[0].shape[1]
        if not hasattr(self, "_P"):
            size = min(64, int(self.max_nodes))
            self._P = np.full((size, size), np.inf)
            self._X = np.zeros((size, d))
            self._m = 0
            self._edges: set = set()
        elif d != self._X.shape[1]:
            raise ValueError(
                f"S has {d} columns (state features); the graph has {self._X.shape[1]}."
            )
        for chunk in chunks:
            prev = -1
            for x in chunk:
                i = self._node_of(x)
                if self.temporal_edges and prev >= 0 and prev != i:
                    self._add_edge(prev, i, float(np.linalg.norm(self._X[prev] - self._X[i])))
                prev = i
        m = self._m
        self.nodes_ = self._X[:m].copy()
        self.paths_ = self._P[:m, :m].copy()
        self.n_nodes_ = m
        self.n_edges_ = len(self._edges)
        self._tree = cKDTree(self.nodes_)
        self._connected = bool(np.isfinite(self.paths_).all())
        return self

    fit = partial_fit

    def path_lengths(self, X) -> np.ndarray:
        """``SP(x, x_j)`` of each point to each node by the chosen rule, shape (n, n_nodes_)."""
        if not hasattr(self, "paths_"):
            raise NotFittedError("call partial_fit before path_lengths.")
        X = check_array_arg(
            np.atleast_2d(X), "X", shape=(None, self.nodes_.shape[1]), max_abs=1e150
        )
        if self.rule == "nearest":
            dist, idx = self._tree.query(X, k=1)
            return self._edge(dist)[:, None] + self.paths_[idx]
        k = min(8, self.n_nodes_)
        dist, idx = self._tree.query(X, k=k)
        dist, idx = dist.reshape(len(X), k), idx.reshape(len(X), k)
        wts = np.exp(-0.5 * (dist / self.epsilon) ** 2)
        wts[(dist > 2 * self.epsilon) & (np.arange(k) > 0)] = 0.0  # the nearest always counts
        P = self.paths_[idx]  # (n, k, m)
        if self._connected:  # one component: no inf to mask (the common, fast case)
            wn = wts / wts.sum(axis=1, keepdims=True)
            out = np.einsum("nk,nkm->nm", wn, P)
            out += (wn * self._edge(dist)).sum(axis=1)[:, None]
            return out
        finite = np.isfinite(P)
        wsum = (wts[:, :, None] * finite).sum(1)
        num = (wts[:, :, None] * np.where(finite, P + self._edge(dist)[:, :, None], 0.0)).sum(1)
        with np.errstate(invalid="ignore", divide="ignore"):
            out = num / wsum
        out[wsum <= 0] = np.inf
        return out

    def transform(self, X) -> np.ndarray:
        """Features ``exp(-SP(x, x_j)^2 / (2 length_scale^2))`` over the nodes, (n, n_nodes_)."""
        SP = self.path_lengths(X)
        with np.errstate(over="ignore"):
            F = np.exp(-0.5 * (SP / self.length_scale) ** 2)
        if self.normalize:  # a state no node reaches keeps all-zero features
            F /= np.maximum(F.sum(axis=1, keepdims=True), 1e-300)
        return F
