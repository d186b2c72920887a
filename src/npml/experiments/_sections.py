"""Imports every section module so that their experiments register themselves."""

from . import gp, input_noise  # noqa: F401
