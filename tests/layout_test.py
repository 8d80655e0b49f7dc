"""The package's layering: no room imports a higher one, and the math stays free of python-control.

Each sub-package of ``ctrlbounds`` is a room; ``ROOMS`` lists what each may
import from the others.  Every ``import`` statement of every module is read
(also those inside functions), so a lazy import that climbs a layer fails
here too.
"""

from __future__ import annotations

import ast
import pathlib
import re

import pytest

PACKAGE = pathlib.Path(__file__).resolve().parents[1] / "ctrlbounds"

#: Room -> the rooms it may import (``_validation`` is open to all).
ROOMS = {
    "corridors": set(),
    "transforms": {"corridors"},
    "models": set(),
    "integrators": set(),
    "families": {"transforms", "corridors"},
    "lmi": {"models", "transforms", "corridors", "families"},
    "blocks": {"models", "transforms", "corridors"},
    "engine": {"blocks", "models", "transforms", "corridors", "families"},
    "simulation": {"engine", "blocks", "models", "transforms", "corridors", "integrators"},
    "sweeps": {"simulation", "engine", "blocks", "models", "transforms", "corridors",
               "integrators", "lmi", "families"},
    "deployment": {"simulation", "engine", "blocks", "models", "transforms", "corridors",
                   "integrators"},
    "plotting": {"simulation", "corridors", "transforms"},
    "baselines": {"corridors"},
    "design": {"lmi", "blocks", "models", "transforms", "corridors", "families"},
    "comparison": {"baselines", "deployment", "simulation", "sweeps", "engine", "blocks",
                   "models", "transforms", "corridors", "integrators", "lmi", "families"},
}

#: Rooms that must not import python-control: the mathematics of the paper and the solvers.
WITHOUT_CONTROL = ("corridors", "transforms", "models", "integrators", "families", "lmi")


def _room_of(path):
    rel = path.relative_to(PACKAGE)
    return rel.parts[0] if len(rel.parts) > 1 else rel.stem


def _imports(path, package=PACKAGE):
    """``(ctrlbounds rooms, top-level packages)`` imported anywhere in the module at `path`."""
    tree = ast.parse(path.read_text(), filename=str(path))
    depth = len(path.relative_to(package).parts) - 1  # 0 for ctrlbounds/x.py
    rooms, packages = set(), set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                top, _, rest = alias.name.partition(".")
                if top == "ctrlbounds" and rest:
                    rooms.add(rest.split(".")[0])
                packages.add(top)
        elif isinstance(node, ast.ImportFrom):
            if node.level == 0:
                top, _, rest = (node.module or "").partition(".")
                packages.add(top)
                if top == "ctrlbounds":
                    rooms.update([rest.split(".")[0]] if rest else [a.name for a in node.names])
            elif node.level > depth:  # relative, climbing out of the room
                if node.module:
                    rooms.add(node.module.split(".")[0])
                else:
                    rooms.update(alias.name for alias in node.names)
    return rooms, packages


def _modules(room):
    base = PACKAGE / room
    return sorted(base.rglob("*.py")) if base.is_dir() else [PACKAGE / f"{room}.py"]


def test_every_room_is_declared():
    found = {p.name for p in PACKAGE.iterdir() if p.is_dir() and (p / "__init__.py").exists()}
    found |= {p.stem for p in PACKAGE.glob("*.py") if not p.name.startswith("_")}
    undeclared = found - set(ROOMS) - {"paper", "devtools", "__main__"}
    assert not undeclared, f"declare the layer of {sorted(undeclared)} in ROOMS"


@pytest.mark.parametrize("room", sorted(ROOMS))
def test_rooms_import_only_lower_rooms(room):
    allowed = ROOMS[room] | {room, "_validation"}
    for path in _modules(room):
        rooms, _ = _imports(path)
        assert rooms <= allowed, (f"{path.relative_to(PACKAGE)} imports {sorted(rooms - allowed)}, "
                                  f"above the room {room!r}")


@pytest.mark.parametrize("room", WITHOUT_CONTROL)
def test_the_mathematics_does_not_import_python_control(room):
    for path in _modules(room):
        _, packages = _imports(path)
        assert "control" not in packages, f"{path.relative_to(PACKAGE)} imports python-control"


def test_the_checker_sees_a_climbing_import(tmp_path):
    """A relative import out of the room, even inside a function, is found."""
    probe = tmp_path / "models" / "probe.py"
    probe.parent.mkdir()
    probe.write_text("from . import plant\n\ndef f():\n    from ..engine import loop\n"
                     "    import control\n")
    rooms, packages = _imports(probe, package=tmp_path)
    assert rooms == {"engine"} and "control" in packages


def _lmi_imports(path, lmi=PACKAGE / "lmi"):
    """Modules of ``ctrlbounds.lmi`` (other than ``sdp``) that `path` imports."""
    tree = ast.parse(path.read_text(), filename=str(path))
    depth = len(path.relative_to(lmi).parts) - 1  # 1 inside lmi/sdp
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.level == depth + 1:  # from ..x (lmi level)
            found.update([node.module.split(".")[0]] if node.module else
                         [alias.name for alias in node.names])
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            parts = node.module.split(".")
            if parts[:2] == ["ctrlbounds", "lmi"]:
                found.add(parts[2] if len(parts) > 2 else "__init__")
        elif isinstance(node, ast.Import):
            for alias in node.names:
                parts = alias.name.split(".")
                if parts[:2] == ["ctrlbounds", "lmi"]:
                    found.add(parts[2] if len(parts) > 2 else "__init__")
    return found - {"sdp"}


def test_the_sdp_engine_knows_no_theorem():
    """``lmi/sdp`` (solving, checking, the Certificate) imports no theorem module of ``lmi``."""
    modules = sorted((PACKAGE / "lmi" / "sdp").glob("*.py"))
    assert {p.stem for p in modules} >= {"solve", "certificate"}
    for path in modules:
        assert not _lmi_imports(path), f"{path.relative_to(PACKAGE)} imports {_lmi_imports(path)}"


def test_the_sdp_check_sees_a_theorem_import(tmp_path):
    probe = tmp_path / "sdp" / "probe.py"
    probe.parent.mkdir()
    probe.write_text("from . import solve\nfrom ... import _validation\n\ndef f():\n"
                     "    from ..theorem3 import theorem3\n    import ctrlbounds.lmi.region\n")
    assert _lmi_imports(probe, lmi=tmp_path) == {"theorem3", "region"}


# -- one loop, one verdict (issue 19) ---------------------------------------------------------
def _module_name(path):
    rel = path.relative_to(PACKAGE.parent).with_suffix("")
    parts = rel.parts[:-1] if rel.name == "__init__" else rel.parts
    return ".".join(parts)


def _module_imports(path):
    """The ctrlbounds modules that the module at `path` imports (module level and inside functions)."""
    tree = ast.parse(path.read_text(), filename=str(path))
    name = _module_name(path)
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            if target.startswith("ctrlbounds"):
                found.add(target)
        elif isinstance(node, ast.Import):
            found.update(a.name for a in node.names if a.name.startswith("ctrlbounds"))
    return found


def test_no_module_imports_itself_back():
    """No import cycle between two modules (simulate and the sampled runner had one)."""
    paths = {(_module_name(p)): p for p in PACKAGE.rglob("*.py")}
    graph = {name: {t for t in _module_imports(path) if t in paths and t != name
                    and not paths[t].name == "__init__.py"}
             for name, path in paths.items() if path.name != "__init__.py"}
    state = {}

    def visit(node, trail):
        state[node] = "open"
        for nxt in graph.get(node, ()):
            if state.get(nxt) == "open":
                raise AssertionError(f"import cycle: {' -> '.join(trail + [node, nxt])}")
            if nxt not in state:
                visit(nxt, trail + [node])
        state[node] = "done"

    for node in graph:
        if node not in state:
            visit(node, [])


#: Source fragments of the verdict: the exit test, the exit threshold at exit_margin, the
#: inside rule, the exit channel and the outcome record, each in one module only.
VERDICT_FRAGMENTS = {
    r"def leaving": "the exit test",
    r"exit_threshold\(exit_margin": "the exit threshold",
    r"np\.all\(margin > 0\)": "the inside rule",
    r"argmax\(np\.abs\(eps": "an exit channel rule",
    r"Outcome\(\s*inside=": "the outcome record",
}


@pytest.mark.parametrize("fragment", list(VERDICT_FRAGMENTS))
def test_the_verdict_exists_once(fragment):
    holders = sorted(str(p.relative_to(PACKAGE)) for p in PACKAGE.rglob("*.py")
                     if re.search(fragment, p.read_text()))
    allowed = [] if "argmax" in fragment else ["simulation/verdict.py"]
    assert holders == allowed, (VERDICT_FRAGMENTS[fragment], holders)


def test_the_checker_sees_a_cycle(tmp_path):
    """The cycle check reads relative imports the way Python resolves them."""
    pkg = tmp_path / "ctrlbounds" / "sim"
    pkg.mkdir(parents=True)
    (pkg / "a.py").write_text("from .b import x\n")
    global PACKAGE
    saved, PACKAGE = PACKAGE, tmp_path / "ctrlbounds"
    try:
        assert _module_imports(pkg / "a.py") == {"ctrlbounds.sim.b"}
    finally:
        PACKAGE = saved
