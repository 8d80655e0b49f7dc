"""The one verdict of a run: exit threshold, exit test, exit channel, margins, outcome.

Every way of running a closed loop (:func:`ctrlbounds.simulate`, continuous
or sampled, limited or noisy, and the batched sweep) decides with the
functions of this module, so that the same trajectory gets the same
verdict on every path:

- the **exit threshold** of channel ``k`` is ``|eps_k|`` at ``exit_margin``
  widths from a bound, :meth:`~ctrlbounds.Transform.exit_threshold` at the
  run's first time (:func:`thresholds`);
- the **exit test** is ``g(w) = min_k (limit_k - |eps_k|)``, positive
  inside; a NaN counts as past the threshold (:func:`leaving`, and
  :func:`leaving_batch` for many cases);
- the **exit channel** is the channel on which the test fired,
  ``argmin_k (limit_k - |eps_k|)`` at the exit state (:func:`exit_channel`);
- a **solver failure** next to a bound (within ``sqrt(exit_margin)``
  widths) is an exit, anywhere else a :class:`SolverFailure`
  (:func:`raise_unless_exit`);
- ``inside``, ``min_margin`` and the peaks of ``|u|``, ``|eps|`` and
  ``|x|`` are one :class:`Outcome` (:func:`outcome`), with the extrema taken
  along the whole trajectory: :func:`trajectory_extrema` locates interior
  extrema between the solver's accepted steps on a dense re-integration.

The margins are distances to the nearer bound computed from ``eps``
(``phi.margin``), never from a rounded ``y``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = [
    "thresholds", "leaving", "leaving_batch", "exit_channel", "raise_unless_exit",
    "SolverFailure", "check_initial", "check_corridor_around", "check_corridor_along",
    "Outcome", "outcome",
    "trajectory_extrema", "lowest", "REFINE_POINTS",
]

#: Points of the dense grid on which an extremum between two accepted steps is located.
REFINE_POINTS = 129


def thresholds(phi, t0, exit_margin):
    """The exit thresholds of the channels, ``(v,)``.

    ``|eps_k|`` at ``exit_margin`` widths from a bound."""
    return np.asarray(phi.exit_threshold(exit_margin, t0), dtype=float).reshape(phi.v)


def leaving(eps_slice, limit):
    """The exit test of one state, positive inside.

    ``g(w) = min_k (limit_k - |eps_k|)`` (see the module).

    `w` may be an array or a list of floats; the result is a float, never
    NaN (a NaN state counts as past the threshold: ``-inf``).

    Examples
    --------
    >>> g = leaving(slice(1, 2), np.array([34.5]))
    >>> g([0.0, 30.0]), g([0.0, float("nan")])
    (4.5, -inf)
    """
    pairs = list(zip(range(eps_slice.start, eps_slice.stop), np.asarray(limit).tolist()))

    def g(state):
        value = min(lim - abs(float(state[k])) for k, lim in pairs)
        return value if value == value else -np.inf

    return g


def leaving_batch(eps_slice, limits):
    """The exit test of many cases, per channel.

    ``g(t, X, cases) -> (rows, v)`` for ``limits`` of shape ``(N, v)``.

    Each channel is a terminal event of the batch solvers (direction -1);
    the smallest over channels is :func:`leaving`.
    """
    limits = np.asarray(limits, dtype=float)

    def g(t, X, cases):
        values = limits[cases] - np.abs(X[:, eps_slice])
        return np.where(np.isnan(values), -np.inf, values)

    return g


def exit_channel(eps, limit):
    """The channel on which the exit test fired.

    ``argmin_k (limit_k - |eps_k|)``, a NaN first.

    Examples
    --------
    >>> exit_channel(np.array([3.0, -34.0]), np.array([34.5, 34.5]))
    1
    """
    gap = np.asarray(limit, dtype=float) - np.abs(np.asarray(eps, dtype=float))
    return int(np.argmin(np.where(np.isnan(gap), -np.inf, gap)))


class SolverFailure(RuntimeError):
    """The integrator stopped while the output was inside.

    Attributes
    ----------
    t : float
        The last time the solver reached.
    relative_margin : float
        Distance to the nearer bound there, as a fraction of the width.
    reason : str
        The solver's own message.

    Examples
    --------
    >>> import pickle
    >>> e = SolverFailure(0.3, 0.41, "Unexpected istate in LSODA")
    >>> pickle.loads(pickle.dumps(e)).t, str(e)[:40]
    (0.3, 'the integrator stopped at t=0.3 while th')
    """

    def __init__(self, t, relative_margin, reason):
        self.t, self.relative_margin, self.reason = float(t), float(relative_margin), str(reason)
        super().__init__(
            f"the integrator stopped at t={self.t:.9g} while the output was inside the "
            f"corridor (at {self.relative_margin:.3g} of its width from a bound): "
            f"{self.reason}; try method='Radau' or looser tolerances"
        )

    def __reduce__(self):
        return type(self), (self.t, self.relative_margin, self.reason)


def raise_unless_exit(phi, eps, t, reason, exit_margin):
    """Take a solver failure next to a bound as an exit, or raise.

    Anywhere else the failure is a :class:`SolverFailure`.

    Next to a bound means within ``sqrt(exit_margin)`` of the width (1e-7
    by default): there ``(dPhi/deps)^-1`` exceeds ``1e7 / width`` and the
    solvers' steps fall to the spacing of the floats while the output is
    leaving.  The rule is in terms of the distance, so it is the same for
    every sigmoid.
    """
    relative = phi.margin(eps, t) / phi.corridor.width(t)
    if not np.any(relative < np.sqrt(exit_margin)):
        raise SolverFailure(t, float(np.min(relative)), reason)


def check_initial(phi, y0, t0):
    """Raise ``ValueError`` unless ``y(t0)`` is strictly inside."""
    lo, up = phi.corridor.lower(t0), phi.corridor.upper(t0)
    for k in range(phi.v):
        if not lo[k] < y0[k] < up[k]:
            side = "below" if y0[k] <= lo[k] else "above"
            excess = lo[k] - y0[k] if side == "below" else y0[k] - up[k]
            raise ValueError(
                f"y[{k}](0) = {y0[k]:.12g} is not inside the corridor ({lo[k]:.12g}, "
                f"{up[k]:.12g}) at t={t0:g}: {excess:.3g} {side} the bound; widen the start "
                "of the corridor with cb.initial_margin (eq. (5_12)) or change x0"
            )


def check_corridor_around(corridor, t_last, t_exit, T):
    """At an exit, refuse a corridor that is empty next to it.

    An empty corridor (``lower >= upper``) drives ``|eps|`` to infinity,
    which looks like an exit (the output is squeezed out as the corridor
    closes).  The bounds are checked on 64 intervals from the last output
    time before the exit to the first output time after it; the output
    times themselves were checked before the run.
    """
    later = T[T > t_exit]
    t_next = float(later[0]) if later.size else t_exit
    corridor.check(np.linspace(t_last, t_next, 65) if t_next > t_last else np.array([t_exit]))


#: Points per interval between two samples at which a corridor without slope bounds is checked.
CORRIDOR_CHECK_POINTS = 33


def check_corridor_along(corridor, times):
    """Refuse a corridor that closes anywhere along the run.

    Between the run's samples too.

    `times` are the run's samples (output times and the solver's accepted
    steps).  Between two of them the corridor is open for sure where the
    width at the first, less the bounds' slopes
    (:meth:`~ctrlbounds.Corridor.slope_bound`) times the interval, stays
    positive; every other interval is checked at
    :data:`CORRIDOR_CHECK_POINTS` points (a user's bound, or a corridor
    that comes close to closing).  Raises as :meth:`~ctrlbounds.Corridor.check`.
    """
    times = np.unique(np.asarray(times, dtype=float))
    if times.size < 2:
        return
    a, b = times[:-1], times[1:]
    slopes = corridor.slope_bound(a, b)
    if slopes is None:
        suspect = np.ones(a.size, dtype=bool)
    else:
        floor = np.min(corridor.width(a) - (b - a) * (slopes[0] + slopes[1]), axis=0)
        suspect = ~(floor > 0)
    if np.any(suspect):
        s = np.linspace(0.0, 1.0, CORRIDOR_CHECK_POINTS)[None]
        corridor.check((a[suspect, None] + (b - a)[suspect, None] * s).ravel())


@dataclass(frozen=True)
class Outcome:
    """The verdict of one run, what a sweep keeps of each case.

    Attributes
    ----------
    inside : bool
        True when the output stayed strictly inside for the whole run.
    min_margin : float
        Smallest distance to a bound over channels, along the whole
        trajectory (:func:`trajectory_extrema`).
    max_abs_u, max_abs_eps : float
        Largest ``|u_i|`` and ``|eps_k|`` along the trajectory.
    t_exit : float
        Exit time, NaN when the case stayed inside.
    exit_channel : int
        Channel that left, -1 when none.
    max_abs_x : float
        Largest ``|x(t)|`` (Euclidean norm of the plant state) over the
        output times: the region the hypothesis checks look at; NaN when
        the plant's state is not known.
    """

    inside: bool
    min_margin: float
    max_abs_u: float
    max_abs_eps: float
    t_exit: float
    exit_channel: int
    max_abs_x: float = float("nan")


def _max_norm(x):
    """``max_t |x(t)|`` of ``(n, M)`` samples; NaN for None."""
    if x is None or x.size == 0:
        return float("nan") if x is None else 0.0
    return float(np.sqrt(np.max(np.sum(x * x, axis=0))))


def outcome(margin, u, eps, t_exit, channel, x=None, extrema=None):
    """The :class:`Outcome` of a run.

    From its samples and, when given, its trajectory's extrema.

    Parameters
    ----------
    margin, u, eps : ndarray
        ``(v, M)``, ``(m, M)``, ``(v, M)`` on the run's samples.
    t_exit : float or None
    channel : int or None
    x : ndarray, optional
        ``(n, M)`` plant states, for ``max_abs_x``.
    extrema : (float, float, float), optional
        ``(min_margin, max|eps|, max|u|)`` along the whole trajectory; they
        replace the samples' when more extreme.
    """
    min_margin = float(np.min(margin)) if margin.size else float("nan")
    max_u = float(np.max(np.abs(u))) if u.size else 0.0
    max_eps = float(np.max(np.abs(eps))) if eps.size else 0.0
    if extrema is not None:
        min_margin = min(min_margin, extrema[0])
        max_eps, max_u = max(max_eps, extrema[1]), max(max_u, extrema[2])
    return Outcome(
        inside=bool(t_exit is None and margin.size and np.all(margin > 0)),
        min_margin=min_margin, max_abs_u=max_u, max_abs_eps=max_eps,
        t_exit=float("nan") if t_exit is None else float(t_exit),
        exit_channel=-1 if channel is None else int(channel),
        max_abs_x=_max_norm(x),
    )


# -- extrema along the trajectory ---------------------------------------------------------
def _parabola_vertex(t, values, j):
    """The vertex value of the parabola through ``values[j-1:j+2]``, or ``values[j]``."""
    if j == 0 or j == values.size - 1:
        return values[j]
    (t0, t1, t2), (a, b, c) = t[j - 1:j + 2], values[j - 1:j + 2]
    denom = (t0 - t1) * (t0 - t2) * (t1 - t2)
    if denom == 0:
        return values[j]
    A = (t2 * (b - a) + t1 * (a - c) + t0 * (c - b)) / denom
    B = (t2 * t2 * (a - b) + t1 * t1 * (c - a) + t0 * t0 * (b - c)) / denom
    if not A > 0:
        return values[j]
    vertex = -B / (2 * A)
    if not t0 <= vertex <= t2:
        return values[j]
    C = b - A * t1 * t1 - B * t1
    return float(min(values[j], A * vertex * vertex + B * vertex + C))


def lowest(t, values):
    """The smallest of `values`, polished by a parabola."""
    j = int(np.argmin(values))
    return _parabola_vertex(t, values, j)


def trajectory_extrema(t, measures, refine):
    """The extrema of margin, ``|eps|`` and ``|u|`` along a run.

    ``(min_margin, max|eps|, max|u|)``, between its samples too.

    Parameters
    ----------
    t : (K,) ndarray
        The accepted steps of the solver and the output times, sorted.
    measures : callable
        ``measures(t, rows) -> (margin, abs_eps, abs_u)``, each ``(K,)``: the
        smallest margin over channels and the largest ``|eps|`` and ``|u|``
        at the samples ``rows`` (an index array) or at dense times.
    refine : callable
        ``refine(i) -> (times, values)``: a dense grid over the steps next to
        sample ``i`` and ``measures`` there (the runner re-integrates the
        two steps about it with the same right-hand side), or None.

    Returns
    -------
    (float, float, float)

    Notes
    -----
    Each extremum is searched about the sample where it is extreme: the
    two accepted steps next to it are integrated again on
    :data:`REFINE_POINTS` points, and the best point is polished by the
    parabola through it and its neighbours.  An extremum in the interior
    of a step away from the extreme sample, lower than it, is not seen: the
    solver's step control keeps the trajectory's variation within a step
    small.
    """
    rows = np.arange(t.size)
    margin, abs_eps, abs_u = measures(t, rows)
    values = [margin, -abs_eps, -abs_u]
    best = []
    for k, series in enumerate(values):
        i = int(np.argmin(series))
        found = float(series[i])
        dense = refine(i)
        if dense is not None:
            times, measured = dense
            fine = [measured[0], -measured[1], -measured[2]][k]
            if fine.size:
                found = min(found, lowest(times, fine))
        best.append(found)
    return best[0], -best[1], -best[2]
