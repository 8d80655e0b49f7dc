"""Reproduce the paper: simulate every run, draw every figure, summarize.

:func:`reproduce` is what ``python -m ctrlbounds reproduce`` calls.  It

1. simulates the eleven runs of :func:`ctrlbounds.paper.all_runs` (in
   worker processes, ``jobs`` at a time; each worker builds its run from a
   :class:`~ctrlbounds.paper.examples.Recipe`);
2. writes one PNG per figure (:mod:`ctrlbounds.paper.figures`);
3. writes ``summary.csv`` (one row per run: ``run, inside, min_margin,
   max_abs_u, max_abs_eps, t_end, wall_s, certified``) and ``gamma.csv``
   (the margins of Example 6's gamma study, Fig. 5);
4. writes ``deployment.csv``: the smallest symmetric input limit and the
   largest sampling period that keep the corridor for Examples 5 and 7
   (:mod:`ctrlbounds.paper.deployment`, resolution 2 %);
5. writes ``design.csv``: the paper's gains of Example 6 against gains
   synthesized by LMIs (:mod:`ctrlbounds.paper.design_rows`: certified
   scale, the scale above which no gains are certified, and one noisy sweep
   each: cases that leave, margin, peak ``|u|``);
6. returns a frozen :class:`Reproduction`; ``ok`` is False if a run left
   its corridor.

``certified`` says which sufficient condition of the paper was checked with
:mod:`ctrlbounds.lmi` for the run's design, and with what answer; it is
"n/a (...)" where none applies or the module is unavailable.  See
``docs/certificates.md`` for what such an answer guarantees.
"""

from __future__ import annotations

import concurrent.futures
import csv
import dataclasses
import os
import pathlib
import time
from dataclasses import dataclass

import numpy as np

from .examples import GAMMAS, HORIZON, paper_recipes

__all__ = [
    "SummaryRow",
    "GammaRow",
    "Reproduction",
    "reproduce",
    "simulate_recipes",
    "summarize",
    "gamma_table",
    "certify",
    "format_table",
    "write_csv",
    "SUMMARY_COLUMNS",
]

#: Columns of ``summary.csv``, in order.
SUMMARY_COLUMNS = ("run", "inside", "min_margin", "max_abs_u", "max_abs_eps", "t_end",
                   "wall_s", "certified")


@dataclass(frozen=True)
class SummaryRow:
    """One row of ``summary.csv``: how one run went.

    Attributes
    ----------
    run : str
    inside : bool
        The output stayed strictly inside its corridor (2_20) for the whole run.
    min_margin : float
        Smallest distance of ``y`` to the nearer bound (over channels and time).
    max_abs_u, max_abs_eps : float
        Peaks of the control and of the transformed output.
    t_end : float
        Last simulated time (the horizon, or the exit time).
    wall_s : float
        Wall time of the simulation [s].
    certified : str
        Which certificate was checked and its answer, or "n/a (...)".
    """

    run: str
    inside: bool
    min_margin: float
    max_abs_u: float
    max_abs_eps: float
    t_end: float
    wall_s: float
    certified: str


@dataclass(frozen=True)
class GammaRow:
    """Margins of one run of Example 6's gamma study (Fig. 5)."""

    gamma: float
    min_margin: float
    min_margin_y1: float
    min_margin_y2: float
    max_abs_u: float
    max_abs_eps: float


@dataclass(frozen=True)
class Reproduction:
    """Result of :func:`reproduce` (frozen).

    Attributes
    ----------
    rows : tuple of SummaryRow
    gamma_rows : tuple of GammaRow
    figures : tuple of pathlib.Path
    summary_path, gamma_path : pathlib.Path
    wall_s : float
        Wall time of the whole reproduction.
    deployment_rows : tuple of DeploymentRow
        Smallest ``U`` and largest ``h`` per example (empty if skipped).
    deployment_path : pathlib.Path or None
    design_rows : tuple of DesignRow
        The paper's gains and synthesized ones on Example 6's box (empty if skipped).
    design_path : pathlib.Path or None
    """

    rows: tuple
    gamma_rows: tuple
    figures: tuple
    summary_path: pathlib.Path
    gamma_path: pathlib.Path
    wall_s: float
    deployment_rows: tuple = ()
    deployment_path: pathlib.Path = None
    design_rows: tuple = ()
    design_path: pathlib.Path = None

    @property
    def failures(self):
        """Rows of the runs that left their corridor."""
        return tuple(row for row in self.rows if not row.inside)

    @property
    def ok(self):
        """True when every run stayed inside its corridor."""
        return not self.failures


# -- simulation ---------------------------------------------------------------------
def _simulate_recipe(recipe):
    """Worker: build a run from its recipe and simulate it."""
    run = recipe.build()
    start = time.perf_counter()
    response = run.simulate()
    return run.name, response, time.perf_counter() - start


def simulate_recipes(recipes, *, jobs=1, progress=None):
    """Simulate runs given as recipes, ``jobs`` processes at a time.

    Parameters
    ----------
    recipes : sequence of Recipe
    jobs : int, optional
        Worker processes; 1 simulates in this process.
    progress : callable, optional
        ``progress(iterable, total=...)`` wrapper such as ``tqdm.tqdm``.

    Returns
    -------
    dict
        ``{run name: (CorridorResponse, wall_s)}``.
    """
    wrap = progress or (lambda iterable, total=None: iterable)
    if jobs == 1:
        done = (_simulate_recipe(recipe) for recipe in recipes)
        return {name: (resp, wall) for name, resp, wall in wrap(done, total=len(recipes))}
    with concurrent.futures.ProcessPoolExecutor(max_workers=jobs) as pool:
        # The paper's list ends with the slowest runs (Examples 6, 7): start those first.
        futures = [pool.submit(_simulate_recipe, recipe) for recipe in reversed(recipes)]
        done = concurrent.futures.as_completed(futures)
        results = [future.result() for future in wrap(done, total=len(futures))]
    return {name: (resp, wall) for name, resp, wall in results}


# -- certificates -------------------------------------------------------------------
def _yes(cert):
    return "yes" if cert.feasible else f"no ({cert.status})"


def _certify_theorem2(lmi, run):
    K = run.design["K"]
    cert = lmi.theorem2(K, K / 2)
    gain = lmi.zero_dynamics_gain(run.design["plant"])
    return (f"LMI_Th02 alpha={K / 2:g}: {_yes(cert)}; Hurwitz T: "
            f"{'yes' if gain.exists else 'no'}")


def _certify_theorem3(lmi, run):
    d, corridor = run.design, run.transform.corridor
    theta = 4.0 / corridor.width(0.0)  # the paper's vertex (ERRATA.md 4), at t = 0
    cert = lmi.theorem3(d["plant"], d["K1"], d["K2"], d["T1"], d["T2"], theta, 0.01)
    return f"(5_Th2) alpha=0.01 at theta=4/width(0) only: {_yes(cert)}"


def _certify_theorem4(lmi, run):
    d = run.design
    if not d["A_hurwitz"]:
        return "n/a: A not Hurwitz (outside Theorem 4)"
    cert = lmi.theorem2(d["K"], d["K"] / 2)
    return f"LMI_Th02 on (6_60a) alpha={d['K'] / 2:g}: {_yes(cert)}; mu<mu0 unchecked"


_CERTIFIERS = {"Theorem 2": _certify_theorem2, "Theorem 3": _certify_theorem3,
               "Theorem 4": _certify_theorem4}


def certify(run):
    """Check the paper's sufficient condition for a run's design; say what and how.

    * Theorem 2 (Example 5): LMI_Th02 at ``alpha = K/2`` and the existence of
      a T with ``(I - B (LB)^-1 L) A - T L`` Hurwitz (ERRATA.md 5).
    * Theorem 3 (Example 6): (5_Th2) with the paper's T1 (transposed,
      ERRATA.md 8), T2 and sign of (2_8) (ERRATA.md 9), ``alpha = 0.01``, at
      the single point ``theta = 4/width(0)`` the paper calls the vertex.
      This is not a trajectory certificate (``docs/certificates.md``).
    * Theorem 4 (Example 7): LMI_Th02 of the reduced system (6_60a) at
      ``alpha = K/2``; "n/a" for a non-Hurwitz A (the theorem assumes it).
      ``mu < mu_0`` is not checkable.

    Returns
    -------
    str
        E.g. ``"LMI_Th02 alpha=0.5: yes; Hurwitz T: yes"``, or "n/a (...)"
        when :mod:`ctrlbounds.lmi` cannot be imported or fails.
    """
    try:
        from ctrlbounds import lmi
    except ImportError as exc:
        return f"n/a (ctrlbounds.lmi unavailable: {exc})"
    certifier = _CERTIFIERS.get(run.design.get("theorem"))
    if certifier is None:
        return "n/a (no certificate for this design)"
    try:
        return certifier(lmi, run)
    except Exception as exc:  # noqa: BLE001 - a certificate never stops a reproduction
        return f"n/a ({type(exc).__name__}: {exc})"


# -- summaries ----------------------------------------------------------------------
def summarize(run, response, wall_s, *, certified=""):
    """The :class:`SummaryRow` of one simulated run."""
    return SummaryRow(
        run=run.name, inside=bool(response.inside), min_margin=float(response.min_margin),
        max_abs_u=float(np.max(np.abs(response.signal("u")))),
        max_abs_eps=float(np.max(np.abs(response.signal("eps")))),
        t_end=float(response.time[-1]), wall_s=float(wall_s), certified=certified,
    )


def gamma_table(responses, gammas=GAMMAS):
    """Margins of the gamma study (Fig. 5) from responses named ``ex6_gamma<g>``.

    Parameters
    ----------
    responses : Mapping[str, CorridorResponse]
    gammas : sequence of float

    Returns
    -------
    tuple of GammaRow
    """
    rows = []
    for gamma in gammas:
        resp = responses[f"ex6_gamma{gamma:g}"]
        per_channel = np.min(resp.margin, axis=1)
        rows.append(GammaRow(
            gamma=float(gamma), min_margin=float(resp.min_margin),
            min_margin_y1=float(per_channel[0]), min_margin_y2=float(per_channel[1]),
            max_abs_u=float(np.max(np.abs(resp.signal("u")))),
            max_abs_eps=float(np.max(np.abs(resp.signal("eps")))),
        ))
    return tuple(rows)


def _cell(value):
    if isinstance(value, float):
        return f"{value:.4g}"
    return str(value)


def format_table(rows):
    """Plain-text table of frozen dataclass rows, one column per field."""
    if not rows:
        return ""
    names = [field.name for field in dataclasses.fields(rows[0])]
    cells = [names] + [[_cell(getattr(row, name)) for name in names] for row in rows]
    widths = [max(len(line[j]) for line in cells) for j in range(len(names))]
    lines = ["  ".join(text.ljust(width) for text, width in zip(line, widths)).rstrip()
             for line in cells]
    lines.insert(1, "  ".join("-" * width for width in widths))
    return "\n".join(lines)


def write_csv(path, rows):
    """Write frozen dataclass rows as CSV with a header (full float precision)."""
    path = pathlib.Path(path)
    names = [field.name for field in dataclasses.fields(rows[0])]
    with path.open("w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(names)
        writer.writerows([getattr(row, name) for name in names] for row in rows)
    return path


# -- the command ----------------------------------------------------------------------
def default_jobs():
    """Worker processes: one per core, at most 2 (the eleven runs balance on two)."""
    return max(1, min(2, os.cpu_count() or 1))


def _progress_bar(desc, enabled):
    """``wrap(iterable, total=None)`` showing a tqdm bar on stderr (or not)."""
    from tqdm import tqdm

    def wrap(iterable, total=None):
        if total is None and hasattr(iterable, "__len__"):
            total = len(iterable)
        return tqdm(iterable, total=total, desc=desc, disable=not enabled, leave=False)

    return wrap


def reproduce(out, *, seed=0, horizon=HORIZON, jobs=None, progress=True, echo=print,
              deployment=True, design=True, design_cases=64):
    """Simulate every run of the paper, write the figures and the summaries.

    Parameters
    ----------
    out : path-like
        Output folder (created if missing).
    seed : int
        Seed of the noise of (2_10), shared by all runs.
    horizon : float
        Simulated time of every run [s].
    jobs : int, optional
        Worker processes (default :func:`default_jobs`).
    progress : bool
        Show tqdm progress bars (on stderr).
    echo : callable or None
        Where the tables go (default ``print``; None for silence).
    deployment : bool
        Also find the smallest input limit and the largest sampling period
        of Examples 5 and 7 (``deployment.csv``).
    design : bool
        Also compare the paper's gains of Example 6 with synthesized ones
        (``design.csv``; a synthesis, a certificate search and two noisy
        sweeps, about 2 minutes).
    design_cases : int
        Sobol' points of each design sweep (without the box's corners).

    Returns
    -------
    Reproduction
    """
    start = time.perf_counter()
    out = pathlib.Path(out)
    out.mkdir(parents=True, exist_ok=True)
    recipes = paper_recipes(seed=seed, horizon=horizon)
    results = simulate_recipes(recipes, jobs=jobs or default_jobs(),
                               progress=_progress_bar("simulate", progress))
    runs = [recipe.build() for recipe in recipes]
    responses = {name: resp for name, (resp, _) in results.items()}
    rows = tuple(summarize(run, *results[run.name], certified=certify(run))
                 for run in runs)
    gamma_rows = gamma_table(responses)
    from .figures import save_figures

    figures = save_figures(responses, out, progress=_progress_bar("plot", progress))
    summary_path = write_csv(out / "summary.csv", rows)
    gamma_path = write_csv(out / "gamma.csv", gamma_rows)
    deploy_rows, deploy_path = (), None
    if deployment:
        from .deployment import deployment_rows

        deploy_rows = deployment_rows(seed=seed, horizon=horizon, jobs=jobs or default_jobs())
        deploy_path = write_csv(out / "deployment.csv", deploy_rows)
    design_table, design_path = (), None
    if design:
        from .design_rows import design_rows

        design_table = design_rows(seed=seed, horizon=horizon, n=design_cases)
        design_path = write_csv(out / "design.csv", design_table)
    result = Reproduction(rows, gamma_rows, figures, summary_path, gamma_path,
                          time.perf_counter() - start, deploy_rows, deploy_path, design_table,
                          design_path)
    if echo is not None:
        echo(format_table(rows))
        echo("\nExample 6, gamma study (Fig. 5): margins of y to the nearer bound")
        echo(format_table(gamma_rows))
        if deploy_rows:
            echo("\nDeployment (simulated): smallest |u| <= U and largest sampling period h "
                 "that keep the corridor (nan: none down to h_min)")
            echo(format_table(deploy_rows))
        if design_table:
            echo("\nDesign, Example 6's box under (2_10): the paper's gains and synthesized ones "
                 "(certified: an LMI holds; left, margin, |u|: simulated)")
            echo(format_table(design_table))
        tables = [path.name for path in (summary_path, gamma_path, deploy_path, design_path)
                  if path is not None]
        echo(f"\n{len(figures)} figures, {', '.join(tables)} in {out}; "
             f"wall time {result.wall_s:.1f} s")
    return result
