# SPDX-License-Identifier: Apache-2.0
"""Tests of damperlab.io.measured: reading, validating and writing measured runs."""

import re

import numpy as np
import pytest

from _paths import ttx_runs
from damperlab import metrics, signals
from damperlab.errors import MeasurementError
from damperlab.io.measured import parse_columns, read_measurement, write_run_csv

# ---------------------------------------------------------------- helpers


def synthetic_run(
    tmp_path,
    header="Time (s),Displacement (mm),Force (kN),Force (V)",
    name="run.csv",
    sign=-1.0,
    fs=500.0,
    f=2.0,
    cycles=4.0,
    pre=0.3,
):
    """A damper F = 2000 v - 100 (N) on a 15 mm sine, written with the force column
    multiplied by ``sign`` (-1: the file's sign is opposite to damperlab's), with
    ``pre`` seconds at rest before the motion (a start-up segment to trim)."""
    t = np.arange(int((cycles / f + pre) * fs)) / fs
    ph = np.clip(t - pre, 0, None)
    x = 15e-3 * np.sin(2 * np.pi * f * ph)
    v = np.where(t > pre, 15e-3 * 2 * np.pi * f * np.cos(2 * np.pi * f * ph), 0.0)
    F = 2000 * v - 100
    cols = [t, x * 1e3, sign * F / 1e3, np.ones_like(t)]
    p = tmp_path / name
    np.savetxt(p, np.column_stack(cols), delimiter=",", header=header, comments="", fmt="%.12g")
    return p, t, x, F


def write(tmp_path, text, name="bad.csv"):
    p = tmp_path / name
    p.write_text(text)
    return p


# ---------------------------------------------------------------- columns


def test_parse_columns():
    assert parse_columns("time=Timestamp,displacement_mm=Pos,force_N=-Load") == {
        "time": "Timestamp",
        "displacement_mm": "Pos",
        "force_N": "-Load",
    }
    assert parse_columns({"force_N": " -Load "}) == {"force_N": "-Load"}
    assert parse_columns(None) == {}
    with pytest.raises(ValueError, match="role=header"):
        parse_columns("time")
    with pytest.raises(ValueError, match="twice"):
        parse_columns("time=a,time=b")


def test_round_trip_own_format(tmp_path):
    s = signals.sine(15, 6, cycles=2)
    F = 2500 * s.v - 120
    p = write_run_csv(tmp_path / "r.csv", s.t, s.x, s.v, F, extra={"p_R_Pa": 1e5 + s.v})
    assert p.read_text().splitlines()[0] == "time_s,displacement_mm,velocity_m_s,force_N,p_R_Pa"
    m = read_measurement(p)
    # own format: no trimming, no sign rule, stored velocity (exact to 15 digits)
    assert m.meta["own_format"] and not m.warnings
    assert np.allclose(m.t, s.t, rtol=1e-14) and np.allclose(m.x, s.x, rtol=1e-13, atol=1e-18)
    assert np.allclose(m.v, s.v, rtol=1e-13, atol=1e-18) and np.allclose(m.F, F, rtol=1e-13)
    assert m.temperature is None
    assert "p_R_Pa" in m.meta["ignored_columns"]


def test_units_sign_flip_and_trim(tmp_path):
    p, t, x, F = synthetic_run(tmp_path)
    m = read_measurement(p)
    # units: mm -> m, kN -> N; the voltage column is ignored
    assert "Force (V)" in m.meta["ignored_columns"]
    assert m.meta["columns"]["force"] == "Force (kN)"
    # the file's force sign is opposite: the reader flips it and says so
    assert m.meta["force_sign_flipped"]
    assert any("force sign flipped" in w for w in m.warnings)
    assert metrics.loop_area(m.x, m.F) > 0
    # closed form: F = 2000 v - 100 on the retained samples (the filter's v is exact
    # to 1e-4 of the peak away from the start of the motion)
    assert np.allclose(m.F, 2000 * np.interp(m.t, t, np.gradient(x, t)) - 100, atol=2.0)
    # trimming: whole cycles between upward mid-stroke crossings that follow a
    # trough.  The motion starts from rest at mid-stroke (no trough before it, so
    # cycle 1 is start-up) and the record stops one sample short of the 4th
    # crossing: cycles 2 and 3 remain, 2 / f = 1 s
    assert m.t[0] == pytest.approx(0.3 + 1 / 2.0, abs=1 / 500)
    assert m.meta["trim"]["rule"].endswith("(2 cycles)")
    assert m.t[-1] - m.t[0] == pytest.approx(2 / 2.0, abs=1 / 500)
    assert any("trimmed to rows" in w for w in m.warnings)
    # trim_s overrides: keep everything, or drop the first 0.5 s
    assert read_measurement(p, trim_s=0).t.size == t.size
    m2 = read_measurement(p, trim_s=0.5)
    assert m2.t[0] == pytest.approx(0.5)


def test_stated_sign_is_not_flipped(tmp_path):
    p, t, x, F = synthetic_run(tmp_path)
    m = read_measurement(p, columns="force_kN=-Force (kN)")
    assert not m.meta["force_sign_flipped"] and m.meta["force_sign_stated"]
    assert metrics.loop_area(m.x, m.F) > 0 and not any("sign" in w for w in m.warnings)
    # stated the wrong way: the loop would generate energy, an error naming file and column
    with pytest.raises(MeasurementError, match=r"run\.csv.*column 'Force \(kN\)'.*generate energy"):
        read_measurement(p, columns={"force_kN": "Force (kN)"})


def test_sign_is_resolved_per_run(tmp_path):
    # two files of one campaign written with opposite force signs (the TTX25 LS 24/24 vs
    # LS 18/18 case): each is read into the same convention, by the rule or by its own columns
    a, _, _, F = synthetic_run(tmp_path, name="a.csv", sign=-1.0)
    b, _, _, _ = synthetic_run(tmp_path, name="b.csv", sign=+1.0)
    ma, mb = read_measurement(a), read_measurement(b)
    assert ma.meta["force_sign_flipped"] and not mb.meta["force_sign_flipped"]
    assert np.array_equal(ma.F, mb.F)
    mb2 = read_measurement(b, columns="force_kN=Force (kN)")
    ma2 = read_measurement(a, columns="force_kN=-Force (kN)")
    assert np.array_equal(ma2.F, mb2.F) and metrics.loop_area(ma2.x, ma2.F) > 0


def clipped_run(tmp_path, level_N, noise_N=0.5, seed=1):
    """The synthetic run with white noise (seeded) and, when ``level_N`` is given, the force
    held at ``level_N`` wherever it would exceed it (a saturated load cell: a rail)."""
    p, t, x, F = synthetic_run(tmp_path, name="clip.csv", sign=1.0)
    Fn = F + np.random.default_rng(seed).normal(0.0, noise_N, F.size)
    if level_N is not None:
        Fn = np.minimum(Fn, level_N)
    np.savetxt(
        p,
        np.column_stack([t, x * 1e3, Fn / 1e3, np.ones_like(t)]),
        delimiter=",",
        header="Time (s),Displacement (mm),Force (kN),Force (V)",
        comments="",
        fmt="%.12g",
    )
    return p, Fn


def test_saturation_is_flagged_by_row(tmp_path):
    # closed form: F = 2000 v - 100 peaks at 2000 * 2 pi 2 Hz * 15 mm - 100 = 277 N; a rail at
    # 150 N clips every rebound stroke, and we know which samples we clipped (Fn == 150)
    p, Fn = clipped_run(tmp_path, 150.0)
    m = read_measurement(p)
    cl = m.meta["clipped"]
    rows = np.array(cl["rows"])
    first, last = m.meta["trim"]["first_row"], m.meta["trim"]["last_row"]
    file_rows = np.arange(Fn.size) + 2  # the header is row 1
    inside = (file_rows >= first) & (file_rows <= last)
    truth = set(file_rows[inside & (Fn == 150.0)])
    assert len(truth) > 4 * 3  # a run of >= 3 in each of 4 cycles
    assert truth <= set(rows)  # every clipped sample is flagged
    # flagged but not clipped: noise within 0.5 sigma below the rail, next to it;
    # measured 0 of the 136 clipped (seed 1)
    assert len(set(rows) - truth) <= 0.1 * len(truth)
    assert [lv["side"] for lv in cl["levels"]] == ["maximum"] and cl["levels"][0]["level_N"] == 150.0
    assert np.count_nonzero(~m.valid) == rows.size
    w = [w for w in m.warnings if "saturated" in w]
    assert len(w) == 1 and "150 N" in w[0] and f"rows {rows[0]}-" in w[0]


def test_noisy_unclipped_run_is_not_flagged(tmp_path):
    # the same run without the rail: rounded peaks put at most a sample or two near the
    # record's extreme, in one cycle only
    for seed in range(5):
        p, _ = clipped_run(tmp_path, None, seed=seed)
        m = read_measurement(p)
        assert m.meta["clipped"]["rows"] == [] and m.valid.all()


def test_velocity_is_the_signals_filter(tmp_path):
    p, t, x, F = synthetic_run(tmp_path)
    m = read_measurement(p, trim_s=0)
    s = signals.from_displacement(t, x)
    assert np.allclose(m.v, s.v, atol=1e-12) and np.allclose(m.a, s.a, atol=1e-9)
    assert m.meta["filter"]["window"] == s.meta["filter"]["window"]


def test_timestamps_temperature_and_sample_rate(tmp_path):
    rows = ["Timestamp,Pos (mm),Load (N),Temperature (C)"]
    t0 = np.datetime64("2025-11-14T19:25:35.000000")
    n, fs = 600, 300.0
    for k in range(n):
        ts = str(t0 + np.timedelta64(int(round(k * 1e6 / fs)), "us")).replace("T", " ")
        xk = 10 * np.sin(2 * np.pi * 2 * k / fs)
        vk = 10e-3 * 2 * np.pi * 2 * np.cos(2 * np.pi * 2 * k / fs)
        rows.append(f"{ts},{xk},{1000 * vk},25.0")
    p = write(tmp_path, "\n".join(rows) + "\n", "ts.csv")
    m = read_measurement(p)
    assert m.sample_rate_hz == pytest.approx(fs, rel=1e-3)  # us-rounded stamps
    assert np.allclose(m.temperature, 298.15)  # 25 degC in K (SI)
    assert not m.meta["force_sign_flipped"]
    m2 = read_measurement(p, sample_rate_hz=250.0, trim_s=0)  # row index / fs
    assert np.allclose(m2.t, np.arange(n) / 250.0)
    assert m2.meta["columns"]["time"] == "row index / 250 Hz"


# ---------------------------------------------------------------- bad files

GOOD = "time_s,displacement_mm,force_N\n0,0,0\n0.01,1,10\n0.02,2,20\n0.03,1,10\n0.04,0,0\n"


@pytest.mark.parametrize(
    "text, where, reason",
    [
        (GOOD.replace("0.02,2,20", "0.02,nan,20"), r"row 4, column 'displacement_mm'", "NaN"),
        (GOOD.replace("0.02,2,20", "0.02,,20"), r"row 4, column 'displacement_mm'", "empty cell"),
        (GOOD.replace("0.02,2,20", "0.02,2,twenty"), r"row 4, column 'force_N'", "not a number"),
        (GOOD.replace("0.02,2,20", "0.01,2,20"), r"row 4, column 'time_s'", "duplicated time"),
        (GOOD.replace("0.03,1,10", "0.015,1,10"), r"row 5, column 'time_s'", "not monotonic"),
        (GOOD.replace("0.04,0,0", "0.5,0,0"), r"row 6, column 'time_s'", "gap in time"),
        (
            GOOD.replace("displacement_mm", "Displacement (furlongs)"),
            r"row 1, column 'Displacement \(furlongs\)'",
            "unrecognised unit 'furlongs'",
        ),
        (GOOD.replace(",force_N", ",Force (V)"), r"row 1", "missing required force column"),
        (GOOD.replace("0.02,2,20", "0.02,2"), r"row 4, column 'force_N'", "missing cell"),
        (
            "time_s,Position (m),displacement_mm,force_N\n0,0,0,0\n0.01,0,1,1\n",
            r"row 1, column 'displacement_mm'",
            "two columns look like displacement",
        ),
        (GOOD.replace("displacement_mm", "Displacement"), r"row 1, column 'Displacement'", "no unit"),
    ],
)
def test_bad_files_name_row_and_column(tmp_path, text, where, reason):
    p = write(tmp_path, text)
    with pytest.raises(MeasurementError, match=where) as ei:
        read_measurement(p, trim_s=0)
    assert reason in str(ei.value) and str(p) in str(ei.value)


def test_bad_mapping(tmp_path):
    p = write(tmp_path, GOOD)
    with pytest.raises(MeasurementError, match=r"row 1, column 'Load'.*no column named"):
        read_measurement(p, columns="force_N=-Load")
    with pytest.raises(MeasurementError, match="unknown role"):
        read_measurement(p, columns="forse_N=force_N")


# ---------------------------------------------------------------- real TTX25 data


@pytest.mark.skipif(not ttx_runs(), reason="shared TTX25 dyno data not found")
@pytest.mark.parametrize("path", ttx_runs(), ids=lambda p: p.name)
def test_real_ttx_runs_read_without_options(path):
    # speed and cycle count from the file name (PROVENANCE.md): 's5' = 5 in/s, 'n10' = 10 cycles
    speed_in_s = int(re.search(r"_s(\d+)_", path.name).group(1))
    n_rec = int(re.search(r"_n(\d+)_", path.name).group(1))
    m = read_measurement(path)
    # PROVENANCE.md: about 300 Hz (timestamps 3.333 ms apart)
    assert m.sample_rate_hz == pytest.approx(300, rel=0.01)
    # passive damper: positive loop after the sign rule; a flip is always announced
    assert m.meta["loop_area_J"] > 0 and metrics.loop_area(m.x, m.F) > 0
    assert m.meta["force_sign_flipped"] == any("force sign flipped" in w for w in m.warnings)
    # the raw loop sign (force as written) decides the flip; stating the raw sign of a
    # flipped file is an error (its loop would generate energy), the other sign reads
    good, bad = ("-Force (N)", "Force (N)") if m.meta["force_sign_flipped"] else ("Force (N)", "-Force (N)")
    assert np.array_equal(read_measurement(path, columns="force_N=" + good).F, m.F)
    with pytest.raises(MeasurementError, match=re.escape(path.name) + r".*column 'Force \(N\)'"):
        read_measurement(path, columns="force_N=" + bad)
    # PROVENANCE.md: 's5' = 5 in/s = 0.127 m/s nominal, "about 0.13-0.15 m/s"; the
    # zero-phase filter gives 0.127-0.135 on the s5 runs (its table's 0.143-0.146 are noisy
    # maxima of a raw central difference, which this filter does not amplify); measured
    # 1.01-1.02 v_nom on the s5 runs and 1.21 v_nom (0.0306 m/s, "~0.03 m/s") on the s1 run
    v_nom = speed_in_s * 0.0254
    assert 0.95 * v_nom < m.peak_velocity_m_s < 1.3 * v_nom
    # slider-crank stroke 37.3 mm (PROVENANCE.md); the crank (radius r = stroke / 2) turns
    # at f = v_nom / (2 pi r) (1.08 Hz at 5 in/s; measured 1.05, PROVENANCE.md "~1.06 Hz");
    # n cycles recorded: the trim keeps the whole ones between upward mid-stroke crossings,
    # n - 1 or n depending on where the record starts (measured: 9 of n10, 100 of n100)
    assert np.ptp(m.x) == pytest.approx(37.3e-3, rel=0.02)
    n_cycles = int(m.meta["trim"]["rule"].split("(")[1].split()[0])
    assert n_cycles in (n_rec - 1, n_rec)
    f_nom = v_nom / (np.pi * 37.3e-3)
    assert n_cycles / (m.t[-1] - m.t[0]) == pytest.approx(f_nom, rel=0.04)
    assert "Force (V)" in m.meta["ignored_columns"]
    assert m.temperature is not None and np.all((m.temperature > 283) & (m.temperature < 333))


@pytest.mark.skipif(len(ttx_runs()) < 2, reason="shared TTX25 dyno data not found")
def test_real_ttx_gas_pressure_moves_the_mean_force():
    # invariant (docs/theory.md, section 4): at rest F = -(p_gas - p_atm) A_rod, so the run at
    # 150 psi has a more negative mean force than the otherwise identical 50 psi run
    runs = {p.name: p for p in ttx_runs()}
    lo = read_measurement(runs["t1_1_1_18_18_s5_n10_50psi.csv"])
    hi = read_measurement(runs["t1_1_1_18_18_s5_n10_150psi.csv"])
    dF = hi.F.mean() - lo.F.mean()
    assert dF < 0
    # 100 psi = 6.895 bar on a rod of 6-12 mm diameter: 20-80 N
    assert 20 < -dF < 80
