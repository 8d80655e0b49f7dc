"""Plots of responses with their corridor drawn.

- :func:`plot_corridor` shades ``lower(t) < y < upper(t)`` of one channel;
- :func:`plot_response` draws ``y`` (and optionally ``u``, ``eps``) of one or
  several :class:`~ctrlbounds.CorridorResponse` objects, each output channel
  on its own axes with the corridor shaded.
"""

from __future__ import annotations

import numpy as np


__all__ = ["plot_corridor", "plot_response"]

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
