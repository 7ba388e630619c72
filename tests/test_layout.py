"""The package's layers (docs/design.md, "The layout"): every module imports only its
own layer and those below, and no module imports itself back through others — imports
inside functions included. The one exception is named: a deprecation alias."""

import ast
from pathlib import Path

import qpik

PACKAGE = Path(qpik.__file__).parent

LAYERS = (
    ("base", {"exceptions", "validation", "so3", "pose", "terminal"}),
    ("model", {"configuration", "scenes", "sampling"}),
    (
        "the tick's parts",
        {
            "tasks",
            "limits",
            "damping",
            "curvature",
            "problem",
            "problem_checks",
            "layout",
            "optimality",
            "backends",
            "relaxation",
            "solution",
            "speed_scaling",
        },
    ),
    (
        "the tick",
        {
            "command",
            "compiled",
            "kinematic_step",
            "priority",
            "solver",
            "solver_options",
            "controller",
        },
    ),
    (
        "over the tick",
        {
            "registry",
            "batch",
            "ik",
            "servo",
            "workspace",
            "path",
            "urdf",
            "telemetry",
            "video",
            "controller_file",
        },
    ),
    (
        "applications",
        {"reachability", "web", "experiments", "benchmarks", "cli", "analytic", "__main__"},
    ),
)
"""Bottom to top: the top-level modules and packages of qpik (``qpik/__init__.py``, the
public face, may import everything)."""

ALIASES = {("qpik.batch", "qpik.ik")}
"""Imports a deprecation alias makes on use: ``qpik.batch.solve_ik_batch`` is
:func:`qpik.ik.solve_ik_batch` (the layer above) for one release."""


def _module(path: Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def imports() -> dict[str, set[str]]:
    """Every qpik module → the qpik modules it imports (resolved to modules: a name
    imported from a package counts as its submodule when there is one)."""
    paths = {_module(p): p for p in PACKAGE.rglob("*.py")}
    graph = {}
    for name, path in paths.items():
        package = name if path.name == "__init__.py" else name.rpartition(".")[0]
        found = set()
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Import):
                found |= {a.name for a in node.names if a.name.startswith("qpik")}
            elif isinstance(node, ast.ImportFrom):
                if node.level:
                    base = package.split(".")[: len(package.split(".")) - node.level + 1]
                    module = ".".join(base + ([node.module] if node.module else []))
                else:
                    module = node.module or ""
                if module.startswith("qpik"):
                    if module == "qpik" and all(a.name == "__version__" for a in node.names):
                        continue  # the version string, not the package's face
                    subs = {f"{module}.{a.name}" for a in node.names} & set(paths)
                    found |= subs or {module}
        graph[name] = {m for m in found if m in paths and m != name}
    return graph


def _layer(module: str) -> int:
    if module == "qpik":  # the public face, above every layer
        return len(LAYERS)
    unit = module.split(".")[1]
    for i, (_, units) in enumerate(LAYERS):
        if unit in units:
            return i
    raise AssertionError(f"{module} is in no layer of LAYERS: add it where it belongs")


def _name(module: str) -> str:
    i = _layer(module)
    return "the public face" if i == len(LAYERS) else LAYERS[i][0]


def test_every_module_imports_only_its_layer_and_below():
    upward = [
        f"{a} ({_name(a)}) imports {b} ({_name(b)})"
        for a, targets in imports().items()
        if a != "qpik"
        for b in targets
        if _layer(b) > _layer(a) and (a, b) not in ALIASES
    ]
    assert not upward, "\n".join(upward)


def test_no_import_cycle_anywhere():
    graph = imports()
    edges = {a: {b for b in bs if (a, b) not in ALIASES} for a, bs in graph.items()}
    done: set[str] = set()

    def visit(name: str, path: list[str]) -> None:
        assert name not in path, " -> ".join([*path[path.index(name) :], name])
        if name not in done:
            for other in sorted(edges[name]):
                visit(other, [*path, name])
            done.add(name)

    for name in sorted(edges):
        visit(name, [])
    assert {"qpik.solver", "qpik.ik.search", "qpik.benchmarks.cli"} <= set(graph)


LONG_MODULE = 320
"""Lines above which a module's docstring says why it is one module ("one module")."""
LONG_FUNCTION = 60
"""Lines of code (no blank lines, comments or docstring) a function may have."""


def _sources() -> dict[str, tuple[Path, ast.Module, list[str]]]:
    out = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        text = path.read_text(encoding="utf-8")
        out[_module(path)] = (path, ast.parse(text), text.splitlines())
    return out


def test_a_long_module_says_why_it_is_one():
    unsaid = [
        f"{name}: {len(lines)} lines"
        for name, (_, tree, lines) in _sources().items()
        if len(lines) > LONG_MODULE and "one module" not in (ast.get_docstring(tree) or "").lower()
    ]
    assert not unsaid, "\n".join(unsaid)


def _code_lines(node: ast.FunctionDef | ast.AsyncFunctionDef, lines: list[str]) -> int:
    body = node.body
    first = body[0]
    has_doc = isinstance(first, ast.Expr) and isinstance(first.value, ast.Constant)
    start = (first.end_lineno or node.lineno) if has_doc else node.lineno
    end = node.end_lineno or node.lineno
    return sum(1 for x in lines[start:end] if x.strip() and not x.strip().startswith("#"))


def test_no_function_is_longer_than_a_reader_takes_in_at_once():
    long = [
        f"{name}.{node.name}: {n} lines of code"
        for name, (_, tree, lines) in _sources().items()
        for node in ast.walk(tree)
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef)
        and (n := _code_lines(node, lines)) > LONG_FUNCTION
    ]
    assert not long, "\n".join(long)


def _private(name: str) -> bool:
    return name.startswith("_") and not name.startswith("__")


def test_no_private_name_is_imported_across_modules():
    found = []
    for name, (path, tree, _) in _sources().items():
        package = name if path.name == "__init__.py" else name.rpartition(".")[0]
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom):
                if node.level:
                    parts = package.split(".")
                    base = parts[: len(parts) - node.level + 1]
                    module = ".".join(base + ([node.module] if node.module else []))
                else:
                    module = node.module or ""
                if not module.startswith("qpik"):
                    continue
                found += [
                    f"{name}: from {module} import {a.name}" for a in node.names if _private(a.name)
                ]
                if any(_private(part) for part in module.split(".")):
                    found.append(f"{name}: from {module}")
            elif isinstance(node, ast.Import):
                found += [
                    f"{name}: import {a.name}"
                    for a in node.names
                    if a.name.startswith("qpik") and any(_private(p) for p in a.name.split("."))
                ]
    assert not found, "\n".join(found)
