"""Simulation results: a corridor-aware time response and the exit error."""

from __future__ import annotations

import control as ct
import numpy as np

__all__ = ["CorridorResponse", "CorridorExit"]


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
        Smallest margin over channels and samples.
    t_exit, exit_channel, exit_value : float, int, float or None
        Where a run left its corridor (None when it did not).
    drift : (v, M) ndarray
        ``|h(t, x) - Phi(eps, t)|`` for a plant with a nonlinear output
        (the integration's consistency error); zeros for ``y = C x``.
    path : str
        ``"matrix"`` (plant and controller integrated as matrices) or
        ``"functions"`` (the blocks' own functions called).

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
                 exit_channel=None, exit_value=None, **kwargs):
        super().__init__(*args, **kwargs)
        self.drift = np.zeros_like(margin) if drift is None else drift
        self.path = path
        self.lower = lower
        self.upper = upper
        self.margin = margin
        self.t_exit = t_exit
        self.exit_channel = exit_channel
        self.exit_value = exit_value
        self.inside = bool(t_exit is None and margin.size and np.all(margin > 0))
        self.min_margin = float(np.min(margin)) if margin.size else float("nan")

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
        super().__init__(
            f"y[{channel}] left the corridor through its {side} bound at t={t:.9g}: "
            f"y={value:.12g}, bounds ({lower:.12g}, {upper:.12g}); use on_exit='return' "
            "to get the truncated response"
        )
        self.t, self.channel, self.value = t, channel, value
        self.lower, self.upper = lower, upper
        self.response = response
