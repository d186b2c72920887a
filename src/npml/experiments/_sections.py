"""Imports every section module so that their experiments register themselves."""

from . import gp  # noqa: F401
