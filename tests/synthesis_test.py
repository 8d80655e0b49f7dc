"""cb.lmi.synthesize: certificates rechecked, closed forms, monotone objectives, bad input."""

import pickle

import numpy as np
import pytest
import scipy.linalg

import ctrlbounds as cb
from ctrlbounds.paper.robustness import example7_case
from ctrlbounds.lmi.witness import worst_zero

PHI = cb.eps_transform(cb.Corridor(-1.0, 1.0), "logistic")
THETA = [[1.0], [3.0]]


def first_order(p, ctrl):
    """``x' = a x + b u``, ``y = x``, a sector nonlinearity ``g sin(x)``."""
    plant = cb.sector_plant([[p["a"]]], [[p.get("b", 1.0)]], [[1.0]], D=[[1.0]],
                            G=[[p.get("g", 0.0)]], nonlinearity=lambda x, t: np.sin(x))
    return cb.closed_loop(plant, PHI, ctrl), [0.0]


def two_state(p, ctrl):
    """Relative degree one, one zero ``-p`` (``x1' = -p x1 + x2``, ``y = x2``)."""
    A = [[-p["p"], 1.0], [0.0, p.get("a", 0.5)]]
    plant = cb.linear_plant(A, [[0.0], [1.0]], [[0.0, 1.0]], D=[[0.0], [1.0]])
    return cb.closed_loop(plant, PHI, ctrl), [0.0, 0.0]


# -- Theorem 3 ---------------------------------------------------------------------------------
@pytest.mark.parametrize("objective", ["box", "margin"])
def test_output_feedback_certificate_is_rechecked_by_certify_box(objective):
    space = {"a": (-1.0, 1.0), "b": (0.5, 2.0)}
    syn = cb.synthesize(first_order, space, PHI, law="output_feedback", objective=objective,
                            nominal={"a": -1.0, "b": 1.0}, theta=THETA)
    assert syn.status == "certified" and syn.certificate.feasible
    recheck = cb.lmi.certify_box(lambda p: first_order(p, syn.controller), syn.certified_space,
                                 theta=THETA, T1=syn.certificate.T1, T2=syn.certificate.T2,
                                 alpha=syn.certificate.alpha)
    assert recheck.feasible
    gain = np.linalg.norm(np.hstack([syn.gains["K1"], syn.gains["K2"]]))
    assert gain <= cb.design.DEFAULT_GAIN_BOUND * (1 + 1e-6)
    assert pickle.loads(pickle.dumps(syn)).gains["K2"].tolist() == syn.gains["K2"].tolist()


def test_margin_alternation_never_worsens_and_improves_on_the_start():
    # a = 1 (unstable) with a weak start K2 = -1.2: the gains must grow for alpha to grow
    syn = cb.synthesize(first_order, {"a": [1.0]}, PHI, law="output_feedback",
                            objective="margin", initial={"K1": [[0.0]], "K2": [[-1.2]]},
                            theta=THETA, iterations=3)
    history = np.array(syn.history)
    assert np.all(np.diff(history) >= 0)
    assert history[-1] > history[0] + 0.1
    # the certificate holds at the final alpha, checked again from scratch
    recheck = cb.lmi.certify_box(lambda p: first_order(p, syn.controller), {"a": [1.0]},
                                 theta=THETA, alpha=syn.value, T1=syn.certificate.T1,
                                 T2=syn.certificate.T2)
    assert recheck.feasible


def test_box_history_is_non_decreasing_and_below_the_witness_limit():
    space = {"a": (-1.0, 1.0), "g": (0.0, 3.0)}
    syn = cb.synthesize(first_order, space, PHI, law="output_feedback", objective="box",
                            nominal={"a": -1.0, "g": 0.0}, theta=THETA, resolution=1 / 16)
    assert np.all(np.diff(syn.history) >= 0)
    assert syn.status == "certified" and syn.scale <= syn.limit + 1e-12


def test_witness_is_an_invariant_zero_of_the_sector_class():
    """The witness' zero, checked with the Rosenbrock matrix of (A + G Delta, B, L)."""
    A = np.array([[0, 1, 0], [0, 0, 1], [-1.0, -2.7, -3.0]])
    B = np.array([[1.0, 2], [1, 1], [1, 2]])
    L = np.array([[2.0, 1, 1], [1, 2, 1]])
    G = np.zeros((3, 3))
    G[2] = [0.7, 0.7, 0.7]
    model = cb.sector_plant(A, B, L, G=G, nonlinearity=lambda x, t: np.sin(x)).model
    w = worst_zero(model, {})
    assert np.linalg.norm(w.delta, 2) <= 1.0 + 1e-12
    Ad = A + G @ w.delta
    rosen = np.block([[Ad - w.zero * np.eye(3), B], [L, np.zeros((2, 2))]])
    assert np.linalg.svd(rosen, compute_uv=False)[-1] < 1e-9
    # n - v = 1: the worst Delta moves the zero by C ||W' Pi G|| exactly
    Pi = np.eye(3) - B @ np.linalg.solve(L @ B, L)
    W = scipy.linalg.null_space(L)
    np.testing.assert_allclose(w.zero.real - w.zero_plain.real, np.linalg.norm(W.T @ Pi @ G),
                               rtol=1e-10)


def test_a_box_with_a_right_half_plane_zero_is_refused_with_its_witness():
    syn = cb.synthesize(two_state, {"p": (-1.0, 1.0)}, PHI, law="output_feedback",
                            objective="margin", theta=THETA)
    assert syn.status == "nonminimum_phase" and syn.certificate is None
    assert syn.witness.point["p"] == -1.0 and syn.witness.zero.real == pytest.approx(1.0)
    assert "zero is 1" in syn.message


def test_box_objective_stops_at_the_first_nonminimum_phase_scale():
    syn = cb.synthesize(two_state, {"p": (-1.0, 1.0)}, PHI, law="output_feedback",
                            objective="box", nominal={"p": 1.0}, theta=THETA)
    # the zero -p reaches -alpha/2 = -0.005 at p = 0.005, i.e. scale (1 - 0.005)/2
    assert syn.limit == pytest.approx(0.4975, abs=2e-4)
    assert syn.witness.zero.real >= -0.005
    assert syn.status == "certified" and syn.scale <= syn.limit


def test_infeasible_nominal_is_an_answer_not_an_exception():
    # (5_Th2) needs theta L B K2 + alpha/2 Hurwitz: |K2| > alpha / (2 theta_min) = 0.005,
    # which the gain bound 1e-3 forbids
    syn = cb.synthesize(first_order, {"a": [3.0]}, PHI, law="output_feedback",
                            objective="box", initial={"K1": [[0.0]], "K2": [[-1e-3]]},
                            theta=THETA, gain_bound=1e-3)
    assert syn.status == "not_certified" and syn.certificate is None
    assert syn.scale == 0.0 and "no certificate" in syn.message


# -- Theorem 2: the smallest certified peak |u| --------------------------------------------------
def scalar_plant(p, ctrl, a=-2.0, x0=0.4):
    plant = cb.linear_plant([[a]], [[2.0]], [[1.0]], D=[[p["d"]]])
    return cb.closed_loop(plant, PHI, ctrl), [x0]


@pytest.mark.parametrize("f_bound", [0.3, 1.0])
def test_state_feedback_input_matches_its_closed_form(f_bound):
    """``K* = S / |eps0|``, ``sup|u| <= (|a| Phi(|eps0|) + S) / |b|`` (docs/design.md)."""
    syn = cb.synthesize(scalar_plant, {"d": (0.5, 1.5)}, PHI, law="state_feedback",
                            objective="input", f_bound=f_bound, T=5.0)
    eps0 = 2 * np.arctanh(0.4)                   # Phi = tanh(eps/2) on (-1, 1)
    S = 1.5 * f_bound                            # |L D| F at the largest d; dPhi/dt = 0
    np.testing.assert_allclose(syn.gains["K"], S / eps0, rtol=1e-9)
    np.testing.assert_allclose(syn.value, (2.0 * 0.4 + S) / 2.0, rtol=1e-4)
    assert syn.history[-1] <= syn.history[0] and syn.certificate.feasible
    # independent check: the bound at K* is the smallest on a grid of gains
    grid = np.linspace(0.2, 3.0, 57) * syn.gains["K"]
    N = np.maximum(eps0, S / grid)
    bound = (2.0 * np.tanh(N / 2) + grid * N) / 2.0
    assert syn.value <= bound.min() * (1 + 1e-4)


def test_state_feedback_input_is_capped_by_the_gain_bound():
    syn = cb.synthesize(lambda p, c: scalar_plant(p, c, x0=0.0), {"d": (0.5, 1.5)}, PHI,
                            law="state_feedback", objective="input", f_bound=0.5, T=5.0,
                            gain_bound=4.0)
    assert syn.gains["K"] == 4.0           # eps0 = 0: the bound falls with K up to the cap


def test_state_feedback_zero_dynamics_in_the_bound():
    """Two states: c_y, c_f from the zero dynamics ``eta' = -eta + ...`` (closed form)."""
    syn = cb.synthesize(lambda p, c: two_state(dict(p, p=1.0, a=0.0), c),
                            {"d": [0.0]}, PHI, law="state_feedback", objective="input",
                            f_bound=0.0, T=5.0)
    assert syn.status == "certified" and np.isfinite(syn.value)


def test_relative_degree_over_a_box_of_d():
    build, _ = example7_case()

    def design(p, ctrl):
        clsys, x0 = build(p)
        spec = clsys.spec
        plant = cb.linear_plant(spec.model.A, spec.model.B, spec.model.L, D=spec.model.D)
        return cb.closed_loop(plant, spec.transform, ctrl), x0

    phi = build({})[0].spec.transform
    box = {"d1": (0.0, 2.0), "d2": (0.0, 2.0), "d3": (0.0, 2.0)}
    syn = cb.synthesize(design, box, phi, law="relative_degree", objective="margin",
                            initial={"K": 3.0, "mu": 0.01, "a": 0.1}, gain_bound=3.0)
    assert syn.status == "certified" and syn.scale == 1.0
    assert syn.gains == {"K": 3.0, "mu": 0.01, "a": 0.1}
    assert any("mu_0" in h for h in syn.hypotheses)
    assert syn.controller.nstates == 3


# -- bad input ------------------------------------------------------------------------------------
def test_nominal_outside_the_space():
    with pytest.raises(ValueError, match=r"nominal\['a'\] = 5.0 is outside the box"):
        cb.synthesize(first_order, {"a": (-1.0, 1.0)}, PHI, law="output_feedback",
                          objective="box", nominal={"a": 5.0}, theta=THETA)


def test_law_that_build_does_not_make():
    def own(p, ctrl):                      # ignores ctrl, makes a state feedback
        plant = cb.linear_plant([[p["a"]]], [[1.0]], [[1.0]])
        return cb.closed_loop(plant, PHI, cb.state_feedback([[p["a"]]], [[1.0]], [[1.0]], 1.0)), [0.0]

    with pytest.raises(ValueError, match="makes a controller of Theorem 2"):
        cb.synthesize(own, {"a": (-1.0, 1.0)}, PHI, law="output_feedback", objective="box",
                          theta=THETA)

    def fixed(p, ctrl):                    # ignores ctrl, same law with its own gains
        return first_order(p, cb.output_feedback([[0.0]], [[-3.0]]))

    with pytest.raises(ValueError, match="does not use the ctrl it is given"):
        cb.synthesize(fixed, {"a": (-1.0, 1.0)}, PHI, law="output_feedback",
                          objective="box", theta=THETA)


def test_parameter_that_enters_non_affinely():
    def squared(p, ctrl):
        return first_order({"a": -p["q"] ** 2}, ctrl)

    with pytest.raises(ValueError, match="not affine in parameter 'q'"):
        cb.synthesize(squared, {"q": (1.0, 2.0)}, PHI, law="output_feedback",
                          objective="box", theta=THETA)


@pytest.mark.parametrize("kwargs, match", [
    (dict(law="pid", objective="box"), "law must be one of"),
    (dict(law="output_feedback", objective="speed"), "objective must be one of"),
    (dict(law="output_feedback", objective="input"), "no peak \\|u\\| is certified"),
    (dict(law="relative_degree", objective="input"), "mu_0 is not computable"),
    (dict(law="output_feedback", objective="box", gain_bound=0.0), "gain_bound"),
    (dict(law="output_feedback", objective="box", resolution=2.0), "resolution"),
    (dict(law="output_feedback", objective="box", iterations=0), "iterations"),
    (dict(law="output_feedback", objective="box", initial={"K": 1.0}), "initial must be"),
    (dict(law="state_feedback", objective="input", T=5.0), "f_bound"),
    (dict(law="state_feedback", objective="box", theta=THETA), "belongs to \\(5_Th2\\)"),
])
def test_bad_options(kwargs, match):
    build = scalar_plant if kwargs["law"] == "state_feedback" else first_order
    space = {"d": (0.5, 1.0)} if kwargs["law"] == "state_feedback" else {"a": (-1.0, 0.0)}
    kwargs.setdefault("theta", THETA if kwargs["law"] == "output_feedback" else None)
    with pytest.raises(ValueError, match=match):
        cb.synthesize(build, space, PHI, **kwargs)


def test_unknown_keyword_and_bad_phi():
    with pytest.raises(TypeError):
        cb.synthesize(first_order, {"a": (-1.0, 0.0)}, PHI, law="output_feedback",
                          objective="box", gamma=2.0)
    with pytest.raises(TypeError, match="phi must be a ctrlbounds Transform"):
        cb.synthesize(first_order, {"a": (-1.0, 0.0)}, "logistic", law="output_feedback",
                          objective="box", theta=THETA)


def test_scale_limit_matches_the_synthesis_limit_and_refuses_a_nominal_outside():
    """The public witness bisection (numpy) is the cap the box synthesis stops at."""
    build = lambda p: two_state(p, cb.output_feedback([[0.0]], [[-1.0]]))  # noqa: E731
    s, witness = cb.design.scale_limit(build, {"p": (-1.0, 1.0)}, {"p": 1.0})
    assert s == pytest.approx(0.4975, abs=2e-4) and witness.zero.real >= -0.005
    # a larger alpha asks more of the zero: the cap shrinks to (1 - alpha/2) / 2
    s_big, _ = cb.design.scale_limit(build, {"p": (-1.0, 1.0)}, {"p": 1.0}, alpha=0.5)
    assert s_big == pytest.approx(0.375, abs=2e-4)
    with pytest.raises(ValueError, match="nominal"):
        cb.design.scale_limit(build, {"p": (-1.0, 1.0)}, {"p": 2.0})
