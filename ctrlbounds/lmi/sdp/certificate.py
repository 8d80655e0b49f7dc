"""The answer of every certificate: :class:`Certificate` and its statuses.

A certificate is the result of one semidefinite program (SDP) -- LMI_Th02 of
Theorems 2 and 4, or (5_Th2) of Theorem 3 at one or several values of
``theta = (dPhi/deps)^-1`` -- after the solution was checked again in numpy.
It is an answer, never an exception: an infeasible problem, an inaccurate
solve and a solver failure are all returned, each with its :attr:`status`,
and only a solution that passed the numpy check has ``feasible=True``.

Statuses
--------
=================  ==========================================================
``"feasible"``     the solver found a solution and the recomputed
                   eigenvalues confirm the strict inequalities
``"infeasible"``   the solver proved that no solution exists (within the
                   stated margin, see :attr:`Certificate.margin`)
``"inaccurate"``   the solver stopped with an inaccurate answer, either way
                   (cvxpy's ``optimal_inaccurate`` / ``infeasible_inaccurate``)
``"unbounded"``    the objective is unbounded (cannot happen for the
                   problems of this package; kept for completeness)
``"solver_error"`` the solver failed or hit an iteration/time limit
``"check_failed"`` the solver reported a solution but numpy found an
                   eigenvalue on the wrong side, or a non-finite entry
=================  ==========================================================
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional

import numpy as np

from ..._validation import frozen_array as _frozen


__all__ = ["Certificate", "STATUSES", "map_status"]

#: Every value :attr:`Certificate.status` can take.
STATUSES = (
    "feasible",
    "infeasible",
    "inaccurate",
    "unbounded",
    "solver_error",
    "check_failed",
)

_CVXPY_STATUS = {
    "optimal": "feasible",
    "optimal_inaccurate": "inaccurate",
    "infeasible": "infeasible",
    "infeasible_inaccurate": "inaccurate",
    "unbounded": "unbounded",
    "unbounded_inaccurate": "inaccurate",
    "infeasible_or_unbounded": "infeasible",
    "user_limit": "solver_error",
    "solver_error": "solver_error",
}


def map_status(cvxpy_status):
    """Map a cvxpy status string to one of :data:`STATUSES`.

    ``"optimal"`` maps to ``"feasible"`` only provisionally: the caller
    still has to pass the numpy check.  Unknown strings (a future cvxpy)
    map to ``"solver_error"``, never to ``"feasible"``.

    Parameters
    ----------
    cvxpy_status : str
        ``problem.status`` after a cvxpy solve.

    Returns
    -------
    str

    Examples
    --------
    >>> map_status("optimal_inaccurate"), map_status("infeasible")
    ('inaccurate', 'infeasible')
    """
    return _CVXPY_STATUS.get(str(cvxpy_status), "solver_error")



@dataclass(frozen=True, eq=False)
class Certificate:
    """Checked answer of one LMI certificate (frozen).

    Attributes
    ----------
    feasible : bool
        True only if the solver returned a solution *and* the numpy check
        confirmed every strict inequality (``slack > 0``).
    status : str
        One of :data:`STATUSES`.
    alpha : float
        The decay rate ``alpha > 0`` of (5_7) / of the proof of Theorem 2.
    beta : float or None
        The ISS gain ``beta`` of the solution (the smallest one found when
        the objective is ``"beta"``); None unless a solution was returned.
    P : ndarray or None
        The Lyapunov matrix of (5_Th2), ``(n + v, n + v)``; for LMI_Th02
        the 1x1 matrix ``[[1/2]]`` of ``V = eps^2/2`` (Theorem 2's proof).
    message : str
        What happened, in words (solver status, fallback, failed check).
    solver : str or None
        The solver that produced the answer (``"CLARABEL"``, ``"SCS"``...).
    slack : float or None
        ``min(-max eig(M_j), min eig(P))`` over the matrices ``M_j`` of the
        inequality (one per theta point), recomputed in numpy from the
        returned ``P`` and ``beta``.  Positive means strictly satisfied; the
        solver was asked for at least :attr:`margin`.
    margin : float
        The margin ``delta`` of the strict inequalities ``M <= -delta I``,
        ``P >= delta I`` given to the solver.
    theorem : str
        ``"LMI_Th02"`` or ``"(5_Th2)"``.
    theta : ndarray or None
        ``(p, v)`` theta points of (5_Th2) sharing ``P`` (None for LMI_Th02).
    T1, T2 : ndarray or None
        The analysis matrices of (5_3) used (given, or found by a search).
    convention : str or None
        Sign convention of T1, T2: ``"(2_8)"`` or ``"(5_3)"`` (ERRATA.md 9).
    solver_status : str or None
        The raw cvxpy status.
    max_eigs : ndarray or None
        ``max eig(M_j)`` for each theta point (numpy).
    objective : str
        What ``beta`` (and ``P``) are: e.g. ``"min beta (rtol 0.01)"`` --
        within 1 % of the smallest -- or ``"feasibility"`` (any solution).
    parameters : tuple of str
        For a certificate over a box of plants
        (:func:`~ctrlbounds.lmi.certify_box`): the names of the columns of
        :attr:`vertices`; empty otherwise.
    vertices : ndarray or None
        ``(p, len(parameters))``: the parameter points whose plants share
        ``P`` (the box's vertices after the reductions the message states).
    blocks : int or None
        Number of matrix inequalities of the SDP (plants times theta points).
    elapsed : float or None
        Wall time of the certificate [s] (box certificates).

    Examples
    --------
    >>> cert = cb.lmi.theorem2(K=1.0, alpha=0.5)
    >>> cert.feasible, cert.status, cert.theorem
    (True, 'feasible', 'LMI_Th02')
    >>> round(cert.beta, 3), cert.slack > 0      # beta_min = 1/(4 (K - alpha)) = 0.5
    (0.5, True)
    """

    feasible: bool
    status: str
    alpha: float
    beta: Optional[float] = None
    P: Optional[np.ndarray] = None
    message: str = ""
    solver: Optional[str] = None
    slack: Optional[float] = None
    margin: float = 0.0
    theorem: str = ""
    theta: Optional[np.ndarray] = None
    T1: Optional[np.ndarray] = None
    T2: Optional[np.ndarray] = None
    convention: Optional[str] = None
    solver_status: Optional[str] = None
    max_eigs: Optional[np.ndarray] = field(default=None, repr=False)
    objective: str = ""
    parameters: tuple = ()
    vertices: Optional[np.ndarray] = field(default=None, repr=False)
    blocks: Optional[int] = None
    elapsed: Optional[float] = None

    def __post_init__(self):
        if self.status not in STATUSES:
            raise ValueError(f"status must be one of {STATUSES}, got {self.status!r}")
        if self.feasible and self.status != "feasible":
            raise ValueError(f"a certificate with status {self.status!r} cannot be feasible")
        object.__setattr__(self, "parameters", tuple(self.parameters))
        for name in ("P", "theta", "T1", "T2", "max_eigs"):
            object.__setattr__(self, name, _frozen(getattr(self, name)))
        vertices = self.vertices
        if vertices is not None:
            vertices = np.asarray(vertices)
            vertices = _frozen(vertices, dtype=float if vertices.dtype != object else None)
        object.__setattr__(self, "vertices", vertices)
        object.__setattr__(self, "feasible", bool(self.feasible))

    @property
    def eig_P(self):
        """Eigenvalues of :attr:`P` (ascending), or None."""
        return None if self.P is None else np.linalg.eigvalsh(self.P)

    def summary(self):
        """One line: theorem, status, alpha, beta, slack, solver."""
        beta = "-" if self.beta is None else f"{self.beta:.6g}"
        slack = "-" if self.slack is None else f"{self.slack:.3g}"
        return (
            f"{self.theorem}: {self.status} (alpha={self.alpha:g}, beta={beta}, "
            f"slack={slack}, margin={self.margin:g}, solver={self.solver})"
        )
