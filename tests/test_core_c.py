# SPDX-License-Identifier: Apache-2.0
"""The C core alone: build core/tests/test_core.c and diff its output against the
committed answer core/tests/test_core.out, numbers to 1e-5 relative (the answer is
printed to 6 significant digits; other compilers may differ in the last one)."""

import re
import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
NUM = re.compile(r"^[-+]?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?$")


@pytest.mark.skipif(shutil.which("cc") is None, reason="no C compiler")
def test_core_answer_file(tmp_path):
    exe = tmp_path / "test_core"
    src = sorted(str(p) for p in (ROOT / "core" / "src").glob("*.c"))
    subprocess.run(
        [
            "cc",
            "-O2",
            "-std=c99",
            "-Wall",
            "-Werror",
            f"-I{ROOT / 'core' / 'include'}",
            str(ROOT / "core" / "tests" / "test_core.c"),
            *src,
            "-lm",
            "-o",
            str(exe),
        ],
        check=True,
    )
    got = subprocess.run([str(exe)], check=True, capture_output=True, text=True).stdout.split()
    want = (ROOT / "core" / "tests" / "test_core.out").read_text().split()
    assert len(got) == len(want)
    for g, w in zip(got, want):
        if NUM.match(w):
            assert float(g) == pytest.approx(float(w), rel=1e-5, abs=1e-9), (g, w)
        else:
            assert g == w
