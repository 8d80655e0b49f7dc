"""Tests of ctrlbounds.lmi, part 1: LMI_Th02 (Theorems 2, 4), solvers, statuses, T helper.

- LMI_Th02 against its closed form (ERRATA.md 6) on a grid of (K, alpha),
  both sides of alpha = K;
- the status mapping: infeasible, undecided and failed solves are answers,
  never feasible; the frozen Certificate;
- solver selection: unknown names, non-SDP solvers, solvers not installed;
- the zero-dynamics gain T of Theorem 2 (ERRATA.md 5, 7) on a
  minimum-phase, a non-minimum-phase and a relative-degree-2 plant.
"""

import dataclasses
import math

import numpy as np
import pytest

from ctrlbounds import lmi
from ctrlbounds.models.plant import PlantModel
from ctrlbounds.lmi.sdp import solve as lmi_solve

# ---------------------------------------------------------------- LMI_Th02

K_VALUES = [0.5, 1.0, 3.0]
RATIOS = [0.1, 0.5, 0.9, 0.99, 1.0, 1.5]


@pytest.mark.parametrize("K", K_VALUES)
@pytest.mark.parametrize("ratio", RATIOS)
def test_theorem2_matches_closed_form(K, ratio):
    alpha = ratio * K
    cert = lmi.theorem2(K, alpha)
    expected = lmi.theorem2_beta_min(K, alpha, margin=cert.margin)
    if ratio < 1:
        assert cert.feasible and cert.status == "feasible"
        # exactly the margin-adjusted closed form, and the paper's 1/(4 (K - alpha))
        np.testing.assert_allclose(cert.beta, expected, rtol=1e-6)
        np.testing.assert_allclose(cert.beta, 1 / (4 * (K - alpha)), rtol=1e-3)
        # the slack is recomputed in numpy and equals -max eig of LMI_Th02
        M = np.array([[alpha - K, 0.5], [0.5, -cert.beta]])
        np.testing.assert_allclose(cert.slack, -np.linalg.eigvalsh(M)[-1], rtol=1e-9)
        assert 0 < cert.slack < 2 * cert.margin
    else:
        assert math.isinf(expected)
        assert not cert.feasible
        assert cert.status == "infeasible" and cert.solver is None   # necessary condition
        assert cert.beta is None and cert.slack is None


@pytest.mark.parametrize("K", K_VALUES)
@pytest.mark.parametrize("ratio", [1.05, 1.5, 3.0])
def test_theorem2_solver_proves_infeasibility(K, ratio):
    """Without the precheck, the solver itself decides the infeasible side."""
    cert = lmi.theorem2(K, ratio * K, precheck=False)
    assert not cert.feasible
    assert cert.status == "infeasible" and cert.solver == "CLARABEL"
    assert cert.solver_status == "infeasible"


@pytest.mark.parametrize("factor, feasible", [(1.01, True), (0.99, False)])
def test_theorem2_given_beta(factor, feasible):
    beta = factor * 1 / (4 * (2.0 - 1.0))
    cert = lmi.theorem2(2.0, 1.0, beta=beta)
    assert cert.feasible is feasible
    if feasible:
        assert cert.beta == beta and cert.objective == "given beta"


def test_theorem2_closed_form_values():
    assert lmi.theorem2_beta_min(1.0, 0.5) == 0.5
    assert lmi.theorem2_beta_min(1.0, 1.0) == math.inf
    assert lmi.theorem2_beta_min(1.0, 2.0) == math.inf
    np.testing.assert_allclose(lmi.theorem2_beta_min(1.0, 0.5, margin=0.1), 0.1 + 1 / 1.6)


def test_theorem2_eps_bound():
    cert = lmi.theorem2(3.0, 1.5)                     # alpha = K/2: sqrt(beta/alpha) = 1/K
    np.testing.assert_allclose(lmi.theorem2_eps_bound(cert, phi_sup=6.0), 2.0, rtol=1e-4)
    assert lmi.theorem2_eps_bound(cert, phi_sup=6.0, eps0=-5.0) == 5.0
    with pytest.raises(ValueError, match="not feasible"):
        lmi.theorem2_eps_bound(lmi.theorem2(1.0, 2.0), phi_sup=1.0)
    with pytest.raises(TypeError, match="LMI_Th02"):
        lmi.theorem2_eps_bound("cert", phi_sup=1.0)
    with pytest.raises(ValueError, match="phi_sup must be >= 0"):
        lmi.theorem2_eps_bound(cert, phi_sup=-1.0)


@pytest.mark.parametrize(
    "args, kwargs, exc, match",
    [
        ((0.0, 0.5), {}, ValueError, "^K must be > 0, got K=0.0"),
        ((-1.0, 0.5), {}, ValueError, "^K must be > 0"),
        ((1.0, 0.0), {}, ValueError, "^alpha must be > 0, got alpha=0.0"),
        ((1.0, -0.1), {}, ValueError, "^alpha must be > 0"),
        ((np.nan, 0.5), {}, ValueError, "^K must be finite"),
        ((1.0, np.inf), {}, ValueError, "^alpha must be finite"),
        (("1", 0.5), {}, TypeError, "^K must be a real number"),
        ((1.0, 0.5), {"beta": 0.0}, ValueError, "^beta must be > 0"),
        ((1.0, 0.5), {"margin": 0.0}, ValueError, "^margin must be > 0"),
        ((1.0, 0.5), {"solver": "NOPE"}, ValueError, "^unknown solver='NOPE'"),
        ((1.0, 0.5), {"solver": "OSQP"}, ValueError, "cannot solve semidefinite programs"),
        ((1.0, 0.5), {"fallback": "GLPK"}, ValueError, "^fallback='GLPK' cannot solve"),
        ((1.0, 0.5), {"solver": 3}, TypeError, "^solver must be a solver name"),
        ((1.0, 0.5), {"gamma": 1}, TypeError, r"^theorem2\(\) got an unexpected keyword argument 'gamma'"),
    ],
)
def test_theorem2_bad_input(args, kwargs, exc, match):
    with pytest.raises(exc, match=match):
        lmi.theorem2(*args, **kwargs)


def test_solver_names_case_insensitive_and_selectable():
    assert lmi.check_solver("clarabel") == "CLARABEL"
    cert = lmi.theorem2(1.0, 0.5, solver="scs", fallback=None)
    assert cert.solver == "SCS" and cert.feasible
    np.testing.assert_allclose(cert.beta, 0.5, rtol=1e-3)
    assert {"CLARABEL", "SCS"} <= set(lmi.sdp_solvers())


def test_solver_not_installed(monkeypatch):
    import cvxpy as cp

    monkeypatch.setattr(cp, "installed_solvers", lambda: ["CLARABEL"])
    with pytest.raises(lmi.SolverUnavailableError, match="^solver='SCS' is not installed"):
        lmi.theorem2(1.0, 0.5, solver="SCS")
    with pytest.raises(ImportError, match="^fallback='SCS' is not installed"):
        lmi.theorem2(1.0, 0.5, fallback="SCS")
    with pytest.raises(lmi.SolverUnavailableError, match="^solver='MOSEK' is not installed"):
        lmi.theorem2(1.0, 0.5, solver="MOSEK")


# ---------------------------------------------------------------- statuses


@pytest.mark.parametrize(
    "raw, mapped",
    [
        ("optimal", "feasible"),
        ("optimal_inaccurate", "inaccurate"),
        ("infeasible", "infeasible"),
        ("infeasible_inaccurate", "inaccurate"),
        ("unbounded", "unbounded"),
        ("unbounded_inaccurate", "inaccurate"),
        ("infeasible_or_unbounded", "infeasible"),
        ("user_limit", "solver_error"),
        ("solver_error", "solver_error"),
        ("something new", "solver_error"),
        (None, "solver_error"),
    ],
)
def test_status_mapping(raw, mapped):
    assert lmi.map_status(raw) == mapped
    assert mapped in lmi.STATUSES


def test_undecided_solve_is_reported_not_feasible():
    cert = lmi.theorem2(1.0, 0.5, solver_options={"max_iter": 1}, fallback=None)
    assert not cert.feasible
    assert cert.status == "solver_error" and cert.solver_status == "user_limit"
    assert "user_limit" in cert.message


def test_fallback_used_when_first_solver_fails(monkeypatch):
    calls = []
    original = lmi_solve._solve_once

    def flaky(problem, solver, options):
        calls.append(solver)
        if solver == "CLARABEL":
            return lmi_solve.SolveOutcome("solver_error", "solver_error", solver, "broken")
        return original(problem, solver, options)

    monkeypatch.setattr(lmi_solve, "_solve_once", flaky)
    cert = lmi.theorem2(1.0, 0.5)
    assert calls == ["CLARABEL", "SCS"]
    assert cert.feasible and cert.solver == "SCS"
    assert "fell back to SCS" in cert.message


def test_check_failed_when_solution_violates(monkeypatch):
    """A solver that claims optimal with a bad beta is caught by the numpy check."""
    original = lmi_solve._solve_once

    def liar(problem, solver, options):
        out = original(problem, solver, options)
        for var in problem.variables():
            var.value = np.asarray(0.01)               # beta far below 1/(4 (K - alpha))
        return out

    monkeypatch.setattr(lmi_solve, "_solve_once", liar)
    cert = lmi.theorem2(1.0, 0.5)
    assert not cert.feasible and cert.status == "check_failed"
    assert cert.slack < 0 and "numpy check failed" in cert.message


def test_check_solution_rejects_nonfinite_and_indefinite():
    ok, slack, _, reason = lmi_solve.check_solution([np.array([[np.nan]])], np.eye(1))
    assert not ok and slack is None and "non-finite" in reason
    ok, slack, _, reason = lmi_solve.check_solution([-np.eye(2)], np.diag([1.0, -1.0]))
    assert not ok and "not positive definite" in reason
    ok, slack, max_eigs, reason = lmi_solve.check_solution([-2 * np.eye(2)], 3 * np.eye(2))
    assert ok and slack == 2.0 and reason == ""


def test_certificate_is_frozen_and_consistent():
    cert = lmi.theorem2(1.0, 0.5)
    with pytest.raises(dataclasses.FrozenInstanceError):
        cert.beta = 1.0
    with pytest.raises(ValueError, match="read-only"):
        cert.P[0, 0] = 2.0
    with pytest.raises(ValueError, match="cannot be feasible"):
        lmi.Certificate(True, "infeasible", alpha=1.0)
    with pytest.raises(ValueError, match="status must be one of"):
        lmi.Certificate(False, "maybe", alpha=1.0)
    assert "LMI_Th02: feasible" in cert.summary()


# ---------------------------------------------------------------- zero dynamics

EX5 = dict(A=[[0, 1], [1, 2]], B=[[0], [1]], L=[[1, 2]], D=[[1], [1]])   # eq. (2_10)


def test_zero_dynamics_example5_minimum_phase():
    zd = lmi.zero_dynamics_gain(PlantModel(**EX5))
    assert zd.exists
    np.testing.assert_allclose(zd.zeros, [-0.5])
    # constructed T = B (LB)^-1: spectrum {-1} U zeros
    np.testing.assert_allclose(np.sort(zd.eigenvalues.real), [-1.0, -0.5], atol=1e-12)
    A0 = (np.eye(2) - np.array([[0], [1]]) @ np.array([[1, 2]]) / 2) @ np.array(EX5["A"])
    np.testing.assert_allclose(zd.matrix, A0 - zd.T @ np.array([[1, 2]]))


@pytest.mark.parametrize(
    "T",
    [(1.0, 1.0), (0.1, 0.01), (-0.4, 0.3), (1.0, -0.3), (-1.0, 0.1), (0.0, -0.3), (2.0, -1.2)],
)
def test_zero_dynamics_example5_exact_condition(T):
    """ERRATA.md 7: Hurwitz iff T1/2 + T2 > 0 and T1 + 2 T2 > -1/2."""
    zd = lmi.zero_dynamics_gain(PlantModel(**EX5), T=[[T[0]], [T[1]]])
    exact = T[0] / 2 + T[1] > 0 and T[0] + 2 * T[1] > -0.5
    assert zd.exists is exact
    if not exact:
        assert "another exists" in zd.reason


def test_zero_dynamics_non_minimum_phase():
    # L (sI - A)^-1 B = (1 - s) / (s^2 - 2 s - 1): a zero at s = +1
    plant = PlantModel(A=[[0, 1], [1, 2]], B=[[0], [1]], L=[[1, -1]], D=None)
    zd = lmi.zero_dynamics_gain(plant)
    assert not zd.exists and zd.T is None
    np.testing.assert_allclose(zd.zeros, [1.0])
    assert "non-minimum-phase" in zd.reason and "unobservable" in zd.reason
    # no T helps, e.g. a large one
    zd = lmi.zero_dynamics_gain(plant, T=[[50.0], [-20.0]])
    assert not zd.exists and "no T can make it so" in zd.reason
    assert np.max(zd.eigenvalues.real) >= 1.0 - 1e-9


def test_zero_dynamics_mimo_spectrum():
    rng = np.random.default_rng(3)
    A = rng.normal(size=(4, 4))
    B = rng.normal(size=(4, 2))
    L = rng.normal(size=(2, 4))
    zd = lmi.zero_dynamics_gain(PlantModel(A, B, L, None), rate=2.5)
    A0 = (np.eye(4) - B @ np.linalg.inv(L @ B) @ L) @ A
    # the zeros are the eigenvalues of A0 other than the v zeros it has on range(B) part
    eig_A0 = np.linalg.eigvals(A0)
    assert np.sum(np.abs(eig_A0) < 1e-9) >= 2
    expected = np.sort_complex(np.concatenate([[-2.5, -2.5], zd.zeros]))
    if zd.exists:
        np.testing.assert_allclose(np.sort_complex(zd.eigenvalues), expected, atol=1e-8)
    else:
        assert np.any(zd.zeros.real >= 0)


def test_zero_dynamics_relative_degree_two_and_bad_input():
    plant = PlantModel(A=[[0, 1], [0, 0]], B=[[0], [1]], L=[[1, 0]], D=None)   # LB = 0
    zd = lmi.zero_dynamics_gain(plant)
    assert not zd.exists and "singular" in zd.reason and "Theorem 4" in zd.reason
    square = PlantModel(A=np.eye(3), B=np.ones((3, 2)), L=[[1, 0, 0]], D=None)
    with pytest.raises(ValueError, match="square LB: the plant has m=2 inputs and v=1"):
        lmi.zero_dynamics_gain(square)
    with pytest.raises(ValueError, match="^T must have shape 2x1"):
        lmi.zero_dynamics_gain(PlantModel(**EX5), T=[[1.0, 2.0, 3.0]])
    with pytest.raises(ValueError, match="^rate must be > 0"):
        lmi.zero_dynamics_gain(PlantModel(**EX5), rate=0)
    with pytest.raises(TypeError, match="PlantModel"):
        lmi.zero_dynamics_gain(np.eye(2))
    with pytest.raises(TypeError, match="unexpected keyword"):
        lmi.zero_dynamics_gain(PlantModel(**EX5), Q=1)


def test_plant_with_model_attribute_is_accepted():
    class Wrapped:
        model = PlantModel(**EX5)

    assert lmi.zero_dynamics_gain(Wrapped()).exists
