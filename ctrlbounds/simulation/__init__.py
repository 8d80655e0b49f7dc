"""Simulation: disturbance signals, the fused eps-coordinate simulator, responses."""

from ..integrators.batch_radau import solve_batch_radau
from ..integrators.batch_driver import BatchSolution
from ..integrators.batch_rk import solve_batch
from .response import CorridorExit, CorridorResponse, SaturationSummary
from .signals import (
    Constant,  # former name of ConstantSignal, kept importable (not in __all__)
    ConstantSignal,
    FunctionSignal,
    MapSignal,
    PiecewiseConstant,
    Signal,
    SumSignal,
    as_signal,
    band_limited_white_noise,
    saturate,
)
from .options import SimulationOptions
from .simulate import DisturbanceJumpWarning, simulate
from .verdict import SolverFailure

__all__ = [
    "BatchSolution",
    "solve_batch",
    "solve_batch_radau",
    "ConstantSignal",
    "CorridorExit",
    "CorridorResponse",
    "SaturationSummary",
    "FunctionSignal",
    "MapSignal",
    "PiecewiseConstant",
    "Signal",
    "SumSignal",
    "as_signal",
    "band_limited_white_noise",
    "saturate",
    "simulate",
    "DisturbanceJumpWarning",
    "SolverFailure",
    "SimulationOptions",
]
