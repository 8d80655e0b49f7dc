"""Theorem 4's controller (6_5) for plants of any relative degree.

``u = -K Q(p) / (R(p) [p (mu p + 1)^(rho - 1) + a mu]) eps``, where the
nominal model is ``y = R(p)/Q(p) u`` (6_3).  The filter is formed as a
``control.TransferFunction``, reduced with ``ct.minreal`` on the
transfer-function level (no slycot needed), and realized in a
diagonally balanced state space.
"""

from __future__ import annotations

import control as ct
import numpy as np
import scipy.linalg

from .._validation import as_positive
from ..models.law import LinearLaw

__all__ = ["relative_degree_feedback", "nominal_polynomials", "filter_polynomial"]

_TRIM = 1e-12


def _trim(coeffs):
    """Drop leading coefficients that are zero relative to the largest one."""
    coeffs = np.atleast_1d(np.asarray(coeffs, dtype=float))
    big = np.max(np.abs(coeffs)) if coeffs.size else 0.0
    nonzero = np.flatnonzero(np.abs(coeffs) > _TRIM * big)
    return coeffs[nonzero[0]:] if nonzero.size else np.zeros(1)


def nominal_polynomials(nominal):
    """``(Q, R, rho)`` of a SISO nominal model ``y = R(p)/Q(p) u``, eq. (6_3).

    ``Q`` is monic (``Q = det(pI - A)`` for a minimal state-space model),
    ``R = L (pI - A)^* B``, and ``rho = deg Q - deg R``.  Coefficients are
    highest power first.
    """
    if isinstance(nominal, ct.StateSpace):
        data = [nominal.A, nominal.B, nominal.C, nominal.D]
    elif isinstance(nominal, ct.TransferFunction):
        data = [c for rows in (nominal.num, nominal.den) for row in rows for c in row]
    else:
        raise TypeError(
            f"nominal must be a control.StateSpace or control.TransferFunction, "
            f"got {type(nominal).__name__}"
        )
    # Checked first: the conversions below fail with a bare LinAlgError on NaN.
    if not all(np.all(np.isfinite(np.asarray(c, dtype=float))) for c in data):
        raise ValueError("nominal must have finite coefficients, got NaN or inf")
    tf = ct.ss2tf(nominal) if isinstance(nominal, ct.StateSpace) else nominal
    if tf.ninputs != 1 or tf.noutputs != 1:
        raise ValueError(f"nominal must be SISO, got {tf.noutputs} outputs x {tf.ninputs} inputs")
    if not tf.isctime():
        raise ValueError("nominal must be a continuous-time model")
    tf = ct.minreal(tf, verbose=False)
    num, den = _trim(tf.num[0][0]), _trim(tf.den[0][0])
    if np.allclose(num, 0):
        raise ValueError("nominal has a zero transfer function R(p) = 0")
    lead = den[0]
    Q, R = den / lead, num / lead
    rho = Q.size - R.size
    if rho < 0:
        raise ValueError(
            f"nominal is improper (deg R = {R.size - 1} > deg Q = {Q.size - 1}); "
            "(6_5) needs a strictly proper model"
        )
    if rho == 0:
        raise ValueError(
            "nominal has relative degree 0; use cb.output_feedback or cb.state_feedback"
        )
    return Q, R, rho


def filter_polynomial(mu, a, rho):
    """Coefficients of ``p (mu p + 1)^(rho - 1) + a mu`` (highest power first)."""
    poly = np.polymul([1.0, 0.0], np.poly1d([mu, 1.0]) ** (rho - 1) if rho > 1 else [1.0])
    poly = np.asarray(poly, dtype=float).reshape(-1)
    poly[-1] += a * mu
    return poly


def _balanced_ss(tf):
    """Realize a SISO transfer function with a diagonally balanced A.

    scipy's controllable canonical form of Example 7's filter has
    cond(A) about 1e7; a diagonal similarity (``scipy.linalg.matrix_balance``)
    brings it to about 2.5e5, the floor set by its pole ratio
    (|-100| / |-0.001| = 1e5), and a common state scaling then makes the
    input and output gains equal, without changing the transfer function.
    """
    sys = ct.tf2ss(tf)
    A, B, C, D = (np.asarray(M, dtype=float) for M in (sys.A, sys.B, sys.C, sys.D))
    if A.size == 0:
        return A, B, C, D
    _, (scale, _) = scipy.linalg.matrix_balance(A, permute=False, separate=True)
    B, C = B / scale[:, None], C * scale[None, :]
    A = A * scale[None, :] / scale[:, None]
    # A common factor of the states then equalizes the input and output gains.
    ratio = np.sqrt(np.linalg.norm(C) / np.linalg.norm(B)) if np.linalg.norm(B) > 0 else 1.0
    return A, B * ratio, C / ratio, D


def relative_degree_feedback(nominal, K, mu, a, *, name="ctrl"):
    """Theorem 4's output feedback (6_5) as a state-space IO system.

    ``u = -K Q(p) / (R(p) [p (mu p + 1)^(rho - 1) + a mu]) eps``.

    Parameters
    ----------
    nominal : control.StateSpace or control.TransferFunction
        The designer's SISO model ``u -> y`` (6_2)/(6_3); ``Q``, ``R`` and
        the relative degree ``rho`` come from it.  The simulated plant may
        differ (Example 7 runs a non-Hurwitz A against Q = (p + 1)^3).
    K : float
        Gain ``K > 0``.
    mu, a : float
        ``mu > 0`` small and ``a > 0`` with
        ``lambda (mu lambda + 1)^(rho - 1) + a mu`` Hurwitz.
    name : str

    Returns
    -------
    control.StateSpace
        Input ``eps[0]``, output ``u[0]``, states ``xi[i]``; attributes
        ``law`` and ``filter_tf`` (the ``ct.TransferFunction`` it realizes).

    Raises
    ------
    ValueError
        For an improper or relative-degree-0 nominal model, a nominal model
        with ``R(p)`` not Hurwitz (the filter divides by ``R``: the paper
        omits this assumption, ERRATA.md 15), or a `mu`, `a` pair whose
        polynomial is not Hurwitz.

    Examples
    --------
    Example 7's filter for the nominal model ``1/(p + 1)^3``:

    >>> ctrl = cb.relative_degree_feedback(ct.tf([1], [1, 3, 3, 1]), 3.0, 0.01, 0.1)
    >>> ctrl.input_labels, ctrl.output_labels, ctrl.nstates
    (['eps[0]'], ['u[0]'], 3)
    """
    K = as_positive("K", K)
    mu = as_positive("mu", mu)
    a = as_positive("a", a)
    Q, R, rho = nominal_polynomials(nominal)
    zeros = np.roots(R) if R.size > 1 else np.zeros(0)
    if np.any(zeros.real >= 0):
        raise ValueError(
            f"nominal is not minimum phase: R(p) has zeros {np.round(zeros, 6).tolist()} "
            "with Re >= 0, and (6_5) divides by R(p), so the controller would be unstable "
            "(ERRATA.md 15)"
        )
    poly = filter_polynomial(mu, a, rho)
    roots = np.roots(poly)
    if np.any(roots.real >= 0):
        raise ValueError(
            f"lambda (mu lambda + 1)^(rho-1) + a mu is not Hurwitz for mu={mu!r}, a={a!r}, "
            f"rho={rho}: roots {np.round(roots, 6).tolist()}; decrease mu or a"
        )
    filt = ct.minreal(ct.tf(-K * Q, np.polymul(R, poly)), verbose=False)
    A, B, C, D = _balanced_ss(filt)
    order = A.shape[0]
    sys = ct.ss(
        A, B, C, D, name=name, inputs=["eps[0]"], outputs=["u[0]"],
        states=[f"xi[{i}]" for i in range(order)],
    )
    sys.law = LinearLaw(De=D, Ac=A, Bc=B, Cc=C) if order else LinearLaw(De=D)
    sys.filter_tf = filt
    return sys
