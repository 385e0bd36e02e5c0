# SPDX-License-Identifier: Apache-2.0
"""Tests of campaigns and damperlab.calibrate.validate: the campaign reader, the
repeatability floor (closed form), a synthetic campaign with known values (two
preloads, two settings) through the API and the CLI, bad input, and the real
TTX25 runs (slow; skip without ../shared).

Why the physical model must beat the FVC on the held-out other-preload run
(closed-form reasons):

1. Any FVC is a single-valued function f(v).  Where the measured loop has two
   branches F+ and F- at the same velocity (friction, oil and gas
   compressibility make the F-v loop open), (f - F+)^2 + (f - F-)^2 >=
   (F+ - F-)^2 / 2, so the FVC's RMSE is at least the RMS of half the branch
   split.  The physical model with the true values has the noise sd.
2. The FVC from the 6 bar run knows the 12 bar run only through the constant
   gas-force change; the compliance of the entrained gas falls with pressure
   (alpha ~ 1/p), so the loop at 12 bar is narrower than at 6 bar, which the
   physical model predicts and the FVC cannot.
"""

import json
import math
from pathlib import Path

import numpy as np
import pytest

from _paths import ttx_runs
from damperlab import Damper, cli, dyno
from damperlab import calibrate as cal
from damperlab.calibrate import FitOptions, ReadOptions, Run
from damperlab.errors import DamperlabError, DefinitionError
from damperlab.fvc import read_campaign

PSI = 0.0689476  # bar per psi (NIST)

# Ground truth: damper B (dampers/damper_b.toml) with the rebound valve gain,
# the seal friction and the rig's load-cell zero moved; the fit starts from the
# file's nominal values (1.0, 25 N) and from a rod 10 % thinner than the truth.
TRUTH = {"valves.piston_rebound.area_gain": 1.25, "friction.coulomb_N": 40.0, "geometry.rod_diameter_mm": 12.5}
START = {"geometry.rod_diameter_mm": 11.25}
OFFSET_N = 15.0
PRELOADS = (6.0, 12.0)
# the "adjuster": the rebound valve's bleed channel area (mm^2), two positions
SETTINGS = (9.0, 5.0)
SET_KEY = "valves.piston_rebound.channel_area_mm2"
PARAMS = ("valves.piston_rebound.area_gain", "friction.coulomb_N")


@pytest.fixture(scope="module")
def campaign(tmp_path_factory):
    """Four runs (two preloads x two settings) of the known damper, noise 0.3 % of range."""
    out = tmp_path_factory.mktemp("campaign")
    spec = dyno.RunSpec(11, 45.0, 3.0)  # thesis table 1, run 11: 45 mm at 3 Hz
    lines = ["[campaign]", 'damper = "damper_b"', ""]
    for i, (p, a) in enumerate([(p, a) for a in SETTINGS for p in PRELOADS]):
        truth = Damper.load("damper_b", {**TRUTH, "gas.preload_bar_gauge": p, SET_KEY: a})
        f = cal.synthetic_runs(
            truth,
            [spec],
            out,
            300.0,
            cycles=4,
            settle_cycles=2,
            noise_force_rel=0.003,
            offset_N=OFFSET_N,
            seed=10 + i,
            prefix=f"p{p:g}_a{a:g}_",
        )[0]
        lines += [
            "[[runs]]",
            f'file = "{f.name}"',
            "[runs.set]",
            f'"gas.preload_bar_gauge" = {p}',
            f'"{SET_KEY}" = {a}',
            "",
        ]
    path = out / "campaign.toml"
    path.write_text("\n".join(lines))
    return path


FIT = FitOptions(params=PARAMS, fit_offset=True, fit_delay=False, scheduler="serial")


@pytest.fixture(scope="module")
def held_out(campaign):
    # train on three runs, predict the 12 bar run of the first setting, which the
    # campaign also lists: it must be removed from training
    f12 = [
        r
        for r in read_campaign(campaign)["runs"]
        if r["set"]["gas.preload_bar_gauge"] == 12.0 and r["set"][SET_KEY] == SETTINGS[0]
    ][0]
    return cal.validate(
        campaign,
        holdout=[(f12["file"], {"gas.preload_bar_gauge": 12.0, SET_KEY: SETTINGS[0]})],
        overrides=START,
        fit=FIT,
        out_dir=campaign.parent / "val",
    )


def test_holdout_removed_from_training_and_rod_fitted(held_out):
    (r,) = held_out["runs"]
    assert r["removed_from_training"] and len(r["training"]) == 3
    # two preloads in the training runs: the rod diameter is fitted, and said so
    assert "geometry.rod_diameter_mm" in r["parameters"] and "2 gas preloads" in r["rod"]


def test_fit_recovers_truth_within_intervals(campaign):
    c = cal.Calibration("damper_b", START, read=ReadOptions(), fit=FIT)
    items = read_campaign(campaign)["runs"]
    res = c.prepare(items).fit()
    rows = []
    for k, v in {**TRUTH, "offset_N": OFFSET_N}.items():
        iv = res.intervals[k]
        rows.append(f"{k}: fit {iv['value']:.5g} true {v:g} [{iv['low']:.5g}, {iv['high']:.5g}]")
    print("\n".join(rows))
    # measured: K 1.2493 [1.2454, 1.2532], coulomb 39.12 [38.24, 39.998] N, rod 12.501
    # [12.44, 12.561] mm, offset 14.77 [12.33, 17.20] N (BDF in-process default; RODAS4 gave
    # coulomb 39.20 [38.33, 40.09]).  Four 95 % intervals hold the truth together only about
    # 81 % of the time, so each is checked at the Bonferroni level 1 - 0.05/4 (z = 2.498
    # instead of 1.96): a joint 95 % check of the four recoveries.
    widen = 2.498 / 1.96
    for k, v in {**TRUTH, "offset_N": OFFSET_N}.items():
        iv = res.intervals[k]
        mid, half = 0.5 * (iv["low"] + iv["high"]), 0.5 * (iv["high"] - iv["low"]) * widen
        assert mid - half <= v <= mid + half, rows


def test_physical_beats_fvc_on_other_preload(held_out):
    (r,) = held_out["runs"]
    p, f, fl = r["physical"], r["fvc"], r["floor"]
    print(
        f"physical RMSE {p['rmse_N']:.2f} N rSD {p['radial_sd']:.5f}; FVC RMSE {f['rmse_N']:.2f} N "
        f"rSD {f['radial_sd']:.5f}; floor RMSE {fl['rmse_N']:.2f} N rSD {fl['radial_sd']:.5f}"
    )
    assert f is not None and "training run(s)" in r["fvc_source"]
    # measured: physical 9.83 N / 0.00211, FVC 26.93 N / 0.00335, floor 11.26 N / 0.00192
    assert p["rmse_N"] < f["rmse_N"] and p["radial_sd"] < f["radial_sd"]
    # the physical model with recovered values is near the noise: within 2x the floor
    # (measured 0.87 x; the floor holds the noise and the cycle-to-cycle drift)
    assert p["rmse_N"] < 2.0 * fl["rmse_N"]


def test_outputs_written(held_out, campaign):
    o = campaign.parent / "val"
    js = json.loads((o / "validation.json").read_text())
    assert set(js["runs"][0]) >= {"file", "settings", "physical", "fvc", "floor", "fvc_source"}
    assert (o / "validation.csv").read_text().count("\n") == 2
    assert (o / "report.html").is_file() and list(o.glob("holdout_*.png"))


def test_leave_one_setting_out_has_no_fvc(campaign, tmp_path):
    res = cal.validate(campaign, mode="setting", overrides=START, fit=FIT, bands=False)
    assert len(res["runs"]) == 4
    for r in res["runs"]:
        # the held-out setting is in no training run: no FVC, and the reason
        assert r["fvc"] is None and "no training run has the setting" in r["fvc_source"]
        assert math.isfinite(r["physical"]["rmse_N"])


def test_cli_validate_json(campaign, tmp_path, capsys):
    runs = read_campaign(campaign)["runs"]
    rc = cli.main(
        [
            "validate",
            str(campaign),
            "--params",
            ",".join(PARAMS),
            "--fit-offset",
            "--no-delay",
            "--scheduler",
            "serial",
            "--set",
            "geometry.rod_diameter_mm=11.25",
            "--no-bands",
            "--no-report",
            "--holdout",
            runs[1]["file"],
            "--holdout-set",
            "gas.preload_bar_gauge=12.0",
            "--holdout-set",
            f"{SET_KEY}={SETTINGS[0]}",
            "--out",
            str(tmp_path),
            "--json",
        ]
    )
    assert rc == 0
    js = json.loads(capsys.readouterr().out)
    assert js["runs"][0]["settings"] == {"gas.preload_bar_gauge": 12.0, SET_KEY: SETTINGS[0]}


def test_cli_run_set_needs_a_run_before_it(capsys):
    with pytest.raises(SystemExit):
        cli.main(["calibrate", "damper_b", "--run-set", "gas.preload_bar_gauge=3", "--measured", "x.csv", "--out", "o"])
    assert "--run-set" in capsys.readouterr().err


def _renamed_force_copy(src: Path, dst: Path) -> Path:
    """``src`` with its force column named ``Load`` and negated (exact: -(-F) == F)."""
    header, *rows = src.read_text().splitlines()
    names = header.split(",")
    k = [i for i, n in enumerate(names) if n.lower().startswith("force")]
    assert len(k) == 1, names
    names[k[0]] = "Load"
    out = [",".join(names)]
    for row in rows:
        cells = row.split(",")
        cells[k[0]] = repr(-float(cells[k[0]]))
        out.append(",".join(cells))
    dst.write_text("\n".join(out) + "\n")
    return dst


def test_run_columns_apply_to_one_run(campaign, tmp_path):
    """A run's own column mapping reads a file whose force column has another name and sign.

    Expected: the same run as the original file, bit for bit; without the mapping the copy
    has no force column, which is an error."""
    item = read_campaign(campaign)["runs"][1]
    copy = _renamed_force_copy(Path(item["file"]), tmp_path / "renamed.csv")
    read = ReadOptions()
    orig = cal._as_runs([(item["file"], {})], read)[0]
    mapped = cal._as_runs([(str(copy), {}, "force_N=-Load")], read)[0]
    assert np.array_equal(mapped.F, orig.F) and np.array_equal(mapped.x, orig.x)
    with pytest.raises(DamperlabError):
        cal._as_runs([(str(copy), {})], read)
    # a holdout with its own mapping predicts exactly as a plain copy of the original (both
    # copies are outside the campaign: the same four training runs)
    plain = tmp_path / "plain.csv"
    plain.write_bytes(Path(item["file"]).read_bytes())
    fit = FitOptions(params=PARAMS, fit_offset=True, fit_delay=False, scheduler="serial", max_nfev=1)
    st = dict(item["set"])
    a = cal.validate(campaign, holdout=[(str(plain), st)], overrides=START, fit=fit, bands=False)["runs"][0]
    b = cal.validate(campaign, holdout=[(str(copy), st, "force_N=-Load")], overrides=START, fit=fit, bands=False)
    b = b["runs"][0]
    assert len(b["training"]) == 4 and not b["removed_from_training"]
    assert b["physical"] == a["physical"] and b["fvc"] == a["fvc"]


def test_cli_run_columns_follow_their_run():
    ns = cli.build_parser().parse_args(
        [
            "calibrate",
            "damper_b",
            "--measured",
            "a.csv",
            "--run-set",
            "gas.preload_bar_gauge=3",
            "--run-columns",
            "force_N=-Load",
            "--measured",
            "b.csv",
            "--holdout",
            "c.csv",
            "--holdout-columns",
            "displacement_mm=Pos",
            "--out",
            "o",
        ]
    )
    assert ns.measured_runs == [("a.csv", {"gas.preload_bar_gauge": 3}, "force_N=-Load"), ("b.csv", {}, None)]
    assert ns.holdout_runs == [("c.csv", {}, "displacement_mm=Pos")]


def test_cli_run_columns_need_their_run_once(capsys):
    with pytest.raises(SystemExit):
        cli.main(["calibrate", "damper_b", "--run-columns", "force_N=-Load", "--measured", "x.csv", "--out", "o"])
    assert "--run-columns" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        cli.main(
            ["calibrate", "damper_b", "--measured", "x.csv", "--run-columns", "force_N=F", "--run-columns", "force_N=G"]
            + ["--out", "o"]
        )
    assert "has its columns already" in capsys.readouterr().err


# ---------------------------------------------------------------- reader and floor


def test_campaign_pattern(tmp_path):
    for n in ("t1_1_1_18_18_s5_n10_50psi.csv", "t1_3_3_24_24_s5_n10_100psi.csv"):
        (tmp_path / n).write_text("")
    c = tmp_path / "c.toml"
    c.write_text(
        '[campaign]\ndamper = "damper_b"\nglob = "t*.csv"\n'
        '[campaign.pattern]\nregex = "t(?P<trial>\\\\d+)_(?P<hsc>\\\\d+)_(?P<hsr>\\\\d+)_(?P<lsc>\\\\d+)_'
        '(?P<lsr>\\\\d+)_s(?P<speed>\\\\d+)_n(?P<n>\\\\d+)_(?P<psi>\\\\d+)psi"\n'
        '[campaign.pattern.fields.psi]\nkey = "gas.preload_bar_gauge"\nscale = 0.0689476\n'
        '[campaign.pattern.fields.lsc]\nkey = "adjusters.lsc_clicks"\noffset = 25\ndirection = -1\n'
        "[campaign.pattern.fields.hsc]\nsetting = true\n"
    )
    runs = read_campaign(c)["runs"]
    assert [r["name"] for r in runs] == ["t1_1_1_18_18_s5_n10_50psi", "t1_3_3_24_24_s5_n10_100psi"]
    # 50 psi gauge = 3.44738 bar (1 psi = 0.0689476 bar); clicks counted from the other end: 25 - 18
    assert runs[0]["set"]["gas.preload_bar_gauge"] == pytest.approx(50 * PSI, rel=1e-12)
    assert runs[0]["set"]["adjusters.lsc_clicks"] == 7
    assert runs[0]["meta"]["trial"] == "1" and runs[0]["meta"]["hsc"] == "1"
    assert runs[0]["setting"] == {"adjusters.lsc_clicks": 7, "meta.hsc": "1"}
    assert runs[1]["setting"] == {"adjusters.lsc_clicks": 1, "meta.hsc": "3"}


def test_campaign_bad_pattern_names_key(tmp_path):
    c = tmp_path / "c.toml"
    c.write_text(
        '[campaign]\ndamper = "damper_b"\n[campaign.pattern]\nregex = "x(?P<a>\\\\d+)"\n'
        '[campaign.pattern.fields.b]\nkey = "gas.preload_bar_gauge"\n[[runs]]\nfile = "x1.csv"\n'
    )
    with pytest.raises(DefinitionError, match="campaign.pattern.fields.b"):
        read_campaign(c)


def test_campaign_data_dir_override(tmp_path):
    (tmp_path / "d").mkdir()
    c = tmp_path / "c.toml"
    c.write_text('[campaign]\ndamper = "damper_b"\ndata_dir = "nowhere"\n[[runs]]\nfile = "a.csv"\n')
    with pytest.raises(DefinitionError, match="campaign.data_dir"):
        read_campaign(c)
    assert read_campaign(c, data_dir=tmp_path / "d")["runs"][0]["file"] == str(tmp_path / "d" / "a.csv")


def test_validate_rejects_a_definition():
    with pytest.raises(DamperlabError, match="not a campaign"):
        cal.validate(Path(__file__).resolve().parents[1] / "dampers" / "damper_b.toml")


def test_repeatability_floor_closed_form():
    # a periodic force plus white noise of sd s: the residual about the mean of n
    # cycles has RMS s sqrt((n - 1) / n) (the mean contains each cycle)
    rng = np.random.default_rng(3)
    n, m, s = 40, 200, 2.0
    t = np.arange(n * m + 1) / m
    x = 0.02 * np.sin(2 * np.pi * t)
    F = 300 * np.cos(2 * np.pi * t) + 50 * np.sin(6 * np.pi * t) + rng.normal(0, s, t.size)
    r = Run("p", t, x, 2 * np.pi * 0.02 * np.cos(2 * np.pi * t), F, slice(0, t.size))
    fl = cal.repeatability_floor(r)
    expect = s * math.sqrt((n - 1) / n)
    # 8000 samples: the sample RMS has a relative sd of 1/sqrt(2 N) = 0.8 %; measured
    # 1.992 N against 1.975 N (+0.9 %)
    assert fl["rmse_N"] == pytest.approx(expect, rel=0.03)
    assert fl["n_cycles"] == n


# ---------------------------------------------------------------- real TTX25 data (slow)


@pytest.mark.slow
def test_real_campaign_reads_all_runs(tmp_path):
    runs = ttx_runs()
    if not runs:
        pytest.skip("shared TTX25 dyno data not found (../shared/data/dyno/ohlins_ttx25)")
    c = tmp_path / "c.toml"
    c.write_text(
        f'[campaign]\ndamper = "ttx25_generic"\ndata_dir = "{runs[0].parent}"\nglob = "*.csv"\n'
        '[campaign.pattern]\nregex = "_(?P<hsc>\\\\d)_(?P<hsr>\\\\d)_(?P<lsc>\\\\d+)_(?P<lsr>\\\\d+)_.*_(?P<psi>\\\\d+)psi"\n'
        '[campaign.pattern.fields.psi]\nkey = "gas.preload_bar_gauge"\nscale = 0.0689476\n'
        "[campaign.pattern.fields.hsc]\nsetting = true\n[campaign.pattern.fields.lsc]\nsetting = true\n"
    )
    got = read_campaign(c)["runs"]
    assert len(got) == 6
    # PROVENANCE.md: three runs at HS 1/1 LS 18/18
    assert sum(r["setting"] == {"meta.hsc": "1", "meta.lsc": "18"} for r in got) == 3


def test_per_run_offsets(campaign):
    # one load-cell zero per run (nuisance="run"): every run was written with the
    # same 15 N zero, so each run's own offset interval must hold it (measured 15.09
    # [11.89, 18.28] N and 15.27 [10.92, 19.62] N)
    items = read_campaign(campaign)["runs"][:2]
    fit = FitOptions(params=PARAMS, fit_offset=True, fit_delay=False, nuisance="run", scheduler="serial")
    res = cal.Calibration("damper_b", START, fit=fit).prepare(items).fit()
    assert isinstance(res.offset_N, dict) and len(res.offset_N) == 2
    for name in res.offset_N:
        iv = res.intervals[f"offset_N[{name}]"]
        print(f"{name}: {iv['value']:.3f} [{iv['low']:.3f}, {iv['high']:.3f}]")
        assert iv["low"] <= OFFSET_N <= iv["high"]
