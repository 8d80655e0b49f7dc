"""Simulation results: a corridor-aware time response and the exit error."""

from __future__ import annotations

from dataclasses import dataclass

import control as ct
import numpy as np

from .verdict import outcome

__all__ = ["CorridorResponse", "CorridorExit", "SaturationSummary", "saturation_summary"]


@dataclass(frozen=True)
class SaturationSummary:
    """Where the input limits were active in one run (per plant input).

    Measured on the response's output times: a limit active only between
    two of them is not seen.

    Attributes
    ----------
    fraction : tuple of float
        Fraction of the simulated time with the limit active (trapezoidal
        rule on the output times).
    intervals : tuple of tuple of (float, float)
        Per input, the ``(first, last)`` output times of each run of
        consecutive saturated samples.
    peak_demand : tuple of float
        ``max |u|`` the controller asked for (before the limit).
    exit_while_saturated : bool
        The run left its corridor with a limit active at the exit instant.

    Examples
    --------
    >>> import ctrlbounds as cb
    >>> plant = cb.linear_plant([[0.0]], [[1.0]], [[1.0]], D=[[1.0]])
    >>> phi = cb.eps_transform(cb.Corridor(-1.0, 1.0))
    >>> ctrl = cb.state_feedback([[0.0]], [[1.0]], [[1.0]], 2.0)
    >>> clsys = cb.closed_loop(plant, phi, ctrl, u_limits=(-0.3, 0.3))
    >>> s = cb.simulate(clsys, 2.0, x0=[0.5], f=0.1).saturation
    >>> round(s.peak_demand[0], 4), s.exit_while_saturated
    (2.1972, False)
    """

    fraction: tuple
    intervals: tuple
    peak_demand: tuple
    exit_while_saturated: bool


def saturation_summary(t, saturated, demand, exited):
    """The :class:`SaturationSummary` of boolean ``(m, M)`` `saturated` at times `t`.

    Examples
    --------
    >>> s = saturation_summary(np.arange(5.0), np.array([[0, 1, 1, 0, 1]], bool),
    ...                        np.array([[0.0, 3.0, -4.0, 1.0, 2.0]]), exited=True)
    >>> s.intervals, s.peak_demand, s.exit_while_saturated
    ((((1.0, 2.0), (4.0, 4.0)),), (4.0,), True)
    """
    t = np.asarray(t, dtype=float)
    span = t[-1] - t[0] if t.size > 1 else 0.0
    fractions, intervals = [], []
    for row in np.asarray(saturated, dtype=bool):
        level = row.astype(float)
        fractions.append(float(np.sum((level[1:] + level[:-1]) * np.diff(t)) / (2 * span))
                         if span > 0 else float(row.any()))
        edges = np.flatnonzero(np.diff(np.concatenate([[0], row.astype(int), [0]])))
        intervals.append(tuple((float(t[a]), float(t[b - 1])) for a, b in zip(edges[::2],
                                                                               edges[1::2])))
    peaks = tuple(float(np.max(np.abs(r))) if r.size else 0.0 for r in np.asarray(demand))
    return SaturationSummary(tuple(fractions), tuple(intervals), peaks,
                             bool(exited and np.any(np.asarray(saturated)[:, -1])))


class CorridorResponse(ct.TimeResponseData):
    """``control.TimeResponseData`` with the corridor along it.

    Besides the named signals of python-control (``resp.outputs``,
    ``resp.states``, ``resp.inputs``, indexing by label such as
    ``resp.outputs['y[0]']``, ``resp.to_pandas()``), it holds:

    Attributes
    ----------
    lower, upper : (v, M) ndarray
        The corridor bounds at the response times.
    margin : (v, M) ndarray
        Distance of ``y`` to the nearer bound, per channel (exact: computed
        from eps, not from the rounded y).
    inside : bool
        True when the output stayed strictly inside for the whole run.
    min_margin : float
        Smallest margin over channels along the whole trajectory: the
        output times and, between them, the solver's accepted steps, with
        the extremum located on a dense re-integration of the steps about it
        (:func:`ctrlbounds.simulation.verdict.trajectory_extrema`); not
        only the minimum of ``margin``, which holds the output times.
    max_abs_u, max_abs_eps : float
        The peaks of ``|u|`` (what the plant received) and ``|eps|`` along
        the whole trajectory, found the same way.
    t_exit, exit_channel, exit_value : float, int, float or None
        Where a run left its corridor (None when it did not).
    drift : (v, M) ndarray
        ``|h(t, x) - Phi(eps, t)|`` for a plant with a nonlinear output
        (the integration's consistency error); zeros for ``y = C x``.
    path : str
        ``"matrix"`` (plant and controller integrated as matrices),
        ``"functions"`` (the blocks' own functions called) or
        ``"sampled"`` (a sampled controller: the loop with its input held,
        integrated with the exit event between samples).
    u_demand : (m, M) ndarray
        What the controller asked for; ``u`` is what the plant received
        (equal without ``u_limits``).
    u_min, u_max : (m, M) ndarray
        The input limits at the response times (``-inf``/``inf`` if none).
    saturated : (m, M) bool ndarray
        The limit was active (``u_demand != u``).
    saturation : SaturationSummary
        Fraction of time, intervals, peak demand, exit while saturated.
    sample_period : float or None
        ``h`` of a sampled controller.

    Use :meth:`signal` for one group of outputs (``resp.signal("eps")``);
    note that ``resp.y`` and ``resp.u`` are python-control's names for *all*
    outputs and inputs.

    Examples
    --------
    >>> A, B, L = [[0.0]], [[1.0]], [[1.0]]
    >>> clsys = cb.closed_loop(cb.linear_plant(A, B, L, D=[[1.0]]),
    ...                        cb.eps_transform(cb.Corridor(19.0, 20.5)),
    ...                        cb.state_feedback(A, B, L, K=2.0))
    >>> resp = cb.simulate(clsys, np.linspace(0.0, 2.0, 201), x0=[19.5], f=np.sin)
    >>> resp.inside, resp.t_exit, resp.path
    (True, None, 'matrix')
    >>> print(resp.outputs["y[0]"][0], resp.lower[0, 0], resp.upper[0, 0])
    19.5 19.0 20.5
    >>> resp.signal("eps").shape, resp.min_margin > 0.3
    ((1, 201), True)
    """

    def __init__(self, *args, lower, upper, margin, drift=None, path="matrix", t_exit=None,
                 exit_channel=None, exit_value=None, u_demand=None, u_applied=None,
                 u_min=None, u_max=None, sample_period=None, extrema=None, **kwargs):
        super().__init__(*args, **kwargs)
        applied = self.signal("u") if u_applied is None else u_applied
        self.u_demand = applied if u_demand is None else u_demand
        self.u_min = np.full(applied.shape, -np.inf) if u_min is None else u_min
        self.u_max = np.full(applied.shape, np.inf) if u_max is None else u_max
        self.saturated = np.asarray(self.u_demand != applied, dtype=bool)
        self.sample_period = sample_period
        self.saturation = saturation_summary(self.time, self.saturated, self.u_demand,
                                             t_exit is not None)
        self.drift = np.zeros_like(margin) if drift is None else drift
        self.path = path
        self.lower = lower
        self.upper = upper
        self.margin = margin
        self.t_exit = t_exit
        self.exit_channel = exit_channel
        self.exit_value = exit_value
        verdict = outcome(margin, applied, self.signal("eps"), t_exit, exit_channel,
                          extrema=extrema)
        self.inside = verdict.inside
        self.min_margin = verdict.min_margin
        self.max_abs_u, self.max_abs_eps = verdict.max_abs_u, verdict.max_abs_eps

    def signal(self, prefix):
        """Rows of the outputs whose label starts with ``prefix[``: ``(count, M)``."""
        rows = [i for i, label in enumerate(self.output_labels) if label.startswith(prefix + "[")]
        return np.asarray(self.outputs)[rows]


class CorridorExit(ValueError):
    """The output left its corridor during a simulation.

    Attributes
    ----------
    t : float
        Time of the exit.
    channel : int
        Output channel that left.
    value : float
        Output value at the exit (on the bound, to rounding).
    lower, upper : float
        The bounds of that channel at that time.
    response : CorridorResponse
        The response up to the exit.

    Examples
    --------
    An uncontrolled drift ``x' = 1`` leaves ``-1 < y < 1`` at ``t = 1``:

    >>> plant = ct.nlsys(lambda t, x, u, p: [1.0 + 0 * u[0]], lambda t, x, u, p: [x[0]],
    ...                  states=1, inputs=["u[0]"], outputs=["y[0]"], name="drift")
    >>> idle = ct.nlsys(None, lambda t, x, u, p: [0.0], inputs=["eps[0]"],
    ...                 outputs=["u[0]"], name="idle")
    >>> clsys = cb.closed_loop(plant, cb.eps_transform(cb.Corridor(-1.0, 1.0)), idle)
    >>> try:
    ...     cb.simulate(clsys, 3.0, x0=[0.0])
    ... except cb.CorridorExit as exit:
    ...     print(round(exit.t, 9), exit.channel, exit.upper)
    1.0 0 1.0
    """

    def __init__(self, t, channel, value, lower, upper, response):
        side = "upper" if abs(value - upper) <= abs(value - lower) else "lower"
        limited = ""
        if response.saturation.exit_while_saturated:
            active = [f"u[{i}]" for i in np.flatnonzero(response.saturated[:, -1])]
            limited = (f" while the input limit was active on {', '.join(active)} (the corridor "
                       "now depends on the limit: see cb.smallest_input_limit)")
        super().__init__(
            f"y[{channel}] left the corridor through its {side} bound at t={t:.9g}: "
            f"y={value:.12g}, bounds ({lower:.12g}, {upper:.12g}){limited}; use "
            "on_exit='return' to get the truncated response"
        )
        self.t, self.channel, self.value = t, channel, value
        self.lower, self.upper = lower, upper
        self.response = response

    def __reduce__(self):
        # rebuilt from its fields (the message is derived from them), notes included, so
        # that it survives pickle and deepcopy: a process pool returns it to the caller
        state = {key: value for key, value in self.__dict__.items()
                 if key not in ("t", "channel", "value", "lower", "upper", "response")}
        return (type(self), (self.t, self.channel, self.value, self.lower, self.upper,
                             self.response), state or None)
