"""Execute the tutorial notebooks and store their outputs, or check them.

The notebooks of ``notebooks/`` are stored *with* their outputs, so that the
repository page and the documentation site (myst-nb, nothing executed at
build time) show the plots and numbers.  Each executed notebook records in
its metadata the SHA-256 of its code cells (``metadata.ctrlbounds``); a
notebook whose code changed since its outputs were produced is *stale*::

    python -m ctrlbounds.devtools.notebooks --execute                    # all
    python -m ctrlbounds.devtools.notebooks --execute notebooks/05_robustness.ipynb
    python -m ctrlbounds.devtools.notebooks --check                      # exit 1 if stale

``--execute`` runs the notebooks as a reader does (the full runs; ``--fast``
sets ``CTRLBOUNDS_FAST=1``, the test suite's short versions).  The kernel
imports ``ctrlbounds`` from this checkout (it prepends the repository to
``PYTHONPATH``).  ``tests/notebooks_fresh_test.py`` runs the check (no
execution).  Outputs also depend on the library: after a change that moves a
notebook's numbers, execute it again.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import pathlib
import sys
import time

__all__ = ["code_hash", "problems", "execute", "main"]

ROOT = pathlib.Path(__file__).resolve().parents[2]
NOTEBOOKS = ROOT / "notebooks"
KEY = "ctrlbounds"


def code_hash(nb):
    """SHA-256 of the code cells' sources of a notebook (a dict).

    Markdown cells and outputs do not enter: only what produces the outputs.

    Examples
    --------
    >>> nb = {"cells": [{"cell_type": "code", "source": ["x = 1\\n", "x"]},
    ...                 {"cell_type": "markdown", "source": "# Title"}]}
    >>> code_hash(nb) == code_hash({"cells": [{"cell_type": "code", "source": "x = 1\\nx"}]})
    True
    >>> len(code_hash(nb))
    64
    """
    digest = hashlib.sha256()
    for cell in nb["cells"]:
        if cell["cell_type"] == "code":
            source = cell["source"]
            digest.update(("".join(source) if isinstance(source, list) else source).encode())
            digest.update(b"\0")
    return digest.hexdigest()


def problems(path):
    """Why the stored outputs of the notebook at `path` are stale (a list).

    Empty when the notebook was executed by :func:`execute` from its current
    code cells, every code cell ran in order and none raised.

    Examples
    --------
    >>> import json, tempfile, pathlib
    >>> nb = {"cells": [{"cell_type": "code", "source": "1 + 1", "execution_count": None,
    ...                  "outputs": [], "metadata": {}}], "metadata": {}}
    >>> path = pathlib.Path(tempfile.mkdtemp()) / "demo.ipynb"
    >>> _ = path.write_text(json.dumps(nb))
    >>> problems(path)  # doctest: +ELLIPSIS
    ['demo.ipynb: no stored outputs (never executed by ...devtools.notebooks --execute)']
    """
    nb = json.loads(pathlib.Path(path).read_text(encoding="utf-8"))
    name = pathlib.Path(path).name
    stored = nb.get("metadata", {}).get(KEY, {}).get("code_sha256")
    if stored is None:
        return [f"{name}: no stored outputs (never executed by ctrlbounds.devtools.notebooks --execute)"]
    found = []
    if stored != code_hash(nb):
        found.append(f"{name}: code cells changed since the stored outputs were produced")
    code = [c for c in nb["cells"] if c["cell_type"] == "code"]
    counts = [c.get("execution_count") for c in code]
    if counts != list(range(1, len(code) + 1)):
        found.append(f"{name}: code cells were not all executed in order (execution counts {counts})")
    for i, cell in enumerate(code):
        if any(out.get("output_type") == "error" for out in cell.get("outputs", [])):
            found.append(f"{name}: code cell {i + 1} raised an error in the stored run")
    return found


def execute(path, *, fast=False, timeout=1800):
    """Execute the notebook at `path` in place and record its code hash.

    Parameters
    ----------
    path : str or pathlib.Path
        The ``.ipynb`` file; it is run in its own folder.
    fast : bool, optional
        Set ``CTRLBOUNDS_FAST=1`` (the test suite's short runs); default
        False, the full runs a reader sees.
    timeout : float, optional
        Seconds allowed per cell.

    Returns
    -------
    float
        Wall time of the execution in seconds.
    """
    import nbclient
    import nbformat

    path = pathlib.Path(path).resolve()
    nb = nbformat.read(path, as_version=4)
    env = {"PYTHONPATH": os.pathsep.join(filter(None, [str(ROOT), os.environ.get("PYTHONPATH")]))}
    if fast:
        env["CTRLBOUNDS_FAST"] = "1"
    saved = {k: os.environ.get(k) for k in ("PYTHONPATH", "CTRLBOUNDS_FAST", "MPLBACKEND")}
    os.environ.update(env)
    if not fast:
        os.environ.pop("CTRLBOUNDS_FAST", None)
    os.environ.pop("MPLBACKEND", None)          # the kernel's inline backend draws the figures
    start = time.perf_counter()
    try:
        client = nbclient.NotebookClient(nb, timeout=timeout, kernel_name="python3", record_timing=False,
                                         resources={"metadata": {"path": str(path.parent)}})
        client.execute()
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
    elapsed = time.perf_counter() - start
    nb.metadata.pop("widgets", None)
    nb.metadata[KEY] = {"code_sha256": code_hash(nb), "mode": "fast" if fast else "full"}
    nbformat.write(nb, path)
    return elapsed


def main(argv=None):
    """Command line: ``--execute [PATH ...]`` or ``--check [PATH ...]``."""
    parser = argparse.ArgumentParser(prog="python -m ctrlbounds.devtools.notebooks", description=__doc__.split("\n\n")[0])
    group = parser.add_mutually_exclusive_group(required=True)
    group.add_argument("--execute", action="store_true", help="execute and store outputs")
    group.add_argument("--check", action="store_true", help="exit 1 if stored outputs are stale")
    parser.add_argument("--fast", action="store_true", help="CTRLBOUNDS_FAST=1 (short runs)")
    parser.add_argument("paths", nargs="*", type=pathlib.Path, help="notebooks (default: notebooks/*.ipynb)")
    args = parser.parse_args(argv)
    paths = args.paths or sorted(NOTEBOOKS.glob("*.ipynb"))
    if args.check:
        found = [p for path in paths for p in problems(path)]
        print("\n".join(found) or f"{len(paths)} notebooks fresh")
        return 1 if found else 0
    for path in paths:
        print(f"{path.name}: {execute(path, fast=args.fast):.1f} s", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
