"""Settings shared by the unit tests and the notebooks that nbmake executes.

The notebooks show the paper's full runs by default (what a reader opens in
Jupyter).  Under the test suite ``CTRLBOUNDS_FAST=1`` makes them run their
short versions (shorter horizons, fewer sweep samples), documented in each
notebook; nbmake's kernels inherit this process's environment.
"""

import os

os.environ.setdefault("CTRLBOUNDS_FAST", "1")
