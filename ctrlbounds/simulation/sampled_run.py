"""The run of a sampled-data closed loop: the controller at the samples, the plant between.

At each sample ``t_k = T[0] + k h`` (:mod:`ctrlbounds.engine.sampled`) the
controller reads ``y(t_k) (+ n(t_k))``, ``eps`` and the plant outputs,
computes ``u_k`` (limited by ``u_limits``, evaluated at ``t_k``) and its
next state; the plant is integrated over ``[t_k, t_{k+1})`` with ``u_k``
held.  Two integrators of the hold interval:

*exact* (plants ``x' = A x + B u + D f(t)``, ``y = L x``, no sector term):
the state in closed form on the knots of the interval (``M = 8`` equal
parts of it, the output times, the breakpoints of ``f`` and of the
corridor)::

    x(s + d) = e^{A d} x(s) + Gamma(d) B u_k + int_0^d e^{A (d - r)} D f(s + r) dr,
    Gamma(d) = int_0^d e^{A r} dr,

with ``e^{A d}`` and ``Gamma(d)`` from one matrix exponential, and the
forcing integral by 4-point Gauss-Legendre on each knot interval (exact
for ``f`` constant on it, e.g. held noise; error ``O(d^8 f^(8))``
otherwise).  An exit is detected where a knot is outside the corridor
(within ``exit_margin`` widths of a bound) and located by brentq on the
same closed form between the two knots.  An excursion out and back in
between two knots (they are at most ``h/8`` and one output step apart)
is not seen.

*stepper* (every other plant): the eps-coordinate loop of
:class:`~ctrlbounds.engine.loop.EpsLoop` with ``u_k`` held and the
controller state frozen, integrated by
:func:`~ctrlbounds.integrators.stepping.integrate_segment` with the
exit as a terminal event, restarting at every breakpoint.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import brentq

from ..blocks.transform_block import saturation_limit
from ..transforms.base import saturated_inverse
from ..engine.actuators import measurement, state_gain_function, wind_guard
from ..engine.sampled import state_update
from ..integrators.stepping import integrate_segment

__all__ = ["run_sampled", "sample_times", "KNOTS_PER_SAMPLE"]

#: Equal parts of a hold interval on which the exact path checks the corridor.
KNOTS_PER_SAMPLE = 8

_GL_NODES, _GL_WEIGHTS = np.polynomial.legendre.leggauss(4)


def sample_times(T, h):
    """The samples ``T[0] + k h`` before ``T[-1]``."""
    count = int(np.ceil((T[-1] - T[0]) / h * (1 - 1e-12)))
    return T[0] + h * np.arange(max(count, 1))


class _Sampler:
    """The controller's side of a sampled loop: ``u_k`` and ``xi[k+1]`` at one sample."""

    def __init__(self, spec, loop, noise):
        ctrl = loop.controller  # read with the run's params (spec's has the defaults)
        self.phi, self.law, self.q = loop.phi, loop._law, ctrl.q
        self.inputs, self.output = loop._inputs, ctrl.output
        self.update = state_update(ctrl, spec.sample_period, spec.discrete)
        self.h = spec.sample_period
        limits = spec.limits
        self.clip = limits.clipper() if limits is not None else None
        self.guard = wind_guard(limits, ctrl.q)
        self.gain = (state_gain_function(self.law, ctrl.output, ctrl.q)
                     if self.guard is not None else None)
        self.noise = noise
        self.measure = measurement(loop.phi) if noise is not None else None
        self.update_reads_eps = ctrl.law is not None  # a law's state update needs eps only

    def step(self, t, x, y, eps, xi, f, n=None):
        """``(demand, applied, xi_next)`` at the sample `t` (`n`: the noise there, if known)."""
        if self.noise is not None:
            y = y + (self.noise(np.array([t]))[:, 0] if n is None else n)
            eps = self.measure(y, t)
        law = self.law
        c_in = None if law is not None and (self.q == 0 or self.update_reads_eps) else \
            self.inputs(eps, y, t, x, f)
        u = law.control(x, y, eps, xi) if law is not None else self.output(t, xi, c_in)
        xi_next = self.update(t, xi, eps, c_in)
        applied = u if self.clip is None else self.clip(t, u)
        if self.guard is not None and np.any(applied != u):
            if c_in is None:
                c_in = self.inputs(eps, y, t, x, f)
            change = self.guard(u, applied, (xi_next - xi) / self.h, self.gain(t, xi, c_in, u))
            xi_next = xi + self.h * change
        return u, applied, xi_next


# -- the exact hold interval --------------------------------------------------------------
def expm_batch(Z):
    """``expm`` of a stack ``(K, N, N)``: Taylor series of degree 18 with scaling and squaring.

    Each matrix is scaled by ``2^-s`` with ``s`` the smallest integer making
    its 1-norm at most 1/2 (the series' remainder is then below 1e-22
    relative) and squared back ``s`` times.  scipy's ``expm`` costs about
    0.1 ms per small matrix; this costs microseconds per matrix on a stack.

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


class _Exact:
    """``x' = A x + B u + D f(t)``, ``y = L x`` on the knots of the run, in closed form."""

    path = "sampled-exact"

    def __init__(self, model, phi, signal, exit_margin):
        self.phi, self.corridor = phi, phi.corridor
        self.A, self.B, self.L = model.A, model.B, model.L
        self.D = model.D if model.D is not None and signal.size else None
        self.n = self.A.shape[0]
        self.signal, self.exit_margin = signal, exit_margin
        self.times = np.zeros(1)
        sigmoid = getattr(phi, "sigmoid", None)
        self.fast_inverse = sigmoid.inverse if sigmoid is not None and hasattr(phi, "distances") \
            else None

    def inverse_at(self, y, lo, up, t):
        """``Phi^-1(y, t)`` inside the corridor, from bounds known at `t`."""
        if self.fast_inverse is None:
            return self.phi.inverse(y, t)
        width = up - lo
        with np.errstate(invalid="ignore", divide="ignore"):  # outside: NaN/inf, an exit
            return self.fast_inverse((y - lo) / width, (up - y) / width)

    def matrices(self, lengths):
        """``e^{A d}``, ``Gamma(d) B`` and the Gauss-node propagators for every length.

        Computed once per distinct length: lengths that differ by less than
        8 float spacings of the largest time (the rounding of the knots
        themselves) share their matrices.
        """
        scale = 8 * np.spacing(max(1.0, float(np.max(np.abs(self.times)))))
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

    def state_after(self, x, u, a, d):
        """``x(a + d)`` from ``x(a)`` over one knot interval."""
        E, GB, nodes = self._matrices(np.array([d]))
        J = self.forcing(np.array([a, a + d]), np.array([d]), nodes)
        return E[0] @ x + GB[0] @ u + J[0]


def knot_grid(samples, T, ends, breakpoints):
    """Knots of the exact path: every sample in ``KNOTS_PER_SAMPLE`` parts, outputs, breakpoints.

    Points closer than ``1e-12`` of the sampling period to a knot are merged
    into it (their state is that knot's).  Returns ``(knots, first)`` with
    ``first[k]`` the knot index of sample ``k`` (and of the end).
    """
    h = ends[0] - samples[0]
    parts = (samples[:, None] + (ends - samples)[:, None]
             * np.arange(KNOTS_PER_SAMPLE)[None] / KNOTS_PER_SAMPLE).ravel()
    knots = np.unique(np.concatenate([parts, T, breakpoints, [ends[-1]]]))
    tol = 1e-12 * max(h, 1e-300)
    keep = np.concatenate([[True], np.diff(knots) > tol])
    knots = knots[keep]
    marks = np.append(samples, ends[-1])
    first = np.searchsorted(knots, marks - tol)
    knots[first] = marks
    return knots, first


def _sample_propagators(E, GB, J, first):
    """From each sample's start to each of its knots: ``x = Phi x_k + Psi u_k + S``.

    Returns ``(Phi, Psi, S, index)`` of shapes ``(K, P+1, n, n)``,
    ``(K, P+1, n, m)``, ``(K, P+1, n)`` and ``(K, P+1)`` (the knot of each
    entry, -1 for padding), ``P`` the most knot intervals in a sample; the
    recursion runs over the position in the sample, vectorized over samples.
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


def _run_exact(prop, sampler, T, X0, xi0, samples, ends, q):
    """The sampled loop on the exact path (see the module).

    One pass over the samples carries ``x_k`` with the propagators of
    :func:`_sample_propagators`; the corridor is then checked at every
    knot at once, and the first knot outside ends the run (the exit located
    by :func:`_locate` between it and the knot before).
    """
    corridor, signal = prop.corridor, prop.signal
    cuts = np.concatenate([signal.breakpoints(T[0], T[-1]), corridor.breakpoints(T[0], T[-1])])
    knots, first = knot_grid(samples, T, ends, cuts[(cuts > T[0]) & (cuts < T[-1])])
    prop.times = knots
    lengths = np.diff(knots)
    E, GB, nodes = prop.matrices(lengths)
    J = prop.forcing(knots, lengths, nodes)
    Phi, Psi, S, index, counts = _sample_propagators(E, GB, J, first)
    end = np.arange(samples.size), counts
    Phi_end, Psi_end, S_end = Phi[end], Psi[end], S[end]
    lower, upper = corridor.lower(knots), corridor.upper(knots)
    L, n, m = prop.L, prop.n, GB.shape[2]
    K = samples.size
    Xs, U, Udem = np.empty((K, n)), np.empty((K, m)), np.empty((K, m))
    XI = np.empty((K, q))
    F = signal.sample(samples) if signal.size else np.zeros((0, K))
    N = sampler.noise.sample(samples) if sampler.noise is not None else None
    lo_s, up_s = lower[:, first[:-1]], upper[:, first[:-1]]
    x, xi, done = np.array(X0, dtype=float), np.array(xi0, dtype=float), K
    for k, a in enumerate(samples.tolist()):
        y = L @ x
        eps = prop.inverse_at(y, lo_s[:, k], up_s[:, k], a)
        total = float(eps.sum())
        if total - total != 0.0:
            done = k  # outside at this sample: the exit was before it
            break
        demand, u, xi_next = sampler.step(a, x, y, eps, xi, F[:, k],
                                          None if N is None else N[:, k])
        Xs[k], U[k], Udem[k], XI[k] = x, u, demand, xi
        x = Phi_end[k] @ x + Psi_end[k] @ u + S_end[k]
        xi = xi_next
    done = max(done, 1)
    ks = slice(0, done)
    states = (np.einsum("kpab,kb->kpa", Phi[ks], Xs[ks]) + np.einsum("kpab,kb->kpa", Psi[ks], U[ks])
              + S[ks])
    X = np.empty((int(first[done]) + 1, n))
    valid = index[ks] >= 0
    X[index[ks][valid]] = states[valid]
    sample_of = np.repeat(np.arange(done), counts[:done])
    sample_of = np.append(sample_of, done - 1)
    Y = X @ L.T
    rel = np.minimum(Y.T - lower[:, :X.shape[0]], upper[:, :X.shape[0]] - Y.T) \
        / (upper - lower)[:, :X.shape[0]]
    outside = np.flatnonzero(~(np.min(rel, axis=0) > prop.exit_margin))
    t_exit = None
    last = X.shape[0] - 1
    if outside.size:
        bad = int(outside[0])
        k = int(sample_of[bad - 1])
        t_exit, x_exit = _locate(prop, knots[bad - 1], knots[bad], X[bad - 1], U[k])
        last = bad - 1
    tol = 1e-12 * (ends[0] - samples[0])
    rows = np.searchsorted(knots, T - tol)
    mask = rows <= last
    if t_exit is not None:
        mask &= T < t_exit
    t, rows = T[mask], rows[mask]
    x = X[rows].T
    kk = sample_of[rows]
    u, demand, xis = U[kk].T, Udem[kk].T, XI[kk].T
    if t_exit is not None:
        t = np.append(t, t_exit)
        x, u = np.column_stack([x, x_exit]), np.column_stack([u, U[k]])
        demand, xis = np.column_stack([demand, Udem[k]]), np.column_stack([xis, XI[k]])
    return t, x, xis, u, demand, t_exit


def _locate(prop, a, b, x, u):
    """The exit time in ``(a, b]`` by brentq on the closed form, and the state there."""
    corridor = prop.corridor

    def g(t):
        y = prop.L @ prop.state_after(x, u, a, t - a)
        return float(np.min(corridor.margin(y, t) / corridor.width(t))) - prop.exit_margin

    if not g(a) > 0:
        return a, x
    t = brentq(g, a, b, xtol=4 * np.finfo(float).eps * max(1.0, abs(b)), rtol=1e-15)
    return t, prop.state_after(x, u, a, t - a)


# -- the generic hold interval ------------------------------------------------------------
class _Stepper:
    """The eps-coordinate loop with ``u_k`` held, integrated with exit events."""

    path = "sampled-stepper"

    def __init__(self, loop, signal, corridor, options, limit):
        self.loop, self.signal, self.corridor, self.options = loop, signal, corridor, options
        self.budget = options.max_steps
        thresholds = list(zip(range(loop.eps.start, loop.eps.stop), limit.tolist()))

        def leaving(state):
            g = min(lim - abs(float(state[k])) for k, lim in thresholds)
            return g if g == g else -np.inf
        self.leaving = leaving

    def start_at(self, X0, t0):
        loop = self.loop
        return loop.initial_state(X0[: loop.n], np.zeros(loop.q), t0)

    def measure(self, w, t):
        _, eps, _ = self.loop.split(w)
        y = self.loop.phi.phi(eps, t)
        return self.loop.plant_state(w, y), y, eps

    def advance(self, a, b, w, u, outs):
        cuts = np.concatenate([self.signal.breakpoints(a, b), self.corridor.breakpoints(a, b)])
        edges = np.unique(np.concatenate([[a], cuts[(cuts > a) & (cuts < b)], [b]]))
        at, wanted = {}, set(outs.tolist())
        for lo, hi in zip(edges[:-1], edges[1:]):
            keep = outs[(outs >= lo) & (outs < hi)]
            rhs = self.loop.make_rhs(self.signal.on_segment(lo, hi), held=u)
            with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
                seg = integrate_segment(rhs, (lo, hi), w, np.union1d(keep, [hi]), self.leaving,
                                        method=self.options.method, max_steps=self.budget,
                                        **self.options.solver_settings)
            self.budget -= seg.steps
            for t, col in zip(seg.t.tolist(), seg.y.T):
                if t in wanted:
                    at[t] = col
            if seg.status != 0:
                if seg.status < 0:
                    from .simulate import _raise_unless_exit
                    _raise_unless_exit(self.loop, seg, self.options.exit_margin)
                return 1, seg.t_end, seg.w_end, {t: s for t, s in at.items() if t < seg.t_end}
            w = seg.y[:, -1]
        return 0, b, w, at


def run_sampled(spec, loop, T, X0, signal, noise, options):
    """Simulate a sampled loop over the output times `T` (see the module).

    Parameters
    ----------
    spec : ClosedLoopSpec
        With ``spec.sample_period``.
    loop : EpsLoop
    T : ndarray
        Output times.
    X0 : ndarray
        Plant state, then controller state.
    signal : Signal
        The disturbance.
    noise : Signal or None
        Measurement noise on ``y``.
    options : SimulationOptions

    Returns
    -------
    dict
        ``t, x, xi, y, u, demand, eps, margin, t_exit, channel, path``.
    """
    phi = loop.phi
    limit = saturation_limit(phi, T[0], options.exit_margin)
    samples = sample_times(T, spec.sample_period)
    ends = np.append(samples[1:], T[-1])
    sampler = _Sampler(spec, loop, noise)
    model = spec.model
    if model is not None and model.G is None:
        prop = _Exact(model, phi, signal, options.exit_margin)
        t, x, xi, u, demand, t_exit = _run_exact(prop, sampler, T, X0[: loop.n], X0[loop.n:],
                                                 samples, ends, loop.q)
        y = model.L @ x
        eps = saturated_inverse(phi, y, t, limit[:, None])
        margin, path = phi.corridor.margin(y, t), prop.path
    else:
        prop = _Stepper(loop, signal, phi.corridor, options, limit)
        t, W, xi, u, demand, t_exit = _run_stepper(prop, sampler, T, X0, samples, ends, loop)
        _, eps, _ = loop.split(W)
        y = phi.phi(eps, t)
        x = loop.plant_state(W, y)
        margin, path = phi.margin(eps, t), prop.path
    channel = None if t_exit is None else int(np.argmin(margin[:, -1]))
    return dict(t=t, x=x, xi=xi, y=y, u=u, demand=demand, eps=eps, margin=margin,
                t_exit=t_exit, channel=channel, path=path)


def _run_stepper(prop, sampler, T, X0, samples, ends, loop):
    """The sampled loop on the stepper path: one integration per hold interval."""
    state = prop.start_at(X0, T[0])
    xi = np.array(X0[loop.n:], dtype=float)
    times, raw, xis, demands, applied = [], [], [], [], []
    t_exit = None
    for a, b in zip(samples.tolist(), ends.tolist()):
        x, y, eps = prop.measure(state, a)
        f = prop.signal.sample(np.array([a]))[:, 0] if prop.signal.size else np.zeros(0)
        demand, u, xi_next = sampler.step(a, x, y, eps, xi, f)
        state = state.copy()
        state[loop.xi] = xi
        last = b == ends[-1]
        outs = T[(T >= a) & ((T <= b) if last else (T < b))]
        status, t_end, state_end, at = prop.advance(a, b, state, u, outs)
        for t in outs.tolist():
            if t in at:
                times.append(t)
                raw.append(at[t])
                xis.append(xi)
                demands.append(demand)
                applied.append(u)
        if status != 0:
            t_exit = t_end
            times.append(t_end)
            raw.append(state_end)
            xis.append(xi)
            demands.append(demand)
            applied.append(u)
            break
        state, xi = state_end, xi_next
    q = loop.q
    return (np.array(times), np.column_stack(raw),
            np.column_stack(xis) if q else np.zeros((0, len(times))),
            np.column_stack(applied), np.column_stack(demands), t_exit)
