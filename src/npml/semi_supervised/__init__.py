"""Semi-supervised learning (report §6): sparse affinity graphs, both label-propagation
variants of §6.2, Laplacian RLS, the linear S3VM and augmented hashing (§6.1)."""

from ._augmented_hashing import AugmentedHashing, class_similarity, spectral_code_matrix
from ._graphs import affinity_matrix, epsilon_graph, knn_graph, rbf_graph
from ._label_propagation import LabelPropagation
from ._laprls import LaplacianRLS, graph_laplacian
from ._s3vm import LinearS3VM

__all__ = [
    "AugmentedHashing",
    "LabelPropagation",
    "LaplacianRLS",
    "LinearS3VM",
    "affinity_matrix",
    "class_similarity",
    "epsilon_graph",
    "graph_laplacian",
    "knn_graph",
    "rbf_graph",
    "spectral_code_matrix",
]
