"""Benchmark: the user's own plants (``ct.nlsys``) on the eps-coordinate engine.

For each loop, in one run with the runs interleaved (medians):

- ``cb.simulate`` with the plant typed by hand as a ``ct.nlsys`` (the
  "functions" path: its update function called directly);
- ``cb.simulate`` with the same loop built from ctrlbounds' blocks, where
  one exists (the "matrix" path);
- a hand-written baseline: the loop typed out as one ``solve_ivp``
  right-hand side in ``(x, eps)`` (from ``bench_simulate.py``), integrated
  segment by segment between the noise samples with the same method,
  tolerances and output grid.

Loops: Example 5 and Example 6 (its sector term ``G sin x`` typed by hand)
with the held noise of (2_10) over 20 s, and python-control's cruise-control
vehicle model (``examples/cruise.py`` of python-control: motor torque curve,
rolling friction, aerodynamic drag, road slope as the disturbance) kept in a
corridor of +-1 m/s around a speed reference with a kink, by a controller on
eps.  Not part of the test suite:
``python benchmarks/bench_user_plants.py [--repeats 5]``.
"""

from __future__ import annotations

import argparse

import control as ct
import numpy as np

import ctrlbounds as cb
from bench_simulate import (OPTIONS, T, example5, example6, held_segments, integrate_segments,
                            median_times, noise_signal)


def user_example5():
    A = np.array([[0.0, 1.0], [1.0, 2.0]])
    B, D, L = np.array([0.0, 1.0]), np.array([1.0, 1.0]), np.array([[1.0, 2.0]])
    return ct.nlsys(lambda t, x, u, p: A @ x + B * u[0] + D * u[1],
                    lambda t, x, u, p: np.concatenate([L @ x, x]), states=2, name="plant",
                    inputs=["u[0]", "f[0]"], outputs=["y[0]", "x[0]", "x[1]"])


def user_example6():
    A = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [0.1, -2.0, -3.0]])
    B = np.array([[1.0, 2.0], [1.0, 1.0], [1.0, 2.0]])
    G = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.1, 0.1, 0.1]])
    L = np.array([[2.0, 1.0, 1.0], [1.0, 2.0, 1.0]])
    return ct.nlsys(lambda t, x, u, p: A @ x + G @ np.sin(x) + B @ u[:2] + u[2],
                    lambda t, x, u, p: L @ x, states=3, name="plant",
                    inputs=["u[0]", "u[1]", "f[0]"], outputs=["y[0]", "y[1]"])


# -- python-control's cruise-control vehicle (examples/cruise.py), gear 4 ----------------
VEHICLE = dict(m=1600.0, g=9.8, Cr=0.01, Cd=0.32, rho=1.3, A=2.4, alpha=12.0,
               Tm=190.0, omega_m=420.0, beta=0.4)


def motor_torque(omega, p):
    return max(p["Tm"] * (1 - p["beta"] * (omega / p["omega_m"] - 1) ** 2), 0.0)


def vehicle_acceleration(v, throttle, theta, p):
    """dv/dt of the vehicle: motor force, gravity, rolling friction, drag."""
    F = p["alpha"] * motor_torque(p["alpha"] * v, p) * throttle
    Fg = p["m"] * p["g"] * np.sin(theta)
    Fr = p["m"] * p["g"] * p["Cr"] * np.sign(v)
    Fa = 0.5 * p["rho"] * p["Cd"] * p["A"] * abs(v) * v
    return (F - Fg - Fr - Fa) / p["m"]


def reference(t):
    """20 m/s, then a ramp to 22 m/s over [10, 15] s (kinks at 10 and 15)."""
    return 20.0 + 0.4 * min(max(t - 10.0, 0.0), 5.0)


def dreference(t):
    return 0.4 if 10.0 <= t < 15.0 else 0.0


def cruise():
    vehicle = ct.nlsys(
        lambda t, x, u, p: [vehicle_acceleration(x[0], u[0], u[1], p)],
        lambda t, x, u, p: [x[0]], states=1, params=VEHICLE, name="vehicle",
        inputs=["u[0]", "f[0]"], outputs=["y[0]"])
    ctrl = ct.nlsys(None, lambda t, x, u, p: [0.25 - 0.25 * np.tanh(u[0])],
                    inputs=["eps[0]"], outputs=["u[0]"], name="ctrl")
    corridor = cb.reference_corridor(([0.0, 10.0, 15.0, 20.0], [20.0, 20.0, 22.0, 22.0]), 1.0)
    phi = cb.eps_transform(corridor, "logistic")
    clsys = cb.closed_loop(vehicle, phi, ctrl)

    def make_rhs(theta):
        def rhs(t, w):
            v, eps = w
            r, dr = reference(t), dreference(t)
            s = 1.0 / (1.0 + np.exp(-eps))
            throttle = 0.25 - 0.25 * np.tanh(eps)
            dv = vehicle_acceleration(v, throttle, theta, VEHICLE)
            return [dv, (dv - dr) / (2.0 * s * (1.0 - s))]            # (2_3)
        return rhs

    return clsys, make_rhs


def slope_segments():
    """Road slope 0 until 5 s, 0.02 rad until 12 s, then -0.01 rad (declared jumps)."""
    return [(0.0, 5.0, 0.0), (5.0, 10.0, 0.02), (10.0, 12.0, 0.02), (12.0, 15.0, -0.01),
            (15.0, 20.0, -0.01)]


def slope_signal():
    values = cb.simulation.PiecewiseConstant([0.0, 5.0, 12.0], [[0.0, 0.02, -0.01]])
    return values


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args(argv)
    noise, f = noise_signal()
    segments = held_segments(noise)
    rows = []
    for name, build, user_plant in (("Example 5", example5, user_example5),
                                    ("Example 6", example6, user_example6)):
        clsys, w0, make_rhs, y_of, n_plant = build()
        user = cb.closed_loop(user_plant(), clsys.spec.transform, clsys.spec.controller)
        x0 = w0[:n_plant]
        (t_user, t_blocks, t_base), (r_user, r_blocks, W) = median_times(
            [lambda: cb.simulate(user, T, f, x0), lambda: cb.simulate(clsys, T, f, x0),
             lambda: integrate_segments(make_rhs, w0, segments)], args.repeats)
        assert r_user.path == "functions" and r_blocks.path == "matrix"
        gap = float(np.max(np.abs(r_user.signal("y") - r_blocks.signal("y"))))
        rows.append((name, t_user, t_blocks, t_base, gap))
    clsys, make_rhs = cruise()
    x0 = np.array([20.0])
    w0 = np.array([20.0, 0.0])
    slope = slope_signal()
    (t_user, t_base), (resp, W) = median_times(
        [lambda: cb.simulate(clsys, T, slope, x0), lambda: integrate_segments(make_rhs, w0, slope_segments())],
        args.repeats)
    assert resp.inside
    rows.append(("cruise", t_user, float("nan"), t_base, float(np.max(np.abs(resp.signal("y") - W[0])))))
    print(f"median of {args.repeats} interleaved runs; method {OPTIONS['method']}, rtol "
          f"{OPTIONS['rtol']:g}, atol {OPTIONS['atol']:g}, {T.size} output points, 20 s")
    print(f"{'loop':<10} {'user nlsys':>11} {'cb blocks':>10} {'hand-written':>13} "
          f"{'user/hand':>10} {'user/blocks':>12} {'max |dy|':>10}")
    for name, t_user, t_blocks, t_base, gap in rows:
        print(f"{name:<10} {t_user:>10.3f}s {t_blocks:>9.3f}s {t_base:>12.3f}s "
              f"{t_user / t_base:>10.2f} {t_user / t_blocks:>12.2f} {gap:>10.2e}")


if __name__ == "__main__":
    main()
