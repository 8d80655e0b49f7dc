"""How many cases a sweep integrates at once: a memory budget and a default chunk.

A chunk's cases are integrated together, and the batch solver keeps a dense
output of every case of the chunk: ``states x output times`` floats, which
it holds twice at its peak (``2 * 8 * d * M`` bytes), plus its workspace
and the built closed loops (:data:`CASE_OVERHEAD`).  Measured on Example 6
(3 states, 2001 output times, ``benchmarks/bench_sweep_memory.py``): a
peak of 116 KB per case in one chunk, against the 128 KB
:func:`case_bytes` gives.  A sweep's chunks are :data:`DEFAULT_CHUNK`
cases, fewer when ``memory // case_bytes`` is smaller.

Examples
--------
>>> as_memory("256MB"), as_memory("1 GiB"), as_memory(2e8)
(256000000, 1073741824, 200000000)
>>> case_bytes(3, 2001)
128816
>>> chunk_for(DEFAULT_MEMORY, 3, 2001)
1024
"""

from __future__ import annotations

import numbers
import re

__all__ = ["DEFAULT_MEMORY", "DEFAULT_CHUNK", "CASE_OVERHEAD", "as_memory", "case_bytes",
           "chunk_for"]

#: The default memory budget of a chunk's integration [bytes] (``memory="256MB"``).
DEFAULT_MEMORY = 256_000_000

#: Cases per chunk by default: where the cost per case has flattened, within
#: 1.2x of one chunk of all cases (``docs/sweeps.md``, "Chunk size").
DEFAULT_CHUNK = 1024

#: Bytes per case besides the dense output: the built closed loop (about 20 KB for
#: Example 6) and the solver's per-case workspace.
CASE_OVERHEAD = 32_768

_UNITS = {"": 1, "b": 1, "kb": 10**3, "mb": 10**6, "gb": 10**9, "tb": 10**12,
          "kib": 2**10, "mib": 2**20, "gib": 2**30, "tib": 2**40}
_PATTERN = re.compile(r"^\s*([0-9]*\.?[0-9]+(?:[eE][+-]?[0-9]+)?)\s*([a-zA-Z]*)\s*$")


def as_memory(value):
    """A memory budget in bytes, from a number of bytes or a string like ``"256MB"``.

    Units: ``B``, ``KB``, ``MB``, ``GB``, ``TB`` (powers of 1000) and
    ``KiB``, ``MiB``, ``GiB``, ``TiB`` (powers of 1024), in any case.
    """
    if isinstance(value, bool) or not isinstance(value, (numbers.Real, str)):
        raise TypeError(f"memory must be a number of bytes or a string like '256MB', "
                        f"got {value!r}")
    if isinstance(value, str):
        match = _PATTERN.match(value)
        unit = match.group(2).lower() if match else None
        if unit not in _UNITS:
            raise ValueError(f"memory={value!r} is not a size; give bytes or a number with a "
                             f"unit of {', '.join(u for u in _UNITS if u)} (e.g. '256MB')")
        size = float(match.group(1)) * _UNITS[unit]
    else:
        size = float(value)
    if not size >= 1 or size == float("inf"):
        raise ValueError(f"memory must be a positive, finite number of bytes, got {value!r}")
    return int(size)


def case_bytes(states, times):
    """Estimated peak bytes of one case in a chunk: ``states`` floats at ``times`` output times."""
    return 2 * 8 * int(states) * int(times) + CASE_OVERHEAD


def chunk_for(memory, states, times):
    """Cases per chunk: :data:`DEFAULT_CHUNK`, or fewer to fit `memory` bytes.

    Raises
    ------
    ValueError
        When `memory` is smaller than what one case needs (the message gives it).
    """
    need = case_bytes(states, times)
    if memory < need:
        raise ValueError(f"memory={memory} bytes is too small for one case, which needs about "
                         f"{need} bytes ({_mb(need)}: {states} states at {times} output times, "
                         f"held twice, plus {_mb(CASE_OVERHEAD)}); give memory >= {need}")
    return min(DEFAULT_CHUNK, memory // need)


def _mb(size):
    return f"{size / 1e6:.3g} MB"
