"""The eps-coordinate engine on the user's own python-control systems.

Plants and controllers typed by hand with ``ct.nlsys``, ``ct.ss``, ``ct.tf``
and ``ct.interconnect`` must give the same responses as ctrlbounds' blocks,
agree with ``ct.input_output_response`` far from the bounds, locate exits
at their closed-form times, and refuse bad blocks with messages that name
the block, the time and the state.
"""

import control as ct
import numpy as np
import pytest

import ctrlbounds as cb
import _examples as ex

TIGHT = dict(rtol=1e-10, atol=1e-12)


# -- plants typed by hand ------------------------------------------------------------------
def nl_linear_plant(A, B, L, D, *, state_outputs=True, name="user_plant"):
    """``x' = A x + B u + D f, y = L x`` as a plain ct.nlsys (no ``.model``)."""
    A, B, L, D = (np.asarray(M, float) for M in (A, B, L, D))
    n, m, v, l_ = A.shape[0], B.shape[1], L.shape[0], D.shape[1]

    def updfcn(t, x, u, params):
        return A @ x + B @ u[:m] + D @ u[m:]

    def outfcn(t, x, u, params):
        return np.concatenate([L @ x, x]) if state_outputs else L @ x

    outputs = [f"y[{k}]" for k in range(v)] + ([f"x[{i}]" for i in range(n)] if state_outputs else [])
    return ct.nlsys(updfcn, outfcn, states=n, name=name,
                    inputs=[f"u[{i}]" for i in range(m)] + [f"f[{j}]" for j in range(l_)],
                    outputs=outputs)


def nl_sector_plant(name="user_plant"):
    """Example 6's plant (5_1) with its sector term ``G sin(x)`` typed by hand."""
    A, B, L, D, G = ex.A6, ex.B6, ex.L6, ex.D6, ex.G6

    def updfcn(t, x, u, params):
        return A @ x + G @ np.sin(x) + B @ u[:2] + D @ u[2:]

    return ct.nlsys(updfcn, lambda t, x, u, params: L @ x, states=3, name=name,
                    inputs=["u[0]", "u[1]", "f[0]"], outputs=["y[0]", "y[1]"])


def user_loop(name):
    """The paper's Example `name` with the plant typed by hand, ctrlbounds' controller."""
    if name == "example5":
        return ex.example5().phi, nl_linear_plant(ex.A5, ex.B5, ex.L5, ex.D5), \
            cb.state_feedback(ex.A5, ex.B5, ex.L5, 1.0), ex.X05
    if name == "example6":
        loop = ex.example6()
        return loop.phi, nl_sector_plant(), cb.output_feedback(ex.K1_6, ex.K2_6), ex.X06
    loop = ex.example7()
    return loop.phi, nl_linear_plant(ex.A7, ex.B7, ex.L7, ex.D7, state_outputs=False), \
        loop.clsys.spec.controller, ex.X07


@pytest.mark.parametrize("noisy", [False, True], ids=["f=0", "noise"])
@pytest.mark.parametrize("name", ["example5", "example6", "example7"])
def test_user_plant_equals_ctrlbounds_blocks(name, noisy):
    phi, plant, ctrl, x0 = user_loop(name)
    clsys = cb.closed_loop(plant, phi, ctrl)
    assert clsys.spec.path == "functions" and clsys.spec.plant_dynamics.linear_output
    T = np.linspace(0.0, 5.0, 501)
    f = ex.disturbance(5.0) if noisy else None
    got = cb.simulate(clsys, T, f, x0, **TIGHT)
    want = cb.simulate(ex.loop(name).clsys, T, f, x0, **TIGHT)
    assert got.inside and want.inside and got.path == "functions" and want.path == "matrix"
    np.testing.assert_allclose(got.signal("y"), want.signal("y"), rtol=0, atol=1e-7)
    np.testing.assert_allclose(got.signal("u"), want.signal("u"), rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(got.margin, want.margin, rtol=0, atol=1e-7)
    np.testing.assert_array_equal(got.drift, 0.0)


def test_statespace_and_transfer_function_plants_take_the_matrix_path():
    """``ct.ss`` and ``ct.tf`` plants become matrices; Example 7's response is unchanged."""
    want = cb.simulate(ex.loop("example7").clsys, 5.0, ex.smooth_disturbance, ex.X07, **TIGHT)
    ctrl = ex.loop("example7").clsys.spec.controller
    phi = ex.loop("example7").phi
    ss_plant = ct.ss(ex.A7, np.hstack([ex.B7, ex.D7]), ex.L7, 0, inputs=["u[0]", "f[0]"],
                     outputs=["y[0]"], name="ss_plant")
    got = cb.simulate(cb.closed_loop(ss_plant, phi, ctrl), 5.0, ex.smooth_disturbance, ex.X07, **TIGHT)
    assert got.path == "matrix"
    np.testing.assert_allclose(got.signal("y"), want.signal("y"), rtol=0, atol=1e-9)
    # 1/(p+1)^3 from u to y: a third-order plant of relative degree 3 in controllable form
    tf_plant = ct.tf([1.0], [1.0, 3.0, 3.0, 1.0], inputs="u[0]", outputs="y[0]", name="tf_plant")
    spec = cb.closed_loop(tf_plant, phi, ctrl).spec
    assert spec.fusable and spec.model.n == 3
    np.testing.assert_allclose(np.sort(np.linalg.eigvals(spec.model.A).real), [-1, -1, -1], atol=1e-4)


def test_user_plant_and_controller_agree_with_input_output_response():
    """A pendulum with a time-varying nonlinear controller, far from the bounds."""
    pendulum = ct.nlsys(
        lambda t, x, u, p: [x[1], -p["g"] * np.sin(x[0]) - 0.2 * x[1] + u[0] + u[1]],
        lambda t, x, u, p: [x[0] + 0.5 * x[1]], states=2, params={"g": 9.81},
        inputs=["u[0]", "f[0]"], outputs=["y[0]"], name="pendulum")
    ctrl = ct.nlsys(None, lambda t, x, u, p: [-(2 + np.sin(t)) * np.sinh(u[0] / 2)],
                    inputs=["eps[0]"], outputs=["u[0]"], name="ctrl")
    corridor = cb.reference_corridor(lambda t: 0.3 * np.sin(t), 2.0) if hasattr(cb, "reference_corridor") \
        else cb.Corridor(lambda t: 0.3 * np.sin(t) - 2, lambda t: 0.3 * np.sin(t) + 2)
    clsys = cb.closed_loop(pendulum, cb.eps_transform(corridor), ctrl)
    T = np.linspace(0.0, 4.0, 401)
    resp = cb.simulate(clsys, T, lambda t: 0.1 * np.cos(2 * t), [0.2, 0.0], **TIGHT)
    source = ct.nlsys(None, lambda t, x, u, p: [0.1 * np.cos(2 * t)], inputs=0, outputs=["f[0]"],
                      name="source")
    closed = ct.interconnect([clsys, source], inplist=[], outlist=clsys.output_labels)
    ref = ct.input_output_response(closed, T, 0, [0.2, 0.0], solve_ivp_kwargs=TIGHT,
                                   solve_ivp_method="LSODA")
    assert resp.inside and resp.min_margin > 0.5
    np.testing.assert_allclose(resp.outputs, ref.outputs, rtol=0, atol=1e-6)


def test_params_reach_the_user_functions():
    plant = ct.nlsys(lambda t, x, u, p: [p["a"] * x[0] + u[0]], lambda t, x, u, p: [x[0]],
                     states=1, params={"a": 0.0}, inputs=["u[0]"], outputs=["y[0]"], name="p")
    ctrl = ct.nlsys(None, lambda t, x, u, p: [0.0 * u[0]], inputs=["eps[0]"], outputs=["u[0]"],
                    name="c")
    clsys = cb.closed_loop(plant, cb.eps_transform(cb.Corridor(0.0, 10.0)), ctrl)
    resp = cb.simulate(clsys, np.linspace(0, 1, 11), x0=[1.0], params={"a": 1.0}, **TIGHT)
    np.testing.assert_allclose(resp.signal("y")[0], np.exp(resp.time), rtol=1e-8)


# -- exits against closed forms -------------------------------------------------------------
def _open_loop(updfcn, outfcn, corridor, n=1, sigmoid="logistic"):
    plant = ct.nlsys(updfcn, outfcn, states=n, inputs=["u[0]"], outputs=["y[0]"], name="plant")
    ctrl = ct.nlsys(None, lambda t, x, u, p: [0.0 * u[0]], inputs=["eps[0]"], outputs=["u[0]"],
                    name="ctrl")
    return cb.closed_loop(plant, cb.eps_transform(corridor, sigmoid), ctrl)


@pytest.mark.parametrize("sigmoid", ["logistic", "rational", "exponential"])
@pytest.mark.parametrize("method", ["LSODA", "RK45", "Radau", "BDF"])
def test_riccati_plant_exits_at_pi_over_4(method, sigmoid):
    """``x' = 1 + x^2`` from 0 is ``tan t``: it leaves ``(-1, 1)`` at ``t = pi/4``.

    BDF (order <= 5, variable) stops a few 1e-8 early on the rational sigmoid, whose
    eps' grows like eps^2: its steps reach the float spacing at 1e-8 of the width.
    """
    clsys = _open_loop(lambda t, x, u, p: [1 + x[0] ** 2 + u[0]], lambda t, x, u, p: [x[0]],
                       cb.Corridor(-1.0, 1.0), sigmoid=sigmoid)
    with pytest.raises(cb.CorridorExit) as info:
        cb.simulate(clsys, 2.0, x0=[0.0], method=method, **TIGHT)
    tol = 1e-7 if method == "BDF" else 1e-8
    np.testing.assert_allclose(info.value.t, np.pi / 4, rtol=0, atol=tol)
    resp = info.value.response
    assert resp.time[-1] == resp.t_exit and np.all(resp.margin >= 0)
    np.testing.assert_allclose(resp.signal("y")[0, :-1], np.tan(resp.time[:-1]), atol=1e-7)


def test_nonlinear_output_exit_and_drift():
    """``x' = 1``, ``y = x^3`` from 0 leaves ``(-1, 8)`` when x = 2 (t = 2); drift stays tiny."""
    clsys = _open_loop(lambda t, x, u, p: [1.0 + u[0]], lambda t, x, u, p: [x[0] ** 3],
                       cb.Corridor(-1.0, 8.0))
    spec = clsys.spec
    assert not spec.plant_dynamics.linear_output
    resp = cb.simulate(clsys, 3.0, x0=[0.0], on_exit="return", **TIGHT)
    np.testing.assert_allclose(resp.t_exit, 2.0, rtol=0, atol=1e-8)
    np.testing.assert_allclose(resp.signal("y")[0], resp.time ** 3, atol=1e-6)
    assert resp.drift.shape == resp.margin.shape and np.max(resp.drift) < 1e-7


def test_declared_nonlinear_output_equals_exact_coordinates():
    """Forcing the (x, eps) form on a linear output gives the same y, with a small drift."""
    phi, plant, ctrl, x0 = user_loop("example5")
    exact = cb.simulate(cb.closed_loop(plant, phi, ctrl), 3.0, x0=x0, **TIGHT)
    forced = cb.simulate(cb.closed_loop(plant, phi, ctrl, output="nonlinear"), 3.0, x0=x0, **TIGHT)
    np.testing.assert_allclose(forced.signal("y"), exact.signal("y"), rtol=0, atol=1e-7)
    assert 0 < np.max(forced.drift) < 1e-6


# -- bad blocks ----------------------------------------------------------------------------
def _ctrl():
    return ct.nlsys(None, lambda t, x, u, p: [-u[0]], inputs=["eps[0]"], outputs=["u[0]"],
                    name="ctrl")


PHI = cb.eps_transform(cb.Corridor(-1.0, 1.0))


@pytest.mark.parametrize(
    "plant, match",
    [
        (ct.nlsys(lambda t, x, u, p: u, lambda t, x, u, p: x, states=1, inputs=["u[0]"],
                  outputs=["z[0]"], name="noy"),
         r"^the plant 'noy' has no outputs y\[k\] \(its outputs are \['z\[0\]'\]\)"),
        (ct.nlsys(lambda t, x, u, p: u, lambda t, x, u, p: x + u, states=1, inputs=["u[0]"],
                  outputs=["y[0]"], name="feed"),
         r"^the output y of the plant 'feed' depends directly on its input 'u\[0\]' \(direct "
         r"feedthrough: relative degree 0"),
        (ct.ss([[-1.0]], [[1.0]], [[1.0]], [[0.5]], inputs=["u[0]"], outputs=["y[0]"], name="ssd"),
         r"^the plant 'ssd' has direct feedthrough from u to y"),
        (ct.nlsys(lambda t, x, u, p: u, lambda t, x, u, p: x, states=1, inputs=["force"],
                  outputs=["y[0]"], name="named"),
         r"^the plant 'named' has inputs \['force'\] that are neither controls u\[i\] nor "
         r"disturbances f\[j\]"),
        (ct.nlsys(lambda t, x, u, p: [u[0], u[0]], lambda t, x, u, p: x, states=2,
                  inputs=["u[0]"], outputs=["y[0]", "y[1]"], name="two"),
         r"^the plant has 2 outputs y but the corridor has 1 channels"),
    ],
)
def test_bad_plants_are_refused_at_construction(plant, match):
    with pytest.raises(ValueError, match=match):
        cb.closed_loop(plant, PHI, _ctrl())


def test_controller_reading_a_missing_signal():
    plant = nl_linear_plant([[0.0]], [[1.0]], [[1.0]], np.zeros((1, 0)), state_outputs=False)
    ctrl = ct.nlsys(None, lambda t, x, u, p: [-u[0]], inputs=["speed"], outputs=["u[0]"], name="c")
    with pytest.raises(ValueError, match=r"^the controller 'c' reads \['speed'\], which neither "
                                         r"the plant nor the transform provides"):
        cb.closed_loop(plant, PHI, ctrl)


def _failing_plant(updfcn, name="bad"):
    return ct.nlsys(updfcn, lambda t, x, u, p: [x[0]], states=1, inputs=["u[0]"],
                    outputs=["y[0]"], name=name)


@pytest.mark.timeout(60)
@pytest.mark.parametrize(
    "updfcn, match",
    [
        (lambda t, x, u, p: [np.nan if t > 0.5 else 0.0 * u[0]],
         r"^the update function of the plant 'bad' returned a non-finite value \[nan\] at "
         r"t=(0\.[5-9]|1)\d*, state \[0\.1\]$"),
        (lambda t, x, u, p: [0.0, 0.0],
         r"^the update function of the plant 'bad' must return 1 real value\(s\), got 2"),
        (lambda t, x, u, p: [1 / 0 if t > 0.5 else 0.0],
         r"^the update function of the plant 'bad' raised ZeroDivisionError: division by zero "
         r"\(at t=(0\.[5-9]|1)\d*, state \[0\.1\], inputs \[0\]\)$"),
        (lambda t, x, u, p: [1j * x[0]],
         r"^the update function of the plant 'bad' must return 1 real value\(s\), got 1 of "
         r"dtype complex128"),
    ],
)
def test_bad_update_functions_name_block_time_and_state(updfcn, match):
    clsys = cb.closed_loop(_failing_plant(updfcn), PHI, ct.nlsys(
        None, lambda t, x, u, p: [0.0 * u[0]], inputs=["eps[0]"], outputs=["u[0]"], name="c"))
    with pytest.raises(cb.BlockError, match=match):
        cb.simulate(clsys, 1.0, x0=[0.1])


def test_controller_returning_nan_is_named():
    plant = _failing_plant(lambda t, x, u, p: [u[0]], name="p")
    ctrl = ct.nlsys(None, lambda t, x, u, p: [np.sqrt(-1.0) if t > 0.25 else -u[0]],
                    inputs=["eps[0]"], outputs=["u[0]"], name="sqrt_ctrl")
    with np.errstate(invalid="ignore"):
        with pytest.raises(cb.BlockError, match=r"^the output u of the controller 'sqrt_ctrl' "
                                                r"returned a non-finite value \[nan\] at t=0\.25"):
            cb.simulate(cb.closed_loop(plant, PHI, ctrl), 1.0, x0=[0.1])


# -- sweeps over user plants ----------------------------------------------------------------
def _pendulum_case(p):
    """A damped pendulum of uncertain gravity and damping, a controller on eps (module level: picklable)."""
    pendulum = ct.nlsys(
        lambda t, x, u, q: [x[1], -q["g"] * np.sin(x[0]) - q["c"] * x[1] + u[0]],
        lambda t, x, u, q: [x[0] + 0.5 * x[1]], states=2, params={"g": p["g"], "c": p["c"]},
        inputs=["u[0]"], outputs=["y[0]"], name="pendulum")
    ctrl = ct.nlsys(None, lambda t, x, u, q: [-4.0 * np.tanh(u[0])], inputs=["eps[0]"],
                    outputs=["u[0]"], name="ctrl")
    phi = cb.eps_transform(cb.Corridor(-0.6, 0.6))
    return cb.closed_loop(pendulum, phi, ctrl), [0.3, 0.0]


SPACE = {"g": (5.0, 15.0), "c": (0.0, 0.5)}


def _loop_of_simulate(rows, T):
    out = []
    for params in rows:
        clsys, x0 = _pendulum_case(params)
        out.append(cb.simulate(clsys, T, x0=x0, on_exit="return"))
    return out


@pytest.mark.timeout(300)
@pytest.mark.parametrize("executor", [None, "processes"])
def test_sweep_over_user_plants_equals_a_loop(executor):
    from concurrent.futures import ProcessPoolExecutor

    T = np.linspace(0.0, 3.0, 301)
    pool = ProcessPoolExecutor(2) if executor else None
    try:
        result = cb.sweep(_pendulum_case, SPACE, T, n=8, progress=False, executor=pool, chunk_size=4)
    finally:
        if pool is not None:
            pool.shutdown()
    assert list(result.path) == ["simulate"] * 8
    rows = [{name: result.params[name][i] for name in SPACE} for i in range(8)]
    for i, resp in enumerate(_loop_of_simulate(rows, T)):
        assert result.inside[i] == resp.inside
        assert result.min_margin[i] == resp.min_margin


# -- corridors around a reference with kinks --------------------------------------------------
REFERENCE = ([0.0, 1.0, 2.0, 4.0], [0.0, 0.0, 1.0, 1.0])  # kinks at 1 and 2


def _tracking_case(p, offset=0.0):
    """A scalar plant tracking a piecewise-linear reference, Theorem 2's law (the batch path)."""
    A, B, L = [[p["a"]]], [[1.0]], [[1.0]]
    times, values = REFERENCE
    phi = cb.eps_transform(cb.reference_corridor((times, np.add(values, offset)), 0.2))
    return (cb.closed_loop(cb.linear_plant(A, B, L), phi, cb.state_feedback(A, B, L, 3.0)),
            [offset + 0.05])


@pytest.mark.timeout(120)
@pytest.mark.parametrize("offset", [0.0, 1e3])
def test_reference_with_kinks_sweep_equals_simulate(offset):
    """The kinks of the reference are restart points of both integrators."""
    def build(p):
        return _tracking_case(p, offset)

    T = np.linspace(0.0, 4.0, 401)
    result = cb.sweep(build, {"a": (-1.0, 1.0)}, T, n=4, progress=False, **TIGHT)
    assert list(result.path) == ["batch"] * 4 and result.fraction_inside == 1.0
    for i in range(4):
        clsys, x0 = build({"a": result.params["a"][i]})
        resp = cb.simulate(clsys, T, x0=x0, **TIGHT)
        assert resp.inside
        np.testing.assert_allclose(result.min_margin[i], resp.min_margin, rtol=1e-6)
    clsys, x0 = build({"a": 0.5})
    resp = cb.simulate(clsys, T, x0=x0, **TIGHT)
    # after the ramp, eps -> 0 exponentially: y tends to the reference
    np.testing.assert_allclose(resp.signal("y")[0, -1], offset + 1.0, atol=1e-3)
