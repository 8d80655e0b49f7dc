"""``ct.interconnect`` of a closed loop's blocks, its wiring parsed once per structure.

A sweep builds thousands of closed loops of one structure: the same blocks
with other numbers.  ``ct.interconnect`` spends most of its time (about
0.4 ms of 0.5 ms for Example 6) finding the signals by name and turning the
connections into its three maps (``connect_map``, ``input_map``,
``output_map``), which depend only on the blocks' names, signal labels,
states and time bases, not on their functions or parameters.
:func:`interconnect` keeps those maps per structure: the first loop of a
structure is built by ``ct.interconnect`` itself (with its checks and
warnings), the others as a ``ct.InterconnectedSystem`` of their own blocks
given the same maps.  The result is the same system
(``tests/wiring_test.py`` compares the maps, the labels and the
responses).
"""

from __future__ import annotations

import threading
from collections import OrderedDict

import control as ct

__all__ = ["interconnect", "structure_key"]

#: Structures remembered (least recently used first out).
_CAPACITY = 64

_maps = OrderedDict()
_lock = threading.Lock()


def structure_key(syslist, **options):
    """What ``ct.interconnect(syslist, **options)``'s maps depend on, hashable.

    None where the result is not a plain ``InterconnectedSystem`` of the
    blocks as given (a transfer function is converted, all-``StateSpace``
    blocks give a ``LinearICSystem``): those are not remembered.
    """
    if any(isinstance(sys, ct.TransferFunction) for sys in syslist) or \
            all(isinstance(sys, ct.StateSpace) for sys in syslist):
        return None
    blocks = tuple((type(sys), sys.name, tuple(sys.input_labels), tuple(sys.output_labels),
                    tuple(sys.state_labels), sys.dt) for sys in syslist)
    try:
        return blocks, tuple(sorted((name, _frozen(value)) for name, value in options.items()))
    except TypeError:  # an option that cannot be hashed: not remembered
        return None


def _frozen(value):
    if isinstance(value, (list, tuple)):
        return tuple(_frozen(item) for item in value)
    hash(value)
    return value


def interconnect(syslist, **options):
    """``ct.interconnect(syslist, **options)``, with the maps of a known structure reused."""
    key = structure_key(syslist, **options)
    with _lock:
        known = _maps.get(key) if key is not None else None
        if known is not None:
            _maps.move_to_end(key)
    if known is None:
        system = ct.interconnect(syslist, **options)
        if key is not None and type(system) is ct.InterconnectedSystem:
            with _lock:
                _maps[key] = _Wiring.of(system)
                while len(_maps) > _CAPACITY:
                    _maps.popitem(last=False)
        return system
    return known.build(syslist, options.get("name"))


class _Wiring:
    """The maps and labels of one interconnection."""

    __slots__ = ("connect_map", "input_map", "output_map", "inputs", "outputs", "states",
                 "connection_type")

    @classmethod
    def of(cls, system):
        wiring = cls()
        wiring.connect_map = system.connect_map.copy()
        wiring.input_map = system.input_map.copy()
        wiring.output_map = system.output_map.copy()
        wiring.inputs, wiring.outputs = list(system.input_labels), list(system.output_labels)
        wiring.states, wiring.connection_type = list(system.state_labels), system.connection_type
        return wiring

    def build(self, syslist, name):
        system = ct.InterconnectedSystem(
            syslist, inputs=list(self.inputs), outputs=list(self.outputs),
            states=list(self.states), name=name, connection_type=self.connection_type)
        system.connect_map = self.connect_map.copy()
        system.input_map = self.input_map.copy()
        system.output_map = self.output_map.copy()
        return system
