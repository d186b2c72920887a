"""Compatibility shim: the kernel helpers now live in the public :mod:`npml.kernels`."""

from ..kernels import (  # noqa: F401
    check_supported_kernel,
    kernel_derivatives,
    make_kernel_diag,
    make_kernel_vector,
    median_pairwise_distance,
)
