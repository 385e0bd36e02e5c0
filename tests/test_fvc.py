"""Tests of damperlab.fvc: the force-velocity table baseline."""

import numpy as np
import pytest

from damperlab import fvc, signals
from damperlab.errors import MeasurementError
from damperlab.fvc import FVC

C_REB, C_COMP, F_GAS = 3000.0, 1200.0, -150.0     # N s/m, N s/m, N (synthetic damper)


def linear_damper(v, a=None, m=0.0):
    """Closed-form synthetic damper: F = c(v) v + m a + F_gas, c asymmetric."""
    F = np.where(v > 0, C_REB * v, C_COMP * v) + F_GAS
    return F if a is None else F + m * a


def test_force_interpolation_and_gas():
    f = FVC([-500, 0, 500, 1000], [-400, 0, 1000, 1500], gas_force_N=-100)
    # table velocities in mm/s, input in m/s
    assert f.force(0.25) == pytest.approx(500 - 100)
    assert f.force(0.0) == pytest.approx(-100)              # at rest: the gas force only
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
    assert vt.size == 2 * 4 + 1                             # 4 runs x 2 directions + (0, 0)
    assert ft[vt == 0] == 0.0
    # the slope of each point is c (closed form: F(v_peak) - F_gas = c v_peak)
    assert np.allclose(ft[vt > 0] / (vt[vt > 0] * 1e-3), C_REB, rtol=1e-9)
    assert np.allclose(ft[vt < 0] / (vt[vt < 0] * 1e-3), C_COMP, rtol=1e-9)
    # peak velocities are 2 pi f A
    assert np.allclose(sorted(vt[vt > 0]), sorted(2 * np.pi * np.array([15, 90, 120, 135])))
    # the FVC with the gas force reproduces the damper at any velocity in range
    v = np.linspace(-0.8, 0.8, 101)
    assert np.allclose(table.force(v), linear_damper(v), atol=1e-6)


def test_peak_velocity_merges_equal_speeds_and_one_cycle():
    # 15 mm @ 6 Hz at mid, high and low position: one point per direction
    runs = []
    for off in (0, 10, -10):
        s = signals.sine(15, 6, cycles=1, offset_mm=off)      # one cycle: the rebound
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
