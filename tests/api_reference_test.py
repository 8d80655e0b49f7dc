"""The API reference covers every public name, with numpydoc docstrings.

Three checks, without building the site (``sphinx-build`` is README's docs
command, run by CI):

- the ``autosummary`` lists of ``docs/api/*.rst`` name exactly
  ``ctrlbounds.__all__``, ``ctrlbounds.lmi.__all__`` and
  ``ctrlbounds.baselines.__all__`` (no page missing, no
  page for a name that left the API);
- every public callable has a one-line summary of at most 64 characters
  (python-control's limit) and an ``Examples`` section with doctests (run by
  ``pytest --doctest-modules ctrlbounds``);
- every parameter of a public function is documented under ``Parameters``.
"""

import inspect
import pathlib
import re

import pytest

import ctrlbounds as cb
import ctrlbounds.baselines as baselines
import ctrlbounds.lmi as lmi

API_DIR = pathlib.Path(__file__).resolve().parents[1] / "docs" / "api"
SUMMARY_LIMIT = 64
PUBLIC = [(m, name) for m in (cb, lmi, baselines) for name in m.__all__]
CALLABLES = [(m, n) for m, n in PUBLIC if callable(getattr(m, n))]


def documented_names(text):
    """``{(module, name)}`` listed by the autosummary and automodule directives of an rst text."""
    names, module, in_list = set(), None, False
    for line in text.splitlines():
        directive = re.match(r"\.\. (currentmodule|automodule|autosummary)::\s*(\S*)", line)
        if directive:
            kind, arg = directive.groups()
            in_list = kind == "autosummary"
            if kind == "currentmodule":
                module = arg
            elif kind == "automodule":
                parent, _, child = arg.rpartition(".")
                if parent:                                  # a subpackage's own page
                    names.add((parent, child))
            continue
        if in_list and line.strip() and not line.startswith(" "):
            in_list = False
        elif in_list and line.strip() and not line.strip().startswith(":"):
            names.add((module, line.strip()))
    return names


def sections(doc):
    """``{section title: body}`` of a numpydoc docstring (titles underlined with dashes)."""
    lines = doc.splitlines()
    found, title = {}, None
    for i, line in enumerate(lines):
        if i + 1 < len(lines) and re.fullmatch(r"-{3,}", lines[i + 1].strip()) and line.strip():
            title = line.strip()
            found[title] = []
        elif title and not re.fullmatch(r"-{3,}", line.strip()):
            found[title].append(line)
    return {k: "\n".join(v) for k, v in found.items()}


def documented_parameters(body):
    """Names in a numpydoc ``Parameters`` body (``a, b : type`` lines at the left margin)."""
    names = set()
    for line in body.splitlines():
        if line and not line.startswith(" "):
            head = line.split(" : ")[0]
            names.update(n.strip().lstrip("*") for n in head.split(",") if n.strip())
    return names


def test_documented_names_parser():
    text = """
.. currentmodule:: pkg

.. autosummary::
   :toctree: generated

   alpha
   Beta

Prose after the list is not a name.

.. automodule:: pkg.sub
"""
    assert documented_names(text) == {("pkg", "alpha"), ("pkg", "Beta"), ("pkg", "sub")}


def test_sections_parser():
    doc = ("Summary.\n\nParameters\n----------\nx, y : float\n    Text.\n*args : tuple\na, b,\nc\n"
           "    As for f.\n\nExamples\n--------\n>>> 1\n1\n")
    found = sections(doc)
    assert list(found) == ["Parameters", "Examples"]
    assert documented_parameters(found["Parameters"]) == {"x", "y", "args", "a", "b", "c"}


def test_every_public_name_has_an_api_page():
    listed = set().union(*(documented_names(p.read_text()) for p in sorted(API_DIR.glob("*.rst"))))
    public = {(m.__name__, n) for m, n in PUBLIC}
    assert public - listed == set(), "public names without a page: add them to docs/api/*.rst"
    assert listed - public == set(), "pages for names not in __all__: remove them from docs/api/*.rst"


@pytest.mark.parametrize("module, name", PUBLIC, ids=[f"{m.__name__}.{n}" for m, n in PUBLIC])
def test_summary_line(module, name):
    doc = inspect.getdoc(getattr(module, name)) if name != "STATUSES" else _data_comment(module, name)
    assert doc, f"{module.__name__}.{name} has no docstring"
    summary = doc.split("\n\n")[0]
    assert "\n" not in summary, f"{name}: the summary must be one line, got {summary!r}"
    assert len(summary) <= SUMMARY_LIMIT, f"{name}: summary of {len(summary)} > {SUMMARY_LIMIT} characters"


@pytest.mark.parametrize("module, name", CALLABLES, ids=[f"{m.__name__}.{n}" for m, n in CALLABLES])
def test_examples_section(module, name):
    doc = inspect.getdoc(getattr(module, name))
    examples = sections(doc).get("Examples", "")
    assert ">>> " in examples, f"{module.__name__}.{name} has no Examples section with doctests"


FUNCTIONS = [(m, n) for m, n in CALLABLES if inspect.isfunction(getattr(m, n))]


@pytest.mark.parametrize("module, name", FUNCTIONS, ids=[f"{m.__name__}.{n}" for m, n in FUNCTIONS])
def test_every_parameter_documented(module, name):
    func = getattr(module, name)
    signature = set(inspect.signature(func).parameters)
    documented = documented_parameters(sections(inspect.getdoc(func)).get("Parameters", ""))
    assert signature - documented == set(), f"{name}: parameters missing under Parameters"
    assert documented - signature == set(), f"{name}: documented parameters not in the signature"


def _data_comment(module, name):
    """The ``#:`` comment above a module constant (what autodoc shows), or None."""
    for path in sorted(pathlib.Path(module.__file__).parent.rglob("*.py")):
        match = re.search(rf"((?:^#:.*\n)+){name} = ", path.read_text(encoding="utf-8"), flags=re.M)
        if match:
            return " ".join(line[2:].strip() for line in match.group(1).splitlines())
    return None
