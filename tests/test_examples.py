# SPDX-License-Identifier: Apache-2.0
"""The scripts in examples/ run and give what their docstrings promise."""

import importlib.util
import shutil
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def load(name):
    spec = importlib.util.spec_from_file_location(name, EXAMPLES / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_dyno_example(tmp_path, capsys):
    res = load("dyno_damper_b").main(str(tmp_path / "dyno_b"))
    assert len(res.runs) == 16 and Path(res.report).is_file()  # thesis table 1
    assert "run03_8mm@30Hz" in capsys.readouterr().out


@pytest.mark.skipif(shutil.which("cc") is None, reason="no C compiler to build the FMU")
def test_fmu_example(tmp_path):
    pytest.importorskip("fmpy")
    err = load("fmu_in_fmpy").main(str(tmp_path / "a.fmu"))
    # closed-form bound, as in tests/test_fmu.py: FMPy holds x and v over each 1 ms step
    # at 6 Hz, an input error of a few % of the peak velocity; 2 % of the peak force covers it
    assert err < 0.02


def test_stack_example(tmp_path, capsys):
    load("stack_design").main(str(tmp_path / "s.png"))
    out = capsys.readouterr().out
    assert (tmp_path / "s.png").is_file() and out.count("breakpoints") == 3


@pytest.mark.skipif(shutil.which("cc") is None, reason="no C compiler to build the FMU")
def test_fmi3_intermediate_update_example(tmp_path):
    pytest.importorskip("fmpy")
    err = load("fmi3_intermediate_update").main(str(tmp_path / "a3.fmu"))
    held, sampled = err["inputs held over each step"], err["inputs sampled by intermediate update"]
    # against the in-process model: sampling keeps the 30 Hz loop within the issue's
    # 0.5 % CS bound; holding v over 1 ms misplaces v by up to A w^2 h (18 % of the
    # peak velocity at 30 Hz), so it cannot
    assert sampled < 0.005 < held
