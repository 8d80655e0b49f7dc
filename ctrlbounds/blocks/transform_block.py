"""The eps-transform as a static python-control block: ``eps = Phi^-1(y, t)``."""

from __future__ import annotations

import control as ct
import numpy as np

from .._validation import as_positive, reject_unknown_kwargs
from ..transforms.base import Transform

__all__ = ["transform_system", "saturation_limit"]

#: Relative distance to a bound at which the block saturates.
SATURATION_MARGIN = 1e-15


def saturation_limit(phi, t=0.0, margin=SATURATION_MARGIN):
    """``|eps|`` at relative distance `margin` from either bound, per channel.

    For the logistic sigmoid and ``margin = 1e-15`` this is about 34.5.
    """
    lo, up = phi.band.lower(t), phi.band.upper(t)
    width = up - lo
    with np.errstate(all="ignore"):
        near_low = np.abs(phi.inverse(lo + margin * width, t))
        near_up = np.abs(phi.inverse(up - margin * width, t))
    return np.maximum(near_low, near_up)


def transform_system(phi, name="transform", **kwargs):
    """Static IO system ``eps = Phi^-1(y, t)``, the inverse of (2_2).

    Parameters
    ----------
    phi : Transform
        From :func:`~ctrlbounds.eps_transform`.
    name : str
    margin : float, optional
        Relative distance to a bound below which the output saturates
        (default ``1e-15``).

    Returns
    -------
    control.NonlinearIOSystem
        Inputs ``y[k]``, outputs ``eps[k]``, no states; attribute
        ``transform`` (the `phi` given).

    Notes
    -----
    The block returns finite values for every finite input.  On a bound or
    outside the corridor it saturates at ``+/- eps_max``, the value of
    ``Phi^-1`` at relative distance `margin` from the bound it crossed
    (:func:`saturation_limit`; about 34.5 for the logistic sigmoid).
    python-control evaluates static blocks from all-zero signals before a
    simulation starts; an infinite or NaN output there would spread through
    the interconnection and end in "algebraic loop detected".  The block
    therefore never reports a corridor exit: :func:`ctrlbounds.simulate` does.
    """
    margin = as_positive("margin", kwargs.pop("margin", SATURATION_MARGIN))
    reject_unknown_kwargs("transform_system", kwargs)
    if not isinstance(phi, Transform):
        raise TypeError(f"phi must be a ctrlbounds Transform, got {type(phi).__name__}")
    v = phi.v

    def outfcn(t, x, y, params):
        eps = phi.inverse(y, t)
        limit = saturation_limit(phi, t, margin)
        return np.where(np.isnan(y), np.nan, np.clip(np.nan_to_num(eps, nan=0.0), -limit, limit))

    sys = ct.nlsys(
        None, outfcn, name=name,
        inputs=[f"y[{i}]" for i in range(v)],
        outputs=[f"eps[{i}]" for i in range(v)],
    )
    sys.transform = phi
    return sys
