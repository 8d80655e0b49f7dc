"""(5_Th2) with free gains: the K step of the synthesis (private).

With ``P = diag(P1, P2)``, ``P2 = diag(p2)`` and ``Y1 = P1 T1``, ``Y2 = P2 T2``
(:func:`~ctrlbounds.lmi.box_sdp.search_products`: the output injection of
(5_3) made linear, ``P2 Theta = Theta P2``), the gains of (5_2) still enter
(5_Th2) through the products ``P1 B K1 L``, ``P1 B K2``, ``P2 Theta L B K1 L``
and ``P2 Theta L B K2``: bilinear in ``(P, K)``, static output feedback.  For
a fixed ``K`` the matrix is affine in ``(P1, p2, Y1, Y2, beta)``: the *P step*
is ``certify_box``'s search (:func:`~ctrlbounds.lmi.box_sdp.solve_box`).  For
a fixed ``P`` it is affine in ``(K1, K2, Y1, Y2, beta)``, and in ``alpha``
too (``alpha P`` is linear once ``P`` is fixed): the *K step*, here.  One
SDP on every plant ``j`` of the box's vertices and every theta vertex::

    find (or max alpha)   W M_j(theta) W <= -delta I,
                          beta, |Y1|_F, |Y2|_F <= bound,   |[K1 K2]|_F <= gain_bound

(``W`` the diagonal scaling of :mod:`~ctrlbounds.lmi.box_sdp`, ``delta`` the
margin).  The answer is checked again in numpy with the unscaled matrices of
:func:`~ctrlbounds.lmi.theorem3_matrix` (:func:`check_state`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .box_sdp import _affine, search_products
from .extended import _blocks
from .sdp.certificate import Certificate
from .sdp.solve import check_solution, solve_sdp
from .theorem3 import _assemble, theorem3_matrix

__all__ = ["Problem", "solve_k_step", "check_state", "state_of", "analysis_of"]


@dataclass(frozen=True, eq=False)
class Problem:
    """The fixed data of one K step: plants, theta points, options."""

    models: tuple
    pts: np.ndarray
    alpha: float
    sign: float
    convention: str
    margin: float
    bound: float
    gain_bound: float

    @property
    def model(self):
        return self.models[0]

    @property
    def sector(self):
        return max(m.sector for m in self.models)

    @property
    def sx(self):
        """Diagonal scaling ``(1, theta_bar^-1/2)`` of box_sdp (the eps block of P ~ 1/theta)."""
        theta_bar = np.sqrt(self.pts.min(axis=0) * self.pts.max(axis=0))
        return np.concatenate([np.ones(self.model.n), 1.0 / np.sqrt(theta_bar)])


def _shapes(model):
    n, m, v = model.n, model.m, model.v
    return {"Y1": (n, v), "Y2": (v, v), "K1": (m, v), "K2": (m, v), "beta": (), "alpha": ()}


def _free(state, objective):
    """The K step's variables: the gains, beta, ``Y`` when T is searched, alpha if maximized."""
    names = ("K1", "K2", "beta") + (("Y1", "Y2") if "Y1" in state else ())
    return names + (("alpha",) if objective == "alpha" else ())


class _Packing:
    """The free variables as one vector ``z`` (column-major, as box_sdp)."""

    def __init__(self, free, shapes):
        self.shapes, self.parts, start = shapes, {}, 0
        for name in free:
            size = int(np.prod(shapes[name])) if shapes[name] else 1
            self.parts[name] = (start, size)
            start += size
        self.size = start

    def values(self, z, fixed):
        """The iterate with the free variables taken from ``z`` (numpy)."""
        out = dict(fixed)
        for name, (start, size) in self.parts.items():
            chunk = np.asarray(z[start:start + size], dtype=float)
            shape = self.shapes[name]
            out[name] = chunk.reshape(shape, order="F") if shape else float(chunk[0])
        return out

    def expressions(self, z):
        """The free variables as cvxpy expressions."""
        import cvxpy as cp

        out = {}
        for name, (start, size) in self.parts.items():
            part, shape = z[start:start + size], self.shapes[name]
            out[name] = cp.reshape(part, shape, order="F") if shape else part[0]
        return out


def _scaled_matrix(values, model, th, sign, C2EE, sx):
    """``W M W`` of (5_Th2) at an iterate (numpy; bilinear in (P, K), see the docstring).

    A searched iterate has ``P1, p2, Y1, Y2`` (block-diagonal ``P``); one with
    given ``T1, T2`` has a full ``P`` (then ``P A_e`` is linear in ``K`` too).
    """
    n, v, k, l = model.n, model.v, model.k, model.l
    if "Y1" in values:
        P1, p2 = values["P1"], values["p2"]
        P = np.block([[P1, np.zeros((n, v))], [np.zeros((v, n)), np.diag(p2)]])
        PA, PG, PD = search_products(model, P1, p2, values["Y1"], values["Y2"], values["K1"],
                                     values["K2"], th, sign)
    else:
        P = values["P"]
        ext = _blocks(model, values["K1"], values["K2"], values["T1"], values["T2"], th, sign)
        PA, PG, PD = P @ ext.A_e, (P @ ext.G_e if k else None), P @ ext.D_e
    M = _assemble(np.block, np.zeros, np.eye, PA, P, PG, PD, values["beta"], values["alpha"],
                  C2EE, k, l + 2 * v)
    W = np.concatenate([1.0 / sx, np.ones(M.shape[0] - n - v)])
    return W[:, None] * M * W[None, :]


def solve_k_step(problem, state, *, objective="feasibility", solver, fallback, solver_options):
    """The K step: `state` with ``P`` held and ``K1, K2, beta`` (``Y1, Y2``, alpha) free.

    Parameters
    ----------
    problem : Problem
    state : dict
        The iterate: ``P1, p2, Y1, Y2`` (T searched) or ``P, T1, T2`` (T given), and
        ``K1, K2, beta`` (``alpha`` is ``problem.alpha``).
    objective : {"feasibility", "alpha"}
        Any point of the K step at ``problem.alpha``, or the largest ``alpha``.

    Returns
    -------
    new_state : dict or None
        None if the solver returned no usable point.
    message : str
    """
    import cvxpy as cp

    model, sx = problem.model, problem.sx
    n, v = model.n, model.v
    free = _free(state, objective)
    packing = _Packing(free, _shapes(model))
    fixed = {k: value for k, value in state.items() if k not in free}
    fixed["alpha"] = problem.alpha
    z = cp.Variable(packing.size, name="z")
    var = packing.expressions(z)
    C2EE = problem.sector**2 * np.block([[np.eye(n), np.zeros((n, v))],
                                         [np.zeros((v, n + v))]])
    cons = [var["beta"] >= problem.margin, var["beta"] <= problem.bound,
            cp.norm(cp.hstack([cp.vec(var["K1"], order="F"), cp.vec(var["K2"], order="F")]), 2)
            <= problem.gain_bound]
    cons += [cp.norm(var[name], "fro") <= problem.bound for name in ("Y1", "Y2") if name in var]
    if objective == "alpha":
        cons.append(var["alpha"] <= problem.bound)
    for m in problem.models:
        for th in problem.pts:
            c, F = _affine(lambda zz, m=m, th=th: _scaled_matrix(packing.values(zz, fixed), m, th,
                                                                 problem.sign, C2EE, sx),
                           packing.size)
            size = c.shape[0]
            expr = cp.reshape(c.ravel(order="F") + F @ z, (size, size), order="F")
            cons.append(0.5 * (expr + expr.T) << -problem.margin * np.eye(size))
    goal = cp.Maximize(var["alpha"]) if objective == "alpha" else cp.Minimize(0)
    out = solve_sdp(cp.Problem(goal, cons), solver=solver, fallback=fallback,
                    options=solver_options)
    if out.status != "feasible" or z.value is None:
        return None, out.message
    return packing.values(np.asarray(z.value, dtype=float), fixed), out.message


def state_of(cert, K1, K2, searched):
    """The iterate of a P step's (5_Th2) certificate (block-diagonal ``P`` if `searched`)."""
    P = np.asarray(cert.P, dtype=float)
    out = {"K1": np.asarray(K1, dtype=float), "K2": np.asarray(K2, dtype=float),
           "beta": float(cert.beta), "alpha": float(cert.alpha)}
    if not searched:
        return dict(out, P=P, T1=np.asarray(cert.T1), T2=np.asarray(cert.T2))
    v = cert.T2.shape[0]
    n = P.shape[0] - v
    P1, p2 = P[:n, :n], np.diag(P[n:, n:]).copy()
    return dict(out, P1=P1, p2=p2, Y1=P1 @ cert.T1, Y2=p2[:, None] * cert.T2)


def analysis_of(state):
    """``(P, T1, T2)`` of an iterate (``T1 = P1^-1 Y1``, ``T2 = P2^-1 Y2`` when searched)."""
    if "Y1" not in state:
        return (np.asarray(state[k], dtype=float) for k in ("P", "T1", "T2"))
    P1, p2 = np.asarray(state["P1"], dtype=float), np.asarray(state["p2"], dtype=float)
    n, v = P1.shape[0], p2.shape[0]
    P = np.block([[P1, np.zeros((n, v))], [np.zeros((v, n)), np.diag(p2)]])
    return P, np.linalg.solve(P1, state["Y1"]), np.asarray(state["Y2"]) / p2[:, None]


def check_state(problem, state, message=""):
    """The Certificate of an iterate: (5_Th2) rebuilt unscaled and checked in numpy."""
    K1, K2 = np.asarray(state["K1"], dtype=float), np.asarray(state["K2"], dtype=float)
    P, T1, T2 = analysis_of(state)
    beta, alpha = float(state["beta"]), float(state["alpha"])
    common = dict(alpha=alpha, margin=problem.margin, theorem="(5_Th2)", theta=problem.pts,
                  convention=problem.convention)
    mats = [theorem3_matrix(P, beta, _blocks(m, K1, K2, T1, T2, th, problem.sign), alpha,
                            sector=problem.sector)
            for m in problem.models for th in problem.pts]
    ok, slack, max_eigs, reason = check_solution(mats, P)
    text = message if ok else f"{message}; numpy check failed: {reason}"
    return Certificate(ok, "feasible" if ok else "check_failed", beta=beta, P=P, slack=slack,
                       max_eigs=max_eigs, message=text, T1=T1, T2=T2, **common)
