"""Gaussian processes: exact input derivatives and the Csató–Opper sparse on-line GP.

Report sections 2.1–2.2 and 3.4 (the base learner of the RL and robotics methods).  The
kernel helpers (``kernel_derivatives``, ``check_supported_kernel``, ``kernel_expansion``)
live in :mod:`npml.kernels` and are re-exported here.
"""

from ..kernels import KernelExpansion, check_supported_kernel, kernel_derivatives, kernel_expansion
from ._derivatives import predict_gradient, predict_hessian
from ._sparse_online import MIN_NOISE_RATIO, SparseOnlineGPRegressor
from ._updates import NOVELTY_FLOOR

__all__ = [
    "MIN_NOISE_RATIO",
    "NOVELTY_FLOOR",
    "KernelExpansion",
    "SparseOnlineGPRegressor",
    "check_supported_kernel",
    "kernel_derivatives",
    "kernel_expansion",
    "predict_gradient",
    "predict_hessian",
]
