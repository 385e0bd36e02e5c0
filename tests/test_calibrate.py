# SPDX-License-Identifier: Apache-2.0
"""Tests of damperlab.calibrate: recovery with ground truth, intervals and flags,
the Dask path, the calibrated file, the CLI, bad input and the real TTX25 runs.

Timing on this 2-core machine: the synthetic recovery is about 10-20 s, the Dask
test about 10 s (cluster start-up included), the real-data tests about 30-60 s
each (marked ``slow``; they skip when ../shared is absent).
"""

import json
import math
from pathlib import Path

import numpy as np
import pytest

from _paths import ttx_run
from damperlab import Damper, dyno
from damperlab import calibrate as cal
from damperlab.definition import Definition
from damperlab.errors import DamperlabError, MeasurementError
from damperlab.io.toml import toml_dumps

RUN50 = ttx_run("t1_1_1_18_18_s5_n10_50psi.csv")
RUN150 = ttx_run("t1_1_1_18_18_s5_n10_150psi.csv")
# PROVENANCE.md: the runs are at 50 / 100 / 150 psi gauge; 1 psi = 0.0689476 bar
PSI = 0.0689476
TTX = Path(__file__).resolve().parents[1] / "dampers" / "ttx25_generic.toml"
TTX_PARAMS = list(cal.DEFAULT_PARAMS) + ["friction.coulomb_N", "friction.presliding_stiffness_N_per_mm"]

# Ground truth for the recovery test: damper B (dampers/damper_b.toml, nominal
# values 1.0 / 1.0 / 0.015 mm / 0.55) moved by 10-20 % in both directions, so the
# fit has to travel from the nominal file to reach them.
TRUTH = {
    "K1": 1.15,
    "K2": 0.88,
    "K3": 1.10,
    "K4": 0.90,
    "ScaleAch1": 0.85,
    "ScaleAch2": 1.20,
    "ScaleAch3": 0.90,
    "ScaleAch4": 1.15,
    "leakageGap": 0.018,
    "s_rel": 0.50,
}
# Thesis 5.2.3 / 6: "a slight time delay of the measurement compared to the
# simulations"; 4 ms is more than one sample at 300 Hz and a non-integer number
# of samples at 5 kHz.
DELAY_S = 0.004


@pytest.fixture(scope="module")
def synthetic(tmp_path_factory):
    """Thesis table-1 runs of the perturbed damper B, as measured CSV files.

    Subset (to keep the test fast, and because a rig samples what it can
    resolve): at 300 Hz the runs of at most 6 Hz (>= 50 samples per cycle:
    runs 6, 7, 11, 13, 14 of table 1); at 5 kHz the fast runs 1, 3 and 9
    (30, 30 and 17 Hz).  Three recorded cycles each.  Noise: force 0.2 % of each
    run's range (a good load cell), displacement 5 um at 300 Hz and 2 um at 5 kHz.
    """
    out = tmp_path_factory.mktemp("synthetic")
    truth = Damper.load("damper_b", TRUTH)
    prog = {s.number: s for s in dyno.program("table1")}
    slow_runs = cal.synthetic_runs(
        truth,
        [prog[i] for i in (6, 7, 11, 13, 14)],
        out,
        300.0,
        cycles=3,
        noise_force_rel=0.002,
        noise_x_mm=0.005,
        delay_s=DELAY_S,
        seed=1,
    )
    fast_runs = cal.synthetic_runs(
        truth,
        [prog[i] for i in (1, 3, 9)],
        out,
        5000.0,
        cycles=3,
        noise_force_rel=0.002,
        noise_x_mm=0.002,
        delay_s=DELAY_S,
        seed=2,
    )
    return slow_runs + fast_runs


@pytest.fixture(scope="module")
def recovery(synthetic, tmp_path_factory):
    # the velocity filter's cut-off is raised to 100 Hz so that the 30 Hz runs sit
    # below a third of it (signals.savgol_derivatives: gain 1 to 1e-3 there); the
    # high/low runs keep their position (centre=False: the synthetic sensor's zero
    # is mid-stroke)
    return cal.calibrate(
        "damper_b",
        synthetic,
        scheduler="serial",
        cutoff_hz=100.0,
        centre=False,
        out_dir=tmp_path_factory.mktemp("recovery"),
    )


def test_recovery_identifiable_within_2_percent(recovery):
    r = recovery
    errors = {k: r.parameters[k] / TRUTH[k] - 1 for k in TRUTH}
    table = "\n".join(
        f"{k:11s} fit {r.parameters[k]:.5g} true {TRUTH[k]:.5g} err {100 * e:+.3f}% "
        f"+-{100 * r.intervals[k]['rel_halfwidth']:.3g}% {r.flags[k]}"
        for k, e in errors.items()
    )
    print(table)
    ident = r.identifiable
    assert ident, "no parameter is identifiable from the thesis program: \n" + table
    # the issue: every identifiable parameter within 2 % of the truth
    for k in ident:
        assert abs(errors[k]) < 0.02, f"{k} is reported identifiable but is off by {errors[k]:+.2%}\n" + table
    # the delay of the force channel, fitted as a nuisance parameter: within 0.1 ms
    assert r.delay_s == pytest.approx(DELAY_S, abs=1e-4)


def test_recovery_flags_are_what_the_intervals_show(recovery):
    r = recovery
    for k in TRUTH:
        iv, why = r.intervals[k], r.flags[k]
        wide = iv["rel_halfwidth"] > cal.REL_WIDTH_FLAG or (iv["high"] - iv["low"]) > np.ptp(r.bounds[k])
        corr = any("correlation" in w for w in why)
        bound = any("bound" in w for w in why)
        # flagged <=> its interval is wide, it is correlated beyond CORR_FLAG, or it sits on a bound
        assert bool(why) == (wide or corr or bound), (k, iv, why)
        # a value the fit misses by more than 2 % must be flagged: the intervals warn
        if abs(r.parameters[k] / TRUTH[k] - 1) >= 0.02:
            assert why, f"{k} is off by more than 2 % but not flagged"
        # an unflagged value is within its interval widened by 2 (linearised intervals
        # ignore the correlation of the residuals in time: docs/calibration.md)
        if not why:
            assert abs(math.log(r.parameters[k] / TRUTH[k])) <= 2 * cal.Z95 * iv["stderr_ln"] + 0.005, (k, iv)
    # the correlation matrix is symmetric with a unit diagonal
    C = np.array(r.correlation["matrix"])
    assert np.allclose(C, C.T) and np.allclose(np.diag(C), 1.0)


def test_recovery_outputs(recovery):
    r = recovery
    # the calibrated definition loads as is and carries the fitted values
    d = Damper.load(r.calibrated_file)
    for k, v in r.parameters.items():
        assert d.definition.get(k) == pytest.approx(v, rel=1e-12)
    out = Path(r.calibrated_file).parent
    assert (out / "report.html").stat().st_size > 10_000
    assert list(out.glob("*_loops.png")) and list(out.glob("*_time.png"))
    js = json.loads((out / "calibration.json").read_text())
    for key in ("parameters", "intervals", "metrics", "fvc_metrics", "calibrated_file"):
        assert key in js
    for m in js["metrics"]["train"]:
        assert {"mae_N", "rmse_N", "radial_sd"} <= set(m)
    # the fit gets close to the noise: RMSE of each run below 1 % of its force range
    # (the added noise is 0.2 %; measured: up to about 0.85 % on the 1 Hz run at
    # 300 Hz, a systematic residual of the filtered-velocity drive, see the report)
    for m, (run, _F, _) in zip(r.metrics["train"], r.series["train"]):
        assert m["rmse_N"] < 0.01 * np.ptp(run.F), m


def test_force_offset_is_recovered_and_keeps_the_fit_unbiased(tmp_path):
    # A load cell whose zero is off by OFFSET_N (a known, injected value): with
    # fit_offset the calibration returns that offset and the damper values of
    # the truth; without it the damper values absorb the offset.
    OFFSET_N = 25.0
    truth = Damper.load("damper_b", {"K1": 1.15, "K2": 0.88})
    prog = {s.number: s for s in dyno.program("table1")}
    runs = cal.synthetic_runs(
        truth, [prog[i] for i in (6, 13)], tmp_path, 300.0, cycles=3, noise_force_rel=0.002, offset_N=OFFSET_N, seed=3
    )
    kw = dict(params=["K1", "K2"], scheduler="serial", centre=False, fit_delay=False, report=False)
    with_c = cal.calibrate("damper_b", runs, fit_offset=True, **kw)
    print(
        f"offset {with_c.offset_N:.3f} N +-{cal.Z95 * with_c.intervals['offset_N']['stderr']:.3f}; "
        f"K1 {with_c.parameters['K1']:.4f} K2 {with_c.parameters['K2']:.4f}"
    )
    assert with_c.offset_N == pytest.approx(OFFSET_N, abs=0.5)
    assert with_c.parameters["K1"] == pytest.approx(1.15, rel=0.02)
    assert with_c.parameters["K2"] == pytest.approx(0.88, rel=0.02)
    assert with_c.to_dict()["offset_N"] == with_c.offset_N
    without = cal.calibrate("damper_b", runs, **kw)
    assert without.offset_N is None
    worst = max(abs(without.parameters[k] / v - 1) for k, v in (("K1", 1.15), ("K2", 0.88)))
    assert worst > 0.02, "the offset should bias a fit that ignores it"


def test_model_cache_keeps_the_points_of_a_call():
    # regression: the cache of model runs was cleared between a call's look-ups and its
    # new points, so a Jacobian whose base point was cached raised KeyError once the
    # cache was full (seen in a 12-value, 6-start TTX25 fit)
    calls = []

    def evaluate(us):
        calls.append(len(us))
        return [float(u[0]) for u in us]

    c = cal._ModelCache(evaluate, npar=1, size=4)
    assert c.get([[0.0], [1.0], [2.0], [3.0]]) == [0.0, 1.0, 2.0, 3.0]  # full
    assert c.get([[3.0], [4.0], [5.0]]) == [3.0, 4.0, 5.0]  # a hit and two new
    assert calls == [4, 2]  # 3.0 was not rerun
    assert c.get([[4.0, 9.0]]) == [4.0] and calls == [4, 2]  # nuisance entries ignored


def test_toml_writer_round_trips_builtin_dampers(tmp_path):
    import tomllib

    for name in ("damper_a", "damper_b"):
        d = Damper.load(name)
        text = toml_dumps(d.definition.data, "header")
        assert tomllib.loads(text) == d.definition.data
        p = cal.write_definition(d.definition, tmp_path / f"{name}.toml")
        assert Definition.load(p).data == d.definition.data


def test_calibrated_file_accepted_by_cli_simulate(recovery, capsys):
    from damperlab import cli

    rc = cli.main(["simulate", recovery.calibrated_file, "--sine", "15@6", "--cycles", "2", "--json"])
    assert rc == 0
    s = json.loads(capsys.readouterr().out)
    assert s["peak_force_rebound_N"] > 0 > s["peak_force_compression_N"]


# ---------------------------------------------------------------- Dask


def test_dask_local_cluster_matches_serial(synthetic):
    from dask.distributed import Client, LocalCluster

    runs = synthetic[:2]  # two 300 Hz runs, two values: small on purpose
    kw = dict(params=["K1", "ScaleAch1"], cutoff_hz=100.0, centre=False, report=False, starts=2)
    serial = cal.calibrate("damper_b", runs, scheduler="serial", **kw)
    with (
        LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as lc,
        Client(lc) as client,
    ):
        dist = cal.calibrate("damper_b", runs, scheduler=client, **kw)
        assert len(client.scheduler_info()["workers"]) == 2
    assert "dask" in dist.scheduler
    for k in serial.parameters:
        assert dist.parameters[k] == pytest.approx(serial.parameters[k], rel=1e-6)
    # evaluation counts may differ by a few: the workers solve the shim stacks with single-threaded
    # BLAS, which rounds differently (forces agree to ~1e-7 N), and least_squares may take another
    # step; the fitted values are what must agree
    assert abs(dist.n_evaluations - serial.n_evaluations) <= 0.2 * serial.n_evaluations
    assert len(dist.starts) == 2


# ---------------------------------------------------------------- CLI


def test_cli_calibrate_json(synthetic, tmp_path, capsys):
    from damperlab import cli

    rc = cli.main(
        [
            "calibrate",
            "damper_b",
            "--measured",
            str(synthetic[0]),
            "--holdout",
            str(synthetic[1]),
            "--params",
            "K1,ScaleAch1",
            "--scheduler",
            "serial",
            "--no-report",
            "--out",
            str(tmp_path),
            "--json",
        ]
    )
    assert rc == 0
    js = json.loads(capsys.readouterr().out)
    assert set(js["parameters"]) == {"K1", "ScaleAch1"}
    assert set(js["intervals"]) >= {"K1", "ScaleAch1"}
    assert len(js["metrics"]["train"]) == 1 and len(js["metrics"]["holdout"]) == 1
    assert {"mae_N", "rmse_N", "radial_sd"} <= set(js["metrics"]["holdout"][0])
    assert {"train", "holdout"} <= set(js["fvc_metrics"])
    Damper.load(js["calibrated_file"])
    assert js["offset_N"] is None  # not asked for


def test_cli_calibrate_fit_offset(tmp_path, capsys):
    # --fit-offset: the injected load-cell zero (25 N) comes back in the JSON, with its
    # interval, and stays out of the calibrated damper file
    from damperlab import cli

    truth = Damper.load("damper_b", {"K1": 1.15})
    prog = {s.number: s for s in dyno.program("table1")}
    run = cal.synthetic_runs(truth, [prog[6]], tmp_path, 300.0, cycles=3, offset_N=25.0, seed=5)[0]
    rc = cli.main(
        [
            "calibrate",
            "damper_b",
            "--measured",
            str(run),
            "--params",
            "K1",
            "--fit-offset",
            "--no-delay",
            "--scheduler",
            "serial",
            "--no-report",
            "--out",
            str(tmp_path / "o"),
            "--json",
        ]
    )
    assert rc == 0
    js = json.loads(capsys.readouterr().out)
    assert js["offset_N"] == pytest.approx(25.0, abs=0.5) and "offset_N" in js["intervals"]
    assert js["parameters"]["K1"] == pytest.approx(1.15, rel=0.02)
    body = [ln for ln in Path(js["calibrated_file"]).read_text().splitlines() if not ln.lstrip().startswith("#")]
    assert not any("offset" in ln for ln in body)


# ---------------------------------------------------------------- bad input


def _good_rows(n=600, fs=300.0, f=2.0):
    t = np.arange(n) / fs
    x = 15 * np.sin(2 * np.pi * f * t)
    F = 2000 * 15e-3 * 2 * np.pi * f * np.cos(2 * np.pi * f * t) - 50
    return t, x, F


def _write(path, t, x, F, header="time_s,displacement_mm,force_N", cells=None):
    rows = [f"{a:.9g},{b:.9g},{c:.9g}" for a, b, c in zip(t, x, F)]
    for i, text in (cells or {}).items():
        rows[i] = text
    path.write_text(header + "\n" + "\n".join(rows) + "\n")
    return path


@pytest.mark.parametrize(
    "case, row, column, reason",
    [
        ("nan", 12, "force_N", "NaN"),  # data row 10 -> file row 12 (header is row 1)
        ("gap", 102, "time_s", "gap in time"),
        ("duplicate", 52, "time_s", "duplicated time"),
        ("backwards", 52, "time_s", "not monotonic"),
        ("unit", 1, "Force (furlong)", "unrecognised unit"),
    ],
)
def test_bad_input_names_row_and_column(tmp_path, case, row, column, reason):
    t, x, F = _good_rows()
    cells, header = {}, "time_s,displacement_mm,force_N"
    if case == "nan":
        cells = {10: f"{t[10]:.9g},{x[10]:.9g},nan"}
    elif case == "gap":
        t = t.copy()
        t[100:] += 1.0
    elif case == "duplicate":
        t = t.copy()
        t[50] = t[49]
    elif case == "backwards":
        t = t.copy()
        t[50] = t[49] - 1e-3
    elif case == "unit":
        header = "time_s,displacement_mm,Force (furlong)"
    p = _write(tmp_path / f"{case}.csv", t, x, F, header=header, cells=cells)
    with pytest.raises(MeasurementError) as ei:
        cal.calibrate("damper_b", [p], params=["K1"], scheduler="serial", report=False)
    e = ei.value
    assert e.row == row and e.column == column and reason in e.reason, str(e)
    assert f"row {row}" in str(e) and repr(column) in str(e)


def test_run_too_short_for_settle_cycles(tmp_path):
    t, x, F = _good_rows(n=900)  # 6 cycles of 2 Hz at 300 Hz: 4 whole cycles after trimming
    p = _write(tmp_path / "short.csv", t, x, F)
    with pytest.raises(DamperlabError, match=r"has 4 whole cycle\(s\).*settle_cycles=4 needs at least 5"):
        cal.calibrate("damper_b", [p], params=["K1"], settle_cycles=4, scheduler="serial", report=False)
    # and 1 settle cycle leaves a scored cycle: the run is accepted
    run = cal.prepare_run(p, settle_cycles=1)
    assert len(run.F) > 100


def test_unknown_parameter_is_an_error(synthetic):
    with pytest.raises(DamperlabError):
        cal.calibrate("damper_b", synthetic[:1], params=["K9"], scheduler="serial", report=False)


# ---------------------------------------------------------------- real TTX25 data (slow)


@pytest.fixture(scope="module")
def real_50_to_150(tmp_path_factory):
    if RUN50 is None or RUN150 is None:
        pytest.skip("shared TTX25 dyno data not found (../shared/data/dyno/ohlins_ttx25)")
    # train at 50 psi, predict 150 psi by changing only the gas preload; the thesis's
    # ten values plus the seal friction (the loops show a +-20 N band) and the rig's
    # load-cell zero (docs/calibration.md, "A worked case")
    return cal.calibrate(
        TTX,
        [(RUN50, {"gas.preload_bar_gauge": 50 * PSI})],
        holdout=[(RUN150, {"gas.preload_bar_gauge": 150 * PSI})],
        params=TTX_PARAMS,
        fit_offset=True,
        scheduler="serial",
        out_dir=tmp_path_factory.mktemp("ttx_50_150"),
    )


@pytest.mark.slow
def test_real_calibration_beats_fvc_on_training_run(real_50_to_150):
    r = real_50_to_150
    m, f = r.metrics["train"][0], r.fvc_metrics["train"][0]
    print(
        f"50 psi (train): model MAE {m['mae_N']:.1f} RMSE {m['rmse_N']:.1f} rSD {m['radial_sd']:.4f}; "
        f"FVC MAE {f['mae_N']:.1f} RMSE {f['rmse_N']:.1f} rSD {f['radial_sd']:.4f}"
    )
    # the fitted model reproduces the run it was fitted to better than the FVC
    # built from the same run
    assert m["radial_sd"] < f["radial_sd"] and m["rmse_N"] < f["rmse_N"]
    Damper.load(r.calibrated_file)
    # the load-cell zero is a rig value: reported, not written into the damper file
    assert r.offset_N is not None
    body = [ln for ln in Path(r.calibrated_file).read_text().splitlines() if not ln.lstrip().startswith("#")]
    assert not any("offset" in ln for ln in body)


@pytest.mark.slow
def test_real_prediction_150psi_rmse_beats_fvc(real_50_to_150):
    # the force error of the prediction, which the gas-force error of the generic
    # rod enters equally for both models (docs/calibration.md): the physical model
    # still has the smaller RMSE (measured: 16 N against 29 N)
    r = real_50_to_150
    m, f = r.metrics["holdout"][0], r.fvc_metrics["holdout"][0]
    print(f"150 psi (predicted): model RMSE {m['rmse_N']:.1f} N, FVC RMSE {f['rmse_N']:.1f} N")
    assert m["rmse_N"] < f["rmse_N"]


REAL_RATIO_MEASURED = 0.88  # see the xfail reason; updated from the measured run


@pytest.mark.slow
@pytest.mark.xfail(
    raises=AssertionError,
    strict=True,
    reason=(
        "the target is radial SD(model) <= 0.6 radial SD(FVC) on the predicted 150 psi run; "
        f"measured ratio {REAL_RATIO_MEASURED} with dampers/ttx25_generic.toml. The limit is the "
        "gas-force change: measured 40 N from 50 to 150 psi, 54 N from the generic 10 mm rod, and "
        "both models get the model's gas force; the TTX25's rod diameter is not in the data "
        "(PROVENANCE.md) and cannot be fitted from one gas pressure (docs/calibration.md)."
    ),
)
def test_real_prediction_150psi_ratio_to_fvc(real_50_to_150):
    r = real_50_to_150
    m, f = r.metrics["holdout"][0], r.fvc_metrics["holdout"][0]
    ratio = m["radial_sd"] / f["radial_sd"]
    print(
        f"150 psi (predicted): model MAE {m['mae_N']:.1f} RMSE {m['rmse_N']:.1f} rSD {m['radial_sd']:.4f}; "
        f"FVC MAE {f['mae_N']:.1f} RMSE {f['rmse_N']:.1f} rSD {f['radial_sd']:.4f}; ratio {ratio:.3f}"
    )
    # thesis 5: 116/198 = 0.59 (its Dymola model), 75/198 = 0.38 (improved)
    assert ratio <= 0.6


RUNS100 = [ttx_run(n) for n in ("t1_2_2_24_24_s5_n10_100psi.csv", "t1_3_3_24_24_s5_n10_100psi.csv")]


@pytest.mark.slow
@pytest.mark.parametrize("k", [0, 1], ids=["HS2-2_LS24-24", "HS3-3_LS24-24"])
def test_real_100psi_adjuster_runs(k, tmp_path):
    # calibrate each 100 psi run (other adjuster settings) and report how
    # the fitted values move; docs/calibration.md tabulates what this prints
    run = RUNS100[k]
    if run is None:
        pytest.skip("shared TTX25 dyno data not found (../shared/data/dyno/ohlins_ttx25)")
    r = cal.calibrate(
        TTX,
        [(run, {"gas.preload_bar_gauge": 100 * PSI})],
        params=TTX_PARAMS,
        scheduler="serial",
        report=False,
        out_dir=tmp_path,
    )
    m, f = r.metrics["train"][0], r.fvc_metrics["train"][0]
    print(
        f"{run.name}: model RMSE {m['rmse_N']:.1f} N rSD {m['radial_sd']:.4f}; FVC RMSE {f['rmse_N']:.1f} N "
        f"rSD {f['radial_sd']:.4f}; ratio {m['radial_sd_ratio_to_fvc']:.3f}"
    )
    print("  " + ", ".join(f"{n} {v:.4g}{'!' if r.flags[n] else ''}" for n, v in r.parameters.items()))
    # the physical model reproduces the run it was fitted to better than its own-run FVC
    assert m["radial_sd"] < f["radial_sd"] and m["rmse_N"] < f["rmse_N"]
    Damper.load(r.calibrated_file)
