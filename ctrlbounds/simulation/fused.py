"""The closed loop as one right-hand side in eps-coordinates.

For a plant ``x' = A x + G phi(x, t) + B u + D f, y = L x`` the simulator
does not integrate ``x`` and recompute ``eps = Phi^-1(L x, t)``: near a
bound ``L x`` rounds onto the bound (or past it) and the inverse fails.  It
integrates the paper's extended system instead, with ``y`` replaced by
``Phi(eps, t)`` ((2_3) with (2_8), (5_3), (6_4)).

Coordinates.  Let the rows of ``N`` be an orthonormal basis of the null
space of ``L`` (``n - v`` of them), so that ``M = [N; L]`` is invertible and
``x = M^-1 [z; y] = Wz z + Wy y``.  The state is ``w = (z, eps, xi)`` with
``xi`` the controller state, and

    y    = Phi(eps, t)
    x    = Wz z + Wy y
    u    = Cc xi + Dx x + Dy y + De eps                   (the law)
    x'   = A x + G phi(x, t) + B u + D f                  (2_4), (5_1), (6_2)
    z'   = N x'
    eps' = (dPhi/deps)^-1 (L x' - dPhi/dt)                (2_3)
    xi'  = Ac xi + Bc eps

This is an exact change of coordinates (no constraint to drift), ``y``
stays strictly inside the corridor by construction, and a corridor exit
shows up as ``|eps|`` growing without bound in finite time, which the
simulator catches as an event.
"""

from __future__ import annotations

import functools

import numpy as np
import scipy.linalg

__all__ = ["FusedLoop"]


@functools.lru_cache(maxsize=128)
def _output_coordinates(shape, data):
    """``(N, Wz, Wy)`` of an output matrix ``L`` (given as shape and bytes, to be hashable).

    ``N`` is an orthonormal basis of the null space of ``L`` (rows), and
    ``[Wz, Wy] = [N; L]^-1``.  Cached: the cases of a sweep share ``L``.
    """
    L = np.frombuffer(data, dtype=float).reshape(shape)
    n, v = shape[1], shape[0]
    N = scipy.linalg.null_space(L).T.reshape(n - v, n)
    W = np.linalg.inv(np.vstack([N, L]))
    arrays = N, W[:, : n - v], W[:, n - v:]
    for a in arrays:
        a.setflags(write=False)
    return arrays


class FusedLoop:
    """Fused right-hand side of a closed loop of known blocks.

    Parameters
    ----------
    spec : ClosedLoopSpec
        From ``clsys.spec``; ``spec.fusable`` must be True.
    """

    def __init__(self, spec):
        self.model, self.phi, self.law = spec.model, spec.transform, spec.law
        model = self.model
        self.n, self.v, self.q = model.n, model.v, self.law.order
        self.N, self.Wz, self.Wy = _output_coordinates(model.L.shape, model.L.tobytes())
        self.nz = self.n - self.v
        self.size = self.nz + self.v + self.q

    @functools.cached_property
    def evaluate(self):
        """The transform compiled for one ``(v,)`` eps and one float t (``phi.compile()``)."""
        return self.phi.compile()

    # -- coordinates --------------------------------------------------------
    def initial_state(self, x0, xi0, t0):
        """``w0 = (N x0, Phi^-1(L x0, t0), xi0)``; `x0` must be inside (checked by the caller)."""
        eps0 = self.phi.inverse(self.model.L @ x0, t0)
        return np.concatenate([self.N @ x0, eps0, xi0])

    def split(self, w):
        """``(z, eps, xi)`` views of a state (or of an ``(size, M)`` trajectory)."""
        nz, v = self.nz, self.v
        return w[:nz], w[nz:nz + v], w[nz + v:]

    def signals(self, t, w):
        """``(x, y, u, eps, xi)`` along a trajectory ``w`` of shape ``(size, M)``."""
        z, eps, xi = self.split(w)
        y = self.phi.phi(eps, t)
        x = self.Wz @ z + self.Wy @ y
        u = self.law.control(x, y, eps, xi)
        return x, y, u, eps, xi

    # -- dynamics -----------------------------------------------------------
    def _linear_map(self):
        """``H`` with ``M x' = H [w; y; f] + M G phi(x, t)`` and ``M = [N; L]``.

        Everything in ``x'`` but the nonlinearity is linear in
        ``(z, eps, xi, y, f)``: ``x = Wz z + Wy y`` and
        ``u = (Dx Wz) z + De eps + Cc xi + (Dx Wy + Dy) y``.
        """
        model, law = self.model, self.law
        n, m = self.n, model.m
        zeros = np.zeros
        Dx = law.Dx if law.Dx is not None else zeros((m, n))
        Dy = law.Dy if law.Dy is not None else zeros((m, self.v))
        Cc = law.Cc if law.Cc is not None else zeros((m, 0))
        Kz, Ky = Dx @ self.Wz, Dx @ self.Wy + Dy
        A, B = model.A, model.B
        M = np.vstack([self.N, model.L])
        columns = [A @ self.Wz + B @ Kz, B @ law.De, B @ Cc, A @ self.Wy + B @ Ky, model.D]
        return M @ np.hstack(columns), (None if model.G is None else M @ model.G)

    def make_rhs(self, disturbance):
        """Return ``rhs(t, w)`` for :func:`scipy.integrate.solve_ivp`.

        `disturbance` is a callable ``f(t) -> (l,)`` (a signal's
        :meth:`~ctrlbounds.simulation.signals.Signal.on_segment`).  Everything that does
        not depend on ``(t, w)`` is bound once here, so a call costs one
        evaluation of ``Phi`` and its derivatives, one of ``f`` and one
        matrix product.
        """
        H, MG = self._linear_map()
        nonlinearity, Wz, Wy = self.model.nonlinearity, self.Wz, self.Wy
        nz, v, size = self.nz, self.v, self.size
        evaluate = self.evaluate
        Ac, Bc = self.law.Ac, self.law.Bc
        no_f = np.zeros(0)
        has_f = self.model.l > 0
        tiny = np.finfo(float).tiny

        def rhs(t, w):
            eps = w[nz:nz + v]
            y, d_eps, d_t = evaluate(eps, t)
            Mdx = H @ np.concatenate((w, y, disturbance(t) if has_f else no_f))
            if MG is not None:
                x = Wz @ w[:nz] + Wy @ y
                Mdx += MG @ np.asarray(nonlinearity(x, t), dtype=float)
            out = np.empty(size)
            out[:nz] = Mdx[:nz]
            # (2_3); d_eps underflows to 0 only far beyond the exit threshold.
            out[nz:nz + v] = (Mdx[nz:] - d_t) / np.maximum(d_eps, tiny)
            if Ac is not None:
                out[nz + v:] = Ac @ w[nz + v:] + Bc @ eps
            return out

        return rhs
