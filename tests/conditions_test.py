"""Tests of ctrlbounds.check_conditions: conditions (a)-(d) of section 3.

The paper's transforms (Examples 1-4 on the corridors of Examples 5-7) must
pass; broken transforms and corridors must be caught, each by the condition
it breaks, with a message that says where.
"""

import warnings

import numpy as np
import pytest
from scipy.special import expit, logit

import ctrlbounds as cb

T = np.linspace(0.0, 20.0, 101)


@pytest.fixture(autouse=True)
def _warnings_are_errors():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        yield


def funnel_2_9():  # Example 5: g0 = y(0) + 0.01 = 4.01 (ERRATA.md 7), g_inf = 0.1, k = 0.5
    return cb.funnel(4.01, 0.1, 0.5)


def example_7_corridor():
    upper = cb.piecewise([cb.sinusoid(2.0, 1.0, 0.2, cos=True), 2.2], [2 * np.pi])
    lower = cb.piecewise([cb.sinusoid(2.0, 1.0, -0.2, cos=True), 1.8], [2 * np.pi])
    return cb.Corridor(lower, upper)


PAPER = {
    "Example 1, r = 1, g from (2_9)": (lambda: cb.scaled_corridor(funnel_2_9(), 0.0, 2.0), "rational"),
    "Example 1, r = 0.5, g < 0": (lambda: cb.scaled_corridor(-funnel_2_9(), -0.5, 1.5), "rational"),
    "Example 2 / Example 5, (2_9)": (lambda: cb.scaled_corridor(funnel_2_9(), 0.8, 1.0), "logistic"),
    "Example 2 / Example 5, (2_11)": (
        lambda: cb.scaled_corridor(cb.sinusoid(4.01, 0.5, 4.01 + 0.1), 0.8, 1.0), "logistic"),
    "Example 2, Fig. 1 numbers": (lambda: cb.scaled_corridor(1.0, 0.5, 1.5), "logistic"),
    "Example 3 / Example 6, (5_11)": (lambda: cb.corridor_5_11(2.01), "logistic"),
    "Example 3 / Example 6, (5_12)": (
        lambda: cb.initial_margin(cb.corridor_5_11(2.01), 0.5, 2.0), "logistic"),
    "Example 3 / Example 7": (example_7_corridor, "logistic"),
    "Example 4, (5_11)": (lambda: cb.corridor_5_11(2.01), "exponential"),
    "Example 4, funnel and sinusoid": (
        lambda: cb.Corridor(-funnel_2_9(), cb.sinusoid(0.3, 1.0, 0.8)), "exponential"),
}


@pytest.mark.parametrize("name", list(PAPER))
def test_paper_transforms_pass(name):
    build, sigmoid = PAPER[name]
    phi = cb.eps_transform(build(), sigmoid)
    report = cb.check_conditions(phi, T)
    assert report.ok, str(report)
    assert report.failures == ()
    assert report.conditions == {"a": True, "b": True, "c": True, "positive": True, "d": True}
    assert report.min_margin > 0 and report.min_deps > 0
    assert np.isfinite(report.max_abs_dt) and report.max_abs_dt < 1e6
    assert report.n_points == 61 * T.size
    assert "all hold" in str(report)


NARROW = {  # narrow compared with their distance from 0: far out, y rounds onto a bound
    "frequency 49.99 < f < 50.01": lambda: cb.Corridor(49.99, 50.01),
    "moving narrow corridor": lambda: cb.Corridor(cb.sinusoid(0.01, 1.0, 49.99), cb.sinusoid(0.01, 1.0, 50.01)),
    "1000 < y < 1000.001": lambda: cb.Corridor(1e3, 1e3 + 1e-3),
}


@pytest.mark.parametrize("name", list(NARROW))
@pytest.mark.parametrize("sigmoid", ["rational", "logistic", "exponential"])
def test_paper_transforms_pass_on_narrow_corridors_far_from_zero(name, sigmoid):
    phi = cb.eps_transform(NARROW[name](), sigmoid)
    report = cb.check_conditions(phi, T)
    assert report.ok, str(report)
    assert report.min_margin > 0  # the exact margin, not that of the rounded y


def test_broken_transform_on_a_narrow_corridor_is_still_caught():
    corridor = NARROW["moving narrow corridor"]()
    report = cb.check_conditions(Wiggly(corridor), T)
    assert not report.conditions["b"] and not report.conditions["positive"]
    report = cb.check_conditions(Wiggly(corridor, deps_factor=1.01), T)
    assert not report.conditions["c"]
    phi = cb.eps_transform(corridor, "logistic")
    phi.sigmoid = WigglySigmoid()
    assert not cb.check_conditions(phi, T).conditions["b"]


def test_custom_eps_grid():
    phi = cb.eps_transform(cb.corridor_5_11(2.01), "exponential")
    report = cb.check_conditions(phi, T, eps=np.linspace(-5, 5, 11))
    assert report.ok and report.n_points == 11 * T.size
    # duplicates are removed
    assert cb.check_conditions(phi, T, eps=[1.0, 1.0, 2.0]).n_points == 2 * T.size


def test_report_values_for_a_simple_case():
    phi = cb.eps_transform(cb.Corridor(-1.0, 1.0), "logistic")
    report = cb.check_conditions(phi, [0.0, 1.0], eps=[-1.0, 0.0, 1.0])
    assert report.min_margin == pytest.approx(2 * expit(-1.0), rel=1e-14)
    assert report.min_deps == pytest.approx(2 * expit(1.0) * expit(-1.0), rel=1e-14)
    assert report.max_abs_dt == 0.0
    assert report.max_roundtrip_error < 1e-15


# -- broken transforms -------------------------------------------------------------------------


class Wiggly(cb.Transform):
    """Non-monotone: Phi = lower + width * logistic(eps - 2 sin eps), inside the corridor.

    Its inverse is the logistic one, which is not the inverse of this Phi.
    """

    def __init__(self, corridor, deps_factor=1.0):
        self.corridor = corridor
        self.deps_factor = deps_factor

    def _u(self, eps, t):
        eps = self._as_channels("eps", eps, t)
        return eps, eps - 2 * np.sin(eps)

    def phi(self, eps, t):
        _, u = self._u(eps, t)
        return self.corridor.lower(t) + self.corridor.width(t) * expit(u)

    def inverse(self, y, t):
        y = self._as_channels("y", y, t)
        return logit((y - self.corridor.lower(t)) / self.corridor.width(t))

    def deps(self, eps, t):
        eps, u = self._u(eps, t)
        return self.deps_factor * self.corridor.width(t) * expit(u) * expit(-u) * (1 - 2 * np.cos(eps))

    def dt(self, eps, t):
        _, u = self._u(eps, t)
        return self.corridor.dlower(t) * expit(-u) + self.corridor.dupper(t) * expit(u)


def moving_band():
    return cb.Corridor(cb.funnel(-2.0, -1.0, 0.5), cb.sinusoid(0.5, 1.0, 2.0))


def test_non_monotone_user_transform_is_caught():
    report = cb.check_conditions(Wiggly(moving_band()), T)
    assert not report.ok
    assert report.conditions == {"a": True, "b": False, "c": True, "positive": False, "d": True}
    assert report.failures[0].startswith("(b) the inverse does not round-trip in channel 0 at t=0")
    assert report.failures[1].startswith("dPhi/deps > 0 fails in channel 0")
    assert report.min_deps < 0
    assert "FAILED" in str(report) and "(b) invertible                 FAILS" in str(report)


def test_non_monotone_with_consistent_inverse_is_caught_by_monotonicity():
    class Bumpy(Wiggly):  # same Phi, and an "inverse" that remembers the last eps it mapped
        def phi(self, eps, t):
            self.last_eps = np.array(self._as_channels("eps", eps, t))
            return super().phi(eps, t)

        def inverse(self, y, t):
            return self.last_eps

    report = cb.check_conditions(Bumpy(moving_band()), T, eps=[0.0, 1.0])  # Phi(1) < Phi(0)
    assert report.conditions["b"] is False
    assert any(f.startswith("(b) Phi is not strictly increasing in channel 0 at t=0 between eps=0 and 1")
               for f in report.failures)


class WigglySigmoid(cb.Sigmoid):
    def s(self, eps):
        return expit(np.asarray(eps, dtype=float) - 2 * np.sin(eps))

    def ds(self, eps):
        eps = np.asarray(eps, dtype=float)
        u = eps - 2 * np.sin(eps)
        return expit(u) * expit(-u) * (1 - 2 * np.cos(eps))


def test_sigmoid_that_bypasses_the_construction_check_is_caught():
    corridor = moving_band()
    with pytest.raises(ValueError, match=r"is not increasing"):
        cb.eps_transform(corridor, WigglySigmoid())
    phi = cb.eps_transform(corridor, "logistic")
    phi.sigmoid = WigglySigmoid()  # bypass the check
    report = cb.check_conditions(phi, T)
    assert not report.conditions["b"] and not report.conditions["positive"]
    assert report.conditions["a"] and report.conditions["d"]


def test_wrong_deps_is_caught_by_c():
    report = cb.check_conditions(Wiggly(moving_band(), deps_factor=1.01), T)
    assert not report.conditions["c"]
    assert any(f.startswith("(c) dPhi/deps is not a continuous derivative of Phi in channel 0")
               for f in report.failures)


def test_infinite_deps_is_caught_by_c():
    phi = cb.eps_transform(moving_band(), "logistic")

    class Steep(type(phi)):
        def deps(self, eps, t):
            return np.full(np.shape(eps), np.inf)

    report = cb.check_conditions(Steep(moving_band(), "logistic"), T)
    assert not report.conditions["c"] and report.conditions["positive"]


def test_phi_outside_the_corridor_is_caught_by_a():
    class Overshoot(Wiggly):
        def phi(self, eps, t):
            return super().phi(eps, t) + 0.1 * self.corridor.width(t)

    report = cb.check_conditions(Overshoot(moving_band()), T)
    assert not report.conditions["a"]
    assert report.failures[0].startswith("(a) Phi is not strictly inside the corridor in channel 0 at t=0,")
    assert report.min_margin < 0


def test_pinching_corridor_is_caught():
    # upper = (t - 3)^2 touches lower = 0 at t = 3: not on the construction grid [0, 2] ...
    corridor = cb.Corridor(0.0, lambda t: (t - 3.0) ** 2, dupper=lambda t: 2 * (t - 3.0),
                       check_times=np.linspace(0.0, 2.0, 21))
    for sigmoid in ("rational", "logistic", "exponential"):
        phi = cb.eps_transform(corridor, sigmoid)
        assert cb.check_conditions(phi, np.linspace(0.0, 2.0, 21)).ok
        # ... but on the checked grid
        report = cb.check_conditions(phi, np.linspace(0.0, 5.0, 51))
        assert not report.ok
        assert not report.conditions["a"] and not report.conditions["positive"]
        assert report.failures[0].startswith(
            "(a) Phi is not strictly inside the corridor in channel 0 at t=3,")
        assert "not in (0, 0)" in report.failures[0]
    # and with the default grid of the corridor itself
    with pytest.raises(ValueError, match=r"^corridor is empty: lower >= upper in channel 0 at t=3\.0 "):
        cb.Corridor(0.0, lambda t: (t - 3.0) ** 2)


def test_crossing_corridor_is_caught():
    corridor = cb.Corridor([0.0, 0.0], [1.0, lambda t: 2.0 - t], check_times=[0.0, 1.0])
    report = cb.check_conditions(cb.eps_transform(corridor, "logistic"), np.linspace(0.0, 4.0, 9))
    assert not report.conditions["a"] and not report.conditions["positive"]
    assert report.failures[0].startswith("(a) Phi is not strictly inside the corridor in channel 1 at t=2,")


def test_unbounded_time_derivative_is_caught():
    # upper = 2 + sqrt(t), with its derivative 1 / (2 sqrt t): infinite at t = 0
    upper, dupper = lambda t: 2 + np.sqrt(np.abs(t)), lambda t: 1 / (2 * np.sqrt(np.abs(t)))
    with np.errstate(divide="ignore"), pytest.raises(
            ValueError, match=r"^dupper is not finite in channel 0 at t=0\.0: inf"):
        cb.Corridor(0.0, upper, dupper=dupper)  # the corridor refuses it (issue 20) ...
    corridor = cb.Corridor(0.0, upper, dupper=dupper, check_times=np.linspace(0.1, 5.0, 11))
    phi = cb.eps_transform(corridor, "logistic")  # ... unless it is checked away from t = 0
    with np.errstate(divide="ignore"):  # the user's derivative divides by zero at t = 0
        report = cb.check_conditions(phi, np.linspace(0.0, 5.0, 11))
    assert not report.ok
    assert report.conditions == {"a": True, "b": True, "c": True, "positive": True, "d": False}
    assert report.failures == (
        "(d) dPhi/dt is not bounded in channel 0 at t=0, eps=-30: dPhi/dt=inf (bound 1e+06)",)
    # away from t = 0 it is bounded
    assert cb.check_conditions(phi, np.linspace(0.1, 5.0, 11)).ok


def test_large_time_derivative_and_dt_bound():
    phi = cb.eps_transform(cb.Corridor(0.0, cb.sinusoid(1.0, 50.0, 2.0)), "logistic")  # |dupper| <= 50
    assert cb.check_conditions(phi, T).ok
    report = cb.check_conditions(phi, T, dt_bound=10.0)
    assert not report.conditions["d"]
    assert report.failures[0].startswith("(d) dPhi/dt is not bounded in channel 0")
    assert "(bound 10)" in report.failures[0]


def test_wrong_bound_derivative_is_caught_by_d():
    upper, wrong = lambda t: 2 + np.sin(t), lambda t: np.cos(2 * t)  # should be cos t
    with pytest.raises(ValueError, match=r"^dupper disagrees with upper in channel 0"):
        cb.Corridor(0.0, upper, dupper=wrong)  # the corridor refuses it (issue 20) ...
    corridor = cb.Corridor(0.0, upper, dupper=wrong, check_times=[0.0])  # ... where it is right
    report = cb.check_conditions(cb.eps_transform(corridor, "exponential"), T)
    assert report.conditions == {"a": True, "b": True, "c": True, "positive": True, "d": False}
    assert report.failures[0].startswith("(d) dPhi/dt does not match Phi in channel 0")


def test_zero_deps_is_caught():
    class Frozen(Wiggly):  # Phi constant in eps: not invertible, dPhi/deps = 0
        def phi(self, eps, t):
            eps = self._as_channels("eps", eps, t)
            return np.broadcast_to(self.corridor.lower(t) + 0.5 * self.corridor.width(t), eps.shape)

        def deps(self, eps, t):
            return np.zeros(self._as_channels("eps", eps, t).shape)

    report = cb.check_conditions(Frozen(moving_band()), T)
    assert not report.conditions["b"] and not report.conditions["positive"]
    assert report.conditions["c"]


# -- bad input ---------------------------------------------------------------------------------


def good_phi():
    return cb.eps_transform(cb.Corridor(-1.0, 1.0))


@pytest.mark.parametrize("phi", ["logistic", cb.Corridor(0.0, 1.0), None, cb.transforms.LogisticSigmoid()])
def test_phi_must_be_a_transform(phi):
    with pytest.raises(TypeError, match=r"^phi must be a ctrlbounds Transform, got "):
        cb.check_conditions(phi, T)


@pytest.mark.parametrize("t, eps", [
    ([], None), ([0.0, np.nan], None), ([np.inf], None), (T, [0.0]), (T, [0.0, np.nan]), (T, []),
])
def test_bad_grids(t, eps):
    with pytest.raises(ValueError, match=r"^t and eps must be non-empty finite grids "
                                         r"\(eps with at least 2 values\)"):
        cb.check_conditions(good_phi(), t, eps=eps)


@pytest.mark.parametrize("kwargs, message", [
    ({"dt_bound": -1.0}, r"^dt_bound must be > 0, got dt_bound=-1\.0"),
    ({"dt_bound": 0.0}, r"^dt_bound must be > 0, got dt_bound=0\.0"),
    ({"dt_bound": np.nan}, r"^dt_bound must be finite, got dt_bound=nan"),
    ({"rtol": np.inf}, r"^rtol must be finite, got rtol=inf"),
    ({"rtol": -1e-3}, r"^rtol must be > 0"),
])
def test_bad_options(kwargs, message):
    with pytest.raises(ValueError, match=message):
        cb.check_conditions(good_phi(), T, **kwargs)


def test_unknown_keyword_arguments():
    with pytest.raises(TypeError, match=r"^check_conditions\(\) got an unexpected keyword "
                                        r"argument '(atol|grid)'$"):
        cb.check_conditions(good_phi(), T, grid=[0.0, 1.0], atol=1e-3)


def test_options_must_be_numbers():
    with pytest.raises(TypeError, match=r"^dt_bound must be a real number, got 'big'"):
        cb.check_conditions(good_phi(), T, dt_bound="big")
