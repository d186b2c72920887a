"""Semi-supervised learning (report §6): sparse affinity graphs, both label-propagation
variants of §6.2, Laplacian RLS, the linear S3VM and augmented hashing (§6.1)."""

from ._augmented_hashing import AugmentedHashing, class_similarity, spectral_code_matrix
from ._graphs import (
    affinity_matrix,
    epsilon_graph,
    knn_graph,
    rbf_graph,
    resolve_knn_algorithm,
)
from ._label_propagation import LabelPropagation
from ._laprls import LaplacianRLS, graph_laplacian
from ._s3vm import LinearS3VM
from ._workloads import PROPAGATION_WORKLOADS, make_propagation_workload

__all__ = [
    "PROPAGATION_WORKLOADS",
    "AugmentedHashing",
    "LabelPropagation",
    "LaplacianRLS",
    "LinearS3VM",
    "affinity_matrix",
    "class_similarity",
    "epsilon_graph",
    "graph_laplacian",
    "knn_graph",
    "make_propagation_workload",
    "rbf_graph",
    "resolve_knn_algorithm",
    "spectral_code_matrix",
]
