"""Simulation: disturbance signals, the fused eps-coordinate simulator, responses."""

from .batch_radau import solve_batch_radau
from .batch_rk import BatchSolution, solve_batch
from .response import CorridorExit, CorridorResponse
from .signals import (
    Constant,
    FunctionSignal,
    SumSignal,
    MapSignal,
    PiecewiseConstant,
    Signal,
    as_signal,
    band_limited_white_noise,
    saturate,
)
from .options import SimulationOptions
from .simulate import DisturbanceJumpWarning, simulate

__all__ = [
    "BatchSolution",
    "solve_batch",
    "solve_batch_radau",
    "Constant",
    "SumSignal",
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
    "DisturbanceJumpWarning",
    "SimulationOptions",
]
