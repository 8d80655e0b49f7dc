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

import numpy as np

from .._validation import as_positive, as_time_grid, as_vector
from .options import DEFAULTS
from .response import CorridorExit, CorridorResponse
from .run import DisturbanceJumpWarning, JumpWatch, run_loop
from .signals import Signal, as_signal
from .verdict import check_initial

__all__ = ["simulate", "DEFAULTS", "DisturbanceJumpWarning"]

_ON_EXIT = ("raise", "return")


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


def initial_states(clsys, x0, xi0=None):
    """The closed loop's initial state: the plant's `x0`, then the controller's `xi0`.

    `x0` is the plant's state (the controller's then starts at `xi0`, zero
    by default) or the whole closed-loop state (plant, then controller; then
    `xi0` must be None).  A controller started at its trim value (the
    integrator state that holds the operating point) is ``xi0=...``.
    """
    spec = clsys.spec
    n_plant = spec.plant_dynamics.n
    q = spec.controller_dynamics.q
    n_total = n_plant + q
    x0 = np.zeros(n_plant) if x0 is None else as_vector("x0", x0)
    if xi0 is not None:
        xi0 = as_vector("xi0", xi0)
        if xi0.size != q:
            raise ValueError(f"xi0 must have {q} entries (the controller "
                             f"{spec.controller.name!r} has {q} states), got {xi0.size}")
        if x0.size != n_plant:
            raise ValueError(f"with xi0, x0 must have {n_plant} entries (the plant's state), "
                             f"got {x0.size}")
        return np.concatenate([x0, xi0])
    if x0.size == n_plant:
        return np.concatenate([x0, np.zeros(q)])
    if x0.size == n_total:
        return x0
    if q == 0:
        raise ValueError(f"x0 must have {n_plant} entries (the plant's state), got {x0.size}")
    raise ValueError(
        f"x0 must have {n_plant} entries (the plant's state) or {n_total} (plant and "
        f"controller states), got {x0.size}; or pass the controller's state as xi0"
    )


def initial_output(clsys, X0, t0=0.0):
    """``y(t0)`` of the closed loop's plant for the full initial state `X0`."""
    plant = clsys.spec.plant_dynamics
    return plant.output(t0, X0[: plant.n])


def simulate(clsys, T, f=None, x0=None, *, xi0=None, measurement_noise=None, params=None,
             method=None, rtol=None, atol=None, exit_margin=None, max_step=None, max_steps=None,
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
        The plant's initial state (controller states start at `xi0`), or the
        whole closed-loop state (plant, then controller); default zero, as
        ``initial_state`` of ``ct.input_output_response``.
    xi0 : array_like, optional
        The controller's initial state (default zero): a loop started at
        trim, e.g. the integrator of a PI controller at the input that
        holds the operating point.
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
    SolverFailure
        (a ``RuntimeError``) If the solver fails while the output is inside
        the corridor, or the run needs more than ``max_steps`` steps; its
        ``t`` and ``reason`` name where and why.

    Notes
    -----
    The response's ``path`` is ``"matrix"`` when plant and controller are
    matrices (ctrlbounds' blocks, ``ct.ss``/``ct.tf``) and ``"functions"``
    when the user's functions are called; both integrate the same
    equations (:mod:`ctrlbounds.engine.loop`), on the one runner
    :mod:`ctrlbounds.simulation.run`.  A sampled controller
    (:func:`~ctrlbounds.sampled`, or a discrete-time one) is the same loop
    with its input held between samples (``path`` ``"sampled"``): every
    hold interval is integrated in eps-coordinates with the exit event, so
    an exit between two samples is found.  Input limits and measurement
    noise use the functions path.  The restarts of every path come from
    :mod:`ctrlbounds.simulation.schedule` (times a few ulps apart are one
    restart), the verdict from :mod:`ctrlbounds.simulation.verdict`.  ``drift`` is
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
    loop = spec.loop(params)
    X0 = initial_states(clsys, x0, xi0)
    n_plant = spec.plant_dynamics.n
    check_initial(phi, loop.output(T[0], X0[:n_plant]), T[0])
    if spec.sampled and spec.sample_period > T[-1] - T[0]:
        raise ValueError(
            f"the sampling period h={spec.sample_period!r} is longer than the horizon "
            f"{float(T[-1] - T[0])!r}: the controller would act once; shorten h or lengthen T")
    trajectory = run_loop(spec, loop, T, X0, signal, noise, options,
                          JumpWatch(signal, options.jump_warning))
    response = _response(clsys, loop, signal, trajectory)
    if response.t_exit is not None and on_exit == "raise":
        k = response.exit_channel
        raise CorridorExit(response.t_exit, k, response.exit_value,
                           float(response.lower[k, -1]), float(response.upper[k, -1]), response)
    return response


# -- result -----------------------------------------------------------------------------------
def _response(clsys, loop, signal, run):
    corridor = loop.phi.corridor
    spec = clsys.spec
    t = run.t
    exit_value = None if run.t_exit is None else float(run.y[run.channel, -1])
    u_min, u_max = spec.limits.on(t) if spec.limits is not None else (None, None)
    return CorridorResponse(
        t, np.vstack([run.y, run.u, run.eps]), np.vstack([run.x, run.xi]),
        signal.sample(t) if signal.size else np.zeros((0, t.size)),
        output_labels=clsys.output_labels, state_labels=clsys.state_labels,
        input_labels=clsys.input_labels, sysname=clsys.name, issiso=False,
        lower=corridor.lower(t), upper=corridor.upper(t), margin=run.margin, drift=run.drift,
        path=run.path, t_exit=run.t_exit, exit_channel=run.channel, exit_value=exit_value,
        u_demand=run.demand, u_applied=run.u, u_min=u_min, u_max=u_max,
        sample_period=spec.sample_period, extrema=run.extrema,
    )
