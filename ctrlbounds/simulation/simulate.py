"""``cb.simulate``: fast, exit-aware simulation of a corridor closed loop.

Every closed loop from :func:`~ctrlbounds.closed_loop` runs on one engine:
the loop in eps-coordinates (:mod:`ctrlbounds.engine.loop`), ctrlbounds'
matrix blocks as one precomputed matrix product, the user's own blocks with
their functions called directly; ``ct.input_output_response`` is not used.
A corridor exit is a terminal event located to double precision
(:mod:`ctrlbounds.integrators.stepping`).

The integration restarts at the breakpoints of the disturbance (held
noise, declared jumps and pulses) and of the corridor (declared kinks of a
reference), so that no discontinuity is smeared by an adaptive step.
"""

from __future__ import annotations

import warnings

import numpy as np

from .._validation import as_positive, as_time_grid, as_vector
from ..blocks.transform_block import saturation_limit
from ..integrators.stepping import integrate_segment
from .options import DEFAULTS, SimulationOptions
from .response import CorridorExit, CorridorResponse
from .sampled_run import run_sampled
from .signals import Signal, as_signal

__all__ = ["simulate", "DEFAULTS", "DisturbanceJumpWarning"]

_ON_EXIT = ("raise", "return")


class DisturbanceJumpWarning(UserWarning):
    """A disturbance jumped where no breakpoint was declared.

    It changed a lot between two accepted steps of the solver without a declared breakpoint there.

    Examples
    --------
    A step in ``f`` at ``t = 1`` that was not declared as a breakpoint:

    >>> import warnings
    >>> A, B, L = [[0.0]], [[1.0]], [[1.0]]
    >>> clsys = cb.closed_loop(cb.linear_plant(A, B, L, D=[[1.0]]),
    ...                        cb.eps_transform(cb.Corridor(-1.0, 1.0)),
    ...                        cb.state_feedback(A, B, L, K=2.0))
    >>> with warnings.catch_warnings(record=True) as caught:
    ...     warnings.simplefilter("always")
    ...     resp = cb.simulate(clsys, 2.0, x0=[0.0], f=lambda t: 5.0 * (t >= 1.0))
    >>> [w.category.__name__ for w in caught]
    ['DisturbanceJumpWarning']
    >>> step = cb.FunctionSignal(lambda t: 5.0 * (t >= 1.0), breakpoints=[1.0])
    >>> resp = cb.simulate(clsys, 2.0, x0=[0.0], f=step)    # declared: no warning
    """


def time_grid(T):
    """Output times from a horizon (``linspace(0, T, 2001)``) or an array (checked)."""
    if np.ndim(T) == 0:
        return np.linspace(0.0, as_positive("T", T), 2001)
    return as_time_grid("T", T)


def check_horizon(T):
    """Refuse a time grid whose span the solvers cannot step across in double precision."""
    span, scale = T[-1] - T[0], max(abs(T[0]), abs(T[-1]))
    if span < 1e-9 * max(scale, 1.0) or span < 1e-200:
        raise ValueError(
            f"the time span {span:.3g} (from t={T[0]:.9g} to {T[-1]:.9g}) is too short for "
            "the solvers' step size control (it must exceed 1e-9 * max(1, |t|)); "
            "rescale time (for instance measure it in microseconds)"
        )


def breakpoints(T, signal, corridor, *others):
    """Restart times in ``(T[0], T[-1])``: the signal's jumps and the corridor's kinks.

    `others` are more objects with ``breakpoints(t0, t1)`` (measurement
    noise, time-varying input limits) or None.
    """
    sources = [signal, corridor] + [o for o in others if o is not None]
    cuts = np.unique(np.concatenate([np.asarray(o.breakpoints(T[0], T[-1]), dtype=float)
                                     for o in sources]))
    return cuts[(cuts > T[0]) & (cuts < T[-1])]


def measurement_signal(noise, v, t0):
    """The measurement noise as a :class:`Signal` of size `v`, or None."""
    if noise is None:
        return None
    if not isinstance(noise, Signal):
        raise TypeError(
            "measurement_noise must be None or a cb.Signal of the size of y (e.g. "
            f"cb.band_limited_white_noise(..., size={v})), got {type(noise).__name__}")
    if noise.size != v:
        raise ValueError(f"measurement_noise must have size {v} (one channel per output y), "
                         f"got a signal of size {noise.size}")
    noise = noise.named("measurement_noise")  # its messages say which signal failed
    noise(float(t0))  # evaluated once: a bad signal fails here, named
    return noise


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


def check_initial(phi, y0, t0):
    """Raise ``ValueError`` unless ``y(t0)`` is strictly inside the corridor."""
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


def check_argument_order(spec, f, x0):
    """Refuse ``simulate(clsys, T, x0, f)``, the argument order of ctrlbounds 0.1.

    Since 0.2 the order is python-control's ``(sys, T, inputs, initial_state)``.
    A disturbance in the ``x0`` slot, or an initial state in the ``f`` slot
    of a loop whose disturbance has another size, is a swap, not a value.
    """
    hint = ("the order is simulate(clsys, T, f, x0) since ctrlbounds 0.2, as "
            "ct.input_output_response(sys, T, inputs, initial_state); pass x0=... by keyword")
    if x0 is not None and (callable(x0) or isinstance(x0, Signal)):
        raise TypeError(f"x0 is a disturbance ({type(x0).__name__}), not an initial state: {hint}")
    if f is None or callable(f) or isinstance(f, Signal) or x0 is not None:
        return
    size = np.size(f)
    n_x, n_f = spec.plant_dynamics.n, spec.plant_dynamics.l
    if size > 1 and size != n_f and size in (n_x, n_x + spec.controller_dynamics.q):
        raise TypeError(f"f has {size} entries, the size of an initial state, but the plant has "
                        f"{n_f} disturbance inputs: {hint}")


def initial_states(clsys, x0):
    """The closed loop's initial state from the plant's (controller states zero) or all of it."""
    spec = clsys.spec
    n_plant = spec.plant_dynamics.n
    n_total = n_plant + spec.controller_dynamics.q
    if x0 is None:
        return np.zeros(n_total)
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


def initial_output(clsys, X0, t0=0.0):
    """``y(t0)`` of the closed loop's plant for the full initial state `X0`."""
    plant = clsys.spec.plant_dynamics
    return plant.output(t0, X0[: plant.n])


def simulate(clsys, T, f=None, x0=None, *, measurement_noise=None, params=None, method=None,
             rtol=None, atol=None, exit_margin=None, max_step=None, max_steps=None,
             jump_warning=None, on_exit="raise"):
    """Simulate a corridor closed loop of :func:`closed_loop`.

    Parameters
    ----------
    clsys : InterconnectedSystem
        From :func:`~ctrlbounds.closed_loop` (ctrlbounds' blocks or the
        user's own systems).
    T : array_like or float
        Increasing output times (the first is the initial time), or a
        horizon ``t_end`` for ``linspace(0, t_end, 2001)``.
    f : None, callable, array_like or Signal, optional
        Disturbance ``f(t)``, the loop's input (``inputs`` of
        ``ct.input_output_response``): None (zero), a smooth callable,
        constants, or a :class:`~ctrlbounds.Signal` such as
        :func:`~ctrlbounds.band_limited_white_noise` or a
        ``FunctionSignal`` with declared breakpoints (jumps, pulses, kinks);
        the integration restarts at every breakpoint.  A callable without
        declared breakpoints is assumed smooth: a change of more than
        ``jump_warning`` between two accepted steps gives a
        :class:`DisturbanceJumpWarning`.
    x0 : array_like, optional
        The plant's initial state (controller states start at zero), or the
        whole closed-loop state (plant, then controller); default zero, as
        ``initial_state`` of ``ct.input_output_response``.
    measurement_noise : Signal, optional
        Noise ``n(t)`` of the size of ``y``: the controller reads ``y + n``
        and ``eps = Phi^-1(y + n, t)``, which saturates at
        ``+-saturation_limit(phi, t)`` (34.5388 for the logistic sigmoid)
        where ``y + n`` is outside the corridor
        (:func:`ctrlbounds.engine.actuators.measurement`); the true ``y``
        decides inside/outside.  Its breakpoints are restarts.
    params : dict, optional
        Parameters for the blocks' functions, as in
        ``ct.input_output_response``.
    method : str, optional
        :func:`scipy.integrate.solve_ivp` method (default ``"LSODA"``, which
        switches to a stiff method when the output comes very close to a
        bound and ``(dPhi/deps)^-1`` makes the eps-loop stiff).
    rtol, atol : float, optional
        Tolerances (default ``1e-8`` and ``1e-10``).
    exit_margin : float, optional
        A channel has left when its distance to a bound falls below
        ``exit_margin`` times the corridor width (default ``1e-14``).
    max_step : float, optional
        Largest solver step (default unlimited).
    max_steps : int, optional
        Most accepted steps (default 500000); a run that needs more ends
        with a ``RuntimeError`` naming the time reached.
    jump_warning : float, optional
        Warn (:class:`DisturbanceJumpWarning`) when a disturbance channel
        changes between two accepted steps by more than this times
        ``1 + max |f|`` seen so far (default 0.5; ``inf``: never).
    on_exit : {"raise", "return"}
        On a corridor exit raise :class:`~ctrlbounds.CorridorExit`
        (default) or return the truncated response with ``inside=False``.

    Returns
    -------
    CorridorResponse
        Outputs ``y[k]``, ``u[i]``, ``eps[k]``, the states and inputs, plus
        ``lower``, ``upper``, ``margin``, ``drift``, ``inside``,
        ``min_margin``, ``t_exit``, ``exit_channel``, ``path``.

    Raises
    ------
    CorridorExit
        If the output leaves the corridor and ``on_exit="raise"``.
    ValueError
        If ``y(0)`` is not inside the corridor, the corridor is empty at an
        output time or along the run (``lower >= upper``: the message names
        the time), or a block or the disturbance returns a non-finite or
        wrongly shaped value (the message names it, the time and the state).
    RuntimeError
        If the solver fails while the output is inside the corridor, or the
        run needs more than ``max_steps`` steps.

    Notes
    -----
    The response's ``path`` is ``"matrix"`` when plant and controller are
    matrices (ctrlbounds' blocks, ``ct.ss``/``ct.tf``) and ``"functions"``
    when the user's functions are called; both integrate the same
    equations (:mod:`ctrlbounds.engine.loop`).  A sampled controller
    (:func:`~ctrlbounds.sampled`, or a discrete-time one) runs on
    :mod:`ctrlbounds.simulation.sampled_run` (``path`` ``"sampled-exact"``
    for linear plants, ``"sampled-stepper"`` otherwise); input limits and
    measurement noise use the functions path.  ``drift`` is
    ``|h(t, x) - Phi(eps, t)|`` for a plant with a nonlinear output, zero
    otherwise.

    Examples
    --------
    >>> import numpy as np, ctrlbounds as cb
    >>> A, B, L = [[0.0]], [[1.0]], [[1.0]]
    >>> phi = cb.eps_transform(cb.Corridor(-1.0, 1.0))
    >>> clsys = cb.closed_loop(cb.linear_plant(A, B, L, D=[[1.0]]), phi,
    ...                        cb.state_feedback(A, B, L, K=2.0))
    >>> resp = cb.simulate(clsys, 5.0, x0=[0.5], f=lambda t: np.sin(t))
    >>> resp.inside, resp.path
    (True, 'matrix')
    """
    spec = getattr(clsys, "spec", None)
    if spec is None:
        raise TypeError(
            "clsys must come from cb.closed_loop (it records the corridor and the blocks); "
            "for other systems use control.input_output_response"
        )
    options = DEFAULTS.replace(method=method, rtol=rtol, atol=atol, exit_margin=exit_margin,
                               max_step=max_step, max_steps=max_steps, jump_warning=jump_warning)
    if on_exit not in _ON_EXIT:
        raise ValueError(f"on_exit must be one of {_ON_EXIT}, got {on_exit!r}")
    T = time_grid(T)
    check_horizon(T)
    check_argument_order(spec, f, x0)
    n_f = spec.plant_dynamics.l
    if n_f == 0 and f is not None:  # as_signal would broadcast a scalar to nothing
        raise ValueError("f was given but the plant has no disturbance input (it has no f[j] inputs)")
    signal = as_signal(f, n_f, t0=float(T[0]))
    phi = spec.transform
    noise = measurement_signal(measurement_noise, phi.v, T[0])
    phi.corridor.check(T)
    if spec.limits is not None:
        spec.limits.check(T)
    loop = spec.loop(params, generic=noise is not None)
    X0 = initial_states(clsys, x0)
    n_plant = spec.plant_dynamics.n
    check_initial(phi, loop.output(T[0], X0[:n_plant]), T[0])
    if spec.sampled:
        if spec.sample_period > T[-1] - T[0]:
            raise ValueError(
                f"the sampling period h={spec.sample_period!r} is longer than the horizon "
                f"{float(T[-1] - T[0])!r}: the controller would act once; shorten h or lengthen T")
        response = _response(clsys, loop, signal, **run_sampled(spec, loop, T, X0, signal,
                                                                noise, options))
    else:
        response = _run(clsys, loop, T, X0, signal, options, noise)
    if response.t_exit is not None and on_exit == "raise":
        k = response.exit_channel
        raise CorridorExit(response.t_exit, k, response.exit_value,
                           float(response.lower[k, -1]), float(response.upper[k, -1]), response)
    return response


# -- the run ---------------------------------------------------------------------------------
def _run(clsys, loop, T, X0, signal, options, noise=None):
    phi = loop.phi
    n_plant = loop.n
    limit = saturation_limit(phi, T[0], options.exit_margin)
    w = loop.initial_state(X0[:n_plant], X0[n_plant:], T[0])
    watch = _Watch(signal, options.jump_warning)
    thresholds = list(zip(range(loop.eps.start, loop.eps.stop), limit.tolist()))

    def leaving(state):
        """``min_k (limit_k - |eps_k|)``: positive inside, never NaN (NaN counts as past)."""
        g = min(lim - abs(float(state[k])) for k, lim in thresholds)
        return g if g == g else -np.inf

    times, states, exit_time = [], [], None
    limits = getattr(loop, "limits", None)
    edges = np.concatenate([[T[0]], breakpoints(T, signal, phi.corridor, noise, limits), [T[-1]]])
    budget = options.max_steps
    for a, b in zip(edges[:-1], edges[1:]):
        last = b == edges[-1]
        keep = T[(T >= a) & ((T <= b) if last else (T < b))]
        disturbance = watch.recording(signal, a, b)
        rhs = (loop.make_rhs(disturbance) if noise is None else
               loop.make_rhs(disturbance, noise=noise.on_segment(a, b)))
        with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
            # the output times of the segment, then b (keep[-1] when it is an output time)
            ends = keep if keep.size and keep[-1] == b else np.append(keep, b)
            seg = integrate_segment(rhs, (a, b), w, ends, leaving,
                                    method=options.method, max_steps=budget,
                                    watch=watch if watch.active else None,
                                    **options.solver_settings)
        budget -= seg.steps
        if seg.status != 0:
            check_corridor_around(phi.corridor, seg.t[-1] if seg.t.size else a, seg.t_end, T)
        if seg.status < 0:
            _raise_unless_exit(loop, seg, options.exit_margin)
        if seg.status != 0:  # an exit (1), or a failure while eps blew up (-1)
            exit_time = seg.t_end
            inside = seg.t < exit_time
            times += [seg.t[inside], [exit_time]]
            states += [seg.y[:, inside], seg.w_end[:, None]]
            break
        times.append(seg.t[: keep.size])  # seg.t is `ends`: keep, then b
        states.append(seg.y[:, : keep.size])
        w = seg.y[:, -1]
    t = np.concatenate(times)
    W = np.concatenate(states, axis=1)
    if noise is not None or limits is not None:
        x, y, demand, u, eps, xi = loop.actuated_signals(t, W, signal, noise)
    else:
        x, y, u, eps, xi = loop.signals(t, W, signal)
        demand = u
    margin = phi.margin(eps, t)
    channel = None if exit_time is None else int(np.argmax(np.abs(eps[:, -1]) / limit))
    path = "matrix" if loop.linear and getattr(loop, "law", None) is not None else "functions"
    return _response(clsys, loop, signal, t=t, x=x, xi=xi, y=y, u=u, demand=demand, eps=eps,
                     margin=margin, t_exit=exit_time, channel=channel, path=path,
                     drift=loop.drift(t, W))


class _Watch:
    """Sees every accepted step: warns when a smooth disturbance jumps between two steps.

    The disturbance is not evaluated again: the right-hand side records the
    last value it computed (:meth:`recording`), which for scipy's solvers is
    at the end of the accepted step (the last stage of RK45 and Radau, the
    corrector of LSODA and BDF); a step that ends elsewhere is not checked.
    """

    def __init__(self, signal, jump_warning):
        self.enabled = bool(signal.size) and jump_warning < np.inf
        self.active = False  # on the current segment
        self.jump_warning = jump_warning
        self.scale = 0.0
        self.memo = [None, None]
        self.previous = None  # (t, f) at the end of the last checked step

    def recording(self, signal, t0, t1):
        """`signal`'s evaluator on ``[t0, t1]``, recording its last ``(t, f(t))``.

        A signal held on the segment (constant, or a staircase without a
        step inside) cannot jump there: it is not watched.
        """
        disturbance = signal.on_segment(t0, t1)
        self.active = self.enabled and signal._constant_on(t0, t1) is None
        if not self.active:
            return disturbance
        memo = self.memo
        self.previous = None

        def at(t):
            value = disturbance(t)
            memo[0], memo[1] = t, value
            return value

        return at

    def __call__(self, t_old, w_old, t_new, w_new):
        memo = self.memo
        if memo[0] != t_new or not self.active:
            return
        f_new = memo[1].tolist()
        previous, self.previous = self.previous, (t_new, f_new)
        if previous is None or previous[0] != t_old:
            return
        f_old = previous[1]
        self.scale = max(self.scale, max(map(abs, f_old)), max(map(abs, f_new)))
        change = max(abs(a - b) for a, b in zip(f_new, f_old))
        if change > self.jump_warning * (1.0 + self.scale):
            self.active = self.enabled = False  # once per run
            warnings.warn(
                f"the disturbance changed by {change:.3g} between two solver steps "
                f"(t={t_old:.9g} to {t_new:.9g}) with no declared breakpoint there; if it "
                "jumps, declare its breakpoints (cb.FunctionSignal(func, breakpoints=[...])) "
                "so the integrator restarts there, or pass max_step",
                DisturbanceJumpWarning, stacklevel=5,
            )


def _raise_unless_exit(loop, seg, exit_margin):
    """A solver failure next to a bound is an exit; anything else is an error.

    Next to a bound means within ``sqrt(exit_margin)`` of the width (1e-7
    by default): there ``(dPhi/deps)^-1`` exceeds ``1e7 / width`` and the
    solvers' steps fall to the spacing of the floats while the output is
    leaving.  The rule is in terms of the distance, so it is the same for
    every sigmoid.
    """
    phi = loop.phi
    eps = seg.w_end[loop.eps]
    relative = phi.margin(eps, seg.t_end) / phi.corridor.width(seg.t_end)
    if not np.any(relative < np.sqrt(exit_margin)):
        raise RuntimeError(
            f"the integrator stopped at t={seg.t_end:.9g} while the output was inside the "
            f"corridor (at {float(np.min(relative)):.3g} of its width from a bound): "
            f"{seg.message}; try method='Radau' or looser tolerances"
        )


# -- result -----------------------------------------------------------------------------------
def _response(clsys, loop, signal, *, t, x, xi, y, u, demand, eps, margin, t_exit, channel,
              path, drift=None):
    corridor = loop.phi.corridor
    spec = clsys.spec
    exit_value = None if t_exit is None else float(y[channel, -1])
    u_min, u_max = spec.limits.on(t) if spec.limits is not None else (None, None)
    return CorridorResponse(
        t, np.vstack([y, u, eps]), np.vstack([x, xi]),
        signal.sample(t) if signal.size else np.zeros((0, t.size)),
        output_labels=clsys.output_labels, state_labels=clsys.state_labels,
        input_labels=clsys.input_labels, sysname=clsys.name, issiso=False,
        lower=corridor.lower(t), upper=corridor.upper(t), margin=margin, drift=drift,
        path=path, t_exit=t_exit, exit_channel=channel, exit_value=exit_value,
        u_demand=demand, u_applied=u, u_min=u_min, u_max=u_max,
        sample_period=spec.sample_period,
    )
