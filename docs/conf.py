"""Sphinx configuration of ctrlbounds' documentation site.

Build (README, "Documentation")::

    pip install -e ".[docs]" && sphinx-build -W --keep-going -b html docs docs/_build/html && python -m pytest -p no:xdist tests/docs_site_test.py

``tests/docs_site_test.py`` reads the built pages (header, titles, figures,
API pages); ``python -m ctrlbounds.devtools.screenshots DIR`` shows them in
headless Chromium.

The tutorials are the notebooks of ``notebooks/`` (``docs/tutorials`` is a
symbolic link to it) rendered with their *stored* outputs: nothing is executed
at build time.  ``python -m ctrlbounds.devtools.notebooks --execute`` refreshes
the outputs; ``tests/notebooks_fresh_test.py`` fails when they are stale.

Neither the build nor a reader needs a network: MathJax 3 (the formulas of
the tutorials and findings) is served from the site itself, copied into
``_static/mathjax`` by the ``sphinx-mathjax-offline`` package of the ``docs``
extra, so the pages render their math when opened from disk without a
connection.  ``CTRLBOUNDS_DOCS_INTERSPHINX=1`` links numpy, scipy, matplotlib
and python-control through intersphinx (downloads their inventories).
"""

import os
import pathlib
import sys

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))          # document this checkout, not an installed copy

import ctrlbounds  # noqa: E402

project = "ctrlbounds"
author = "ctrlbounds developers"
copyright = "ctrlbounds developers"
release = ctrlbounds.__version__
version = release

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.mathjax",
    "sphinx-mathjax-offline",              # MathJax from _static/, not a CDN (module name has dashes)
    "numpydoc",
    "myst_nb",
]

source_suffix = {".rst": "restructuredtext", ".md": "myst-nb", ".ipynb": "myst-nb"}
exclude_patterns = ["_build", "**.ipynb_checkpoints", "api/generated/*.examples"]
templates_path = ["_templates"]
root_doc = "index"

# -- API reference: one generated page per public name ----------------------
autosummary_generate = True
autosummary_imported_members = True
autodoc_default_options = {"member-order": "bysource"}
autodoc_typehints = "none"                 # numpydoc's Parameters say it
numpydoc_show_class_members = False        # the class template lists members
numpydoc_class_members_toctree = False
numpydoc_xref_param_type = False

# -- Notebooks and Markdown ----------------------------------------------------
nb_execution_mode = "off"                  # stored outputs (checked for freshness)
nb_merge_streams = True
myst_enable_extensions = ["dollarmath", "amsmath", "colon_fence"]
myst_heading_anchors = 3

# -- Cross references -----------------------------------------------------------
nitpicky = True
nitpick_ignore_regex = [
    # types of other libraries (no intersphinx offline) and numpydoc's prose types
    (r"py:.*", r"(numpy|np|scipy|matplotlib|control|ct|cvxpy|pandas|dask|concurrent|abc)\..*"),
]
intersphinx_mapping = {}
if os.environ.get("CTRLBOUNDS_DOCS_INTERSPHINX"):
    extensions.append("sphinx.ext.intersphinx")
    intersphinx_mapping = {
        "python": ("https://docs.python.org/3", None),
        "numpy": ("https://numpy.org/doc/stable", None),
        "scipy": ("https://docs.scipy.org/doc/scipy", None),
        "matplotlib": ("https://matplotlib.org/stable", None),
        "control": ("https://python-control.readthedocs.io/en/0.10.2", None),
    }



def _public_names():
    """``{short name: public full name}`` of every documented object."""
    import ctrlbounds.lmi as lmi

    names = {n: f"ctrlbounds.{n}" for n in ctrlbounds.__all__}
    names.update({n: f"ctrlbounds.lmi.{n}" for n in lmi.__all__})
    return names


def _field_owner(target, context_class, names):
    """Public class owning the attribute ``target`` (``Cls.attr`` or ``attr``)."""
    import dataclasses

    parts = target.rsplit(".", 1)
    cls_name, attr = (parts[0].rsplit(".", 1)[-1], parts[1]) if len(parts) == 2 else (context_class, parts[0])
    if not cls_name:
        return None
    full = names.get(cls_name.rsplit(".", 1)[-1])
    obj = _lookup(full)
    if not isinstance(obj, type):
        return None
    fields = {f.name for f in dataclasses.fields(obj)} if dataclasses.is_dataclass(obj) else set()
    return full if attr in fields or hasattr(obj, attr) else None


def _lookup(full):
    import importlib

    if not full:
        return None
    module, _, name = full.rpartition(".")
    return getattr(importlib.import_module(module), name, None)


def _resolve_internal(app, env, node, contnode):
    """Resolve docstring references written with ctrlbounds' internal paths.

    The site documents the public names only.  A reference to a public object
    through its defining module (``ctrlbounds.corridors.bounds.Bound``) links
    to its public page; a reference to a dataclass field or attribute of a
    public class links to that class; a reference to an internal module or
    helper (``ctrlbounds.engine.loop``) is shown as code, without a link.
    Every other missing target still fails the build (``nitpicky``).
    """
    if node.get("refdomain") != "py":
        return None
    domain = env.get_domain("py")
    target = node["reftarget"]
    names = _public_names()

    def link(objtype, full):
        return domain.resolve_xref(env, node["refdoc"], app.builder, objtype, full, node, contnode)

    head, _, last = target.rpartition(".")
    if target.startswith("ctrlbounds.") and last in names:
        return link(node["reftype"], names[last])
    if target.startswith("ctrlbounds.") and head.rsplit(".", 1)[-1] in names:  # Cls.method
        return link(node["reftype"], f"{names[head.rsplit('.', 1)[-1]]}.{last}") or link(
            "class", names[head.rsplit(".", 1)[-1]])
    if node["reftype"] in ("attr", "meth"):
        owner = _field_owner(target, node.get("py:class"), names)
        if owner:
            return link(node["reftype"], f"{owner}.{last}") or link("class", owner)
    if target.startswith("ctrlbounds."):
        return contnode                     # internal module or helper: code, no link
    return None


def _constant_doc(app, what, name, obj, options, lines):
    """A public constant re-exported by a package gets its ``#:`` comment.

    autodoc reads ``#:`` comments of the module it documents (the package's
    ``__init__``), not of the module that defines the constant; without this
    ``cb.lmi.STATUSES`` would show the docstring of ``tuple``.
    """
    own = (type(obj).__doc__ or "").strip().splitlines()
    if what not in ("data", "attribute") or not lines or not own or lines[0].strip() != own[0]:
        return
    from sphinx.pycode import ModuleAnalyzer

    attr = name.rpartition(".")[2]
    for modname, module in sorted(sys.modules.items()):
        if modname.startswith("ctrlbounds.") and getattr(module, attr, None) is obj:
            doc = ModuleAnalyzer.for_module(modname).find_attr_docs().get(("", attr))
            if doc:
                lines[:] = list(doc)
                return


def setup(app):
    app.connect("missing-reference", _resolve_internal)
    app.connect("autodoc-process-docstring", _constant_doc, priority=100)   # before numpydoc


# -- HTML ------------------------------------------------------------------------
html_theme = "pydata_sphinx_theme"
html_title = f"ctrlbounds {release}"
html_theme_options = {
    "navigation_with_keys": False,
    "header_links_before_dropdown": 6,     # the five sections of index.md, no "More"
    "show_toc_level": 2,
}
html_static_path = []
