"""The kernel helpers stay importable from npml.gaussian_process (re-exported)."""

import npml.gaussian_process as gp_pkg
import npml.kernels as kernels


def test_kernel_helpers_are_re_exported():
    for name in ("kernel_derivatives", "check_supported_kernel", "kernel_expansion"):
        assert getattr(gp_pkg, name) is getattr(kernels, name)
