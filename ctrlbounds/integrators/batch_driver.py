"""The lockstep driver shared by the batch ODE solvers.

:func:`~ctrlbounds.integrators.batch_rk.solve_batch` (Dormand-Prince 5(4))
and :func:`~ctrlbounds.integrators.batch_radau.solve_batch_radau` (Radau
IIA) integrate ``N`` independent cases together, each with its own time and
step size.  Everything but the step itself lives here, so that a solver is
its tableau, its step attempt and its dense output:

- :func:`validate` checks the arguments every solver takes and returns the
  frozen :class:`Problem`; :class:`State` holds the per-case arrays;
- :func:`drive` runs the lockstep iterations: start the cases that begin a
  segment, let every active case attempt one step, report progress;
- :func:`call_rhs` / :func:`call_event` / :func:`event_values` call the
  user's functions with shape checks; :func:`start_segments` (re)starts
  cases at a segment with scipy's initial-step rule; :func:`step_sizes`
  proposes the steps and fails cases whose step is below ``10 ulp(t)``;
- :func:`record_step` handles an accepted step: terminal events located on
  the solver's dense output (Illinois on the interpolant), the output
  times it covers, and :func:`end_segments` the breakpoints and the end;
- :class:`BatchSolution` is the frozen result.

A solver passes its own ``start`` and ``attempt`` functions to
:func:`drive`; its interpolant is any callable ``interp(rows, t)`` with
attributes ``t_old`` (the step starts).
"""

from __future__ import annotations

import numbers
import warnings
from dataclasses import dataclass
from typing import Callable, Optional

import numpy as np

from .._validation import as_finite_scalar, as_matrix, as_positive, as_time_grid, as_vector

__all__ = [
    "BatchSolution", "Problem", "State", "FINISHED", "EVENT", "FAILED", "MESSAGES",
    "validate", "drive", "call_rhs", "call_event", "event_values", "rms", "start_segments",
    "step_sizes", "fail_small_step", "record_step", "end_segments",
]

EPS = np.finfo(float).eps

#: Most iterations of the event root finder.
ROOT_MAX_ITER = 200

#: The order of the error estimate in scipy's initial-step rule (RK45's 4, used by both
#: solvers: Radau's later segments keep their last step, so only its first step uses it).
INITIAL_STEP_ORDER = 4

#: Per-case status codes of :class:`BatchSolution`.
FINISHED, EVENT, FAILED = 0, 1, -1
MESSAGES = {
    FINISHED: "The solver successfully reached the end of the integration interval.",
    EVENT: "A termination event occurred.",
}


@dataclass(frozen=True, eq=False)
class BatchSolution:
    """Result of :func:`solve_batch` for ``N`` cases of dimension ``d``.

    All arrays are read-only.

    Attributes
    ----------
    t : ndarray, shape (M,)
        The output times (``t_eval``).
    y : ndarray, shape (N, d, M)
        States at the output times; NaN at the times after a case ended
        early (terminal event or failure), and only there.
    status : ndarray of int, shape (N,)
        ``0`` reached the end of ``t_span``, ``1`` terminal event,
        ``-1`` failed.
    t_end : ndarray, shape (N,)
        Time at which each case stopped.
    t_event : ndarray, shape (N,)
        Time of the terminal event, NaN for cases without one.
    event_index : ndarray of int, shape (N,)
        Component of the event function that fired, ``-1`` if none.
    y_event : ndarray, shape (N, d)
        State at the event, NaN rows for cases without one.
    nfev : ndarray of int, shape (N,)
        Right-hand-side evaluations per case (rows of the batched calls).
    message : tuple of str, length N
        Reason why each case stopped.
    """

    t: np.ndarray
    y: np.ndarray
    status: np.ndarray
    t_end: np.ndarray
    t_event: np.ndarray
    event_index: np.ndarray
    y_event: np.ndarray
    nfev: np.ndarray
    message: tuple

    def __post_init__(self):
        for name in ("t", "y", "status", "t_end", "t_event", "event_index", "y_event", "nfev"):
            getattr(self, name).setflags(write=False)

    @property
    def success(self) -> np.ndarray:
        """Boolean array, True for cases that did not fail."""
        return self.status >= 0


@dataclass(frozen=True, eq=False)
class Problem:
    """Validated inputs of :func:`solve_batch`."""

    rhs: Callable
    event: Optional[Callable]
    t0: float
    bounds: np.ndarray  # segment ends: breakpoints inside (t0, t1), then t1
    limits: np.ndarray  # latest time the rhs is evaluated at in each segment
    t_eval: np.ndarray
    rtol: float
    atol: object  # float or (d,) array
    max_step: float
    first_step: Optional[float]
    observe: Optional[Callable] = None  # observe(cases, t_old, y_old, t_new, y_new)


class State:
    """Mutable per-case arrays of a running batch."""

    def __init__(self, problem, y0):
        n, d = y0.shape
        self.t = np.full(n, problem.t0)
        self.y = y0.copy()
        self.f = np.zeros((n, d))
        self.h_abs = np.zeros(n)
        self.rejected = np.zeros(n, dtype=bool)
        self.nonfinite = np.zeros(n, dtype=bool)
        self.seg = np.zeros(n, dtype=int)
        self.need_start = np.ones(n, dtype=bool)
        self.active = np.ones(n, dtype=bool)
        self.g = None
        self.nfev = np.zeros(n, dtype=int)
        self.status = np.full(n, FINISHED)
        self.t_end = np.full(n, np.nan)
        self.t_event = np.full(n, np.nan)
        self.event_index = np.full(n, -1)
        self.y_event = np.full((n, d), np.nan)
        self.message = [""] * n
        self.y_out = np.full((n, d, problem.t_eval.size), np.nan)  # (N, d, M)
        first = int(np.searchsorted(problem.t_eval, problem.t0, side="right"))
        self.out_pos = np.full(n, first)
        self.y_out[:, :, :first] = y0[:, :, None]

    def stop(self, cases, status, t_end, message):
        """Mark `cases` as ended."""
        self.active[cases] = False
        self.status[cases] = status
        self.t_end[cases] = t_end
        for case, text in zip(cases.tolist(), np.broadcast_to(message, cases.shape).tolist()):
            self.message[case] = text

    def solution(self, t_eval):
        y = self.y_out
        return BatchSolution(
            t=t_eval.copy(), y=y, status=self.status, t_end=self.t_end,
            t_event=self.t_event, event_index=self.event_index, y_event=self.y_event,
            nfev=self.nfev, message=tuple(self.message),
        )


def call_rhs(problem, state, cases, t, x, t_lim=None):
    """Evaluate the right-hand side on the rows `cases` at times `t`.

    Times are clipped to `t_lim` (default: each case's segment limit).
    """
    if t_lim is None:
        t_lim = problem.limits[state.seg[cases]]
    t = np.minimum(t, t_lim)
    dx = np.asarray(problem.rhs(t, x, cases), dtype=float)
    if dx.shape != x.shape:
        raise ValueError(
            f"rhs(t, x, cases) must return an array of shape {x.shape} for x of "
            f"shape {x.shape}, got shape {dx.shape}"
        )
    state.nfev[cases] += 1
    return dx


def call_event(problem, cases, t, x):
    """Evaluate the event function on the rows `cases`, shape (n, q)."""
    g = np.asarray(problem.event(t, x, cases), dtype=float)
    if g.ndim == 1 and g.shape[0] == x.shape[0]:
        g = g[:, None]
    if g.ndim != 2 or g.shape[0] != x.shape[0]:
        raise ValueError(
            f"event(t, x, cases) must return an array of shape ({x.shape[0]}, q) for "
            f"x of shape {x.shape}, got shape {g.shape}"
        )
    return g


def event_values(problem, state, cases, t, x):
    """Event values of `cases` at their states; fails non-finite ones.

    Creates ``state.g`` on the first call and checks that later calls
    return as many components.
    """
    g = call_event(problem, cases, t, x)
    if state.g is None:
        state.g = np.zeros((state.t.size, g.shape[1]))
    if g.shape[1] != state.g.shape[1]:
        raise ValueError(
            f"event must return {state.g.shape[1]} components every call, got {g.shape[1]}"
        )
    bad = ~np.all(np.isfinite(g), axis=1)
    if np.any(bad):
        state.stop(cases[bad], FAILED, t[bad],
                   "event returned a non-finite value at t=" + _format_times(t[bad]))
    return g


def rms(x):
    """RMS norm of each row (scipy's ``norm`` per case)."""
    return np.linalg.norm(x, axis=-1) / np.sqrt(x.shape[-1])


def _initial_step(problem, state, cases, f0):
    """Initial step of each case (Hairer, Norsett & Wanner, Sec. II.4).

    The rule of scipy's ``select_initial_step``; the interval is the current
    segment.
    """
    t, y = state.t[cases], state.y[cases]
    span = problem.bounds[state.seg[cases]] - t
    scale = problem.atol + np.abs(y) * problem.rtol
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        d0, d1 = rms(y / scale), rms(f0 / scale)
        h0 = np.where((d0 < 1e-5) | (d1 < 1e-5), 1e-6, 0.01 * d0 / d1)
        h0 = np.minimum(h0, span)
        f1 = call_rhs(problem, state, cases, t + h0, y + h0[:, None] * f0)
        d2 = rms((f1 - f0) / scale) / h0
        flat = (d1 <= 1e-15) & (d2 <= 1e-15)
        h1 = np.where(flat, np.maximum(1e-6, h0 * 1e-3),
                      (0.01 / np.fmax(d1, d2)) ** (1 / (INITIAL_STEP_ORDER + 1)))
    return np.fmin(np.minimum(np.minimum(100 * h0, span), problem.max_step), h1)


def start_segments(problem, state, cases):
    """(Re)start `cases` at a segment start, as a fresh ``solve_ivp`` would."""
    f0 = call_rhs(problem, state, cases, state.t[cases], state.y[cases])
    bad = ~np.all(np.isfinite(f0), axis=1)
    if np.any(bad):
        failed = cases[bad]
        state.stop(failed, FAILED, state.t[failed],
                   "rhs returned a non-finite derivative at the start of the segment at t="
                   + _format_times(state.t[failed]))
        cases, f0 = cases[~bad], f0[~bad]
        if cases.size == 0:
            return
    state.f[cases] = f0
    if problem.first_step is None:
        state.h_abs[cases] = _initial_step(problem, state, cases, f0)
    else:
        span = problem.bounds[state.seg[cases]] - state.t[cases]
        state.h_abs[cases] = np.minimum(problem.first_step, span)
    state.rejected[cases] = False
    state.need_start[cases] = False
    if problem.event is not None:
        state.g[cases] = event_values(problem, state, cases, state.t[cases], state.y[cases])


def step_sizes(problem, state, cases):
    """Proposed step of each case; ends the cases whose step is too small."""
    t, h_abs = state.t[cases], state.h_abs[cases]
    min_step = 10 * (np.nextafter(t, np.inf) - t)
    fresh = ~state.rejected[cases]
    clipped = np.where(h_abs > problem.max_step, problem.max_step,
                       np.where(h_abs < min_step, min_step, h_abs))
    h_abs = np.where(fresh, clipped, h_abs)
    small = h_abs < min_step
    if np.any(small):
        fail_small_step(state, cases[small])
    keep = ~small
    cases, t, h_abs = cases[keep], t[keep], h_abs[keep]
    t_new = np.minimum(t + h_abs, problem.bounds[state.seg[cases]])
    return cases, t_new, t_new - t


def _format_times(t):
    """Times as an object array of strings, for per-case messages."""
    return np.char.mod("%.17g", t).astype(object)


def fail_small_step(state, cases):
    hint = np.where(state.nonfinite[cases],
                    "; the last trial steps gave a non-finite state or derivative", "")
    message = ("Required step size is less than spacing between numbers at t="
               + _format_times(state.t[cases]) + hint)
    state.stop(cases, FAILED, state.t[cases], message)


def write_outputs(problem, state, cases, interp, t_stop):
    """Fill the output times in ``(t_old, t_stop]`` of each case."""
    start = state.out_pos[cases]
    stop = np.searchsorted(problem.t_eval, t_stop, side="right")
    counts = stop - start
    total = int(counts.sum())
    if total == 0:
        return
    rows = np.repeat(np.arange(cases.size), counts)
    first = np.repeat(np.cumsum(counts) - counts, counts)
    k = np.repeat(start, counts) + np.arange(total) - first
    state.y_out[cases[rows], :, k] = interp(rows, problem.t_eval[k])
    state.out_pos[cases] = stop


def handle_events(problem, state, cases, interp, t_new, y_new):
    """Detect and locate terminal events; return the stop time of each case."""
    g_new = event_values(problem, state, cases, t_new, y_new)
    g_old = state.g[cases]
    state.g[cases] = g_new
    rows, comp = np.nonzero((g_old > 0) & (g_new <= 0) & state.active[cases, None])
    if rows.size == 0:
        return t_new
    roots = _find_roots(problem, cases, interp, rows, comp,
                        g_old[rows, comp], g_new[rows, comp], t_new[rows])
    order = np.lexsort((comp, roots, rows))
    first = order[np.r_[True, rows[order][1:] != rows[order][:-1]]]
    rows, comp, roots = rows[first], comp[first], roots[first]
    hit = cases[rows]
    state.t_event[hit] = roots
    state.event_index[hit] = comp
    state.y_event[hit] = interp(rows, roots)
    state.stop(hit, EVENT, roots, MESSAGES[EVENT])
    t_stop = t_new.copy()
    t_stop[rows] = roots
    return t_stop


def _find_roots(problem, cases, interp, rows, comp, g_lo, g_hi, t_hi):
    """Crossing times of event components on the dense output.

    Illinois (modified regula falsi) on brackets with ``g(lo) > 0 >= g(hi)``,
    falling back to bisection when a step fails to halve the bracket.  The
    returned ``hi`` ends satisfy ``g <= 0`` and are within
    ``4 eps max(1, |t|)`` of the crossing.
    """
    lo, hi = interp.t_old[rows].copy(), t_hi.copy()
    g_lo, g_hi = g_lo.copy(), g_hi.copy()
    last = np.zeros(rows.size, dtype=int)  # +1: lo moved last, -1: hi moved last
    width_prev = np.full(rows.size, np.inf)
    for _ in range(ROOT_MAX_ITER):
        width = hi - lo
        k = np.flatnonzero(width > 4 * EPS * np.maximum(1.0, np.abs(hi)))
        if k.size == 0:
            break
        with np.errstate(divide="ignore", invalid="ignore"):
            c = (lo[k] * g_hi[k] - hi[k] * g_lo[k]) / (g_hi[k] - g_lo[k])
        bisect = (width[k] > 0.5 * width_prev[k]) | ~(c > lo[k]) | ~(c < hi[k])
        c = np.where(bisect, 0.5 * (lo[k] + hi[k]), c)
        width_prev[k] = width[k]
        g_c = call_event(problem, cases[rows[k]], c, interp(rows[k], c))
        g_c = g_c[np.arange(k.size), comp[k]]
        _update_brackets(k, c, g_c, lo, hi, g_lo, g_hi, last)
    return hi


def _update_brackets(k, c, g_c, lo, hi, g_lo, g_hi, last):
    """Illinois update of the brackets `k` with the new point ``(c, g_c)``."""
    up = g_c > 0
    ku, kd = k[up], k[~up]
    g_hi[ku] = np.where(last[ku] == 1, 0.5 * g_hi[ku], g_hi[ku])
    lo[ku], g_lo[ku], last[ku] = c[up], g_c[up], 1
    g_lo[kd] = np.where(last[kd] == -1, 0.5 * g_lo[kd], g_lo[kd])
    hi[kd], g_hi[kd], last[kd] = c[~up], g_c[~up], -1
    exact = kd[g_c[~up] == 0]
    lo[exact] = hi[exact]


def drive(problem, state, start, attempt, callback=None):
    """The lockstep iterations, shared by the batch solvers.

    Until every case has stopped: `start` the cases that begin a segment,
    let every active case `attempt` one step, report the number of stopped
    cases to `callback`.  Returns the solution on ``problem.t_eval``.
    """
    while np.any(state.active):
        starting = np.flatnonzero(state.active & state.need_start)
        if starting.size:
            start(problem, state, starting)
        cases = np.flatnonzero(state.active)
        if cases.size:
            attempt(problem, state, cases)
        if callback is not None:
            callback(int(state.active.size - np.count_nonzero(state.active)))
    return state.solution(problem.t_eval)


def validate(rhs, t_span, y0, t_eval, rtol, atol, breakpoints, event, max_step,
              first_step, observe=None):
    """Check the arguments of :func:`solve_batch`; return ``(Problem, y0)``."""
    if not callable(rhs):
        raise TypeError(f"rhs must be callable, got {rhs!r}")
    if event is not None and not callable(event):
        raise TypeError(f"event must be callable or None, got {event!r}")
    if observe is not None and not callable(observe):
        raise TypeError(f"observe must be callable or None, got {observe!r}")
    t0, t1 = _check_span(t_span)
    y0 = _check_y0(y0)
    bps = _check_breakpoints(breakpoints, t0, t1)
    bounds = np.append(bps, t1)
    limits = np.nextafter(bounds, -np.inf)
    return Problem(
        rhs=rhs, event=event, t0=t0, bounds=bounds, limits=limits,
        t_eval=_check_t_eval(t_eval, t0, t1), rtol=_check_rtol(rtol),
        atol=_check_atol(atol, y0.shape[1]), max_step=_check_max_step(max_step),
        first_step=_check_first_step(first_step, t1 - t0), observe=observe,
    ), y0


def _check_span(t_span):
    try:
        t0, t1 = t_span
    except (TypeError, ValueError) as exc:
        raise TypeError(f"t_span must be a pair (t0, t1), got {t_span!r}") from exc
    t0, t1 = as_finite_scalar("t_span[0]", t0), as_finite_scalar("t_span[1]", t1)
    if t1 <= t0:
        raise ValueError(f"t_span must have t0 < t1, got t_span=({t0!r}, {t1!r})")
    return t0, t1


def _check_y0(y0):
    if np.ndim(y0) != 2:
        raise ValueError(
            f"y0 must be a 2-D array of shape (N, d), one row per case, got "
            f"{np.ndim(y0)} dimension(s)"
        )
    y0 = as_matrix("y0", y0)
    if y0.shape[1] == 0:
        raise ValueError(f"y0 must have d >= 1 state components, got shape {y0.shape}")
    return y0


def _check_t_eval(t_eval, t0, t1):
    t_eval = as_vector("t_eval", t_eval)
    if t_eval.size > 1:
        as_time_grid("t_eval", t_eval)
    outside = (t_eval < t0) | (t_eval > t1)
    if np.any(outside):
        k = int(np.argmax(outside))
        raise ValueError(
            f"t_eval must lie within t_span=({t0!r}, {t1!r}), got t_eval[{k}]={float(t_eval[k])!r}"
        )
    return t_eval


def _check_breakpoints(breakpoints, t0, t1):
    if breakpoints is None:
        return np.empty(0)
    bps = as_vector("breakpoints", breakpoints)
    steps = np.diff(bps)
    if np.any(steps < 0):
        k = int(np.argmax(steps < 0))
        raise ValueError(
            f"breakpoints must be sorted: breakpoints[{k}]={float(bps[k])!r} is followed by "
            f"breakpoints[{k + 1}]={float(bps[k + 1])!r}"
        )
    bps = np.unique(bps)
    return bps[(bps > t0) & (bps < t1)]


def _check_rtol(rtol):
    rtol = as_positive("rtol", rtol)
    if rtol < 100 * EPS:
        warnings.warn(f"rtol={rtol!r} is too small; using rtol={100 * EPS!r}",
                      RuntimeWarning, stacklevel=4)
        rtol = 100 * EPS
    return rtol


def _check_atol(atol, d):
    if np.ndim(atol) == 0:
        return as_positive("atol", atol)
    atol = as_vector("atol", atol, d)
    if np.any(atol <= 0):
        k = int(np.argmax(atol <= 0))
        raise ValueError(f"atol must be > 0, got atol[{k}]={float(atol[k])!r}")
    return atol


def _check_max_step(max_step):
    if isinstance(max_step, numbers.Real) and max_step == np.inf:
        return np.inf
    return as_positive("max_step", max_step)


def _check_first_step(first_step, length):
    if first_step is None:
        return None
    first_step = as_positive("first_step", first_step)
    if first_step > length:
        raise ValueError(
            f"first_step must not exceed t1 - t0={length!r}, got first_step={first_step!r}"
        )
    return first_step


def record_step(problem, state, cases, interp, t_new, y_new):
    """Events and output times of the accepted steps of `cases` (before ``state.t`` moves)."""
    t_stop = t_new
    if problem.event is not None:
        t_stop = handle_events(problem, state, cases, interp, t_new, y_new)
    write_outputs(problem, state, cases, interp, t_stop)
    if problem.observe is not None:  # the accepted steps of the cases that go on
        going = state.active[cases]
        problem.observe(cases[going], state.t[cases[going]], state.y[cases[going]],
                        t_new[going], y_new[going])


def end_segments(problem, state, cases, t_new):
    """Stop the cases that reached the end; move those at a breakpoint to the next segment."""
    running = state.active[cases]
    at_end = running & (t_new == problem.bounds[state.seg[cases]])
    last = state.seg[cases] == problem.bounds.size - 1
    done = at_end & last
    state.stop(cases[done], FINISHED, t_new[done], MESSAGES[FINISHED])
    restart = cases[at_end & ~last]
    state.seg[restart] += 1
    state.need_start[restart] = True

