"""Every figure of the paper, drawn from simulated responses.

One table, :data:`FIGURES`, says what each figure shows (which runs, which
signals, titles); one function, :func:`make_figure`, draws any of them with
:func:`ctrlbounds.plot_response` (corridor shaded).  The exception is
Fig. 000, the two curves ``S(eps)`` of Examples 1 and 2, which needs no
simulation (:func:`figure_000`).

Figures are ``matplotlib.figure.Figure`` objects not registered with pyplot,
so drawing them needs no GUI backend and leaves no global state; save them
with ``fig.savefig(path)``.  In a notebook pass ``pyplot=True`` and call
``plt.show()``.

Names follow the paper's LaTeX labels (``Fig1``, ``Fig2a``, ...).  Fig. 2a
exists in two readings (ERRATA.md 7): ``Fig2a_2_11`` (caption: g from
(2_11), f = 0) and ``Fig2a_2_9`` (text: g from (2_9), f = 0).
``Fig44_nominal`` is Example 7 with its nominal (Hurwitz) A, which the paper
describes but does not plot.
"""

from __future__ import annotations

import pathlib
from dataclasses import dataclass

import numpy as np

import ctrlbounds as cb

__all__ = ["FigureSpec", "FIGURES", "FIGURE_NAMES", "make_figure", "figure_000", "save_figures"]


@dataclass(frozen=True)
class FigureSpec:
    """What one figure shows.

    Attributes
    ----------
    name : str
        File stem, the paper's label (``"Fig3"``).
    title : str
        Figure title: the figure, the example and the equations.
    runs : tuple of str
        Names of the runs drawn (several: one line each, with a legend).
    signals : tuple of str
        Groups passed to :func:`ctrlbounds.plot_response`; ``"y"`` gives one
        panel per output channel, others one panel each.
    panels : tuple of str
        Panel titles, in the order of the panels.
    ylabels : tuple of str
        Axis labels in the paper's notation.
    labels : tuple of str, optional
        Legend labels, one per run.
    with_f : bool
        Also draw the disturbance ``f(t)`` on the ``u`` panel (Fig. 1b).
    """

    name: str
    title: str
    runs: tuple
    signals: tuple
    panels: tuple
    ylabels: tuple
    labels: tuple = ()
    with_f: bool = False


_Y_U = (("y", "u"), ("(a) $y(t)$", "(b) $u(t)$"), ("$y$", "$u$"))
_Y12 = (("y",), ("(a) $y_1(t)$", "(b) $y_2(t)$"), ("$y_1$", "$y_2$"))

#: Every simulated figure, in the paper's order.
FIGURES = (
    FigureSpec("Fig1", "Fig. 1 - Example 5: $0.8g(t) < y < g(t)$, $g$ from (2_9), $f$ from (2_10)",
               ("ex5_2_9_noise",), ("y", "u"), ("(a) $y(t)$", "(b) $u(t)$ and $f(t)$"),
               ("$y$", "$u$, $f$"), with_f=True),
    FigureSpec("Fig2a_2_11", "Fig. 2a (caption) - Example 5: $g$ from (2_11), $f = 0$",
               ("ex5_2_11_f0",), *_Y_U),
    FigureSpec("Fig2a_2_9", "Fig. 2a (text, ERRATA 7) - Example 5: $g$ from (2_9), $f = 0$",
               ("ex5_2_9_f0",), *_Y_U),
    FigureSpec("Fig2", "Fig. 2 - Example 5: $g$ from (2_11), $f$ from (2_10)",
               ("ex5_2_11_noise",), *_Y_U),
    FigureSpec("Fig3", "Fig. 3 - Example 6: bounds (5_11), $x(0) = (5/3, 2/3, -1)$",
               ("ex6_5_11",), *_Y12),
    FigureSpec("Fig3a", "Fig. 3a - Example 6: $u = K_1 y + K_2\\varepsilon$ (5_2), bounds (5_11)",
               ("ex6_5_11",), ("u",), ("$u(t) = $col$\\{u_1, u_2\\}$",), ("$u$",)),
    FigureSpec("Fig4", "Fig. 4 - Example 6: bounds (5_12), $x(0) = (10/3, -5/3, -1)$",
               ("ex6_5_12",), *_Y12),
    FigureSpec("Fig5", "Fig. 5 - Example 6: $u = K_1 y + \\gamma K_2 \\varepsilon$, bounds (5_11), "
               "$x(0) = (1, 1, 0)$",
               ("ex6_gamma1", "ex6_gamma10", "ex6_gamma100"), *_Y12,
               labels=("$\\gamma = 1$", "$\\gamma = 10$", "$\\gamma = 100$")),
    FigureSpec("Fig44", "Fig. 44 - Example 7: law (6_50), non-Hurwitz $A$, $x(0) = (2, 1, 1)$ "
               "((b) not in the paper)", ("ex7_non_hurwitz",), *_Y_U),
    FigureSpec("Fig44_nominal", "Example 7 (not plotted in the paper): law (6_50), nominal "
               "Hurwitz $A$, $x(0) = (2, 1, 1)$", ("ex7_nominal",), *_Y_U),
)
_BY_NAME = {spec.name: spec for spec in FIGURES}
#: Every figure, Fig. 000 first.
FIGURE_NAMES = ("Fig000",) + tuple(_BY_NAME)


#: Line colours: matplotlib's cycle without its green, the corridor's colour.
LINE_COLORS = ("tab:blue", "tab:orange", "tab:red", "tab:purple", "tab:brown", "tab:pink")


def _new_figure(panels, pyplot=False):
    width = 6.0 if panels == 1 else 5.5 * panels
    if pyplot:
        import matplotlib.pyplot as plt

        fig = plt.figure(figsize=(width, 4.0), layout="constrained")
    else:
        from matplotlib.figure import Figure

        fig = Figure(figsize=(width, 4.0), layout="constrained")
    axes = [fig.add_subplot(1, panels, j + 1) for j in range(panels)]
    for ax in axes:
        ax.set_prop_cycle(color=LINE_COLORS)
    return fig, axes


def _panel_groups(spec, response):
    """The signal group of each panel, as :func:`ctrlbounds.plot_response` lays them out."""
    return [group for group in spec.signals
            for _ in range(response.signal(group).shape[0] if group == "y" else 1)]


def _add_disturbance(ax, response):
    f = np.asarray(response.inputs).reshape(-1, response.time.size)
    for j, row in enumerate(f):
        ax.plot(response.time, row, color="tab:gray", linewidth=0.8, label=f"f[{j}]")
    ax.legend(loc="best", fontsize="small")


def make_figure(spec, responses, *, pyplot=False):
    """Draw one figure from the responses of its runs.

    Parameters
    ----------
    spec : FigureSpec or str
        A figure of :data:`FIGURES` or its name (``"Fig000"`` too).
    responses : Mapping[str, CorridorResponse]
        Responses by run name (must hold every run of `spec`).
    pyplot : bool, optional
        Create the figure with ``matplotlib.pyplot`` (so that ``plt.show()``
        and Jupyter's inline backend display it); default False, a bare
        ``Figure`` that needs no GUI backend.

    Returns
    -------
    matplotlib.figure.Figure
    """
    if isinstance(spec, str):
        if spec == "Fig000":
            return figure_000(pyplot=pyplot)
        if spec not in _BY_NAME:
            raise ValueError(f"unknown figure {spec!r}; the figures are {FIGURE_NAMES}")
        spec = _BY_NAME[spec]
    missing = [name for name in spec.runs if name not in responses]
    if missing:
        raise ValueError(f"figure {spec.name} needs the response(s) of {missing}")
    resps = [responses[name] for name in spec.runs]
    groups = _panel_groups(spec, resps[0])
    fig, axes = _new_figure(len(groups), pyplot)
    cb.plot_response(resps, signals=spec.signals, axes=axes, labels=list(spec.labels) or None)
    for ax, title, ylabel in zip(axes, spec.panels, spec.ylabels):
        ax.set_title(title, fontsize="medium")
        ax.set_ylabel(ylabel)
        ax.set_xlabel("t [s]")
    if spec.with_f:
        _add_disturbance(axes[groups.index("u")], resps[0])
    fig.suptitle(spec.title)
    return fig


def figure_000(eps=None, *, pyplot=False):
    """Fig. 000: ``S(eps)`` of Example 1 (``r = 1``) and Example 2 (1.5, 0.5).

    Both are the toolbox's transforms with ``g(t) = 1``: Example 1 is the
    rational sigmoid on ``(r - 1) g < y < (r + 1) g``, Example 2 the
    logistic one on ``r_low g < y < r_up g`` (``Phi = g S(eps) = S(eps)``).

    Parameters
    ----------
    eps : array_like, optional
        Abscissae (default ``linspace(-10, 10, 801)``).
    pyplot : bool, optional
        As for :func:`make_figure`.

    Returns
    -------
    matplotlib.figure.Figure
    """
    eps = np.linspace(-10.0, 10.0, 801) if eps is None else np.asarray(eps, dtype=float)
    t = np.zeros(eps.size)
    curves = {
        "Example 1: $\\varepsilon/(1+|\\varepsilon|) + 1$":
            cb.eps_transform(cb.scaled_corridor(1.0, 0.0, 2.0), sigmoid="rational"),
        "Example 2: $(1.5e^{\\varepsilon} + 0.5)/(e^{\\varepsilon} + 1)$":
            cb.eps_transform(cb.scaled_corridor(1.0, 0.5, 1.5), sigmoid="logistic"),
    }
    fig, (ax,) = _new_figure(1, pyplot)
    for label, phi in curves.items():
        ax.plot(eps, phi.phi(eps[np.newaxis], t)[0], label=label)
    for level in (0.0, 0.5, 1.5, 2.0):
        ax.axhline(level, color="tab:gray", linewidth=0.6, linestyle=":")
    ax.set_xlabel("$\\varepsilon$")
    ax.set_ylabel("$S(\\varepsilon)$")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize="small")
    fig.suptitle("Fig. 000 - $S(\\varepsilon)$ of Example 1 ($r = 1$) and Example 2 "
                 "($\\overline{r} = 1.5$, $\\underline{r} = 0.5$)")
    return fig


def save_figures(responses, out, *, names=FIGURE_NAMES, dpi=110, progress=None):
    """Draw figures and write them as ``out/<name>.png``.

    Parameters
    ----------
    responses : Mapping[str, CorridorResponse]
    out : path-like
        Existing folder.
    names : sequence of str, optional
        Figures to draw (default all, :data:`FIGURE_NAMES`).
    dpi : int, optional
    progress : callable, optional
        Wraps the iteration over `names` (e.g. ``tqdm.tqdm``).

    Returns
    -------
    tuple of pathlib.Path
    """
    out = pathlib.Path(out)
    paths = []
    for name in (progress(names) if progress else names):
        path = out / f"{name}.png"
        make_figure(name, responses).savefig(path, dpi=dpi)
        paths.append(path)
    return tuple(paths)
