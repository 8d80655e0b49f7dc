"""A sweep's groups of closed loops integrated together, and their verdicts.

The group's right-hand side is :class:`~ctrlbounds.engine.batch.BatchLoop`;
:func:`run_group` integrates it with the stiff batch solver
(:func:`~ctrlbounds.integrators.batch_radau.solve_batch_radau`, or
``"RK45"``), with the exit test of :mod:`ctrlbounds.simulation.verdict` as
the terminal event, and returns per-case outcomes computed as
:func:`ctrlbounds.simulate` does: margins from eps on the same output grid,
the exit point appended, and the extrema along the whole trajectory
(:class:`StepExtrema` at the solver's accepted steps, :func:`_refine_extrema`
between them).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ..engine.batch import BatchLoop, batchable, group_key
from ..integrators.batch_radau import solve_batch_radau
from ..integrators.batch_rk import solve_batch
from ..simulation.schedule import restart_schedule
from ..simulation.verdict import (Outcome, exit_channel, leaving_batch, lowest as _lowest,
                                  outcome, thresholds)

__all__ = ["CaseOutcome", "BatchLoop", "batchable", "group_key", "exit_limits", "outcome_of",
           "run_group", "StepExtrema", "SOLVERS"]

#: Batch solvers by name: the stiff default and the explicit one.
SOLVERS = {"Radau": solve_batch_radau, "RK45": solve_batch}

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
# -- integration and outcomes ------------------------------------------------------------
def exit_limits(loop, t0, exit_margin):
    """The exit thresholds of a batch's cases, ``(N, v)``."""
    per_phi = [thresholds(phi, t0, exit_margin) for phi in loop.phis]
    return np.stack([per_phi[k] for k in loop.owner])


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
    limits = exit_limits(loop, T[0], exit_margin)
    cuts = restart_schedule(T[0], T[-1], [signal] + [phi.corridor for phi in loop.phis])
    observed = StepExtrema(loop)
    solution = SOLVERS[method](
        loop, (T[0], T[-1]), loop.initial_states(x0s, T[0]), t_eval=T, rtol=rtol,
        atol=atol, breakpoints=cuts, event=leaving_batch(slice(loop.nz, loop.n), limits),
        observe=observed,
        **({"jac": loop.rhs_and_jacobian, "callback": callback} if method == "Radau" else {}),
    )
    return _outcomes(loop, solution, limits, observed)


def _outcomes(loop, solution, limits, observed=None):
    """Per-case outcomes from the batch solution, computed as ``cb.simulate`` does.

    The samples of a case are its output times before it stopped, plus the
    exit point for a case that left (the event state); margins come from
    eps (``phi.margin``), exactly, on the same output grid.  A case whose
    integration failed gets the failure message (the sweep then simulates
    it with ``cb.simulate``).  Cases that ran to the end are evaluated
    together: the samples in blocks of :data:`_OUTCOME_BLOCK` cases, one
    vectorized call per transform, then the extrema between the samples of
    all of them at once (:func:`_refine_extrema`).
    """
    outcomes = [None] * len(loop.loops)
    complete = np.flatnonzero(solution.status == 0)
    pieces = []
    for k, phi in enumerate(loop.phis):
        mine = complete[loop.owner[complete] == k]
        # Blocks of cases keep the temporaries small (cache- and allocator-friendly).
        for rows in np.array_split(mine, max(1, -(-mine.size // _OUTCOME_BLOCK))):
            if rows.size:
                pieces.append(_complete_outcomes(loop, phi, solution, rows, observed))
    if pieces:
        rows = np.concatenate([piece[0] for piece in pieces])
        found = _refine_extrema(loop, rows, *(np.concatenate([piece[2][j] for piece in pieces])
                                              for j in range(5)))
        samples = [o for piece in pieces for o in piece[1]]
        for i, sampled, extrema in zip(rows.tolist(), samples, found.tolist()):
            outcomes[i] = _with_extrema(sampled, extrema)
    return [outcome if outcome is not None else _case_outcome(loop, i, solution, limits[i])
            for i, outcome in enumerate(outcomes)]


def _with_extrema(sampled, extrema):
    """`sampled` (an Outcome of the samples) with the trajectory's extrema ``(r, 3)`` row.

    The rule of ``outcome(..., extrema=)``: an extremum replaces the samples' when
    more extreme (`extrema` holds the minimised forms ``(margin, -|eps|, -|u|)``).
    """
    margin, eps, u = extrema[0], -extrema[1], -extrema[2]
    return dataclasses.replace(sampled, min_margin=min(sampled.min_margin, margin),
                               max_abs_eps=max(sampled.max_abs_eps, eps),
                               max_abs_u=max(sampled.max_abs_u, u))


def _complete_outcomes(loop, phi, solution, rows, observed=None):
    """The sampled outcomes of the cases `rows` (one transform, every output time).

    Returns ``(rows, outcomes, intervals)``: the outcomes from the samples
    alone and the intervals about each case's extremes
    (:func:`_extreme_intervals`), for :func:`_refine_extrema`.
    """
    nz, n = loop.nz, loop.n
    w = solution.y[rows[0]:rows[-1] + 1]                               # (r, size, M)
    if w.shape[0] != rows.size:
        w = solution.y[rows]
    eps = w[:, nz:n]
    y, margin = phi.output_and_margin(eps, solution.t)
    U = loop.law_stack[rows]                                           # (r, m, size + v)
    size = w.shape[1]
    u = loop.applied((np.einsum("rmk,rkt->rmt", U[:, :, :size], w)
                      + np.einsum("rmk,rkt->rmt", U[:, :, size:], y)), rows)   # (r, m, M)
    Wz = np.stack([loop.loops[i].Wz for i in rows.tolist()])            # (r, n, nz)
    Wy = np.stack([loop.loops[i].Wy for i in rows.tolist()])            # (r, n, v)
    x = np.einsum("rnk,rkt->rnt", Wz, w[:, :nz]) + np.einsum("rnk,rkt->rnt", Wy, y)
    series = (margin.min(axis=1), np.abs(eps).max(axis=1),
              np.abs(u).max(axis=1) if u.shape[1] else np.zeros(margin[:, 0].shape))
    intervals = _extreme_intervals(solution.t, w, rows, series, observed)
    return rows, [outcome(margin[r], u[r], eps[r], None, None, x[r]) for r in range(rows.size)], \
        intervals


#: Steps of each level of the dense re-integration about a case's extreme.
_DENSE_STEPS = 32

#: Cases per block of the dense re-integration (``3 (_DENSE_STEPS + 1)`` states each).
_REFINE_BLOCK = 4096


class StepExtrema:
    """The cases' extremes at the batch solver's accepted steps.

    And the steps about them.

    The batch path's counterpart of the scalar runner's accepted steps
    (:mod:`ctrlbounds.simulation.run`): called after every accepted step
    (the solvers' ``observe``), it keeps per case and per quantity (the
    smallest margin, the largest ``|eps|``, the largest ``|u|``) the best
    value at a step's end, the step's start (time and state) and the end of
    the step after it, the interval where :func:`_refine_extrema` looks.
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
            mine = np.flatnonzero(owners == k) if len(loop.phis) > 1 else slice(None)
            flat = np.ascontiguousarray(eps[mine].transpose(1, 0, 2)).reshape(v, -1)
            if flat.size:
                at = times[mine].reshape(-1)
                count = flat.shape[1] // P
                y[mine] = phi.phi(flat, at).reshape(v, count, P).transpose(1, 0, 2)
                margin[mine] = phi.margin(flat, at).reshape(v, count, P).transpose(1, 0, 2)
        U = loop.law_stack[cases]
        u = loop.applied(np.einsum("rmk,rkt->rmt", U[:, :, :size], states)
                         + np.einsum("rmk,rkt->rmt", U[:, :, size:], y), cases)
    peak_u = np.abs(u).max(axis=1) if u.shape[1] else np.zeros((r, P))
    return np.stack([margin.min(axis=1), -np.abs(eps).max(axis=1), -peak_u])  # (3, r, P)


def _extreme_intervals(t, w, rows, series, observed=None):
    """Where each case's extremes lie: ``(found, t_lo, t_hi, w_lo, w_hi)``.

    The verdict's rule (:func:`~ctrlbounds.simulation.verdict.trajectory_extrema`)
    on the batch path: the extreme is taken over the output times and the
    solver's accepted steps (`observed`, a :class:`StepExtrema`); `found`
    ``(r, 3)`` holds it (minimised forms ``(margin, -|eps|, -|u|)``), the
    others the interval about it, one row per case and quantity
    (quantity-major: rows ``q r + i``), where :func:`_refine_extrema` looks.
    """
    r, M = rows.size, t.size
    found = np.column_stack([series[0].min(axis=1), -series[1].max(axis=1),
                             -series[2].max(axis=1)])                        # (r, 3), minimised
    if M < 2:  # no interval about a sample: nothing to refine
        none = np.full((r, 3), np.nan)
        return found, none, none, np.full((r, 3, w.shape[1]), np.nan), np.full((r, 3, w.shape[1]), np.nan)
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
    return found, t_lo.reshape(3, r).T, t_hi.reshape(3, r).T, \
        w_lo.reshape(3, r, -1).transpose(1, 0, 2), w_hi.reshape(3, r, -1).transpose(1, 0, 2)


def _refine_extrema(loop, rows, found, t_lo, t_hi, w_lo, w_hi):
    """The extremes `found` ``(r, 3)`` of the cases `rows` polished between the samples.

    About each extreme (the intervals of :func:`_extreme_intervals`, ``(r, 3)``
    and ``(r, 3, d)``), the two intervals next to it are integrated again,
    all cases and the three quantities at once (in blocks of
    :data:`_REFINE_BLOCK` cases), by classical Runge-Kutta in
    :data:`_DENSE_STEPS` steps on the same right-hand side, then again in
    as many steps about the best point, which a parabola polishes.  A
    re-integration that does not land on the solver's own state at the
    interval's end (to ``1e-6`` relative) is not used.  Returns the
    polished ``(r, 3)`` minimised forms.
    """
    found = found.copy()
    if t_lo.size == 0:
        return found
    for block in np.array_split(np.arange(rows.size), -(-rows.size // _REFINE_BLOCK)):
        found[block] = _refine_block(loop, rows[block], found[block], t_lo[block],
                                     t_hi[block], w_lo[block], w_hi[block])
    return found


def _refine_block(loop, rows, found, t_lo, t_hi, w_lo, w_hi):
    """:func:`_refine_extrema` of one block (rows quantity-major inside)."""
    r = rows.size
    t_lo, t_hi = t_lo.T.ravel(), t_hi.T.ravel()                              # (3r,)
    w_lo, w_hi = w_lo.transpose(1, 0, 2).reshape(3 * r, -1), w_hi.transpose(1, 0, 2).reshape(3 * r, -1)
    quantity, case = np.repeat(np.arange(3), r), np.tile(np.arange(r), 3)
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
    return found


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
