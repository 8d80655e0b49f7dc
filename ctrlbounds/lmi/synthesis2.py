"""Theorem 2's gain for the smallest certified peak |u| (private).

The law (2_6), ``u = -(LB)^-1 (L A x + K eps)``, SISO (``m = v = 1``).
LMI_Th02 with ``alpha = K/2`` (where ``sqrt(beta/alpha)`` is smallest,
``1/K``) gives ``|eps(t)| <= N(K) = max(|eps(0)|, sqrt(beta/alpha) S)``
for every ``theta(t)`` (:func:`~ctrlbounds.lmi.theorem2_eps_bound`), with
``S >= sup |phi|``, ``phi = L D f - dPhi/dt`` (2_5), so ``S = |L D| F +
sup |dPhi/dt|`` for ``|f| <= F``.  Then ``y = Phi(eps, t)`` stays in the
sub-corridor ``[Phi(-N, t), Phi(N, t)]`` (Theorem 1), ``|y| <= Y(N)``.

The rest of ``u`` is ``L A x``.  With ``Pi = I - B (LB)^-1 L`` and ``W`` an
orthonormal basis of ``ker L``, ``x = B (LB)^-1 y + W eta`` and the zero
dynamics ``eta' = Z eta + W' Pi A B (LB)^-1 y + W' Pi D f``,
``Z = W' Pi A W``, do not depend on ``u``; so, term by term,

    |u| <= U(K) = ( c_y Y(N) + c_0 + c_f F + K N ) / |L B|,
    c_y = |L A B (LB)^-1| + ||h_y||_1,  h_y(t) = L A W e^{Z t} W' Pi A B (LB)^-1,
    c_0 = sup_t |L A W e^{Z t} W' Pi x(0)|,   c_f = ||L A W e^{Z t} W' Pi D||_1.

Only ``K N`` and ``Y(N)`` depend on ``K``.  For ``K <= S/|eps(0)|``,
``K N = S`` and ``Y(N)`` falls with ``K``; above, ``N = |eps(0)|`` and
``K N`` grows.  So the smallest bound is at **``K* = S / |eps(0)|``** (the
gain at which the certified bound on ``eps`` meets ``|eps(0)|``), capped by
the gain bound, and ``U(K*) = (c_y Y(|eps0|) + c_0 + c_f F + S)/|LB|``.
The suprema over ``t`` are taken on a time grid, the L1 norms by the
trapezoidal rule on ``[0, 40 / |max Re eig Z|]``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg

from .theorem2 import theorem2, theorem2_eps_bound

__all__ = ["InputBound", "input_terms", "peak_input_bound", "best_gain"]

#: eps values at which sup |dPhi/dt| is sampled (with the time grid).
_EPS_GRID = np.concatenate([[-60.0, -30.0], np.linspace(-10.0, 10.0, 81), [30.0, 60.0]])


@dataclass(frozen=True)
class InputBound:
    """The constants of ``U(K)`` at one plant (frozen)."""

    LB: float
    c_y: float
    c_0: float
    c_f: float
    S: float
    eps0: float


def _l1(row, Z, col, horizon_points=2001):
    """``int_0^inf |row e^{Z t} col| dt`` (2-norm of the vector), trapezoidal."""
    if Z.shape[0] == 0:
        return 0.0, np.zeros(1)
    rate = max(1e-3, -float(np.linalg.eigvals(Z).real.max()))
    t = np.linspace(0.0, 40.0 / rate, horizon_points)
    step = scipy.linalg.expm(Z * (t[1] - t[0]))
    values, E = [], np.eye(Z.shape[0])
    for _ in t:
        values.append(np.linalg.norm(row @ E @ col))
        E = E @ step
    values = np.asarray(values)
    return float(np.trapezoid(values, t)), values


def input_terms(model, phi, x0, t, f_bound):
    """The constants ``c_y, c_0, c_f, S``, ``eps(0)`` of one plant (see the docstring)."""
    A, B, L, D = model.A, model.B, model.L, model.D
    LB = float((L @ B)[0, 0])
    Pi = np.eye(model.n) - B @ L / LB
    W = scipy.linalg.null_space(L)
    Z = W.T @ Pi @ A @ W
    LAW = L @ A @ W
    c_y = abs(float((L @ A @ B)[0, 0]) / LB) + _l1(LAW, Z, W.T @ Pi @ A @ B / LB)[0]
    c_0 = float(np.max(_l1(LAW, Z, W.T @ Pi @ np.reshape(x0, (-1, 1)))[1], initial=0.0))
    c_f = _l1(LAW, Z, W.T @ Pi @ D)[0]
    eps, times = np.meshgrid(_EPS_GRID, t)
    dphi = np.abs(phi.dt(eps.reshape(1, -1), times.reshape(-1)))
    S = float(np.linalg.norm(L @ D)) * f_bound + float(np.max(dphi))
    y0 = (L @ np.asarray(x0, dtype=float)).reshape(1, 1)
    eps0 = float(np.asarray(phi.inverse(y0, np.zeros(1))).ravel()[0])
    return InputBound(LB, c_y, c_0, c_f, S, eps0)


def _y_max(phi, n, t):
    n = np.full((1, t.size), float(n))
    return float(np.max(np.abs(np.concatenate([phi.phi(n, t), phi.phi(-n, t)]))))


def peak_input_bound(terms, phi, t, K, f_bound, *, margin, solver, fallback, solver_options):
    """``(U(K), N(K), certificate)`` at one plant (LMI_Th02 with ``alpha = K/2``)."""
    cert = theorem2(K, 0.5 * K, margin=margin, solver=solver, fallback=fallback,
                    solver_options=solver_options)
    if not cert.feasible:
        return np.inf, np.inf, cert
    N = theorem2_eps_bound(cert, phi_sup=terms.S, eps0=terms.eps0)
    U = (terms.c_y * _y_max(phi, N, t) + terms.c_0 + terms.c_f * f_bound + K * N) / abs(terms.LB)
    return U, N, cert


def _bound(terms, phi, t, K, f_bound, margin):
    """``U(K)`` with the closed form of LMI_Th02 (ERRATA.md 6): ``beta_min`` at ``alpha = K/2``."""
    alpha = 0.5 * K
    gap = K - alpha - margin
    if gap <= 0:
        return np.inf
    beta = margin + 1.0 / (4.0 * gap)
    N = max(abs(terms.eps0), np.sqrt(beta / alpha) * terms.S)
    return (terms.c_y * _y_max(phi, N, t) + terms.c_0 + terms.c_f * f_bound + K * N) / abs(terms.LB)


def best_gain(terms_list, phi, t, gain_bound, f_bound, margin):
    """The K of the smallest ``max_j U_j(K)`` over the plants, at most the gain bound.

    One plant: ``K* = S / |eps0|`` (the closed form above).  Several (``S``
    differs with ``D``): each ``U_j`` falls up to its ``K*_j`` and grows
    after it, so the best K lies between the smallest and the largest
    ``K*_j``; it is taken on 64 points of that interval (and its ends).
    """
    stars = sorted({min(float(gain_bound), t.S / abs(t.eps0)) if t.eps0 != 0.0
                    else float(gain_bound) for t in terms_list})
    grid = np.unique(np.concatenate([stars, np.linspace(stars[0], stars[-1], 64)]))
    worst = [max(_bound(tm, phi, t, K, f_bound, margin) for tm in terms_list) for K in grid]
    return float(grid[int(np.argmin(worst))])
