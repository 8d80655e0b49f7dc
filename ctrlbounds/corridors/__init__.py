"""Corridors (2_20) and their C1 bounds: the first half of the paper's section 3."""

from .bounds import (
    Bound,
    Constant,
    FunctionBound,
    Interpolated,
    Piecewise,
    SignSwitched,
    Stacked,
    as_bound,
)
from .corridor import Corridor
from .reference import reference_corridor
from .shapes import (
    corridor_5_11,
    exp_decay,
    funnel,
    initial_margin,
    piecewise,
    scaled_corridor,
    sinusoid,
)

__all__ = [
    "Bound",
    "Constant",
    "FunctionBound",
    "Interpolated",
    "Piecewise",
    "SignSwitched",
    "Stacked",
    "as_bound",
    "Corridor",
    "corridor_5_11",
    "exp_decay",
    "funnel",
    "initial_margin",
    "piecewise",
    "reference_corridor",
    "scaled_corridor",
    "sinusoid",
]
