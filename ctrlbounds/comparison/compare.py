"""Several controllers on the same plant and corridor, measured the same way.

:func:`compare` runs every controller of a dict through
:func:`ctrlbounds.simulate` (and, over a parameter space, :func:`ctrlbounds.sweep`;
optionally the deployment searches) and collects one :class:`MethodResult`
per controller into a :class:`Comparison`.  Nothing is recomputed here: the
numbers are those the public functions return, reduced by :func:`_metrics`.
The certificate of a law of Theorems 2-4 is :func:`ctrlbounds.lmi.certify_box`
on the nominal point alone (:func:`_certificate`): "certified" means that an
LMI holds, which is kept apart from what the simulation showed.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Optional

import control as ct
import numpy as np

from ..baselines.base import Baseline
from ..deployment import largest_sample_period, smallest_input_limit
from ..engine import SampledController
from ..lmi import SolverUnavailableError, certify_box
from ..lmi._cases import theorem_of
from ..simulation import simulate
from ..sweeps import sweep

__all__ = ["Comparison", "MethodResult", "compare"]

#: The columns of :meth:`Comparison.to_pandas` (the scalar fields of :class:`MethodResult`).
COLUMNS = ("inside", "t_exit", "min_margin", "min_relative_margin", "peak_u",
           "total_variation_u", "integral_u2", "fraction_inside", "n_cases", "input_limit",
           "sample_period", "certified", "certificate_reason", "seconds")


#: The sample-period search stops at ``span / SAMPLES_MAX``: below the 500000 steps
#: :func:`~ctrlbounds.simulate` allows by default (every sample is a restart).
SAMPLES_MAX = 400_000


def _frozen(values):
    array = np.array(values, dtype=float)
    array.flags.writeable = False
    return array


@dataclass(frozen=True)
class MethodResult:
    """What :func:`compare` measured for one controller.

    Attributes
    ----------
    name : str
        The key of the controller in the dict.
    inside : bool
        The nominal run stayed strictly inside its corridor.
    t_exit : float or None
        When it left (None if it did not).
    min_margin : float
        Smallest distance to a bound (``CorridorResponse.min_margin``).
    min_relative_margin : float
        Smallest distance to a bound over the corridor's width, over
        channels and output times.
    peak_u : float
        ``max |u_i(t)|`` over inputs and output times.
    total_variation_u : float
        ``sum_i sum_j |u_i(t_{j+1}) - u_i(t_j)|`` on the output times.
    integral_u2 : float
        ``int sum_i u_i^2 dt``, trapezoidal rule on the output times (up
        to the exit for a run that left).
    fraction_inside : float or None
        Over the parameter space: ``SweepResult.fraction_inside`` (None
        without a space).
    n_cases : int or None
        Cases of the sweep.
    input_limit, sample_period : float or None
        ``cb.smallest_input_limit(...).value`` and
        ``cb.largest_sample_period(...).value`` with ``searches=True``
        (None when the nominal run leaves: no limit or sampling can help;
        ``sample_period`` is nan when even ``span / SAMPLES_MAX`` fails,
        the smallest period the simulator's default ``max_steps`` allows).
    seconds : float
        Wall time of the nominal run.
    certificate : Certificate or None
        :func:`ctrlbounds.lmi.certify_box` of the controller's law on the
        nominal point's plant (Theorem 2, 3 or 4, the theorem its law
        comes from); None when no certificate applies or none was asked.
    certificate_reason : str
        One line: why there is no certificate, or what it found
        (``"Theorem 2 LMI holds, beta=0.5"``, ``"LMI infeasible: ..."``).
    certified : bool
        ``certificate.feasible``: an LMI holds (not a simulation).
    time, y, u, lower, upper : ndarray
        The nominal run's output times, ``y`` ``(v, M)``, ``u`` ``(m, M)``
        and the corridor's bounds ``(v, M)`` (for :meth:`Comparison.plot`).

    Examples
    --------
    >>> from ctrlbounds.comparison import MethodResult
    >>> r = MethodResult("funnel", True, None, 0.5, 0.25, 2.0, 3.0, 1.0, 0.01)
    >>> r.row()["min_relative_margin"], r.fraction_inside
    (0.25, None)
    """

    name: str
    inside: bool
    t_exit: Optional[float]
    min_margin: float
    min_relative_margin: float
    peak_u: float
    total_variation_u: float
    integral_u2: float
    seconds: float
    fraction_inside: Optional[float] = None
    n_cases: Optional[int] = None
    input_limit: Optional[float] = None
    sample_period: Optional[float] = None
    certificate: object = field(default=None, repr=False)
    certificate_reason: str = "not asked (certify=False)"
    time: np.ndarray = field(default=None, repr=False)
    y: np.ndarray = field(default=None, repr=False)
    u: np.ndarray = field(default=None, repr=False)
    lower: np.ndarray = field(default=None, repr=False)
    upper: np.ndarray = field(default=None, repr=False)

    @property
    def certified(self):
        """An LMI certificate holds for this controller on the nominal plant."""
        return bool(self.certificate is not None and self.certificate.feasible)

    def row(self):
        """The scalar results as a dict (one row of :meth:`Comparison.to_pandas`)."""
        return {name: getattr(self, name) for name in COLUMNS}


@dataclass(frozen=True)
class Comparison:
    """What :func:`compare` found, one result per controller.

    Attributes
    ----------
    results : tuple of MethodResult
        In the order of the controllers' dict.

    Examples
    --------
    >>> from ctrlbounds.comparison import Comparison, MethodResult
    >>> r = MethodResult("a", True, None, 0.5, 0.25, 2.0, 3.0, 1.0, 0.01)
    >>> c = Comparison((r,))
    >>> c.names, c["a"].peak_u, float(c.table.loc["a", "min_relative_margin"])
    (('a',), 2.0, 0.25)
    """

    results: tuple

    @property
    def names(self):
        """The controllers' names, in order."""
        return tuple(r.name for r in self.results)

    def __getitem__(self, name):
        for result in self.results:
            if result.name == name:
                return result
        raise KeyError(f"no controller {name!r} in this comparison (it has {list(self.names)})")

    def to_pandas(self):
        """One row per controller, the columns of ``COLUMNS``."""
        import pandas as pd

        return pd.DataFrame([r.row() for r in self.results],
                            index=pd.Index(self.names, name="controller"), columns=list(COLUMNS))

    @property
    def table(self):
        """:meth:`to_pandas`."""
        return self.to_pandas()

    def plot(self, *, channel=0, figsize=(8, 6)):
        """y in the corridor and u of every controller, on one figure.

        Parameters
        ----------
        channel : int, optional
            The output and input channel drawn (default 0).
        figsize : (float, float), optional

        Returns
        -------
        matplotlib.figure.Figure
            Two axes: ``y[channel]`` with the corridor, ``u[channel]``.
        """
        import matplotlib.pyplot as plt

        fig, (ax_y, ax_u) = plt.subplots(2, 1, sharex=True, figsize=figsize)
        first = self.results[0]
        ax_y.fill_between(first.time, first.lower[channel], first.upper[channel], color="0.9",
                          label="corridor")
        for r in self.results:
            ax_y.plot(r.time, r.y[channel], label=r.name)
            ax_u.plot(r.time, r.u[channel], label=r.name)
        ax_y.set_ylabel(f"y[{channel}]")
        ax_u.set_ylabel(f"u[{channel}]")
        ax_u.set_xlabel("t")
        ax_y.legend(loc="best", fontsize="small")
        return fig


def _metrics(resp):
    """The scalar fields of :class:`MethodResult` from one response of :func:`simulate`."""
    u = resp.signal("u")
    t = resp.time
    width = resp.upper - resp.lower
    return dict(inside=resp.inside, t_exit=resp.t_exit, min_margin=resp.min_margin,
                min_relative_margin=float(np.min(resp.margin / width)),
                peak_u=float(np.max(np.abs(u))) if u.size else 0.0,
                total_variation_u=float(np.sum(np.abs(np.diff(u, axis=1)))),
                integral_u2=float(np.trapezoid(np.sum(u ** 2, axis=0), t)))


def _is_controller(ctrl):
    return isinstance(ctrl, (ct.InputOutputSystem, SampledController))


def _controllers(controllers, build):
    if not isinstance(controllers, dict):
        raise TypeError(f"controllers must be a dict of name -> controller, got "
                        f"{type(controllers).__name__}")
    if not controllers:
        raise ValueError("controllers is empty: give at least one name -> controller")
    for name, ctrl in controllers.items():
        if build is None and getattr(ctrl, "spec", None) is None:
            raise TypeError(f"controllers[{name!r}] must be a closed loop from cb.closed_loop "
                            f"when build is None, got {type(ctrl).__name__}")
        if build is not None and not _is_controller(ctrl):
            raise TypeError(f"controllers[{name!r}] is not a controller (a python-control IO "
                            f"system or cb.sampled(...)), got {type(ctrl).__name__}")
    return controllers


def _check_class(name, clsys, x0):
    """:meth:`Baseline.check` of a baseline controller on the loop's plant, at `x0`."""
    spec = clsys.spec
    if isinstance(spec.controller, Baseline):
        n = spec.plant.nstates
        try:
            spec.controller.check(spec.plant, np.asarray(x0, dtype=float).reshape(-1)[:n])
        except ValueError as exc:
            raise ValueError(f"controllers[{name!r}]: {exc}") from None


def _certificate(name, clsys, point, build, T, options):
    """``(Certificate or None, reason)`` of one controller on the nominal point.

    :func:`~ctrlbounds.lmi.certify_box` on the box of the nominal point
    alone: it reads the loop's plant and law (``lmi._cases.case_blocks``),
    picks the theorem the law comes from, and says why when it cannot.
    A baseline is no law of the paper: None.  Never raises for a loop it
    cannot read.
    """
    if isinstance(clsys.spec.controller, Baseline):
        return None, "a baseline: no certificate of this law"
    if build is None:
        def one(p):
            return clsys, None
    else:
        ctrl = clsys.spec.controller

        def one(p):
            return build(point, ctrl)
    space = {k: [v] for k, v in point.items()} or {"nominal": [0.0]}
    horizon = T if np.ndim(T) == 0 else np.asarray(T, dtype=float)
    try:
        cert = certify_box(one, space, T=horizon, **options)
    except (TypeError, ValueError, SolverUnavailableError) as exc:
        text = str(exc)
        if text.startswith("build(") and "): " in text:   # certify_box names its build call
            text = text.split("): ", 1)[1]
        return None, f"no certificate: {text}"
    theorem = theorem_of(clsys.spec.law)
    if cert.feasible:
        return cert, f"{theorem} LMI holds, beta={cert.beta:.4g} ({cert.theorem})"
    return cert, f"LMI infeasible ({theorem}, {cert.status}): {cert.message}"


def compare(build, controllers, T, f=None, *, space=None, x0=None, point=None, n=64,
            corners=False, seed=0, searches=False, certify=True, method=None, rtol=None,
            atol=None, progress=False):
    """Run several controllers on one plant and corridor.

    Parameters
    ----------
    build : callable or None
        ``build(params, ctrl) -> (closed_loop, x0)``: the closed loop of
        one controller at one point of the parameters (the builder of
        :func:`~ctrlbounds.sweep` with the controller added).  None: the
        values of `controllers` are closed loops already.
    controllers : dict
        ``name -> controller`` (a python-control IO system or
        :func:`~ctrlbounds.sampled`), or ``name -> closed loop`` of
        :func:`~ctrlbounds.closed_loop` when `build` is None.
    T : float or array_like
        Horizon or output times, as for :func:`~ctrlbounds.simulate`.
    f : optional
        The disturbance, as for :func:`~ctrlbounds.simulate`.
    space : mapping, optional
        A parameter space of :func:`~ctrlbounds.sweep`: each controller
        is also swept over it (needs `build`).
    x0 : array_like, optional
        The nominal run's initial state: overrides the one `build`
        returns (the sweep keeps those), and is required when `build` is
        None.
    point : dict, optional
        The parameters given to `build` for the nominal run (default
        ``{}``; ``params`` of python-control is another thing, as in
        :func:`~ctrlbounds.simulate`).
    n, corners, seed : optional
        As for :func:`~ctrlbounds.sweep` (default 64 cases, no corners,
        seed 0).
    searches : bool, optional
        Also run :func:`~ctrlbounds.smallest_input_limit` and
        :func:`~ctrlbounds.largest_sample_period` on the nominal run
        (default False; each is a bisection of simulations).
    certify : bool or dict, optional
        Try the LMI certificate of each controller's law on the nominal
        point's plant (default True; :func:`~ctrlbounds.lmi.certify_box`,
        the theorem its law comes from).  A dict ``name -> keyword
        arguments of certify_box`` certifies every controller and passes
        those to the named ones (Theorem 4 needs ``{"K": ...}``, the gain
        of (6_5), which the realized filter does not carry).
    method, rtol, atol : optional
        Passed to :func:`~ctrlbounds.simulate`, the sweep and the
        searches (None: their own defaults).
    progress : bool, optional
        The sweep's progress bar (default False).

    Returns
    -------
    Comparison

    Raises
    ------
    TypeError
        If `controllers` is not a dict or holds something that is not a
        controller (a closed loop when `build` is None).
    ValueError
        If `controllers` is empty, `space` is given without `build`, `x0`
        is missing without `build`, or a baseline's
        :meth:`~ctrlbounds.baselines.Baseline.check` refuses the plant.

    Examples
    --------
    Funnel control and Theorem 3's law on ``y' = y + u`` in ``(-1, 1)``:

    >>> import numpy as np, control as ct, ctrlbounds as cb
    >>> from ctrlbounds.baselines import funnel
    >>> corridor = cb.Corridor(-1.0, 1.0)
    >>> def build(p, ctrl):
    ...     plant = ct.nlsys(lambda t, x, u, q: [p.get("a", 1.0) * x[0] + u[0]],
    ...                      lambda t, x, u, q: [x[0]], states=1, inputs=["u[0]"],
    ...                      outputs=["y[0]"], name="plant")
    ...     return cb.closed_loop(plant, cb.eps_transform(corridor), ctrl), [0.5]
    >>> laws = {"funnel": funnel(corridor, 2.0), "theorem3": cb.output_feedback([[0.0]], [[-2.0]])}
    >>> result = cb.compare(build, laws, 5.0)
    >>> result.table[["inside", "peak_u"]].round(4)
                inside  peak_u
    controller
    funnel        True  1.3333
    theorem3      True  2.1972
    """
    if space is not None and build is None:
        raise ValueError("space needs build: a sweep builds one closed loop per point, give "
                         "build(params, ctrl) -> (closed_loop, x0)")
    controllers = _controllers(controllers, build)
    if build is None and x0 is None:
        raise ValueError("x0 is required when build is None (the closed loops carry no "
                         "initial state)")
    options = {k: v for k, v in (("method", method), ("rtol", rtol), ("atol", atol))
               if v is not None}
    point = {} if point is None else dict(point)
    if not isinstance(certify, (bool, dict)):
        raise TypeError(f"certify must be a bool or a dict of name -> certify_box keyword "
                        f"arguments, got {type(certify).__name__}")
    results = []
    for name, ctrl in controllers.items():
        clsys, start = (ctrl, None) if build is None else build(point, ctrl)
        start = start if x0 is None else x0
        _check_class(name, clsys, start)
        tic = time.perf_counter()
        resp = simulate(clsys, T, f=f, x0=start, on_exit="return", **options)
        seconds = time.perf_counter() - tic
        extra = {}
        if space is not None:
            swept = sweep(lambda p, ctrl=ctrl: build(p, ctrl), space, T, f, n=n, corners=corners,
                          seed=seed, progress=progress, **options)
            extra.update(fraction_inside=swept.fraction_inside, n_cases=len(swept))
        if searches and resp.inside:  # a loop that leaves unlimited and continuous: no search
            spec = clsys.spec
            blocks = (spec.plant, spec.transform, spec.controller)
            span = float(np.ptp(resp.time))
            extra.update(input_limit=smallest_input_limit(*blocks, T, f, start, **options).value,
                         sample_period=largest_sample_period(
                             *blocks, T, f, start, h_min=span / SAMPLES_MAX, **options).value)
        if certify is not False:
            given = certify.get(name, {}) if isinstance(certify, dict) else {}
            cert, reason = _certificate(name, clsys, point, build, T, given)
            extra.update(certificate=cert, certificate_reason=reason)
        results.append(MethodResult(
            name=name, seconds=seconds, **_metrics(resp), **extra, time=_frozen(resp.time),
            y=_frozen(resp.signal("y")), u=_frozen(resp.signal("u")),
            lower=_frozen(resp.lower), upper=_frozen(resp.upper)))
    return Comparison(tuple(results))
