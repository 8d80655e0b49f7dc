"""Real actuators and sensors: input limits, anti-windup, measurement noise.

A closed loop from :func:`~ctrlbounds.closed_loop` with ``u_limits`` feeds
the plant ``sat(u) = min(max(u, u_min(t)), u_max(t))`` channel by channel;
the controller's own output (the *demand*) is kept for the response.
With measurement noise ``n(t)`` the controller reads ``y + n`` and
``eps = Phi^-1(y + n, t)``, saturated as the transform block does
(:func:`~ctrlbounds.blocks.transform_block.saturation_limit`), while the
true ``y`` decides inside/outside.

Anti-windup (only for controllers with states, when a limit is given):

- ``None`` (default): none, the plain saturation of the demand (what the
  actuator does; Lipschitz in the state, so the solvers step through it);
- ``"conditional"``: conditional integration (clamping).  While a
  channel ``i`` is saturated and the controller's state derivative moves
  its demand further past the limit, ``(G xi')_i`` of the same sign as
  ``u_i - sat(u_i)``, the state derivative is set to zero, so the state
  stops winding up and unwinds as soon as the error changes sign;
- ``"back-calculation"``: ``xi' += G^+ (sat(u) - u) / T_t`` with tracking
  time ``T_t`` (``tracking_time``), the multi-input form of the PI rule
  ``I' += (sat(u) - u) / T_t``;

Conditional integration switches ``xi'`` on and off, a discontinuous
right-hand side: a continuous-time controller with fast states chatters
on the switch (Example 7's filter under a limit tried by
:func:`~ctrlbounds.smallest_input_limit`: LSODA reached its 500000 steps
at t = 1.24 s), so it is not the default; on a sampled
controller the switch acts once per sample and costs nothing.

``G = du/dxi`` is ``Cc`` of a :class:`~ctrlbounds.LinearLaw`, or a forward
difference of the user's output function (evaluated only while saturated).
"""

from __future__ import annotations

import numbers
from dataclasses import dataclass
from typing import Optional

import numpy as np

from ..blocks.transform_block import SATURATION_MARGIN
from ..corridors.bounds import Bound, Constant, as_bound

__all__ = ["InputLimits", "input_limits", "ANTI_WINDUP", "measurement"]

#: The anti-windup schemes.
ANTI_WINDUP = (None, "conditional", "back-calculation")


#: The infinite value that leaves each side open.
_OPEN = {"u_min": -np.inf, "u_max": np.inf}


def _inverted_infinities(u_limits):
    """What of `u_limits` is an infinity on the wrong side (``u_min=inf``, ``u_max=-inf``)."""
    wrong = [f"{name}={value!r}" for name, value in zip(_OPEN, u_limits)
             if isinstance(value, numbers.Real) and not isinstance(value, bool)
             and np.isinf(value) and value != _OPEN[name]]
    return " and ".join(wrong)


def _side(value, m, name):
    """A bound of size `m` (or None for an open side: None, or its own infinity)."""
    if value is None:
        return None
    if isinstance(value, numbers.Real) and not isinstance(value, bool) and np.isinf(value):
        return None  # the side's own infinity (the other was refused by input_limits)
    bound = value if isinstance(value, Bound) else as_bound(value, name=name)
    if bound.size not in (1, m):
        raise ValueError(
            f"{name} must have one entry per plant input ({m}) or a single value, got "
            f"{bound.size} entries; pass u_limits=(u_min, u_max) with vectors of length {m}"
        )
    return bound


@dataclass(frozen=True, eq=False)
class InputLimits:
    """Limits ``u_min(t) <= u <= u_max(t)`` of the plant's inputs.

    Attributes
    ----------
    m : int
        Number of plant inputs.
    lower, upper : Bound or None
        ``u_min`` and ``u_max`` (None: unlimited on that side).
    anti_windup : {None, "conditional", "back-calculation"}
    tracking_time : float or None
        ``T_t`` of back-calculation.

    Examples
    --------
    >>> import ctrlbounds as cb
    >>> plant = cb.linear_plant([[0.0]], [[1.0]], [[1.0]])
    >>> phi = cb.eps_transform(cb.Corridor(-1.0, 1.0))
    >>> ctrl = cb.state_feedback([[0.0]], [[1.0]], [[1.0]], 1.0)
    >>> limits = cb.closed_loop(plant, phi, ctrl, u_limits=(-0.5, 2.0)).spec.limits
    >>> limits.at(3.0)
    (array([-0.5]), array([2.]))
    """

    m: int
    lower: Optional[Bound]
    upper: Optional[Bound]
    anti_windup: Optional[str] = None
    tracking_time: Optional[float] = None

    @property
    def constant(self):
        """True when both sides are constants (the common case, evaluated once)."""
        return all(b is None or isinstance(b, Constant) for b in (self.lower, self.upper))

    def on(self, times):
        """``(u_min, u_max)`` at an array of times, each ``(m, M)`` (``-inf``/``inf`` if open)."""
        times = np.atleast_1d(np.asarray(times, dtype=float))
        lo = (np.full((self.m, times.size), -np.inf) if self.lower is None
              else np.broadcast_to(self.lower.value(times), (self.m, times.size)))
        hi = (np.full((self.m, times.size), np.inf) if self.upper is None
              else np.broadcast_to(self.upper.value(times), (self.m, times.size)))
        return np.array(lo, dtype=float), np.array(hi, dtype=float)

    def at(self, t):
        """``(u_min, u_max)`` at one time, each ``(m,)``."""
        lo, hi = self.on(np.array([float(t)]))
        return lo[:, 0], hi[:, 0]

    def breakpoints(self, t0, t1):
        """Kinks of time-varying limits in ``(t0, t1)`` (restarts of the integration)."""
        parts = [b.breakpoints(t0, t1) for b in (self.lower, self.upper) if b is not None]
        return np.unique(np.concatenate(parts)) if parts else np.zeros(0)

    def check(self, times):
        """Raise ``ValueError`` unless ``u_min < u_max`` at every time of `times`."""
        lo, hi = self.on(times)
        bad = ~(lo < hi)
        if np.any(bad):
            i, j = np.argwhere(bad)[0]
            raise ValueError(
                f"u_limits must have u_min < u_max; at t={float(np.atleast_1d(times)[j]):.9g} "
                f"u_min[{i}] = {lo[i, j]:.6g} >= u_max[{i}] = {hi[i, j]:.6g}"
            )

    def clipper(self):
        """``clip(t, u) -> sat(u)``: constant limits bound once, time-varying ones evaluated."""
        if self.constant:
            lo, hi = self.at(0.0)
            if self.m == 1:
                a, b = float(lo[0]), float(hi[0])

                def clip_one(t, u):
                    value = u.item(0)
                    return u if a <= value <= b else np.array([a if value < a else b])
                return clip_one
            return lambda t, u: np.minimum(np.maximum(u, lo), hi)

        def clip(t, u):
            lo, hi = self.at(t)
            return np.minimum(np.maximum(u, lo), hi)
        return clip


def input_limits(u_limits, m, *, anti_windup=None, tracking_time=None, times=None,
                 states=None):
    """Read ``u_limits=(u_min, u_max)`` of :func:`~ctrlbounds.closed_loop` for `m` inputs.

    Parameters
    ----------
    u_limits : None or (u_min, u_max)
        Each side None (unlimited), a number (every input), a vector of
        length `m`, a callable ``g(t)`` or a :class:`~ctrlbounds.Bound`.
        ``u_min = -inf`` and ``u_max = inf`` also leave a side open;
        ``u_min = inf`` or ``u_max = -inf`` admit no input and are refused.
    m : int
    anti_windup : {None, "conditional", "back-calculation"}
        Needs `u_limits` and a controller with states.
    tracking_time : float, optional
        ``T_t > 0``, required for ``"back-calculation"`` and refused with
        any other scheme (it would do nothing).
    times : array_like, optional
        Times at which ``u_min < u_max`` is checked (default ``[0]``; the
        simulator checks its output times again).
    states : int, optional
        Number of the controller's states: anti-windup is refused for a
        static controller (0); None does not check.

    Returns
    -------
    InputLimits or None

    Raises
    ------
    ValueError
        If `anti_windup` is unknown, given without `u_limits` or for a
        static controller; `tracking_time` is missing or not positive for
        ``"back-calculation"``, or given with another scheme; `u_limits`
        is not a pair, a side has the wrong size, or ``u_min < u_max``
        fails (also for ``u_min = inf`` or ``u_max = -inf``).

    Examples
    --------
    >>> limits = input_limits((-2.0, [1.0, 3.0]), 2)
    >>> limits.at(0.0)
    (array([-2., -2.]), array([1., 3.]))
    """
    if anti_windup not in ANTI_WINDUP:
        raise ValueError(f"anti_windup must be one of {ANTI_WINDUP}, got {anti_windup!r}")
    if anti_windup == "back-calculation":
        if tracking_time is None or not (isinstance(tracking_time, numbers.Real)
                                         and np.isfinite(tracking_time) and tracking_time > 0):
            raise ValueError(
                f"anti_windup='back-calculation' needs a tracking time tracking_time > 0 "
                f"(seconds), got tracking_time={tracking_time!r}")
    elif tracking_time is not None:
        raise ValueError(
            f"tracking_time={tracking_time!r} is used only by anti_windup='back-calculation', "
            f"got anti_windup={anti_windup!r}: drop tracking_time or choose back-calculation")
    if anti_windup is not None and u_limits is None:
        raise ValueError(
            f"anti_windup={anti_windup!r} acts only on input limits, but u_limits is None: "
            "pass u_limits=(u_min, u_max) or drop anti_windup")
    if anti_windup is not None and states == 0:
        raise ValueError(
            f"anti_windup={anti_windup!r} needs a controller with states (it corrects their "
            "derivative); this controller is static: drop anti_windup (the saturation alone "
            "acts on a static law)")
    if u_limits is None:
        return None
    if not isinstance(u_limits, (tuple, list)) or len(u_limits) != 2:
        raise ValueError(f"u_limits must be a pair (u_min, u_max), got {u_limits!r}")
    wrong = _inverted_infinities(u_limits)
    if wrong:
        raise ValueError(
            f"u_limits must have u_min < u_max: {wrong} admits no input (None, or -inf for "
            "u_min and inf for u_max, means unlimited)")
    limits = InputLimits(m, _side(u_limits[0], m, "u_min"), _side(u_limits[1], m, "u_max"),
                         anti_windup, None if tracking_time is None else float(tracking_time))
    limits.check(np.array([0.0]) if times is None else times)
    return limits


# -- anti-windup ------------------------------------------------------------------------
def state_gain_function(law, output, q):
    """``gain(t, xi, c_in, u) -> G = du/dxi`` of a controller, ``(m, q)``.

    ``Cc`` of its :class:`~ctrlbounds.LinearLaw`, or a forward difference
    of its output function (``q`` extra evaluations).
    """
    if law is not None:
        Cc = law.Cc if law.Cc is not None else None
        return lambda t, xi, c_in, u: Cc

    def gain(t, xi, c_in, u):
        columns = []
        for j in range(q):
            step = 1e-7 * max(1.0, abs(float(xi[j])))
            bumped = xi.copy()
            bumped[j] += step
            columns.append((output(t, bumped, c_in) - u) / step)
        return np.column_stack(columns)
    return gain


def wind_guard(limits, q):
    """``guard(demand, applied, change, G) -> change``: the anti-windup of `limits`.

    `change` is ``xi'`` (or ``xi_{k+1} - xi_k`` times ``1/h`` for a sampled
    controller); returns it corrected.  None when no correction applies.
    """
    if limits is None or not q or limits.anti_windup is None:
        return None
    if limits.anti_windup == "conditional":
        def conditional(demand, applied, change, G):
            excess = demand - applied
            if not np.any(excess):
                return change
            if G is None:
                return change
            push = G @ change
            return np.zeros_like(change) if np.any(push * excess > 0) else change
        return conditional
    rate = 1.0 / limits.tracking_time

    def back_calculation(demand, applied, change, G):
        excess = applied - demand
        if not np.any(excess) or G is None:
            return change
        return change + rate * (np.linalg.pinv(G) @ excess)
    return back_calculation


def measurement(phi):
    """``measure(y, t) -> eps``: ``Phi^-1`` of a measured `y`, saturated outside the corridor.

    The value the controller then reads is ``+-saturation_limit(phi, t)``
    (``34.5388`` for the logistic sigmoid), the transform block's
    (:func:`~ctrlbounds.transform_system`): as if the output were
    ``1e-15`` widths inside the bound the measurement crossed
    (:meth:`~ctrlbounds.Transform.compile_measurement`, compiled once per
    run).
    """
    return phi.compile_measurement(SATURATION_MARGIN)
