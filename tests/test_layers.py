"""The package reads as its pipeline: imports only go down the stage order, and never in a circle.

Stages, lowest first: ``common`` (file I/O, errors, figures, compiled code) <- ``model``
<- {``design``, ``validation``} <- ``studies`` <- ``demo`` <- ``api`` (the Python API of
docs/api.md: one function per command) <- ``commands`` <- ``cli``. The package's own
``__init__`` is no stage: it names the core types and, imported on first use, the API.
``design`` and ``validation`` are siblings: neither imports the other. Inside ``validation``
the sub-stages follow a run, lowest first: ``runs`` <- ``comparison`` <- ``fitting`` <-
``diagnosis``; inside ``design`` the direct transcription comes before the switching-time
schedule built from its optimum. Every import counts,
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
         "api": 5, "commands": 6, "cli": 7}


#: Sub-stages inside a stage -> rank, with the same rule one level down; modules directly in
#: the stage's folder (its ``__init__`` and shared helpers) are not ranked.
SUB_RANKS = {"validation": {"runs": 0, "comparison": 1, "fitting": 2, "diagnosis": 3},
             "design": {"direct": 0, "switching": 1}}

#: Most modules (``__init__`` aside) one folder may hold before a reader loses the thread.
MAX_MODULES_PER_FOLDER = 12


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


def sub_stage(module: str) -> str | None:
    parts = module.split(".")
    return parts[2] if len(parts) > 2 else None


def back_imports(graph: dict[str, set[str]]) -> list[str]:
    """Imports that go up the stage order (or a stage's sub-stage order) or across to a sibling."""
    found = []
    for module, targets in graph.items():
        here = stage(module)
        if here is None:  # the package's own __init__: the public names
            continue
        for target in sorted(targets):
            there = stage(target)
            if there is None:
                continue
            if there != here:
                if RANKS[there] >= RANKS[here]:
                    found.append(f"{module} imports {target}")
                continue
            ranks = SUB_RANKS.get(here, {})
            mine, theirs = ranks.get(sub_stage(module)), ranks.get(sub_stage(target))
            if mine is not None and theirs is not None and theirs > mine:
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


def test_every_sub_stage_is_a_folder_of_its_stage():
    for stage_name, ranks in SUB_RANKS.items():
        for name in ranks:
            assert (PACKAGE / stage_name / name / "__init__.py").is_file(), f"{stage_name}/{name}/ is missing"


def test_no_folder_holds_more_than_twelve_modules():
    crowded = {}
    for folder in [PACKAGE, *[p for p in PACKAGE.rglob("*") if p.is_dir() and p.name != "__pycache__"]]:
        modules = [p for p in folder.glob("*.py") if p.name != "__init__.py"]
        if len(modules) > MAX_MODULES_PER_FOLDER:
            crowded[str(folder.relative_to(PACKAGE.parent))] = len(modules)
    assert not crowded, f"folders with more than {MAX_MODULES_PER_FOLDER} modules: {crowded}"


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
    pytest.param({"validation/runs/synthetic.py": "from ..comparison.simulation import simulate_run\n",
                  "validation/comparison/simulation.py": "simulate_run = 1\n"},
                 ["odin_ocp.validation.runs.synthetic imports odin_ocp.validation.comparison.simulation"],
                 id="runs-imports-comparison"),
    pytest.param({"validation/fitting/residuals.py": "def f():\n    from odin_ocp.validation.diagnosis import verdict\n",
                  "validation/diagnosis/verdict.py": ""},
                 ["odin_ocp.validation.fitting.residuals imports odin_ocp.validation.diagnosis.verdict"],
                 id="lazy-fitting-imports-diagnosis"),
    pytest.param({"validation/comparison/compare.py": "from ..fitting import EffectFitter\n",
                  "validation/fitting/__init__.py": "EffectFitter = 1\n"},
                 ["odin_ocp.validation.comparison.compare imports odin_ocp.validation.fitting"],
                 id="comparison-imports-the-fitting-package"),
    pytest.param({"design/direct/transcription.py": "from ..switching.schedule import X\n",
                  "design/switching/schedule.py": "X = 1\n"},
                 ["odin_ocp.design.direct.transcription imports odin_ocp.design.switching.schedule"],
                 id="direct-imports-switching"),
    pytest.param({"validation/diagnosis/diagnose.py": "from ..fitting.effect_fitter import F\n"
                                                      "from ..runs.run_file import Run\n",
                  "validation/fitting/effect_fitter.py": "from ..comparison.simulation import s\n",
                  "validation/comparison/simulation.py": "from ..runs.run_file import Run\n",
                  "validation/runs/run_file.py": "Run = 1\n"},
                 [], id="down-the-sub-stages-is-fine"),
    pytest.param({"api/design.py": "from ..commands.solve import run\n", "commands/solve.py": "run = 1\n"},
                 ["odin_ocp.api.design imports odin_ocp.commands.solve"], id="api-imports-a-command"),
    pytest.param({"commands/solve.py": "from ..api import solve\n", "api/__init__.py": "solve = 1\n",
                  "demo.py": "def f():\n    from .api import fit\n"},
                 ["odin_ocp.demo imports odin_ocp.api"], id="commands-call-the-api-the-demo-does-not"),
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
