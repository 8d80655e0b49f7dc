"""What every baseline shares: the block class, the corridor read as a tube, the plant check.

:class:`Baseline` is a ``ct.NonlinearIOSystem`` (a subclass, as
python-control's ``LinearICSystem`` subclasses ``InterconnectedSystem``)
that also carries the corridor it was built for, the name of its method and
the structure it needs of the plant (:meth:`Baseline.check`).

The laws of the literature are written for a tracking error ``e = y - r``
inside a tube ``|e| < psi``.  A corridor ``lower < y < upper`` is read as
that tube with ``r = (lower + upper)/2`` and ``psi = (upper - lower)/2``
(:func:`tube`): exact for a symmetric corridor, and for an asymmetric one
(``reference_corridor(r, below, above)`` with ``below != above``) the laws
track the corridor's midpoint, not ``r``.  ``psi^2 - e^2`` is computed as
``(upper - y)(y - lower)``, exact up to the bounds.

On a bound and beyond it the published laws are undefined (``ln 0``,
``1/0``).  There the simulator has already declared the exit (at
``1e-14`` of the width by default) but still evaluates the controller
once, and a sampled controller may read a sample taken outside: the two
distances are floored at ``FLOOR = 1e-15`` of the width, so every law stays
finite there (as eps saturates in :func:`ctrlbounds.simulate`), and is
the published formula wherever the output is more than that inside.
"""

from __future__ import annotations

import numbers
from dataclasses import dataclass

import control as ct
import numpy as np

from ..corridors.corridor import Corridor

__all__ = ["Baseline", "Tube", "tube", "input_gain", "as_gain", "affine_model", "static_baseline"]

#: The distances to the bounds are floored at this fraction of the width (see the module).
FLOOR = 1e-15

#: Structures a baseline may need of the plant (the keys of :attr:`Baseline.requires`).
STRUCTURES = ("relative degree one", "positive high-frequency gain")


@dataclass(frozen=True)
class Tube:
    """The corridor at one time (or a grid) read as ``|y - r| < psi``.

    Attributes
    ----------
    e : ndarray
        ``y - r``, with ``r`` the midpoint.
    psi, dpsi : ndarray
        Half-width and its time derivative.
    dr : ndarray
        The midpoint's time derivative.
    below, above : ndarray
        ``y - lower`` and ``upper - y`` (their product is ``psi^2 - e^2``),
        each at least ``FLOOR`` times the width.
    """

    e: np.ndarray
    psi: np.ndarray
    dpsi: np.ndarray
    dr: np.ndarray
    below: np.ndarray
    above: np.ndarray


def tube(corridor, t, y):
    """The corridor at `t` as the tube of the literature, for output `y`.

    Shapes follow :meth:`Corridor.evaluate`: ``(v,)`` for a float `t`,
    ``(v, M)`` for ``M`` times.

    Examples
    --------
    >>> import ctrlbounds as cb
    >>> from ctrlbounds.baselines.base import tube
    >>> tb = tube(cb.Corridor(1.0, 3.0), 0.0, [2.5])
    >>> tb.e, tb.psi, tb.below * tb.above          # psi^2 - e^2 = 1 - 0.25
    (array([0.5]), array([1.]), array([0.75]))
    """
    lo, up, dlo, dup = corridor.evaluate(t)
    y = np.asarray(y, dtype=float)
    floor = FLOOR * (up - lo)
    return Tube(e=y - 0.5 * (lo + up), psi=0.5 * (up - lo), dpsi=0.5 * (dup - dlo),
                dr=0.5 * (dlo + dup), below=np.maximum(y - lo, floor),
                above=np.maximum(up - y, floor))


def as_gain(name, value):
    """A finite positive number (a law's gain), or a ValueError naming it."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real) \
            or not np.isfinite(value) or value <= 0:
        raise ValueError(f"{name} must be a finite number > 0, got {value!r}")
    return float(value)


def check_corridor(corridor):
    """`corridor` itself, or a TypeError if it is not a :class:`Corridor`."""
    if not isinstance(corridor, Corridor):
        raise TypeError(f"corridor must be a ctrlbounds.Corridor, got {type(corridor).__name__}")
    return corridor


def _labels(prefix, size):
    return [f"{prefix}[{i}]" for i in range(size)]


def _signals(labels, prefix):
    return [i for i, label in enumerate(labels) if label.startswith(prefix + "[")]


def input_gain(plant, x, *, t=0.0):
    """``d y'/du`` of `plant` at state `x`: the high-frequency gain.

    For relative degree one, ``y' = dh/dx F(t, x, u, f)`` depends on ``u``
    through this ``(v, m)`` matrix (``C B`` for a linear plant).  Central
    differences of the plant's own ``output`` and ``dynamics`` (python-control's
    public methods) at ``u = 0``, ``f = 0``; exact to rounding when ``h`` is
    linear and ``F`` affine in ``u``.

    Parameters
    ----------
    plant : IO system
        With inputs ``u[i]`` (and ``f[j]``) and outputs ``y[k]``.
    x : array_like
        The plant's state.
    t : float, optional
        The time (default 0).

    Returns
    -------
    ndarray, shape (v, m)

    Examples
    --------
    >>> import control as ct
    >>> from ctrlbounds.baselines.base import input_gain
    >>> plant = ct.nlsys(lambda t, x, u, p: [x[1], -x[0] + 2 * u[0]],
    ...                  lambda t, x, u, p: [x[0] + 0.5 * x[1]], states=2,
    ...                  inputs=["u[0]"], outputs=["y[0]"], name="p")
    >>> input_gain(plant, [0.0, 0.0]).round(9)             # L B = 0.5 * 2
    array([[1.]])
    """
    x = np.asarray(x, dtype=float).reshape(-1)
    u_pos = _signals(plant.input_labels, "u")
    y_pos = _signals(plant.output_labels, "y")
    zero = np.zeros(plant.ninputs)
    n = x.size
    dh = np.empty((len(y_pos), n))
    for j in range(n):
        step = 1e-6 * (1.0 + abs(x[j]))
        hi, lo = x.copy(), x.copy()
        hi[j] += step
        lo[j] -= step
        dh[:, j] = (np.asarray(plant.output(t, hi, zero))[y_pos]
                    - np.asarray(plant.output(t, lo, zero))[y_pos]) / (2 * step)
    dF = np.empty((n, len(u_pos)))
    for i, k in enumerate(u_pos):
        hi, lo = zero.copy(), zero.copy()
        hi[k], lo[k] = 1.0, -1.0
        dF[:, i] = (np.asarray(plant.dynamics(t, x, hi)) - np.asarray(plant.dynamics(t, x, lo))) / 2
    return dh @ dF


class Baseline(ct.NonlinearIOSystem):
    """A published output-constraint law as a python-control block.

    Built by the factories of :mod:`ctrlbounds.baselines`; a
    ``ct.NonlinearIOSystem`` with inputs ``y[k]`` (and those of a wrapped
    controller) and outputs ``u[i]``, used as the controller of
    :func:`ctrlbounds.closed_loop`.

    Parameters
    ----------
    updfcn, outfcn : callable or None
        As for ``ct.nlsys``.
    corridor : Corridor
    method : str
        The law's name (``"funnel"``, ``"ppc"``, ``"blf"``, ``"cbf"``).
    requires : tuple of str
        Structures of the plant the law needs, among ``STRUCTURES``.
    sign : (v, m) ndarray, optional
        For a law that knows the input gain ``b``: the check then also
        asks the plant's gain to have its signs.
    **kwargs
        ``inputs``, ``outputs``, ``states``, ``name``, ``params`` of ``ct.nlsys``.

    Examples
    --------
    >>> import ctrlbounds as cb
    >>> from ctrlbounds.baselines import Baseline, funnel
    >>> ctrl = funnel(cb.Corridor(-1.0, 1.0))
    >>> isinstance(ctrl, Baseline), ctrl.method, ctrl.requires
    (True, 'funnel', ('relative degree one', 'positive high-frequency gain'))
    >>> ctrl.check(cb.linear_plant([[0.0]], [[-1.0]], [[1.0]]), [0.0])
    Traceback (most recent call last):
    ...
    ValueError: funnel needs a positive high-frequency gain of the plant, but plant 'plant' has d y'/du = [[-1.0]] at x0; feed the plant -u (the law assumes y' grows with u)
    """

    def __init__(self, updfcn, outfcn, *, corridor, method, requires, sign=None, **kwargs):
        super().__init__(updfcn, outfcn, **kwargs)
        self.corridor = corridor
        self.method = method
        self.requires = tuple(requires)
        self.sign = sign

    def check(self, plant, x0, *, t=0.0):
        """Refuse a plant outside the law's class, at its initial state.

        Relative degree one: ``d y'/du`` (:func:`input_gain`) is square
        and invertible.  Positive high-frequency gain: its symmetric part
        is positive definite (``C B > 0`` for one input), or, for a law
        given ``b``, its entries have the signs of ``b``.  For a nonlinear
        plant these are checked at ``(t, x0)`` only.

        Parameters
        ----------
        plant : IO system
        x0 : array_like
            The plant's initial state.
        t : float, optional

        Raises
        ------
        ValueError
            Naming the law, the plant, the structure and ``d y'/du``.
        """
        G = input_gain(plant, x0, t=t)
        where = f"{self.method} needs {{}} of the plant, but plant {plant.name!r} has d y'/du = " \
                f"{np.round(G, 12).tolist()} at x0"
        scale = 1e-9 * max(1.0, float(np.max(np.abs(G), initial=0.0)))
        if G.shape[0] != G.shape[1] or np.linalg.svd(G, compute_uv=False).min() <= scale:
            raise ValueError(where.format("relative degree one (d y'/du square and invertible)")
                             + "; for relative degree two use cb.relative_degree_feedback "
                             "(Theorem 4)")
        if "positive high-frequency gain" not in self.requires:
            return
        if self.sign is not None:
            if np.any(np.sign(G) * np.sign(self.sign) < 0):
                raise ValueError(where.format(f"the sign of its model's b = {self.sign.tolist()}"))
        elif np.linalg.eigvalsh(0.5 * (G + G.T)).min() <= 0:
            raise ValueError(where.format("a positive high-frequency gain")
                             + "; feed the plant -u (the law assumes y' grows with u)")


def static_baseline(law, corridor, v, *, method, requires, name, sign=None, m=None):
    """A static :class:`Baseline` ``u = law(tube(corridor, t, y), t, y)`` with inputs ``y[k]``.

    `law` works elementwise on ``(v,)`` or ``(v, M)`` arrays, so the
    block's output is vectorized over a grid of times as well.
    """

    def outfcn(t, x, w, params):
        return law(tube(corridor, t, w), t, w)

    return Baseline(None, outfcn, corridor=corridor, method=method, requires=requires,
                    sign=sign, inputs=_labels("y", v), outputs=_labels("u", v if m is None else m),
                    name=name)


def affine_model(a, b, v):
    """``(a, b)`` of ``y' = a(t, y) + b u``: a callable (None: zero) and a ``(v, m)`` matrix.

    Raises
    ------
    TypeError
        If `a` is not callable.
    ValueError
        If `b` is not finite, has not ``v`` rows, or has a rank below
        ``v`` (an output that ``u`` does not move at relative degree one).
    """
    if a is None:
        a = _zero_drift
    elif not callable(a):
        raise TypeError(f"a must be a callable a(t, y) (the drift of y' = a(t, y) + b u) or None, "
                        f"got {type(a).__name__}")
    B = np.asarray(b, dtype=float)
    B = B.reshape(1, 1) if B.ndim == 0 else B
    if B.ndim != 2 or B.shape[0] != v or not np.all(np.isfinite(B)):
        raise ValueError(f"b must be a finite number or a ({v}, m) matrix (y' = a(t, y) + b u "
                         f"for {v} output(s)), got {b!r}")
    if np.linalg.matrix_rank(B) < v:
        raise ValueError(f"b = {B.tolist()} has rank below {v}: u does not move every output "
                         "through y' (relative degree above one), so the law does not apply")
    return a, B


def _zero_drift(t, y):
    return np.zeros_like(np.asarray(y, dtype=float))
