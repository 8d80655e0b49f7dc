"""The matrices of the paper's plants, validated once.

A :class:`PlantModel` holds the data of the plants (2_4), (5_1) and (6_2)::

    x' = A x + G phi(x, t) + B u + D f,     y = L x,

with ``|phi(x, t)| <= C |x|`` (the sector bound of (5_1)).  The IO-system
factories of :mod:`ctrlbounds.blocks.plants` attach one to the systems they
build (``plant.model``), so that the controllers, the certificates of
:mod:`ctrlbounds.lmi` and the fused simulator read the same numbers.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable, Optional

import numpy as np

from .._validation import as_finite_scalar, as_matrix

__all__ = ["PlantModel"]


@dataclass(frozen=True, eq=False)
class PlantModel:
    """Validated matrices of ``x' = A x + G phi(x, t) + B u + D f, y = L x``.

    Parameters
    ----------
    A : (n, n) array_like
    B : (n, m) array_like
    L : (v, n) array_like
        Output matrix (the paper writes ``y = L x``).
    D : (n, l) array_like, optional
        Disturbance matrix; ``None`` means a plant without disturbance
        input (``l = 0``).
    G : (n, k) array_like, optional
        Gain of the sector nonlinearity of (5_1); ``None`` for linear plants.
    nonlinearity : callable, optional
        ``nonlinearity(x, t) -> (k,)`` array; required when `G` is given.
    sector : float, optional
        The constant ``C`` of ``|phi(x, t)| <= C |x|`` in (5_1); defaults to
        1 (the value for ``phi = sin`` componentwise, ERRATA.md 10).
    """

    A: np.ndarray
    B: np.ndarray
    L: np.ndarray
    D: np.ndarray
    G: Optional[np.ndarray] = None
    nonlinearity: Optional[Callable] = field(default=None, repr=False)
    sector: float = 1.0

    def __post_init__(self):
        A = as_matrix("A", self.A)
        n = A.shape[0]
        if A.shape != (n, n):
            raise ValueError(f"A must be square, got shape {A.shape[0]}x{A.shape[1]}")
        B = as_matrix("B", self.B, (n, None))
        L = as_matrix("L", self.L, (None, n))
        D = np.zeros((n, 0)) if self.D is None else as_matrix("D", self.D, (n, None))
        if np.linalg.matrix_rank(L) < L.shape[0]:
            raise ValueError(
                f"L must have full row rank {L.shape[0]} (independent outputs), "
                f"got rank {np.linalg.matrix_rank(L)}"
            )
        G = self.G
        if G is not None:
            G = as_matrix("G", G, (n, None))
            if not callable(self.nonlinearity):
                raise TypeError(
                    f"nonlinearity must be a callable phi(x, t) when G is given, "
                    f"got {self.nonlinearity!r}"
                )
        elif self.nonlinearity is not None:
            raise ValueError("nonlinearity was given without its gain matrix G")
        sector = as_finite_scalar("sector", self.sector)
        if sector <= 0:
            raise ValueError(f"sector must be > 0 (the constant C of the sector bound (5_1)), "
                             f"got sector={sector!r}")
        for name, value in (("A", A), ("B", B), ("L", L), ("D", D), ("G", G)):
            if value is not None:
                value.setflags(write=False)
            object.__setattr__(self, name, value)
        object.__setattr__(self, "sector", sector)

    @property
    def n(self):
        """Number of states."""
        return self.A.shape[0]

    @property
    def m(self):
        """Number of control inputs."""
        return self.B.shape[1]

    @property
    def v(self):
        """Number of outputs (corridor channels)."""
        return self.L.shape[0]

    @property
    def l(self):  # noqa: E743 - the paper's name for the disturbance size
        """Number of disturbance inputs."""
        return self.D.shape[1]

    @property
    def k(self):
        """Number of nonlinearity channels (0 for a linear plant)."""
        return 0 if self.G is None else self.G.shape[1]

    def phi(self, x, t):
        """Evaluate the sector nonlinearity, ``(k,)``; zeros if linear."""
        if self.G is None:
            return np.zeros(0)
        return np.asarray(self.nonlinearity(x, t), dtype=float).reshape(self.k)

    def rhs(self, x, u, f, t):
        """State derivative ``A x + G phi(x, t) + B u + D f``."""
        dx = self.A @ x + self.B @ u
        if self.l:
            dx = dx + self.D @ f
        if self.G is not None:
            dx = dx + self.G @ self.phi(x, t)
        return dx

    def replace(self, **changes):
        """Return a copy with some matrices replaced (validated again)."""
        data = dict(A=self.A, B=self.B, L=self.L, D=self.D, G=self.G,
                    nonlinearity=self.nonlinearity, sector=self.sector)
        unknown = set(changes) - set(data)
        if unknown:
            raise TypeError(f"replace() got unexpected field(s): {', '.join(sorted(unknown))}")
        data.update(changes)
        return PlantModel(**data)
