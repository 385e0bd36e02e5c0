#!/usr/bin/env python3
# SPDX-License-Identifier: Apache-2.0
"""Check, or add, the ``SPDX-License-Identifier: Apache-2.0`` line of every source file.

Every ``*.py``, ``*.c`` and ``*.h`` file under the source folders starts with it, in a
comment, after at most a shebang and an encoding line::

    python tools/spdx.py          # list the files without it; exit status 1 if any
    python tools/spdx.py --fix    # add it where it is missing (idempotent)

``tests/test_lint.py`` runs the check.
"""

from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
#: the folders whose source files carry the line
FOLDERS = ("src", "core", "fmu", "tests", "benchmarks", "examples", "tools")
SUFFIXES = (".py", ".c", ".h")
#: folder names that hold generated or installed files, never sources
SKIP = {"build", "__pycache__", ".venv", "venv", "_skbuild", "dist"}
TAG = "SPDX-License-Identifier: Apache-2.0"
LINE = {".py": f"# {TAG}\n", ".c": f"/* {TAG} */\n", ".h": f"/* {TAG} */\n"}
_PREAMBLE = re.compile(r"^(#!|#.*coding[:=])")  # shebang, PEP 263 encoding line


def source_files(root: Path = ROOT) -> list[Path]:
    """The ``*.py``, ``*.c`` and ``*.h`` files under :data:`FOLDERS` of ``root``, sorted."""
    out = []
    for folder in FOLDERS:
        for p in (root / folder).rglob("*"):
            if p.suffix in SUFFIXES and p.is_file() and not SKIP.intersection(p.relative_to(root).parts):
                out.append(p)
    return sorted(out)


def _header_end(lines: list[str], suffix: str) -> int:
    """Index of the first line after the shebang and encoding lines (Python only)."""
    i = 0
    while suffix == ".py" and i < min(len(lines), 2) and _PREAMBLE.match(lines[i]):
        i += 1
    return i


def has_tag(path: Path) -> bool:
    """Whether ``path`` starts, after its shebang and encoding lines, with the SPDX comment."""
    lines = path.read_text(encoding="utf-8").splitlines(keepends=True)
    i = _header_end(lines, path.suffix)
    if i >= len(lines):
        return False
    first = lines[i].strip()
    comment = first.startswith("#") if path.suffix == ".py" else first.startswith(("/*", "//"))
    return comment and TAG in first


def add_tag(path: Path) -> bool:
    """Insert the SPDX line into ``path`` after its shebang and encoding lines; False when it was there."""
    if has_tag(path):
        return False
    text = path.read_text(encoding="utf-8")
    lines = text.splitlines(keepends=True)
    i = _header_end(lines, path.suffix)
    lines.insert(i, LINE[path.suffix])
    path.write_text("".join(lines), encoding="utf-8")
    return True


def missing(root: Path = ROOT) -> list[Path]:
    """The source files under ``root`` without the SPDX line."""
    return [p for p in source_files(root) if not has_tag(p)]


def main(argv: list[str] | None = None) -> int:
    """Command line: list the files without the line, or add it with ``--fix``."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--fix", action="store_true", help="add the line where it is missing")
    ap.add_argument("--root", type=Path, default=ROOT, help="repository root (default: this checkout)")
    args = ap.parse_args(argv)
    if args.fix:
        fixed = [p for p in source_files(args.root) if add_tag(p)]
        for p in fixed:
            print(f"added: {p.relative_to(args.root)}")
        print(f"{len(fixed)} files given the SPDX line")
        return 0
    bad = missing(args.root)
    for p in bad:
        print(f"{p.relative_to(args.root)}: no '{TAG}' comment at the top")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
