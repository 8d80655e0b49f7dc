"""The paper's Examples 5-7 (ERRATA.md applied) as closed loops for the tests.

Each builder returns a :class:`Loop`: the closed loop from
``cb.closed_loop`` with the numbers it was built from, so that a test can
recompute what the library computes by an independent route.
:func:`response` simulates a loop over the 20 s of the paper's figures
once per test session (the noisy runs are the slow part of the suite).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field

import control as ct
import numpy as np

import ctrlbounds as cb

#: Horizon of the paper's figures and the sample grid used for it.
T_END = 20.0
T_GRID = np.linspace(0.0, T_END, 2001)
NOISE_SEED = 5


@dataclass(frozen=True, eq=False)
class Loop:
    """A closed loop and what it was made of."""

    clsys: object
    phi: object
    x0: np.ndarray
    A: np.ndarray
    B: np.ndarray
    L: np.ndarray
    D: np.ndarray
    extra: dict = field(default_factory=dict)


def disturbance(t_end=T_END, seed=NOISE_SEED):
    """``f = 0.1 + sin(3t) + sat(d/0.3)``, d a band-limited white noise (2_10)."""
    noise = cb.band_limited_white_noise(0.1, 0.1, t_end, seed=seed)
    return cb.simulation.MapSignal(
        lambda t, b: 0.1 + np.sin(3 * t) + cb.saturate(b[0] / 0.3), noise
    )


def smooth_disturbance(t):
    """The smooth part ``0.1 + sin(3t)`` of (2_10), for comparisons with python-control."""
    return 0.1 + np.sin(3 * np.asarray(t))


# -- Example 5 (Theorem 2) ---------------------------------------------------------
A5 = np.array([[0.0, 1.0], [1.0, 2.0]])
B5 = np.array([[0.0], [1.0]])
D5 = np.array([[1.0], [1.0]])
L5 = np.array([[1.0, 2.0]])
X05 = np.array([2.0, 1.0])  # y(0) = 4, g0 = 4.01 (ERRATA.md 7)
G0_5 = 4.01


def corridor5(g="funnel"):
    """``0.8 g < y < g`` with g from (2_9) (``"funnel"``) or (2_11) (``"sinusoid"``)."""
    shape = cb.funnel(G0_5, 0.1, 0.5) if g == "funnel" else cb.sinusoid(G0_5, 0.5, G0_5 + 0.1)
    return cb.scaled_corridor(shape, 0.8, 1.0)


def example5(K=1.0, g="funnel", controller=None, x0=X05):
    """Example 5: Theorem 2's state feedback (2_6) on the unstable plant (2_10)."""
    phi = cb.eps_transform(corridor5(g))
    ctrl = cb.state_feedback(A5, B5, L5, K) if controller is None else controller
    clsys = cb.closed_loop(cb.linear_plant(A5, B5, L5, D=D5), phi, ctrl)
    return Loop(clsys, phi, np.asarray(x0, float), A5, B5, L5, D5, {"K": K})


# -- Example 6 (Theorem 3) ---------------------------------------------------------
A6 = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [0.1, -2.0, -3.0]])
B6 = np.array([[1.0, 2.0], [1.0, 1.0], [1.0, 2.0]])
D6 = np.ones((3, 1))
L6 = np.array([[2.0, 1.0, 1.0], [1.0, 2.0, 1.0]])
G6 = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.1, 0.1, 0.1]])
K1_6 = 0.01 * np.array([[0.0, 0.0], [-1.0, -1.0]])
K2_6 = np.array([[1.5, -1.75], [-1.0, 1.0]])
X06 = np.array([5 / 3, 2 / 3, -1.0])


def example6(gamma=1.0, K1=K1_6, K2=K2_6):
    """Example 6: Theorem 3's output feedback (5_2) on the sector plant (5_1)."""
    g0 = float(np.linalg.norm(L6 @ X06)) + 0.01
    phi = cb.eps_transform(cb.corridor_5_11(g0))
    plant = cb.sector_plant(A6, B6, L6, G=G6, nonlinearity=lambda x, t: np.sin(x), D=D6)
    clsys = cb.closed_loop(plant, phi, cb.output_feedback(K1, K2, gamma=gamma))
    return Loop(clsys, phi, X06, A6, B6, L6, D6, {"G": G6, "g0": g0})


# -- Example 7 (Theorem 4) ---------------------------------------------------------
A7 = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [-1.0, -3.0, -3.0]])
A7_UNSTABLE = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 3.0, 3.0]])
B7 = np.array([[0.0], [0.0], [1.0]])
D7 = np.ones((3, 1))
L7 = np.array([[1.0, 0.0, 0.0]])
X07 = np.array([2.0, 1.0, 1.0])
K7, MU7, A_7 = 3.0, 0.01, 0.1


def corridor7():
    """``2 cos t - 0.2 < y < 2 cos t + 0.2`` until ``2 pi``, then ``(1.8, 2.2)``."""
    upper = cb.piecewise([cb.sinusoid(2, 1, 0.2, cos=True), 2.2], [2 * np.pi])
    lower = cb.piecewise([cb.sinusoid(2, 1, -0.2, cos=True), 1.8], [2 * np.pi])
    return cb.Corridor(lower, upper)


def example7(hurwitz=True, controller=None):
    """Example 7: (6_50) designed on Q = (p + 1)^3, run on A7 or the non-Hurwitz A."""
    A = A7 if hurwitz else A7_UNSTABLE
    phi = cb.eps_transform(corridor7())
    nominal = ct.ss(A7, B7, L7, 0)
    ctrl = cb.relative_degree_feedback(nominal, K7, MU7, A_7) if controller is None else controller
    clsys = cb.closed_loop(cb.linear_plant(A, B7, L7, D=D7), phi, ctrl)
    return Loop(clsys, phi, X07, A, B7, L7, D7, {"nominal": nominal})


# -- a square MIMO Theorem 2 example (v = m = 2) -------------------------------------
AM = np.array([[0.2, 1.0, 0.5], [-1.0, 0.3, 1.0], [1.0, 2.0, -2.0]])  # unstable
BM = np.array([[1.0, 0.5], [0.0, 1.0], [0.3, 0.2]])
LM = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 1.0]])  # L B = [[1, .5], [.3, 1.2]]
DM = np.array([[1.0], [0.5], [1.0]])
KM = np.array([[2.0, 0.5], [0.0, 3.0]])
X0M = np.array([1.0, 0.5, 0.2])


def corridor_mimo():
    """Channel 0: a funnel ``|y| < 2.5 e^{-t} + 0.2``; channel 1: ``sin t + (-0.5, 1.5)``."""
    lower = [cb.exp_decay(-2.5, 1.0, -0.2), cb.sinusoid(0.5, 1.0, -0.5)]
    upper = [cb.exp_decay(2.5, 1.0, 0.2), cb.sinusoid(0.5, 1.0, 1.5)]
    return cb.Corridor(lower, upper)


def mimo(K=KM, controller=None, x0=X0M):
    """Theorem 2's (2_6) with a 2x2 gain on a 3-state, 2-input, 2-output plant.

    The zero dynamics ``N (I - B (LB)^-1 L) A Wz = -3.7`` are stable.
    """
    phi = cb.eps_transform(corridor_mimo())
    ctrl = cb.state_feedback(AM, BM, LM, K) if controller is None else controller
    clsys = cb.closed_loop(cb.linear_plant(AM, BM, LM, D=DM), phi, ctrl)
    return Loop(clsys, phi, np.asarray(x0, float), AM, BM, LM, DM, {"K": K})


BUILDERS = {
    "example5": lambda: example5(),
    "example5_sinusoid": lambda: example5(g="sinusoid"),
    "example6": lambda: example6(),
    "example7": lambda: example7(),
    "example7_unstable": lambda: example7(hurwitz=False),
    "mimo": lambda: mimo(),
}


@functools.lru_cache(maxsize=None)
def loop(name):
    """The loop `name` of :data:`BUILDERS`, built once."""
    return BUILDERS[name]()


@functools.lru_cache(maxsize=None)
def response(name, noisy):
    """``cb.simulate`` of loop `name` over ``T_GRID``, with f = 0 or the noise (2_10)."""
    example = loop(name)
    f = disturbance() if noisy else None
    return cb.simulate(example.clsys, T_GRID, f, example.x0)
