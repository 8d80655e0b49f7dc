"""The law's matrices in eps-coordinates, assembled in one place.

In exact eps-coordinates (:mod:`.loop`) the state is ``w = (z, eps, xi)``
with ``x = Wz z + Wy y`` and ``y = Phi(eps, t)``.  A
:class:`~ctrlbounds.models.law.LinearLaw` of (2_6), (4_2), (5_2) or (6_5),
``u = De eps + Dx x + Dy y + Cc xi``, ``xi' = Ac xi + Bc eps``, is then
linear in the columns ``c = [z; eps; xi; y]`` (and ``f``):

- :func:`state_rows`: ``x = X c``;
- :func:`control_rows`: ``u = U c``;
- :func:`law_state_rows`: ``xi' = Xi c``;
- :func:`fused_map`: for a plant of matrices ((2_4), (5_1), (6_2)),
  ``[M x'; xi'] = H [c; f] + [M G; 0] phi(x, t)`` with ``M = [N; L]``.

Every right-hand side that uses the law's matrices (the scalar loops of
:mod:`.loop`, the batched loop of the sweeps) and the outcomes that need
``u`` take them from here; a new law term changes this module.

Examples
--------
>>> import numpy as np
>>> from ctrlbounds.models.law import LinearLaw
>>> law = LinearLaw(De=np.array([[-2.0]]))          # u = -2 eps
>>> control_rows(law, np.zeros((1, 0)), np.ones((1, 1)), 0).tolist()
[[-2.0, 0.0]]
"""

from __future__ import annotations

import numpy as np

__all__ = ["state_rows", "control_rows", "law_state_rows", "fused_map"]


def _sizes(Wz, Wy, q):
    p, v = Wz.shape[1], Wy.shape[1]
    return p, v, p + v + q


def state_rows(Wz, Wy, q):
    """``X`` with ``x = X [z; eps; xi; y]``.

    ``[Wz, 0, 0, Wy]``, shape ``(n, p + v + q + v)``.
    """
    p, v, size = _sizes(Wz, Wy, q)
    X = np.zeros((Wz.shape[0], size + v))
    X[:, :p], X[:, size:] = Wz, Wy
    return X


def control_rows(law, Wz, Wy, q):
    """``U`` with ``u = U [z; eps; xi; y]``.

    Shape ``(m, p + v + q + v)``.

    ``u = (Dx Wz) z + De eps + Cc xi + (Dx Wy + Dy) y``, the law with
    ``x = Wz z + Wy y``.
    """
    p, v, size = _sizes(Wz, Wy, q)
    m = law.De.shape[0]
    U = np.zeros((m, size + v))
    U[:, p:p + v] = law.De
    if law.Dx is not None:
        U[:, :p] += law.Dx @ Wz
        U[:, size:] += law.Dx @ Wy
    if law.Dy is not None:
        U[:, size:] += law.Dy
    if law.Cc is not None:
        U[:, p + v:size] = law.Cc
    return U


def law_state_rows(law, Wz, Wy, q):
    """``Xi`` with ``xi' = Xi [z; eps; xi; y]``.

    ``[0, Bc, Ac, 0]``, shape ``(q, p + v + q + v)``.
    """
    p, v, size = _sizes(Wz, Wy, q)
    Xi = np.zeros((q, size + v))
    if q:
        Xi[:, p:p + v], Xi[:, p + v:size] = law.Bc, law.Ac
    return Xi


def fused_map(model, law, N, Wz, Wy):
    """The loop's matrices ``(H, MG)`` for matrix blocks.

    ``[M x'; xi'] = H [z; eps; xi; y; f] + [MG phi; 0]``, ``M = [N; L]``.

    For ``x' = A x + G phi(x, t) + B u + D f`` ((2_4), (5_1), (6_2)), with
    :func:`state_rows` and :func:`control_rows`: ``M x' = M (A X + B U) c
    + M D f + M G phi``; the controller's rows are :func:`law_state_rows`.
    ``MG`` is None for a plant without the sector term.
    """
    q = law.order
    X, U = state_rows(Wz, Wy, q), control_rows(law, Wz, Wy, q)
    M = np.vstack([N, model.L])
    D = model.D if model.D is not None else np.zeros((model.n, 0))
    plant = M @ np.hstack([model.A @ X + model.B @ U, D])
    xi = np.hstack([law_state_rows(law, Wz, Wy, q), np.zeros((q, D.shape[1]))])
    return np.vstack([plant, xi]), (None if model.G is None else M @ model.G)
