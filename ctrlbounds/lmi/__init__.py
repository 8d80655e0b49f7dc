"""Certificates: the LMIs of Theorems 2, 3 and 4 (cvxpy).

A design that looks good in one simulation is not yet guaranteed.  This
module states the paper's sufficient conditions as semidefinite programs,
solves them (Clarabel by default, SCS as fallback), checks every answer
again in numpy and returns a frozen :class:`Certificate`.

=============================  ==============================================
:func:`theorem2`               LMI_Th02 (Theorems 2 and 4, the reduced
                               system (6_60a)); closed form
                               :func:`theorem2_beta_min`, bound on eps
                               :func:`theorem2_eps_bound`
:func:`zero_dynamics_gain`     Theorem 2's T with ``(I - B (LB)^-1 L) A - T L``
                               Hurwitz, or why none exists (ERRATA.md 5)
:func:`extended_matrices`      ``A_e, G_e, D_e`` of (5_4) at one theta
:func:`theorem3`               (5_Th2) at one theta or with one P on several
:func:`search_T`               T1, T2 with ``P = diag(P1, P2)`` (linear)
:func:`certified_region`       largest theta box with one common P
:func:`sub_corridor`           the sub-corridor ``Y_alpha`` of Theorem 1
:func:`certify_invariance`     an invariant ellipsoid inside the box: the
                               trajectory never leaves it (closes Theorem 1)
:func:`certify_box`            Theorems 2-4 over a box of *plants* (one P
                               at the vertices of ``build``'s space)
:func:`largest_certified_box`  the largest scaling of such a box certified
:func:`scaled_box`             the box ``nominal + s (box - nominal)``
:func:`check_affinity`         which matrices each parameter enters, or
                               the entry that is not affine
:func:`theta_sweep`            (5_Th2) pointwise over theta, eigenvalues of P
:class:`Witness`               a plant no gain certifies (the limit of
                               :func:`ctrlbounds.synthesize`)
=============================  ==============================================

What is certified, and the Example 6 finding: ``docs/certificates.md``.
"""

from .box import certify_box, check_affinity, largest_certified_box, scaled_box
from .sdp.certificate import STATUSES, Certificate, map_status
from .extended import ExtendedSystem, extended_matrices
from .invariance import InvarianceCertificate, certify_invariance
from .region import CertifiedRegion, box_vertices, certified_region
from .sdp.solve import SolverUnavailableError, check_solver, sdp_solvers
from .subcorridor import SubCorridor, ThetaBounds, sub_corridor, theta_bounds
from .sweep import ThetaSweep, theta_sweep
from .witness import Witness
from .theorem2 import theorem2, theorem2_beta_min, theorem2_eps_bound
from .theorem3 import search_T, theorem3, theorem3_matrix, theorem3_max_eig
from .zero_dynamics import ZeroDynamicsGain, zero_dynamics_gain

__all__ = [
    "Certificate",
    "CertifiedRegion",
    "ExtendedSystem",
    "InvarianceCertificate",
    "STATUSES",
    "SolverUnavailableError",
    "SubCorridor",
    "ThetaBounds",
    "ThetaSweep",
    "Witness",
    "ZeroDynamicsGain",
    "box_vertices",
    "certified_region",
    "certify_box",
    "certify_invariance",
    "check_affinity",
    "check_solver",
    "extended_matrices",
    "largest_certified_box",
    "scaled_box",
    "map_status",
    "sdp_solvers",
    "search_T",
    "sub_corridor",
    "theorem2",
    "theorem2_beta_min",
    "theorem2_eps_bound",
    "theorem3",
    "theorem3_matrix",
    "theorem3_max_eig",
    "theta_bounds",
    "theta_sweep",
    "zero_dynamics_gain",
]
