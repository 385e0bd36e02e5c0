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


# ------------------------------------------------------------------ tyre lift-off, end stops, top mount


def post_drop(depth_m, duration_s, total_s, up=False, fs=1000.0):
    """Rear-left post: a half-cosine drop (or, ``up``, a full-cosine bump) then at rest."""
    t = np.arange(int(total_s * fs) + 1) / fs
    tau = np.clip(t / duration_s, 0.0, 1.0)
    moving = t < duration_s
    if up:
        x = depth_m * 0.5 * (1 - np.cos(2 * np.pi * tau))
        xd = np.where(moving, depth_m * np.pi / duration_s * np.sin(2 * np.pi * tau), 0.0)
    else:
        x = -depth_m * 0.5 * (1 - np.cos(np.pi * tau))
        xd = np.where(moving, -depth_m * np.pi / (2 * duration_s) * np.sin(np.pi * tau), 0.0)
    r = np.zeros((t.size, 4))
    rd = np.zeros_like(r)
    r[:, 2], rd[:, 2] = x, xd
    return road.PostInput(t, r, rd, "drop" if not up else "bump")


QC = dict(ms=300.0, mu=40.0, k=25e3, kt=230e3, mr=0.85)


def test_wheel_lifts_off_and_the_car_falls_freely():
    q = QC
    v = vehicle.Vehicle.quarter_car(q["ms"], q["mu"], q["k"], q["kt"], 100.0, q["mr"])
    # the post drops 100 mm in 80 ms: peak downward acceleration 77 m/s2, far above g
    res = vehicle.simulate(v, [vehicle.LinearDamper(1500.0)], post_drop(0.1, 0.08, 1.5), 1e-3)
    air = ~res.contact[:, 0]
    assert air.any() and res.contact[-1, 0]  # it lifted off and landed again
    # the tyre carries no tension: every sample >= 0 (the linear tyre of before pulled to -2.9 kN here)
    assert res.tyre_load.min() >= 0.0
    assert np.all(res.tyre_load[air] == 0.0)
    # closed form: off the ground only internal forces (spring, damper) act on the car, so its
    # centre of mass falls freely, z(t) = z0 + v0 t - g t^2 / 2, from the first airborne sample
    ms, mu = q["ms"], q["mu"]
    zc = (ms * res.q[:, 0] + mu * res.q[:, 1]) / (ms + mu)
    vc = (ms * res.qd[:, 0] + mu * res.qd[:, 1]) / (ms + mu)
    idx = np.flatnonzero(air)
    runs = np.split(idx, np.flatnonzero(np.diff(idx) > 1) + 1)
    worst = 0.0
    for run in runs:
        a, b = run[0], run[-1]  # steps a..b are airborne from start to end (b + 1 lands within its step)
        tt = res.t[a : b + 1] - res.t[a]
        worst = max(worst, np.max(np.abs(zc[a : b + 1] - (zc[a] + vc[a] * tt - vehicle.G / 2 * tt**2))))
    print(
        f"airborne {air.sum()} samples in {len(runs)} flight(s); free fall of the centre of mass: max error {worst:.1e} m"
    )
    assert worst < 1e-12  # measured 2e-17: the airborne steps are exact (expm)
    # the JSON's time off the ground counts the same steps
    assert res.metrics["wheel_lift_time_s"]["RL"] == pytest.approx(air[:-1].sum() * 1e-3)
    assert res.metrics["wheel_lift_fraction"]["RL"] == pytest.approx(air.mean())


def stops_energy(res, q, stops, potential=None):
    """Energy of the undamped quarter car: kinetic + spring + tyre + stop (design coordinates:
    gravity and the preloads cancel; off the post the tyre's potential continues as F_static d)."""
    z, w, zd, wd = res.q[:, 0], res.q[:, 1], res.qd[:, 0], res.qd[:, 1]
    s = z - w
    x = q["mr"] * s
    d = w - res.r[:, 0]
    fst = (q["ms"] + q["mu"]) * vehicle.G
    vt = np.where(d < fst / q["kt"], 0.5 * q["kt"] * d**2, fst * d - 0.5 * fst**2 / q["kt"])
    if potential is None:  # linear stops: 1/2 k d^2 beyond each touch point
        vs = 0.5 * stops.bump_N_m * np.minimum(x - stops.bump_x_m, 0.0) ** 2
        vs += 0.5 * stops.rebound_N_m * np.maximum(x - stops.rebound_x_m, 0.0) ** 2
    else:
        vs = potential(x)
    return 0.5 * q["ms"] * zd**2 + 0.5 * q["mu"] * wd**2 + 0.5 * q["k"] * s**2 + vt + vs


def test_end_stops_and_lift_off_conserve_energy():
    q = QC
    stops = vehicle.Stops(-0.02, 100e3, 0.02, 100e3)  # 100 N/mm stops 20 mm either side of mid-stroke
    v = vehicle.Vehicle.quarter_car(q["ms"], q["mu"], q["k"], q["kt"], 0.0, q["mr"])
    # a 60 mm bump in 50 ms throws the wheel into the bump stop; undamped (c = 0, no tyre damping),
    # the car then bounces between both stops and off the post
    res = vehicle.simulate(v, [vehicle.LinearDamper(0.0, stops=stops)], post_drop(0.06, 0.05, 3.0, up=True), 1e-3)
    m = res.metrics
    print(
        f"bump stop {m['bump_stop_time_s']['RL']:.3f} s, rebound stop {m['rebound_stop_time_s']['RL']:.3f} s, "
        f"off the post {m['wheel_lift_time_s']['RL']:.3f} s, {res.switch_events} switches, "
        f"peak stop force {m['stop_force_max_N']['RL']:.0f} N"
    )
    assert min(m["bump_stop_time_s"]["RL"], m["rebound_stop_time_s"]["RL"], m["wheel_lift_time_s"]["RL"]) > 0.1
    assert res.tyre_load.min() >= 0.0
    # the stop force is the stop's spring beyond its touch point, on every sample
    x = res.x_d[:, 0]
    assert np.allclose(res.F_stop[:, 0], stops.force(x), atol=1e-9 * 100e3)
    # invariant: once the post is at rest the energy stays (exact steps between switches; each
    # switch located within its step by the secant of the switching function)
    E = stops_energy(res, q, stops)
    after = res.t > 0.05 + 1e-9
    drift = np.ptp(E[after]) / np.mean(E[after])
    print(f"energy after the bump {np.mean(E[after]):.1f} J, spread {drift:.3%} over 3 s")
    assert drift < 0.005  # measured 0.22 % (0.05 % per second of bouncing, ~2.6 % without locating switches)


def curve_force(depth, d_pts, f_pts):
    """The force (N) of a stop curve at deflection(s) ``depth`` (m): np.interp through (0, 0)
    and the points, extrapolated with the last segment's rate (the curve as the definition
    states it, evaluated independently of the rig's ramps)."""
    d_pts, f_pts = np.r_[0.0, d_pts], np.r_[0.0, f_pts]
    slope = (f_pts[-1] - f_pts[-2]) / (d_pts[-1] - d_pts[-2])
    return np.where(depth <= d_pts[-1], np.interp(depth, d_pts, f_pts), f_pts[-1] + slope * (depth - d_pts[-1]))


def curve_potential(x_touch, d_pts, f_pts, sign):
    """The elastic energy (J) of a stop whose force is the piecewise-linear curve through
    (0, 0) and the points (deflection m, force N), the last rate continuing: the integral of
    the curve, by the trapezoid rule on a grid through every breakpoint (exact for a
    piecewise-linear force), then linear between grid points (0.05 mm apart)."""
    grid = np.union1d(np.linspace(0.0, 0.2, 4001), np.r_[0.0, d_pts])
    f = curve_force(grid, d_pts, f_pts)
    V = np.r_[0.0, np.cumsum(0.5 * (f[1:] + f[:-1]) * np.diff(grid))]

    def potential(x):
        return np.interp(np.maximum(sign * (x - x_touch), 0.0), grid, V)

    return potential


def test_progressive_stops_follow_their_curve_and_conserve_energy():
    q = QC
    # a progressive bump stop 20 mm in (rates 50, 150, 400 N/mm) and a linear rebound stop
    d_b, f_b = np.array([5e-3, 10e-3, 15e-3]), np.array([250.0, 1000.0, 3000.0])
    stops = vehicle.Stops(-0.02, 0.0, 0.02, 100e3, bump_curve=tuple(zip(d_b, f_b)))
    v = vehicle.Vehicle.quarter_car(q["ms"], q["mu"], q["k"], q["kt"], 0.0, q["mr"])
    res = vehicle.simulate(v, [vehicle.LinearDamper(0.0, stops=stops)], post_drop(0.07, 0.05, 3.0, up=True), 1e-3)
    x = res.x_d[:, 0]
    deepest = -0.02 - x.min()
    print(
        f"deepest bump-stop deflection {deepest * 1e3:.1f} mm, {res.switch_events} switches, "
        f"states {sorted(set(res.stop_state[:, 0].tolist()))}"
    )
    assert deepest > d_b[-1]  # it reached the last segment (the rate that continues)
    assert set(res.stop_state[:, 0].tolist()) >= {-3, -2, -1, 0, 1}  # every segment and the rebound stop
    # the stop force is the curve's, on every sample: np.interp through (0, 0) and the points,
    # extrapolated with the last rate (an independent evaluation of the same definition)
    f_curve = curve_force(np.maximum(-0.02 - x, 0.0), d_b, f_b)
    f_reb = 100e3 * np.maximum(x - 0.02, 0.0)
    assert np.allclose(res.F_stop[:, 0], f_reb - f_curve, rtol=0, atol=1e-9 * 400e3)
    # invariant: the energy stays once the post is at rest, with the curve's potential
    bump = curve_potential(-0.02, d_b, f_b, -1.0)

    def potential(xx):
        return bump(xx) + 0.5 * 100e3 * np.maximum(xx - 0.02, 0.0) ** 2

    E = stops_energy(res, q, stops, potential)
    after = res.t > 0.05 + 1e-9
    drift = np.ptp(E[after]) / np.mean(E[after])
    print(f"energy after the bump {np.mean(E[after]):.1f} J, spread {drift:.3%} over 3 s")
    assert drift < 0.005  # measured 0.14 % (the linear stops' test: 0.22 %)


def test_stop_curves_in_the_definition():
    with pytest.raises(DefinitionError, match=r"stops.bump_curve_force_N.*has 2 entries.*has 3"):
        Damper.load(
            "damper_b",
            [
                "stops.bump_travel_mm=50",
                "stops.bump_curve_deflection_mm=[2, 4, 6]",
                "stops.bump_curve_force_N=[100, 400]",
            ],
        )
    with pytest.raises(DefinitionError, match=r"stops.bump_curve_deflection_mm\[1\].*rise strictly"):
        Damper.load(
            "damper_b",
            ["stops.bump_travel_mm=50", "stops.bump_curve_deflection_mm=[2, 2]", "stops.bump_curve_force_N=[100, 400]"],
        )
    with pytest.raises(DefinitionError, match="either a linear rate or"):
        Damper.load(
            "damper_b",
            [
                "stops.bump_travel_mm=50",
                "stops.bump_stiffness_N_per_mm=100",
                "stops.bump_curve_deflection_mm=[2]",
                "stops.bump_curve_force_N=[100]",
            ],
        )
    with pytest.raises(DefinitionError, match=r"stops.rebound_curve_force_N\[0\].*must be a finite number"):
        Damper.load(
            "damper_b",
            [
                "stops.rebound_travel_mm=50",
                "stops.rebound_curve_deflection_mm=[2]",
                'stops.rebound_curve_force_N=["a"]',
            ],
        )
    with pytest.raises(DefinitionError, match="stops.bump_travel_mm.*between mid-stroke"):
        Damper.load("damper_b", ["stops.bump_curve_deflection_mm=[2]", "stops.bump_curve_force_N=[100]"])
    d = Damper.load(
        "damper_b",
        ["stops.bump_travel_mm=50", "stops.bump_curve_deflection_mm=[5, 10]", "stops.bump_curve_force_N=[250, 1000]"],
    )
    st = vehicle.Stops.of(d)
    # the curve in SI: (5 mm, 250 N), (10 mm, 1000 N); ramps at the touch point (50 N/mm) and at
    # 5 mm deeper (150 - 50 N/mm)
    assert st.bump_curve == ((0.005, 250.0), (0.01, 1000.0))
    assert np.allclose(st.ramps(-1), [(-0.05, 50e3), (-0.055, 100e3)], rtol=1e-12, atol=0)
    assert st.force(-0.06) == pytest.approx(-1000.0) and st.state(-0.06) == -2


def test_static_equilibrium_on_the_rebound_stop_closed_form():
    q = QC
    v = vehicle.Vehicle.quarter_car(q["ms"], q["mu"], q["k"], q["kt"], 100.0, q["mr"])
    k_r, x_r, F_gas = 100e3, 0.002, -300.0  # gas force pushes the damper out onto a stop 2 mm up
    stops = vehicle.Stops(rebound_x_m=x_r, rebound_N_m=k_r)
    t = np.arange(2001) * 1e-3
    z = np.zeros((t.size, 4))
    res = vehicle.simulate(
        v, [vehicle.LinearDamper(1500.0, gas_force_N=F_gas, stops=stops)], road.PostInput(t, z, z, "rest"), 1e-3
    )
    # closed form: k s = -i (F_gas + k_r (i s - x_r))  =>  s = i (k_r x_r - F_gas) / (k + i^2 k_r)
    i = q["mr"]
    s = i * (k_r * x_r - F_gas) / (q["k"] + i**2 * k_r)
    print(f"static suspension extension on the rebound stop {s * 1e3:.3f} mm, stop force {k_r * (i * s - x_r):.1f} N")
    assert res.q[0, 0] - res.q[0, 1] == pytest.approx(s, rel=1e-12)
    assert res.F_stop[0, 0] == pytest.approx(k_r * (i * s - x_r), rel=1e-9)
    assert res.stop_state[0, 0] == 1
    # invariant: started at that equilibrium, nothing moves
    assert np.ptp(res.q, axis=0).max() < 1e-12


def test_stops_from_the_damper_definition(car, dampers):
    with pytest.raises(DefinitionError, match="stops.bump_travel_mm.*between mid-stroke"):
        Damper.load("damper_b", ["stops.bump_stiffness_N_per_mm=150", "stops.bump_travel_mm=120"])
    with pytest.raises(DefinitionError, match="stops.rebound_stiffness_N_per_mm"):
        Damper.load("damper_b", ["stops.rebound_stiffness_N_per_mm=-1"])
    d = Damper.load("damper_b", ["stops.bump_stiffness_N_per_mm=150", "stops.bump_travel_mm=60"])
    st = vehicle.Stops.of(d)
    assert (st.bump_x_m, st.bump_N_m, st.rebound_N_m) == (-0.06, 150e3, 0.0)
    # the sine that ran damper B past the end of its stroke (test_stroke_end_is_a_clear_error) now
    # lands on the bump stop and stays inside the stroke
    on_stops = ["stops.bump_stiffness_N_per_mm=500", "stops.bump_travel_mm=50"]
    stopped = [Damper.load(n, on_stops) for n in ("damper_a", "damper_b")]
    res = vehicle.run(car, stopped, road.sine(60.0, 1.2, 3.0), "fvc")
    g = stopped[1].geometry
    print(
        "60 mm sine at 1.2 Hz on 500 N/mm stops: bump stop time "
        + ", ".join(f"{c} {v:.2f} s" for c, v in res.metrics["bump_stop_time_s"].items())
        + f"; lowest extension {res.x_d.min() * 1e3:.1f} mm (stroke end {g.x_min * 1e3:.1f} mm)"
    )
    assert res.x_d.min() > min(s.geometry.x_min for s in stopped)
    assert max(res.metrics["bump_stop_time_s"].values()) > 0
    assert np.all(res.F_stop <= 0.0)  # a bump stop only pushes


def series_mount_tf(f, ms, mu, k, kt, ct, mr, c, kb, cb):
    """Closed-form quarter-car transmissibility with a linear damper c in series with a
    Kelvin-Voigt top mount (kb, cb): the damper axis sees F = s X / (1/c + s/(kb + cb s)),
    so the suspension's dynamic stiffness at the wheel is P = k + mr^2 s / (1/c + s/(kb + cb s));
    then (ms s^2 + P) Z = P W and (mu s^2 + P + ct s + kt) W = P Z + (ct s + kt) R."""
    s = 2j * np.pi * f
    P = k + mr**2 * s / (1 / c + s / (kb + cb * s))
    Pb = ms * s**2 + P
    W = (ct * s + kt) * Pb / (Pb * (mu * s**2 + P + ct * s + kt) - P**2)
    return P / Pb * W, W


def test_top_mount_coupling_is_stable_for_any_damping(monkeypatch):
    q = QC
    ct, kb, cb = 1500.0, 1.5e6, 3000.0  # tyre damping high enough that 6 s reach the steady state
    v = vehicle.Vehicle.quarter_car(q["ms"], q["mu"], q["k"], q["kt"], ct, q["mr"], kb, cb)
    h, T = 1e-3, 6.0
    t = np.arange(int(T / h) + 1) * h
    worst = 0.0
    for c in (1e3, 1e4, 1e5, 1e6, 1e7):  # damper rate over decades, up to 3000 x the mount damping
        for f0 in (2.0, 12.0):
            r = np.zeros((t.size, 4))
            rd = np.zeros_like(r)
            r[:, 2] = 1e-3 * np.sin(2 * np.pi * f0 * t)
            rd[:, 2] = 1e-3 * 2 * np.pi * f0 * np.cos(2 * np.pi * f0 * t)
            res = vehicle.simulate(v, [vehicle.LinearDamper(c)], road.PostInput(t, r, rd, "sine"), h)
            assert np.all(np.isfinite(res.q)) and np.abs(res.x_d).max() < 0.01  # bounded
            sel = res.t > T - 2.0
            basis = np.stack([np.sin(2 * np.pi * f0 * res.t[sel]), np.cos(2 * np.pi * f0 * res.t[sel])], axis=1)
            Zc, Wc = series_mount_tf(f0, q["ms"], q["mu"], q["k"], q["kt"], ct, q["mr"], c, kb, cb)
            for j, Hc in ((0, Zc), (1, Wc)):
                a, b = np.linalg.lstsq(basis, res.q[sel, j] - res.q[sel, j].mean(), rcond=None)[0]
                e = abs((a + 1j * b) / 1e-3 - Hc) / abs(Hc)  # complex: amplitude and phase
                worst = max(worst, e)
            print(f"c = {c:8.0f} N s/m, {f0:4.1f} Hz: {res.metrics['damper_calls_per_step']:.2f} damper steps per step")
    print(f"series damper + top mount vs closed form: worst complex error {worst:.2%}")
    assert worst < 0.015  # measured 0.82 % (12 Hz wheel, c >= 1e5)
    # the explicit coupling of the same steps (one damper step, no iteration) diverges when the
    # damper is stiffer than the mount damping
    from damperlab.vehicle import rig

    monkeypatch.setattr(rig, "MAX_ITERATIONS", 0)
    with pytest.raises(vehicle.RigError, match="non-finite"), np.errstate(over="ignore", invalid="ignore"):
        vehicle.simulate(v, [vehicle.LinearDamper(1e5)], road.PostInput(t, r, rd, "sine"), h)


def test_rig_manual_worked_example_runs_as_written(tmp_path):
    """docs/rig.md's ``shell tested`` block runs as written; the numbers it quotes hold."""
    import re
    import shlex
    import subprocess
    import sys

    text = (ROOT / "docs" / "rig.md").read_text()
    blocks = re.findall(r"^```shell tested\n(.*?)^```", text, re.S | re.M)
    assert len(blocks) == 1
    (line,) = blocks[0].strip().splitlines()
    argv = shlex.split(line)
    assert argv[0] == "damperlab"
    r = subprocess.run([sys.executable, "-m", "damperlab.cli", *argv[1:]], cwd=tmp_path, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    # the numbers of the manual's paragraph, to the digits it gives
    bump = out["bump_stop_time_s"]
    assert bump["FL"] == pytest.approx(0.46, abs=0.01) and bump["RL"] == pytest.approx(0.32, abs=0.01)
    force = out["stop_force_max_N"]
    assert force["FL"] == pytest.approx(6.7e3, abs=0.05e3) and force["RL"] == pytest.approx(2.0e3, abs=0.05e3)
    assert out["damper_travel_range_mm"]["FL"] == pytest.approx(150.0, abs=1.0)
    assert all(v == 0.0 for v in out["wheel_lift_time_s"].values())
    assert out["damper_calls_per_step"] == 4.0
    assert (tmp_path / "rig_stops" / "report.html").is_file()


@pytest.mark.skipif(not fmu_available(), reason="damperlab.fmu.export or FMPy not available")
def test_fmu_top_mount_iterates_with_saved_states_like_native(fmu_dir):
    # a top mount makes the coupling iterate: the FMU retakes its steps from fmi2GetFMUstate /
    # fmi2SetFMUstate, the native solver from its copy; both run dl_solver_cosim_step, so the
    # forces agree to round-off (measured: identical)
    v = vehicle.Vehicle.quarter_car(300.0, 40.0, 25e3, 230e3, 100.0, 0.85, 1.5e6, 300.0)
    d = [Damper.load("damper_b")]
    inp = road.sine(10.0, 3.0, 1.0)
    nat = vehicle.run(v, d, inp, "native", 1.0)
    fm = vehicle.run(v, d, inp, "fmu", 1.0, fmu_dir=fmu_dir)
    print(f"top mount: {nat.metrics['damper_calls_per_step']:.2f} damper steps per step (native and FMU)")
    assert nat.metrics["damper_calls_per_step"] > 1.5  # it iterated
    assert fm.metrics["damper_calls_per_step"] == nat.metrics["damper_calls_per_step"]
    assert np.max(np.abs(fm.F - nat.F)) <= 1e-9 * np.max(np.abs(nat.F))
