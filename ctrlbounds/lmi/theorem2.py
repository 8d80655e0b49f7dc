"""LMI_Th02, the condition of Theorems 2 and 4.

Theorem 2 (state feedback (2_6), ``u = -(LB)^-1 [L A x + K eps]``) and
Theorem 4 (the reduced system (6_60a) of the control law (6_5)) both lead
to the scalar error dynamics ``eps' = theta (-K eps + phi)`` with
``theta = (dPhi/deps)^-1 > 0`` ((2_8a), (6_60a)).  With ``V = eps^2 / 2``
the dissipation inequality ``V' + 2 alpha theta V - beta theta phi^2 <= 0``
reads ``-(K - alpha) eps^2 + eps phi - beta phi^2 <= 0``, i.e. LMI_Th02::

    [[alpha - K, 1/2],
     [1/2,      -beta]] <= 0.

The factor ``theta`` cancels, so the certificate holds for *every* value of
``theta`` -- the whole unbounded range of ``dPhi/deps`` -- unlike (5_Th2).

Closed form (ERRATA.md 6): feasible iff ``alpha < K``, and then the
smallest ``beta`` is ``1 / (4 (K - alpha))``; for ``alpha >= K`` the
determinant ``beta (K - alpha) - 1/4`` is negative for every ``beta``.
With the strictness margin ``delta`` (``M <= -delta I``) it becomes
``K - alpha > delta`` and ``beta_min = delta + 1 / (4 (K - alpha - delta))``
(:func:`theorem2_beta_min`).
"""

from __future__ import annotations

import math

import numpy as np

from .._validation import as_finite_scalar, as_positive
from .sdp.certificate import Certificate
from .sdp.solve import DEFAULT_FALLBACK, DEFAULT_MARGIN, DEFAULT_SOLVER, check_solution, solve_sdp

__all__ = ["theorem2", "theorem2_beta_min", "theorem2_eps_bound"]


def _lmi_th02(K, alpha, beta):
    return np.array([[alpha - K, 0.5], [0.5, -beta]])


def theorem2(K, alpha, *, beta=None, margin=DEFAULT_MARGIN, precheck=True,
             solver=DEFAULT_SOLVER, fallback=DEFAULT_FALLBACK, solver_options=None):
    """Solve LMI_Th02 of Theorems 2 and 4 for the smallest beta.

    Parameters
    ----------
    K : float
        Gain ``K > 0`` of the control law (2_6) (Theorem 2) or (6_5)
        (Theorem 4, where the LMI is that of the reduced system (6_60a)).
    alpha : float
        Decay rate ``alpha > 0``.
    beta : float, optional
        Check this ``beta > 0`` instead of minimizing it.
    margin : float, optional
        ``delta > 0`` of the strict form ``M <= -delta I`` given to the
        solver (default 1e-6).
    precheck : bool, optional
        If ``alpha - K > -margin`` the diagonal entry ``alpha - K`` already
        violates ``M <= -margin I``: answer ``"infeasible"`` without a
        solver (``solver=None``).  At ``alpha = K`` exactly the solvers see
        a degenerate problem and often fail; default True.
    solver : str, optional
        cvxpy SDP solver, default ``"CLARABEL"``.
    fallback : str or None, optional
        Solver tried when the first fails or is inaccurate, default ``"SCS"``.
    solver_options : dict, optional
        Passed to ``cvxpy.Problem.solve`` for `solver`.

    Returns
    -------
    Certificate
        ``theorem="LMI_Th02"``, ``P = [[1/2]]`` (``V = eps^2/2``); ``beta``
        is the smallest one (or the given one), ``slack = -max eig`` of
        LMI_Th02 recomputed in numpy.

    Raises
    ------
    ValueError
        If ``K <= 0``, ``alpha <= 0``, ``beta <= 0``, ``margin <= 0`` or an
        argument is not finite; for an unknown solver.
    TypeError
        For unknown keyword arguments.

    Notes
    -----
    The answer agrees with the closed form of ERRATA.md 6; see
    :func:`theorem2_beta_min`.  Theorem 2 also needs a vector ``T`` with
    ``(I - B (LB)^-1 L) A - T L`` Hurwitz (ERRATA.md 5): see
    :func:`~ctrlbounds.lmi.zero_dynamics_gain`.

    Examples
    --------
    >>> from ctrlbounds import lmi
    >>> cert = lmi.theorem2(1.0, 0.5)
    >>> cert.feasible, round(cert.beta, 4)          # 1 / (4 (1 - 0.5))
    (True, 0.5)
    >>> lmi.theorem2(1.0, 1.5).status
    'infeasible'
    """
    import cvxpy as cp

    K = as_positive("K", K)
    alpha = as_positive("alpha", alpha)
    margin = as_positive("margin", margin)
    fixed = beta is not None
    if fixed:
        beta = as_positive("beta", beta)
    if precheck and alpha - K > -margin:
        return Certificate(
            False, "infeasible", alpha=alpha, margin=margin, theorem="LMI_Th02",
            objective="necessary condition",
            message=(f"proved infeasible without a solver: the diagonal entry alpha - K = "
                     f"{alpha - K:g} of LMI_Th02 must be <= -margin = {-margin:g} "
                     "(ERRATA.md 6: feasible iff alpha < K)"),
        )
    b = cp.Variable(name="beta")
    M = cp.bmat([[alpha - K, 0.5], [0.5, -b]])
    constraints = [M << -margin * np.eye(2)]
    if fixed:
        constraints.append(b == beta)
    problem = cp.Problem(cp.Minimize(0) if fixed else cp.Minimize(b), constraints)
    out = solve_sdp(problem, solver=solver, fallback=fallback, options=solver_options)
    common = dict(alpha=alpha, margin=margin, theorem="LMI_Th02", solver=out.solver,
                  solver_status=out.solver_status,
                  objective="given beta" if fixed else "min beta")
    if out.status != "feasible":
        return Certificate(False, out.status, message=out.message, **common)
    beta_value = beta if fixed else float(b.value)
    ok, slack, max_eigs, reason = check_solution(
        [_lmi_th02(K, alpha, beta_value)], np.array([[0.5]])
    )
    status = "feasible" if ok else "check_failed"
    message = out.message if ok else f"{out.message}; numpy check failed: {reason}"
    return Certificate(ok, status, beta=beta_value, P=np.array([[0.5]]), slack=slack,
                       max_eigs=max_eigs, message=message, **common)


def theorem2_beta_min(K, alpha, *, margin=0.0):
    """Closed form of LMI_Th02: the smallest beta, ``inf`` if none.

    ``beta_min = margin + 1 / (4 (K - alpha - margin))`` if
    ``K - alpha > margin``, else ``inf``: infeasible (ERRATA.md 6;
    ``margin = 0`` is the paper's non-strict LMI).

    Parameters
    ----------
    K : float
        The gain of (2_6), ``K > 0``.
    alpha : float
        The decay rate, ``alpha > 0``.
    margin : float, optional
        The strictness margin ``delta >= 0`` (default 0).

    Returns
    -------
    float

    Examples
    --------
    >>> theorem2_beta_min(1.0, 0.5), theorem2_beta_min(1.0, 1.0)
    (0.5, inf)
    """
    K = as_positive("K", K)
    alpha = as_positive("alpha", alpha)
    margin = as_positive("margin", margin, strict=False)
    gap = K - alpha - margin
    return margin + 1.0 / (4.0 * gap) if gap > 0 else math.inf


def theorem2_eps_bound(cert, *, phi_sup, eps0=0.0):
    """Bound ``N`` on ``|eps(t)|`` from a feasible LMI_Th02 answer.

    From LMI_Th02, ``V' <= theta (beta phi^2 - alpha eps^2)`` with
    ``V = eps^2/2`` and ``theta > 0``, so ``V`` decreases whenever
    ``eps^2 > (beta / alpha) phi^2``; hence (Theorem 1's ``N``)::

        |eps(t)| <= N = max(|eps(0)|, sqrt(beta / alpha) sup |phi|)

    for every ``theta(t)``.  Here ``phi = L D f - dPhi/dt`` (2_5) for
    Theorem 2, and ``phi`` of (6_60) for the reduced system (6_60a) of
    Theorem 4.  The certified sub-corridor is then ``Phi(+-N, t)``, see
    :func:`~ctrlbounds.lmi.sub_corridor`.  ``sqrt(beta/alpha)`` is smallest,
    ``1/K``, at ``alpha = K/2``.

    Parameters
    ----------
    cert : Certificate
        A feasible LMI_Th02 certificate from :func:`theorem2`.
    phi_sup : float
        An upper bound on ``sup_t |phi(t)|`` (>= 0).
    eps0 : float, optional
        ``eps(0) = Phi^-1(y(0), 0)``.

    Returns
    -------
    float

    Examples
    --------
    With ``K = 1`` and ``alpha = 1/2``, ``sqrt(beta/alpha) = 1`` and ``N = sup |phi|``:

    >>> cert = cb.lmi.theorem2(K=1.0, alpha=0.5)
    >>> cb.lmi.theorem2_eps_bound(cert, phi_sup=2.1)             # beta within 2e-6 of 1/2
    2.100004...
    >>> cb.lmi.theorem2_eps_bound(cert, phi_sup=2.1, eps0=3.0)   # the initial eps is larger
    3.0
    """
    if not isinstance(cert, Certificate) or cert.theorem != "LMI_Th02":
        raise TypeError(f"cert must be an LMI_Th02 Certificate from theorem2(), got {cert!r}")
    if not cert.feasible:
        raise ValueError(f"cert is not feasible (status {cert.status!r}): it bounds nothing")
    phi_sup = as_positive("phi_sup", phi_sup, strict=False)
    eps0 = as_finite_scalar("eps0", eps0)
    return max(abs(eps0), math.sqrt(cert.beta / cert.alpha) * phi_sup)
