# SPDX-License-Identifier: Apache-2.0
"""The habits that tools enforce: lint, format, types, C format, licence lines, a standalone tree.

Each check runs the tool the way a developer runs it locally (docs/develop.md, "Tools that
enforce the habits") and fails with the tool's own findings.  The tool versions are pinned in
the ``test`` extra of pyproject.toml, so a new release cannot change the verdict under CI.
Beside each check of the tree is a check that the tool, as configured, does catch a known
violation: a configuration that checks nothing would otherwise pass.
"""

import importlib.util
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SPDX_TOOL = ROOT / "tools" / "spdx.py"
C_FOLDERS = ("core", "fmu")


def _spdx():
    """tools/spdx.py as a module (tools/ is not a package)."""
    spec = importlib.util.spec_from_file_location("spdx_tool", SPDX_TOOL)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _run(*cmd, cwd=ROOT):
    return subprocess.run(list(cmd), cwd=cwd, capture_output=True, text=True)


def _need(module):
    if importlib.util.find_spec(module) is None:
        pytest.fail(f"{module} is not installed; `pip install '.[test]'` installs the pinned version")


# ---- licence lines ------------------------------------------------------------------------------


def test_every_source_file_has_the_spdx_line():
    bad = _spdx().missing(ROOT)
    assert not bad, f"{len(bad)} source files lack the SPDX line (run `python tools/spdx.py --fix`):\n" + "\n".join(
        str(p.relative_to(ROOT)) for p in bad
    )


def test_spdx_fix_adds_the_line_once_after_shebang_and_encoding(tmp_path):
    for d in ("src", "core"):
        (tmp_path / d).mkdir()
    script = tmp_path / "src" / "script.py"
    script.write_text('#!/usr/bin/env python3\n# -*- coding: utf-8 -*-\n"""Doc."""\nx = 1\n')
    plain = tmp_path / "src" / "plain.py"
    plain.write_text('"""Doc."""\n')
    c_file = tmp_path / "core" / "a.c"
    c_file.write_text("/* a.c: nothing */\nint a;\n")
    tagged = tmp_path / "src" / "tagged.py"
    tagged.write_text("# SPDX-License-Identifier: Apache-2.0\nx = 1\n")
    late = tmp_path / "src" / "late.py"  # the line below the docstring does not count
    late.write_text('"""Doc."""\n# SPDX-License-Identifier: Apache-2.0\n')
    tool = _spdx()
    assert tool.missing(tmp_path) == sorted([script, plain, c_file, late])
    assert _run(sys.executable, str(SPDX_TOOL), "--root", str(tmp_path)).returncode == 1
    r = _run(sys.executable, str(SPDX_TOOL), "--root", str(tmp_path), "--fix")
    assert r.returncode == 0 and "4 files given" in r.stdout, r.stdout + r.stderr
    assert tool.missing(tmp_path) == []
    assert script.read_text() == (
        '#!/usr/bin/env python3\n# -*- coding: utf-8 -*-\n# SPDX-License-Identifier: Apache-2.0\n"""Doc."""\nx = 1\n'
    )
    assert c_file.read_text() == "/* SPDX-License-Identifier: Apache-2.0 */\n/* a.c: nothing */\nint a;\n"
    assert tagged.read_text() == "# SPDX-License-Identifier: Apache-2.0\nx = 1\n"
    before = {p: p.read_text() for p in tool.source_files(tmp_path)}
    _run(sys.executable, str(SPDX_TOOL), "--root", str(tmp_path), "--fix")
    assert {p: p.read_text() for p in tool.source_files(tmp_path)} == before  # idempotent


# ---- Python: ruff and mypy ----------------------------------------------------------------------


def test_ruff_check():
    _need("ruff")
    r = _run(sys.executable, "-m", "ruff", "check", "--no-fix", "--output-format", "concise", ".")
    assert r.returncode == 0, r.stdout + r.stderr


def test_ruff_catches_what_it_is_configured_for(tmp_path):
    _need("ruff")
    bad = tmp_path / "bad.py"
    bad.write_text('"""Doc."""\nimport os\nimport sys\n\n\ndef f(x):\n    """Doc."""\n    y = 1\n    return x\n')
    r = _run(
        sys.executable,
        "-m",
        "ruff",
        "check",
        "--no-fix",
        "--config",
        str(ROOT / "pyproject.toml"),
        "--output-format",
        "concise",
        str(bad),
    )
    found = set(re.findall(r"\b([A-Z]+[0-9]+)\b", r.stdout))
    assert {"F401", "F841"} <= found, r.stdout + r.stderr  # unused import and variable


def test_ruff_format():
    _need("ruff")
    r = _run(sys.executable, "-m", "ruff", "format", "--check", ".")
    assert r.returncode == 0, "files the formatter would change (run `ruff format .`):\n" + r.stdout + r.stderr


def test_mypy_on_the_typed_modules():
    _need("mypy")
    r = _run(sys.executable, "-m", "mypy")  # the files and the strictness are in [tool.mypy]
    assert r.returncode == 0, r.stdout + r.stderr


def test_mypy_refuses_an_untyped_function_in_a_typed_module(tmp_path):
    _need("mypy")
    pkg = tmp_path / "damperlab"
    (pkg / "templates").mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "templates" / "__init__.py").write_text("def f(x):\n    return x\n")
    r = _run(
        sys.executable,
        "-m",
        "mypy",
        "--config-file",
        str(ROOT / "pyproject.toml"),
        "--no-incremental",
        str(pkg / "templates" / "__init__.py"),
        cwd=tmp_path,
    )
    assert r.returncode == 1 and "no-untyped-def" in r.stdout, r.stdout + r.stderr


# ---- C: clang-format ----------------------------------------------------------------------------


def _c_files():
    return sorted(p for d in C_FOLDERS for p in (ROOT / d).rglob("*") if p.suffix in (".c", ".h"))


@pytest.mark.skipif(
    shutil.which("clang-format") is None,
    reason="clang-format not installed (Debian: apt-get install clang-format; .ci/run installs it)",
)
def test_clang_format():
    files = _c_files()
    assert files
    r = _run("clang-format", "--dry-run", "-Werror", "--style=file", *map(str, files))
    assert r.returncode == 0, (
        "C lines clang-format would change (run `clang-format -i` on core/ and fmu/):\n" + r.stderr[:20000]
    )


# ---- the repository stands alone ----------------------------------------------------------------

# files outside the repository and tracker history that no committed text may name; written
# in pieces so that this file does not match itself (run-time reads of ../shared/data are fine)
_OUTSIDE = re.compile(
    "|".join(
        [
            "shared" + "/design",
            "PHYSICS" + r"\.md",
            "FMI" + r"\.md",
            "ARCHITECTURE" + r"\.md",
            "STYLE" + r"\.md",
            r"\b[Ii]" + r"ssue [0-9]",
            r"\bs" + r"ession [0-9]",
        ]
    )
)
_STANDALONE = ("src", "core", "fmu", "docs", "tests", "benchmarks", "examples", "README.md")
_SKIP = {"build", "__pycache__", ".venv", "venv", "_skbuild", "dist"}


def _text_files():
    for name in _STANDALONE:
        top = ROOT / name
        for p in [top] if top.is_file() else sorted(top.rglob("*")):
            if p.is_file() and not _SKIP.intersection(p.relative_to(ROOT).parts):
                data = p.read_bytes()
                if b"\0" not in data[:8192]:  # text, not a binary data file
                    yield p, data.decode("utf-8", errors="replace")


def test_no_file_names_outside_notes_or_tracker_history():
    hits = []
    for p, text in _text_files():
        for i, line in enumerate(text.splitlines(), 1):
            m = _OUTSIDE.search(line)
            if m:
                hits.append(f"{p.relative_to(ROOT)}:{i}: {m.group(0)!r}")
    assert not hits, "the repository must stand alone; these lines name outside notes:\n" + "\n".join(hits)


def test_outside_pattern_matches_what_it_must_and_not_shared_data():
    must = [
        "see ../shared/" + "design/x",
        "PHYSICS" + ".md",
        "FMI" + ".md",
        "ARCHITECTURE" + ".md",
        "STYLE" + ".md",
        "I" + "ssue 12",
        "i" + "ssue 3",
        "s" + "ession 4",
    ]
    for text in must:
        assert _OUTSIDE.search(text), text
    for text in ["../shared/data/dyno/run1.csv", "tissue 3", "sessions", "FMI 2.0 standard"]:
        assert not _OUTSIDE.search(text), text
