# SPDX-License-Identifier: Apache-2.0
"""Tests of damperlab.vehicle and damperlab.vehicle.road: the four-post rig and its inputs.

Every expected number names its source: a closed form, numpy's modal analysis, the
ISO 2631-1 table, an invariant, or the other coupling of the same core.
"""

import json
from pathlib import Path

import numpy as np
import pytest

from _paths import shared_file
from damperlab import vehicle
from damperlab.errors import DefinitionError, MeasurementError
from damperlab.model import Damper
from damperlab.vehicle import road

ROOT = Path(__file__).resolve().parents[1]
CAR = ROOT / "vehicles" / "passenger_car.toml"
DATA = Path(__file__).resolve().parent / "data"


def crg_path():
    return shared_file("data", "road", "belgian_block.crg")


needs_crg = pytest.mark.skipif(crg_path() is None, reason="shared OpenCRG belgian_block.crg not found")


def fmu_available():
    """FMPy is installed and a C compiler can build the FMU binary."""
    import importlib.util
    import shutil

    return importlib.util.find_spec("fmpy") is not None and shutil.which("cc") is not None


@pytest.fixture(scope="module")
def car():
    return vehicle.Vehicle.load(CAR)


@pytest.fixture(scope="module")
def dampers():
    return [Damper.load("damper_a"), Damper.load("damper_b")]


@pytest.fixture(scope="module")
def fmu_dir(tmp_path_factory):
    return tmp_path_factory.mktemp("fmus")


# ------------------------------------------------------------------ analytic checks


def quarter_car_tf(f, ms, mu, k, c, kt, ct):
    """Closed-form quarter-car transmissibility (body Z/R, wheel W/R) from the two
    equations of motion in Laplace form (e.g. Gillespie, Fundamentals of Vehicle
    Dynamics, ch. 5): (ms s2 + c s + k) Z = (c s + k) W and
    (mu s2 + (c + ct) s + k + kt) W = (c s + k) Z + (ct s + kt) R."""
    s = 2j * np.pi * f
    Pb = ms * s**2 + c * s + k
    W = (ct * s + kt) * Pb / (Pb * (mu * s**2 + (c + ct) * s + k + kt) - (c * s + k) ** 2)
    return (c * s + k) / Pb * W, W


def test_quarter_car_sweep_matches_closed_form():
    ms, mu, k, kt, ct, c, mr = 300.0, 40.0, 25e3, 230e3, 100.0, 1800.0, 0.85
    v = vehicle.Vehicle.quarter_car(ms, mu, k, kt, ct, mr)
    # 0.5-35 Hz so that 1-25 Hz sits inside the swept band; faded, then at rest (ring-out)
    inp = road.sweep(0.5, 35.0, 0.1, 40.0, 1000.0, fade_s=0.5, rest_s=4.0)
    res = vehicle.simulate(v, [vehicle.LinearDamper(c)], inp, 1e-3)  # linear damper co-simulated at 1 ms
    f = np.geomspace(1.0, 25.0, 60)
    ff, Hb = vehicle.frequency_response(res.t, res.r[:, 0], res.q[:, 0] - res.q[0, 0], f)
    _, Hw = vehicle.frequency_response(res.t, res.r[:, 0], res.q[:, 1] - res.q[0, 1], f)
    Zc, Wc = quarter_car_tf(ff, ms, mu, k, c * mr**2, kt, ct)
    eb = np.abs(np.abs(Hb) / np.abs(Zc) - 1)
    ew = np.abs(np.abs(Hw) / np.abs(Wc) - 1)
    print(f"quarter car vs closed form, 1-25 Hz: body max {eb.max():.2%}, wheel max {ew.max():.2%}")
    assert eb.max() < 0.01 and ew.max() < 0.01


def test_full_vehicle_eigenfrequencies_match_numpy_modal(car):
    # undamped (c = 0, tyre damping 0): free vibration after a short bump on each post
    data = __import__("tomllib").loads(CAR.read_text())
    for ax in data["axle"].values():
        ax["tyre_damping_N_s_m"] = 0.0
    v = vehicle.Vehicle.from_dict(data)
    fs, T = 1000.0, 60.0
    t = np.arange(int(T * fs) + 1) / fs
    r = np.zeros((t.size, 4))
    rd = np.zeros_like(r)
    for j, t0 in enumerate((0.10, 0.13, 0.17, 0.22)):  # staggered bumps excite every mode
        tau = (t - t0) / 0.03
        m = (tau >= 0) & (tau <= 1)
        r[m, j] = 0.01 * 0.5 * (1 - np.cos(2 * np.pi * tau[m]))
        rd[m, j] = 0.01 * np.pi / 0.03 * np.sin(2 * np.pi * tau[m])
    res = vehicle.simulate(v, [vehicle.LinearDamper(0.0) for _ in range(4)], road.PostInput(t, r, rd, "bumps"), 1e-3)
    mats = v.matrices()
    w2, vecs = np.linalg.eig(np.linalg.solve(mats["M"], mats["K"]))
    order = np.argsort(w2.real)
    f_np = np.sqrt(w2.real[order]) / (2 * np.pi)
    modal = np.linalg.solve(vecs[:, order].real, (res.q - res.q_eq).T).T  # modal coordinates
    sel = res.t > 0.5
    win = np.hanning(sel.sum())
    f_sim = []
    for i in range(7):
        Y = np.abs(np.fft.rfft(modal[sel, i] * win, 8 * sel.sum()))
        ff = np.fft.rfftfreq(8 * sel.sum(), 1 / fs)
        k = int(np.argmax(Y[1:])) + 1
        a, b, c = np.log(Y[k - 1 : k + 2])
        f_sim.append(ff[k] + 0.5 * (a - c) / (a - 2 * b + c) * (ff[1] - ff[0]))
    f_sim = np.array(f_sim)
    print("numpy modal (Hz):", np.round(f_np, 3), "\nsimulated  (Hz):", np.round(f_sim, 3))
    assert np.max(np.abs(f_sim / f_np - 1)) < 0.01


def test_wk_weighting_matches_iso8041_transfer_function():
    # source: the Wk parameters of ISO 8041 / ISO 2631-1 Annex A (f1 = 0.4, f2 = 100, f3 = f4 = 12.5,
    # Q4 = 0.63, f5 = 2.37, Q5 = 0.91, f6 = 3.35, Q6 = 0.91 Hz, as reproduced in the Larson Davis
    # HVM200 manual, table 3.1); the four factors evaluated here from those published numbers
    f = np.logspace(np.log10(0.3), np.log10(50.0), 40)
    s = 2j * np.pi * f
    w = lambda fc: 2 * np.pi * fc  # noqa: E731
    hp = s**2 / (s**2 + w(0.4) * s / (1 / np.sqrt(2)) + w(0.4) ** 2)
    lp = w(100) ** 2 / (s**2 + w(100) * s / (1 / np.sqrt(2)) + w(100) ** 2)
    av = (1 + s / w(12.5)) / (1 + s / (0.63 * w(12.5)) + (s / w(12.5)) ** 2)
    # upward step: gain (f5/f6)^2 = 0.5 at low frequency, 1 at high frequency
    up = (s**2 + w(2.37) * s / 0.91 + w(2.37) ** 2) / (s**2 + w(3.35) * s / 0.91 + w(3.35) ** 2)
    H = np.abs(hp * lp * av * up)
    assert np.allclose(np.abs(vehicle.wk_weighting(f)), H, rtol=1e-9)


def test_wk_weighting_matches_iso2631_table():
    # ISO 2631-1:1997 table 3, Wk (factor) at the nominal 1/3-octave band centres (values as
    # commonly reproduced; they agree with the transfer function above to 0.2 %)
    table = {
        0.5: 0.418,
        1.0: 0.482,
        2.0: 0.531,
        4.0: 0.967,
        6.3: 1.054,
        8.0: 1.036,
        10.0: 0.988,
        16.0: 0.768,
        25.0: 0.513,
        31.5: 0.405,
    }
    f = np.array(list(table))
    got = np.abs(vehicle.wk_weighting(f))
    assert np.allclose(got, list(table.values()), rtol=2e-3)  # table has 3 digits


# ------------------------------------------------------------------ couplings


def _rel_rms(a, b):
    return float(np.sqrt(np.mean((a - b) ** 2)) / np.sqrt(np.mean((a - a.mean()) ** 2)))


@pytest.fixture(scope="module")
def sweep_in():
    return road.sweep(1.0, 25.0, 0.1, 15.0, 1000.0)


@pytest.mark.skipif(not fmu_available(), reason="damperlab.fmu.export or FMPy not available")
def test_native_vs_fmu_sweep_and_belgian_block(car, dampers, fmu_dir, sweep_in):
    inputs = {"sweep": sweep_in}
    if crg_path() is not None:
        inputs["belgian block"] = road.from_crg(crg_path(), 3.0, 5.0, car.wheelbase_m, car.track_m, cutoff_hz=30)
    errs = {}
    for name, inp in inputs.items():
        nat = vehicle.run(car, dampers, inp, "native", 1.0)
        fm = vehicle.run(car, dampers, inp, "fmu", 1.0, input_derivatives=True, fmu_dir=fmu_dir)
        fm5 = vehicle.run(car, dampers, inp, "fmu", 5.0, input_derivatives=False, fmu_dir=fmu_dir)
        nat5 = vehicle.run(car, dampers, inp, "native", 5.0)
        a_nat = nat.body_acceleration
        e1 = abs(fm.metrics["body_acceleration_rms_m_s2"] / nat.metrics["body_acceleration_rms_m_s2"] - 1)
        e5 = abs(fm5.metrics["body_acceleration_rms_m_s2"] / nat.metrics["body_acceleration_rms_m_s2"] - 1)
        # time-history error against native at 1 ms, on the common 5 ms grid
        t5 = fm5.t
        h1 = _rel_rms(a_nat, fm.body_acceleration)
        h5 = _rel_rms(np.interp(t5, nat.t, a_nat), fm5.body_acceleration)
        h5n = _rel_rms(np.interp(t5, nat.t, a_nat), nat5.body_acceleration)
        print(
            f"{name}: fmu 1 ms + input derivatives: RMS differs by {e1:.2%} (history {h1:.2%}); "
            f"fmu 5 ms without derivatives: RMS {e5:.2%} (history {h5:.2%}); native 5 ms: history {h5n:.2%}"
        )
        errs[name] = e1
    # native and fmu coupling give the same body acceleration within 1 % RMS at 1 ms
    # with input derivatives (both step through dl_solver_cosim_step, so they agree to round-off)
    for name, e in errs.items():
        assert e < 0.01, (name, e)


def test_native_fvc_linear_run_and_report(car, dampers, tmp_path, sweep_in):
    # physical vs FVC of damper B on the rear posts (the thesis's rear-axle test, 3.7)
    db = dampers[1]
    inp = road.sweep(1.0, 25.0, 0.1, 15.0, 1000.0, posts=("RL", "RR"))
    res = {c: vehicle.run(car, [db], inp, c) for c in ("native", "fvc", "linear")}
    path = vehicle.write(res, tmp_path / "rep")
    html = path.read_text()
    for fig in ("time histories", "transmissibility", "spectra"):
        assert fig in html
    assert "Where fvc differs from native" in html and "data-root-id" in html  # interactive figures
    rows = vehicle.compare_bands(res["native"], res["fvc"])
    worst = sorted(rows, key=lambda r: -abs(r["diff_pct"]))[:4]
    for w in worst:
        print(
            f"damper B physical vs FVC: {w['output']} {w['band_hz'][0]:g}-{w['band_hz'][1]:g} Hz: "
            f"{w['diff_pct']:+.1f} %"
        )
    # the two are the same damper at low frequency: body heave band within a few percent
    body = [r for r in rows if r["output"].startswith("body") and r["band_hz"] == [0.5, 2.0]][0]
    assert abs(body["diff_pct"]) < 10
    assert max(abs(r["diff_pct"]) for r in rows) > 1.0  # and they do differ somewhere
    s = json.loads((tmp_path / "rep" / "summary.json").read_text())
    assert set(s) >= {"native", "fvc", "linear", "bands_vs_native"}


# ------------------------------------------------------------------ equilibrium and drift


def test_equilibrium_at_rest_has_no_wave(car, dampers):
    t = np.arange(2001) * 1e-3
    z = np.zeros((t.size, 4))
    res = vehicle.run(car, dampers, road.PostInput(t, z, z, "rest"), "native")
    # invariant: started at the static equilibrium with the gas forces, nothing moves
    assert np.max(np.abs(res.body_acceleration)) < 1e-3
    assert np.ptp(res.x_d, axis=0).max() < 1e-6
    rise = res.equilibrium["body_rise_from_gas_mm"]
    print(f"body rise from the gas forces: {rise:.2f} mm")
    assert rise > 0  # gas forces push the body up (negative = pushes out)


def test_no_drift_over_60s_random_road(car, dampers):
    inp = road.iso8608("C", 20.0, 60.0, car.wheelbase_m, car.track_m, seed=3)
    res = vehicle.run(car, dampers, inp, "native")
    wheel, body = res.post_relative()
    nb = 3
    w_eq = res.q_eq[nb:] - res.r[0]
    b_eq = res.q_eq[:nb] @ car.matrices()["T"].T - res.r[0]
    n = int(10.0 / res.comm_step_s)
    means_w = np.array([wheel[i : i + n].mean(axis=0) for i in range(0, wheel.shape[0] - n + 1, n)])
    means_b = np.array([body[i : i + n].mean(axis=0) for i in range(0, body.shape[0] - n + 1, n)])
    print("10 s means of wheel-post (mm):", np.round((means_w - w_eq) * 1e3, 3).tolist())
    print("10 s means of body-post (mm):", np.round((means_b - b_eq) * 1e3, 2).tolist())
    print(f"60 s random road, native: {res.wall_time_s:.1f} s wall")
    # bounded: the mean tyre deflection stays within 0.5 mm of the equilibrium; the mean body-post
    # displacement settles in the first window (the dampers' asymmetry, rebound > compression, pulls the
    # body down on a rough road: "jacking down") and then moves by less than 2 mm over the 60 s
    assert np.max(np.abs(means_w - w_eq)) < 0.5e-3
    assert np.max(np.abs(means_b - b_eq)) < 15e-3
    assert np.ptp(means_b, axis=0).max() < 2e-3


# ------------------------------------------------------------------ inputs


def test_iso8608_psd_coherence_and_delay():
    inp = road.iso8608("D", 20.0, 200.0, 2.7, 1.55, sample_rate_hz=200.0, seed=1, fade_s=0.0)
    from scipy.signal import csd, welch

    fs = 200.0
    f, P = welch(inp.r[:, 0], fs=fs, nperseg=4096)
    n = f / 20.0
    m = (n > 0.05) & (n < 2.0)
    Gd = P[m] * 20.0  # spatial PSD G_d(n) = V G(f)
    G0 = np.exp(np.mean(np.log(Gd * (n[m] / 0.1) ** 2)))
    print(f"class D: fitted G_d(n0) = {G0 * 1e6:.0f}e-6 m3 (ISO 8608 geometric mean 1024e-6)")
    assert 0.8 < G0 / 1024e-6 < 1.25
    # rear = front delayed by wheelbase / speed (exact: the same samples shifted)
    k = int(round(2.7 / 20.0 * fs))
    assert (
        np.allclose(inp.r[k:, 2], inp.r[:-k, 0], atol=2e-4 * np.std(inp.r[:, 0]) + 1e-6)
        or np.corrcoef(inp.r[k:, 2], inp.r[:-k, 0])[0, 1] > 0.999
    )
    # velocity consistent with displacement (central difference, sampled well above 2.83 * 20 = 57 Hz)
    fine = road.iso8608("D", 20.0, 5.0, 2.7, 1.55, sample_rate_hz=4000.0, seed=1, fade_s=0.0)
    assert np.allclose(np.gradient(fine.r[:, 0], 1 / 4000.0)[1:-1], fine.rd[1:-1, 0], atol=0.01 * np.std(fine.rd[:, 0]))
    _, Pxy = csd(inp.r[:, 0], inp.r[:, 1], fs=fs, nperseg=4096)
    coh = np.abs(Pxy) ** 2 / (P * welch(inp.r[:, 1], fs=fs, nperseg=4096)[1])
    assert coh[(n > 0.05) & (n < 0.1)].mean() > 0.7 and coh[(n > 1.0) & (n < 2.0)].mean() < 0.3


@needs_crg
def test_crg_reader_belgian_block():
    c = road.read_crg(crg_path())
    assert c.z.shape == (1001, 341)  # 10 m x 3.4 m on a 1 cm grid (PROVENANCE.md)
    assert np.nanmax(np.abs(np.diff(c.z, axis=0))) < 0.05  # no misaligned records left
    print("CRG warnings:", c.warnings)
    ref = np.loadtxt(DATA / "belgian_block_tracks.csv", delimiter=",", comments="#", skiprows=5)
    assert np.allclose(c.track(0.775), ref[:, 1], atol=1e-6) and np.allclose(c.track(-0.775), ref[:, 2], atol=1e-6)
    G0, cls = road.spatial_psd_class(c.u, road.crg_tracks(c, 1.55)[0])
    print(f"Belgian block left track: G_d(n0) ~ {G0 * 1e6:.0f}e-6 m3, ISO 8608 class {cls}")
    assert cls in "DEF"  # a rough pavé, not a motorway


def test_crg_sample_csv_gives_a_post_input(tmp_path):
    ref = np.loadtxt(DATA / "belgian_block_tracks.csv", delimiter=",", comments="#", skiprows=5)
    z = np.stack([ref[:, 1], ref[:, 2]], axis=1)
    hdr = [
        "$CT",
        "test grid from the committed sample",
        "$",
        "$ROAD_CRG",
        "reference_line_start_u = 0.0",
        "reference_line_end_u = 10.0",
        "reference_line_increment = 0.01",
        "long_section_v_right = -0.775",
        "long_section_v_left = 0.775",
        "long_section_v_increment = 1.55",
        "$",
        "$KD_DEFINITION",
        "#:LRFI",
        "U:reference line u,m,0.000,0.010",
        "D:long section 1,m",
        "D:long section 2,m",
        "$",
        "$" * 72,
    ]
    p = tmp_path / "sample.crg"
    p.write_text("\n".join(hdr) + "\n" + "\n".join(f"{a:.6f} {b:.6f}" for b, a in z) + "\n")
    inp = road.from_crg(p, 3.0, 4.0, 2.7, 1.55)
    assert inp.r.shape == (4001, 4) and np.all(np.isfinite(inp.rd))
    k = int(round(2.7 / 3.0 * 1000))
    assert np.corrcoef(inp.r[k:, 2], inp.r[:-k, 0])[0, 1] > 0.99  # wheelbase delay


def test_rsp_roundtrip_and_cross_check(tmp_path):
    t = np.arange(5000) * 2e-3
    x = np.stack([10 * np.sin(2 * np.pi * f * t) for f in (1.0, 1.5, 2.0, 3.0)], axis=1)  # mm
    p = road.write_rsp(tmp_path / "drive.rsp", x, 2e-3, units="mm")
    d = road.read_rsp(p)
    assert d["names"] == list(road.POSTS) and d["dt"] == 2e-3
    assert np.allclose(d["data"], x, atol=10 / 32752)  # int16 quantisation
    inp = road.from_rsp(p, fade_s=0.0)
    assert np.allclose(inp.r[:, 0], (x[:, 0] - x[0, 0]) * 1e-3, atol=2e-5)
    import rpc3  # rpc3-file, an independent RPC III reader, is in the test extras: no silent skip

    chans, _ = rpc3.read(str(p))
    assert np.allclose(chans[0].data[:5000], d["data"][:, 0], atol=1e-9)


def test_csv_input(tmp_path):
    t = np.arange(2000) * 1e-3
    p = tmp_path / "posts.csv"
    with p.open("w") as f:
        f.write("time_s,FL_mm,FR_mm,RL_mm,RR_mm\n")
        for ti in t:
            f.write(f"{ti},{5 * np.sin(6 * ti)},{5 * np.sin(6 * ti)},{0.0},{0.0}\n")
    inp = road.from_csv(p, fade_s=0.0)
    assert np.allclose(inp.rd[100:-100, 0], 0.03 * np.cos(6 * t[100:-100]), atol=1e-3)


# ------------------------------------------------------------------ bad input


def test_bad_vehicle_definitions():
    data = __import__("tomllib").loads(CAR.read_text())
    bad = json.loads(json.dumps(data))
    bad["body"]["sprung_mass_kg"] = -1350.0
    with pytest.raises(DefinitionError, match="body.sprung_mass_kg.*positive"):
        vehicle.Vehicle.from_dict(bad, "car.toml")
    bad = json.loads(json.dumps(data))
    bad["axle"]["rear"]["damper_motion_ratio"] = 0.0
    with pytest.raises(DefinitionError, match="axle.rear.damper_motion_ratio.*motion ratio of 0"):
        vehicle.Vehicle.from_dict(bad, "car.toml")
    bad = json.loads(json.dumps(data))
    del bad["axle"]["front"]["tyre_stiffness_N_mm"]
    with pytest.raises(DefinitionError, match="tyre_stiffness_N_mm.*missing"):
        vehicle.Vehicle.from_dict(bad, "car.toml")


def test_bad_road_files_and_speed(tmp_path):
    p = tmp_path / "bad.crg"
    p.write_bytes(b"this is not a road\n")
    with pytest.raises(road.RoadError, match="not an OpenCRG file"):
        road.read_crg(p)
    with pytest.raises(road.RoadError, match="cannot read"):
        road.read_crg(tmp_path / "missing.crg")
    q = tmp_path / "bad.rsp"
    q.write_bytes(b"\0" * 1024)
    with pytest.raises(MeasurementError, match="not an RPC III file"):
        road.read_rsp(q)
    good = road.write_rsp(tmp_path / "trunc.rsp", np.ones((3000, 4)), 1e-3)
    good.write_bytes(good.read_bytes()[:-100])
    with pytest.raises(MeasurementError, match="truncated"):
        road.read_rsp(good)
    with pytest.raises(road.RoadError, match="speed_m_s must be a positive"):
        road.iso8608("C", 0.0)
    if crg_path() is not None:
        with pytest.raises(road.RoadError, match="speed_m_s must be a positive"):
            road.from_crg(crg_path(), 0.0)
    with pytest.raises(road.RoadError, match="road class"):
        road.iso8608("Q", 20.0)


def test_stroke_end_is_a_clear_error(car, dampers):
    inp = road.sine(60.0, 1.2, 3.0)
    with pytest.raises(vehicle.RigError, match="end of its stroke"):
        vehicle.run(car, dampers, inp, "fvc")


# ------------------------------------------------------------------ CLI


def test_cli_rig_json(tmp_path, capsys):
    from damperlab.cli import main

    rc = main(
        [
            "rig",
            str(CAR),
            "--damper",
            "damper_a,damper_b",
            "--coupling",
            "fvc",
            "--compare",
            "linear",
            "--input",
            "iso8608:C@20",
            "--duration-s",
            "3",
            "--out",
            str(tmp_path / "o"),
            "--json",
        ]
    )
    assert rc == 0
    out = json.loads(capsys.readouterr().out)
    for k in (
        "body_acceleration_rms_m_s2",
        "body_acceleration_weighted_rms_m_s2",
        "dynamic_wheel_load_rel_rms",
        "damper_travel_range_mm",
        "wall_time_s",
    ):
        assert k in out
    assert set(out["dynamic_wheel_load_rel_rms"]) == set(road.POSTS)
    assert (tmp_path / "o" / "report.html").is_file()
    rc = main(["rig", str(CAR), "--damper", "damper_a", "--input", "iso8608:C@0", "--out", str(tmp_path / "p")])
    assert rc == 2
