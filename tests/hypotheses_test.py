"""cb.sweep(..., hypotheses=True): per-case hypothesis columns and explain().

The zeros are compared with ``np.roots`` of the numerator of a plant in
controllable canonical form (an independent computation); the sector check
with nonlinearities whose sector holds or fails on the visited ball; explain()
with a sweep whose failures are known in advance.
"""

import control as ct
import numpy as np
import pytest

import ctrlbounds as cb
from ctrlbounds.sweeps.hypotheses import HYPOTHESES, check_cases

PHI = cb.eps_transform(cb.Corridor(19.0, 20.5), "logistic")


def canonical(num, den):
    """Controllable canonical (A, B, L) of num(s)/den(s), den monic of degree n."""
    den = np.asarray(den, float)
    n = den.size - 1
    A = np.zeros((n, n))
    A[:-1, 1:] = np.eye(n - 1)
    A[-1] = -den[::-1][:-1]
    B = np.zeros((n, 1))
    B[-1] = 1.0
    num = np.concatenate([np.zeros(n - len(num)), num])          # highest power first, n entries
    L = num[::-1].reshape(1, n)
    return A, B, L


def record_of(plant, ctrl, phi=PHI):
    spec = cb.closed_loop(plant, phi, ctrl).spec
    return check_cases([(spec.model, spec.law, spec.transform)], [None], [0.0, 5.0])[0]


@pytest.mark.parametrize("num", [[1.0, 3.0, 2.0], [1.0, -1.0, -2.0], [2.0, 0.5, 3.0],
                                 [1.0, 0.0, 4.0]])
def test_theorem3_zeros_equal_the_numerator_roots(num):
    A, B, L = canonical(num, [1.0, 6.0, 11.0, 6.0])
    record = record_of(cb.linear_plant(A, B, L), cb.output_feedback([[0.0]], [[-1.0]]))
    zeros = np.array([complex(re, im) for re, im in record["zeros"]])
    expected = np.roots(num)
    np.testing.assert_allclose(np.sort_complex(zeros), np.sort_complex(expected), atol=1e-9)
    assert record["theorem"] == "Theorem 3"
    assert record["minimum_phase"] is bool(np.all(expected.real < 0))
    # L B = leading numerator coefficient; L B K2 = -num[0] is Hurwitz iff num[0] > 0.
    assert record["lb_rank_sign"] is (num[0] > 0)
    assert record["law_hurwitz"] is True and record["controllable"] is True
    assert record["sector"] is None and record["plant_hurwitz"] is None


@pytest.mark.parametrize("num, hurwitz_den", [([1.0, 2.0], True), ([1.0, -3.0], True),
                                              ([1.0, 2.0], False)])
def test_theorem4_zeros_and_relative_degree(num, hurwitz_den):
    den = [1.0, 3.0, 3.0, 1.0] if hurwitz_den else [1.0, -3.0, -3.0, -1.0]
    A, B, L = canonical(num, den)
    nominal = ct.ss(*canonical([1.0, 2.0], [1.0, 3.0, 3.0, 1.0]), 0)
    ctrl = cb.relative_degree_feedback(nominal, 3.0, 0.01, 0.1)
    record = record_of(cb.linear_plant(A, B, L), ctrl)
    zeros = np.array([complex(re, im) for re, im in record["zeros"]])
    np.testing.assert_allclose(zeros, np.roots(num), atol=1e-8)
    assert record["theorem"] == "Theorem 4"
    assert record["minimum_phase"] is bool(np.roots(num)[0] < 0)
    assert record["plant_hurwitz"] is hurwitz_den
    assert record["law_matches_plant"] is (num == [1.0, 2.0] and hurwitz_den)
    assert record["lb_rank_sign"] is True and record["law_hurwitz"] is True


@pytest.mark.parametrize("design_on_plant", [True, False])
def test_theorem2_law_must_be_designed_on_the_plant(design_on_plant):
    A, B, L = canonical([1.0, 0.5], [1.0, 1.0, 2.0])
    A_law = A if design_on_plant else A + 0.3
    record = record_of(cb.linear_plant(A, B, L), cb.state_feedback(A_law, B, L, 2.0))
    assert record["theorem"] == "Theorem 2"
    assert record["law_matches_plant"] is design_on_plant
    np.testing.assert_allclose(record["zeros"], [[-0.5, 0.0]], atol=1e-12)
    assert record["lb_rank_sign"] is True and record["minimum_phase"] is True


def sector_build(p):
    func = {"tanh": np.tanh, "square": lambda x: x ** 2}[p["phi"]]
    A = [[-1.0, 1.0], [0.0, -2.0]]
    plant = cb.sector_plant(A, [[0.0], [1.0]], [[1.0, 1.0]], D=[[1.0], [1.0]], G=[[0.0], [1.0]],
                            nonlinearity=lambda x, t: func(x[:1]))
    return cb.closed_loop(plant, PHI, cb.output_feedback([[0.0]], [[-1.0]])), [19.5, 0.0]


def test_sector_on_the_visited_ball():
    # x1 ~ 20 is visited: tanh stays in the sector |phi| <= |x|, x1^2 does not.
    result = cb.sweep(sector_build, {"phi": ["tanh", "square"]}, 1.0, n=2, sampler="grid",
                      progress=False, hypotheses=True)
    table = result.to_pandas()
    assert table["sector"].tolist() == [True, False]
    assert np.all(table["max_abs_x"] > 19.0)
    assert list(table.columns[-len(HYPOTHESES) - 2:]) == ["theorem", *HYPOTHESES, "zeros"]


# -- explain() on known failures ----------------------------------------------------------
def explain_build(p):
    """Case 0 stays; 1 has A + B K1 L unstable (leaves); 2 is non-minimum phase (zero at +1,
    the internal state grows and eps with it: leaves); 3: every structural hypothesis holds
    but the steady state needs eps = a y = -39.5, beyond the exit threshold (leaves)."""
    if p["case"] == 2:
        A, B, L = canonical([1.0, -1.0], [1.0, 3.0, 2.0])
        return cb.closed_loop(cb.linear_plant(A, B, L), PHI,
                              cb.output_feedback([[0.0]], [[-5.0]])), [0.0, 19.5]
    a = {0: -0.5, 1: 2.0, 3: -2.0}[p["case"]]
    plant = cb.linear_plant([[a]], [[1.0]], [[1.0]])
    return cb.closed_loop(plant, PHI, cb.output_feedback([[0.0]], [[-1.0]])), [19.5]


def test_explain_separates_predicted_failures_from_unexplained_ones():
    result = cb.sweep(explain_build, {"case": [0, 1, 2, 3]}, 10.0, n=4, sampler="grid",
                      progress=False, hypotheses=True)
    assert result.status.tolist() == ["inside", "exited", "exited", "exited"]
    table = result.to_pandas()
    assert table["law_hurwitz"].tolist() == [True, False, True, True]
    assert table["minimum_phase"].tolist() == [True, True, False, True]
    explanation = result.explain()
    assert explanation.predicted.tolist() == [1, 2]
    assert explanation.unexplained.tolist() == [3]
    assert explanation.counterexamples.tolist() == []      # the LMI was not checked
    rows = {(t, v): (i, e) for t, v, i, e, _ in explanation.rows}
    assert rows[("Theorem 3", "none")] == (1, 1)
    assert rows[("Theorem 3", "law_hurwitz")] == (0, 1)
    assert "not counterexamples yet" in str(explanation)
    with pytest.raises(ValueError, match="hypotheses=True"):
        cb.sweep(explain_build, {"case": [0]}, 1.0, n=1, sampler="grid",
                 progress=False).explain()
    with pytest.raises(ValueError, match="hypotheses must be"):
        cb.sweep(explain_build, {"case": [0]}, 1.0, n=1, sampler="grid", progress=False,
                 hypotheses="yes")


def test_hypotheses_survive_a_checkpoint(tmp_path):
    first = cb.sweep(explain_build, {"case": [0, 1]}, 2.0, n=2, sampler="grid",
                     progress=False, hypotheses=True, checkpoint=tmp_path)
    again = cb.sweep(explain_build, {"case": [0, 1]}, 2.0, n=2, sampler="grid",
                     progress=False, hypotheses=True, checkpoint=tmp_path)
    assert again.hypotheses.values == first.hypotheses.values
    with pytest.raises(ValueError, match="belongs to another sweep"):
        cb.sweep(explain_build, {"case": [0, 1]}, 2.0, n=2, sampler="grid", progress=False,
                 checkpoint=tmp_path)


def test_max_abs_x_equals_simulate_and_plots():
    import matplotlib

    matplotlib.use("Agg")
    result = cb.sweep(explain_build, {"case": [0, 2]}, 3.0, n=2, sampler="grid",
                      progress=False, hypotheses=True)
    for i, case in enumerate([0, 2]):
        clsys, x0 = explain_build({"case": case})
        response = cb.simulate(clsys, np.linspace(0.0, 3.0, 2001), x0=x0, on_exit="return")
        n = clsys.spec.model.n
        expected = np.sqrt(np.max(np.sum(np.asarray(response.states)[:n] ** 2, axis=0)))
        np.testing.assert_allclose(result.max_abs_x[i], expected, rtol=1e-5)
    ax = result.plot_margins("case", "case", box={"case": (0.0, 1.0)}, by_hypothesis=True)
    labels = ax.get_legend_handles_labels()[1]
    assert "certified box" in labels
    assert any(label.startswith("left, violates minimum_phase") for label in labels)
