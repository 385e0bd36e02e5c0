# SPDX-License-Identifier: Apache-2.0
"""The design-space sweep: its designs, its rows against direct dyno runs, Dask against serial, its files.

Expected values are invariants or an independent path: the factorial is
itertools.product of the lists, every stratum of a Latin hypercube holds one
design, a design's row equals a ``dyno.run`` of the same definition loaded
with the same ``--set`` strings (the same deterministic integrator on the same
input, so equal to the last bit), and a LocalCluster gives what the serial run
gives.
"""

import itertools
import json
import math
import re
import shlex
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from damperlab import Damper, cli, dyno, sweep
from damperlab.outputs import MARKER

REPO = Path(__file__).resolve().parents[1]
MANUAL = REPO / "docs" / "user-manual.md"
FAST = dict(settle_cycles=1, cycles=1, samples_per_cycle=60)
FAST_FLAGS = ["--settle-cycles", "1", "--cycles", "1", "--samples-per-cycle", "60"]
TINY = """\
[program]
name = "tiny"

[[runs]]
kind = "sine"
amplitude_mm = 10.0
frequency_hz = 2.0

[[runs]]
kind = "sine"
amplitude_mm = 5.0
frequency_hz = 8.0
"""


@pytest.fixture
def tiny(tmp_path):
    p = tmp_path / "tiny.toml"
    p.write_text(TINY)
    return p


def run_cli(capsys, *argv):
    rc = cli.main([str(a) for a in argv])
    out = capsys.readouterr()
    return rc, out.out, out.err


def _same(a, b):
    """Equal to the last bit, NaN equal to NaN (an energy balance without dissipation)."""
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    return type(a) is type(b) and a == b


def _read_table(path):
    path = Path(path)
    if path.suffix == ".parquet":
        return pd.read_parquet(path)
    # pandas 3 reads floats round-trip by default (and deprecates the flag); pandas 2 needs it
    kw = {"float_precision": "round_trip"} if int(pd.__version__.split(".")[0]) < 3 else {}
    return pd.read_csv(path, **kw)


# ------------------------------------------------------------------ designs
def test_factorial_count_and_settings():
    vary = sweep.parse_vary(["gas.preload_bar_gauge=3,6,9", "oil.temperature_degC=20,80", "K1=1.0,1.1"])
    assert vary == {"gas.preload_bar_gauge": [3, 6, 9], "oil.temperature_degC": [20, 80], "K1": [1.0, 1.1]}
    got = sweep.designs(vary)
    assert len(got) == 3 * 2 * 2
    want = list(itertools.product([3, 6, 9], [20, 80], [1.0, 1.1]))  # the last key fastest
    assert [tuple(s.values()) for s in got] == want
    assert all(list(s) == list(vary) for s in got)


@pytest.mark.parametrize("n, seed", [(1, 0), (7, 0), (50, 3)])
def test_latin_hypercube_puts_one_design_in_every_stratum(n, seed):
    vary = {"gas.preload_bar_gauge": [3.0, 9.0, 5.0], "K1": [1.2, 0.8], "oil.temperature_degC": [20.0, 20.0]}
    got = sweep.designs(vary, lhs=n, seed=seed)
    assert len(got) == n
    for k in ("gas.preload_bar_gauge", "K1"):
        lo, hi = min(vary[k]), max(vary[k])
        v = np.array([s[k] for s in got])
        assert np.all((v >= lo) & (v <= hi))
        strata = np.floor((v - lo) / (hi - lo) * n).astype(int)
        assert sorted(strata) == list(range(n))  # the invariant of a Latin hypercube
    assert all(s["oil.temperature_degC"] == 20.0 for s in got)  # min == max: a constant
    assert sweep.designs(vary, lhs=n, seed=seed) == got  # seeded
    if n > 1:
        assert sweep.designs(vary, lhs=n, seed=seed + 1) != got


# ------------------------------------------------------------------ rows against direct dyno runs
def test_every_row_equals_a_direct_dyno_run(capsys, tmp_path, tiny):
    keys = ["gas.preload_bar_gauge", "valves.piston_rebound.stack.shims[0].thickness_mm"]
    rc, out, err = run_cli(
        capsys,
        "sweep",
        "damper_a",
        "--vary",
        f"{keys[0]}=4,8",
        "--vary",
        f"{keys[1]}=0.15,0.25",
        "--program",
        tiny,
        "--scheduler",
        "serial",
        *FAST_FLAGS,
        "--out",
        tmp_path / "sw",
        "--json",
    )
    assert rc == 0, err
    js = json.loads(out)
    assert js["n_designs"] == 4 and len(js["designs"]) == 4
    assert js["table_format"] == ("parquet" if sweep.parquet_available() else "csv")
    table = _read_table(js["table"])
    assert list(table["design"]) == [0, 1, 2, 3]
    checked = 0
    for i, d in enumerate(js["designs"]):
        s = d["settings"]
        assert [table[k][i] for k in keys] == [s[k] for k in keys]
        # the independent path: the definition as `dyno --set KEY=VALUE` loads it
        direct = dyno.run(Damper.load("damper_a", [f"{k}={s[k]}" for k in keys]), tiny, progress=False, **FAST)
        assert [r["name"] for r in d["summary"]["runs"]] == [r.name for r in direct.runs]
        for r, jr in zip(direct.runs, d["summary"]["runs"]):
            for key, want in r.summary.items():
                if key in ("wall_time_s", "name", "kind", "position"):
                    continue
                if isinstance(want, dict):
                    for sub, w in want.items():
                        assert _same(float(table[f"{r.name}.{key}.{sub}"][i]), w), (i, r.name, key, sub)
                        checked += 1
                    continue
                col = table[f"{r.name}.{key}"][i]
                got = col.item() if hasattr(col, "item") else col
                assert _same(type(want)(got), want), (i, r.name, key)
                assert jr[key] == want or (isinstance(want, float) and math.isnan(want))
                checked += 1
        assert d["summary"]["fvc"]["force_N"] == direct.fvc.force_N.tolist()
        assert table["program.peak_force_rebound_N"][i] == max(r.summary["peak_force_rebound_N"] for r in direct.runs)
        assert table["program.dissipated_J"][i] == math.fsum(r.summary["dissipated_J"] for r in direct.runs)
    assert checked >= 4 * 2 * 15
    # the designs differ where the varied values act (a sweep of copies would pass the rest)
    assert len(set(table["program.peak_force_rebound_N"])) == 4


def test_csv_table_when_pyarrow_is_absent(monkeypatch, tmp_path, tiny):
    monkeypatch.setattr(sweep, "parquet_available", lambda: False)
    res = sweep.run_sweep(
        "damper_a", {"gas.preload_bar_gauge": [4.0, 8.0]}, tiny, scheduler="serial", out_dir=tmp_path / "o", **FAST
    )
    assert res.table_format == "csv" and res.table.name == "sweep.csv"
    back = _read_table(res.table)
    want = res.dataframe()
    assert list(back.columns) == list(want.columns)
    for c in want.columns:
        assert np.array_equal(back[c].to_numpy(), want[c].to_numpy(), equal_nan=want[c].dtype.kind == "f"), c


# ------------------------------------------------------------------ errors before any work
@pytest.mark.parametrize(
    "vary, flag_key",
    [
        ("valves.piston_rebound.stack.shimz[0].thickness_mm=0.1,0.2", "valves.piston_rebound.stack.shimz[0]"),
        ("gas.preload_bar=4,8", "gas.preload_bar"),
        ("gas.preload_bar_gauge=4,-8", "gas.preload_bar_gauge"),
        ("gas.preload_bar_gauge", "gas.preload_bar_gauge"),
    ],
)
def test_bad_key_or_value_stops_before_any_run(capsys, tmp_path, monkeypatch, vary, flag_key):
    def no_run(*a, **k):
        raise AssertionError("a design ran")

    monkeypatch.setattr(sweep, "run_design", no_run)
    out = tmp_path / "sw"
    rc, stdout, err = run_cli(capsys, "sweep", "damper_a", "--vary", vary, "--scheduler", "serial", "--out", out)
    assert rc == 2 and stdout == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("damperlab: error: --vary "), err
    assert flag_key in lines[0]
    assert not out.exists()


def test_lhs_needs_numbers(capsys, tmp_path):
    rc, _, err = run_cli(
        capsys, "sweep", "damper_a", "--vary", "solver.method=bdf,rodas4", "--lhs", "4", "--out", tmp_path / "o"
    )
    assert rc == 2 and "--vary solver.method" in err and "numbers" in err


def test_progress_bar_counts_every_design(monkeypatch, tiny):
    totals, steps = [], []

    class Bar:
        def update(self, n=1):
            steps.append(n)

        def __enter__(self):
            return self

        def __exit__(self, *exc):
            return False

    def bar(total, desc, unit="it", enabled=True):
        totals.append((total, unit, enabled))
        return Bar()

    monkeypatch.setattr(sweep, "progress_bar", bar)
    sweep.run_sweep("damper_a", {"gas.preload_bar_gauge": [4.0, 6.0, 8.0]}, tiny, scheduler="serial", **FAST)
    assert totals == [(3, "design", True)] and sum(steps) == 3


# ------------------------------------------------------------------ Dask
@pytest.mark.parametrize("n", [0, 1, 2, 5, 16, 17, 200])
@pytest.mark.parametrize("workers, per", [(1, 8), (2, 8), (2, 1), (3, 4)])
def test_batches_cover_every_design_once_in_order(n, workers, per):
    parts = sweep.batches(n, workers, per)
    # invariants: every design exactly once, in order; min(n, workers x per) batches
    # (one empty batch for no design); sizes differ by at most one
    assert [i for b in parts for i in b] == list(range(n))
    assert len(parts) == max(1, min(n, workers * per))
    sizes = [len(b) for b in parts]
    assert max(sizes) - min(sizes) <= 1


def test_local_cluster_gives_the_serial_result_bit_for_bit(monkeypatch, tiny):
    pytest.importorskip("dask.distributed")
    # five designs on two workers, one task each: batches of three and two designs, so each
    # design's results must come back to its own row from batches that finish in either
    # order (a row's settings come from the design list, its numbers from the task)
    monkeypatch.setattr(sweep, "TASKS_PER_WORKER", 1)
    vary = {"gas.preload_bar_gauge": [4.0, 5.0, 6.0, 7.0, 8.0]}
    serial = sweep.run_sweep("damper_a", vary, tiny, scheduler="serial", progress=False, **FAST)
    dask = sweep.run_sweep("damper_a", vary, tiny, scheduler=None, n_workers=2, progress=False, **FAST)
    assert dask.scheduler == "dask LocalCluster (2 worker processes)"
    assert len(serial.rows) == len(dask.rows) == 5
    for a, b in zip(serial.rows, dask.rows):
        assert list(a) == list(b)
        assert all(_same(a[k], b[k]) for k in a), [k for k in a if not _same(a[k], b[k])]
    for a, b in zip(serial.summaries, dask.summaries):
        assert a["fvc"] == b["fvc"]
        for ra, rb in zip(a["runs"], b["runs"]):
            assert {k: v for k, v in ra.items() if k != "wall_time_s"} == {
                k: v for k, v in rb.items() if k != "wall_time_s"
            }


# ------------------------------------------------------------------ the output folder
def test_output_folder_marker_rerun_stale_and_foreign_files(monkeypatch, tmp_path, tiny, capsys):
    out = tmp_path / "sw"
    kw = dict(scheduler="serial", progress=False, **FAST)
    monkeypatch.setattr(sweep, "parquet_available", lambda: True)
    pytest.importorskip("pyarrow")
    res = sweep.run_sweep("damper_a", {"gas.preload_bar_gauge": [4.0, 8.0]}, tiny, out_dir=out, **kw)
    files = {"sweep.parquet", "sweep.json", "fv_families.png", "report.html"}
    assert json.loads((out / MARKER).read_text())["files"] == dict.fromkeys(sorted(files), "sweep")
    assert sorted(p.name for p in out.iterdir()) == sorted(files | {MARKER})
    assert json.loads((out / "sweep.json").read_text())["table"] == str(out / "sweep.parquet") == str(res.table)
    html = (out / "report.html").read_text()
    assert "data:image/png;base64" in html and "gas.preload_bar_gauge" in html
    # a rerun replaces the sweep's files and drops the stale one (Parquet -> CSV)
    monkeypatch.setattr(sweep, "parquet_available", lambda: False)
    sweep.run_sweep("damper_a", {"gas.preload_bar_gauge": [5.0]}, tiny, out_dir=out, plots=False, **kw)
    files2 = {"sweep.csv", "sweep.json", "report.html"}
    assert sorted(p.name for p in out.iterdir()) == sorted(files2 | {MARKER})
    assert len(_read_table(out / "sweep.csv")) == 1
    # a file damperlab did not write: refused before any run, kept with --force
    (out / "notes.txt").write_text("mine")

    def no_run(*a, **k):
        raise AssertionError("a design ran")

    monkeypatch.setattr(sweep, "run_design", no_run)
    rc, _, err = run_cli(
        capsys, "sweep", "damper_a", "--vary", "gas.preload_bar_gauge=4", "--program", tiny, "--scheduler", "serial",
        "--out", out,
    )  # fmt: skip
    assert rc == 2 and "notes.txt" in err and "--force" in err
    monkeypatch.undo()
    monkeypatch.setattr(sweep, "parquet_available", lambda: False)
    rc, _, err = run_cli(
        capsys, "sweep", "damper_a", "--vary", "gas.preload_bar_gauge=4", "--program", tiny, "--scheduler", "serial",
        *FAST_FLAGS, "--no-plots", "--out", out, "--force",
    )  # fmt: skip
    assert rc == 0, err
    assert (out / "notes.txt").read_text() == "mine"
    assert "notes.txt" not in json.loads((out / MARKER).read_text())["files"]


# ------------------------------------------------------------------ the manual's example
def _manual_blocks():
    fence = re.compile(r"^```([^\n]*)\n(.*?)^```", re.S | re.M)
    return [(m.group(1).strip(), m.group(2)) for m in fence.finditer(MANUAL.read_text())]


def test_manual_sweep_example_runs_as_written(tmp_path):
    lines = [ln for info, body in _manual_blocks() if info == "shell sweep" for ln in body.strip().splitlines()]
    assert lines, "the manual has no `shell sweep` block"
    outs = {}
    for line in lines:
        argv = shlex.split(line)
        assert argv[:2] == ["damperlab", "sweep"]
        r = subprocess.run(
            [sys.executable, "-m", "damperlab.cli", *argv[1:]], cwd=tmp_path, capture_output=True, text=True
        )
        assert r.returncode == 0, f"{line}\n{r.stderr}"
        outs[line] = json.loads(r.stdout)
    fact = next(v for k, v in outs.items() if "--lhs" not in k)
    lhs = next(v for k, v in outs.items() if "--lhs" in k)
    # what the manual says of them
    assert fact["n_designs"] == 4 and fact["method"] == "factorial"
    assert [d["settings"]["gas.preload_bar_gauge"] for d in fact["designs"]] == [4, 4, 8, 8]
    assert lhs["n_designs"] == 8 and lhs["scheduler"] == "serial (in-process)"
    for js in (fact, lhs):
        assert (tmp_path / js["table"]).is_file() and (tmp_path / js["report"]).is_file()
    text = MANUAL.read_text()
    # the numbers the manual quotes: the largest rebound peak of designs 0..3, from the table
    t = _read_table(tmp_path / fact["table"])
    peaks = [round(v) for v in t["program.peak_force_rebound_N"]]
    m = re.search(
        r"rebound peak from (\d+) N to (\d+) N at 4 bar, and 8 bar of gas preload\s+lowers both by (\d+) N", text
    )
    assert m, "the manual's quoted numbers moved"
    assert peaks[:2] == [int(m.group(1)), int(m.group(2))]
    assert peaks[0] - peaks[2] == peaks[1] - peaks[3] == int(m.group(3))
    # the Python example: damper_a's first rebound shim is 0.15 mm, so its two designs are designs 0 and 2
    code = next(body for info, body in _manual_blocks() if info == "python sweep")
    scope: dict = {}
    exec(compile(code, "user-manual.md", "exec"), scope)
    got = scope["table"]["program.peak_force_rebound_N"].tolist()
    assert got == [t["program.peak_force_rebound_N"][0], t["program.peak_force_rebound_N"][2]]
