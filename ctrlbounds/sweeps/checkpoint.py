"""The checkpoint of a sweep: finished chunks on disk, refused when the sweep differs.

A checkpoint is a directory with ``sweep.json`` (the sweep's fingerprint:
the space, the points, the output times, the solver's options and the
disturbance's values on the output times) and one ``chunk-<first>.json``
per finished chunk.  Every file is written to a temporary name and renamed
(atomic), so a crash or an interrupt leaves either a whole chunk or none; a
damaged chunk is reported and run again.  :func:`~ctrlbounds.sweep` with
``checkpoint=directory`` runs only the cases not in it.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import numbers
import os
import pathlib
import tempfile
import warnings

import numpy as np

from ..families.space import Interval
from ..simulation.verdict import Outcome
from .chunk import rows_of

__all__ = ["CHECKPOINT_FORMAT", "Checkpoint", "fingerprint", "points_digest",
           "disturbance_digest"]

#: Version of the checkpoint's files (2: the fingerprint holds the disturbance).
CHECKPOINT_FORMAT = 2


def fingerprint(space, n, sampler, seed, corners, T, options, points, f=None):
    """What makes two sweeps the same one, as JSON values.

    ``build`` cannot be compared; the disturbance `f` is compared by its
    values on the output times (:func:`disturbance_digest`); the sampled
    `points` (``name -> array``) by :func:`points_digest`.
    """
    if sampler != "grid" and (isinstance(seed, bool) or not isinstance(seed, numbers.Integral)):
        raise ValueError(f"checkpoint needs the same points in every run: seed must be an "
                         f"integer (or sampler='grid'), got seed={seed!r}")
    return {
        "format": CHECKPOINT_FORMAT,
        "space": {name: _describe_axis(axis) for name, axis in space.items()},
        "n": int(n), "sampler": sampler, "seed": None if seed is None else int(seed),
        "corners": bool(corners),
        "T": {"size": int(T.size), "first": float(T[0]), "last": float(T[-1])},
        "T_sha256": hashlib.sha256(np.ascontiguousarray(T, dtype=float).tobytes()).hexdigest(),
        **{key: getattr(options.solver, key) for key in ("method", "rtol", "atol", "exit_margin")},
        **({"hypotheses": options.hypotheses} if options.hypotheses else {}),
        "cases": len(next(iter(points.values()))),
        "points_sha256": points_digest(points, tuple(space)),
        "f_sha256": disturbance_digest(f, T),
    }


def points_digest(points, names):
    """SHA-256 of ``repr`` of the list of the cases' parameter dicts, made block by block.

    The digest of format 2, which hashed that list whole: the same points
    give the same digest, without the list (about 0.5 KB per case).
    """
    count = len(points[names[0]])
    digest = hashlib.sha256(b"[")
    for start in range(0, count, _DIGEST_BLOCK):
        rows = rows_of(points, names, range(start, min(start + _DIGEST_BLOCK, count)))
        text = ", ".join(map(repr, rows))
        digest.update(((", " if start else "") + text).encode())
    digest.update(b"]")
    return digest.hexdigest()


#: Cases per block of :func:`points_digest`.
_DIGEST_BLOCK = 4096


def disturbance_digest(f, T):
    """SHA-256 of the disturbance's values on the output times.

    ``"none"`` for None.

    A callable or a :class:`~ctrlbounds.Signal` is evaluated at every output
    time, constants as given; two disturbances that agree on the grid are
    the same to the checkpoint (they may still differ between its times).
    """
    if f is None:
        return "none"
    at = f if callable(f) else (lambda t, value=np.asarray(f, dtype=float): value)
    values = np.array([np.asarray(at(float(t)), dtype=float).ravel() for t in T])
    return hashlib.sha256(np.ascontiguousarray(values.reshape(len(T), -1)).tobytes()).hexdigest()


#: The fingerprint's digests, by what they stand for (for the refusal's message).
_DIGESTS = {"T_sha256": "the output times", "points_sha256": "the sampled points",
            "f_sha256": "the disturbance f (its values on the output times)"}


def _describe_axis(axis):
    if isinstance(axis, Interval):
        return ["interval", axis.low, axis.high]
    return ["choice", [repr(value) for value in axis.values]]


class Checkpoint:
    """A sweep's checkpoint: a directory of chunks.

    ``sweep.json``, a ``chunk-<first>.json`` each.

    Every file is written to a temporary name and renamed (atomic), so a
    crash or an interrupt leaves either a whole chunk or none.
    """

    MANIFEST = "sweep.json"

    def __init__(self, path, fingerprint):
        self.path = pathlib.Path(path)
        self._open(fingerprint)

    def _open(self, fingerprint):
        if self.path.exists() and not self.path.is_dir():
            raise ValueError(f"checkpoint={str(self.path)!r} is a file; give a directory")
        self.path.mkdir(parents=True, exist_ok=True)
        manifest = self.path / self.MANIFEST
        if manifest.exists():
            _compare(self.path, self._read_manifest(manifest), _as_json(fingerprint))
        elif any(not entry.name.startswith(".tmp-") for entry in self.path.iterdir()):
            raise ValueError(f"checkpoint={str(self.path)!r} is neither empty nor a sweep "
                             f"checkpoint (no {self.MANIFEST}); give a new directory")
        else:
            self._write(manifest, fingerprint)

    def _read_manifest(self, manifest):
        try:
            return json.loads(manifest.read_text())
        except ValueError as exc:
            raise ValueError(f"checkpoint={str(self.path)!r}: {self.MANIFEST} is unreadable "
                             f"({exc}); delete the directory to start again") from None

    def load(self, table):
        """Record in `table` (an :class:`~.table.OutcomeTable`) the chunks in the directory."""
        for file in sorted(self.path.glob("chunk-*.json")):
            try:
                chunk = json.loads(file.read_text())
                pairs = [(int(i), _decode(case))
                         for i, case in zip(chunk["indices"], chunk["cases"])]
            except (ValueError, KeyError, TypeError) as exc:
                warnings.warn(f"checkpoint file {str(file)!r} is unreadable ({exc}); its "
                              "cases run again", UserWarning, stacklevel=4)
                continue
            pairs = [(i, entry) for i, entry in pairs if 0 <= i < table.count]
            table.record([i for i, _ in pairs], [entry for _, entry in pairs])

    def save(self, indices, outcomes):
        """Write one finished chunk."""
        chunk = {"indices": [int(i) for i in indices], "cases": [_encode(o) for o in outcomes]}
        self._write(self.path / f"chunk-{int(indices[0]):09d}.json", chunk)

    def _write(self, target, content):
        fd, temporary = tempfile.mkstemp(dir=self.path, prefix=".tmp-", suffix=".json")
        try:
            with os.fdopen(fd, "w") as stream:
                json.dump(content, stream)
                stream.flush()
                os.fsync(stream.fileno())
            os.replace(temporary, target)
        except BaseException:
            pathlib.Path(temporary).unlink(missing_ok=True)
            raise


def _as_json(value):
    return json.loads(json.dumps(value))


def _compare(path, stored, wanted):
    """Refuse a checkpoint whose sweep differs from this one, naming what differs."""
    keys = sorted(set(stored) | set(wanted))
    differ = [key for key in keys if stored.get(key) != wanted.get(key)]
    if not differ:
        return
    details = "; ".join(f"{_DIGESTS[key]} differ" if key in _DIGESTS
                        else f"{key}: checkpoint {stored.get(key)!r}, now {wanted.get(key)!r}"
                        for key in differ)
    raise ValueError(f"checkpoint={str(path)!r} belongs to another sweep ({details}); "
                     "use a new directory, or delete this one to start again")


def _encode(entry):
    outcome, error, path, *checks = entry
    out = {"outcome": None if outcome is None else dataclasses.asdict(outcome),
           "error": error, "path": path}
    if checks:
        out["checks"] = checks[0]
    return out


#: How a stored case was simulated (``SweepResult.path``).
_PATHS = ("batch", "simulate", "none")

#: The JSON types of a stored outcome's fields (the others are numbers, NaN included).
_OUTCOME_TYPES = {"inside": (bool,), "exit_channel": (int,)}


def _checked_fields(outcome):
    """Refuse a stored outcome whose values have the wrong type (TypeError: rerun the chunk)."""
    for name, value in outcome.items():
        kinds = _OUTCOME_TYPES.get(name, (int, float))
        if (isinstance(value, bool) and bool not in kinds) or not isinstance(value, kinds):
            raise TypeError(f"outcome field {name} must be {' or '.join(k.__name__ for k in kinds)}"
                            f", got {value!r}")
    return outcome


def _decode(case):
    outcome = case["outcome"]
    if not (outcome is None or isinstance(outcome, dict)):
        raise TypeError(f"outcome must be an object or null, got {outcome!r}")
    if case["path"] not in _PATHS:
        raise TypeError(f"path must be one of {_PATHS}, got {case['path']!r}")
    entry = (None if outcome is None else Outcome(**_checked_fields(outcome)), case["error"],
             case["path"])
    return entry + (case["checks"],) if "checks" in case else entry
