"""Gaussian processes: exact input derivatives and the Csató–Opper sparse on-line GP.

Report sections 2.1–2.2 and 3.4 (the base learner of the RL and robotics methods).
"""

from ._derivatives import kernel_expansion, predict_gradient, predict_hessian
from ._kernels import check_supported_kernel, kernel_derivatives
from ._sparse_online import SparseOnlineGPRegressor

__all__ = [
    "SparseOnlineGPRegressor",
    "check_supported_kernel",
    "kernel_derivatives",
    "kernel_expansion",
    "predict_gradient",
    "predict_hessian",
]
