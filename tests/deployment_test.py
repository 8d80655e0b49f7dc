"""Input limits, anti-windup, sampled-data controllers, measurement noise and the two searches.

Closed forms: a saturated constant input (exit time known), the ZOH
discretization (ct.sample_system and a quadrature of the matrix
exponential), first-order convergence of the sampled loop to the
continuous one, the measured eps outside the corridor.  Plants are not
the paper's: a corridor 19 < y < 20.5, a pendulum-like nonlinear plant.
"""

import control as ct
import numpy as np
import pytest
import scipy.integrate
from scipy.linalg import expm

import ctrlbounds as cb
from ctrlbounds.blocks.transform_block import saturation_limit
from ctrlbounds.engine.sampled import zoh

BAND = cb.Corridor(19.0, 20.5)
PHI = cb.eps_transform(BAND)
TIGHT = dict(rtol=1e-11, atol=1e-12)


def integrator(name="plant"):
    """``y' = u + f``, written by the user (functions path / stepper)."""
    return ct.nlsys(lambda t, x, u, p: [u[0] + u[1]], lambda t, x, u, p: [x[0]], states=1,
                    inputs=["u[0]", "f[0]"], outputs=["y[0]"], name=name)


def linear_integrator():
    """The same plant as matrices (matrix path / exact sampled path)."""
    return cb.linear_plant([[0.0]], [[1.0]], [[1.0]], D=[[1.0]])


def constant_demand(value):
    return ct.nlsys(None, lambda t, x, u, p: [value + 0.0 * u[0]], inputs=["eps[0]"],
                    outputs=["u[0]"], name="ctrl")


def eps_gain(k, name="ctrl"):
    return ct.nlsys(None, lambda t, x, u, p: [-k * u[0]], inputs=["eps[0]"], outputs=["u[0]"],
                    name=name)


# -- input limits --------------------------------------------------------------------------
@pytest.mark.parametrize("plant", [integrator, linear_integrator], ids=["user", "matrix"])
@pytest.mark.parametrize("h", [None, 0.05], ids=["continuous", "sampled"])
def test_saturated_constant_input_leaves_at_the_closed_form_time(plant, h):
    # demand -5, limit |u| <= 1, f = 3: y' = 3 - 1 = 2 from y0 = 19.5, so y = 20.5 at t = 0.5.
    ctrl = constant_demand(-5.0) if h is None else cb.sampled(constant_demand(-5.0), h)
    clsys = cb.closed_loop(plant(), PHI, ctrl, u_limits=(-1.0, 1.0))
    resp = cb.simulate(clsys, np.linspace(0, 1, 101), x0=[19.5], f=3.0, on_exit="return", **TIGHT)
    assert not resp.inside
    np.testing.assert_allclose(resp.t_exit, 0.5, rtol=0, atol=1e-9)
    np.testing.assert_allclose(resp.signal("u"), -1.0)
    np.testing.assert_allclose(resp.u_demand, -5.0)
    assert resp.saturated.all() and resp.saturation.exit_while_saturated
    assert resp.saturation.fraction == (1.0,)
    assert resp.saturation.intervals[0][0][0] == 0.0
    np.testing.assert_allclose(resp.saturation.intervals[0][-1][1], 0.5, atol=1e-9)
    np.testing.assert_allclose(resp.u_min, -1.0)
    with pytest.raises(cb.CorridorExit, match=r"t=0\.(5|49999).*input limit was active on u\[0\]"):
        cb.simulate(clsys, np.linspace(0, 1, 101), x0=[19.5], f=3.0)


@pytest.mark.parametrize("U", [0.4, 1.5])
def test_limit_inactive_above_the_peak_and_time_varying_limits(U):
    # u = -2 eps with f = sin t; |u| never exceeds 1.25 here: a limit of 1.5 changes nothing.
    f = cb.FunctionSignal(lambda t: np.sin(t))
    free = cb.simulate(cb.closed_loop(integrator(), PHI, eps_gain(2.0)), 5.0, x0=[19.75], f=f)
    peak = np.max(np.abs(free.signal("u")))
    limited = cb.simulate(cb.closed_loop(integrator(), PHI, eps_gain(2.0), u_limits=(-U, U)),
                          5.0, x0=[19.75], f=f, on_exit="return")
    u = limited.signal("u")
    assert np.all(np.abs(u) <= U + 1e-12)
    if U > peak:
        assert limited.inside
        np.testing.assert_allclose(limited.signal("y"), free.signal("y"), atol=1e-7)
        assert not limited.saturated.any()
    else:
        assert limited.saturated.any()
        np.testing.assert_allclose(np.abs(u[limited.saturated]), U)
        assert limited.saturation.peak_demand[0] > U
    ramp = cb.closed_loop(integrator(), PHI, eps_gain(2.0),
                          u_limits=(lambda t: -0.1 - 0.1 * t, None))
    resp = cb.simulate(ramp, 4.0, x0=[19.75], f=f, on_exit="return")
    np.testing.assert_allclose(resp.u_min[0], -0.1 - 0.1 * resp.time)
    assert np.all(resp.signal("u")[0] >= resp.u_min[0] - 1e-12)


def _pi(name="pi"):
    """``xi' = eps``, ``u = -xi - eps`` as a ct.ss (a LinearLaw on eps)."""
    return ct.ss([[0.0]], [[1.0]], [[-1.0]], [[-1.0]], inputs=["eps[0]"], outputs=["u[0]"],
                 states=["xi"], name=name)


def test_anti_windup_of_an_integrating_controller():
    # f = 1.5 cannot be matched with |u| <= 1: the output drifts up and leaves; the integrator
    # winds up without anti-windup, is frozen by conditional integration, tracks with T_t.
    xis, excess = {}, {}
    for scheme in (None, "conditional", "back-calculation"):
        clsys = cb.closed_loop(linear_integrator(), PHI, _pi(), u_limits=(-1.0, 1.0),
                               anti_windup=scheme,
                               tracking_time=0.1 if scheme == "back-calculation" else None)
        resp = cb.simulate(clsys, np.linspace(0, 3, 301), x0=[19.75], f=1.5, on_exit="return")
        sat = resp.saturated[0]
        assert sat.any()
        first = int(np.argmax(sat))
        stop = resp.time.size - 3                                    # before the final blow-up
        xis[scheme] = np.asarray(resp.states)[1, first:stop]
        excess[scheme] = np.abs(resp.u_demand[0] - resp.signal("u")[0])[first:stop]
    assert np.ptp(xis[None]) > 1.0                                   # wound up
    np.testing.assert_allclose(xis["conditional"], xis["conditional"][0], atol=0.02)  # frozen
    # back-calculation: xi' = eps - (u_sat - u)/T_t pulls u towards u_sat - T_t eps
    assert np.max(excess["back-calculation"]) < 0.5 * np.max(excess[None])


# -- sampled-data controllers --------------------------------------------------------------
@pytest.mark.parametrize("q,v,h", [(1, 1, 0.1), (3, 1, 0.01), (3, 2, 0.7)])
def test_zoh_equals_sample_system_and_the_matrix_exponential(q, v, h):
    rng = np.random.default_rng(q + 10 * v)
    Ac, Bc = rng.normal(size=(q, q)) - 2 * np.eye(q), rng.normal(size=(q, v))
    Ad, Bd = zoh(Ac, Bc, h)
    disc = ct.sample_system(ct.ss(Ac, Bc, np.eye(q), 0), h, method="zoh")
    np.testing.assert_allclose(Ad, disc.A, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(Bd, disc.B, rtol=1e-12, atol=1e-14)
    quad, _ = scipy.integrate.quad_vec(lambda s: expm(Ac * s) @ Bc, 0.0, h, epsabs=1e-14)
    np.testing.assert_allclose(Ad, expm(Ac * h), rtol=1e-13)
    np.testing.assert_allclose(Bd, quad, rtol=1e-10, atol=1e-13)


def test_discrete_controller_by_python_control_equals_the_sampled_continuous_one():
    h = 0.05
    plant = cb.linear_plant([[0.0, 1.0], [-1.0, 0.3]], [[0.0], [1.0]], [[1.0, 0.0]], D=[[0], [1]])
    ctrl = ct.ss([[-2.0]], [[1.0]], [[-3.0]], [[-4.0]], inputs=["eps[0]"], outputs=["u[0]"],
                 name="c")
    disc = ct.sample_system(ctrl, h, method="zoh", name="c")
    f = cb.FunctionSignal(lambda t: 0.3 * np.sin(2 * t))
    a = cb.simulate(cb.closed_loop(plant, PHI, cb.sampled(ctrl, h)), 4.0, x0=[19.7, 0.0], f=f,
                    on_exit="return")
    b = cb.simulate(cb.closed_loop(plant, PHI, disc), 4.0, x0=[19.7, 0.0], f=f, on_exit="return")
    assert a.time.size > 50 and a.t_exit == b.t_exit
    assert a.sample_period == b.sample_period == h
    np.testing.assert_allclose(b.outputs, a.outputs, rtol=1e-11, atol=1e-11)
    # the held u is constant between samples and changes at t_k = k h
    u, t = a.signal("u")[0], a.time
    k = np.floor(t / h + 1e-9)
    for j in range(5):
        np.testing.assert_allclose(np.ptp(u[k == j]), 0.0, atol=0)


def test_matrix_and_function_plants_agree_when_sampled():
    # the same linear plant as matrices and as user functions, both held between samples
    f = cb.FunctionSignal(lambda t: 0.8 * np.sin(3 * t)) + cb.band_limited_white_noise(
        0.01, 0.13, 3.0, seed=4)
    ctrl = cb.sampled(eps_gain(3.0), 0.04)
    exact = cb.simulate(cb.closed_loop(linear_integrator(), PHI, ctrl), 3.0, x0=[20.1], f=f,
                        **TIGHT)
    stepper = cb.simulate(cb.closed_loop(integrator(), PHI, ctrl), 3.0, x0=[20.1], f=f, **TIGHT)
    assert (exact.path, stepper.path) == ("sampled", "sampled")
    np.testing.assert_allclose(exact.signal("y"), stepper.signal("y"), rtol=0, atol=1e-8)


def _pendulum():
    return ct.nlsys(lambda t, x, u, p: [x[1], -np.sin(x[0]) - 0.2 * x[1] + u[0]],
                    lambda t, x, u, p: [x[0] + 0.5 * x[1]], states=2, inputs=["u[0]"],
                    outputs=["y[0]"], name="pend")


@pytest.mark.parametrize("kind", ["exact", "stepper"])
def test_sampled_loop_converges_to_the_continuous_one_at_order_one(kind):
    T = np.linspace(0, 2, 41)
    if kind == "exact":
        plant = cb.linear_plant([[0.0, 1.0], [-1.0, -0.2]], [[0.0], [1.0]], [[1.0, 0.5]])
    else:
        plant = _pendulum()
    phi = cb.eps_transform(cb.Corridor(-1.0, 1.5))
    ctrl = eps_gain(2.0)
    ref = cb.simulate(cb.closed_loop(plant, phi, ctrl), T, x0=[0.4, 0.0], **TIGHT).signal("y")
    errors = []
    for h in (0.02, 0.01, 0.005):
        y = cb.simulate(cb.closed_loop(plant, phi, cb.sampled(ctrl, h)), T, x0=[0.4, 0.0],
                        **TIGHT).signal("y")
        errors.append(np.max(np.abs(y - ref)))
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert np.all((orders > 0.85) & (orders < 1.15)), (errors, orders)


# -- measurement noise ---------------------------------------------------------------------
@pytest.mark.parametrize("h", [None, 0.002], ids=["continuous", "sampled"])
def test_noise_pushes_the_measurement_out_while_y_stays_inside(h):
    # y0 = 19.75; a noise pulse of +1 on [0, 0.1) puts y + n = 20.75 above 20.5: the controller
    # reads the saturated eps = +34.5388 and u = -0.01 * 34.5388; y stays inside and decides.
    noise = cb.PiecewiseConstant([0.0, 0.1], [1.0, 0.0])
    ctrl = eps_gain(0.01) if h is None else cb.sampled(eps_gain(0.01), h)
    clsys = cb.closed_loop(linear_integrator(), PHI, ctrl)
    resp = cb.simulate(clsys, np.linspace(0, 0.3, 31), x0=[19.75], measurement_noise=noise)
    cap = float(saturation_limit(PHI, 0.0)[0])
    np.testing.assert_allclose(cap, np.log((1 - 1e-15) / 1e-15), rtol=1e-12)
    u, t = resp.signal("u")[0], resp.time
    np.testing.assert_allclose(u[t < 0.1 - 1e-9], -0.01 * cap, rtol=1e-12)
    assert resp.inside
    # during the pulse y falls at the saturated rate: y(0.1) = 19.75 - 0.1 * 0.01 * cap
    np.testing.assert_allclose(resp.signal("y")[0, 10], 19.75 - 0.001 * cap, atol=1e-9)
    assert np.all(resp.signal("eps")[0] < 1.0)   # the response's eps is the true one


# -- the searches --------------------------------------------------------------------------
def test_smallest_input_limit_brackets_the_threshold():
    res = cb.smallest_input_limit(linear_integrator(), PHI, eps_gain(2.0), 3.0, f=0.5,
                                  x0=[19.75], resolution=1e-2)
    lo, hi = res.bracket
    assert hi == res.value == float(res) and hi - lo <= 1e-2 * hi
    held = {v: ok for v, ok, _ in res.tried}
    assert held[hi] and not held[lo]
    assert all(ok == (v >= hi) for v, ok in held.items() if np.isfinite(v))
    assert res.simulations == len(res.tried)
    # a matched constant disturbance: no limit below 0.5 holds for ever; over 3 s less suffices,
    # and the threshold is the one at which y reaches the bound at t = 3
    limited = cb.closed_loop(linear_integrator(), PHI, eps_gain(2.0), u_limits=(-lo, lo))
    assert not cb.simulate(limited, 3.0, x0=[19.75], f=0.5, on_exit="return").inside
    assert 0.2 < res.value < 0.5


def test_largest_sample_period_and_cases():
    f = cb.FunctionSignal(lambda t: np.sin(4 * t))
    res = cb.largest_sample_period(linear_integrator(), PHI, eps_gain(2.0), 3.0,
                                   cases=[(f, [19.75]), (None, [20.3])], resolution=0.02)
    h, fail = res.bracket
    assert res.value == h and fail - h <= 0.02 * h
    held = {v: ok for v, ok, _ in res.tried}
    assert held[h] and not held[fail]
    values, margins = res.margins()
    assert np.all(np.diff(values) > 0) and margins.size == values.size


# -- bad input -----------------------------------------------------------------------------
@pytest.mark.parametrize("h,match", [(0.0, "h must be a finite sampling period > 0"),
                                     (-1.0, "h must be"), (np.inf, "h must be"),
                                     ("0.1", "h must be")])
def test_bad_period(h, match):
    with pytest.raises(ValueError, match=match):
        cb.sampled(eps_gain(1.0), h)


def test_bad_sampled_and_discrete_controllers():
    with pytest.raises(ValueError, match="is continuous-time: give its sampling period"):
        cb.sampled(eps_gain(1.0))
    disc = ct.ss([[0.5]], [[1.0]], [[1.0]], [[0.0]], dt=0.1, inputs=["eps[0]"],
                 outputs=["u[0]"], name="d")
    with pytest.raises(ValueError, match=r"dt=0\.1, which disagrees with h=0\.2"):
        cb.sampled(disc, 0.2)
    undefined = ct.ss([[0.5]], [[1.0]], [[1.0]], [[0.0]], dt=True, inputs=["eps[0]"],
                      outputs=["u[0]"], name="d")
    with pytest.raises(ValueError, match="dt=True: give its sampling period"):
        cb.closed_loop(linear_integrator(), PHI, undefined)
    assert cb.sampled(undefined, 0.1).h == 0.1
    long = cb.closed_loop(linear_integrator(), PHI, cb.sampled(eps_gain(1.0), 2.0))
    with pytest.raises(ValueError, match="h=2.0 is longer than the horizon 1.0"):
        cb.simulate(long, 1.0, x0=[19.75])


@pytest.mark.parametrize("limits,match", [
    ((1.0, 1.0), r"u_min < u_max; at t=0 u_min\[0\] = 1 >= u_max\[0\] = 1"),
    ((2.0, -2.0), "u_min < u_max"),
    (([-1.0, -1.0], 1.0), r"one entry per plant input \(1\)"),
    ((-1.0,), r"a pair \(u_min, u_max\)"),
])
def test_bad_limits(limits, match):
    with pytest.raises(ValueError, match=match):
        cb.closed_loop(linear_integrator(), PHI, eps_gain(1.0), u_limits=limits)


def test_bad_limits_in_time_anti_windup_and_noise():
    crossing = cb.closed_loop(linear_integrator(), PHI, eps_gain(1.0),
                              u_limits=(lambda t: -1.0 + t, 0.5))
    with pytest.raises(ValueError, match=r"at t=1\.5\d* u_min\[0\]"):
        cb.simulate(crossing, 3.0, x0=[19.75])
    with pytest.raises(ValueError, match="anti_windup must be one of"):
        cb.closed_loop(linear_integrator(), PHI, _pi(), u_limits=(-1, 1), anti_windup="clamp")
    with pytest.raises(ValueError, match="needs a tracking time tracking_time > 0"):
        cb.closed_loop(linear_integrator(), PHI, _pi(), u_limits=(-1, 1),
                       anti_windup="back-calculation")
    clsys = cb.closed_loop(linear_integrator(), PHI, eps_gain(1.0))
    with pytest.raises(ValueError, match=r"measurement_noise must have size 1 .* got a signal of size 2"):
        cb.simulate(clsys, 1.0, x0=[19.75], measurement_noise=cb.ConstantSignal([0.0, 0.0]))
    with pytest.raises(TypeError, match="measurement_noise must be None or a cb.Signal"):
        cb.simulate(clsys, 1.0, x0=[19.75], measurement_noise=0.1)


def test_bad_search_arguments():
    with pytest.raises(ValueError, match="resolution must be a relative width in"):
        cb.smallest_input_limit(linear_integrator(), PHI, eps_gain(1.0), 1.0, x0=[19.75],
                                resolution=0.0)
    with pytest.raises(ValueError, match="the loop without input limits already leaves"):
        cb.smallest_input_limit(linear_integrator(), PHI, eps_gain(0.01), 2.0, f=5.0,
                                x0=[19.75])
    with pytest.raises(ValueError, match="x0 is required"):
        cb.largest_sample_period(linear_integrator(), PHI, eps_gain(1.0), 1.0)


# -- the bound on |u| a certificate implies -------------------------------------------------
@pytest.mark.parametrize("a,c,d", [(-2.0, 3.0, -1.0), (-0.5, -1.0, 0.0)])
def test_certified_input_bound_of_a_filter_is_its_l1_gain(a, c, d):
    # u = (c/(p - a) + d) eps: L1 gain |d| + |c|/|a|; with |eps| <= 2 the bound is twice that
    ctrl = ct.ss([[a]], [[1.0]], [[c]], [[d]], inputs=["eps[0]"], outputs=["u[0]"], name="f")
    bound = cb.certified_input_bound(ctrl, PHI, 3.0, eps_bound=2.0)
    assert bound.derivable and not bound.reason
    np.testing.assert_allclose(bound.value, [2 * (abs(d) + abs(c) / abs(a))], rtol=1e-7)


def test_certified_input_bound_output_feedback_and_refusals():
    ctrl = cb.output_feedback([[0.5]], [[-2.0]])
    bound = cb.certified_input_bound(ctrl, PHI, 3.0, eps_bound=1.5)
    np.testing.assert_allclose(bound.value, [0.5 * 20.5 + 2.0 * 1.5])   # |y| <= 20.5 here
    state = cb.state_feedback([[1.0]], [[1.0]], [[1.0]], 1.0)    # Dx = -(LB)^-1 L A = -1
    refused = cb.certified_input_bound(state, PHI, 3.0, eps_bound=1.0)
    assert not refused.derivable and refused.value is None and "reads the plant state" in refused.reason
    assert "no certificate bounds eps" in cb.certified_input_bound(ctrl, PHI, 3.0,
                                                                    eps_bound=None).reason
    unstable = ct.ss([[0.1]], [[1.0]], [[1.0]], [[0.0]], inputs=["eps[0]"], outputs=["u[0]"],
                     name="g")
    assert "not Hurwitz" in cb.certified_input_bound(unstable, PHI, 3.0, eps_bound=1.0).reason


def test_sweep_simulates_limited_and_sampled_loops_case_by_case():
    # the batch path knows neither limits nor sampling: such loops are simulated one by one
    def build(p):
        ctrl = eps_gain(2.0) if p["h"] == 0 else cb.sampled(eps_gain(2.0), p["h"])
        return cb.closed_loop(linear_integrator(), PHI, ctrl, u_limits=(-p["U"], p["U"])), [20.2]

    res = cb.sweep(build, {"U": [0.3, 2.0], "h": [0.0, 0.05]}, 2.0, f=0.5, sampler="grid",
                   progress=False)
    for i in range(len(res)):
        case = res.case(i)
        clsys, x0 = build(case.params)
        resp = cb.simulate(clsys, 2.0, x0=x0, f=0.5, on_exit="return", method="Radau")
        assert case.inside == resp.inside
        np.testing.assert_allclose(case.min_margin, resp.min_margin, rtol=1e-5, atol=1e-7)


@pytest.mark.parametrize("order", [["u[0]", "f[0]"], ["f[0]", "u[0]"]], ids=["u-first", "f-first"])
def test_limited_linear_law_equals_the_same_law_as_functions(order):
    """The law path (one product, then sat) and the functions path give the same limited loop."""
    def update(t, x, v, p):
        u, f = (v[0], v[1]) if order[0] == "u[0]" else (v[1], v[0])
        return [x[1], -0.5 * x[1] + u + f]

    plant = ct.nlsys(update, lambda t, x, v, p: [x[0]], states=2, inputs=order,
                     outputs=["y[0]"], name="plant")
    law = cb.output_feedback([[-0.5]], [[-3.0]])                  # u = K1 y + K2 eps, (5_2)
    same = ct.nlsys(None, lambda t, x, u, p: [-0.5 * u[0] - 3.0 * u[1]],
                    inputs=["y[0]", "eps[0]"], outputs=["u[0]"], name="same_functions")
    assert cb.closed_loop(plant, PHI, law, u_limits=(-0.6, 0.6)).spec.law is not None
    f = cb.FunctionSignal(lambda t: 0.8 * np.sin(2.0 * t))
    runs = [cb.simulate(cb.closed_loop(plant, PHI, c, u_limits=(-0.6, 0.6)), 6.0, x0=[19.8, 0.0],
                        f=f, on_exit="return", **TIGHT) for c in (law, same)]
    assert runs[0].saturated.any() and runs[0].inside == runs[1].inside
    np.testing.assert_allclose(runs[0].signal("y"), runs[1].signal("y"), atol=1e-7)
    np.testing.assert_allclose(runs[0].signal("u"), runs[1].signal("u"), atol=1e-6)
    assert np.all(np.abs(runs[0].signal("u")) <= 0.6 + 1e-12)
