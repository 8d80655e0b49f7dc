"""One ODE integrated step by step with a terminal exit event, in bounded work.

:func:`integrate_segment` drives one of scipy's solvers (``RK45``, ``Radau``,
``LSODA``, ...) by hand, as ``solve_ivp`` does, and after every accepted
step evaluates an exit function ``leaving(state)`` (positive inside); when it
crosses zero the crossing is located by brentq on the step's dense output,
to double precision.  What it does that ``solve_ivp(..., events=...)`` does
not, and why:

- the event can be bracketed by a step of zero length: near a corridor exit
  ``eps'`` grows like ``(dPhi/deps)^-1`` (1e9 and more), the step falls
  below the spacing of the floats around ``t`` and ``t + h == t`` while the
  state still moves; solve_ivp's ``brentq(t_old, t)`` then raises "f(a) and
  f(b) must have different signs".  The exit is at ``t``, to double
  precision;
- the segment may start past the threshold: an exit at its start;
- the right-hand side overflows for trial states far past the threshold,
  LSODA's difference-quotient Jacobian then holds inf and NaN, and LSODA
  *accepts* a NaN step (NaN passes its error test).  The right-hand side
  must therefore stay finite there (the closed loops of
  :mod:`ctrlbounds.engine.loop` cap ``|eps'|`` at ``1e100``, beyond any value
  of a state inside the threshold), and a non-finite state is reported as a
  failure, never integrated on;
- the work is bounded: at most ``max_steps`` steps, and a step that does not
  advance time for ``_STALL`` consecutive steps ends the run, each with a
  message naming the time;
- ``watch(t_old, w_old, t_new, w_new)``, if given, sees every accepted step
  (the simulator checks the corridor and the disturbance there).
"""

from __future__ import annotations

import bisect
from typing import NamedTuple

import numpy as np
from scipy.integrate import BDF, DOP853, LSODA, RK23, RK45, Radau
from scipy.optimize import brentq

__all__ = ["Segment", "integrate_segment", "METHODS", "solver_class"]

METHODS = {"RK23": RK23, "RK45": RK45, "DOP853": DOP853, "Radau": Radau, "BDF": BDF,
           "LSODA": LSODA}

#: Accepted steps in a row that may leave t unchanged before the run is ended.
_STALL = 100

_XTOL = 4 * np.finfo(float).eps


class Segment(NamedTuple):
    """One integrated segment: outputs ``t``, ``y`` and how it ended.

    `status` is 0 (reached the end), 1 (exit event at ``t_end``, state
    ``w_end``) or -1 (the solver failed or the work bound was reached at
    ``t_end``, the last time reached, with the state ``w_end`` there;
    `message` says why).  `steps` counts the accepted steps.  With
    ``nodes=True`` (:func:`integrate_segment`), ``nodes_t`` and ``nodes_w``
    are the start and every accepted step's end (the exit point last),
    ``(K,)`` and ``(size, K)``; otherwise None.
    """

    t: np.ndarray
    y: np.ndarray
    status: int
    t_end: float
    w_end: np.ndarray
    message: str
    steps: int
    nodes_t: np.ndarray = None
    nodes_w: np.ndarray = None


def solver_class(method):
    """The scipy ``OdeSolver`` class for a name or a class (ValueError otherwise)."""
    if isinstance(method, str):
        try:
            return METHODS[method]
        except KeyError:
            raise ValueError(f"unknown method {method!r}; use one of {tuple(METHODS)} "
                             "or a scipy.integrate.OdeSolver class") from None
    return method


def integrate_segment(rhs, span, w0, t_eval, leaving, *, method, max_steps, watch=None,
                      nodes=False, **settings):
    """Integrate ``w' = rhs(t, w)`` over `span` until `leaving` crosses zero.

    Parameters
    ----------
    rhs : callable
        ``rhs(t, w) -> (size,)``.
    span : (float, float)
    w0 : (size,) array_like
    t_eval : ndarray
        Output times inside `span` (sorted).
    leaving : callable
        ``leaving(w) -> float``: positive while no exit; never NaN.  `w` is
        a state as an array or as a list of floats (``w.tolist()``, the
        cheap form after each step).
    method : str or OdeSolver class
    max_steps : int
        Most accepted steps in this segment.
    watch : callable, optional
        ``watch(t_old, w_old, t_new, w_new)`` after every accepted step.
    nodes : bool, optional
        Keep the accepted steps (``Segment.nodes_t``/``nodes_w``), where
        the verdict looks for extrema between output times.
    **settings
        ``rtol``, ``atol``, ``max_step``, ... of the solver.

    Returns
    -------
    Segment
    """
    a, b = map(float, span)
    w = np.array(w0, dtype=float)  # LSODA may overwrite the array it is given
    size = w.size
    ts, ys = [np.empty(0)], [np.empty((size, 0))]

    node_t, node_w = ([a], [w.copy()]) if nodes else (None, None)

    def result(status, t_end, w_end, message, steps):
        w_end = np.array(w_end, dtype=float)
        kept = (None, None)
        if nodes:
            if status == 1 and t_end > node_t[-1]:
                node_t.append(float(t_end))
                node_w.append(w_end)
            kept = (np.array(node_t), np.column_stack(node_w))
        return Segment(np.concatenate(ts), np.concatenate(ys, axis=1), status, float(t_end),
                       w_end, message, steps, *kept)

    times, bisect_right = t_eval.tolist(), bisect.bisect_right
    g_old = leaving(w)
    if not g_old > 0:
        return result(1, a, w, "the segment starts past the exit threshold", 0)
    solver = solver_class(method)(rhs, a, w, b, **settings)
    t_old, w_old, i, steps, stalled = a, w, 0, 0, 0
    while solver.status == "running":
        if steps >= max_steps:
            return result(-1, t_old, w_old, f"reached max_steps={max_steps} steps at "
                          f"t={t_old:.9g} (of {b:.9g}); raise max_steps or check the model", steps)
        message = solver.step()
        if solver.status == "failed":
            return result(-1, solver.t, solver.y, message or "the solver failed", steps)
        steps += 1
        t_new, w_new = solver.t, solver.y
        values = w_new.tolist()
        total = sum(values)
        if total - total != 0.0:  # a NaN or an infinity somewhere in the state
            return result(-1, t_old, w_old, "the solver produced a non-finite state", steps)
        if t_new == t_old:
            stalled += 1
            if stalled > _STALL:
                return result(-1, t_old, w_old, f"the step size fell to zero at t={t_old:.17g}",
                              steps)
        else:
            stalled = 0
        g_new = leaving(values)
        crossed = not g_new > 0
        sol, t_stop, w_stop = None, t_new, w_new
        if crossed and t_new > t_old:
            sol = solver.dense_output()

            def bracketed(s, sol=sol, t_lo=t_old, t_hi=t_new, g_lo=g_old, g_hi=g_new):
                return g_lo if s == t_lo else g_hi if s == t_hi else leaving(sol(s))

            t_stop = brentq(bracketed, t_old, t_new, xtol=_XTOL, rtol=_XTOL)
            w_stop = sol(t_stop)
        j = bisect_right(times, t_stop, i)
        if j > i:
            sol = solver.dense_output() if sol is None else sol
            ts.append(t_eval[i:j])
            ys.append(np.asarray(sol(t_eval[i:j])).reshape(size, -1))
            i = j
        if crossed:
            return result(1, t_stop, w_stop, "an exit", steps)
        if watch is not None:
            watch(t_old, w_old, t_new, w_new)
        t_old, w_old, g_old = t_new, w_new.copy(), g_new
        if nodes and t_new > node_t[-1]:
            node_t.append(t_new)
            node_w.append(w_old)
    return result(0, t_old, w_old, "reached the end of the segment", steps)
