"""Write api_tour.py and api_tour.ipynb from the worked example of docs/api.md.

The doc is the source: its prose becomes the notebook's markdown cells, its python blocks the
code cells and the script. tests/test_docs.py checks that both files are what this writes, so
run ``python examples/build.py`` after changing the example in docs/api.md.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = "## A worked example"


def parts(doc: str) -> list[tuple[str, str]]:
    """``(kind, text)`` of the worked example in order: ``markdown``, ``python`` or ``text`` (printed output)."""
    section = doc.split(EXAMPLE, 1)[1]
    section = section.split("<!-- checked:", 1)[0]
    found = []
    for match in re.finditer(r"```(\w+)\n(.*?)```\n|((?:(?!```).)+)", section, re.S):
        if match.group(1):
            found.append((match.group(1), match.group(2)))
        elif match.group(3).strip():
            found.append(("markdown", match.group(3).strip() + "\n"))
    return found


def python_blocks(doc: str) -> list[str]:
    """The worked example's python blocks, in order."""
    return [text for kind, text in parts(doc) if kind == "python"]


def script(doc: str) -> str:
    """examples/api_tour.py: the python blocks one after the other."""
    head = ('"""The worked example of docs/api.md as a script (written by examples/build.py).\n\n'
            'Run it from the repository: python examples/api_tour.py\n"""\n\n')
    return head + "\n\n".join(block.rstrip("\n") for block in python_blocks(doc)) + "\n"


def notebook(doc: str) -> str:
    """examples/api_tour.ipynb: the prose as markdown cells, each python block a code cell."""
    cells = [{"cell_type": "markdown", "metadata": {},
              "source": _lines("# odin_ocp from a notebook\n\nThe worked example of docs/api.md; run it from the "
                               "repository (the problem files are in problems/).\n")}]
    for kind, text in parts(doc):
        if kind == "markdown":
            cells.append({"cell_type": "markdown", "metadata": {}, "source": _lines(text)})
        elif kind == "python":
            cells.append({"cell_type": "code", "execution_count": None, "metadata": {}, "outputs": [],
                          "source": _lines(text.rstrip("\n"))})
    document = {"cells": cells, "metadata": {"kernelspec": {"display_name": "Python 3", "language": "python",
                                                            "name": "python3"},
                                             "language_info": {"name": "python"}},
                "nbformat": 4, "nbformat_minor": 5}
    return json.dumps(document, indent=1) + "\n"


def _lines(text: str) -> list[str]:
    return text.splitlines(keepends=True)


if __name__ == "__main__":
    doc = (ROOT / "docs" / "api.md").read_text()
    (ROOT / "examples" / "api_tour.py").write_text(script(doc))
    (ROOT / "examples" / "api_tour.ipynb").write_text(notebook(doc))
    print("wrote examples/api_tour.py and examples/api_tour.ipynb")
