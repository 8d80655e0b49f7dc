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

import numpy as np
from scipy.integrate import solve_ivp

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
            exit_time = float(sol.t_events[0][0]) if sol.status == 1 else _failure_time(rhs, a, b, w, options)
            inside = sol.t < exit_time
            times += [sol.t[inside], [exit_time]]
            states += [sol.y[:, inside], sol.y_events[0][:1].T if sol.status == 1 else sol.y[:, -1:]]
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


def _integrate_segment(loop, rhs, span, w, t_eval, options, limit):
    """Integrate one segment; locate a corridor exit only where one may be.

    A terminal event costs about as much per step as the right-hand side
    itself, so the first pass runs without it and only records whether any
    evaluated state (accepted or trial) had ``|eps_i| > limit_i``.  Only
    then is the segment integrated again with the event, which finds the
    exit time to the solver's accuracy (or shows the alarm was a rejected
    trial step).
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
    if sol is not None and sol.status == 0 and not alarm:
        return sol

    def leaving(t, state):
        return float(np.min(limit - np.abs(state[lo:hi])))

    leaving.terminal, leaving.direction = True, -1
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        sol = solve_ivp(rhs, span, w, t_eval=t_eval, events=leaving, **options)
    if sol.status < 0:
        _raise_unless_exit(loop, sol, limit)
    return sol


class _Alarm(Exception):
    """Raised by the watched right-hand side when |eps| passes the exit threshold."""


def _failure_time(rhs, a, b, w, options):
    """Last time reached by a failing solve (t_eval hides it)."""
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        sol = solve_ivp(rhs, (a, b), w, **options)
    return float(sol.t[-1])


def _raise_unless_exit(loop, sol, limit):
    """A solver failure while |eps| blows up is an exit; anything else is an error."""
    eps = loop.split(sol.y[:, -1])[1] if sol.y.size else np.zeros(loop.v)
    if not np.any(np.abs(eps) > 0.5 * limit):
        raise RuntimeError(
            f"the integrator failed while the output was inside the corridor "
            f"(last output t={sol.t[-1] if sol.t.size else float('nan'):.9g}): {sol.message}; "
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
