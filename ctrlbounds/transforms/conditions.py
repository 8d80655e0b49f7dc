"""Numerical check of the paper's conditions (a)-(d) on a grid.

The conditions of section 3 on ``y = Phi(eps, t)``:

(a) ``lower_i(t) < Phi_i(eps, t) < upper_i(t)``;
(b) ``Phi^-1(y, t)`` exists on the corridor (checked as strict monotonicity in
    eps and a round trip ``Phi^-1(Phi(eps, t), t) = eps``);
(c) ``Phi`` is C1 with ``det(dPhi/deps) != 0`` (checked: ``deps`` is finite
    and agrees with a finite difference of ``phi``), plus the extra
    hypothesis ``dPhi/deps > 0`` of Theorems 2-4;
(d) ``dPhi/dt`` is bounded (checked: finite, below `dt_bound`, and agreeing
    with a finite difference of ``phi`` in t).

A grid can refute a condition but never prove it for all ``t >= 0``: the
report says what was checked where.

Far out in eps, on a corridor narrow compared with its distance from 0, the
float ``y = Phi(eps, t)`` rounds onto a bound although Phi is strictly inside
(e.g. ``49.99 < y < 50.01`` with the logistic sigmoid at ``eps = -30``).  So
(a) uses the transform's own :meth:`~ctrlbounds.Transform.margin` (exact for
:class:`~ctrlbounds.EpsTransform`), (b) is checked where the float ``y`` is
strictly inside, and the finite differences allow for the rounding of ``y``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .._validation import as_positive
from .base import Transform

__all__ = ["ConditionsReport", "check_conditions"]

_DEFAULT_EPS = np.concatenate([-np.geomspace(30.0, 1e-2, 30), [0.0], np.geomspace(1e-2, 30.0, 30)])


@dataclass(frozen=True)
class ConditionsReport:
    """Result of :func:`check_conditions`.

    Attributes
    ----------
    ok : bool
        True when every condition held at every grid point.
    conditions : dict
        ``{"a": bool, "b": bool, "c": bool, "d": bool, "positive": bool}``;
        ``"positive"`` is ``dPhi/deps > 0``.
    failures : tuple of str
        One message per failed condition, naming channel, t, eps and values.
    min_margin, max_roundtrip_error, min_deps, max_abs_dt : float
        Worst values found on the grid.
    n_points : int
        Number of ``(eps, t)`` points per channel that were checked.

    Examples
    --------
    >>> phi = cb.eps_transform(cb.scaled_corridor(cb.funnel(4.01, 0.1, 0.5), 0.8, 1.0))
    >>> report = cb.check_conditions(phi, np.linspace(0.0, 10.0, 11))
    >>> report.ok, report.failures, report.n_points
    (True, (), 671)
    >>> sorted(report.conditions)
    ['a', 'b', 'c', 'd', 'positive']
    """

    ok: bool
    conditions: dict = field(repr=False)
    failures: tuple
    min_margin: float
    max_roundtrip_error: float
    min_deps: float
    max_abs_dt: float
    n_points: int

    def __str__(self):
        rows = [f"conditions (a)-(d) on {self.n_points} points per channel: "
                + ("all hold" if self.ok else "FAILED")]
        for key, label in (("a", "(a) inside the corridor"), ("b", "(b) invertible"),
                           ("c", "(c) C1, det dPhi/deps != 0"), ("positive", "    dPhi/deps > 0"),
                           ("d", "(d) dPhi/dt bounded")):
            rows.append(f"  {label:<30} {'ok' if self.conditions[key] else 'FAILS'}")
        rows.append(f"  min margin {self.min_margin:.3g}, max round-trip error "
                    f"{self.max_roundtrip_error:.3g}, min dPhi/deps {self.min_deps:.3g}, "
                    f"max |dPhi/dt| {self.max_abs_dt:.3g}")
        rows.extend(f"  - {msg}" for msg in self.failures)
        return "\n".join(rows)


def check_conditions(phi, t, eps=None, *, dt_bound=1e6, rtol=1e-5):
    """Check conditions (a)-(d) and ``dPhi/deps > 0`` on a grid.

    The conditions are those of section 3.

    Parameters
    ----------
    phi : Transform
        A transform from :func:`~ctrlbounds.eps_transform` or a user
        :class:`~ctrlbounds.transforms.base.Transform`.
    t : array_like
        Times to check: a number or a 1-D array of times ``>= 0`` (the
        conditions of section 3 are stated for ``t >= 0``).
    eps : array_like, optional
        Values of eps, used in every channel (default: 61 points from -30
        to 30, denser near 0).
    dt_bound : float, optional
        Largest ``|dPhi/dt|`` accepted as bounded (default ``1e6``).
    rtol : float, optional
        Relative tolerance of the round-trip and finite-difference checks
        (default ``1e-5``).

    Returns
    -------
    ConditionsReport

    Raises
    ------
    TypeError
        If `phi` is not a Transform or `t` is not numbers.
    ValueError
        If `t` is not 1-D, has a negative time, or `t` or `eps` is empty
        or not finite.

    Examples
    --------
    The transform of Example 2 on the funnel (2_9):

    >>> phi = cb.eps_transform(cb.scaled_corridor(cb.funnel(4.01, 0.1, 0.5), 0.8, 1.0))
    >>> report = cb.check_conditions(phi, np.linspace(0.0, 10.0, 11))
    >>> report.ok, report.conditions["d"]
    (True, True)
    >>> report.min_deps > 0
    True
    """
    dt_bound = as_positive("dt_bound", dt_bound)
    rtol = as_positive("rtol", rtol)
    if not isinstance(phi, Transform):
        raise TypeError(f"phi must be a ctrlbounds Transform, got {type(phi).__name__}")
    t = _check_times(t)
    grid = _DEFAULT_EPS if eps is None else np.asarray(eps, dtype=float).reshape(-1)
    if t.size == 0 or grid.size < 2 or not (np.all(np.isfinite(t)) and np.all(np.isfinite(grid))):
        raise ValueError("t and eps must be non-empty finite grids (eps with at least 2 values)")
    grid = np.unique(grid)
    mesh = _Mesh(phi, grid, t)
    with np.errstate(all="ignore"):
        checks = {
            "a": _check_inside(mesh),
            "b": _check_inverse(mesh, rtol),
            "c": _check_deps(mesh, rtol),
            "positive": _check_positive(mesh),
            "d": _check_dt(mesh, dt_bound),
        }
    failures = tuple(msg for msg in checks.values() if msg)
    conditions = {key: not msg for key, msg in checks.items()}

    def worst(reduce, values):
        finite = np.isfinite(values)
        return float(reduce(values[finite])) if finite.any() else float("nan")

    return ConditionsReport(
        ok=not failures,
        conditions=conditions,
        failures=failures,
        min_margin=worst(np.min, mesh.margin),
        max_roundtrip_error=worst(np.max, mesh.roundtrip_error()),
        min_deps=worst(np.min, mesh.d_eps),
        max_abs_dt=worst(np.max, np.abs(mesh.d_t)),
        n_points=int(mesh.E.size),
    )


def _check_times(t):
    """The times of :func:`check_conditions`: a 1-D array of times ``>= 0``."""
    try:
        times = np.asarray(t, dtype=float)
    except (TypeError, ValueError):
        raise TypeError(f"t must be a 1-D array of times, got {t!r}") from None
    times = times.reshape(1) if times.ndim == 0 else times
    if times.ndim != 1:
        raise ValueError(f"t must be a 1-D array of times, got an array of shape {times.shape}; "
                         "pass e.g. np.linspace(0, t_end, 101)")
    early = times < 0
    if np.any(early):
        k = int(np.argmax(early))
        raise ValueError(f"t must be times >= 0 (conditions (a)-(d) are for t >= 0), got "
                         f"t[{k}]={float(times[k])!r}")
    return times


class _Mesh:
    """All ``(eps, t)`` points of the check, flattened: point j is ``(E[j], T[j])``."""

    def __init__(self, phi, grid, t):
        self.phi, self.grid, self.t = phi, grid, t
        self.T = np.repeat(t, grid.size)
        self.E = np.tile(grid, t.size)
        self.eps = np.broadcast_to(self.E, (phi.v, self.E.size))
        with np.errstate(all="ignore"):
            self.y = phi.phi(self.eps, self.T)
            self.lo, self.up = phi.corridor.lower(self.T), phi.corridor.upper(self.T)
            self.d_eps = phi.deps(self.eps, self.T)
            self.d_t = phi.dt(self.eps, self.T)
            # The transform's own margin (exact for EpsTransform): far out, the float y
            # may round onto a bound although Phi is strictly inside.
            self.margin = phi.margin(self.eps, self.T)
        # Points where y, as a float, is strictly inside and so can be inverted.
        self.resolved = (self.y > self.lo) & (self.y < self.up)

    def roundtrip_error(self):
        back = self.phi.inverse(self.y, self.T)
        return np.abs(back - self.eps) / (1.0 + np.abs(self.eps))

    def first(self, mask, what, detail):
        """Message for the first True entry of a ``(v, N)`` mask."""
        i, j = np.argwhere(mask)[0]
        return f"{what} in channel {i} at t={self.T[j]:.6g}, eps={self.E[j]:.6g}: {detail(i, j)}"

    def central_difference(self, in_time):
        if in_time:
            h = 1e-6 * np.maximum(1.0, np.abs(self.T))
            return (self.phi.phi(self.eps, self.T + h) - self.phi.phi(self.eps, self.T - h)) / (2 * h)
        h = 1e-6 * np.maximum(1.0, np.abs(self.eps))
        return (self.phi.phi(self.eps + h, self.T) - self.phi.phi(self.eps - h, self.T)) / (2 * h)


def _check_inside(m):
    bad = ~(m.margin > 0)
    if bad.any():
        return m.first(bad, "(a) Phi is not strictly inside the corridor",
                       lambda i, j: f"Phi={m.y[i, j]:.6g} not in ({m.lo[i, j]:.6g}, {m.up[i, j]:.6g})")
    return ""


def _check_inverse(m, rtol):
    err = m.roundtrip_error()
    # y is a float: near a bound it resolves eps only to ulp(y) / (dPhi/deps).
    resolution = 4 * np.spacing(np.abs(m.y) + np.abs(m.lo) + np.abs(m.up)) / m.d_eps
    # (a) reports points that are not resolved; they cannot be inverted in floats.
    bad = m.resolved & ~(err <= rtol + resolution / (1.0 + np.abs(m.eps)))
    if bad.any():
        return m.first(bad, "(b) the inverse does not round-trip",
                       lambda i, j: f"relative error {err[i, j]:.6g}")
    shape = (m.phi.v, m.t.size, m.grid.size)
    curve, resolved = m.y.reshape(shape), m.resolved.reshape(shape)
    step = np.diff(curve, axis=2)
    both = resolved[:, :, 1:] & resolved[:, :, :-1]
    rises = np.where(both, step > 0, step >= 0)
    if not rises.all():
        i, a, b = np.argwhere(~rises)[0]
        return (f"(b) Phi is not strictly increasing in channel {i} at t={m.t[a]:.6g} "
                f"between eps={m.grid[b]:.6g} and {m.grid[b + 1]:.6g}")
    return ""


def _check_deps(m, rtol):
    fd = m.central_difference(in_time=False)
    # plus the rounding noise of the difference quotient, ulp(y) / h
    h = 1e-6 * np.maximum(1.0, np.abs(m.eps))
    noise = 4 * np.spacing(np.abs(m.y) + np.abs(m.lo) + np.abs(m.up)) / h
    tol = rtol * np.abs(fd) + 1e-9 * np.abs(m.up - m.lo) + noise
    bad = ~np.isfinite(m.d_eps) | ~(np.abs(m.d_eps - fd) <= tol)
    if bad.any():
        return m.first(bad, "(c) dPhi/deps is not a continuous derivative of Phi",
                       lambda i, j: f"dPhi/deps={m.d_eps[i, j]:.6g}, finite difference {fd[i, j]:.6g}")
    return ""


def _check_positive(m):
    bad = ~(m.d_eps > 0)
    if bad.any():
        return m.first(bad, "dPhi/deps > 0 fails", lambda i, j: f"dPhi/deps={m.d_eps[i, j]:.6g}")
    return ""


def _check_dt(m, dt_bound):
    bad = ~np.isfinite(m.d_t) | ~(np.abs(m.d_t) <= dt_bound)
    if bad.any():
        return m.first(bad, "(d) dPhi/dt is not bounded",
                       lambda i, j: f"dPhi/dt={m.d_t[i, j]:.6g} (bound {dt_bound:g})")
    fd = m.central_difference(in_time=True)
    scale = np.abs(fd) + np.abs(m.up) + np.abs(m.lo) + 1.0
    bad = ~(np.abs(m.d_t - fd) <= 1e-4 * scale)
    if bad.any():
        return m.first(bad, "(d) dPhi/dt does not match Phi",
                       lambda i, j: f"dPhi/dt={m.d_t[i, j]:.6g}, finite difference {fd[i, j]:.6g}")
    return ""
