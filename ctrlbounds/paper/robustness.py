"""The paper's robustness study: simulated, explained by hypotheses, and certified.

Three questions for each of the paper's uncertainty boxes:

1. which cases leave the corridor (``cb.sweep``, *simulated*);
2. which hypothesis of the controller's theorem each case violates
   (``cb.sweep(..., hypotheses=True)``, ``result.explain()``);
3. which part of the box is *certified* (one LMI with one ``P`` at the
   vertices: :func:`ctrlbounds.lmi.largest_certified_box`).

:func:`example6_case` and :func:`example7_case` give the ``build`` and
``space`` both the sweep and the certificate take; :func:`robustness_study`
runs all of it (``benchmarks/robustness_study.py`` prints the numbers quoted
in ``docs/robustness.md``).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import control as ct
import numpy as np

import ctrlbounds as cb

from .examples import (EX6_B, EX6_D, EX6_K1, EX6_K2, EX6_L, EX6_X0, EX7_A, EX7_B,
                       EX7_K, EX7_L, EX7_MU, EX7_A_FILTER, EX7_X0, GAMMAS, HORIZON,
                       example5_disturbance, example7_corridor)

__all__ = ["EX6_SPACE", "EX6_NOMINAL", "EX7_SPACE", "Example6Build", "Example7Build",
           "example6_case", "example7_case", "inside_box", "lmi_of_cases", "robustness_study",
           "RobustnessStudy"]

#: Example 6's uncertainty box (section 5; ``B = b B_nominal``, ERRATA.md 12).
EX6_SPACE = {"a1": (-5.0, 0.1), "a2": (-5.0, -2.0), "a3": (-5.0, -3.0), "b": (0.5, 10.0),
             "g1": (-3.0, 3.0), "g2": (-3.0, 3.0), "g3": (-3.0, 3.0)}
#: Example 6's nominal plant.
EX6_NOMINAL = {"a1": 0.1, "a2": -2.0, "a3": -3.0, "b": 1.0, "g1": 0.1, "g2": 0.1, "g3": 0.1}
#: Example 7: the last row of A around the paper's non-Hurwitz (1, 3, 3).
EX7_SPACE = {"r1": (0.0, 2.0), "r2": (2.0, 4.0), "r3": (2.0, 4.0)}


@dataclass(frozen=True)
class Example6Build:
    """``build(params)`` of Example 6 with ``u = K1 y + gamma K2 eps`` (picklable).

    Examples
    --------
    >>> build = Example6Build()
    >>> clsys, x0 = build(EX6_NOMINAL)
    >>> clsys.spec.model.A[2].tolist(), x0.tolist()
    ([0.1, -2.0, -3.0], [1.6666666666666667, 0.6666666666666666, -1.0])
    """

    gamma: float = 1.0
    x0: tuple = tuple(EX6_X0["5_11"])

    def __call__(self, p):
        x0 = np.asarray(self.x0, dtype=float)
        A = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [p["a1"], p["a2"], p["a3"]]])
        G = np.zeros((3, 3))
        G[2] = [p["g1"], p["g2"], p["g3"]]
        plant = cb.sector_plant(A, p["b"] * EX6_B, EX6_L, D=EX6_D, G=G, nonlinearity=_sin)
        return cb.closed_loop(plant, _phi6(tuple(x0)), cb.output_feedback(
            EX6_K1, EX6_K2, gamma=self.gamma)), x0


def _sin(x, t):
    return np.sin(x)


_PHI6 = {}


def _phi6(x0):
    """The logistic transform on (5_11) with ``g0 = |L x0| + 0.01`` (built once per x0)."""
    if x0 not in _PHI6:
        g0 = float(np.linalg.norm(EX6_L @ np.asarray(x0))) + 0.01
        _PHI6[x0] = cb.eps_transform(cb.corridor_5_11(g0), "logistic")
    return _PHI6[x0]


@dataclass(frozen=True)
class Example7Build:
    """``build(params)`` of Example 7: the filter (6_50) on the nominal A, plant rows ``r``, ``d``.

    Parameters ``r1, r2, r3`` (last row of A, default the nominal ``-1, -3, -3``) and
    ``d1, d2, d3`` (D, default ones) may be given; the law is always designed on the
    nominal A.

    Examples
    --------
    >>> clsys, x0 = Example7Build()({"r1": 1.0, "r2": 3.0, "r3": 3.0})
    >>> clsys.spec.model.A[2].tolist()
    [1.0, 3.0, 3.0]
    """

    def __call__(self, p):
        A = np.array(EX7_A, dtype=float)
        A[2] = [p.get("r1", EX7_A[2, 0]), p.get("r2", EX7_A[2, 1]), p.get("r3", EX7_A[2, 2])]
        D = np.array([[p.get("d1", 1.0)], [p.get("d2", 1.0)], [p.get("d3", 1.0)]])
        plant = cb.linear_plant(A, EX7_B, EX7_L, D=D)
        return cb.closed_loop(plant, _phi7(), _ctrl7()), np.asarray(EX7_X0, dtype=float)


_CACHE7 = {}


def _phi7():
    if "phi" not in _CACHE7:
        _CACHE7["phi"] = cb.eps_transform(example7_corridor(), "logistic")
    return _CACHE7["phi"]


def _ctrl7():
    if "ctrl" not in _CACHE7:
        _CACHE7["ctrl"] = cb.relative_degree_feedback(ct.ss(EX7_A, EX7_B, EX7_L, 0), EX7_K,
                                                      EX7_MU, EX7_A_FILTER)
    return _CACHE7["ctrl"]


def example6_case(gamma=1.0):
    """``(build, space, nominal)`` of Example 6's robustness claim.

    Examples
    --------
    >>> build, space, nominal = example6_case()
    >>> sorted(space) == sorted(nominal)
    True
    """
    return Example6Build(gamma=float(gamma)), dict(EX6_SPACE), dict(EX6_NOMINAL)


def example7_case():
    """``(build, space)`` of Example 7's box around the non-Hurwitz row ``(1, 3, 3)``.

    Examples
    --------
    >>> build, space = example7_case()
    >>> space["r1"]
    (0.0, 2.0)
    """
    return Example7Build(), dict(EX7_SPACE)


def inside_box(result, box):
    """Mask of the sweep's cases whose parameters lie in `box` (a space-like dict).

    Examples
    --------
    >>> import numpy as np
    >>> from types import SimpleNamespace
    >>> res = SimpleNamespace(params={"a": np.array([0.0, 0.5, 2.0])})
    >>> inside_box(res, {"a": (0.0, 1.0)}).tolist()
    [True, True, False]
    """
    mask = np.ones(len(next(iter(result.params.values()))), dtype=bool)
    if box is None:
        return np.zeros_like(mask)
    for name, entry in box.items():
        values = np.asarray(result.params[name], dtype=float)
        lo, hi = (entry if isinstance(entry, tuple) else (min(entry), max(entry)))
        tol = 1e-12 * max(1.0, abs(lo), abs(hi))
        mask &= (values >= lo - tol) & (values <= hi + tol)
    return mask


@dataclass(frozen=True, eq=False)
class RobustnessStudy:
    """The numbers of :func:`robustness_study` (frozen).

    Attributes
    ----------
    sweeps : dict
        ``name -> SweepResult`` (``"ex6_sobol"``, ``"ex6_corners"``, ``"ex7"``).
    certified : dict
        ``gamma -> (scale, certified_space, Certificate)`` for Example 6.
    fractions : dict
        Per sweep: ``certified`` (fraction of the cases in the certified
        box, gamma = 1), ``violating`` (a hypothesis violated), ``leaving``,
        ``leaving_all_hold`` (left with every checked hypothesis holding).
    ex7_certificate : str
        What the box certificate says for Example 7 (the message or the refusal).
    ex7_d_certificate : Certificate or None
        Theorem 4 over a box of ``D`` (where the theory applies).
    times : dict
        Seconds per step.
    """

    sweeps: dict
    certified: dict
    fractions: dict
    ex7_certificate: str
    ex7_d_certificate: object
    times: dict = field(default_factory=dict)

    def summary(self):
        """The numbers as lines of text."""
        lines = []
        for name, res in self.sweeps.items():
            fr = self.fractions[name]
            lines.append(f"{name}: {len(res)} cases, certified {fr['certified']:.3f}, a hypothesis "
                         f"violated {fr['violating']:.3f}, left {fr['leaving']:.3f}, "
                         f"left with all hypotheses holding: {fr['leaving_all_hold']} cases; "
                         f"hypothesis checks {res.hypotheses.elapsed:.3f} s of {res.elapsed:.1f} s")
            lines.append(str(res.explain()))
            if "unexplained_lmi" in fr:
                lmis = list(fr["unexplained_lmi"].values())
                lines.append(f"  unexplained failures with (5_Th2) on their theta box: "
                             f"{sum(x is True for x in lmis)} hold, {sum(x is False for x in lmis)} "
                             f"fail, of {len(lmis)}")
            if "lmi_sample" in fr:
                lmis = list(fr["lmi_sample"].values())
                lines.append(f"  plants certified one by one (first {len(lmis)} Sobol' cases): "
                             f"{sum(x is True for x in lmis)}")
        for gamma, (s, box, cert) in self.certified.items():
            lines.append(f"gamma={gamma:g}: certified scale {s:.4f} of Example 6's box, "
                         f"{cert.blocks} LMIs, {cert.elapsed:.1f} s for the last certificate; "
                         f"box {box}")
        lines.append(f"Example 7 over r1..r3: {self.ex7_certificate}")
        if self.ex7_d_certificate is not None:
            lines.append(f"Example 7 over d1..d3 in [0, 2]: {self.ex7_d_certificate.summary()}")
        lines.append("times: " + ", ".join(f"{k} {v:.1f} s" for k, v in self.times.items()))
        return "\n".join(lines)


def _fractions(result, box):
    checks = result.hypotheses
    violating = np.array([bool(checks.violated(i)) for i in range(len(result))])
    leaving = result.status != "inside"
    return {"certified": float(np.mean(inside_box(result, box))),
            "violating": float(np.mean(violating)), "leaving": float(np.mean(leaving)),
            "leaving_all_hold": int(np.sum(leaving & ~violating))}


def lmi_of_cases(build, result, positions, T):
    """(5_Th2) on each case's own theta box (``hypotheses="lmi"``) for some cases of a sweep.

    Returns ``{position: True/False/None}``; the cases are built again.
    """
    from ..sweeps.hypotheses import check_cases

    out = {}
    for position in positions:
        i = int(np.flatnonzero(result.index == position)[0])
        params = {name: result.params[name][i].item() for name in result.names}
        spec = build(params)[0].spec
        record = check_cases([(spec.model, spec.law, spec.transform)], [None], T, lmi=True)[0]
        out[int(position)] = record["lmi"]
    return out


def robustness_study(*, n=1024, corners=True, gammas=GAMMAS, horizon=HORIZON, n7=16,
                     resolution=1 / 64, lmi=False, lmi_sample=0, disturbance="2_10",
                     progress=False):
    """Simulate, explain and certify the paper's robustness claims.

    Parameters
    ----------
    n : int
        Sobol' points of Example 6's box (the docs: 1024).
    corners : bool
        Also sweep the 128 corners of Example 6's box.
    gammas : sequence of float
        The gains of the certified-box study (``u = K1 y + gamma K2 eps``).
    horizon : float
        Simulated time [s] (also the time range of the certified theta box).
    n7 : int
        Sobol' points of Example 7's box (plus its 8 corners).
    resolution : float
        Of the bisection on the box scale.
    lmi : bool
        Also check (5_Th2) per case on its theta box (one SDP per case:
        ``hypotheses="lmi"``).  Without it, the LMI is still checked for the
        failures that no structural hypothesis explains.
    lmi_sample : int
        Check the LMI also for this many of the Sobol' cases (the first
        ones), for the fraction of plants certified one by one.
    disturbance : {"2_10", "zero"}
        ``f`` of (2_10) (the docs) or ``f = 0`` (fast).
    progress : bool

    Returns
    -------
    RobustnessStudy

    Examples
    --------
    A tiny run (``benchmarks/robustness_study.py`` runs the full one):

    >>> study = robustness_study(n=2, corners=False, gammas=(), n7=1, disturbance="zero")
    >>> sorted(study.sweeps), study.ex7_certificate.startswith("refused")
    (['ex6_sobol', 'ex7'], True)
    """
    times = {}
    if disturbance not in ("2_10", "zero"):
        raise ValueError(f"disturbance must be '2_10' or 'zero', got {disturbance!r}")
    f = example5_disturbance(horizon=horizon) if disturbance == "2_10" else None
    build, space, nominal = example6_case()
    sweeps = {}
    start = time.perf_counter()
    checks = "lmi" if lmi else True
    sweeps["ex6_sobol"] = cb.sweep(build, space, horizon, n=n, f=f, progress=progress,
                                   hypotheses=checks)
    if corners:
        grid = {k: [lo, hi] for k, (lo, hi) in space.items()}
        sweeps["ex6_corners"] = cb.sweep(build, grid, horizon, n=2 ** len(grid), sampler="grid",
                                         f=f, progress=progress, hypotheses=checks)
    times["ex6 sweeps"] = time.perf_counter() - start
    certified = {}
    for gamma in gammas:
        start = time.perf_counter()
        g_build, _, _ = example6_case(gamma)
        certified[float(gamma)] = cb.lmi.largest_certified_box(g_build, space, nominal,
                                                               T=horizon, resolution=resolution)
        times[f"largest box gamma={gamma:g}"] = time.perf_counter() - start
    box1 = certified.get(1.0, (0.0, None, None))[1]
    build7, space7 = example7_case()
    start = time.perf_counter()
    sweeps["ex7"] = cb.sweep(build7, space7, horizon, n=n7, corners=True, f=f,
                             progress=progress, hypotheses=True)
    times["ex7 sweep"] = time.perf_counter() - start
    try:
        cert7 = cb.lmi.certify_box(build7, space7, K=EX7_K)
        ex7_message = cert7.summary()
    except ValueError as exc:
        ex7_message = f"refused: {exc}"
    d_box = {"d1": (0.0, 2.0), "d2": (0.0, 2.0), "d3": (0.0, 2.0)}
    ex7_d = cb.lmi.certify_box(build7, d_box, K=EX7_K)
    fractions = {name: _fractions(res, box1 if name.startswith("ex6") else None)
                 for name, res in sweeps.items()}
    start = time.perf_counter()
    grid_t = np.linspace(0.0, horizon, 2001)
    for name in ("ex6_sobol", "ex6_corners"):
        if name not in sweeps or lmi:
            continue
        res = sweeps[name]
        unexplained = res.explain().unexplained
        fractions[name]["unexplained_lmi"] = lmi_of_cases(build, res, unexplained, grid_t)
        if name == "ex6_sobol" and lmi_sample:
            sample = lmi_of_cases(build, res, res.index[:lmi_sample], grid_t)
            fractions[name]["lmi_sample"] = sample
    times["per-case LMIs"] = time.perf_counter() - start
    return RobustnessStudy(sweeps, certified, fractions, ex7_message, ex7_d, times)
