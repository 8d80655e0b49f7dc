"""Tests of ctrlbounds.lmi, part 2: (5_Th2) of Theorem 3, boxes, sub-corridors.

Answers known by construction:

- a plant for which ``A_e`` of (5_4) is block-triangular (``T2 = a + L B K1``
  cancels its (2,1) block): with ``G = 0``, (5_Th2) is feasible iff
  ``max Re eig(A_e) < -alpha/2`` (take P large and beta larger), so the
  threshold in alpha is known exactly; with a Hurwitz and with an unstable
  block;
- the same plant with a nonlinearity entering one state: feasible iff the
  H-infinity norm ``C g / (2 - alpha/2)`` is below 1 (bounded real lemma);
- the vertex argument: a P certified on the vertices holds inside the box,
  and fails far outside it (no common P on the unbounded polytope);
- Example 6 of the paper: the A_e eigenvalues of ERRATA.md 9, the ERRATA.md 8
  shape of T1.
"""

import numpy as np
import pytest

import ctrlbounds as cb
from ctrlbounds import lmi
from ctrlbounds.models.plant import PlantModel

# ------------------------------------------------------------------ plants

# x' = A x + B u + D f, y = x1.  L A = -L, so with K1 = 0 and T2 = -1 under the
# (2_8) convention, L A + L B K1 L - T2 L = 0: A_e = [[A - T1 L, B K2], [0, theta L B K2]].
TRI = dict(A=[[-1.0, 0.0], [1.0, -2.0]], B=[[1.0], [0.0]], L=[[1.0, 0.0]], D=[[0.5], [0.5]])
K1, K2, T2 = [[0.0]], [[-1.0]], [[-1.0]]


def tri_plant(g=None):
    if g is None:
        return PlantModel(**TRI)
    return PlantModel(**TRI, G=[[0.0], [g]], nonlinearity=lambda x, t: np.sin(x[:1]), sector=1.0)


def T1_for(t1):
    return [[t1], [0.0]]


# Example 6 of the paper (section 5), T1 transposed (ERRATA.md 8)
EX6 = dict(
    A=[[0, 1, 0], [0, 0, 1], [0.1, -2, -3]],
    B=[[1, 2], [1, 1], [1, 2]],
    L=[[2, 1, 1], [1, 2, 1]],
    D=[[1], [1], [1]],
    G=[[0, 0, 0], [0, 0, 0], [0.1, 0.1, 0.1]],
)
EX6_K1 = 0.01 * np.array([[0, 0], [-1, -1]])
EX6_K2 = np.array([[1.5, -1.75], [-1, 1]])
EX6_T1 = np.array([[1, 2, 1], [1, 2, 1]]).T
EX6_T2 = np.array([[1, 2], [1, 2]])
EX6_THETA_MIN = np.array([4 / 2.2, 4 / (2 * (np.sqrt(13) + 0.01) - 3.9)])   # 4 / max width


def ex6_plant():
    return PlantModel(**EX6, nonlinearity=lambda x, t: np.sin(x), sector=1.0)


# ------------------------------------------------------------------ (5_4)


def test_extended_matrices_triangular_and_shapes():
    ext = lmi.extended_matrices(tri_plant(), K1, K2, T1_for(0.0), T2, [3.0])
    np.testing.assert_allclose(ext.A_e, [[-1, 0, -1], [1, -2, 0], [0, 0, -3]])
    assert ext.G_e.shape == (3, 0) and ext.D_e.shape == (3, 1 + 2 * 1)   # l + 2v (ERRATA 13)
    # D_e = [[D, 0, T1], [theta L D, -theta, theta T2]] under (2_8)
    np.testing.assert_allclose(ext.D_e, [[0.5, 0, 0], [0.5, 0, 0], [1.5, -3, -3]])
    np.testing.assert_allclose(ext.E, [[1, 0, 0], [0, 1, 0]])
    with pytest.raises(ValueError, match="read-only"):
        ext.A_e[0, 0] = 0.0


def test_extended_matrices_conventions_flip_sign_of_T():
    a = lmi.extended_matrices(tri_plant(), K1, K2, T1_for(0.3), T2, [2.0], convention="(2_8)")
    b = lmi.extended_matrices(tri_plant(), K1, K2, T1_for(-0.3), -np.array(T2), [2.0],
                              convention="(5_3)")
    np.testing.assert_allclose(a.A_e, b.A_e)
    np.testing.assert_allclose(a.D_e, b.D_e)


def test_example6_A_e_eigenvalues_of_errata_9():
    """Recomputed by hand here from (5_3)/(5_4), independently of the package."""
    pm = ex6_plant()
    A, B, L = np.array(EX6["A"], float), np.array(EX6["B"], float), np.array(EX6["L"], float)
    Th = np.diag(EX6_THETA_MIN)
    by_hand = np.block([
        [A + B @ EX6_K1 @ L + EX6_T1 @ L, B @ EX6_K2],
        [Th @ (L @ A + L @ B @ EX6_K1 @ L + EX6_T2 @ L), Th @ L @ B @ EX6_K2],
    ])
    ext = lmi.extended_matrices(pm, EX6_K1, EX6_K2, EX6_T1, EX6_T2, EX6_THETA_MIN,
                                convention="(5_3)")
    np.testing.assert_allclose(ext.A_e, by_hand)
    assert 10.2 < ext.eigenvalues.real.max() < 10.3                  # "+10" (the issue)
    zero = lmi.extended_matrices(pm, EX6_K1, EX6_K2, np.zeros((3, 2)), np.zeros((2, 2)),
                                 EX6_THETA_MIN)
    assert np.sum(np.abs(zero.eigenvalues) < 1e-9) == 2              # v zero eigenvalues
    assert np.linalg.matrix_rank(zero.A_e) == 3                      # rows 4-5 = Theta L rows 1-3
    paper = lmi.extended_matrices(pm, EX6_K1, EX6_K2, EX6_T1, EX6_T2, EX6_THETA_MIN)
    assert -0.07 < paper.eigenvalues.real.max() < -0.05              # (2_8): Hurwitz


def test_example6_T1_as_printed_is_rejected_with_errata_hint():
    match = r"^T1 must have shape 3x2 \(n x v\), got shape 2x3.*ERRATA.md 8"
    with pytest.raises(ValueError, match=match):
        lmi.theorem3(ex6_plant(), EX6_K1, EX6_K2, EX6_T1.T, EX6_T2, EX6_THETA_MIN, 0.01)


# ------------------------------------------------------------------ known answers


@pytest.mark.parametrize(
    "t1, alpha, feasible",
    [
        (0.0, 0.5, True),     # eig {-1, -2, -theta}: threshold alpha < 2
        (0.0, 1.9, True),
        (0.0, 2.1, False),
        (1.0, 2.1, True),     # eig(A - T1 L) = {-2, -2}: threshold alpha < 4
        (1.0, 3.9, True),
        (1.0, 4.2, False),
        (-2.0, 0.5, False),   # eig +1: unstable block
    ],
)
def test_theorem3_block_triangular_threshold(t1, alpha, feasible):
    theta = [5.0]
    ext = lmi.extended_matrices(tri_plant(), K1, K2, T1_for(t1), T2, theta)
    assert bool(ext.eigenvalues.real.max() < -alpha / 2) is feasible    # the construction
    cert = lmi.theorem3(tri_plant(), K1, K2, T1_for(t1), T2, theta, alpha, precheck=False)
    assert cert.feasible is feasible
    if feasible:
        assert cert.status == "feasible" and cert.slack > 0
        assert np.all(cert.max_eigs < 0) and np.all(cert.eig_P >= 1 - 1e-9)   # P >= I (k = 0)
        M = lmi.theorem3_matrix(cert.P, cert.beta, ext, alpha)
        np.testing.assert_allclose(np.linalg.eigvalsh(M)[-1], cert.max_eigs[0], rtol=1e-9)
    else:
        assert cert.status == "infeasible" and cert.solver == "CLARABEL"


def test_theorem3_precheck_proves_unstable_case_infeasible():
    cert = lmi.theorem3(tri_plant(), K1, K2, T1_for(-2.0), T2, [5.0], 0.5)
    assert cert.status == "infeasible" and cert.solver is None
    assert "A_e has the eigenvalue 1.0" in cert.message and not cert.feasible


@pytest.mark.parametrize("g, feasible", [(0.5, True), (1.4, True), (2.2, False), (4.0, False)])
def test_theorem3_sector_nonlinearity_bounded_real(g, feasible):
    """G_e = [0; g; 0], k = 1: feasible iff C g / (2 - alpha/2) < 1."""
    alpha = 0.5
    assert (g / (2 - alpha / 2) < 1) is feasible
    cert = lmi.theorem3(tri_plant(g), K1, K2, T1_for(0.0), T2, [3.0], alpha)
    assert cert.feasible is feasible
    assert cert.status == ("feasible" if feasible else "infeasible")


def test_theorem3_vertices_certify_the_box_and_not_beyond():
    pm = tri_plant(0.5)
    lo, hi = np.array([1.0]), np.array([20.0])
    cert = lmi.theorem3(pm, K1, K2, T1_for(0.0), T2, lmi.box_vertices(lo, hi), 0.5)
    assert cert.feasible and cert.theta.shape == (2, 1)
    inside = np.linspace(lo, hi, 25)
    assert np.all(lmi.theorem3_max_eig(cert, pm, K1, K2, inside) < 0)   # affine in theta
    # the dPhi/dt column of P D_e grows like theta: fails far outside (docs/certificates.md)
    assert lmi.theorem3_max_eig(cert, pm, K1, K2, [1e6])[0] > 0


def test_theorem3_common_P_is_harder_than_pointwise():
    """Example 6, paper's T: each point is feasible alone, the box [1, 4] theta_min is not."""
    pm = ex6_plant()
    for s in (1.0, 4.0):
        assert lmi.theorem3(pm, EX6_K1, EX6_K2, EX6_T1, EX6_T2, s * EX6_THETA_MIN, 0.01).feasible
    box = lmi.box_vertices(EX6_THETA_MIN, 4.0 * EX6_THETA_MIN)
    cert = lmi.theorem3(pm, EX6_K1, EX6_K2, EX6_T1, EX6_T2, box, 0.01, objective="feasibility")
    assert not cert.feasible and cert.status in ("infeasible", "inaccurate", "solver_error")
    small = lmi.box_vertices(EX6_THETA_MIN, 1.5 * EX6_THETA_MIN)
    assert lmi.theorem3(pm, EX6_K1, EX6_K2, EX6_T1, EX6_T2, small, 0.01,
                        objective="feasibility").feasible


def test_theorem3_example6_convention_5_3_is_infeasible():
    cert = lmi.theorem3(ex6_plant(), EX6_K1, EX6_K2, EX6_T1, EX6_T2, EX6_THETA_MIN, 0.01,
                        convention="(5_3)")
    assert cert.status == "infeasible" and "Re >= -alpha/2" in cert.message


@pytest.mark.parametrize("objective", ["beta", "trace", "lambda_min", "feasibility"])
def test_theorem3_objectives_all_certify(objective):
    cert = lmi.theorem3(tri_plant(0.5), K1, K2, T1_for(0.0), T2, [2.0], 0.5, objective=objective)
    assert cert.feasible
    assert cert.objective.startswith("min beta") or objective == "feasibility"


def test_theorem3_beta_is_near_minimal():
    pm = tri_plant(0.5)
    best = lmi.theorem3(pm, K1, K2, T1_for(0.0), T2, [2.0], 0.5)
    assert best.objective == "min beta (rtol 0.01)"
    below = lmi.theorem3(pm, K1, K2, T1_for(0.0), T2, [2.0], 0.5, objective="feasibility",
                         bound=0.95 * best.beta / 1.01)
    assert not below.feasible


# ------------------------------------------------------------------ T search


def test_search_T_fixes_the_zero_eigenvalues_of_T_equal_zero():
    pm = PlantModel(A=[[-1.0]], B=[[1.0]], L=[[1.0]], D=None)
    pts = [[2.0], [20.0]]
    zero = lmi.theorem3(pm, 0.0, -1.0, 0.0, 0.0, pts, 0.1)
    assert zero.status == "infeasible" and "eigenvalue 0.0" in zero.message
    found = lmi.search_T(pm, 0.0, -1.0, pts, 0.1)
    assert found.feasible and found.T1.shape == (1, 1) and found.T2.shape == (1, 1)
    again = lmi.theorem3(pm, 0.0, -1.0, found.T1, found.T2, pts, 0.1)
    assert again.feasible


def test_certified_region_paper_T_is_bounded_and_search_enlarges_it():
    pm = ex6_plant()
    paper = lmi.certified_region(pm, EX6_K1, EX6_K2, EX6_T1, EX6_T2, EX6_THETA_MIN, 0.01,
                                 scale_max=64.0, rtol=0.1, fallback=None)
    assert paper.feasible and not paper.capped
    assert 1.5 < paper.scale < 2.1                                   # docs: s = 1.81
    assert paper.first_infeasible > paper.scale
    np.testing.assert_allclose(paper.theta_max, paper.scale * EX6_THETA_MIN)
    assert paper.certificate.feasible and paper.certificate.theta.shape == (4, 2)
    found = lmi.certified_region(pm, EX6_K1, EX6_K2, None, None, EX6_THETA_MIN, 0.01,
                                 optimize_T=True, scale_max=64.0, rtol=0.1, fallback=None)
    assert found.feasible and found.capped and found.scale == 64.0
    again = lmi.theorem3(pm, EX6_K1, EX6_K2, found.T1, found.T2, found.vertices(), 0.01)
    assert again.feasible


def test_certified_region_empty_when_nothing_holds():
    region = lmi.certified_region(tri_plant(), K1, K2, T1_for(-2.0), T2, [1.0], 0.5)
    assert not region.feasible and region.theta_max is None and region.scale is None
    assert region.certificate.status == "infeasible"
    phi = cb.eps_transform(cb.Corridor(-1.0, 1.0), sigmoid="logistic")
    with pytest.raises(ValueError, match="nothing is certified"):
        region.sub_corridor(phi, [0.0, 1.0])


def test_certified_region_capped_and_its_sub_corridor():
    """Block-triangular plant: every box is certified; the search stops at scale_max."""
    phi = cb.eps_transform(cb.Corridor(-1.0, 1.0), sigmoid="logistic")    # theta(0) = 2
    region = lmi.certified_region(tri_plant(), K1, K2, T1_for(0.0), T2, [2.0], 0.5,
                                  scale_max=100.0)
    assert region.feasible and region.capped and region.first_infeasible is None
    np.testing.assert_allclose(region.theta_max, [200.0])
    sc = region.sub_corridor(phi, [0.0, 1.0])
    np.testing.assert_allclose(sc.n_upper, region.logistic_n(), rtol=1e-10)   # 2 acosh(10)
    np.testing.assert_allclose(region.logistic_n(), 2 * np.arccosh(10.0))


def test_certified_region_bad_input():
    with pytest.raises(ValueError, match="pass T1=None, T2=None"):
        lmi.certified_region(tri_plant(), K1, K2, T1_for(0.0), T2, [1.0], 0.5, optimize_T=True)
    with pytest.raises(ValueError, match="^theta_min must be finite and > 0"):
        lmi.certified_region(tri_plant(), K1, K2, T1_for(0.0), T2, [0.0], 0.5)
    with pytest.raises(ValueError, match="^growth must be > 1"):
        lmi.certified_region(tri_plant(), K1, K2, T1_for(0.0), T2, [1.0], 0.5, growth=1.0)
    with pytest.raises(TypeError, match="unexpected keyword"):
        lmi.certified_region(tri_plant(), K1, K2, T1_for(0.0), T2, [1.0], 0.5, tol=1)


def test_box_vertices():
    np.testing.assert_allclose(lmi.box_vertices([1, 2], [3, 2]), [[1, 2], [3, 2]])
    with pytest.raises(ValueError, match="need 0 < theta_min <= theta_max"):
        lmi.box_vertices([2.0], [1.0])
    with pytest.raises(ValueError, match="must be finite"):
        lmi.box_vertices([1.0], [np.inf])


# ------------------------------------------------------------------ bad input


@pytest.mark.parametrize(
    "change, exc, match",
    [
        (dict(K1=[[0.0, 1.0]]), ValueError, "^K1 must have shape 1x1, got shape 1x2"),
        (dict(K2=[[np.nan]]), ValueError, "^K2 must be finite"),
        (dict(T1=[[0.0, 0.0, 0.0]]), ValueError, "^T1 must have shape 2x1"),
        (dict(T2=np.eye(2)), ValueError, "^T2 must have shape 1x1, got shape 2x2"),
        (dict(theta=[1.0, 2.0]), ValueError, r"^theta must have shape \(1,\) .* or \(p, 1\)"),
        (dict(theta=[[0.0]]), ValueError, r"^theta must be > 0"),
        (dict(theta=[[np.inf]]), ValueError, "^theta must be finite"),
        (dict(theta=[[0.5]], theta_min=1.0), ValueError,
         r"^theta must lie in \[theta_min, inf\): theta\[0\]\[0\]=0.5 < theta_min\[0\]=1.0"),
        (dict(alpha=0.0), ValueError, "^alpha must be > 0, got alpha=0.0"),
        (dict(alpha=-1.0), ValueError, "^alpha must be > 0"),
        (dict(convention="(5_4)"), ValueError, "^convention must be one of"),
        (dict(objective="max"), ValueError, "^objective must be one of"),
        (dict(structure="sparse"), ValueError, "^structure must be one of"),
        (dict(solver="ECOS"), ValueError, "cannot solve semidefinite programs"),
        (dict(solver="MADEUP"), ValueError, "^unknown solver='MADEUP'"),
        (dict(plant=np.eye(2)), TypeError, "^plant must be a ctrlbounds PlantModel"),
        (dict(extra=1), TypeError, r"^theorem3\(\) got an unexpected keyword argument 'extra'"),
    ],
)
def test_theorem3_bad_input(change, exc, match):
    args = dict(plant=tri_plant(), K1=K1, K2=K2, T1=T1_for(0.0), T2=T2, theta=[2.0], alpha=0.5)
    extra = {k: change.pop(k) for k in list(change) if k not in args}
    args.update(change)
    with pytest.raises(exc, match=match):
        lmi.theorem3(args.pop("plant"), args.pop("K1"), args.pop("K2"), args.pop("T1"),
                     args.pop("T2"), args.pop("theta"), args.pop("alpha"), **extra)


def test_theorem3_accepts_plant_with_model_attribute():
    class Sys:
        model = tri_plant()

    assert lmi.theorem3(Sys(), K1, K2, T1_for(0.0), T2, [2.0], 0.5).feasible


# ------------------------------------------------------------------ sub-corridor


class StandIn:
    """The least a transform needs for sub_corridor: v, phi and deps (logistic)."""

    v = 1

    def phi(self, eps, t):
        eps = np.broadcast_to(np.asarray(eps, float), (1,) + np.shape(t))
        return -1.0 + 2.0 / (1.0 + np.exp(-eps))

    def deps(self, eps, t):
        eps = np.broadcast_to(np.asarray(eps, float), (1,) + np.shape(t))
        return 2.0 * np.exp(-np.abs(eps)) / (1.0 + np.exp(-np.abs(eps))) ** 2


def test_sub_corridor_stand_in_logistic_closed_form():
    t = np.linspace(0, 1, 5)
    theta_max = 2.0 * np.cosh(1.5) ** 2                  # width 2: N = 3
    sc = lmi.sub_corridor(StandIn(), t, theta_max=theta_max)
    np.testing.assert_allclose(sc.n_upper, 3.0, rtol=1e-12)
    np.testing.assert_allclose(sc.n_lower, 3.0, rtol=1e-12)
    np.testing.assert_allclose(sc.upper, np.tanh(1.5), rtol=1e-12)
    np.testing.assert_allclose(sc.lower, -np.tanh(1.5), rtol=1e-12)
    assert sc.all_covered


def test_sub_corridor_real_transform_time_varying():
    corridor = cb.Corridor(lambda t: -1.0 - np.exp(-t), 1.0)   # width 2 + e^-t
    phi = cb.eps_transform(corridor, sigmoid="logistic")
    t = np.linspace(0.0, 5.0, 11)
    theta_max = 3.0
    sc = lmi.sub_corridor(phi, t, theta_max=theta_max)
    width = 2.0 + np.exp(-t)
    n = 2 * np.arccosh(np.sqrt(theta_max * width / 4))       # ERRATA.md 4
    np.testing.assert_allclose(sc.n_upper[0], n, rtol=1e-10)
    np.testing.assert_allclose(sc.n_lower[0], n, rtol=1e-10)
    np.testing.assert_allclose(sc.upper, phi.phi(sc.n_upper, t))
    assert np.all(sc.lower > corridor.lower(t)) and np.all(sc.upper < corridor.upper(t))
    np.testing.assert_allclose(sc.min_n(), [n.min()])
    tb = lmi.theta_bounds(phi, t)
    np.testing.assert_allclose(tb.floor, [4 / 3.0])
    np.testing.assert_allclose(tb.need, [4 / width.min()])


def test_sub_corridor_rational_sigmoid_and_coverage():
    phi = cb.eps_transform(cb.Corridor(0.0, 1.0), sigmoid="rational")   # 1/deps = 2 (1 + |eps|)^2
    t = np.array([0.0, 1.0])
    sc = lmi.sub_corridor(phi, t, theta_max=18.0)                      # N = 2
    np.testing.assert_allclose(sc.n_upper, 2.0, rtol=1e-10)
    none = lmi.sub_corridor(phi, t, theta_max=1.0)                     # below theta(0) = 2
    assert not none.covered.any() and np.all(np.isnan(none.upper))
    assert np.all(np.isnan(none.min_n()))
    low = lmi.sub_corridor(phi, t, theta_max=18.0, theta_min=3.0)      # box misses eps = 0
    assert not low.covered.any()


def test_sub_corridor_from_n_and_bad_input():
    phi = cb.eps_transform(cb.Corridor(-1.0, 1.0), sigmoid="logistic")
    t = np.array([0.0, 2.0])
    sc = lmi.sub_corridor(phi, t, n=2.0)
    np.testing.assert_allclose(sc.upper, np.tanh(1.0))
    with pytest.raises(ValueError, match="exactly one of theta_max and n"):
        lmi.sub_corridor(phi, t)
    with pytest.raises(ValueError, match="exactly one of theta_max and n"):
        lmi.sub_corridor(phi, t, n=1.0, theta_max=2.0)
    with pytest.raises(ValueError, match="n must be >= 0"):
        lmi.sub_corridor(phi, t, n=-1.0)
    with pytest.raises(ValueError, match="theta_max must be a finite number"):
        lmi.sub_corridor(phi, t, theta_max=[1.0, 2.0])
    with pytest.raises(ValueError, match="strictly increasing"):
        lmi.sub_corridor(phi, [1.0, 0.0], n=1.0)


# ------------------------------------------------------------------ invariance


def test_certify_invariance_known_cases():
    pm = PlantModel(A=[[-1.0]], B=[[1.0]], L=[[1.0]], D=None)
    args = (pm, 0.0, -1.0, 0.0, -1.0, [1.0], [3.0], 0.5)
    small = lmi.certify_invariance(*args, n_bound=[2.0], fe_bound=1e-3, x_e0=[0.1, 0.1])
    assert small.feasible and small.status == "feasible"
    assert small.V0 <= 1 and np.all(small.n_hat <= 2.0) and small.slack > 0
    np.testing.assert_allclose(small.n_hat, np.sqrt(np.diag(np.linalg.inv(small.P))[1:]))
    # the paper-form certificate (P/tau, beta/tau) satisfies (5_Th2) on the box
    big = lmi.certify_invariance(*args, n_bound=[2.0], fe_bound=100.0, x_e0=[0.1, 0.1])
    assert not big.feasible and big.status == "infeasible"
    outside = lmi.certify_invariance(*args, n_bound=[0.05], fe_bound=1e-3, x_e0=[0.1, 0.1])
    assert not outside.feasible                       # eps(0) = 0.1 is outside |eps| <= 0.05
    searched = lmi.certify_invariance(pm, 0.0, -1.0, None, None, [1.0], [3.0], 0.5,
                                      n_bound=[2.0], fe_bound=0.1, x_e0=[0.1, 0.1])
    assert searched.feasible and searched.T1 is not None


def test_certify_invariance_bad_input():
    pm = PlantModel(A=[[-1.0]], B=[[1.0]], L=[[1.0]], D=None)
    args = (pm, 0.0, -1.0, 0.0, -1.0, [1.0], [3.0], 0.5)
    with pytest.raises(ValueError, match="fe_bound must be a number >= 0 or 2 bounds"):
        lmi.certify_invariance(*args, n_bound=[1.0], fe_bound=[1.0, 2.0, 3.0], x_e0=[0, 0])
    with pytest.raises(ValueError, match="x_e0 must have 2 entries"):
        lmi.certify_invariance(*args, n_bound=[1.0], fe_bound=1.0, x_e0=[0.0])
    with pytest.raises(ValueError, match="n_bound must be finite and > 0"):
        lmi.certify_invariance(*args, n_bound=[0.0], fe_bound=1.0, x_e0=[0, 0])


# ------------------------------------------------------------------ sweep


def test_theta_sweep_table_and_plot():
    import matplotlib

    matplotlib.use("Agg")
    sweep = lmi.theta_sweep(tri_plant(0.5), K1, K2, T1_for(0.0), T2, [1.0], 0.5,
                            scales=[1.0, 10.0, 100.0])
    assert sweep.feasible.all() and sweep.eig_P.shape == (3, 3)
    table = sweep.to_pandas()
    assert list(table.columns[:3]) == ["s", "theta_1", "status"]
    assert {"beta", "lambda_1(P)", "lambda_3(P)"} <= set(table.columns)
    ax = sweep.plot()
    assert len(ax.get_lines()) == 3
    with pytest.raises(ValueError, match="scales must be a non-empty vector"):
        lmi.theta_sweep(tri_plant(), K1, K2, T1_for(0.0), T2, [1.0], 0.5, scales=[0.5])


@pytest.mark.parametrize("sigmoid, theta_of", [
    ("logistic", lambda e, w: 4 * np.cosh(e / 2) ** 2 / w),          # ERRATA.md 4
    ("rational", lambda e, w: 2 * (1 + np.abs(e)) ** 2 / w),         # 1/deps, width w
])
def test_theta_bounds_of_a_strip_against_closed_forms(sigmoid, theta_of):
    corridor = cb.Corridor(lambda t: -1.0 - np.exp(-t), lambda t: 1.0 + 0.0 * t)
    phi = cb.eps_transform(corridor, sigmoid=sigmoid)
    t = np.linspace(0.0, 5.0, 11)
    width = 2.0 + np.exp(-t)
    tb = lmi.theta_bounds(phi, t, n=1.5)
    np.testing.assert_allclose(tb.floor, [theta_of(0.0, width).min()], rtol=1e-10)
    np.testing.assert_allclose(tb.need, [theta_of(1.5, width).max()], rtol=1e-10)
    # the strip's box contains the theta of every eps in the strip
    eps = np.linspace(-1.5, 1.5, 7)[:, None] * np.ones_like(t)
    theta = np.array([1 / phi.deps(e[None, :], t)[0] for e in eps])
    assert np.all(theta <= tb.need[0] * (1 + 1e-12)) and np.all(theta >= tb.floor[0] * (1 - 1e-12))
    np.testing.assert_allclose(lmi.theta_bounds(phi, t, n=0.0).need, lmi.theta_bounds(phi, t).need)


@pytest.mark.parametrize("n", [-1.0, np.nan, [1.0, 2.0]])
def test_theta_bounds_bad_strip(n):
    phi = cb.eps_transform(cb.Corridor(-1.0, 1.0), sigmoid="logistic")
    with pytest.raises(ValueError, match="n must be"):
        lmi.theta_bounds(phi, [0.0, 1.0], n=n)
