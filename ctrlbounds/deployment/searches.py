"""What actuator and what computer does a design need: two bisections on simulations.

:func:`smallest_input_limit` finds the smallest symmetric limit ``|u| <= U``
(or the smallest common scale of per-input limit shapes the user gives)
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
from typing import Optional

import numpy as np

from ..engine.closed_loop import closed_loop
from ..engine.sampled import sampled
from ..simulation.options import DEFAULTS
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
        ``"U"`` (symmetric input limit), ``"scale"`` (the common factor of
        per-input limit shapes) or ``"h"`` (sampling period).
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
    limits : ((float, ...), (float, ...)) or None
        For an input-limit search, the limits ``(u_min, u_max)`` found, one
        entry per input (``value`` times the shape); None for ``"h"``.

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
    limits: Optional[tuple] = None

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
        self.first_failure = None  # (value, the SolverFailure's message)

    def __call__(self, value):
        clsys = self.build(value)
        worst = np.inf
        held = True
        resp = None
        for f, x0 in self.cases:
            self.simulations += 1
            try:
                resp = simulate(clsys, self.T, x0=x0, f=f, on_exit="return", **self.options)
            except RuntimeError as exc:  # the solver gave up inside the corridor: not established
                self.failures += 1
                if self.first_failure is None:
                    self.first_failure = (float(value), str(exc))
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
    value, message = trial.first_failure
    return (f"; {trial.failures} run(s) ended by a solver failure inside the corridor, "
            f"counted as not held (the first, at {value:.6g}: {message})")


def _options(method, rtol, atol, measurement_noise):
    return {key: value for key, value in (("method", method), ("rtol", rtol), ("atol", atol),
                                          ("measurement_noise", measurement_noise))
            if value is not None}


def _bisect(trial, good, bad, resolution, floor=0.0):
    """Halve the bracket between `good` (held) and `bad` (failed) down to ``resolution * good``.

    Either may be the larger one; returns the final ``(good, bad)``.  It
    also stops once `good` is at or below `floor` (towards ``bad = 0``
    the relative width never shrinks).
    """
    while abs(bad - good) > resolution * good and good > floor:
        mid = 0.5 * (good + bad)
        if trial(mid)[0]:
            good = mid
        else:
            bad = mid
    return good, bad


def _limit_shape(u_limits, m):
    """The per-input shape ``(lo, hi)`` of :func:`smallest_input_limit`, each ``(m,)``."""
    if u_limits is None:
        return np.full(m, -1.0), np.full(m, 1.0)
    if not isinstance(u_limits, (tuple, list)) or len(u_limits) != 2:
        raise ValueError(f"u_limits must be a pair (lo, hi) of limit shapes, got {u_limits!r}")
    sides = []
    for side in u_limits:
        try:
            arr = np.asarray(side, dtype=float)
        except (TypeError, ValueError):
            raise TypeError(f"u_limits must be numbers or vectors (the shape of the limits, "
                            f"scaled by the search), got {side!r}") from None
        if arr.ndim > 1 or arr.size not in (1, m):
            raise ValueError(f"u_limits must give a number or one value per input ({m}) for each "
                             f"side, got {arr.size}")
        if not np.all(np.isfinite(arr)):
            raise ValueError(f"u_limits must be finite (a shape that the search scales), got "
                             f"{arr.tolist()!r}; leave an input unlimited with a large value")
        sides.append(np.broadcast_to(arr.reshape(-1), (m,)).copy())
    lo, hi = sides
    bad = ~((lo <= 0) & (0 <= hi) & (lo < hi))
    if np.any(bad):
        i = int(np.argmax(bad))
        raise ValueError(
            f"u_limits must contain 0 in every input's shape (lo <= 0 <= hi, lo < hi): input {i} "
            f"has ({float(lo[i])!r}, {float(hi[i])!r}); the search scales the shape by a factor, "
            "so the limits must grow with it")
    return lo, hi


def _needed_scale(u_demand, lo, hi):
    """The smallest factor of the shape ``(lo, hi)`` that never clips `u_demand` ``(m, M)``.

    A direction with a zero shape (``hi_i = 0`` or ``lo_i = 0``) clips at any
    factor and does not count.
    """
    up = np.max(np.maximum(u_demand, 0.0), axis=1, initial=0.0)
    down = np.max(np.maximum(-u_demand, 0.0), axis=1, initial=0.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        need = np.concatenate([np.where(hi > 0, up / hi, 0.0), np.where(lo < 0, down / -lo, 0.0)])
    return float(np.max(need, initial=0.0))


def smallest_input_limit(plant, phi, ctrl, T, f=None, x0=None, *, cases=None, u_limits=None,
                         resolution=1e-3, factor=1.05, anti_windup=None, tracking_time=None,
                         measurement_noise=None, method=None, rtol=None, atol=None):
    """Smallest input limit that keeps the corridor.

    What is found: by default the smallest symmetric limit
    ``|u_i| <= U`` (the same ``U`` for every input); with a shape
    ``u_limits=(lo, hi)`` the smallest common factor ``s`` of per-input
    limits ``s lo_i <= u_i <= s hi_i`` (asymmetric allowed), so that inputs
    of different sizes (a tilt force of 0.03 N and a thrust of 45 N) get
    limits of their own.  The default is the shape ``(-1, 1)`` for every
    input (``s = U``).  The plant receives ``sat(u)``
    (:func:`~ctrlbounds.closed_loop`'s ``u_limits``); the corridor must
    hold over `T` from `x0` under `f` (every case).

    Bracket: ``(0, s_hi]`` with ``s_hi = factor * s_peak``, ``s_peak`` the
    smallest factor at which the unlimited run(s) never reach a limit
    (checked by a simulation at ``s_hi``); ``s = 0`` is taken to fail
    without simulating it.  Bisection until ``held - failed <=
    resolution * held``, or until ``held <= resolution * s_hi`` (the loop
    needs almost no input: the note says so).  A loop whose unlimited
    run(s) demand no input at all answers 0 after those runs.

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
    u_limits : (lo, hi), optional
        The shape of the limits: each side a number (every input) or one
        finite value per input, with ``lo_i <= 0 <= hi_i`` and
        ``lo_i < hi_i``.  Default None: ``(-1, 1)``, the symmetric search.
    resolution : float, optional
        Relative width of the final bracket (default ``1e-3``).
    factor : float, optional
        ``s_hi`` over ``s_peak`` (default 1.05).
    anti_windup, tracking_time
        As for :func:`~ctrlbounds.closed_loop`.
    measurement_noise : Signal, optional
    method, rtol, atol : optional
        Passed to :func:`~ctrlbounds.simulate`.

    Returns
    -------
    SearchResult
        ``quantity="U"`` (default) or ``"scale"`` (with `u_limits`);
        ``limits`` holds the per-input ``(u_min, u_max)`` found.

    Raises
    ------
    ValueError
        If the unlimited loop already leaves its corridor (no limit can
        help), the shape does not contain 0 or has the wrong size, or an
        argument is out of range.
    TypeError
        If the shape is not numbers.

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

    With a shape: only a negative input is needed against ``f = 0.5``, so
    the shape ``(-1, 0.1)`` gives a limit below zero of the same size:

    >>> res = cb.smallest_input_limit(plant, phi, ctrl, 3.0, f=0.5, x0=[0.0],
    ...                               u_limits=(-1.0, 0.1), resolution=1e-2)
    >>> res.quantity, 0.16 < -res.limits[0][0] < 0.18
    ('scale', True)
    """
    resolution = _resolution(resolution)
    if not (isinstance(factor, numbers.Real) and factor >= 1):
        raise ValueError(f"factor must be a number >= 1, got {factor!r}")
    cases = _cases(f, x0, cases)
    options = _options(method, rtol, atol, measurement_noise)
    unlimited = closed_loop(plant, phi, ctrl)
    m = unlimited.spec.plant_dynamics.m
    lo, hi = _limit_shape(u_limits, m)
    quantity = "U" if u_limits is None else "scale"

    def limits(scale):
        return tuple((scale * lo).tolist()), tuple((scale * hi).tolist())

    free = _Trial(lambda _: unlimited, T, cases, options)
    peak, demanded = 0.0, False
    for case in cases:
        free.cases = [case]
        held, resp = free(np.inf)
        if not held:
            raise ValueError(
                f"the loop without input limits already leaves its corridor at t={resp.t_exit:.6g} "
                f"(case x0={np.round(np.asarray(case[1], dtype=float), 6).tolist()}): no input "
                "limit can keep it")
        demand = np.asarray(resp.u_demand, dtype=float).reshape(m, -1)
        demanded = demanded or bool(np.any(demand))
        peak = max(peak, _needed_scale(demand, lo, hi))
    if not demanded:  # sat(0) = 0 at every limit: the same run, held
        return SearchResult(quantity, 0.0, (0.0, 0.0), (0.0, 0.0), resolution, free.simulations,
                            tuple(free.tried),
                            "the loop without limits never demanded an input (max |u| = 0 in every "
                            "case): no limit is needed, and a limit of 0 gives the same run (not "
                            "simulated: u_limits needs u_min < u_max)" + _failures(free),
                            limits(0.0))
    trial = _Trial(lambda s: closed_loop(plant, phi, ctrl, u_limits=(s * lo, s * hi),
                                         anti_windup=anti_windup, tracking_time=tracking_time),
                   T, cases, options)
    trial.simulations, trial.tried = free.simulations, free.tried
    top = factor * peak if peak > 0 else 1.0
    searched = (0.0, top)
    if not trial(top)[0]:
        raise ValueError(
            f"the corridor does not hold with the limits {limits(top)} ({factor} times those the "
            "unlimited run never reaches): the limit is active between output times; pass a "
            "finer T or a larger factor")
    held, failed = _bisect(trial, top, 0.0, resolution, floor=resolution * top)
    name = "U" if u_limits is None else "scale"
    note = (f"bisection on (0, {top:.6g}]: {name} = {held:.6g} held, {failed:.6g} failed "
            f"(the unlimited run reaches {name} = {peak:.6g})")
    if failed == 0.0:
        note = (f"held at every tried limit down to {name} = {held:.6g} = resolution x "
                f"{top:.6g}: the corridor needs almost no input here; 0 is not simulated")
    if u_limits is not None:
        note += f"; limits found: u_min = {list(limits(held)[0])}, u_max = {list(limits(held)[1])}"
    return SearchResult(quantity, held, (failed, held), searched, resolution, trial.simulations,
                        tuple(trial.tried), note + _failures(trial), limits(held))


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
    ``4 span / max_steps``: a run of more samples than the simulator's
    ``max_steps`` is refused); then bisection until ``failed - held <=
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
    fewest = span / DEFAULTS.max_steps  # the shortest period simulate runs
    floor = 4.0 * fewest if h_min is None else float(h_min)
    if not 0 < floor <= h <= span:
        raise ValueError(f"need 0 < h_min <= h_start <= horizon {span:g}, got h_min={floor!r}, "
                         f"h_start={h!r}")
    if floor < fewest:
        raise ValueError(f"h_min={floor!r} gives more than max_steps={DEFAULTS.max_steps} "
                         f"samples over the horizon {span:g}; use h_min >= {fewest:.3g}")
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
