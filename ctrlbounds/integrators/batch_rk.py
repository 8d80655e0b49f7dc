"""Vectorized Dormand-Prince 5(4) integration of many independent ODE cases.

A parameter sweep integrates ``N`` closed loops of identical structure.
:func:`solve_batch` advances them together: one call of the right-hand side
evaluates every active case, each case keeping its own time and step size.
The method is the one of ``scipy.integrate.RK45`` (Dormand-Prince tableau,
embedded 4th-order error estimate, RMS error norm per case, the same
step-size controller and initial step selection, Shampine's quartic dense
output), so each case follows the step sequence scipy's ``RK45`` would take
on that case alone.  On top of scipy's solver:

* breakpoints (jumps of zero-order-held inputs) shared by all cases: a case
  never steps across one; it lands on it and restarts like a fresh
  ``solve_ivp`` call on the next segment;
* terminal events per case, located on the dense output;
* failures (step size too small, non-finite right-hand side) stop only the
  failing case.

The result is a frozen :class:`BatchSolution`.

Examples
--------
Exponential decays with one rate per case; the right-hand side receives the
case index of each row, so per-case parameters are looked up by it:

>>> import numpy as np
>>> rates = np.array([0.5, 1.0, 2.0])
>>> def rhs(t, x, cases):
...     return -rates[cases, None] * x
>>> sol = solve_batch(rhs, (0.0, 2.0), np.ones((3, 1)), t_eval=[0.0, 1.0, 2.0],
...                   rtol=1e-9, atol=1e-12)
>>> bool(np.allclose(sol.y[:, 0, -1], np.exp(-2 * rates)))
True
>>> sol.status.tolist()
[0, 0, 0]
"""

from __future__ import annotations

import numbers
import warnings
from dataclasses import dataclass
from typing import Callable, Optional

import numpy as np

from .._validation import as_finite_scalar, as_matrix, as_positive, as_time_grid, as_vector

__all__ = ["BatchSolution", "solve_batch"]

# Dormand-Prince 5(4) pair (Dormand & Prince, 1980) with the quartic dense
# output of Shampine (1986): the coefficients of scipy.integrate.RK45.
_C = np.array([0, 1 / 5, 3 / 10, 4 / 5, 8 / 9, 1])
_A = [
    np.array([]),
    np.array([1 / 5]),
    np.array([3 / 40, 9 / 40]),
    np.array([44 / 45, -56 / 15, 32 / 9]),
    np.array([19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729]),
    np.array([9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656]),
]
_B = np.array([35 / 384, 0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84])
_E = np.array([-71 / 57600, 0, 71 / 16695, -71 / 1920, 17253 / 339200, -22 / 525, 1 / 40])
_P = np.array([
    [1, -8048581381 / 2820520608, 8663915743 / 2820520608, -12715105075 / 11282082432],
    [0, 0, 0, 0],
    [0, 131558114200 / 32700410799, -68118460800 / 10900136933, 87487479700 / 32700410799],
    [0, -1754552775 / 470086768, 14199869525 / 1410260304, -10690763975 / 1880347072],
    [0, 127303824393 / 49829197408, -318862633887 / 49829197408,
     701980252875 / 199316789632],
    [0, -282668133 / 205662961, 2019193451 / 616988883, -1453857185 / 822651844],
    [0, 40617522 / 29380423, -110615467 / 29380423, 69997945 / 29380423],
])
_N_STAGES = 6
_ERROR_ORDER = 4  # order of the embedded error estimator
_EXPONENT = -1.0 / (_ERROR_ORDER + 1)
_SAFETY = 0.9
_MIN_FACTOR = 0.2
_MAX_FACTOR = 10.0
_EPS = np.finfo(float).eps
_ROOT_MAX_ITER = 200

_FINISHED, _EVENT, _FAILED = 0, 1, -1
_MESSAGES = {
    _FINISHED: "The solver successfully reached the end of the integration interval.",
    _EVENT: "A termination event occurred.",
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
class _Problem:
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


class _State:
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
        self.status = np.full(n, _FINISHED)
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


# ---------------------------------------------------------------------------
# Calls of the user functions
# ---------------------------------------------------------------------------


def _call_rhs(problem, state, cases, t, x, t_lim=None):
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


def _call_event(problem, cases, t, x):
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


def _event_values(problem, state, cases, t, x):
    """Event values of `cases` at their states; fails non-finite ones.

    Creates ``state.g`` on the first call and checks that later calls
    return as many components.
    """
    g = _call_event(problem, cases, t, x)
    if state.g is None:
        state.g = np.zeros((state.t.size, g.shape[1]))
    if g.shape[1] != state.g.shape[1]:
        raise ValueError(
            f"event must return {state.g.shape[1]} components every call, got {g.shape[1]}"
        )
    bad = ~np.all(np.isfinite(g), axis=1)
    if np.any(bad):
        state.stop(cases[bad], _FAILED, t[bad],
                   "event returned a non-finite value at t=" + _format_times(t[bad]))
    return g


# ---------------------------------------------------------------------------
# Steps
# ---------------------------------------------------------------------------


def _combine(coeffs, K):
    """``sum_s coeffs[s] * K[s]`` for stages ``K`` of shape (S, n, d)."""
    s = len(coeffs)
    return (coeffs @ K[:s].reshape(s, -1)).reshape(K.shape[1:])


def _rms(x):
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
        d0, d1 = _rms(y / scale), _rms(f0 / scale)
        h0 = np.where((d0 < 1e-5) | (d1 < 1e-5), 1e-6, 0.01 * d0 / d1)
        h0 = np.minimum(h0, span)
        f1 = _call_rhs(problem, state, cases, t + h0, y + h0[:, None] * f0)
        d2 = _rms((f1 - f0) / scale) / h0
        flat = (d1 <= 1e-15) & (d2 <= 1e-15)
        h1 = np.where(flat, np.maximum(1e-6, h0 * 1e-3),
                      (0.01 / np.fmax(d1, d2)) ** (1 / (_ERROR_ORDER + 1)))
    return np.fmin(np.minimum(np.minimum(100 * h0, span), problem.max_step), h1)


def _start_segments(problem, state, cases):
    """(Re)start `cases` at a segment start, as a fresh ``solve_ivp`` would."""
    f0 = _call_rhs(problem, state, cases, state.t[cases], state.y[cases])
    bad = ~np.all(np.isfinite(f0), axis=1)
    if np.any(bad):
        failed = cases[bad]
        state.stop(failed, _FAILED, state.t[failed],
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
        state.g[cases] = _event_values(problem, state, cases, state.t[cases], state.y[cases])


def _step_sizes(problem, state, cases):
    """Proposed step of each case; ends the cases whose step is too small."""
    t, h_abs = state.t[cases], state.h_abs[cases]
    min_step = 10 * (np.nextafter(t, np.inf) - t)
    fresh = ~state.rejected[cases]
    clipped = np.where(h_abs > problem.max_step, problem.max_step,
                       np.where(h_abs < min_step, min_step, h_abs))
    h_abs = np.where(fresh, clipped, h_abs)
    small = h_abs < min_step
    if np.any(small):
        _fail_small_step(state, cases[small])
    keep = ~small
    cases, t, h_abs = cases[keep], t[keep], h_abs[keep]
    t_new = np.minimum(t + h_abs, problem.bounds[state.seg[cases]])
    return cases, t_new, t_new - t


def _format_times(t):
    """Times as an object array of strings, for per-case messages."""
    return np.char.mod("%.17g", t).astype(object)


def _fail_small_step(state, cases):
    hint = np.where(state.nonfinite[cases],
                    "; the last trial steps gave a non-finite state or derivative", "")
    message = ("Required step size is less than spacing between numbers at t="
               + _format_times(state.t[cases]) + hint)
    state.stop(cases, _FAILED, state.t[cases], message)


def _rk_stages(problem, state, cases, h):
    """One Dormand-Prince step of size `h` per case.

    Returns ``y_new`` and the stages ``K`` of shape (7, n, d); ``K[6]`` is
    the derivative at the new state (FSAL).
    """
    t, y = state.t[cases], state.y[cases]
    t_lim = problem.limits[state.seg[cases]]
    hc = h[:, None]
    K = np.empty((_N_STAGES + 1,) + y.shape)
    K[0] = state.f[cases]
    with np.errstate(over="ignore", invalid="ignore"):
        for s in range(1, _N_STAGES):
            y_s = y + _combine(_A[s], K) * hc
            K[s] = _call_rhs(problem, state, cases, t + _C[s] * h, y_s, t_lim)
        y_new = y + hc * _combine(_B, K)
        K[_N_STAGES] = _call_rhs(problem, state, cases, t + h, y_new, t_lim)
    return y_new, K


def _error_norm(problem, y, y_new, K, h):
    """Scaled RMS norm of the embedded error estimate of each case."""
    with np.errstate(over="ignore", invalid="ignore"):
        err = _combine(_E, K) * h[:, None]
        scale = problem.atol + np.maximum(np.abs(y), np.abs(y_new)) * problem.rtol
        return _rms(err / scale)


def _step_factors(error_norm, rejected_before):
    """Step-size factors of scipy's controller; NaN norms count as rejections."""
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        raw = _SAFETY * error_norm ** _EXPONENT
    grow = np.where(error_norm == 0, _MAX_FACTOR, np.minimum(_MAX_FACTOR, raw))
    grow = np.where(rejected_before, np.minimum(1.0, grow), grow)
    shrink = np.fmax(_MIN_FACTOR, raw)
    return grow, shrink


def _attempt_steps(problem, state, cases):
    """Let every case in `cases` attempt one step and process the outcome."""
    cases, t_new, h = _step_sizes(problem, state, cases)
    if cases.size == 0:
        return
    y_new, K = _rk_stages(problem, state, cases, h)
    error_norm = _error_norm(problem, state.y[cases], y_new, K, h)
    finite = (np.isfinite(error_norm) & np.all(np.isfinite(y_new), axis=1)
              & np.all(np.isfinite(K[-1]), axis=1))
    ok = finite & (error_norm < 1)
    grow, shrink = _step_factors(error_norm, state.rejected[cases])
    state.h_abs[cases] = h * np.where(ok, grow, shrink)
    state.rejected[cases] = ~ok
    state.nonfinite[cases] = ~finite
    if np.all(ok):
        _accept(problem, state, cases, t_new, h, y_new, K)
    elif np.any(ok):
        _accept(problem, state, cases[ok], t_new[ok], h[ok], y_new[ok], K[:, ok])


# ---------------------------------------------------------------------------
# Accepted steps: dense output, events, segment ends
# ---------------------------------------------------------------------------


class _Interpolant:
    """Dense output over the accepted step of each case (scipy's ``P``)."""

    def __init__(self, t_old, h, y_old, K):
        self.t_old, self.h, self.y_old = t_old, h, y_old
        self.Q = (_P.T @ K.reshape(K.shape[0], -1)).reshape((4,) + K.shape[1:])

    def __call__(self, rows, t):
        """States of the steps `rows` (local indices) at times `t`."""
        x = ((t - self.t_old[rows]) / self.h[rows])[:, None]
        Q = self.Q[:, rows]
        poly = x * (Q[0] + x * (Q[1] + x * (Q[2] + x * Q[3])))
        return self.y_old[rows] + self.h[rows, None] * poly


def _accept(problem, state, cases, t_new, h, y_new, K):
    """Advance the cases whose step was accepted."""
    interp = _Interpolant(state.t[cases], h, state.y[cases], K)
    t_stop = t_new
    if problem.event is not None:
        t_stop = _handle_events(problem, state, cases, interp, t_new, y_new)
    _write_outputs(problem, state, cases, interp, t_stop)
    state.t[cases], state.y[cases], state.f[cases] = t_new, y_new, K[-1]
    running = state.active[cases]
    at_end = running & (t_new == problem.bounds[state.seg[cases]])
    last = state.seg[cases] == problem.bounds.size - 1
    state.stop(cases[at_end & last], _FINISHED, t_new[at_end & last], _MESSAGES[_FINISHED])
    restart = cases[at_end & ~last]
    state.seg[restart] += 1
    state.need_start[restart] = True


def _write_outputs(problem, state, cases, interp, t_stop):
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


def _handle_events(problem, state, cases, interp, t_new, y_new):
    """Detect and locate terminal events; return the stop time of each case."""
    g_new = _event_values(problem, state, cases, t_new, y_new)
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
    state.stop(hit, _EVENT, roots, _MESSAGES[_EVENT])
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
    for _ in range(_ROOT_MAX_ITER):
        width = hi - lo
        k = np.flatnonzero(width > 4 * _EPS * np.maximum(1.0, np.abs(hi)))
        if k.size == 0:
            break
        with np.errstate(divide="ignore", invalid="ignore"):
            c = (lo[k] * g_hi[k] - hi[k] * g_lo[k]) / (g_hi[k] - g_lo[k])
        bisect = (width[k] > 0.5 * width_prev[k]) | ~(c > lo[k]) | ~(c < hi[k])
        c = np.where(bisect, 0.5 * (lo[k] + hi[k]), c)
        width_prev[k] = width[k]
        g_c = _call_event(problem, cases[rows[k]], c, interp(rows[k], c))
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


# ---------------------------------------------------------------------------
# Public entry point
# ---------------------------------------------------------------------------


def solve_batch(rhs, t_span, y0, *, t_eval, rtol=1e-6, atol=1e-9, breakpoints=None,
                event=None, max_step=np.inf, first_step=None):
    """Integrate ``N`` independent ODE cases together with Dormand-Prince 5(4).

    Each case ``i`` solves ``x_i' = rhs(t, x_i)`` from ``y0[i]`` with its own
    adaptive step and time, following the algorithm of
    ``scipy.integrate.solve_ivp(method="RK45")`` (same tableau, error
    estimate, per-case RMS error norm, step controller with safety 0.9 and
    factors in [0.2, 10], initial step selection, dense output).  All active
    cases advance in lockstep iterations, in which every case attempts one
    step of its own size; finished cases are no longer computed.

    Parameters
    ----------
    rhs : callable
        ``rhs(t, x, cases) -> dx``, vectorized over cases: ``t`` of shape
        ``(n,)`` (each row has its own time), ``x`` of shape ``(n, d)`` and
        ``cases`` an int array of shape ``(n,)`` giving the case index
        (row of `y0`) of each row.  Only the rows of active cases are passed,
        so per-case parameters must be looked up with ``cases``.  Returns
        an array of shape ``(n, d)``.  Within a segment ``[b_k, b_{k+1})``
        between breakpoints (or the last one, ending at ``t1``) it is
        evaluated only at times ``< b_{k+1}``: a stage landing on
        ``b_{k+1}`` is evaluated one ulp before it, so a right-continuous
        held input contributes its value on the segment (its left limit).
    t_span : (float, float)
        ``(t0, t1)`` with ``t0 < t1``.
    y0 : array_like, shape (N, d)
        Finite initial states, one row per case, ``d >= 1``.
    t_eval : array_like, shape (M,)
        Increasing output times within `t_span`, shared by all cases.
    rtol : float, optional
        Relative tolerance, > 0; values below ``100 eps`` are raised to it
        with a warning (as scipy does).
    atol : float or array_like, shape (d,), optional
        Absolute tolerance(s), > 0.
    breakpoints : array_like, shape (K,), optional
        Non-decreasing times where `rhs` is discontinuous (e.g. the
        :meth:`~ctrlbounds.simulation.signals.Signal.breakpoints` of a held
        noise).  Those inside ``(t0, t1)`` split the interval into segments;
        each case lands exactly on every breakpoint and restarts there with
        a fresh derivative and initial step, matching a chain of
        ``solve_ivp`` calls, one per segment.
    event : callable, optional
        ``event(t, x, cases) -> g`` of shape ``(n, q)`` (or ``(n,)`` for
        ``q = 1``), arguments as for `rhs`.  A case terminates when a
        component crosses from ``g > 0`` to ``g <= 0`` during a step
        (direction -1; a component that starts ``<= 0`` must first become
        positive).  The crossing is located on the dense output to within
        ``4 eps max(1, |t|)``; the earliest component wins.  As in a fresh
        ``solve_ivp`` call per segment, the event values are re-evaluated at
        every segment start.
    max_step : float, optional
        Largest step size, > 0 (default no limit).
    first_step : float, optional
        Initial step size at the start of every segment (clipped to the
        segment length), ``0 < first_step <= t1 - t0``.  By default it is
        selected as in scipy.

    Returns
    -------
    BatchSolution
        Output states ``y`` of shape ``(N, d, M)`` (NaN after a case ended
        early), per-case ``status`` (0 end reached, 1 terminal event,
        -1 failed), ``t_end``, ``t_event``, ``event_index``, ``y_event``,
        ``nfev`` and ``message``.

    Notes
    -----
    A case fails (status -1, the others carry on) when its step size falls
    below ``10 ulp(t)`` (about ``10 eps |t|``).  Trial steps with a
    non-finite state, derivative or error estimate are rejected with the
    smallest step factor, so a case whose right-hand side blows up ends this
    way; the message then says so (numpy's floating-point warnings are
    silenced during the trial stages).  A non-finite derivative at the
    start of a segment fails the case at once, and so does a non-finite
    event value.  Exceptions raised by `rhs` or `event` (programming
    errors) propagate.

    The right-hand side takes the case indices because only active rows are
    passed; a two-argument ``rhs(t, x)`` raises ``TypeError`` on the first
    call instead of silently mixing up per-case parameters.

    Examples
    --------
    Two harmonic oscillators with frequencies 1 and 2, stopped when their
    position first crosses zero downwards:

    >>> import numpy as np
    >>> w = np.array([1.0, 2.0])
    >>> def rhs(t, x, cases):
    ...     return np.column_stack([x[:, 1], -w[cases] ** 2 * x[:, 0]])
    >>> sol = solve_batch(rhs, (0.0, 5.0), [[1.0, 0.0], [1.0, 0.0]],
    ...                   t_eval=np.linspace(0, 5, 11), rtol=1e-10, atol=1e-12,
    ...                   event=lambda t, x, cases: x[:, :1])
    >>> np.round(sol.t_event / (np.pi / 2), 8).tolist(), sol.status.tolist()
    ([1.0, 0.5], [1, 1])
    """
    problem, y0 = _validate(rhs, t_span, y0, t_eval, rtol, atol, breakpoints, event,
                            max_step, first_step)
    return _drive(problem, _State(problem, y0), _start_segments, _attempt_steps)


def _drive(problem, state, start, attempt, callback=None):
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


# ---------------------------------------------------------------------------
# Validation
# ---------------------------------------------------------------------------


def _validate(rhs, t_span, y0, t_eval, rtol, atol, breakpoints, event, max_step,
              first_step):
    """Check the arguments of :func:`solve_batch`; return ``(_Problem, y0)``."""
    if not callable(rhs):
        raise TypeError(f"rhs must be callable, got {rhs!r}")
    if event is not None and not callable(event):
        raise TypeError(f"event must be callable or None, got {event!r}")
    t0, t1 = _check_span(t_span)
    y0 = _check_y0(y0)
    bps = _check_breakpoints(breakpoints, t0, t1)
    bounds = np.append(bps, t1)
    limits = np.nextafter(bounds, -np.inf)
    return _Problem(
        rhs=rhs, event=event, t0=t0, bounds=bounds, limits=limits,
        t_eval=_check_t_eval(t_eval, t0, t1), rtol=_check_rtol(rtol),
        atol=_check_atol(atol, y0.shape[1]), max_step=_check_max_step(max_step),
        first_step=_check_first_step(first_step, t1 - t0),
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
    if rtol < 100 * _EPS:
        warnings.warn(f"rtol={rtol!r} is too small; using rtol={100 * _EPS!r}",
                      RuntimeWarning, stacklevel=4)
        rtol = 100 * _EPS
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
