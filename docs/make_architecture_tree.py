"""Write the package tree of ``docs/architecture.md`` from the source folders.

The tree is the first ```` ```text ```` block of the file: every package of the
four layers with its modules, and the test folders. Run
``python docs/make_architecture_tree.py`` after adding, moving or removing a
module; ``tests/guide/test_guide.py`` fails while the tree is out of date.
Nothing is imported.
"""
from __future__ import annotations

import re
import textwrap
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
OUTPUT = Path(__file__).with_name("architecture.md")
LAYERS = ("models", "ocp", "solvers", "studies")
COLUMN = 26  # where the module names start
WIDTH = 100
BLOCK = re.compile(r"```text\n.*?```", re.DOTALL)


def _packages(folder: Path, depth: int = 0):
    """``(depth, folder)`` of a package and its subpackages, depth first, alphabetical."""
    yield depth, folder
    for child in sorted(p for p in folder.iterdir() if (p / "__init__.py").is_file()):
        yield from _packages(child, depth + 1)


def _line(label: str, names) -> list[str]:
    text = " ".join(names) or "-"
    wrapped = textwrap.wrap(text, WIDTH - COLUMN) or [""]
    return [f"{label:<{COLUMN}}{wrapped[0]}".rstrip(), *(" " * COLUMN + rest for rest in wrapped[1:])]


def render_tree() -> str:
    lines = []
    for layer in LAYERS:
        for depth, folder in _packages(ROOT / layer):
            modules = sorted(p.stem for p in folder.glob("*.py") if p.name != "__init__.py")
            lines += _line("  " * depth + folder.name + "/", modules)
    tests = ROOT / "tests"
    folders = sorted(f"{p.relative_to(tests)}/" for p in tests.rglob("*") if p.is_dir() and any(p.glob("test_*.py")))
    lines += _line("tests/", [*sorted(p.stem for p in tests.glob("test_*.py")), *folders])
    return "\n".join(lines)


def render(document: str) -> str:
    """``document`` with its first ```text block replaced by the current tree."""
    return BLOCK.sub(lambda _: f"```text\n{render_tree()}\n```", document, count=1)


if __name__ == "__main__":
    OUTPUT.write_text(render(OUTPUT.read_text()))
    print(f"wrote {OUTPUT}")
