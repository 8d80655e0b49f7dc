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

import numpy as np

from . import batch_driver as _driver
from .batch_driver import BatchSolution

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


# ---------------------------------------------------------------------------
# Steps
# ---------------------------------------------------------------------------


def _combine(coeffs, K):
    """``sum_s coeffs[s] * K[s]`` for stages ``K`` of shape (S, n, d)."""
    s = len(coeffs)
    return (coeffs @ K[:s].reshape(s, -1)).reshape(K.shape[1:])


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
            K[s] = _driver.call_rhs(problem, state, cases, t + _C[s] * h, y_s, t_lim)
        y_new = y + hc * _combine(_B, K)
        K[_N_STAGES] = _driver.call_rhs(problem, state, cases, t + h, y_new, t_lim)
    return y_new, K


def _error_norm(problem, y, y_new, K, h):
    """Scaled RMS norm of the embedded error estimate of each case."""
    with np.errstate(over="ignore", invalid="ignore"):
        err = _combine(_E, K) * h[:, None]
        scale = problem.atol + np.maximum(np.abs(y), np.abs(y_new)) * problem.rtol
        return _driver.rms(err / scale)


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
    cases, t_new, h = _driver.step_sizes(problem, state, cases)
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
# Accepted steps: the dense output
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
    _driver.record_step(problem, state, cases, interp, t_new, y_new)
    state.t[cases], state.y[cases], state.f[cases] = t_new, y_new, K[-1]
    _driver.end_segments(problem, state, cases, t_new)


# ---------------------------------------------------------------------------
# Public entry point
# ---------------------------------------------------------------------------


def solve_batch(rhs, t_span, y0, *, t_eval, rtol=1e-6, atol=1e-9, breakpoints=None,
                event=None, max_step=np.inf, first_step=None, callback=None, observe=None):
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
    callback : callable, optional
        ``callback(done)`` after every lockstep iteration with the number of
        cases that have stopped (for a progress bar).
    observe : callable, optional
        ``observe(cases, t_old, y_old, t_new, y_new)`` after every accepted
        step of the cases that go on (the sweeps find their extrema there).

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
    problem, y0 = _driver.validate(rhs, t_span, y0, t_eval, rtol, atol, breakpoints, event,
                            max_step, first_step, observe)
    return _driver.drive(problem, _driver.State(problem, y0), _driver.start_segments,
                         _attempt_steps, callback)
