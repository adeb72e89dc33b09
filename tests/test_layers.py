"""Imports only point downwards (DESIGN.md, "Layers"), with ``report`` between the stages and
the pipeline: the pipeline draws its overlay and writes its report while it streams."""

from __future__ import annotations

import ast
from pathlib import Path

import kinetrack

LAYERS = [
    {"image", "video", "synth", "datasets", "evaluation", "_files", "_progress", "_deprecation"},
    {"flow", "geometry", "density"},
    {"detection", "tracking", "mapping"},
    {"report"},
    {"pipeline"},
    {"_cli", "batch", "live", "__main__"},
]
LEVEL = {name: level for level, names in enumerate(LAYERS) for name in names}
PACKAGE = Path(kinetrack.__file__).parent


def _imports(path: Path) -> set[str]:
    names = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("kinetrack."):
            names.add(node.module.split(".")[1])
        elif isinstance(node, ast.ImportFrom) and node.module == "kinetrack":
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.Import):
            names.update(a.name.split(".")[1] for a in node.names if a.name.startswith("kinetrack."))
    return names


def test_every_module_belongs_to_a_layer():
    top = {p.stem if p.is_file() else p.name for p in PACKAGE.iterdir() if (p.suffix == ".py" or (p / "__init__.py").is_file()) and p.name != "__init__.py"}
    assert top <= set(LEVEL), sorted(top - set(LEVEL))


def test_imports_point_downwards():
    upward = []
    for path in PACKAGE.rglob("*.py"):
        parts = path.relative_to(PACKAGE).parts
        if len(parts) == 1 and parts[0] == "__init__.py":
            continue
        here = parts[0].removesuffix(".py")
        for name in _imports(path) - {here}:
            if name in LEVEL and LEVEL[name] > LEVEL[here]:
                upward.append(f"{path.relative_to(PACKAGE)} imports kinetrack.{name}")
    assert not upward, upward


def test_the_architecture_document_lists_the_layers_the_test_enforces():
    text = (Path(__file__).resolve().parents[1] / "docs" / "architecture.md").read_text()
    table = text.split("<!-- layers:start -->")[1].split("<!-- layers:end -->")[0]
    documented = {}
    for line in table.strip().splitlines()[2:]:  # after the header and its rule
        cells = [c.strip() for c in line.strip("|").split("|")]
        documented[int(cells[0])] = {name.strip(" `") for name in cells[1].split(",")}
    assert documented == dict(enumerate(LAYERS)), "docs/architecture.md's layer table and LAYERS disagree"
