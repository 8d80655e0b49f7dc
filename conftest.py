"""Settings shared by the unit tests, the doctests and the notebooks that nbmake executes.

The notebooks show the paper's full runs by default (what a reader opens in
Jupyter).  Under the test suite ``CTRLBOUNDS_FAST=1`` makes them run their
short versions (shorter horizons, fewer sweep samples), documented in each
notebook; nbmake's kernels inherit this process's environment.

The doctests of the package (``--doctest-modules ctrlbounds``) see ``np``,
``ct`` and ``cb`` without importing them, and draw with matplotlib's Agg
backend (no window).
"""

import os

import pytest

os.environ.setdefault("CTRLBOUNDS_FAST", "1")


@pytest.fixture(autouse=True, scope="session")
def _doctest_names(doctest_namespace):
    import control as ct
    import matplotlib
    import numpy as np

    import ctrlbounds as cb

    matplotlib.use("Agg")
    doctest_namespace.update(np=np, ct=ct, cb=cb)
