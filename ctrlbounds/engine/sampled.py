"""Sampled-data controllers: read at ``t_k = t_0 + k h``, zero-order hold.

:func:`sampled` wraps a continuous-time controller (ctrlbounds' or the
user's own) with a sampling period ``h``; :func:`~ctrlbounds.closed_loop`
accepts it, and also a discrete-time python-control controller
(``ct.ss(..., dt=h)``, ``ct.nlsys(..., dt=h)``) as it is.  At every sample
the controller reads its inputs (``eps``, ``y``, plant outputs), computes
``u_k``, which the plant receives until the next sample, and updates its
state:

- a linear law ``xi' = Ac xi + Bc eps`` by the exact zero-order-hold
  discretization ``xi[k+1] = Ad xi[k] + Bd eps[k]`` with
  ``[[Ad, Bd], [0, I]] = expm([[Ac, Bc], [0, 0]] h)`` (what
  ``ct.sample_system(..., method="zoh")`` computes);
- a nonlinear controller's dynamics by integrating ``xi' = Fc(t, xi, v_k)``
  over ``[t_k, t_k + h]`` with its inputs held (exact for linear dynamics,
  the usual emulation otherwise);
- a discrete-time controller by its own update ``xi[k+1] = Fd(t_k, xi[k], v_k)``.
"""

from __future__ import annotations

import numbers
from dataclasses import dataclass
from typing import Any

import control as ct
import numpy as np
import scipy.integrate
import scipy.linalg

__all__ = ["SampledController", "sampled", "zoh", "state_update", "Sampler"]


def zoh(Ac, Bc, h):
    """Exact zero-order-hold discretization ``(Ad, Bd)`` of ``xi' = Ac xi + Bc e``.

    ``[[Ad, Bd], [0, I]] = expm([[Ac, Bc], [0, 0]] h)``, so that
    ``Ad = e^{Ac h}`` and ``Bd = int_0^h e^{Ac s} ds Bc``.

    Parameters
    ----------
    Ac : (q, q) array_like
    Bc : (q, v) array_like
    h : float
        Sampling period.

    Returns
    -------
    Ad, Bd : ndarray

    Examples
    --------
    >>> Ad, Bd = zoh([[-1.0]], [[1.0]], 0.5)
    >>> float(Ad[0, 0]), round(float(Bd[0, 0]), 12)   # e^-0.5, 1 - e^-0.5
    (0.6065306597126334, 0.393469340287)
    """
    Ac, Bc = np.atleast_2d(np.asarray(Ac, dtype=float)), np.atleast_2d(np.asarray(Bc, dtype=float))
    q, v = Bc.shape
    big = np.zeros((q + v, q + v))
    big[:q, :q], big[:q, q:] = Ac, Bc
    E = scipy.linalg.expm(big * h)
    return E[:q, :q], E[:q, q:]


def _period(h, name="h"):
    if isinstance(h, bool) or not isinstance(h, numbers.Real) or not np.isfinite(h) or h <= 0:
        raise ValueError(f"{name} must be a finite sampling period > 0 (seconds), got {name}={h!r}")
    return float(h)


@dataclass(frozen=True, eq=False)
class SampledController:
    """A controller run at ``t_k = t_0 + k h`` with a zero-order hold.

    Attributes
    ----------
    controller : IO system
        The controller as given (continuous-time, or discrete with
        ``dt = h`` or ``dt = True``).
    h : float
        The sampling period.

    Examples
    --------
    >>> import control as ct, ctrlbounds as cb
    >>> ctrl = ct.ss([[-1.0]], [[1.0]], [[1.0]], [[0.0]], inputs=["eps[0]"], outputs=["u[0]"])
    >>> s = cb.sampled(ctrl, 0.1)
    >>> s.h, s.discrete
    (0.1, False)
    """

    controller: Any
    h: float

    @property
    def discrete(self):
        """True when the controller itself is discrete-time (its update is a map)."""
        return ct.isdtime(self.controller, strict=True) if isinstance(
            self.controller, ct.InputOutputSystem) else False


def sampled(ctrl, h=None):
    """Run a controller sampled with period `h` and zero-order hold.

    Parameters
    ----------
    ctrl : IO system
        A ctrlbounds controller or the user's own (``ct.nlsys``,
        ``ct.ss``, ``ct.tf``), continuous-time; or a discrete-time one
        whose ``dt`` is `h` (or ``True``).
    h : float, optional
        Sampling period ``> 0``; may be omitted for a discrete controller
        with a numeric ``dt`` (then ``h = dt``).

    Returns
    -------
    SampledController
        For :func:`~ctrlbounds.closed_loop`.

    Raises
    ------
    ValueError
        If `h` is not a finite positive number, is missing for a
        continuous-time controller, or disagrees with the controller's ``dt``.

    Examples
    --------
    >>> import numpy as np, ctrlbounds as cb
    >>> A, B, L = [[0.0]], [[1.0]], [[1.0]]
    >>> plant = cb.linear_plant(A, B, L)
    >>> phi = cb.eps_transform(cb.Corridor(-1.0, 1.0))
    >>> ctrl = cb.sampled(cb.state_feedback(A, B, L, K=2.0), 0.05)
    >>> resp = cb.simulate(cb.closed_loop(plant, phi, ctrl), 2.0, x0=[0.5])
    >>> resp.inside, resp.path
    (True, 'sampled')
    """
    if isinstance(ctrl, SampledController):
        raise TypeError("ctrl is already sampled (cb.sampled(ctrl, h)); pass the controller itself")
    if isinstance(ctrl, ct.TransferFunction):
        ctrl = ct.ss(ctrl)
    if not isinstance(ctrl, ct.InputOutputSystem):
        raise TypeError(f"ctrl must be a python-control IO system, got {type(ctrl).__name__}")
    # dt=None (a static ct.ss/ct.tf gain: either timebase) has no period of its own
    dt = float(ctrl.dt) if ct.isdtime(ctrl, strict=True) and ctrl.dt is not True else None
    if h is None:
        if dt is None:
            raise ValueError(
                f"the controller {ctrl.name!r} is "
                f"{'discrete with dt=True' if ctrl.dt is True else 'continuous-time'}"
                ": give its sampling period, cb.sampled(ctrl, h)")
        return SampledController(ctrl, dt)
    h = _period(h)
    if dt is not None and not np.isclose(dt, h, rtol=1e-12, atol=0):
        raise ValueError(
            f"the controller {ctrl.name!r} is discrete with dt={dt!r}, which disagrees with "
            f"h={h!r}; use h=dt (or build the controller with dt=h)")
    return SampledController(ctrl, h)


def state_update(ctrl_dyn, h, discrete):
    """``update(t, xi, eps, c_in) -> xi[k+1]`` of a sampled controller (see the module).

    Parameters
    ----------
    ctrl_dyn : ControllerDynamics
    h : float
    discrete : bool
        The controller is discrete-time (its ``dynamics`` is the next state).
    """
    q, law = ctrl_dyn.q, ctrl_dyn.law
    if q == 0:
        empty = np.zeros(0)
        return lambda t, xi, eps, c_in: empty
    if law is not None:
        Ad, Bd = (law.Ac, law.Bc) if discrete else zoh(law.Ac, law.Bc, h)
        return lambda t, xi, eps, c_in: Ad @ xi + Bd @ eps
    dynamics = ctrl_dyn.dynamics
    if discrete:
        return lambda t, xi, eps, c_in: dynamics(t, xi, c_in)

    def integrate(t, xi, eps, c_in):
        sol = scipy.integrate.solve_ivp(lambda s, z: dynamics(s, z, c_in), (t, t + h), xi,
                                        method="RK45", rtol=1e-10, atol=1e-12)
        if sol.status != 0:
            raise RuntimeError(f"the controller's dynamics could not be integrated over "
                               f"[{t:.9g}, {t + h:.9g}]: {sol.message}")
        return sol.y[:, -1]
    return integrate


class Sampler:
    """The controller of a sampled loop at its samples.

    ``u_k`` and ``xi[k+1]`` at one sample.

    The law is the loop's own (:meth:`~ctrlbounds.engine.loop.EpsLoop.actuated_control`:
    measurement noise, input limits, anti-windup), with the state rate
    ``(xi[k+1] - xi[k]) / h`` of :func:`state_update`; the anti-windup
    corrects that rate, as it corrects ``xi'`` of a continuous controller.

    Parameters
    ----------
    loop : EpsLoop
        The loop, read with the run's parameters.
    h : float
        The sampling period.
    discrete : bool
        The controller is discrete-time (its update is a map).
    noise : Signal or None
        Measurement noise, read at the samples.
    """

    def __init__(self, loop, h, discrete, noise=None):
        self.h = h
        update = state_update(loop.controller, h, discrete)

        def rate(t, xi, eps, c_in):
            return (update(t, xi, eps, c_in) - xi) / h

        reading = None if noise is None else (lambda t: noise(np.array([t]))[:, 0])
        self._control = loop.actuated_control(reading, rate=rate)

    def step(self, t, x, y, eps, xi, f):
        """``(demand, applied, xi_next)`` at the sample `t`."""
        demand, applied, xi_dot = self._control(t, x, y, eps, xi, f)
        return demand, applied, xi + self.h * xi_dot if xi.size else xi
