"""The paper's examples, figures and the ``reproduce`` command.

The top layer of ctrlbounds: it uses only the public API (``import
ctrlbounds as cb``) and nothing below imports it.

- :mod:`ctrlbounds.paper.examples` -- one builder per run of Examples 5, 6
  and 7 (:func:`example5`, :func:`example6`, :func:`gamma_study`,
  :func:`example7`, :func:`all_runs`);
- :mod:`ctrlbounds.paper.figures` -- every figure of the paper from the
  simulated responses (matplotlib, imported on use);
- :mod:`ctrlbounds.paper.reproduce` -- runs everything, writes the PNGs and
  ``summary.csv`` (``python -m ctrlbounds reproduce``).

What matches the paper and what does not: ``docs/paper_reproduction.md``.
"""

from .examples import (
    GAMMAS,
    HORIZON,
    Recipe,
    Run,
    all_runs,
    example5,
    example5_disturbance,
    example6,
    example6_plant,
    example7,
    example7_corridor,
    example7_plant,
    gamma_study,
    paper_recipes,
)

__all__ = [
    "GAMMAS",
    "HORIZON",
    "Recipe",
    "Run",
    "all_runs",
    "example5",
    "example5_disturbance",
    "example6",
    "example6_plant",
    "example7",
    "example7_corridor",
    "example7_plant",
    "gamma_study",
    "paper_recipes",
]
