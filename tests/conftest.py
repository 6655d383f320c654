"""Shared fixtures: branches computed once per session (JAX compiles are slow)."""

import os

import pytest

os.environ.setdefault("MPLBACKEND", "Agg")
# in-process CLI tests would switch the exported programs on for the whole session, and tests
# count traces; tests/test_export_cache.py turns them on where it tests them
os.environ.setdefault("CONTIN_EXPORT_CACHE", "0")

import contin  # noqa: E402


@pytest.fixture(scope="session")
def wheelset_branch():
    """The seed wheelset's trivial branch in v (20 -> 400 m/s) at the default parameters."""
    return contin.equilibria("aki_wheelset", "v", stop=400.0)


@pytest.fixture(scope="session")
def lorenz_branches():
    """Lorenz: the origin branch (BP at r = 1) and the switched branch C± (H at r = 470/19)."""
    origin = contin.equilibria("lorenz", "r", stop=30.0)
    switched = contin.equilibria("lorenz", "r", stop=30.0, start=origin.point("BP1"))
    return origin, switched
