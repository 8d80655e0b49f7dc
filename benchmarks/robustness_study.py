"""The robustness study of ``docs/robustness.md``: simulated, explained, certified.

Runs :func:`ctrlbounds.paper.robustness.robustness_study` with the full
settings (1024 Sobol' points and the 128 corners of Example 6's box, the
disturbance (2_10), 20 s; the largest certified box for gamma = 1, 10, 100;
Example 7 over its box around the non-Hurwitz row) and prints every number
the docs quote.  Takes several minutes (the notebook runs a small version).

Run from the repository root::

    python benchmarks/robustness_study.py [--n 1024] [--no-corners] [--gammas 1 10 100]
"""

from __future__ import annotations

import argparse
import pathlib
import sys

import numpy as np

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))

from ctrlbounds.paper.robustness import inside_box, robustness_study  # noqa: E402


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=1024)
    parser.add_argument("--no-corners", action="store_true")
    parser.add_argument("--gammas", type=float, nargs="*", default=[1.0, 10.0, 100.0])
    parser.add_argument("--resolution", type=float, default=1 / 64)
    parser.add_argument("--lmi", action="store_true", help="(5_Th2) per case (one SDP each)")
    parser.add_argument("--lmi-sample", type=int, default=64)
    args = parser.parse_args(argv)
    study = robustness_study(n=args.n, corners=not args.no_corners, gammas=tuple(args.gammas),
                             resolution=args.resolution, lmi=args.lmi,
                             lmi_sample=args.lmi_sample)
    print(study.summary())
    for gamma, (scale, box, cert) in study.certified.items():
        print(f"\ngamma={gamma:g}: scale {scale}, {cert.summary()}")
        print(f"  blocks {cert.blocks}, vertices {None if cert.vertices is None else len(cert.vertices)}")
        print(f"  {cert.message}")
        for name, res in study.sweeps.items():
            if name.startswith("ex6") and box is not None:
                mask = inside_box(res, box)
                print(f"  {name}: {int(mask.sum())} of {len(res)} cases in the certified box, "
                      f"{int(np.sum(mask & (res.status != 'inside')))} of them left")
    for name, res in study.sweeps.items():
        table = res.to_pandas()
        left = table[table.status != "inside"]
        print(f"\n{name}: failures by violated hypotheses")
        cols = ["lmi", "minimum_phase", "lb_rank_sign", "law_hurwitz", "law_matches_plant",
                "plant_hurwitz", "controllable", "observable", "sector"]
        print(left[[c for c in table.columns if c in res.names] + ["status", "t_exit"] + cols]
              .to_string(max_rows=80))


if __name__ == "__main__":
    main()
