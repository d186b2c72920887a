"""Semi-supervised learning (report §6).  So far: sparse affinity graphs and both label
propagation variants of §6.2; LapRLS, the linear S3VM and augmented hashing are planned."""

from ._graphs import affinity_matrix, epsilon_graph, knn_graph, rbf_graph
from ._label_propagation import LabelPropagation

__all__ = ["LabelPropagation", "affinity_matrix", "epsilon_graph", "knn_graph", "rbf_graph"]
