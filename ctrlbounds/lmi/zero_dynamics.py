"""Theorem 2's second condition: a T with ``(I - B (LB)^-1 L) A - T L`` Hurwitz.

The matrix is the one of (2_8) and Remark 2; Theorem 2 itself prints
``(I - (LB)^-1 B L) A - T L``, which is dimensionally wrong (ERRATA.md 5).

Why T exists exactly for minimum-phase plants.  Write
``A0 = (I - B (LB)^-1 L) A`` (``LB`` square and invertible).  Then
``L A0 = (L - L) A = 0``: the rows of ``L`` are left eigenvectors of ``A0``
for the eigenvalue 0.  In the coordinates ``x = B xi + W eta``, with
``xi = (LB)^-1 L x`` and ``W`` an orthonormal basis of ``ker L``, and with
``T = B Tb + W Tw``,

    A0 - T L  ~  [[ -Tb LB,            0 ],
                  [ W' A0 B - Tw LB,   Z ]],       Z = W' A0 W,

block-triangular.  ``T`` moves the ``v`` eigenvalues ``eig(-Tb LB)`` at will
and cannot touch ``eig(Z)``: these are the zero dynamics of ``(A, B, L)``
(the invariant zeros, for LB invertible).  Hence a Hurwitz ``A0 - T L``
exists iff ``Z`` is Hurwitz, i.e. the plant is minimum phase; then
``T = rate B (LB)^-1`` gives the spectrum ``{-rate} U eig(Z)``.

Example 5 (ERRATA.md 7): ``A0 - T L`` is Hurwitz iff ``T1/2 + T2 > 0`` and
``T1 + 2 T2 > -1/2``, and the zero dynamics are ``Z = -1/2``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

import numpy as np
import scipy.linalg

from .._validation import as_matrix, as_positive, frozen_array
from ._inputs import plant_model


__all__ = ["ZeroDynamicsGain", "zero_dynamics_gain"]


@dataclass(frozen=True, eq=False)
class ZeroDynamicsGain:
    """Answer of :func:`zero_dynamics_gain` (frozen).

    Attributes
    ----------
    exists : bool
        True if ``T`` makes ``(I - B (LB)^-1 L) A - T L`` Hurwitz.
    T : ndarray or None
        ``(n, v)``: the given T, or the one found; None if none exists.
    matrix : ndarray or None
        ``(I - B (LB)^-1 L) A - T L`` for that T.
    eigenvalues : ndarray or None
        Its eigenvalues.
    zeros : ndarray
        The zero dynamics ``eig(Z)`` (fixed by the plant, unmovable by T).
    reason : str
        Why T exists or not, in words.

    Examples
    --------
    Example 5's plant (2_4): the zero dynamics are at -1/2, T moves the other eigenvalue:

    >>> plant = cb.linear_plant([[0, 1], [1, 2]], [[0], [1]], [[1, 2]], D=[[1], [1]])
    >>> gain = cb.lmi.zero_dynamics_gain(plant)
    >>> gain.exists, gain.zeros, np.sort(gain.eigenvalues)
    (True, array([-0.5]), array([-1. , -0.5]))
    """

    exists: bool
    T: Optional[np.ndarray]
    matrix: Optional[np.ndarray]
    eigenvalues: Optional[np.ndarray]
    zeros: np.ndarray
    reason: str

    def __post_init__(self):
        for name in ("T", "matrix", "eigenvalues", "zeros"):
            object.__setattr__(self, name, frozen_array(getattr(self, name), dtype=None))


def zero_dynamics_gain(plant, *, T=None, rate=1.0):
    """Theorem 2's T with ``(I - B (LB)^-1 L) A - T L`` Hurwitz.

    Or the reason why none exists.

    Parameters
    ----------
    plant : PlantModel or plant with ``.model``
        The plant (2_4) (``m = v``, ``LB`` invertible; the theorem has
        ``m = v = 1``).
    T : (n, v) array_like, optional
        Check this T instead of constructing one.
    rate : float, optional
        The constructed ``T = rate B (LB)^-1`` places the ``v`` movable
        eigenvalues at ``-rate`` (default 1).

    Returns
    -------
    ZeroDynamicsGain

    Raises
    ------
    ValueError
        If ``LB`` is not square (``m != v``), for bad shapes of `T`, or
        ``rate <= 0``.

    Notes
    -----
    See the module docstring for the proof: the ``n - v`` zero-dynamics
    eigenvalues of ``A0 = (I - B (LB)^-1 L) A`` on ``ker L`` cannot be
    moved by ``T`` (``L A0 = 0``), so T exists iff they are all in the open
    left half plane.  A singular ``LB`` (relative degree > 1) is reported
    with ``exists=False``: Theorem 2 does not apply, Theorem 4 does.

    Examples
    --------
    Example 5, eq. (2_10):

    >>> from ctrlbounds.lmi import zero_dynamics_gain
    >>> ex5 = cb.linear_plant([[0, 1], [1, 2]], [[0], [1]], [[1, 2]], D=[[1], [1]])
    >>> zd = zero_dynamics_gain(ex5)
    >>> zd.exists, zd.zeros.real.round(6).tolist()
    (True, [-0.5])
    """
    model = plant_model(plant)
    A, B, L = model.A, model.B, model.L
    n, m, v = model.n, model.m, model.v
    rate = as_positive("rate", rate)
    if T is not None:
        T = as_matrix("T", T, (n, v))
    if m != v:
        raise ValueError(
            f"(LB)^-1 needs a square LB: the plant has m={m} inputs and v={v} outputs"
        )
    LB = L @ B
    if np.linalg.matrix_rank(LB) < v:
        return ZeroDynamicsGain(
            False, None, None, None, np.zeros(0, dtype=complex),
            f"LB = {LB.tolist()} is singular (relative degree > 1): (I - B (LB)^-1 L) A "
            "is undefined and Theorem 2 does not apply (use Theorem 4, section 6)",
        )
    LBinv = np.linalg.inv(LB)
    A0 = (np.eye(n) - B @ LBinv @ L) @ A
    W = scipy.linalg.null_space(L)
    zeros = np.linalg.eigvals(W.T @ A0 @ W) if W.shape[1] else np.zeros(0, dtype=complex)
    unstable = zeros[zeros.real >= 0]
    if T is None and unstable.size:
        return ZeroDynamicsGain(
            False, None, None, None, zeros,
            f"no T exists: the zero dynamics of (A, B, L) have eigenvalue(s) "
            f"{np.round(unstable, 6).tolist()} with Re >= 0 (non-minimum-phase plant). "
            "They are eigenvalues of (I - B (LB)^-1 L) A on ker L, and since "
            "L (I - B (LB)^-1 L) A = 0 they are unobservable through L: no T L moves them",
        )
    if T is None:
        T = rate * B @ LBinv
        how = f"T = {rate:g} B (LB)^-1 puts the {v} movable eigenvalue(s) at {-rate:g}"
    else:
        how = "T as given"
    matrix = A0 - T @ L
    eigs = np.linalg.eigvals(matrix)
    exists = bool(np.all(eigs.real < 0))
    if exists:
        reason = (f"Hurwitz: {how}; zero dynamics {np.round(zeros, 6).tolist()} "
                  f"(fixed), max Re eig = {eigs.real.max():.6g}")
    elif unstable.size:
        reason = (f"not Hurwitz, and no T can make it so: the zero dynamics "
                  f"{np.round(unstable, 6).tolist()} have Re >= 0 (non-minimum-phase plant)")
    else:
        reason = (f"this T is not Hurwitz (max Re eig = {eigs.real.max():.6g}), but another "
                  f"exists: the zero dynamics {np.round(zeros, 6).tolist()} are stable")
    return ZeroDynamicsGain(exists, T, matrix, eigs, zeros, reason)
