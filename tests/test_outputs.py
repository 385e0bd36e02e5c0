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


# ---------------------------------------------------------------- every command that writes a folder
def _inputs(capsys, folder):
    """Two model runs of damper B as measured CSVs (time, displacement, force) in ``folder``."""
    folder.mkdir()
    runs = []
    for name, sine in (("a.csv", "15@6"), ("b.csv", "25@3")):
        p = folder / name
        assert run_cli(capsys, "simulate", "damper_b", "--sine", sine, "--cycles", "3", "--out", str(p))[0] == 0
        runs.append(p)
    return runs


def _folder_rules(capsys, tmp_path, command, argv_for):
    """Check the three rules of damperlab.outputs on one command's output folder.

    A rerun replaces the command's files and drops its stale ones (another command's file
    stays); a folder with a file damperlab did not write is refused before the command
    runs, and with --force written beside that file, which is kept."""
    out = tmp_path / f"{command}_out"
    rc, _, err = run_cli(capsys, *argv_for(out))
    assert rc == 0, err
    files = json.loads((out / MARKER).read_text())["files"]
    assert files and set(files.values()) == {command}
    assert sorted(p.name for p in out.iterdir()) == sorted([MARKER, *files])
    (out / "run_stale.png").write_text("old")
    (out / "loop.csv").write_text("simulate's")
    (out / MARKER).write_text(
        json.dumps({"format": 1, "files": {**files, "run_stale.png": command, "loop.csv": "simulate"}})
    )
    rc, _, err = run_cli(capsys, *argv_for(out))
    assert rc == 0, err
    assert not (out / "run_stale.png").exists() and (out / "loop.csv").read_text() == "simulate's"
    assert json.loads((out / MARKER).read_text())["files"] == {**files, "loop.csv": "simulate"}
    foreign = tmp_path / f"{command}_foreign"
    foreign.mkdir()
    (foreign / "notes.txt").write_text("mine")
    rc, _, err = run_cli(capsys, *argv_for(foreign))
    assert rc == 2 and "notes.txt" in err and "--force" in err
    assert sorted(p.name for p in foreign.iterdir()) == ["notes.txt"]  # refused before it ran
    rc, _, err = run_cli(capsys, *argv_for(foreign), "--force")
    assert rc == 0, err
    assert (foreign / "notes.txt").read_text() == "mine"
    assert json.loads((foreign / MARKER).read_text())["files"] == files
    return files


def test_compare_out_folder(capsys, tmp_path):
    a, _ = _inputs(capsys, tmp_path / "in")
    files = _folder_rules(
        capsys, tmp_path, "compare", lambda o: ["compare", "damper_b", "--measured", str(a), "--out", str(o)]
    )
    assert set(files) == {"compare.json", "loops.png", "time.png", "report.html"}


def test_road_out_folder(capsys, tmp_path):
    a, _ = _inputs(capsys, tmp_path / "in")
    files = _folder_rules(capsys, tmp_path, "road", lambda o: ["road", "damper_b", "--input", str(a), "--out", str(o)])
    assert set(files) == {"road.csv", "force.png"}


def test_calibrate_out_folder(capsys, tmp_path):
    a, _ = _inputs(capsys, tmp_path / "in")
    argv = ["calibrate", "damper_b", "--measured", str(a), "--params", "K1", "--scheduler", "serial"]
    files = _folder_rules(capsys, tmp_path, "calibrate", lambda o: [*argv, "--max-nfev", "3", "--out", str(o)])
    assert {"calibrated.toml", "calibration.json", "report.html"} <= set(files)
    js = json.loads((tmp_path / "calibrate_out" / "calibration.json").read_text())
    assert js["calibrated_file"] == str(tmp_path / "calibrate_out" / "calibrated.toml")  # the final path, not the stage


def test_validate_out_folder(capsys, tmp_path):
    a, b = _inputs(capsys, tmp_path / "in")
    camp = tmp_path / "in" / "campaign.toml"
    camp.write_text(f'[campaign]\ndamper = "damper_b"\n\n[[runs]]\nfile = "{a.name}"\n\n[[runs]]\nfile = "{b.name}"\n')
    argv = ["validate", str(camp), "--params", "K1", "--scheduler", "serial", "--max-nfev", "3", "--no-bands"]
    files = _folder_rules(capsys, tmp_path, "validate", lambda o: [*argv, "--out", str(o)])
    assert {"validation.json", "validation.csv", "report.html"} <= set(files)
    js = json.loads((tmp_path / "validate_out" / "validation.json").read_text())
    assert js["report"] == str(tmp_path / "validate_out" / "report.html")


def test_rig_out_folder(capsys, tmp_path):
    argv = ["rig", "passenger_car", "--damper", "damper_a", "--coupling", "fmu", "--compare", "native"]
    argv += ["--input", "sine:10@1.5", "--duration-s", "0.5"]
    files = _folder_rules(capsys, tmp_path, "rig", lambda o: [*argv, "--out", str(o)])
    assert {"report.html", "summary.json"} <= set(files)
    assert any(n.endswith(".fmu") for n in files)  # the exported FMU, kept beside the report
