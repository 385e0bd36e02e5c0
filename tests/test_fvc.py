# SPDX-License-Identifier: Apache-2.0
"""Tests of damperlab.fvc: the force-velocity table baseline."""

import numpy as np
import pytest

from damperlab import fvc, signals
from damperlab.errors import MeasurementError
from damperlab.fvc import FVC

C_REB, C_COMP, F_GAS = 3000.0, 1200.0, -150.0  # N s/m, N s/m, N (synthetic damper)


def linear_damper(v, a=None, m=0.0):
    """Closed-form synthetic damper: F = c(v) v + m a + F_gas, c asymmetric."""
    F = np.where(v > 0, C_REB * v, C_COMP * v) + F_GAS
    return F if a is None else F + m * a


def test_force_interpolation_and_gas():
    f = FVC([-500, 0, 500, 1000], [-400, 0, 1000, 1500], gas_force_N=-100)
    # table velocities in mm/s, input in m/s
    assert f.force(0.25) == pytest.approx(500 - 100)
    assert f.force(0.0) == pytest.approx(-100)  # at rest: the gas force only
    assert f.table_force(0.75) == pytest.approx(1250)
    # linear extrapolation with the end slopes (documented)
    assert f.force(1.5) == pytest.approx(2000 - 100)
    assert f.force(-1.0) == pytest.approx(-800 - 100)
    g = FVC([-500, 0, 500, 1000], [-400, 0, 1000, 1500], extrapolation="clamp")
    assert g.force(1.5) == pytest.approx(1500)
    assert np.allclose(f(np.array([0.0, 0.25])), [-100, 400])
    with pytest.raises(ValueError, match="increasing"):
        FVC([0, 100, 100], [0, 1, 2])


def test_peak_velocity_reproduces_linear_damper():
    runs = []
    for A, fr in ((15, 1), (15, 6), (8, 15), (45, 3)):
        s = signals.sine(A, fr, cycles=3)
        runs.append(dict(t=s.t, x=s.x, v=s.v, F=linear_damper(s.v), name=s.name))
    table = fvc.from_peak_velocity(runs, gas_force_N=F_GAS)
    vt, ft = table.velocity_mm_s, table.force_N
    assert vt.size == 2 * 4 + 1  # 4 runs x 2 directions + (0, 0)
    assert ft[vt == 0] == 0.0
    # the slope of each point is c (closed form: F(v_peak) - F_gas = c v_peak)
    assert np.allclose(ft[vt > 0] / (vt[vt > 0] * 1e-3), C_REB, rtol=1e-9)
    assert np.allclose(ft[vt < 0] / (vt[vt < 0] * 1e-3), C_COMP, rtol=1e-9)
    # peak velocities are 2 pi f A
    assert np.allclose(sorted(vt[vt > 0]), sorted(2 * np.pi * np.array([15, 90, 120, 135])))
    # the FVC with the gas force reproduces the damper at any velocity in range
    v = np.linspace(-0.8, 0.8, 101)
    assert np.allclose(table.force(v), linear_damper(v), atol=1e-6)


def _stroke_peaks_by_definition(v, F, valid=None):
    """The half-stroke peaks written out stroke by stroke (the docstring of
    fvc._stroke_peaks): runs of one sign of v, the last sample at each run's top
    speed, runs below PEAK_FRACTION of the direction's top speed or with an
    invalid peak dropped."""
    out = {}
    for d in (1.0, -1.0):
        peaks, k = [], 0
        while k < len(v):
            if np.sign(v[k]) != d:
                k += 1
                continue
            j = k
            while j + 1 < len(v) and np.sign(v[j + 1]) == d:
                j += 1
            top = max(abs(v[i]) for i in range(k, j + 1))
            peaks.append(max(i for i in range(k, j + 1) if abs(v[i]) == top))
            k = j + 1
        top = max((abs(v[i]) for i in peaks), default=0.0)
        keep = [i for i in peaks if abs(v[i]) >= fvc.PEAK_FRACTION * top and (valid is None or valid[i])]
        out[d] = (v[keep], F[keep])
    return out


def test_stroke_peaks_match_their_definition_on_ties_zeros_and_nan():
    # every sample of 600 random records (ties, zeros, NaN, single samples), against
    # the stroke-by-stroke definition above: the same samples, exactly
    rng = np.random.default_rng(7)
    for k in range(600):
        n = int(rng.integers(1, 40))
        v = rng.integers(-3, 4, size=n).astype(float) if k % 3 == 0 else rng.normal(size=n)
        if k % 3 == 2:
            v[rng.random(n) < 0.2] = np.nan
        F = rng.normal(size=n)
        valid = rng.random(n) < 0.7 if k % 2 else None
        got, want = fvc._stroke_peaks(v, F, valid), _stroke_peaks_by_definition(v, F, valid)
        for d in (1.0, -1.0):
            assert np.array_equal(got[d][0], want[d][0]) and np.array_equal(got[d][1], want[d][1]), (v, d)


def test_peak_velocity_merges_equal_speeds_and_one_cycle():
    # 15 mm @ 6 Hz at mid, high and low position: one point per direction
    runs = []
    for off in (0, 10, -10):
        s = signals.sine(15, 6, cycles=1, offset_mm=off)  # one cycle: the rebound
        runs.append(s.__dict__ | {"F": linear_damper(s.v)})  # peak sits at both ends
    table = FVC.from_peak_velocity(runs, F_GAS)
    assert table.velocity_mm_s.size == 3
    assert table.velocity_mm_s[-1] == pytest.approx(2 * np.pi * 90)
    assert len(table.meta["points"]) == 6


def test_continuous_mean_of_branches_cancels_odd_hysteresis():
    # F = c v + m a + F_gas: the m a term is opposite on the accelerating and the
    # decelerating branch at equal |v| of a sine, so the branch mean is c v (closed form)
    s = signals.sine(20, 2, cycles=4, samples_per_cycle=4000)
    F = linear_damper(s.v, s.a, m=2.0)
    table = fvc.from_continuous(s.t, s.x, s.v, F, gas_force_N=F_GAS, n_bins=30)
    vt, ft = table.velocity_mm_s * 1e-3, table.force_N
    assert vt.size >= 25
    pos, neg = vt > 0, vt < 0
    # bin averaging of a linear law is exact except for the m a residue of unequal
    # sample counts per branch (1 sample in ~100 per bin)
    assert np.allclose(ft[pos] / vt[pos], C_REB, rtol=2e-3)
    assert np.allclose(ft[neg] / vt[neg], C_COMP, rtol=2e-3)
    assert table.gas_force_N == F_GAS
    # without averaging the branches the hysteresis would show: m a ~ 2 * 0.13 * 12.6 N
    assert np.max(np.abs(table.force(s.v) - linear_damper(s.v))) < 5.0


def test_csv_round_trip(tmp_path):
    f = FVC([-1000, -100, 0, 100, 1000], [-900, -200, 0, 400, 2500], gas_force_N=-123.5)
    p = f.to_csv(tmp_path / "fvc.csv")
    text = p.read_text()
    assert "# gas_force_N = -123.5" in text and "velocity_mm_s,force_N" in text
    g = FVC.from_csv(p)
    assert g.gas_force_N == -123.5
    assert np.array_equal(g.velocity_mm_s, f.velocity_mm_s)
    assert np.array_equal(g.force_N, f.force_N)


def test_csv_errors_name_row_and_column(tmp_path):
    p = tmp_path / "bad.csv"
    p.write_text("# gas_force_N = -100\nvelocity_mm_s,force_N\n0,0\n100,abc\n")
    with pytest.raises(MeasurementError, match=r"row 4, column 'force_N'.*not a number"):
        FVC.from_csv(p)
    p.write_text("velocity_mm_s,force_N\n0,0\n100,10\n50,20\n")
    with pytest.raises(MeasurementError, match=r"row 4, column 'velocity_mm_s'"):
        FVC.from_csv(p)


# ---------------------------------------------------------------- the fair baseline


def test_gas_force_estimate_cancels_symmetric_friction_and_valve_asymmetry():
    # closed form: F = c(v) v + F_c sign(v) + m a + F_gas with c asymmetric (3000 / 1200 N s/m);
    # at the reversals the valve term is 0, friction and m a are opposite at the two ends, so the
    # mean of the two ends is F_gas exactly; the loop mean is not (it carries the asymmetry)
    s = signals.sine(20, 2, cycles=4, samples_per_cycle=1000)
    F = linear_damper(s.v, s.a, m=2.0) + 40.0 * np.tanh(s.v / 1e-3)
    est = fvc.estimate_gas_force(s.x, s.v, F)
    assert est["reversals"] == 8
    # measured 2.6e-12 N off: the two ends mirror each other exactly on a sampled sine
    assert est["gas_force_N"] == pytest.approx(F_GAS, abs=1e-6)
    # the loop mean is off by (3000 - 1200) v_pk / pi = 144.0 N (measured 144.16 N)
    assert F.mean() - F_GAS == pytest.approx(1800 * 2 * np.pi * 2 * 0.020 / np.pi, rel=0.01)
    with pytest.raises(ValueError, match="reversal"):
        fvc.estimate_gas_force(s.x, np.abs(s.v) + 1.0, F)


@pytest.mark.parametrize("name", ["ttx25_generic", "damper_b"])
def test_fvc_from_a_models_own_run_has_no_gas_offset_at_another_preload(name, tmp_path):
    # invariant: the gas force is removed when the table is built (at the run's preload) and
    # added back at the compared run's preload, so an FVC built from the model's own run
    # predicts the model's mean force at another preload; the defect kept the gas force in the
    # table and was off by the whole gas force (-27 N for ttx25_generic at 50 psi)
    from pathlib import Path

    from damperlab import Damper
    from damperlab.io.measured import write_run_csv

    dfile = name if name != "ttx25_generic" else str(Path(__file__).parents[1] / "dampers" / "ttx25_generic.toml")
    p1, p2 = 3.447, 10.342  # bar gauge: 50 and 150 psi
    d1 = Damper.load(dfile, [f"gas.preload_bar_gauge={p1}"])
    d2 = Damper.load(dfile, [f"gas.preload_bar_gauge={p2}"])
    s = signals.sine(15, 1.5, cycles=4, samples_per_cycle=400)
    F1, F2 = d1.simulate(s.t, s.x, s.v).F, d2.simulate(s.t, s.x, s.v).F
    k = 400  # the first cycle settles
    csv = write_run_csv(tmp_path / "own.csv", s.t[k:], s.x[k:], s.v[k:], F1[k:])
    offsets = {}
    for src, kw in (("damper", dict(damper=dfile, overrides=[f"gas.preload_bar_gauge={p1}"])), ("estimate", {})):
        table = fvc.build(measured=[csv], **kw)
        removed = table.meta["gas_removed"][0]["gas_force_N"]
        if src == "damper":
            assert removed == d1.gas_force(0.0)
        else:
            # estimate vs the model's known gas force: measured -0.15 N (ttx25), +0.14 N (damper B)
            assert removed == pytest.approx(d1.gas_force(0.0), abs=0.5)
        F_fvc = table.table_force(s.v[k:]) + d2.gas_force(0.0)
        offsets[src] = float(np.mean(F_fvc - F2[k:]))
    # measured: damper 0.098 / -0.134 N, estimate 0.245 / -0.276 N (ttx25 / damper B)
    assert abs(offsets["damper"]) < 1.0 and abs(offsets["estimate"]) < 1.0
    # and the CSV header states the number removed and its source
    table.to_csv(tmp_path / "t.csv")
    head = (tmp_path / "t.csv").read_text()
    assert f"# gas_force_removed_N = {removed!r} (run own)" in head
    assert "# gas_force_source = estimated from each run" in head
    assert FVC.from_csv(tmp_path / "t.csv").meta["gas_force_source"].startswith("estimated")


def test_peak_velocity_removes_each_runs_own_gas_force():
    # closed form: runs of one linear damper at two gas forces; each run's own gas force
    # removed gives one table (the slopes are exact) whatever the preload
    runs = []
    for (A, fr), g in zip(((15, 1), (15, 6), (45, 3)), (-150.0, -300.0, -80.0)):
        s = signals.sine(A, fr, cycles=3)
        F = np.where(s.v > 0, C_REB * s.v, C_COMP * s.v) + g
        runs.append(dict(t=s.t, x=s.x, v=s.v, F=F, name=s.name, gas_force_N=g))
    table = fvc.from_peak_velocity(runs, gas_force_N=0.0)
    vt, ft = table.velocity_mm_s, table.force_N
    assert np.allclose(ft[vt > 0] / (vt[vt > 0] * 1e-3), C_REB, rtol=1e-9)
    assert np.allclose(ft[vt < 0] / (vt[vt < 0] * 1e-3), C_COMP, rtol=1e-9)
    assert [r["gas_force_N"] for r in table.meta["gas_removed"]] == [-150.0, -300.0, -80.0]


def test_saturated_strokes_are_skipped_by_both_builders():
    # a stroke whose peak sample is invalid gives no point; the continuous builder drops the
    # invalid samples (closed form: the linear law is still recovered exactly from the rest)
    s = signals.sine(15, 2, cycles=3, samples_per_cycle=2000)
    F = linear_damper(s.v)
    valid = F < 0.8 * F.max()  # the rebound peaks "clipped"
    pk = fvc.from_peak_velocity([dict(t=s.t, x=s.x, v=s.v, F=F, valid=valid)], F_GAS)
    assert not (pk.velocity_mm_s > 0).any()  # no rebound stroke survives
    ct = fvc.from_continuous(s.t, s.x, s.v, F, gas_force_N=F_GAS, valid=valid)
    pos = ct.velocity_mm_s > 0
    # valid rebound samples have v < (0.8 F_max - F_gas) / c_reb (closed form): 160.7 mm/s
    assert ct.velocity_mm_s.max() <= 1e3 * (0.8 * F.max() - F_GAS) / C_REB
    assert np.allclose(ct.force_N[pos] / (ct.velocity_mm_s[pos] * 1e-3), C_REB, rtol=2e-3)


def test_import_curves_units_and_direction(tmp_path):
    # lbf and in/s with rebound forces negative (the manufacturer chart's convention) become
    # damperlab's: rebound (+v, +F), compression (-v, -F); 1 lbf = 4.4482216152605 N, 1 in = 25.4 mm
    p = tmp_path / "c.csv"
    p.write_text(
        "direction,setting,curve_index,velocity_in_per_s,force_lbf\n"
        "compression,A,0,0,0\ncompression,A,0,2,30\ncompression,A,0,4,50\n"
        "rebound,A,0,0,0\nrebound,A,0,2,-60\nrebound,A,0,4,-90\n"
        "rebound,B,1,2,-10\ncompression,B,1,2,5\n"
    )
    f = FVC.from_curves(p, "A")
    assert np.allclose(f.velocity_mm_s, [-101.6, -50.8, 0, 50.8, 101.6])
    assert np.allclose(f.force_N, np.array([-50, -30, 0, 60, 90]) * 4.4482216152605)
    assert f.gas_force_N == 0 and f.meta["gas_removed"] == []
    with pytest.raises(MeasurementError, match="several settings"):
        FVC.from_curves(p)
    with pytest.raises(MeasurementError, match="no setting 'C'"):
        FVC.from_curves(p, "C")
    p.write_text("direction,velocity_m_s,force_N\nup,1,2\n")
    with pytest.raises(MeasurementError, match=r"row 2.*direction"):
        FVC.from_curves(p)


def test_import_real_manufacturer_curves():
    from _paths import shared_file

    p = shared_file("data", "dyno", "ohlins_ttx25", "manufacturer", "ohlins_digitized_curves_long.csv")
    if p is None:
        pytest.skip("shared TTX25 data not found")
    f = FVC.from_curves(p, "LS0_HS0")
    # a damper dissipates: rebound forces positive, compression negative, rising with speed
    # (the digitised chart is not monotone point to point, so only the signs are checked)
    assert (f.force_N[f.velocity_mm_s > 0] >= 0).all() and (f.force_N[f.velocity_mm_s < 0] <= 0).all()
    assert f.force(0.2) > f.force(0.02) > 0
