"""The result of :func:`ctrlbounds.sweep`: per-case verdicts and margins."""

from __future__ import annotations

import types
from dataclasses import dataclass, field
from typing import Mapping, Optional

import numpy as np

__all__ = ["SweepCase", "SweepResult", "SweepInterrupted", "STATUSES"]

#: Per-case statuses: stayed inside, left the corridor, or could not be simulated.
STATUSES = ("inside", "exited", "error")

_FLOAT_FIELDS = ("min_margin", "max_abs_u", "max_abs_eps", "t_exit")


@dataclass(frozen=True)
class SweepCase:
    """One case of a sweep.

    Attributes
    ----------
    index : int
        Position in the sweep (in a partial result too, where the cases
        that did not run are left out).
    params : dict
        The parameters ``build`` received.
    status : {"inside", "exited", "error"}
    inside : bool
    min_margin, max_abs_u, max_abs_eps : float
        Smallest distance to a bound, largest ``|u_i|`` and ``|eps_k|``
        over the output times (NaN only for ``status == "error"``).
    t_exit : float
        Exit time (NaN unless the case exited).
    exit_channel : int
        Channel that left (-1 unless the case exited).
    error : str or None
        ``"ExceptionType: message"`` when ``build`` or the simulation failed.
    trajectory : CorridorResponse or None
        The case simulated again by :func:`~ctrlbounds.simulate`, when the
        sweep kept it (``cb.sweep(..., keep=...)``); None otherwise.

    Examples
    --------
    >>> phi = cb.eps_transform(cb.Corridor(-1.0, 1.0))
    >>> def build(p):
    ...     plant = cb.linear_plant([[p["a"]]], [[1.0]], [[1.0]])
    ...     ctrl = cb.state_feedback([[p["a"]]], [[1.0]], [[1.0]], K=2.0)
    ...     return cb.closed_loop(plant, phi, ctrl), [0.5]
    >>> result = cb.sweep(build, {"a": [-1.0, 1.0]}, 1.0, n=2, sampler="grid", progress=False)
    >>> case = result.case(1)
    >>> case.params, case.status, case.t_exit
    ({'a': 1.0}, 'inside', nan)
    >>> round(case.max_abs_eps, 6)                 # eps(0) = Phi^-1(0.5) = ln 3
    1.098612
    """

    index: int
    params: dict
    status: str
    inside: bool
    min_margin: float
    max_abs_u: float
    max_abs_eps: float
    t_exit: float
    exit_channel: int
    error: Optional[str]
    trajectory: Optional[object] = None


def _readonly(array):
    array = np.asarray(array)
    array.setflags(write=False)
    return array


@dataclass(frozen=True, eq=False)
class SweepResult:
    """Per-case outcomes of a parameter sweep (frozen).

    Its arrays are read-only.

    Attributes
    ----------
    names : tuple of str
        Parameter names, in the order of the space.
    params : mapping
        ``name -> array`` of the parameter values of every case.
    status : ndarray of str
        ``"inside"``, ``"exited"`` or ``"error"`` per case.
    inside : ndarray of bool
    min_margin, max_abs_u, max_abs_eps, t_exit : ndarray of float
        See :class:`SweepCase`; NaN marks an error case (and, for
        ``t_exit``, a case that did not exit), never a lost value.
    exit_channel : ndarray of int
    error : tuple of (str or None)
    path : ndarray of str
        How each case was integrated: ``"batch"`` (vectorized with others),
        ``"simulate"`` (``cb.simulate``: closed loops with user blocks, and
        cases the batch solver could not finish) or ``"none"`` (not
        simulated).
    horizon : float
        Last output time.
    elapsed : float
        Wall time of the sweep [s].
    index : ndarray of int
        Position of each case in the whole sweep, increasing (default
        ``0, 1, ...``; in a partial result the finished cases' positions).
    n_requested : int
        Number of cases the sweep asked for (default: all are here).
    max_abs_x : ndarray of float
        Largest ``|x(t)|`` of the plant's state per case (NaN where unknown:
        errors, user plants simulated without matrices).
    hypotheses : HypothesisChecks or None
        The per-case hypothesis checks of ``cb.sweep(..., hypotheses=True)``
        (:mod:`ctrlbounds.sweeps.hypotheses`); None otherwise.
    trajectories : mapping
        ``position -> CorridorResponse`` of the cases whose trajectories the
        sweep kept (``cb.sweep(..., keep=...)``, ``sweeps/trajectories.py``),
        each simulated again by :func:`~ctrlbounds.simulate`; empty by
        default (a sweep keeps only the scalars of each case).

    Notes
    -----
    An interrupted sweep (:class:`SweepInterrupted`) gives a *partial*
    result: it holds only the cases that finished (:attr:`partial`,
    :attr:`missing`).  Every summary is over those cases, so
    :attr:`fraction_inside` does not count unrun cases as failures, and
    ``to_pandas()`` has one row per finished case, indexed by its position
    in the whole sweep.

    Examples
    --------
    A strong and a weak gain against a constant disturbance ``f = 4``:

    >>> phi = cb.eps_transform(cb.Corridor(-1.0, 1.0))
    >>> def build(p):
    ...     plant = cb.linear_plant([[0.0]], [[1.0]], [[1.0]], D=[[1.0]])
    ...     ctrl = cb.state_feedback([[0.0]], [[1.0]], [[1.0]], K=p["K"])
    ...     return cb.closed_loop(plant, phi, ctrl), [0.5]
    >>> result = cb.sweep(build, {"K": [0.1, 2.0]}, 1.0, n=2, sampler="grid",
    ...                   f=lambda t: 4.0, progress=False)
    >>> len(result), result.fraction_inside, result.status.tolist()
    (2, 0.5, ['exited', 'inside'])
    >>> [case.params for case in result.failures()]
    [{'K': 0.1}]
    """

    names: tuple
    params: Mapping
    status: np.ndarray
    inside: np.ndarray
    min_margin: np.ndarray
    max_abs_u: np.ndarray
    max_abs_eps: np.ndarray
    t_exit: np.ndarray
    exit_channel: np.ndarray
    error: tuple
    path: np.ndarray
    horizon: float
    elapsed: float
    index: Optional[np.ndarray] = None
    n_requested: Optional[int] = None
    hypotheses: Optional[object] = None
    max_abs_x: Optional[np.ndarray] = None
    trajectories: Mapping = field(default_factory=dict)

    def __post_init__(self):
        object.__setattr__(self, "params", types.MappingProxyType(
            {name: _readonly(self.params[name]) for name in self.names}))
        for name in ("status", "inside", "exit_channel", "path") + _FLOAT_FIELDS:
            object.__setattr__(self, name, _readonly(getattr(self, name)))
        object.__setattr__(self, "error", tuple(self.error))
        count = self.status.size
        max_x = np.full(count, np.nan) if self.max_abs_x is None else self.max_abs_x
        object.__setattr__(self, "max_abs_x", _readonly(np.asarray(max_x, dtype=float)))
        index = np.arange(count) if self.index is None else np.asarray(self.index, dtype=int)
        requested = count if self.n_requested is None else int(self.n_requested)
        if index.shape != (count,) or np.any(np.diff(index) <= 0) or \
                (count and (index[0] < 0 or index[-1] >= requested)):
            raise ValueError(f"index must be {count} increasing positions in "
                             f"range({requested}), got {self.index!r}")
        object.__setattr__(self, "index", _readonly(index))
        object.__setattr__(self, "n_requested", requested)
        kept = {int(i): response for i, response in dict(self.trajectories).items()}
        strangers = np.setdiff1d(np.array(sorted(kept), dtype=int), index)
        if strangers.size:
            raise ValueError(f"trajectories must be of cases of this result, got positions "
                             f"{strangers.tolist()}")
        object.__setattr__(self, "trajectories", types.MappingProxyType(kept))

    def __getstate__(self):
        # a mappingproxy cannot be pickled: the params and trajectories travel as dicts
        return {**self.__dict__, "params": dict(self.params),
                "trajectories": dict(self.trajectories)}

    def __setstate__(self, state):
        state = {key: _readonly(value) if isinstance(value, np.ndarray) else value
                 for key, value in state.items()}
        state["params"] = types.MappingProxyType(
            {name: _readonly(values) for name, values in state["params"].items()})
        state["trajectories"] = types.MappingProxyType(state.get("trajectories", {}))
        self.__dict__.update(state)  # frozen: not through __setattr__

    def __len__(self):
        return self.status.size

    @property
    def partial(self):
        """True when some cases of the sweep did not run (an interrupt)."""
        return len(self) < self.n_requested

    @property
    def missing(self):
        """Positions in the sweep of the cases that did not run."""
        return np.setdiff1d(np.arange(self.n_requested), self.index)

    # -- summaries ---------------------------------------------------------------------
    @property
    def simulated(self):
        """Boolean mask of the cases that were simulated (no error)."""
        return self.status != "error"

    @property
    def n_errors(self):
        """Number of cases that could not be built or simulated."""
        return int(np.sum(~self.simulated))

    @property
    def fraction_inside(self):
        """Fraction of the simulated cases that stayed inside.

        Cases whose ``build`` or simulation failed are not counted (see
        :attr:`n_errors` and :meth:`failures`).
        """
        simulated = self._require_simulated("fraction_inside")
        return float(np.mean(self.inside[simulated]))

    def _require_simulated(self, what):
        simulated = self.simulated
        if not len(self):
            raise ValueError(f"{what}: no case finished (0 of {self.n_requested} ran)")
        if not np.any(simulated):
            raise ValueError(f"{what}: no case was simulated, all {len(self)} failed "
                             f"(first error: {self.error[0]})")
        return simulated

    def case(self, index):
        """The :class:`SweepCase` at position `index` of this result."""
        i = int(index)
        if not -len(self) <= i < len(self):
            raise IndexError(f"case index {index} out of range for a sweep of {len(self)} cases")
        i %= len(self)
        return SweepCase(
            index=int(self.index[i]), params={name: self.params[name][i].item()
                             if hasattr(self.params[name][i], "item") else self.params[name][i]
                             for name in self.names},
            status=str(self.status[i]), inside=bool(self.inside[i]),
            min_margin=float(self.min_margin[i]), max_abs_u=float(self.max_abs_u[i]),
            max_abs_eps=float(self.max_abs_eps[i]), t_exit=float(self.t_exit[i]),
            exit_channel=int(self.exit_channel[i]), error=self.error[i],
            trajectory=self.trajectories.get(int(self.index[i])),
        )

    def worst(self):
        """The simulated case with the smallest margin (an exit if there is one)."""
        simulated = self._require_simulated("worst()")
        margins = np.where(simulated, self.min_margin, np.inf)
        return self.case(int(np.argmin(margins)))

    def failures(self):
        """The cases that left the corridor or could not be simulated, in order."""
        return tuple(self.case(i) for i in np.flatnonzero(self.status != "inside"))

    def summary(self):
        """A few lines: counts, the worst margin, the failures."""
        counts = {s: int(np.sum(self.status == s)) for s in STATUSES}
        run = f"{len(self)} of {self.n_requested} (partial)" if self.partial else f"{len(self)}"
        lines = [f"{run} cases over {self.horizon:g} s in {self.elapsed:.1f} s: "
                 f"{counts['inside']} inside, {counts['exited']} exited, "
                 f"{counts['error']} errors"]
        if counts["inside"] + counts["exited"]:
            worst = self.worst()
            lines.append(f"worst margin {worst.min_margin:.3g} at case {worst.index} {worst.params}")
        return "\n".join(lines)

    def __repr__(self):
        return f"<SweepResult: {self.summary().splitlines()[0]}>"

    # -- export ------------------------------------------------------------------------
    def to_pandas(self):
        """One row per case: a column per parameter, then the outcomes.

        Columns after the parameters: ``inside``, ``min_margin``,
        ``max_abs_u``, ``max_abs_eps``, ``max_abs_x``, ``t_exit``, ``exit_channel``,
        ``status``, ``error``, ``path``.  The index ``case`` is each
        case's position in the sweep (with gaps in a partial result, whose
        unrun cases have no row).  With ``hypotheses=True``: then
        ``theorem``, one column per hypothesis (``minimum_phase``, ...;
        True, False or None where it does not apply) and ``zeros``.
        Needs pandas
        (``pip install ctrlbounds[pandas]``).
        """
        try:
            import pandas as pd
        except ImportError as exc:  # pragma: no cover - exercised without pandas
            raise ImportError("SweepResult.to_pandas() needs pandas: "
                              "pip install ctrlbounds[pandas]") from exc
        columns = {name: np.asarray(self.params[name]) for name in self.names}
        columns.update({
            "inside": self.inside, "min_margin": self.min_margin, "max_abs_u": self.max_abs_u,
            "max_abs_eps": self.max_abs_eps, "max_abs_x": self.max_abs_x, "t_exit": self.t_exit,
            "exit_channel": self.exit_channel, "status": self.status.astype(object),
            "error": list(self.error), "path": self.path.astype(object),
        })
        if self.hypotheses is not None:
            from .hypotheses import HYPOTHESES

            columns["theorem"] = list(self.hypotheses.theorem)
            for name in HYPOTHESES:
                columns[name] = pd.array(list(self.hypotheses.values[name]), dtype="boolean")
            columns["zeros"] = list(self.hypotheses.zeros)
        return pd.DataFrame(columns, index=pd.Index(np.asarray(self.index), name="case"))

    def explain(self):
        """Tabulate inside/outside against the hypotheses that hold.

        Needs ``cb.sweep(..., hypotheses=True)``.  Every failure is either
        predicted by a violated hypothesis or unexplained (a
        counterexample to the theorem as stated when its LMI was checked
        and holds); see :mod:`ctrlbounds.sweeps.explain`.

        Returns
        -------
        Explanation
            ``print()`` it, or ``.to_pandas()``.

        Examples
        --------
        >>> import ctrlbounds as cb
        >>> phi = cb.eps_transform(cb.Corridor(-1.0, 1.0), "logistic")
        >>> def build(p):
        ...     A, B, L = [[p["z"], 1.0], [0.0, 0.0]], [[0.0], [1.0]], [[0.0, 1.0]]
        ...     plant = cb.linear_plant(A, B, L)
        ...     return cb.closed_loop(plant, phi, cb.state_feedback(A, B, L, 2.0)), [0.5, 0.0]
        >>> res = cb.sweep(build, {"z": [-1.0, 1.0]}, 2.0, n=2, sampler="grid",
        ...                progress=False, hypotheses=True)
        >>> res.to_pandas()["minimum_phase"].tolist()
        [True, False]
        >>> len(res.explain().unexplained)
        0
        """
        from .explain import explain

        return explain(self)

    def plot_margins(self, x, y, *, ax=None, log=True, box=None, by_hypothesis=False):
        """Scatter the cases over parameters `x` and `y`, coloured by margin.

        Inside cases are coloured by ``log10(min_margin)`` (or the margin
        itself with ``log=False``); exits are red crosses, errors grey
        crosses.

        Parameters
        ----------
        x, y : str
            Two numeric parameters of the sweep.
        ax : matplotlib Axes, optional
        log : bool
        box : dict, optional
            A box like the sweep's space (e.g. the ``certified_space`` of
            :func:`~ctrlbounds.lmi.largest_certified_box`): its `x`-`y`
            rectangle is drawn, labelled "certified".
        by_hypothesis : bool
            Colour the failures by the first hypothesis they violate
            (needs ``hypotheses=True``); "none" for the unexplained ones.

        Returns
        -------
        matplotlib.axes.Axes
        """
        for name in (x, y):
            if name not in self.params:
                raise ValueError(f"{name!r} is not a parameter of this sweep; "
                                 f"parameters: {', '.join(self.names)}")
            if self.params[name].dtype == object:
                raise ValueError(f"parameter {name!r} is not numeric and cannot be an axis")
        import matplotlib.pyplot as plt

        ax = plt.gca() if ax is None else ax
        px, py = self.params[x], self.params[y]
        inside = self.status == "inside"
        if np.any(inside):
            value = np.log10(self.min_margin[inside]) if log else self.min_margin[inside]
            dots = ax.scatter(px[inside], py[inside], c=value, s=12, cmap="viridis")
            ax.figure.colorbar(dots, ax=ax,
                               label="log10(min margin)" if log else "min margin")
        if by_hypothesis:
            self._scatter_by_hypothesis(ax, px, py, inside)
        else:
            for status, colour in (("exited", "red"), ("error", "grey")):
                mask = self.status == status
                if np.any(mask):
                    ax.scatter(px[mask], py[mask], marker="x", color=colour, s=30,
                               label=f"{status} ({int(mask.sum())})")
        if box is not None:
            _draw_box(ax, box, x, y)
        if np.any(~inside) or box is not None:
            ax.legend(loc="best", fontsize="small")
        ax.set_xlabel(x)
        ax.set_ylabel(y)
        ran = f" ({len(self)} of {self.n_requested} ran)" if self.partial else ""
        ax.set_title(f"{int(inside.sum())} of {len(self)} cases inside{ran}")
        return ax


    def _scatter_by_hypothesis(self, ax, px, py, inside):
        if self.hypotheses is None:
            raise ValueError("by_hypothesis=True needs cb.sweep(..., hypotheses=True)")
        from .explain import first_violated

        labels = np.array([first_violated(self.hypotheses, i) or "none"
                           for i in range(len(self))], dtype=object)
        markers = {"none": ("x", "black")}
        palette = ["red", "tab:orange", "tab:purple", "tab:brown", "tab:pink", "tab:olive",
                   "tab:cyan", "tab:blue", "magenta"]
        for j, name in enumerate(sorted(set(labels[~inside]) - {"none"})):
            markers[name] = ("x", palette[j % len(palette)])
        for name, (marker, colour) in markers.items():
            mask = ~inside & (labels == name)
            if np.any(mask):
                text = "no hypothesis violated" if name == "none" else f"violates {name}"
                ax.scatter(px[mask], py[mask], marker=marker, color=colour, s=36,
                           label=f"left, {text} ({int(mask.sum())})")


def _draw_box(ax, box, x, y):
    """The `x`-`y` rectangle of a box ``{name: (lo, hi) or [value]}``."""
    from matplotlib.patches import Rectangle

    def ends(name):
        entry = box[name]
        if isinstance(entry, tuple):
            return float(entry[0]), float(entry[1])
        values = [float(v) for v in entry]
        return min(values), max(values)

    (x0, x1), (y0, y1) = ends(x), ends(y)
    ax.add_patch(Rectangle((x0, y0), x1 - x0, y1 - y0, fill=False, edgecolor="green", lw=2,
                           label="certified box"))


class SweepInterrupted(KeyboardInterrupt):
    """A sweep stopped by an interrupt, with its finished cases.

    A :class:`KeyboardInterrupt`, so Ctrl-C still stops a script (or a
    loop of sweeps); catch it to keep the work done.

    Parameters
    ----------
    result : SweepResult
        The partial result (``result.partial`` is True unless every case
        had finished).
    checkpoint : str or None
        The checkpoint directory, if the sweep kept one.

    Examples
    --------
    >>> import numpy as np
    >>> empty = SweepResult(names=("a",), params={"a": np.zeros(0)},
    ...     status=np.zeros(0, "<U6"), inside=np.zeros(0, bool), min_margin=np.zeros(0),
    ...     max_abs_u=np.zeros(0), max_abs_eps=np.zeros(0), t_exit=np.zeros(0),
    ...     exit_channel=np.zeros(0, int), error=(), path=np.zeros(0, "<U8"),
    ...     horizon=2.0, elapsed=0.1, n_requested=8)
    >>> try:
    ...     raise SweepInterrupted(empty)
    ... except KeyboardInterrupt as exc:
    ...     print(exc.result.partial, len(exc.result.missing))
    True 8
    """

    def __init__(self, result, checkpoint=None):
        super().__init__(result, checkpoint)
        self.result, self.checkpoint = result, checkpoint

    def __str__(self):
        text = (f"sweep interrupted: {len(self.result)} of {self.result.n_requested} cases "
                "finished; the partial result is this exception's .result "
                "(in IPython: sys.last_value.result)")
        if self.checkpoint is not None:
            text += (f"; they are kept in checkpoint {str(self.checkpoint)!r}: the same sweep "
                     "with the same checkpoint runs only the others")
        return text
