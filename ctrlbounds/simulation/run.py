"""The one run of a closed loop: continuous or sampled, limited, noisy.

:func:`run_loop` integrates the loop in eps-coordinates
(:mod:`ctrlbounds.engine.loop`) segment by segment between the restarts of
:func:`~ctrlbounds.simulation.schedule.restart_schedule` (corridor kinks,
disturbance and noise breakpoints, kinks of the input limits and, for a
sampled controller, the sample instants), each segment by
:func:`~ctrlbounds.integrators.stepping.integrate_segment` with the exit
test of :mod:`~ctrlbounds.simulation.verdict` as a terminal event.

A sampled controller is the same loop with its input held: at each sample
``t_k`` the :class:`~ctrlbounds.engine.sampled.Sampler` reads the state
there and gives ``u_k`` and ``xi[k+1]``; until the next sample the plant
receives ``u_k`` and the controller's state is frozen.  Between two samples
the output is integrated in eps-coordinates with the exit event, like any
other segment, so that an exit between two samples is found: in
eps-coordinates leaving is ``|eps|`` growing without bound in finite time,
which no accepted step can step over (the guarantee of
``docs/simulation.md``).

The verdict is taken along the whole trajectory: the solver's accepted
steps are kept, the extrema of the margin, ``|eps|`` and ``|u|`` are
located between them (:func:`~ctrlbounds.simulation.verdict.trajectory_extrema`)
by integrating the two steps about the extreme one again on a dense grid.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import Any, Optional

import numpy as np

from ..engine.sampled import Sampler
from ..integrators.stepping import integrate_segment
from .closed_form import HeldLinear, knot_grid, sample_propagators
from .schedule import merge_tolerance, restart_schedule
from .verdict import (REFINE_POINTS, check_corridor_along, check_corridor_around,
                      exit_channel, leaving, lowest, raise_unless_exit, thresholds,
                      trajectory_extrema)

__all__ = ["run_loop", "sample_times", "Trajectory", "DisturbanceJumpWarning"]


class DisturbanceJumpWarning(UserWarning):
    """A disturbance jumped where no breakpoint was declared.

    It changed a lot between two accepted steps of the solver without a declared breakpoint there.

    Examples
    --------
    A step in ``f`` at ``t = 1`` that was not declared as a breakpoint:

    >>> import warnings
    >>> A, B, L = [[0.0]], [[1.0]], [[1.0]]
    >>> clsys = cb.closed_loop(cb.linear_plant(A, B, L, D=[[1.0]]),
    ...                        cb.eps_transform(cb.Corridor(-1.0, 1.0)),
    ...                        cb.state_feedback(A, B, L, K=2.0))
    >>> with warnings.catch_warnings(record=True) as caught:
    ...     warnings.simplefilter("always")
    ...     resp = cb.simulate(clsys, 2.0, x0=[0.0], f=lambda t: 5.0 * (t >= 1.0))
    >>> [w.category.__name__ for w in caught]
    ['DisturbanceJumpWarning']
    >>> step = cb.FunctionSignal(lambda t: 5.0 * (t >= 1.0), breakpoints=[1.0])
    >>> resp = cb.simulate(clsys, 2.0, x0=[0.0], f=step)    # declared: no warning
    """


def sample_times(T, h, max_samples):
    """The samples ``T[0] + k h`` before ``T[-1]``, at most `max_samples`."""
    span = float(T[-1] - T[0])
    count = span / h * (1 - 1e-12)
    if not count <= max_samples:
        raise ValueError(
            f"the sampling period h={h!r} gives {count:.3g} samples over the horizon "
            f"{span!r}, more than max_steps={max_samples} (every sample restarts the "
            "integration); lengthen h, shorten T or raise max_steps")
    return T[0] + h * np.arange(max(int(np.ceil(count)), 1))


@dataclass
class _Piece:
    """One integrated segment: its right-hand side, accepted steps and held input."""

    a: float
    b: float
    rhs: Any
    nodes_t: np.ndarray
    nodes_w: np.ndarray
    held: Optional[tuple] = None  # (demand, applied) of a sampled controller


@dataclass(frozen=True)
class Trajectory:
    """What :func:`run_loop` computed for the response.

    Attributes
    ----------
    t : (M,) ndarray
        Output times (the exit time last, after an exit).
    x, xi, y, u, demand, eps : ndarray
        Signals at `t` (``u`` is what the plant received).
    margin : (v, M) ndarray
        Distance to the nearer bound at `t`.
    drift : (v, M) ndarray
    t_exit : float or None
    channel : int or None
    path : str
    extrema : (float, float, float)
        ``(min_margin, max|eps|, max|u|)`` along the whole trajectory.
    """

    t: np.ndarray
    x: np.ndarray
    xi: np.ndarray
    y: np.ndarray
    u: np.ndarray
    demand: np.ndarray
    eps: np.ndarray
    margin: np.ndarray
    drift: np.ndarray
    t_exit: Optional[float]
    channel: Optional[int]
    path: str
    extrema: tuple


def _sample_edges(edges, samples):
    """Which `edges` are sample instants (each sample matched within the merge tolerance)."""
    marks = np.zeros(edges.size, dtype=bool)
    if samples.size:
        index = np.clip(np.searchsorted(edges, samples), 1, edges.size - 1)
        nearer = np.where(np.abs(edges[index - 1] - samples) <= np.abs(edges[index] - samples),
                          index - 1, index)
        close = np.abs(edges[nearer] - samples) <= merge_tolerance(samples)
        marks[nearer[close]] = True
    return marks


def _inverse_on(phi, times):
    """``inverse(y, k, t)``: ``Phi^-1(y, t)`` at ``t = times[k]``, NaN outside the corridor.

    An :class:`~ctrlbounds.EpsTransform` inverts its sigmoid on the bounds
    evaluated once for all `times`; another transform calls its inverse.
    """
    sigmoid = getattr(phi, "sigmoid", None)
    if sigmoid is None or not hasattr(phi, "distances"):
        return lambda y, k, t: phi.inverse(y, t)
    lower, upper = phi.corridor.lower(times), phi.corridor.upper(times)
    width = upper - lower

    def inverse(y, k, t):
        return sigmoid.inverse((y - lower[:, k]) / width[:, k], (upper[:, k] - y) / width[:, k])

    return inverse


def _snap(T, edges):
    """Output times within the merge tolerance of a restart moved onto it.

    An output time one ulp before a sample instant belongs to the sample
    that starts there (its state is the restart's); the response keeps the
    times as given.
    """
    index = np.clip(np.searchsorted(edges, T), 1, edges.size - 1)
    snapped = np.array(T, dtype=float)
    for side in (index - 1, index):
        close = np.abs(edges[side] - T) <= merge_tolerance(T)
        snapped[close] = edges[side][close]
    return snapped


class _Runner:
    """The segment loop of :func:`run_loop` and the signals of its pieces."""

    def __init__(self, spec, loop, signal, noise, options, t0):
        self.loop, self.signal, self.noise, self.options = loop, signal, noise, options
        self.phi = loop.phi
        self.sampler = (Sampler(loop, spec.sample_period, spec.discrete, noise)
                        if spec.sampled else None)
        self.limit = thresholds(self.phi, t0, options.exit_margin)
        self.budget = options.max_steps  # accepted steps left for the whole run
        self.pieces = []

    # -- integration ------------------------------------------------------------------
    def segments(self, T, samples):
        phi, loop = self.phi, self.loop
        noise = None if self.sampler is not None else self.noise
        inner = restart_schedule(T[0], T[-1], [self.signal, phi.corridor, noise, loop.limits],
                                 extra=samples[1:])
        edges = np.concatenate([[T[0]], inner, [T[-1]]])
        return edges, _sample_edges(edges, samples)

    def run(self, T, X0, samples, watch):
        """The whole run: ``(t, W, owner, t_exit)`` at the output times (owner: the piece)."""
        loop = self.loop
        w = loop.initial_state(X0[: loop.n], X0[loop.n:], T[0])
        edges, is_sample = self.segments(T, samples)
        t, W, owner, t_exit, _ = self.integrate(edges, is_sample, T, _snap(T, edges), w, watch)
        return t, W, owner, t_exit

    def integrate(self, edges, is_sample, T, snapped, w, watch, held=None):
        """Segments ``edges[j], edges[j+1]``; a sample edge reads the controller.

        Returns ``(t, W, owner, t_exit, w_end)`` for the output times `T`
        (integrated at `snapped`) in ``[edges[0], edges[-1]]``.
        """
        loop, options = self.loop, self.options
        g = leaving(loop.eps, self.limit)
        times, states, owner, exit_time = [], [], [], None
        pending = None
        for j, (a, b) in enumerate(zip(edges[:-1].tolist(), edges[1:].tolist())):
            last = j == edges.size - 2
            mask = (snapped >= a) & ((snapped <= b) if last else (snapped < b))
            keep, wanted = snapped[mask], T[mask]
            disturbance = watch.recording(self.signal, a, b)
            if self.sampler is not None:
                if is_sample[j]:
                    w, held, pending = self._sample(a, b, w, pending)
                rhs = loop.make_rhs(disturbance, held=held[1])
            elif self.noise is not None:
                rhs = loop.make_rhs(disturbance, noise=self.noise.on_segment(a, b))
            else:
                rhs = loop.make_rhs(disturbance)
            ends = keep if keep.size and keep[-1] == b else np.append(keep, b)
            with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
                seg = integrate_segment(rhs, (a, b), w, ends, g, method=options.method,
                                        max_steps=self.budget, nodes=True,
                                        watch=watch if watch.active else None,
                                        **options.solver_settings)
            self.budget -= seg.steps
            self.pieces.append(_Piece(a, b, rhs, seg.nodes_t, seg.nodes_w, held))
            if seg.status != 0:
                check_corridor_around(self.phi.corridor, seg.t[-1] if seg.t.size else a,
                                      seg.t_end, T)
            if seg.status < 0:
                raise_unless_exit(self.phi, seg.w_end[loop.eps], seg.t_end, seg.message,
                                  options.exit_margin)
            if seg.status != 0:  # an exit (1), or a failure while eps blew up (-1)
                exit_time = seg.t_end
                inside = seg.t < exit_time
                times += [wanted[: seg.t.size][inside], [exit_time]]
                states += [seg.y[:, inside], seg.w_end[:, None]]
                owner += [len(self.pieces) - 1] * (int(inside.sum()) + 1)
                self.pieces[-1].b = exit_time
                return (np.concatenate(times), np.concatenate(states, axis=1), np.array(owner),
                        exit_time, seg.w_end)
            times.append(wanted)  # seg.t is `ends`: keep, then b
            states.append(seg.y[:, : keep.size])
            owner += [len(self.pieces) - 1] * keep.size
            w = seg.y[:, -1]
        return (np.concatenate(times), np.concatenate(states, axis=1), np.array(owner),
                exit_time, w)

    # -- a held linear plant in closed form ----------------------------------------------
    def run_linear(self, T, X0, samples, watch, model):
        """The sampled run of ``x' = A x + B u + D f``: closed form, the stepper where unproven.

        Returns a :class:`Trajectory` (None when the first sample is outside).
        Where the closed form is outside at a sample that the event stepper
        saw the run reach inside (a run grazing its bound, the two apart by
        the integration's tolerance), the stepper's verdict holds: the run
        goes on from the sample before on :meth:`integrate` alone.  See
        :mod:`ctrlbounds.simulation.closed_form`.
        """
        loop, phi, options = self.loop, self.phi, self.options
        edges, is_sample = self.segments(T, samples)
        snapped = _snap(T, edges)
        starts = edges[:-1][is_sample[:-1]]
        ends = np.append(starts[1:], T[-1])
        tol = float(merge_tolerance(max(abs(T[0]), abs(T[-1]))))
        knots, first = knot_grid(starts, snapped, ends, edges[1:-1][~is_sample[1:-1]], tol)
        prop = HeldLinear(model, phi.corridor, self.signal, options.exit_margin)
        lengths = np.diff(knots)
        E, GB, nodes = prop.matrices(lengths, tol)
        Phi, Psi, S, index, counts = sample_propagators(E, GB, prop.forcing(knots, lengths, nodes),
                                                        first)
        Xs, U, Udem, XI, done = self._recursion(starts, ends, X0, Phi, Psi, S, counts, prop.L)
        if done == 0:
            return None
        ks = slice(0, done)
        states = (np.einsum("kpab,kb->kpa", Phi[ks], Xs[ks])
                  + np.einsum("kpab,kb->kpa", Psi[ks], U[ks]) + S[ks])
        X = np.empty((int(first[done]) + 1, prop.n))
        valid = index[ks] >= 0
        X[index[ks][valid]] = states[valid]
        sample_of = np.append(np.repeat(np.arange(done), counts[:done]), done - 1)
        held_f = self._held_signal(knots[: X.shape[0]], first[: done + 1])
        ok = prop.proven(knots[: X.shape[0]], X, U[sample_of[:-1]], held_f)
        unproven = np.flatnonzero(~np.logical_and.reduceat(ok, first[:done])) if ok.size \
            else np.zeros(0, dtype=int)
        t_exit, exit_state, exit_sample = None, None, None
        for k in unproven.tolist():
            inner = (edges >= starts[k]) & (edges <= ends[k])
            sub = edges[inner]
            w = loop.initial_state(Xs[k], XI[k], starts[k])
            _, _, _, t_end, w_end = self.integrate(sub, np.zeros(sub.size, dtype=bool),
                                                   np.zeros(0), np.zeros(0), w, watch,
                                                   held=(Udem[k], U[k]))
            if t_end is not None:
                t_exit, exit_state, exit_sample = t_end, w_end, k
                break
        if t_exit is None and done < starts.size:  # the stepper saw sample done - 1 end inside
            return self._continue(T, snapped, edges, is_sample, knots, X, sample_of, U, Udem,
                                  XI, Xs[done - 1], starts[done - 1], first[done - 1], watch,
                                  prop)
        return self._linear_trajectory(T, snapped, knots, X, sample_of, U, Udem, XI, t_exit,
                                       exit_state, exit_sample, prop)

    def _continue(self, T, snapped, edges, is_sample, knots, X, sample_of, U, Udem, XI,
                  x_split, t_split, knot_split, watch, prop):
        """The closed form before `t_split`, the stepper's sampled run from there on."""
        loop = self.loop
        before = snapped < t_split
        k = int(sample_of[knot_split])
        head = self._linear_trajectory(T[before], snapped[before], knots, X[: knot_split + 1],
                                       sample_of, U, Udem, XI, None, None, None, prop)
        later = edges >= t_split
        w = loop.initial_state(x_split, XI[k], t_split)
        t, W, owner, t_exit, _ = self.integrate(edges[later], is_sample[later], T[~before],
                                                snapped[~before], w, watch)
        x, y, demand, u, eps, xi = self.signals(t, W, owner)
        margin = self.phi.margin(eps, t)
        tail = self.extrema(t, W, owner)
        join = lambda a, b: np.concatenate([a, b], axis=-1)  # noqa: E731
        return Trajectory(
            t=join(head.t, t), x=join(head.x, x), xi=join(head.xi, xi), y=join(head.y, y),
            u=join(head.u, u), demand=join(head.demand, demand), eps=join(head.eps, eps),
            margin=join(head.margin, margin), drift=np.zeros((self.phi.v, head.t.size + t.size)),
            t_exit=t_exit, channel=None if t_exit is None else exit_channel(eps[:, -1], self.limit),
            path="sampled", extrema=(min(head.extrema[0], tail[0]), max(head.extrema[1], tail[1]),
                                     max(head.extrema[2], tail[2])))

    def _recursion(self, starts, ends, X0, Phi, Psi, S, counts, L):
        """The controller at every sample over the closed form; stops where y is outside."""
        loop, phi = self.loop, self.phi
        K, n = starts.size, loop.n
        end = np.arange(K), counts
        Phi_end, Psi_end, S_end = Phi[end], Psi[end], S[end]
        m = Psi.shape[-1]
        Xs, U, Udem, XI = np.empty((K, n)), np.empty((K, m)), np.empty((K, m)), np.empty((K, loop.q))
        x, xi, done = np.array(X0[:n], dtype=float), np.array(X0[n:], dtype=float), K
        inverse = _inverse_on(phi, starts)
        for k, (a, b) in enumerate(zip(starts.tolist(), ends.tolist())):
            y = L @ x
            with np.errstate(invalid="ignore", divide="ignore"):
                eps = inverse(y, k, a)
            total = float(np.sum(eps))
            if total - total != 0.0:
                done = k  # outside at this sample: the exit was before it
                break
            f = self.signal.on_segment(a, b)(a) if self.signal.size else np.zeros(0)
            demand, u, xi_next = self.sampler.step(a, x, y, eps, xi.copy(), f)
            Xs[k], U[k], Udem[k], XI[k] = x, u, demand, xi
            x = Phi_end[k] @ x + Psi_end[k] @ u + S_end[k]
            xi = xi_next
        return Xs, U, Udem, XI, done

    def _held_signal(self, knots, first):
        """Per knot interval: True where the disturbance is constant on it."""
        held = np.ones(knots.size - 1, dtype=bool)
        if not self.signal.size:
            return held
        for k in range(first.size - 1):
            a, b = first[k], first[k + 1]
            if self.signal._constant_on(knots[a], knots[b]) is None:
                held[a:b] = [self.signal._constant_on(knots[i], knots[i + 1]) is not None
                             for i in range(a, b)]
        return held

    def _linear_trajectory(self, T, snapped, knots, X, sample_of, U, Udem, XI, t_exit,
                           exit_state, exit_sample, prop):
        """The :class:`Trajectory` of :meth:`run_linear`: outputs on the knots, the exit appended."""
        loop, phi = self.loop, self.phi
        tol = float(merge_tolerance(max(abs(T[0]), abs(T[-1]))))
        rows = np.searchsorted(knots, snapped - tol)
        mask = rows < X.shape[0]
        if t_exit is not None:
            mask &= snapped < t_exit
        t, rows = T[mask], rows[mask]
        kk = sample_of[rows]
        x, u, demand = X[rows].T, U[kk].T, Udem[kk].T
        xi = XI[kk].T if loop.q else np.zeros((0, t.size))
        y = prop.L @ x
        with np.errstate(invalid="ignore", divide="ignore"):
            eps = phi.inverse(y, t) if t.size else np.zeros((phi.v, 0))
        last_knot = X.shape[0]
        if t_exit is not None:
            _, e_exit, xi_exit = loop.split(exit_state)
            y_exit = phi.phi(e_exit, t_exit)
            t = np.append(t, t_exit)
            x = np.column_stack([x, loop.plant_state(exit_state, y_exit)])
            y, eps = np.column_stack([y, y_exit]), np.column_stack([eps, e_exit])
            u = np.column_stack([u, U[exit_sample]])
            demand = np.column_stack([demand, Udem[exit_sample]])
            xi = np.column_stack([xi, XI[exit_sample]]) if loop.q else np.zeros((0, t.size))
            last_knot = int(np.searchsorted(knots, t_exit))
        margin = phi.margin(eps, t)
        channel = None if t_exit is None else exit_channel(eps[:, -1], self.limit)
        check_corridor_along(phi.corridor, knots[: max(last_knot, 1)])
        extrema = self._knot_extrema(knots[:last_knot], X[:last_knot], U[sample_of[:last_knot]])
        if self.pieces:
            more = self.extrema(np.zeros(0), np.zeros((loop.size, 0)), np.zeros(0, dtype=int))
            extrema = (min(extrema[0], more[0]), max(extrema[1], more[1]),
                       max(extrema[2], more[2]))
        return Trajectory(t=t, x=x, xi=xi, y=y, u=u, demand=demand, eps=eps, margin=margin,
                          drift=np.zeros_like(margin), t_exit=t_exit, channel=channel,
                          path="sampled", extrema=extrema)

    def _knot_extrema(self, knots, X, U):
        """``(min margin, max|eps|, max|u|)`` on the knots, the margin polished by a parabola."""
        if knots.size == 0:
            return np.inf, 0.0, 0.0
        y = self.loop.plant.C @ X.T if self.loop.plant.C is not None else X.T
        with np.errstate(invalid="ignore", divide="ignore"):
            eps = self.phi.inverse(y, knots)
        margin = np.min(self.phi.corridor.margin(y, knots), axis=0)
        return (lowest(knots, margin), float(np.max(np.abs(eps))),
                float(np.max(np.abs(U))) if U.size else 0.0)

    def _sample(self, a, b, w, pending):
        """The controller at the sample `a`: the state with its ``xi[k]``, ``(demand, u_k)``."""
        loop = self.loop
        w = np.array(w, dtype=float)
        if pending is not None:
            w[loop.xi] = pending
        _, eps, xi = loop.split(w)
        y = self.phi.phi(eps, a)
        x = loop.plant_state(w, y)
        f = self.signal.on_segment(a, b)(a) if self.signal.size else np.zeros(0)
        demand, applied, xi_next = self.sampler.step(a, x, y, eps.copy(), xi.copy(), f)
        return w, (np.asarray(demand, dtype=float), np.asarray(applied, dtype=float)), xi_next

    # -- signals ----------------------------------------------------------------------
    def signals(self, t, W, owner):
        """``(x, y, demand, u, eps, xi)`` at times `t` of the pieces `owner`."""
        loop = self.loop
        if self.sampler is not None:
            _, eps, xi = loop.split(W)
            y = self.phi.phi(eps, t)
            x = loop.plant_state(W, y)
            demand = np.column_stack([self.pieces[k].held[0] for k in owner]) if t.size \
                else np.zeros((loop.plant.m, 0))
            u = np.column_stack([self.pieces[k].held[1] for k in owner]) if t.size \
                else np.zeros((loop.plant.m, 0))
            return x, y, demand, u, eps, xi
        if self.noise is not None:  # the controller read y + n: its demand point by point
            return loop.actuated_signals(t, W, self.signal, self.noise)
        x, y, demand, eps, xi = loop.signals(t, W, self.signal)
        limits = loop.limits
        if limits is None:
            return x, y, demand, demand, eps, xi
        lo, hi = limits.on(t)                            # the plant receives sat(demand)
        return x, y, demand, np.minimum(np.maximum(demand, lo), hi), eps, xi

    def measures(self, t, W, owner):
        """``(min_k margin, max_k |eps|, max_i |u|)`` at each column."""
        _, _, _, u, eps, _ = self.signals(t, W, owner)
        margin = self.phi.margin(eps, t)
        return (np.min(margin, axis=0), np.max(np.abs(eps), axis=0),
                np.max(np.abs(u), axis=0) if u.shape[0] else np.zeros(t.size))

    def extrema(self, t_out, W_out, owner_out):
        """The trajectory's extrema over accepted steps and output times (see the module)."""
        ts, Ws, owners = [t_out], [W_out], [owner_out]
        for k, piece in enumerate(self.pieces):
            ts.append(piece.nodes_t)
            Ws.append(piece.nodes_w)
            owners.append(np.full(piece.nodes_t.size, k))
        t = np.concatenate(ts)
        order = np.lexsort((t, np.concatenate(owners)))
        t, W, owner = t[order], np.concatenate(Ws, axis=1)[:, order], np.concatenate(owners)[order]
        with np.errstate(all="ignore"):
            values = self.measures(t, W, owner)
        memo = {}

        def refine(i):
            if i not in memo:
                memo[i] = self._refine(t, W, owner, i)
            return memo[i]

        check_corridor_along(self.phi.corridor, t)  # it may close between two samples
        return trajectory_extrema(t, lambda times, rows: tuple(v[rows] for v in values), refine)

    def _refine(self, t, W, owner, i):
        """The two steps about sample `i` integrated again on a dense grid, and the measures."""
        k = owner[i]
        lo = i - 1 if i > 0 and owner[i - 1] == k else i
        hi = i + 1 if i + 1 < t.size and owner[i + 1] == k else i
        if not t[hi] - t[lo] > merge_tolerance(t[hi]):  # steps a few ulps long: nothing between
            return None
        piece, options = self.pieces[k], self.options
        grid = np.linspace(t[lo], t[hi], REFINE_POINTS)
        with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
            seg = integrate_segment(piece.rhs, (t[lo], t[hi]), W[:, lo], grid,
                                    leaving(self.loop.eps, self.limit), method=options.method,
                                    max_steps=options.max_steps, **options.solver_settings)
        if seg.t.size == 0:
            return None
        with np.errstate(all="ignore"):
            return seg.t, self.measures(seg.t, seg.y, np.full(seg.t.size, k))


def run_loop(spec, loop, T, X0, signal, noise, options, watch):
    """Integrate a closed loop over the output times `T`.

    See the module.

    Parameters
    ----------
    spec : ClosedLoopSpec
    loop : EpsLoop
        The loop's right-hand sides (read with the run's parameters).
    T : ndarray
        Output times.
    X0 : ndarray
        Plant state, then controller state.
    signal : Signal
        The disturbance.
    noise : Signal or None
        Measurement noise on ``y``.
    options : SimulationOptions
    watch : object
        Sees the accepted steps (the disturbance jump warning).

    Returns
    -------
    Trajectory
    """
    runner = _Runner(spec, loop, signal, noise, options, T[0])
    samples = (sample_times(T, spec.sample_period, options.max_steps) if spec.sampled
               else np.zeros(0))
    model = spec.model
    if spec.sampled and model is not None and model.G is None:
        closed = runner.run_linear(T, X0, samples, watch, model)
        if closed is not None:
            return closed
        runner = _Runner(spec, loop, signal, noise, options, T[0])  # outside at the first sample
    t, W, owner, t_exit = runner.run(T, X0, samples, watch)
    x, y, demand, u, eps, xi = runner.signals(t, W, owner)
    margin = loop.phi.margin(eps, t)
    channel = None if t_exit is None else exit_channel(eps[:, -1], runner.limit)
    if spec.sampled:
        path = "sampled"
    else:
        path = "matrix" if loop.fused and noise is None else "functions"
    return Trajectory(t=t, x=x, xi=xi, y=y, u=u, demand=demand, eps=eps, margin=margin,
                      drift=loop.drift(t, W), t_exit=t_exit, channel=channel, path=path,
                      extrema=runner.extrema(t, W, owner))


class JumpWatch:
    """Sees every accepted step: warns when a smooth disturbance jumps between two steps.

    The disturbance is not evaluated again: the right-hand side records the
    last value it computed (:meth:`recording`), which for scipy's solvers is
    at the end of the accepted step (the last stage of RK45 and Radau, the
    corrector of LSODA and BDF); a step that ends elsewhere is not checked.
    """

    def __init__(self, signal, jump_warning):
        self.enabled = bool(signal.size) and jump_warning < np.inf
        self.active = False  # on the current segment
        self.jump_warning = jump_warning
        self.scale = 0.0
        self.memo = [None, None]
        self.previous = None  # (t, f) at the end of the last checked step

    def recording(self, signal, t0, t1):
        """`signal`'s evaluator on ``[t0, t1]``, recording its last ``(t, f(t))``.

        A signal held on the segment (constant, or a staircase without a
        step inside) cannot jump there: it is not watched.
        """
        disturbance = signal.on_segment(t0, t1)
        self.active = self.enabled and signal._constant_on(t0, t1) is None
        if not self.active:
            return disturbance
        memo = self.memo
        self.previous = None

        def at(t):
            value = disturbance(t)
            memo[0], memo[1] = t, value
            return value

        return at

    def __call__(self, t_old, w_old, t_new, w_new):
        memo = self.memo
        if memo[0] != t_new or not self.active:
            return
        f_new = memo[1].tolist()
        previous, self.previous = self.previous, (t_new, f_new)
        if previous is None or previous[0] != t_old:
            return
        f_old = previous[1]
        self.scale = max(self.scale, max(map(abs, f_old)), max(map(abs, f_new)))
        change = max(abs(a - b) for a, b in zip(f_new, f_old))
        if change > self.jump_warning * (1.0 + self.scale):
            self.active = self.enabled = False  # once per run
            warnings.warn(
                f"the disturbance changed by {change:.3g} between two solver steps "
                f"(t={t_old:.9g} to {t_new:.9g}) with no declared breakpoint there; if it "
                "jumps, declare its breakpoints (cb.FunctionSignal(func, breakpoints=[...])) "
                "so the integrator restarts there, or pass max_step",
                DisturbanceJumpWarning, stacklevel=6,
            )
