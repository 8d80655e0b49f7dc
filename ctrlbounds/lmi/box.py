"""Certificates over a box of plants: one P at the box's vertices.

A sweep can refute a box of uncertain plants (one case that leaves is
enough); only a certificate can vouch for the whole box.  The vertex
argument: if the matrix ``M(p, theta)`` of the inequality is *multi-affine*
-- affine in each parameter ``p_j`` and each ``theta_i`` separately, the
others fixed -- then every point of the box is a convex combination of the
vertices with the multilinear weights ``w_v(p) >= 0``, ``sum w_v = 1``, and
``M(p) = sum_v w_v M(v)``.  So ``M(v) < 0`` at every vertex with one ``P``
gives ``M < 0`` on the whole box.

Theorem 3, (5_Th2).  For fixed ``P, beta, K1, K2, T1, T2`` the matrix of
(5_Th2) is linear in ``A, B, G, D`` (:mod:`ctrlbounds.lmi.extended`: every
block is a product of one plant matrix with constants and ``Theta``), so it
is multi-affine in the parameters when ``A, B, G, D`` are; ``L``, the sector
constant ``C`` and the gains must not vary.  Both are *checked*, not assumed
(:func:`check_affinity`): the matrices of ``build`` at the ends and an
interior point of each parameter's interval must lie on one line, and at a
random interior point of the box they must equal the multilinear
interpolation of the vertices, to ``1e-10`` relative.

Fewer vertices.  ``2^q`` parameter vertices times ``2^v`` theta vertices
can be many.  Three reductions, each exact:

1. a parameter that no matrix depends on is dropped (no vertices);
2. parameters that enter only ``G``: the Schur complement of the ``-I_k``
   block of (5_Th2) depends on ``G`` only through ``G G'`` (``G_e G_e' =
   N G G' N'``, ``N = [I; Theta L]``), monotonically; ``G G'`` is
   matrix-convex in an affine ``G``, so if one vertex ``G*`` has
   ``G* G*' >= G_v G_v'`` at every vertex, ``G*`` alone covers the box
   (Example 6: ``G = e_3 g'``, ``G G' = |g|^2 e_3 e_3'``, all 8 vertices of
   ``g in [-3, 3]^3`` have ``|g|^2 = 27``: 8 vertices become 1);
3. the same for parameters that enter only ``D`` (the Schur complement of
   the ``-beta I`` block depends on ``D`` through ``D D'``).

Theorem 2, LMI_Th02.  The law (2_6) is designed on the plant
(``L A + L B Dx = 0``); then ``eps' = theta (-K eps + phi)`` with
``K = -L B De``, LMI_Th02 is affine in ``K`` (the smallest ``K`` over the
vertices decides), and the zero-dynamics condition (ERRATA.md 5) holds on
the box if one ``Q > 0`` has ``Z_v' Q + Q Z_v < 0`` at the vertices of the
(multi-affine, checked) zero-dynamics matrix ``Z = W'(I - B (LB)^-1 L) A W``.

Theorem 4, LMI_Th02 of the reduced system (6_60a).  It does not depend on
the plant, but the law (6_5) is built on the plant's ``Q`` and ``R``: the
theorem covers a box only where ``A, B, L`` are those of the law (``D``,
unknown in Theorem 4, may vary); ``mu < mu_0`` is not computable.
"""

from __future__ import annotations

import dataclasses
import itertools
import time

import numpy as np
import scipy.linalg

from ._cases import THEOREMS, case_blocks, law_transfer, theorem_of
from ._inputs import analysis_matrices, convention_sign
from .region import box_vertices
from .sdp.solve import DEFAULT_FALLBACK, DEFAULT_MARGIN, DEFAULT_SOLVER, solve_sdp
from .subcorridor import theta_bounds
from .theorem2 import theorem2
from .box_sdp import solve_box

__all__ = ["AFFINITY_RTOL", "check_affinity", "certify_box", "largest_certified_box", "scaled_box"]

#: Relative tolerance of the affinity check.
AFFINITY_RTOL = 1e-10
#: Default decay rate of (5_Th2) (Example 6's choice); Theorems 2 and 4 use ``K/2``.
DEFAULT_ALPHA3 = 0.01

#: Up to this many interval parameters the multilinear interpolation of all
#: ``2^q`` vertices is compared with an interior point (beyond: per parameter only).
_INTERPOLATION_MAX = 10


# -- the box ------------------------------------------------------------------------------
@dataclasses.dataclass(frozen=True)
class _Box:
    """Intervals ``name -> (lo, hi)`` (possibly ``lo == hi``) and finite lists."""

    intervals: dict
    choices: dict

    @property
    def names(self):
        return tuple(self.intervals) + tuple(self.choices)

    def center(self):
        point = {k: 0.5 * (lo + hi) for k, (lo, hi) in self.intervals.items()}
        point.update({k: v[0] for k, v in self.choices.items()})
        return point

    def at(self, unit, base=None):
        """The point with interval coordinates ``lo + unit (hi - lo)``."""
        point = dict(self.center() if base is None else base)
        for (name, (lo, hi)), u in zip(self.intervals.items(), unit):
            point[name] = lo + u * (hi - lo)
        return point


def _as_box(space):
    from ..families.space import Choice, as_space

    axes = as_space(space)
    intervals, choices = {}, {}
    for name, axis in axes.items():
        if isinstance(axis, Choice):
            choices[name] = tuple(axis.values)
        else:
            intervals[name] = (axis.low, axis.high)
    return _Box(intervals, choices)


# -- what build gives, per point ------------------------------------------------------------
class _Evaluator:
    """``build`` at parameter points, cached: the blocks and the quantities checked."""

    def __init__(self, build, quantities):
        if not callable(build):
            raise TypeError(f"build must be a callable build(params) -> (closed_loop, x0), "
                            f"got {build!r}")
        self.build, self.quantities, self._cache = build, quantities, {}

    def blocks(self, point):
        key = tuple(sorted((k, repr(v)) for k, v in point.items()))
        if key not in self._cache:
            model, law, transform, _ = case_blocks(self.build(dict(point)),
                                                   f"build({_short(point)})")
            self._cache[key] = (model, law, transform)
        return self._cache[key]

    def values(self, point):
        model, law, _ = self.blocks(point)
        return self.quantities(model, law)


def _short(point):
    return "{" + ", ".join(f"{k!r}: {v:.6g}" if isinstance(v, float) else f"{k!r}: {v!r}"
                           for k, v in point.items()) + "}"


def _plant_quantities(model, law):
    """Theorem 3: the matrices (5_Th2) is linear in, and what must stay fixed."""
    n = model.n
    return {"A": model.A, "B": model.B, "D": model.D,
            "G": model.G if model.G is not None else np.zeros((n, 0))}


def _fixed_quantities3(model, law):
    return {"L": model.L, "sector": np.array([model.sector]), "K2 (law De)": law.De,
            "K1 (law Dy)": law.Dy if law.Dy is not None else np.zeros((law.m, model.v))}


def _zero_dynamics_quantities(model, law):
    """Theorem 2: the zero-dynamics matrix Z and the gain K = -L B De."""
    A, B, L = model.A, model.B, model.L
    LB = L @ B
    if LB.shape[0] != LB.shape[1] or np.linalg.matrix_rank(LB) < LB.shape[0]:
        raise ValueError(f"Theorem 2 needs L B square and invertible, got L B = {LB.tolist()} "
                         "(relative degree > 1: Theorem 4 covers it)")
    W = scipy.linalg.null_space(L)
    A0 = (np.eye(model.n) - B @ np.linalg.solve(LB, L)) @ A
    return {"Z": W.T @ A0 @ W, "K": -(L @ B @ law.De)}


def _compare(name, key, point, got, want, scale, what):
    bad = np.abs(got - want) > AFFINITY_RTOL * scale
    if np.any(bad):
        index = tuple(int(i) for i in np.argwhere(bad)[0])
        raise ValueError(
            f"the plant is not affine in parameter {name!r}: entry {key}{list(index)} is "
            f"{got[index]!r} at {_short(point)}, but {what} gives {want[index]!r} "
            f"(relative difference {abs(got[index] - want[index]) / scale:.3g} > "
            f"{AFFINITY_RTOL:g}); the vertex argument needs matrices affine in each "
            "parameter: make that entry affine (e.g. sweep a new parameter that enters linearly) "
            "or certify a smaller box pointwise")


def check_affinity(build, space, *, quantities=None, seed=0):
    """Check that ``build``'s matrices are affine in every parameter.

    For each interval parameter, at the box's centre and at a random
    interior point, the plant's ``A, B, G, D`` at the interval's ends and
    at an interior point must lie on one line, to ``1e-10`` relative
    (multi-affine: affine in each parameter separately).  Parameters given
    as lists are finite sets of points and are not checked.

    Parameters
    ----------
    build : callable
        ``build(params) -> (closed_loop, x0)``, as for :func:`ctrlbounds.sweep`.
    space : mapping
        ``name -> (low, high)`` or a list of values, as for :func:`ctrlbounds.sweep`.
    quantities : callable, optional
        ``quantities(model, law) -> {name: array}``: what to check (default
        the plant's ``A, B, G, D``).
    seed : int
        Seed of the random interior point.

    Returns
    -------
    dict
        ``parameter -> tuple`` of the names of the quantities it changes
        (empty: the parameter does not enter them).

    Raises
    ------
    ValueError
        Naming the parameter, the matrix entry, its value and the line's,
        when a quantity is not affine in a parameter; for an empty space.

    Examples
    --------
    >>> import ctrlbounds as cb
    >>> phi = cb.eps_transform(cb.Corridor(-1.0, 1.0), "logistic")
    >>> def build(p):
    ...     plant = cb.linear_plant([[p["a"]]], [[p["b"]]], [[1.0]])
    ...     return cb.closed_loop(plant, phi, cb.output_feedback([[0.0]], [[-1.0]])), [0.0]
    >>> check_affinity(build, {"a": (-2.0, -1.0), "b": (1.0, 2.0)})
    {'a': ('A',), 'b': ('B',)}
    >>> def squared(p):
    ...     return build({"a": -p["a"] ** 2, "b": 1.0})
    >>> check_affinity(squared, {"a": (1.0, 2.0)})
    Traceback (most recent call last):
    ...
    ValueError: the plant is not affine in parameter 'a': entry A[0, 0] ...
    """
    box = _as_box(space)
    evaluator = _Evaluator(build, quantities or _plant_quantities)
    return _affinity(evaluator, box, np.random.default_rng(seed))


def _affinity(evaluator, box, rng):
    enters = {name: set() for name in box.intervals}
    names = list(box.intervals)
    bases = [box.center(), box.at(rng.uniform(0.1, 0.9, len(names)))]
    for name in names:
        lo, hi = box.intervals[name]
        if lo == hi:
            continue
        for base, t in zip(bases, (0.5, 0.3)):
            ends = [dict(base, **{name: lo}), dict(base, **{name: hi})]
            inner = dict(base, **{name: lo + t * (hi - lo)})
            f0, f1, ft = (evaluator.values(p) for p in ends + [inner])
            for key in f0:
                a, b, c = (np.asarray(f[key], dtype=float) for f in (f0, f1, ft))
                if not (a.shape == b.shape == c.shape):
                    raise ValueError(f"{key} changes its shape with parameter {name!r}: "
                                     f"{a.shape} at {name}={lo!r}, {b.shape} at {name}={hi!r}")
                scale = max(1.0, float(np.max(np.abs(a), initial=0)),
                            float(np.max(np.abs(b), initial=0)))
                _compare(name, key, inner, c, (1 - t) * a + t * b, scale,
                         f"the line through its values at {name}={lo:g} and {name}={hi:g}")
                if np.any(np.abs(b - a) > AFFINITY_RTOL * scale) or \
                        np.any(np.abs(c - a) > AFFINITY_RTOL * scale):
                    enters[name].add(key)
    return {name: tuple(sorted(keys)) for name, keys in enters.items()}


def _check_interpolation(evaluator, box, vertex_values, names, rng):
    """At a random interior point the quantities equal the multilinear interpolation."""
    active = [n for n in names if box.intervals[n][0] != box.intervals[n][1]]
    if not active:
        return
    unit = rng.uniform(0.1, 0.9, len(active))
    base = box.center()
    point = dict(base)
    for n, u in zip(active, unit):
        lo, hi = box.intervals[n]
        point[n] = lo + u * (hi - lo)
    got = evaluator.values(point)
    for key in got:
        want = 0.0
        for corner, values in vertex_values:
            weight = np.prod([u if corner[n] == box.intervals[n][1] else 1 - u
                              for n, u in zip(active, unit)])
            want = want + weight * np.asarray(values[key], dtype=float)
        g = np.asarray(got[key], dtype=float)
        scale = max(1.0, float(np.max(np.abs(g), initial=0)))
        _compare("+".join(active), key, point, g, np.asarray(want), scale,
                 "the multilinear interpolation of the vertices")


def _require_fixed(evaluator, points, quantities, what):
    """The quantities must be equal at all points (else a ValueError naming one)."""
    first = quantities(*evaluator.blocks(points[0])[:2])
    for point in points[1:]:
        other = quantities(*evaluator.blocks(point)[:2])
        for key, value in first.items():
            if not np.allclose(other[key], value, rtol=AFFINITY_RTOL, atol=AFFINITY_RTOL):
                raise ValueError(
                    f"{key} must be the same for the whole box ({what}), but it differs at "
                    f"{_short(points[0])} and {_short(point)}: {np.round(value, 6).tolist()} "
                    f"vs {np.round(other[key], 6).tolist()}")


# -- vertices and reductions ------------------------------------------------------------------
def _corners(box, names):
    """All combinations of the ends of the intervals `names` and every list value."""
    axes = [sorted({box.intervals[n][0], box.intervals[n][1]}) for n in names]
    axes += [list(box.choices[n]) for n in box.choices]
    keys = list(names) + list(box.choices)
    return [dict(zip(keys, combo)) for combo in itertools.product(*axes)]


def _dominant(evaluator, box, names, key, base):
    """The vertex of `names` whose ``X X'`` (X = model.key) dominates all the others, or None."""
    corners = [dict(base, **c) for c in _corners(_Box(box.intervals, {}), names)]
    grams = []
    for point in corners:
        X = _plant_quantities(*evaluator.blocks(point)[:2])[key]
        grams.append(X @ X.T)
    order = np.argsort([-np.trace(S) for S in grams])
    for j in order:
        scale = max(1.0, float(np.abs(grams[j]).max(initial=0)))
        if all(np.linalg.eigvalsh(grams[j] - S)[0] >= -1e-12 * scale for S in grams):
            return {n: corners[j][n] for n in names}
    return None


def _reduce(evaluator, box, enters):
    """Parameters to take vertices of, the fixed values of the others, and what was done."""
    notes, fixed, vertex_names = [], {}, []
    dropped = [n for n, keys in enters.items() if not keys]
    for n in dropped:
        fixed[n] = box.center()[n]
    if dropped:
        notes.append(f"dropped (no matrix depends on them): {', '.join(dropped)}")
    for key in ("G", "D"):
        only = [n for n, keys in enters.items() if keys == (key,)]
        if not only:
            continue
        base = box.center()
        star = _dominant(evaluator, box, only, key, base)
        if star is None:
            vertex_names += only
            notes.append(f"{', '.join(only)} enter only {key}, but no vertex dominates "
                         f"{key} {key}': all {2 ** len(only)} of their vertices kept")
        else:
            fixed.update(star)
            notes.append(f"{', '.join(only)} enter only {key}: {key} {key}' is largest at "
                         f"{_short(star)}, which covers their {2 ** len(only)} vertices "
                         f"(Schur complement, {key} {key}' matrix-convex)")
    vertex_names += [n for n, keys in enters.items()
                     if keys and keys not in (("G",), ("D",))]
    ordered = [n for n in box.intervals if n in vertex_names]
    return ordered, fixed, notes


# -- theta --------------------------------------------------------------------------------
def _theta_points(theta, T, transforms, v):
    if theta is not None:
        arr = np.array(theta, dtype=float)
        if arr.ndim == 1:
            arr = arr.reshape(1, -1)
        if arr.ndim != 2 or arr.shape[1] != v or arr.shape[0] == 0:
            raise ValueError(f"theta must have shape ({v},) or (p, {v}) (points sharing P, e.g. "
                             f"box_vertices(lo, hi)), got shape {np.shape(theta)}")
        if not np.all(np.isfinite(arr)) or np.any(arr <= 0):
            raise ValueError(f"theta must be finite and > 0, got {arr.tolist()}")
        return arr, "given"
    if T is None:
        raise ValueError("give theta (points of (dPhi/deps)^-1) or T (a horizon or time grid: "
                         "the theta box [min_t, max_t] of 1/dPhi/deps(0, t) of the corridor)")
    grid = np.linspace(0.0, float(T), 401) if np.ndim(T) == 0 else np.asarray(T, dtype=float)
    lo, hi = np.full(v, np.inf), np.zeros(v)
    for phi in transforms:
        bounds = theta_bounds(phi, grid)
        lo, hi = np.minimum(lo, bounds.floor), np.maximum(hi, bounds.need)
    return box_vertices(lo, hi), (f"the corridor's theta box [{np.round(lo, 4).tolist()}, "
                                  f"{np.round(hi, 4).tolist()}] on t in [{grid[0]:g}, "
                                  f"{grid[-1]:g}] (eps = 0 at every time)")


# -- the certificates ---------------------------------------------------------------------------
def certify_box(build, space, *, theorem=None, T1=None, T2=None, theta=None, T=None,
                alpha=None, K=None, convention="(2_8)", reduce=True, margin=DEFAULT_MARGIN,
                solver=DEFAULT_SOLVER, fallback=DEFAULT_FALLBACK, solver_options=None, seed=0):
    """Certify a whole box of plants with one P at its vertices.

    Parameters
    ----------
    build : callable
        ``build(params) -> (closed_loop, x0)``, the same as for
        :func:`ctrlbounds.sweep`; plant and controller must be matrices
        (ctrlbounds' blocks or ``ct.ss``).
    space : mapping
        The box, as for :func:`ctrlbounds.sweep`: ``name -> (low, high)``,
        or a list of values (each value is a point of its own).
    theorem : {"Theorem 2", "Theorem 3", "Theorem 4"}, optional
        Default: the theorem of the controller's law ((2_6), (5_2),
        (6_5)); a different one is refused.
    T1, T2 : array_like, optional
        Analysis matrices of (5_3) (Theorem 3).  Default: searched, with
        ``P = diag(P1, P2)`` (:func:`~ctrlbounds.lmi.search_T`); given, a
        full ``P`` is used.
    theta : (v,) or (p, v) array_like, optional
        Theta points sharing ``P`` (Theorem 3), e.g.
        :func:`~ctrlbounds.lmi.box_vertices` of a theta box.  Default: the
        vertices of ``[min_t, max_t]`` of ``1/dPhi/deps(0, t)`` over `T`.
    T : float or array_like, optional
        Horizon (401 times) or time grid of that default theta box.
    alpha : float, optional
        Decay rate; default 0.01 for (5_Th2), ``K/2`` for LMI_Th02 (the
        ``alpha`` of the smallest ``sqrt(beta/alpha)``).
    K : float, optional
        The gain of (6_5) (Theorem 4 only: the realized filter does not
        separate it from ``mu`` and ``a``); required there.
    convention : {"(2_8)", "(5_3)"}, optional
        Sign of T1, T2 (ERRATA.md 9).
    reduce : bool, optional
        Apply the exact vertex reductions of the module docstring (default
        True).
    margin, solver, fallback, solver_options
        As for :func:`~ctrlbounds.lmi.theorem3`.
    seed : int, optional
        Seed of the random points of the affinity check.

    Returns
    -------
    Certificate
        ``parameters``, ``vertices`` (the parameter points used), ``blocks``
        (LMIs in the SDP), ``elapsed``; ``message`` states the reductions.
        A box counts as certified only with ``feasible=True``.

    Raises
    ------
    ValueError
        A matrix not affine in a parameter (naming both and the entry), a
        matrix that must be fixed varying (``L``, ``C``, the gains), a
        controller the theorem does not cover (a law designed on another
        plant), an empty box, bad theta.
    TypeError
        A closed loop without matrices; unknown keyword arguments.

    Examples
    --------
    ``x' = a x + u``, ``u = -2 eps`` (``L B K2 = -2``), with ``a`` in an
    interval; Theorem 3 at ``theta = 1``:

    >>> import ctrlbounds as cb
    >>> from ctrlbounds import lmi
    >>> phi = cb.eps_transform(cb.Corridor(-1.0, 1.0), "logistic")
    >>> def build(p):
    ...     plant = cb.linear_plant([[p["a"]]], [[1.0]], [[1.0]])
    ...     return cb.closed_loop(plant, phi, cb.output_feedback([[0.0]], [[-2.0]])), [0.0]
    >>> cert = lmi.certify_box(build, {"a": (-2.0, -1.0)}, theta=[1.0])
    >>> cert.feasible, cert.parameters, cert.vertices.ravel().tolist(), cert.blocks
    (True, ('a',), [-2.0, -1.0], 2)
    """
    started = time.perf_counter()
    box = _as_box(space)
    rng = np.random.default_rng(seed)
    probe = _Evaluator(build, _plant_quantities)
    model0, law0, _ = probe.blocks(box.center())
    own = theorem_of(law0)
    if theorem is None:
        theorem = own
    if theorem not in THEOREMS:
        raise ValueError(f"theorem must be one of {THEOREMS}, got {theorem!r}")
    if theorem != own:
        raise ValueError(f"the controller's law is that of {own} ({_LAWS[own]}), which "
                         f"{theorem} does not cover; pass theorem=None or {own!r}")
    if theorem == "Theorem 3":
        cert = _box3(build, box, rng, T1=T1, T2=T2, theta=theta, T=T, alpha=alpha,
                     convention=convention, reduce=bool(reduce), margin=margin,
                     solver=solver, fallback=fallback, solver_options=solver_options)
    else:
        for name, value in (("T1", T1), ("T2", T2), ("theta", theta)):
            if value is not None:
                raise ValueError(f"{name} belongs to (5_Th2) of Theorem 3; {theorem}'s "
                                 "LMI_Th02 holds for every theta")
        runner = _box2 if theorem == "Theorem 2" else _box4
        cert = runner(build, box, rng, alpha=alpha, K=K, margin=margin, solver=solver,
                      fallback=fallback, solver_options=solver_options)
    return dataclasses.replace(cert, elapsed=time.perf_counter() - started)


_LAWS = {"Theorem 2": "state feedback (2_6)", "Theorem 3": "output feedback (5_2)",
         "Theorem 4": "filter (6_5)"}


def _vertex_table(points, names):
    cols = [n for n in names]
    rows = []
    for p in points:
        rows.append([p[n] for n in cols])
    try:
        return np.array(rows, dtype=float), tuple(cols)
    except (TypeError, ValueError):
        return np.array(rows, dtype=object), tuple(cols)


def _vertex_models(build, box, rng, reduce):
    """The plants (5_Th2) must hold for over the box, with the checks of the vertex argument.

    Returns ``(points, models, law, transforms, notes)``: the parameter points
    after the exact reductions, their plant models, the (common) law, the
    distinct transforms and what was reduced, in words.
    """
    evaluator = _Evaluator(build, _plant_quantities)
    enters = _affinity(evaluator, box, rng)
    if reduce:
        names, fixed, notes = _reduce(evaluator, box, enters)
    else:
        names, fixed, notes = [n for n in box.intervals], {}, ["no reduction asked"]
    points = [dict(box.center(), **fixed, **c) for c in _corners(box, names)]
    corners = _corners(_Box(box.intervals, {}), list(box.intervals))
    _require_fixed(evaluator, points + [dict(box.center(), **c) for c in corners[:1] + corners[-1:]],
                   _fixed_quantities3, "(5_Th2) is multi-affine only in A, B, G, D")
    if len(box.intervals) <= _INTERPOLATION_MAX:
        values = [(c, evaluator.values(dict(box.center(), **c))) for c in corners]
        _check_interpolation(evaluator, box, values, list(box.intervals), rng)
    blocks = [evaluator.blocks(p) for p in points]
    models = [b[0] for b in blocks]
    return points, models, blocks[0][1], _distinct([b[2] for b in blocks]), notes


def _box3(build, box, rng, *, T1, T2, theta, T, alpha, convention, reduce, margin, solver,
          fallback, solver_options):
    points, models, law, transforms, notes = _vertex_models(build, box, rng, reduce)
    model = models[0]
    K1 = law.Dy if law.Dy is not None else np.zeros((law.m, model.v))
    K2 = law.De
    pts, theta_note = _theta_points(theta, T, transforms, model.v)
    alpha = DEFAULT_ALPHA3 if alpha is None else float(alpha)
    if not (np.isfinite(alpha) and alpha > 0):
        raise ValueError(f"alpha must be > 0, got alpha={alpha!r}")
    sign = convention_sign(convention)
    search = T1 is None and T2 is None
    if not search:
        T1, T2 = analysis_matrices(model, T1, T2)
    cert = solve_box(models, K1, K2, T1, T2, pts, alpha, sign, convention, margin=margin,
                     bound=1e6 if search else None, solver=solver, fallback=fallback,
                     solver_options=solver_options)
    vertices, cols = _vertex_table(points, box.names)
    message = (f"{len(models)} plants x {len(pts)} theta points = {len(models) * len(pts)} "
               f"LMIs, one P ({'T1, T2 searched, block-diagonal P' if search else 'full P'}); "
               f"theta: {theta_note}; {'; '.join(notes)}; {cert.message}")
    return dataclasses.replace(cert, parameters=cols, vertices=vertices,
                               blocks=len(models) * len(pts), message=message)


def _distinct(transforms):
    from ..families.structure import structure_key

    seen, out = set(), []
    for phi in transforms:
        key = structure_key(phi)
        if key not in seen:
            seen.add(key)
            out.append(phi)
    return out


def _box2(build, box, rng, *, alpha, K, margin, solver, fallback, solver_options):
    if K is not None:
        raise ValueError("K is read from the law of Theorem 2 (K = -L B De); do not pass K")
    evaluator = _Evaluator(build, _zero_dynamics_quantities)
    corners = [dict(box.center(), **c) for c in _corners(box, list(box.intervals))]
    interior = [box.at(rng.uniform(0.05, 0.95, len(box.intervals))) for _ in range(4)]
    for point in corners + interior:
        model, law, _ = evaluator.blocks(point)
        if model.v != 1 or law.m != 1:
            raise ValueError(f"Theorem 2 is stated for m = v = 1, got m={law.m}, v={model.v}")
        residual = model.L @ model.A + model.L @ model.B @ law.Dx
        scale = max(1.0, float(np.abs(model.L @ model.A).max()))
        if np.abs(residual).max() > 1e-9 * scale:
            raise ValueError(
                f"Theorem 2 does not cover this controller at {_short(point)}: the law (2_6) is "
                f"designed on another plant (L A + L B Dx = {np.round(residual, 6).tolist()}, "
                "not 0); build the state feedback from the case's own A, B, L")
    _require_fixed(evaluator, corners[:1] + corners[-1:], lambda m, l: {"L": m.L},
                   "the output")
    _affinity(evaluator, box, rng)
    values = [evaluator.values(p) for p in corners]
    Kmin = float(min(v["K"][0, 0] for v in values))
    if Kmin <= 0:
        raise ValueError(f"Theorem 2 needs K = -L B De > 0; it is {Kmin:g} at a vertex")
    alpha = 0.5 * Kmin if alpha is None else float(alpha)
    cert = theorem2(Kmin, alpha, margin=margin, solver=solver, fallback=fallback,
                    solver_options=solver_options)
    zd_ok, zd_message = _common_lyapunov([v["Z"] for v in values], margin, solver, fallback,
                                         solver_options)
    feasible = cert.feasible and zd_ok
    status = cert.status if not cert.feasible else ("feasible" if zd_ok else "infeasible")
    vertices, cols = _vertex_table(corners, box.names)
    message = (f"LMI_Th02 at the smallest K = {Kmin:.6g} of {len(corners)} vertices: "
               f"{cert.message}; zero dynamics (ERRATA.md 5): {zd_message}")
    return dataclasses.replace(cert, feasible=feasible, status=status, message=message,
                               parameters=cols, vertices=vertices, blocks=1 + len(corners))


def _common_lyapunov(Zs, margin, solver, fallback, solver_options):
    """One ``Q >= I`` with ``Z_v' Q + Q Z_v <= -margin I`` at all vertices (numpy-checked)."""
    import cvxpy as cp

    size = Zs[0].shape[0]
    if size == 0:
        return True, "none (n = v)"
    Q = cp.Variable((size, size), symmetric=True)
    cons = [Q >> np.eye(size)]
    cons += [Z.T @ Q + Q @ Z << -margin * np.eye(size) for Z in Zs]
    out = solve_sdp(cp.Problem(cp.Minimize(0), cons), solver=solver, fallback=fallback,
                    options=solver_options)
    if out.status != "feasible" or Q.value is None:
        worst = max(float(np.linalg.eigvals(Z).real.max()) for Z in Zs)
        return False, (f"no common Lyapunov Q on {len(Zs)} vertices ({out.message}; "
                       f"largest Re eig at a vertex {worst:.4g})")
    Qv = 0.5 * (Q.value + Q.value.T)
    worst = max(float(np.linalg.eigvalsh(Z.T @ Qv + Qv @ Z)[-1]) for Z in Zs)
    ok = worst < 0 and np.linalg.eigvalsh(Qv)[0] > 0
    return ok, (f"common Lyapunov Q on {len(Zs)} vertices, max eig {worst:.3g}"
                + ("" if ok else " (numpy check failed)"))


def _box4(build, box, rng, *, alpha, K, margin, solver, fallback, solver_options):
    if K is None:
        raise ValueError("Theorem 4 needs K=, the gain of (6_5) (the realized filter does not "
                         "separate K from mu and a)")
    K = float(K)
    evaluator = _Evaluator(build, lambda m, l: {"D": m.D})
    corners = [dict(box.center(), **c) for c in _corners(box, list(box.intervals))]
    _require_fixed(evaluator, corners, lambda m, l: {"A": m.A, "B": m.B, "L": m.L},
                   "Theorem 4's law (6_5) is built on the plant's Q(p) and R(p); only D, "
                   "unknown in Theorem 4, may vary")
    model, law, _ = evaluator.blocks(corners[0])
    poles = np.linalg.eigvals(model.A)
    if np.any(poles.real >= 0):
        raise ValueError(f"Theorem 4 assumes A Hurwitz; A has eigenvalues "
                         f"{np.round(poles, 6).tolist()}")
    C = law_transfer(law, poles)
    ref = np.abs(law_transfer(law, [1j])).max()
    if np.abs(C).max() > 1e-6 * max(1.0, ref):
        raise ValueError("Theorem 4 does not cover this controller: (6_5) is -K Q(p)/(R(p)...) "
                         "with Q(p) = det(pI - A), but the law does not vanish at the plant's "
                         f"poles {np.round(poles, 6).tolist()} (|C| = {np.abs(C).max():.3g}): "
                         "it was designed on another plant")
    alpha = 0.5 * K if alpha is None else float(alpha)
    cert = theorem2(K, alpha, margin=margin, solver=solver, fallback=fallback,
                    solver_options=solver_options)
    vertices, cols = _vertex_table(corners, box.names)
    message = (f"LMI_Th02 of the reduced system (6_60a) (independent of D, which alone varies "
               f"over the box): {cert.message}; not certified: mu < mu_0 (Theorem 4's mu_0 "
               "is not computable)")
    return dataclasses.replace(cert, message=message, parameters=cols, vertices=vertices,
                               blocks=1)


# -- the largest certified box ------------------------------------------------------------
def _scaled(box, nominal, s):
    intervals = {n: (nominal[n] + s * (lo - nominal[n]), nominal[n] + s * (hi - nominal[n]))
                 for n, (lo, hi) in box.intervals.items()}
    return intervals


def _as_space(intervals, choices):
    out = {}
    for n, (lo, hi) in intervals.items():
        out[n] = (float(lo), float(hi)) if lo != hi else [float(lo)]
    out.update({n: list(v) for n, v in choices.items()})
    return out


def scaled_box(space, nominal, s):
    """The box ``nominal + s (box - nominal)``, as a space.

    Parameters
    ----------
    space : mapping
        Intervals ``name -> (low, high)`` and lists (the lists are kept as they are).
    nominal : dict
        A point of the box: a value for every interval parameter.
    s : float
        The scale, ``0 <= s <= 1`` (0: the nominal point; 1: the box).

    Examples
    --------
    >>> scaled_box({"a": (-5.0, 0.0), "c": [1, 2]}, {"a": -1.0}, 0.5)
    {'a': (-3.0, -0.5), 'c': [1, 2]}
    """
    s = float(s)
    if not 0.0 <= s <= 1.0:
        raise ValueError(f"the scale s must lie in [0, 1], got s={s!r}")
    box = _as_box(space)
    return _as_space(_scaled(box, _check_nominal(box, nominal), s), box.choices)


def _check_nominal(box, nominal):
    if not isinstance(nominal, dict):
        raise TypeError(f"nominal must be a dict of parameter values, got {nominal!r}")
    missing = [n for n in box.intervals if n not in nominal]
    extra = [n for n in nominal if n not in box.intervals and n not in box.choices]
    if missing or extra:
        raise ValueError(f"nominal must give every interval parameter of space and nothing else: "
                         f"missing {missing}, unknown {extra}")
    out = {}
    for n, (lo, hi) in box.intervals.items():
        value = float(nominal[n])
        if not (lo <= value <= hi):
            raise ValueError(f"nominal[{n!r}] = {value!r} is outside the box "
                             f"[{lo!r}, {hi!r}]; the box is scaled about its nominal point")
        out[n] = value
    return out


def largest_certified_box(build, space, nominal, *, resolution=1 / 64, theorem=None, T1=None,
                          T2=None, theta=None, T=None, alpha=None, K=None, convention="(2_8)",
                          reduce=True, margin=DEFAULT_MARGIN, solver=DEFAULT_SOLVER,
                          fallback=DEFAULT_FALLBACK, solver_options=None, seed=0):
    """The largest certified scaling of a box about its nominal point.

    The box ``nominal + s (box - nominal)``, ``0 <= s <= 1``, is certified
    with :func:`certify_box` first at ``s = 1``, then by bisection on ``s``
    down to `resolution` (certification is monotone in ``s``: a ``P`` valid
    on a box is valid on every box inside it).  List parameters keep all
    their values.

    Parameters
    ----------
    build, space
        As for :func:`certify_box` (and :func:`ctrlbounds.sweep`).
    nominal : dict
        A point of the box for every interval parameter.
    resolution : float, optional
        Bisection stops when the bracket of ``s`` is shorter (default 1/64).
    theorem, T1, T2, theta, T, alpha, K, convention, reduce, margin, solver, fallback,
    solver_options, seed
        As for :func:`certify_box`.

    Returns
    -------
    scale : float
        The largest certified ``s`` found (within `resolution`); 0.0 if
        not even the nominal point is certified.
    certified_space : dict or None
        The certified box, like `space` (a fixed value as a one-element
        list); None if nothing is certified.
    certificate : Certificate
        Of the certified box (of the nominal point if nothing is).

    Raises
    ------
    ValueError
        A nominal point outside the box or missing a parameter, a bad
        resolution; and everything :func:`certify_box` raises.

    Examples
    --------
    Theorem 2 on ``x1' = p x1 + x2``, ``x2' = u``, ``y = x2``: the zero
    dynamics are ``x1' = p x1``, so exactly the plants with ``p < 0`` are
    covered; about ``p = -1`` in ``[-1, 1]`` the largest box is ``s < 1/2``:

    >>> import ctrlbounds as cb
    >>> from ctrlbounds import lmi
    >>> phi = cb.eps_transform(cb.Corridor(-1.0, 1.0), "logistic")
    >>> def build(p):
    ...     A, B, L = [[p["p"], 1.0], [0.0, 0.0]], [[0.0], [1.0]], [[0.0, 1.0]]
    ...     ctrl = cb.state_feedback(A, B, L, 2.0)
    ...     return cb.closed_loop(cb.linear_plant(A, B, L), phi, ctrl), [0.0, 0.0]
    >>> s, box, cert = lmi.largest_certified_box(build, {"p": (-1.0, 1.0)}, {"p": -1.0})
    >>> s, box, cert.feasible
    (0.484375, {'p': (-1.0, -0.03125)}, True)
    """
    box = _as_box(space)
    nominal = _check_nominal(box, nominal)
    resolution = float(resolution)
    if not (0 < resolution < 1):
        raise ValueError(f"resolution must be in (0, 1), got resolution={resolution!r}")
    options = dict(theorem=theorem, T1=T1, T2=T2, theta=theta, T=T, alpha=alpha, K=K,
                   convention=convention, reduce=reduce, margin=margin, solver=solver,
                   fallback=fallback, solver_options=solver_options, seed=seed)

    def attempt(s):
        scaled = _as_space(_scaled(box, nominal, s), box.choices)
        return scaled, certify_box(build, scaled, **options)

    space1, cert1 = attempt(1.0)
    if cert1.feasible:
        return 1.0, space1, cert1
    space0, cert0 = attempt(0.0)
    if not cert0.feasible:
        return 0.0, None, cert0
    lo, hi, best = 0.0, 1.0, (space0, cert0)
    while hi - lo > resolution:
        mid = 0.5 * (lo + hi)
        trial = attempt(mid)
        if trial[1].feasible:
            lo, best = mid, trial
        else:
            hi = mid
    return lo, best[0], best[1]
