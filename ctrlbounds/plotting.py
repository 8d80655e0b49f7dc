"""Plots of responses with their corridor drawn.

- :func:`plot_corridor` shades ``lower(t) < y < upper(t)`` of one channel;
- :func:`plot_response` draws ``y`` (and optionally ``u``, ``eps``) of one or
  several :class:`~ctrlbounds.CorridorResponse` objects, each output channel
  on its own axes with the corridor shaded;
- :func:`plot_saturation` draws ``u`` against its limits with the
  saturated intervals shaded;
- :func:`plot_tradeoff` draws the smallest margin against the sampling
  period or the input limit tried by a search.
"""

from __future__ import annotations

import numpy as np


__all__ = ["plot_corridor", "plot_response", "plot_saturation", "plot_tradeoff"]

CORRIDOR_STYLE = {"color": "tab:green", "alpha": 0.18, "linewidth": 0}
BOUND_STYLE = {"color": "tab:green", "linewidth": 1.0}


def plot_corridor(ax, t, lower, upper, *, label="corridor"):
    """Shade the corridor ``lower < y < upper`` over `t` on `ax`.

    Its two bounds are drawn as lines.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
    t : (M,) array_like
    lower, upper : (M,) array_like
        The bounds at the times `t`.
    label : str, optional
        Legend label of the shaded band.

    Returns
    -------
    matplotlib.axes.Axes
        `ax`.

    Examples
    --------
    >>> import matplotlib.pyplot as plt
    >>> corridor = cb.scaled_corridor(cb.funnel(4.01, 0.1, 0.5), 0.8, 1.0)
    >>> t = np.linspace(0.0, 10.0, 101)
    >>> fig, ax = plt.subplots()
    >>> ax = cb.plot_corridor(ax, t, corridor.lower(t)[0], corridor.upper(t)[0])
    >>> len(ax.lines), len(ax.collections)                    # two bounds, one shaded band
    (2, 1)
    >>> plt.close(fig)
    """
    ax.fill_between(t, lower, upper, label=label, **CORRIDOR_STYLE)
    ax.plot(t, lower, **BOUND_STYLE)
    ax.plot(t, upper, **BOUND_STYLE)
    return ax


def _as_list(responses):
    return list(responses) if isinstance(responses, (list, tuple)) else [responses]


def plot_response(responses, signals=("y",), *, labels=None, axes=None, title=None,
                  figsize=None):
    """Plot responses, each output channel with its corridor shaded.

    Parameters
    ----------
    responses : CorridorResponse or list of them
        Responses to draw on the same axes (for instance the gamma study of
        Example 6); the corridor of the first one is shaded.
    signals : sequence of {"y", "u", "eps"}
        Groups of signals to draw; ``"y"`` gets one axes per channel.
    labels : list of str, optional
        Legend labels, one per response.
    axes : sequence of matplotlib Axes, optional
        Axes to draw on (one per panel); new figure if omitted.
    title : str, optional
        Title of the figure.
    figsize : tuple, optional
        Figure size in inches when a new figure is made.

    Returns
    -------
    numpy.ndarray of Axes

    Examples
    --------
    >>> import matplotlib.pyplot as plt
    >>> A, B, L = [[0.0]], [[1.0]], [[1.0]]
    >>> clsys = cb.closed_loop(cb.linear_plant(A, B, L), cb.eps_transform(cb.Corridor(-1.0, 1.0)),
    ...                        cb.state_feedback(A, B, L, K=2.0))
    >>> axes = cb.plot_response(cb.simulate(clsys, 2.0, x0=[0.5]), signals=("y", "u"))
    >>> axes.shape
    (2,)
    >>> plt.close("all")
    """
    import matplotlib.pyplot as plt

    responses = _as_list(responses)
    first = responses[0]
    panels = []
    for group in signals:
        if group not in ("y", "u", "eps"):
            raise ValueError(f"signals must be among 'y', 'u', 'eps', got {group!r}")
        count = first.signal(group).shape[0]
        panels += [(group, k) for k in range(count)] if group == "y" else [(group, None)]
    if axes is None:
        fig, axes = plt.subplots(len(panels), 1, sharex=True, squeeze=False,
                                 figsize=figsize or (7, 2.4 * len(panels) + 0.6))
        axes = axes[:, 0]
        if title:
            fig.suptitle(title)
    axes = np.atleast_1d(axes)
    if len(axes) != len(panels):
        raise ValueError(f"axes must hold {len(panels)} Axes for signals {tuple(signals)}, got {len(axes)}")
    labels = labels or [None] * len(responses)
    for ax, (group, k) in zip(axes, panels):
        if group == "y":
            plot_corridor(ax, first.time, first.lower[k], first.upper[k])
        for resp, label in zip(responses, labels):
            rows = resp.signal(group)
            picked = [rows[k]] if k is not None else list(rows)
            for j, row in enumerate(picked):
                name = f"{group}[{k if k is not None else j}]"
                text = name if label is None else f"{name}, {label}"
                ax.plot(resp.time, row, label=text)
        ax.set_ylabel(f"y[{k}]" if group == "y" else group)
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best", fontsize="small")
    axes[-1].set_xlabel("t [s]")
    return axes


SATURATED_STYLE = {"color": "tab:red", "alpha": 0.15, "linewidth": 0}


def plot_saturation(response, *, axes=None, title=None):
    """Plot ``u`` against its limits, saturated intervals shaded.

    Each input gets an axes: the applied ``u`` (solid), the controller's
    demand (dashed, where it differs), the limits ``u_min``, ``u_max``
    (black) and the intervals where the limit was active (shaded red),
    plus the fraction of time and the peak demand in the title line.

    Parameters
    ----------
    response : CorridorResponse
    axes : sequence of matplotlib Axes, optional
        One per input; a new figure if omitted.
    title : str, optional

    Returns
    -------
    numpy.ndarray of Axes

    Examples
    --------
    >>> import matplotlib
    >>> matplotlib.use("Agg")
    >>> import ctrlbounds as cb
    >>> plant = cb.linear_plant([[0.0]], [[1.0]], [[1.0]], D=[[1.0]])
    >>> phi = cb.eps_transform(cb.Corridor(-1.0, 1.0))
    >>> clsys = cb.closed_loop(plant, phi, cb.state_feedback([[0.0]], [[1.0]], [[1.0]], 2.0),
    ...                        u_limits=(-0.3, 0.3))
    >>> axes = cb.plot_saturation(cb.simulate(clsys, 3.0, x0=[0.5], f=0.2))
    >>> len(axes)
    1
    """
    import matplotlib.pyplot as plt

    u, t = response.signal("u"), response.time
    m = u.shape[0]
    if axes is None:
        fig, axes = plt.subplots(m, 1, sharex=True, squeeze=False, figsize=(7, 2.4 * m + 0.6))
        axes = axes[:, 0]
        if title:
            fig.suptitle(title)
    axes = np.atleast_1d(axes)
    if len(axes) != m:
        raise ValueError(f"axes must hold {m} Axes (one per input), got {len(axes)}")
    summary = response.saturation
    for i, ax in enumerate(axes):
        for a, b in summary.intervals[i]:
            ax.axvspan(a, b if b > a else a + (t[-1] - t[0]) * 1e-3, **SATURATED_STYLE)
        if np.any(response.saturated[i]):
            ax.plot(t, response.u_demand[i], "--", color="tab:gray", linewidth=0.9,
                    label=f"u[{i}] demanded")
        ax.plot(t, u[i], color="tab:blue", label=f"u[{i}] applied")
        for bound in (response.u_min[i], response.u_max[i]):
            if np.all(np.isfinite(bound)):
                ax.plot(t, bound, color="black", linewidth=1.0)
        limited = np.concatenate([response.u_min[i], response.u_max[i]])
        limited = limited[np.isfinite(limited)]
        if limited.size:
            span = max(np.max(np.abs(limited)), np.max(np.abs(u[i])))
            ax.set_ylim(-1.6 * span, 1.6 * span)
        ax.set_title(f"u[{i}]: limit active {100 * summary.fraction[i]:.1f} % of the time, "
                     f"peak demand {summary.peak_demand[i]:.4g}", fontsize="small")
        ax.set_ylabel(f"u[{i}]")
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best", fontsize="small")
    axes[-1].set_xlabel("t [s]")
    return axes


def plot_tradeoff(result, *, ax=None, label=None):
    """Plot the smallest margin against the values a search tried.

    Parameters
    ----------
    result : SearchResult
        From :func:`~ctrlbounds.largest_sample_period` (margin against
        ``h``) or :func:`~ctrlbounds.smallest_input_limit` (against ``U``,
        or the scale of a limit shape).
    ax : matplotlib Axes, optional
    label : str, optional
        Legend label of the curve.

    Returns
    -------
    matplotlib Axes

    Examples
    --------
    >>> import matplotlib
    >>> matplotlib.use("Agg")
    >>> import ctrlbounds as cb
    >>> from ctrlbounds.deployment import SearchResult
    >>> res = SearchResult("h", 0.2, (0.2, 0.25), (1e-4, 1.0), 0.1, 3,
    ...                    ((0.1, True, 0.3), (0.2, True, 0.1), (0.25, False, 0.0)), "")
    >>> cb.plot_tradeoff(res).get_xlabel()
    'sampling period h [s]'
    """
    import matplotlib.pyplot as plt

    if ax is None:
        _, ax = plt.subplots(figsize=(6, 3.2))
    rows = sorted((v, ok, mg) for v, ok, mg in result.tried if np.isfinite(v))
    values = np.array([r[0] for r in rows])
    margins = np.array([r[2] for r in rows])
    held = np.array([r[1] for r in rows], dtype=bool)
    line, = ax.plot(values, margins, "-", linewidth=0.8, label=label)
    ax.plot(values[held], margins[held], "o", color=line.get_color(), label="held")
    ax.plot(values[~held], margins[~held], "x", color="tab:red", label="left the corridor")
    if np.isfinite(result.value):
        ax.axvline(result.value, color="black", linewidth=0.8, linestyle=":")
    ax.set_xscale("log")
    ax.set_xlabel({"h": "sampling period h [s]", "U": "input limit U"}.get(
        result.quantity, "scale of the input limits' shape"))
    ax.set_ylabel("min margin of y")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize="small")
    return ax
