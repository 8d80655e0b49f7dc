"""The eps-transform as a static python-control block: ``eps = Phi^-1(y, t)``."""

from __future__ import annotations

import control as ct
import numpy as np

from ..transforms.base import Transform, as_margin

__all__ = ["transform_system", "saturation_limit"]

#: Relative distance to a bound (a fraction of the width) at which the block saturates.
SATURATION_MARGIN = 1e-15


def saturation_limit(phi, t=0.0, margin=SATURATION_MARGIN):
    """``|eps|`` at `margin` widths from either bound, per channel.

    :meth:`Transform.exit_threshold` at the block's margin (default
    ``1e-15``; the simulator's exit test reads the same method at
    ``exit_margin``).

    Examples
    --------
    >>> import ctrlbounds as cb
    >>> round(float(saturation_limit(cb.eps_transform(cb.Corridor(0.0, 1.0)))[0]), 4)
    34.5388
    """
    return phi.exit_threshold(margin, t)


def transform_system(phi, *, name="transform", margin=SATURATION_MARGIN):
    """Static IO system ``eps = Phi^-1(y, t)``, the inverse of (2_2).

    Parameters
    ----------
    phi : Transform
        From :func:`~ctrlbounds.eps_transform`.
    name : str
    margin : float, optional
        Relative distance to a bound, a fraction of the width in
        ``(0, 1/2)``, below which the output saturates (default ``1e-15``).

    Returns
    -------
    control.NonlinearIOSystem
        Inputs ``y[k]``, outputs ``eps[k]``, no states; attribute
        ``transform`` (the `phi` given).

    Notes
    -----
    The cap is ``eps_max = saturation_limit(phi, t, margin)``, the larger
    ``|eps|`` of :meth:`~ctrlbounds.Transform.eps_at_margin`, relative to
    the width and so the same at every offset of the corridor.  For the
    default margin ``1e-15`` it is ``ln((1 - 1e-15)/1e-15) = 34.5388``
    (logistic), ``(1 - 2e-15)/2e-15 = 5.0e14`` (rational) and
    ``-ln(2e-15) = 33.8456`` (exponential).  Channel by channel:

    - strictly inside, ``eps = Phi^-1(y, t)`` clipped to ``+-eps_max``
      (the clip acts only within ``1e-15`` widths of a bound);
    - on or beyond a bound, ``eps = -eps_max`` (at or below the lower
      bound) or ``+eps_max`` (at or above the upper one), decided from
      ``(y - lower)/width`` and ``(upper - y)/width``: the controller sees
      a constant, finite eps, as if the output were ``1e-15`` widths inside
      the bound it crossed (for the corridor ``19 < y < 20.5`` and the
      logistic sigmoid, ``y = 0`` gives ``eps = -34.5388``);
    - NaN stays NaN: it means that something upstream failed, and a
      finite stand-in would let an integrator carry on with a made-up
      value instead of rejecting the step.

    python-control evaluates static blocks from all-zero signals before a
    simulation starts; an infinite output there would spread through the
    interconnection (``0 * inf = NaN``) and end in "algebraic loop
    detected", which the finite cap prevents.  The block never reports a
    corridor exit: :func:`ctrlbounds.simulate` does.

    Examples
    --------
    >>> import ctrlbounds as cb
    >>> block = cb.transform_system(cb.eps_transform(cb.Corridor(19.0, 20.5)))
    >>> [round(float(block.output(0.0, [], [y])[0]), 4) for y in (0.0, 19.75, 30.0)]
    [-34.5388, 0.0, 34.5388]
    """
    margin = as_margin(margin)
    if not isinstance(phi, Transform):
        raise TypeError(f"phi must be a ctrlbounds Transform, got {type(phi).__name__}")
    v = phi.v

    measure = phi.compile_measurement(margin)

    def outfcn(t, x, y, params):
        if len(y) != v:
            raise ValueError(
                f"the transform block reads y of {v} channel(s), got {len(y)} values "
                f"{np.asarray(y, dtype=float).tolist()} at t={float(t)!r}; give one value per "
                "corridor channel (inputs y[0], ..., y[v-1])")
        return measure(y, t)

    sys = ct.nlsys(
        None, outfcn, name=name,
        inputs=[f"y[{i}]" for i in range(v)],
        outputs=[f"eps[{i}]" for i in range(v)],
    )
    sys.transform = phi
    return sys
