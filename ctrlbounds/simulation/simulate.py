"""``cb.simulate``: fast, exit-aware simulation of a corridor closed loop.

Two paths, one result type (:class:`CorridorResponse`):

- *fused* (every block is a ctrlbounds block): the closed loop is integrated
  as one right-hand side in eps-coordinates (:mod:`.fused`); a corridor exit
  is a terminal event located to the solver's accuracy;
- *general* (a user plant or controller inside :func:`cb.closed_loop`):
  ``ct.input_output_response`` on the interconnection; exits are detected
  on the output samples.

Held (zero-order-hold) disturbances are integrated segment by segment
between their sample instants, never interpolated linearly.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from scipy.integrate import BDF, DOP853, LSODA, RK23, RK45, Radau, solve_ivp
from scipy.optimize import brentq

import control as ct

from .._validation import as_positive, as_time_grid, as_vector, reject_unknown_kwargs
from ..blocks.transform_block import saturation_limit
from .fused import FusedLoop
from .response import CorridorExit, CorridorResponse
from .signals import as_signal

__all__ = ["simulate", "DEFAULTS"]

#: Default integration settings of :func:`simulate`.
DEFAULTS = {"method": "LSODA", "rtol": 1e-8, "atol": 1e-10, "exit_margin": 1e-14}

_ON_EXIT = ("raise", "return")


def _segments(T, signal):
    """Integration intervals ``[a, b]``: `T`'s span cut at the signal's breakpoints."""
    cuts = np.asarray(signal.breakpoints(T[0], T[-1]), dtype=float)
    return np.concatenate([[T[0]], cuts[(cuts > T[0]) & (cuts < T[-1])], [T[-1]]])


def _check_initial(phi, y0, t0):
    lo, up = phi.band.lower(t0), phi.band.upper(t0)
    for k in range(phi.v):
        if not lo[k] < y0[k] < up[k]:
            side = "below" if y0[k] <= lo[k] else "above"
            excess = lo[k] - y0[k] if side == "below" else y0[k] - up[k]
            raise ValueError(
                f"y[{k}](0) = {y0[k]:.12g} is not inside the corridor ({lo[k]:.12g}, "
                f"{up[k]:.12g}) at t={t0:g}: {excess:.3g} {side} the bound; widen the start "
                "of the corridor with cb.initial_margin (eq. (5_12)) or change x0"
            )


def _initial_states(clsys, x0, n_plant):
    n_total = clsys.nstates
    x0 = as_vector("x0", x0)
    if x0.size == n_plant:
        return np.concatenate([x0, np.zeros(n_total - n_plant)])
    if x0.size == n_total:
        return x0
    if n_total == n_plant:
        raise ValueError(f"x0 must have {n_plant} entries (the plant's state), got {x0.size}")
    raise ValueError(
        f"x0 must have {n_plant} entries (the plant's state) or {n_total} (plant and "
        f"controller states), got {x0.size}"
    )


def simulate(clsys, T, x0, f=None, *, method=None, rtol=None, atol=None, on_exit="raise", **kwargs):
    """Simulate a corridor closed loop from :func:`~ctrlbounds.closed_loop`.

    Parameters
    ----------
    clsys : InterconnectedSystem
        From :func:`~ctrlbounds.closed_loop`.
    T : array_like or float
        Increasing output times (the first is the initial time), or a
        horizon ``t_end`` for ``linspace(0, t_end, 2001)``.
    x0 : array_like
        The plant's initial state (controller states start at zero), or the
        whole closed-loop state.
    f : None, callable, array_like or Signal, optional
        Disturbance ``f(t)``: None (zero), a smooth callable, constants, or
        a :class:`~ctrlbounds.simulation.signals.Signal` such as
        :func:`~ctrlbounds.band_limited_white_noise` (held signals are
        integrated between their sample instants).
    method : str, optional
        :func:`scipy.integrate.solve_ivp` method (default ``"LSODA"``, which
        switches to a stiff method when the output comes very close to a
        bound and ``(dPhi/deps)^-1`` makes the eps-loop stiff).
    rtol, atol : float, optional
        Tolerances (default ``1e-8`` and ``1e-10``).
    on_exit : {"raise", "return"}
        On a corridor exit raise :class:`CorridorExit` (default) or return
        the truncated response with ``inside=False``.
    exit_margin : float, optional
        A channel counts as having left when its distance to a bound falls
        below ``exit_margin`` times the corridor width (default ``1e-14``:
        in double precision y is then on the bound).
    max_step : float, optional
        Largest solver step (default unlimited).

    Returns
    -------
    CorridorResponse
        Outputs ``y[k]``, ``u[i]``, ``eps[k]``, the states and inputs, plus
        ``lower``, ``upper``, ``margin``, ``inside``, ``min_margin``,
        ``t_exit``, ``exit_channel``.

    Raises
    ------
    CorridorExit
        If the output leaves the corridor and ``on_exit="raise"``.
    ValueError
        If ``y(0)`` is not inside the corridor (see :func:`~ctrlbounds.initial_margin`).
    """
    exit_margin = as_positive("exit_margin", kwargs.pop("exit_margin", DEFAULTS["exit_margin"]))
    max_step = kwargs.pop("max_step", np.inf)
    if not (isinstance(max_step, (int, float)) and max_step > 0):
        raise ValueError(f"max_step must be a positive number (inf for no limit), got {max_step!r}")
    reject_unknown_kwargs("simulate", kwargs)
    spec = getattr(clsys, "spec", None)
    if spec is None:
        raise TypeError(
            "clsys must come from cb.closed_loop (it records the corridor and the blocks); "
            "for other systems use control.input_output_response"
        )
    if on_exit not in _ON_EXIT:
        raise ValueError(f"on_exit must be one of {_ON_EXIT}, got {on_exit!r}")
    T = np.linspace(0.0, as_positive("T", T), 2001) if np.ndim(T) == 0 else as_time_grid("T", T)
    options = {
        "method": method or DEFAULTS["method"],
        "rtol": as_positive("rtol", DEFAULTS["rtol"] if rtol is None else rtol),
        "atol": as_positive("atol", DEFAULTS["atol"] if atol is None else atol),
        "max_step": max_step,
    }
    n_f = sum(1 for lab in clsys.input_labels if lab.startswith("f["))
    if n_f == 0 and f is not None:  # as_signal would broadcast a scalar to nothing
        raise ValueError("f was given but the plant has no disturbance input (it was built without D)")
    signal = as_signal(f, n_f)
    n_plant = spec.plant.nstates
    X0 = _initial_states(clsys, x0, n_plant)
    y0 = spec.model.L @ X0[:n_plant] if spec.model is not None else _general_y0(clsys, X0, signal, T)
    _check_initial(spec.transform, y0, T[0])
    run = _run_fused if spec.fusable else _run_general
    response = run(clsys, spec, T, X0, signal, options, exit_margin)
    if response.t_exit is not None and on_exit == "raise":
        k = response.exit_channel
        raise CorridorExit(response.t_exit, k, response.exit_value,
                           float(response.lower[k, -1]), float(response.upper[k, -1]), response)
    return response


# -- fused path -----------------------------------------------------------------
def _run_fused(clsys, spec, T, X0, signal, options, exit_margin):
    loop = FusedLoop(spec)
    n_plant = spec.plant.nstates
    limit = saturation_limit(spec.transform, T[0], exit_margin)
    w = loop.initial_state(X0[:n_plant], X0[n_plant:], T[0])
    times, states, exit_time = [], [], None
    edges = _segments(T, signal)
    for a, b in zip(edges[:-1], edges[1:]):
        last = b == edges[-1]
        keep = T[(T >= a) & ((T <= b) if last else (T < b))]
        rhs = loop.make_rhs(signal.on_segment(a, b))
        sol = _integrate_segment(loop, rhs, (a, b), w, np.union1d(keep, [b]), options, limit)
        if sol.status != 0:  # corridor exit (1), or a failure while eps blew up (-1)
            exit_time = sol.t_end
            inside = sol.t < exit_time
            times += [sol.t[inside], [exit_time]]
            states += [sol.y[:, inside], sol.w_end[:, None]]
            break
        mask = np.isin(sol.t, keep)
        times.append(sol.t[mask])
        states.append(sol.y[:, mask])
        w = sol.y[:, -1]
    t = np.concatenate(times)
    wtraj = np.concatenate(states, axis=1)
    x, y, u, eps, xi = loop.signals(t, wtraj)
    margin = spec.transform.margin(eps, t)
    channel = None if exit_time is None else int(np.argmax(np.abs(eps[:, -1]) / limit))
    return _response(clsys, spec, t, np.vstack([x, xi]), y, u, eps, signal, margin,
                     exit_time, channel)


class _Segment(NamedTuple):
    """One integrated segment: outputs ``t``, ``y`` and how it ended.

    `status` is 0 (reached the end), 1 (corridor exit at ``t_end``, state
    ``w_end``) or -1 (the solver failed at ``t_end``, the last time it
    reached, with the state ``w_end`` there; `message` says why).
    """

    t: np.ndarray
    y: np.ndarray
    status: int
    t_end: float
    w_end: np.ndarray
    message: str


def _integrate_segment(loop, rhs, span, w, t_eval, options, limit):
    """Integrate one segment; locate a corridor exit only where one may be.

    A terminal event costs about as much per step as the right-hand side
    itself, so the first pass runs without it and only records whether any
    evaluated state (accepted or trial) had ``|eps_i| > limit_i``.  Only
    then is the segment integrated again by :func:`_locate_exit`, which
    finds the exit time to the solver's accuracy (or shows the alarm was a
    rejected trial step).
    """
    lo, hi = loop.nz, loop.nz + loop.v
    bounds = list(zip(range(lo, hi), limit.tolist()))
    alarm = []

    def watched(t, state):
        for k, lim in bounds:
            if not -lim < state[k] < lim:
                alarm.append(t)
                raise _Alarm  # stop at once: past the threshold eps may blow up
        return rhs(t, state)

    # Trial states far beyond the exit threshold overflow; the solver rejects them.
    try:
        with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
            sol = solve_ivp(watched, span, w, t_eval=t_eval, **options)
    except _Alarm:
        sol = None
    # The last state need not have been evaluated by `watched`: check it too.
    if (sol is not None and sol.status == 0 and not alarm
            and np.all(np.abs(sol.y[lo:hi, -1]) < limit)):
        return _Segment(sol.t, sol.y, 0, float(sol.t[-1]), sol.y[:, -1], sol.message)
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        seg = _locate_exit(rhs, span, w, t_eval, options, lambda state: _leaving(state, lo, hi, limit))
    if seg.status < 0:
        _raise_unless_exit(loop, seg, limit)
    return seg


class _Alarm(Exception):
    """Raised by the watched right-hand side when |eps| passes the exit threshold."""


_METHODS = {"RK23": RK23, "RK45": RK45, "DOP853": DOP853, "Radau": Radau, "BDF": BDF, "LSODA": LSODA}

#: Bound on the right-hand side while an exit is located (see :func:`_locate_exit`).
_RHS_BOUND = 1e100


def _leaving(state, lo, hi, limit):
    """Event ``min_i (limit_i - |eps_i|)``: positive inside, <= 0 past the exit threshold.

    Never NaN: a non-finite eps counts as past the threshold (-inf).
    """
    g = float(np.min(limit - np.abs(state[lo:hi])))
    return g if g == g else -np.inf


def _locate_exit(rhs, span, w, t_eval, options, leaving):
    """``solve_ivp`` with the terminal event ``leaving(state) <= 0``, stepped by hand.

    The same solver, steps, dense output and root finder (brentq, xtol =
    rtol = 4 eps) as ``solve_ivp(..., events=leaving)`` with ``terminal``
    and ``direction = -1``, with what ``solve_ivp`` gets wrong on a blow-up:

    - the event can be bracketed by a step of zero length: near an exit
      eps' grows like ``1/dPhi/deps`` (1e9 and more), the solver's step
      falls below the spacing of the floats around t (2e-15 at t = 11) and
      ``t + h == t`` while eps still moves by 0.1 per step, so solve_ivp's
      ``brentq(t_old, t)`` raises "f(a) and f(b) must have different signs".
      The exit is then at ``t``, to double precision; a bracket is always
      taken from the values at the accepted ends, not from the interpolant
      (LSODA's interpolant does not reproduce ``y_old`` exactly);
    - the segment may start at (or past) the threshold, where ``leaving``
      has no downward crossing to find: that is an exit at the start;
    - the right-hand side overflows to inf for trial states far past the
      threshold (``dPhi/deps`` underflows), LSODA's difference-quotient
      Jacobian then holds inf and NaN, and LSODA *accepts* a NaN step (NaN
      passes its error test), ending the segment "successfully" with a NaN
      state.  Here the right-hand side is clipped to ``+-1e100`` (beyond any
      value of an accepted state inside the threshold), so the Jacobian
      stays finite and such steps are rejected; a non-finite state is still
      reported as a failure, never integrated on;
    - with no output time before the exit, ``t`` and ``y`` are empty arrays
      (solve_ivp returns lists).
    """
    a, b = map(float, span)
    method = options["method"]
    solver_class = _METHODS.get(method, method) if isinstance(method, str) else method
    settings = {key: value for key, value in options.items() if key != "method"}

    def bounded(t, state):
        return np.clip(rhs(t, state), -_RHS_BOUND, _RHS_BOUND)

    w = np.array(w, dtype=float)  # LSODA may overwrite the array it is given
    n = w.size
    ts, ys = [np.empty(0)], [np.empty((n, 0))]

    def result(status, t_end, w_end, message):
        return _Segment(np.concatenate(ts), np.concatenate(ys, axis=1), status, float(t_end),
                        np.array(w_end, dtype=float), message)

    g_old = leaving(w)
    if not g_old > 0:
        return result(1, a, w, "the segment starts past the exit threshold")
    solver = solver_class(bounded, a, w, b, **settings)
    t_old, w_old, i = a, w, 0
    while solver.status == "running":
        message = solver.step()
        if solver.status == "failed":
            return result(-1, solver.t, solver.y, message or "the solver failed")
        t_new, w_new = solver.t, solver.y
        if not np.all(np.isfinite(w_new)):
            return result(-1, t_old, w_old, "the solver produced a non-finite state")
        g_new = leaving(w_new)
        crossed = not g_new > 0
        sol = None
        t_stop = t_new
        if crossed:
            if t_new > t_old:
                sol = solver.dense_output()

                def bracketed(s, sol=sol, t_lo=t_old, t_hi=t_new, g_lo=g_old, g_hi=g_new):
                    return g_lo if s == t_lo else g_hi if s == t_hi else leaving(sol(s))

                t_stop = brentq(bracketed, t_old, t_new, xtol=4 * np.finfo(float).eps,
                                rtol=4 * np.finfo(float).eps)
                w_stop = sol(t_stop)
            else:  # t + h == t: the exit is at t, to double precision
                w_stop = w_new
        j = np.searchsorted(t_eval, t_stop, side="right")
        if j > i:
            sol = solver.dense_output() if sol is None else sol
            ts.append(t_eval[i:j])
            ys.append(np.asarray(sol(t_eval[i:j])).reshape(n, -1))
            i = j
        if crossed:
            return result(1, t_stop, w_stop, "a corridor exit")
        t_old, w_old, g_old = t_new, w_new.copy(), g_new
    return result(0, t_old, w_old, "reached the end of the segment")


def _raise_unless_exit(loop, seg, limit):
    """A solver failure while |eps| blows up is an exit; anything else is an error."""
    eps = loop.split(seg.w_end)[1]
    if not np.any(np.abs(eps) > 0.5 * limit):
        raise RuntimeError(
            f"the integrator failed while the output was inside the corridor "
            f"(it stopped at t={seg.t_end:.9g}): {seg.message}; "
            "try method='Radau' or looser tolerances"
        )


# -- general path -----------------------------------------------------------------
def _general_y0(clsys, X0, signal, T):
    out = clsys.output(T[0], X0, signal(T[0]))
    return np.asarray(out)[: clsys.spec.transform.v]


def _with_source(clsys, signal, hold):
    """`clsys` fed by a source block evaluating `signal` exactly.

    ``ct.input_output_response`` interpolates sampled inputs linearly, which
    smears the smooth part of a disturbance (``sin(3t)`` of (2_10) sampled
    every 0.01 s is off by 1e-4).  The source is clamped to ``hold["end"]``
    (just before the segment's end), so a held value never leaks across
    its jump.
    """
    if not signal.size:
        return clsys
    source = ct.nlsys(
        None, lambda t, x, u, params: signal(min(t, hold["end"])), inputs=0,
        outputs=list(clsys.input_labels), name="disturbance",
    )
    return ct.interconnect([clsys, source], inplist=[], outlist=clsys.output_labels,
                           outputs=clsys.output_labels)


def _run_general(clsys, spec, T, X0, signal, options, exit_margin):
    edges = _segments(T, signal)
    times, outs, states = [], [], []
    X = X0
    solver = {key: options[key] for key in ("rtol", "atol", "max_step")}
    hold = {"end": edges[-1]}
    system = _with_source(clsys, signal, hold)
    for a, b in zip(edges[:-1], edges[1:]):
        last = b == edges[-1]
        hold["end"] = b if last else np.nextafter(b, -np.inf)
        keep = T[(T >= a) & ((T <= b) if last else (T < b))]
        grid = np.union1d(np.union1d(keep, [a]), [b])
        resp = ct.input_output_response(
            system, grid, np.zeros((0, grid.size)), X, return_states=True,
            solve_ivp_method=options["method"], solve_ivp_kwargs=solver,
        )
        mask = np.isin(grid, keep)
        times.append(grid[mask])
        outs.append(np.asarray(resp.outputs).reshape(clsys.noutputs, -1)[:, mask])
        states.append(np.asarray(resp.states).reshape(clsys.nstates, -1)[:, mask])
        X = np.asarray(resp.states).reshape(clsys.nstates, -1)[:, -1]
    t = np.concatenate(times)
    out = np.concatenate(outs, axis=1)
    v = spec.transform.v
    m = clsys.noutputs - 2 * v
    y, u, eps = out[:v], out[v:v + m], out[v + m:]
    margin = spec.transform.band.margin(y, t)
    bad = ~(margin > exit_margin * spec.transform.band.width(t))
    exit_time = exit_channel = None
    if bad.any():
        j = int(np.argmax(bad.any(axis=0)))
        exit_time, exit_channel = float(t[j]), int(np.argmax(bad[:, j]))
        cut = slice(0, j + 1)
        t, y, u, eps, margin = t[cut], y[:, cut], u[:, cut], eps[:, cut], margin[:, cut]
        states = [np.concatenate(states, axis=1)[:, cut]]
    return _response(clsys, spec, t, np.concatenate(states, axis=1), y, u, eps, signal,
                     margin, exit_time, exit_channel)


# -- result -----------------------------------------------------------------------
def _response(clsys, spec, t, states, y, u, eps, signal, margin, exit_time, exit_channel):
    band = spec.transform.band
    exit_value = None if exit_time is None else float(y[exit_channel, -1])
    return CorridorResponse(
        t, np.vstack([y, u, eps]), states, signal.sample(t) if signal.size else np.zeros((0, t.size)),
        output_labels=clsys.output_labels, state_labels=clsys.state_labels,
        input_labels=clsys.input_labels, sysname=clsys.name, issiso=False,
        lower=band.lower(t), upper=band.upper(t), margin=margin,
        t_exit=exit_time, exit_channel=exit_channel, exit_value=exit_value,
    )
