"""(5_Th2) for many plants and theta points with one P, assembled fast (private).

:func:`~ctrlbounds.lmi.theorem3` builds each inequality from cvxpy
expressions block by block; for the tens of plants times theta points of a
box certificate cvxpy's compilation of those expressions takes most of the
time (about 20 s of 22 s for 64 inequalities).  Every inequality is an
affine function of the decision variables ``z``, so here each one is
evaluated in numpy at ``z = 0`` and at the unit vectors, and handed to
cvxpy as one product ``c + F z`` (the same matrices, the same scaling as
:func:`~ctrlbounds.lmi.theorem3._problem`; the answer is checked again in
numpy with the unscaled matrices of :func:`theorem3_matrix`).
"""

from __future__ import annotations

import numpy as np

from .sdp.certificate import Certificate
from .extended import _blocks
from .sdp.solve import check_solution, solve_sdp
from .theorem3 import _assemble, _precheck, theorem3_matrix

__all__ = ["solve_box", "search_products"]


class _Layout:
    """The decision variables of (5_Th2) as one vector, and their matrices."""

    def __init__(self, n, v, search):
        self.n, self.v, self.search = n, v, search
        N = n + v
        if search:
            sizes = [("P1", (n, n)), ("p2", (v,)), ("Y1", (n, v)), ("Y2", (v, v)), ("beta", ())]
        else:
            sizes = [("P", (N, N)), ("beta", ())]
        self.parts, start = {}, 0
        for name, shape in sizes:
            size = int(np.prod(shape)) if shape else 1
            self.parts[name] = (start, shape)
            start += size
        self.size = start

    def unpack(self, z):
        out = {}
        for name, (start, shape) in self.parts.items():
            size = int(np.prod(shape)) if shape else 1
            chunk = z[start:start + size]
            out[name] = chunk.reshape(shape, order="F") if shape else chunk[0]
        return out


def search_products(model, P1, p2, Y1, Y2, K1, K2, th, sign):
    """``P A_e``, ``P G_e``, ``P D_e`` of (5_4) for ``P = diag(P1, diag(p2))``, ``Y = P T``.

    With ``P2 = diag(p2)``, ``P2 Theta = Theta P2``, so ``P2 Theta T2 = Theta Y2``
    and the products are linear in ``(P1, p2, Y1, Y2)`` for fixed gains, and
    linear in ``(K1, K2, Y1, Y2)`` for a fixed ``P`` (numpy; ``PG`` is None
    when ``k = 0``).
    """
    n, v, k, l = model.n, model.v, model.k, model.l
    A, B, L, D = model.A, model.B, model.L, model.D
    G = model.G if model.G is not None else np.zeros((n, 0))
    Th = np.diag(th)
    TP2 = Th @ np.diag(p2)
    PA = np.block([
        [P1 @ (A + B @ K1 @ L) + sign * Y1 @ L, P1 @ (B @ K2)],
        [TP2 @ (L @ A + L @ B @ K1 @ L) + sign * Th @ Y2 @ L, TP2 @ (L @ B @ K2)],
    ])
    PG = np.vstack([P1 @ G, TP2 @ (L @ G)]) if k else None
    top = [np.zeros((n, v)), -sign * Y1]
    bottom = [-TP2, -sign * Th @ Y2]
    if l:
        top, bottom = [P1 @ D] + top, [TP2 @ (L @ D)] + bottom
    return PA, PG, np.block([top, bottom])


def _scaled_block(values, model, K1, K2, T1, T2, th, alpha, sign, C2EE, sx, search):
    """``W M W`` of (5_Th2) at scaled variables `values` (numpy; affine in them)."""
    n, v, k, l = model.n, model.v, model.k, model.l
    q = l + 2 * v
    S = np.diag(sx)
    beta = values["beta"]
    if search:
        P1, p2 = values["P1"], sx[n:] ** 2 * values["p2"]
        P = np.block([[P1, np.zeros((n, v))], [np.zeros((v, n)), np.diag(p2)]])
        PA, PG, PD = search_products(model, P1, p2, values["Y1"], values["Y2"], K1, K2, th, sign)
    else:
        P = S @ values["P"] @ S
        ext = _blocks(model, K1, K2, T1, T2, th, sign)
        PA, PG, PD = P @ ext.A_e, (P @ ext.G_e if k else None), P @ ext.D_e
    M = _assemble(np.block, np.zeros, np.eye, PA, P, PG, PD, beta, alpha, C2EE, k, q)
    W = np.concatenate([1.0 / sx, np.ones(M.shape[0] - n - v)])
    return W[:, None] * M * W[None, :]


def _affine(func, size):
    """``(c, F)`` with ``func(z) = c + F z`` (flattened, symmetrized)."""
    zero = func(np.zeros(size))
    c = 0.5 * (zero + zero.T)
    cols = []
    for j in range(size):
        e = np.zeros(size)
        e[j] = 1.0
        M = func(e)
        cols.append((0.5 * (M + M.T) - c).ravel(order="F"))
    return c, np.column_stack(cols)


def solve_box(models, K1, K2, T1, T2, pts, alpha, sign, convention, *, margin, bound,
              solver, fallback, solver_options, precheck=True):
    """(5_Th2) for every plant of `models` at every theta point, one P: a Certificate."""
    import cvxpy as cp

    model = models[0]
    search = T1 is None and T2 is None
    n, v = model.n, model.v
    N = n + v
    common = dict(alpha=alpha, margin=margin, theorem="(5_Th2)", theta=pts, convention=convention)
    if precheck and not search:
        reason = _precheck(model, K1, K2, T1, T2, pts, alpha, sign, models)
        if reason:
            return Certificate(False, "infeasible", message=reason, T1=T1, T2=T2,
                               objective="necessary condition", **common)
    sector = max(m.sector for m in models)
    C2EE = sector**2 * np.block([[np.eye(n), np.zeros((n, v))], [np.zeros((v, N))]])
    p_floor = 1.0 if model.k == 0 else margin
    theta_bar = np.sqrt(pts.min(axis=0) * pts.max(axis=0))
    sx = np.concatenate([np.ones(n), 1.0 / np.sqrt(theta_bar)])
    layout = _Layout(n, v, search)
    z = cp.Variable(layout.size, name="z")
    var = {name: _slice(z, start, shape) for name, (start, shape) in layout.parts.items()}
    cons = [var["beta"] >= margin]
    floor = p_floor / sx**2
    if search:
        P1 = var["P1"]
        cons += [0.5 * (P1 + P1.T) >> p_floor * np.eye(n), P1 == P1.T, var["p2"] >= floor[n:]]
        cons += [cp.norm(var["Y1"], "fro") <= bound, cp.norm(var["Y2"], "fro") <= bound,
                 cp.trace(P1) + cp.sum(cp.multiply(sx[n:] ** 2, var["p2"])) <= bound]
    else:
        Pt = var["P"]
        cons += [0.5 * (Pt + Pt.T) >> np.diag(floor), Pt == Pt.T]
        if bound is not None:
            cons.append(cp.trace(Pt) <= bound)
    if bound is not None:
        cons.append(var["beta"] <= bound)
    for m in models:
        for th in pts:
            c, F = _affine(lambda zz, m=m, th=th: _scaled_block(
                layout.unpack(zz), m, K1, K2, T1, T2, th, alpha, sign, C2EE, sx, search),
                layout.size)
            size = c.shape[0]
            expr = cp.reshape(c.ravel(order="F") + F @ z, (size, size), order="F")
            cons.append(0.5 * (expr + expr.T) << -margin * np.eye(size))
    out = solve_sdp(cp.Problem(cp.Minimize(0), cons), solver=solver, fallback=fallback,
                    options=solver_options)
    message = out.message + (f"; restricted to trace(P), beta <= {bound:g}" if bound else "")
    common.update(solver=out.solver, solver_status=out.solver_status, objective="feasibility")
    if out.status != "feasible" or z.value is None:
        status = out.status if out.status != "feasible" else "check_failed"
        return Certificate(False, status, message=message, T1=T1, T2=T2, **common)
    values = layout.unpack(np.asarray(z.value, dtype=float))
    Pv, T1v, T2v = _recover(values, sx, n, v, search, T1, T2)
    beta = float(values["beta"])
    mats = [theorem3_matrix(Pv, beta, _blocks(m, K1, K2, T1v, T2v, th, sign), alpha,
                            sector=sector) for m in models for th in pts]
    ok, slack, max_eigs, reason = check_solution(mats, Pv)
    if not ok:
        message = f"{message}; numpy check failed: {reason}"
    return Certificate(ok, "feasible" if ok else "check_failed", beta=beta, P=Pv, slack=slack,
                       max_eigs=max_eigs, message=message, T1=T1v, T2=T2v, **common)


def _slice(z, start, shape):
    import cvxpy as cp

    size = int(np.prod(shape)) if shape else 1
    part = z[start:start + size]
    if not shape:
        return part[0]
    if len(shape) == 1:
        return part
    return cp.reshape(part, shape, order="F")


def _recover(values, sx, n, v, search, T1, T2):
    if search:
        P1 = 0.5 * (values["P1"] + values["P1"].T)
        p2 = sx[n:] ** 2 * values["p2"]
        P = np.block([[P1, np.zeros((n, v))], [np.zeros((v, n)), np.diag(p2)]])
        T1v = np.linalg.solve(P1, values["Y1"])
        T2v = values["Y2"] / p2[:, None]
        return P, T1v, T2v
    S = np.diag(sx)
    Pt = 0.5 * (values["P"] + values["P"].T)
    return S @ Pt @ S, T1, T2
