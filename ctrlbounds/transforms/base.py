"""The interface of a coordinate change ``y = Phi(eps, t)``, eq. (2_2).

Every transform implements four methods with one shape convention: for a
scalar ``t``, ``eps`` and ``y`` are ``(v,)`` vectors; for ``t`` of shape
``(M,)`` they are ``(v, M)`` arrays.  The transforms are componentwise
(diagonal), as all of the paper's, so :meth:`Transform.deps` returns the
diagonal of ``dPhi/deps``.

=================  =========================================================
``phi(eps, t)``    ``y = Phi(eps, t)``, inside the corridor: condition (a)
``inverse(y, t)``  ``eps = Phi^-1(y, t)``: condition (b)
``deps(eps, t)``   diagonal of ``dPhi/deps`` (> 0): conditions (c), Theorems 2-4
``dt(eps, t)``     ``dPhi/dt``, bounded: condition (d)
=================  =========================================================

and has generic implementations, which a subclass may replace with faster
or more exact ones, of what the simulators ask:

==============================  ==============================================
``margin(eps, t)``              distance of ``Phi(eps, t)`` to the nearer bound
``eps_at_margin(margin, t)``    eps at a relative distance from each bound
                                (exit thresholds and the block's saturation)
``time_data(t)``,               what depends on the times only, evaluated
``evaluate_on(eps, data)``      once per solver step; evaluate from it
``curvature(eps, t, data)``     second derivatives for the Jacobian of (2_3)
``output_and_margin(eps, t)``   ``(Phi, margin)`` of many trajectories on a grid
==============================  ==============================================

Thresholds are relative to the corridor's width, never absolute positions:
``lower + 1e-14 * width`` rounds back to ``lower`` once ``|lower|/width``
exceeds about 128, so an inverse evaluated there is infinite.
"""

from __future__ import annotations

import abc
import warnings
import numbers

import numpy as np

__all__ = ["Transform"]

_TINY = np.finfo(float).tiny
_HUGE = np.finfo(float).max

#: Central-difference step of the generic :meth:`Transform.curvature`, relative to max(1, |eps|).
_STEP = 1e-5


def as_margin(margin):
    """`margin` as a float in ``(0, 1/2)``, or a ValueError naming it.

    A margin is a fraction of the corridor's width.
    """
    if isinstance(margin, bool) or not isinstance(margin, numbers.Real) or not 0 < margin < 0.5:
        raise ValueError(f"margin must be a number in (0, 0.5) (a fraction of the corridor's "
                         f"width), got {margin!r}")
    return float(margin)


def _bisect_margin(margin_of, centre, direction, target):
    """eps beyond `centre` where ``margin_of`` falls to `target`.

    The search runs on the side `direction` (-1 or +1) of `centre`;
    ``margin_of(centre) > target`` is assumed (the centre is mid-corridor),
    and a NaN margin counts as past the target.  The bracket grows
    geometrically from the centre, then is bisected to machine precision;
    every step stays finite (``|eps| <= 1.8e308``).
    """
    inner, step = centre, np.ones_like(centre)
    for _ in range(1100):  # 2**1100 > the float range: the clip stops it
        outer = np.clip(centre + direction * step, -_HUGE, _HUGE)
        past = ~(margin_of(outer) > target)
        if np.all(past):
            break
        inner = np.where(past, inner, outer)
        step = np.where(past, step, 2.0 * step)
    for _ in range(200):
        mid = 0.5 * inner + 0.5 * outer
        past = ~(margin_of(mid) > target)
        inner, outer = np.where(past, inner, mid), np.where(past, mid, outer)
        if np.all(np.abs(outer - inner) <= 4e-16 * np.maximum(1.0, np.abs(mid))):
            break
    return 0.5 * inner + 0.5 * outer


class Transform(abc.ABC):
    """Componentwise coordinate change ``y = Phi(eps, t)``.

    It maps R^v onto a corridor.

    Subclasses set :attr:`corridor` (the :class:`~ctrlbounds.Corridor`) and
    implement :meth:`phi`, :meth:`inverse`, :meth:`deps` and :meth:`dt`.
    :meth:`evaluate`, :meth:`margin`, :meth:`eps_at_margin`,
    :meth:`time_data` with :meth:`evaluate_on`, :meth:`curvature` and
    :meth:`output_and_margin` have generic implementations (module
    docstring) that a subclass may replace with faster or more exact ones;
    the simulators and the batch solver call only these methods.

    Examples
    --------
    Every transform, built in or the user's, answers the same questions:

    >>> phi = cb.eps_transform(cb.Corridor(-1.0, 1.0))
    >>> isinstance(phi, cb.Transform), phi.v
    (True, 1)
    >>> phi.margin(0.0, 0.0)                    # distance of Phi(0, 0) = 0 to a bound
    array([1.])
    """

    corridor = None

    @property
    def band(self):
        """Deprecated name of :attr:`corridor` (ctrlbounds 0.1)."""
        warnings.warn("Transform.band is deprecated since ctrlbounds 0.2; use Transform.corridor",
                      DeprecationWarning, stacklevel=2)
        return self.corridor

    @band.setter
    def band(self, value):
        warnings.warn("Transform.band is deprecated since ctrlbounds 0.2; set Transform.corridor",
                      DeprecationWarning, stacklevel=2)
        self.corridor = value

    @property
    def v(self):
        """Number of channels."""
        return self.corridor.v

    @abc.abstractmethod
    def phi(self, eps, t):
        """``y = Phi(eps, t)``, eq. (2_2)."""

    @abc.abstractmethod
    def inverse(self, y, t):
        """``eps = Phi^-1(y, t)``; NaN or +/-inf outside the corridor (never raises)."""

    @abc.abstractmethod
    def deps(self, eps, t):
        """Diagonal of ``dPhi/deps``."""

    @abc.abstractmethod
    def dt(self, eps, t):
        """``dPhi/dt``."""

    def evaluate(self, eps, t):
        """Return ``(Phi, dPhi/deps, dPhi/dt)`` at once (used by the simulator)."""
        return self.phi(eps, t), self.deps(eps, t), self.dt(eps, t)

    def compile(self):
        """Return a fast ``evaluate(eps, t)`` for one float ``t`` (default: :meth:`evaluate`)."""
        return self.evaluate

    def compile_measurement(self, margin):
        """Return ``measure(y, t)``: ``Phi^-1`` saturated near the bounds.

        ``eps = Phi^-1(y, t)`` of a measured ``(v,)`` output `y` at one
        float ``t``, clipped to ``+-eps_max``, the ``|eps|`` at `margin`
        widths from a bound (:meth:`eps_at_margin`); on or beyond a bound
        ``-eps_max`` or ``+eps_max`` on the side crossed; NaN stays NaN.
        What the transform block and a noisy measurement give the
        controller.  The default evaluates :meth:`eps_at_margin` and
        :meth:`inverse` at every call.
        """
        margin = as_margin(margin)

        def measure(y, t):
            eps_low, eps_up = self.eps_at_margin(margin, t)
            return saturated_inverse(self, y, t, np.maximum(np.abs(eps_low), np.abs(eps_up)))

        return measure

    def compile_scalar(self):
        """Return ``evaluate(e, t)`` on floats for one channel (default: from :meth:`compile`)."""
        if self.v != 1:
            raise ValueError(f"compile_scalar is for one channel; this transform has {self.v}")
        evaluate, array = self.compile(), np.array

        def scalar(e, t):
            y, d_eps, d_t = evaluate(array((e,)), t)
            return float(y[0]), float(d_eps[0]), float(d_t[0])

        return scalar

    def margin(self, eps, t):
        """Distance of ``Phi(eps, t)`` to the nearer bound, per channel."""
        return self.corridor.margin(self.phi(eps, t), t)

    def eps_at_margin(self, margin, t):
        """eps at which the output is `margin` widths from each bound.

        Parameters
        ----------
        margin : float
            Relative distance, a fraction of the width ``upper - lower``,
            in ``(0, 1/2)``.
        t : float or array_like
            Time(s).

        Returns
        -------
        eps_low, eps_up : ndarray
            ``(v,)`` (or ``(v, M)`` for ``M`` times): ``Phi(eps_low, t)`` is
            ``margin * width`` above the lower bound, ``Phi(eps_up, t)`` as
            far below the upper one.  Finite for every margin.

        Notes
        -----
        Relative, never absolute: ``lower + margin * width`` rounds to
        ``lower`` once ``margin * width`` is below half the float spacing
        at ``lower`` (for ``margin = 1e-14``: once ``|lower|/width``
        exceeds about 128), so no inverse at such a point is asked.  This
        default bisects
        :meth:`margin` on each side of ``eps_mid = inverse(lower + width/2)``
        to machine precision in eps (about 60 evaluations), so it is as
        exact as the transform's :meth:`margin`: the generic one rounds
        ``Phi`` to the output's floats, and where ``margin * width`` is
        below their spacing the threshold falls where ``Phi`` first rounds
        one float off the bound.  :class:`~ctrlbounds.EpsTransform` has a
        closed form (the sigmoid's inverse).

        Examples
        --------
        The default on an :class:`~ctrlbounds.EpsTransform` (whose own
        method gives ``+-ln(1e14 - 1)``), through its exact margin:

        >>> import ctrlbounds as cb
        >>> phi = cb.eps_transform(cb.Corridor(1e6, 1e6 + 1), "logistic")
        >>> [round(float(e[0]), 6) for e in cb.Transform.eps_at_margin(phi, 1e-14, 0.0)]
        [-32.236191, 32.236191]
        """
        margin = as_margin(margin)
        width = self.corridor.width(t)
        centre = self.inverse(self.corridor.lower(t) + 0.5 * width, t)
        centre = np.where(np.isfinite(centre), centre, 0.0)

        def margin_of(eps):
            with np.errstate(all="ignore"):
                return self.margin(eps, t)

        target = margin * width
        return (_bisect_margin(margin_of, centre, -1.0, target),
                _bisect_margin(margin_of, centre, 1.0, target))

    def exit_threshold(self, margin, t=0.0):
        """``|eps|`` at `margin` widths from either bound, per channel: the exit threshold.

        ``max(|eps_low|, |eps_up|)`` of :meth:`eps_at_margin`: relative to
        the width, so finite and the same at every offset of the corridor.
        The simulator's exit test (:mod:`ctrlbounds.simulation.verdict`),
        the batch solvers' and the transform block's saturation all read it.

        Parameters
        ----------
        margin : float
            A fraction of the width in ``(0, 1/2)``.
        t : float or array_like, optional

        Returns
        -------
        ndarray
            ``(v,)``, or ``(v, M)`` for ``M`` times.

        Examples
        --------
        >>> import ctrlbounds as cb
        >>> phi = cb.eps_transform(cb.Corridor(1e6, 1e6 + 1), "logistic")
        >>> round(float(phi.exit_threshold(1e-15)[0]), 6)  # ln((1 - 1e-15) / 1e-15)
        34.538776
        """
        eps_low, eps_up = self.eps_at_margin(margin, t)
        return np.maximum(np.abs(eps_low), np.abs(eps_up))

    def time_data(self, t):
        """What :meth:`evaluate_on` needs of the times `t` (default ``(t,)``).

        A batch solver evaluates many eps at the same times (the Newton
        iterations of a step); it calls this once per step and
        :meth:`evaluate_on` per iteration.  A subclass that overrides it
        returns a tuple of arrays whose last axis runs over the times (the
        solver takes subsets of them) and overrides :meth:`evaluate_on`
        to match; :class:`~ctrlbounds.EpsTransform` returns the bounds.
        """
        return (np.asarray(t, dtype=float),)

    def evaluate_on(self, eps, data):
        """Evaluate from ``data = time_data(t)``, as :meth:`evaluate`.

        Default: ``evaluate(eps, data[0])``.
        """
        return self.evaluate(eps, data[0])

    def curvature(self, eps, t, data=None):
        """Second-order terms of ``Phi`` for the Jacobian of eq. (2_3).

        Returns
        -------
        dt_deps, dlogp : ndarray
            ``d(dPhi/dt)/deps / (dPhi/deps)`` and ``d ln(dPhi/deps)/deps``,
            shaped like `eps`: with ``p = dPhi/deps`` the eps-row of the
            closed loop's Jacobian is
            ``d(r/p)/deps = (dr/deps)/p - (r/p) d ln p/deps``.

        Notes
        -----
        Default: central differences of :meth:`dt` and ``ln`` :meth:`deps`
        with step ``1e-5 max(1, |eps|)``.  `data` (:meth:`time_data` at
        `t`, or None) may spare a subclass evaluating the bounds again.
        """
        step = _STEP * np.maximum(1.0, np.abs(eps))
        p = self.deps(eps, t)
        with np.errstate(divide="ignore"):
            dlogp = (np.log(self.deps(eps + step, t)) - np.log(self.deps(eps - step, t))) / (2 * step)
        dt_deps = (self.dt(eps + step, t) - self.dt(eps - step, t)) / (2 * step) / np.maximum(p, _TINY)
        return dt_deps, dlogp

    def output_and_margin(self, eps, t):
        """``(Phi, margin)`` of trajectories on one time grid.

        `eps` has shape ``(cases, v, M)`` for ``t`` of shape ``(M,)`` (the
        batch solver's output); both results have that shape.  Default:
        :meth:`phi` and :meth:`margin` on the flattened trajectories.
        """
        count, v, samples = np.shape(eps)
        flat = np.ascontiguousarray(np.transpose(eps, (1, 0, 2))).reshape(v, -1)
        times = np.tile(t, count)

        def per_case(values):
            return values.reshape(v, count, samples).transpose(1, 0, 2)
        return per_case(self.phi(flat, times)), per_case(self.margin(flat, times))

    def _as_channels(self, name, value, t):
        """Broadcast `value` to ``(v,) + shape(t)`` or raise a clear ValueError."""
        value = np.asarray(value, dtype=float)
        want = (self.v,) + np.shape(t)
        if value.ndim == 0 and self.v == 1:
            value = value.reshape((1,) * len(want))
        if value.shape == np.shape(t) and self.v == 1 and value.ndim > 0:
            value = value.reshape(want)
        elif value.shape == (self.v,) and len(want) > 1:
            value = value.reshape((self.v,) + (1,) * (len(want) - 1))
        try:
            return np.broadcast_to(value, want)
        except ValueError:
            raise ValueError(
                f"{name} must have shape {want} for {self.v} channel(s) and t of shape "
                f"{np.shape(t)}, got shape {value.shape}"
            ) from None


def saturated_inverse(phi, y, t, limit):
    """``Phi^-1(y, t)`` clipped to ``+-limit``; ``+-limit`` outside.

    On or past a bound the side is decided from ``p = (y - lower)/width``
    and ``q = (upper - y)/width``, never from an inverse (infinite or
    overflowing there).  NaN stays NaN.
    """
    y = np.asarray(y, dtype=float)  # (v,): python-control's input vector
    lo, up = phi.corridor.lower(t), phi.corridor.upper(t)
    width = up - lo
    with np.errstate(all="ignore"):
        p, q = (y - lo) / width, (up - y) / width
        inside = (p > 0) & (q > 0)
        eps = np.where(p <= 0, -limit, limit)
        if np.any(inside):
            eps = np.where(inside, np.clip(phi.inverse(y, t), -limit, limit), eps)
    return np.where(np.isnan(y), np.nan, eps)
