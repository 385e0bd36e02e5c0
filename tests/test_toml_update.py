# SPDX-License-Identifier: Apache-2.0
"""calibrated.toml keeps the source file's comments (the provenance of its numbers).

Expected values: every comment line of the source appears in the written
file, and the file reads back to exactly the calibrated data (tomllib).
"""

import tomllib
from pathlib import Path

from damperlab.calibrate import write_definition
from damperlab.definition import Definition
from damperlab.io.toml import toml_update

REPO = Path(__file__).resolve().parents[1]


def _comments(text):
    return [ln.split("#", 1)[1].strip() for ln in text.splitlines() if "#" in ln and ln.split("#", 1)[1].strip()]


def test_toml_update_keeps_comments_and_writes_values():
    src = "# where from\n[a]  # table\nx = 1.5  # measured\ny = 2\nold = 1\n[[a.s]]\nt = 0.1 # shim\n"
    data = {"a": {"x": 2.25, "y": 2, "s": [{"t": 0.2}], "z": "new"}}
    out = toml_update(src, data, "calibrated")
    assert tomllib.loads(out) == data
    for c in ("where from", "table", "measured", "shim"):
        assert c in _comments(out)
    assert out.startswith("# calibrated\n")


def test_calibrated_definition_keeps_the_source_comments(tmp_path):
    src = REPO / "dampers" / "damper_b.toml"
    text = src.read_text()
    assert len(_comments(text)) >= 10
    d = Definition.load(src, ["K1=1.234", "leakage.gap_mm=0.031"])
    out = write_definition(d, tmp_path / "calibrated.toml")
    written = out.read_text()
    missing = [c for c in _comments(text) if c not in _comments(written)]
    assert missing == []
    back = Definition.load(out)
    assert back.data["valves"]["piston_rebound"]["area_gain"] == 1.234
    assert back.data["leakage"]["gap_mm"] == 0.031
    assert tomllib.loads(written) == d.data
