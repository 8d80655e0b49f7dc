"""The closed loop in eps-coordinates, for any plant and controller.

The simulator never integrates the plant state and recomputes
``eps = Phi^-1(y, t)``: near a bound ``y`` rounds onto the bound (or past
it) and the inverse fails.  It integrates the paper's extended system,
with ``y`` replaced by ``Phi(eps, t)`` ((2_3) with (2_8), (5_3), (6_4)).

Two formulations, chosen from the plant's output (:mod:`.systems`):

*Linear output* ``y = C x`` (ctrlbounds' plants, ``ct.ss``, and user
systems whose output is found or declared linear).  Let the rows of ``N``
be an orthonormal basis of the null space of ``C``, so that
``M = [N; C]`` is invertible and ``x = Wz z + Wy y``.  The state is
``w = (z, eps, xi)`` and::

    y    = Phi(eps, t)                         (2_2)
    x    = Wz z + Wy y
    u    = controller(t, xi, [x, y, eps])
    x'   = F(t, x, u, f)                       the plant, e.g. (2_4), (5_1), (6_2)
    z'   = N x'
    eps' = (dPhi/deps)^-1 (C x' - dPhi/dt)     (2_3)
    xi'  = controller dynamics

This is an exact change of coordinates: ``y`` stays strictly inside the
corridor by construction and an exit shows up as ``|eps|`` growing without
bound in finite time.

*Nonlinear output* ``y = h(t, x)``.  The state is ``w = (x, eps, xi)`` with
``eps' = (dPhi/deps)^-1 (dh/dx x' + dh/dt - dPhi/dt)``, the same equation
(2_3) for ``y = h``; ``dh/dx x' + dh/dt`` is one directional central
difference of ``h`` along ``(1, x')``.  ``Phi(eps, t)`` and ``h(t, x)``
agree only up to the integration and difference errors: their distance is
the *drift* reported by the response; the corridor verdict is taken on
``eps``.

:class:`EpsLoop` is this system, the one description of the loop: for the
user's blocks their functions are called directly; for matrix blocks (a
:class:`~ctrlbounds.models.plant.PlantModel` and a
:class:`~ctrlbounds.models.law.LinearLaw`) the same equations are one
precomputed matrix product (:mod:`.matrices`), which the batched loop of
the sweeps stacks over cases; tests check that the forms agree.
"""

from __future__ import annotations

import functools

import numpy as np
import scipy.linalg

from .actuators import measurement, state_gain_function, wind_guard
from .matrices import control_rows, fused_map, law_state_rows, state_rows
from .systems import BlockError

__all__ = ["EpsLoop", "output_coordinates"]

_TINY = np.finfo(float).tiny

#: Relative step of the directional difference of a nonlinear output (about eps^(1/3)).
_H_STEP = 6e-6


@functools.lru_cache(maxsize=128)
def _cached_coordinates(shape, data):
    C = np.frombuffer(data, dtype=float).reshape(shape)
    v, n = shape
    N = scipy.linalg.null_space(C).T.reshape(n - v, n)
    W = np.linalg.inv(np.vstack([N, C]))
    arrays = N, W[:, : n - v], W[:, n - v:]
    for a in arrays:
        a.setflags(write=False)
    return arrays


def output_coordinates(C):
    """``(N, Wz, Wy)`` of an output matrix ``C``: ``[Wz, Wy] = [N; C]^-1``.

    ``N`` is an orthonormal basis of the null space of ``C`` (rows).  Cached:
    the cases of a sweep share ``C``.
    """
    C = np.ascontiguousarray(C, dtype=float)
    return _cached_coordinates(C.shape, C.tobytes())


class _Layout:
    """Where ``(plant part, eps, xi)`` sit in the state ``w``."""

    def __init__(self, p, v, q):
        self.p, self.v, self.q = p, v, q
        self.eps = slice(p, p + v)
        self.xi = slice(p + v, p + v + q)
        self.size = p + v + q

    def split(self, w):
        """``(plant part, eps, xi)`` views of a state or an ``(size, M)`` trajectory."""
        return w[: self.p], w[self.eps], w[self.xi]

    @functools.cached_property
    def evaluate(self):
        """``evaluate(eps, t) -> (y, dPhi/deps, dPhi/dt)`` for the right-hand sides.

        The transform compiled for one ``(v,)`` eps and one float t
        (``phi.compile()``); for one channel the two derivatives are floats
        (``phi.compile_scalar()``: two arrays fewer per call), what
        :func:`eps_rate_function` takes.
        """
        if self.v != 1:
            return self.phi.compile()
        scalar, array = self.phi.compile_scalar(), np.array

        def evaluate1(eps, t):
            y, d_eps, d_t = scalar(eps.item(0), t)
            return array((y,)), d_eps, d_t

        return evaluate1


class EpsLoop(_Layout):
    """The closed loop of (2_3) for a :class:`~ctrlbounds.engine.systems.PlantDynamics`.

    Parameters
    ----------
    plant : PlantDynamics
    phi : Transform
    controller : ControllerDynamics
    limits : InputLimits, optional
        Limits of the plant's inputs (:mod:`.actuators`): the plant gets
        ``sat(u)``, the anti-windup acts on the controller's state.
    """

    def __init__(self, plant, phi, controller, *, limits=None):
        self.plant, self.phi, self.controller = plant, phi, controller
        self.limits = limits
        self.n, self.v, self.q = plant.n, plant.v, controller.q
        self.linear = plant.linear_output
        if self.linear:
            self.N, self.Wz, self.Wy = output_coordinates(plant.C)
            self._M = np.vstack([self.N, plant.C])
            self._W = np.hstack([self.Wz, self.Wy])
            # [z'; C x'; 0] = M_out x': the right-hand side's output array in one product
            self._M_out = np.vstack([self._M, np.zeros((controller.q, plant.n))])
        super().__init__(self.n - self.v if self.linear else self.n, self.v, self.q)
        self._inputs = self._input_assembler()
        self._law = self._direct_law()

    # -- coordinates --------------------------------------------------------
    def initial_state(self, x0, xi0, t0):
        """``w0`` for plant state `x0` (inside the corridor: checked by the caller)."""
        y0 = self.plant.output(t0, x0)
        if not np.all(np.isfinite(y0)):
            raise BlockError(f"the output function of the plant {self.plant.system.name!r} "
                             f"returned a non-finite value {y0.tolist()} at t={t0:.9g}")
        eps0 = self.phi.inverse(y0, t0)
        part = self.N @ x0 if self.linear else x0
        return np.concatenate([part, eps0, xi0])

    def output(self, t, x):
        """``y = h(t, x)`` of the plant, ``(v,)``."""
        return self.plant.output(t, x)

    def plant_state(self, w, y):
        """``x`` from a state (or trajectory) `w` whose output is `y`."""
        return self._W @ np.concatenate([w[: self.p], y]) if self.linear else w[: self.p]

    def _direct_law(self):
        """The controller's :class:`LinearLaw`, when it can replace the block's own function.

        A ctrlbounds controller carries the law its output function
        evaluates; it is called directly when every input the law reads is
        available as such: ``x[i]`` read from plant outputs that are exactly
        the state ``x_i`` (probed), ``y[k]``, ``eps[k]``.
        """
        law = self.controller.law
        if law is None:
            return None
        rows = self.plant.output_matrix
        for kind, j in self.controller.sources:
            if kind == "plant":
                label = self.plant.output_labels[j]
                if not (label.startswith("x[") and label[2:-1].isdigit()):
                    return None
                unit = np.zeros(self.n)
                unit[int(label[2:-1])] = 1.0
                if not np.array_equal(rows[j], unit):
                    return None
        return law

    def _input_assembler(self):
        """``inputs(eps, y, t, x, f)``: the controller's input vector.

        Plant outputs that are linear in the state (``x[i]`` outputs, ``C x``
        measurements) are one matrix product; the plant's output function is
        called only when the controller reads a nonlinear one.
        """
        sources = self.controller.sources
        v = self.v
        if [kind for kind, _ in sources] == ["eps"] * v and [i for _, i in sources] == list(range(v)):
            return lambda eps, y, t, x, f: eps.copy()  # eps is a view of the solver's state
        read = sorted({j for kind, j in sources if kind == "plant"})
        rows = self.plant.output_matrix[read] if read else np.zeros((0, self.n))
        if not np.any(np.isnan(rows)):
            position = {j: 2 * v + r for r, j in enumerate(read)}
        else:
            position = {j: 2 * v + j for j in read}
        offsets = {"eps": lambda i: i, "y": lambda i: v + i, "plant": position.__getitem__}
        index = np.array([offsets[kind](i) for kind, i in sources], dtype=int)
        concatenate = np.concatenate
        if not read:
            return lambda eps, y, t, x, f: concatenate((eps, y))[index]
        if not np.any(np.isnan(rows)):
            rows = np.ascontiguousarray(rows)
            return lambda eps, y, t, x, f: concatenate((eps, y, rows @ x))[index]
        outputs = self.plant.outputs
        return lambda eps, y, t, x, f: concatenate((eps, y, outputs(t, x, f)))[index]

    def signals(self, t, w, disturbance):
        """``(x, y, u, eps, xi)`` along a trajectory ``w`` (size, M) at times `t`.

        `disturbance` is the signal (``(l, M)`` from ``sample``).
        """
        _, eps, xi = self.split(w)
        y = self.phi.phi(eps, t)
        x = self.plant_state(w, y)
        if self._law is not None:
            return x, y, self._law.control(x, y, eps, xi), eps, xi
        f = disturbance.sample(t) if self.plant.l else np.zeros((0, t.size))
        if self._reads_nonlinear_outputs:
            inputs = np.column_stack([self._inputs(eps[:, j], y[:, j], float(t[j]), x[:, j], f[:, j])
                                      for j in range(t.size)]) if t.size else np.zeros((0, 0))
        else:  # eps, y and C x are columns of arrays: the assembler takes the whole grid
            inputs = self._inputs(eps, y, t, x, f)
        return x, y, self.controller.outputs_on_grid(t, xi, inputs), eps, xi

    @functools.cached_property
    def _reads_nonlinear_outputs(self):
        """True when the controller reads a plant output that is not linear in the state."""
        rows = self.plant.output_matrix
        return any(kind == "plant" and np.any(np.isnan(rows[j]))
                   for kind, j in self.controller.sources)

    def drift(self, t, w):
        """``|h(t, x) - Phi(eps, t)|`` along a trajectory (zeros for a linear output)."""
        if self.linear:
            return np.zeros((self.v, np.size(t)))
        _, eps, _ = self.split(w)
        y = self.phi.phi(eps, t)
        h = np.column_stack([self.plant.output(float(tj), w[: self.p, j])
                             for j, tj in enumerate(t)]) if np.size(t) else y
        return np.abs(h - y)

    # -- dynamics -----------------------------------------------------------
    def actuated_signals(self, t, w, disturbance, noise=None):
        """``(x, y, demand, u, eps, xi)``: :meth:`signals` with the controller's demand.

        ``u`` is what the plant received (``sat(demand)``); `noise` is the
        measurement noise signal or None.
        """
        _, eps, xi = self.split(w)
        y = self.phi.phi(eps, t)
        x = self.plant_state(w, y)
        f = disturbance.sample(t) if self.plant.l else np.zeros((0, t.size))
        n = noise.sample(t) if noise is not None else None
        m = self.plant.m
        demand, applied = np.empty((m, t.size)), np.empty((m, t.size))
        current = [None]
        control = self.actuated_control(None if n is None else (lambda s: current[0]))
        for j in range(t.size):
            if n is not None:
                current[0] = n[:, j]
            demand[:, j], applied[:, j], _ = control(float(t[j]), x[:, j], y[:, j], eps[:, j],
                                                     xi[:, j], f[:, j])
        return x, y, demand, applied, eps, xi

    def actuated_control(self, noise=None, rate=None):
        """``control(t, x, y, eps, xi, f) -> (demand, sat(demand), xi')``: the law as actuated.

        The one description of what the controller does, for the
        continuous-time loop and for a sampled one
        (:class:`~ctrlbounds.engine.sampled.Sampler`):

        - with `noise` (``n(t) -> (v,)``) the controller reads ``y + n``
          and the saturated ``Phi^-1(y + n, t)`` (:func:`.actuators.measurement`);
        - with limits the plant gets ``sat(demand)`` and the anti-windup
          corrects the controller's state rate;
        - `rate` ``(t, xi, eps, c_in) -> xi'`` replaces the controller's own
          dynamics (a sampled controller's ``(xi[k+1] - xi[k]) / h``).
        """
        law, phi, q = self._law, self.phi, self.q
        limits = self.limits
        clip = limits.clipper() if limits is not None else None
        guard = wind_guard(limits, q)
        inputs = self._inputs
        output, dynamics = self.controller.output, self.controller.dynamics
        gain = state_gain_function(law, output, q) if guard is not None else None
        no_state = np.zeros(0)
        measure = measurement(phi) if noise is not None else None
        needs_inputs = law is None  # a law reads x, y, eps; the user's function its inputs

        def control(t, x, y, eps, xi, f):
            if noise is not None:
                y = y + noise(t)
                eps = measure(y, t)
            c_in = inputs(eps, y, t, x, f) if needs_inputs else None
            u = law.control(x, y, eps, xi) if law is not None else output(t, xi, c_in)
            if rate is not None:
                xi_dot = rate(t, xi, eps, c_in)
            elif law is not None:
                xi_dot = law.state_derivative(xi, eps)
            else:
                xi_dot = dynamics(t, xi, c_in) if q else no_state
            applied = u if clip is None else clip(t, u)
            if guard is not None and applied is not u and np.any(applied != u):
                if c_in is None:
                    c_in = inputs(eps, y, t, x, f)
                xi_dot = guard(u, applied, xi_dot, gain(t, xi, c_in, u))
            return u, applied, xi_dot

        return control

    def make_rhs(self, disturbance, *, noise=None, held=None):
        """Return ``rhs(t, w)`` for scipy's solvers.

        `disturbance` is a callable ``f(t) -> (l,)`` (a signal's
        ``on_segment``); `noise` the same for the measurement noise.  With
        `held` (an ``(m,)`` array) the plant gets that input and the
        controller's state is frozen: one hold interval of a sampled
        controller (:mod:`ctrlbounds.simulation.run`).
        """
        plain = held is None and noise is None and (self.limits is None
                                                    or self.limits.anti_windup is None)
        if plain and self.linear and self._law is not None:
            return self._fused_rhs(disturbance) if self.fused else self._law_rhs(disturbance)
        p, v, q, size = self.p, self.v, self.q, self.size
        e0, e1 = p, p + v
        evaluate = self.evaluate
        update, pack = self.plant.update, self.plant.pack
        if held is not None:
            frozen = np.zeros(q)

            def control(t, x, y, eps, xi, f):
                return held, frozen
        elif noise is not None or self.limits is not None:
            actuated = self.actuated_control(noise)

            def control(t, x, y, eps, xi, f):
                _, u, xi_dot = actuated(t, x, y, eps, xi, f)
                return u, xi_dot
        else:
            control = self._control_function()
        has_f = self.plant.l > 0
        no_f = no_state = np.zeros(0)
        empty, concatenate = np.empty, np.concatenate
        check = self._diagnose
        eps_rate, store = eps_rate_function(v), rate_store(p, v)
        linear = self.linear
        if linear:
            M_out, W, Wy = self._M_out, self._W, self._W[:, p:]
            unit = p == 0 and np.array_equal(self._M, np.eye(v))  # y = x: x = y, C x' = x'
            copy = unit and not q
        else:
            output_rate = self._output_rate()

        def rhs(t, w):
            eps = w[e0:e1]
            y, d_eps, d_t = evaluate(eps, t)
            if not linear:
                x = w[:p].copy()  # the user's functions get their own arrays, as in python-control
            elif p:
                x = W @ concatenate((w[:p], y))
            else:
                x = y if unit else Wy @ y
            f = disturbance(t) if has_f else no_f
            xi = w[e1:].copy() if q else no_state
            u, xi_dot = control(t, x, y, eps, xi, f)
            dx = update(t, x, pack(u, f))
            if linear:  # out = [z'; C x'; 0], C x' then replaced by eps'
                out = dx.copy() if copy else M_out @ dx
                eps_dot = eps_rate(out, p, d_t, d_eps)                # (2_3)
            else:
                out = empty(size)
                out[:p] = dx
                eps_dot = eps_rate(output_rate(t, w[:p], dx), 0, d_t, d_eps)  # x as integrated
            finite = store(out, eps_dot)
            if q:
                out[e1:] = xi_dot
                finite = finite and _finite_sum(xi_dot)
            if not finite:
                check(t, w, x, u, dx, xi_dot)
            return out

        return rhs

    @property
    def model(self):
        """The plant's matrices (:class:`~ctrlbounds.models.plant.PlantModel`), or None."""
        return self.plant.model

    @property
    def law(self):
        """The controller's :class:`~ctrlbounds.models.law.LinearLaw` as called directly, or None."""
        return self._law

    @property
    def fused(self):
        """True when plant and law are matrices: the loop is one matrix product (``"matrix"``)."""
        return self.plant.model is not None and self._law is not None and self.limits is None

    def linear_map(self):
        """``(H, MG)``: ``[M x'; xi'] = H [w; y; f] + [M G phi(x, t); 0]``, ``M = [N; L]``.

        :func:`~ctrlbounds.engine.matrices.fused_map` of the plant and the law.
        """
        return fused_map(self.model, self.law, self.N, self.Wz, self.Wy)

    def _fused_rhs(self, disturbance):
        """:meth:`make_rhs` for matrix blocks: one evaluation of ``Phi``, of ``f``, one product.

        For a plant ``x' = A x + G phi(x, t) + B u + D f, y = L x`` and a law
        ``u = Cc xi + Dx x + Dy y + De eps``, ``xi' = Ac xi + Bc eps``, everything
        in ``[M x'; xi']`` but the nonlinearity is linear in ``(z, eps, xi, y, f)``.
        """
        H, MG = self.linear_map()
        nonlinearity, Wz, Wy = self.model.nonlinearity, self.Wz, self.Wy
        nz, v, n = self.p, self.v, self.n
        evaluate = self.evaluate
        no_f = np.zeros(0)
        has_f = self.model.l > 0
        concatenate = np.concatenate
        eps_rate, store = eps_rate_function(v), rate_store(nz, v)
        name = self.plant.system.name

        def rhs(t, w):
            eps = w[nz:nz + v]
            y, d_eps, d_t = evaluate(eps, t)
            out = H @ concatenate((w, y, disturbance(t) if has_f else no_f))   # M x', xi'
            if MG is not None:
                x = Wz @ w[:nz] + Wy @ y
                sector = np.asarray(nonlinearity(x, t), dtype=float)
                out[:n] += MG @ sector
            # (2_3); d_eps underflows to 0 only far beyond the exit threshold.
            if not store(out, eps_rate(out, nz, d_t, d_eps)) and MG is not None \
                    and not np.all(np.isfinite(sector)):
                raise BlockError(
                    f"the nonlinearity of the plant {name!r} returned a non-finite value "
                    f"[{', '.join(f'{float(a):.6g}' for a in sector)}] at t={t:.9g}, state "
                    f"[{', '.join(f'{float(a):.6g}' for a in x)}]")
            return out

        return rhs

    @functools.cached_property
    def law_map(self):
        """``S`` with ``[x; v; xi'] = S [w; y; f]``: a linear output with a :class:`LinearLaw`.

        ``x = Wz z + Wy y`` (exact coordinates), ``v`` the plant's input
        vector (``u`` and ``f`` at their positions, what ``pack`` builds),
        and the law of (2_6), (4_2) or (6_5) ``u = De eps + Dx x + Dy y +
        Cc xi``, ``xi' = Ac xi + Bc eps``, in one matrix (computed once per
        loop, not per segment), so that the loop costs one product before
        the plant's update function.
        """
        law, n, v, size, q = self._law, self.n, self.v, self.size, self.q
        plant = self.plant
        ni = plant.u_positions.size + plant.f_positions.size
        S = np.zeros((n + ni + q, size + v + plant.l))
        S[:n, : size + v] = state_rows(self.Wz, self.Wy, q)
        S[n + plant.u_positions, : size + v] = control_rows(law, self.Wz, self.Wy, q)
        S[n + plant.f_positions, size + v + np.arange(plant.l)] = 1.0
        S[n + ni:, : size + v] = law_state_rows(law, self.Wz, self.Wy, q)
        S.setflags(write=False)
        return S

    def _law_rhs(self, disturbance):
        """:meth:`make_rhs` for a linear output and a linear law: one product, then the plant.

        With input limits (and no anti-windup) the plant gets ``sat(u)`` of
        the law's ``u``, the rows of the product that feed the plant's inputs.
        """
        p, q, n, v = self.p, self.q, self.n, self.v
        e0, e1 = p, p + v
        ni = n + self.plant.u_positions.size + self.plant.f_positions.size
        u_rows = n + self.plant.u_positions
        clip = self.limits.clipper() if self.limits is not None else None
        u_in = self.plant.u_positions  # u within the plant's input vector
        if np.array_equal(u_in, np.arange(u_in.size)):
            u_in = slice(0, u_in.size)
        evaluate, S, M_out = self.evaluate, self.law_map, self._M_out
        update = self.plant.update
        has_f, no_f = self.plant.l > 0, np.zeros(0)
        concatenate = np.concatenate
        check = self._diagnose
        eps_rate, store = eps_rate_function(v), rate_store(p, v)

        def rhs(t, w):
            eps = w[e0:e1]
            y, d_eps, d_t = evaluate(eps, t)
            X = S @ concatenate((w, y, disturbance(t) if has_f else no_f))   # x, v, xi'
            inputs = X[n:ni]
            if clip is not None:
                demand = inputs[u_in]
                applied = clip(t, demand)
                if applied is not demand:
                    inputs = inputs.copy()
                    inputs[u_in] = applied
            dx = update(t, X[:n], inputs)
            out = M_out @ dx                                           # z', C x', 0
            # NaN anywhere in x' reaches C x' (0 * NaN is NaN), so eps' shows it
            finite = store(out, eps_rate(out, p, d_t, d_eps))          # (2_3)
            if q:
                out[e1:] = X[ni:]
            if not finite:
                check(t, w, X[:n], X[u_rows], dx, X[ni:])
            return out

        return rhs

    def _control_function(self):
        """``control(t, x, y, eps, xi, f) -> (u, xi')``: the law's matrices or the block's functions."""
        law = self._law
        if law is not None:
            Ac = law.Ac
            no_state = np.zeros(0)
            law_control, law_dynamics = law.control, law.state_derivative

            def by_law(t, x, y, eps, xi, f):
                return law_control(x, y, eps, xi), (law_dynamics(xi, eps) if Ac is not None
                                                     else no_state)

            return by_law
        inputs = self._inputs
        output, dynamics = self.controller.output, self.controller.dynamics
        q = self.q
        no_state = np.zeros(0)

        def by_functions(t, x, y, eps, xi, f):
            c_in = inputs(eps, y, t, x, f)
            return output(t, xi, c_in), (dynamics(t, xi, c_in) if q else no_state)

        return by_functions

    def _output_rate(self):
        """``dh/dx x' + dh/dt`` of a nonlinear output: one directional central difference."""
        output = self.plant.output

        def nonlinear(t, x, dx):
            h = _difference_step(t, x, dx)
            return (output(t + h, x + h * dx) - output(t - h, x - h * dx)) / (2.0 * h)

        return nonlinear

    def _diagnose(self, t, w, x, u, dx, xi_dot):
        """Raise a :class:`BlockError` when a block, not the exit, made ``w'`` non-finite."""
        name_p, name_c = self.plant.system.name, self.controller.system.name
        checks = [("output u", u, "controller", name_c), ("update function", dx, "plant", name_p),
                  ("update function", xi_dot, "controller", name_c)]
        if not self.linear and np.all(np.isfinite(dx)):
            h = _difference_step(t, x, dx)
            for side in (-h, h):  # the points of the directional difference
                checks.append(("output function", self.plant.output(t + side, x + side * dx),
                               "plant", name_p))
        for what, value, role, name in checks:
            if not np.all(np.isfinite(value)):
                state = w[self.xi] if role == "controller" else x
                raise BlockError(
                    f"the {what} of the {role} {name!r} returned a non-finite value "
                    f"[{', '.join(f'{float(a):.6g}' for a in np.ravel(value))}] at t={t:.9g}, "
                    f"state [{', '.join(f'{float(a):.6g}' for a in np.ravel(state))}]"
                )


#: Largest |eps'| the loops return: beyond any value of a state inside the exit threshold,
#: small enough that LSODA's difference Jacobian stays finite (it accepts NaN steps).
RATE_BOUND = 1e100


def eps_rate_function(v):
    """``rate(values, start, d_t, d_eps) -> eps'`` of (2_3), bounded by :data:`RATE_BOUND`.

    ``eps' = (values[start:start+v] - dPhi/dt) / (dPhi/deps)`` with those entries
    the ``C x'`` (or ``dh/dx x' + dh/dt``) of the loop.  ``dPhi/deps``
    underflows to 0 only far beyond the exit threshold; there the rate is capped at ``RATE_BOUND`` in magnitude (the sign of ``num``).  One
    channel, the common case, is computed on Python floats (a quarter of the
    cost of the four small-array operations of the general case).
    """
    if v == 1:
        def rate(values, start, d_t, d):  # d_t, d: floats (EpsLoop.evaluate)
            n = values.item(start) - d_t
            floor = abs(n) / RATE_BOUND
            return n / (d if d > floor else (floor if floor > 0.0 else _TINY))
        return rate
    maximum, absolute = np.maximum, np.abs

    def rates(values, start, d_t, d_eps):
        num = values[start:start + v] - d_t
        return num / maximum(maximum(d_eps, absolute(num) / RATE_BOUND), _TINY)
    return rates


def rate_store(start, v):
    """``store(out, eps_dot) -> finite``: ``out[start:start+v] = eps'``, and whether it is finite.

    ``eps'`` is a float for one channel (:func:`eps_rate_function`), an array otherwise.
    """
    if v == 1:
        def store1(out, rate):
            out[start] = rate
            return rate - rate == 0.0
        return store1
    stop = start + v

    def store(out, rates):
        out[start:stop] = rates
        return _finite_sum(rates)
    return store


def _difference_step(t, x, dx):
    """Step ``h`` of the directional difference of ``h(t, x)`` along ``(1, x')``.

    About ``eps^(1/3)`` relative to the state's scale, smaller when ``x'`` is
    fast, and never more than ``6e-6 max(1, |t|)`` in time.
    """
    scale = max(1.0, float(np.max(np.abs(x)))) if x.size else 1.0
    speed = max(1.0, float(np.max(np.abs(dx))) / scale) if x.size else 1.0
    return min(_H_STEP * scale / speed, _H_STEP * max(1.0, abs(t)))


def _finite_sum(*arrays):
    """True when the entries of `arrays` are all finite (one float sum each; cheap for small ones)."""
    for a in arrays:
        total = sum(a.tolist())
        if total - total != 0.0:
            return False
    return True
