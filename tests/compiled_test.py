"""The compiled evaluators equal the array ones they replace in the right-hand side.

``Corridor.compile()`` and ``EpsTransform.compile()`` are what the
simulator calls at every step (one float ``t``, Python floats); the array
methods (``Corridor.evaluate``, ``EpsTransform.evaluate``) are what
everything else uses.  Every shape of bound is compared at random times,
at the kinks and within a difference step of them, at offsets far from
zero, and with one and two channels.  The controller's output on the
response's grid (called once on arrays when the user's function allows it)
is compared with the function called point by point.
"""

import control as ct
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import ctrlbounds as cb
from _transforms import Delegating
from ctrlbounds.corridors.bounds import FD_STEP


def _ramp(t):
    return 1.0 + 0.5 * np.minimum(np.maximum(np.asarray(t) - 2.0, 0.0), 3.0)


def _ramp_slope(t):
    t = np.asarray(t)
    return 0.5 * ((t >= 2.0) & (t < 5.0))


CORRIDORS = {
    "reference samples": lambda c: cb.reference_corridor(
        ([0.0, 2.0, 5.0, 20.0], [c, c + 1.0, c + 1.0, c - 2.0]), 0.3, 0.7),
    "reference callable with derivative": lambda c: cb.reference_corridor(
        lambda t: c + _ramp(t), 0.2, dreference=_ramp_slope, kinks=[2.0, 5.0]),
    "reference callable, central difference": lambda c: cb.reference_corridor(
        lambda t: c + np.sin(t), 0.2),
    "reference callable with kinks, central difference": lambda c: cb.reference_corridor(
        lambda t: c + _ramp(t), 0.2, kinks=[2.0, 5.0]),
    "reference, margins in time": lambda c: cb.reference_corridor(
        c + cb.sinusoid(1.0, 0.5), cb.funnel(2.0, 0.3, 0.4), 0.5),
    "two channels, shared reference": lambda c: cb.reference_corridor(
        ([0.0, 3.0, 20.0], [[c, c + 1.0, c], [-c, -c, 1.0 - c]]), [0.2, 0.4], [0.3, 0.1]),
    "one reference, two margins": lambda c: cb.reference_corridor(c + cb.sinusoid(1.0, 2.0),
                                                                  [0.2, 0.4]),
    "funnel scaled (2_9)": lambda c: cb.scaled_corridor(cb.funnel(4.01, 0.1, 0.5) + c, 0.8, 1.0)
    if c == 0.0 else cb.Corridor(c - cb.funnel(4.01, 0.1, 0.5), c + cb.funnel(4.01, 0.1, 0.5)),
    "user callables": lambda c: cb.Corridor(lambda t: c - 1.0 - np.exp(-t), c + 1.0),
    "piecewise with kinks": lambda c: cb.Corridor(
        cb.piecewise([cb.sinusoid(2.0, 1.0, c - 0.2, cos=True), c + 1.8], [2 * np.pi]),
        cb.piecewise([cb.sinusoid(2.0, 1.0, c + 0.2, cos=True), c + 2.2], [2 * np.pi])),
    "Example 6's (5_11)": lambda c: cb.Corridor(*(b + c for b in cb.corridor_5_11(2.0).bounds)),
}
KINKS = [2.0, 5.0, 3.0, 2 * np.pi]
OFFSETS = [0.0, 1e3, 1e6]


def _times():
    near = [k + s * f * FD_STEP * max(1.0, k) for k in KINKS for s in (-1, 1) for f in (0.0, 0.5, 1.5)]
    return sorted(set([0.0, 0.1, 1.0, 19.9] + KINKS + near))


def _corridor(name, offset):
    return CORRIDORS[name](offset)


def _close(compiled, arrays, scale):
    np.testing.assert_allclose(np.array(compiled, dtype=float), arrays, rtol=1e-12,
                               atol=1e-12 * (1.0 + scale))


@pytest.mark.parametrize("offset", OFFSETS)
@pytest.mark.parametrize("name", list(CORRIDORS))
def test_compiled_corridor_equals_evaluate(name, offset):
    corridor = _corridor(name, offset)
    bounds = corridor.compile()
    for t in _times():
        got = bounds(float(t))
        want = corridor.evaluate(float(t))
        assert all(isinstance(part, tuple) and len(part) == corridor.v for part in got)
        for g, w in zip(got, want):
            _close(g, w, offset)


@settings(max_examples=60, deadline=None)
@given(t=st.floats(0.0, 20.0), name=st.sampled_from(list(CORRIDORS)),
       offset=st.sampled_from(OFFSETS))
def test_compiled_corridor_equals_evaluate_anywhere(t, name, offset):
    corridor = CORRIDORS[name](offset)
    for g, w in zip(corridor.compile()(t), corridor.evaluate(t)):
        _close(g, w, offset)


def test_a_shared_reference_is_evaluated_once_per_call():
    calls = []

    def r(t):
        calls.append(t)
        return 5.0 + np.sin(t)

    corridor = cb.reference_corridor(r, 0.5, dreference=np.cos)
    bounds = corridor.compile()
    calls.clear()
    lo, up, dlo, dup = bounds(1.3)
    assert calls == [1.3]
    assert (lo[0], up[0]) == (5.0 + np.sin(1.3) - 0.5, 5.0 + np.sin(1.3) + 0.5)
    assert dlo == dup == (np.cos(1.3),)


def test_a_compiled_user_bound_that_fails_names_itself():
    corridor = cb.reference_corridor(lambda t: np.sin(t) if t < 5 else "oops", 0.5,
                                     check_times=np.linspace(0, 4, 41))
    with pytest.raises(ValueError, match=r"reference\(t\)"):
        corridor.compile()(6.0)


@pytest.mark.parametrize("sigmoid", ["logistic", "rational", "exponential"])
@pytest.mark.parametrize("name", ["reference samples", "two channels, shared reference",
                                  "piecewise with kinks"])
@pytest.mark.parametrize("offset", OFFSETS)
def test_compiled_transform_equals_evaluate(sigmoid, name, offset):
    phi = cb.eps_transform(_corridor(name, offset), sigmoid)
    evaluate = phi.compile()
    rng = np.random.default_rng(3)
    for t in _times():
        for eps in [np.zeros(phi.v), rng.normal(size=phi.v) * 5, np.full(phi.v, 40.0),
                    np.full(phi.v, -700.0)]:
            got = evaluate(eps, float(t))
            want = phi.evaluate(eps, float(t))
            for g, w in zip(got, want):
                assert g.shape == (phi.v,)
                _close(g, w, offset)


# -- the controller's output on the response's grid -----------------------------------------


def _plant():
    return ct.nlsys(lambda t, x, u, p: [-x[0] + u[0] + 0.5 * np.sin(t)], lambda t, x, u, p: [x[0]],
                    states=1, inputs=["u[0]"], outputs=["y[0]"], name="plant")


def _writes_into_its_input(t, x, u, p):
    u *= 2.0  # bad manners, but python-control gives every call a fresh vector
    return [-np.tanh(u[0])]


CONTROLLERS = {
    "writes into its input": _writes_into_its_input,
    "vectorizes": lambda t, x, u, p: [-2.0 * np.tanh(u[0]) + 0.1 * np.cos(t)],
    "raises on arrays": lambda t, x, u, p: [-2.0 * u[0] if t >= 0 else 0.0],
    "wrong shape on arrays": lambda t, x, u, p: [-2.0 * float(np.sum(u)) / np.size(u)],
    "right shape, wrong values": lambda t, x, u, p: -u[0] * np.linalg.norm(u) - u,
}


@pytest.mark.parametrize("name", list(CONTROLLERS))
def test_controller_output_on_the_grid_equals_pointwise(name):
    func = CONTROLLERS[name]
    ctrl = ct.nlsys(None, func, inputs=["eps[0]"], outputs=["u[0]"], name="ctrl")
    clsys = cb.closed_loop(_plant(), cb.eps_transform(cb.Corridor(-1.0, 1.0)), ctrl)
    resp = cb.simulate(clsys, np.linspace(0.0, 3.0, 301), x0=[0.2])
    eps, u = resp.signal("eps")[0], resp.signal("u")[0]
    want = [float(np.ravel(func(t, np.zeros(0), np.array([e]), {}))[0])
            for t, e in zip(resp.time, eps)]
    np.testing.assert_allclose(u, want, rtol=1e-10, atol=1e-12)
    y = resp.signal("y")[0]  # eps is still Phi^-1(y): the response was not written into
    np.testing.assert_allclose(clsys.spec.transform.phi(eps[None], resp.time)[0], y, rtol=1e-12)


@pytest.mark.parametrize("user", [False, True])
@pytest.mark.parametrize("sigmoid", ["logistic", "rational", "exponential"])
@pytest.mark.parametrize("offset", OFFSETS)
def test_compile_scalar_equals_evaluate(sigmoid, offset, user):
    phi = cb.eps_transform(_corridor("reference samples", offset), sigmoid)
    phi = Delegating(phi) if user else phi
    scalar = phi.compile_scalar()
    for t in _times():
        for e in [0.0, -3.7, 2.2, 40.0, -700.0]:
            got = scalar(e, float(t))
            assert all(type(g) is float for g in got)
            want = phi.evaluate(np.array([e]), float(t))
            for g, w in zip(got, want):
                _close([g], w, offset)


def test_compile_scalar_is_for_one_channel():
    phi = cb.eps_transform(_corridor("two channels, shared reference", 0.0))
    for transform in (phi, Delegating(phi)):
        with pytest.raises(ValueError, match=r"^compile_scalar is for one channel; this transform has 2$"):
            transform.compile_scalar()


def test_a_user_transform_runs_on_the_engine_like_its_inner_one():
    """The defaults (arrays, then floats) give the engine what the compiled transform does."""
    ctrl = ct.nlsys(None, CONTROLLERS["vectorizes"], inputs=["eps[0]"], outputs=["u[0]"], name="ctrl")
    phi = cb.eps_transform(cb.reference_corridor(lambda t: 1e3 + np.sin(t), 0.5, dreference=np.cos))
    plant = ct.nlsys(lambda t, x, u, p: [-(x[0] - 1e3) + u[0] + np.cos(t)],
                     lambda t, x, u, p: [x[0]], states=1, inputs=["u[0]"], outputs=["y[0]"],
                     name="plant")
    T = np.linspace(0.0, 3.0, 61)
    ours = cb.simulate(cb.closed_loop(plant, phi, ctrl), T, x0=[1e3], rtol=1e-10, atol=1e-12)
    theirs = cb.simulate(cb.closed_loop(plant, Delegating(phi), ctrl), T, x0=[1e3],
                         rtol=1e-10, atol=1e-12)
    assert ours.inside and theirs.inside
    # both are y near 1e3 integrated to rtol 1e-10: they agree far below the corridor's width 1
    np.testing.assert_allclose(theirs.signal("y") - 1e3, ours.signal("y") - 1e3, atol=1e-8)


@pytest.mark.parametrize("sigmoid", ["logistic", "rational", "exponential"])
@pytest.mark.parametrize("name", ["reference samples", "two channels, shared reference"])
@pytest.mark.parametrize("offset", OFFSETS)
def test_compiled_measurement_equals_the_transform_block(sigmoid, name, offset):
    """Inside, within 1e-15 widths of a bound, on it, beyond it and NaN: the block's rule."""
    phi = cb.eps_transform(_corridor(name, offset), sigmoid)
    fast, default = phi.compile_measurement(1e-15), cb.Transform.compile_measurement(phi, 1e-15)
    user = Delegating(phi).compile_measurement(1e-15)  # its own (bisected) eps_max
    block = cb.transform_system(phi)
    for t in [0.0, 1.0, 2.5, 3.0, 19.0]:
        lo, up = phi.corridor.lower(t), phi.corridor.upper(t)
        width = up - lo
        for y in [lo + 0.3 * width, lo + 1e-17 * width, lo, lo - width, up - 1e-16 * width, up,
                  up + 5.0, np.full(phi.v, np.nan)]:
            got, want = fast(y, t), default(y, t)
            np.testing.assert_array_equal(np.isnan(got), np.isnan(want))
            np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-9 * np.abs(want).max(initial=1))
            if not np.any(np.isnan(y)):
                np.testing.assert_allclose(block.output(t, [], y), got, rtol=1e-12)
            if np.all(np.abs(got) < 30.0):  # inside, away from the cap: the same inverse
                np.testing.assert_allclose(user(y, t), got, rtol=1e-12, atol=1e-12)
    limit = cb.blocks.transform_block.saturation_limit(phi)[0]
    assert np.all(np.abs(fast(phi.corridor.lower(0.0) - 1.0, 0.0)) == limit)


def test_measurement_noise_reads_the_saturated_inverse():
    """A noisy loop integrates what a hand-written loop with the same measurement does."""
    from scipy.integrate import solve_ivp

    phi = cb.eps_transform(cb.Corridor(19.0, 20.5))
    plant = ct.nlsys(lambda t, x, u, p: [-(x[0] - 19.75) + u[0]], lambda t, x, u, p: [x[0]],
                     states=1, inputs=["u[0]"], outputs=["y[0]"], name="plant")
    ctrl = ct.nlsys(None, lambda t, x, u, p: [-2.0 * u[0]], inputs=["eps[0]"], outputs=["u[0]"],
                    name="ctrl")
    noise = cb.ConstantSignal([0.05])
    resp = cb.simulate(cb.closed_loop(plant, phi, ctrl), np.linspace(0, 2, 21), x0=[19.7],
                       measurement_noise=noise, rtol=1e-11, atol=1e-12)
    measured = lambda y: float(phi.inverse([y + 0.05], 0.0)[0])  # noqa: E731 - inside here
    sol = solve_ivp(lambda t, x: [-(x[0] - 19.75) - 2.0 * measured(x[0])], (0, 2), [19.7],
                    t_eval=resp.time, rtol=1e-11, atol=1e-12)
    np.testing.assert_allclose(resp.signal("y")[0], sol.y[0], atol=1e-8)


@pytest.mark.parametrize("output", [None, "nonlinear"])
def test_user_functions_that_write_into_their_arguments_do_not_change_the_run(output):
    """python-control gives each call fresh vectors; the engine's views must not leak."""
    def plant_update(t, x, u, p, rude):
        dx = [-0.5 * (x[0] - 1e3) + u[0]]
        if rude:
            x *= 0.0
            u *= 0.0
        return dx

    def ctrl_update(t, xi, u, p, rude):
        dxi = [u[0]]
        if rude:
            xi += 5.0
            u *= 3.0
        return dxi

    def build(rude):
        plant = ct.nlsys(lambda t, x, u, p: plant_update(t, x, u, p, rude),
                         lambda t, x, u, p: [x[0]], states=1, inputs=["u[0]"], outputs=["y[0]"],
                         name="plant")
        ctrl = ct.nlsys(lambda t, xi, u, p: ctrl_update(t, xi, u, p, rude),
                        lambda t, xi, u, p: [-0.2 * xi[0] - 1.5 * u[0]], states=1,
                        inputs=["eps[0]"], outputs=["u[0]"], name="pi")
        phi = cb.eps_transform(cb.reference_corridor(lambda t: 1e3 + 0.2 * np.sin(t), 0.5,
                                                     dreference=lambda t: 0.2 * np.cos(t)))
        return cb.closed_loop(plant, phi, ctrl, output=output)

    T = np.linspace(0.0, 4.0, 81)
    polite, rude = (cb.simulate(build(r), T, x0=[1e3 + 0.1, 0.0]) for r in (False, True))
    assert polite.inside and rude.inside
    np.testing.assert_allclose(rude.states, polite.states, rtol=0, atol=1e-12)
    np.testing.assert_allclose(rude.signal("u"), polite.signal("u"), rtol=0, atol=1e-12)
