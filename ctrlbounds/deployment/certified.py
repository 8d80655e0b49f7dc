"""The bound on ``|u|`` that a bound on ``eps`` implies, or why there is none.

A certificate of Theorem 2 or 4 (LMI_Th02 with
:func:`ctrlbounds.lmi.theorem2_eps_bound`) or a certified sub-corridor of
Theorem 3 (:func:`ctrlbounds.lmi.sub_corridor`) bounds ``|eps| <= N`` for
every admissible disturbance.  For a linear law (:class:`~ctrlbounds.LinearLaw`)
``u = Cc xi + Dx x + Dy y + De eps``, ``xi' = Ac xi + Bc eps``, ``xi(0) = 0``:

* ``|Dy y|`` is bounded by the corridor: ``|y_k| <= Y_k = max_t max(|lower_k|, |upper_k|)``;
* the eps part ``(Cc (pI - Ac)^-1 Bc + De) eps`` by the L1 norm of its
  impulse response: ``|u_i| <= sum_k (|De_ik| + int_0^inf |Cc_i e^{Ac s} Bc_k| ds) N_k``
  (``Ac`` Hurwitz, else nothing follows);
* ``Dx x`` only with a bound on ``x``, which no certificate of the paper
  gives (Theorem 2's law (2_6) reads ``x``; its zero dynamics are
  bounded, not by LMI_Th02).

The integral is computed by adaptive quadrature (``scipy.integrate.quad_vec``,
relative accuracy 1e-8): a computed, not a certified, number.
"""

from __future__ import annotations

from dataclasses import dataclass

import control as ct
import numpy as np
import scipy.integrate
import scipy.linalg

from ..engine.systems import labels_of

__all__ = ["InputBound", "certified_input_bound", "law_l1_gain"]


@dataclass(frozen=True)
class InputBound:
    """Result of :func:`certified_input_bound`.

    Attributes
    ----------
    value : tuple of float or None
        ``|u_i| <= value[i]``; None when no bound follows.
    derivable : bool
    terms : tuple of str
        The parts of the bound, in words and numbers.
    reason : str
        Why there is no bound (empty when there is one).

    Examples
    --------
    >>> InputBound(None, False, (), "no certificate bounds eps").derivable
    False
    """

    value: tuple
    derivable: bool
    terms: tuple
    reason: str


def law_l1_gain(law):
    """``(m, v)`` L1 norms of the impulse responses from eps to u of a :class:`LinearLaw`.

    ``|De_ik| + int_0^inf |Cc_i e^{Ac s} Bc_k| ds``; inf when ``Ac`` is not Hurwitz.

    Examples
    --------
    >>> from ctrlbounds.models import LinearLaw
    >>> law = LinearLaw(De=np.array([[-1.0]]), Ac=np.array([[-2.0]]), Bc=np.array([[1.0]]),
    ...                 Cc=np.array([[3.0]]))
    >>> round(float(law_l1_gain(law)[0, 0]), 8)    # 1 + 3/2
    2.5
    """
    gain = np.abs(law.De).astype(float)
    if law.Ac is None:
        return gain
    poles = np.linalg.eigvals(law.Ac)
    if not np.all(poles.real < 0):
        return np.full(gain.shape, np.inf)
    slow, fast = float(np.min(-poles.real)), float(np.max(np.abs(poles)))
    edges = [0.0, 0.01 / fast]
    while edges[-1] < 60.0 / slow:
        edges.append(edges[-1] * 10)
    Ac, Bc, Cc = law.Ac, law.Bc, law.Cc
    total = np.zeros(gain.shape)
    for a, b in zip(edges[:-1], edges[1:]):
        part, _ = scipy.integrate.quad_vec(lambda s: np.abs(Cc @ scipy.linalg.expm(Ac * s) @ Bc),
                                           a, b, epsrel=1e-8, limit=400)
        total += part
    return gain + total


def _law_of(ctrl):
    law = getattr(ctrl, "law", None)
    if law is not None:
        return law, ""
    if isinstance(ctrl, ct.TransferFunction):
        ctrl = ct.ss(ctrl)
    if isinstance(ctrl, ct.StateSpace) and not ct.isdtime(ctrl, strict=True):  # dt=None: a gain
        from ..models.law import LinearLaw

        eps_in = labels_of("eps", ctrl.input_labels)
        u_out = labels_of("u", ctrl.output_labels)
        if eps_in.size != ctrl.ninputs:
            return None, "the controller reads signals other than eps (pass its LinearLaw)"
        q = ctrl.nstates
        A, B, C, D = (np.asarray(M, dtype=float) for M in (ctrl.A, ctrl.B, ctrl.C, ctrl.D))
        return LinearLaw(De=D[u_out][:, eps_in], Ac=A if q else None,
                         Bc=B[:, eps_in] if q else None, Cc=C[u_out] if q else None), ""
    return None, "the controller is known only by its functions (no LinearLaw)"


def _bound_vector(name, value, size, what, per):
    """`value` as ``size`` finite bounds ``>= 0`` (a number is broadcast)."""
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise TypeError(f"{name} must be a number or one per {per} ({size}), got {value!r}") \
            from None
    if arr.ndim > 1 or arr.size not in (1, size):
        raise ValueError(f"{name} must be a number or one per {per} ({size}), got "
                         f"{arr.size} values of shape {arr.shape}")
    arr = np.broadcast_to(arr.reshape(-1), (size,))
    for k, entry in enumerate(arr):
        if not np.isfinite(entry):
            raise ValueError(f"{name} must be finite, got {name}[{k}]={float(entry)!r}")
        if entry < 0:
            raise ValueError(f"{name} must be >= 0 (a bound on {what}), got "
                             f"{name}[{k}]={float(entry)!r}")
    return arr


def certified_input_bound(ctrl, phi, T, *, eps_bound, x_bound=None):
    """Bound on ``|u|`` implied by a certified ``|eps| <= N``.

    Parameters
    ----------
    ctrl : IO system
        A ctrlbounds controller (with ``ctrl.law``) or a ``ct.ss`` on eps.
    phi : Transform
        The corridor's transform (``phi.corridor`` bounds ``y``).
    T : float or array_like
        Horizon (or times): ``Y`` is the corridor's largest ``|bound|`` on
        20001 points of ``[0, T]`` (or on the given times).
    eps_bound : float, array_like or None
        ``N`` per channel from a certificate (e.g.
        :func:`ctrlbounds.lmi.theorem2_eps_bound`); None when no
        certificate bounds eps (then no bound follows).
    x_bound : float or array_like, optional
        A bound on ``|x_j|``, needed for a law that reads the state.

    Returns
    -------
    InputBound

    Raises
    ------
    TypeError
        If `eps_bound` or `x_bound` is not numbers.
    ValueError
        If `eps_bound` or a needed `x_bound` is negative, not finite, or
        has neither one entry nor one per channel (eps) or state (x).

    Examples
    --------
    Theorem 3's law ``u = K1 y + gamma K2 eps`` on a corridor ``(-1, 2)``
    with a certified ``|eps| <= 3``: ``|u| <= |K1| 2 + |K2| 3``.

    >>> import ctrlbounds as cb
    >>> ctrl = cb.output_feedback([[0.5]], [[-2.0]])
    >>> phi = cb.eps_transform(cb.Corridor(-1.0, 2.0))
    >>> cb.certified_input_bound(ctrl, phi, 5.0, eps_bound=3.0).value
    (7.0,)
    """
    law, why = _law_of(ctrl)
    if law is None:
        return InputBound(None, False, (), why)
    if eps_bound is None:
        return InputBound(None, False, (), (
            "no certificate bounds eps: for Theorems 2 and 4 use cb.lmi.theorem2_eps_bound "
            "(Theorem 4's phi of (6_60) needs n - 1 bounded derivatives of f, which a held "
            "noise does not have, ERRATA.md 17), for Theorem 3 a certified sub-corridor"))
    N = _bound_vector("eps_bound", eps_bound, law.De.shape[1], "|eps|", "eps channel")
    if law.Dx is not None and np.any(law.Dx) and x_bound is None:
        return InputBound(None, False, (), (
            "the law reads the plant state x (Dx != 0, e.g. Theorem 2's (2_6)): a certificate "
            "bounds eps, not x (the zero dynamics); pass x_bound"))
    times = np.linspace(0.0, float(T), 20001) if np.ndim(T) == 0 else np.asarray(T, float)
    corridor = phi.corridor
    Y = np.max(np.maximum(np.abs(corridor.lower(times)), np.abs(corridor.upper(times))), axis=1)
    gain = law_l1_gain(law)
    if not np.all(np.isfinite(gain)):
        return InputBound(None, False, (), "the controller's dynamics Ac are not Hurwitz: a "
                          "bounded eps does not bound u")
    total = gain @ N
    terms = [f"eps part: L1 gain {np.round(gain, 6).tolist()} x N {N.tolist()}"]
    if law.Dy is not None and np.any(law.Dy):
        total = total + np.abs(law.Dy) @ Y
        terms.append(f"y part: |Dy| x Y, Y = {np.round(Y, 6).tolist()}")
    if law.Dx is not None and np.any(law.Dx):
        X = _bound_vector("x_bound", x_bound, law.Dx.shape[1], "|x_j|", "plant state")
        total = total + np.abs(law.Dx) @ X
        terms.append(f"x part: |Dx| x x_bound {X.tolist()}")
    return InputBound(tuple(float(v) for v in total), True, tuple(terms), "")
