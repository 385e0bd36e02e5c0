# SPDX-License-Identifier: Apache-2.0
"""The command line: the documented contract (JSON keys, files written, help)."""

import json
from pathlib import Path

import numpy as np
import pytest

from damperlab import cli


def run_cli(capsys, *argv):
    rc = cli.main(list(argv))
    out = capsys.readouterr()
    return rc, out.out, out.err


def test_help_has_examples(capsys):
    for sub in ("simulate", "dyno", "stack", "compare", "road"):
        with pytest.raises(SystemExit):
            cli.main([sub, "--help"])
        out = capsys.readouterr().out
        assert "example:" in out and f"damperlab {sub}" in out


def test_simulate_json(capsys, tmp_path):
    rc, out, _ = run_cli(
        capsys,
        "simulate",
        "damper_a",
        "--sine",
        "15@6",
        "--cycles",
        "2",
        "--out",
        str(tmp_path / "r.csv"),
        "--plot",
        str(tmp_path / "r.png"),
        "--json",
    )
    assert rc == 0
    s = json.loads(out)
    for k in (
        "peak_force_rebound_N",
        "peak_force_compression_N",
        "peak_velocity_m_s",
        "gas_force_N",
        "min_pressure_bar",
        "cavitation",
        "oil_mass_drift_rel",
        "energy_balance_rel_error",
        "wall_time_s",
    ):
        assert k in s
    # closed form: peak velocity of a sine is 2 pi f A
    assert s["peak_velocity_m_s"] == pytest.approx(2 * np.pi * 6 * 0.015, rel=1e-3)
    assert (tmp_path / "r.csv").is_file() and (tmp_path / "r.png").is_file()


def test_simulate_offset(capsys):
    rc, out, _ = run_cli(
        capsys, "simulate", "damper_a", "--sine", "15@6", "--offset-mm", "40", "--cycles", "1", "--json"
    )
    assert rc == 0 and json.loads(out)["offset_mm"] == 40.0
    rc, _, err = run_cli(capsys, "simulate", "damper_a", "--sine", "45@6", "--offset-mm", "60", "--json")
    assert rc == 2 and "leaves the stroke" in err


def test_dyno_json_and_files(capsys, tmp_path):
    out_dir = tmp_path / "dyno"
    rc, out, err = run_cli(capsys, "dyno", "damper_b", "--out", str(out_dir), "--json")
    assert rc == 0
    s = json.loads(out)
    assert len(s["runs"]) == 16  # thesis table 1
    for r in s["runs"]:
        for k in (
            "name",
            "amplitude_mm",
            "frequency_hz",
            "offset_mm",
            "peak_force_rebound_N",
            "peak_force_compression_N",
            "peak_velocity_m_s",
            "csv",
        ):
            assert k in r
        assert Path(r["csv"]).is_file()
    assert Path(s["report"]).is_file() and (out_dir / "summary.json").is_file()
    assert (out_dir / "peak_curve.png").is_file()
    assert "16/16" not in err and "run/s" not in err  # no progress bar when stderr is not a terminal
    assert s["command_time_s"] >= s["wall_time_s"] > 0  # the whole command vs the runs alone
    # an FVC from the dyno folder
    rc, out, _ = run_cli(
        capsys, "fvc", "build", "--from-dyno", str(out_dir), "--out", str(tmp_path / "f.csv"), "--json"
    )
    assert rc == 0 and Path(json.loads(out)["fvc"]).is_file()


def test_compare_model_against_its_own_run(capsys, tmp_path):
    # invariant: a model driven by its own recorded output reproduces it (pre-roll settles it)
    csv = tmp_path / "own.csv"
    assert run_cli(capsys, "simulate", "damper_b", "--sine", "15@6", "--cycles", "3", "--out", str(csv))[0] == 0
    rc, out, _ = run_cli(capsys, "compare", "damper_b", "--measured", str(csv), "--json")
    assert rc == 0
    s = json.loads(out)
    peak = 1500.0  # order of the 15 mm @ 6 Hz peak force of damper B (dyno table)
    assert s["physical"]["rmse_N"] < 0.01 * peak
    assert set(s["physical"]) == {"mae_N", "rmse_N", "radial_sd"}


def test_stack_json(capsys):
    rc, out, _ = run_cli(
        capsys,
        "stack",
        str(Path(__file__).parents[1] / "dampers" / "damper_a.toml"),
        "--valve",
        "piston_compression",
        "--dp-bar",
        "0.5,1,2,5",
        "--json",
    )
    assert rc == 0
    s = json.loads(out)
    for k in ("dp_bar", "lift_mm", "breakpoints_bar", "max_stress_MPa", "warnings"):
        assert k in s
    # the stop disc clips the lift at max_lift_mm = 0.45 (damper_a.toml)
    assert max(s["lift_mm"]) == pytest.approx(0.45, abs=1e-9)


def test_bad_definition_is_a_clean_error(capsys, tmp_path):
    p = tmp_path / "bad.toml"
    p.write_text("[damper]\nname = 'x'\n")
    rc, _, err = run_cli(capsys, "simulate", str(p), "--sine", "15@6")
    assert rc == 2 and "bad.toml" in err and "missing required key" in err


def test_compare_and_fvc_on_a_real_dyno_run(capsys, tmp_path):
    # the real TTX25 runs read without options (PROVENANCE.md); skip when the shared data is absent
    from _paths import ttx_run

    run = ttx_run("t1_1_1_18_18_s5_n10_50psi.csv")
    if run is None:
        pytest.skip("shared TTX25 dyno data not found")
    fvc = tmp_path / "fvc.csv"
    rc, _, err = run_cli(capsys, "fvc", "build", "--measured", str(run), "--out", str(fvc))
    assert rc == 0 and fvc.is_file() and "flip" in err  # the reader flips this file's force sign
    ttx = Path(__file__).resolve().parents[1] / "dampers" / "ttx25_generic.toml"
    rc, out, _ = run_cli(
        capsys, "compare", str(ttx), "--measured", str(run), "--fvc", str(fvc), "--out", str(tmp_path / "cmp"), "--json"
    )
    assert rc == 0
    s = json.loads(out)
    for model in ("physical", "fvc"):
        assert set(s[model]) == {"mae_N", "rmse_N", "radial_sd"}
        assert np.isfinite(s[model]["rmse_N"])
    assert (tmp_path / "cmp" / "loops.png").is_file()
