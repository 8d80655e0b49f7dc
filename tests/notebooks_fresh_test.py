"""The notebooks' stored outputs were produced from their current code.

The repository page and the documentation site show the notebooks' stored
outputs (myst-nb executes nothing).  This test executes nothing either: it
compares the SHA-256 of each notebook's code cells with the one recorded when
``python -m ctrlbounds.devtools.notebooks --execute`` last ran it, and checks
that every code cell ran, in order, without an error.  (nbmake executes the
notebooks separately, in the same test command.)
"""

import json
import pathlib

import pytest

from ctrlbounds.devtools.notebooks import KEY, code_hash, problems

NOTEBOOKS = sorted((pathlib.Path(__file__).resolve().parents[1] / "notebooks").glob("*.ipynb"))
RERUN = "python -m ctrlbounds.devtools.notebooks --execute notebooks/{}"


def test_there_are_notebooks():
    assert len(NOTEBOOKS) >= 8


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.name for p in NOTEBOOKS])
def test_stored_outputs_are_fresh(path):
    found = problems(path)
    assert found == [], f"{found}; refresh with: {RERUN.format(path.name)}"


def _notebook(cells, **meta):
    return {"cells": cells, "metadata": meta, "nbformat": 4, "nbformat_minor": 5}


def _code(source, count, outputs=()):
    return {"cell_type": "code", "source": source, "execution_count": count, "outputs": list(outputs),
            "metadata": {}}


def _write(tmp_path, nb):
    path = tmp_path / "nb.ipynb"
    path.write_text(json.dumps(nb))
    return path


def test_code_hash_ignores_markdown_and_outputs():
    a = _notebook([_code("x = 1", 1), {"cell_type": "markdown", "source": "text", "metadata": {}}])
    b = _notebook([_code(["x ", "= 1"], None, [{"output_type": "stream", "text": "1"}])])
    assert code_hash(a) == code_hash(b)
    assert code_hash(a) != code_hash(_notebook([_code("x = 2", 1)]))
    assert code_hash(_notebook([_code("ab", 1)])) != code_hash(_notebook([_code("a", 1), _code("b", 2)]))


def test_fresh_notebook_passes(tmp_path):
    nb = _notebook([_code("x = 1", 1), _code("x", 2, [{"output_type": "execute_result"}])])
    nb["metadata"][KEY] = {"code_sha256": code_hash(nb)}
    assert problems(_write(tmp_path, nb)) == []


@pytest.mark.parametrize("edit, message", [
    (lambda nb: nb["cells"][0].update(source="x = 2"), "code cells changed"),
    (lambda nb: nb["cells"][1].update(execution_count=None), "not all executed in order"),
    (lambda nb: nb["cells"][1].update(outputs=[{"output_type": "error", "ename": "E"}]), "cell 2 raised"),
    (lambda nb: nb["metadata"].pop(KEY), "no stored outputs"),
])
def test_stale_notebook_is_reported(tmp_path, edit, message):
    nb = _notebook([_code("x = 1", 1), _code("x", 2)])
    nb["metadata"][KEY] = {"code_sha256": code_hash(nb)}
    edit(nb)
    found = problems(_write(tmp_path, nb))
    assert len(found) == 1 and message in found[0], found
