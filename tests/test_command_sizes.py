"""Commands only parse, call one function and print (issue 29 item 3): no command function but
``add_arguments`` is longer than 40 lines; the workflow lives in :mod:`odin_ocp.api` and the library.
"""

from __future__ import annotations

import ast
from pathlib import Path

COMMANDS = Path(__file__).resolve().parents[1] / "src" / "odin_ocp" / "commands"
MAX_LINES = 40

#: Commands still to be moved onto odin_ocp.api (none: branch api-commands moved solve, diagnose, fit).
NOT_YET: set[str] = set()


def long_functions(folder: Path, skip=frozenset()) -> list[str]:
    """``module:function (n lines)`` of every top-level command function (not ``add_arguments``) over the limit."""
    found = []
    for path in sorted(folder.rglob("*.py")):
        if path.name in skip:
            continue
        for node in ast.parse(path.read_text()).body:
            if isinstance(node, ast.FunctionDef) and node.name != "add_arguments":
                lines = node.end_lineno - node.lineno + 1
                if lines > MAX_LINES:
                    found.append(f"{path.relative_to(folder)}:{node.name} ({lines} lines)")
    return found


def test_no_command_function_is_longer_than_40_lines():
    assert long_functions(COMMANDS, NOT_YET) == []


def test_the_check_catches_a_long_run(tmp_path):
    body = "\n".join(f"    x{i} = {i}" for i in range(MAX_LINES))
    (tmp_path / "made_up.py").write_text(f"def run(args):\n{body}\n    return 0\n")
    assert long_functions(tmp_path) == [f"made_up.py:run ({MAX_LINES + 2} lines)"]
