"""The package's layers import only downwards (docs/architecture.md, "Who may import
whom"): each top-level package or module of ``tetcontact`` may import the ones listed for
it, and the two named exceptions, nothing else; inside the package no import is relative,
none reaches the top-level package (``from tetcontact import x``) except the command
line's, no module imports another's private (underscore) names, and no package's modules
import each other in a cycle. Read from the source with ``ast``."""

from __future__ import annotations

import ast
from pathlib import Path

import tetcontact

ROOT = Path(tetcontact.__file__).parent
BASE = {"errors"}
ALLOWED: dict[str, set[str]] = {
    "errors": set(),
    "elements": BASE,
    "materials": BASE,
    "mesh": BASE | {"elements"},
    "io": BASE | {"elements", "mesh"},
    "fem": BASE | {"elements", "materials"},
    "contact": BASE | {"elements", "mesh"},
    "solve": BASE | {"elements"},
    "model": BASE | {"elements", "materials", "mesh"},
    "scenario": BASE | {"elements", "materials", "mesh", "io", "solve", "model"},
    "stepping": BASE | {"elements", "materials", "mesh", "io", "fem", "contact", "solve",
                        "model", "scenario"},
    "validation": BASE | {"elements", "materials", "mesh", "io", "fem", "contact", "solve",
                          "model", "scenario", "stepping"},
    # distributed runs: the rank protocol around stepping.run (docs/scaling.md)
    "parallel": BASE | {"elements", "materials", "mesh", "io", "fem", "contact", "solve",
                        "model", "scenario", "stepping"},
}
# (importing module, imported module): each stated in docs/architecture.md
EXCEPTIONS = {
    # the mesh cache is a .msh file: generated meshes are read back with the reader
    ("mesh.generate", "io.msh"),
    # the scenario lists the registered formulations (the registry imports no stepper)
    ("scenario.formulations", "stepping.registry"),
}


def _module_name(path: Path) -> str:
    parts = path.relative_to(ROOT).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


MODULES = {_module_name(p): p for p in sorted(ROOT.rglob("*.py"))}
# the command line sits above every layer: it may read the package's version
TOP = {"cli", "cli_mesh"}


def _edges(path: Path) -> list[tuple[str, str]]:
    """``(imported module, imported name or "")`` of every import in ``path`` (at module
    level and inside functions); ``from tetcontact.a import b`` of a submodule ``b`` is
    an import of ``a.b`` only, as Python resolves it."""
    out = []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            out += [(a.name, "") for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = "." * node.level + (node.module or "")
            for a in node.names:
                sub = f"{base}.{a.name}"
                out.append((sub, "") if sub.removeprefix("tetcontact.") in MODULES
                           else (base, a.name))
    return out


def test_no_relative_import_and_no_import_of_the_top_package():
    wrong = []
    for module, path in MODULES.items():
        for imported, name in _edges(path):
            if imported.startswith("."):
                wrong.append(f"{module}: relative import {imported}")
            elif imported == "tetcontact" and module not in TOP:
                wrong.append(f"{module}: from tetcontact import {name}")
    assert wrong == []


def test_no_module_imports_another_modules_private_names():
    wrong = [f"{module} imports {imported}.{name}"
             for module, path in MODULES.items() for imported, name in _edges(path)
             if name.startswith("_") and not name.startswith("__")
             and imported.startswith("tetcontact.")
             and imported.removeprefix("tetcontact.") != module]
    assert wrong == []


def test_no_import_cycle_inside_a_package():
    graph = {m: set() for m in MODULES}
    for module, path in MODULES.items():
        for imported, _ in _edges(path):
            target = imported.removeprefix("tetcontact.")
            if target in MODULES and target != module \
                    and target.split(".")[0] == module.split(".")[0]:
                graph[module].add(target)
    cycles = []
    for start in sorted(graph):  # depth-first search for a path back to start
        stack, seen = [(start, (start,))], set()
        while stack:
            node, path = stack.pop()
            for nxt in sorted(graph[node]):
                if nxt == start:
                    cycles.append(" -> ".join(path + (start,)))
                elif nxt not in seen and nxt > start:  # each cycle once, from its least
                    seen.add(nxt)
                    stack.append((nxt, path + (nxt,)))
    assert cycles == []


def _imports(path: Path) -> set[str]:
    names = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names.add(node.module)
    return {n.removeprefix("tetcontact.") for n in names if n.startswith("tetcontact.")}


def test_every_layer_imports_only_downwards():
    wrong = []
    for path in sorted(ROOT.rglob("*.py")):
        module = ".".join(path.relative_to(ROOT).with_suffix("").parts)
        layer = module.split(".")[0]
        if layer not in ALLOWED:  # cli, cli_mesh, the package's __init__: the top
            continue
        for imported in _imports(path):
            target = imported.split(".")[0]
            if target == layer or target in ALLOWED[layer]:
                continue
            if (module, imported) not in EXCEPTIONS:
                wrong.append(f"{module} imports {imported}")
    assert wrong == []


def test_every_package_has_a_rule():
    packages = {p.name for p in ROOT.iterdir() if (p / "__init__.py").is_file()}
    modules = {p.stem for p in ROOT.glob("*.py")} - {"__init__", "cli", "cli_mesh"}
    assert packages | modules <= set(ALLOWED)


# modules that change or generate a mesh of a given order, the element layer itself, and
# the validation reports' labels ("tet4" if order == 1): where code may compare an order
ORDER_BRANCHES_ALLOWED = ("elements", "mesh.order", "mesh.generate", "validation")


def _order_branches(path: Path) -> list[int]:
    """Lines comparing an ``order`` attribute or name with ``==`` / ``!=``."""
    out = []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Compare) and any(isinstance(o, (ast.Eq, ast.NotEq))
                                                 for o in node.ops):
            for side in [node.left, *node.comparators]:
                if (isinstance(side, ast.Attribute) and side.attr == "order") or (
                        isinstance(side, ast.Name) and side.id == "order"):
                    out.append(node.lineno)
    return out


def test_no_order_branch_outside_the_element_layer():
    """Code is driven by what an element declares (its facet's mid-edge nodes, its
    nodes beyond the corners, ...), not by its polynomial order."""
    found = {}
    for module, path in MODULES.items():
        if any(module == a or module.startswith(a + ".") for a in ORDER_BRANCHES_ALLOWED):
            continue
        if lines := _order_branches(path):
            found[module] = lines
    assert found == {}
