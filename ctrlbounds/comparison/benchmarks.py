"""Three benchmark plants on which Furtat's laws and the baselines are compared.

- ``example5``: the paper's Example 5, plant (2_4) in the corridor (2_9)
  ``0.8 g < y < g``, under ``f = sin 3t`` (Fig. 2a without the noise of (2_10));
  Theorem 2's law (2_6) against funnel, ppc, and blf / cbf given ``b = L B = 2``
  but no drift (``y' = L A x + ...`` is not a function of ``y``);
- ``nonlinear``: a plant that is not the paper's, ``y' = 0.3 (y - 100) +
  0.5 sin y + 2 u + f``, tracking a reference with kinks at ``t = 2, 4``
  inside the funnel (2_9) around it; blf and cbf know the drift (not ``f``);
  the CBF filter wraps a proportional law that holds ``y = 100`` and ignores
  the reference (alone, it leaves the corridor);
- ``degree2``: ``y'' = y - 0.5 y' + u + f``, unstable (without control it
  leaves at ``t = 1.0``), relative degree two: Theorem 4's filter (6_5),
  designed on the stable nominal model ``1/(p + 1)^2`` as Example 7 is
  (a nominal with the plant's unstable pole in ``Q`` would cancel it:
  the loop then leaves at ``t = 6.7``), and the baselines for relative
  degree one are refused by their
  :meth:`~ctrlbounds.baselines.Baseline.check` (recorded, not run).

:func:`run_benchmarks` writes ``comparison.csv`` and one figure per plant;
``python -m ctrlbounds compare --out DIR`` calls it.
"""

from __future__ import annotations

import pathlib
from dataclasses import dataclass

import control as ct
import numpy as np

from ..baselines import blf, cbf_filter, funnel, ppc
from ..blocks import linear_plant, output_feedback, relative_degree_feedback, state_feedback
from ..corridors import Corridor, reference_corridor, scaled_corridor
from ..corridors import funnel as funnel_shape
from ..engine import closed_loop
from ..transforms import eps_transform
from .compare import COLUMNS, Comparison, compare

__all__ = ["Benchmark", "benchmarks", "run_benchmarks"]


@dataclass(frozen=True)
class Benchmark:
    """One plant, its corridor and the controllers compared on it."""

    name: str
    description: str
    build: object        # build(params, ctrl) -> (closed_loop, x0)
    controllers: dict
    f: object
    certify: object = True   # compare's certify: True, or name -> certify_box arguments


def _sin3(t):
    return np.sin(3 * t)


def _example5():
    A, B, D, L = [[0, 1], [1, 2]], [[0], [1]], [[1], [1]], [[1, 2]]
    corridor = scaled_corridor(funnel_shape(4.01, 0.1, 0.5), 0.8, 1.0)

    def build(p, ctrl):
        return closed_loop(linear_plant(A, B, L, D), eps_transform(corridor), ctrl), [2.0, 1.0]

    law = state_feedback(A, B, L, K=1.0)
    return Benchmark(
        "example5", "Example 5: plant (2_4), corridor (2_9) 0.8 g < y < g, f = sin 3t", build,
        {"theorem2": law, "funnel": funnel(corridor, 1.0), "ppc": ppc(corridor, 1.0),
         "blf (no drift)": blf(corridor, 2.0, k=1.0),
         "cbf (no drift) on theorem2": cbf_filter(law, corridor, 2.0, gamma=1.0)}, _sin3)


def _drift(t, y):
    return 0.3 * (y - 100.0) + 0.5 * np.sin(y)


def _disturbance(t):
    return 0.2 * np.sin(3 * t)


def _nonlinear():
    corridor = reference_corridor(([0.0, 2.0, 4.0, 50.0], [100.0, 100.0, 101.0, 101.0]),
                                  funnel_shape(1.0, 0.2, 1.0))

    def build(p, ctrl):
        a = p.get("a", 0.3)
        plant = ct.nlsys(lambda t, x, u, q: [a * (x[0] - 100.0) + 0.5 * np.sin(x[0])
                                             + 2.0 * u[0] + u[1]],
                         lambda t, x, u, q: [x[0]], states=1, inputs=["u[0]", "f[0]"],
                         outputs=["y[0]"], name="plant")
        return closed_loop(plant, eps_transform(corridor), ctrl), [100.5]

    theorem3 = output_feedback([[0.0]], [[-1.0]])
    hold = ct.nlsys(None, lambda t, x, w, p: [-(w[0] - 100.0)], inputs=["y[0]"],
                    outputs=["u[0]"], name="hold")      # ignores the reference and the corridor
    return Benchmark(
        "nonlinear", "y' = 0.3 (y - 100) + 0.5 sin y + 2 u + f, reference with kinks at t = 2, 4",
        build,
        {"theorem3 (K1=0)": theorem3, "funnel": funnel(corridor, 1.0), "ppc": ppc(corridor, 1.0),
         "blf": blf(corridor, 2.0, a=_drift, k=1.0),
         "P on y = 100 (unconstrained)": hold,
         "cbf on P": cbf_filter(hold, corridor, 2.0, a=_drift, gamma=2.0)},
        _disturbance)


def _degree2():
    corridor = Corridor(-funnel_shape(1.5, 0.3, 0.5), funnel_shape(1.5, 0.3, 0.5))
    nominal = ct.tf([1.0], [1.0, 2.0, 1.0])

    def build(p, ctrl):
        plant = linear_plant([[0, 1], [1, -0.5]], [[0], [1]], [[1, 0]], [[0], [1]])
        return closed_loop(plant, eps_transform(corridor), ctrl), [0.5, 0.0]

    return Benchmark(
        "degree2", "y'' = y - 0.5 y' + u + f (unstable, relative degree two), |y| < funnel (2_9)",
        build,
        {"theorem4": relative_degree_feedback(nominal, 3.0, 0.05, 0.5),
         "funnel": funnel(corridor, 1.0), "ppc": ppc(corridor, 1.0)},
        _sin3, certify={"theorem4": {"K": 3.0}})     # the gain of (6_5) above


def benchmarks():
    """The three :class:`Benchmark` plants, freshly built."""
    return [_example5(), _nonlinear(), _degree2()]


def run_benchmarks(out, *, horizon=20.0, searches=False, points=2001, log=None):
    """Run every benchmark; write ``comparison.csv`` and ``<name>.png`` into `out`.

    A controller refused by its check gets a row with its reason in
    ``note`` and no numbers.

    Parameters
    ----------
    out : path
        An existing, writable folder.
    horizon : float, optional
        Simulated time (default 20 s).
    searches : bool, optional
        Also the smallest input limit and largest sample period.
    points : int, optional
        Output times per run (default 2001).
    log : callable, optional
        ``log(text)`` after each controller (default: silent).

    Returns
    -------
    pandas.DataFrame
        The rows of ``comparison.csv``.
    """
    import matplotlib.pyplot as plt
    import pandas as pd

    out = pathlib.Path(out)
    T = np.linspace(0.0, horizon, points)
    rows = []
    for bench in benchmarks():
        ran = {}
        for name, ctrl in bench.controllers.items():
            try:
                ran[name] = compare(bench.build, {name: ctrl}, T, bench.f, searches=searches,
                                    certify=bench.certify).results[0]
            except ValueError as exc:
                if "needs" not in str(exc):
                    raise
                rows.append({"benchmark": bench.name, "controller": name,
                             "note": str(exc).split(": ", 1)[1]})
                continue
            rows.append({"benchmark": bench.name, "controller": name, **ran[name].row(),
                         "note": ""})
            if log is not None:
                log(f"{bench.name} / {name}: done")
        if ran:
            fig = Comparison(tuple(ran.values())).plot()
            fig.suptitle(bench.description, fontsize="small")
            fig.savefig(out / f"{bench.name}.png", dpi=110)
            plt.close(fig)
    table = pd.DataFrame(rows, columns=["benchmark", "controller", *COLUMNS, "note"])
    table.to_csv(out / "comparison.csv", index=False)
    return table
