"""Plants no gain can certify: a zero of the sector class with ``Re z >= -alpha/2``.

Proposition.  Let (5_Th2) hold at one theta with a block-diagonal
``P = diag(P1, P2)`` (the structure under which ``T1, T2`` can be searched,
:mod:`~ctrlbounds.lmi.theorem3`), for any ``K1, K2, T1, T2``.  Then every
invariant zero ``z`` of ``(A + G Delta, B, L)``, for every ``Delta`` with
``||Delta|| <= C``, has ``Re z < -alpha/2``.

Proof.  The principal block of (5_Th2) on ``(x_e, phi)`` gives
``Psi11 + P G_e G_e' P <= 0`` (Schur complement of ``-I_k``).  With
``2 x' P G_e Delta E x <= |G_e' P x|^2 + C^2 |E x|^2`` this gives
``A_D' P + P A_D + alpha P <= 0`` for ``A_D = A_e + G_e Delta E``, which is
the ``A_e`` of (5_4) built from the plant ``A + G Delta``.  Let ``z`` be a
zero of ``(A + G Delta, B, L)``: ``(A + G Delta - z I) w + B g = 0``,
``L w = 0``, ``w != 0``.  If ``g = K2 e`` for some ``e``, then ``x_e = (w, e)``
has ``A_D x_e = (z w, 0)``: the first row is ``(A + G Delta) w + B g``
(``L w = 0`` removes ``K1``, ``T1``), the second ``Theta L (z w) = 0``.  With
``P`` block-diagonal, ``x_e^H (A_D' P + P A_D + alpha P) x_e =
(2 Re z + alpha) w^H P1 w + alpha e^H P2 e``, which is ``> 0`` when
``Re z >= -alpha/2``.  If no such ``e`` exists, ``K2`` is singular and
``x_e = (0, e)``, ``K2 e = 0``, gives ``alpha e^H P2 e > 0``.  QED.

So a box whose plants, with the nonlinearity replaced by any linear
``Delta x`` of the sector ``|phi| <= C |x|``, include one with such a zero
cannot be certified by any gains of (5_2) with the synthesis' ``P``: one
``(point, Delta, z)`` is a proof, checkable in numpy.  With ``Delta = 0`` it
is the plain non-minimum-phase case, where moreover no law of any kind keeps
``x`` bounded while ``y`` stays in the corridor: the zero dynamics
``(Pi x)' = Pi A Pi x + Pi A B (LB)^-1 y + Pi G phi + Pi D f``,
``Pi = I - B (LB)^-1 L``, do not depend on ``u``.

The zeros are the eigenvalues of ``Z(Delta) = W' Pi (A + G Delta) W``
(``W`` an orthonormal basis of ``ker L``, :mod:`~ctrlbounds.lmi.zero_dynamics`),
affine in ``Delta``.  :func:`worst_zero` looks for the ``Delta`` that moves
the rightmost zero furthest right: rank-one steps along its first-order
derivative ``l' W' Pi G Delta W r`` (exact in one step when ``n - v = 1``,
as in Example 6); what it finds is a witness, never an upper bound.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

import numpy as np
import scipy.linalg

from .._validation import frozen_array

__all__ = ["Witness", "worst_zero"]

_STEPS = 20


@dataclass(frozen=True, eq=False)
class Witness:
    """A plant of the sector class and its rightmost zero (frozen).

    Attributes
    ----------
    point : dict
        The parameter point of the box.
    delta : ndarray
        ``(k, n)``, ``||delta||_2 <= C``: the nonlinearity replaced by
        ``phi = delta x`` (zero for a linear plant).
    zero : complex
        The rightmost zero of ``(A + G delta, B, L)``.
    zero_plain : complex
        The rightmost zero of ``(A, B, L)`` itself (``delta = 0``).

    Examples
    --------
    ``x1' = -x1 + x2 + g sin(x1)``, ``x2' = u``, ``y = x2``: the zero ``-1``
    moves to ``-1 + |g|`` in the sector class (``phi = x1`` is in it):

    >>> from ctrlbounds.lmi.witness import worst_zero
    >>> plant = cb.sector_plant([[-1.0, 1.0], [0.0, 0.0]], [[0.0], [1.0]], [[0.0, 1.0]],
    ...                         G=[[1.5], [0.0]], nonlinearity=lambda x, t: np.sin(x[:1]))
    >>> w = worst_zero(plant.model, {"g": 1.5})
    >>> round(w.zero_plain.real, 6), round(w.zero.real, 6)
    (-1.0, 0.5)
    """

    point: dict
    delta: np.ndarray
    zero: complex
    zero_plain: complex

    def __post_init__(self):
        object.__setattr__(self, "delta", frozen_array(self.delta))
        object.__setattr__(self, "point", dict(self.point))

    def describe(self):
        """In words: where, which zero, with or without the nonlinearity."""
        where = ", ".join(f"{k}={v:.6g}" if isinstance(v, float) else f"{k}={v!r}"
                          for k, v in self.point.items())
        text = f"at {{{where}}} the plant's zero is {_fmt(self.zero_plain)}"
        if abs(self.zero - self.zero_plain) > 1e-12:
            text += (f", and with phi = Delta x (||Delta|| = {np.linalg.norm(self.delta, 2):.4g}, "
                     f"in the sector) it is {_fmt(self.zero)}")
        return text


def _fmt(z):
    z = complex(z)
    return f"{z.real:.6g}" if abs(z.imag) < 1e-12 else f"{z.real:.6g}{z.imag:+.6g}j"


def _zero_dynamics(model):
    """``(Z0, H, W)``: ``Z(Delta) = Z0 + H Delta W``, or None if ``L B`` is not invertible."""
    A, B, L = model.A, model.B, model.L
    LB = L @ B
    if LB.shape[0] != LB.shape[1] or np.linalg.matrix_rank(LB) < LB.shape[0]:
        return None
    Pi = np.eye(model.n) - B @ np.linalg.solve(LB, L)
    W = scipy.linalg.null_space(L)
    G = model.G if model.G is not None else np.zeros((model.n, 0))
    return W.T @ Pi @ A @ W, W.T @ Pi @ G, W


def _rightmost(M):
    eigs, left, right = scipy.linalg.eig(M, left=True, right=True)
    j = int(np.argmax(eigs.real))
    return eigs[j], left[:, j], right[:, j]


def worst_zero(model, point):
    """The rightmost zero over the sector class at one plant, or None.

    Parameters
    ----------
    model : PlantModel
    point : dict
        Its parameter point (kept in the answer).

    Returns
    -------
    Witness or None
        None when ``L B`` is not square and invertible or ``n = v`` (no
        zero dynamics).
    """
    parts = _zero_dynamics(model)
    if parts is None or parts[2].shape[1] == 0:
        return None
    Z0, H, W = parts
    C = float(model.sector)
    k = H.shape[1]
    plain = _rightmost(Z0)[0]
    best, best_delta = plain, np.zeros((k, model.n))
    delta = best_delta
    for _ in range(_STEPS if k and C > 0 else 0):
        _, left, right = _rightmost(Z0 + H @ delta @ W)
        # d lambda = l^H (H dDelta W) r / (l^H r): the rank-one real step along it
        u = np.real(H.T @ np.conj(left) / np.vdot(left, right))
        v = np.real(W @ right)
        if np.linalg.norm(u) == 0 or np.linalg.norm(v) == 0:
            break
        delta = C * np.outer(u, v) / (np.linalg.norm(u) * np.linalg.norm(v))
        zero = _rightmost(Z0 + H @ delta @ W)[0]
        if zero.real <= best.real + 1e-12:
            break
        best, best_delta = zero, delta
    return Witness(point, best_delta, complex(best), complex(plain))


def worst_over(models, points) -> Optional[Witness]:
    """The witness with the rightmost zero over several plants (None if none has zeros)."""
    found = [w for w in (worst_zero(m, p) for m, p in zip(models, points)) if w is not None]
    return max(found, key=lambda w: w.zero.real) if found else None
