"""Kernels: one parsed description of a scikit-learn kernel that every npml routine reads.

- :func:`describe_kernel` parses a kernel once into a :class:`KernelDescription` (kind,
  amplitude, length scales, extra parameter, sum/product structure); :data:`RADIAL_CODES`
  is the one table of radial-profile codes, shared by the numpy profiles, the compiled
  profiles and :func:`compiled_spec` (what the compiled on-line GP loop needs).
- :func:`kernel_derivatives` (first and second input derivatives) and
  :func:`check_supported_kernel`.
- :func:`make_kernel_vector` / :func:`make_kernel_diag`: fast one-point evaluations.
- :class:`KernelExpansion`, :func:`kernel_expansion` and :func:`has_kernel_expansion`: a
  model's posterior mean as a kernel expansion (npml models expose ``kernel_expansion()``).
- :func:`median_pairwise_distance`: the usual data-driven length scale.
"""

from ._closures import make_kernel_diag, make_kernel_vector
from ._derivatives import check_supported_kernel, kernel_derivatives
from ._description import (
    RADIAL_CODES,
    CompiledSpec,
    KernelDescription,
    compiled_spec,
    describe_kernel,
)
from ._distances import median_pairwise_distance
from ._expansion import KernelExpansion, has_kernel_expansion, kernel_expansion
from ._profiles import radial_profile

__all__ = [
    "RADIAL_CODES",
    "CompiledSpec",
    "KernelDescription",
    "KernelExpansion",
    "check_supported_kernel",
    "compiled_spec",
    "describe_kernel",
    "has_kernel_expansion",
    "kernel_derivatives",
    "kernel_expansion",
    "make_kernel_diag",
    "make_kernel_vector",
    "median_pairwise_distance",
    "radial_profile",
]
