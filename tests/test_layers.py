"""The package's layers import only downwards (docs/architecture.md, "Who may import
whom"): each top-level package or module of ``tetcontact`` may import the ones listed for
it, and the two named exceptions, nothing else. Read from the source with ``ast``."""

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
    ("scenario", "stepping.registry"),
}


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
