"""Plant, eps-transform and controller composed into one closed loop.

:func:`closed_loop` wires the three blocks by signal name (``y[k]``,
``eps[k]``, ``u[i]``, and any other output of the plant that the
controller reads, such as ``x[i]``) with ``ct.interconnect`` (its wiring
parsed once per structure, :mod:`.wiring`), and records
what it composed in ``clsys.spec`` (:class:`ClosedLoopSpec`): the blocks as
the engine calls them (:mod:`.systems`), read and checked once here, so that
:func:`ctrlbounds.simulate` and :func:`ctrlbounds.sweep` integrate the loop
in eps-coordinates (:mod:`.loop`) without ``ct.input_output_response``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Optional

import control as ct
import numpy as np

from ..models.law import LinearLaw
from ..models.plant import PlantModel
from ..blocks.transform_block import transform_system
from ..transforms.base import Transform
from .actuators import InputLimits, input_limits
from .loop import EpsLoop
from .sampled import SampledController, sampled
from .systems import ControllerDynamics, PlantDynamics, controller_dynamics, plant_dynamics
from .wiring import interconnect

__all__ = ["ClosedLoop", "ClosedLoopSpec", "closed_loop"]


@dataclass(frozen=True, eq=False)
class ClosedLoopSpec:
    """What :func:`closed_loop` composed.

    Attributes
    ----------
    transform : Transform
    plant, controller : IO systems
        The blocks as given.
    plant_dynamics : PlantDynamics
    controller_dynamics : ControllerDynamics
    output : None, "nonlinear" or ndarray
        The plant's output declaration given to :func:`closed_loop`.
    limits : InputLimits or None
        Limits of the plant's inputs (with the anti-windup).
    sample_period : float or None
        ``h`` of a sampled controller; None for a continuous-time one.
    discrete : bool
        The controller is discrete-time (its dynamics is a next-state map).
    """

    transform: Transform
    plant: Any
    controller: Any
    plant_dynamics: PlantDynamics
    controller_dynamics: ControllerDynamics
    output: Any = None
    limits: Optional[InputLimits] = None
    sample_period: Optional[float] = None
    discrete: bool = False

    @property
    def sampled(self):
        """True for a sampled-data controller."""
        return self.sample_period is not None

    @property
    def model(self) -> Optional[PlantModel]:
        """The plant's matrices, or None for a plant known only by its functions."""
        return self.plant_dynamics.model

    @property
    def law(self) -> Optional[LinearLaw]:
        """The controller's matrices, or None for a controller known only by its functions."""
        return self.controller_dynamics.law

    @property
    def fusable(self):
        """True when plant and controller are matrices (the fast and batched paths apply).

        Input limits and a sampled controller need the generic loop (and
        :func:`~ctrlbounds.sweep` then simulates case by case).
        """
        return (self.model is not None and self.law is not None and self.limits is None
                and not self.sampled)

    @property
    def path(self):
        """``"matrix"`` (ctrlbounds' or linear blocks) or ``"functions"`` (user functions called)."""
        return "matrix" if self.fusable else "functions"

    def loop(self, params=None):
        """The loop's right-hand sides: an :class:`~ctrlbounds.engine.loop.EpsLoop`.

        With `params` (python-control's parameters, over the blocks' own),
        the blocks are read again with them.  The loop chooses the form of its
        right-hand side from the blocks and the run mode itself.
        """
        if params:
            plant = plant_dynamics(self.plant, params=params, output=self.output)
            ctrl = controller_dynamics(self.controller, plant, params=params,
                                       discrete=self.discrete)
            return EpsLoop(plant, self.transform, ctrl, limits=self.limits)
        for block in (self.plant_dynamics, self.controller_dynamics):
            if block.bind is not None:  # an interconnected block: its parameters are state
                block.bind()
        return EpsLoop(self.plant_dynamics, self.transform, self.controller_dynamics,
                       limits=self.limits)


class ClosedLoop(ct.InterconnectedSystem):
    """A corridor closed loop: an interconnection and its spec.

    Built by :func:`closed_loop` (not directly), as python-control builds
    its ``LinearICSystem`` from an interconnection: the interconnected
    system's structure is taken over, and :attr:`spec` records the blocks
    as the engine reads them.  It is a ``ct.InterconnectedSystem`` in every
    respect (``ct.input_output_response`` runs it).

    Attributes
    ----------
    spec : ClosedLoopSpec
        The transform, the blocks and the run modes (limits, sampling).
    """

    def __init__(self, io_sys, spec):
        ct.InputOutputSystem.__init__(
            self, name=io_sys.name, inputs=list(io_sys.input_labels),
            outputs=list(io_sys.output_labels), states=list(io_sys.state_labels), dt=io_sys.dt)
        vars(self).update(vars(io_sys))  # the interconnection's structure, as LinearICSystem does
        self.spec = spec


def _relabel(system, role, inputs, outputs):
    """A copy of `system` whose signals named in `inputs`/`outputs` (dicts) are renamed."""
    missing = [name for name in inputs if name not in system.input_labels] + \
        [name for name in outputs if name not in system.output_labels]
    if missing:
        raise ValueError(
            f"the {role} {system.name!r} has no signal(s) {missing}; its inputs are "
            f"{list(system.input_labels)} and its outputs {list(system.output_labels)}")
    if not any(name in inputs for name in system.input_labels) and \
            not any(name in outputs for name in system.output_labels):
        return system
    copy = system.copy(name=system.name)
    copy.set_inputs([inputs.get(name, name) for name in system.input_labels])
    copy.set_outputs([outputs.get(name, name) for name in system.output_labels])
    return copy


def _names(kind, names, prefix):
    """``{user name: prefix[i]}`` for the signals a user named, or an empty dict."""
    if names is None:
        return {}
    names = [names] if isinstance(names, str) else list(names)
    if not all(isinstance(name, str) for name in names) or len(set(names)) != len(names):
        raise ValueError(f"{kind} must be distinct signal names (str), got {names!r}")
    return {name: f"{prefix}[{i}]" for i, name in enumerate(names)}


def _labels(prefix, size):
    return [f"{prefix}[{i}]" for i in range(size)]


def _stand_in(ctrl_sys):
    """A continuous-time system with the signals and states of a discrete controller.

    ``ct.interconnect`` refuses mixed timebases; the closed loop's labels
    come from this block, the engine calls the controller itself.
    """
    q, m = ctrl_sys.nstates, ctrl_sys.noutputs
    return ct.nlsys(lambda t, x, u, p: np.zeros(q), lambda t, x, u, p: np.zeros(m),
                    states=list(ctrl_sys.state_labels), inputs=list(ctrl_sys.input_labels),
                    outputs=list(ctrl_sys.output_labels), name=ctrl_sys.name)


def closed_loop(plant, phi, ctrl, *, name=None, inputs=None, disturbances=None, outputs=None,
                output=None, u_limits=None, anti_windup=None, tracking_time=None):
    """Closed loop of a plant, the eps-transform and a controller.

    Parameters
    ----------
    plant : IO system
        From :func:`~ctrlbounds.linear_plant` or
        :func:`~ctrlbounds.sector_plant`, or the user's own: ``ct.nlsys``,
        ``ct.ss``, ``ct.tf`` or an interconnected system, with inputs
        ``u[i]`` (and ``f[j]``), outputs ``y[k]`` (the constrained outputs)
        and any other outputs the controller reads.  ``y`` must not depend
        on ``u`` directly (relative degree at least one).
    phi : Transform
        The coordinate change (2_2) of the corridor.
    ctrl : IO system or SampledController
        From :func:`~ctrlbounds.state_feedback`,
        :func:`~ctrlbounds.output_feedback`,
        :func:`~ctrlbounds.relative_degree_feedback`, or the user's own
        (``ct.nlsys``, ``ct.ss``, ``ct.tf``; static or dynamic, nonlinear
        and time-varying allowed) with inputs among ``eps[k]``, ``y[k]``
        and the plant's other outputs, and outputs ``u[i]``.  Sampled with
        a zero-order hold: :func:`~ctrlbounds.sampled` ``(ctrl, h)``, or a
        discrete-time python-control controller (``dt = h``) as it is.
    name : str, optional
    inputs, disturbances, outputs : list of str, optional
        python-control's signal names of the plant: its control inputs (in
        the order of ``u``), its disturbance inputs (``f``) and the outputs
        the corridor constrains (``y``); the controller outputs the control
        inputs by the same names and may read those outputs by name.  By
        default the plant's signals named ``u[i]``, ``f[j]`` and ``y[k]``.
        Inside the loop they are ``u[i]``, ``f[j]``, ``y[k]``, as are the
        closed loop's signals.
    output : None, "nonlinear" or (v, n) array_like, optional
        The plant's output map: detected when None (linear ``y = C x`` is
        integrated in exact eps-coordinates; otherwise in ``(x, eps)``
        with the drift reported), forced ``"nonlinear"``, or declared
        ``y = C x`` (checked).
    u_limits : None or (u_min, u_max), optional
        Limits of the plant's inputs: each side None (unlimited), a
        number, a vector with one entry per input, a callable ``g(t)`` or
        a :class:`~ctrlbounds.Bound`; the plant receives
        ``min(max(u, u_min), u_max)`` (:mod:`ctrlbounds.engine.actuators`).
    anti_windup : {None, "conditional", "back-calculation"}, optional
        Anti-windup of a controller with states while a limit is active
        (default None: the plain saturation of the demand; see
        :mod:`ctrlbounds.engine.actuators`).
    tracking_time : float, optional
        Tracking time ``T_t > 0`` of ``"back-calculation"``.

    Returns
    -------
    ClosedLoop
        A ``control.InterconnectedSystem`` with inputs ``f[j]``, outputs
        ``y[k]``, ``u[i]``, ``eps[k]`` and ``spec``
        (:class:`~ctrlbounds.engine.ClosedLoopSpec`).

    Raises
    ------
    ValueError
        If the sizes of the blocks disagree, a controller input or a plant
        input ``u[i]`` has no source, or the plant has direct feedthrough
        from ``u`` to ``y``.
    TypeError
        If `phi` is not a Transform or a block is not an IO system.

    Examples
    --------
    A pendulum written by the user, kept inside a corridor around a
    reference by a controller on eps:

    >>> import numpy as np, control as ct, ctrlbounds as cb
    >>> pendulum = ct.nlsys(lambda t, x, u, p: [x[1], -np.sin(x[0]) + u[0]],
    ...                     lambda t, x, u, p: [x[0] + x[1]], states=2,
    ...                     inputs=["u[0]"], outputs=["y[0]"], name="pendulum")
    >>> phi = cb.eps_transform(cb.Corridor(-1.0, 1.0))
    >>> ctrl = ct.nlsys(None, lambda t, x, u, p: [-3 * u[0]], inputs=["eps[0]"],
    ...                 outputs=["u[0]"], name="ctrl")
    >>> clsys = cb.closed_loop(pendulum, phi, ctrl)
    >>> clsys.spec.plant_dynamics.C          # y = x0 + x1 was found linear
    array([[1., 1.]])
    """
    if not isinstance(phi, Transform):
        raise TypeError(f"phi must be a ctrlbounds Transform, got {type(phi).__name__}")
    plant, ctrl = _named(plant, ctrl, inputs, disturbances, outputs)
    plant_dyn = plant_dynamics(plant, output=output)
    if plant_dyn.v != phi.v:
        raise ValueError(f"the plant has {plant_dyn.v} outputs y but the corridor has {phi.v} channels")
    if not isinstance(ctrl, SampledController) and isinstance(ctrl, ct.InputOutputSystem) \
            and ct.isdtime(ctrl, strict=True):
        # a discrete-time controller (dt > 0 or True): sampled at its own dt; a static
        # ct.ss/ct.tf gain has dt=None (either timebase) and stays continuous-time
        ctrl = sampled(ctrl)
    period, discrete = None, False
    if isinstance(ctrl, SampledController):
        period, discrete, ctrl = ctrl.h, ctrl.discrete, ctrl.controller
    model, law = plant_dyn.model, getattr(ctrl, "law", None)
    if model is not None and law is not None:
        law.check_sizes(model.n, model.m, model.v)
    ctrl_dyn = controller_dynamics(ctrl, plant_dyn, discrete=discrete)
    limits = input_limits(u_limits, plant_dyn.m, anti_windup=anti_windup,
                          tracking_time=tracking_time, states=ctrl_dyn.q)
    plant_sys, ctrl_sys = plant_dyn.system, ctrl_dyn.system
    wired = _stand_in(ctrl_sys) if discrete else ctrl_sys
    names = [plant_sys.name, ctrl_sys.name, "transform"]
    if len(set(names)) < 3:
        raise ValueError(f"plant, controller and transform need distinct names, got {names}")
    v, m, l_in = plant_dyn.v, plant_dyn.m, plant_dyn.l
    read = set(ctrl_sys.input_labels)
    clsys = interconnect(
        [plant_sys, transform_system(phi, name="transform"), wired],
        inplist=_labels("f", l_in), inputs=_labels("f", l_in),
        outlist=_labels("y", v) + _labels("u", m) + _labels("eps", v),
        outputs=_labels("y", v) + _labels("u", m) + _labels("eps", v),
        ignore_outputs=[lab for lab in plant_sys.output_labels
                        if not lab.startswith("y[") and lab not in read],
        name=name,
    )
    spec = ClosedLoopSpec(transform=phi, plant=plant_sys, controller=ctrl_sys,
                          plant_dynamics=plant_dyn, controller_dynamics=ctrl_dyn,
                          output=output, limits=limits, sample_period=period,
                          discrete=discrete)
    return ClosedLoop(clsys, spec)


def _named(plant, ctrl, inputs, disturbances, outputs):
    """Plant and controller with the user's signal names renamed to ``u[i]``, ``f[j]``, ``y[k]``."""
    controls, forces, ys = (_names("inputs", inputs, "u"), _names("disturbances", disturbances, "f"),
                            _names("outputs", outputs, "y"))
    if not (controls or forces or ys):
        return plant, ctrl
    if not isinstance(plant, ct.InputOutputSystem):
        raise TypeError(f"plant must be a python-control IO system, got {type(plant).__name__}")
    plant = _relabel(plant, "plant", {**controls, **forces}, ys)
    inner = ctrl.controller if isinstance(ctrl, SampledController) else ctrl
    if isinstance(inner, ct.InputOutputSystem):
        reads = {name: new for name, new in ys.items() if name in inner.input_labels}
        drives = {name: new for name, new in controls.items() if name in inner.output_labels}
        inner = _relabel(inner, "controller", reads, drives)
        ctrl = SampledController(inner, ctrl.h) if isinstance(ctrl, SampledController) else inner
    return plant, ctrl
