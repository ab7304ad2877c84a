"""The package reads as its pipeline: imports only go down the stage order, and never in a circle.

Stages, lowest first: ``common`` (file I/O, errors, figures, compiled code) <- ``model``
<- {``design``, ``validation``} <- ``studies`` <- ``demo`` <- ``commands`` <- ``cli``.
``design`` and ``validation`` are siblings: neither imports the other. Every import counts,
also one inside a function. The checks read the source with :mod:`ast`, so they also run on
a package made up in a test, which is how the tests below show that they catch a
back-import and a cycle.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "src" / "odin_ocp"

#: Stage of each top-level part of the package -> rank; a module may import only its own
#: stage or stages of a lower rank, and never a sibling stage of the same rank.
RANKS = {"common": 0, "model": 1, "design": 2, "validation": 2, "studies": 3, "demo": 4,
         "commands": 5, "cli": 6}


def module_name(package: Path, path: Path) -> str:
    parts = list(path.relative_to(package.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def import_graph(package: Path) -> dict[str, set[str]]:
    """Module -> the package's modules it imports (every import statement, at any depth)."""
    modules = {module_name(package, p): p for p in sorted(package.rglob("*.py"))}
    graph: dict[str, set[str]] = {}
    for name, path in modules.items():
        is_package = path.name == "__init__.py"
        current = name.split(".") if is_package else name.split(".")[:-1]
        targets: set[str] = set()
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Import):
                candidates = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom):
                if node.level:
                    base = current[: len(current) - node.level + 1]
                    stem = ".".join(base + ([node.module] if node.module else []))
                else:
                    stem = node.module or ""
                # ``from pkg import module`` imports that module; ``from mod import name`` the module.
                candidates = [f"{stem}.{alias.name}" if f"{stem}.{alias.name}" in modules else stem
                              for alias in node.names]
            else:
                continue
            for target in candidates:
                while target and target not in modules:
                    target = target.rpartition(".")[0]
                if target and target != name and target != package.name:
                    targets.add(target)
        graph[name] = targets
    return graph


def stage(module: str) -> str | None:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else None


def back_imports(graph: dict[str, set[str]]) -> list[str]:
    """Imports that go up the stage order or across to the sibling stage."""
    found = []
    for module, targets in graph.items():
        here = stage(module)
        if here is None:  # the package's own __init__: the public names
            continue
        for target in sorted(targets):
            there = stage(target)
            if there is None or there == here:
                continue
            if RANKS[there] >= RANKS[here]:
                found.append(f"{module} imports {target}")
    return found


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Every strongly connected set of more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []

    def visit(node: str) -> None:
        index[node] = low[node] = len(index)
        stack.append(node)
        on_stack.add(node)
        for target in graph.get(node, ()):
            if target not in index:
                visit(target)
                low[node] = min(low[node], low[target])
            elif target in on_stack:
                low[node] = min(low[node], index[target])
        if low[node] == index[node]:
            component = []
            while True:
                member = stack.pop()
                on_stack.discard(member)
                component.append(member)
                if member == node:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for node in sorted(graph):
        if node not in index:
            visit(node)
    return found


def test_every_part_of_the_package_has_a_stage():
    graph = import_graph(PACKAGE)
    unknown = sorted({stage(m) for m in graph if stage(m) is not None} - set(RANKS))
    assert not unknown, f"modules outside every stage: {unknown}"


def test_imports_only_go_down_the_stage_order():
    assert back_imports(import_graph(PACKAGE)) == []


def test_no_import_cycles():
    assert cycles(import_graph(PACKAGE)) == []


# The checks themselves, on made-up packages: they must fail on a back-import and a cycle.
def make_package(tmp_path: Path, files: dict[str, str]) -> Path:
    package = tmp_path / "odin_ocp"
    for relative, text in files.items():
        path = package / relative
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)
    for folder in {p.parent for p in package.rglob("*.py")} | {package}:
        (folder / "__init__.py").touch()
    return package


@pytest.mark.parametrize("files, expected", [
    pytest.param({"model/dynamics.py": "from ..design.direct import DirectTranscription\n",
                  "design/direct.py": "X = 1\n"},
                 ["odin_ocp.model.dynamics imports odin_ocp.design.direct"], id="model-imports-design"),
    pytest.param({"design/legs.py": "def f():\n    from ..commands.solve import run\n",
                  "commands/solve.py": "run = 1\n"},
                 ["odin_ocp.design.legs imports odin_ocp.commands.solve"], id="lazy-import-of-a-command"),
    pytest.param({"validation/fit.py": "from odin_ocp.design import problem\n", "design/problem.py": ""},
                 ["odin_ocp.validation.fit imports odin_ocp.design.problem"], id="sibling-stage"),
    pytest.param({"studies/sweep.py": "from ..design.direct import X\nfrom ..common import plots\n",
                  "design/direct.py": "X = 1\n", "common/plots.py": ""},
                 [], id="downward-is-fine"),
])
def test_back_imports_are_caught(tmp_path, files, expected):
    assert back_imports(import_graph(make_package(tmp_path, files))) == expected


def test_a_cycle_is_caught(tmp_path):
    package = make_package(tmp_path, {
        "validation/compare.py": "from .signatures import check\n",
        "validation/signatures.py": "def check():\n    from .compare import compare_run\n",
        "validation/runs.py": "",
    })
    assert cycles(import_graph(package)) == [["odin_ocp.validation.compare", "odin_ocp.validation.signatures"]]
