"""Closed loops an outside user writes in a notebook, against independent computations.

Each case is a plant and a controller typed by hand (``ct.nlsys``,
``ct.ss``, ``ct.tf``, ``ct.interconnect``) that none of the other test files
builds: MIMO plants with nonlinear output maps defined only on part of the
state space, interconnected plants and controllers, corridors far from zero
with time-varying widths, references with kinks, vector disturbances with
declared pulses, ``params=`` overrides, user functions returning tuples,
columns or numpy scalars, sweeps over user plants.  Every response is checked
against ``scipy.integrate.solve_ivp`` of the same loop written out in the
plant's coordinates (``eps = Phi^-1(y, t)`` evaluated by the transform), a
closed form, or ``ct.input_output_response``.  Several cases are regression
tests of defects they found (named in the test docstrings).
"""

import math
import warnings

import control as ct
import numpy as np
import pytest
from scipy.integrate import solve_ivp

import ctrlbounds as cb

TIGHT = dict(rtol=1e-10, atol=1e-12)
HAND = dict(rtol=1e-12, atol=1e-12, method="DOP853")


def hand_solve(rhs, T, z0, knots=()):
    """``solve_ivp`` of `rhs` on the output times `T`, restarted at the `knots` (kinks, jumps)."""
    edges = [T[0], *[k for k in knots if T[0] < k < T[-1]], T[-1]]
    z, pieces = np.asarray(z0, float), []
    for a, b in zip(edges[:-1], edges[1:]):
        last = b == edges[-1]
        te = T[(T >= a) & ((T <= b) if last else (T < b))]
        sol = solve_ivp(rhs, (a, b), z, t_eval=te, dense_output=True, **HAND)
        assert sol.success, sol.message
        pieces.append(sol.y)
        z = sol.sol(b)
    return np.hstack(pieces)


def static_gain(K, inputs, outputs, name="K"):
    """``u = K eps`` as a ``ct.ss`` with no states (python-control gives it dt=None)."""
    K = np.atleast_2d(np.asarray(K, float))
    return ct.ss(np.zeros((0, 0)), np.zeros((0, K.shape[1])), np.zeros((K.shape[0], 0)), K,
                 inputs=inputs, outputs=outputs, name=name)


# -- 1. two tanks, y = sqrt(level), a static ct.ss gain on eps -------------------------------------
TANK_PHI = cb.eps_transform(cb.Corridor([1.5, 1.0], [2.5, 2.0]))


def tank_update(t, x, u, p):
    q12 = p["k"] * (x[0] - x[1])
    return [-q12 - 0.2 * x[0] + u[0] + p["inflow"], q12 - 0.3 * x[1] + u[1] + 1.0]


def tanks(sqrt, k=0.5, inflow=1.0):
    """Two coupled tanks; the measured outputs are the square roots of the levels."""
    return ct.nlsys(tank_update, lambda t, x, u, p: [sqrt(x[0]), sqrt(x[1])], states=2,
                    params={"k": k, "inflow": inflow}, inputs=["u[0]", "u[1]"],
                    outputs=["y[0]", "y[1]"], name="tanks")


@pytest.mark.parametrize("sqrt", [math.sqrt, np.sqrt], ids=["math.sqrt", "np.sqrt"])
def test_tanks_with_sqrt_outputs_and_a_static_statespace_gain(sqrt):
    """Regression: a static ``ct.ss`` gain (dt=None) was taken for a discrete-time controller
    (``TypeError: float() argument ... 'NoneType'`` deep in cb.sampled), and an output map
    defined for levels >= 0 only was refused at construction (``math.sqrt`` raised at the
    random probe state -23.03) or warned "invalid value encountered in sqrt" (``np.sqrt``).
    """
    gains = np.diag([2.0, 1.0])
    ctrl = static_gain(-gains, ["eps[0]", "eps[1]"], ["u[0]", "u[1]"])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        clsys = cb.closed_loop(tanks(sqrt), TANK_PHI, ctrl)
    assert clsys.spec.sample_period is None and not clsys.spec.plant_dynamics.linear_output
    T = np.linspace(0.0, 3.0, 31)
    resp = cb.simulate(clsys, T, x0=[4.0, 2.0], **TIGHT)

    def rhs(t, x):
        eps = TANK_PHI.inverse(np.sqrt(x), t)
        return tank_update(t, x, -gains @ eps, {"k": 0.5, "inflow": 1.0})

    X = hand_solve(rhs, T, [4.0, 2.0])
    assert resp.inside and resp.min_margin > 0.3
    np.testing.assert_allclose(resp.signal("y"), np.sqrt(X), rtol=0, atol=1e-8)
    np.testing.assert_allclose(resp.signal("u"), -gains @ TANK_PHI.inverse(np.sqrt(X), T),
                               rtol=0, atol=1e-7)


# -- 2. a user PI on eps with a state, a cubic plant near 1e3, a widening corridor ----------------
def test_user_pi_controller_on_a_cubic_plant_near_1e3():
    plant = ct.nlsys(lambda t, x, u, p: [-(x[0] - 1e3) ** 3 + u[0] + u[1]],
                     lambda t, x, u, p: [x[0]], states=1, inputs=["u[0]", "f[0]"],
                     outputs=["y[0]"], name="cubic")
    pi = ct.nlsys(lambda t, x, u, p: [u[0]], lambda t, x, u, p: [-2.0 * u[0] - x[0]], states=1,
                  inputs=["eps[0]"], outputs=["u[0]"], name="pi")
    phi = cb.eps_transform(cb.Corridor(1e3 - 1.0, lambda t: 1e3 + 1.0 + np.exp(-t),
                                       dupper=lambda t: -np.exp(-t)))
    clsys = cb.closed_loop(plant, phi, pi)
    T = np.linspace(0.0, 4.0, 41)
    resp = cb.simulate(clsys, T, lambda t: 0.5 * np.sin(2 * t), [1e3 + 0.5], **TIGHT)

    def rhs(t, z):
        eps = phi.inverse(z[:1], t)[0]
        return [-(z[0] - 1e3) ** 3 - 2.0 * eps - z[1] + 0.5 * np.sin(2 * t), eps]

    Z = hand_solve(rhs, T, [1e3 + 0.5, 0.0])
    assert resp.inside and resp.path == "functions" and resp.min_margin > 0.5
    np.testing.assert_allclose(np.asarray(resp.states), Z, rtol=0, atol=1e-8)


# -- 3. plant = ct.interconnect(actuator, vehicle); controller = ct.interconnect(law, saturation) --
def _vehicle_loop():
    act = ct.nlsys(lambda t, x, u, p: [(u[0] - x[0]) / 0.2], lambda t, x, u, p: [x[0]], states=1,
                   inputs=["u[0]"], outputs=["a"], name="act")
    veh = ct.nlsys(lambda t, x, u, p: [x[1], u[0] - 0.1 * x[1] * abs(x[1]) + u[1]],
                   lambda t, x, u, p: [x[0], x[1]], states=2, inputs=["a", "f[0]"],
                   outputs=["y[0]", "v"], name="veh")
    plant = ct.interconnect([act, veh], inplist=["u[0]", "f[0]"], inputs=["u[0]", "f[0]"],
                            outlist=["veh.y[0]", "veh.v", "act.a"], outputs=["y[0]", "v", "a"],
                            name="plant")
    law = ct.nlsys(None, lambda t, x, u, p: [-3 * u[0] - 2 * u[1] - u[2]],
                   inputs=["eps[0]", "v", "a"], outputs=["w"], name="law")
    sat = ct.nlsys(None, lambda t, x, u, p: [5 * np.tanh(u[0])], inputs=["w"], outputs=["u[0]"],
                   name="sat")
    ctrl = ct.interconnect([law, sat], inplist=["eps[0]", "v", "a"], inputs=["eps[0]", "v", "a"],
                           outlist=["sat.u[0]"], outputs=["u[0]"], name="ctrl")
    phi = cb.eps_transform(cb.reference_corridor(lambda t: np.sin(t), 1.0,
                                                 dreference=lambda t: np.cos(t)))
    return cb.closed_loop(plant, phi, ctrl), phi


def test_interconnected_plant_and_controller():
    clsys, phi = _vehicle_loop()
    spec = clsys.spec
    np.testing.assert_array_equal(spec.plant_dynamics.C, [[0.0, 1.0, 0.0]])  # act's state first
    assert spec.controller_dynamics.reads_plant_outputs
    T = np.linspace(0.0, 3.0, 31)
    x0 = [0.0, 0.1, 0.0]  # actuator, position, speed
    resp = cb.simulate(clsys, T, lambda t: 0.2 * np.cos(t), x0, **TIGHT)

    def rhs(t, x):
        a, pos, vel = x
        eps = phi.inverse(np.array([pos]), t)[0]
        u = 5 * np.tanh(-3 * eps - 2 * vel - a)
        return [(u - a) / 0.2, vel, a - 0.1 * vel * abs(vel) + 0.2 * np.cos(t)]

    X = hand_solve(rhs, T, x0)
    assert resp.inside and resp.min_margin > 0.3
    np.testing.assert_allclose(np.asarray(resp.states), X, rtol=0, atol=1e-8)
    np.testing.assert_allclose(resp.signal("u")[0], 5 * np.tanh(
        -3 * phi.inverse(X[1:2], T)[0] - 2 * X[2] - X[0]), rtol=0, atol=1e-7)


def _lagged_integrator(tau, c):
    act = ct.nlsys(lambda t, x, u, p: [(u[0] - x[0]) / p["tau"]], lambda t, x, u, p: [x[0]],
                   states=1, params={"tau": tau}, inputs=["u[0]"], outputs=["a"], name="act")
    body = ct.nlsys(lambda t, x, u, p: [u[0] - p["c"] * x[0]], lambda t, x, u, p: [x[0]],
                    states=1, params={"c": c}, inputs=["a"], outputs=["y[0]"], name="body")
    return ct.interconnect([act, body], inplist=["u[0]"], inputs=["u[0]"], outlist=["body.y[0]"],
                           outputs=["y[0]"], name="plant")


def test_params_of_an_interconnected_plant_do_not_leak_into_later_runs():
    """Regression: python-control keeps an interconnected system's parameters as state of
    its subsystems; ``cb.simulate(..., params=...)`` (or any ``ct.input_output_response``
    with params) left them set, and every later run without params used them silently."""
    ctrl = ct.nlsys(None, lambda t, x, u, p: [-u[0]], inputs=["eps[0]"], outputs=["u[0]"],
                    name="c")
    phi = cb.eps_transform(cb.Corridor(-1.0, 1.0))
    clsys = cb.closed_loop(_lagged_integrator(0.2, 0.1), phi, ctrl)
    T = np.linspace(0.0, 2.0, 21)
    before = cb.simulate(clsys, T, x0=[0.0, 0.5], **TIGHT)
    changed = cb.simulate(clsys, T, x0=[0.0, 0.5], params={"tau": 0.5, "c": 2.0}, **TIGHT)
    ct.input_output_response(clsys.spec.plant, T, 0, [0.0, 0.5], params={"tau": 1.0, "c": 5.0})
    after = cb.simulate(clsys, T, x0=[0.0, 0.5], **TIGHT)
    np.testing.assert_array_equal(after.outputs, before.outputs)
    fresh = cb.simulate(cb.closed_loop(_lagged_integrator(0.5, 2.0), phi, ctrl), T, x0=[0.0, 0.5],
                        **TIGHT)
    np.testing.assert_array_equal(changed.outputs, fresh.outputs)

    def rhs(t, x):  # tau = 0.2, c = 0.1
        u = -phi.inverse(x[1:], t)[0]
        return [(u - x[0]) / 0.2, x[0] - 0.1 * x[1]]

    np.testing.assert_allclose(np.asarray(before.states), hand_solve(rhs, T, [0.0, 0.5]),
                               rtol=0, atol=1e-8)


def test_params_reach_a_sampled_user_controller():
    """Regression: the sampled runner called the controller read at construction, so
    ``params={"k": 3.0}`` was ignored (the response of k = 1, off by 2.2 in u)."""
    plant = ct.nlsys(lambda t, x, u, p: [u[0]], lambda t, x, u, p: [x[0]], states=1,
                     inputs=["u[0]"], outputs=["y[0]"], name="p")

    def ctrl(k):
        return cb.sampled(ct.nlsys(None, lambda t, x, u, p: [-p["k"] * u[0]], params={"k": k},
                                   inputs=["eps[0]"], outputs=["u[0]"], name="c"), 0.1)

    phi = cb.eps_transform(cb.Corridor(-1.0, 1.0))
    T = np.linspace(0.0, 1.0, 11)
    got = cb.simulate(cb.closed_loop(plant, phi, ctrl(1.0)), T, x0=[0.5], params={"k": 3.0},
                      **TIGHT)
    want = cb.simulate(cb.closed_loop(plant, phi, ctrl(3.0)), T, x0=[0.5], **TIGHT)
    assert got.path == want.path == "sampled"
    np.testing.assert_array_equal(got.outputs, want.outputs)
    # zero-order hold: y(t_k + h) = y(t_k) - 3 h eps(t_k), exactly
    y = [0.5]
    for _ in range(10):
        y.append(y[-1] - 0.3 * phi.inverse([y[-1]], 0.0)[0])
    np.testing.assert_allclose(got.signal("y")[0], y, rtol=0, atol=1e-9)


def test_blocks_without_an_output_function_output_their_state():
    """Regression: ``ct.nlsys(updfcn, None, ...)`` (python-control: the output is the state)
    failed with "'NoneType' object is not callable" for the plant and the controller."""
    plant = ct.nlsys(lambda t, x, u, p: [x[1], -x[0] - x[1] + u[0]], None, states=2,
                     inputs=["u[0]"], outputs=["y[0]", "v"], name="p")
    ctrl = ct.nlsys(lambda t, x, u, p: [-5.0 * (x[0] + u[0] + u[1])], None, states=1,
                    inputs=["eps[0]", "v"], outputs=["u[0]"], name="c")
    phi = cb.eps_transform(cb.Corridor(-1.0, 1.5))
    clsys = cb.closed_loop(plant, phi, ctrl)
    np.testing.assert_array_equal(clsys.spec.plant_dynamics.C, [[1.0, 0.0]])
    T = np.linspace(0.0, 3.0, 31)
    resp = cb.simulate(clsys, T, x0=[0.5, 0.0, 0.0], **TIGHT)

    def rhs(t, z):
        eps = phi.inverse(z[:1], t)[0]
        return [z[1], -z[0] - z[1] + z[2], -5.0 * (z[2] + eps + z[1])]

    Z = hand_solve(rhs, T, [0.5, 0.0, 0.0])
    assert resp.inside
    np.testing.assert_allclose(np.asarray(resp.states), Z, rtol=0, atol=1e-8)
    np.testing.assert_allclose(resp.signal("u")[0], Z[2], rtol=0, atol=1e-8)


# -- 4. a ct.tf lead controller on a ct.ss plant, 19 < y < 20.5 (the matrix path) ------------------
def test_transfer_function_lead_on_a_statespace_plant_far_from_zero():
    A = np.array([[0.0, 1.0], [-2.0, -0.5]])
    plant = ct.ss(A, [[0.0, 0.0], [1.0, 1.0]], [[1.0, 0.0]], 0, inputs=["u[0]", "f[0]"],
                  outputs=["y[0]"], name="P")
    lead = ct.tf([-4.0, -4.0], [0.1, 1.0], inputs="eps[0]", outputs="u[0]", name="lead")
    phi = cb.eps_transform(cb.Corridor(19.0, 20.5))
    clsys = cb.closed_loop(plant, phi, lead)
    assert clsys.spec.path == "matrix"
    T = np.linspace(0.0, 5.0, 51)
    f = 39.5  # holds y at 19.75 with u = 0
    resp = cb.simulate(clsys, T, f, [19.5, 0.0], **TIGHT)
    L = ct.ss(lead)

    def rhs(t, z):
        x, xi = z[:2], z[2:]
        eps = phi.inverse(x[:1], t)
        u = (L.C @ xi + L.D @ eps)[0]
        return np.concatenate([A @ x + [0.0, u + f], L.A @ xi + L.B @ eps])

    Z = hand_solve(rhs, T, [19.5, 0.0, 0.0])
    assert resp.inside and resp.min_margin > 0.2
    np.testing.assert_allclose(resp.signal("y")[0], Z[0], rtol=0, atol=1e-8)
    np.testing.assert_allclose(np.asarray(resp.states), Z, rtol=0, atol=1e-7)


# -- 5. a gain too small near 1e6, a narrowing upper bound, params= -------------------------------
def _drift_plant():
    return ct.nlsys(lambda t, x, u, p: [p["c"] + u[0]], lambda t, x, u, p: [x[0]], states=1,
                    params={"c": 1.0}, inputs=["u[0]"], outputs=["y[0]"], name="drift")


@pytest.mark.parametrize("sigmoid", ["logistic", "exponential"])
@pytest.mark.parametrize("c, t_exit", [(1.0, 0.8), (2.0, 1.0 / 2.25)])
def test_weak_gain_exits_at_the_closed_form_time_near_1e6(c, t_exit, sigmoid):
    """``y = 1e6 + c t`` meets ``1e6 + 1 - t / 4`` at ``t = 1 / (c + 1/4)``.

    The gain 1e-9 cannot hold the drift: ``u = -1e-9 eps`` would need ``|eps|`` near
    1e9, far past the exit threshold of these sigmoids.  (The rational sigmoid, whose
    distance to the bound falls like ``1/eps``, does hold it: there y stays 6e-10 inside.)
    """
    ctrl = ct.nlsys(None, lambda t, x, u, p: [-1e-9 * u[0]], inputs=["eps[0]"],
                    outputs=["u[0]"], name="weak")
    corridor = cb.Corridor(1e6 - 1.0, lambda t: 1e6 + 1.0 - 0.25 * t,
                           dupper=lambda t: -0.25 + 0 * t, check_times=np.linspace(0, 2, 201))
    clsys = cb.closed_loop(_drift_plant(), cb.eps_transform(corridor, sigmoid), ctrl)
    resp = cb.simulate(clsys, 2.0, x0=[1e6], params={"c": c}, on_exit="return", **TIGHT)
    assert not resp.inside and resp.exit_channel == 0
    np.testing.assert_allclose(resp.t_exit, t_exit, rtol=0, atol=1e-8)
    np.testing.assert_allclose(resp.signal("y")[0] - 1e6, c * resp.time, rtol=0, atol=1e-8)
    with pytest.raises(cb.CorridorExit, match=r"^y\[0\] left the corridor through its upper bound"):
        cb.simulate(clsys, 2.0, x0=[1e6], params={"c": c}, **TIGHT)


@pytest.mark.parametrize("method", [None, "RK45"])  # Radau agrees too (to 6e-11) but takes 3-9 s
@pytest.mark.parametrize("sigmoid", ["logistic", "rational", "exponential"])
def test_time_varying_output_map_near_1e3_exits_at_the_root(sigmoid, method):
    """``x' = 1``, ``y = 1e3 + x + 0.3 sin 5t`` (nonlinear in t: the (x, eps) form) leaves
    ``(1e3 - 1, 1e3 + 1)`` where ``t + 0.3 sin 5t = 1`` (brentq)."""
    from scipy.optimize import brentq

    plant = ct.nlsys(lambda t, x, u, p: [1.0 + u[0]],
                     lambda t, x, u, p: [1e3 + x[0] + 0.3 * np.sin(5 * t)], states=1,
                     inputs=["u[0]"], outputs=["y[0]"], name="p")
    ctrl = ct.nlsys(None, lambda t, x, u, p: [0.0 * u[0]], inputs=["eps[0]"], outputs=["u[0]"],
                    name="c")
    clsys = cb.closed_loop(plant, cb.eps_transform(cb.Corridor(1e3 - 1, 1e3 + 1), sigmoid), ctrl)
    assert not clsys.spec.plant_dynamics.linear_output
    resp = cb.simulate(clsys, 2.0, x0=[0.0], on_exit="return", method=method, **TIGHT)
    t_root = brentq(lambda t: t + 0.3 * np.sin(5 * t) - 1.0, 0.0, 2.0, xtol=1e-15)
    np.testing.assert_allclose(resp.t_exit, t_root, rtol=0, atol=1e-8)
    np.testing.assert_allclose(resp.signal("y")[0], 1e3 + resp.time + 0.3 * np.sin(5 * resp.time),
                               rtol=0, atol=1e-8)
    assert np.max(resp.drift) < 1e-8


# -- 6. what user functions return ---------------------------------------------------------------
RETURNS = {
    "list": lambda t, x, u, p: [-x[0] + u[0], x[0] - x[1]],
    "tuple": lambda t, x, u, p: (-x[0] + u[0], x[0] - x[1]),
    "column": lambda t, x, u, p: np.array([[-x[0] + u[0]], [x[0] - x[1]]]),
    "list-of-arrays": lambda t, x, u, p: [np.array([-x[0] + u[0]]), np.array([x[0] - x[1]])],
    "float64": lambda t, x, u, p: [np.float64(-x[0] + u[0]), np.float64(x[0] - x[1])],
    "matrix": lambda t, x, u, p: np.asmatrix([[-x[0] + u[0]], [x[0] - x[1]]]),
}


@pytest.mark.filterwarnings("ignore:the matrix subclass:PendingDeprecationWarning")
@pytest.mark.parametrize("kind", [k for k in RETURNS if k != "list"])
def test_user_functions_may_return_tuples_columns_and_numpy_scalars(kind):
    def loop(updfcn):
        plant = ct.nlsys(updfcn, lambda t, x, u, p: (x[1],), states=2, inputs=["u[0]"],
                         outputs=["y[0]"], name="p")
        ctrl = ct.nlsys(None, lambda t, x, u, p: np.float64(-u[0]), inputs=["eps[0]"],
                        outputs=["u[0]"], name="c")
        return cb.closed_loop(plant, cb.eps_transform(cb.Corridor(-1.0, 1.0)), ctrl)

    T = np.linspace(0.0, 2.0, 21)
    got = cb.simulate(loop(RETURNS[kind]), T, x0=[0.5, 0.2], **TIGHT)
    want = cb.simulate(loop(RETURNS["list"]), T, x0=[0.5, 0.2], **TIGHT)
    np.testing.assert_array_equal(got.outputs, want.outputs)
    # and the list itself against (x1' = -x1 - eps(x2), x2' = x1 - x2)
    phi = cb.eps_transform(cb.Corridor(-1.0, 1.0))
    X = hand_solve(lambda t, x: [-x[0] - phi.inverse(x[1:], t)[0], x[0] - x[1]], T, [0.5, 0.2])
    np.testing.assert_allclose(np.asarray(want.states), X, rtol=0, atol=1e-9)


def test_scalar_plant_returning_a_bare_float():
    plant = ct.nlsys(lambda t, x, u, p: -x[0] + u[0], lambda t, x, u, p: x[0], states=1,
                     inputs=["u[0]"], outputs=["y[0]"], name="p")
    ctrl = ct.nlsys(None, lambda t, x, u, p: -u[0], inputs=["eps[0]"], outputs=["u[0]"], name="c")
    phi = cb.eps_transform(cb.Corridor(-1.0, 1.0))
    T = np.linspace(0.0, 2.0, 21)
    resp = cb.simulate(cb.closed_loop(plant, phi, ctrl), T, x0=[0.5], **TIGHT)
    X = hand_solve(lambda t, x: [-x[0] - phi.inverse(x, t)[0]], T, [0.5])
    np.testing.assert_allclose(resp.signal("y"), X, rtol=0, atol=1e-9)


# -- 7. a vector disturbance with declared pulses, two channels at 1e3 and 0 ----------------------
def test_vector_disturbance_with_declared_pulses():
    A = np.array([[-1.0, 0.5], [0.0, -2.0]])
    centre = np.array([1e3, 0.0])
    plant = ct.nlsys(lambda t, x, u, p: A @ (x - centre) + np.array([u[0] + u[2], u[1] + u[3]]),
                     lambda t, x, u, p: x, states=2, inputs=["u[0]", "u[1]", "f[0]", "f[1]"],
                     outputs=["y[0]", "y[1]"], name="p")
    ctrl = ct.nlsys(None, lambda t, x, u, p: [-2 * u[0], -2 * u[1]], inputs=["eps[0]", "eps[1]"],
                    outputs=["u[0]", "u[1]"], name="c")
    phi = cb.eps_transform(cb.Corridor([1e3 - 1.0, -2.0], [1e3 + 1.0, 2.0]))

    def pulses(t):
        t = np.asarray(t, float)
        return np.array([np.where((t >= 0.5) & (t < 0.7), 3.0, 0.0), np.where(t >= 1.2, -1.0, 0.0)])

    f = cb.FunctionSignal(pulses, breakpoints=[0.5, 0.7, 1.2], size=2)
    T = np.linspace(0.0, 2.0, 21)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # declared jumps: no DisturbanceJumpWarning
        resp = cb.simulate(cb.closed_loop(plant, phi, ctrl), T, f, [1e3, 0.5], **TIGHT)
    X = hand_solve(lambda t, x: A @ (x - centre) - 2 * phi.inverse(x, t) + pulses(t), T,
                   [1e3, 0.5], knots=[0.5, 0.7, 1.2])
    assert resp.inside and resp.min_margin > 0.5
    np.testing.assert_allclose(resp.signal("y"), X, rtol=0, atol=1e-8)
    np.testing.assert_allclose(resp.inputs, pulses(T), rtol=0, atol=0)


# -- 8. a two-link arm: y = end effector, a PD on eps reading the joint speeds --------------------
L1, L2 = 1.0, 0.8
ARM_PARAMS = {"c": 2.0, "g": 1.0}


def arm_update(t, x, u, p):
    return [x[2], x[3], u[0] - p["c"] * x[2] - p["g"] * np.cos(x[0]), u[1] - p["c"] * x[3]]


def arm_output(t, x, u, p):
    q1, q12 = x[0], x[0] + x[1]
    return [L1 * np.cos(q1) + L2 * np.cos(q12), L1 * np.sin(q1) + L2 * np.sin(q12), x[2], x[3]]


def arm_law(t, x, v, p):
    return list(-3.0 * np.asarray(v[:2]) - 1.5 * np.asarray(v[2:]) + [np.cos(0.5), 0.0])


def test_arm_end_effector_exit_matches_a_hand_event():
    """The PD leaves the corridor of the end effector (relative degree 2): y[1] exits low.

    The exit time is checked against ``solve_ivp`` with the event ``y1 - lower1 = 0`` in
    joint coordinates, and ``params={"c": 2.5}`` overrides the plant's damping.
    """
    arm = ct.nlsys(arm_update, arm_output, states=4, params=ARM_PARAMS, inputs=["u[0]", "u[1]"],
                   outputs=["y[0]", "y[1]", "w[0]", "w[1]"], name="arm")
    ctrl = ct.nlsys(None, arm_law, inputs=["eps[0]", "eps[1]", "w[0]", "w[1]"],
                    outputs=["u[0]", "u[1]"], name="pd")
    corridor = cb.reference_corridor(
        lambda t: np.array([1.2 + 0.1 * np.sin(t), 0.9 + 0.1 * np.cos(t)]), [0.6, 0.6],
        dreference=lambda t: np.array([0.1 * np.cos(t), -0.1 * np.sin(t)]))
    phi = cb.eps_transform(corridor)
    clsys = cb.closed_loop(arm, phi, ctrl)
    assert not clsys.spec.plant_dynamics.linear_output
    x0, p = [0.5, 0.6, 0.0, 0.0], dict(ARM_PARAMS, c=2.5)
    resp = cb.simulate(clsys, np.linspace(0.0, 2.0, 21), x0=x0, params={"c": 2.5},
                       on_exit="return", **TIGHT)

    def rhs(t, x):
        y = np.array(arm_output(t, x, None, p))
        lo, up = corridor.lower(t), corridor.upper(t)
        inside = np.clip(y[:2], lo + 1e-14 * (up - lo), up - 1e-14 * (up - lo))  # trial steps past the exit
        return arm_update(t, x, arm_law(t, [], np.concatenate([phi.inverse(inside, t), y[2:]]), p), p)

    def low1(t, x):
        return arm_output(t, x, None, p)[1] - corridor.lower(t)[1]

    low1.terminal = True
    sol = solve_ivp(rhs, (0.0, 2.0), x0, events=low1, **HAND)
    t_hand = sol.t_events[0][0]
    assert resp.exit_channel == 1 and resp.exit_value == pytest.approx(corridor.lower(resp.t_exit)[1])
    np.testing.assert_allclose(resp.t_exit, t_hand, rtol=0, atol=1e-7)
    inside = resp.time < resp.t_exit
    X = hand_solve(rhs, resp.time[inside], x0)
    y_hand = np.array([arm_output(0.0, X[:, k], None, p)[:2] for k in range(X.shape[1])]).T
    np.testing.assert_allclose(resp.signal("y")[:, inside], y_hand, rtol=0, atol=1e-7)


# -- 9. a sampled two-channel reference with kinks, a ct.ss PI on eps, plant and PI states in x0 ---
def test_sampled_reference_with_kinks_and_a_statespace_pi():
    times = [0.0, 0.5, 1.0, 1.5]
    values = [[1e3, 1e3, 1e3 + 0.5, 1e3 + 0.5], [-3.0, -2.0, -2.0, -3.0]]
    corridor = cb.reference_corridor((times, values), [0.3, 0.2], [0.3, 0.4])
    np.testing.assert_array_equal(corridor.breakpoints(0.0, 2.0), [0.5, 1.0, 1.5])
    phi = cb.eps_transform(corridor, "rational")
    A = np.array([[-0.5, 0.2], [0.1, -0.3]])
    plant = ct.ss(A, np.eye(2), np.eye(2), 0, inputs=["u[0]", "u[1]"], outputs=["y[0]", "y[1]"],
                  name="P")
    pi = ct.ss(np.zeros((2, 2)), np.eye(2), -0.5 * np.eye(2), -4 * np.eye(2),
               inputs=["eps[0]", "eps[1]"], outputs=["u[0]", "u[1]"], name="pi")
    clsys = cb.closed_loop(plant, phi, pi)
    assert clsys.spec.path == "matrix"
    x = np.array([1e3 + 0.05, -3.0])
    z0 = np.concatenate([x, 2 * A @ x])  # the PI's state balances A x at the start
    T = np.linspace(0.0, 2.0, 41)
    resp = cb.simulate(clsys, T, x0=z0, **TIGHT)

    def rhs(t, z):
        eps = phi.inverse(z[:2], t)
        return np.concatenate([A @ z[:2] - 0.5 * z[2:] - 4 * eps, eps])

    Z = hand_solve(rhs, T, z0, knots=times)
    assert resp.inside and resp.min_margin > 0.05
    np.testing.assert_allclose(resp.signal("y"), Z[:2], rtol=0, atol=1e-8)
    np.testing.assert_allclose(np.asarray(resp.states), Z, rtol=1e-9, atol=1e-8)


# -- 9b. controller outputs listed as u[1], u[0]: cross-coupled, it exits -------------------------
@pytest.mark.parametrize("kind", ["nlsys", "ss"])
def test_controller_outputs_in_another_order_are_wired_by_name(kind):
    """``u[1] = -eps0``, ``u[0] = -3 eps1``: ``y0' = -3 eps1``, ``y1' = -2 eps0`` leaves (-1, 1)."""
    phi = cb.eps_transform(cb.Corridor([-1.0, -1.0], [1.0, 1.0]))
    if kind == "nlsys":
        plant = ct.nlsys(lambda t, x, u, p: [u[0], 2 * u[1]], lambda t, x, u, p: x, states=2,
                         inputs=["u[0]", "u[1]"], outputs=["y[0]", "y[1]"], name="p")
    else:
        plant = ct.ss(np.zeros((2, 2)), np.diag([1.0, 2.0]), np.eye(2), 0,
                      inputs=["u[0]", "u[1]"], outputs=["y[0]", "y[1]"], name="p")
    gain = static_gain([[-1.0, 0.0], [0.0, -3.0]], ["eps[0]", "eps[1]"], ["u[1]", "u[0]"])
    clsys = cb.closed_loop(plant, phi, gain)
    assert clsys.spec.path == ("functions" if kind == "nlsys" else "matrix")
    resp = cb.simulate(clsys, np.linspace(0.0, 1.0, 11), x0=[0.5, 0.5], on_exit="return", **TIGHT)

    def rhs(t, x):
        eps = phi.inverse(np.clip(x, -1 + 1e-14, 1 - 1e-14), t)
        return [-3 * eps[1], -2 * eps[0]]

    def low0(t, x):
        return x[0] + 1.0

    low0.terminal = True
    sol = solve_ivp(rhs, (0.0, 1.0), [0.5, 0.5], events=low0, **HAND)
    assert resp.exit_channel == 0
    np.testing.assert_allclose(resp.t_exit, sol.t_events[0][0], rtol=0, atol=1e-8)
    inside = resp.time < resp.t_exit
    np.testing.assert_allclose(resp.signal("y")[:, inside],
                               hand_solve(rhs, resp.time[inside], [0.5, 0.5]), rtol=0, atol=1e-8)
    np.testing.assert_allclose(resp.signal("u")[:, 0], [-3 * phi.inverse([0.5, 0.5], 0.0)[1],
                                                        -phi.inverse([0.5, 0.5], 0.0)[0]])


# -- 10. a sweep over user-built tanks (the functions path), some cases exit ----------------------
def _tank_case(p):
    """Module level: the sweep's build (a static gain p["g"], the inflow of tank 1 uncertain)."""
    ctrl = static_gain(-p["g"] * np.eye(2), ["eps[0]", "eps[1]"], ["u[0]", "u[1]"])
    return cb.closed_loop(tanks(math.sqrt, p["k"], p["inflow"]), TANK_PHI, ctrl), [4.0, 2.0]


@pytest.mark.timeout(120)
def test_sweep_over_user_tanks_equals_a_loop_of_simulate():
    space = {"k": (0.1, 1.0), "inflow": (1.0, 4.0), "g": [0.0, 2.0]}
    T = np.linspace(0.0, 3.0, 31)
    result = cb.sweep(_tank_case, space, T, n=6, progress=False, **TIGHT)
    assert list(result.path) == ["simulate"] * 6
    assert set(result.status) == {"inside", "exited"}  # g = 0 with a large inflow overflows
    for i in range(len(result)):
        clsys, x0 = _tank_case({name: result.params[name][i] for name in space})
        resp = cb.simulate(clsys, T, x0=x0, on_exit="return", **TIGHT)
        assert result.inside[i] == resp.inside
        assert result.min_margin[i] == resp.min_margin
        if not resp.inside:
            assert result.t_exit[i] == resp.t_exit and result.status[i] == "exited"


# -- 11. controllers of every timebase ------------------------------------------------------------
@pytest.mark.parametrize(
    "ctrl",
    [static_gain([[-2.0]], ["eps[0]"], ["u[0]"]),
     ct.tf(-2.0, 1.0, inputs="eps[0]", outputs="u[0]", name="K")],
    ids=["ss", "tf"])
def test_static_gains_with_unspecified_timebase_are_continuous(ctrl):
    """Regression: ``dt=None`` ("either timebase") was read as discrete-time."""
    assert ctrl.dt is None
    plant = ct.nlsys(lambda t, x, u, p: [-x[0] + u[0] + u[1]], lambda t, x, u, p: [x[0]],
                     states=1, inputs=["u[0]", "f[0]"], outputs=["y[0]"], name="p")
    phi = cb.eps_transform(cb.Corridor(-1.0, 2.0))
    clsys = cb.closed_loop(plant, phi, ctrl)
    assert clsys.spec.sample_period is None and not clsys.spec.discrete
    T = np.linspace(0.0, 2.0, 201)
    resp = cb.simulate(clsys, T, lambda t: np.sin(3 * t), [0.5], **TIGHT)
    source = ct.nlsys(None, lambda t, x, u, p: [np.sin(3 * t)], inputs=0, outputs=["f[0]"],
                      name="source")
    closed = ct.interconnect([clsys, source], inplist=[], outlist=clsys.output_labels)
    ref = ct.input_output_response(closed, T, 0, [0.5], solve_ivp_kwargs=TIGHT,
                                   solve_ivp_method="LSODA")
    np.testing.assert_allclose(resp.outputs, ref.outputs, rtol=0, atol=1e-7)


def test_a_discrete_time_controller_is_still_sampled_at_its_dt():
    plant = ct.nlsys(lambda t, x, u, p: [u[0]], lambda t, x, u, p: [x[0]], states=1,
                     inputs=["u[0]"], outputs=["y[0]"], name="p")
    gain = ct.ss(np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), [[-2.0]], dt=0.1,
                 inputs=["eps[0]"], outputs=["u[0]"], name="K")
    clsys = cb.closed_loop(plant, cb.eps_transform(cb.Corridor(-1.0, 1.0)), gain)
    assert clsys.spec.sample_period == 0.1 and clsys.spec.discrete
    sampled = cb.closed_loop(plant, cb.eps_transform(cb.Corridor(-1.0, 1.0)),
                             cb.sampled(static_gain([[-2.0]], ["eps[0]"], ["u[0]"]), 0.1))
    assert sampled.spec.sample_period == 0.1 and not sampled.spec.discrete
    T = np.linspace(0.0, 1.0, 11)
    np.testing.assert_allclose(cb.simulate(clsys, T, x0=[0.5]).signal("y"),
                               cb.simulate(sampled, T, x0=[0.5]).signal("y"), rtol=0, atol=1e-12)


@pytest.mark.parametrize("gain", [ct.tf(-2.0, 1.0, inputs="eps[0]", outputs="u[0]", name="K"),
                                  static_gain([[-2.0]], ["eps[0]"], ["u[0]"])], ids=["tf", "ss"])
def test_certified_input_bound_of_a_static_gain(gain):
    """Regression: a static gain (dt=None) was "known only by its functions (no LinearLaw)"."""
    phi = cb.eps_transform(cb.Corridor(-1.0, 2.0))
    bound = cb.certified_input_bound(gain, phi, 5.0, eps_bound=3.0)
    assert bound.derivable and bound.value == (6.0,)  # |u| = 2 |eps| <= 2 x 3


# -- 12. bad input: what the message says -----------------------------------------------------------
def _plain_loop():
    plant = ct.nlsys(lambda t, x, u, p: [u[0] + u[1]], lambda t, x, u, p: [x[0]], states=1,
                     inputs=["u[0]", "f[0]"], outputs=["y[0]"], name="p")
    ctrl = ct.nlsys(None, lambda t, x, u, p: [-u[0]], inputs=["eps[0]"], outputs=["u[0]"],
                    name="c")
    return cb.closed_loop(plant, cb.eps_transform(cb.Corridor(-1.0, 1.0)), ctrl)


@pytest.mark.parametrize("f", [lambda T: 0.1 * np.sin(T), lambda T: 0.1 * np.sin(T)[None, :]],
                         ids=["(M,)", "(1, M)"])
def test_disturbance_samples_as_in_python_control_are_refused_with_the_remedy(f):
    """Regression: ``U`` of ct.input_output_response gave "f must have size 1, got a signal
    of size 11" (or "must be a vector"), without saying that an array is a constant."""
    T = np.linspace(0.0, 1.0, 11)
    with pytest.raises(ValueError, match=r"^f must have size 1, got .*: an array f is a constant "
                                         r".* pass cb\.PiecewiseConstant\(times, values\)"):
        cb.simulate(_plain_loop(), T, f(T), [0.0])
    held = cb.simulate(_plain_loop(), T, cb.PiecewiseConstant(T, 0.1 * np.sin(T)), [0.0])
    assert held.inside


@pytest.mark.parametrize("params", [[1.0], "c=1", 2.0])
def test_params_that_are_not_a_dict_are_refused(params):
    """Regression: ``params=[1.0]`` raised "cannot convert dictionary update sequence
    element #0 to a sequence" from inside dict.update."""
    with pytest.raises(TypeError, match=r"^params must be a dict of parameter names to values"):
        cb.simulate(_plain_loop(), 1.0, x0=[0.0], params=params)


def test_an_output_function_defined_nowhere_it_is_probed_is_named_with_the_remedy():
    plant = ct.nlsys(lambda t, x, u, p: [u[0]], lambda t, x, u, p: [math.log(x[0] - 200.0)],
                     states=1, inputs=["u[0]"], outputs=["y[0]"], name="logger")
    ctrl = ct.nlsys(None, lambda t, x, u, p: [-u[0]], inputs=["eps[0]"], outputs=["u[0]"],
                    name="c")
    with pytest.raises(cb.BlockError, match=r"^the output function of the plant 'logger' raised "
                                            r"ValueError: math domain error \(at t=.*\); "
                                            r"closed_loop evaluates the output function at random "
                                            r"states .* clip the state to its domain"):
        cb.closed_loop(plant, cb.eps_transform(cb.Corridor(1.0, 2.0)), ctrl)


def test_an_output_function_of_the_wrong_size_is_named():
    plant = ct.nlsys(lambda t, x, u, p: [u[0], u[1]], lambda t, x, u, p: [x[0]], states=2,
                     inputs=["u[0]", "u[1]"], outputs=["y[0]", "y[1]"], name="short")
    ctrl = ct.nlsys(None, lambda t, x, u, p: [-u[0], -u[1]], inputs=["eps[0]", "eps[1]"],
                    outputs=["u[0]", "u[1]"], name="c")
    with pytest.raises(cb.BlockError, match=r"^the output function of the plant 'short' must "
                                            r"return 2 real value\(s\), got 1"):
        cb.closed_loop(plant, cb.eps_transform(cb.Corridor([-1.0, -1.0], [1.0, 1.0])), ctrl)


def test_a_missing_parameter_is_named_with_block_and_time():
    plant = ct.nlsys(lambda t, x, u, p: [p["gain"] * u[0]], lambda t, x, u, p: [x[0]], states=1,
                     inputs=["u[0]"], outputs=["y[0]"], name="p")
    ctrl = ct.nlsys(None, lambda t, x, u, p: [-u[0]], inputs=["eps[0]"], outputs=["u[0]"],
                    name="c")
    clsys = cb.closed_loop(plant, cb.eps_transform(cb.Corridor(-1.0, 1.0)), ctrl)
    with pytest.raises(cb.BlockError, match=r"^the update function of the plant 'p' raised "
                                            r"KeyError: 'gain' \(at t=0, state \[0\.5\]"):
        cb.simulate(clsys, 1.0, x0=[0.5])
    assert cb.simulate(clsys, 1.0, x0=[0.5], params={"gain": 1.0}).inside
