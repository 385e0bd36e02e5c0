# SPDX-License-Identifier: Apache-2.0
"""Dyno program files, triangle and frequency-response runs, design variants, FVC export.

Sources of the expected numbers: the thesis's table 1 (its sine program); the
closed forms of the rounded triangle (signals.rounded_triangle docstring) and of
a linear spring-damper's complex stiffness K = k + i c w; round trips through
independent parsers (configparser for TeimOrbit, scipy.io.loadmat, numpy).
"""

import configparser
import json
import math
import subprocess
import sys

import numpy as np
import pytest
from scipy.io import loadmat

from damperlab import Damper, cli, dyno, signals
from damperlab.errors import DefinitionError
from damperlab.fvc import FVC
from damperlab.io import fvc_export

# Thesis table 1: (run, amplitude mm, frequency Hz, position) as published
THESIS_TABLE1 = [
    (1, 2, 30, "mid"),
    (2, 4, 30, "mid"),
    (3, 8, 30, "mid"),
    (4, 8, 15, "mid"),
    (5, 8, 5, "mid"),
    (6, 15, 1, "mid"),
    (7, 15, 6, "mid"),
    (8, 15, 10, "mid"),
    (9, 15, 17, "mid"),
    (10, 45, 0.5, "mid"),
    (11, 45, 3, "mid"),
    (12, 45, 6, "mid"),
    (13, 15, 6, "high"),
    (14, 15, 6, "low"),
    (15, 30, 6, "high"),
    (16, 30, 6, "low"),
]


def _cli(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "damperlab.cli", *args], capture_output=True, text=True, cwd=cwd)


@pytest.fixture(scope="module")
def damper_a():
    return Damper.load("damper_a")


# ------------------------------------------------------------------ program files
def test_table1_builtin_is_the_thesis_table():
    got = [(s.number, s.amplitude_mm, s.frequency_hz, s.position) for s in dyno.program("table1")]
    assert got == [(n, float(a), float(f), p) for n, a, f, p in THESIS_TABLE1]
    assert all(s.kind == "sine" for s in dyno.program("table1"))


def test_builtin_programs_listed_and_cover_their_ranges():
    names = dyno.builtin_programs()
    assert {"table1", "low_speed", "velocity_points", "frequency_response"} <= set(names)
    low = dyno.program("low_speed")
    v = [s.peak_velocity_m_s for s in low]
    assert max(v) <= 0.094 + 1e-12 and min(v) > 0  # the brief: 0-94 mm/s
    std = [s.peak_velocity_m_s for s in dyno.program("velocity_points")]
    assert min(std) == pytest.approx(0.01) and max(std) == pytest.approx(1.0)
    fr = dyno.program("frequency_response")
    assert fr[0].frequency_hz == pytest.approx(0.5) and fr[-1].frequency_hz == pytest.approx(50.0)


def test_program_file_expands_each_kind(tmp_path):
    p = tmp_path / "mine.toml"
    p.write_text("""
[program]
name = "my low-speed program"
[[runs]]
kind = "sine"
amplitude_mm = 10.0
frequency_hz = 2.0
[[runs]]
kind = "sine"
amplitude_mm = 10.0
peak_velocity_m_s = 0.1
offset_mm = -5.0
temperature_degC = 80.0
[[runs]]
kind = "triangle"
amplitude_mm = 20.0
velocity_m_s = 0.05
[[runs]]
kind = "velocity_points"
amplitude_mm = 25.0
velocities_m_s = [0.01, 0.02, 0.05, 0.1]
[[runs]]
kind = "frequency_response"
amplitude_mm = 1.0
frequency_start_hz = 1.0
frequency_end_hz = 100.0
count = 3
""")
    prog = dyno.load_program(p)
    assert prog.name == "my low-speed program"
    kinds = [s.kind for s in prog.runs]
    assert kinds == ["sine", "sine", "triangle"] + ["sine"] * 4 + ["frequency_response"] * 3
    assert prog.runs[1].frequency_hz == pytest.approx(0.1 / (2 * math.pi * 0.01))  # f = v / (2 pi A)
    assert prog.runs[1].offset_override_mm == -5.0 and prog.runs[1].temperature_degC == 80.0
    tri = prog.runs[2]
    assert tri.rounding_fraction == 0.1  # the default
    assert 1 / tri.frequency_hz == pytest.approx(signals.rounded_triangle_period_s(20, 0.05, 0.1))
    pts = [s.peak_velocity_m_s for s in prog.runs[3:7]]
    assert pts == pytest.approx([0.01, 0.02, 0.05, 0.1], rel=1e-12)
    assert [s.frequency_hz for s in prog.runs[7:]] == pytest.approx([1.0, 10.0, 100.0])  # log-spaced, ends in
    assert [s.number for s in prog.runs] == list(range(1, 11))


@pytest.mark.parametrize(
    "body, key, why",
    [
        ('[[runs]]\nkind = "sinus"\namplitude_mm = 1.0\nfrequency_hz = 1.0', "runs[0].kind", "must be one of"),
        ('[[runs]]\nkind = "sine"\namplitude_mm = -1.0\nfrequency_hz = 1.0', "runs[0].amplitude_mm", "> 0"),
        ('[[runs]]\nkind = "sine"\namplitude_mm = 1.0', "runs[0].frequency_hz", "exactly one"),
        (
            '[[runs]]\nkind = "sine"\namplitude_mm = 1.0\nfrequency_hz = 1.0\npeak_velocity_m_s = 0.1',
            "runs[0].frequency_hz",
            "exactly one",
        ),
        ('[[runs]]\nkind = "sine"\namplitude_mm = 100.0\nfrequency_hz = 100.0', "runs[0].frequency_hz", "above 10 m/s"),
        (
            '[[runs]]\nkind = "triangle"\namplitude_mm = 10.0\nvelocity_m_s = 0.1\nrounding_fraction = 1.5',
            "runs[0].rounding_fraction",
            "below 1",
        ),
        (
            '[[runs]]\nkind = "triangle"\namplitude_mm = 10.0\nfrequency_hz = 1.0',
            "runs[0].frequency_hz",
            "not a key of a triangle run",
        ),
        (
            '[[runs]]\nkind = "velocity_points"\namplitude_mm = 10.0\nvelocities_m_s = [0.1, "fast"]',
            "runs[0].velocities_m_s[1]",
            "finite number",
        ),
        (
            '[[runs]]\nkind = "sine"\namplitude_mm = 1.0\nfrequency_hz = 1.0\ntemperature_degC = 400.0',
            "runs[0].temperature_degC",
            "<= 150",
        ),
        (
            '[[runs]]\nkind = "frequency_response"\namplitude_mm = 1.0\nfrequency_start_hz = 5.0',
            "runs[0].frequency_end_hz",
            "frequency_response run gives",
        ),
        ('[program]\nname = "x"', "runs", "[[runs]]"),
    ],
)
def test_bad_program_names_file_key_value_and_why(tmp_path, body, key, why):
    p = tmp_path / "bad.toml"
    p.write_text(body)
    with pytest.raises(DefinitionError) as e:
        dyno.load_program(p)
    assert e.value.file == str(p) and e.value.key == key and why in e.value.reason


def test_bad_program_is_one_line_on_the_cli(tmp_path):
    p = tmp_path / "bad.toml"
    p.write_text('[[runs]]\nkind = "sine"\namplitude_mm = 1.0\nfrequency_hz = -2.0\n')
    r = _cli("dyno", "damper_a", "--program", str(p), "--out", str(tmp_path / "o"))
    assert r.returncode == 2
    assert r.stderr.strip() == f"damperlab: error: {p}: runs[0].frequency_hz = -2.0: must be > 0"
    r = _cli("dyno", "damper_a", "--program", "no_such_program", "--out", str(tmp_path / "o"))
    assert r.returncode == 2 and "built-in: " in r.stderr and "table1" in r.stderr


# ------------------------------------------------------------------ triangle
def test_rounded_triangle_closed_form():
    A, V, r = 20.0, 0.3, 0.1
    s = signals.rounded_triangle(A, V, cycles=2, offset_mm=2.0, samples_per_cycle=4000, rounding_fraction=r)
    d = r * A * 1e-3
    tau = math.pi * d / (2 * V)
    T = 2 * (2 * tau + 2 * (A * 1e-3 - d) / V)  # docstring closed form
    assert s.meta["period_s"] == pytest.approx(T, rel=1e-14)
    assert s.x.max() == pytest.approx((2 + A) * 1e-3, abs=1e-12)  # peaks exactly x0 +- A
    assert s.x.min() == pytest.approx((2 - A) * 1e-3, abs=1e-12)
    assert s.x[0] == pytest.approx(2e-3, abs=1e-15) and s.v[0] == V
    # the plateau: speed exactly V over (1 - r) of the stroke, i.e. a time share (2A(1-r)/V) / (T/2)
    on = np.abs(np.abs(s.v) - V) <= 1e-12 * V
    share = 2 * (A * 1e-3) * (1 - r) / V / (T / 2)
    assert on.mean() == pytest.approx(share, abs=2 / 4000)  # one sample per plateau end
    x_on = s.x[on & (s.v > 0)] - 2e-3
    assert x_on.min() >= -(A * 1e-3 - d) - 1e-12 and x_on.max() <= (A * 1e-3 - d) + 1e-12
    # v = dx/dt (central difference of a C2 x: error <= a_max' dt^2 / 6, a' = V (pi/2tau)^2)
    dt = s.t[1] - s.t[0]
    err = np.abs(np.gradient(s.x, s.t) - s.v)[1:-1]
    assert err.max() <= V * (math.pi / (2 * tau)) ** 2 * dt**2 / 6 * 1.01
    # C1 velocity: the acceleration has no jumps, its steps shrink with dt (bounded by |a'| dt)
    assert np.abs(np.diff(s.a)).max() <= V * (math.pi / (2 * tau)) ** 2 * dt * 1.0001
    # a = dv/dt: where the arc meets the plateau the jerk jumps by V k^2 (k = pi / 2tau), so a
    # central difference errs by at most V k^2 dt / 2 there (measured 0.042 m/s^2 against 0.24)
    erra = np.abs(np.gradient(s.v, s.t) - s.a)[1:-1]
    assert erra.max() <= V * (math.pi / (2 * tau)) ** 2 * dt / 2


def test_triangle_run_plateau_force_matches_the_quasi_static_force(damper_a, tmp_path):
    """On the plateau the velocity is constant, so the force settles to the model's
    quasi-static force at that velocity (Damper.quasi_static_force: the valve laws
    in the incompressible limit, gas and sliding friction included, at mid-stroke;
    over the symmetric plateau the gas force's mean is its mid-stroke value)."""
    p = tmp_path / "p.toml"
    p.write_text('[[runs]]\nkind = "triangle"\namplitude_mm = 20.0\nvelocity_m_s = 0.1\n')
    spec = dyno.load_program(p).runs[0]
    run = dyno.run_sine(damper_a, spec, settle_cycles=1, cycles=2, samples_per_cycle=2000)
    s = run.summary
    V = spec.velocity_m_s
    qs_reb, qs_com = damper_a.quasi_static_force(np.array([V, -V]))
    # measured: 3.7e-4 (rebound) and 7.9e-4 (compression) relative
    assert s["plateau_force_rebound_N"] == pytest.approx(qs_reb, rel=2e-3)
    assert s["plateau_force_compression_N"] == pytest.approx(qs_com, rel=3e-3)
    # the force on the plateau is flat once the reversal has passed: its spread over the last
    # three quarters is under 3 % of the mean (measured 1.1 %, the gas spring along the stroke)
    on = np.abs(run.v - V) <= 1e-9 * V
    Fp = run.F[on]
    assert np.ptp(Fp[len(Fp) // 4 :]) < 0.03 * abs(Fp.mean())


# ------------------------------------------------------------------ frequency response
def test_fundamental_of_a_linear_spring_damper_closed_form():
    k, c = 50e3, 2e3  # N/m, N s/m
    for f in (0.5, 3.0, 50.0):
        w = 2 * math.pi * f
        t = np.arange(200) / (200 * f)
        x = 1e-3 * np.sin(w * t + 0.3) + 2e-3
        v = 1e-3 * w * np.cos(w * t + 0.3)
        F = k * x + c * v - 120.0  # a constant (gas force) does not enter the fundamental
        r = dyno.fundamental_stiffness(t, x, F, f)
        assert r["dynamic_stiffness_N_per_mm"] == pytest.approx(math.hypot(k, c * w) / 1e3, rel=1e-12)
        assert r["loss_angle_deg"] == pytest.approx(math.degrees(math.atan2(c * w, k)), abs=1e-10)


def test_fvc_side_is_a_dashpot_linear_table_closed_form(damper_a):
    """A linear table F = c v has |K| = c w and a loss angle of 90 degrees at every frequency."""
    c = 1.5  # N per mm/s
    fv = FVC([-1000.0, 0.0, 1000.0], [-1000 * c, 0.0, 1000 * c], gas_force_N=-150.0)
    res = dyno.run(damper_a, "frequency_response", progress=False)
    out = dyno.frequency_response(res.runs, fv)[0]
    w = 2 * np.pi * np.asarray(out["frequency_hz"])
    assert out["fvc"]["dynamic_stiffness_N_per_mm"] == pytest.approx(c * 1e3 * w / 1e3, rel=1e-9)
    assert out["fvc"]["loss_angle_deg"] == pytest.approx([90.0] * len(w), abs=1e-9)


def test_model_frequency_response_differs_from_its_table(damper_a):
    res = dyno.run(damper_a, "frequency_response", progress=False)
    fr = res.frequency_response[0]
    # the model's own FVC: every table is a function of v, so 90 degrees (see fundamental_stiffness)
    assert fr["fvc"]["loss_angle_deg"] == pytest.approx([90.0] * 12, abs=1e-6)
    # the model stores energy (gas spring, friction, oil compressibility): its loss angle stays below
    # the table's at every frequency (measured 64.7..83.0 degrees for damper_a at 1 mm)
    assert max(fr["model"]["loss_angle_deg"]) < 88.0
    assert min(fr["model"]["loss_angle_deg"]) > 0.0
    assert all(k > 0 for k in fr["model"]["dynamic_stiffness_N_per_mm"])


# ------------------------------------------------------------------ temperature per run
def test_temperature_per_run_sets_the_oil_temperature(damper_a, tmp_path):
    p = tmp_path / "t.toml"
    p.write_text(
        '[[runs]]\nkind = "sine"\namplitude_mm = 10.0\nfrequency_hz = 0.5\n'
        '[[runs]]\nkind = "sine"\namplitude_mm = 10.0\nfrequency_hz = 0.5\ntemperature_degC = 80.0\n'
    )
    res = dyno.run(damper_a, p, progress=False, cycles=1, settle_cycles=1)
    cold, hot = res.runs
    hot_ref = dyno.run_sine(
        damper_a.with_overrides({"oil.temperature_degC": 80.0}), cold.spec, settle_cycles=1, cycles=1
    )
    assert hot.summary["temperature_degC"] == 80.0 and cold.summary["temperature_degC"] == 20.0
    assert np.array_equal(hot.F, hot_ref.F)  # the same run as a --set of the oil
    assert not np.allclose(hot.F, cold.F)


# ------------------------------------------------------------------ exports
def _fvc():
    v = np.array([-1000.0, -300.0, -52.0, 0.0, 52.0, 300.0, 1000.0])
    f = np.array([-1200.5, -640.25, -210.0, 0.0, 380.0, 1400.125, 2750.0])
    return FVC(v, f, gas_force_N=-123.4, meta={"gas_force_source": "given"})


def _teimorbit(path):
    cp = configparser.ConfigParser(
        allow_no_value=True, comment_prefixes=("$",), delimiters=("=",), strict=True, interpolation=None
    )
    cp.optionxform = str
    cp.read(path, encoding="ascii")
    return cp


def test_dpr_round_trip_through_configparser(tmp_path):
    fv = _fvc()
    p = fvc_export.write_dpr(fv, tmp_path / "d.dpr")
    cp = _teimorbit(p)
    assert cp.sections() == ["MDI_HEADER", "UNITS", "CURVE"]
    assert cp["MDI_HEADER"]["FILE_TYPE"] == "'dpr'"
    assert dict(cp["UNITS"]) == {
        "LENGTH": "'mm'",
        "ANGLE": "'degrees'",
        "FORCE": "'newton'",
        "MASS": "'kg'",
        "TIME": "'second'",
    }
    keys = list(cp["CURVE"])
    assert keys[0] == "{ velocity force }"
    rows = np.array([[float(x) for x in k.split()] for k in keys[1:]])
    assert np.array_equal(rows[:, 0], fv.velocity_mm_s) and np.array_equal(rows[:, 1], fv.force_N)


def test_carsim_round_trip_through_numpy(tmp_path):
    fv = _fvc()
    p = fvc_export.write_carsim(fv, tmp_path / "d.par")
    lines = p.read_text().splitlines()
    k = lines.index(fvc_export.CARSIM_KEYWORD)
    end = lines.index("ENDTABLE")
    data = np.loadtxt(lines[k + 1 : end], delimiter=",")
    # compression positive: the mirror of damperlab's table, sorted by rate
    assert np.array_equal(data[:, 0], -fv.velocity_mm_s[::-1])
    assert np.array_equal(data[:, 1], -fv.force_N[::-1])
    assert any("mm/s" in x and "force N" in x for x in lines[:k])


def test_simulink_mat_round_trip_through_loadmat(tmp_path):
    fv = _fvc()
    p = fvc_export.write_simulink_mat(fv, tmp_path / "d.mat")
    m = loadmat(p)
    assert np.array_equal(m["velocity_breakpoints_m_s"].ravel(), fv.velocity_mm_s * 1e-3)
    assert np.array_equal(m["force_table_N"].ravel(), fv.force_N)
    assert m["gas_force_N"].item() == -123.4


def test_model_fvc_at_a_temperature_exported_by_the_cli(tmp_path):
    """Fvc build --damper --program --set, then fvc export: the .mat holds the model's own table."""
    fcsv, mat = tmp_path / "hot.csv", tmp_path / "hot.mat"
    r = _cli(
        "fvc",
        "build",
        "--damper",
        "damper_a",
        "--program",
        "velocity_points",
        "--set",
        "oil.temperature_degC=80",
        "--out",
        str(fcsv),
        "--json",
    )
    assert r.returncode == 0, r.stderr
    built = json.loads(r.stdout)
    ref = dyno.fvc_from_program(Damper.load("damper_a", ["oil.temperature_degC=80"]), "velocity_points")
    assert built["force_N"] == pytest.approx(ref.force_N.tolist(), rel=1e-12)
    r = _cli("fvc", "export", str(fcsv), "--to", "simulink", "--out", str(mat))
    assert r.returncode == 0, r.stderr
    m = loadmat(mat)
    assert m["force_table_N"].ravel() == pytest.approx(ref.force_N, rel=1e-12)
    # 12 velocity points in each direction plus the origin
    assert m["velocity_breakpoints_m_s"].size == 25
    cold = dyno.fvc_from_program(Damper.load("damper_a"), "velocity_points")
    assert not np.allclose(cold.force_N, ref.force_N)  # the temperature reached the model


# ------------------------------------------------------------------ design variants
def test_variants_json_is_one_single_file_json_each(tmp_path):
    r1 = _cli("dyno", "damper_a", "--program", "low_speed", "--out", str(tmp_path / "a"), "--json", "--no-plots")
    r2 = _cli(
        "dyno", "damper_a", "damper_b", "--program", "low_speed", "--out", str(tmp_path / "ab"), "--json", "--no-plots"
    )
    assert r1.returncode == 0 and r2.returncode == 0, r2.stderr
    one, both = json.loads(r1.stdout), json.loads(r2.stdout)
    assert list(both) == ["variants"] and len(both["variants"]) == 2
    assert [v["damper"] for v in both["variants"]] == ["Damper A", "Damper B"]
    a = both["variants"][0]
    assert set(a) == set(one)
    # the same runs give the same forces, alone or as a variant
    assert [x["peak_force_rebound_N"] for x in a["runs"]] == [x["peak_force_rebound_N"] for x in one["runs"]]
    assert (tmp_path / "ab" / "report.html").is_file()
    assert (tmp_path / "ab" / "v2_Damper_B_report.html").is_file()
    summ = json.loads((tmp_path / "ab" / "summary.json").read_text())
    assert len(summ["variants"]) == 2


def test_summary_outputs_give_the_full_summary(damper_a):
    # Keeping fewer outputs per sample changes what is stored, not what is integrated:
    # the summary of a run that keeps only SUMMARY_OUTPUTS equals, number for number, the
    # summary of the same run keeping every output (invariant: the same integration).
    spec = dyno.RunSpec(3, 8.0, 30.0)
    full = dyno.run_sine(damper_a, spec, settle_cycles=1, cycles=2)
    lean = dyno.run_sine(damper_a, spec, settle_cycles=1, cycles=2, outputs=dyno.SUMMARY_OUTPUTS)
    same = {k: v for k, v in full.summary.items() if k != "wall_time_s"}
    assert {k: v for k, v in lean.summary.items() if k != "wall_time_s"} == same
    assert lean.result.pressure == {} and lean.result.lift == {}
    # F, E_diss and oil_mass are doubles, cavitation one byte: 25 bytes a sample
    assert damper_a.output_bytes(dyno.SUMMARY_OUTPUTS) == 3 * 8 + 1
    # a program run without an output folder keeps what it is asked to keep; with one,
    # every output (the CSVs hold the pressures)
    res = dyno.run(damper_a, "low_speed", settle_cycles=0, cycles=1, progress=False, outputs=dyno.SUMMARY_OUTPUTS)
    assert all(r.result.pressure == {} for r in res.runs)


def test_simulate_cli_keeps_the_pressures_only_when_it_writes_them(tmp_path, capsys):
    # the same summary with and without --out; with it, the CSV has the pressure columns
    args = ["simulate", "damper_a", "--sine", "8@5", "--cycles", "2", "--json"]
    assert cli.main(args) == 0
    a = json.loads(capsys.readouterr().out)
    out = tmp_path / "run.csv"
    assert cli.main([*args, "--out", str(out)]) == 0
    b = json.loads(capsys.readouterr().out)
    skip = ("wall_time_s", "command_time_s", "csv")
    assert {k: v for k, v in a.items() if k not in skip} == {k: v for k, v in b.items() if k not in skip}
    header = next(line for line in out.read_text().splitlines() if not line.startswith("#"))
    assert "p_rebound_bar" in header and "p_compression_bar" in header


def test_program_file_read_again_when_edited_and_copies_are_independent(tmp_path):
    # invariant: a parsed program is cached per version of its file; an edit is seen, and
    # one caller's change to its runs does not reach the next caller
    p = tmp_path / "c.toml"
    p.write_text('[program]\nname = "c"\n[[runs]]\nkind = "sine"\namplitude_mm = 10.0\nfrequency_hz = 2.0\n')
    a = dyno.load_program(p)
    a.runs[0].amplitude_mm = 99.0
    assert dyno.load_program(p).runs[0].amplitude_mm == 10.0
    p.write_text('[program]\nname = "c"\n[[runs]]\nkind = "sine"\namplitude_mm = 12.5\nfrequency_hz = 2.0\n')
    assert dyno.load_program(p).runs[0].amplitude_mm == 12.5


def test_variants_files_keep_the_pressures_when_the_runs_keep_only_the_summary(damper_a, tmp_path):
    # invariant: with out_dir every output is written, whatever `outputs` asks (as run() does)
    p = tmp_path / "one.toml"
    p.write_text('[program]\nname = "one"\n[[runs]]\nkind = "sine"\namplitude_mm = 10.0\nfrequency_hz = 2.0\n')
    b = damper_a.with_overrides({"gas.preload_bar_gauge": 12.0})
    res = dyno.run_variants(
        [damper_a, b], p, out_dir=tmp_path / "v", plots=False, progress=False, outputs=dyno.SUMMARY_OUTPUTS
    )
    assert all(r.runs[0].result.p_rebound is not None for r in res)
    for k, d in enumerate((damper_a, b), 1):
        head = next((tmp_path / "v").glob(f"{dyno.variant_prefix(k, d.name)}run01*.csv")).read_text().splitlines()
        header = next(line for line in head if not line.startswith("#"))
        assert "p_rebound" in header, header
