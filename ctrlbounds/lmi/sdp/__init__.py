"""The semidefinite-programming engine under the certificates.

Nothing here knows a theorem of the paper: it solves a cvxpy problem with
the requested solver and a fallback (:mod:`.solve`), checks the returned
matrices again in numpy, and states the answer as a frozen
:class:`~ctrlbounds.lmi.Certificate` with one of its statuses
(:mod:`.certificate`).  The theorem modules of :mod:`ctrlbounds.lmi`
(``theorem2``, ``theorem3``, ``region``, ``box``, ...) build the
inequalities and call it; ``tests/layout_test.py`` checks that this package
imports none of them.
"""

from .certificate import STATUSES, Certificate, map_status
from .solve import (DEFAULT_FALLBACK, DEFAULT_MARGIN, DEFAULT_SOLVER, SolverUnavailableError,
                    check_solution, check_solver, sdp_solvers, solve_lexicographic, solve_sdp)

__all__ = [
    "STATUSES", "Certificate", "map_status", "DEFAULT_FALLBACK", "DEFAULT_MARGIN",
    "DEFAULT_SOLVER", "SolverUnavailableError", "check_solution", "check_solver", "sdp_solvers",
    "solve_lexicographic", "solve_sdp",
]
