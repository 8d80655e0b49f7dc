"""Certificates over boxes of plants (cb.lmi.certify_box, largest_certified_box).

Known answers: a zero dynamics ``x1' = p x1`` (Theorem 2: covered iff p < 0),
a scalar plant ``x' = a x + u`` whose common-P boundary is computed
independently with the Shorten-Narendra criterion for 2x2 matrices, boxes
that contain an unstable plant; affinity detection naming the parameter and
the entry; the exact vertex reductions.
"""

import numpy as np
import pytest

import ctrlbounds as cb
from ctrlbounds import lmi

# A corridor far from zero, as the common brief asks.
PHI = cb.eps_transform(cb.Corridor(19.0, 20.5), "logistic")


def zero_dynamics_build(p):
    """x1' = p x1 + x2, x2' = u, y = x2: zero dynamics x1' = p x1 (Theorem 2, designed per case)."""
    A, B, L = [[p["p"], 1.0], [0.0, -0.5]], [[0.0], [1.0]], [[0.0, 1.0]]
    return cb.closed_loop(cb.linear_plant(A, B, L), PHI, cb.state_feedback(A, B, L, 2.0)), [0.0, 19.5]


@pytest.mark.parametrize("low, high, nominal, exact", [
    (-1.0, 1.0, -1.0, 0.5),      # p < 0 iff s < 1/2
    (-2.0, -0.5, -1.0, 1.0),     # the whole box is minimum phase
])
def test_zero_dynamics_margin_is_exact(low, high, nominal, exact):
    resolution = 1 / 32
    s, box, cert = lmi.largest_certified_box(zero_dynamics_build, {"p": (low, high)},
                                             {"p": nominal}, resolution=resolution)
    assert cert.feasible and cert.theorem == "LMI_Th02"
    if exact == 1.0:
        assert s == 1.0 and box == {"p": (low, high)}
    else:
        assert exact - resolution <= s < exact
        assert box["p"][1] < 0 <= nominal + (s + resolution) * (high - nominal) + 1e-12
    # K = 2, alpha = K/2: beta = 1/(4 (K - alpha)) (ERRATA.md 6), with the margin.
    np.testing.assert_allclose(cert.beta, lmi.theorem2_beta_min(2.0, 1.0), rtol=1e-3)


@pytest.mark.parametrize("high, certified", [(-0.01, True), (0.01, False), (-1e-4, True)])
def test_zero_dynamics_box_either_side_of_the_margin(high, certified):
    cert = lmi.certify_box(zero_dynamics_build, {"p": (-3.0, high)})
    assert cert.feasible is certified


def test_box_with_a_non_minimum_phase_plant_is_not_certified():
    cert = lmi.certify_box(zero_dynamics_build, {"p": (-1.0, 0.25)})
    assert not cert.feasible and cert.status == "infeasible"
    assert "no common Lyapunov Q" in cert.message
    np.testing.assert_allclose(np.sort(cert.vertices.ravel()), [-1.0, 0.25])


# -- Theorem 3 on x' = a x + u, y = x, u = -2 eps, T1 = 1, T2 = 0, theta = 1 ---------------
TH, ALPHA = 1.0, 0.1


def scalar_build(p):
    plant = cb.linear_plant([[p["a"]]], [[1.0]], [[1.0]], D=[[1.0]])
    return cb.closed_loop(plant, PHI, cb.output_feedback([[0.0]], [[-2.0]])), [19.5]


def shifted_Ae(a):
    """A_e of (5_4), sign (2_8), plus alpha/2 I: (5_Th2) with k = 0 needs a common P for these."""
    return np.array([[a - 1.0, -2.0], [TH * a, -2.0 * TH]]) + ALPHA / 2 * np.eye(2)


def _hurwitz(M):
    return np.linalg.eigvals(M).real.max() < 0


def _common_lyapunov_2x2(A1, A2):
    """Shorten & Narendra (1999): two Hurwitz 2x2 matrices have a common quadratic
    Lyapunov function iff A1 + t (A2 - A1) and A1 + t (A2^-1 - A1) are Hurwitz on [0, 1]."""
    if not (_hurwitz(A1) and _hurwitz(A2)):
        return False
    inv = np.linalg.inv(A2)
    return all(_hurwitz((1 - t) * A1 + t * A2) and _hurwitz((1 - t) * A1 + t * inv)
               for t in np.linspace(0.0, 1.0, 801))


def _exact_scale(lo, nominal, hi, steps=12):
    a, b = 0.0, 1.0
    for _ in range(steps):
        m = 0.5 * (a + b)
        ok = _common_lyapunov_2x2(shifted_Ae(nominal + m * (lo - nominal)),
                                  shifted_Ae(nominal + m * (hi - nominal)))
        a, b = (m, b) if ok else (a, m)
    return a


def test_scalar_interval_plant_matches_the_exact_common_lyapunov_boundary():
    lo, nominal, hi = -4.0, -4.0, 6.0
    resolution = 1 / 128
    exact = _exact_scale(lo, nominal, hi)
    s, box, cert = lmi.largest_certified_box(scalar_build, {"a": (lo, hi)}, {"a": nominal},
                                             T1=[[1.0]], T2=[[0.0]], theta=[TH], alpha=ALPHA,
                                             resolution=resolution)
    assert cert.feasible
    assert exact - resolution <= s <= exact + resolution
    # The certificate holds at the vertices it names, checked here with theorem3_max_eig.
    for a in box["a"]:
        plant = cb.linear_plant([[a]], [[1.0]], [[1.0]], D=[[1.0]])
        assert lmi.theorem3_max_eig(cert, plant, [[0.0]], [[-2.0]], [TH])[0] < 0


def test_a_box_containing_an_unstable_plant_is_not_certified():
    # a = 5: trace A_e = a - 3 > 0 at theta = 1, unstable.
    cert = lmi.certify_box(scalar_build, {"a": (-2.0, 5.0)}, T1=[[1.0]], T2=[[0.0]],
                           theta=[TH], alpha=ALPHA)
    assert not cert.feasible and cert.status == "infeasible"
    assert "plant 1 of 2" in cert.message and "proved infeasible without a solver" in cert.message
    searched = lmi.certify_box(scalar_build, {"a": (-2.0, 5.0)}, theta=[TH], alpha=ALPHA)
    assert searched.feasible  # with T searched, the same box is certified (T moves A_e)
    assert searched.blocks == 2 and searched.parameters == ("a",)


# -- affinity ------------------------------------------------------------------------------
def nonlinear_build(p):
    """A plant of (5_1) with tanh, parameters in A (a), B (b), G (g1, g2) and an unused one."""
    A = [[p["a"], 1.0], [0.0, -1.0]]
    G = [[0.0], [p.get("g1", 0.5)]] if "g2" not in p else [[p["g1"]], [p["g2"]]]
    plant = cb.sector_plant(A, [[0.0], [p.get("b", 1.0)]], [[1.0, 1.0]], D=[[1.0], [0.0]], G=G,
                            nonlinearity=lambda x, t: np.tanh(x[:1]))
    return cb.closed_loop(plant, PHI, cb.output_feedback([[0.0]], [[-1.0]])), [19.5, 0.0]


@pytest.mark.parametrize("make, parameter, entry", [
    (lambda p: {"a": -p["q"] ** 2}, "q", "A[0, 0]"),
    (lambda p: {"a": -1.0, "b": np.exp(p["q"])}, "q", "B[1, 0]"),
    (lambda p: {"a": -1.0, "g1": 1.0 / p["q"]}, "q", "G[1, 0]"),
])
def test_affinity_detection_names_parameter_and_entry(make, parameter, entry):
    def build(p):
        return nonlinear_build(make(p))

    with pytest.raises(ValueError, match=rf"not affine in parameter '{parameter}': entry "
                                         rf"{entry[0]}\[{entry[2]}, {entry[5]}\]"):
        lmi.check_affinity(build, {"q": (1.0, 2.0)})
    with pytest.raises(ValueError, match="not affine"):
        lmi.certify_box(build, {"q": (1.0, 2.0)}, theta=[1.0])


def test_affinity_reports_what_each_parameter_enters():
    def build(p):
        return nonlinear_build({"a": p["a"], "b": p["b"], "g1": p["g1"]})

    enters = lmi.check_affinity(build, {"a": (-2.0, -1.0), "b": (1.0, 2.0),
                                        "g1": (-1.0, 1.0), "unused": (0.0, 1.0)})
    assert enters == {"a": ("A",), "b": ("B",), "g1": ("G",), "unused": ()}


def test_reductions_are_exact_and_fewer_blocks():
    def build(p):
        return nonlinear_build({"a": p["a"], "g1": p["g1"]})

    space = {"a": (-3.0, -2.0), "g1": (-0.5, 0.5), "unused": (0.0, 1.0)}
    reduced = lmi.certify_box(build, space, theta=[[1.0], [2.0]], alpha=0.01)
    full = lmi.certify_box(build, space, theta=[[1.0], [2.0]], alpha=0.01, reduce=False)
    assert reduced.feasible and full.feasible
    assert reduced.blocks == 2 * 2 and full.blocks == 8 * 2
    assert "dropped (no matrix depends on them): unused" in reduced.message
    assert "g1 enter only G" in reduced.message
    # The reduced certificate holds at every vertex of the full box (numpy).
    for a in (-3.0, -2.0):
        for g in (-0.5, 0.5):
            plant = build({"a": a, "g1": g})[0].spec.model
            eig = lmi.theorem3_max_eig(reduced, plant, [[0.0]], [[-1.0]], [[1.0], [2.0]])
            assert np.all(eig < 0)


def test_no_dominant_vertex_keeps_all_of_them():
    def build(p):
        return nonlinear_build({"a": -3.0, "g1": p["g1"], "g2": p["g2"]})

    cert = lmi.certify_box(build, {"g1": (-0.3, 0.3), "g2": (-0.3, 0.3)}, theta=[1.0],
                           alpha=0.01)
    assert "no vertex dominates" in cert.message and cert.blocks == 4


# -- Theorem 4 and bad input ---------------------------------------------------------------
A7 = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [-1.0, -3.0, -3.0]])
B7, L7 = np.array([[0.0], [0.0], [1.0]]), np.array([[1.0, 0.0, 0.0]])


def _ctrl7():
    import control as ct

    return cb.relative_degree_feedback(ct.ss(A7, B7, L7, 0), 3.0, 0.01, 0.1)


def test_theorem4_box_over_the_unknown_D_and_refused_over_A():
    ctrl = _ctrl7()
    phi = cb.eps_transform(cb.Corridor(1.8, 2.2), "logistic")

    def build(p):
        A = A7.copy()
        A[2, 0] = p.get("r1", -1.0)
        plant = cb.linear_plant(A, B7, L7, D=[[p.get("d", 1.0)], [1.0], [1.0]])
        return cb.closed_loop(plant, phi, ctrl), [2.0, 0.0, 0.0]

    cert = lmi.certify_box(build, {"d": (-2.0, 2.0)}, K=3.0)
    assert cert.feasible and "mu < mu_0" in cert.message
    np.testing.assert_allclose(cert.beta, lmi.theorem2_beta_min(3.0, 1.5), rtol=1e-3)
    with pytest.raises(ValueError, match="only D"):
        lmi.certify_box(build, {"r1": (-1.5, -0.5)}, K=3.0)
    with pytest.raises(ValueError, match="needs K="):
        lmi.certify_box(build, {"d": (-2.0, 2.0)})


def test_bad_input():
    space = {"p": (-1.0, -0.5)}
    with pytest.raises(ValueError, match=r"nominal\['p'\] = 0.5 is outside the box"):
        lmi.largest_certified_box(zero_dynamics_build, space, {"p": 0.5})
    with pytest.raises(ValueError, match="missing"):
        lmi.largest_certified_box(zero_dynamics_build, space, {})
    with pytest.raises(ValueError, match="space is empty"):
        lmi.certify_box(zero_dynamics_build, {})
    with pytest.raises(ValueError, match="Theorem 3 does not cover"):
        lmi.certify_box(zero_dynamics_build, space, theorem="Theorem 3")
    with pytest.raises(TypeError, match="unexpected keyword"):
        lmi.certify_box(zero_dynamics_build, space, gamma=2.0)
    with pytest.raises(TypeError, match="unexpected keyword"):
        lmi.largest_certified_box(zero_dynamics_build, space, {"p": -1.0}, beta=2.0)

    def mismatched(p):  # the state feedback designed on p = -1, not on the case's plant
        A, B, L = [[p["p"], 1.0], [0.0, p["p"]]], [[0.0], [1.0]], [[0.0, 1.0]]
        ctrl = cb.state_feedback([[-1.0, 1.0], [0.0, -1.0]], B, L, 2.0)
        return cb.closed_loop(cb.linear_plant(A, B, L), PHI, ctrl), [0.0, 19.5]

    with pytest.raises(ValueError, match="designed on another plant"):
        lmi.certify_box(mismatched, space)

    def moving_output(p):
        plant = cb.linear_plant([[-1.0]], [[1.0]], [[p["c"]]])
        return cb.closed_loop(plant, PHI, cb.output_feedback([[0.0]], [[-1.0]])), [19.5]

    with pytest.raises(ValueError, match="L must be the same for the whole box"):
        lmi.certify_box(moving_output, {"c": (1.0, 2.0)}, theta=[1.0])
