"""Tests of ctrlbounds.integrators.batch_rk against scipy's solve_ivp (RK45)."""

import dataclasses

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from ctrlbounds.integrators.batch_rk import BatchSolution, solve_batch

TOLERANCES = [(1e-9, 1e-12), (1e-6, 1e-9), (1e-4, 1e-7)]


# --- test systems: (batched rhs, single-case rhs factory, y0, t_span) ----------


def linear_system():
    """x' = A_i x + b sin(t): per-case 3x3 matrices with different spectra."""
    rng = np.random.default_rng(1)
    n, d = 6, 3
    A = rng.normal(size=(n, d, d)) - np.linspace(0.3, 4.0, n)[:, None, None] * np.eye(d)
    b = np.array([1.0, 0.0, -1.0])

    def rhs(t, x, cases):
        return np.einsum("nij,nj->ni", A[cases], x) + np.sin(t)[:, None] * b

    def single(i):
        return lambda t, x: A[i] @ x + np.sin(t) * b

    return rhs, single, rng.normal(size=(n, d)), (0.0, 6.0)


def oscillators():
    """Damped/undamped/unstable oscillators x'' + 2 z w x' + w^2 x = 0."""
    w = np.array([0.5, 1.0, 3.0, 10.0, 2.0])
    z = np.array([0.0, 0.1, 0.7, 0.05, -0.05])

    def rhs(t, x, cases):
        return np.column_stack(
            [x[:, 1], -(w[cases] ** 2) * x[:, 0] - 2 * z[cases] * w[cases] * x[:, 1]]
        )

    def single(i):
        return lambda t, x: [x[1], -(w[i] ** 2) * x[0] - 2 * z[i] * w[i] * x[1]]

    return rhs, single, np.tile([1.0, 0.5], (w.size, 1)), (0.0, 8.0)


def van_der_pol():
    """Nonlinear: Van der Pol oscillators with per-case mu."""
    mu = np.array([0.2, 1.0, 3.0, 6.0])

    def rhs(t, x, cases):
        return np.column_stack([x[:, 1], mu[cases] * (1 - x[:, 0] ** 2) * x[:, 1] - x[:, 0]])

    def single(i):
        return lambda t, x: [x[1], mu[i] * (1 - x[0] ** 2) * x[1] - x[0]]

    return rhs, single, np.array([[2.0, 0.0], [0.5, 0.1], [-1.0, 1.0], [2.0, -1.0]]), (0.0, 10.0)


def lotka_volterra():
    """Nonlinear predator-prey with per-case rates, nonzero start time."""
    a = np.array([1.5, 1.0, 0.7])

    def rhs(t, x, cases):
        return np.column_stack(
            [a[cases] * x[:, 0] - x[:, 0] * x[:, 1], x[:, 0] * x[:, 1] - 3 * x[:, 1]]
        )

    def single(i):
        return lambda t, x: [a[i] * x[0] - x[0] * x[1], x[0] * x[1] - 3 * x[1]]

    return rhs, single, np.array([[10.0, 5.0], [3.0, 1.0], [1.0, 2.0]]), (1.0, 9.0)


SYSTEMS = [linear_system, oscillators, van_der_pol, lotka_volterra]


def assert_close_to_peak(actual, desired, rel):
    """Agreement relative to each component's peak magnitude."""
    scale = np.max(np.abs(desired), axis=-1, keepdims=True)
    bound = np.broadcast_to(rel * scale + 1e-300, np.shape(desired))
    np.testing.assert_array_less(np.abs(actual - desired), bound)


@pytest.mark.parametrize("rtol, atol", TOLERANCES)
@pytest.mark.parametrize("system", SYSTEMS)
def test_agrees_with_solve_ivp(system, rtol, atol):
    rhs, single, y0, t_span = system()
    t_eval = np.linspace(*t_span, 41)
    sol = solve_batch(rhs, t_span, y0, t_eval=t_eval, rtol=rtol, atol=atol)
    np.testing.assert_array_equal(sol.status, 0)
    np.testing.assert_array_equal(sol.t_end, t_span[1])
    for i in range(y0.shape[0]):
        ref = solve_ivp(single(i), t_span, y0[i], t_eval=t_eval, rtol=rtol, atol=atol)
        assert ref.status == 0
        assert_close_to_peak(sol.y[i], ref.y, 1e-7)
        assert sol.nfev[i] == ref.nfev  # the same step sequence as scipy's RK45


@pytest.mark.parametrize("options", [{"max_step": 0.05}, {"first_step": 1e-3}])
def test_step_options_agree_with_solve_ivp(options):
    rhs, single, y0, t_span = oscillators()
    t_eval = np.linspace(*t_span, 9)
    sol = solve_batch(rhs, t_span, y0, t_eval=t_eval, rtol=1e-8, atol=1e-10, **options)
    for i in range(y0.shape[0]):
        ref = solve_ivp(single(i), t_span, y0[i], t_eval=t_eval, rtol=1e-8, atol=1e-10,
                        **options)
        assert_close_to_peak(sol.y[i], ref.y, 1e-7)
        assert sol.nfev[i] == ref.nfev


# --- events ---------------------------------------------------------------------


def test_terminal_events_with_per_case_horizons():
    """x'' = -w^2 x stops at x = 0 (t = pi / 2w) or at its own horizon c."""
    w = np.array([1.0, 2.0, 0.1, 3.0, 0.5])
    c = np.array([9.0, 9.0, 20.0, 0.3, 2.0])  # case 3 and 4: horizon first

    def rhs(t, x, cases):
        return np.column_stack([x[:, 1], -(w[cases] ** 2) * x[:, 0]])

    def event(t, x, cases):
        return np.column_stack([x[:, 0], c[cases] - t])

    y0 = np.tile([1.0, 0.0], (w.size, 1))
    t_eval = np.linspace(0.0, 10.0, 101)
    sol = solve_batch(rhs, (0.0, 10.0), y0, t_eval=t_eval, rtol=1e-10, atol=1e-12,
                      event=event)

    expected_t = np.minimum(np.pi / (2 * w), c)
    expected_t[2] = np.nan  # pi / 0.2 > 10: no event
    np.testing.assert_array_equal(sol.status, [1, 1, 0, 1, 1])
    np.testing.assert_array_equal(sol.event_index, [0, 0, -1, 1, 1])
    np.testing.assert_allclose(sol.t_event, expected_t, rtol=0, atol=1e-9)
    np.testing.assert_allclose(sol.t_end, np.where(np.isnan(expected_t), 10.0, expected_t))
    np.testing.assert_allclose(sol.y_event[:2, 0], 0.0, atol=1e-9)
    np.testing.assert_allclose(sol.y_event[3], [np.cos(0.9), -3 * np.sin(0.9)], atol=1e-9)
    assert np.all(np.isnan(sol.y_event[2]))
    assert sol.message[0] == "A termination event occurred."
    for i in range(w.size):
        before = t_eval <= sol.t_end[i]
        assert np.all(np.isfinite(sol.y[i][:, before]))
        assert np.all(np.isnan(sol.y[i][:, ~before]))
        ref = solve_ivp(lambda t, x: [x[1], -(w[i] ** 2) * x[0]], (0.0, 10.0), y0[i],
                        t_eval=t_eval, rtol=1e-10, atol=1e-12,
                        events=[_terminal(lambda t, x: x[0]), _terminal(lambda t, x: c[i] - t)])
        np.testing.assert_array_equal(ref.t, t_eval[before])
        assert_close_to_peak(sol.y[i][:, before], ref.y, 1e-7)
        if sol.status[i] == 1:
            assert abs(ref.t_events[sol.event_index[i]][0] - sol.t_event[i]) < 1e-12


def _terminal(func):
    func.terminal = True
    func.direction = -1
    return func


def test_event_needs_a_positive_value_first():
    """A component starting <= 0 fires only after it became positive."""

    def event(t, x, cases):
        return np.column_stack([x[:, 0] - 2.0, np.cos(t)])  # x stays < 2

    sol = solve_batch(lambda t, x, cases: np.zeros_like(x), (0.0, 4.0), [[1.0]],
                      t_eval=[0.0, 4.0], event=event)
    np.testing.assert_array_equal(sol.status, [1])
    np.testing.assert_array_equal(sol.event_index, [1])
    np.testing.assert_allclose(sol.t_event, [np.pi / 2], rtol=1e-14)
    assert np.isnan(sol.y[0, 0, 1])


def test_rhs_gets_only_active_rows():
    sizes = []
    stop = np.array([0.5, 1.0, 1.5, 10.0])

    def rhs(t, x, cases):
        sizes.append(cases.size)
        return -x * (1.0 + cases[:, None])

    sol = solve_batch(rhs, (0.0, 3.0), np.ones((4, 1)), t_eval=[3.0], rtol=1e-10, atol=1e-12,
                      event=lambda t, x, cases: stop[cases] - t)
    np.testing.assert_array_equal(sol.status, [1, 1, 1, 0])
    np.testing.assert_allclose(sol.y[3, 0, 0], np.exp(-12.0), rtol=1e-6)
    assert sizes[0] == 4 and sizes[-1] == 1


# --- breakpoints ------------------------------------------------------------------


def test_breakpoints_match_segmentwise_solve_ivp():
    """A zero-order-held input: one solve_ivp call per hold segment.

    The input also jumps at t1 = 3: the rhs must not see that last value.
    """
    rng = np.random.default_rng(4)
    n, d = 4, 2
    A = np.array([[[0.0, 1.0], [-w ** 2, -0.4]] for w in (0.7, 1.5, 3.0, 6.0)])
    hold_t = np.linspace(0.0, 3.0, 13)
    U = rng.normal(size=(n, hold_t.size))

    def held(t, cases):
        return U[cases, np.searchsorted(hold_t, t, side="right") - 1]

    def rhs(t, x, cases):
        u = held(t, cases)
        return np.einsum("nij,nj->ni", A[cases], x) + np.column_stack([np.zeros_like(u), u])

    t_span = (0.0, 3.0)
    t_eval = np.linspace(*t_span, 25)  # hits every breakpoint
    y0 = np.tile([1.0, 0.0], (n, 1))
    sol = solve_batch(rhs, t_span, y0, t_eval=t_eval, rtol=1e-8, atol=1e-11,
                      breakpoints=hold_t)
    np.testing.assert_array_equal(sol.status, 0)
    for i in range(n):
        y_ref, nfev = _segmentwise(A[i], U[i], hold_t, t_span, y0[i], t_eval)
        assert_close_to_peak(sol.y[i], y_ref, 1e-7)
        assert sol.nfev[i] == nfev


def _segmentwise(A, u, hold_t, t_span, y0, t_eval):
    bounds = np.append(hold_t[hold_t < t_span[1]], t_span[1])
    y_ref = np.empty((y0.size, t_eval.size))
    nfev, y = 0, y0
    for k in range(bounds.size - 1):
        inside = (t_eval >= bounds[k]) & (t_eval <= bounds[k + 1])
        ref = solve_ivp(lambda t, x: A @ x + [0.0, u[k]], bounds[k:k + 2], y,
                        t_eval=t_eval[inside], rtol=1e-8, atol=1e-11)
        y_ref[:, inside] = ref.y
        nfev, y = nfev + ref.nfev, ref.y[:, -1]
    return y_ref, nfev


def test_breakpoints_outside_span_are_ignored():
    rhs, _, y0, t_span = oscillators()
    kwargs = dict(t_eval=np.linspace(*t_span, 5), rtol=1e-8, atol=1e-10)
    plain = solve_batch(rhs, t_span, y0, **kwargs)
    ignored = solve_batch(rhs, t_span, y0, breakpoints=[-1.0, 0.0, 8.0, 8.0, 9.0], **kwargs)
    np.testing.assert_array_equal(plain.y, ignored.y)
    np.testing.assert_array_equal(plain.nfev, ignored.nfev)


# --- failures ---------------------------------------------------------------------


def test_failure_is_isolated():
    """Case 0 blows up at t = 1, case 1 has an infinite rhs after t = 0.5."""

    def rhs(t, x, cases):
        dx = -x.copy()
        dx[cases == 0] = x[cases == 0] ** 2
        dx[(cases == 1) & (t > 0.5)] = np.inf
        return dx

    y0 = np.ones((4, 1))
    t_eval = np.linspace(0.0, 2.0, 21)
    with np.errstate(over="ignore"):
        sol = solve_batch(rhs, (0.0, 2.0), y0, t_eval=t_eval, rtol=1e-8, atol=1e-10)
    np.testing.assert_array_equal(sol.status, [-1, -1, 0, 0])
    assert sol.message[0].startswith("Required step size is less than spacing between numbers")
    assert sol.message[1].endswith("the last trial steps gave a non-finite state or derivative")
    np.testing.assert_allclose(sol.t_end[:2], [1.0, 0.5], atol=1e-3)
    for i in range(2):
        before = t_eval <= sol.t_end[i]
        assert np.all(np.isfinite(sol.y[i][:, before]))
        assert np.all(np.isnan(sol.y[i][:, ~before]))
    np.testing.assert_allclose(sol.y[2:, 0], np.exp(-t_eval) * np.ones((2, 1)), rtol=1e-7)
    np.testing.assert_array_equal(sol.success, [False, False, True, True])


def test_non_finite_rhs_at_start_fails_that_case():
    def rhs(t, x, cases):
        return np.where(cases[:, None] == 1, np.nan, -x)

    sol = solve_batch(rhs, (0.0, 1.0), np.ones((2, 1)), t_eval=[0.0, 1.0])
    np.testing.assert_array_equal(sol.status, [0, -1])
    assert sol.message[1] == (
        "rhs returned a non-finite derivative at the start of the segment at t=0"
    )
    np.testing.assert_array_equal(sol.y[1, 0], [1.0, np.nan])
    assert sol.t_end[1] == 0.0


def test_non_finite_event_fails_that_case():
    def event(t, x, cases):
        return np.where((cases == 0) & (t > 0.3), np.nan, 1.0)

    sol = solve_batch(lambda t, x, cases: -x, (0.0, 1.0), np.ones((2, 1)),
                      t_eval=[0.0, 1.0], event=event)
    np.testing.assert_array_equal(sol.status, [-1, 0])
    assert sol.message[0].startswith("event returned a non-finite value at t=")
    assert 0.3 < sol.t_end[0] < 1.0
    assert np.isnan(sol.y[0, 0, 1]) and np.isnan(sol.t_event[0])


# --- sizes, result object ------------------------------------------------------------


@pytest.mark.parametrize("n_cases", [0, 1, 2])
@pytest.mark.parametrize("t_eval", [[], [1.0], [0.0, 0.5, 1.0]])
def test_degenerate_sizes(n_cases, t_eval):
    sol = solve_batch(lambda t, x, cases: -x, (0.0, 1.0), np.ones((n_cases, 1)),
                      t_eval=t_eval, rtol=1e-10, atol=1e-12)
    assert sol.y.shape == (n_cases, 1, len(t_eval))
    assert sol.status.shape == sol.nfev.shape == sol.t_event.shape == (n_cases,)
    assert sol.y_event.shape == (n_cases, 1) and len(sol.message) == n_cases
    np.testing.assert_allclose(sol.y, np.exp(-np.asarray(t_eval)) * np.ones((n_cases, 1, 1)),
                               rtol=1e-9)


def test_solution_is_frozen():
    sol = solve_batch(lambda t, x, cases: -x, (0.0, 1.0), np.ones((2, 1)), t_eval=[1.0])
    assert isinstance(sol, BatchSolution)
    with pytest.raises(dataclasses.FrozenInstanceError):
        sol.status = None
    with pytest.raises(ValueError, match="read-only"):
        sol.y[0, 0, 0] = 1.0


def test_small_rtol_is_raised_with_a_warning():
    with pytest.warns(RuntimeWarning, match="^rtol=1e-20 is too small"):
        solve_batch(lambda t, x, cases: -x, (0.0, 1.0), np.ones((1, 1)), t_eval=[1.0],
                    rtol=1e-20)


# --- bad input ------------------------------------------------------------------------


def _decay(t, x, cases):
    return -x


GOOD = dict(rhs=_decay, t_span=(0.0, 1.0), y0=np.ones((2, 3)), t_eval=[0.0, 1.0])


@pytest.mark.parametrize(
    "change, error, match",
    [
        ({"rhs": 3.0}, TypeError, "^rhs must be callable, got 3.0"),
        ({"event": "x"}, TypeError, "^event must be callable or None"),
        ({"t_span": (1.0, 0.0)}, ValueError, r"^t_span must have t0 < t1"),
        ({"t_span": 5.0}, TypeError, r"^t_span must be a pair \(t0, t1\)"),
        ({"t_span": (0.0, np.inf)}, ValueError, r"^t_span\[1\] must be finite"),
        ({"y0": np.ones(3)}, ValueError, r"^y0 must be a 2-D array of shape \(N, d\)"),
        ({"y0": [[1.0, np.nan]]}, ValueError, "^y0 must be finite"),
        ({"y0": np.ones((2, 0))}, ValueError, r"^y0 must have d >= 1 state components"),
        ({"t_eval": [0.0, 2.0]}, ValueError, r"^t_eval must lie within t_span=\(0.0, 1.0\), "
                                             r"got t_eval\[1\]=2.0"),
        ({"t_eval": [0.5, 0.2]}, ValueError, "^t_eval must be strictly increasing"),
        ({"rtol": 0.0}, ValueError, "^rtol must be > 0, got rtol=0.0"),
        ({"rtol": -1.0}, ValueError, "^rtol must be > 0"),
        ({"atol": 0.0}, ValueError, "^atol must be > 0, got atol=0.0"),
        ({"atol": [1e-9, 1e-9]}, ValueError, "^atol must have 3 entries, got 2"),
        ({"atol": [1e-9, -1.0, 1e-9]}, ValueError, r"^atol must be > 0, got atol\[1\]=-1.0"),
        ({"breakpoints": [0.5, 0.2]}, ValueError,
         r"^breakpoints must be sorted: breakpoints\[0\]=0.5 is followed by"),
        ({"breakpoints": [0.5, np.nan]}, ValueError, "^breakpoints must be finite"),
        ({"max_step": 0.0}, ValueError, "^max_step must be > 0"),
        ({"first_step": 2.0}, ValueError, r"^first_step must not exceed t1 - t0=1.0"),
        ({"first_step": -1.0}, ValueError, "^first_step must be > 0"),
        ({"rtol": "tight"}, TypeError, "^rtol must be a real number"),
    ],
)
def test_bad_input(change, error, match):
    with pytest.raises(error, match=match):
        solve_batch(**{**GOOD, **change})


def test_unknown_keyword():
    with pytest.raises(TypeError, match="unexpected keyword argument 'method'"):
        solve_batch(**GOOD, method="RK45")


def test_t_eval_is_required():
    with pytest.raises(TypeError, match="t_eval"):
        solve_batch(_decay, (0.0, 1.0), np.ones((1, 1)))


def test_bad_rhs_output_shape():
    with pytest.raises(ValueError, match=r"^rhs\(t, x, cases\) must return an array of shape "
                                         r"\(2, 3\) for x of shape \(2, 3\), got shape \(2,\)"):
        solve_batch(**{**GOOD, "rhs": lambda t, x, cases: x[:, 0]})


def test_bad_event_output_shape():
    with pytest.raises(ValueError, match=r"^event\(t, x, cases\) must return an array of "
                                         r"shape \(2, q\)"):
        solve_batch(**GOOD, event=lambda t, x, cases: np.ones(5))


def test_two_argument_rhs_fails_loudly():
    """A rhs(t, x) cannot know which cases its rows are: refuse it."""
    with pytest.raises(TypeError):
        solve_batch(**{**GOOD, "rhs": lambda t, x: -x})
