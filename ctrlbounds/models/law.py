"""The common form of the paper's three control laws.

Theorems 2, 3 and 4 all use a linear law of the measured signals and eps::

    xi' = Ac xi + Bc eps
    u   = Cc xi + Dx x + Dy y + De eps

- Theorem 2, (2_6): ``Dx = -(LB)^-1 L A``, ``De = -(LB)^-1 K``, no state;
- Theorem 3, (5_2): ``Dy = K1``, ``De = gamma K2``, no state;
- Theorem 4, (6_5): ``(Ac, Bc, Cc, De)`` a realization of the filter.

Every controller block carries its :class:`LinearLaw` as ``ctrl.law``; the
fused simulator evaluates the law directly instead of going through
``ct.interconnect``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["LinearLaw"]


@dataclass(frozen=True, eq=False)
class LinearLaw:
    """``xi' = Ac xi + Bc eps``, ``u = Cc xi + Dx x + Dy y + De eps``.

    Matrices that a law does not use are ``None`` (``Dx`` for an output
    feedback, ``Dy`` for a state feedback, the ``c`` matrices for static
    laws).
    """

    De: np.ndarray
    Dx: np.ndarray = None
    Dy: np.ndarray = None
    Ac: np.ndarray = None
    Bc: np.ndarray = None
    Cc: np.ndarray = None

    @property
    def m(self):
        """Number of control inputs."""
        return self.De.shape[0]

    @property
    def order(self):
        """Number of controller states."""
        return 0 if self.Ac is None else self.Ac.shape[0]

    def control(self, x, y, eps, xi):
        """``u`` for state `x`, output `y`, `eps` and controller state `xi`."""
        u = self.De @ eps
        if self.Dx is not None:
            u = u + self.Dx @ x
        if self.Dy is not None:
            u = u + self.Dy @ y
        if self.Cc is not None:
            u = u + self.Cc @ xi
        return u

    def state_derivative(self, xi, eps):
        """``xi'``; an empty vector for static laws."""
        if self.Ac is None:
            return np.zeros(0)
        return self.Ac @ xi + self.Bc @ eps

    def check_sizes(self, n, m, v):
        """Raise ``ValueError`` unless the law fits a plant with n states, m inputs, v outputs."""
        if self.m != m:
            raise ValueError(f"the controller has {self.m} outputs u but the plant has {m} inputs")
        if self.De.shape[1] != v:
            raise ValueError(f"the controller takes {self.De.shape[1]} eps channels but the corridor has {v}")
        if self.Dx is not None and self.Dx.shape[1] != n:
            raise ValueError(f"the controller reads {self.Dx.shape[1]} states but the plant has {n}")
        if self.Dy is not None and self.Dy.shape[1] != v:
            raise ValueError(f"the controller reads {self.Dy.shape[1]} outputs but the plant has {v}")
