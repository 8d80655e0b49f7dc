"""The design table of ``python -m ctrlbounds reproduce``: the paper's gains against synthesized ones.

On Example 6's box (section 5, ``B = b B_nominal``, ERRATA.md 12), under the
disturbance (2_10), :func:`design_rows` synthesizes Theorem 3's gains for the
largest certified box about the nominal plant (:func:`ctrlbounds.synthesize`,
``objective="box"``, started from ``K1 = 0, K2 = -(LB)^+``, not from the
paper's gains) and compares them with the paper's (5_12) on one sweep each:

* ``certified_scale``: the largest certified box, scale about the nominal
  plant (an LMI holds: *certified*);
* ``no_gain_above``: the scale above which no gains of the law can be
  certified (the witness of :mod:`ctrlbounds.lmi.witness`: a proof);
* ``left``, ``fraction_inside``, ``min_margin``, ``max_abs_u``: over the
  sweep's cases (*simulated*), and ``left_in_certified_box``, the cases
  that leave although inside the certified box (0 unless a certificate is
  wrong).

``docs/design.md`` has the same table at 1024 Sobol' points and the 128
corners (``python benchmarks/bench_synthesis.py --sweep``); the command runs
64 Sobol' points by default, without the corners.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

__all__ = ["DESIGN_COLUMNS", "DesignRow", "design_rows"]

#: Columns of ``design.csv``, in order.
DESIGN_COLUMNS = ("gains", "K1", "K2", "certified_scale", "no_gain_above", "cases", "left",
                  "left_in_certified_box", "fraction_inside", "min_margin", "max_abs_u", "wall_s")


@dataclass(frozen=True)
class DesignRow:
    """One row of ``design.csv``: one set of gains on Example 6's box.

    Attributes
    ----------
    gains : str
        ``"paper (5_12)"`` or ``"synthesized"``.
    K1, K2 : str
        The gains, rounded to 4 digits.
    certified_scale : float
        Largest certified box about the nominal plant (scale of each interval).
    no_gain_above : float
        No gains of (5_2) are certified above this scale (the witness).
    cases, left, left_in_certified_box : int
        Swept cases, those that left the corridor, and those of them inside
        the certified box.
    fraction_inside, min_margin, max_abs_u : float
        Over the sweep: the fraction that stayed inside, the smallest margin
        of ``y`` to the corridor, the peak ``|u|``.
    wall_s : float
        The table's wall time (the synthesis, the paper's certificate search
        and both sweeps) shared evenly by its rows [s].
    """

    gains: str
    K1: str
    K2: str
    certified_scale: float
    no_gain_above: float
    cases: int
    left: int
    left_in_certified_box: int
    fraction_inside: float
    min_margin: float
    max_abs_u: float
    wall_s: float


def _matrix(M):
    return str(np.round(np.asarray(M, dtype=float), 4).tolist())


def design_rows(*, seed=0, horizon=20.0, n=64, corners=False):
    """The paper's gains and synthesized ones on Example 6's box: two :class:`DesignRow`.

    Parameters
    ----------
    seed : int
        Seed of the noise of (2_10), as for the other runs.
    horizon : float
        Simulated time of each case and horizon of the corridor's theta box [s].
    n : int
        Sobol' points of each sweep.
    corners : bool
        Add the box's 128 corners to each sweep (default False: 41 of them
        leave the corridor with the paper's gains, and each leaving case is
        re-run by :func:`~ctrlbounds.simulate`, which makes the sweep minutes
        long; ``docs/design.md`` has the table with them).

    Returns
    -------
    tuple of DesignRow
    """
    import ctrlbounds as cb

    from .design import design_table, example6_design_case
    from .examples import EX6_K1, EX6_K2, example5_disturbance

    start = time.perf_counter()
    build, space, nominal, phi = example6_design_case()
    syn = cb.synthesize(build, space, phi, law="output_feedback", objective="box",
                        nominal=nominal, T=horizon)
    table = design_table(syn, horizon=horizon, n=n, corners=corners,
                         f=example5_disturbance(seed=seed, horizon=horizon))
    wall = time.perf_counter() - start
    gains = {"paper": (EX6_K1, EX6_K2), "synthesized": (syn.gains["K1"], syn.gains["K2"])}
    return tuple(DesignRow("paper (5_12)" if row["gains"] == "paper" else row["gains"],
                           _matrix(gains[row["gains"]][0]), _matrix(gains[row["gains"]][1]),
                           row["certified scale"], float(syn.limit), row["cases"], row["left"],
                           row["left inside the certified box"], row["fraction inside"],
                           row["smallest margin"], row["peak |u|"], wall / len(table))
                 for row in table)
