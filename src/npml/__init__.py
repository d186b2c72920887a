"""npml: non-parametric machine learning for robotics and data analysis."""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("npml")
except PackageNotFoundError:  # running from a source tree without installation
    __version__ = "0.0.0"

__all__ = ["__version__"]
