"""ctrlbounds: keep a plant's output inside a time-varying corridor.

An extension of python-control implementing I. Furtat's method ("Feedback
control of dynamical systems with given restrictions on output signal"): a
change of coordinates ``y = Phi(eps, t)`` maps the corridor (2_20) onto all
of R^v, so that any controller keeping ``eps`` bounded keeps ``y`` strictly
inside.

Layers (lower ones never import higher ones; ``tests/layout_test.py`` checks it):

- :mod:`ctrlbounds.corridors` -- corridors and C1 bounds (section 3);
- :mod:`ctrlbounds.transforms` -- the coordinate changes and conditions (a)-(d);
- :mod:`ctrlbounds.models` -- plain data: the plant's matrices and the linear law;
- :mod:`ctrlbounds.blocks` -- plants, the eps-transform and the controllers of
  Theorems 2, 3 and 4 as python-control IO systems;
- :mod:`ctrlbounds.engine` -- the closed loop in eps-coordinates for any plant
  and controller (the user's python-control systems too);
- :mod:`ctrlbounds.integrators` -- ODE stepping with exit events;
- :mod:`ctrlbounds.simulation` -- disturbance signals and the exit-aware simulator;
- :mod:`ctrlbounds.lmi` -- the certificates (LMIs) of Theorems 2-4;
- :mod:`ctrlbounds.sweeps` -- sweeps over uncertainty boxes, vectorized over cases;
- :mod:`ctrlbounds.deployment` -- the input limit and sampling period a design needs;
- :mod:`ctrlbounds.baselines` -- funnel, prescribed-performance, barrier-Lyapunov and
  control-barrier-function laws on the same corridors;
- :mod:`ctrlbounds.comparison` -- ``cb.compare``: controllers side by side;
- :mod:`ctrlbounds.paper` -- the paper's examples and figures.
"""

from .corridors import (
    Bound,
    Corridor,
    FunctionBound,
    corridor_5_11,
    exp_decay,
    funnel,
    initial_margin,
    piecewise,
    reference_corridor,
    scaled_corridor,
    sinusoid,
)
from .transforms import (
    ConditionsReport,
    EpsTransform,
    Sigmoid,
    Transform,
    check_conditions,
    eps_transform,
)
from .blocks import (
    linear_plant,
    output_feedback,
    relative_degree_feedback,
    sector_plant,
    state_feedback,
    transform_system,
)
from .engine import BlockError, InputLimits, SampledController, closed_loop, sampled
from .simulation import (
    ConstantSignal,
    CorridorExit,
    CorridorResponse,
    DisturbanceJumpWarning,
    SaturationSummary,
    SimulationOptions,
    SolverFailure,
    FunctionSignal,
    MapSignal,
    PiecewiseConstant,
    Signal,
    SumSignal,
    as_signal,
    band_limited_white_noise,
    saturate,
    simulate,
)
from .plotting import plot_corridor, plot_response, plot_saturation, plot_tradeoff
from .deployment import (
    InputBound,
    SearchResult,
    certified_input_bound,
    largest_sample_period,
    smallest_input_limit,
)
from .sweeps import Choice, Interval, SweepCase, SweepInterrupted, SweepResult, sweep
from .comparison import Comparison, MethodResult, compare
from .design import Synthesis, synthesize
from . import baselines, design, lmi

__version__ = "0.2.0"

__all__ = [
    "Bound",
    "Corridor",
    "FunctionBound",
    "corridor_5_11",
    "exp_decay",
    "funnel",
    "initial_margin",
    "piecewise",
    "reference_corridor",
    "scaled_corridor",
    "sinusoid",
    "ConditionsReport",
    "EpsTransform",
    "Sigmoid",
    "Transform",
    "check_conditions",
    "eps_transform",
    "closed_loop",
    "sampled",
    "SampledController",
    "InputLimits",
    "SaturationSummary",
    "linear_plant",
    "output_feedback",
    "relative_degree_feedback",
    "sector_plant",
    "state_feedback",
    "transform_system",
    "BlockError",
    "ConstantSignal",
    "CorridorExit",
    "CorridorResponse",
    "DisturbanceJumpWarning",
    "SolverFailure",
    "SimulationOptions",
    "FunctionSignal",
    "MapSignal",
    "PiecewiseConstant",
    "Signal",
    "SumSignal",
    "as_signal",
    "band_limited_white_noise",
    "saturate",
    "simulate",
    "plot_corridor",
    "plot_response",
    "plot_saturation",
    "plot_tradeoff",
    "SearchResult",
    "InputBound",
    "certified_input_bound",
    "largest_sample_period",
    "smallest_input_limit",
    "Choice",
    "Interval",
    "SweepCase",
    "SweepInterrupted",
    "SweepResult",
    "sweep",
    "Synthesis",
    "synthesize",
    "Comparison",
    "MethodResult",
    "compare",
    "baselines",
    "lmi",
]
