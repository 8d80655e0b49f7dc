"""``SweepResult.explain()``: verdicts against the hypotheses that hold.

Every case that left its corridor (or could not be simulated) is either

* **predicted**: it violates a hypothesis of the theorem its controller
  comes from (the theory never promised it would stay), or
* **unexplained**: every hypothesis that was checked holds.  If the
  theorem's LMI was checked too (``hypotheses="lmi"``: (5_Th2) with one P
  on the case's theta box) and holds, the case is a **counterexample to
  the theorem as stated** -- with one caveat the docs spell out: (5_Th2)
  on a bounded theta box bounds ``V`` only while theta stays in the box,
  and Theorem 3 itself asks (5_Th2) for every theta, which no P satisfies
  (``docs/certificates.md``).  If the LMI was not checked, the structural
  hypotheses simply do not explain the case (the LMI may fail there).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .hypotheses import HYPOTHESES, STATED

__all__ = ["Explanation", "explain"]


@dataclass(frozen=True, eq=False)
class Explanation:
    """Inside/outside against the hypotheses that hold (frozen).

    Attributes
    ----------
    rows : tuple of (str, str, int, int, int)
        ``(theorem, violated, inside, exited, error)`` per pattern:
        ``violated`` is the comma-separated names of the violated
        hypotheses, or ``"none"``.
    predicted : ndarray of int
        Sweep positions of the failures that violate a hypothesis.
    unexplained : ndarray of int
        Failures with every checked hypothesis holding.
    counterexamples : ndarray of int
        Those of `unexplained` whose LMI was checked and holds: against
        the theorem as stated.
    lmi_checked : bool
    """

    rows: tuple
    predicted: np.ndarray
    unexplained: np.ndarray
    counterexamples: np.ndarray
    lmi_checked: bool

    def to_pandas(self):
        """The table as a DataFrame (needs pandas)."""
        import pandas as pd

        return pd.DataFrame(list(self.rows),
                            columns=["theorem", "violated", "inside", "exited", "error"])

    def __str__(self):
        width = max([len(r[1]) for r in self.rows] + [8])
        lines = [f"{'theorem':10s} {'violated':{width}s} {'inside':>7s} {'exited':>7s} "
                 f"{'error':>6s}"]
        lines += [f"{str(t):10s} {v:{width}s} {i:7d} {e:7d} {r:6d}" for t, v, i, e, r in self.rows]
        failures = len(self.predicted) + len(self.unexplained)
        lines.append(f"{failures} failures: {len(self.predicted)} predicted by a violated "
                     f"hypothesis, {len(self.unexplained)} with every checked hypothesis holding")
        if self.lmi_checked:
            lines.append(f"counterexamples to the theorem as stated (LMI holds too): "
                         f"{len(self.counterexamples)}")
        elif len(self.unexplained):
            lines.append("the LMI was not checked (hypotheses='lmi'): these are not "
                         "counterexamples yet, the structural hypotheses do not explain them")
        return "\n".join(lines)

    def __repr__(self):
        return f"<Explanation:\n{self}>"


def explain(result):
    """The :class:`Explanation` of a sweep run with ``hypotheses=True``."""
    checks = result.hypotheses
    if checks is None:
        raise ValueError("explain() needs the hypothesis checks: run cb.sweep(..., "
                         "hypotheses=True) (or hypotheses='lmi')")
    counts = {}
    predicted, unexplained, counter = [], [], []
    for i in range(len(result)):
        violated = checks.violated(i)
        key = (checks.theorem[i], ", ".join(violated) if violated else "none")
        row = counts.setdefault(key, [0, 0, 0])
        status = str(result.status[i])
        row[("inside", "exited", "error").index(status)] += 1
        if status == "inside":
            continue
        position = int(result.index[i])
        if violated:
            predicted.append(position)
        else:
            unexplained.append(position)
            if checks.values["lmi"][i] is True:
                counter.append(position)
    rows = tuple((t, v, *c) for (t, v), c in sorted(counts.items(), key=lambda kv: (
        str(kv[0][0]), kv[0][1] != "none", kv[0][1])))
    return Explanation(rows, np.array(predicted, int), np.array(unexplained, int),
                       np.array(counter, int), bool(checks.lmi))


def stated(theorem):
    """The hypotheses `theorem` states (:data:`~.hypotheses.STATED`)."""
    return STATED.get(theorem, ())


def first_violated(checks, i, order=HYPOTHESES):
    """The first violated hypothesis of case `i` (for colouring), or None."""
    for name in order:
        if checks.values[name][i] is False:
            return name
    return None
