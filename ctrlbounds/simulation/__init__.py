"""Simulation: disturbance signals, the fused eps-coordinate simulator, responses."""

from .response import CorridorExit, CorridorResponse
from .signals import (
    FunctionSignal,
    MapSignal,
    PiecewiseConstant,
    Signal,
    as_signal,
    band_limited_white_noise,
    saturate,
)
from .simulate import simulate

__all__ = [
    "CorridorExit",
    "CorridorResponse",
    "FunctionSignal",
    "MapSignal",
    "PiecewiseConstant",
    "Signal",
    "as_signal",
    "band_limited_white_noise",
    "saturate",
    "simulate",
]
