"""What actuator and what computer does a design need: two bisections on simulations.

:func:`smallest_input_limit` finds the smallest symmetric limit ``|u| <= U``
and :func:`largest_sample_period` the largest sampling period ``h`` for
which the corridor still holds over the horizon, from the given initial
state(s) under the given disturbance(s).  Both are *simulated* answers (for
these cases, this horizon), never certificates; both assume that the
corridor holds on one side of a threshold and fails on the other, and they
report every value they tried with its margin, so a result that is not
monotone shows in :attr:`SearchResult.tried`.
"""

from __future__ import annotations

import numbers
from dataclasses import dataclass

import numpy as np

from ..engine.closed_loop import closed_loop
from ..engine.sampled import sampled
from ..simulation.simulate import simulate

__all__ = ["SearchResult", "smallest_input_limit", "largest_sample_period"]


@dataclass(frozen=True)
class SearchResult:
    """What a deployment search found, on what bracket.

    Result of :func:`smallest_input_limit` or :func:`largest_sample_period`.

    ``float(result)`` is :attr:`value`.

    Attributes
    ----------
    quantity : str
        ``"U"`` (symmetric input limit) or ``"h"`` (sampling period).
    value : float
        The smallest ``U`` / largest ``h`` at which the corridor held over
        the horizon in every case; ``nan`` when no tried value held.
    bracket : (float, float)
        The final bracket: ``value`` held, the other end failed (for ``U``:
        ``(failed, held)``; for ``h``: ``(held, failed)``, ``failed = inf``
        when the corridor held up to the horizon).
    searched : (float, float)
        The range the search could cover (stated in the function's docstring).
    resolution : float
        Relative width at which the bisection stopped:
        ``|held - failed| <= resolution * value``.
    simulations : int
        Simulations run (each case at each tried value counts one).
    tried : tuple of (float, bool, float)
        ``(value, held, min_margin)`` in the order tried (min over cases;
        ``U = inf`` is the run without limits).
    note : str
        How the search ended, in words (with the number of runs the solver
        gave up on inside the corridor: those count as not held, margin nan).

    Examples
    --------
    >>> r = SearchResult("h", 0.2, (0.2, 0.25), (1e-4, 1.0), 0.1, 3,
    ...                  ((0.1, True, 0.3), (0.2, True, 0.1), (0.25, False, 0.0)), "")
    >>> float(r), r.margins()[1].tolist()
    (0.2, [0.3, 0.1, 0.0])
    """

    quantity: str
    value: float
    bracket: tuple
    searched: tuple
    resolution: float
    simulations: int
    tried: tuple
    note: str

    def __float__(self):
        return float(self.value)

    def margins(self):
        """``(values, min_margin)`` of the tried values, sorted by value (for a trade-off plot)."""
        data = sorted((v, m) for v, _, m in self.tried)
        return np.array([d[0] for d in data]), np.array([d[1] for d in data])


def _resolution(resolution):
    if isinstance(resolution, bool) or not isinstance(resolution, numbers.Real) \
            or not 0 < resolution < 1:
        raise ValueError(f"resolution must be a relative width in (0, 1), got {resolution!r}")
    return float(resolution)


def _cases(f, x0, cases):
    if cases is None:
        if x0 is None:
            raise ValueError("x0 is required (the plant's initial state), or cases=[(f, x0), ...]")
        return [(f, x0)]
    cases = list(cases)
    if not cases or any(not isinstance(c, (tuple, list)) or len(c) != 2 for c in cases):
        raise ValueError("cases must be a non-empty sequence of (f, x0) pairs")
    return cases


class _Trial:
    """Runs the cases for one value; records what was tried."""

    def __init__(self, build, T, cases, options):
        self.build, self.T, self.cases, self.options = build, T, cases, options
        self.tried, self.simulations, self.failures = [], 0, 0

    def __call__(self, value):
        clsys = self.build(value)
        worst = np.inf
        held = True
        resp = None
        for f, x0 in self.cases:
            self.simulations += 1
            try:
                resp = simulate(clsys, self.T, x0=x0, f=f, on_exit="return", **self.options)
            except RuntimeError:  # the solver gave up inside the corridor: not established
                self.failures += 1
                held, worst = False, float("nan")
                break
            worst = min(worst, resp.min_margin if resp.inside else min(resp.min_margin, 0.0))
            if not resp.inside:
                held = False
                break
        self.tried.append((float(value), held, float(worst)))
        return held, resp


def _failures(trial):
    if not trial.failures:
        return ""
    return (f"; {trial.failures} run(s) ended by a solver failure inside the corridor, "
            "counted as not held")


def _options(method, rtol, atol, measurement_noise):
    return {key: value for key, value in (("method", method), ("rtol", rtol), ("atol", atol),
                                          ("measurement_noise", measurement_noise))
            if value is not None}


def _bisect(trial, good, bad, resolution):
    """Halve the bracket between `good` (held) and `bad` (failed) down to ``resolution * good``.

    Either may be the larger one; returns the final ``(good, bad)``.
    """
    while abs(bad - good) > resolution * good:
        mid = 0.5 * (good + bad)
        if trial(mid)[0]:
            good = mid
        else:
            bad = mid
    return good, bad


def smallest_input_limit(plant, phi, ctrl, T, f=None, x0=None, *, cases=None, resolution=1e-3,
                         factor=1.05, anti_windup=None, tracking_time=None,
                         measurement_noise=None, method=None, rtol=None, atol=None):
    """Smallest symmetric limit ``|u_i| <= U`` that keeps the corridor.

    What is found: the smallest ``U`` on the bisection's grid for which the
    corridor held over `T` from `x0` under `f` (every case), with the plant
    receiving ``sat(u)`` (:func:`~ctrlbounds.closed_loop`'s ``u_limits``,
    the same ``U`` for every input).  Bracket: ``(0, U_hi]`` with
    ``U_hi = factor * max|u|`` of the unlimited run(s) (where the limit is
    never active, checked by a simulation); ``U = 0`` is taken to fail
    without simulating it.  Bisection until ``held - failed <=
    resolution * held``.

    Parameters
    ----------
    plant, phi, ctrl
        As for :func:`~ctrlbounds.closed_loop` (`ctrl` may be
        :func:`~ctrlbounds.sampled`).
    T : float or array_like
        Horizon or output times, as for :func:`~ctrlbounds.simulate`.
    f : optional
        Disturbance, as for :func:`~ctrlbounds.simulate`.
    x0 : array_like
        Initial state.
    cases : sequence of (f, x0), optional
        Several cases instead of `f`, `x0` (e.g. a sweep's); the corridor
        must hold in all of them.
    resolution : float, optional
        Relative width of the final bracket (default ``1e-3``).
    factor : float, optional
        ``U_hi`` over the unlimited peak (default 1.05).
    anti_windup, tracking_time
        As for :func:`~ctrlbounds.closed_loop`.
    measurement_noise : Signal, optional
    method, rtol, atol : optional
        Passed to :func:`~ctrlbounds.simulate`.

    Returns
    -------
    SearchResult
        ``quantity="U"``.

    Raises
    ------
    ValueError
        If the unlimited loop already leaves its corridor (no limit can
        help), or an argument is out of range.

    Examples
    --------
    >>> import numpy as np, ctrlbounds as cb
    >>> A, B, L = [[0.0]], [[1.0]], [[1.0]]
    >>> plant = cb.linear_plant(A, B, L, D=[[1.0]])
    >>> phi = cb.eps_transform(cb.Corridor(-1.0, 1.0))
    >>> ctrl = cb.state_feedback(A, B, L, K=2.0)
    >>> res = cb.smallest_input_limit(plant, phi, ctrl, 3.0, f=0.5, x0=[0.0],
    ...                               resolution=1e-2)
    >>> 0.16 < res.value < 0.18, res.bracket[0] < res.value
    (True, True)
    """
    resolution = _resolution(resolution)
    if not (isinstance(factor, numbers.Real) and factor >= 1):
        raise ValueError(f"factor must be a number >= 1, got {factor!r}")
    cases = _cases(f, x0, cases)
    options = _options(method, rtol, atol, measurement_noise)
    free = _Trial(lambda _: closed_loop(plant, phi, ctrl), T, cases, options)
    peak = 0.0
    for case in cases:
        free.cases = [case]
        held, resp = free(np.inf)
        if not held:
            raise ValueError(
                f"the loop without input limits already leaves its corridor at t={resp.t_exit:.6g} "
                f"(case x0={np.round(np.asarray(case[1], dtype=float), 6).tolist()}): no input "
                "limit can keep it")
        peak = max(peak, float(np.max(np.abs(resp.u_demand))))
    trial = _Trial(lambda U: closed_loop(plant, phi, ctrl, u_limits=(-U, U), anti_windup=anti_windup,
                                         tracking_time=tracking_time), T, cases, options)
    trial.simulations, trial.tried = free.simulations, free.tried
    hi = factor * peak if peak > 0 else 1.0
    searched = (0.0, hi)
    if not trial(hi)[0]:
        raise ValueError(
            f"the corridor does not hold with |u| <= {hi:.6g} ({factor} times the unlimited "
            "peak): the limit is active between output times; pass a finer T or a larger factor")
    hi, lo = _bisect(trial, hi, 0.0, resolution)
    return SearchResult("U", hi, (lo, hi), searched, resolution, trial.simulations,
                        tuple(trial.tried),
                        f"bisection on (0, {searched[1]:.6g}]: |u| <= {hi:.6g} held, "
                        f"{lo:.6g} failed (unlimited peak {peak:.6g})" + _failures(trial))


def largest_sample_period(plant, phi, ctrl, T, f=None, x0=None, *, cases=None, u_limits=None,
                          resolution=1e-3, h_start=None, h_min=None, anti_windup=None,
                          tracking_time=None, measurement_noise=None, method=None, rtol=None,
                          atol=None):
    """Largest sampling period ``h`` of `ctrl` that keeps the corridor.

    What is found: the largest ``h`` on the search's grid for which the
    loop with ``cb.sampled(ctrl, h)`` (zero-order hold, samples at
    ``T[0] + k h``) held its corridor over `T` from `x0` under `f` (every
    case).  Bracket: from ``h_start`` (default ``span / 1000``) the period
    is doubled while the corridor holds (at most up to the horizon
    ``span``) or halved while it fails (down to ``h_min``, default
    ``span * 1e-6``); then bisection until ``failed - held <=
    resolution * held``.  If the corridor holds at ``h = span`` (one
    sample), that is the value, with ``failed = inf``.

    Parameters
    ----------
    plant, phi, ctrl
        As for :func:`~ctrlbounds.closed_loop`; `ctrl` continuous-time.
    T : float or array_like
        Horizon or output times.
    f : optional
        Disturbance.
    x0 : array_like
        Initial state.
    cases : sequence of (f, x0), optional
        Several cases; the corridor must hold in all.
    u_limits : (u_min, u_max), optional
        Input limits of the loop (as for :func:`~ctrlbounds.closed_loop`).
    resolution : float, optional
        Relative width of the final bracket (default ``1e-3``).
    h_start, h_min : float, optional
        First period tried and the smallest one.
    anti_windup, tracking_time, measurement_noise, method, rtol, atol
        As for :func:`~ctrlbounds.closed_loop` and :func:`~ctrlbounds.simulate`.

    Returns
    -------
    SearchResult
        ``quantity="h"``; ``value`` is nan when even ``h_min`` failed.

    Examples
    --------
    >>> import numpy as np, ctrlbounds as cb
    >>> A, B, L = [[0.0]], [[1.0]], [[1.0]]
    >>> plant = cb.linear_plant(A, B, L, D=[[1.0]])
    >>> phi = cb.eps_transform(cb.Corridor(-1.0, 1.0))
    >>> ctrl = cb.state_feedback(A, B, L, K=2.0)
    >>> res = cb.largest_sample_period(plant, phi, ctrl, 4.0, f=lambda t: np.sin(5 * t),
    ...                                x0=[0.0], resolution=0.05)
    >>> res.quantity, 0.3 < res.value < 0.6
    ('h', True)
    """
    resolution = _resolution(resolution)
    cases = _cases(f, x0, cases)
    grid = np.linspace(0.0, float(T), 2001) if np.ndim(T) == 0 else np.asarray(T, dtype=float)
    span = float(grid[-1] - grid[0])
    h = span / 1000 if h_start is None else float(h_start)
    floor = span * 1e-6 if h_min is None else float(h_min)
    if not 0 < floor <= h <= span:
        raise ValueError(f"need 0 < h_min <= h_start <= horizon {span:g}, got h_min={floor!r}, "
                         f"h_start={h!r}")
    trial = _Trial(lambda hh: closed_loop(plant, phi, sampled(ctrl, hh), u_limits=u_limits,
                                          anti_windup=anti_windup, tracking_time=tracking_time),
                   grid, cases, _options(method, rtol, atol, measurement_noise))
    held_h, failed_h = None, None
    if trial(h)[0]:
        held_h = h
        while held_h < span:
            nxt = min(2 * held_h, span)
            if trial(nxt)[0]:
                held_h = nxt
            else:
                failed_h = nxt
                break
    else:
        failed_h = h
        while failed_h / 2 >= floor:
            nxt = failed_h / 2
            if trial(nxt)[0]:
                held_h = nxt
                break
            failed_h = nxt
    searched = (floor, span)
    if held_h is None:
        return SearchResult("h", float("nan"), (float("nan"), failed_h), searched, resolution,
                            trial.simulations, tuple(trial.tried),
                            f"no period down to h_min={floor:.3g} held")
    if failed_h is None:
        return SearchResult("h", held_h, (held_h, float("inf")), searched, resolution,
                            trial.simulations, tuple(trial.tried),
                            "held with a single sample over the horizon")
    held_h, failed_h = _bisect(trial, held_h, failed_h, resolution)
    return SearchResult("h", held_h, (held_h, failed_h), searched, resolution, trial.simulations,
                        tuple(trial.tried),
                        f"doubling/halving from {h:.3g}, then bisection: h={held_h:.6g} held, "
                        f"{failed_h:.6g} failed" + _failures(trial))
