"""Benchmark: cb.simulate against a hand-written solve_ivp loop and python-control.

For Examples 5, 6 and 7 of the paper (with the held-noise disturbance of
(2_10), 20 s), it measures in one run:

- ``cb.simulate`` (the fused eps-coordinate path);
- a hand-written baseline: the paper's extended closed loop typed out as one
  ``solve_ivp`` right-hand side in ``(x, eps)`` ((2_4) with (2_8a), (5_3),
  (6_4) with T = 0), integrated segment by segment between the noise
  samples, with the same method, tolerances and output grid.  (A baseline
  in the plant's x-coordinates with ``eps = ln(y - lower) - ln(upper - y)``
  inline is not usable: on Example 5 with the noise, the solver steps y past
  the bound and the log returns NaN.);
- ``ct.input_output_response`` on ``cb.closed_loop(...)`` (the noise is then
  interpolated linearly by python-control, so it is timed on the smooth
  part of f only; fewer repeats, it is slow).

It prints the median wall time of each and the ratio to the baseline, and
checks that cb.simulate and the baseline agree.  Not part of the test suite:
``python benchmarks/bench_simulate.py [--repeats 5]``.
"""

from __future__ import annotations

import argparse
import statistics
import time

import control as ct
import numpy as np
from scipy.integrate import solve_ivp

import ctrlbounds as cb
from ctrlbounds.simulation import FunctionSignal
from ctrlbounds.simulation.simulate import DEFAULTS

HORIZON = 20.0
T = np.linspace(0.0, HORIZON, 2001)
OPTIONS = {"method": DEFAULTS.method, "rtol": DEFAULTS.rtol, "atol": DEFAULTS.atol}


def noise_signal(seed=0):
    noise = cb.band_limited_white_noise(0.1, 0.1, HORIZON, seed=seed)
    smooth = FunctionSignal(lambda t: 0.1 + np.sin(3 * t), size=1)
    return noise, smooth + noise.map(lambda d: cb.saturate(d / 0.3))  # (2_10)


def held_segments(noise):
    """(a, b, d) for each interval between noise samples inside [0, HORIZON]."""
    edges = np.concatenate([noise.times[(noise.times > 0) & (noise.times < HORIZON)], [HORIZON]])
    starts = np.concatenate([[0.0], edges[:-1]])
    return [(a, b, float(noise(a)[0])) for a, b in zip(starts, edges)]


def integrate_segments(make_rhs, x0, segments):
    """The baseline's loop: one solve_ivp per held-noise interval."""
    x, out = np.asarray(x0, float), []
    for k, (a, b, d) in enumerate(segments):
        last = k == len(segments) - 1
        keep = T[(T >= a) & ((T <= b) if last else (T < b))]
        sol = solve_ivp(make_rhs(d), (a, b), x, t_eval=np.union1d(keep, [b]), **OPTIONS)
        out.append(sol.y[:, np.isin(sol.t, keep)])
        x = sol.y[:, -1]
    return np.concatenate(out, axis=1)


# --- Example 5: Theorem 2, (2_10), (2_6), Example 2 transform on (2_9) ----------------
def example5():
    A = np.array([[0.0, 1.0], [1.0, 2.0]])
    B = np.array([[0.0], [1.0]])
    D = np.array([[1.0], [1.0]])
    L = np.array([[1.0, 2.0]])
    x0 = [2.0, 1.0]
    corridor = cb.scaled_corridor(cb.funnel(4.01, 0.1, 0.5), 0.8, 1.0)
    phi = cb.eps_transform(corridor, "logistic")
    clsys = cb.closed_loop(cb.linear_plant(A, B, L, D), phi, cb.state_feedback(A, B, L, 1.0))
    LA, LB = (L @ A)[0], (L @ B)[0, 0]

    def make_rhs(d):
        sat = min(max(d / 0.3, -1.0), 1.0)

        def rhs(t, w):
            x, eps = w[:2], w[2]
            e = np.exp(-0.5 * t)
            g, dg = 3.91 * e + 0.1, -0.5 * 3.91 * e
            s = 1.0 / (1.0 + np.exp(-eps))
            u = -(LA @ x + eps) / LB                                   # (2_6)
            f = 0.1 + np.sin(3.0 * t) + sat
            dx = A @ x + B[:, 0] * u + D[:, 0] * f                     # (2_4)
            deps = (L[0] @ dx - dg * (0.8 + 0.2 * s)) / (0.2 * g * s * (1.0 - s))  # (2_3)
            return np.append(dx, deps)

        return rhs

    w0 = np.append(x0, phi.inverse(L @ x0, 0.0))
    return clsys, w0, make_rhs, (lambda W: L @ W[:2]), 2


# --- Example 6: Theorem 3, (5_1), (5_2), Example 3 transform on (5_11) ----------------
def example6():
    A = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [0.1, -2.0, -3.0]])
    B = np.array([[1.0, 2.0], [1.0, 1.0], [1.0, 2.0]])
    D = np.array([1.0, 1.0, 1.0])
    L = np.array([[2.0, 1.0, 1.0], [1.0, 2.0, 1.0]])
    G = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.1, 0.1, 0.1]])
    K1 = 0.01 * np.array([[0.0, 0.0], [-1.0, -1.0]])
    K2 = np.array([[1.5, -1.75], [-1.0, 1.0]])
    x0 = np.array([5 / 3, 2 / 3, -1.0])
    g0 = float(np.linalg.norm(L @ x0)) + 0.01
    phi = cb.eps_transform(cb.corridor_5_11(g0), "logistic")
    plant = cb.sector_plant(A, B, L, D[:, None], G=G, nonlinearity=lambda x, t: np.sin(x))
    clsys = cb.closed_loop(plant, phi, cb.output_feedback(K1, K2))

    def make_rhs(d):
        sat = min(max(d / 0.3, -1.0), 1.0)

        def rhs(t, w):
            x, eps = w[:3], w[3:]
            e, c, sn = np.exp(-0.5 * t), np.cos(0.5 * t), np.sin(0.5 * t)
            up = np.array([(g0 - 0.1) * e + 0.1, (g0 - 2.0) * c + g0 - 0.1])
            lo = np.array([(g0 - 2.0) * e - 0.2, c + 0.8])
            dup = np.array([-0.5 * (g0 - 0.1) * e, -0.5 * (g0 - 2.0) * sn])
            dlo = np.array([-0.5 * (g0 - 2.0) * e, -0.5 * sn])
            s = 1.0 / (1.0 + np.exp(-eps))
            u = K1 @ (L @ x) + K2 @ eps                                # (5_2)
            f = 0.1 + np.sin(3.0 * t) + sat
            dx = A @ x + G @ np.sin(x) + B @ u + D * f                 # (5_1)
            deps = (L @ dx - dlo * (1 - s) - dup * s) / ((up - lo) * s * (1 - s))  # (2_3)
            return np.concatenate([dx, deps])

        return rhs

    w0 = np.concatenate([x0, phi.inverse(L @ x0, 0.0)])
    return clsys, w0, make_rhs, (lambda W: L @ W[:3]), 3


# --- Example 7: Theorem 4, (6_2), (6_50), piecewise corridor ------------------------
def example7():
    A = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 3.0, 3.0]])  # non-Hurwitz, Fig. 44
    A_nom = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [-1.0, -3.0, -3.0]])
    B = np.array([[0.0], [0.0], [1.0]])
    D = np.array([1.0, 1.0, 1.0])
    L = np.array([[1.0, 0.0, 0.0]])
    x0 = [2.0, 1.0, 1.0]
    ctrl = cb.relative_degree_feedback(ct.ss(A_nom, B, L, 0), 3.0, 0.01, 0.1)
    upper = cb.piecewise([cb.sinusoid(2.0, 1.0, 0.2, cos=True), 2.2], [2 * np.pi])
    lower = cb.piecewise([cb.sinusoid(2.0, 1.0, -0.2, cos=True), 1.8], [2 * np.pi])
    phi = cb.eps_transform(cb.Corridor(lower, upper), "logistic")
    clsys = cb.closed_loop(cb.linear_plant(A, B, L, D[:, None]), phi, ctrl)
    Ac, Bc, Cc, Dc = ctrl.A, ctrl.B[:, 0], ctrl.C[0], float(ctrl.D[0, 0])
    two_pi = 2 * np.pi

    def make_rhs(d):
        sat = min(max(d / 0.3, -1.0), 1.0)

        def rhs(t, w):
            x, xi, eps = w[:3], w[3:-1], w[-1]
            dmid = -2.0 * np.sin(t) if t <= two_pi else 0.0
            s = 1.0 / (1.0 + np.exp(-eps))
            u = Cc @ xi + Dc * eps                                     # (6_50)
            f = 0.1 + np.sin(3.0 * t) + sat
            dx = A @ x + B[:, 0] * u + D * f                           # (6_2)
            deps = (dx[0] - dmid) / (0.4 * s * (1.0 - s))              # (2_3)
            return np.concatenate([dx, Ac @ xi + Bc * eps, [deps]])

        return rhs

    w0 = np.concatenate([x0, np.zeros(Ac.shape[0]), phi.inverse(L @ np.array(x0), 0.0)])
    return clsys, w0, make_rhs, (lambda W: L @ W[:3]), 3


def median_time(func, repeats):
    times, result = [], None
    for _ in range(repeats):
        start = time.perf_counter()
        result = func()
        times.append(time.perf_counter() - start)
    return statistics.median(times), result


def median_times(funcs, repeats):
    """Median wall time of each function, the runs interleaved so that a change
    of machine load during the benchmark hits all of them alike."""
    times = [[] for _ in funcs]
    results = [None] * len(funcs)
    for _ in range(repeats):
        for k, func in enumerate(funcs):
            start = time.perf_counter()
            results[k] = func()
            times[k].append(time.perf_counter() - start)
    return [statistics.median(t) for t in times], results


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--ct-repeats", type=int, default=3)
    args = parser.parse_args(argv)
    noise, f = noise_signal()
    segments = held_segments(noise)
    smooth = lambda t: np.array([0.1 + np.sin(3 * t)])  # noqa: E731
    rows = []
    for name, build in (("Example 5", example5), ("Example 6", example6), ("Example 7", example7)):
        clsys, w0, make_rhs, y_of, n_plant = build()
        x0 = w0[:n_plant]
        (t_cb, t_base), (resp, W) = median_times(
            [lambda: cb.simulate(clsys, T, f, x0), lambda: integrate_segments(make_rhs, w0, segments)],
            args.repeats)
        gap = float(np.max(np.abs(resp.signal("y") - y_of(W))))
        t_ct, _ = median_time(
            lambda: ct.input_output_response(clsys, T, smooth(T), x0, solve_ivp_method=OPTIONS["method"],
                                             solve_ivp_kwargs={"rtol": OPTIONS["rtol"], "atol": OPTIONS["atol"]}),
            args.ct_repeats)
        rows.append((name, t_cb, t_base, t_ct, gap))
    print(f"median of {args.repeats} runs (ct: {args.ct_repeats}); method {OPTIONS['method']}, "
          f"rtol {OPTIONS['rtol']:g}, atol {OPTIONS['atol']:g}, {T.size} output points, 20 s, held noise")
    print(f"{'example':<10} {'cb.simulate':>12} {'hand-written':>13} {'ratio':>7} "
          f"{'ct.io_response':>15} {'ratio':>7} {'max |dy|':>10}")
    for name, t_cb, t_base, t_ct, gap in rows:
        print(f"{name:<10} {t_cb:>11.3f}s {t_base:>12.3f}s {t_cb / t_base:>7.2f} "
              f"{t_ct:>14.3f}s {t_ct / t_base:>7.2f} {gap:>10.2e}")


if __name__ == "__main__":
    main()
