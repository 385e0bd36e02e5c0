# SPDX-License-Identifier: Apache-2.0
"""Nothing lost: atomic writes, the output marker, refusing folders and files damperlab did not write."""

import json

import pytest

from damperlab import cli, outputs
from damperlab.outputs import MARKER, OutputError, OutputFolder, output_file

FAST = ["--sine", "5@1", "--cycles", "1", "--settle-cycles", "1", "--samples-per-cycle", "40"]


def run_cli(capsys, *argv):
    rc = cli.main(list(argv))
    out = capsys.readouterr()
    return rc, out.out, out.err


def test_folder_second_run_replaces_and_drops_stale_files(tmp_path):
    out = tmp_path / "o"
    with OutputFolder(out, "dyno") as of:
        (of.stage / "run01.csv").write_text("a")
        (of.stage / "run02.csv").write_text("b")
    with OutputFolder(out, "dyno") as of:
        (of.stage / "run01.csv").write_text("c")
    assert sorted(p.name for p in out.iterdir()) == sorted([MARKER, "run01.csv"])
    assert (out / "run01.csv").read_text() == "c"
    assert json.loads((out / MARKER).read_text())["files"] == {"run01.csv": "dyno"}


def test_folder_with_foreign_files_is_refused_and_force_keeps_them(tmp_path):
    out = tmp_path / "o"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    with pytest.raises(OutputError, match="notes.txt.*--force"):
        OutputFolder(out, "dyno")
    with OutputFolder(out, "dyno", force=True) as of:
        (of.stage / "run01.csv").write_text("a")
    with OutputFolder(out, "dyno", force=True) as of:
        (of.stage / "run02.csv").write_text("b")
    assert (out / "notes.txt").read_text() == "mine"
    assert not (out / "run01.csv").exists() and (out / "run02.csv").is_file()


def test_other_commands_files_are_kept(tmp_path):
    with output_file(tmp_path / "loop.csv", "simulate") as tmp:
        tmp.write_text("s")
    with OutputFolder(tmp_path, "dyno") as of:
        (of.stage / "run01.csv").write_text("d")
    with OutputFolder(tmp_path, "dyno") as of:
        (of.stage / "run02.csv").write_text("d")
    assert (tmp_path / "loop.csv").read_text() == "s"


def test_failed_write_leaves_the_old_file(tmp_path):
    target = tmp_path / "r.csv"
    with output_file(target, "simulate") as tmp:
        tmp.write_text("old")
    with pytest.raises(RuntimeError):
        with output_file(target, "simulate") as tmp:
            tmp.write_text("half")
            raise RuntimeError("interrupted")
    assert target.read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted([MARKER, "r.csv"])


def test_existing_foreign_file_is_refused_unless_force(tmp_path):
    target = tmp_path / "r.csv"
    target.write_text("user data")
    with pytest.raises(OutputError, match="not written by damperlab"):
        outputs.check_file(target, "simulate")
    with output_file(target, "simulate", force=True) as tmp:
        tmp.write_text("new")
    assert target.read_text() == "new"


def test_simulate_out_does_not_overwrite_a_foreign_file(capsys, tmp_path):
    target = tmp_path / "r.csv"
    target.write_text("user data")
    rc, _, err = run_cli(capsys, "simulate", "damper_a", *FAST, "--out", str(target))
    assert rc == 2 and "not written by damperlab" in err and str(target) in err
    assert target.read_text() == "user data"
    rc, _, _ = run_cli(capsys, "simulate", "damper_a", *FAST, "--out", str(target))
    assert rc == 2
    rc, _, _ = run_cli(capsys, "simulate", "damper_a", *FAST, "--out", str(target), "--force")
    assert rc == 0 and target.read_text().startswith("time_s")
    rc, _, _ = run_cli(capsys, "simulate", "damper_a", *FAST, "--out", str(target))  # now ours: replaced
    assert rc == 0


def test_export_fmu_does_not_overwrite_a_foreign_file(capsys, tmp_path):
    target = tmp_path / "d.fmu"
    target.write_text("user data")
    rc, _, err = run_cli(capsys, "export-fmu", "damper_a", "--out", str(target))
    assert rc == 2 and "not written by damperlab" in err
    assert target.read_text() == "user data"


def test_dyno_runs_twice_into_one_folder(capsys, tmp_path):
    """The README's main command, run twice; a stale run file of the first run is removed."""
    out = tmp_path / "dyno_b"
    argv = [
        "dyno",
        "damper_b",
        "--out",
        str(out),
        "--cycles",
        "1",
        "--settle-cycles",
        "1",
        "--samples-per-cycle",
        "40",
        "--no-plots",
    ]
    assert run_cli(capsys, *argv)[0] == 0
    first = sorted(p.name for p in out.iterdir())
    marker = json.loads((out / MARKER).read_text())["files"]
    (out / "run99_stale.csv").write_bytes((out / first[-1]).read_bytes() if first[-1].endswith(".csv") else b"x")
    marker["run99_stale.csv"] = "dyno"  # as if an earlier program had written it
    (out / MARKER).write_text(json.dumps({"format": 1, "files": marker}))
    assert run_cli(capsys, *argv)[0] == 0
    assert sorted(p.name for p in out.iterdir()) == first
    rc, _, err = run_cli(capsys, "fvc", "build", "--from-dyno", str(out), "--out", str(tmp_path / "f.csv"))
    assert rc == 0, err


def test_dyno_refuses_a_foreign_folder_before_running(capsys, tmp_path):
    out = tmp_path / "d"
    out.mkdir()
    (out / "thesis.pdf").write_text("x")
    rc, _, err = run_cli(capsys, "dyno", "damper_a", "--out", str(out))
    assert rc == 2 and "thesis.pdf" in err and "--force" in err
    assert sorted(p.name for p in out.iterdir()) == ["thesis.pdf"]
