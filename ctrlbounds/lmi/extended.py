"""The extended system (5_4)-(5_5) of Theorem 3 at one value of theta.

With the control law (5_2) ``u = K1 y + K2 eps`` and ``y = L x = Phi``,
the plant (5_1) and the error dynamics (2_3) become (5_3); adding the zero
terms ``T1 (L x - Phi)`` and ``T2 (L x - Phi)`` and writing
``Theta = diag(theta)``, ``theta_i = (dPhi_i/deps_i)^-1``, gives (5_5)::

    x_e' = A_e x_e + G_e phi(x, t) + D_e f_e,   x_e = col(x, eps),
    f_e = col(f, dPhi/dt, Phi)                  (l + 2 v entries, ERRATA.md 13)

    A_e = [[A + B K1 L + s T1 L,           B K2        ],
           [Theta (L A + L B K1 L + s T2 L), Theta L B K2]]
    G_e = [[G], [Theta L G]]
    D_e = [[D,           0,      -s T1        ],
           [Theta L D,  -Theta,  -s Theta T2  ]]

Sign convention (ERRATA.md 9).  The paper's (5_3) has ``s = +1``
(``+T1 L x - T1 Phi``); its (2_8) has the opposite sign, ``s = -1``
(``-T L x + T Phi``).  Both add zero because ``L x = Phi``; they are the same
family of inequalities with ``T -> -T``.  This package defaults to
``convention="(2_8)"``: with the paper's printed, positive T1 (transposed,
ERRATA.md 8) and T2 of Example 6 it is the one for which ``A_e`` is Hurwitz
(with ``"(5_3)"``, ``A_e`` has an eigenvalue ``+10.23`` at the smallest
theta; with ``T1 = T2 = 0`` it has ``v`` zero eigenvalues, because the
second block row of ``A_e`` is then ``Theta L`` times the first).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ._inputs import analysis_matrices, law_inputs, theta_points

__all__ = ["ExtendedSystem", "extended_matrices"]


@dataclass(frozen=True, eq=False)
class ExtendedSystem:
    """``A_e, G_e, D_e`` of (5_4) and ``E = [I 0]`` at one theta.

    Frozen.

    Attributes
    ----------
    A_e : (n+v, n+v) ndarray
    G_e : (n+v, k) ndarray
    D_e : (n+v, l+2v) ndarray
    E : (n, n+v) ndarray
        ``E = [I 0]`` of (5_Th2), so that ``x = E x_e``.
    theta : (v,) ndarray
    sector : float
        ``C`` of ``|phi(x, t)| <= C |x|`` (the model's ``sector``).

    Examples
    --------
    >>> plant = cb.linear_plant([[-1.0]], [[1.0]], [[1.0]])      # x' = -x + u, y = x
    >>> ext = cb.lmi.extended_matrices(plant, 0.0, -1.0, 0.0, -1.0, [2.0])
    >>> ext.E, ext.A_e.shape, ext.theta
    (array([[1., 0.]]), (2, 2), array([2.]))
    """

    A_e: np.ndarray
    G_e: np.ndarray
    D_e: np.ndarray
    E: np.ndarray
    theta: np.ndarray
    sector: float

    def __post_init__(self):
        for name in ("A_e", "G_e", "D_e", "E", "theta"):
            arr = np.array(getattr(self, name), dtype=float)
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)

    @property
    def eigenvalues(self):
        """Eigenvalues of ``A_e``."""
        return np.linalg.eigvals(self.A_e)


def _blocks(model, K1, K2, T1, T2, theta, sign):
    A, B, L, D = model.A, model.B, model.L, model.D
    n, v = model.n, model.v
    G = model.G if model.G is not None else np.zeros((n, 0))
    Th = np.diag(theta)
    A_e = np.block([
        [A + B @ K1 @ L + sign * T1 @ L, B @ K2],
        [Th @ (L @ A + L @ B @ K1 @ L + sign * T2 @ L), Th @ L @ B @ K2],
    ])
    G_e = np.vstack([G, Th @ L @ G])
    D_e = np.block([
        [D, np.zeros((n, v)), -sign * T1],
        [Th @ L @ D, -Th, -sign * Th @ T2],
    ])
    E = np.hstack([np.eye(n), np.zeros((n, v))])
    return ExtendedSystem(A_e, G_e, D_e, E, np.asarray(theta, float), model.sector)


def extended_matrices(plant, K1, K2, T1, T2, theta, *, convention="(2_8)"):
    """Matrices ``A_e, G_e, D_e`` of the extended system (5_4).

    At one theta point.

    Parameters
    ----------
    plant : PlantModel or plant with ``.model``
        The plant (5_1).
    K1, K2 : (m, v) array_like
        Gains of the control law (5_2).
    T1 : (n, v) array_like
        Free analysis matrix of (5_3) (not a controller gain; the paper
        prints its transpose, ERRATA.md 8).
    T2 : (v, v) array_like
        Free analysis matrix of (5_3).
    theta : (v,) array_like
        ``theta_i = (dPhi_i/deps_i)^-1 > 0``.
    convention : {"(2_8)", "(5_3)"}
        Sign of T1, T2, see the module docstring (ERRATA.md 9).

    Returns
    -------
    ExtendedSystem

    Examples
    --------
    A one-state plant with ``T2 = a + LBK1`` makes ``A_e`` triangular:

    >>> from ctrlbounds.lmi import extended_matrices
    >>> pm = cb.linear_plant([[-1.0]], [[1.0]], [[1.0]])
    >>> ext = extended_matrices(pm, 0.0, -1.0, 0.0, -1.0, [2.0])
    >>> ext.A_e.tolist()
    [[-1.0, -1.0], [0.0, -2.0]]
    """
    model, sign, K1, K2 = law_inputs(plant, K1, K2, convention)
    T1, T2 = analysis_matrices(model, T1, T2)
    pts = theta_points(model, theta)
    if pts.shape[0] != 1:
        raise ValueError(
            f"theta must be one point of shape ({model.v},), got {pts.shape[0]} points"
        )
    return _blocks(model, K1, K2, T1, T2, pts[0], sign)
