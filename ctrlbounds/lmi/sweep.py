"""A sweep of (5_Th2) over theta, pointwise, with the eigenvalues of P.

Example 6 of the paper remarks that "with increasing (dPhi/deps)^-1 the
eigenvalues of the matrix P converge to some positive values".  P is not
unique, so the sweep fixes which P it reports: by default the
lexicographic ``objective="lambda_min"`` of :func:`~ctrlbounds.lmi.theorem3`
(``beta`` within 1 % of its smallest value, then the *largest possible*
smallest eigenvalue of P within 1 %).  That makes the test of the remark
fair: if even the best P has ``lambda_min(P) -> 0``, no choice of P has
eigenvalues converging to positive values.  Each point is a separate
problem (its own P): a pointwise answer, not a common certificate.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._validation import as_positive
from ._inputs import analysis_matrices, law_inputs, theta_floor
from .sdp.solve import DEFAULT_FALLBACK, DEFAULT_MARGIN, DEFAULT_SOLVER
from .theorem3 import OBJECTIVES, _solve

__all__ = ["ThetaSweep", "theta_sweep"]


@dataclass(frozen=True, eq=False)
class ThetaSweep:
    """(5_Th2) solved at ``theta = s theta_min`` for each ``s``.

    Frozen.

    Attributes
    ----------
    scales : (S,) ndarray
    theta : (S, v) ndarray
    feasible : (S,) bool ndarray
    status : tuple of str
    beta : (S,) ndarray
        NaN where not feasible (see `feasible`).
    eig_P : (S, n+v) ndarray
        Eigenvalues of P, ascending; NaN rows where not feasible.
    slack : (S,) ndarray
        NaN where no solution was returned.
    objective : str
        The objective asked for.
    reached : tuple of str
        What each point reached (:attr:`Certificate.objective`).

    Examples
    --------
    >>> plant = cb.linear_plant([[-1.0]], [[1.0]], [[1.0]])      # x' = -x + u, y = x
    >>> sweep = cb.lmi.theta_sweep(plant, 0.0, -1.0, 0.0, -1.0, [2.0], 0.1, scales=[1.0, 10.0])
    >>> sweep.theta.tolist(), sweep.feasible.tolist()
    ([[2.0], [20.0]], [True, True])
    >>> sweep.eig_P.shape                        # P is 2x2: (x, eps)
    (2, 2)
    """

    scales: np.ndarray
    theta: np.ndarray
    feasible: np.ndarray
    status: tuple
    beta: np.ndarray
    eig_P: np.ndarray
    slack: np.ndarray
    objective: str
    reached: tuple = ()

    def __post_init__(self):
        for name in ("scales", "theta", "feasible", "beta", "eig_P", "slack"):
            arr = np.array(getattr(self, name))
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)

    def to_pandas(self):
        """The sweep as a table: s, theta_i, status, beta, slack, lambda_j(P)."""
        import pandas as pd

        data = {"s": self.scales}
        for i in range(self.theta.shape[1]):
            data[f"theta_{i + 1}"] = self.theta[:, i]
        data["status"] = list(self.status)
        if self.reached:
            data["reached"] = list(self.reached)
        data["beta"] = self.beta
        data["slack"] = self.slack
        for j in range(self.eig_P.shape[1]):
            data[f"lambda_{j + 1}(P)"] = self.eig_P[:, j]
        return pd.DataFrame(data)

    def plot(self, ax=None):
        """Eigenvalues of P (log-log) against ``s``; returns the axes."""
        import matplotlib.pyplot as plt

        if ax is None:
            _, ax = plt.subplots()
        for j in range(self.eig_P.shape[1]):
            ax.loglog(self.scales, self.eig_P[:, j], "o-", ms=3, label=f"$\\lambda_{j + 1}(P)$")
        ax.set_xlabel(r"$s$, $\theta = s\,\theta_{\min}$")
        ax.set_ylabel("eigenvalues of P")
        ax.set_title(f"(5_Th2) pointwise, objective={self.objective!r}")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize="small")
        return ax


def theta_sweep(plant, K1, K2, T1, T2, theta_min, alpha, *, scales=None, convention="(2_8)",
                objective="lambda_min", margin=DEFAULT_MARGIN, solver=DEFAULT_SOLVER,
                fallback=DEFAULT_FALLBACK, solver_options=None):
    """Solve (5_Th2) at ``theta = s theta_min``, with P's eigenvalues.

    Parameters
    ----------
    plant, K1, K2, T1, T2, alpha, convention, margin, solver, fallback, solver_options
        As for :func:`~ctrlbounds.lmi.theorem3`.
    theta_min : float or (v,) array_like
        The base point (``s = 1``).
    scales : array_like, optional
        Values ``s >= 1`` (default ``geomspace(1, 1e4, 9)``).
    objective : {"lambda_min", "beta", "trace", "feasibility"}, optional
        Which P to report (default ``"lambda_min"``, see the module docstring).

    Returns
    -------
    ThetaSweep

    Examples
    --------
    >>> plant = cb.linear_plant([[-1.0]], [[1.0]], [[1.0]])      # x' = -x + u, y = x
    >>> sweep = cb.lmi.theta_sweep(plant, 0.0, -1.0, 0.0, -1.0, [2.0], 0.1, scales=[1.0, 10.0])
    >>> sweep.theta.tolist(), sweep.feasible.tolist()
    ([[2.0], [20.0]], [True, True])
    >>> sweep.eig_P.shape                        # P is 2x2: (x, eps)
    (2, 2)
    """
    model, sign, K1, K2 = law_inputs(plant, K1, K2, convention)
    T1, T2 = analysis_matrices(model, T1, T2)
    alpha = as_positive("alpha", alpha)
    margin = as_positive("margin", margin)
    if objective not in OBJECTIVES:
        raise ValueError(f"objective must be one of {OBJECTIVES}, got {objective!r}")
    lo = theta_floor(model, theta_min, "theta_min")
    scales = np.geomspace(1.0, 1e4, 9) if scales is None else np.asarray(scales, dtype=float)
    bad = scales.ndim != 1 or scales.size == 0
    if bad or not np.all(np.isfinite(scales)) or np.any(scales < 1):
        raise ValueError(f"scales must be a non-empty vector of finite values >= 1, got {scales!r}")
    N = model.n + model.v
    thetas = scales[:, None] * lo[None, :]
    feasible, status, beta, eig_P, slack, reached = [], [], [], [], [], []
    for th in thetas:
        cert = _solve(model, K1, K2, T1, T2, th[None, :], alpha, sign, convention,
                      structure="full", objective=objective, margin=margin, bound=None,
                      search=False, solver=solver, fallback=fallback,
                      solver_options=solver_options)
        feasible.append(cert.feasible)
        status.append(cert.status)
        beta.append(cert.beta if cert.feasible else np.nan)
        eig_P.append(cert.eig_P if cert.feasible else np.full(N, np.nan))
        slack.append(np.nan if cert.slack is None else cert.slack)
        reached.append(cert.objective)
    return ThetaSweep(scales, thetas, np.array(feasible), tuple(status), np.array(beta),
                      np.array(eig_P), np.array(slack), objective, tuple(reached))
