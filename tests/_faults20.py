"""Module-level helpers of ``faults20_test.py``: picklable for process pools.

A process pool pickles the function it runs and the result or exception it
returns; the functions here are importable by name in a worker.
"""

import pathlib
import re

import control as ct

import ctrlbounds as cb

ROOT = pathlib.Path(cb.__file__).parent


def _drift_loop(gain):
    """``x' = u + 1`` with ``u = -gain eps`` on the corridor ``(-1, 1)``."""
    plant = ct.nlsys(lambda t, x, u, p: [u[0] + 1.0], lambda t, x, u, p: [x[0]], states=1,
                     inputs=["u[0]"], outputs=["y[0]"], name="drift")
    ctrl = ct.nlsys(None, lambda t, x, u, p: [-gain * u[0]], inputs=["eps[0]"],
                    outputs=["u[0]"], name="ctrl")
    return cb.closed_loop(plant, cb.eps_transform(cb.Corridor(-1.0, 1.0)), ctrl)


def exiting_run():
    """An uncontrolled drift: it leaves ``(-1, 1)`` at ``t = 1`` (raises CorridorExit)."""
    return cb.simulate(_drift_loop(0.0), 3.0, x0=[0.0])


def inside_run():
    """The same drift held by ``u = -2 eps``: True when it stays inside."""
    return bool(cb.simulate(_drift_loop(2.0), 3.0, x0=[0.0]).inside)


def build_case(p):
    """A sweep case: ``x' = u + f`` with Theorem 2's gain ``K``."""
    A, B, L = [[0.0]], [[1.0]], [[1.0]]
    plant = cb.linear_plant(A, B, L, D=[[1.0]])
    ctrl = cb.state_feedback(A, B, L, K=p["K"])
    return cb.closed_loop(plant, cb.eps_transform(cb.Corridor(-1.0, 1.0)), ctrl), [0.5]


def public_exception_names():
    """Names of the public exception and warning classes defined in ctrlbounds."""
    pattern = re.compile(r"^class ([A-Z]\w*)\((\w*(Error|Exception|Warning|Interrupt)\w*)\)",
                         re.M)
    names = set()
    for path in ROOT.rglob("*.py"):
        names.update(m.group(1) for m in pattern.finditer(path.read_text()))
    return names
