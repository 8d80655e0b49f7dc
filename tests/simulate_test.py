"""Tests of cb.simulate on the paper's Examples 5-7: inside, agreement, (2_8a), exits, bad input."""

import functools

import control as ct
import numpy as np
import pytest
from scipy.linalg import expm
from scipy.optimize import brentq

import ctrlbounds as cb

import _examples as ex

TIGHT = dict(rtol=1e-10, atol=1e-12)


def _close(got, want, tol=1e-6):
    """Every row of `got` within ``tol * max(1, max|row|)`` of the same row of `want`."""
    got, want = np.asarray(got), np.asarray(want)
    for g, w in zip(got, want):
        np.testing.assert_allclose(g, w, rtol=0, atol=tol * max(1.0, np.max(np.abs(w))))


# -- the paper's examples stay strictly inside over 20 s -------------------------------------


@pytest.mark.parametrize("noisy", [False, True], ids=["f=0", "noise"])
@pytest.mark.parametrize("name", list(ex.BUILDERS))
def test_examples_stay_strictly_inside(name, noisy):
    resp = ex.response(name, noisy)
    assert resp.inside and resp.t_exit is None and resp.exit_channel is None
    np.testing.assert_array_equal(resp.time, ex.T_GRID)  # the whole 20 s, not truncated
    # along the whole trajectory: at most the output times' minimum, and positive
    assert np.all(resp.margin > 0) and 0 < resp.min_margin <= np.min(resp.margin)
    corridor = ex.loop(name).phi.corridor
    y, t = resp.signal("y"), resp.time
    assert y.shape == (corridor.v, t.size)
    assert np.all(corridor.lower(t) < y) and np.all(y < corridor.upper(t))
    np.testing.assert_allclose(resp.margin, corridor.margin(y, t), rtol=0, atol=1e-12)
    np.testing.assert_array_equal(resp.lower, corridor.lower(t))
    assert np.all(np.isfinite(resp.signal("u"))) and np.all(np.isfinite(resp.signal("eps")))


def test_mimo_state_feedback_keeps_both_channels_inside():
    resp = ex.response("mimo", True)
    assert resp.signal("y").shape[0] == 2
    assert np.all(np.min(resp.margin, axis=1) > 0.05)
    # the coupling gain is the one (2_8a) sees: L A x + L B u = -K eps at every sample
    x, u, eps = np.asarray(resp.states), resp.signal("u"), resp.signal("eps")
    np.testing.assert_allclose(ex.LM @ ex.AM @ x + ex.LM @ ex.BM @ u, -ex.KM @ eps, rtol=0, atol=1e-9)


# -- agreement with ct.input_output_response --------------------------------------------------


def _reference(example, f):
    """python-control's own run of the interconnection (LSODA: Example 7's filter is stiff).

    For f = 0 it is ``ct.input_output_response(cb.closed_loop(...))`` itself.  A smooth
    f is fed by a source block evaluating f(t) exactly, because
    ``input_output_response`` interpolates sampled inputs linearly (1e-4 off for sin(3t)
    sampled every 0.01 s): the same three blocks, wired by ``ct.interconnect``.
    """
    clsys = example.clsys
    if f is None:
        return clsys
    spec = clsys.spec
    source = ct.nlsys(None, lambda t, x, u, params: np.atleast_1d(f(t)), inputs=0,
                      outputs=["f[0]"], name="source")
    return ct.interconnect(
        [spec.plant, cb.transform_system(spec.transform), spec.controller, source],
        inplist=[], outlist=clsys.output_labels, outputs=clsys.output_labels,
        ignore_outputs=[lab for lab in spec.plant.output_labels
                        if lab.startswith("x[") and lab not in spec.controller.input_labels],
    )


@pytest.mark.parametrize(
    "name, t_end, smooth",
    [
        ("example5", 3.0, False), ("example5", 2.0, True),
        ("example6", 3.0, False), ("example6", 2.0, True),
        ("example7", 1.0, False), ("example7", 1.0, True),
        ("example7_unstable", 1.0, False),
        ("mimo", 2.0, True),
    ],
)
def test_simulate_agrees_with_input_output_response(name, t_end, smooth):
    example = ex.loop(name)
    clsys = example.clsys
    f = ex.smooth_disturbance if smooth else None
    T = np.linspace(0.0, t_end, int(100 * t_end) + 1)
    X0 = np.concatenate([example.x0, np.zeros(clsys.nstates - example.x0.size)])
    system = _reference(example, f)
    ref = ct.input_output_response(system, T, np.zeros((system.ninputs, T.size)), X0,
                                   solve_ivp_method="LSODA", solve_ivp_kwargs=TIGHT)
    resp = cb.simulate(clsys, T, f, example.x0, **TIGHT)
    assert resp.output_labels == ref.output_labels
    np.testing.assert_allclose(resp.signal("y"), ref.outputs[: example.phi.v], rtol=0, atol=1e-6)
    _close(resp.outputs, ref.outputs)
    np.testing.assert_allclose(np.asarray(resp.states)[: example.x0.size],
                               ref.states[: example.x0.size], rtol=0, atol=1e-6)


# -- the eps-dynamics (2_8a) along Theorem 2's response -----------------------------------------


def _eps_rhs(example, eps, t, f):
    """(2_8a): ``eps' = (dPhi/deps)^-1 (-K eps + L D f - dPhi/dt)`` (dPhi/deps is diagonal)."""
    K = example.extra["K"]
    K = K * np.eye(eps.shape[0]) if np.ndim(K) == 0 else np.asarray(K)
    phi = example.phi
    return (-K @ eps + example.L @ example.D @ f - phi.dt(eps, t)) / phi.deps(eps, t)


@pytest.mark.parametrize("name", ["example5", "example5_sinusoid", "mimo"])
@pytest.mark.parametrize("noisy", [False, True], ids=["smooth", "noise"])
def test_eps_dynamics_2_8a_hold_along_the_response(name, noisy):
    example = ex.loop(name)
    h, t_end = 5e-5, 3.0
    T = np.arange(0.0, t_end + h / 2, h)
    f = ex.disturbance(t_end) if noisy else ex.smooth_disturbance
    resp = cb.simulate(example.clsys, T, f, example.x0, **TIGHT)
    eps, t = resp.signal("eps"), resp.time
    # fourth-order central differences of the response's eps
    fd = (-eps[:, 4:] + 8 * eps[:, 3:-1] - 8 * eps[:, 1:-3] + eps[:, :-4]) / (12 * h)
    tm, em = t[2:-2], eps[:, 2:-2]
    rhs = _eps_rhs(example, em, tm, np.asarray(resp.inputs).reshape(1, -1)[:, 2:-2])
    ok = np.ones(tm.size, bool)
    if noisy:
        # a difference must not straddle a jump of f, nor sit in the 1 ms transient
        # right after it, which is faster than the grid resolves.
        for b in f.breakpoints(0.0, t_end):
            ok &= ~((t[:-4] <= b + 1e-3) & (b - 1e-9 <= t[4:]))
    assert ok.sum() > 0.9 * tm.size
    err = np.abs(fd - rhs)[:, ok] / (1.0 + np.abs(rhs[:, ok]))
    assert err.max() < 1e-4, err.max()
    assert np.max(np.abs(rhs)) > 1.0  # eps moves: the comparison is not 0 = 0


def test_state_feedback_cancels_LA_x_along_example5():
    # (2_6) in (2_5): L A x + L B u = -K eps, so that (2_8a) follows.
    resp = ex.response("example5", True)
    x, u, eps = np.asarray(resp.states), resp.signal("u"), resp.signal("eps")
    np.testing.assert_allclose(ex.L5 @ ex.A5 @ x + ex.L5 @ ex.B5 @ u, -eps, rtol=0, atol=1e-9)


# -- corridor exits -------------------------------------------------------------------------


def _first_exit(y_of_t, corridor, t_end, dt):
    """First ``(t, channel, side)`` where ``y_of_t`` reaches a bound: grid scan, then brentq."""
    t = np.arange(0.0, t_end + dt / 2, dt)
    Y = np.array([y_of_t(s) for s in t]).T
    best = None
    for k in range(Y.shape[0]):
        for side, gaps in (("lower", Y[k] - corridor.lower(t)[k]), ("upper", corridor.upper(t)[k] - Y[k])):
            hit = np.flatnonzero(gaps <= 0)
            if hit.size:
                sign = 1.0 if side == "lower" else -1.0
                bound = corridor.lower if side == "lower" else corridor.upper
                root = brentq(lambda s: sign * (y_of_t(s)[k] - bound(s)[k]),
                              t[hit[0] - 1], t[hit[0]], xtol=1e-14, rtol=1e-14)
                best = min(best or (np.inf,), (root, k, side))
    return best


def _zero_output_feedback(m, v):
    return cb.output_feedback(np.zeros((m, v)), np.zeros((m, v)))


def _exit_cases():
    """Controllers too weak to keep y inside: (loop, y(t) computed by expm, horizon, scan step)."""
    Acl = ex.A5 - ex.B5 @ np.linalg.solve(ex.L5 @ ex.B5, ex.L5 @ ex.A5)
    x0m = np.array([0.5, -0.5, 1.0])
    return {
        # K = 0 in (2_6): y' = L D f = 0, so y = 4 until g(t) = 4.
        "example5-K0": (ex.example5(K=0.0),
                        lambda s: ex.L5 @ expm(Acl * s) @ ex.X05, 0.02, 1e-4),
        # zero gains: the unstable open loop x(t) = e^{At} x0
        "example5-open": (ex.example5(controller=_zero_output_feedback(1, 1)),
                          lambda s: ex.L5 @ expm(ex.A5 * s) @ ex.X05, 0.02, 1e-4),
        "example7-open": (ex.example7(controller=_zero_output_feedback(1, 1)),
                          lambda s: ex.L7 @ expm(ex.A7 * s) @ ex.X07, 1.0, 5e-3),
        "mimo-open": (ex.mimo(controller=_zero_output_feedback(2, 2), x0=x0m),
                      lambda s: ex.LM @ expm(ex.AM * s) @ x0m, 1.0, 5e-3),
    }


EXITS = _exit_cases()
EXPECTED_SIDES = {"example5-K0": (0, "upper"), "example5-open": (0, "upper"),
                  "example7-open": (0, "upper"), "mimo-open": (1, "lower")}


@functools.lru_cache(maxsize=None)
def _expected_exit(case):
    """The independent ``(t, channel, side)`` of an exit case."""
    example, y_of_t, t_end, dt = EXITS[case]
    return _first_exit(y_of_t, example.phi.corridor, t_end, dt)


def test_exit_of_example5_with_K0_is_closed_form():
    t_star, _, _ = _expected_exit("example5-K0")
    np.testing.assert_allclose(t_star, 2 * np.log(3.91 / 3.9), rtol=1e-12)  # 3.91 e^{-t/2} + 0.1 = 4


@pytest.mark.parametrize("case", list(EXITS))
def test_exit_raises_at_the_right_time_and_channel(case):
    example, _, t_end, _ = EXITS[case]
    t_star, channel, side = _expected_exit(case)
    assert (channel, side) == EXPECTED_SIDES[case]
    T = np.linspace(0.0, t_end, 101)
    match = rf"^y\[{channel}\] left the corridor through its {side} bound at t=\d\.\d+(e-\d+)?: y="
    with pytest.raises(cb.CorridorExit, match=match) as info:
        cb.simulate(example.clsys, T, x0=example.x0, **TIGHT)
    err = info.value
    np.testing.assert_allclose(err.t, t_star, rtol=0, atol=1e-8)
    assert err.channel == channel
    bound = example.phi.corridor.upper(err.t) if side == "upper" else example.phi.corridor.lower(err.t)
    np.testing.assert_allclose(err.value, bound[channel], rtol=0, atol=1e-9)
    assert (err.lower, err.upper) == pytest.approx(
        (example.phi.corridor.lower(err.t)[channel], example.phi.corridor.upper(err.t)[channel]), abs=1e-12)
    assert f"t={err.t:.9g}" in str(err) and f"y={err.value:.12g}" in str(err)
    assert not err.response.inside and err.response.t_exit == err.t


@pytest.mark.parametrize("case", list(EXITS))
def test_exit_returns_the_truncated_response(case):
    example, _, t_end, _ = EXITS[case]
    t_star, channel, _ = _expected_exit(case)
    T = np.linspace(0.0, t_end, 101)
    resp = cb.simulate(example.clsys, T, x0=example.x0, on_exit="return", **TIGHT)
    assert not resp.inside and resp.exit_channel == channel
    np.testing.assert_allclose(resp.t_exit, t_star, rtol=0, atol=1e-8)
    assert resp.time[-1] == resp.t_exit and resp.time.size < T.size
    np.testing.assert_array_equal(resp.time[:-1], T[T < resp.t_exit])
    assert np.all(resp.margin[:, :-1] > 0)
    assert resp.margin[channel, -1] < 1e-12
    assert resp.exit_value == resp.signal("y")[channel, -1]
    for signals in (resp.outputs, resp.states, resp.lower):
        assert np.asarray(signals).shape[-1] == resp.time.size


# -- exits the event location used to crash on ------------------------------------------------


def _ramp_to_the_upper_bound(t0, c):
    """Example 5 with K = 0 started at `t0` with f = c: y' = L D f = 3c, so y ramps into g(t).

    Returns the loop, x0 (y(t0) = 0.9 g(t0)) and the exit time by brentq on the closed form.
    """
    example = ex.example5(K=0.0)
    upper = lambda t: example.phi.corridor.upper(t)[0]  # noqa: E731
    y0 = 0.9 * upper(t0)
    t_star = brentq(lambda t: y0 + 3.0 * c * (t - t0) - upper(t), t0, t0 + 1.0, xtol=1e-15, rtol=1e-15)
    return example, np.array([y0, 0.0]), t_star  # L5 = [1, 2]


@pytest.mark.parametrize("t0, method", [(10.0, "LSODA"), (100.0, "LSODA"), (10.0, "Radau"), (10.0, "BDF")])
def test_exit_faster_than_the_float_spacing_of_t(t0, method):
    # Near an exit eps' grows like 1/(dPhi/deps); at t = 10 the floats are 1.8e-15 apart and
    # the last steps are shorter, so t + h == t while eps still moves.  solve_ivp's event
    # location then bracketed the exit by [t, t] and brentq raised "f(a) and f(b) must have
    # different signs" (LSODA); Radau and BDF failed with "step size less than spacing",
    # which was taken for a failure inside the corridor because the state checked was the
    # last output (t0), not the one at the failure.
    example, x0, t_star = _ramp_to_the_upper_bound(t0, 1.0)
    T = np.linspace(t0, t0 + 1.0, 11)
    with pytest.raises(cb.CorridorExit, match=r"^y\[0\] left the corridor through its upper bound") as info:
        cb.simulate(example.clsys, T, 1.0, x0, method=method)
    np.testing.assert_allclose(info.value.t, t_star, rtol=0, atol=1e-8)
    resp = cb.simulate(example.clsys, T, 1.0, x0, method=method, on_exit="return")
    assert not resp.inside and resp.exit_channel == 0 and resp.t_exit == info.value.t
    np.testing.assert_array_equal(resp.time, [t0, resp.t_exit])
    np.testing.assert_allclose(resp.exit_value, example.phi.corridor.upper(resp.t_exit)[0], rtol=0, atol=1e-8)


def test_exit_before_the_first_output_time_of_a_segment():
    # f jumps at 0.005, so [0.005, 0.01] is a segment whose only output time is 0.01; the exit
    # comes before it.  solve_ivp then returns t = [] as a list and the truncation
    # `sol.t < t_exit` raised TypeError.
    example = ex.example5(K=0.0)
    f = cb.PiecewiseConstant([0.0, 0.005], [0.0, 1.0])  # y = 4 until 0.005, then y' = 3
    upper = lambda t: example.phi.corridor.upper(t)[0]  # noqa: E731
    t_star = brentq(lambda t: 4.0 + 3.0 * (t - 0.005) - upper(t), 0.005, 0.01, xtol=1e-15, rtol=1e-15)
    resp = cb.simulate(example.clsys, [0.0, 0.01], f, example.x0, on_exit="return", **TIGHT)
    assert not resp.inside and resp.exit_channel == 0
    np.testing.assert_allclose(resp.t_exit, t_star, rtol=0, atol=1e-10)
    np.testing.assert_array_equal(resp.time, [0.0, resp.t_exit])


def test_an_output_already_past_the_exit_threshold_has_left_at_the_start():
    # y(0) inside the corridor but closer to its bound than exit_margin (1e-14) times its
    # width: |eps(0)| is past the exit threshold, so the event limit - |eps| starts <= 0 and
    # never crosses 0 downwards.  The exit went unnoticed: with K = 1 the run came back
    # "inside", with K = 0 eps ran on to NaN (inside=False, t_exit None).
    for K in (0.0, 1.0):
        example = ex.example5(K=K)
        y0 = ex.G0_5 - 5e-15 * 0.2 * ex.G0_5  # the corridor is (0.8 g, g), g(0) = 4.01
        resp = cb.simulate(example.clsys, 0.01, x0=[y0, 0.0], on_exit="return")
        assert not resp.inside and resp.t_exit == 0.0 and resp.exit_channel == 0
        np.testing.assert_array_equal(resp.time, [0.0])
        assert resp.margin[0, -1] < 1e-14 * 0.2 * ex.G0_5


def _example6_corner(a1, a2, a3, b, g1, g2, g3):
    """A corner of the paper's Example 6 robustness box, as benchmarks/bench_sweep.py builds it."""
    A = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [a1, a2, a3]])
    G = np.zeros((3, 3))
    G[2] = [g1, g2, g3]
    plant = cb.sector_plant(A, b * ex.B6, ex.L6, ex.D6, G=G, nonlinearity=lambda x, t: np.sin(x))
    x0 = np.array([5 / 3, 2 / 3, -1.0])
    phi = cb.eps_transform(cb.corridor_5_11(np.linalg.norm(ex.L6 @ x0) + 0.01), "logistic")
    K1, K2 = 0.01 * np.array([[0.0, 0.0], [-1.0, -1.0]]), np.array([[1.5, -1.75], [-1.0, 1.0]])
    return cb.closed_loop(plant, phi, cb.output_feedback(K1, K2)), x0


@pytest.mark.parametrize(
    "corner, t_end, t_exit",
    [
        # t + h == t at the exit (t = 10.7000000005): brentq "f(a) and f(b) must have different signs"
        ((-5.0, -2.0, -5.0, 0.5, -3.0, -3.0, -3.0), 11.0, None),
        # the exit comes before the first output time of the segment [1.2000000000000002, 1.3]: TypeError
        ((-5.0, -5.0, -3.0, 0.5, 3.0, 3.0, -3.0), 1.5, None),
        # LSODA accepted a NaN step at t = 0.4213 (eps at 29 of 32.2, going back): the next
        # segment raised "All components of the initial state `y0` must be finite".  The NaN
        # was spurious: with the right-hand side kept finite LSODA goes on to the exit that
        # Radau finds too.
        ((-5.0, -2.0, -3.0, 0.5, -3.0, -3.0, -3.0), 4.0, 3.6000000183),
    ],
    ids=["zero-length-step", "no-output-before-exit", "nan-step"],
)
def test_example6_corners_that_crashed_the_exit_location(corner, t_end, t_exit):
    # Corners of the robustness box with the paper's f = 0.1 + sin(3t) + sat(d/0.3) (seed 0,
    # generated over 20 s as in benchmarks/bench_sweep.py): y rides its bound at a relative
    # margin of 1e-14 before it leaves.
    clsys, x0 = _example6_corner(*corner)
    noise = cb.band_limited_white_noise(0.1, 0.1, 20.0, seed=0)
    f = cb.simulation.FunctionSignal(lambda t: 0.1 + np.sin(3 * t), size=1) + noise.map(
        lambda d: cb.saturate(d / 0.3))
    with pytest.raises(cb.CorridorExit) as info:
        cb.simulate(clsys, t_end, f, x0)
    resp = info.value.response
    assert not resp.inside and resp.time[-1] == resp.t_exit == info.value.t
    assert np.all(np.isfinite(resp.outputs)) and np.all(np.isfinite(resp.states))
    assert np.all(resp.margin[:, :-1] > 0)
    if t_exit is not None:
        np.testing.assert_allclose(resp.t_exit, t_exit, rtol=0, atol=1e-6)


# -- the general (non-fused) path -------------------------------------------------------------


def _user_state_feedback(A, B, L, K, name="user"):
    """(2_6) as a plain ct.nlsys without ``.law``: cb.simulate must take the general path."""
    n, v = A.shape[0], L.shape[0]
    K = K * np.eye(v) if np.ndim(K) == 0 else np.asarray(K)
    LB, LA = L @ B, L @ A
    return ct.nlsys(
        None, lambda t, x, w, params: -np.linalg.solve(LB, LA @ w[:n] + K @ w[n:]), name=name,
        inputs=[f"x[{i}]" for i in range(n)] + [f"eps[{k}]" for k in range(v)],
        outputs=[f"u[{i}]" for i in range(B.shape[1])],
    )


@pytest.mark.parametrize("noisy", [False, True], ids=["f=0", "noise"])
def test_general_path_matches_fused_path(noisy):
    user = ex.example5(controller=_user_state_feedback(ex.A5, ex.B5, ex.L5, 1.0))
    assert not user.clsys.spec.fusable
    fused = ex.loop("example5")
    T = np.linspace(0.0, 1.0, 101)
    f = ex.disturbance(1.0) if noisy else None
    got = cb.simulate(user.clsys, T, f, user.x0, **TIGHT)
    want = cb.simulate(fused.clsys, T, f, fused.x0, **TIGHT)
    assert got.inside and got.output_labels == want.output_labels
    np.testing.assert_array_equal(got.time, want.time)
    np.testing.assert_allclose(got.signal("y"), want.signal("y"), rtol=0, atol=1e-6)
    _close(got.outputs, want.outputs)
    np.testing.assert_allclose(got.states, want.states, rtol=0, atol=1e-6)
    np.testing.assert_allclose(got.margin, want.margin, rtol=0, atol=1e-6)


def test_user_controller_exit_is_located_exactly():
    """Open loop in eps (K = 0): y = 4 + 0.01 (e^(t/2) - 1) - ... reaches 4.01 at a closed-form time."""
    user = ex.example5(controller=_user_state_feedback(ex.A5, ex.B5, ex.L5, 0.0))
    t_star = 2 * np.log(3.91 / 3.9)
    T = np.linspace(0.0, 0.02, 201)
    resp = cb.simulate(user.clsys, T, x0=user.x0, on_exit="return", **TIGHT)
    assert not resp.inside and resp.exit_channel == 0 and resp.path == "functions"
    np.testing.assert_allclose(resp.t_exit, t_star, rtol=0, atol=1e-8)
    assert resp.time[-1] == resp.t_exit and resp.min_margin >= 0
    with pytest.raises(cb.CorridorExit, match=r"^y\[0\] left the corridor through its upper bound"):
        cb.simulate(user.clsys, T, x0=user.x0, **TIGHT)


# -- bad input ------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "name, x0, match",
    [
        ("example5", [2.0, 1.1], r"^y\[0\]\(0\) = 4\.2 is not inside the corridor \(3\.208, 4\.01\) "
                                 r"at t=0: 0\.19 above the bound; widen the start of the corridor "
                                 r"with cb\.initial_margin \(eq\. \(5_12\)\) or change x0$"),
        ("example5", [2.0, 0.0], r"^y\[0\]\(0\) = 2 is not inside the corridor \(3\.208, 4\.01\) "
                                 r"at t=0: 1\.21 below the bound; .*cb\.initial_margin \(eq\. \(5_12\)\)"),
        ("example5", [2.005, 1.0025], r"^y\[0\]\(0\) = 4\.01 is not inside .*: 0 above the bound"),
        ("example6", [1.0, 0.0, 0.0], r"^y\[1\]\(0\) = 1 is not inside the corridor \(1\.8, "
                                      r"5\.13110255093\) at t=0: 0\.8 below the bound"),
        ("example7", [2.5, 0.0, 0.0], r"^y\[0\]\(0\) = 2\.5 is not inside the corridor \(1\.8, 2\.2\) "
                                      r"at t=0: 0\.3 above the bound"),
    ],
)
def test_initial_output_outside_the_corridor(name, x0, match):
    with pytest.raises(ValueError, match=match):
        cb.simulate(ex.loop(name).clsys, 1.0, x0=x0)


def test_initial_margin_fixes_an_outside_start():
    x0 = [2.0, 1.1]  # y(0) = 4.2 > 4.01
    phi = cb.eps_transform(cb.initial_margin(ex.corridor5(), 0.5, 2.0))  # (5_12)
    clsys = cb.closed_loop(cb.linear_plant(ex.A5, ex.B5, ex.L5, D=ex.D5), phi,
                           cb.state_feedback(ex.A5, ex.B5, ex.L5, 1.0))
    assert cb.simulate(clsys, 5.0, x0=x0).inside


def test_general_path_checks_the_initial_output():
    user = ex.example5(controller=_user_state_feedback(ex.A5, ex.B5, ex.L5, 1.0))
    with pytest.raises(ValueError, match=r"^y\[0\]\(0\) = 4\.2 is not inside .*cb\.initial_margin"):
        cb.simulate(user.clsys, 1.0, x0=[2.0, 1.1])


@pytest.mark.parametrize(
    "name, args, kwargs, match",
    [
        ("example7", (1.0, None, [2.0, 1.0, 1.0, 0.0]), {},
         r"^x0 must have 3 entries \(the plant's state\) or 6 \(plant and controller states\), got 4; or pass the controller's state as xi0$"),
        ("example6", (1.0, None, [1.0, 1.0]), {}, r"^x0 must have 3 entries"),
        ("example5", (1.0, None, [[2.0, 1.0], [2.0, 1.0]]), {}, r"^x0 must be a vector"),
        ("example5", (1.0, None, [2.0, np.nan]), {}, r"^x0 must be finite"),
        ("example5", (1.0, [0.1, 0.2], ex.X05), {}, r"^f must have size 1, got a signal of size 2: an array f is a constant"),
        ("example5", (1.0, np.inf, ex.X05), {}, r"^f must be finite"),
        ("example5", (1.0, cb.band_limited_white_noise(0.1, 0.1, 1.0, seed=0, size=2), ex.X05), {},
         r"^f must have size 1, got a signal of size 2$"),
        ("example5", ([0.0, 1.0, 0.5], None, ex.X05), {}, r"^T must be strictly increasing: T\[1\]=.*1\.0.* is "
                                                    r"followed by T\[2\]=.*0\.5"),
        ("example5", ([0.0, 1.0, 1.0, 2.0], None, ex.X05), {}, r"^T must be strictly increasing"),
        ("example5", ([0.0, np.nan, 2.0], None, ex.X05), {}, r"^T must be finite"),
        ("example5", ([0.0], None, ex.X05), {}, r"^T must be a 1-D array of at least 2 times"),
        ("example5", (np.zeros((2, 3)), None, ex.X05), {}, r"^T must be a 1-D array of at least 2 times"),
        ("example5", (-1.0, None, ex.X05), {}, r"^T must be > 0, got T=-1\.0"),
        ("example5", (np.inf, None, ex.X05), {}, r"^T must be finite"),
        ("example5", (1.0, None, ex.X05), {"on_exit": "warn"},
         r"^on_exit must be one of \('raise', 'return'\), got 'warn'$"),
        ("example5", (1.0, None, ex.X05), {"rtol": 0.0}, r"^rtol must be > 0, got rtol=0\.0$"),
        ("example5", (1.0, None, ex.X05), {"atol": np.nan}, r"^atol must be finite"),
        ("example5", (1.0, None, ex.X05), {"max_step": 0.0}, r"^max_step must be a positive number"),
        ("example5", (1.0, None, ex.X05), {"exit_margin": -1e-3}, r"^exit_margin must be > 0"),
    ],
)
def test_simulate_rejects_bad_values(name, args, kwargs, match):
    with pytest.raises(ValueError, match=match):
        cb.simulate(ex.loop(name).clsys, *args, **kwargs)


def test_simulate_rejects_a_disturbance_for_a_plant_without_one():
    clsys = cb.closed_loop(cb.linear_plant(ex.A5, ex.B5, ex.L5), ex.loop("example5").phi,
                           cb.state_feedback(ex.A5, ex.B5, ex.L5, 1.0))
    assert cb.simulate(clsys, 1.0, x0=ex.X05).inside
    for f in (0.1, ex.smooth_disturbance, ex.disturbance(1.0)):
        with pytest.raises(ValueError, match=r"^f was given but the plant has no disturbance input"):
            cb.simulate(clsys, 1.0, f, ex.X05)


@pytest.mark.parametrize(
    "call, match",
    [
        (lambda c: cb.simulate(c, 1.0, x0=ex.X05, tol=1e-6),
         r"^simulate\(\) got an unexpected keyword argument 'tol'$"),
        (lambda c: cb.simulate(c, 1.0, None, ex.X05, "LSODA"), r"takes from 2 to 4 positional arguments"),
        (lambda c: cb.simulate(c.spec.plant, 1.0, x0=ex.X05), r"^clsys must come from cb\.closed_loop"),
        (lambda c: cb.simulate(c, 1.0, "noise", ex.X05), r"^f must be None, a Signal, a callable"),
        (lambda c: cb.simulate(c, 1.0, x0=ex.X05, rtol="tight"), r"^rtol must be a real number"),
    ],
    ids=["unknown-keyword", "positional-option", "not-a-closed-loop", "f-string", "rtol-string"],
)
def test_simulate_rejects_bad_types(call, match):
    with pytest.raises(TypeError, match=match):
        call(ex.loop("example5").clsys)


def test_simulate_accepts_a_horizon_and_the_whole_state():
    example = ex.loop("example7")
    resp = cb.simulate(example.clsys, 0.5, x0=np.concatenate([example.x0, np.zeros(3)]))
    np.testing.assert_array_equal(resp.time, np.linspace(0.0, 0.5, 2001))
    again = cb.simulate(example.clsys, 0.5, x0=example.x0)
    np.testing.assert_array_equal(resp.outputs, again.outputs)


def test_the_argument_order_of_0_1_is_refused_with_the_new_order():
    """simulate(clsys, T, x0, f) of ctrlbounds 0.1 is a TypeError naming the 0.2 order."""
    example = ex.loop("example5")
    f = ex.disturbance(1.0)
    with pytest.raises(TypeError, match=r"^x0 is a disturbance \(.*\), not an initial state: the "
                                        r"order is simulate\(clsys, T, f, x0\)"):
        cb.simulate(example.clsys, 1.0, example.x0, f)
    with pytest.raises(TypeError, match=r"^f has 2 entries, the size of an initial state, but the "
                                        r"plant has 1 disturbance inputs: the order is"):
        cb.simulate(example.clsys, 1.0, example.x0)
    by_keyword = cb.simulate(example.clsys, 1.0, x0=example.x0, f=f)
    by_position = cb.simulate(example.clsys, 1.0, f, example.x0)
    np.testing.assert_array_equal(by_keyword.outputs, by_position.outputs)


def test_x0_defaults_to_zero_as_in_python_control():
    """Without x0 the plant starts at zero, like ct.input_output_response's initial_state."""
    A, B, L = [[-1.0]], [[1.0]], [[1.0]]
    clsys = cb.closed_loop(cb.linear_plant(A, B, L), cb.eps_transform(cb.Corridor(-1.0, 2.0)),
                           cb.state_feedback(A, B, L, 1.0))
    np.testing.assert_array_equal(cb.simulate(clsys, 1.0).states,
                                  cb.simulate(clsys, 1.0, x0=[0.0]).states)
