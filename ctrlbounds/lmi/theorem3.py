"""The matrix inequality (5_Th2) of Theorem 3, and the search for T1, T2.

(5_Th2), with ``Psi11 = A_e' P + P A_e + alpha P + C^2 E' E`` and the
matrices (5_4) of :mod:`ctrlbounds.lmi.extended`::

    [[Psi11,  P G_e,   P D_e   ],
     [  *,    -I_k,     0      ],          <= 0,   P = P' > 0
     [  *,     *,     -beta I  ]]

(``-I_k`` with ``k`` the number of nonlinearity channels and the last block
of size ``l + 2 v``, ERRATA.md 10 and 13; ``C`` is the model's ``sector``).
It is the S-procedure form of ``V' + alpha V - beta f_e' f_e <= 0`` (5_7)
for ``V = x_e' P x_e`` under ``phi' phi <= C^2 x' x`` (5_10).  For a plant
without nonlinearity (``G = None``, ``k = 0``) the ``G`` blocks and the
S-procedure term ``C^2 E' E`` are left out; the inequality is then
homogeneous in ``(P, beta)`` and ``P >= I`` is imposed, so that ``beta`` is
the gain for ``V >= |x_e|^2`` (with ``k > 0`` the fixed ``-I_k`` block sets
the scale, as in the paper).  The solver is given the strict form
``M <= -delta I``, ``P >= delta I`` (``delta = margin``), on a diagonally
rescaled congruent copy (``P = S Pt S``, ``S = diag(I, theta_bar^-1/2)``,
because the ``eps`` block of ``P`` shrinks like ``1/theta``); the numpy
check of the answer uses the unscaled matrices.

Theta.  (5_Th2) depends on ``theta_i = (dPhi_i/deps_i)^-1`` only, and for a
fixed ``(P, beta)`` it is *affine* in theta (``A_e``, ``G_e``, ``D_e`` are
affine in ``Theta``, and ``P`` multiplies them from one side only).  So if
it holds at the ``2^v`` vertices of a box ``[theta_min, theta_max]`` with one
``P``, it holds on the whole box, for any time variation of theta inside it
(the vertex argument of Fridman, used in Example 6).  :func:`theorem3`
takes one theta point or a list of points sharing ``P``; see
:func:`~ctrlbounds.lmi.box_vertices` and
:func:`~ctrlbounds.lmi.certified_region`.

Searching T1, T2.  For free ``T1, T2`` the inequality is bilinear
(``P T1``, ``P Theta T2``).  With a block-diagonal ``P = diag(P1, P2)`` and
``P2`` *diagonal*, ``P2 Theta = Theta P2`` and the substitutions
``Y1 = P1 T1``, ``Y2 = P2 T2`` make it linear in ``(P1, P2, Y1, Y2, beta)``
(:func:`search_T`).  ``P2`` must be diagonal for this: for a full ``P2``,
``P2 Theta T2`` is not a function of ``P2 T2`` when the channels have
different theta.
"""

from __future__ import annotations

import numpy as np

from .._validation import as_positive
from ._inputs import analysis_matrices, convention_sign, gains, law_inputs, plant_model, theta_points
from .sdp.certificate import Certificate
from .extended import _blocks
from .sdp.solve import (
    DEFAULT_FALLBACK,
    DEFAULT_MARGIN,
    DEFAULT_SOLVER,
    check_solution,
    solve_lexicographic,
)

__all__ = ["theorem3", "search_T", "theorem3_matrix", "theorem3_max_eig"]

OBJECTIVES = ("beta", "feasibility", "trace", "lambda_min")
STRUCTURES = ("full", "block")


def _assemble(bmat, zeros, eye, PA, P, PG, PD, beta, alpha, C2EE, k, q, tau=1.0):
    """(5_Th2) from its products; works for numpy and cvxpy blocks alike.

    ``tau`` is the S-procedure multiplier of (5_10); the paper fixes it to 1,
    which loses nothing for (5_Th2) alone (the inequality is homogeneous in
    ``(P, beta, tau)``), but not when other constraints fix the scale of P.
    """
    psi = PA + PA.T + alpha * P
    if k:
        psi = psi + tau * C2EE
        rows = [
            [psi, PG, PD],
            [PG.T, -tau * eye(k), zeros((k, q))],
            [PD.T, zeros((q, k)), -beta * eye(q)],
        ]
    else:
        rows = [[psi, PD], [PD.T, -beta * eye(q)]]
    return bmat(rows)


def theorem3_matrix(P, beta, ext, alpha, tau=1.0, sector=None):
    """The matrix of (5_Th2) in numpy for given ``P`` and ``beta``.

    With the matrices of (5_4).

    Parameters
    ----------
    P : (n+v, n+v) array_like
    beta : float
    ext : ExtendedSystem
        From :func:`~ctrlbounds.lmi.extended_matrices`.
    alpha : float
    tau : float, optional
        S-procedure multiplier (1 in the paper).
    sector : float, optional
        ``C`` of the S-procedure term (default ``ext.sector``; a box of
        plants uses its largest one).

    Returns
    -------
    (n+v+k+l+2v, n+v+k+l+2v) ndarray
        Symmetric; (5_Th2) holds iff it is negative semidefinite.

    Examples
    --------
    >>> plant = cb.linear_plant([[-1.0]], [[1.0]], [[1.0]])      # x' = -x + u, y = x
    >>> cert = cb.lmi.theorem3(plant, 0.0, -1.0, 0.0, -1.0, [2.0], 0.1)
    >>> ext = cb.lmi.extended_matrices(plant, 0.0, -1.0, 0.0, -1.0, [2.0])
    >>> M = cb.lmi.theorem3_matrix(cert.P, cert.beta, ext, 0.1)
    >>> M.shape, bool(np.linalg.eigvalsh(M).max() < 0)          # (5_Th2) holds
    ((4, 4), True)
    """
    P = np.asarray(P, dtype=float)
    k = ext.G_e.shape[1]
    q = ext.D_e.shape[1]
    C = ext.sector if sector is None else float(sector)
    C2EE = C**2 * ext.E.T @ ext.E
    M = _assemble(np.block, np.zeros, np.eye, P @ ext.A_e, P, P @ ext.G_e, P @ ext.D_e,
                  float(beta), alpha, C2EE, k, q, float(tau))
    return 0.5 * (M + M.T)


def theorem3_max_eig(cert, plant, K1, K2, theta):
    """Largest eigenvalue of (5_Th2) for a certificate at theta.

    Its ``P, beta, T1, T2`` are used.

    Use it to see where a certificate holds (``< 0``) and where it stops
    holding, e.g. beyond a certified box (theta may be any positive
    value: it is not checked against a box).

    Parameters
    ----------
    cert : Certificate
        A (5_Th2) certificate with ``P`` and ``beta`` (feasible or not).
    plant, K1, K2
        As for :func:`theorem3`.
    theta : (v,) or (p, v) array_like

    Returns
    -------
    (p,) ndarray

    Examples
    --------
    >>> plant = cb.linear_plant([[-1.0]], [[1.0]], [[1.0]])      # x' = -x + u, y = x
    >>> cert = cb.lmi.theorem3(plant, 0.0, -1.0, 0.0, -1.0, [2.0], 0.1)
    >>> eigs = cb.lmi.theorem3_max_eig(cert, plant, 0.0, -1.0, [[2.0], [4.0]])
    >>> bool(eigs[0] < 0), bool(eigs[1] > 0)     # holds at theta = 2, not at 4
    (True, True)
    """
    if not isinstance(cert, Certificate) or cert.theorem != "(5_Th2)" or cert.P is None:
        raise TypeError("cert must be a (5_Th2) Certificate with a P (from theorem3 or search_T)")
    model = plant_model(plant)
    K1, K2 = gains(model, K1, K2)
    pts = theta_points(model, theta)
    sign = convention_sign(cert.convention)
    out = []
    for th in pts:
        ext = _blocks(model, K1, K2, cert.T1, cert.T2, th, sign)
        out.append(np.linalg.eigvalsh(theorem3_matrix(cert.P, cert.beta, ext, cert.alpha))[-1])
    return np.array(out)


def _options(objective, structure, margin, bound):
    if objective not in OBJECTIVES:
        raise ValueError(f"objective must be one of {OBJECTIVES}, got {objective!r}")
    if structure not in STRUCTURES:
        raise ValueError(f"structure must be one of {STRUCTURES}, got {structure!r}")
    margin = as_positive("margin", margin)
    if bound is not None:
        bound = as_positive("bound", bound)
    return margin, bound


def _problem(model, K1, K2, T1, T2, pts, alpha, sign, *, structure, margin, bound, search,
             free_tau=False, p_floor=None):
    """Constraints of (5_Th2); returns (constraints, beta, P, tau, recover).

    ``recover() -> (P, T1, T2)`` in numpy; ``tau`` is 1.0 or a variable.
    ``P >= p_floor I``; by default ``margin``, and 1 when ``k = 0`` (then
    the inequality is homogeneous in ``(P, beta)`` and ``P >= I`` fixes the
    scale, so that ``beta`` means something).
    """
    import cvxpy as cp

    n, v, k, l = model.n, model.v, model.k, model.l
    q = l + 2 * v
    N = n + v
    A, B, L, D = model.A, model.B, model.L, model.D
    G = model.G if model.G is not None else np.zeros((n, 0))
    C2EE = model.sector**2 * np.block([[np.eye(n), np.zeros((n, v))], [np.zeros((v, N))]])
    if p_floor is None:
        p_floor = 1.0 if k == 0 else margin
    # Scaling for the solver: P = S Pt S with S = diag(I, theta_bar^-1/2); the eps
    # block of P shrinks like 1/theta (docs/certificates.md), Pt stays O(1).  The
    # LMIs are imposed on the congruent W' M W, W = diag(S^-1, I, I), which is
    # equivalent (up to the margin, which the numpy check does not rely on).
    theta_bar = np.sqrt(pts.min(axis=0) * pts.max(axis=0))
    sx = np.concatenate([np.ones(n), 1.0 / np.sqrt(theta_bar)])
    S = np.diag(sx)
    floor = p_floor * np.diag(1.0 / sx**2)
    beta = cp.Variable(name="beta")
    cons = [beta >= margin]
    tau = 1.0
    if free_tau and k:
        tau = cp.Variable(name="tau")
        cons.append(tau >= margin)
    if structure == "full":
        Pt = cp.Variable((N, N), symmetric=True, name="P")
        cons.append(Pt >> floor)
        P = S @ Pt @ S
        P1 = p2 = None
    else:
        P1 = cp.Variable((n, n), symmetric=True, name="P1")
        p2t = cp.Variable(v, name="p2")
        cons += [P1 >> p_floor * np.eye(n), p2t >= np.diag(floor)[n:]]
        p2 = cp.multiply(sx[n:] ** 2, p2t)
        P = cp.bmat([[P1, np.zeros((n, v))], [np.zeros((v, n)), cp.diag(p2)]])
    if search:
        Y1 = cp.Variable((n, v), name="Y1")
        Y2 = cp.Variable((v, v), name="Y2")
        if bound is not None:
            cons += [cp.norm(Y1, "fro") <= bound, cp.norm(Y2, "fro") <= bound]
    if bound is not None:
        cons += [cp.trace(P) <= bound, beta <= bound]
    for th in pts:
        Th = np.diag(th)
        if search:
            P2 = cp.diag(p2)
            PA = cp.bmat([
                [P1 @ (A + B @ K1 @ L) + sign * Y1 @ L, P1 @ (B @ K2)],
                [Th @ P2 @ (L @ A + L @ B @ K1 @ L) + sign * Th @ Y2 @ L, Th @ P2 @ (L @ B @ K2)],
            ])
            PG = cp.vstack([P1 @ G, Th @ P2 @ (L @ G)]) if k else None
            top = [np.zeros((n, v)), -sign * Y1]
            bottom = [-Th @ P2, -sign * Th @ Y2]
            if l:
                top, bottom = [P1 @ D] + top, [Th @ P2 @ (L @ D)] + bottom
            PD = cp.bmat([top, bottom])
        else:
            ext = _blocks(model, K1, K2, T1, T2, th, sign)
            PA, PG, PD = P @ ext.A_e, (P @ ext.G_e if k else None), P @ ext.D_e
        M = _assemble(cp.bmat, np.zeros, np.eye, PA, P, PG, PD, beta, alpha, C2EE, k, q, tau)
        W = np.diag(np.concatenate([1.0 / sx, np.ones(M.shape[0] - N)]))
        M = W @ M @ W
        M = 0.5 * (M + M.T)
        cons.append(M << -margin * np.eye(M.shape[0]))

    def recover():
        if structure == "full":
            Pv = P.value
        else:
            Pv = np.block([[P1.value, np.zeros((n, v))], [np.zeros((v, n)), np.diag(p2.value)]])
        if Pv is None or beta.value is None:
            return None, None, None
        Pv = 0.5 * (Pv + Pv.T)
        if search:
            try:
                T1v = np.linalg.solve(P1.value, Y1.value)
            except np.linalg.LinAlgError:
                return Pv, None, None
            T2v = Y2.value / p2.value[:, None]
            return Pv, T1v, T2v
        return Pv, T1, T2

    return cons, beta, P, tau, recover


def _precheck(model, K1, K2, T1, T2, pts, alpha, sign, models=None):
    """Necessary condition: ``A_e + (alpha/2) I`` Hurwitz at every point (else a reason)."""
    models = (model,) if models is None else tuple(models)
    for j, (model_j, th) in enumerate((m, th) for m in models for th in pts):
        eigs = _blocks(model_j, K1, K2, T1, T2, th, sign).eigenvalues
        worst = eigs[np.argmax(eigs.real)]
        if worst.real >= -alpha / 2:
            where = "" if len(models) == 1 else f"plant {j // len(pts)} of {len(models)}, "
            return (
                f"proved infeasible without a solver: at {where}theta point {j % len(pts)} "
                f"({np.round(th, 6).tolist()}) A_e has the eigenvalue {np.round(worst, 6)} "
                f"with Re >= -alpha/2 = {-alpha / 2:g}; "
                "the (1,1) block Psi11 < 0 with P > 0 would make A_e + (alpha/2) I Hurwitz "
                "(Lyapunov), so (5_Th2) cannot hold"
            )
    return ""


def _solve(model, K1, K2, T1, T2, pts, alpha, sign, convention, *, structure, objective,
           margin, bound, search, solver, fallback, solver_options, precheck=True):
    import cvxpy as cp

    common = dict(alpha=alpha, margin=margin, theorem="(5_Th2)", theta=pts, convention=convention)
    if precheck and not search:
        reason = _precheck(model, K1, K2, T1, T2, pts, alpha, sign)
        if reason:
            return Certificate(False, "infeasible", message=reason, T1=T1, T2=T2,
                               objective="necessary condition", **common)
    cons, beta, P, _, recover = _problem(model, K1, K2, T1, T2, pts, alpha, sign,
                                      structure=structure, margin=margin, bound=bound,
                                      search=search)
    stages = {"beta": [("beta", beta)], "trace": [("beta", beta), ("trace(P)", cp.trace(P))],
              "lambda_min": [("beta", beta), ("-lambda_min(P)", -cp.lambda_min(P))],
              "feasibility": []}[objective]
    out, achieved, message = solve_lexicographic(cons, stages, floor=margin, solver=solver,
                                                 fallback=fallback, options=solver_options)
    if bound is not None:
        message = f"{message}; restricted to trace(P), beta <= {bound:g}"
    common.update(solver=out.solver, solver_status=out.solver_status, objective=achieved)
    if out.status != "feasible":
        return Certificate(False, out.status, message=message, T1=T1, T2=T2, **common)
    Pv, T1v, T2v = recover()
    if Pv is None or T1v is None:
        return Certificate(False, "check_failed", message=f"{message}; no usable solution returned",
                           T1=T1, T2=T2, **common)
    beta_v = float(beta.value)
    mats = [theorem3_matrix(Pv, beta_v, _blocks(model, K1, K2, T1v, T2v, th, sign), alpha)
            for th in pts]
    ok, slack, max_eigs, reason = check_solution(mats, Pv)
    if not ok:
        message = f"{message}; numpy check failed: {reason}"
    return Certificate(ok, "feasible" if ok else "check_failed", beta=beta_v, P=Pv, slack=slack,
                       max_eigs=max_eigs, message=message, T1=T1v, T2=T2v, **common)


def theorem3(plant, K1, K2, T1, T2, theta, alpha, *, convention="(2_8)", theta_min=None,
             structure="full", objective="beta", margin=DEFAULT_MARGIN, bound=None,
             precheck=True, solver=DEFAULT_SOLVER, fallback=DEFAULT_FALLBACK,
             solver_options=None):
    """Solve (5_Th2) of Theorem 3 at one theta or with one P on many.

    Parameters
    ----------
    plant : PlantModel or plant with ``.model``
        The plant (5_1), e.g. from ``cb.sector_plant``.
    K1, K2 : (m, v) array_like
        Gains of the control law (5_2) ``u = K1 y + K2 eps``.
    T1 : (n, v) array_like
        Free analysis matrix of (5_3); the paper prints it ``v x n``: pass
        its transpose (ERRATA.md 8).
    T2 : (v, v) array_like
        Free analysis matrix of (5_3).
    theta : (v,) or (p, v) array_like
        One point, ``theta_i = (dPhi_i/deps_i)^-1 > 0``, or ``p`` points
        (e.g. the vertices of a box, :func:`~ctrlbounds.lmi.box_vertices`)
        that must share one ``P`` and ``beta``.
    alpha : float
        Decay rate ``alpha > 0`` of (5_7).
    convention : {"(2_8)", "(5_3)"}, optional
        Sign of T1, T2 (ERRATA.md 9): ``"(2_8)"`` (default) adds
        ``-T (L x - Phi)``, ``"(5_3)"`` adds ``+T (L x - Phi)``.
    theta_min : float or (v,) array_like, optional
        If given, every theta must lie in ``[theta_min, inf)``
        (``theta_min_i = 4/(upper_i - lower_i)`` for the logistic transform,
        ERRATA.md 4).
    structure : {"full", "block"}, optional
        ``P`` full, or ``diag(P1, P2)`` with ``P2`` diagonal.
    objective : {"beta", "feasibility", "trace"}, optional
        ``"beta"`` (default): ``beta`` within 1 % of its smallest value
        (minimized, then re-centred so that the strict inequalities are
        not decided by the solver's tolerance, see
        :func:`~ctrlbounds.lmi.sdp.solve.solve_lexicographic`);
        ``"feasibility"``: any solution (the best conditioned);
        ``"trace"``: then also ``trace(P)`` within 1 % of its smallest value;
        ``"lambda_min"``: then the smallest eigenvalue of ``P`` within 1 %
        of its largest value (used by :func:`~ctrlbounds.lmi.theta_sweep`).
        :attr:`Certificate.objective` says what was reached.
    margin : float, optional
        ``delta > 0`` of ``M <= -delta I``, ``P >= delta I`` (default 1e-6).
    bound : float, optional
        Add ``trace(P) <= bound`` and ``beta <= bound`` (a restriction: a
        solution found is valid, an infeasibility is then only within it).
    precheck : bool, optional
        First test the necessary condition ``max Re eig(A_e) < -alpha/2``
        at every point (the (1,1) block of (5_Th2) is a Lyapunov
        inequality for ``A_e + alpha/2 I``); if it fails the answer is
        ``"infeasible"`` with the eigenvalue, without a solver
        (``solver=None``).  Default True.
    solver, fallback : str, optional
        cvxpy SDP solver (default ``"CLARABEL"``) and the solver tried when
        it fails or is inaccurate (default ``"SCS"``; None disables it).
    solver_options : dict, optional
        Passed to ``cvxpy.Problem.solve``.

    Returns
    -------
    Certificate
        ``theorem="(5_Th2)"``; ``slack`` and ``max_eigs`` recomputed in numpy
        at each point.

    Raises
    ------
    ValueError
        Wrong shapes (the message names the matrix and the expected shape),
        ``alpha <= 0``, non-finite entries, theta not in ``(0, inf)`` or
        ``[theta_min, inf)``, unknown option values or solver names.
    TypeError
        Unknown keyword arguments, a plant without a ``PlantModel``.

    Notes
    -----
    No ``P`` satisfies (5_Th2) for all theta in ``[theta_min, inf)``: the
    ``dPhi/dt`` column of ``P D_e`` grows like theta while the ``-beta I``
    block it meets does not (proof in ``docs/certificates.md``).  Check
    bounded boxes instead: :func:`~ctrlbounds.lmi.certified_region`.

    Examples
    --------
    >>> from ctrlbounds import lmi
    >>> pm = cb.linear_plant([[-1.0]], [[1.0]], [[1.0]])
    >>> lmi.theorem3(pm, 0.0, -1.0, 0.0, -1.0, [2.0], 0.1).feasible
    True
    """
    model, sign, K1, K2 = law_inputs(plant, K1, K2, convention)
    T1, T2 = analysis_matrices(model, T1, T2)
    alpha = as_positive("alpha", alpha)
    pts = theta_points(model, theta, theta_min=theta_min)
    margin, bound = _options(objective, structure, margin, bound)
    return _solve(model, K1, K2, T1, T2, pts, alpha, sign, convention, structure=structure,
                  objective=objective, margin=margin, bound=bound, search=False, solver=solver,
                  fallback=fallback, solver_options=solver_options, precheck=bool(precheck))


def search_T(plant, K1, K2, theta, alpha, *, convention="(2_8)", theta_min=None,
             objective="feasibility", margin=DEFAULT_MARGIN, bound=1e6, solver=DEFAULT_SOLVER,
             fallback=DEFAULT_FALLBACK, solver_options=None):
    """Search T1, T2 and ``P = diag(P1, P2)`` satisfying (5_Th2).

    At the given theta points.

    The substitutions ``Y1 = P1 T1``, ``Y2 = P2 T2`` with ``P2`` diagonal
    make (5_Th2) linear (module docstring); ``T1 = P1^-1 Y1``,
    ``T2 = P2^-1 Y2`` are recovered and the answer is checked in numpy with
    them.  Follow with :func:`theorem3` at the found T (``structure="full"``)
    for a full ``P`` and the smallest ``beta``.

    Parameters
    ----------
    plant, K1, K2, theta, alpha, convention, theta_min, margin, solver,
    fallback, solver_options
        As for :func:`theorem3`.
    objective : {"feasibility", "beta", "trace"}, optional
        Default ``"feasibility"``: minimizing ``beta`` here drives ``P2``
        to its lower bound and the solve becomes inaccurate.
    bound : float, optional
        ``trace(P), beta, ||Y1||, ||Y2|| <= bound`` (default 1e6), which
        keeps the feasibility problem bounded.

    Returns
    -------
    Certificate
        With the found ``T1``, ``T2`` and the block-diagonal ``P``.

    Examples
    --------
    >>> plant = cb.linear_plant([[-1.0]], [[1.0]], [[1.0]])      # x' = -x + u, y = x
    >>> cert = cb.lmi.search_T(plant, 0.0, -1.0, [[2.0]], 0.1)
    >>> cert.feasible, cert.T1.shape, cert.T2.shape
    (True, (1, 1), (1, 1))
    >>> cb.lmi.theorem3(plant, 0.0, -1.0, cert.T1, cert.T2, [2.0], 0.1).feasible   # a full P
    True
    """
    model, sign, K1, K2 = law_inputs(plant, K1, K2, convention)
    alpha = as_positive("alpha", alpha)
    pts = theta_points(model, theta, theta_min=theta_min)
    margin, bound = _options(objective, "block", margin, bound)
    return _solve(model, K1, K2, None, None, pts, alpha, sign, convention, structure="block",
                  objective=objective, margin=margin, bound=bound, search=True, solver=solver,
                  fallback=fallback, solver_options=solver_options)
