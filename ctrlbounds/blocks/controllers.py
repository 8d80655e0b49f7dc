"""Static controllers of Theorems 2 and 3 as python-control IO systems.

- :func:`state_feedback`, Theorem 2, (2_6): ``u = -(LB)^-1 (L A x + K eps)``;
- :func:`output_feedback`, Theorem 3, (5_2): ``u = K1 y + gamma K2 eps``.

The dynamic controller of Theorem 4 is in
:mod:`ctrlbounds.blocks.relative_degree`.
"""

from __future__ import annotations

import control as ct
import numpy as np

from .._validation import as_finite_scalar, as_matrix
from ..models.law import LinearLaw

__all__ = ["state_feedback", "output_feedback"]


def _labels(prefix, size):
    return [f"{prefix}[{i}]" for i in range(size)]


def _static_block(law, inputs, name, split):
    """IO system ``u = law(inputs)``; `split` maps the input vector to (x, y, eps)."""

    def outfcn(t, x, u_in, params):
        x_meas, y, eps = split(u_in)
        return law.control(x_meas, y, eps, None)

    sys = ct.nlsys(None, outfcn, name=name, inputs=inputs, outputs=_labels("u", law.m))
    sys.law = law
    return sys


def _gain(name, K, v):
    """Scalar or (v, v) gain matrix."""
    if np.ndim(K) == 0:
        return as_finite_scalar(name, K) * np.eye(v)
    return as_matrix(name, K, (v, v))


def state_feedback(A, B, L, K, *, name="ctrl"):
    """Theorem 2's state feedback ``u = -(LB)^-1 [LAx + K eps]``.

    This is the law (2_6) of the paper.

    With it the eps-dynamics become (2_8a):
    ``eps' = (dPhi/deps)^-1 (-K eps + L D f - dPhi/dt)``.

    Parameters
    ----------
    A : (n, n) array_like
    B : (n, m) array_like
    L : (v, n) array_like
        ``L B`` must be square (``m = v``) and invertible.  For SISO plants
        this is the paper's Theorem 2; square MIMO is a generalisation.
    K : float or (v, v) array_like
        Gain; Theorem 2 asks ``K > 0`` (LMI_Th02 holds for ``alpha < K``).
    name : str

    Returns
    -------
    control.NonlinearIOSystem
        Inputs ``x[0..n-1], eps[0..v-1]``; outputs ``u[0..m-1]``; attribute
        ``law`` (:class:`~ctrlbounds.models.law.LinearLaw`).

    Raises
    ------
    ValueError
        If ``L B`` is not square or is singular (relative degree above one:
        use :func:`~ctrlbounds.relative_degree_feedback`).

    Examples
    --------
    Example 5's law, ``u = -(LB)^-1 (L A x + K eps)`` with ``LB = 2``, ``LA = [2, 5]``:

    >>> A, B, L = [[0, 1], [1, 2]], [[0], [1]], [[1, 2]]
    >>> ctrl = cb.state_feedback(A, B, L, K=1.0)
    >>> ctrl.input_labels
    ['x[0]', 'x[1]', 'eps[0]']
    >>> ctrl.output(0.0, [], [2.0, 1.0, 1.0])     # -(2*2 + 5*1 + 1*1) / 2
    array([-5.])
    """
    A = as_matrix("A", A)
    n = A.shape[0]
    if A.shape != (n, n):
        raise ValueError(f"A must be square, got shape {A.shape[0]}x{A.shape[1]}")
    B = as_matrix("B", B, (n, None))
    L = as_matrix("L", L, (None, n))
    m, v = B.shape[1], L.shape[0]
    LB = L @ B
    if m != v:
        raise ValueError(f"L B must be square for (2_6), got shape {v}x{m} (m = {m} inputs, v = {v} outputs)")
    if np.linalg.cond(LB) > 1e12:
        raise ValueError(
            f"L B = {LB.tolist()} is singular: the plant has relative degree above one, so "
            "(2_6) cannot be used; use cb.relative_degree_feedback (Theorem 4) instead"
        )
    K = _gain("K", K, v)
    LB_inv = np.linalg.inv(LB)
    law = LinearLaw(De=-LB_inv @ K, Dx=-LB_inv @ L @ A)
    return _static_block(
        law, _labels("x", n) + _labels("eps", v), name,
        lambda w: (w[:n], None, w[n:]),
    )


def output_feedback(K1, K2, gamma=1.0, *, name="ctrl"):
    """Theorem 3's output feedback (5_2): ``u = K1 y + gamma K2 eps``.

    The law does not depend on the plant's parameters.  `gamma` is the gain
    study of Example 6 (``gamma = 1, 10, 100``).

    Parameters
    ----------
    K1, K2 : (m, v) array_like
    gamma : float, optional
    name : str

    Returns
    -------
    control.NonlinearIOSystem
        Inputs ``y[0..v-1], eps[0..v-1]``; outputs ``u[0..m-1]``; attribute ``law``.

    Examples
    --------
    >>> ctrl = cb.output_feedback([[0.0]], [[-2.0]], gamma=10.0)
    >>> ctrl.input_labels, ctrl.output_labels
    (['y[0]', 'eps[0]'], ['u[0]'])
    >>> ctrl.output(0.0, [], [0.3, 0.5])        # u = K1 y + gamma K2 eps
    array([-10.])
    """
    K1 = as_matrix("K1", K1)
    m, v = K1.shape
    K2 = as_matrix("K2", K2, (m, v))
    gamma = as_finite_scalar("gamma", gamma)
    law = LinearLaw(De=gamma * K2, Dy=K1)
    return _static_block(
        law, _labels("y", v) + _labels("eps", v), name,
        lambda w: (None, w[:v], w[v:]),
    )
