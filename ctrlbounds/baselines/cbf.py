"""A control-barrier-function safety filter around any controller (Ames et al., 2017).

A. D. Ames, X. Xu, J. W. Grizzle, P. Tabuada, "Control barrier function
based quadratic programs for safety critical systems", IEEE TAC 62 (2017)
3861-3876: the CBF-QP

    u = argmin |u - u_nom|^2   subject to   h' + gamma h >= 0

with the zeroing barrier's class-K function ``alpha(h) = gamma h``.  For
the corridor the barrier is ``h_k = (upper_k - y_k)(y_k - lower_k)`` (time
varying), and for the model ``y' = a(t, y) + b u``

    h_k' = upper_k' (y_k - lower_k) - lower_k' (upper_k - y_k) - 2 e_k y_k',

with ``e = y - (lower + upper)/2``: one constraint ``G_k u >= c_k`` per
output, ``G_k = -2 e_k b_k``,
``c_k = 2 e_k a_k - upper_k' (y_k - lower_k) + lower_k' (upper_k - y_k) - gamma h_k``.

One output (one constraint, e.g. one input): the QP's closed form, the
projection ``u = u_nom + max(0, c - G u_nom) G^T / |G|^2``.  More outputs:
cvxpy (OSQP/Clarabel), one QP per evaluation.  At the corridor's midpoint
``G_k = 0``: the input cannot change ``h_k'`` there (``h_k' = 2 psi_k psi_k'``)
and that constraint is dropped.  So ``h`` is a valid barrier only for
``gamma >= 2 max(-psi'/psi)``: with a smaller rate the constraint is
infeasible near the midpoint of a corridor that shrinks faster, and the
QP's input grows like ``1/|e|`` there.  The disturbance is not in the model: the filter keeps the
*model* safe.
"""

from __future__ import annotations

import control as ct
import numpy as np

from .base import STRUCTURES, Baseline, affine_model, as_gain, check_corridor, tube

__all__ = ["cbf_filter"]


def _constraints(tb, gamma, a, B, dlo, dup):
    """``(G, c)`` of ``G u >= c``, from ``h' + gamma h >= 0`` (Ames et al. 2017)."""
    G = -2.0 * tb.e[:, None] * B
    c = 2.0 * tb.e * a - dup * tb.below + dlo * tb.above - gamma * tb.below * tb.above
    return G, c


def _project(u_nom, G, c):
    """The closed-form CBF-QP for one constraint ``G u >= c`` (``G`` of shape (1, m))."""
    g = G[0]
    norm = float(g @ g)
    slack = float(c[0] - g @ u_nom)
    if norm == 0.0 or slack <= 0.0:
        return u_nom
    return u_nom + slack / norm * g


class _QP:
    """``argmin |u - u_nom|^2`` s.t. ``G u >= c`` with cvxpy, the problem built once."""

    def __init__(self, v, m):
        import cvxpy as cp

        self.u, self.u_nom = cp.Variable(m), cp.Parameter(m)
        self.G, self.c = cp.Parameter((v, m)), cp.Parameter(v)
        self.problem = cp.Problem(cp.Minimize(cp.sum_squares(self.u - self.u_nom)),
                                  [self.G @ self.u >= self.c])

    def __call__(self, u_nom, G, c):
        active = np.any(G != 0.0, axis=1)  # a row with G = 0: no input moves h' there
        self.u_nom.value = u_nom
        self.G.value = np.where(active[:, None], G, 0.0)
        self.c.value = np.where(active, c, -1.0)
        self.problem.solve()
        if self.u.value is None:
            raise RuntimeError(f"the CBF-QP is {self.problem.status} (G={G.tolist()}, "
                               f"c={c.tolist()})")
        return np.asarray(self.u.value, dtype=float)


def cbf_filter(nominal, corridor, b, *, a=None, gamma=1.0, name="cbf"):
    """CBF-QP safety filter on ``h = (upper - y)(y - lower)``.

    Returns the input closest to the nominal controller's that keeps
    ``h' + gamma h >= 0`` for the model ``y' = a(t, y) + b u`` (Ames et al.
    2017; see :mod:`ctrlbounds.baselines.cbf`).

    Parameters
    ----------
    nominal : IO system
        Any controller of :func:`~ctrlbounds.closed_loop` (``ct.nlsys``,
        ``ct.ss``, ``ct.tf``, ctrlbounds' laws; static or dynamic) with
        outputs ``u[i]``; its states become the filter's.
    corridor : Corridor
    b : float or (v, m) array_like
        The model's input gain, of rank ``v`` (relative degree one).
    a : callable, optional
        The model's drift ``a(t, y) -> (v,)`` (default: zero).
    gamma : float, optional
        The rate of the class-K function ``alpha(h) = gamma h``, ``> 0``
        (default 1).
    name : str, optional
        The block's name (default ``"cbf"``).

    Returns
    -------
    Baseline
        Inputs: the nominal's and ``y[k]``; outputs ``u[i]``; states: the
        nominal's.  Its :meth:`~Baseline.check` refuses a plant without
        relative degree one or whose ``d y'/du`` has other signs than `b`.

    Raises
    ------
    TypeError
        If `nominal` is not an IO system, `corridor` not a Corridor or `a`
        not callable.
    ValueError
        If `b` is not a finite ``(v, m)`` matrix of rank ``v`` with ``m``
        the nominal's outputs ``u[i]``, or `gamma` is not a finite number > 0.

    Examples
    --------
    A nominal ``u = 1`` pushing ``y' = u`` out of ``(-1, 1)``, filtered at
    ``y = 0.5``: ``h' + h >= 0`` allows at most ``u = 0.75 / 1``:

    >>> import control as ct, ctrlbounds as cb
    >>> from ctrlbounds.baselines import cbf_filter
    >>> push = ct.nlsys(None, lambda t, x, u, p: [1.0], inputs=["y[0]"], outputs=["u[0]"],
    ...                 name="push")
    >>> cbf_filter(push, cb.Corridor(-1.0, 1.0), 1.0, gamma=1.0).output(0.0, [], [0.5])
    array([0.75])
    """
    if isinstance(nominal, ct.TransferFunction):
        nominal = ct.ss(nominal)
    if not isinstance(nominal, ct.NonlinearIOSystem):
        raise TypeError(f"nominal must be a python-control IO system, got {type(nominal).__name__}")
    corridor = check_corridor(corridor)
    v = corridor.v
    a, B = affine_model(a, b, v)
    gamma = as_gain("gamma", gamma)
    u_pos = [i for i, label in enumerate(nominal.output_labels) if label.startswith("u[")]
    if len(u_pos) != B.shape[1]:
        raise ValueError(f"b has {B.shape[1]} column(s) but the nominal controller "
                         f"{nominal.name!r} has {len(u_pos)} output(s) u[i]")
    inputs = list(nominal.input_labels)
    y_pos = []
    for k in range(v):
        if f"y[{k}]" not in inputs:
            inputs.append(f"y[{k}]")
        y_pos.append(inputs.index(f"y[{k}]"))
    n_nom = nominal.ninputs
    solve = _project if v == 1 else _QP(v, B.shape[1])

    def outfcn(t, x, w, params):
        if np.ndim(t):  # one QP per time: evaluated pointwise
            raise TypeError("the CBF filter is evaluated one time at a time")
        y = np.asarray(w, dtype=float)[y_pos]
        u_nom = np.asarray(nominal.output(t, x, w[:n_nom], params), dtype=float)[u_pos]
        _, _, dlo, dup = corridor.evaluate(t)
        G, c = _constraints(tube(corridor, t, y), gamma, np.asarray(a(t, y), dtype=float),
                            B, dlo, dup)
        return solve(u_nom, G, c)

    states = {}
    if nominal.nstates:
        def updfcn(t, x, w, params):
            return nominal.dynamics(t, x, w[:n_nom], params)

        states = {"states": list(nominal.state_labels)}
    else:
        updfcn = None
    return Baseline(updfcn, outfcn, corridor=corridor, method="cbf", requires=STRUCTURES,
                    sign=B, inputs=inputs, outputs=[f"u[{i}]" for i in range(B.shape[1])],
                    params=dict(nominal.params), name=name, **states)
