"""Integration options shared by :func:`~ctrlbounds.simulate` and :func:`~ctrlbounds.sweep`.

One frozen :class:`SimulationOptions`, validated once where a user gives
them, is what the engine and the batch solvers read.
"""

from __future__ import annotations

import numbers
from dataclasses import dataclass

import numpy as np

from .._validation import as_positive

__all__ = ["SimulationOptions", "DEFAULTS"]


@dataclass(frozen=True)
class SimulationOptions:
    """Tolerances, exit threshold and work bounds of one simulation.

    Parameters
    ----------
    method : str
        The solver: a :func:`scipy.integrate.solve_ivp` method for
        :func:`~ctrlbounds.simulate` (default ``"LSODA"``), ``"Radau"`` or
        ``"RK45"`` for the batch solvers of :func:`~ctrlbounds.sweep`.
    rtol, atol : float
        Relative and absolute tolerances (default ``1e-8``, ``1e-10``).
    exit_margin : float
        A channel has left when its distance to a bound falls below
        ``exit_margin`` times the corridor width (default ``1e-14``: in
        double precision y is then on the bound); relative to the width, so
        the same at every position of the corridor.
    max_step : float
        Largest step (default ``inf``).
    max_steps : int
        Most accepted steps of one run (default 500000): a run that needs
        more ends with an error naming the time it reached, never hangs.
    jump_warning : float
        :func:`~ctrlbounds.simulate` warns when a disturbance channel
        changes between two accepted steps by more than this fraction of
        ``1 + max |f|`` seen so far without a declared breakpoint there
        (default 0.5; ``inf`` turns the warning off).

    Examples
    --------
    :func:`~ctrlbounds.simulate` and :func:`~ctrlbounds.sweep` check their
    keywords with it:

    >>> cb.SimulationOptions(rtol=1e-6).atol
    1e-10
    >>> cb.SimulationOptions(rtol=-1.0)
    Traceback (most recent call last):
        ...
    ValueError: rtol must be > 0, got rtol=-1.0
    """

    method: str = "LSODA"
    rtol: float = 1e-8
    atol: float = 1e-10
    exit_margin: float = 1e-14
    max_step: float = np.inf
    max_steps: int = 500_000
    jump_warning: float = 0.5

    def __post_init__(self):
        for name in ("rtol", "atol", "exit_margin", "jump_warning"):
            value = getattr(self, name)
            if not (name == "jump_warning" and value == np.inf):
                object.__setattr__(self, name, as_positive(name, value))
        if self.exit_margin >= 0.5:
            raise ValueError(f"exit_margin must be below 0.5 (a fraction of the width), "
                             f"got exit_margin={self.exit_margin!r}")
        max_step = self.max_step
        if isinstance(max_step, bool) or not isinstance(max_step, numbers.Real) or not max_step > 0:
            raise ValueError(f"max_step must be a positive number (inf for no limit), "
                             f"got max_step={max_step!r}")
        object.__setattr__(self, "max_step", float(max_step))
        steps = self.max_steps
        if isinstance(steps, bool) or not isinstance(steps, numbers.Integral) or steps < 1:
            raise ValueError(f"max_steps must be a positive integer, got max_steps={steps!r}")

    def replace(self, **changes):
        """A copy with some options changed; None values keep the current ones."""
        data = {key: getattr(self, key) for key in self.__dataclass_fields__}
        unknown = set(changes) - set(data)
        if unknown:
            raise TypeError(f"unknown option(s): {', '.join(sorted(unknown))}")
        data.update({key: value for key, value in changes.items() if value is not None})
        return SimulationOptions(**data)

    @property
    def solver_settings(self):
        """``rtol``, ``atol`` and ``max_step`` for a scipy solver."""
        return {"rtol": self.rtol, "atol": self.atol, "max_step": self.max_step}


#: The default options (``DEFAULTS.rtol``, ...).
DEFAULTS = SimulationOptions()
