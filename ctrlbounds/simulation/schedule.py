"""One schedule of restart points for every way of running a loop.

The integration of a closed loop restarts wherever its right-hand side is
not smooth: the declared kinks of the corridor (a reference with corners),
the breakpoints of the disturbance and of the measurement noise (held
noise, steps, pulses), the kinks of time-varying input limits, and the
sample instants of a sampled controller.  These come from different
objects and are often computed differently (``3 * 0.1`` and ``0.3``
differ by one unit in the last place); two restarts a few ulps apart make
a segment so short that the solvers cannot take a step in it (LSODA:
"Unexpected istate"), and a restart a few ulps from an output time or from
the end of the run does the same.

:func:`restart_schedule` merges every cluster of times closer than
:data:`MERGE_ULPS` units in the last place of ``max(1, |t|)`` into its
first member, and drops the times within that tolerance of the run's ends.
The simulator (:func:`ctrlbounds.simulate`, sampled or not) and the batch
solvers of :func:`ctrlbounds.sweep` all read their restarts from here.

Examples
--------
>>> restart_schedule(0.0, 1.0, [[0.3, 0.5]], extra=[3 * 0.1, 1.0 - 1e-17])
array([0.3, 0.5])
>>> float(merge_tolerance(1e6) / np.spacing(1e6))
64.0
"""

from __future__ import annotations

import numpy as np

__all__ = ["MERGE_ULPS", "merge_tolerance", "restart_schedule", "merge_close"]

#: Times closer than this many units in the last place of ``max(1, |t|)`` are one restart.
MERGE_ULPS = 64


def merge_tolerance(t):
    """The distance below which two restart times near `t` are merged.

    ``MERGE_ULPS * spacing(max(1, |t|))``: 1.4e-14 near ``t = 1``,
    7.5e-9 near ``t = 1e6``.
    """
    return MERGE_ULPS * np.spacing(np.maximum(1.0, np.abs(np.asarray(t, dtype=float))))


def merge_close(times):
    """Sorted unique `times`, close clusters merged.

    A cluster is closer than :func:`merge_tolerance`.

    A cluster is a run of times each within the tolerance of the one
    before; it is represented by its first (smallest) member.

    Examples
    --------
    >>> merge_close([0.7, 0.3, 3 * 0.1, 0.30000000000000016]).tolist()
    [0.3, 0.7]
    """
    times = np.unique(np.asarray(times, dtype=float).ravel())
    if times.size < 2:
        return times
    gaps = np.diff(times) > merge_tolerance(times[1:])
    return times[np.concatenate([[True], gaps])]


def restart_schedule(t0, t1, sources, *, extra=()):
    """Merged restart times strictly inside ``(t0, t1)``.

    See the module.

    Parameters
    ----------
    t0, t1 : float
        The run's first and last times.
    sources : iterable
        Objects with ``breakpoints(t0, t1)`` (signals, corridors, input
        limits) or arrays of times; None entries are skipped.
    extra : array_like, optional
        More times (sample instants).

    Returns
    -------
    ndarray
        Sorted times ``t`` with ``t0 + tol < t < t1 - tol``, no two closer
        than the tolerance.
    """
    parts = [np.asarray(extra, dtype=float).ravel()]
    for source in sources:
        if source is None:
            continue
        points = source.breakpoints(t0, t1) if hasattr(source, "breakpoints") else source
        parts.append(np.asarray(points, dtype=float).ravel())
    cuts = merge_close(np.concatenate(parts))
    keep = (cuts > t0 + merge_tolerance(t0)) & (cuts < t1 - merge_tolerance(t1))
    return cuts[keep]
