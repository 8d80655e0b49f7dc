"""The actuator and the computer the paper's designs need: smallest ``U``, largest ``h``.

:func:`deployment_rows` runs :func:`ctrlbounds.smallest_input_limit` and
:func:`ctrlbounds.largest_sample_period` on the runs of
:data:`DEPLOYMENT_RUNS` (Example 5 with and without the noise of (2_10),
Example 7 on its nominal plant), each in a worker process;
``python -m ctrlbounds reproduce`` prints the table and writes
``deployment.csv``.  Simulated answers, for the paper's initial state,
disturbance (seed) and horizon; see ``docs/deployment.md``.
"""

from __future__ import annotations

import concurrent.futures
import time
from dataclasses import dataclass

import numpy as np

from .examples import HORIZON, Recipe, example5, example7

__all__ = ["DeploymentRow", "deployment_rows", "deployment_recipes", "DEPLOYMENT_RUNS"]

#: The runs of the table: (recipe keyword arguments, builder).
DEPLOYMENT_RUNS = (
    (example5, (("variant", "2_9"), ("disturbance", "2_10"))),
    (example5, (("variant", "2_9"), ("disturbance", "zero"))),
    (example7, (("plant", "nominal"),)),
)


@dataclass(frozen=True)
class DeploymentRow:
    """One row of ``deployment.csv``.

    Attributes
    ----------
    run : str
    peak_u : float
        ``max |u|`` of the continuous, unlimited run.
    smallest_U : float
        Smallest symmetric input limit that kept the corridor (continuous controller).
    U_failed : float
        The largest limit tried that failed (the other end of the bracket).
    largest_h : float
        Largest sampling period that kept the corridor (nan: none down to ``h_min``).
    h_failed : float
        The smallest period tried that failed.
    h_min : float
        The smallest period the search tried.
    simulations : int
    wall_s : float
    """

    run: str
    peak_u: float
    smallest_U: float
    U_failed: float
    largest_h: float
    h_failed: float
    h_min: float
    simulations: int
    wall_s: float


def deployment_recipes(*, seed=0, horizon=HORIZON):
    """The runs of the table as picklable recipes."""
    common = (("seed", seed), ("horizon", horizon))
    return tuple(Recipe(builder, kwargs + common) for builder, kwargs in DEPLOYMENT_RUNS)


def _search(job):
    """Worker: one search (``"U"`` or ``"h"``) on one run; returns ``(name, kind, result, wall)``."""
    import ctrlbounds as cb

    recipe, kind, resolution, h_min = job
    run = recipe.build()
    spec = run.clsys.spec
    start = time.perf_counter()
    if kind == "U":
        result = cb.smallest_input_limit(spec.plant, run.transform, spec.controller, run.T,
                                         f=run.f, x0=run.x0, resolution=resolution)
    else:
        result = cb.largest_sample_period(spec.plant, run.transform, spec.controller, run.T,
                                          f=run.f, x0=run.x0, resolution=resolution,
                                          h_min=h_min, h_start=max(h_min, run.T / 1000))
    return run.name, kind, result, time.perf_counter() - start


def _row(name, U, h, h_min, wall):
    peak = [v for v, _, _ in U.tried if np.isfinite(v)][0] / 1.05
    return DeploymentRow(name, float(peak), float(U.value), float(U.bracket[0]),
                         float(h.value), float(h.bracket[1]), float(h_min),
                         U.simulations + h.simulations, float(wall))


def deployment_rows(*, seed=0, horizon=HORIZON, resolution=0.05, h_min=1e-3, jobs=1):
    """Both searches on every run of :data:`DEPLOYMENT_RUNS`.

    Parameters
    ----------
    seed : int
    horizon : float
    resolution : float
        Relative resolution of both bisections (default 5 %, what
        ``python -m ctrlbounds reproduce`` uses; ``docs/deployment.md``
        quotes 2 %).
    h_min : float
        Smallest sampling period tried (default 1 ms).
    jobs : int
        Worker processes (the six searches are spread over them).

    Returns
    -------
    tuple of DeploymentRow
    """
    recipes = deployment_recipes(seed=seed, horizon=horizon)
    # slowest (Example 7) first, so that two workers balance
    tasks = [(recipe, kind, resolution, h_min) for recipe in reversed(recipes)
             for kind in ("U", "h")]
    if jobs == 1:
        done = [_search(task) for task in tasks]
    else:
        with concurrent.futures.ProcessPoolExecutor(max_workers=jobs) as pool:
            done = list(pool.map(_search, tasks))
    found = {(name, kind): (result, wall) for name, kind, result, wall in done}
    names = [name for name, kind, _, _ in done if kind == "U"]
    return tuple(_row(name, found[name, "U"][0], found[name, "h"][0], h_min,
                      found[name, "U"][1] + found[name, "h"][1]) for name in reversed(names))
