"""Regression with input noise (report §4): Hessian correction, SIMEX GP, NIGP."""

from ._hessian_corrected import HessianCorrectedRegressor
from ._hessian_trace import kernel_hessian_trace, model_hessian_trace, radial_hessian_trace
from ._hessians import check_input_noise, mlp_hessian, model_hessian
from ._marginal_likelihood import GPHyperparameters, fit_gp_hyperparameters
from ._nigp import NIGPRegressor
from ._simex import SIMEXRegressor, extrapolate

__all__ = [
    "GPHyperparameters",
    "HessianCorrectedRegressor",
    "NIGPRegressor",
    "SIMEXRegressor",
    "check_input_noise",
    "extrapolate",
    "fit_gp_hyperparameters",
    "kernel_hessian_trace",
    "mlp_hessian",
    "model_hessian",
    "model_hessian_trace",
    "radial_hessian_trace",
]
