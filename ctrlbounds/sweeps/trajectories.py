"""The trajectories a sweep keeps: none by default, the worst k, chosen cases, or all.

A sweep keeps per case only its scalars (status, margins, exit, ...), so
that its memory does not grow with the output times.  ``keep=`` asks for
the trajectories of some cases: after the sweep, each of them is simulated
again by :func:`ctrlbounds.simulate` with the sweep's options (method,
tolerances, ``exit_margin``, ``measurement_noise``, ``xi0``), which gives
the full :class:`~ctrlbounds.CorridorResponse` (signals, corridor,
margins, plots).  Its verdict is ``cb.simulate``'s: for a case of the batch
path it agrees with the sweep's to the solvers' tolerance
(``docs/robustness.md``), not bit for bit.
"""

from __future__ import annotations

import numbers
import warnings

import numpy as np

from .chunk import build_case, describe, rows_of, simulate_response

__all__ = ["as_keep", "kept_positions", "simulate_kept"]


def as_keep(keep, count):
    """`keep` checked against a sweep of `count` cases.

    Returns None (keep none), an int ``k`` (the worst ``k``), an increasing
    array of positions, or ``"all"``.
    """
    if keep is None or (isinstance(keep, numbers.Integral) and not isinstance(keep, bool)
                        and keep == 0):
        return None
    if isinstance(keep, str):
        if keep != "all":
            raise ValueError(f"keep must be None, an int k (the worst k cases), a sequence of "
                             f"case positions or 'all', got {keep!r}")
        return keep
    if isinstance(keep, bool):
        raise TypeError(f"keep must be None, an int, a sequence of positions or 'all', got {keep!r}")
    if isinstance(keep, numbers.Integral):
        if keep < 0:
            raise ValueError(f"keep={keep}: the number of worst cases to keep must be >= 0")
        return int(keep)
    return _positions(keep, count)


def _positions(keep, count):
    try:
        positions = np.asarray(keep)
    except Exception as exc:  # noqa: BLE001 - reported as the bad argument it is
        raise TypeError(f"keep must be None, an int, a sequence of positions or 'all', "
                        f"got {keep!r} ({exc})") from None
    if positions.ndim != 1 or not (positions.size == 0 or np.issubdtype(positions.dtype, np.integer)):
        raise TypeError(f"keep must be a flat sequence of integer case positions, got {keep!r}")
    outside = positions[(positions < 0) | (positions >= count)]
    if outside.size:
        shown = ", ".join(str(int(i)) for i in outside[:5]) + (", ..." if outside.size > 5 else "")
        raise ValueError(f"keep: positions {shown} are outside the sweep's {count} cases "
                         f"(positions 0 to {count - 1})")
    return np.unique(positions.astype(int))


def kept_positions(keep, result):
    """Positions (in the whole sweep) of the cases whose trajectories `result` keeps."""
    if keep is None:
        return np.zeros(0, dtype=int)
    index = np.asarray(result.index)
    if isinstance(keep, str):
        return index[result.simulated]
    if isinstance(keep, int):
        margins = np.where(result.simulated, result.min_margin, np.inf)
        order = np.argsort(margins, kind="stable")[:keep]
        return np.sort(index[order[np.isfinite(margins[order])]])
    return np.intersect1d(keep, index[result.simulated])


def simulate_kept(build, points, names, positions, T, f, options, every=False):
    """``{position: CorridorResponse}`` of the cases `positions`, simulated again.

    A case whose build or simulation fails now is left out with a warning.
    With `every` (``keep="all"``) a warning gives the size of what is kept.
    """
    kept = {}
    for position, params in zip(positions.tolist(), rows_of(points, names, positions)):
        try:
            clsys, x0, _ = build_case(build, params, options.xi0)
            response = simulate_response(clsys, x0, T, f, options)
        except Exception as exc:  # noqa: BLE001 - the sweep's own result stands
            warnings.warn(f"keep: the trajectory of case {position} could not be made again "
                          f"({describe(exc)}); it is left out", UserWarning, stacklevel=3)
            continue
        if every and not kept:
            size = _nbytes(response)
            warnings.warn(f"keep='all' keeps the trajectories of all {positions.size} cases, "
                          f"about {size / 1e3:.0f} KB each, {size * positions.size / 1e6:.4g} MB "
                          "in all, each simulated again by cb.simulate after the sweep; "
                          "keep=k (the worst k) or a list of positions keeps fewer",
                          UserWarning, stacklevel=3)
        kept[position] = response
    return kept


def _nbytes(response):
    return sum(value.nbytes for value in vars(response).values() if isinstance(value, np.ndarray))
