"""Benchmark: gain synthesis on Example 6's box (issue 21), and optionally its sweep.

1. ``objective="box"`` from the paper's gains: the certified scale, the
   scale above which a witness proves that no gains certify, the wall time;
   the certificate rechecked by ``certify_box`` on the returned box.
2. ``objective="margin"`` on the box at scale 0.2: the largest alpha
   (history) and its limit ``-2 Re z`` of the witness.
3. ``objective="box"`` with the theta box of the initial state's strip
   ``|eps_i| <= |eps_i(0)|`` (``cb.lmi.theta_bounds(phi, t, n=|eps(0)|)``),
   which contains ``theta(eps(0), 0)``; and ``u = K1 y + 10 K2 eps``
   (the paper's gain study) rechecked by ``certify_box`` on that box.
4. ``--sweep``: the paper's gains, the margin-synthesized ones (their
   certified box from step 1's method) and ``(K1, 10 K2)`` (**chosen by
   simulation** among gains certified on the box of step 3), 1024 Sobol'
   points plus the 128 corners, 20 s, the disturbance (2_10): cases that
   leave, cases inside the certified box that leave, peak ``|u|`` (about 3
   minutes per sweep on the shared machine).

Run from the repository root::

    python benchmarks/bench_synthesis.py [--sweep]
"""

from __future__ import annotations

import argparse
import pathlib
import sys
import time

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402

import ctrlbounds as cb  # noqa: E402
from ctrlbounds.lmi.box import _as_box, _as_space, _scaled  # noqa: E402
from ctrlbounds.paper.design import design_table, example6_design_case  # noqa: E402
from ctrlbounds.paper.examples import (EX6_K1, EX6_K2, EX6_L, EX6_X0,  # noqa: E402
                                      example5_disturbance)

HORIZON = 20.0
#: The paper's gain study: u = K1 y + GAMMA K2 eps (docs/robustness.md).
GAMMA = 10.0


def _timed(func):
    start = time.perf_counter()
    value = func()
    return value, time.perf_counter() - start


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sweep", action="store_true", help="also run the two noisy sweeps")
    args = parser.parse_args(argv)
    build, space, nominal, phi = example6_design_case()
    paper = {"K1": EX6_K1, "K2": EX6_K2}
    box, t_box = _timed(lambda: cb.synthesize(build, space, phi, law="output_feedback",
                                              objective="box", nominal=nominal, T=HORIZON,
                                              initial=paper))
    recheck = cb.lmi.certify_box(lambda p: build(p, box.controller), box.certified_space,
                                 T=HORIZON, T1=box.certificate.T1, T2=box.certificate.T2)
    print(f"box: certified scale {box.scale:.5f} (history {[round(h, 5) for h in box.history]}), "
          f"no gains certify above {box.limit:.5f}; {len(box.log)} SDPs, {t_box:.1f} s; "
          f"recheck by certify_box: {recheck.status} (slack {recheck.slack:.3g})")
    print(f"  witness: {box.witness.describe()}")
    grid = _as_box(space)
    small = _as_space(_scaled(grid, nominal, 0.2), grid.choices)
    margin, t_margin = _timed(lambda: cb.synthesize(build, small, phi, law="output_feedback",
                                                    objective="margin", nominal=nominal,
                                                    T=HORIZON, initial=paper, iterations=6))
    print(f"margin on the 0.2 box: alpha {[round(h, 4) for h in margin.history]}, limit "
          f"{margin.limit:.4f}; gains {margin.gains}; {len(margin.log)} SDPs, {t_margin:.1f} s")
    eps0 = np.abs(phi.inverse(EX6_L @ np.asarray(EX6_X0["5_11"]), 0.0))
    strip = cb.lmi.theta_bounds(phi, np.linspace(0.0, HORIZON, 401), n=eps0)
    theta = cb.lmi.box_vertices(strip.floor, strip.need)
    initial, t_initial = _timed(lambda: cb.synthesize(
        build, space, phi, law="output_feedback", objective="box", nominal=nominal,
        theta=theta, initial=paper))
    gain10 = cb.output_feedback(EX6_K1, GAMMA * np.asarray(EX6_K2))
    cert10 = cb.lmi.certify_box(lambda p: build(p, gain10), initial.certified_space, theta=theta)
    print(f"theta box of |eps| <= |eps(0)|: [{strip.floor.round(4)}, {strip.need.round(4)}]; "
          f"box: certified scale {initial.scale:.5f}, gains {initial.gains} ({t_initial:.1f} s); "
          f"(K1, {GAMMA:g} K2) on that box: {cert10.status} (slack {cert10.slack:.3g})")
    if not args.sweep:
        return
    designed, t_designed = _timed(lambda: cb.synthesize(
        build, space, phi, law="output_feedback", objective="box", nominal=nominal, T=HORIZON,
        initial={"K1": margin.gains["K1"], "K2": margin.gains["K2"]}))
    print(f"margin gains, largest box: {designed.scale:.5f} ({t_designed:.1f} s)")
    rows, t_rows = _timed(lambda: design_table(designed, horizon=HORIZON,
                                               f=example5_disturbance(horizon=HORIZON),
                                               paper_scale=(box.scale, box.certified_space),
                                               others=[(f"(K1, {GAMMA:g} K2), simulated choice",
                                                        gain10, (initial.scale,
                                                                 initial.certified_space))]))
    for row in rows:
        print(row)
    print(f"sweeps: {t_rows:.1f} s")


if __name__ == "__main__":
    main()
