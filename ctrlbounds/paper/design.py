"""Example 6 designed: the paper's gains against gains synthesized by LMIs.

:func:`example6_design_case` gives the ``build(params, ctrl)`` of
:func:`ctrlbounds.lmi.synthesize` for Example 6 (the plant of
:class:`~ctrlbounds.paper.robustness.Example6Build`, the controller passed
in), its box and nominal plant; :func:`design_table` compares the paper's
gains with synthesized ones: certified scale, and from one sweep each the
fraction of cases inside, the smallest margin and the peak ``|u|``
(``benchmarks/bench_synthesis.py`` prints the numbers of ``docs/design.md``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

import ctrlbounds as cb

from .examples import EX6_B, EX6_D, EX6_K1, EX6_K2, EX6_L, EX6_X0
from .robustness import EX6_NOMINAL, EX6_SPACE, _phi6, _sin, inside_box

__all__ = ["Example6Design", "example6_design_case", "design_table"]


@dataclass(frozen=True)
class Example6Design:
    """``build(params, ctrl)`` of Example 6 (picklable): the plant of the box, any controller.

    Examples
    --------
    >>> build = Example6Design()
    >>> clsys, x0 = build(EX6_NOMINAL, cb.output_feedback(EX6_K1, EX6_K2))
    >>> clsys.spec.law.De.tolist()
    [[1.5, -1.75], [-1.0, 1.0]]
    """

    x0: tuple = tuple(EX6_X0["5_11"])

    @property
    def phi(self):
        """The logistic transform on the corridor (5_11) of this ``x0``."""
        return _phi6(tuple(self.x0))

    def __call__(self, p, ctrl):
        A = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [p["a1"], p["a2"], p["a3"]]])
        G = np.zeros((3, 3))
        G[2] = [p["g1"], p["g2"], p["g3"]]
        plant = cb.sector_plant(A, p["b"] * EX6_B, EX6_L, D=EX6_D, G=G, nonlinearity=_sin)
        return cb.closed_loop(plant, self.phi, ctrl), np.asarray(self.x0, dtype=float)


def example6_design_case():
    """``(build, space, nominal, phi)`` of Example 6 for :func:`ctrlbounds.lmi.synthesize`.

    Examples
    --------
    >>> build, space, nominal, phi = example6_design_case()
    >>> phi.v, sorted(space) == sorted(nominal)
    (2, True)
    """
    build = Example6Design()
    return build, dict(EX6_SPACE), dict(EX6_NOMINAL), build.phi


def design_table(syn, *, horizon=20.0, n=1024, corners=True, f=None, paper_scale=None,
                 others=()):
    """Paper gains, ``syn``'s gains (and `others`) on Example 6's box: one row each.

    Parameters
    ----------
    syn : Synthesis
        From :func:`ctrlbounds.lmi.synthesize` on :func:`example6_design_case`.
    horizon, n, corners, f
        Of the two sweeps (``f``: the disturbance; the docs use (2_10)).
    paper_scale : tuple, optional
        ``(scale, certified_space)`` of the paper's gains, if known
        (otherwise computed with :func:`ctrlbounds.lmi.largest_certified_box`).
    others : sequence of ``(name, controller, (scale, certified_space))``
        More rows, e.g. gains chosen by simulation among certified ones
        (``docs/design.md``), with the box their certificate covers.

    Returns
    -------
    list of dict
        ``gains, certified scale, cases, left, left inside the certified box,
        fraction inside, smallest margin, peak |u|``.
    """
    build, space, nominal, _ = example6_design_case()
    rows = []
    for name, ctrl, certified in (
            ("paper", cb.output_feedback(EX6_K1, EX6_K2), paper_scale),
            ("synthesized", syn.controller, (syn.scale, syn.certified_space)),
            *others):
        if certified is None:
            certified = cb.lmi.largest_certified_box(lambda p: build(p, ctrl), space, nominal,
                                                     T=horizon)[:2]
        res = cb.sweep(lambda p, ctrl=ctrl: build(p, ctrl), space, horizon, n=n,
                       corners=corners, f=f, progress=False)
        left = res.status != "inside"
        inside_cert = inside_box(res, certified[1])
        rows.append({"gains": name, "certified scale": float(certified[0]), "cases": len(res),
                     "left": int(left.sum()), "left inside the certified box":
                     int(np.sum(left & inside_cert)), "fraction inside": float(np.mean(~left)),
                     "smallest margin": float(np.min(res.min_margin)),
                     "peak |u|": float(np.max(res.max_abs_u))})
    return rows
