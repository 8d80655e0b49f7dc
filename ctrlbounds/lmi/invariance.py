"""Closing the loop of Theorem 1: an invariant ellipsoid inside the theta box.

A box certificate (:func:`~ctrlbounds.lmi.certified_region`) says: *while*
``theta(t)`` is in ``[theta_min, theta_max]``, ``V = x_e' P x_e`` satisfies
``V' <= -alpha V + beta |f_e|^2`` (5_7).  It does not say that the state
stays in the box.  That needs, with ``|f_e(t)| <= F`` and the box equal to
the strip ``|eps_i| <= N_i`` (``N_i = min_t N_i(t)``,
:meth:`SubCorridor.min_n`):

1. (5_Th2) at the box vertices (with an S-procedure multiplier ``tau``,
   because the level is now fixed to 1);
2. ``beta F^2 <= alpha``: on ``V = 1``, ``V' <= -alpha + beta F^2 <= 0``;
3. ``x_e(0)' P x_e(0) <= 1``: the initial state is inside;
4. ``[[P, e_j], [e_j', N_i^2]] >= 0`` for ``j = n + i``: the ellipsoid
   ``V <= 1`` lies in the strip (``max_{V <= 1} eps_i = sqrt((P^-1)_jj)``).

Then ``V(t) <= 1`` for all ``t``, so ``|eps_i(t)| <= sqrt((P^-1)_jj) <= N_i``
-- theta never leaves the box, the box certificate applies for all time, and
by Theorem 1 ``y`` stays in the sub-corridor ``Phi(+-sqrt((P^-1)_jj), t)``;
ultimately ``V <= beta F^2 / alpha``.  All four conditions are LMIs in
``(P, beta, tau)`` (and in ``(P1, P2, Y1, Y2, beta, tau)`` when T1, T2 are
searched with a block-diagonal P), so feasibility is decided by one SDP.
Infeasibility means that no quadratic ``V`` of this form closes the loop; it
does not prove that trajectories leave the box.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

import numpy as np

from .._validation import as_positive, as_vector, frozen_array as _frozen
from ._inputs import analysis_matrices, law_inputs, theta_floor
from .sdp.certificate import STATUSES
from .extended import _blocks
from .region import box_vertices
from .sdp.solve import DEFAULT_FALLBACK, DEFAULT_MARGIN, DEFAULT_SOLVER, check_solution, solve_sdp
from .theorem3 import _problem, theorem3_matrix


__all__ = ["InvarianceCertificate", "certify_invariance"]



@dataclass(frozen=True, eq=False)
class InvarianceCertificate:
    """Answer of :func:`certify_invariance` (frozen).

    Attributes
    ----------
    feasible : bool
        True if all four conditions hold (checked in numpy).
    status : str
        One of :data:`~ctrlbounds.lmi.STATUSES`.
    message : str
    alpha : float
    beta, tau : float or None
        Of the normalized form (invariant level ``V = 1``).  ``(P/tau,
        beta/tau)`` satisfies the paper's (5_Th2) with the ``-I`` block.
    P : ndarray or None
        ``V = x_e' P x_e``, the set ``V <= 1`` is invariant.
    n_hat : ndarray or None
        ``sqrt((P^-1)_jj)``: certified ``|eps_i(t)| <= n_hat_i`` for all t.
    n_ultimate : ndarray or None
        ``sqrt(beta F^2 / alpha) n_hat``: the ultimate bound.
    V0 : float or None
        ``x_e(0)' P x_e(0)`` (<= 1).
    theta_min, theta_max, n_bound : ndarray
        The box and its strip.
    fe_bound : float
        ``F``.
    T1, T2 : ndarray or None
    convention : str
    slack : float or None
        Smallest margin of the four conditions (numpy).
    solver, solver_status : str or None

    Examples
    --------
    >>> plant = cb.linear_plant([[-1.0]], [[1.0]], [[1.0]])      # x' = -x + u, y = x
    >>> args = (plant, 0.0, -1.0, 0.0, -1.0, [1.0], [3.0], 0.5)    # K1, K2, T1, T2, box, alpha
    >>> inv = cb.lmi.certify_invariance(*args, n_bound=[2.0], fe_bound=1e-3, x_e0=[0.1, 0.1])
    >>> inv.feasible, bool(inv.V0 <= 1), bool(inv.n_hat[0] <= 2.0)
    (True, True, True)
    >>> cb.lmi.certify_invariance(*args, n_bound=[2.0], fe_bound=100.0, x_e0=[0.1, 0.1]).status
    'infeasible'
    """

    feasible: bool
    status: str
    message: str
    alpha: float
    beta: Optional[float]
    tau: Optional[float]
    P: Optional[np.ndarray]
    n_hat: Optional[np.ndarray]
    n_ultimate: Optional[np.ndarray]
    V0: Optional[float]
    theta_min: np.ndarray
    theta_max: np.ndarray
    n_bound: np.ndarray
    fe_bound: float
    T1: Optional[np.ndarray]
    T2: Optional[np.ndarray]
    convention: str
    slack: Optional[float]
    solver: Optional[str]
    solver_status: Optional[str]

    def __post_init__(self):
        if self.status not in STATUSES:
            raise ValueError(f"status must be one of {STATUSES}, got {self.status!r}")
        if self.feasible and self.status != "feasible":
            raise ValueError(f"a certificate with status {self.status!r} cannot be feasible")
        for name in ("P", "n_hat", "n_ultimate", "theta_min", "theta_max", "n_bound", "T1", "T2"):
            object.__setattr__(self, name, _frozen(getattr(self, name)))


def certify_invariance(plant, K1, K2, T1, T2, theta_min, theta_max, alpha, *, n_bound,
                       fe_bound, x_e0, convention="(2_8)", margin=DEFAULT_MARGIN,
                       solver=DEFAULT_SOLVER, fallback=DEFAULT_FALLBACK, solver_options=None):
    """Certify that a quadratic V keeps the state in the theta box.

    For all time.

    Parameters
    ----------
    plant, K1, K2, alpha, convention, margin, solver, fallback, solver_options
        As for :func:`~ctrlbounds.lmi.theorem3`.
    T1, T2 : array_like or None
        Fixed analysis matrices, or both None to search them with
        ``P = diag(P1, P2)``, ``P2`` diagonal (as :func:`~ctrlbounds.lmi.search_T`).
    theta_min, theta_max : (v,) array_like
        The box; ``theta_min_i <= min_t theta_i(0, t)``.
    n_bound : (v,) array_like
        Half-width ``N_i > 0`` of the strip equal to the box,
        ``min_t N_i(t)`` (:meth:`SubCorridor.min_n` of
        ``sub_corridor(phi, t, theta_max=theta_max)``).
    fe_bound : float or (l + 2v,) array_like
        ``F >= |f_e(t)|`` for all t, or componentwise bounds of
        ``f_e = col(f, dPhi/dt, Phi)`` (then ``F`` is their norm).
    x_e0 : (n + v,) array_like
        ``col(x(0), eps(0))``.

    Returns
    -------
    InvarianceCertificate

    Examples
    --------
    >>> plant = cb.linear_plant([[-1.0]], [[1.0]], [[1.0]])      # x' = -x + u, y = x
    >>> args = (plant, 0.0, -1.0, 0.0, -1.0, [1.0], [3.0], 0.5)    # K1, K2, T1, T2, box, alpha
    >>> inv = cb.lmi.certify_invariance(*args, n_bound=[2.0], fe_bound=1e-3, x_e0=[0.1, 0.1])
    >>> inv.feasible, bool(inv.V0 <= 1), bool(inv.n_hat[0] <= 2.0)
    (True, True, True)
    >>> cb.lmi.certify_invariance(*args, n_bound=[2.0], fe_bound=100.0, x_e0=[0.1, 0.1]).status
    'infeasible'
    """
    import cvxpy as cp

    model, sign, K1, K2 = law_inputs(plant, K1, K2, convention)
    n, v, l = model.n, model.v, model.l
    N = n + v
    search = T1 is None and T2 is None
    if not search:
        T1, T2 = analysis_matrices(model, T1, T2)
    alpha = as_positive("alpha", alpha)
    margin = as_positive("margin", margin)
    lo = theta_floor(model, theta_min, "theta_min")
    hi = theta_floor(model, theta_max, "theta_max")
    pts = box_vertices(lo, hi)
    nb = theta_floor(model, n_bound, "n_bound")
    fe = np.atleast_1d(np.asarray(fe_bound, dtype=float))
    if fe.shape not in ((1,), (l + 2 * v,)) or not np.all(np.isfinite(fe)) or np.any(fe < 0):
        raise ValueError(
            f"fe_bound must be a number >= 0 or {l + 2 * v} bounds of f_e = col(f, dPhi/dt, Phi), "
            f"got {fe_bound!r}"
        )
    F = float(np.linalg.norm(fe))
    x0 = as_vector("x_e0", x_e0, N)

    cons, beta, P, tau, recover = _problem(
        model, K1, K2, T1, T2, pts, alpha, sign, structure="block" if search else "full",
        margin=margin, bound=1e6 if search else None, search=search, free_tau=True,
        p_floor=margin)
    cons.append(beta * F**2 <= alpha * (1 - margin))
    cons.append(x0 @ P @ x0 <= 1 - margin)
    for i in range(v):
        e = np.zeros((N, 1))
        e[n + i] = 1.0
        block = cp.bmat([[P, e], [e.T, np.array([[nb[i] ** 2 - margin]])]])
        cons.append(0.5 * (block + block.T) >> 0)
    out = solve_sdp(cp.Problem(cp.Minimize(0), cons), solver=solver, fallback=fallback,
                    options=solver_options)
    common = dict(alpha=alpha, theta_min=lo, theta_max=hi, n_bound=nb, fe_bound=F,
                  convention=convention, solver=out.solver, solver_status=out.solver_status)
    if out.status != "feasible":
        return InvarianceCertificate(False, out.status, out.message, beta=None, tau=None, P=None,
                                     n_hat=None, n_ultimate=None, V0=None, T1=T1, T2=T2,
                                     slack=None, **common)
    Pv, T1v, T2v = recover()
    if Pv is None or T1v is None:
        return InvarianceCertificate(False, "check_failed", f"{out.message}; no usable solution",
                                     beta=None, tau=None, P=None, n_hat=None, n_ultimate=None,
                                     V0=None, T1=T1, T2=T2, slack=None, **common)
    beta_v = float(beta.value)
    tau_v = float(tau.value) if not isinstance(tau, float) else 1.0
    mats = [theorem3_matrix(Pv, beta_v, _blocks(model, K1, K2, T1v, T2v, th, sign), alpha, tau_v)
            for th in pts]
    ok, slack, _, reason = check_solution(mats, Pv)
    Pinv = np.linalg.inv(Pv)
    n_hat = np.sqrt(np.diag(Pinv)[n:])
    level = beta_v * F**2 / alpha
    V0 = float(x0 @ Pv @ x0)
    margins = [1 - V0, 1 - level] + list(nb - n_hat)
    extra = [name for name, m in zip(["x_e(0)' P x_e(0) <= 1", "beta F^2 <= alpha"]
                                     + [f"ellipsoid in strip {i}" for i in range(v)], margins)
             if m < 0]
    if extra:
        ok = False
        reason = (reason + "; " if reason else "") + "violated: " + ", ".join(extra)
    slack = None if slack is None else float(min([slack] + margins))
    message = out.message if ok else f"{out.message}; numpy check failed: {reason}"
    return InvarianceCertificate(ok, "feasible" if ok else "check_failed", message, beta=beta_v,
                                 tau=tau_v, P=Pv, n_hat=n_hat, n_ultimate=np.sqrt(level) * n_hat,
                                 V0=V0, T1=T1v, T2=T2v, slack=slack, **common)
