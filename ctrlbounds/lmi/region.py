"""The largest theta box certified by (5_Th2) with one common P.

Why a box.  ``theta_i = (dPhi_i/deps_i)^-1`` ranges over
``[theta_min_i, inf)`` (``theta_min_i = 4/(upper_i - lower_i)`` for the
logistic transform, ERRATA.md 4), and no ``P`` satisfies (5_Th2) on that
unbounded set (proof in ``docs/certificates.md``).  On a bounded box
``[theta_min, theta_max]`` the vertex check is valid, because (5_Th2) is
affine in theta for fixed ``P`` (:mod:`ctrlbounds.lmi.theorem3`).  A box
corresponds to ``|eps_i| <= N_i(t)`` (``1/deps`` grows with ``|eps|``) and,
by Theorem 1, to a sub-corridor ``Y_alpha``: see
:func:`~ctrlbounds.lmi.sub_corridor`.

What the box certificate says -- and what it does not.  While
``theta(t)`` stays in the box, ``V = x_e' P x_e`` satisfies
``V' <= -alpha V + beta |f_e|^2``.  That the state *stays* in the box is a
further condition (an invariant level set of ``V`` inside the strip
``|eps_i| <= N_i``); :func:`certified_region` does not claim it.

Search.  The box is ``[theta_min, s theta_ref]`` (``theta_ref`` defaults to
``theta_min``; for the logistic transform and ``theta_ref`` the largest
``4/(upper - lower)`` over time, ``s = cosh^2(N/2)`` is a common ``|eps| <= N``
at the narrowest time).  Feasibility is monotone in ``s`` (a ``P`` valid on
a box is valid on every smaller box), so the largest ``s`` is found by
growing ``s`` geometrically and then bisecting (in ``log s``).
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from typing import Optional

import numpy as np

from .._validation import as_positive
from ._inputs import analysis_matrices, law_inputs, theta_floor
from .sdp.certificate import Certificate
from .sdp.solve import DEFAULT_FALLBACK, DEFAULT_MARGIN, DEFAULT_SOLVER
from .theorem3 import _solve

__all__ = ["CertifiedRegion", "box_vertices", "certified_region"]


def box_vertices(theta_min, theta_max):
    """The ``2^v`` vertices of the box ``[theta_min, theta_max]``.

    Parameters
    ----------
    theta_min, theta_max : (v,) array_like
        Opposite corners, ``theta_min <= theta_max``, finite.

    Returns
    -------
    (2^v, v) ndarray

    Examples
    --------
    >>> box_vertices([1.0, 2.0], [3.0, 4.0]).tolist()
    [[1.0, 2.0], [1.0, 4.0], [3.0, 2.0], [3.0, 4.0]]
    """
    lo = np.atleast_1d(np.asarray(theta_min, dtype=float))
    hi = np.atleast_1d(np.asarray(theta_max, dtype=float))
    if lo.ndim != 1 or lo.shape != hi.shape:
        raise ValueError(
            f"theta_min and theta_max must be vectors of one shape, got {lo.shape} and {hi.shape}"
        )
    if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))):
        raise ValueError(f"box bounds must be finite, got {lo.tolist()} and {hi.tolist()}")
    if np.any(lo <= 0) or np.any(hi < lo):
        raise ValueError(
            f"need 0 < theta_min <= theta_max, got theta_min={lo.tolist()}, theta_max={hi.tolist()}"
        )
    corners = [sorted({a, b}) for a, b in zip(lo, hi)]
    return np.array(list(itertools.product(*corners)), dtype=float)


@dataclass(frozen=True, eq=False)
class CertifiedRegion:
    """Largest certified box ``[theta_min, theta_max]`` (frozen).

    Attributes
    ----------
    feasible : bool
        True if at least the smallest box (``s = s_min``) is certified.
    theta_min, theta_ref : (v,) ndarray
    theta_max : (v,) ndarray or None
        ``s * theta_ref`` for the largest certified ``s`` (None if none).
    scale : float or None
        That ``s``.
    capped : bool
        True if the search stopped at ``scale_max`` while still feasible:
        the true largest box is then at least this one.
    certificate : Certificate
        The certificate on the vertices of the final box (the smallest
        box's answer if nothing is certified).
    T1, T2 : ndarray or None
        The analysis matrices of the certificate (found ones if
        ``optimize_T``).
    convention : str
    first_infeasible : float or None
        The smallest ``s`` found *not* certified (the bisection's upper end).
    history : tuple of (float, str, str)
        Every ``(s, status, stage)`` tried, in order.

    Examples
    --------
    >>> plant = cb.linear_plant([[-1.0]], [[1.0]], [[1.0]])      # x' = -x + u, y = x
    >>> region = cb.lmi.certified_region(plant, 0.0, -1.0, 0.0, -1.0, [2.0], 0.1, scale_max=4.0)
    >>> region.feasible, region.capped, region.theta_max     # still certified at the cap
    (True, True, array([8.]))
    """

    feasible: bool
    theta_min: np.ndarray
    theta_ref: np.ndarray
    theta_max: Optional[np.ndarray]
    scale: Optional[float]
    capped: bool
    certificate: Certificate
    T1: Optional[np.ndarray]
    T2: Optional[np.ndarray]
    convention: str
    first_infeasible: Optional[float]
    history: tuple

    def __post_init__(self):
        for name in ("theta_min", "theta_ref", "theta_max", "T1", "T2"):
            value = getattr(self, name)
            if value is not None:
                arr = np.array(value, dtype=float)
                arr.setflags(write=False)
                object.__setattr__(self, name, arr)

    @property
    def beta(self):
        """``beta`` of the final certificate."""
        return self.certificate.beta

    @property
    def P(self):
        """``P`` of the final certificate."""
        return self.certificate.P

    def vertices(self):
        """Vertices of the certified box, or None."""
        return None if self.theta_max is None else box_vertices(self.theta_min, self.theta_max)

    def sub_corridor(self, phi, t):
        """The sub-corridor of the certified box on a time grid (Theorem 1).

        ``sub_corridor(phi, t, theta_max=self.theta_max, theta_min=self.theta_min)``;
        see :func:`~ctrlbounds.lmi.sub_corridor`.  Valid only while ``eps``
        stays in the box (see :func:`~ctrlbounds.lmi.certify_invariance`).
        """
        if self.theta_max is None:
            raise ValueError("nothing is certified: the region has no theta_max")
        from .subcorridor import sub_corridor

        return sub_corridor(phi, t, theta_max=self.theta_max, theta_min=self.theta_min)

    def logistic_n(self):
        """``N = 2 arccosh(sqrt(s))``: the common ``|eps| <= N`` of a logistic transform.

        Exact when ``theta_ref_i = 4/min_t(upper_i - lower_i)`` (every
        channel at its narrowest time); None if nothing is certified.
        """
        if self.scale is None or self.scale < 1:
            return None
        return 2.0 * math.acosh(math.sqrt(self.scale))


def certified_region(plant, K1, K2, T1, T2, theta_min, alpha, *, theta_ref=None,
                     optimize_T=False, convention="(2_8)", scale_max=1e4, growth=4.0, rtol=0.02,
                     margin=DEFAULT_MARGIN, solver=DEFAULT_SOLVER, fallback=DEFAULT_FALLBACK,
                     solver_options=None):
    """Largest box ``[theta_min, s theta_ref]`` certified with one P.

    (5_Th2) holds with one P at its vertices.

    Parameters
    ----------
    plant, K1, K2, T1, T2, alpha, convention
        As for :func:`~ctrlbounds.lmi.theorem3`.  With ``optimize_T=True``,
        pass ``T1 = T2 = None``.
    theta_min : float or (v,) array_like
        Lower corner, ``theta_min_i > 0`` (e.g. ``min_t 4/(upper_i - lower_i)``
        for the logistic transform; :func:`~ctrlbounds.lmi.theta_bounds`).
    theta_ref : (v,) array_like, optional
        Direction of growth, ``theta_max = s theta_ref`` (default
        ``theta_min``).  ``s`` starts at ``max_i theta_min_i / theta_ref_i``.
    optimize_T : bool, optional
        Search T1, T2 at every ``s`` (:func:`~ctrlbounds.lmi.search_T`,
        block-diagonal P); then fix the T found on the largest box and grow
        it further with a full P.
    scale_max : float, optional
        Stop growing at this ``s`` (default 1e4); ``capped`` then says so.
    growth : float, optional
        Factor of the geometric growth phase (default 4).
    rtol : float, optional
        Stop bisecting when ``s_hi / s_lo <= 1 + rtol`` (default 0.02).
    margin, solver, fallback, solver_options
        As for :func:`~ctrlbounds.lmi.theorem3`.

    Returns
    -------
    CertifiedRegion
        The boxes are decided with ``objective="feasibility"`` (the best
        conditioned); the final certificate is re-solved on the final box
        with a full ``P`` and ``objective="beta"`` (kept only if it passes
        the check, else the feasibility answer stays).

    Notes
    -----
    A box counts as certified only with status ``"feasible"``; an
    inaccurate or failed solve counts as not certified (conservative) and
    is recorded in ``history``.

    Examples
    --------
    >>> plant = cb.linear_plant([[-1.0]], [[1.0]], [[1.0]])      # x' = -x + u, y = x
    >>> region = cb.lmi.certified_region(plant, 0.0, -1.0, 0.0, -1.0, [2.0], 0.1, scale_max=4.0)
    >>> region.feasible, region.capped, region.theta_max     # still certified at the cap
    (True, True, array([8.]))
    """
    model, sign, K1, K2 = law_inputs(plant, K1, K2, convention)
    optimize_T = bool(optimize_T)
    if optimize_T:
        if T1 is not None or T2 is not None:
            raise ValueError("T1 and T2 are searched when optimize_T=True: pass T1=None, T2=None")
    else:
        T1, T2 = analysis_matrices(model, T1, T2)
    alpha = as_positive("alpha", alpha)
    lo = theta_floor(model, theta_min, "theta_min")
    ref = lo if theta_ref is None else theta_floor(model, theta_ref, "theta_ref")
    scale_max = as_positive("scale_max", scale_max)
    growth = as_positive("growth", growth)
    if growth <= 1:
        raise ValueError(f"growth must be > 1, got growth={growth!r}")
    rtol = as_positive("rtol", rtol)
    margin = as_positive("margin", margin)
    s_min = float(np.max(lo / ref))
    if scale_max < s_min:
        raise ValueError(f"scale_max={scale_max!r} is below the smallest scale s_min={s_min!r}")
    opts = dict(margin=margin, solver=solver, fallback=fallback, solver_options=solver_options)
    history = []

    def attempt(s, T1_, T2_, search, stage, objective):
        hi = np.maximum(lo, s * ref)
        pts = box_vertices(lo, hi)
        cert = _solve(model, K1, K2, T1_, T2_, pts, alpha, sign, convention,
                      structure="block" if search else "full", objective=objective,
                      bound=1e6 if search else None, search=search, **opts)
        history.append((float(s), cert.status, stage))
        return cert

    def grow_and_bisect(s_lo, cert_lo, T1_, T2_, search, stage):
        objective = "feasibility"
        s_hi = None
        s = s_lo
        while s < scale_max:
            s = min(s * growth, scale_max)
            cert = attempt(s, T1_, T2_, search, stage, objective)
            if cert.feasible:
                s_lo, cert_lo = s, cert
            else:
                s_hi = s
                break
        if s_hi is not None:
            while s_hi / s_lo > 1 + rtol:
                s = math.sqrt(s_lo * s_hi)
                cert = attempt(s, T1_, T2_, search, stage, objective)
                if cert.feasible:
                    s_lo, cert_lo = s, cert
                else:
                    s_hi = s
        return s_lo, cert_lo, s_hi

    first = attempt(s_min, T1, T2, optimize_T, "search T" if optimize_T else "fixed T",
                    "feasibility")
    if not first.feasible:
        return CertifiedRegion(False, lo, ref, None, None, False, first, T1, T2, convention,
                               s_min, tuple(history))
    s_lo, cert, s_hi = grow_and_bisect(s_min, first, T1, T2, optimize_T,
                                       "search T" if optimize_T else "fixed T")
    if optimize_T:
        T1, T2 = cert.T1, cert.T2
        full = attempt(s_lo, T1, T2, False, "full P at found T", "feasibility")
        if full.feasible:
            s_lo, cert, s_hi = grow_and_bisect(s_lo, full, T1, T2, False, "full P at found T")
    final = attempt(s_lo, cert.T1, cert.T2, False, "final min beta", "beta")
    if final.feasible:
        cert = final
    capped = s_hi is None
    return CertifiedRegion(True, lo, ref, np.maximum(lo, s_lo * ref), float(s_lo), capped, cert,
                           cert.T1, cert.T2, convention, None if capped else float(s_hi),
                           tuple(history))

