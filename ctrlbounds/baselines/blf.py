"""A barrier-Lyapunov-function law for relative degree one (Tee, Ge and Tay, 2009).

K. P. Tee, S. S. Ge, E. H. Tay, "Barrier Lyapunov Functions for the control
of output-constrained nonlinear systems", Automatica 45 (2009) 918-927, with
the time-varying bound of K. P. Tee, B. Ren, S. S. Ge, "Control of
nonlinear systems with time-varying output constraints", Automatica 47
(2011) 2511-2516.  For ``y' = a(t, y) + b u`` (their strict-feedback form
with one step) and ``e = y - r``, ``|e| < psi(t)``, the barrier is

    V = (1/2) log(psi^2 / (psi^2 - e^2)),

and their first stabilizing function is the control:

    u = b^-1 (-a(t, y) + r' - (k + kbar(t)) e),   kbar = sqrt((psi'/psi)^2 + beta).

Then ``V' = -(k + kbar + psi'/psi) e^2 / (psi^2 - e^2) <= -k e^2/(psi^2 - e^2)``
(``kbar >= |psi'/psi|``), so ``V`` stays bounded and ``|e| < psi``: the
barrier is in the proof, and ``kbar`` is the ``psi'/psi`` term a shrinking
bound needs.  The guarantee is for the model: an unknown disturbance on
``y'`` is not rejected by the barrier (compare with the funnel law).
"""

from __future__ import annotations

import numpy as np

from .base import STRUCTURES, affine_model, as_gain, check_corridor, static_baseline

__all__ = ["blf"]


def blf(corridor, b, *, a=None, k=1.0, beta=0.1, name="blf"):
    """Barrier-Lyapunov law for ``y' = a(t, y) + b u`` (Tee et al.).

    ``u = b^-1 (-a(t, y) + r' - (k + sqrt((psi'/psi)^2 + beta)) e)``, the
    law of Tee, Ge and Tay (2009) with the time-varying bound of Tee, Ren
    and Ge (2011); see :mod:`ctrlbounds.baselines.blf`.

    Parameters
    ----------
    corridor : Corridor
        Read as ``|y - r| < psi`` with ``r`` its midpoint and ``psi`` its
        half-width (an asymmetric corridor is tracked about its midpoint).
    b : float or (v, m) array_like
        The input gain of the model, of rank ``v`` (relative degree one);
        ``b^-1`` is its pseudo-inverse.
    a : callable, optional
        The drift ``a(t, y) -> (v,)`` of the model (default: zero).
    k : float, optional
        Gain, ``> 0`` (default 1).
    beta : float, optional
        ``beta > 0`` of ``kbar`` (default 0.1).
    name : str, optional
        The block's name (default ``"blf"``).

    Returns
    -------
    Baseline
        Inputs ``y[k]``, outputs ``u[i]``; its :meth:`~Baseline.check`
        refuses a plant without relative degree one or whose ``d y'/du``
        has other signs than `b`.

    Raises
    ------
    TypeError
        If `corridor` is not a Corridor or `a` is not callable.
    ValueError
        If `b` is not a finite ``(v, m)`` matrix of rank ``v``, or `k` or
        `beta` is not a finite number > 0.

    Examples
    --------
    >>> import ctrlbounds as cb
    >>> from ctrlbounds.baselines import blf
    >>> ctrl = blf(cb.Corridor(-1.0, 1.0), 2.0, a=lambda t, y: y ** 2, k=1.0, beta=0.25)
    >>> ctrl.output(0.0, [], [0.5])      # (-0.25 - (1 + 0.5) 0.5) / 2
    array([-0.5])
    """
    corridor = check_corridor(corridor)
    a, B = affine_model(a, b, corridor.v)
    k, beta = as_gain("k", k), as_gain("beta", beta)
    B_inv = np.linalg.pinv(B)

    def law(tb, t, y):
        kbar = np.sqrt((tb.dpsi / tb.psi) ** 2 + beta)
        return B_inv @ (-np.asarray(a(t, y), dtype=float) + tb.dr - (k + kbar) * tb.e)

    ctrl = static_baseline(law, corridor, corridor.v, method="blf", requires=STRUCTURES,
                           name=name, sign=B, m=B.shape[1])
    return ctrl
