"""The benchmarks and the experiments import one way: benchmarks may import
``qpik.experiments`` (its progress bar), experiments never import ``qpik.benchmarks``;
and no module of either imports itself back through the others (imports inside
functions included)."""

import ast
from pathlib import Path

import qpik

PACKAGE = Path(qpik.__file__).parent
PACKAGES = ("benchmarks", "experiments")


def imports() -> dict[str, set[str]]:
    """``qpik.<package>.<module>`` → the qpik modules it imports, for both packages."""
    graph = {}
    for package in PACKAGES:
        for path in sorted((PACKAGE / package).glob("*.py")):
            name = f"qpik.{package}.{path.stem}"
            base = ["qpik", package]
            found = set()
            for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
                if isinstance(node, ast.Import):
                    found |= {a.name for a in node.names if a.name.startswith("qpik")}
                elif isinstance(node, ast.ImportFrom):
                    if node.level:
                        parent = base[: len(base) - node.level + 1]
                        module = ".".join(parent + ([node.module] if node.module else []))
                    else:
                        module = node.module or ""
                    if module.startswith("qpik"):
                        found |= {module} | {f"{module}.{a.name}" for a in node.names}
            graph[name] = found
    return graph


def test_experiments_never_import_benchmarks():
    for name, found in imports().items():
        if name.startswith("qpik.experiments."):
            assert not [m for m in found if m.startswith("qpik.benchmarks")], name


def test_no_import_cycle_among_benchmarks_and_experiments():
    graph = imports()
    edges = {name: {m for m in found if m in graph and m != name} for name, found in graph.items()}
    done: set[str] = set()

    def visit(name: str, path: list[str]) -> None:
        assert name not in path, " -> ".join([*path[path.index(name) :], name])
        if name not in done:
            for other in sorted(edges[name]):
                visit(other, [*path, name])
            done.add(name)

    for name in sorted(edges):
        visit(name, [])
    assert {"qpik.benchmarks.cli", "qpik.experiments.compare"} <= set(graph)
