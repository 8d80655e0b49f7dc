"""Tests of cb.compare: its numbers are those of cb.simulate, cb.sweep and the searches alone."""

import pickle

import control as ct
import numpy as np
import pytest

import ctrlbounds as cb
from ctrlbounds.baselines import blf, cbf_filter, funnel, ppc
from ctrlbounds.comparison.compare import SAMPLES_MAX

T = np.linspace(0.0, 4.0, 201)
CORRIDOR = cb.reference_corridor(([0.0, 1.0, 2.0, 10.0], [100.0, 100.0, 100.5, 100.5]),
                                 cb.funnel(1.0, 0.2, 1.0), check_times=T)


def disturbance(t):
    return 0.2 * np.sin(3 * t)


def drift(t, y, a=0.3):
    return a * (y - 100.0) + 0.5 * np.sin(y)


def build(p, ctrl):
    a = p.get("a", 0.3)
    plant = ct.nlsys(lambda t, x, u, q: [drift(t, x[0], a) + 2.0 * u[0] + u[1]],
                     lambda t, x, u, q: [x[0]], states=1, inputs=["u[0]", "f[0]"],
                     outputs=["y[0]"], name="plant")
    return cb.closed_loop(plant, cb.eps_transform(CORRIDOR), ctrl), [100.4]


def nominal():
    return ct.nlsys(None, lambda t, x, w, p: [1.0 - w[0]], inputs=["eps[0]"], outputs=["u[0]"],
                    name="nominal")


def controllers():
    return {"funnel": funnel(CORRIDOR, 0.8), "ppc": ppc(CORRIDOR, 1.5),
            "theorem3": cb.output_feedback([[0.0]], [[-1.5]]),
            "blf": blf(CORRIDOR, 2.0, a=drift, k=2.0), "cbf": cbf_filter(nominal(), CORRIDOR, 2.0,
                                                                        a=drift, gamma=3.0)}


@pytest.fixture(scope="module")
def comparison():
    return cb.compare(build, controllers(), T, disturbance)


@pytest.mark.parametrize("name", sorted(controllers()))
def test_numbers_equal_simulate_one_by_one(comparison, name):
    clsys, x0 = build({}, controllers()[name])
    resp = cb.simulate(clsys, T, f=disturbance, x0=x0, on_exit="return")
    u, got = resp.outputs["u[0]"], comparison[name]
    assert got.inside == resp.inside and got.t_exit == resp.t_exit
    expected = {
        "min_margin": resp.min_margin,
        "min_relative_margin": np.min(resp.margin / (resp.upper - resp.lower)),
        "peak_u": np.max(np.abs(u)),
        "total_variation_u": np.sum(np.abs(np.diff(u))),
        "integral_u2": np.sum((u[1:] ** 2 + u[:-1] ** 2) / 2 * np.diff(T)),
    }
    for key, value in expected.items():
        np.testing.assert_allclose(getattr(got, key), value, rtol=1e-12, atol=0, err_msg=key)
    np.testing.assert_array_equal(got.y[0], resp.outputs["y[0]"])
    assert got.fraction_inside is None and got.seconds > 0


def test_ppc_and_theorem3_coincide_in_the_table(comparison):
    table = comparison.to_pandas()
    columns = ["peak_u", "integral_u2", "min_margin"]
    np.testing.assert_allclose(table.loc["ppc", columns].astype(float),
                               table.loc["theorem3", columns].astype(float),
                               rtol=1e-6)


def test_table_and_pickle(comparison):
    table = comparison.table
    assert list(table.index) == list(controllers()) and table.index.name == "controller"
    assert bool(table["inside"].all())
    again = pickle.loads(pickle.dumps(comparison))
    assert again.names == comparison.names
    np.testing.assert_array_equal(again.to_pandas().to_numpy(), table.to_numpy())


def test_plot_draws_every_method(comparison):
    import matplotlib

    matplotlib.use("Agg")
    fig = comparison.plot()
    ax_y, ax_u = fig.axes
    assert len(ax_y.lines) == len(ax_u.lines) == len(comparison.results)


def test_over_a_space_equals_the_sweep():
    space = {"a": (0.1, 0.6)}
    ctrls = {"funnel": funnel(CORRIDOR, 0.8), "ppc": ppc(CORRIDOR, 1.5)}
    result = cb.compare(build, ctrls, T, disturbance, space=space, n=6, corners=True)
    for name, ctrl in ctrls.items():
        swept = cb.sweep(lambda p: build(p, ctrl), space, T, disturbance, n=6, corners=True,
                         progress=False)
        assert result[name].fraction_inside == swept.fraction_inside
        assert result[name].n_cases == len(swept) == 8


def test_searches_equal_the_searches_run_alone():
    ctrl = ppc(CORRIDOR, 1.5)
    short = T[:101]
    result = cb.compare(build, {"ppc": ctrl}, short, disturbance, searches=True)
    clsys, x0 = build({}, ctrl)
    blocks = (clsys.spec.plant, clsys.spec.transform, ctrl)
    assert result["ppc"].input_limit == cb.smallest_input_limit(*blocks, short, disturbance,
                                                                x0).value
    h_min = (short[-1] - short[0]) / SAMPLES_MAX
    assert result["ppc"].sample_period == cb.largest_sample_period(*blocks, short, disturbance,
                                                                   x0, h_min=h_min).value


def test_closed_loops_without_build():
    clsys, x0 = build({}, funnel(CORRIDOR, 0.8))
    direct = cb.compare(None, {"funnel": clsys}, T, disturbance, x0=x0)
    built = cb.compare(build, {"funnel": funnel(CORRIDOR, 0.8)}, T, disturbance)
    assert direct["funnel"].row() | {"seconds": 0} == built["funnel"].row() | {"seconds": 0}


def _double_integrator_build(p, ctrl):
    plant = ct.ss([[0, 1], [0, 0]], [[0], [1]], [[1, 0]], 0, inputs=["u[0]"], outputs=["y[0]"],
                  name="double")
    return cb.closed_loop(plant, cb.eps_transform(cb.Corridor(-1.0, 1.0)), ctrl), [0.0, 0.0]


BAD = [
    (lambda: cb.compare(build, {}, T), ValueError,
     r"^controllers is empty: give at least one name -> controller$"),
    (lambda: cb.compare(build, [funnel(CORRIDOR)], T), TypeError,
     r"^controllers must be a dict of name -> controller, got list$"),
    (lambda: cb.compare(build, {"k": 2.0}, T), TypeError,
     r"^controllers\['k'\] is not a controller \(a python-control IO system or "
     r"cb\.sampled\(\.\.\.\)\), got float$"),
    (lambda: cb.compare(None, {"f": funnel(CORRIDOR)}, T, space={"a": (0, 1)}), ValueError,
     r"^space needs build: a sweep builds one closed loop per point, give "
     r"build\(params, ctrl\) -> \(closed_loop, x0\)$"),
    (lambda: cb.compare(None, {"f": funnel(CORRIDOR)}, T, x0=[100.4]), TypeError,
     r"^controllers\['f'\] must be a closed loop from cb\.closed_loop when build is None, "
     r"got Baseline$"),
    (lambda: cb.compare(None, {"f": build({}, funnel(CORRIDOR))[0]}, T), ValueError,
     r"^x0 is required when build is None \(the closed loops carry no initial state\)$"),
    (lambda: cb.compare(_double_integrator_build, {"funnel": funnel(cb.Corridor(-1.0, 1.0))}, T),
     ValueError,
     r"^controllers\['funnel'\]: funnel needs relative degree one \(d y'/du square and "
     r"invertible\) of the plant, but plant 'double' has d y'/du = \[\[0\.0\]\] at x0; for "
     r"relative degree two use cb\.relative_degree_feedback \(Theorem 4\)$"),
    (lambda: cb.compare(build, {"f": funnel(CORRIDOR)}, T, tol=1e-3), TypeError,
     r"unexpected keyword argument 'tol'"),
]


@pytest.mark.parametrize("call, error, message", BAD, ids=[str(i) for i in range(len(BAD))])
def test_bad_input(call, error, message):
    with pytest.raises(error, match=message):
        call()


def test_the_compare_command_at_a_short_horizon(tmp_path, capsys):
    import pandas as pd

    from ctrlbounds.__main__ import main

    assert main(["compare", "--out", str(tmp_path), "--horizon", "0.5"]) == 0
    table = pd.read_csv(tmp_path / "comparison.csv", keep_default_na=False)
    assert set(table["benchmark"]) == {"example5", "nonlinear", "degree2"}
    assert sorted(p.name for p in tmp_path.glob("*.png")) == ["degree2.png", "example5.png",
                                                               "nonlinear.png"]
    refused = table[table["note"] != ""]
    assert set(refused["benchmark"]) == {"degree2"} and len(refused) == 2
    assert refused["note"].str.startswith(("funnel needs relative degree one",
                                           "ppc needs relative degree one")).all()
    assert "theorem4" in capsys.readouterr().out


def test_the_nominal_point_and_x0_are_passed_on():
    ctrl = ppc(CORRIDOR, 1.5)
    got = cb.compare(build, {"ppc": ctrl}, T, disturbance, point={"a": 0.5}, x0=[100.2])["ppc"]
    clsys, _ = build({"a": 0.5}, ctrl)
    resp = cb.simulate(clsys, T, f=disturbance, x0=[100.2], on_exit="return")
    np.testing.assert_array_equal(got.y[0], resp.outputs["y[0]"])
    assert got.min_margin == resp.min_margin


def test_no_search_for_a_loop_that_leaves():
    idle = ct.nlsys(None, lambda t, x, w, p: [5.0], inputs=["y[0]"], outputs=["u[0]"], name="idle")
    got = cb.compare(build, {"idle": idle}, T, disturbance, searches=True)["idle"]
    assert not got.inside and got.t_exit > 0
    assert got.input_limit is None and got.sample_period is None


# -- the certificate column ---------------------------------------------------------------------
EX5_A, EX5_B, EX5_D, EX5_L = [[0, 1], [1, 2]], [[0], [1]], [[1], [1]], [[1, 2]]
EX5_CORRIDOR = cb.scaled_corridor(cb.funnel(4.01, 0.1, 0.5), 0.8, 1.0)


def build_example5(p, ctrl):
    plant = cb.linear_plant(EX5_A, EX5_B, EX5_L, EX5_D)
    return cb.closed_loop(plant, cb.eps_transform(EX5_CORRIDOR), ctrl), [2.0, 1.0]


def test_theorem2_on_example5_is_certified_and_a_baseline_is_not():
    ctrls = {"theorem2": cb.state_feedback(EX5_A, EX5_B, EX5_L, K=1.0),
             "funnel": funnel(EX5_CORRIDOR, 1.0)}
    result = cb.compare(build_example5, ctrls, T[:51], np.sin)
    cert = result["theorem2"].certificate
    assert cert.feasible and cert.theorem == "LMI_Th02" and result["theorem2"].certified
    # the same LMI as Theorem 2's alone: K = -L B De = 1, alpha = K/2
    np.testing.assert_allclose(cert.beta, cb.lmi.theorem2(1.0, 0.5).beta, rtol=1e-6)
    assert result["theorem2"].certificate_reason.startswith("Theorem 2 LMI holds, beta=0.5")
    assert result["funnel"].certificate is None and not result["funnel"].certified
    assert result["funnel"].certificate_reason == "a baseline: no certificate of this law"
    table = result.to_pandas()
    assert table["certified"].tolist() == [True, False]
    assert table.loc["funnel", "certificate_reason"] == "a baseline: no certificate of this law"
    again = pickle.loads(pickle.dumps(result))
    assert again["theorem2"].certificate.beta == cert.beta


def test_a_law_on_a_plant_known_by_its_functions_gets_none_with_the_reason(comparison):
    got = comparison["theorem3"]
    assert got.certificate is None and not got.certified
    assert got.certificate_reason.startswith("no certificate: a certificate needs the plant "
                                             "and the controller as matrices")
    assert "no plant matrices" in got.certificate_reason
    assert comparison["cbf"].certificate_reason == "a baseline: no certificate of this law"


def test_theorem3_on_a_linear_plant_is_certified_over_the_corridors_theta_box():
    corridor = cb.Corridor(-1.0, 1.0)

    def linear(p, ctrl):
        plant = cb.linear_plant([[-1.0]], [[1.0]], [[1.0]])
        return cb.closed_loop(plant, cb.eps_transform(corridor), ctrl), [0.0]

    got = cb.compare(linear, {"theorem3": cb.output_feedback([[0.0]], [[-2.0]])}, 2.0)
    assert got["theorem3"].certified and got["theorem3"].certificate.theorem == "(5_Th2)"
    assert got["theorem3"].certificate_reason.startswith("Theorem 3 LMI holds, beta=")


def _stable_degree2(p, ctrl):
    plant = cb.linear_plant([[0, 1], [-1, -2]], [[0], [1]], [[1, 0]])
    return cb.closed_loop(plant, cb.eps_transform(cb.Corridor(-1.0, 1.0)), ctrl), [0.2, 0.0]


def test_theorem4_needs_its_gain_and_then_is_certified():
    ctrl = cb.relative_degree_feedback(ct.tf([1.0], [1.0, 2.0, 1.0]), 3.0, 0.05, 0.5)
    short = T[:51]
    without = cb.compare(_stable_degree2, {"theorem4": ctrl}, short)["theorem4"]
    assert without.certificate is None
    assert without.certificate_reason.startswith("no certificate: Theorem 4 needs K=")
    given = cb.compare(_stable_degree2, {"theorem4": ctrl}, short,
                       certify={"theorem4": {"K": 3.0}})["theorem4"]
    assert given.certified and given.certificate.theorem == "LMI_Th02"
    assert given.certificate_reason.startswith("Theorem 4 LMI holds, beta=")


def test_certify_false_asks_nothing_and_a_bad_certify_is_refused():
    got = cb.compare(build_example5, {"t2": cb.state_feedback(EX5_A, EX5_B, EX5_L, K=1.0)},
                     T[:11], certify=False)["t2"]
    assert got.certificate is None and got.certificate_reason == "not asked (certify=False)"
    with pytest.raises(TypeError, match=r"^certify must be a bool or a dict of name -> "
                                        r"certify_box keyword arguments, got str$"):
        cb.compare(build_example5, {"t2": funnel(EX5_CORRIDOR)}, T[:11], certify="yes")
