"""Imports only point downwards (DESIGN.md, "Layers"): ``report`` is an entry point above the
pipeline (its drawings are sinks the command line gives a run, :func:`kinetrack.report.run_sinks`)."""

from __future__ import annotations

import ast
import re
from pathlib import Path

import kinetrack

LAYERS = [
    {"image", "video", "synth", "datasets", "evaluation", "_files", "_progress", "_deprecation"},
    {"flow", "geometry", "density"},
    {"detection", "tracking", "mapping"},
    {"pipeline"},
    {"_cli", "batch", "live", "report", "__main__"},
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


def _module_graph() -> dict[str, set[str]]:
    """Every module of the package and the package modules it imports (at the top, inside
    functions and under TYPE_CHECKING alike)."""
    modules = {}
    for path in PACKAGE.rglob("*.py"):
        parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
        modules[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = path
    graph = {}
    for name, path in modules.items():
        deps = set()
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and node.module and node.module.split(".")[0] == "kinetrack":
                for alias in node.names:
                    full = f"{node.module}.{alias.name}"
                    deps.add(full if full in modules else node.module)
            elif isinstance(node, ast.Import):
                deps.update(a.name for a in node.names if a.name.split(".")[0] == "kinetrack")
        graph[name] = {d for d in deps if d in modules and d != name}
    return graph


def test_no_import_cycle():
    """No module reaches itself through its imports (DESIGN.md: a layer's modules form a
    tree too; a cycle inside a layer is invisible to the layer test above)."""
    graph = _module_graph()
    state: dict[str, int] = {}  # 1: on the current path, 2: done
    cycles = []

    def visit(node: str, path: list[str]) -> None:
        state[node] = 1
        for nxt in sorted(graph[node]):
            if state.get(nxt) == 1:
                cycles.append(" -> ".join(path[path.index(nxt) :] + [node, nxt]) if nxt in path else f"{node} -> {nxt}")
            elif nxt not in state:
                visit(nxt, [*path, node])
        state[node] = 2

    for node in sorted(graph):
        if node not in state:
            visit(node, [])
    assert not cycles, cycles


def test_every_public_update_start_fit_predict_documents_what_it_returns():
    """numpydoc ``Returns`` on the methods a user calls every frame or once per model (#20
    item 7), inherited ones included."""
    import importlib
    import inspect
    import pkgutil

    missing = set()
    for info in pkgutil.iter_modules(kinetrack.__path__):
        if info.name.startswith("_"):
            continue
        module = importlib.import_module(f"kinetrack.{info.name}")
        for name in getattr(module, "__all__", []):
            obj = getattr(module, name)
            if not inspect.isclass(obj):
                continue
            for method in ("update", "start", "fit", "predict", "step"):
                function = getattr(obj, method, None)
                if function is None or not getattr(function, "__module__", "").startswith("kinetrack"):
                    continue
                if "\nReturns\n" not in "\n" + (inspect.getdoc(function) or "") + "\n":
                    missing.add(f"{module.__name__}.{name}.{method}")
    assert not missing, sorted(missing)


MAX_FUNCTION_LINES = 60  # #20: a longer function is split, or says why it is one piece


def _code_lines(node, lines: list[str]) -> int:
    """Lines of code of a function: not blank, not comment-only, its docstring left out."""
    body = node.body
    skip = set()
    if body and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant) and isinstance(body[0].value.value, str):
        skip = set(range(body[0].lineno, body[0].end_lineno + 1))
    return sum(1 for k in range(node.lineno, node.end_lineno + 1) if k not in skip and lines[k - 1].strip() and not lines[k - 1].strip().startswith("#"))


def test_no_function_is_longer_than_sixty_lines_unless_it_says_why():
    """A function of more than MAX_FUNCTION_LINES lines of code has a ``# long: <why>``
    comment on the line above its ``def`` (or its first decorator): a compiled kernel that must
    stay one loop, say."""
    long = []
    for path in PACKAGE.rglob("*.py"):
        lines = path.read_text().splitlines()
        for node in ast.walk(ast.parse("\n".join(lines))):
            if not isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)) or _code_lines(node, lines) <= MAX_FUNCTION_LINES:
                continue
            first = min([node.lineno] + [d.lineno for d in node.decorator_list])
            if not (first >= 2 and re.match(r"\s*# long: \S", lines[first - 2])):
                long.append(f"{path.relative_to(PACKAGE)}:{node.lineno} {node.name} ({_code_lines(node, lines)} lines)")
    assert not long, long


def test_tracking_knows_no_metric_and_no_file_format():
    """#20 item 2: boxes are geometry (``kinetrack.geometry.iou_matrix``); tracking imports
    neither ``evaluation`` nor ``datasets``."""
    imported = set().union(*(_imports(path) for path in (PACKAGE / "tracking").rglob("*.py")))
    assert not imported & {"evaluation", "datasets"}, sorted(imported)
