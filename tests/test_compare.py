# SPDX-License-Identifier: Apache-2.0
"""Tests of damperlab.compare and of the fair FVC baseline through the command line."""

import json
from pathlib import Path

import numpy as np
import pytest

from _paths import ttx_run
from damperlab import Damper, cli, compare, fvc
from damperlab.calibrate import prepare_run
from damperlab.io.measured import read_measurement, write_run_csv

TTX = str(Path(__file__).resolve().parents[1] / "dampers" / "ttx25_generic.toml")
P50, P150 = 3.447, 10.342  # bar gauge: 50 and 150 psi (PROVENANCE.md of the TTX runs)


def run_cli(capsys, *argv):
    rc = cli.main(list(argv))
    out = capsys.readouterr()
    return rc, out.out, out.err


def slider_crank(tmp_path, r_mm=18.65, l_mm=60.0, f=1.06, cycles=3, fs=300.0, name="sc.csv"):
    """A slider-crank displacement (closed form), the TTX rig's 37.3 mm stroke (PROVENANCE.md):
    x = r cos(wt) + sqrt(l^2 - r^2 sin^2(wt)) - l, which is not a sine (its 2nd harmonic is
    r^2 / (4 l) = 1.45 mm here), written as a measured file with a made-up force."""
    t = np.arange(int(cycles * fs / f) + 1) / fs
    w = 2 * np.pi * f * t
    x = r_mm * np.cos(w) + np.sqrt(l_mm**2 - (r_mm * np.sin(w)) ** 2) - l_mm
    F = 800.0 * np.gradient(x, t) * 1e-3
    p = tmp_path / name
    np.savetxt(
        p,
        np.column_stack([t, x, F]),
        delimiter=",",
        header="Time (s),Displacement (mm),Force (N)",
        comments="",
        fmt="%.12g",
    )
    return p, t, x * 1e-3


def test_the_model_is_driven_by_the_measured_slider_crank_displacement(tmp_path):
    # the drive is the measured displacement, sample for sample, centred on mid-stroke: a sine
    # fitted to the stroke would differ by the crank's 2nd harmonic (1.45 mm, closed form)
    p, t, x = slider_crank(tmp_path)
    m = read_measurement(p)
    F, res = compare.drive(Damper.load("damper_b"), m)
    n0 = res.x.size - m.x.size  # the pre-roll cycle comes first
    assert np.array_equal(res.x[n0:], compare.model_input(m))
    assert np.array_equal(compare.model_input(m), m.x_drive - 0.5 * (m.x.max() + m.x.min()))
    # the drive is the measured displacement through the velocity's own (cubic-exact) filter:
    # on this noise-free crank it is the measured one to 2e-7 m (measured 5.8e-8 m)
    assert np.max(np.abs(m.x_drive - m.x)) < 2e-7
    xs = (
        0.5
        * np.ptp(m.x)
        * np.cos(
            2 * np.pi * 1.06 * (m.t - m.t[0])
            + np.angle(np.sum(compare.model_input(m) * np.exp(-2j * np.pi * 1.06 * (m.t - m.t[0]))))
        )
    )
    assert np.max(np.abs(compare.model_input(m) - xs)) > 1e-3  # it is not a sine
    # calibrate drives the same way: its scored samples are the measured ones
    run = prepare_run(m, settle_cycles=0)
    assert np.array_equal(run.x[-m.x.size :], compare.model_input(m))


def test_the_pre_roll_joins_the_record_with_the_records_own_step(tmp_path):
    # a crank at 1.0537 Hz sampled at 300 Hz has 284.71 samples a cycle, so the copied first
    # cycle's next sample and the record's first sit 0.29 of a sample apart in phase.  The
    # copy's end is blended into the record (compare.preroll): the step into the record is
    # the crank's own (closed form, x(t0) - x(t0 - dt); measured 0.47 um off, against 123 um
    # joined as copied), and the model's first recorded force is its periodic one, the force
    # one period later (measured 0.22 N off on damper B, against 57.6 N joined as copied)
    f, r_mm, l_mm = 1.0537, 18.65, 60.0
    p, t, _ = slider_crank(tmp_path, r_mm=r_mm, l_mm=l_mm, f=f)
    m = read_measurement(p)
    F, res = compare.drive(Damper.load("damper_b"), m)
    n0 = res.x.size - m.x.size

    def crank(tt):
        w = 2 * np.pi * f * tt
        return (r_mm * np.cos(w) + np.sqrt(l_mm**2 - (r_mm * np.sin(w)) ** 2) - l_mm) * 1e-3

    dt = m.t[1] - m.t[0]
    step = crank(m.t[0]) - crank(m.t[0] - dt)
    assert abs((res.x[n0] - res.x[n0 - 1]) - step) < 2e-6, (res.x[n0] - res.x[n0 - 1], step)
    assert abs(F[0] - np.interp(m.t[0] + 1.0 / f, m.t, F)) < 1.0


def test_the_drive_is_the_displacement_the_velocity_belongs_to(tmp_path):
    # sensor noise on the displacement (white, 50 um RMS, seeded) reaches the model only as
    # far as the velocity's filter passes it: the drive is the displacement smoothed by the
    # same Savitzky-Golay window, whose white-noise gain is the square root of its centre
    # tap (closed form: the filter is a projection, sum h_k^2 = h_0); measured 0.414 against
    # 0.415 for the 13-sample cubic window of the 30 Hz default at 300 Hz
    from scipy.signal import savgol_coeffs

    p, t, x = slider_crank(tmp_path)
    d = np.loadtxt(p, delimiter=",", skiprows=1)
    d[:, 1] += np.random.default_rng(3).normal(0.0, 0.05, len(d))
    q = tmp_path / "noisy.csv"
    np.savetxt(q, d, delimiter=",", header="Time (s),Displacement (mm),Force (N)", comments="", fmt="%.12g")
    m = read_measurement(q)
    clean = np.interp(m.t, t, x)
    w = m.meta["filter"]["window"]
    gain = np.sqrt(savgol_coeffs(w, 3)[w // 2])
    ratio = np.std(m.x_drive - clean) / np.std(m.x - clean)
    assert ratio == pytest.approx(gain, rel=0.1)


def test_compare_says_which_gas_force_it_added(capsys, tmp_path):
    # a model's own run at 50 psi, its FVC built with the gas force removed at 50 psi, and
    # compared at 150 psi: compare adds the 150 psi gas force and says so
    d = Damper.load(TTX, [f"gas.preload_bar_gauge={P50}"])
    from damperlab import signals

    s = signals.sine(15, 1.5, cycles=3, samples_per_cycle=300)
    csv = write_run_csv(tmp_path / "own.csv", s.t[300:], s.x[300:], s.v[300:], d.simulate(s.t, s.x, s.v).F[300:])
    rc, out, _ = run_cli(
        capsys,
        "fvc",
        "build",
        "--measured",
        str(csv),
        "--damper",
        TTX,
        "--set",
        f"gas.preload_bar_gauge={P50}",
        "--out",
        str(tmp_path / "f.csv"),
        "--json",
    )
    b = json.loads(out)
    assert rc == 0 and b["gas_removed"][0]["gas_force_N"] == d.gas_force(0.0)
    assert b["gas_force_source"].startswith("model gas_force()")
    rc, out, _ = run_cli(
        capsys,
        "compare",
        TTX,
        "--set",
        f"gas.preload_bar_gauge={P150}",
        "--measured",
        str(csv),
        "--fvc",
        str(tmp_path / "f.csv"),
        "--json",
    )
    c = json.loads(out)
    g150 = Damper.load(TTX, [f"gas.preload_bar_gauge={P150}"]).gas_force(0.0)
    assert rc == 0 and c["fvc_gas_force_N"] == g150
    assert "at this run's preload" in c["fvc_gas_force_source"]
    assert c["fvc_table_gas_force_removed"] == [f"{d.gas_force(0.0)!r} (run own)"]


def test_campaign_removes_each_runs_gas_force(capsys, tmp_path):
    # two runs of the model at 50 and 150 psi in a campaign TOML: each run's gas force at its
    # own preload is removed (the model's gas_force(), the source compare adds back)
    from damperlab import signals

    runs = []
    for i, (p, (A, f)) in enumerate(zip((P50, P150), ((15, 1.5), (10, 3.0)))):
        d = Damper.load(TTX, [f"gas.preload_bar_gauge={p}"])
        s = signals.sine(A, f, cycles=3, samples_per_cycle=300)
        runs.append(
            (
                write_run_csv(
                    tmp_path / f"r{i}.csv", s.t[300:], s.x[300:], s.v[300:], d.simulate(s.t, s.x, s.v).F[300:]
                ),
                p,
                d.gas_force(0.0),
            )
        )
    camp = tmp_path / "campaign.toml"
    camp.write_text(
        f'[campaign]\ndamper = "{TTX}"\n'
        + "".join(f'[[runs]]\nfile = "{r.name}"\n[runs.set]\n"gas.preload_bar_gauge" = {p}\n' for r, p, _ in runs)
    )
    rc, out, _ = run_cli(capsys, "fvc", "build", "--damper", str(camp), "--out", str(tmp_path / "f.csv"), "--json")
    assert rc == 0
    s = json.loads(out)
    assert [r["gas_force_N"] for r in s["gas_removed"]] == [g for _, _, g in runs]
    assert runs[0][2] - runs[1][2] > 30  # 6.9 bar more on the rod: tens of N apart
    head = (tmp_path / "f.csv").read_text()
    assert head.count("# gas_force_removed_N = ") == 2
    bad = tmp_path / "bad.toml"
    bad.write_text('[campaign]\ndamper = "x"\n')
    rc, _, err = run_cli(capsys, "fvc", "build", "--damper", str(bad), "--out", str(tmp_path / "g.csv"))
    assert rc == 2 and "bad.toml" in err and "runs" in err


def test_fvc_from_dyno_uses_the_summary_gas_force(capsys, tmp_path):
    # the dyno's summary.json states each run's gas force; fvc build takes it from there
    d = tmp_path / "dyno"
    d.mkdir()
    from damperlab import signals

    dm = Damper.load("damper_b")
    summ = []
    for i, (A, f) in enumerate(((15, 1.0), (15, 6.0))):
        s = signals.sine(A, f, cycles=3, samples_per_cycle=200)
        csv = write_run_csv(d / f"run{i:02d}.csv", s.t[200:], s.x[200:], s.v[200:], dm.simulate(s.t, s.x, s.v).F[200:])
        summ.append(dict(name=f"run{i:02d}", position="mid", gas_force_N=-42.5 - i, csv=str(csv)))
    (d / "summary.json").write_text(json.dumps(dict(runs=summ)))
    rc, out, _ = run_cli(capsys, "fvc", "build", "--from-dyno", str(d), "--out", str(tmp_path / "f.csv"), "--json")
    s = json.loads(out)
    assert rc == 0 and [r["gas_force_N"] for r in s["gas_removed"]] == [-42.5, -43.5]
    assert "summary.json" in s["gas_force_source"]


def test_fvc_import_and_compare_against_curves(capsys, tmp_path):
    p = tmp_path / "c.csv"
    p.write_text("direction,velocity_m_s,force_N\ncompression,0.5,-600\nrebound,0.5,1500\n")
    rc, out, _ = run_cli(capsys, "fvc", "import", str(p), "--out", str(tmp_path / "f.csv"), "--json")
    s = json.loads(out)
    assert rc == 0 and s["velocity_mm_s"] == [-500, 0, 500] and s["force_N"] == [-600, 0, 1500]
    assert "none (imported curves)" in (tmp_path / "f.csv").read_text()
    own = tmp_path / "own.csv"
    assert run_cli(capsys, "simulate", "damper_b", "--sine", "15@3", "--cycles", "2", "--out", str(own))[0] == 0
    rc, out, _ = run_cli(capsys, "compare", "damper_b", "--measured", str(own), "--curves", str(p), "--json")
    c = json.loads(out)
    assert rc == 0 and c["fvc"] is not None and c["fvc_table_gas_force_removed"] == ["none (imported curves)"]
    assert c["fvc_gas_force_N"] == Damper.load("damper_b").gas_force(0.0)


def test_real_fair_baseline_on_the_50psi_ttx_run(capsys, tmp_path):
    # the defect: an FVC built from the 50 psi run without removing its gas force, compared
    # with the gas force added again, is shifted by the model's gas force (-27.07 N); the fair
    # table removes it. Measured ratio (model / FVC radial SD): 2.48 fair vs 0.63 with the defect
    run = ttx_run("t1_1_1_18_18_s5_n10_50psi.csv")
    if run is None:
        pytest.skip("shared TTX25 dyno data not found")
    g = Damper.load(TTX, [f"gas.preload_bar_gauge={P50}"]).gas_force(0.0)
    res = {}
    for how, extra in (
        ("fair", ["--damper", TTX, "--set", f"gas.preload_bar_gauge={P50}"]),
        ("defect", ["--gas-force-N", "0"]),
    ):
        f = tmp_path / f"{how}.csv"
        assert run_cli(capsys, "fvc", "build", "--measured", str(run), "--out", str(f), *extra)[0] == 0
        rc, out, _ = run_cli(
            capsys,
            "compare",
            TTX,
            "--set",
            f"gas.preload_bar_gauge={P50}",
            "--measured",
            str(run),
            "--fvc",
            str(f),
            "--json",
        )
        res[how] = (json.loads(out), fvc.FVC.from_csv(f))
    fair, defect = res["fair"][1], res["defect"][1]
    # same loop, tables differ by exactly the removed gas force (continuous builder is linear in F;
    # the (0, 0) point is added after removal, so compare away from it)
    k = np.abs(fair.velocity_mm_s) > 0
    assert np.allclose(defect.force_N[k] - fair.force_N[k], g, atol=1e-9)
    m = read_measurement(run)
    mean_fair = np.mean(fair.table_force(m.v) + g - m.F)
    mean_defect = np.mean(defect.table_force(m.v) + g - m.F)
    # measured: the fair FVC's mean residual on its own run is -1.25 N (bin means of a noisy
    # loop); the defect's is that plus g = -27.07 N, less the share of the samples that
    # interpolate toward the (0, 0) point both tables hold (measured -26.65 N)
    assert abs(mean_fair) < 2.5 and mean_defect - mean_fair == pytest.approx(g, abs=1.0)
    assert res["fair"][0]["radial_sd_ratio_physical_to_fvc"] > 1.5 > res["defect"][0]["radial_sd_ratio_physical_to_fvc"]


def test_real_clipped_looking_run_is_not_saturated():
    # t1_3_3_24_24 peaks at +422.0 N: per-cycle maxima 419.8-422.0 N (a spread of 2.2 N) against
    # a noise of 0.91 N, a rounded top (the force falls 20 N over the 40 samples after the peak)
    # and -2.127 V on its Force (V) column, no rail: measured, not a flat clip. The detector
    # agrees (no flat run of >= 3 samples within half a noise deviation in half the cycles)
    run = ttx_run("t1_3_3_24_24_s5_n10_100psi.csv")
    if run is None:
        pytest.skip("shared TTX25 dyno data not found")
    m = read_measurement(run)
    from damperlab.io.measured import cycle_bounds, per_cycle

    peaks = per_cycle(m.F, cycle_bounds(m.x), np.max)
    assert np.ptp(peaks) > 2 * m.meta["clipped"]["noise_N"]  # measured 2.25 N vs 2 x 0.91 N
    assert m.meta["clipped"]["rows"] == [] and m.valid.all()


def test_calibrate_and_compare_skip_saturated_samples(tmp_path):
    # the synthetic rail of tests/test_measured.py (F = 2000 v - 100 held at 150 N): the
    # calibration run carries the reader's mask to its scored samples, and compare's metrics
    # count only the valid ones
    from test_measured import clipped_run

    p, Fn = clipped_run(tmp_path, 150.0)
    m = read_measurement(p)
    assert (~m.valid).sum() > 0
    run = prepare_run(m, settle_cycles=0)
    assert run.ok.size == run.F.size and np.array_equal(run.F[~run.ok], np.full((~run.ok).sum(), 150.0))
    assert (~run.ok).sum() == (~m.valid).sum()  # the record starts on a crossing: all scored
    res = compare.compare("damper_b", p)
    assert res["n_excluded_samples"] == (~m.valid).sum()
    assert any("saturated" in w for w in res["warnings"])


def _hot_run(tmp_path, T_C=70.0):
    """damper_b's own run of 15 mm @ 1.5 Hz with the oil held at ``T_C`` (its definition's oil
    is at 20 degC), written after one cycle with its temperature column."""
    from damperlab import signals

    d = Damper.load("damper_b", {"thermal.mode": "measured"})
    s = signals.sine(15, 1.5, cycles=3, samples_per_cycle=300)
    T = np.full(s.t.size, 273.15 + T_C)
    F = d.simulate(s.t, s.x, s.v, temperature_K=T).F
    k = slice(300, None)
    return write_run_csv(tmp_path / "hot.csv", s.t[k], s.x[k], s.v[k], F[k], extra={"temperature_C": T[k] - 273.15})


def test_compare_follows_the_runs_temperature_column(capsys, tmp_path):
    # calibrate drives each run's oil temperature from its temperature column; compare does
    # the same by default, so a definition is compared as it was fitted.  On the model's own
    # hot run that reproduces the run (self-consistency: the same model, drive and
    # temperature, and the file's stored velocity; RMSE measured 6.0e-9 N.  It is the two
    # starts' different step sequences (the pre-roll's and the run's), so it moves with any
    # change of the integrator's path: it read 1.8e-7 and 3.8e-6 N at earlier states of the
    # core; the bound, 1e-5 N, is the claim "reproduced", far under what the fixed temperature
    # misses by), and --no-measured-temperature keeps the definition's 20 degC (RMSE measured
    # 28.2 N: the cold oil's thicker bleeds)
    csv = _hot_run(tmp_path)
    rc, out, err = run_cli(capsys, "compare", "damper_b", "--measured", str(csv), "--json")
    hot = json.loads(out)
    assert rc == 0 and hot["temperature"].startswith("the run's temperature column, 70.0 to 70.0 degC")
    rc, out, _ = run_cli(capsys, "compare", "damper_b", "--measured", str(csv), "--json", "--no-measured-temperature")
    fixed = json.loads(out)
    assert rc == 0 and fixed["temperature"].startswith("the definition's (20 degC)")
    assert hot["physical"]["rmse_N"] < 1e-5
    assert fixed["physical"]["rmse_N"] > 28.2 / 3


def test_compare_keeps_a_thermal_mode_the_user_chose(capsys, tmp_path):
    # thermal.mode set by the user (here fixed) wins over the run's column, and the JSON says so
    csv = _hot_run(tmp_path)
    rc, out, _ = run_cli(capsys, "compare", "damper_b", "--measured", str(csv), "--set", "thermal.mode=fixed", "--json")
    c = json.loads(out)
    assert rc == 0 and c["temperature"].startswith("thermal.mode = 'fixed'")
    rc, _, err = run_cli(capsys, "compare", "damper_b", "--measured", str(csv))
    assert rc == 0 and "oil temperature: the run's temperature column, 70.0 to 70.0 degC" in err


def _crank_with_temperature(tmp_path, bad_row=None, bad_C=None):
    """The slider-crank file of :func:`slider_crank` with a ``Temperature (C)`` column at
    40 degC, one cell (file row ``bad_row``, the header is row 1) set to ``bad_C``."""
    p, _, _ = slider_crank(tmp_path)
    d = np.loadtxt(p, delimiter=",", skiprows=1)
    T = np.full(len(d), 40.0)
    if bad_row is not None:
        T[bad_row - 2] = bad_C
    q = tmp_path / "crank_T.csv"
    np.savetxt(
        q,
        np.column_stack([d, T]),
        delimiter=",",
        header="Time (s),Displacement (mm),Force (N),Temperature (C)",
        comments="",
        fmt="%.12g",
    )
    return q


def test_a_temperature_below_absolute_zero_is_refused_by_row_and_column(tmp_path):
    # a sensor's error code (-999) in the temperature column: impossible whatever the model
    from damperlab.errors import MeasurementError

    q = _crank_with_temperature(tmp_path, bad_row=120, bad_C=-999.0)
    with pytest.raises(MeasurementError) as e:
        read_measurement(q)
    assert (e.value.row, e.value.column) == (120, "Temperature (C)")
    assert "absolute zero" in str(e.value) and str(q) in str(e.value)


def test_a_temperature_the_oil_model_refuses_is_named_where_it_is_used(capsys, tmp_path):
    # 400 degC is a temperature, but outside the oil model's 150-600 K: compare, which follows
    # the column, names the file, row and column; the run is not lost, since
    # --no-measured-temperature keeps the definition's temperature and compares it
    q = _crank_with_temperature(tmp_path, bad_row=500, bad_C=400.0)
    m = read_measurement(q)
    assert m.row(0) == m.meta["trim"]["first_row"]  # rows follow the trimming
    rc, _, err = run_cli(capsys, "compare", "damper_b", "--measured", str(q))
    assert rc != 0 and f"{q}: row 500, column 'Temperature (C)'" in err and "400 degC" in err
    rc, out, _ = run_cli(capsys, "compare", "damper_b", "--measured", str(q), "--no-measured-temperature", "--json")
    assert rc == 0 and json.loads(out)["temperature"].startswith("the definition's (20 degC)")


def test_calibrate_names_the_temperature_sample_it_cannot_follow(capsys, tmp_path):
    # the same check where calibrate reads its runs (before any fit starts)
    q = _crank_with_temperature(tmp_path, bad_row=500, bad_C=400.0)
    rc, _, err = run_cli(
        capsys,
        "calibrate",
        "damper_b",
        "--measured",
        str(q),
        "--params",
        "friction.coulomb_N",
        "--out",
        str(tmp_path / "c"),
    )
    assert rc != 0 and f"{q}: row 500, column 'Temperature (C)'" in err
