"""The finished cases of a running sweep, column by column.

A sweep of a million cases keeps a million verdicts: as Python objects (an
:class:`~ctrlbounds.simulation.verdict.Outcome`, a tuple and its strings
per case) that is about 0.5 KB per case; here it is one float or integer
per field and case (about 60 bytes), and the error texts and hypothesis
checks of the cases that have them.  :meth:`OutcomeTable.record` takes what
a chunk returns (:func:`~ctrlbounds.sweeps.chunk.run_chunk`), from this
process, an executor or the checkpoint; :meth:`OutcomeTable.result` makes
the :class:`~ctrlbounds.sweeps.result.SweepResult` of the finished cases.
"""

from __future__ import annotations

import numpy as np

from .hypotheses import HypothesisChecks
from .result import SweepResult

__all__ = ["OutcomeTable"]

#: The float fields of an outcome, NaN for a case without one.
FLOATS = ("min_margin", "max_abs_u", "max_abs_eps", "t_exit", "max_abs_x")

#: The statuses and paths, by their codes in the table.
_STATUS = np.array(["inside", "exited", "error"])
_PATHS = ("batch", "simulate", "none")


class OutcomeTable:
    """Per-case columns of a sweep of `count` cases, filled chunk by chunk."""

    def __init__(self, count):
        self.count = count
        self.done = np.zeros(count, dtype=bool)
        self.floats = {name: np.full(count, np.nan) for name in FLOATS}
        self.channel = np.full(count, -1, dtype=np.int64)
        self.status = np.full(count, 2, dtype=np.int8)    # index into _STATUS
        self.path = np.full(count, 2, dtype=np.int8)      # index into _PATHS
        self.errors = {}                                  # position -> error text
        self.checks = {}                                  # position -> hypothesis record

    def todo(self):
        """Positions of the cases not finished yet, increasing."""
        return np.flatnonzero(~self.done)

    def record(self, indices, entries):
        """Keep the finished cases `indices` (``(outcome, error, path[, checks])`` each)."""
        for i, (outcome, error, path, *checks) in zip(indices, entries):
            i = int(i)
            self.done[i] = True
            self.path[i] = _PATHS.index(path)
            if error is not None:
                self.errors[i] = error
            else:
                self.errors.pop(i, None)
            if checks:
                self.checks[i] = checks[0]
            if outcome is None:
                self.status[i] = 2
                continue
            self.status[i] = 0 if outcome.inside else 1
            self.channel[i] = outcome.exit_channel
            for name in FLOATS:
                self.floats[name][i] = getattr(outcome, name)

    def result(self, names, points, horizon, elapsed):
        """The :class:`SweepResult` of the finished cases."""
        done = np.flatnonzero(self.done)
        hypotheses = None
        if done.size and all(int(i) in self.checks for i in done):
            records = [self.checks[int(i)] for i in done]
            seconds = sum(r.get("seconds", 0.0) for r in records if r is not None)
            hypotheses = HypothesisChecks.from_records(
                records, seconds, any(r is not None and r.get("lmi") is not None for r in records))
        status = _STATUS[self.status[done]]
        return SweepResult(
            names=names, params={name: points[name][done] for name in names},
            status=status, inside=status == "inside", exit_channel=self.channel[done],
            error=tuple(self.errors.get(int(i)) for i in done),
            path=np.array(_PATHS, dtype="<U8")[self.path[done]], horizon=float(horizon),
            elapsed=elapsed, index=done, n_requested=self.count, hypotheses=hypotheses,
            **{name: self.floats[name][done] for name in FLOATS},
        )
