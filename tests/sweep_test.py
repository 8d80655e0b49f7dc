"""Tests of ctrlbounds.sweeps: samplers, the batch solver, batch vs loop, results, errors, Dask."""

import dataclasses
import functools

import control as ct
import numpy as np
import pytest
from scipy.integrate import solve_ivp

import ctrlbounds as cb
from ctrlbounds.simulation import FunctionSignal
from ctrlbounds.sweeps import Choice, Interval, SweepResult, sweep
from ctrlbounds.integrators.batch_radau import radau_tableau, solve_batch_radau
from ctrlbounds.families.space import SAMPLERS, as_space, sample_space
from ctrlbounds.families.structure import structure_key
from ctrlbounds.sweeps.batch_loop import BatchLoop
from ctrlbounds.simulation.signals import as_signal

# --- Example 6, built from the public API (module level: picklable for Dask) -----------
B_NOMINAL = np.array([[1.0, 2.0], [1.0, 1.0], [1.0, 2.0]])
D6 = np.ones((3, 1))
L6 = np.array([[2.0, 1.0, 1.0], [1.0, 2.0, 1.0]])
K1 = 0.01 * np.array([[0.0, 0.0], [-1.0, -1.0]])
K2 = np.array([[1.5, -1.75], [-1.0, 1.0]])
X0 = np.array([5 / 3, 2 / 3, -1.0])
PHI6 = cb.eps_transform(cb.corridor_5_11(np.linalg.norm(L6 @ X0) + 0.01), "logistic")
CTRL6 = cb.output_feedback(K1, K2)
SPACE6 = {"a1": (-5.0, 0.1), "a2": (-5.0, -2.0), "a3": (-5.0, -3.0), "b": (0.5, 10.0),
          "g1": (-3.0, 3.0), "g2": (-3.0, 3.0), "g3": (-3.0, 3.0)}


def build6(p):
    """Example 6 with A's last row (a1, a2, a3), B = b B_nominal (ERRATA.md 12), G's last row."""
    A = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [p["a1"], p["a2"], p["a3"]]])
    G = np.zeros((3, 3))
    G[2] = [p["g1"], p["g2"], p["g3"]]
    plant = cb.sector_plant(A, p["b"] * B_NOMINAL, L6, D6, G=G, nonlinearity=lambda x, t: np.sin(x))
    return cb.closed_loop(plant, PHI6, CTRL6), X0


def paper_f(t_end):
    """The disturbance (2_10)."""
    noise = cb.band_limited_white_noise(0.1, 0.1, t_end, seed=0)
    return FunctionSignal(lambda t: 0.1 + np.sin(3 * t), size=1) + noise.map(
        lambda d: cb.saturate(d / 0.3))


PHI1 = cb.eps_transform(cb.Corridor(-1.0, 1.0), "logistic")


def build1(p):
    """A scalar plant with Theorem 2's feedback; K < 0 makes eps grow and the output leave."""
    plant = cb.linear_plant([[p["a"]]], [[1.0]], [[1.0]], D=[[1.0]])
    return cb.closed_loop(plant, PHI1, cb.state_feedback([[p["a"]]], [[1.0]], [[1.0]], p["K"])), [0.3]


def loop_outcomes(build, result, T, f=None):
    """cb.simulate on every case of a sweep result."""
    out = []
    for i in range(len(result)):
        clsys, x0 = build(result.case(i).params)
        out.append(cb.simulate(clsys, T, f, x0, on_exit="return"))
    return out


def assert_matches_loop(result, responses):
    for i, resp in enumerate(responses):
        case = result.case(i)
        assert case.inside == resp.inside, (i, case, resp.t_exit)
        assert abs(case.min_margin - resp.min_margin) < 1e-6
        if resp.inside:  # at an exit |u| and |eps| blow up: their maxima mean nothing
            np.testing.assert_allclose(case.max_abs_u, resp.max_abs_u,
                                       rtol=1e-4)
            np.testing.assert_allclose(case.max_abs_eps, resp.max_abs_eps,
                                       rtol=1e-3)
        else:
            assert abs(case.t_exit - resp.t_exit) < 1e-5
            assert case.exit_channel == resp.exit_channel


# --- batch vs loop ----------------------------------------------------------------------
@pytest.mark.parametrize("with_f", [False, True])
def test_example6_batch_matches_loop(with_f):
    T = 4.0
    f = paper_f(T) if with_f else None
    result = sweep(build6, SPACE6, T, n=6, seed=3, f=f, progress=False)
    assert set(result.path) == {"batch"}
    assert_matches_loop(result, loop_outcomes(build6, result, T, f))


def test_exits_match_loop():
    result = sweep(build1, {"a": (-1.0, 1.0), "K": (-2.0, 2.0)}, 3.0, n=8, seed=1,
                   f=lambda t: 0.2 * np.sin(t), progress=False)
    assert 0 < result.fraction_inside < 1
    assert_matches_loop(result, loop_outcomes(build1, result, 3.0, lambda t: 0.2 * np.sin(t)))
    exited = result.failures()
    assert all(c.status == "exited" and np.isfinite(c.t_exit) for c in exited)


def test_rk45_method_matches_loop():
    result = sweep(build1, {"a": (-1.0, 0.0), "K": (1.0, 2.0)}, 2.0, n=4, progress=False,
                   method="RK45")
    assert_matches_loop(result, loop_outcomes(build1, result, 2.0))


@pytest.mark.slow
def test_batch_failure_is_resimulated_not_an_exit():
    """A corner of Example 6's box that rides its bound 5e-14 of the width inside.

    The batch Radau solver's step falls to the float spacing at the noise's
    jump at t = 9.0 and it gives up; that is not an exit: the case is simulated
    again with cb.simulate (LSODA stays inside there, margin 1.8e-14), and the
    sweep reports that verdict.
    """
    corner = {"a1": [0.1], "a2": [-2.0], "a3": [-3.0], "b": [0.5], "g1": [-3.0], "g2": [3.0],
              "g3": [-3.0]}
    T, f = 10.0, paper_f(10.0)
    result = sweep(build6, corner, T, n=1, sampler="grid", f=f, progress=False)
    assert result.path[0] == "simulate"
    assert_matches_loop(result, loop_outcomes(build6, result, T, f))


def build6_own_corridor(p):
    """Example 6 with the corridor (5_11) built anew in every case, g0 from the parameter `m`."""
    clsys, x0 = build6(p)
    phi = cb.eps_transform(cb.corridor_5_11(np.linalg.norm(L6 @ X0) + p.get("m", 0.01)), "logistic")
    return cb.closed_loop(clsys.spec.plant, phi, CTRL6), x0


def test_equal_transforms_built_per_case_share_one_group():
    params = [{**{k: lo for k, (lo, _) in SPACE6.items()}, "m": 0.01} for _ in range(3)]
    specs = [build6_own_corridor(p)[0].spec for p in params]
    assert len({id(spec.transform) for spec in specs}) == 3
    loop = BatchLoop(specs, as_signal(None, 1))
    assert len(loop.phis) == 1
    shared = sweep(build6, SPACE6, 3.0, n=4, progress=False)
    own = sweep(build6_own_corridor, SPACE6, 3.0, n=4, progress=False)
    np.testing.assert_array_equal(own.min_margin, shared.min_margin)
    np.testing.assert_array_equal(own.inside, shared.inside)


def test_different_transforms_per_case_match_loop():
    space = {**SPACE6, "m": (0.01, 0.5)}
    result = sweep(build6_own_corridor, space, 3.0, n=5, seed=2, progress=False)
    assert set(result.path) == {"batch"}
    assert_matches_loop(result, loop_outcomes(build6_own_corridor, result, 3.0))


def scaled_sin(c):
    """A nonlinearity closing over `c`: one code object, different closures."""
    return lambda x, t: c * np.sin(x)


@pytest.mark.parametrize("a, b, same", [
    (lambda: cb.eps_transform(cb.corridor_5_11(3.0)), lambda: cb.eps_transform(cb.corridor_5_11(3.0)),
     True),
    (lambda: cb.eps_transform(cb.corridor_5_11(3.0)), lambda: cb.eps_transform(cb.corridor_5_11(3.1)),
     False),
    (lambda: cb.eps_transform(cb.corridor_5_11(3.0), "logistic"),
     lambda: cb.eps_transform(cb.corridor_5_11(3.0), "rational"), False),
    (lambda: functools.partial(np.multiply, 2.0), lambda: functools.partial(np.multiply, 3.0), False),
    (lambda: scaled_sin(2.0), lambda: scaled_sin(2.0), True),
    (lambda: scaled_sin(2.0), lambda: scaled_sin(3.0), False),
    (lambda: np.array([1.0, 2.0]), lambda: np.array([1.0, 2.0]), True),
    (lambda: np.array([1.0, 2.0]), lambda: np.array([1.0, 2.5]), False),
])
def test_structure_key(a, b, same):
    """Equal keys exactly for values that compute the same; never for unknown objects' contents."""
    assert (structure_key(a()) == structure_key(b())) is same


@pytest.mark.parametrize("sigmoid", ["logistic", "rational", "exponential"])
def test_batch_jacobian_matches_central_differences(sigmoid):
    """The analytic eps-columns of BatchLoop.jacobian (eq. (2_3)) against differences of rhs."""
    phi = cb.eps_transform(cb.corridor_5_11(np.linalg.norm(L6 @ X0) + 0.01), sigmoid)
    points = sample_space(as_space(SPACE6), 6, seed=4)
    specs = [cb.closed_loop(build6({k: points[k][i] for k in SPACE6})[0].spec.plant, phi,
                            CTRL6).spec for i in range(6)]
    loop = BatchLoop(specs, as_signal(lambda t: np.sin(3 * t), 1))
    rng = np.random.default_rng(7)
    X = loop.initial_states([X0] * 6, 0.0) + rng.normal(scale=0.5, size=(6, loop.size))
    t, cases = rng.uniform(0.0, 5.0, 6), np.arange(6)
    J = loop.jacobian(t, X, cases)
    numeric = np.empty_like(J)
    for j in range(loop.size):
        step = np.zeros_like(X)
        step[:, j] = 1e-6 * np.maximum(1.0, np.abs(X[:, j]))
        numeric[:, :, j] = (loop.rhs(t, X + step, cases) - loop.rhs(t, X - step, cases)) \
            / (2 * step[:, j])[:, None]
    np.testing.assert_allclose(J, numeric, rtol=2e-6, atol=1e-6 * np.abs(numeric).max())
    f, J_both = loop.rhs_and_jacobian(t, X, cases)   # one evaluation, the same values
    np.testing.assert_array_equal(f, loop.rhs(t, X, cases))
    np.testing.assert_array_equal(J_both, J)


def user_plant_build(p):
    """A user plant (no .model): the closed loop is not fusable."""
    plant = ct.nlsys(lambda t, x, u, params: p["a"] * x + u[0], lambda t, x, u, params: x,
                     inputs=["u[0]"], outputs=["y[0]"], states=1, name="plant")
    ctrl = cb.output_feedback([[0.0]], [[-1.0]])
    return cb.closed_loop(plant, PHI1, ctrl), [0.2]


def test_user_blocks_fall_back_to_simulate():
    result = sweep(user_plant_build, {"a": (-1.0, 0.5)}, 1.0, n=3, progress=False)
    assert set(result.path) == {"simulate"}
    assert_matches_loop(result, loop_outcomes(user_plant_build, result, 1.0))


# --- samplers ---------------------------------------------------------------------------
@pytest.mark.parametrize("sampler", ["sobol", "lhs", "random"])
@pytest.mark.parametrize("n", [1, 5, 16])
def test_samplers_shapes_bounds_reproducible(sampler, n):
    space = {"x": (-2.0, 3.0), "y": (0.5, 0.75), "z": [1, 2, 3]}
    points = sample_space(space, n, sampler=sampler, seed=7)
    assert all(len(v) == n for v in points.values())
    assert points["x"].min() >= -2.0 and points["x"].max() <= 3.0
    assert points["y"].min() >= 0.5 and points["y"].max() <= 0.75
    assert set(points["z"]) <= {1, 2, 3}
    again = sample_space(space, n, sampler=sampler, seed=7)
    other = sample_space(space, n, sampler=sampler, seed=8)
    np.testing.assert_array_equal(points["x"], again["x"])
    assert not np.array_equal(points["x"], other["x"])


def test_corners_and_grid():
    space = {"x": (0.0, 1.0), "y": (2.0, 4.0), "mode": ["a", "b"]}
    points = sample_space(space, 4, sampler="random", corners=True)
    assert len(points["x"]) == 4 + 2 * 2 * 2
    corners = set(zip(points["x"][4:], points["y"][4:], points["mode"][4:]))
    assert corners == {(x, y, m) for x in (0.0, 1.0) for y in (2.0, 4.0) for m in "ab"}
    grid = sample_space({"x": (0.0, 1.0), "y": (2.0, 4.0)}, 10, sampler="grid")
    assert len(grid["x"]) == 9 and sorted(set(grid["x"])) == [0.0, 0.5, 1.0]


def test_interval_and_choice_objects():
    space = as_space({"x": Interval(0.0, 1.0), "c": Choice((3.0,))})
    assert space["x"].name == "x" and space["c"].values == (3.0,)
    assert SAMPLERS == ("sobol", "lhs", "random", "grid")


# --- result -----------------------------------------------------------------------------
@pytest.fixture(scope="module")
def mixed_result():
    """Some cases inside, some exit, one build error."""
    def build(p):
        if p["K"] > 1.9:
            raise RuntimeError("no controller for K > 1.9")
        return build1(p)

    return sweep(build, {"a": (-1.0, 1.0), "K": (-2.0, 2.0)}, 2.0, n=16, seed=2, corners=True,
                 progress=False)


def test_result_methods(mixed_result):
    r = mixed_result
    assert isinstance(r, SweepResult) and len(r) == 20
    assert set(r.status) == {"inside", "exited", "error"}
    simulated = r.status != "error"
    assert r.fraction_inside == pytest.approx(np.mean(r.inside[simulated]))
    worst = r.worst()
    assert worst.min_margin == np.min(r.min_margin[simulated])
    failures = r.failures()
    assert [c.index for c in failures] == list(np.flatnonzero(r.status != "inside"))
    errors = [c for c in failures if c.status == "error"]
    assert errors and all("RuntimeError: no controller" in c.error for c in errors)
    assert all(np.isnan(c.min_margin) for c in errors)
    assert all(c.params["K"] > 1.9 for c in errors)
    assert "errors" in r.summary() and "SweepResult" in repr(r)
    with pytest.raises(dataclasses.FrozenInstanceError):
        r.horizon = 3.0
    with pytest.raises(ValueError, match="read-only"):
        r.min_margin[0] = 1.0


def test_to_pandas(mixed_result):
    pytest.importorskip("pandas")
    df = mixed_result.to_pandas()
    assert len(df) == len(mixed_result)
    assert list(df.columns[:2]) == ["a", "K"]
    for column in ("inside", "min_margin", "max_abs_u", "max_abs_eps", "t_exit"):
        assert column in df.columns
    np.testing.assert_array_equal(df["inside"].to_numpy(), mixed_result.inside)


def test_plot_margins(mixed_result):
    import matplotlib

    matplotlib.use("Agg")
    ax = mixed_result.plot_margins("a", "K")
    assert ax.get_xlabel() == "a" and ax.get_ylabel() == "K"
    with pytest.raises(ValueError, match="^'c' is not a parameter"):
        mixed_result.plot_margins("a", "c")


# --- bad input --------------------------------------------------------------------------
@pytest.mark.parametrize("space, message", [
    ({"a": (1.0, -1.0), "K": (1.0, 2.0)}, r"space\['a'\] = \(1.0, -1.0\) is inverted"),
    ({"a": (1.0, 1.0), "K": (1.0, 2.0)}, r"space\['a'\] = \(1.0, 1.0\) is an empty interval"),
    ({"a": [], "K": (1.0, 2.0)}, r"space\['a'\] is an empty list"),
    ({"a": (0.0, np.inf), "K": (1.0, 2.0)}, r"space\['a'\]: the interval's high must be finite"),
    ({}, "space is empty"),
])
def test_bad_space(space, message):
    with pytest.raises(ValueError, match=message):
        sweep(build1, space, 1.0, n=2, progress=False)


def test_bad_arguments():
    space = {"a": (-1.0, 0.0), "K": (1.0, 2.0)}
    with pytest.raises(ValueError, match=r"^build needs parameter 'K', which is not in space "
                                         r"\(space defines: a\)"):
        sweep(build1, {"a": (-1.0, 0.0)}, 1.0, n=2, progress=False)
    with pytest.raises(ValueError, match="^n must be >= 1, got n=0"):
        sweep(build1, space, 1.0, n=0, progress=False)
    with pytest.raises(TypeError, match="^n must be an integer"):
        sweep(build1, space, 1.0, n=2.5, progress=False)
    with pytest.raises(ValueError, match="^unknown sampler 'halton'"):
        sweep(build1, space, 1.0, n=2, sampler="halton", progress=False)
    with pytest.raises(ValueError, match="^sampler='grid' needs n >= 4"):
        sweep(build1, space, 1.0, n=3, sampler="grid", progress=False)
    with pytest.raises(TypeError, match="^build must be a callable"):
        sweep("build", space, 1.0, progress=False)
    with pytest.raises(TypeError, match="unexpected keyword argument 'tol'"):
        sweep(build1, space, 1.0, n=2, tol=1e-3)
    with pytest.raises(TypeError, match="^executor must be"):
        sweep(build1, space, 1.0, n=2, executor=4, progress=False)
    with pytest.raises(ValueError, match="^unknown method 'Euler'; use one of \\('RK45', "):
        sweep(build1, space, 1.0, n=2, method="Euler", progress=False)
    with pytest.raises(ValueError, match="^T must be > 0"):
        sweep(build1, space, -1.0, n=2, progress=False)


def test_build_errors_are_isolated():
    def build(p):
        if p["a"] > 0:
            raise ValueError(f"cannot build a={p['a']:.3f}")
        if p["K"] > 1.8:
            return "not a closed loop"
        return build1(p)

    result = sweep(build, {"a": (-1.0, 1.0), "K": (1.0, 2.0)}, 1.0, n=16, progress=False)
    bad_a = result.params["a"] > 0
    assert np.all(result.status[bad_a] == "error")
    assert all(result.error[i].startswith("ValueError: cannot build a=") for i in np.flatnonzero(bad_a))
    bad_return = ~bad_a & (result.params["K"] > 1.8)
    assert all("TypeError: build(params) must return (closed_loop, x0)" in result.error[i]
               for i in np.flatnonzero(bad_return))
    good = ~bad_a & ~bad_return
    assert np.any(good) and np.all(result.status[good] == "inside")
    assert np.all(np.isfinite(result.min_margin[good]))


def test_initial_state_outside_is_a_case_error():
    def build(p):
        clsys, _ = build1(p)
        return clsys, [p["y0"]]

    result = sweep(build, {"a": [-1.0], "K": [1.0], "y0": [0.5, 1.5]}, 1.0, n=2,
                   sampler="grid", progress=False)
    assert list(result.status) == ["inside", "error"]
    assert "is not inside the corridor" in result.error[1]


# --- the batch solver -------------------------------------------------------------------
def test_radau_tableau_is_scipys_for_three_stages():
    from scipy.integrate._ivp import radau

    tab = radau_tableau(3)
    np.testing.assert_allclose(tab.c, radau.C, atol=1e-14)
    np.testing.assert_allclose(tab.E, radau.E, rtol=1e-12)
    np.testing.assert_allclose(tab.mu_real, radau.MU_REAL, rtol=1e-13)
    np.testing.assert_allclose(tab.mu_complex[0], radau.MU_COMPLEX, rtol=1e-13)
    np.testing.assert_allclose(tab.P.T, radau.P, rtol=1e-12)
    with pytest.raises(ValueError, match="^stages must be an odd number >= 3"):
        radau_tableau(4)


@pytest.mark.parametrize("stages", [3, 5, 7])
def test_radau_batch_accuracy_stiff_and_not(stages):
    lam = np.array([-1.0, -50.0, -1e4, 0.3])

    def rhs(t, x, cases):
        return (lam[cases] * (x[:, 0] - np.sin(t)) + np.cos(t))[:, None]

    t_eval = np.linspace(0.0, 3.0, 31)
    sol = solve_batch_radau(rhs, (0.0, 3.0), np.ones((4, 1)), t_eval=t_eval, rtol=1e-9,
                            atol=1e-12, stages=stages, breakpoints=[1.0, 2.0])
    exact = np.sin(t_eval)[None] + np.exp(lam[:, None] * t_eval[None])
    assert sol.status.tolist() == [0, 0, 0, 0]
    np.testing.assert_allclose(sol.y[:, 0, -1], exact[:, -1], rtol=1e-7, atol=1e-9)
    np.testing.assert_allclose(sol.y[[0, 1, 3], 0], exact[[0, 1, 3]], rtol=1e-6, atol=1e-8)


def test_radau_bad_arguments():
    def rhs(t, x, cases):
        return -x

    args = (rhs, (0.0, 1.0), np.ones((2, 1)))
    with pytest.raises(ValueError, match="^stages must be 3, 5 or 7, got 4"):
        solve_batch_radau(*args, t_eval=[0.0, 1.0], stages=4)
    with pytest.raises(TypeError, match="^jac must be callable or None"):
        solve_batch_radau(*args, t_eval=[0.0, 1.0], jac=np.eye(1))
    with pytest.raises(ValueError, match=r"^jac\(t, x, cases\) must return an array of shape"):
        solve_batch_radau(*args, t_eval=[0.0, 1.0], jac=lambda t, x, cases: np.ones((2, 2, 2)))

    class Fixed:
        """A right-hand side with ``at`` whose stage function returns the wrong shape."""

        def __call__(self, t, x, cases):
            return -x

        def at(self, t, cases):
            return lambda x, rows=None: np.zeros((1, 1))

    with pytest.raises(ValueError, match=r"^rhs\(t, x, cases\) must return an array of shape"):
        solve_batch_radau(Fixed(), (0.0, 1.0), np.ones((2, 1)), t_eval=[0.0, 1.0])


def test_radau_jac_may_return_f_too():
    """``jac -> (f, J)`` (one evaluation for both) gives the run of ``jac -> J``; bad f refused."""
    mu = np.array([1.0, 30.0, 1000.0])

    def rhs(t, x, cases):
        return np.column_stack([x[:, 1], mu[cases] * (1 - x[:, 0] ** 2) * x[:, 1] - x[:, 0]])

    def jac(t, x, cases):
        m = mu[cases]
        return np.stack([np.column_stack([np.zeros_like(m), np.ones_like(m)]),
                         np.column_stack([-2 * m * x[:, 0] * x[:, 1] - 1, m * (1 - x[:, 0] ** 2)])],
                        axis=1)

    args = (rhs, (0.0, 2.0), np.tile([2.0, 0.0], (3, 1)))
    options = dict(t_eval=np.linspace(0.0, 2.0, 5), rtol=1e-8, atol=1e-10)
    plain = solve_batch_radau(*args, jac=jac, **options)
    both = solve_batch_radau(*args, jac=lambda t, x, cases: (rhs(t, x, cases), jac(t, x, cases)),
                             **options)
    assert plain.status.tolist() == [0, 0, 0]
    np.testing.assert_array_equal(both.y, plain.y)
    np.testing.assert_array_equal(both.nfev, plain.nfev)
    ref = solve_ivp(lambda t, x: rhs(t, x[None], np.array([2]))[0], (0.0, 2.0), [2.0, 0.0],
                    method="Radau", t_eval=options["t_eval"], rtol=1e-11, atol=1e-13)
    np.testing.assert_allclose(plain.y[2], ref.y, rtol=1e-6, atol=1e-8)
    with pytest.raises(ValueError, match=r"returned f of shape \(3, 1\) for x of shape \(3, 2\)"):
        solve_batch_radau(*args, jac=lambda t, x, cases: (x[:, :1], jac(t, x, cases)), **options)


def test_radau_events_match_scipy():
    w = np.array([1.0, 2.0, 3.0])

    def rhs(t, x, cases):
        return np.column_stack([x[:, 1], -w[cases] ** 2 * x[:, 0]])

    sol = solve_batch_radau(rhs, (0.0, 5.0), np.tile([1.0, 0.0], (3, 1)),
                            t_eval=np.linspace(0, 5, 11), rtol=1e-10, atol=1e-12,
                            event=lambda t, x, cases: x[:, :1])
    np.testing.assert_allclose(sol.t_event, np.pi / (2 * w), rtol=1e-8)
    assert sol.status.tolist() == [1, 1, 1]
    for i in range(3):
        ref = solve_ivp(lambda t, x: [x[1], -w[i] ** 2 * x[0]], (0, 5), [1.0, 0.0],
                        t_eval=sol.t[sol.t < sol.t_event[i]], rtol=1e-11, atol=1e-13)
        np.testing.assert_allclose(sol.y[i, 0, :ref.t.size], ref.y[0], atol=1e-7)
        assert np.all(np.isnan(sol.y[i, :, ref.t.size:]))


# --- Dask --------------------------------------------------------------------------------
def test_dask_cluster_matches_single_process():
    distributed = pytest.importorskip("distributed")
    space = {"a": (-1.0, 1.0), "K": (-2.0, 2.0)}
    local = sweep(build1, space, 2.0, n=8, seed=4, progress=False)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster, \
            distributed.Client(cluster) as client:
        remote = sweep(build1, space, 2.0, n=8, seed=4, progress=False,
                       executor=client.get_executor(), chunk_size=3)
    np.testing.assert_array_equal(remote.status, local.status)
    for name in ("min_margin", "max_abs_u", "max_abs_eps", "t_exit"):
        np.testing.assert_allclose(getattr(remote, name), getattr(local, name), rtol=1e-12)
    for name in local.names:
        np.testing.assert_array_equal(remote.params[name], local.params[name])


@pytest.mark.parametrize("method", ["LSODA", "BDF"])
def test_a_method_without_batch_solver_runs_each_case_through_simulate(method):
    """``method`` is a solve_ivp name in sweep as in simulate; non-batch ones go case by case."""
    space = {"a": (-1.0, 1.0), "K": (-1.0, 3.0)}
    result = sweep(build1, space, 1.0, n=4, method=method, progress=False)
    assert set(result.path) == {"simulate"}
    for i in range(len(result)):
        clsys, x0 = build1(result.case(i).params)
        want = cb.simulate(clsys, np.linspace(0.0, 1.0, 2001), x0=x0, method=method,
                           on_exit="return")
        np.testing.assert_allclose(result.min_margin[i], want.min_margin, rtol=1e-12)


# --- input limits on the batch path (issue 19) --------------------------------------------
def _limited_build(limit):
    def build(p):
        A = np.array([[0.0, 1.0], [p["a"], 2.0]])
        B, L, D = [[0.0], [1.0]], [[1.0, 2.0]], [[1.0], [1.0]]
        plant = cb.linear_plant(A, B, L, D)
        phi = cb.eps_transform(cb.scaled_corridor(cb.funnel(g0=4.01, g_inf=0.1, rate=0.5),
                                                  r_low=0.8, r_up=1.0))
        return cb.closed_loop(plant, phi, cb.state_feedback(A, B, L, K=1.0),
                              u_limits=(-limit, limit)), [2.0, 1.0]
    return build


@pytest.mark.parametrize("limit", [2.5, 50.0], ids=["binding", "free"])
def test_limited_loops_run_batched_and_match_simulate(limit):
    build = _limited_build(limit)
    f = lambda t: np.sin(3 * t)  # noqa: E731
    result = sweep(build, {"a": (0.5, 1.5)}, 4.0, n=4, f=f, progress=False)
    assert set(result.path) == {"batch"}
    responses = loop_outcomes(build, result, 4.0, f)
    assert any(r.saturated.any() for r in responses) == (limit == 2.5)
    assert_matches_loop(result, responses)
