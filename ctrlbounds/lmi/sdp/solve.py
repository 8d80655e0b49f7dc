"""Solving the certificates' SDPs with cvxpy, and checking the answer.

Three jobs, each a function:

- :func:`check_solver` -- turn a solver name into a cvxpy solver that is
  installed and handles semidefinite constraints, or raise a clear error;
- :func:`solve_sdp` -- solve with the requested solver (Clarabel by
  default) and fall back to another (SCS by default) when the first one
  fails or is inaccurate; an infeasibility proof is an answer and is not
  retried;
- :func:`check_solution` -- recompute the eigenvalues of the returned
  matrices in numpy and report the slack of the strict inequalities.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

import numpy as np

from .certificate import map_status

__all__ = [
    "DEFAULT_SOLVER",
    "DEFAULT_FALLBACK",
    "DEFAULT_MARGIN",
    "SolverUnavailableError",
    "sdp_solvers",
    "check_solver",
    "solve_sdp",
    "solve_lexicographic",
    "check_solution",
]

DEFAULT_SOLVER = "CLARABEL"
DEFAULT_FALLBACK = "SCS"
#: Margin ``delta`` of the strict inequalities ``M <= -delta I``, ``P >= delta I``.
DEFAULT_MARGIN = 1e-6
#: Relative slack left on an optimized objective before re-centring.
OBJECTIVE_RTOL = 1e-2

# Tighter than SCS's defaults (1e-4), so that its answers pass the check.
_SOLVER_OPTIONS = {
    "SCS": {"eps_abs": 1e-8, "eps_rel": 1e-8, "max_iters": 5_000},
}


class SolverUnavailableError(ImportError):
    """The requested solver is known to cvxpy but not installed.

    Examples
    --------
    A solver that cvxpy knows but that is not installed (MOSEK, say) raises it:

    >>> try:
    ...     solver = cb.lmi.check_solver("MOSEK")
    ... except cb.lmi.SolverUnavailableError:
    ...     solver = "CLARABEL"                               # the default, always installed
    >>> solver in ("MOSEK", "CLARABEL"), issubclass(cb.lmi.SolverUnavailableError, ImportError)
    (True, True)
    """


def _cvxpy():
    try:
        import cvxpy as cp
    except ImportError as exc:  # pragma: no cover - cvxpy is a dependency
        raise SolverUnavailableError(
            "ctrlbounds.lmi needs cvxpy (pip install cvxpy clarabel scs)"
        ) from exc
    return cp


def sdp_solvers():
    """Names of the cvxpy solvers that accept semidefinite constraints.

    Installed or not; see ``cvxpy.installed_solvers()`` for what is installed.

    Examples
    --------
    >>> "CLARABEL" in cb.lmi.sdp_solvers(), "OSQP" in cb.lmi.sdp_solvers()
    (True, False)
    """
    from cvxpy.reductions.solvers.defines import SOLVER_MAP_CONIC

    names = []
    for name, solver in SOLVER_MAP_CONIC.items():
        kinds = {c.__name__ for c in getattr(solver, "SUPPORTED_CONSTRAINTS", ())}
        if kinds & {"PSD", "SvecPSD"}:
            names.append(name)
    return tuple(sorted(names))


def check_solver(solver, name="solver"):
    """Return the upper-case name of an installed SDP solver, or raise.

    Parameters
    ----------
    solver : str
        A cvxpy solver name, case-insensitive (``"clarabel"``, ``"SCS"``,
        ``"MOSEK"``...).
    name : str
        The argument name used in error messages.

    Raises
    ------
    TypeError
        If `solver` is not a string.
    ValueError
        If cvxpy knows no such solver, or the solver cannot solve SDPs
        (e.g. ``"OSQP"``, ``"HIGHS"``).
    SolverUnavailableError
        If the solver is known but not installed.

    Examples
    --------
    >>> cb.lmi.check_solver("clarabel")
    'CLARABEL'
    >>> cb.lmi.check_solver("OSQP")
    Traceback (most recent call last):
        ...
    ValueError: solver='OSQP' cannot solve semidefinite programs; use one of ...
    """
    cp = _cvxpy()
    if not isinstance(solver, str):
        raise TypeError(f"{name} must be a solver name (str), got {solver!r}")
    upper = solver.upper()
    sdp = sdp_solvers()
    if upper not in sdp:
        known = set(getattr(cp.settings, "SOLVERS", ())) | set(cp.installed_solvers())
        if upper in known:
            raise ValueError(
                f"{name}={solver!r} cannot solve semidefinite programs; "
                f"use one of {', '.join(sdp)}"
            )
        raise ValueError(f"unknown {name}={solver!r}; SDP solvers known to cvxpy: {', '.join(sdp)}")
    if upper not in cp.installed_solvers():
        installed = [s for s in sdp if s in cp.installed_solvers()]
        raise SolverUnavailableError(
            f"{name}={solver!r} is not installed in this cvxpy; installed SDP solvers: "
            f"{', '.join(installed) or 'none'}"
        )
    return upper


@dataclass(frozen=True)
class SolveOutcome:
    """What one (or two, with the fallback) solver runs returned."""

    status: str  # mapped, see certificate.STATUSES
    solver_status: Optional[str]  # raw cvxpy status
    solver: Optional[str]
    message: str


def _solve_once(problem, solver, options):
    cp = _cvxpy()
    import warnings

    opts = dict(_SOLVER_OPTIONS.get(solver, {}))
    opts.update(options or {})
    try:
        with warnings.catch_warnings():
            # cvxpy warns on inaccurate answers; the status says it already.
            warnings.simplefilter("ignore", UserWarning)
            problem.solve(solver=solver, **opts)
    except cp.error.SolverError as exc:
        return SolveOutcome("solver_error", "solver_error", solver, f"{solver} failed: {exc}")
    except (ArithmeticError, ValueError, np.linalg.LinAlgError) as exc:
        return SolveOutcome("solver_error", "solver_error", solver, f"{solver} raised {exc!r}")
    raw = problem.status
    return SolveOutcome(map_status(raw), raw, solver, f"{solver}: {raw}")


def solve_sdp(problem, *, solver=DEFAULT_SOLVER, fallback=DEFAULT_FALLBACK, options=None):
    """Solve a cvxpy problem; retry with `fallback` if the answer is unusable.

    Parameters
    ----------
    problem : cvxpy.Problem
    solver : str
        Checked with :func:`check_solver`.
    fallback : str or None
        Second solver, tried only when the first one ends with
        ``"inaccurate"`` or ``"solver_error"``.  None disables it.
    options : dict, optional
        Extra keyword arguments for ``problem.solve`` (first solver only).

    Returns
    -------
    SolveOutcome
        The mapped status (``"feasible"`` means "optimal, not yet checked"),
        the raw cvxpy status, the solver that produced it and a message.
    """
    solver = check_solver(solver, "solver")
    if fallback is not None:
        fallback = check_solver(fallback, "fallback")
    first = _solve_once(problem, solver, options)
    if first.status in ("feasible", "infeasible", "unbounded") or fallback in (None, solver):
        return first
    second = _solve_once(problem, fallback, None)
    message = f"{first.message}; fell back to {second.message}"
    if second.status in ("feasible", "infeasible", "unbounded"):
        return SolveOutcome(second.status, second.solver_status, second.solver, message)
    return SolveOutcome(first.status, first.solver_status, first.solver, message)


def solve_lexicographic(constraints, stages, *, rtol=OBJECTIVE_RTOL, floor=0.0,
                        solver=DEFAULT_SOLVER, fallback=DEFAULT_FALLBACK, options=None):
    """Minimize objectives in turn, then re-centre inside the near-optimal set.

    An interior-point solver stops *on* the boundary of the feasible set
    when it minimizes, which is exactly where a strict inequality is
    decided by the solver's tolerance.  So each stage ``(name, expr)`` is
    minimized, then bounded by ``expr <= value + rtol |value| + floor`` for
    the next stages, and a last solve with a zero objective returns a
    well-centred point of that set (objective within ``rtol`` of optimal).
    If a stage fails (inaccurate, solver error), the stages that succeeded
    are kept; if the re-centring fails, a plain feasibility solve is tried.

    Parameters
    ----------
    constraints : list of cvxpy constraints
    stages : list of (str, cvxpy expression)
        Possibly empty (pure feasibility).
    rtol, floor : float
    solver, fallback, options
        As for :func:`solve_sdp`.

    Returns
    -------
    outcome : SolveOutcome
    achieved : str
        The stages whose optimum was reached, joined by ``" > "``, with the
        tolerance (e.g. ``"min beta (rtol 0.01)"``), or ``"feasibility"``.
    message : str
    """
    cp = _cvxpy()
    bounds, achieved, messages = [], [], []
    for name, expr in stages:
        out = solve_sdp(cp.Problem(cp.Minimize(expr), constraints + bounds), solver=solver,
                        fallback=fallback, options=options)
        messages.append(f"min {name}: {out.message}")
        if out.status == "infeasible":
            return out, "feasibility", "; ".join(messages)
        if out.status != "feasible":
            break
        value = float(expr.value)
        bounds.append(expr <= value + rtol * abs(value) + floor)
        achieved.append(name)
    final = solve_sdp(cp.Problem(cp.Minimize(0), constraints + bounds), solver=solver,
                      fallback=fallback, options=options)
    messages.append(f"{'re-centre' if bounds else 'feasibility'}: {final.message}")
    if final.status != "feasible" and bounds:
        final = solve_sdp(cp.Problem(cp.Minimize(0), constraints), solver=solver,
                          fallback=fallback, options=options)
        messages.append(f"plain feasibility: {final.message}")
        achieved = []
    label = (f"min {' > '.join(achieved)} (rtol {rtol:g})" if achieved else "feasibility")
    return final, label, "; ".join(messages)


def _sym_eigvals(M):
    M = np.asarray(M, dtype=float)
    return np.linalg.eigvalsh(0.5 * (M + M.T))


def check_solution(matrices, P):
    """Recompute the eigenvalues of a solution: the slack of ``M_j < 0``, ``P > 0``.

    Parameters
    ----------
    matrices : sequence of (q, q) arrays
        The matrices ``M_j`` that must be negative definite, evaluated in
        numpy at the returned variables.
    P : (N, N) array
        The Lyapunov matrix that must be positive definite.

    Returns
    -------
    ok : bool
        True if every entry is finite and ``slack > tol`` with
        ``tol = 100 eps_machine max(1, ||M||)``, the accuracy of the
        eigenvalue computation.
    slack : float or None
        ``min(-max_j max eig(M_j), min eig(P))``; None if non-finite.
    max_eigs : ndarray or None
        ``max eig(M_j)`` for each j.
    reason : str
        Empty if ok, otherwise what failed.
    """
    P = np.asarray(P, dtype=float)
    arrays = [np.asarray(M, dtype=float) for M in matrices]
    if not np.all(np.isfinite(P)) or not all(np.all(np.isfinite(M)) for M in arrays):
        return False, None, None, "the solver returned non-finite values"
    max_eigs = np.array([_sym_eigvals(M)[-1] for M in arrays])
    p_min = float(_sym_eigvals(P)[0])
    slack = float(min(-max_eigs.max(), p_min))
    norms = [float(np.linalg.norm(M, 2)) for M in arrays] + [float(np.linalg.norm(P, 2))]
    scale = max([1.0] + norms)
    tol = 100 * np.finfo(float).eps * scale
    if p_min <= tol:
        return False, slack, max_eigs, f"P is not positive definite: min eig(P) = {p_min:.3g}"
    if -max_eigs.max() <= tol:
        j = int(np.argmax(max_eigs))
        return (
            False,
            slack,
            max_eigs,
            f"the inequality is violated at point {j}: max eig = {max_eigs[j]:.3g} > 0",
        )
    return True, slack, max_eigs, ""
