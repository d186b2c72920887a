"""Shared fixtures of the hashing tests."""

import pytest

import npml.hashing._scan as scan


@pytest.fixture(autouse=True)
def _threads_on_small_data(monkeypatch):
    """Let test-sized scans use every thread they are given.

    A scan of less than ``_MIN_WORDS_PER_THREAD`` word comparisons runs on one thread
    (faster there); the tests' data are that small, so without this the parallel paths,
    which must give identical results, would never run.
    """
    monkeypatch.setattr(scan, "_MIN_WORDS_PER_THREAD", 0)
