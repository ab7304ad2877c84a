"""Conventions the package keeps: sizes a reader can hold, one name per class, documented modules."""

from __future__ import annotations

import ast
from collections import defaultdict
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "src" / "odin_ocp"
SOURCES = sorted(PACKAGE.rglob("*.py"))
MAX_MODULE_LINES, MAX_CLASS_LINES, MAX_FUNCTION_LINES = 600, 300, 120


def _ids(paths):
    return [str(p.relative_to(PACKAGE)) for p in paths]


def _tree(path: Path) -> ast.Module:
    return ast.parse(path.read_text(), str(path))


@pytest.mark.parametrize("path", SOURCES, ids=_ids(SOURCES))
def test_module_has_a_docstring_and_a_readable_size(path):
    assert ast.get_docstring(_tree(path)) or path.name == "__init__.py" and not path.read_text().strip(), \
        f"{path.name} has no module docstring"
    lines = len(path.read_text().splitlines())
    assert lines <= MAX_MODULE_LINES, f"{path.name}: {lines} lines (at most {MAX_MODULE_LINES})"


@pytest.mark.parametrize("path", SOURCES, ids=_ids(SOURCES))
def test_classes_and_functions_have_readable_sizes(path):
    too_long = []
    for node in ast.walk(_tree(path)):
        limit = {ast.ClassDef: MAX_CLASS_LINES, ast.FunctionDef: MAX_FUNCTION_LINES,
                 ast.AsyncFunctionDef: MAX_FUNCTION_LINES}.get(type(node))
        if limit and node.end_lineno - node.lineno + 1 > limit:
            too_long.append(f"{node.name}: {node.end_lineno - node.lineno + 1} lines (at most {limit})")
    assert not too_long, too_long


def test_no_two_classes_share_a_name():
    where = defaultdict(list)
    for path in SOURCES:
        for node in ast.walk(_tree(path)):
            if isinstance(node, ast.ClassDef):
                where[node.name].append(str(path.relative_to(PACKAGE)))
    assert {name: places for name, places in where.items() if len(places) > 1} == {}
