"""Vectorized Radau IIA integration of many stiff ODE cases.

Why a stiff, high-order method.  A corridor closed loop is stiff: in
eps-coordinates the loop gain carries ``(dPhi/deps)^-1``, at least
``4 / width`` and growing like ``e^|eps|`` as the output nears a bound
(ERRATA.md 4).  With the held noise of (2_10) every sample jump excites the
loop's fast modes (rate about 100/s in Example 6, up to ``1e10/s`` when an
output rides its bound), and at ``rtol = 1e-8`` those transients must be
resolved on every 0.1 s segment.  RK45 then needs about 200 s for one
Example 6 run; a 4th-order Rosenbrock method about 170 steps per segment.
Radau IIA with 7 stages (order 13, L-stable, stiffly accurate) needs a few
steps on most segments, and its work per step is a fixed number of batched
calls, which is what vectorizes over cases.

The method is scipy's :class:`scipy.integrate.Radau` generalized from 3 to
``s`` stages (Hairer & Wanner, *Solving Ordinary Differential Equations
II*, Sec. IV.8): simplified Newton iterations on the transformed
collocation system (one real and ``(s - 1)/2`` complex linear systems),
the embedded error estimate of order ``s`` with the filter
``(I/(h gamma0) - J)^-1``, Gustafsson's predictive step control and the
collocation polynomial as dense output.  The coefficients are computed
from the Radau nodes at import; for ``s = 3`` they are scipy's.  Each case
keeps its own step size; all active cases attempt one step per lockstep
iteration, and the Newton iterations of a step run until every case of it
has converged or failed.

Everything around the steps is the shared driver of
:mod:`ctrlbounds.integrators.batch_driver` (argument checks, initial step
selection, breakpoints, event location on the dense output, per-case
failures, the :class:`~ctrlbounds.integrators.batch_driver.BatchSolution`
result), as for :func:`ctrlbounds.integrators.batch_rk.solve_batch`, so
:func:`solve_batch_radau` is a drop-in replacement for it: both take the
same arguments, plus ``jac`` and ``stages`` here.

Examples
--------
Van der Pol oscillators with ``mu = 1`` and ``mu = 1000`` (very stiff):

>>> import numpy as np
>>> mu = np.array([1.0, 1000.0])
>>> def rhs(t, x, cases):
...     return np.column_stack(
...         [x[:, 1], mu[cases] * (1 - x[:, 0] ** 2) * x[:, 1] - x[:, 0]])
>>> sol = solve_batch_radau(rhs, (0.0, 2.0), [[2.0, 0.0], [2.0, 0.0]],
...                         t_eval=[0.0, 2.0], rtol=1e-6, atol=1e-9)
>>> sol.status.tolist(), bool(sol.y[1, 0, -1] > 1.9)
([0, 0], True)
"""

from __future__ import annotations

import dataclasses
import functools
from dataclasses import dataclass
from typing import Callable, Optional

import numpy as np
from numpy.polynomial import legendre

from . import batch_driver as _driver

__all__ = ["RadauTableau", "radau_tableau", "solve_batch_radau"]

_UROUND = np.finfo(float).eps
_MIN_FACTOR = 0.2
_MAX_FACTOR = 10.0
#: Newton iterations stop when the estimated iteration error is below this
#: fraction of the error tolerance (kappa of Hairer & Wanner IV.8, who advise
#: 1e-1..1e-2).  scipy's Radau uses min(0.03, rtol^0.5), 1e-4 at rtol = 1e-8,
#: which costs Example 6 sweeps ~10% more time for margin changes below 2e-9.
_NEWTON_KAPPA = 0.03


# -- coefficients ----------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class RadauTableau:
    """Coefficients of the ``s``-stage Radau IIA method (order ``2s - 1``).

    Attributes
    ----------
    stages : int
    c : ndarray, shape (s,)
        Nodes, ``c[-1] = 1``.
    mu_real : float
        The real eigenvalue of ``A^-1``.
    mu_complex : ndarray of complex, shape ((s - 1)/2,)
        The shifts of the complex systems (conjugates of the eigenvalues of
        ``A^-1`` with positive imaginary part).
    T, TI : ndarray, shape (s, s)
        ``A^-1 = T Lambda TI`` with ``Lambda`` in real block form.
    E : ndarray, shape (s,)
        Weights of the embedded error estimate (scipy's ``E``).
    P : ndarray, shape (s, s)
        Dense output: ``y(t0 + x h) = y0 + sum_k (P Z)_k x^(k+1)``.
    newton_maxiter : int
    """

    stages: int
    c: np.ndarray
    mu_real: float
    mu_complex: np.ndarray
    T: np.ndarray
    TI: np.ndarray
    E: np.ndarray
    P: np.ndarray
    newton_maxiter: int


@functools.lru_cache(maxsize=None)
def radau_tableau(stages):
    """The :class:`RadauTableau` of `stages` (odd, >= 3) stages.

    Nodes: the zeros of ``P_s(2c - 1) - P_{s-1}(2c - 1)`` (Legendre
    polynomials).  ``A_ij`` integrates the Lagrange basis of the nodes from
    0 to ``c_i``.  The embedded method (Hairer & Wanner IV.8) uses
    ``gamma0 = 1/mu_real`` as the weight of ``f(t0, y0)`` and weights
    ``b_hat`` exact for polynomials of degree ``< s``; then
    ``E = mu_real A^-T (b_hat - b)``.
    """
    s = int(stages)
    if s < 3 or s % 2 == 0:
        raise ValueError(f"stages must be an odd number >= 3, got {stages!r}")
    series = np.zeros(s + 1)
    series[s], series[s - 1] = 1.0, -1.0
    c = (np.sort(legendre.legroots(series).real) + 1.0) / 2.0
    c[-1] = 1.0
    k = np.arange(1, s + 1)
    V0 = c[:, None] ** (k - 1)
    A = (c[:, None] ** k / k) @ np.linalg.inv(V0)
    mu, vectors = np.linalg.eig(np.linalg.inv(A))
    real = int(np.argmin(np.abs(mu.imag)))
    upper = np.flatnonzero(mu.imag > 1e-10)
    upper = upper[np.argsort(mu[upper].real)]
    columns = [vectors[:, real].real]
    for j in upper:
        columns += [vectors[:, j].real, vectors[:, j].imag]
    T = np.column_stack(columns)
    mu_real = float(mu[real].real)
    b_hat = np.linalg.solve(V0.T, 1.0 / k - (k == 1) / mu_real)
    E = mu_real * np.linalg.solve(A.T, b_hat - A[-1])
    arrays = dict(c=c, mu_complex=np.conj(mu[upper]), T=T, TI=np.linalg.inv(T), E=E,
                  P=np.linalg.inv(c[:, None] ** k))
    for value in arrays.values():
        value.setflags(write=False)
    return RadauTableau(stages=s, mu_real=mu_real, newton_maxiter=6 + s - 3, **arrays)


# -- state -------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class _Problem(_driver.Problem):
    """The validated inputs of ``solve_batch`` plus the Jacobian and the method."""

    jac: Optional[Callable] = None
    tableau: RadauTableau = None
    newton_tol: float = 0.0


class _State(_driver.State):
    """The per-case arrays of :mod:`.batch_driver` plus Radau's."""

    def __init__(self, problem, y0):
        super().__init__(problem, y0)
        n, d = y0.shape
        s = problem.tableau.stages
        self.jac = np.zeros((n, d, d))
        self.f_fresh = np.zeros(n, dtype=bool)    # f valid at (t, y)
        self.jac_current = np.zeros(n, dtype=bool)  # jac evaluated at (t, y)
        self.need_jac = np.ones(n, dtype=bool)    # evaluate jac before the next attempt
        self.faccon = np.ones(n)                  # rate/(1 - rate) of the last Newton iterations
        self.h_old = np.full(n, np.nan)           # last accepted step, for the controller
        self.error_old = np.full(n, np.nan)
        self.Q = np.zeros((n, s, d))              # last step's collocation polynomial
        self.t_sol = np.zeros(n)
        self.h_sol = np.ones(n)
        self.y_sol = np.zeros((n, d))
        self.has_sol = np.zeros(n, dtype=bool)



class _Interpolant:
    """Collocation polynomials of the accepted steps (the dense output)."""

    def __init__(self, t_old, h, y_old, Q):
        self.t_old, self.h, self.y_old, self.Q = t_old, h, y_old, Q

    def __call__(self, rows, t):
        """States of the steps `rows` (local indices) at times `t`."""
        x = (t - self.t_old[rows]) / self.h[rows]
        powers = _powers(x, self.Q.shape[1])                             # (s, K)
        return np.einsum("sk,ksd->kd", powers, self.Q[rows]) + self.y_old[rows]


def _powers(x, stages):
    """``x, x^2, ..., x^stages`` stacked on a new first axis, by repeated products."""
    out = np.empty((stages,) + np.shape(x))
    out[0] = x
    for k in range(1, stages):
        np.multiply(out[k - 1], x, out=out[k])
    return out


def _polynomial(y_old, Q, x):
    """``y_old + sum_k Q_k x^(k+1)`` for ``Q`` (n, s, d) at ``x`` (n, m): shape (n, m, d)."""
    return np.einsum("snm,nsd->nmd", _powers(x, Q.shape[1]), Q) + y_old[:, None, :]


# -- one step ----------------------------------------------------------------------------
def _point_values(problem, state, cases):
    """``f`` at the current points of `cases`; ``df/dy`` too where ``state.need_jac``.

    The Jacobian is kept from step to step while the Newton iterations
    converge fast, as in scipy's Radau: it is evaluated anew after a step
    whose iterations converged slowly (more than 2, rate above 1e-3), at
    a segment start, and before retrying a step whose iterations failed
    with an old Jacobian.
    """
    stale = cases[~state.f_fresh[cases]]
    need = cases[state.need_jac[cases]]
    only_f = np.setdiff1d(stale, need, assume_unique=True)
    if only_f.size:
        t = np.minimum(state.t[only_f], problem.limits[state.seg[only_f]])
        with np.errstate(all="ignore"):
            state.f[only_f] = _driver.call_rhs(problem, state, only_f, t, state.y[only_f])
        state.f_fresh[only_f] = True
    if need.size:
        _point_jacobians(problem, state, need)


def _point_jacobians(problem, state, cases):
    """``f`` and ``df/dy`` of `cases` at their current points (forward differences by default)."""
    t, y = state.t[cases], state.y[cases]
    n, d = y.shape
    t = np.minimum(t, problem.limits[state.seg[cases]])
    with np.errstate(all="ignore"):
        if problem.jac is not None:
            jac = problem.jac(t, y, cases)
            if isinstance(jac, tuple):  # (f, df/dy) from one evaluation
                f, jac = (np.asarray(a, dtype=float) for a in jac)
                if f.shape != y.shape:
                    raise ValueError(f"jac(t, x, cases) returned f of shape {f.shape} for x of "
                                     f"shape {y.shape}; return (f, J) or J alone")
                state.f[cases] = f
                state.nfev[cases] += 1
            else:
                state.f[cases] = _driver.call_rhs(problem, state, cases, t, y)
            jac = np.asarray(jac, dtype=float)
            if jac.shape != (n, d, d):
                raise ValueError(f"jac(t, x, cases) must return an array of shape {(n, d, d)} "
                                 f"for x of shape {y.shape}, got shape {jac.shape}")
        else:
            step = np.sqrt(_UROUND) * np.maximum(1.0, np.abs(y))
            points = np.repeat(y[None], d + 1, axis=0)
            points[1 + np.arange(d), :, np.arange(d)] += step.T
            values = _driver.call_rhs(problem, state, np.tile(cases, d + 1), np.tile(t, d + 1),
                                   points.reshape(-1, d)).reshape(d + 1, n, d)
            state.f[cases] = values[0]
            jac = ((values[1:] - values[0]) / step.T[:, :, None]).transpose(1, 2, 0)
    state.jac[cases] = jac
    state.f_fresh[cases] = True
    state.jac_current[cases] = True
    state.need_jac[cases] = False


def _inverse(M):
    """Inverses of a stack of small matrices ``(..., d, d)`` and a mask of the regular ones.

    Closed forms (the adjugate) for ``d <= 3``, which are several times
    faster than LAPACK on many tiny matrices; LAPACK otherwise.
    """
    d = M.shape[-1]
    with np.errstate(all="ignore"):
        if d == 1:
            det = M[..., 0, 0]
            inv = 1.0 / M
        elif d == 2:
            a, b, c, e = M[..., 0, 0], M[..., 0, 1], M[..., 1, 0], M[..., 1, 1]
            det = a * e - b * c
            inv = np.stack([np.stack([e, -b], -1), np.stack([-c, a], -1)], -2) / det[..., None, None]
        elif d == 3:
            inv, det = _inverse3(M)
        else:
            return _inverse_lapack(M)
    ok = np.isfinite(det) & (det != 0) & np.all(np.isfinite(inv), axis=(-2, -1))
    return np.where(ok[..., None, None], inv, 0.0), ok


def _inverse3(M):
    a, b, c = M[..., 0, 0], M[..., 0, 1], M[..., 0, 2]
    d, e, f = M[..., 1, 0], M[..., 1, 1], M[..., 1, 2]
    g, h, i = M[..., 2, 0], M[..., 2, 1], M[..., 2, 2]
    A, B, C = e * i - f * h, f * g - d * i, d * h - e * g
    det = a * A + b * B + c * C
    adj = np.stack([
        np.stack([A, c * h - b * i, b * f - c * e], -1),
        np.stack([B, a * i - c * g, c * d - a * f], -1),
        np.stack([C, b * g - a * h, a * e - b * d], -1),
    ], -2)
    return adj / det[..., None, None], det


def _inverse_lapack(M):
    flat = M.reshape((-1,) + M.shape[-2:])
    ok = np.all(np.isfinite(flat), axis=(1, 2))
    inv = np.zeros_like(flat)
    try:
        inv[ok] = np.linalg.inv(flat[ok])
    except np.linalg.LinAlgError:
        for k in np.flatnonzero(ok):
            try:
                inv[k] = np.linalg.inv(flat[k])
            except np.linalg.LinAlgError:
                ok[k] = False
    return inv.reshape(M.shape), ok.reshape(M.shape[:-2])


def _newton_matrices(tab, jac, h):
    """``(mu_real/h I - J)^-1`` (n, d, d), the complex ones (n, p, d, d), and the regular mask."""
    d = jac.shape[-1]
    eye = np.eye(d)
    real, ok_real = _inverse((tab.mu_real / h)[:, None, None] * eye - jac)
    shifts = tab.mu_complex[None, :] / h[:, None]                       # (n, p)
    cplx, ok_cplx = _inverse(shifts[:, :, None, None] * eye - jac[:, None].astype(complex))
    return real, cplx, ok_real & np.all(ok_cplx, axis=1)


def _solve_transformed(tab, inv_real, inv_cplx, mu, mu_c, G, W):
    """Newton increments ``dW`` of the transformed system, (n, s, d).

    `mu` ``(n, 1)`` and `mu_c` ``(n, p, 1)`` are the shifts over ``h``.
    """
    dW = np.empty_like(W)
    dW[:, 0] = np.einsum("nij,nj->ni", inv_real, G[:, 0] - mu * W[:, 0])
    Gc = G[:, 1::2] + 1j * G[:, 2::2]                                   # (n, p, d)
    Wc = W[:, 1::2] + 1j * W[:, 2::2]
    step = np.einsum("npij,npj->npi", inv_cplx, Gc - mu_c * Wc)
    dW[:, 1::2], dW[:, 2::2] = step.real, step.imag
    return dW


def _stage_function(problem, state, cases, t):
    """``F(x, rows)``: the right-hand side at the fixed stage times `t` of the rows `rows`.

    Uses ``rhs.at(t, cases)`` when the right-hand side offers it (its
    time-dependent parts are then evaluated once per step, not once per
    Newton iteration); otherwise calls ``rhs(t[rows], x, cases[rows])``.
    ``rows=None`` means all rows.  Checks the shape and counts evaluations.
    """
    at = getattr(problem.rhs, "at", None)
    fixed = at(t, cases) if at is not None else None

    def stages(x, rows=None):
        subset = cases if rows is None else cases[rows]
        if fixed is not None:
            dx = np.asarray(fixed(x, rows), dtype=float)
        else:
            dx = np.asarray(problem.rhs(t if rows is None else t[rows], x, subset), dtype=float)
        if dx.shape != x.shape:
            raise ValueError(f"rhs(t, x, cases) must return an array of shape {x.shape} for x "
                             f"of shape {x.shape}, got shape {dx.shape}")
        state.nfev[subset] += 1
        return dx

    return stages


def _newton(problem, state, cases, h, Z0, scale, inv_real, inv_cplx):
    """Simplified Newton iterations of the collocation system.

    scipy's Radau, with one change from Hairer's RADAU5 (``FACCON``): the
    first iteration may already be accepted, when the increment times the
    convergence factor ``rate / (1 - rate)`` of the case's previous step
    (to the power 0.8) is below the tolerance.  scipy needs two
    iterations at least; on the corridor loops this saves about one
    iteration per step.

    The rows still iterating are kept as a compact working set
    (:class:`_NewtonRows`), so an iteration costs a fixed number of
    batched operations; rows leave it when they converge or fail.

    Returns ``(converged, n_iter, Z, rate)`` per row of `cases`.
    """
    tab = problem.tableau
    s, maxiter, tol = tab.stages, tab.newton_maxiter, problem.newton_tol
    t = state.t[cases]
    n, d = cases.size, state.y.shape[1]
    t_lim = problem.limits[state.seg[cases]]
    stages = _stage_function(problem, state, np.repeat(cases, s),
                             np.minimum((t[:, None] + h[:, None] * tab.c).ravel(),
                                        np.repeat(t_lim, s)))
    out = _NewtonResult(n, Z0)
    work = _NewtonRows(tab, state.y[cases], Z0, h, scale, inv_real, inv_cplx,
                       np.maximum(state.faccon[cases], _UROUND) ** 0.8)
    rows = None  # stage rows of the working set; None: all
    for k in range(maxiter):
        m = work.index.size
        with np.errstate(all="ignore"):
            F = stages((work.y[:, None, :] + work.Z).reshape(-1, d), rows).reshape(m, s, d)
            dW = _solve_transformed(tab, work.inv_real, work.inv_cplx, work.mu, work.mu_c,
                                    np.matmul(tab.TI, F), work.W)
            dW_norm = _driver.rms((dW / work.scale[:, None, :]).reshape(m, -1))
            finite = np.isfinite(dW_norm)
            if k == 0:
                rate_k = np.full(m, np.nan)
                moving = finite
            else:
                rate_k = dW_norm / work.norm_old
                diverging = (rate_k >= 1) | (rate_k ** (maxiter - k) / (1 - rate_k) * dW_norm > tol)
                moving = finite & ~diverging
                work.faccon = rate_k / (1 - rate_k)
            done = (dW_norm == 0) | (work.faccon * dW_norm < tol)
        work.step(tab, dW, moving)
        work.norm_old, work.rate = dW_norm, rate_k
        going = moving & ~done
        if not going.all():
            out.record(work, ~going, moving & done, k + 1, rate_k)
            work = work.subset(going)
            if work.index.size == 0:
                break
            rows = (work.index[:, None] * s + np.arange(s)).ravel()
    else:
        out.record(work, np.ones(work.index.size, dtype=bool), np.zeros(work.index.size, bool),
                   maxiter, work.rate)
    state.faccon[cases[out.converged]] = out.faccon[out.converged]
    return out.converged, out.n_iter, out.Z, out.rate


class _NewtonRows:
    """The working set of :func:`_newton`: the rows still iterating, compacted."""

    def __init__(self, tab, y, Z, h, scale, inv_real, inv_cplx, faccon):
        self.index = np.arange(y.shape[0])
        self.y, self.Z, self.scale = y, Z.copy(), scale
        self.inv_real, self.inv_cplx, self.faccon = inv_real, inv_cplx, faccon
        self.W = np.matmul(tab.TI, Z)
        self.mu = (tab.mu_real / h)[:, None]                              # (m, 1)
        self.mu_c = (tab.mu_complex[None, :] / h[:, None])[:, :, None]    # (m, p, 1)
        self.norm_old = self.rate = None

    def step(self, tab, dW, moving):
        """Apply the increments of the rows `moving` (the others keep their iterate)."""
        if moving.all():
            self.W += dW
            self.Z = np.matmul(tab.T, self.W)
        else:
            self.W[moving] += dW[moving]
            self.Z[moving] = np.matmul(tab.T, self.W[moving])

    def subset(self, keep):
        """The working set of the rows `keep` (a mask)."""
        new = object.__new__(_NewtonRows)
        for name in ("index", "y", "Z", "scale", "inv_real", "inv_cplx", "faccon", "W", "mu",
                     "mu_c", "norm_old", "rate"):
            setattr(new, name, getattr(self, name)[keep])
        return new


class _NewtonResult:
    """What :func:`_newton` returns, filled as rows leave the working set."""

    def __init__(self, n, Z0):
        self.converged = np.zeros(n, dtype=bool)
        self.n_iter = np.zeros(n, dtype=int)
        self.rate = np.full(n, np.nan)
        self.faccon = np.zeros(n)
        self.Z = np.empty_like(Z0)

    def record(self, work, leaving, converged, n_iter, rate):
        """Rows `leaving` of `work` (masks) end after `n_iter` iterations."""
        rows = work.index[leaving]
        self.Z[rows] = work.Z[leaving]
        self.n_iter[rows], self.rate[rows] = n_iter, rate[leaving]
        self.faccon[rows] = work.faccon[leaving]
        self.converged[work.index[converged]] = True


def _initial_guess(problem, state, cases, h):
    """Stage increments extrapolated from the previous step's polynomial (zero at a segment start)."""
    tab = problem.tableau
    n, d = cases.size, state.y.shape[1]
    Z0 = np.zeros((n, tab.stages, d))
    rows = np.flatnonzero(state.has_sol[cases])
    if rows.size:
        c = cases[rows]
        x = (state.t[c, None] + h[rows, None] * tab.c - state.t_sol[c, None]) / state.h_sol[c, None]
        with np.errstate(all="ignore"):
            guess = _polynomial(state.y_sol[c], state.Q[c], x) - state.y[c, None, :]
        Z0[rows] = np.where(np.isfinite(guess), guess, 0.0)
    return Z0


def _predict_factor(h, h_old, error, error_old, exponent):
    """Gustafsson's predictive step factor (scipy's ``predict_factor``)."""
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        multiplier = h / h_old * (error_old / error) ** exponent
        multiplier = np.where(np.isfinite(multiplier) & (error > 0), multiplier, 1.0)
        return np.minimum(1.0, multiplier) * error ** -exponent


def _attempt_steps(problem, state, cases):
    """Let every case in `cases` attempt one Radau step."""
    tab = problem.tableau
    cases, t_new, h = _driver.step_sizes(problem, state, cases)
    if cases.size == 0:
        return
    proposed = np.minimum(state.h_abs[cases], problem.max_step)  # before the cut at segment ends
    _point_values(problem, state, cases)
    y, f0 = state.y[cases], state.f[cases]
    inv_real, inv_cplx, regular = _newton_matrices(tab, state.jac[cases], h)
    scale = problem.atol + np.abs(y) * problem.rtol
    Z0 = _initial_guess(problem, state, cases, h)
    converged, n_iter, Z, rate = _newton(problem, state, cases, h, Z0, scale, inv_real, inv_cplx)
    converged &= regular
    exponent = 1.0 / (tab.stages + 1)
    with np.errstate(all="ignore"):
        y_new = y + Z[:, -1]
        ZE = np.einsum("s,nsd->nd", tab.E, Z) / h[:, None]
        error = np.einsum("nij,nj->ni", inv_real, f0 + ZE)
        scale = problem.atol + np.maximum(np.abs(y), np.abs(y_new)) * problem.rtol
        error_norm = _driver.rms(error / scale)
        again = np.flatnonzero(converged & state.rejected[cases] & (error_norm > 1))
        if again.size:
            c = cases[again]
            f_err = _driver.call_rhs(problem, state, c, state.t[c], y[again] + error[again])
            second = np.einsum("nij,nj->ni", inv_real[again], f_err + ZE[again])
            error_norm[again] = _driver.rms(second / scale[again])
        safety = 0.9 * (2 * tab.newton_maxiter + 1) / (2 * tab.newton_maxiter + n_iter)
        factor = _predict_factor(h, state.h_old[cases], error_norm, state.error_old[cases], exponent)
    ok = converged & np.isfinite(error_norm) & (error_norm <= 1) & np.all(np.isfinite(y_new), axis=1)
    # A failed Newton iteration with an old Jacobian is retried with the same
    # step and a new Jacobian; with a current one the step is halved.
    retry = ~converged & ~state.jac_current[cases]
    state.need_jac[cases[retry]] = True
    h_next = np.where(converged, h * np.maximum(_MIN_FACTOR, safety * factor),
                      np.where(retry, h, 0.5 * h))
    grown = h * np.minimum(_MAX_FACTOR, safety * factor)
    grown = np.where(h < proposed, np.maximum(grown, proposed), grown)
    state.h_abs[cases] = np.where(ok, grown, h_next)
    state.rejected[cases] = ~ok
    state.nonfinite[cases] = ~np.all(np.isfinite(y_new), axis=1)
    if np.any(ok):
        keep = np.flatnonzero(ok)
        c = cases[keep]
        state.h_old[c], state.error_old[c] = h[keep], error_norm[keep]
        state.need_jac[c] = (n_iter[keep] > 2) & (rate[keep] > 1e-3)
        Q = np.einsum("ks,nsd->nkd", tab.P, Z[keep])
        _accept(problem, state, c, t_new[keep], h[keep], y_new[keep], Q)


def _accept(problem, state, cases, t_new, h, y_new, Q):
    """Advance the cases whose step was accepted."""
    interp = _Interpolant(state.t[cases], h, state.y[cases], Q)
    _driver.record_step(problem, state, cases, interp, t_new, y_new)
    state.Q[cases], state.t_sol[cases], state.h_sol[cases] = Q, state.t[cases], h
    state.y_sol[cases] = state.y[cases]
    state.has_sol[cases] = True
    state.t[cases], state.y[cases] = t_new, y_new
    state.f_fresh[cases] = False
    state.jac_current[cases] = False
    _driver.end_segments(problem, state, cases, t_new)


def _restart(problem, state, cases):
    """Start `cases` on a new segment.

    On the first segment the initial step is selected as scipy does.  At a
    breakpoint the state is continuous, so a case continues with the step
    it had proposed (a fresh start would creep up from a tiny step on every
    segment of a held noise); the right-hand side jumps there, so ``f``,
    the Jacobian and the event values are evaluated anew and the previous
    polynomial is not extrapolated across it.
    """
    fresh_start = state.h_abs[cases] == 0
    first, later = cases[fresh_start], cases[~fresh_start]
    if first.size:
        _driver.start_segments(problem, state, first)
    if later.size:
        state.rejected[later] = False
        state.need_start[later] = False
        if problem.event is not None:
            state.g[later] = _driver.event_values(problem, state, later, state.t[later],
                                               state.y[later])
    state.f_fresh[cases] = False
    state.jac_current[cases] = False
    state.need_jac[cases] = True
    state.has_sol[cases] = False
    state.h_old[cases] = np.nan
    state.error_old[cases] = np.nan


# -- entry point -------------------------------------------------------------------------
def solve_batch_radau(rhs, t_span, y0, *, t_eval, rtol=1e-6, atol=1e-9, breakpoints=None,
                      event=None, max_step=np.inf, first_step=None, jac=None, stages=7,
                      callback=None, observe=None):
    """Integrate ``N`` independent stiff ODE cases together with Radau IIA.

    Same arguments, conventions and result as
    :func:`~ctrlbounds.integrators.batch_rk.solve_batch`; only the method
    differs (see the module docstring).

    Parameters
    ----------
    rhs : callable
        ``rhs(t, x, cases) -> dx`` vectorized over rows: ``t`` of shape
        ``(n,)``, ``x`` of shape ``(n, d)``, ``cases`` the case index of
        each row.  Rows may repeat a case (all stages of a step, or the
        columns of a difference Jacobian, are evaluated in one call).
        Within a segment between breakpoints it is evaluated only at times
        before the segment's end (one ulp before it at the end).  If `rhs`
        has a method ``at(t, cases)`` returning ``F(x, rows)`` (the
        right-hand side at the rows `rows` of those fixed times and cases,
        ``rows=None`` for all), the Newton iterations of a step use it, so
        that the parts that depend on the time only are evaluated once per
        step (:class:`ctrlbounds.sweeps.batch_loop.BatchLoop` does).
    t_span : (float, float)
        ``(t0, t1)`` with ``t0 < t1``.
    y0 : array_like, shape (N, d)
        Finite initial states, one row per case.
    t_eval : array_like, shape (M,)
        Increasing output times within `t_span`.
    rtol, atol : float or array_like
        Tolerances of the per-case RMS error norm, as in ``solve_batch``.
    breakpoints : array_like, optional
        Times where `rhs` jumps; each case lands on them and restarts.
    event : callable, optional
        ``event(t, x, cases) -> (n, q)``; a case stops when a component
        crosses from positive to ``<= 0``.
    max_step : float, optional
        Largest step (default unlimited).
    first_step : float, optional
        Initial step of the first segment (default: scipy's selection
        rule); at later segments a case continues with its last step.
    jac : callable, optional
        ``jac(t, x, cases) -> (n, d, d)``, ``df/dx`` of each row, or
        ``-> (f, df/dx)`` with ``f = rhs(t, x, cases)`` too, when the two
        share work; by default forward differences (the Jacobian only
        drives the Newton iterations, not the accuracy).
    stages : {3, 5, 7}, optional
        Number of stages ``s`` (order ``2 s - 1``); 3 is scipy's Radau.
        The default 7 takes the fewest steps on the corridor loops of the
        paper (Example 6 with the noise of (2_10): about 5400 attempts for
        20 s against 8600 with 5 stages and 30000 with 3).
    callback : callable, optional
        ``callback(done)`` after every lockstep iteration with the number of
        cases that have stopped (for a progress bar).
    observe : callable, optional
        ``observe(cases, t_old, y_old, t_new, y_new)`` after every accepted
        step of the cases that go on (the sweeps find their extrema there).

    Returns
    -------
    BatchSolution
        As returned by ``solve_batch``; ``nfev`` counts batched calls per
        case (the ``s`` stages of a Newton iteration count once).

    Notes
    -----
    Per step and case: ``f`` at the step's start, ``(s + 1)/2`` inverses of
    ``d x d`` matrices, one to ``newton_maxiter`` evaluations of all stages;
    the Jacobian only when the previous step's Newton iterations converged
    slowly (scipy's rule).  Newton iterations stop at ``kappa = 0.03`` of
    the error tolerance (Hairer & Wanner IV.8) and may stop after one
    iteration (RADAU5's ``FACCON``).  A step whose Newton iterations do not
    converge is retried with a new Jacobian if the old one was not current,
    else with half the step; a case fails (status -1) when its step falls
    below ``10 ulp(t)``.
    """
    if jac is not None and not callable(jac):
        raise TypeError(f"jac must be callable or None, got {jac!r}")
    if stages not in (3, 5, 7):
        raise ValueError(f"stages must be 3, 5 or 7, got {stages!r}")
    problem, y0 = _driver.validate(rhs, t_span, y0, t_eval, rtol, atol, breakpoints, event,
                                max_step, first_step, observe)
    rtol_min = float(np.min(problem.rtol))
    problem = _Problem(**{f.name: getattr(problem, f.name) for f in dataclasses.fields(problem)},
                       jac=jac, tableau=radau_tableau(stages),
                       newton_tol=max(10 * _UROUND / rtol_min, _NEWTON_KAPPA))
    return _driver.drive(problem, _State(problem, y0), _restart, _attempt_steps, callback)
