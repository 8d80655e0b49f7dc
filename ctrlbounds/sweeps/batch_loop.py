"""Many fused closed loops of one structure as one vectorized right-hand side.

:class:`~ctrlbounds.engine.loop.EpsLoop` writes a closed loop of
known blocks as ``M x' = H [w; y; f] + M G phi(x, t)`` in the coordinates
``w = (z, eps, xi)`` (see :mod:`ctrlbounds.engine.loop`).  Cases of a
parameter sweep usually differ only in the numbers: the same plant sizes,
the same nonlinearity function, the same controller order.  Such cases form
a *group*: their matrices are stacked into ``(., ., N)`` arrays and one call
of the group's right-hand side evaluates all of them with a few long vector
operations.  The transform is evaluated once per distinct transform,
vectorized over its cases at their own times; equal transforms built anew
in every case count as one (:func:`structure_key`).  What a transform
needs of the times (:meth:`~ctrlbounds.Transform.time_data`: the bounds,
for an :class:`~ctrlbounds.EpsTransform`) is evaluated once per solver step
(:meth:`BatchLoop.at`), not once per Newton iteration.  The loop asks the
transforms only through their interface (``evaluate_on``, ``curvature``,
``output_and_margin``, ``eps_at_margin``), never for their class.

:func:`group_key` says which cases can share a group; :class:`BatchLoop`
is the group's right-hand side and exit event; :func:`run_group`
integrates a group with the stiff batch solver
(:func:`~ctrlbounds.integrators.batch_radau.solve_batch_radau`, or ``"RK45"``) and returns
per-case outcomes computed exactly as :func:`ctrlbounds.simulate` does
(margins from eps, ``phi.margin``, on the same output grid, the exit point
appended).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..integrators.batch_rk import solve_batch
from ..engine.loop import EpsLoop
from ..engine.matrices import control_rows
from ..families.structure import structure_key
from ..integrators.batch_radau import solve_batch_radau
from ..simulation.schedule import restart_schedule
from ..simulation.verdict import (Outcome, exit_channel, leaving_batch, lowest as _lowest,
                                  outcome, thresholds)

__all__ = ["CaseOutcome", "BatchLoop", "batchable", "group_key", "outcome_of", "run_group",
           "SOLVERS"]

#: Batch solvers by name: the stiff default and the explicit one.
SOLVERS = {"Radau": solve_batch_radau, "RK45": solve_batch}

_TINY = np.finfo(float).tiny

#: Cases per block when the outcomes of finished cases are evaluated.
_OUTCOME_BLOCK = 64


#: What a sweep keeps of one case: the one verdict (:class:`~ctrlbounds.simulation.verdict.Outcome`).
CaseOutcome = Outcome


def outcome_of(response, n=None):
    """The :class:`~ctrlbounds.simulation.verdict.Outcome` of a :class:`~ctrlbounds.CorridorResponse`.

    `n`: the number of plant states (the first `n` states of the response),
    for ``max_abs_x``; None leaves it NaN.  The extrema are the response's,
    taken along its whole trajectory.
    """
    x = None if n is None else np.asarray(response.states)[:n]
    return outcome(response.margin, response.signal("u"), response.signal("eps"),
                   response.t_exit, response.exit_channel, x,
                   extrema=(response.min_margin, response.max_abs_eps, response.max_abs_u))


# -- grouping ------------------------------------------------------------------------
def batchable(spec):
    """True when the batched loop integrates `spec`: matrices, continuous-time, and limits
    (if any) constant and without anti-windup; other loops run one by one."""
    limits = spec.limits
    return (spec.model is not None and spec.law is not None and not spec.sampled
            and (limits is None or (limits.anti_windup is None and limits.constant)))


def group_key(spec):
    """Key of the group a fusable closed loop belongs to.

    Cases with equal keys have state vectors of one size and the same
    nonlinearity function, so their right-hand sides stack.  The numbers
    (plant and controller matrices) and the transform may differ.
    """
    model, law = spec.model, spec.law
    nonlinearity = None if model.G is None else structure_key(model.nonlinearity)
    return (model.n, model.v, model.l, model.k, law.order, nonlinearity, spec.limits is not None)


# -- the vectorized right-hand side -----------------------------------------------------
class _Nonlinearity:
    """``phi(x, t)`` of a group, called on all rows at once when it allows.

    The model's callable is documented for one state ``x`` of shape
    ``(n,)`` and one time.  Called with ``x`` of shape ``(n, rows)`` and
    ``t`` of shape ``(rows,)`` a componentwise function such as
    ``np.sin(x)`` returns ``(k, rows)``; this is checked once against
    row-by-row calls, and a callable that does not vectorize is called row
    by row.
    """

    def __init__(self, func, n, k):
        self.func, self.n, self.k = func, n, k
        self.vectorized = self._check_vectorized()

    def _check_vectorized(self):
        rng = np.random.default_rng(12345)
        x, t = rng.normal(size=(self.n, 3)), np.array([0.0, 0.7, 1.3])
        try:
            with np.errstate(all="ignore"):
                batched = np.asarray(self.func(x, t), dtype=float)
        except Exception:  # noqa: BLE001 - any failure means "not vectorized"
            return False
        if batched.shape != (self.k, 3):
            return False
        rows = self._rows(x, t)
        return bool(np.allclose(batched, rows, rtol=1e-13, atol=1e-15))

    def _rows(self, x, t):
        return np.stack([np.asarray(self.func(x[:, j], float(t[j])), dtype=float).reshape(self.k)
                         for j in range(t.size)], axis=1)

    def __call__(self, x, t):
        """``phi`` at the columns of ``x`` (n, rows); returns (k, rows)."""
        if self.vectorized:
            return np.asarray(self.func(x, t), dtype=float)
        return self._rows(x, t)

    def jacobian(self, x, t):
        """Forward-difference ``dphi/dx`` at the columns of ``x`` (n, rows): (k, n, rows)."""
        n, rows = x.shape
        step = 1.5e-8 * np.maximum(1.0, np.abs(x))                      # (n, rows)
        points = np.repeat(x[:, None, :], n + 1, axis=1)                # (n, n + 1, rows)
        points[np.arange(n), 1 + np.arange(n)] += step
        values = self(points.reshape(n, -1), np.tile(t, n + 1)).reshape(self.k, n + 1, rows)
        return (values[:, 1:] - values[:, :1]) / step[None]


def _matvec(M, columns):
    """``sum_k M[:, k] * columns[k]`` for ``M`` (i, j, rows) and ``columns`` (j, rows)."""
    return np.einsum("ijr,jr->ir", M, columns)


@dataclass(frozen=True)
class _TimeParts:
    """What the right-hand side needs of the rows' times.

    Transform data, disturbance samples and the gathered case matrices.

    ``data[k]`` is ``phis[k].time_data`` at the times of the rows of
    transform ``k`` (in row order), None when it has no rows.
    """

    t: np.ndarray
    cases: np.ndarray
    owners: np.ndarray
    data: tuple
    sample: np.ndarray = None
    picked: dict = None

    def subset(self, rows):
        """The parts of the rows `rows` (an increasing index array)."""
        owners = self.owners[rows]
        data = tuple(None if d is None else _take_rows(d, self._positions(k, rows, owners))
                     for k, d in enumerate(self.data))
        return _TimeParts(self.t[rows], self.cases[rows], owners, data,
                          None if self.sample is None else self.sample[..., rows],
                          {k: M[..., rows] for k, M in self.picked.items()})

    def _positions(self, k, rows, owners):
        """Positions in ``data[k]`` of the rows `rows` of transform `k`."""
        if len(self.data) == 1:
            return rows
        return np.searchsorted(np.flatnonzero(self.owners == k), rows[owners == k])


def _take_rows(arrays, positions):
    """The columns `positions` (last axis) of each array of `arrays`."""
    return tuple(np.asarray(a)[..., positions] for a in arrays)


class BatchLoop:
    """Stacked fused right-hand side of closed loops of one group.

    The per-case matrices are stored with the case index last, ``(i, j, N)``,
    and the right-hand side works on columns ``(size, rows)``: products of
    many tiny matrices are fastest as a few long vector operations.

    Parameters
    ----------
    specs : sequence of ClosedLoopSpec
        Fusable specs with equal :func:`group_key`.
    signal : Signal
        The disturbance shared by all cases (size ``l``).

    Attributes
    ----------
    loops : list of EpsLoop
        One per case (its coordinates and signals).
    size : int
        Dimension of ``w = (z, eps, xi)``.
    """

    def __init__(self, specs, signal):
        self.loops = [EpsLoop(spec.plant_dynamics, spec.transform, spec.controller_dynamics)
                      for spec in specs]  # the limits are the batch's own (sat below)
        first = self.loops[0]
        self.n, self.v, self.nz, self.size = first.n, first.v, first.p, first.size
        self.l = first.model.l
        self.signal = signal
        maps = [loop.linear_map() for loop in self.loops]
        has_g = first.model.G is not None
        matrices = {
            "H": [H for H, _ in maps],
            "W": [np.hstack([loop.Wz, loop.Wy]) for loop in self.loops],
        }
        if has_g:
            matrices["MG"] = [MG for _, MG in maps]
        self.law_maps = [control_rows(loop.law, loop.Wz, loop.Wy, loop.q) for loop in self.loops]
        self.limited = specs[0].limits is not None
        if self.limited:
            # [M x'; xi'] = H_free [c; f] + [M B; 0] sat(U c): the input rows taken out of H
            matrices["MB"], matrices["U"] = [], []
            for loop, U, H in zip(self.loops, self.law_maps, matrices["H"]):
                MB = np.vstack([loop.N, loop.model.L]) @ loop.model.B
                H[: self.n, : U.shape[1]] -= MB @ U
                matrices["MB"].append(MB)
                matrices["U"].append(U)
            bounds = [spec.limits.at(0.0) for spec in specs]
            self.u_low = np.stack([lo for lo, _ in bounds], axis=-1)          # (m, N)
            self.u_high = np.stack([hi for _, hi in bounds], axis=-1)
        self._matrices = {name: np.ascontiguousarray(np.stack(mats, axis=-1))
                          for name, mats in matrices.items()}
        self._gathered = {}
        self.nonlinearity = (_Nonlinearity(first.model.nonlinearity, first.n, first.model.k)
                             if has_g else None)
        self._transform_groups()

    def _pick(self, cases):
        """The per-case matrices of the rows `cases`, ``{name: (i, j, rows)}``.

        The explicit solver calls the right-hand side with the same rows for
        every stage of a step, so the last few gathers are kept (the Radau
        solver gathers once per step through :meth:`at`).
        """
        if cases.size == len(self.loops) and cases[0] == 0 and cases[-1] == cases.size - 1:
            return self._matrices
        key = (cases.size, int(cases[0]), int(cases[-1]))
        hit = self._gathered.get(key)
        if hit is not None and np.array_equal(hit[0], cases):
            return hit[1]
        picked = {name: M[:, :, cases] for name, M in self._matrices.items()}
        if len(self._gathered) > 8:
            self._gathered.clear()
        self._gathered[key] = (cases.copy(), picked)
        return picked

    def _transform_groups(self):
        """Cases grouped by transform: equal transforms (:func:`structure_key`) share one."""
        phis, index, keys = [], {}, {}
        owner = np.empty(len(self.loops), dtype=int)
        for i, loop in enumerate(self.loops):
            key = keys.get(id(loop.phi))
            if key is None:  # the same object needs no walk through its contents
                key = keys[id(loop.phi)] = structure_key(loop.phi)
            owner[i] = index.setdefault(key, len(phis))
            if owner[i] == len(phis):
                phis.append(loop.phi)
        self.phis, self.owner = phis, owner

    def exit_limits(self, t0, exit_margin):
        """``|eps|`` at which each case counts as having left, shape (N, v)."""
        per_phi = [thresholds(phi, t0, exit_margin) for phi in self.phis]
        return np.stack([per_phi[k] for k in self.owner])

    def _per_transform(self, func, parts, *arrays):
        """``func(phi, data, *columns)`` for each transform's rows.

        Each array (., rows) is split by the rows' owners.

        `data` is the transform's :meth:`~ctrlbounds.Transform.time_data` at
        its rows (from `parts`).  Returns the tuple of (v, rows) arrays that
        `func` returns, assembled over the rows of every transform.
        """
        if len(self.phis) == 1:
            return func(self.phis[0], parts.data[0], *arrays)
        out = None
        for k, phi in enumerate(self.phis):
            rows = np.flatnonzero(parts.owners == k)
            if rows.size:
                values = func(phi, parts.data[k], *(a[..., rows] for a in arrays))
                out = out or tuple(np.empty((v.shape[0], parts.owners.size)) for v in values)
                for target, value in zip(out, values):
                    target[:, rows] = value
        return out

    def at(self, t, cases):
        """The right-hand side at fixed times: ``f(X, rows)`` for the rows `rows` of `t`, `cases`.

        The batch solvers evaluate the stages of a step, whose times do not
        change over the Newton iterations, many times; everything that
        depends on the times only (the bounds and their derivatives, the
        disturbance, the gathered case matrices) is evaluated here once.
        ``rows=None`` means all rows.
        """
        parts = self._time_parts(t, cases)

        def rhs(X, rows=None):
            return self._rhs(X, parts if rows is None else parts.subset(rows))

        return rhs

    def _time_parts(self, t, cases):
        """What depends on the rows' times only (once per step)."""
        owners = self.owner[cases]
        if len(self.phis) == 1:
            data = (self.phis[0].time_data(t),)
        else:
            data = tuple(phi.time_data(t[owners == k]) if np.any(owners == k) else None
                         for k, phi in enumerate(self.phis))
        sample = self.signal.sample(t) if self.l else None
        return _TimeParts(t, cases, owners, data, sample, self._pick(cases))

    def _parts(self, X, parts):
        """Shared pieces of :meth:`rhs` and :meth:`jacobian` on columns."""
        nz, n = self.nz, self.n
        w = X.T                                                        # (size, rows)
        eps = np.ascontiguousarray(w[nz:n])
        y, p, d_t = self._per_transform(lambda phi, data, e: phi.evaluate_on(e, data),
                                        parts, eps)
        picked = parts.picked
        columns = [w, y] + ([parts.sample] if self.l else [])
        lin = _matvec(picked["H"], np.concatenate(columns, axis=0))      # (size, rows)
        if self.limited:  # the plant receives sat(u), clipped per case (issue 19)
            demand = _matvec(picked["U"], np.concatenate([w, y], axis=0))   # (m, rows)
            lo, hi = self.u_low[:, parts.cases], self.u_high[:, parts.cases]
            lin[:n] += _matvec(picked["MB"], np.minimum(np.maximum(demand, lo), hi))
        x = None
        if self.nonlinearity is not None:
            x = _matvec(picked["W"], np.concatenate([w[:nz], y], axis=0))  # (n, rows)
            lin[:n] += _matvec(picked["MG"], self.nonlinearity(x, parts.t))
        return w, y, p, d_t, picked, lin, x

    def _rhs(self, X, parts):
        nz, n = self.nz, self.n
        _, _, p, d_t, _, out, _ = self._parts(X, parts)
        # (2_3); d_eps underflows to 0 only far beyond the exit threshold.
        out[nz:n] = (out[nz:n] - d_t) / np.maximum(p, _TINY)
        return out.T

    def rhs(self, t, X, cases):
        """``w'`` of the rows ``X`` (rows, size) of cases `cases` at times `t`."""
        return self._rhs(X, self._time_parts(t, cases))

    __call__ = rhs

    def jacobian(self, t, X, cases):
        """``dw'/dw`` of the rows, shape (rows, size, size).

        Exact but for the nonlinearity's Jacobian (a forward difference).
        The eps rows are ``r / p`` with ``r = (L x')`` minus ``dPhi/dt`` and
        ``p = dPhi/deps``; near a bound ``1/p`` grows like ``e^|eps|``, so
        their eps columns are formed analytically:
        ``d(r/p)/deps = (dr/deps)/p - (r/p) d(ln p)/deps``, eq. (2_3).
        """
        nz, n, size, v = self.nz, self.n, self.size, self.v
        parts = self._time_parts(t, cases)
        w, y, p, d_t, picked, lin, x = self._parts(X, parts)
        dt_deps, dlogp = self._per_transform(lambda phi, data, e, tt: phi.curvature(e, tt, data),
                                             parts, np.ascontiguousarray(w[nz:n]), t)
        H = picked["H"]
        if self.limited:  # d sat(u)/du = 1 where the limit is not active, 0 where it is
            U = picked["U"]
            demand = _matvec(U, np.concatenate([w, y], axis=0))
            active = ((demand > self.u_low[:, cases]) & (demand < self.u_high[:, cases]))
            H = H[:, : size + v].copy()
            H[:n] += np.einsum("imr,mjr->ijr", picked["MB"] * active[None], U)
        J = H[:, :size].copy()                                          # (size, size, rows)
        J[:, nz:n] += H[:, size:size + v] * p[None]
        if x is not None:
            W = picked["W"]
            dphi = self.nonlinearity.jacobian(x, t)                     # (k, n, rows)
            coupling = np.einsum("ijr,jmr->imr", np.einsum("ikr,kjr->ijr", picked["MG"], dphi),
                                 W)                                     # (n, n, rows)
            J[:n, :nz] += coupling[:, :nz]
            J[:n, nz:n] += coupling[:, nz:] * p[None]
        p_safe = np.maximum(p, _TINY)
        rate = (lin[nz:n] - d_t) / p_safe
        J[nz:n] /= p_safe[:, None]
        diagonal = np.arange(v)
        J[nz + diagonal, nz + diagonal] -= dt_deps + rate * dlogp
        return J.transpose(2, 0, 1)

    def applied(self, u, cases):
        """``sat(u)`` of ``(r, m, M)`` demands of the cases `cases`: what the plants received."""
        if not self.limited:
            return u
        lo, hi = self.u_low[:, cases].T[:, :, None], self.u_high[:, cases].T[:, :, None]
        return np.minimum(np.maximum(u, lo), hi)

    def event(self, limits):
        """Exit event ``limit - |eps|`` per channel (terminal, direction -1): the verdict's test."""
        return leaving_batch(slice(self.nz, self.n), limits)

    def initial_states(self, x0s, t0):
        """``w0 = (N x0, Phi^-1(L x0, t0), xi0)`` of every case (one inverse per transform)."""
        n, nz, v = self.n, self.nz, self.v
        w0 = np.empty((len(self.loops), self.size))
        outputs = np.empty((v, len(self.loops)))
        for i, (loop, x0) in enumerate(zip(self.loops, x0s)):
            w0[i, :nz] = loop.N @ x0[:n]
            w0[i, n:] = x0[n:]
            outputs[:, i] = loop.model.L @ x0[:n]
        for k, phi in enumerate(self.phis):
            rows = np.flatnonzero(self.owner == k)
            w0[rows, nz:n] = phi.inverse(outputs[:, rows], np.full(rows.size, float(t0))).T
        return w0


# -- integration and outcomes ------------------------------------------------------------
def run_group(specs, x0s, T, signal, *, method, rtol, atol, exit_margin, callback=None):
    """Integrate one group; return a :class:`CaseOutcome` or an error text per case.

    Parameters
    ----------
    specs : list of ClosedLoopSpec
        Fusable specs of one :func:`group_key`.
    x0s : list of ndarray
        Full closed-loop initial states (plant then controller states),
        already checked to start inside the corridor.
    T : ndarray
        Output times (the first is the initial time).
    signal : Signal
        Shared disturbance.
    method : {"Radau", "RK45"}
    rtol, atol, exit_margin : float
        As in :func:`ctrlbounds.simulate`.
    callback : callable, optional
        ``callback(done)`` with the number of finished cases, while the
        stiff solver runs (progress bars).

    Returns
    -------
    list
        Per case, a :class:`CaseOutcome` or a ``str`` describing why the
        batch integrator failed for it while ``|eps|`` was moderate.
    """
    loop = BatchLoop(specs, signal)
    limits = loop.exit_limits(T[0], exit_margin)
    cuts = restart_schedule(T[0], T[-1], [signal] + [phi.corridor for phi in loop.phis])
    observed = StepExtrema(loop)
    solution = SOLVERS[method](
        loop, (T[0], T[-1]), loop.initial_states(x0s, T[0]), t_eval=T, rtol=rtol,
        atol=atol, breakpoints=cuts, event=loop.event(limits), observe=observed,
        **({"jac": loop.jacobian, "callback": callback} if method == "Radau" else {}),
    )
    return _outcomes(loop, solution, limits, observed)


def _outcomes(loop, solution, limits, observed=None):
    """Per-case outcomes from the batch solution, computed as ``cb.simulate`` does.

    The samples of a case are its output times before it stopped, plus the
    exit point for a case that left (the event state); margins come from
    eps (``phi.margin``), exactly, on the same output grid.  A case whose
    integration failed gets the failure message (the sweep then simulates
    it with ``cb.simulate``).  Cases that ran to the end are evaluated
    together, one vectorized call per transform.
    """
    outcomes = [None] * len(loop.loops)
    complete = np.flatnonzero(solution.status == 0)
    for k, phi in enumerate(loop.phis):
        mine = complete[loop.owner[complete] == k]
        # Blocks of cases keep the temporaries small (cache- and allocator-friendly).
        for rows in np.array_split(mine, max(1, -(-mine.size // _OUTCOME_BLOCK))):
            for i, outcome in zip(rows.tolist(),
                                  _complete_outcomes(loop, phi, solution, rows, observed)):
                outcomes[i] = outcome
    return [outcome if outcome is not None else _case_outcome(loop, i, solution, limits[i])
            for i, outcome in enumerate(outcomes)]


def _complete_outcomes(loop, phi, solution, rows, observed=None):
    """Outcomes of the cases `rows` (one transform, every output time), vectorized."""
    if rows.size == 0:
        return []
    nz, n = loop.nz, loop.n
    w = solution.y[rows[0]:rows[-1] + 1]                               # (r, size, M)
    if w.shape[0] != rows.size:
        w = solution.y[rows]
    eps = w[:, nz:n]
    y, margin = phi.output_and_margin(eps, solution.t)
    U = np.stack([loop.law_maps[i] for i in rows.tolist()])             # (r, m, size + v)
    size = w.shape[1]
    u = loop.applied((np.einsum("rmk,rkt->rmt", U[:, :, :size], w)
                      + np.einsum("rmk,rkt->rmt", U[:, :, size:], y)), rows)   # (r, m, M)
    Wz = np.stack([loop.loops[i].Wz for i in rows.tolist()])            # (r, n, nz)
    Wy = np.stack([loop.loops[i].Wy for i in rows.tolist()])            # (r, n, v)
    x = np.einsum("rnk,rkt->rnt", Wz, w[:, :nz]) + np.einsum("rnk,rkt->rnt", Wy, y)
    extrema = _dense_extrema(loop, solution.t, w, rows,
                             (margin.min(axis=1), np.abs(eps).max(axis=1),
                              np.abs(u).max(axis=1) if u.shape[1] else np.zeros(margin[:, 0].shape)),
                             observed)
    return [outcome(margin[r], u[r], eps[r], None, None, x[r], extrema=extrema[r])
            for r in range(rows.size)]


#: Steps of each level of the dense re-integration about a case's extreme.
_DENSE_STEPS = 32


class StepExtrema:
    """The extremes of every case at the batch solver's accepted steps, and the steps about them.

    The batch path's counterpart of the scalar runner's accepted steps
    (:mod:`ctrlbounds.simulation.run`): called after every accepted step
    (the solvers' ``observe``), it keeps per case and per quantity (the
    smallest margin, the largest ``|eps|``, the largest ``|u|``) the best
    value at a step's end, the step's start (time and state) and the end of
    the step after it, the interval where :func:`_dense_extrema` looks.
    """

    def __init__(self, loop):
        N, d = len(loop.loops), loop.size
        self.loop = loop
        self.best = np.full((3, N), np.inf)
        self.t_lo, self.t_hi = np.full((3, N), np.nan), np.full((3, N), np.nan)
        self.w_lo, self.w_hi = np.full((3, N, d), np.nan), np.full((3, N, d), np.nan)
        self.pending = np.zeros((3, N), dtype=bool)

    def __call__(self, cases, t_old, y_old, t_new, y_new):
        if cases.size == 0:
            return
        values = _measure(self.loop, y_new[:, :, None], t_new[:, None], cases)[..., 0]  # (3, r)
        for k in range(3):
            wait = self.pending[k, cases]
            done = cases[wait]
            self.t_hi[k, done], self.w_hi[k, done] = t_new[wait], y_new[wait]
            self.pending[k, done] = False
            better = values[k] < self.best[k, cases]
            hit = cases[better]
            self.best[k, hit] = values[k][better]
            self.t_lo[k, hit], self.w_lo[k, hit] = t_old[better], y_old[better]
            self.t_hi[k, hit], self.w_hi[k, hit] = t_new[better], y_new[better]
            self.pending[k, hit] = True


def _measure(loop, states, times, cases):
    """``(margin, -|eps|, -|u|)`` minimised forms on dense states ``(r, d, P)`` at ``(r, P)``."""
    nz, n, size, v = loop.nz, loop.n, loop.size, loop.v
    r, _, P = states.shape
    eps = states[:, nz:n]                                                    # (r, v, P)
    y, margin = np.empty_like(eps), np.empty((r, v, P))
    owners = loop.owner[cases]
    with np.errstate(all="ignore"):
        for k, phi in enumerate(loop.phis):
            mine = np.flatnonzero(owners == k)
            if mine.size:
                flat = np.ascontiguousarray(eps[mine].transpose(1, 0, 2)).reshape(v, -1)
                at = times[mine].reshape(-1)
                y[mine] = phi.phi(flat, at).reshape(v, mine.size, P).transpose(1, 0, 2)
                margin[mine] = phi.margin(flat, at).reshape(v, mine.size, P).transpose(1, 0, 2)
        U = np.stack([loop.law_maps[i] for i in cases.tolist()])
        u = loop.applied(np.einsum("rmk,rkt->rmt", U[:, :, :size], states)
                         + np.einsum("rmk,rkt->rmt", U[:, :, size:], y), cases)
    peak_u = np.abs(u).max(axis=1) if u.shape[1] else np.zeros((r, P))
    return np.stack([margin.min(axis=1), -np.abs(eps).max(axis=1), -peak_u])  # (3, r, P)


def _dense_extrema(loop, t, w, rows, series, observed=None):
    """``(min margin, max|eps|, max|u|)`` per case between the output times too.

    The verdict's rule (:func:`~ctrlbounds.simulation.verdict.trajectory_extrema`)
    on the batch path: the extreme is taken over the output times and the
    solver's accepted steps (`observed`, a :class:`StepExtrema`); about the
    extreme one, the two intervals next to it are integrated again, all
    cases and the three quantities at once, by classical Runge-Kutta in
    :data:`_DENSE_STEPS` steps on the same right-hand side, then again in
    as many steps about the best point, which a parabola polishes.  A
    re-integration that does not land on the solver's own state at the
    interval's end (to ``1e-6`` relative) is not used.
    """
    r, M = rows.size, t.size
    found = np.column_stack([series[0].min(axis=1), -series[1].max(axis=1),
                             -series[2].max(axis=1)])                        # (r, 3), minimised
    if M < 2:
        return [(a, -b, -c) for a, b, c in found]
    index = np.concatenate([np.argmin(series[0], axis=1), np.argmax(series[1], axis=1),
                            np.argmax(series[2], axis=1)])                   # (3r,)
    quantity, case = np.repeat(np.arange(3), r), np.tile(np.arange(r), 3)
    lo, hi = np.clip(index - 1, 0, M - 1), np.clip(index + 1, 0, M - 1)
    t_lo, t_hi, w_lo, w_hi = t[lo], t[hi], w[case, :, lo], w[case, :, hi]
    if observed is not None:  # an accepted step more extreme than every output time
        better = observed.best[quantity, rows[case]] < found[case, quantity]
        pick = quantity[better], rows[case][better]
        t_lo[better], t_hi[better] = observed.t_lo[pick], observed.t_hi[pick]
        w_lo[better], w_hi[better] = observed.w_lo[pick], observed.w_hi[pick]
        found[case[better], quantity[better]] = observed.best[pick]
    grid, states = _rk4(loop, t_lo, t_hi, w_lo, rows[case])                 # (3r, P), (3r, d, P)
    landed = np.all(np.abs(states[:, :, -1] - w_hi) <= 1e-6 * (1.0 + np.abs(w_hi)), axis=1)
    landed &= np.all(np.isfinite(states[:, :, -1]), axis=1) & (t_hi > t_lo)
    values = _measure(loop, states, grid, rows[case])[quantity, np.arange(3 * r)]   # (3r, P)
    j = np.clip(np.argmin(values, axis=1), 1, grid.shape[1] - 2)
    pick = np.arange(3 * r)
    grid, states = _rk4(loop, grid[pick, j - 1], grid[pick, j + 1], states[pick, :, j - 1],
                        rows[case])                                          # the zoom
    values = _measure(loop, states, grid, rows[case])[quantity, np.arange(3 * r)]
    for i in np.flatnonzero(landed).tolist():
        found[case[i], quantity[i]] = min(found[case[i], quantity[i]], _lowest(grid[i], values[i]))
    return [(a, -b, -c) for a, b, c in found]


def _rk4(loop, t_lo, t_hi, X, cases):
    """Classical Runge-Kutta from `t_lo` to `t_hi` per row: the grids and the states on them."""
    h = ((t_hi - t_lo) / _DENSE_STEPS)[:, None]
    states, X = [X], X.copy()
    with np.errstate(all="ignore"):
        for j in range(_DENSE_STEPS):
            t = t_lo + j * h[:, 0]
            k1 = loop.rhs(t, X, cases)
            k2 = loop.rhs(t + h[:, 0] / 2, X + h / 2 * k1, cases)
            k3 = loop.rhs(t + h[:, 0] / 2, X + h / 2 * k2, cases)
            k4 = loop.rhs(t + h[:, 0], X + h * k3, cases)
            X = X + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
            states.append(X)
    grid = t_lo[:, None] + h * np.arange(_DENSE_STEPS + 1)[None]
    return grid, np.stack(states, axis=-1)


def _case_outcome(loop, i, solution, limit):
    fused = loop.loops[i]
    valid = ~np.isnan(solution.y[i, 0])
    t, w = solution.t[valid], solution.y[i][:, valid]
    status = int(solution.status[i])
    exit_time = None
    if status == 1:
        exit_time = float(solution.t_event[i])
        keep = t < exit_time
        t = np.append(t[keep], exit_time)
        w = np.hstack([w[:, keep], solution.y_event[i][:, None]])
    if status < 0:
        # A failure of the batch integrator is never taken as a verdict: the
        # case is simulated again by cb.simulate (the sweep does that when
        # it gets a message).  Typically the output rides its bound within
        # ~1e-13 of the width and the step falls to the spacing of floats at
        # a segment start; LSODA then often carries on inside (three corners
        # of Example 6's box: margins 1.5e-14 to 4e-14), and where it fails
        # too, cb.simulate's rule decides (|eps| past half the threshold:
        # an exit).
        return (f"the batch integrator failed at t={float(solution.t_end[i]):.9g}: "
                f"{solution.message[i]}")
    eps = w[loop.nz:loop.n]
    y = fused.phi.phi(eps, t)
    u = loop.applied((loop.law_maps[i] @ np.vstack([w, y]))[None], np.array([i]))[0]
    channel = None if exit_time is None else exit_channel(eps[:, -1], limit)
    x = fused.Wz @ w[:loop.nz] + fused.Wy @ y
    return outcome(fused.phi.margin(eps, t), u, eps, exit_time, channel, x)
