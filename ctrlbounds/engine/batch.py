"""Many closed loops of one structure as one vectorized right-hand side.

:class:`~ctrlbounds.engine.loop.EpsLoop` writes a closed loop of matrix
blocks as ``[M x'; xi'] = H [w; y; f] + [M G phi(x, t); 0]`` in the
coordinates ``w = (z, eps, xi)`` (:mod:`.loop`, :mod:`.matrices`).  Cases of
a parameter sweep usually differ only in the numbers: the same plant sizes,
the same nonlinearity function, the same controller order, input limits or
none.  Such cases form a *group*: their matrices are stacked into
``(., ., N)`` arrays and one call of the group's right-hand side evaluates
all of them with a few long vector operations; input limits are the
plant's ``sat(u)`` with ``u`` taken out of ``H``.  The transform is
evaluated once per distinct transform, vectorized over its cases at their
own times; equal transforms built anew in every case count as one
(:func:`~ctrlbounds.families.structure.structure_key`).  What a transform
needs of the times (:meth:`~ctrlbounds.Transform.time_data`: the bounds, for
an :class:`~ctrlbounds.EpsTransform`) is evaluated once per solver step
(:meth:`BatchLoop.at`), not once per Newton iteration.  The loop asks the
transforms only through their interface (``evaluate_on``, ``curvature``,
``output_and_margin``), never for their class.

:func:`batchable` says which loops it integrates, :func:`group_key` which
cases can share a group; :mod:`ctrlbounds.sweeps.batch_loop` integrates a
group and takes its verdict.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..families.structure import structure_key
from .loop import EpsLoop
from .matrices import control_rows

__all__ = ["BatchLoop", "BatchNonlinearity", "batchable", "group_key"]

_TINY = np.finfo(float).tiny


def batchable(spec):
    """True when the batched loop integrates `spec`.

    Matrices, continuous-time, and limits (if any) constant and without
    anti-windup; other loops run one by one.
    """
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
class BatchNonlinearity:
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
    """``sum_k M[:, k] * columns[k]`` for ``M`` (i, j, rows) and ``columns`` (j, rows).

    The products summed over ``k`` in order, by a reduction over an axis that
    is not the rows' one: each row's value is then the same whichever rows
    are evaluated with it (an ``einsum`` over the rows' axis rounded
    differently with the number of rows, so a case's result depended by an
    ulp on the cases beside it in the Newton working set, and by up to 5e-9
    on the chunk it ran in; ``docs/sweeps.md``).
    """
    return np.multiply(M, columns[None]).sum(axis=1)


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
        #: The law maps stacked, ``(N, m, size + v)``: the cases' ``u`` in one product.
        self.law_stack = np.stack(self.law_maps)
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
        self.nonlinearity = (BatchNonlinearity(first.model.nonlinearity, first.n, first.model.k)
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
        _, _, p, d_t, _, out, _ = self._parts(X, parts)
        return self._eps_rates(out, p, d_t).T

    def _eps_rates(self, lin, p, d_t):
        """``w'`` on columns from the linear part: the eps rows ``(L x' - dPhi/dt) / (dPhi/deps)``.

        Eq. (2_3); ``dPhi/deps`` underflows to 0 only far beyond the exit threshold.
        Overwrites and returns `lin`.
        """
        nz, n = self.nz, self.n
        lin[nz:n] = (lin[nz:n] - d_t) / np.maximum(p, _TINY)
        return lin

    def rhs(self, t, X, cases):
        """``w'`` of the rows ``X`` (rows, size) of cases `cases` at times `t`."""
        return self._rhs(X, self._time_parts(t, cases))

    __call__ = rhs

    def jacobian(self, t, X, cases):
        """``dw'/dw`` of the rows, shape (rows, size, size) (:meth:`rhs_and_jacobian`)."""
        return self.rhs_and_jacobian(t, X, cases)[1]

    def rhs_and_jacobian(self, t, X, cases):
        """``(w', dw'/dw)`` of the rows, shapes (rows, size) and (rows, size, size).

        Both from one evaluation of the time parts and the linear part (the
        stiff solver needs both at the start of a step).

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
        lin[nz:n] = rate
        return lin.T, J.transpose(2, 0, 1)

    def applied(self, u, cases):
        """``sat(u)`` of ``(r, m, M)`` demands of the cases `cases`: what the plants received."""
        if not self.limited:
            return u
        lo, hi = self.u_low[:, cases].T[:, :, None], self.u_high[:, cases].T[:, :, None]
        return np.minimum(np.maximum(u, lo), hi)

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
