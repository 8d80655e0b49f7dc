"""The paper's simulation runs (Examples 5, 6 and 7), built from the public API.

Each builder returns a frozen :class:`Run`: the closed loop from
:func:`ctrlbounds.closed_loop`, the initial state, the horizon, the
disturbance and the coordinate change, plus a description and the paper's
figure(s) that show it.  Nothing here is specific to the toolbox's
internals: every builder is a dozen lines of ``cb.*`` calls that a user can
copy and change.

=====================  ===========================================  ==============
builder                what                                         figures
=====================  ===========================================  ==============
:func:`example5`       Theorem 2, state feedback (2_6), corridor    Fig1, Fig2a,
                       ``0.8 g < y < g``, g from (2_9) or (2_11)    Fig2
:func:`example6`       Theorem 3, output feedback (5_2), corridor   Fig3, Fig3a,
                       (5_11) or (5_12)                             Fig4
:func:`gamma_study`    Example 6 with ``u = K1 y + gamma K2 eps``   Fig5
:func:`example7`       Theorem 4, filter (6_50), piecewise          Fig44
                       corridor, nominal or non-Hurwitz plant
=====================  ===========================================  ==============

:func:`example6_plant` and :func:`example7_plant` expose the parameters the
paper calls uncertain, for robustness sweeps; :func:`paper_recipes` lists
the paper's runs as picklable recipes (for worker processes) and
:func:`all_runs` builds them.

ERRATA.md entries used: 1 (logistic inverse), 7 (``g0 = 4.01``; Fig. 2a in
both readings), 8 (T1 transposed), 9 (sign convention of T1, T2), 12
(``B = b B_nominal``), 14-17 (Example 7).
"""

from __future__ import annotations

import dataclasses
import numbers
import types
from dataclasses import dataclass
from typing import Any, Callable, Mapping, Optional

import control as ct
import numpy as np

import ctrlbounds as cb

__all__ = [
    "Run",
    "Recipe",
    "example5",
    "example5_disturbance",
    "example6",
    "example6_plant",
    "gamma_study",
    "example7",
    "example7_plant",
    "example7_corridor",
    "paper_recipes",
    "all_runs",
    "GAMMAS",
    "HORIZON",
]

#: Default simulated time [s] (the paper does not state its horizon).
HORIZON = 20.0
#: The gains of Example 6's gamma study (Fig. 5).
GAMMAS = (1.0, 10.0, 100.0)


def _frozen(rows):
    arr = np.array(rows, dtype=float)
    arr.setflags(write=False)
    return arr


# -- the paper's data ---------------------------------------------------------------
# Example 5, eq. (2_10).
EX5_A = _frozen([[0, 1], [1, 2]])
EX5_B = _frozen([[0], [1]])
EX5_D = _frozen([[1], [1]])
EX5_L = _frozen([[1, 2]])
EX5_X0 = (2.0, 1.0)
EX5_K = 1.0
# Example 6, section 5.
EX6_A = _frozen([[0, 1, 0], [0, 0, 1], [0.1, -2, -3]])
EX6_B = _frozen([[1, 2], [1, 1], [1, 2]])
EX6_D = _frozen([[1], [1], [1]])
EX6_L = _frozen([[2, 1, 1], [1, 2, 1]])
EX6_G_PHI = (0.1, 0.1, 0.1)
EX6_K1 = _frozen(0.01 * np.array([[0, 0], [-1, -1]]))
EX6_K2 = _frozen([[1.5, -1.75], [-1, 1]])
#: Analysis matrices of (5_3) (used by the certificate only): the paper prints
#: T1 as 2 x 3, it is n x v = 3 x 2 (ERRATA.md 8); sign of (2_8) (ERRATA.md 9).
EX6_T1 = _frozen(np.array([[1, 2, 1], [1, 2, 1]]).T)
EX6_T2 = _frozen([[1, 2], [1, 2]])
EX6_X0 = {"5_11": (5 / 3, 2 / 3, -1.0), "5_12": (10 / 3, -5 / 3, -1.0)}
EX6_X0_GAMMA = (1.0, 1.0, 0.0)
# Example 7, eq. (ex6_1) and (6_50).
EX7_A = _frozen([[0, 1, 0], [0, 0, 1], [-1, -3, -3]])
EX7_A_NON_HURWITZ = _frozen([[0, 1, 0], [0, 0, 1], [1, 3, 3]])
EX7_B = _frozen([[0], [0], [1]])
EX7_D = _frozen([[1], [1], [1]])
EX7_L = _frozen([[1, 0, 0]])
EX7_X0 = (2.0, 1.0, 1.0)
EX7_K, EX7_MU, EX7_A_FILTER = 3.0, 0.01, 0.1


@dataclass(frozen=True, eq=False)
class Run:
    """One simulation of the paper: everything :func:`ctrlbounds.simulate` needs.

    Attributes
    ----------
    name : str
        Short identifier, e.g. ``"ex5_2_9_noise"`` (a row of ``summary.csv``).
    clsys : control.InterconnectedSystem
        From :func:`ctrlbounds.closed_loop`.
    x0 : ndarray
        Initial plant state.
    T : float
        Horizon [s].
    f : Signal or None
        Disturbance (None for ``f = 0``).
    transform : EpsTransform
        The coordinate change ``y = Phi(eps, t)`` (2_2) and its corridor
        (``transform.corridor``).
    description : str
        One sentence: example, theorem, corridor, disturbance.
    figures : tuple of str
        The paper's figures that show this run (empty for a modified run).
    design : Mapping
        The design data (theorem and gains) a certificate needs.
    """

    name: str
    clsys: Any
    x0: np.ndarray
    T: float
    f: Optional[cb.Signal]
    transform: Any
    description: str
    figures: tuple = ()
    design: Mapping = dataclasses.field(default_factory=lambda: types.MappingProxyType({}))

    def simulate(self, **options):
        """Simulate the run with :func:`ctrlbounds.simulate` (``on_exit="return"``).

        Parameters
        ----------
        **options
            Passed to :func:`ctrlbounds.simulate` (``method``, ``rtol``,
            ``atol``, ``on_exit``, ...).

        Returns
        -------
        CorridorResponse
        """
        options.setdefault("on_exit", "return")
        return cb.simulate(self.clsys, self.T, self.f, self.x0, **options)


@dataclass(frozen=True)
class Recipe:
    """A picklable way to build a :class:`Run`: ``builder(**kwargs)``.

    Worker processes cannot receive a closed loop (its callbacks are
    closures); they receive a recipe and build the run themselves.
    """

    builder: Callable
    kwargs: tuple = ()

    def build(self):
        """Return ``builder(**kwargs)``."""
        return self.builder(**dict(self.kwargs))


def _design(**data):
    return types.MappingProxyType(data)


def _choice(name, value, allowed):
    if value not in allowed:
        raise ValueError(f"{name} must be one of {tuple(allowed)}, got {name}={value!r}")
    return value


def _horizon(horizon):
    if isinstance(horizon, bool) or not (isinstance(horizon, numbers.Real)
                                         and np.isfinite(horizon) and horizon > 0):
        raise ValueError(f"horizon must be a finite number > 0, got horizon={horizon!r}")
    return float(horizon)


# -- Example 5 ----------------------------------------------------------------------
def example5_disturbance(*, seed=0, horizon=HORIZON):
    """The disturbance of (2_10): ``f = 0.1 + sin(3t) + sat(d(t)/0.3)``.

    ``d`` is Simulink's band-limited white noise of power 0.1 and sample
    time 0.1 (:func:`ctrlbounds.band_limited_white_noise`, samples of
    variance ``power / Ts = 1``, held); the same `seed` gives the same
    signal.  Examples 6 and 7 use the same ``f`` ("f from (2_10)").

    Parameters
    ----------
    seed : int
        Seed of the noise.
    horizon : float
        Last time covered by noise samples.

    Returns
    -------
    SumSignal
        A smooth part plus a held part; the saturation is applied once to
        the held samples, so each segment of the integration sees a constant.
    """
    noise = cb.band_limited_white_noise(0.1, 0.1, _horizon(horizon), seed=seed)
    smooth = cb.simulation.FunctionSignal(lambda t: 0.1 + np.sin(3 * t), size=1)
    return smooth + noise.map(lambda d: cb.saturate(d / 0.3))


def example5(variant="2_9", *, disturbance="2_10", x0=EX5_X0, seed=0, horizon=HORIZON):
    """Example 5: Theorem 2's state feedback keeps ``0.8 g < y < g``.

    Plant (2_4) with the matrices of (2_10), control law (2_6)
    ``u = -(LB)^-1 (L A x + K eps)`` with ``K = 1``, the logistic transform
    of Example 2 (``r_low = 0.8``, ``r_up = 1``) on

    * ``variant="2_9"``: the funnel (2_9) ``g = (g0 - 0.1) e^{-0.5 t} + 0.1``;
    * ``variant="2_11"``: the sinusoid (2_11) ``g = g0 sin(0.5 t) + g0 + 0.1``;

    with ``g0 = y(0) + 0.01`` (4.01 for the paper's ``x0``, ERRATA.md 7).

    Parameters
    ----------
    variant : {"2_9", "2_11"}
        Equation of ``g``.
    disturbance : {"2_10", "zero"}
        ``f`` of (2_10) (:func:`example5_disturbance`) or ``f = 0``
        (Fig. 2a; its caption says (2_11), the text places it with (2_9):
        both are run, ERRATA.md 7).
    x0 : array_like
        Initial state (paper: ``(2, 1)``).
    seed : int
        Noise seed.
    horizon : float
        Simulated time [s].

    Returns
    -------
    Run
    """
    _choice("variant", variant, ("2_9", "2_11"))
    _choice("disturbance", disturbance, ("2_10", "zero"))
    x0 = np.asarray(x0, dtype=float)
    g0 = float((EX5_L @ x0)[0]) + 0.01
    g = cb.funnel(g0, 0.1, 0.5) if variant == "2_9" else cb.sinusoid(g0, 0.5, g0 + 0.1)
    phi = cb.eps_transform(cb.scaled_corridor(g, 0.8, 1.0), sigmoid="logistic")
    plant = cb.linear_plant(EX5_A, EX5_B, EX5_L, D=EX5_D)
    ctrl = cb.state_feedback(EX5_A, EX5_B, EX5_L, EX5_K)
    noisy = disturbance == "2_10"
    name = f"ex5_{variant}_{'noise' if noisy else 'f0'}"
    paper = np.array_equal(x0, EX5_X0)
    figures = {"ex5_2_9_noise": ("Fig1",), "ex5_2_9_f0": ("Fig2a_2_9",),
               "ex5_2_11_f0": ("Fig2a_2_11",), "ex5_2_11_noise": ("Fig2",)}[name]
    return Run(
        name=name, clsys=cb.closed_loop(plant, phi, ctrl), x0=x0, T=_horizon(horizon),
        f=example5_disturbance(seed=seed, horizon=horizon) if noisy else None, transform=phi,
        description=(f"Example 5 (Theorem 2, u from (2_6), K=1): 0.8 g < y < g, g from "
                     f"({variant}), g0={g0:g}, "
                     f"f {f'from (2_10), seed {seed}' if noisy else '= 0'}"),
        figures=figures if paper else (),
        design=_design(theorem="Theorem 2", K=EX5_K, plant=plant),
    )


# -- Example 6 ----------------------------------------------------------------------
def example6_plant(*, a1=0.1, a2=-2.0, a3=-3.0, b=1.0, g_phi=EX6_G_PHI, name="plant"):
    """Example 6's plant (5_1) with the parameters the paper calls uncertain.

    ``A = [[0, 1, 0], [0, 0, 1], [a1, a2, a3]]``, ``B = b B_nominal``,
    ``G = [[0, 0, 0], [0, 0, 0], g_phi]``, ``phi(x) = sin(x)`` componentwise
    (``C = 1``, ERRATA.md 10), D and L as printed.  The paper's robustness
    claim is ``a1 in [-5, 0.1]``, ``a2 in [-5, -2]``, ``a3 in [-5, -3]``,
    ``b in [0.5, 10]``, ``g_phi_i in [-3, 3]``.  The plant has a matrix B,
    not a scalar b: "b in [0.5, 10]" is read as ``B = b B_nominal``
    (ERRATA.md 12).

    Parameters
    ----------
    a1, a2, a3 : float
        Last row of A (nominal ``0.1, -2, -3``).
    b : float
        Scale of B (nominal 1).
    g_phi : sequence of 3 floats
        Last row of G (nominal ``0.1, 0.1, 0.1``).
    name : str

    Returns
    -------
    control.NonlinearIOSystem
        From :func:`ctrlbounds.sector_plant`.
    """
    A = np.array([[0, 1, 0], [0, 0, 1], [a1, a2, a3]], dtype=float)
    G = np.zeros((3, 3))
    G[2] = np.asarray(g_phi, dtype=float).reshape(3)
    return cb.sector_plant(A, b * EX6_B, EX6_L, G=G, nonlinearity=lambda x, t: np.sin(x), D=EX6_D, name=name)


def example6(bounds="5_11", *, gamma=1.0, x0=None, plant=None, seed=0, horizon=HORIZON):
    """Example 6: Theorem 3's output feedback ``u = K1 y + gamma K2 eps`` (5_2).

    Plant (5_1) (:func:`example6_plant`), gains ``K1 = 0.01 [[0, 0], [-1, -1]]``,
    ``K2 = [[1.5, -1.75], [-1, 1]]``, f from (2_10), the logistic transform
    of Example 3 per channel (``Phi = col{Phi_1, Phi_2}``, ERRATA.md 11) on

    * ``bounds="5_11"``: the corridor (5_11) (Figs. 3, 3a);
    * ``bounds="5_12"``: (5_11) widened by ``3 e^{-2t}``, eq. (5_12) (Fig. 4);

    with ``g0 = sqrt(y(0)' y(0)) + 0.01`` for the run's ``x0``.

    Parameters
    ----------
    bounds : {"5_11", "5_12"}
    gamma : float
        Gain on eps (the gamma study of Fig. 5; 1 in Figs. 3, 4).
    x0 : array_like, optional
        Initial state; default the paper's: ``(5/3, 2/3, -1)`` for (5_11),
        ``(10/3, -5/3, -1)`` for (5_12).
    plant : IO system, optional
        Default ``example6_plant()``; pass a perturbed one for a sweep (the
        control law does not depend on the plant).
    seed : int
    horizon : float

    Returns
    -------
    Run
    """
    _choice("bounds", bounds, ("5_11", "5_12"))
    paper = x0 is None and plant is None and gamma == 1.0
    x0 = np.asarray(EX6_X0[bounds] if x0 is None else x0, dtype=float)
    plant = example6_plant() if plant is None else plant
    y0 = EX6_L @ x0
    g0 = float(np.sqrt(y0 @ y0)) + 0.01
    corridor = cb.corridor_5_11(g0)
    if bounds == "5_12":
        corridor = cb.initial_margin(corridor, 3.0, 2.0)
    phi = cb.eps_transform(corridor, sigmoid="logistic")
    ctrl = cb.output_feedback(EX6_K1, EX6_K2, gamma=gamma)
    suffix = "" if gamma == 1.0 else f"_gamma{gamma:g}"
    return Run(
        name=f"ex6_{bounds}{suffix}", clsys=cb.closed_loop(plant, phi, ctrl), x0=x0,
        T=_horizon(horizon), f=example5_disturbance(seed=seed, horizon=horizon), transform=phi,
        description=(f"Example 6 (Theorem 3, u = K1 y + gamma K2 eps, gamma={gamma:g}): "
                     f"corridor ({bounds}), g0={g0:.6g}, x0={np.round(x0, 4).tolist()}, "
                     f"f from (2_10), seed {seed}"),
        figures={"5_11": ("Fig3", "Fig3a"), "5_12": ("Fig4",)}[bounds] if paper else (),
        design=_design(theorem="Theorem 3", K1=EX6_K1, K2=gamma * EX6_K2, T1=EX6_T1,
                       T2=EX6_T2, plant=plant),
    )


def gamma_study(gammas=GAMMAS, *, bounds="5_11", seed=0, horizon=HORIZON):
    """Example 6's gain study (Fig. 5): ``u = K1 y + gamma K2 eps``, ``x0 = (1, 1, 0)``.

    The paper's claim: increasing gamma keeps ``y`` away from the bounds.
    It does not say which corridor Fig. 5 uses; (5_11) is the default (it
    contains ``y(0) = (3, 3)``).

    Returns
    -------
    tuple of Run
        Named ``ex6_gamma1``, ``ex6_gamma10``, ...
    """
    runs = []
    for gamma in gammas:
        run = example6(bounds, gamma=float(gamma), x0=EX6_X0_GAMMA, seed=seed, horizon=horizon)
        runs.append(dataclasses.replace(run, name=f"ex6_gamma{gamma:g}", figures=("Fig5",)))
    return tuple(runs)


def _gamma_run(gamma, *, bounds="5_11", seed=0, horizon=HORIZON):
    return gamma_study((gamma,), bounds=bounds, seed=seed, horizon=horizon)[0]


# -- Example 7 ----------------------------------------------------------------------
def example7_corridor():
    """Example 7's corridor: ``2 cos t -/+ 0.2`` on ``[0, 2 pi]``, then ``(1.8, 2.2)``.

    Both bounds are C1 at ``2 pi`` (value 2 -/+ 0.2, slope 0).
    """
    upper = cb.piecewise([cb.sinusoid(2.0, 1.0, 0.2, cos=True), 2.2], [2 * np.pi])
    lower = cb.piecewise([cb.sinusoid(2.0, 1.0, -0.2, cos=True), 1.8], [2 * np.pi])
    return cb.Corridor(lower, upper)


def example7_plant(A=EX7_A, *, name="plant"):
    """Example 7's plant (6_2) with the matrix A of your choice (B, D, L as printed).

    Use ``EX7_A_NON_HURWITZ`` (``[[0, 1, 0], [0, 0, 1], [1, 3, 3]]``) for Fig. 44.
    """
    return cb.linear_plant(A, EX7_B, EX7_L, D=EX7_D, name=name)


def example7(plant="nominal", *, x0=EX7_X0, seed=0, horizon=HORIZON):
    """Example 7: Theorem 4's filter (6_50) for relative degree 3.

    ``u = -3 (p + 1)^3 / (p (0.01 p + 1)^2 + 1e-3) eps``, i.e. (6_5) with
    ``K = 3``, ``mu = 0.01``, ``a = 0.1`` designed on the *nominal* model
    ``Q = (p + 1)^3``, ``R = 1`` -- always, whatever plant is simulated.
    Logistic transform (Example 3) on :func:`example7_corridor`; f from
    (2_10), which is discontinuous while Theorem 4 assumes ``n - 1``
    bounded derivatives (ERRATA.md 17).

    Parameters
    ----------
    plant : {"nominal", "non_hurwitz"} or IO system
        The simulated plant: A of (ex6_1), the non-Hurwitz A of Fig. 44,
        or any plant from :func:`example7_plant`.
    x0 : array_like
    seed : int
    horizon : float

    Returns
    -------
    Run
    """
    if isinstance(plant, str):
        _choice("plant", plant, ("nominal", "non_hurwitz"))
        label = plant
        plant = example7_plant(EX7_A if label == "nominal" else EX7_A_NON_HURWITZ)
    else:
        label = "custom"
    x0 = np.asarray(x0, dtype=float)
    phi = cb.eps_transform(example7_corridor(), sigmoid="logistic")
    nominal = ct.ss(EX7_A, EX7_B, EX7_L, 0)
    ctrl = cb.relative_degree_feedback(nominal, EX7_K, EX7_MU, EX7_A_FILTER)
    paper = label != "custom" and np.array_equal(x0, EX7_X0)
    hurwitz = bool(np.all(np.linalg.eigvals(plant.model.A).real < 0))
    return Run(
        name=f"ex7_{label}", clsys=cb.closed_loop(plant, phi, ctrl), x0=x0, T=_horizon(horizon),
        f=example5_disturbance(seed=seed, horizon=horizon), transform=phi,
        description=(f"Example 7 (Theorem 4, filter (6_50) on the nominal model): "
                     f"{label} plant ({'Hurwitz' if hurwitz else 'not Hurwitz'} A), "
                     f"piecewise corridor, f from (2_10), seed {seed}"),
        figures={"nominal": ("Fig44_nominal",), "non_hurwitz": ("Fig44",)}[label] if paper else (),
        design=_design(theorem="Theorem 4", K=EX7_K, mu=EX7_MU, a=EX7_A_FILTER,
                       A_hurwitz=hurwitz, plant=plant),
    )


# -- the whole paper ----------------------------------------------------------------
def paper_recipes(*, seed=0, horizon=HORIZON):
    """The paper's eleven runs as :class:`Recipe` objects, in figure order."""
    common = (("seed", seed), ("horizon", horizon))
    recipes = [
        Recipe(example5, (("variant", "2_9"), ("disturbance", "2_10")) + common),
        Recipe(example5, (("variant", "2_9"), ("disturbance", "zero")) + common),
        Recipe(example5, (("variant", "2_11"), ("disturbance", "zero")) + common),
        Recipe(example5, (("variant", "2_11"), ("disturbance", "2_10")) + common),
        Recipe(example6, (("bounds", "5_11"),) + common),
        Recipe(example6, (("bounds", "5_12"),) + common),
    ]
    recipes += [Recipe(_gamma_run, (("gamma", g),) + common) for g in GAMMAS]
    recipes += [Recipe(example7, (("plant", p),) + common) for p in ("nominal", "non_hurwitz")]
    return tuple(recipes)


def all_runs(seed=0, horizon=HORIZON):
    """Build every run of the paper (Examples 5-7), in figure order.

    Parameters
    ----------
    seed : int
        Seed of the noise in (2_10), shared by all runs.
    horizon : float
        Simulated time [s].

    Returns
    -------
    tuple of Run
    """
    return tuple(recipe.build() for recipe in paper_recipes(seed=seed, horizon=horizon))
