"""The repository itself: no half-resolved merge left in any file."""

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
MARKER = re.compile(r"^(<{7}|>{7}) ", re.MULTILINE)


def test_no_merge_conflict_markers():
    files = [p for folder in ("src", "tests", "docs", "benchmarks", "problems") for p in (ROOT / folder).rglob("*")
             if p.suffix in (".py", ".md", ".yaml", ".toml", ".csv")]
    files += [ROOT / "README.md", ROOT / "pyproject.toml", ROOT / "setup.py"]
    conflicted = [str(p.relative_to(ROOT)) for p in files if p.is_file() and MARKER.search(p.read_text(errors="replace"))]
    assert conflicted == []
