# SPDX-License-Identifier: Apache-2.0
"""The user manual's dyno-program, frequency-response, variant and export examples run as written.

Every fenced block tagged ``toml file=NAME`` is written to NAME and every block
tagged ``shell tested`` is run line by line (``damperlab`` -> this Python's
``-m damperlab.cli``) in one folder, in the manual's order.  Then the outputs
are checked through independent readers, and the numbers the manual quotes
against the run.
"""

import configparser
import json
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest
from scipy.io import loadmat

MANUAL = Path(__file__).resolve().parents[1] / "docs" / "user-manual.md"
FENCE = re.compile(r"^```([^\n]*)\n(.*?)^```", re.S | re.M)


def _blocks():
    return [(m.group(1).strip(), m.group(2)) for m in FENCE.finditer(MANUAL.read_text())]


@pytest.fixture(scope="module")
def ran(tmp_path_factory):
    cwd = tmp_path_factory.mktemp("manual")
    outs = {}
    for info, body in _blocks():
        if info.startswith("toml file="):
            (cwd / info.split("=", 1)[1]).write_text(body)
        elif info == "shell tested":
            for line in body.strip().splitlines():
                argv = shlex.split(line)
                assert argv[0] == "damperlab"
                r = subprocess.run(
                    [sys.executable, "-m", "damperlab.cli", *argv[1:]], cwd=cwd, capture_output=True, text=True
                )
                assert r.returncode == 0, f"{line}\n{r.stderr}"
                outs[line] = r.stdout
    return cwd, outs


def test_manual_has_the_examples():
    tags = [i for i, _ in _blocks()]
    assert "toml file=my_program.toml" in tags and tags.count("shell tested") >= 5


def test_own_program_example(ran):
    cwd, outs = ran
    js = json.loads(next(v for k, v in outs.items() if "my_program.toml" in k))
    names = [r["name"] for r in js["runs"]]
    # the names the manual quotes
    assert "run03_tri20mm@50mm_s" in names and "run02_10mm@0.7958Hz_off-10mm_80degC" in names
    assert js["program"] == "my low-speed program" and len(names) == 7
    tri = js["runs"][2]
    assert tri["plateau_force_rebound_N"] > 0 > tri["plateau_force_compression_N"]
    assert js["runs"][1]["temperature_degC"] == 80.0


def test_frequency_response_example_numbers(ran):
    cwd, outs = ran
    js = json.loads(next(v for k, v in outs.items() if "frequency_response" in k))
    fr = js["frequency_response"][0]
    la = fr["model"]["loss_angle_deg"]
    # the manual: "from 65 degrees at 0.5 Hz to 83 degrees at 14 Hz" (measured 64.7 and 83.0)
    assert fr["frequency_hz"][0] == pytest.approx(0.5) and la[0] == pytest.approx(65, abs=0.5)
    k = la.index(max(la))
    assert max(la) == pytest.approx(83, abs=0.5) and fr["frequency_hz"][k] == pytest.approx(14.24, abs=0.01)
    assert fr["fvc"]["loss_angle_deg"] == pytest.approx([90.0] * len(la), abs=1e-6)
    assert (cwd / "dyno_fr" / "frequency_response.png").is_file()


def test_report_example_names_the_command(ran):
    # the manual quotes the report's last section for the frequency-response example
    cwd, _ = ran
    import damperlab

    text = (cwd / "dyno_fr" / "report.html").read_text()
    quoted = re.search(r"^Made by damperlab <version> with the command\n(damperlab [^\n]+)$", MANUAL.read_text(), re.M)
    assert f"Made by damperlab {damperlab.__version__} with the command" in text
    assert f"<pre><code>{quoted.group(1)}</code></pre>" in text
    assert str(cwd) not in text and "<nav class='toc'>" in text


def test_variants_example(ran):
    cwd, outs = ran
    js = json.loads(next(v for k, v in outs.items() if "damper_a damper_b" in k))
    assert [v["damper"] for v in js["variants"]] == ["Damper A", "Damper B"]
    assert (cwd / "variants" / "report.html").is_file()
    assert (cwd / "variants" / "v2_Damper_B_run01_10mm@0.07958Hz.csv").is_file()  # the name quoted
    assert (cwd / "variants" / "variants_peak_curve.png").is_file()


def test_export_examples_read_back(ran):
    cwd, _ = ran
    from damperlab.fvc import FVC

    fv = FVC.from_csv(cwd / "fvc_hot.csv")
    cp = configparser.ConfigParser(allow_no_value=True, comment_prefixes=("$",), delimiters=("=",), interpolation=None)
    cp.optionxform = str
    cp.read(cwd / "damper_a_hot.dpr")
    rows = [[float(x) for x in k.split()] for k in list(cp["CURVE"])[1:]]
    assert [r[0] for r in rows] == pytest.approx(fv.velocity_mm_s.tolist(), rel=1e-9)
    assert [r[1] for r in rows] == pytest.approx(fv.force_N.tolist(), rel=1e-9)
    m = loadmat(cwd / "damper_a_hot.mat")
    assert m["force_table_N"].ravel() == pytest.approx(fv.force_N, rel=1e-12)
    assert "ENDTABLE" in (cwd / "damper_a_hot.par").read_text().splitlines()


def test_output_folder_example(ran):
    cwd, outs = ran
    js = json.loads(outs["damperlab compare damper_b --measured run_b.csv --out compare_b --json"])
    assert js["figures"] == [str(Path("compare_b") / "loops.png"), str(Path("compare_b") / "time.png")]
    marker = json.loads((cwd / "compare_b" / ".damperlab-out.json").read_text())["files"]
    # the rerun replaced the first run's files: the marker lists them once, as compare's
    assert marker == {
        "compare.json": "compare",
        "loops.png": "compare",
        "time.png": "compare",
        "report.html": "compare",
    }
    assert sorted(p.name for p in (cwd / "compare_b").iterdir()) == sorted([".damperlab-out.json", *marker])
