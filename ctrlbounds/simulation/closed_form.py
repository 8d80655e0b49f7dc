"""A held linear plant in closed form, and the proof that it stays inside between knots.

For a sampled controller and a plant ``x' = A x + B u + D f(t)``, ``y = L x``
(no sector term), the state between two samples, with ``u_k`` held, is::

    x(s + d) = e^{A d} x(s) + Gamma(d) B u_k + int_0^d e^{A (d - r)} D f(s + r) dr,
    Gamma(d) = int_0^d e^{A r} dr,

with ``e^{A d}`` and ``Gamma(d)`` from one matrix exponential, and the
forcing integral by 4-point Gauss-Legendre on each knot interval (exact for
``f`` constant on it, e.g. held noise).  The knots are every sample in
:data:`KNOTS_PER_SAMPLE` parts, the output times and the breakpoints.

The knots are samples, not a check: between two knots ``a < b`` (length
``d``) the run uses them only where :meth:`HeldLinear.proven` shows that
the output cannot reach a bound.  With ``f`` constant on ``[a, b]``,
``x'(a + s) = e^{A s} x'(a)``, so ``|y_k'| <= |L_k| e^{mu d} |x'(a)|`` with
``mu`` the logarithmic norm of ``A`` (an exact bound), and the bounds'
slopes by :meth:`~ctrlbounds.Corridor.slope_bound` (exact for the library's
shapes: constants, the exponential funnel, sinusoids, interpolated
references between their kinks, and their sums, scalings and pieces; a
user's :class:`~ctrlbounds.FunctionBound` gives none, and then nothing is
proven).  With ``S`` the sum of the two slope bounds, the
margin ``m`` satisfies ``m(t) >= (m(a) + m(b) - d S) / 2`` on the interval;
where that exceeds ``exit_margin`` widths the interval is proven inside.
Every hold interval with a knot interval not proven is integrated again by
the event stepper of :mod:`ctrlbounds.simulation.run`.
"""

from __future__ import annotations

import numpy as np

__all__ = ["KNOTS_PER_SAMPLE", "expm_batch", "HeldLinear", "knot_grid", "sample_propagators"]

#: Equal parts of a hold interval: the knots of the closed form.
KNOTS_PER_SAMPLE = 8

_GL_NODES, _GL_WEIGHTS = np.polynomial.legendre.leggauss(4)


def expm_batch(Z):
    """``expm`` of a stack ``(K, N, N)``: Taylor series of degree 18 with scaling and squaring.

    Each matrix is scaled by ``2^-s`` with ``s`` the smallest integer making
    its 1-norm at most 1/2 (the series' remainder is then below 1e-22
    relative) and squared back ``s`` times.

    Examples
    --------
    >>> import scipy.linalg
    >>> Z = np.array([[[0.0, 1.0], [-2.0, -3.0]]]) * 0.7
    >>> bool(np.allclose(expm_batch(Z)[0], scipy.linalg.expm(Z[0]), rtol=1e-13, atol=1e-15))
    True
    """
    Z = np.asarray(Z, dtype=float)
    norms = np.max(np.sum(np.abs(Z), axis=1), axis=1)
    s = np.maximum(0, np.ceil(np.log2(np.maximum(norms, 1e-300) / 0.5))).astype(int)
    scaled = Z / (2.0 ** s)[:, None, None]
    eye = np.broadcast_to(np.eye(Z.shape[1]), Z.shape)
    result = eye.copy()
    for k in range(18, 0, -1):
        result = eye + scaled @ result / k
    for i in range(int(s.max()) if s.size else 0):
        more = s > i
        result[more] = result[more] @ result[more]
    return result


class HeldLinear:
    """``x' = A x + B u + D f(t)``, ``y = L x`` with ``u`` held, in closed form on knots."""

    def __init__(self, model, corridor, signal, exit_margin):
        self.corridor, self.signal, self.exit_margin = corridor, signal, exit_margin
        self.A, self.B, self.L = model.A, model.B, model.L
        self.D = model.D if model.D is not None and signal.size else None
        self.n = self.A.shape[0]
        sym = 0.5 * (self.A + self.A.T)
        self.mu = float(np.max(np.linalg.eigvalsh(sym))) if self.n else 0.0
        self.row_norms = np.linalg.norm(self.L, axis=1)

    def matrices(self, lengths, scale):
        """``e^{A d}``, ``Gamma(d) B`` and the Gauss-node propagators, once per distinct length."""
        keys, inverse = np.unique(np.round(lengths / scale), return_inverse=True)
        first = np.zeros(keys.size, dtype=int)
        first[inverse[::-1]] = np.arange(lengths.size)[::-1]
        E, GB, nodes = self._matrices(lengths[first])
        return E[inverse], GB[inverse], None if nodes is None else nodes[inverse]

    def _matrices(self, lengths):
        n, K = self.n, lengths.size
        Z = np.zeros((K, 2 * n, 2 * n))
        Z[:, :n, :n] = self.A[None] * lengths[:, None, None]
        Z[:, :n, n:] = np.eye(n)[None] * lengths[:, None, None]
        big = expm_batch(Z)
        E, GB = big[:, :n, :n], big[:, :n, n:] @ self.B
        if self.D is None:
            return E, GB, None
        ds = (lengths[:, None] * (1 - _GL_NODES[None]) / 2).ravel()
        nodes = expm_batch(self.A[None] * ds[:, None, None]) @ self.D     # (K*4, n, l)
        return E, GB, nodes.reshape(K, 4, n, -1)

    def forcing(self, knots, lengths, nodes):
        """``int e^{A (d - r)} D f`` over each knot interval, ``(K, n)`` (Gauss-Legendre)."""
        if nodes is None:
            return np.zeros((lengths.size, self.n))
        times = knots[:-1, None] + lengths[:, None] * (1 + _GL_NODES[None]) / 2
        F = self.signal.sample(times.ravel()).reshape(-1, lengths.size, 4)      # (l, K, 4)
        weights = (lengths[:, None] / 2) * _GL_WEIGHTS[None]                     # (K, 4)
        return np.einsum("kinl,lki,ki->kn", nodes, F, weights)

    def proven(self, knots, X, U, held_f):
        """Per knot interval: True where the output provably stays inside (see the module).

        `X` ``(K+1, n)`` states at the knots, `U` ``(K, m)`` the input held on
        each interval, `held_f` ``(K,)`` True where ``f`` is constant on it.
        """
        a, b = knots[:-1], knots[1:]
        d = b - a
        lo, up = self.corridor.lower(knots), self.corridor.upper(knots)
        Y = X @ self.L.T                                                        # (K+1, v)
        margin = np.minimum(Y.T - lo, up - Y.T)                                 # (v, K+1)
        width = np.minimum((up - lo)[:, :-1], (up - lo)[:, 1:])
        F = (self.signal.sample(a) if self.D is not None else None)
        rate = X[:-1] @ self.A.T + U @ self.B.T                                 # x'(a)
        if F is not None:
            rate = rate + F.T @ self.D.T
        with np.errstate(over="ignore", invalid="ignore"):  # inf: not proven
            speed = np.linalg.norm(rate, axis=1) * np.exp(max(self.mu, 0.0) * d)  # (K,)
        y_slope = self.row_norms[:, None] * speed[None]                         # (v, K)
        slopes = self.corridor.slope_bound(a, b)
        if slopes is None:  # a bound that cannot bound its slope: nothing is proven
            return np.zeros(d.size, dtype=bool)
        b_slope = np.maximum(slopes[0], slopes[1])
        with np.errstate(over="ignore", invalid="ignore"):
            floor = margin[:, :-1] + margin[:, 1:] - d[None] * (y_slope + b_slope)
        ok = np.all(floor > 2.0 * self.exit_margin * width, axis=0)
        return ok & held_f & np.all(margin[:, :-1] > 0, axis=0) & np.all(margin[:, 1:] > 0, axis=0)


def knot_grid(samples, T, ends, breakpoints, tol):
    """Knots: every sample in ``KNOTS_PER_SAMPLE`` parts, the outputs and breakpoints.

    Points closer than `tol` to a knot are merged into it.  Returns
    ``(knots, first)`` with ``first[k]`` the knot index of sample ``k``
    (and of the end).
    """
    parts = (samples[:, None] + (ends - samples)[:, None]
             * np.arange(KNOTS_PER_SAMPLE)[None] / KNOTS_PER_SAMPLE).ravel()
    knots = np.unique(np.concatenate([parts, T, breakpoints, [ends[-1]]]))
    keep = np.concatenate([[True], np.diff(knots) > tol])
    knots = knots[keep]
    marks = np.append(samples, ends[-1])
    first = np.searchsorted(knots, marks - tol)
    knots[first] = marks
    return knots, first


def sample_propagators(E, GB, J, first):
    """From each sample's start to each of its knots: ``x = Phi x_k + Psi u_k + S``.

    Returns ``(Phi, Psi, S, index, counts)`` of shapes ``(K, P+1, n, n)``,
    ``(K, P+1, n, m)``, ``(K, P+1, n)``, ``(K, P+1)`` (the knot of each
    entry, -1 for padding) and ``(K,)``, ``P`` the most knot intervals in a
    sample; the recursion runs over the position in the sample, vectorized
    over samples.
    """
    counts = np.diff(first)
    K, P = counts.size, int(counts.max())
    n, m = GB.shape[1], GB.shape[2]
    pos = np.arange(P)[None]
    valid = pos < counts[:, None]
    interval = np.where(valid, first[:-1, None] + pos, 0)
    Ep = np.where(valid[..., None, None], E[interval], np.eye(n))
    GBp = np.where(valid[..., None, None], GB[interval], 0.0)
    Jp = np.where(valid[..., None], J[interval], 0.0)
    Phi = np.empty((K, P + 1, n, n))
    Psi = np.empty((K, P + 1, n, m))
    S = np.empty((K, P + 1, n))
    Phi[:, 0], Psi[:, 0], S[:, 0] = np.eye(n), 0.0, 0.0
    for i in range(P):
        Phi[:, i + 1] = Ep[:, i] @ Phi[:, i]
        Psi[:, i + 1] = Ep[:, i] @ Psi[:, i] + GBp[:, i]
        S[:, i + 1] = np.einsum("kab,kb->ka", Ep[:, i], S[:, i]) + Jp[:, i]
    index = np.where(np.arange(P + 1)[None] <= counts[:, None], first[:-1, None]
                     + np.arange(P + 1)[None], -1)
    return Phi, Psi, S, index, counts
