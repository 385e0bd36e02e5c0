# SPDX-License-Identifier: Apache-2.0
"""Tests of damperlab.signals: generators with analytic derivatives and the
zero-phase velocity filter.  Every expected value names its source."""

import math

import numpy as np
import pytest
from scipy.io import savemat
from scipy.signal import savgol_coeffs

from damperlab import signals
from damperlab.errors import MeasurementError
from damperlab.io.measured import read_displacement

# ---------------------------------------------------------------- generators


def test_sine_closed_form():
    s = signals.sine(15, 6, cycles=3, offset_mm=5, samples_per_cycle=400)
    w = 2 * math.pi * 6
    # closed form x = x0 + A sin(wt), v = A w cos(wt), a = -A w^2 sin(wt)
    assert np.allclose(s.x, 5e-3 + 15e-3 * np.sin(w * s.t), atol=1e-15)
    assert np.allclose(s.v, 15e-3 * w * np.cos(w * s.t), atol=1e-14)
    assert np.allclose(s.a, -15e-3 * w * w * np.sin(w * s.t), atol=1e-12)
    assert s.t.size == 3 * 400 + 1  # end point included
    assert s.t[-1] == pytest.approx(3 / 6)  # 3 periods of 1/6 s
    assert s.meta["peak_velocity_m_s"] == pytest.approx(w * 15e-3)
    assert s.name == "sine_15mm@6Hz_off+5mm"
    assert s.sample_rate_hz == pytest.approx(2400)


def test_sine_v_is_derivative_of_x():
    # invariant: v = dx/dt; central differences are O(dt^2) accurate
    s = signals.sine(8, 30, cycles=2, samples_per_cycle=2000)
    dxdt = np.gradient(s.x, s.t)
    assert np.max(np.abs(dxdt[1:-1] - s.v[1:-1])) < 1e-5 * np.max(np.abs(s.v))


def test_triangle_constant_velocity_and_peaks():
    A, V = 20.0, 0.3
    s = signals.triangle(A, V, cycles=2, offset_mm=-3, samples_per_cycle=2000, corner_fraction=0.05)
    tau = 0.05 * 2 * A * 1e-3 / V
    T = 2 * (2 * A * 1e-3 / V + tau)  # docstring: T = 2(2A/V + tau)
    assert s.meta["period_s"] == pytest.approx(T)
    assert s.t[-1] == pytest.approx(2 * T)
    # plateau speed exactly V, peaks exactly x0 +- A (closed-form parabolic corners)
    assert np.max(s.v) == pytest.approx(V, rel=1e-12)
    assert np.min(s.v) == pytest.approx(-V, rel=1e-12)
    assert np.max(s.x) == pytest.approx((-3 + A) * 1e-3, abs=1e-9)
    assert np.min(s.x) == pytest.approx((-3 - A) * 1e-3, abs=1e-9)
    assert s.x[0] == pytest.approx(-3e-3, abs=1e-12)  # starts at mid-stroke moving out
    assert s.v[0] == pytest.approx(V)
    # fraction of samples on the plateaus: 1 - 2*2tau/T
    frac = np.mean(np.isclose(np.abs(s.v), V))
    assert frac == pytest.approx(1 - 4 * tau / T, abs=2e-3)
    # v = dx/dt and a = dv/dt.  x is C1; a central difference across a jump of the
    # acceleration (V/tau) errs by at most (V/tau) dt / 2, and is exact elsewhere
    dt = s.t[1] - s.t[0]
    dxdt = np.gradient(s.x, s.t)
    err = np.abs(dxdt - s.v)[1:-1]
    assert np.max(err) < (V / tau) * dt / 2
    assert np.median(err) < 1e-12
    # v is piecewise linear: where a is the same at both ends of a step, dv/dt = a exactly
    same = s.a[1:] == s.a[:-1]
    assert np.allclose((np.diff(s.v) / np.diff(s.t))[same], s.a[:-1][same], atol=1e-6)
    assert set(np.unique(np.round(np.abs(s.a), 9))) == {0.0, round(V / tau, 9)}


def test_sweep_exact_derivatives():
    s = signals.sweep(1, 25, peak_velocity_m_s=0.1, duration_s=20, sample_rate_hz=20000)
    lnk = math.log(25)
    f = 1 * np.exp(lnk * s.t / 20)
    # amplitude A(t) = V / (2 pi f): |x| <= A(t) everywhere, touching it at the peaks
    assert np.all(np.abs(s.x) <= 0.1 / (2 * np.pi * f) + 1e-15)
    # v is dx/dt (central differences, O(dt^2))
    dxdt = np.gradient(s.x, s.t)
    assert np.max(np.abs(dxdt - s.v)[1:-1]) < 2e-5 * 0.1
    dvdt = np.gradient(s.v, s.t)
    assert np.max(np.abs(dvdt - s.a)[1:-1]) < 1e-4 * np.max(np.abs(s.a))
    # peak velocity V sqrt(1 + eps^2), eps = ln k / (2 pi f D) <= ln25/(2 pi 20)
    eps0 = lnk / (2 * np.pi * 20)
    assert 0.1 * 0.999 < np.max(np.abs(s.v)) <= 0.1 * math.sqrt(1 + eps0**2) + 1e-12


def test_sweep_frequency_law():
    # zero crossings of x follow phi(t) = 2 pi f0 D/ln k (k^(t/D) - 1): count = 2 phi(D)/(2 pi)
    s = signals.sweep(1, 25, 0.1, duration_s=10, sample_rate_hz=5000)
    n_cross = np.count_nonzero(np.diff(np.sign(s.x[1:])) != 0)
    cycles = 1 * 10 / math.log(25) * (25 - 1)
    assert n_cross == pytest.approx(2 * cycles, abs=2)


# ---------------------------------------------------------------- velocity filter


def _gain(window, polyorder, f, fs):
    """Closed form: a centred SG derivative applied to sin(wt) returns G w cos(wt),
    G = sum_k c_k sin(k w dt) / (w dt) over the symmetric taps."""
    c = savgol_coeffs(window, polyorder, deriv=1, use="dot")
    k = np.arange(window) - window // 2
    wd = 2 * np.pi * f / fs
    return float(np.sum(c * np.sin(k * wd)) / wd)


def test_from_displacement_matches_analytic_sine_without_lag():
    fs, f, A = 300.0, 1.05, 18.6e-3  # like the TTX runs
    t = np.arange(3000) / fs
    x = A * np.sin(2 * np.pi * f * t + 0.3)
    sig = signals.from_displacement(t, x, cutoff_hz=30)
    info = sig.meta["filter"]
    v_true = A * 2 * np.pi * f * np.cos(2 * np.pi * f * t + 0.3)
    G = _gain(info["window"], info["polyorder"], f, fs)
    w = info["window"] // 2
    # interior: exactly G * v_true (closed form above), G within 1e-5 of 1 at f << fc
    assert np.max(np.abs(sig.v[w:-w] - G * v_true[w:-w])) < 1e-12
    assert abs(G - 1) < 1e-5
    # whole record including the ends (polynomial fit of the end windows): 1e-4 of peak
    assert np.max(np.abs(sig.v - v_true)) < 1e-4 * A * 2 * np.pi * f
    # no phase lag: least-squares fit v = p cos + q sin of the true phase gives q/p ~ 0
    ph = 2 * np.pi * f * t + 0.3
    p, q = np.linalg.lstsq(np.column_stack((np.cos(ph), np.sin(ph))), sig.v, rcond=None)[0]
    assert abs(math.atan2(-q, p)) < 1e-7
    # a naive backward difference lags by pi f dt (here 0.011 rad): the test can see lag
    vb = np.diff(x) * fs
    pb, qb = np.linalg.lstsq(np.column_stack((np.cos(ph[1:]), np.sin(ph[1:]))), vb, rcond=None)[0]
    assert abs(math.atan2(-qb, pb)) == pytest.approx(np.pi * f / fs, rel=1e-3)
    # acceleration too: -A w^2 sin; the second-derivative taps of the same window
    # have a gain within 2e-3 of 1 at f/fc = 1/30 (away from the end windows)
    a_true = -A * (2 * np.pi * f) ** 2 * np.sin(ph)
    assert np.max(np.abs(sig.a[w:-w] - a_true[w:-w])) < 2e-3 * np.max(np.abs(a_true))


def test_filter_cutoff_is_as_documented():
    # the -3 dB point of the chosen window is near the requested cut-off
    for fs, fc in ((300, 30), (1000, 30), (2000, 100)):
        win, actual = signals.savgol_window_for_cutoff(fc, fs)
        assert win % 2 == 1
        assert actual == pytest.approx(fc, rel=0.12)
        assert _gain(win, 3, actual, fs) == pytest.approx(1 / math.sqrt(2), abs=2e-3)
    # a 30 Hz component passes at 1/sqrt(2), a 3 Hz one at > 0.9999
    win, actual = signals.savgol_window_for_cutoff(30, 1000)
    assert _gain(win, 3, 3, 1000) > 0.9999


def test_from_displacement_nonuniform_sampling():
    rng = np.random.default_rng(1)
    fs, f, A = 500.0, 2.0, 0.01
    t = np.arange(2000) / fs
    t = t + rng.uniform(-0.2, 0.2, t.size) / fs  # 20 % jitter -> resampled path
    x = A * np.sin(2 * np.pi * f * t)
    sig = signals.from_displacement(t, x, cutoff_hz=25)
    assert sig.meta["filter"]["resampled"]
    v_true = A * 2 * np.pi * f * np.cos(2 * np.pi * f * t)
    # linear interpolation error of the grid: O((w dt)^2) ~ 1e-3 of peak
    assert np.max(np.abs(sig.v[20:-20] - v_true[20:-20])) < 5e-3 * A * 2 * np.pi * f


def test_from_displacement_rejects_bad_time():
    with pytest.raises(ValueError):
        signals.from_displacement([0, 1, 1, 2], [0, 1, 2, 3])


# ---------------------------------------------------------------- readers


def _sine_record(fs=400.0, f=2.0, A=0.01, n=1600):
    t = np.arange(n) / fs
    return t, A * np.sin(2 * np.pi * f * t), A * 2 * np.pi * f * np.cos(2 * np.pi * f * t)


def test_read_displacement_csv(tmp_path):
    t, x, v = _sine_record()
    p = tmp_path / "road.csv"
    np.savetxt(p, np.column_stack((t, x * 1e3)), delimiter=",", header="time_s,displacement_mm", comments="")
    sig = read_displacement(p)
    assert np.allclose(sig.x, x, atol=1e-12)
    # whole record: the end windows (cubic fit of a sine) are the worst, < 5e-4 of peak
    assert np.max(np.abs(sig.v - v)) < 5e-4 * np.max(np.abs(v))
    assert sig.meta["columns"] == {"time": "time_s", "displacement": "displacement_mm"}
    assert sig.name == "road"


def test_read_displacement_csv_mapped_and_negated(tmp_path):
    t, x, v = _sine_record()
    p = tmp_path / "road.csv"
    np.savetxt(p, np.column_stack((t * 1e3, -x)), delimiter=",", header="ms,Pos", comments="")
    sig = read_displacement(p, columns="time_ms=ms,displacement_m=-Pos")
    assert np.allclose(sig.t, t) and np.allclose(sig.x, x)


def test_read_displacement_mat(tmp_path):
    t, x, v = _sine_record()
    p = tmp_path / "road.mat"
    savemat(p, {"time_s": t, "displacement_mm": (x * 1e3)[:, None]})
    sig = read_displacement(p)
    assert np.allclose(sig.x, x) and np.allclose(sig.t, t)
    # whole record: the end windows (cubic fit of a sine) are the worst, < 5e-4 of peak
    assert np.max(np.abs(sig.v - v)) < 5e-4 * np.max(np.abs(v))
    # explicit names, and time from a sample rate
    savemat(p, {"zr": x * 1e3})
    sig = read_displacement(p, columns={"displacement_mm": "zr"}, sample_rate_hz=400)
    assert np.allclose(sig.t, t)


def test_read_displacement_mat_errors(tmp_path):
    p = tmp_path / "bad.mat"
    savemat(p, {"time_s": np.arange(5.0), "foo": np.arange(5.0)})
    with pytest.raises(MeasurementError, match="no displacement variable"):
        read_displacement(p)
    xs = np.arange(5.0)
    xs[3] = np.nan
    savemat(p, {"time_s": np.arange(5.0), "x_mm": xs})
    with pytest.raises(MeasurementError, match=r"row 4, column 'x_mm'"):
        read_displacement(p)


def test_read_displacement_rpc3(tmp_path):
    """An RPC III drive file: one channel, or the displacement among several (by name or by
    ``columns``), in the file's unit.  Expected values: the written record, within the
    int16 quantisation of the file (peak / 32752), and the channel as rpc3-file (an
    independent reader, in the test extras) decodes it."""
    from damperlab.io import rpc3 as rpc

    t, x, v = _sine_record()
    dt = float(t[1] - t[0])
    p = rpc.write_rsp(tmp_path / "drive.rsp", (x * 1e3)[:, None], dt, names=["Stroke"], units="mm")
    sig = read_displacement(p)
    q = np.max(np.abs(x)) / 32752  # m, one step of the int16 quantisation
    assert np.max(np.abs(sig.x - x)) <= 0.5 * q * 1.001 and np.allclose(sig.t, t, rtol=0, atol=1e-12)
    assert sig.meta["columns"]["displacement"] == "Stroke (mm)"
    import rpc3  # rpc3-file: no silent skip

    chans, _ = rpc3.read(str(p))  # float32 values: equal to 2 float32 steps of the peak
    assert np.allclose(chans[0].data[: x.size] * 1e-3, sig.x, rtol=0, atol=2**-22 * np.max(np.abs(x)))
    # two channels in inches and N: the displacement by name, or named by columns, negated
    p2 = rpc.write_rsp(tmp_path / "two.rsp", np.c_[x / 0.0254, 3 * x], dt, names=["LVDT 1", "Load"], units=["in", "N"])
    with pytest.raises(
        MeasurementError,
        match=r"no displacement channel; channels are LVDT 1 \(in\), Load \(N\); name one with columns \(e.g. .displacement=LVDT 1 \(in\).\)",
    ):
        read_displacement(p2)
    sig = read_displacement(p2, columns={"displacement": "-LVDT 1 (in)"})
    assert np.max(np.abs(sig.x + x)) <= 0.5 * q * 1.001


def test_road_reads_an_rpc3_drive_file(tmp_path, capsys):
    """``damperlab road`` takes an RPC III drive file and gives the force the CSV of the same
    record gives (the same samples, to the int16 quantisation: a 5e-5 relative bound on the
    RMS force; measured 6.6e-6)."""
    import json

    from damperlab.cli import main
    from damperlab.io import rpc3 as rpc

    t, x, _ = _sine_record()
    p = rpc.write_rsp(tmp_path / "drive.rsp", (x * 1e3)[:, None], float(t[1] - t[0]), names=["Stroke"], units="mm")
    c = tmp_path / "drive.csv"
    c.write_text("time_s,displacement_mm\n" + "".join(f"{float(a)!r},{float(b)!r}\n" for a, b in zip(t, x * 1e3)))
    out = {}
    for name, f in (("rsp", p), ("csv", c)):
        assert main(["road", "damper_b", "--input", str(f), "--out", str(tmp_path / name), "--json"]) == 0
        out[name] = json.loads(capsys.readouterr().out)
    assert out["rsp"]["simulated_s"] == out["csv"]["simulated_s"]
    assert abs(out["rsp"]["rms_force_N"] / out["csv"]["rms_force_N"] - 1) < 5e-5
