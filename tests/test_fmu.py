# SPDX-License-Identifier: Apache-2.0
"""FMU export checks with FMPy, the independent importer.

Expected numbers and their sources:
- the in-process model: ``Damper.simulate`` at rtol 1e-7 on a 0.1 ms grid (the core's
  own integrator, cubic Hermite inputs);
- CVODE: FMPy's SUNDIALS CVODE (BDF) integrating the Model Exchange FMU, an integrator
  independent of the core's own (its RODAS4, and its BDF, which the CS step runs, are
  separate implementations written from the papers).
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest

fmpy = pytest.importorskip("fmpy")
from fmpy.validation import validate_fmu  # noqa: E402

sys.path.insert(0, str(Path(__file__).parent))
from damperlab import fmu  # noqa: E402
from damperlab.model import Damper  # noqa: E402
from fmu_drivers import CSRun, Opened, fmi3_cs, me_cvode, sine  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
DEF = ROOT / "dampers" / "damper_a.toml"


@pytest.fixture(scope="module")
def damper():
    return Damper.load(DEF)


@pytest.fixture(scope="module")
def fmus(tmp_path_factory, damper):
    d = tmp_path_factory.mktemp("fmu")
    out = {}
    for ver in (2, 3):
        for src in (False, True):
            out[(ver, src)] = fmu.export(damper, d / f"a{ver}{'s' if src else ''}.fmu", fmi_version=ver, source=src)
    return out


def reference(damper, A_mm, f, T):
    t = np.arange(0, T + 1e-9, 1e-4)
    xf, vf, _ = sine(A_mm * 1e-3, f)
    return t, damper.simulate(t, xf(t), vf(t), rtol=1e-7, atol_bar=1e-4).F


def rms_rel(t, F, tr, Fr, t_settle):
    Fi = np.interp(t, tr, Fr)
    m = t >= t_settle - 1e-12
    return float(np.sqrt(np.mean((F[m] - Fi[m]) ** 2)) / np.abs(Fi[m]).max())


@pytest.mark.parametrize("ver,src", [(2, False), (2, True), (3, False), (3, True)])
def test_validate(fmus, ver, src):
    problems = validate_fmu(str(fmus[(ver, src)]))
    assert problems == [], problems


def test_contents(fmus):
    with zipfile.ZipFile(fmus[(2, True)]) as z:
        names = set(z.namelist())
    assert {
        "binaries/linux64/damper_a.so",
        "resources/damper.params",
        "resources/damper_a.toml",
        "sources/fmi2_damper.c",
        "sources/model.c",
    } <= names
    with zipfile.ZipFile(fmus[(3, True)]) as z:
        names = set(z.namelist())
    assert {"binaries/x86_64-linux/damper_a.so", "sources/buildDescription.xml"} <= names
    md2 = fmpy.read_model_description(str(fmus[(2, False)]))
    cs = md2.coSimulation
    assert cs.canHandleVariableCommunicationStepSize and cs.canInterpolateInputs
    assert cs.maxOutputDerivativeOrder >= 1 and cs.canGetAndSetFMUstate
    assert md2.modelExchange.providesDirectionalDerivative
    names = {v.name for v in md2.modelVariables}
    assert {
        "x",
        "v",
        "a",
        "F",
        "p_rebound",
        "p_compression",
        "p_reservoir",
        "V_gas",
        "P_dissipated",
        "cavitation",
        "K1",
        "K4",
        "ScaleAch1",
        "leakageGap",
        "s_rel",
        "gas_preload",
        "F_coulomb",
        "T_oil",
    } <= names
    # the CS integrator's tolerances start at the definition's [solver] cosim_rtol and
    # cosim_atol_bar (schema defaults 1e-4 and 0.001 bar), and the embedded block runs BDF
    start = {v.name: v.start for v in md2.modelVariables}
    assert float(start["rtol"]) == 1e-4 and float(start["atol_p"]) == pytest.approx(100.0)
    with zipfile.ZipFile(fmus[(2, False)]) as z:
        assert "scalar solver_method 2" in z.read("resources/damper.params").decode().splitlines()


def test_guid_changes_with_parameters(tmp_path, damper):
    a = fmu.export(damper, tmp_path / "a.fmu")
    b = fmu.export(damper.with_overrides(["K1=1.1"]), tmp_path / "b.fmu")
    ga = fmpy.read_model_description(str(a)).guid
    gb = fmpy.read_model_description(str(b)).guid
    assert ga != gb


@pytest.mark.parametrize("A,f", [(15, 6), (8, 30)])
def test_agreement(fmus, damper, A, f):
    """ME under CVODE and CS at 1 ms with input derivatives vs the in-process model."""
    cycles, settle = 5, 3
    T = cycles / f
    tr, Fr = reference(damper, A, f, T)
    op = Opened(fmus[(2, False)])
    xf, vf, af = sine(A * 1e-3, f)
    tm, Fm = me_cvode(op, xf, vf, T, rtol=1e-6)
    e_me = rms_rel(tm, Fm, tr, Fr, settle / f)
    tc, Fc = CSRun(op, xf, vf, af, h=1e-3, derivatives=True).run(T)
    e_cs = rms_rel(tc, Fc, tr, Fr, settle / f)
    tn, Fn = CSRun(op, xf, vf, af, h=1e-3, derivatives=False).run(T)
    e_no = rms_rel(tn, Fn, tr, Fr, settle / f)
    print(
        f"\n{A} mm @ {f} Hz: RMS error / peak force: ME+CVODE {100 * e_me:.3f} %, "
        f"CS 1 ms with input derivatives {100 * e_cs:.3f} %, without {100 * e_no:.3f} %"
    )
    # ME under CVODE (the independent integrator) and CS at 1 ms with input derivatives
    # match the in-process model within 0.5 % of the peak force (RMS)
    assert e_me < 0.005
    assert e_cs < 0.005
    if f == 30:  # the 30 Hz loop stays within 1 % with interpolated inputs, and is lost without
        assert e_cs < 0.01 < e_no  # interpolated inputs keep the 30 Hz loop; held inputs lose it


def test_fmi3_cs_and_me(fmus, damper):
    from fmpy import simulate_fmu

    f, A = 6, 15
    T = 0.5
    t = np.arange(0, T + 1e-9, 1e-3)
    xf, vf, _ = sine(A * 1e-3, f)
    sig = np.zeros(len(t), dtype=[("time", float), ("x", float), ("v", float)])
    sig["time"], sig["x"], sig["v"] = t, xf(t), vf(t)
    tr, Fr = reference(damper, A, f, T)
    r = simulate_fmu(
        str(fmus[(3, False)]), fmi_type="CoSimulation", input=sig, output=["F"], stop_time=T, output_interval=1e-3
    )
    # FMPy sets the inputs at t_k and reads F at t_k + h: compare at the step ends
    e = rms_rel(r["time"][1:], r["F"][1:], tr, Fr, 2 / f)
    print(f"\nFMI 3 CS, 1 ms, held v: {100 * e:.3f} %")
    # closed form for the bound: holding v over h = 1 ms at 6 Hz misplaces x by up to
    # A w^2 h^2 / 2 (0.5 % of A) and v by A w^2 h (3.8 % of the peak velocity, half of it on
    # average over the step); 2 % of the peak force covers that input error
    assert e < 0.02


@pytest.mark.parametrize("ver", [2, 3])
def test_me_with_inputs_held_between_output_points(fmus, damper, ver):
    """Plain FMPy Model Exchange: ``simulate_fmu`` sets x and v only at its 0.1 ms output
    points and CVODE (at the FMU's default tolerance, 1e-4) steps past them with the
    inputs held.  The volumes follow the rod-position state and v runs on the line
    through the host's last two samples (dl_me_rhs), so every output sample of 15 mm @
    6 Hz matches the in-process model on the exact sine."""
    from fmpy import simulate_fmu

    f, A, h = 6, 15, 1e-4
    T = 3 / f
    t = np.arange(0, T + 1e-9, h)
    xf, vf, _ = sine(A * 1e-3, f)
    sig = np.zeros(len(t), dtype=[("time", float), ("x", float), ("v", float)])
    sig["time"], sig["x"], sig["v"] = t, xf(t), vf(t)
    Fr = damper.simulate(t, xf(t), vf(t), rtol=1e-7, atol_bar=1e-4).F
    r = simulate_fmu(
        str(fmus[(ver, False)]), fmi_type="ModelExchange", input=sig, output=["F"], stop_time=T, output_interval=h
    )
    assert len(r) == len(t) and np.allclose(r["time"], t, rtol=0, atol=1e-9)
    e = np.abs(r["F"] - Fr).max() / np.abs(Fr).max()
    print(f"\nFMI {ver} ME in plain simulate_fmu, inputs held over 0.1 ms: max error {100 * e:.3f} % of peak")
    # measured 0.27 % (both FMI versions; 47 % before the rod-position state and the line
    # through the samples, with the volumes taken from the held x)
    assert e < 0.005


@pytest.mark.parametrize("ver", [2, 3])
def test_me_rod_position_relaxes_toward_x(fmus, ver):
    """der(x_rod) = v + (x - x_rod) / tau_x at the sample's own time (closed form of the
    state equation), and the host's x_rod seed moves only der(x_rod) among the rates by
    -1 / tau_x (directional derivative against that closed form)."""
    op = Opened(fmus[(ver, False)])
    vr = op.vr
    m, set_r, get_r, dd = _me_in_continuous_time(op)
    nx = op.md.numberOfContinuousStates
    assert [v.name for v in op.md.modelVariables if v.valueReference == 300 + nx - 1] == ["x_rod"]
    tau = get_r([vr["tau_x"]])[0]
    assert tau == fmu.TAU_X_S
    set_r([vr["x"], vr["v"]], [2e-3, 0.1])  # x moved 2 mm away from x_rod = 0
    x = _states(m, nx)
    assert x[-1] == 0.0
    d = _derivatives(m, nx)
    assert d[-1] == pytest.approx(0.1 + 2e-3 / tau, rel=1e-14)
    ders = [vr[f"der({n})"] for n in ("m_rebound_dev", "m_compression_dev", "m_reservoir_dev", "z", "x_rod")]
    s = np.array(dd(ders, [vr["x_rod"]], [1.0]))
    assert s[-1] == pytest.approx(-1.0 / tau, rel=1e-14)
    m.terminate()
    m.freeInstance()


def test_four_instances(fmus):
    op = Opened(fmus[(2, False)])
    xf, vf, af = sine(8e-3, 30)
    sets = [{"K1": 0.8}, {"K1": 1.0}, {"K1": 1.2}, {"K1": 1.0, "gas_preload": 3e5}]
    runs = [CSRun(op, xf, vf, af, params=p, name=f"d{i}") for i, p in enumerate(sets)]
    n = 100
    alt = np.zeros((4, n))
    for k in range(n):
        for i, r in enumerate(runs):
            alt[i, k] = r.step()
    for r in runs:
        r.free()
    for i, p in enumerate(sets):
        r = CSRun(op, xf, vf, af, params=p, name="solo")
        solo = np.array([r.step() for _ in range(n)])
        r.free()
        np.testing.assert_array_equal(alt[i], solo)
    assert not np.allclose(alt[0], alt[2])


def test_source_fmu_builds_and_matches(fmus, tmp_path):
    if not shutil.which("cmake"):
        pytest.skip("cmake not available")
    from fmpy.build import build_platform_binary

    unz = tmp_path / "src_fmu"
    with zipfile.ZipFile(fmus[(2, True)]) as z:
        z.extractall(unz)
    (unz / "binaries" / "linux64" / "damper_a.so").unlink()
    (tmp_path / "build").mkdir()
    build_platform_binary(unz, build_dir=tmp_path / "build")
    assert (unz / "binaries" / "linux64" / "damper_a.so").is_file()
    rebuilt = tmp_path / "rebuilt.fmu"
    with zipfile.ZipFile(rebuilt, "w") as z:
        for p in unz.rglob("*"):
            if p.is_file():
                z.write(p, p.relative_to(unz).as_posix())
    xf, vf, af = sine(8e-3, 30)
    a = CSRun(Opened(fmus[(2, False)]), xf, vf, af).run(0.1)[1]
    b = CSRun(Opened(rebuilt), xf, vf, af).run(0.1)[1]
    np.testing.assert_allclose(b, a, rtol=1e-9, atol=1e-6)


def test_gas_preload_is_tunable_as_a_recharge(fmus, damper):
    """A new gas preload between CS steps, at rest at mid-stroke, moves the static force by
    -(dp_gauge T_oil / T_gas_fill) A_rod (docs/theory.md: at rest F = -(p_gas - p_atm) A_rod;
    the gas recharged at its volume)."""
    op = Opened(fmus[(2, False)])
    vr = op.vr
    s = op.slave("recharge")
    s.instantiate()
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    s.setReal([vr["x"], vr["v"]], [0.0, 0.0])
    s.exitInitializationMode()
    p0 = s.getReal([vr["gas_preload"]])[0]
    t, h = 0.0, 1e-3
    for _ in range(100):
        s.doStep(t, h)
        t += h
    F0 = s.getReal([vr["F"]])[0]
    s.setReal([vr["gas_preload"]], [2.0 * p0])
    for _ in range(300):
        s.doStep(t, h)
        t += h
    F1 = s.getReal([vr["F"]])[0]
    s.terminate()
    s.freeInstance()
    g = damper.definition.data
    A_rod = np.pi / 4 * (g["geometry"]["rod_diameter_mm"] * 1e-3) ** 2
    T_ratio = (g["oil"]["temperature_degC"] + 273.15) / (g["gas"]["fill_temperature_degC"] + 273.15)
    expected = -p0 * T_ratio * A_rod
    print(f"\nrecharge {p0 / 1e5:.2f} -> {2 * p0 / 1e5:.2f} bar: dF {F1 - F0:.2f} N, closed form {expected:.2f} N")
    # the recharged gas pushes a little oil into the chambers (oil compressibility), so it
    # ends a fraction of a per cent below the closed form
    assert F1 - F0 == pytest.approx(expected, rel=0.01)


def test_bad_calls(fmus):
    from fmpy.fmi1 import FMICallException

    op = Opened(fmus[(2, False)])
    s = op.slave("bad")
    s.instantiate()
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    s.exitInitializationMode()
    vr = op.vr
    for call in (
        lambda: s.setReal([vr["x"]], [float("nan")]),
        lambda: s.setReal([vr["v"]], [float("inf")]),
        lambda: s.setReal([vr["x"]], [1.0]),  # beyond the end stops
        lambda: s.doStep(0.0, -1e-3),  # negative step
        lambda: s.doStep(5.0, 1e-3),  # wrong communication point
        lambda: s.enterInitializationMode(),  # out of order
        lambda: s.setReal([vr["s_rel"]], [0.5]),  # fixed parameter after init
        lambda: s.setReal([vr["C_thermal"]], [25.0]),  # fixed: it adds the T state
        lambda: s.setReal([vr["F"]], [1.0]),
    ):  # an output
        with pytest.raises(FMICallException):
            call()
    s.doStep(0.0, 1e-3)  # still usable after rejected calls
    F = s.getReal([vr["F"]])[0]
    assert np.isfinite(F)
    s.terminate()
    s.freeInstance()


def test_null_logger_and_uri_forms(fmus, tmp_path):
    """A NULL logger must not crash; file:/ and percent-encoded URIs must load."""
    import ctypes as C

    from fmpy.fmi2 import fmi2CallbackFunctions

    op = Opened(fmus[(2, False)])
    weird = tmp_path / "with space"
    shutil.copytree(Path(op.dir) / "resources", weird)
    lib = C.CDLL(str(Path(op.dir) / "binaries" / "linux64" / "damper_a.so"))
    lib.fmi2Instantiate.restype = C.c_void_p
    lib.fmi2Instantiate.argtypes = [C.c_char_p, C.c_int, C.c_char_p, C.c_char_p, C.c_void_p, C.c_int, C.c_int]
    lib.fmi2FreeInstance.argtypes = [C.c_void_p]
    lib.fmi2DoStep.argtypes = [C.c_void_p, C.c_double, C.c_double, C.c_int]
    cb = fmi2CallbackFunctions()  # all NULL: no logger, default allocation
    for uri in ("file:" + str(weird).replace(" ", "%20"), "file://" + str(weird).replace(" ", "%20")):
        c = lib.fmi2Instantiate(b"n", 1, op.md.guid.encode(), uri.encode(), C.byref(cb), 0, 0)
        assert c, uri
        assert lib.fmi2DoStep(c, 0.0, 1e-3, 1) == 3  # out of order (not initialized): fmi2Error, no crash
        lib.fmi2FreeInstance(c)
    assert lib.fmi2Instantiate(b"n", 1, op.md.guid.encode(), b"file:///nonexistent", C.byref(cb), 0, 0) is None
    lib.fmi2DoStep(None, 0.0, 1e-3, 1)


def _host(tmp_path):
    cc = shutil.which("cc") or shutil.which("gcc")
    if not cc:
        pytest.skip("no C compiler")
    exe = tmp_path / "host"
    subprocess.run(
        [
            cc,
            "-O2",
            "-std=gnu99",
            "-I",
            str(fmu.fmi_headers()),
            str(ROOT / "fmu" / "tests" / "host.c"),
            "-o",
            str(exe),
            "-ldl",
            "-lm",
        ],
        check=True,
    )
    return exe


def _unpacked(path, tmp_path):
    d = tmp_path / "unz"
    with zipfile.ZipFile(path) as z:
        z.extractall(d)
    guid = fmpy.read_model_description(str(path)).guid
    return d / "binaries" / "linux64" / "damper_a.so", "file://" + str(d / "resources"), guid


def test_c_host(fmus, tmp_path):
    exe = _host(tmp_path)
    so, uri, guid = _unpacked(fmus[(2, False)], tmp_path)
    r = subprocess.run(
        [str(exe), str(so), uri, guid, "200"], capture_output=True, text=True, env=dict(os.environ, HOST_QUIET="1")
    )
    assert r.returncode == 0, r.stdout + r.stderr
    assert "fails 0" in r.stdout


@pytest.mark.skipif(not shutil.which("valgrind"), reason="valgrind not installed")
def test_c_host_valgrind(fmus, tmp_path):
    exe = _host(tmp_path)
    so, uri, guid = _unpacked(fmus[(2, False)], tmp_path)
    r = subprocess.run(
        [
            "valgrind",
            "--leak-check=full",
            "--show-leak-kinds=definite,indirect,possible",
            "--errors-for-leak-kinds=definite,indirect,possible",
            "--error-exitcode=9",
            str(exe),
            str(so),
            uri,
            guid,
            "60",
        ],
        capture_output=True,
        text=True,
        env=dict(os.environ, HOST_QUIET="1"),
    )
    assert r.returncode == 0, r.stderr[-3000:]
    assert "ERROR SUMMARY: 0 errors" in r.stderr


@pytest.mark.skipif(not shutil.which("x86_64-w64-mingw32-gcc"), reason="mingw-w64 not installed")
def test_win64_dll_imports(tmp_path, damper):
    p = fmu.export(damper, tmp_path / "w.fmu", fmi_version=2, platforms=("linux64", "win64"))
    with zipfile.ZipFile(p) as z:
        z.extract("binaries/win64/damper_a.dll", tmp_path)
    objdump = shutil.which("x86_64-w64-mingw32-objdump") or shutil.which("objdump")
    out = subprocess.run(
        [objdump, "-p", str(tmp_path / "binaries/win64/damper_a.dll")], capture_output=True, text=True, check=True
    ).stdout
    dlls = {line.split(":", 1)[1].strip().lower() for line in out.splitlines() if "DLL Name:" in line}
    assert dlls and dlls <= {"kernel32.dll", "msvcrt.dll", "ucrtbase.dll"} | {
        d for d in dlls if d.startswith("api-ms-win-crt-")
    }, dlls
    assert "fmi2DoStep" in out
    assert validate_fmu(str(p)) == []


def test_cli_export(tmp_path):
    from damperlab.cli import main

    out = tmp_path / "c.fmu"
    rc = main(["export-fmu", str(DEF), "--fmi", "3", "--set", "K1=1.1", "--out", str(out), "--json"])
    assert rc == 0 and out.is_file()
    md = fmpy.read_model_description(str(out))
    assert [v.start for v in md.modelVariables if v.name == "K1"][0] in ("1.1", 1.1)


# ---------------------------------------------------------------- T_ambient input
# A self-heating damper_b: C = 25 J/K, hA = 50 W/K, so the thermal time constant
# tau = C / hA = 0.5 s (short, so that a 2 s run shows the whole relaxation).
HOT_C, HOT_HA = 25.0, 50.0
HOT_TAU = HOT_C / HOT_HA
T_DEF = 293.15  # damper_b.toml: oil and ambient at 20 degC


@pytest.fixture(scope="module")
def hot_damper():
    return Damper.load("damper_b", {"thermal.heat_capacity_J_per_K": HOT_C, "thermal.heat_transfer_W_per_K": HOT_HA})


@pytest.fixture(scope="module")
def hot_fmus(tmp_path_factory, hot_damper):
    d = tmp_path_factory.mktemp("hot")
    return {
        (ver, src): fmu.export(hot_damper, d / f"h{ver}{'s' if src else ''}.fmu", fmi_version=ver, source=src)
        for ver in (2, 3)
        for src in (False, True)
    }


def _states(m, nx):
    """Continuous states of an FMPy FMU2Model / FMU3Model as a numpy array."""
    import ctypes as C

    buf = (C.c_double * nx)()
    m.getContinuousStates(buf, nx)
    return np.array(buf)


def _derivatives(m, nx):
    """State derivatives of an FMPy FMU2Model / FMU3Model as a numpy array."""
    import ctypes as C

    buf = (C.c_double * nx)()
    (m.getDerivatives if hasattr(m, "getDerivatives") else m.getContinuousStateDerivatives)(buf, nx)
    return np.array(buf)


def _at_rest_with_tamb(rows):
    """FMPy input signal: the damper at rest (x = v = a = 0) and T_ambient(t) from (t, K) rows."""
    sig = np.zeros(len(rows), dtype=[("time", float), ("x", float), ("v", float), ("a", float), ("T_ambient", float)])
    sig["time"] = [r[0] for r in rows]
    sig["T_ambient"] = [r[1] for r in rows]
    return sig


def test_value_references_agree_with_the_c_header():
    # invariant: src/damperlab/fmu.py mirrors fmu/dl_fmu.h (value references, T_ambient range)
    import re

    h = (ROOT / "fmu" / "dl_fmu.h").read_text()
    defs = dict(re.findall(r"^#define (VR_\w+|DLF_TAMB_\w+) ([0-9.]+)$", h, re.M))
    vrs = {k: int(v) for k, v in defs.items() if k.startswith("VR_") and hasattr(fmu, k)}
    assert {"VR_X", "VR_V", "VR_A", "VR_TAMB", "VR_F", "VR_SCALAR0", "VR_STATE0", "VR_DER0"} <= set(vrs)
    for name, val in vrs.items():
        assert getattr(fmu, name) == val, name
    assert fmu.TAMB_RANGE == (float(defs["DLF_TAMB_MIN"]), float(defs["DLF_TAMB_MAX"]))


@pytest.mark.parametrize("ver,src", [(2, False), (2, True), (3, False), (3, True)])
def test_t_ambient_is_a_continuous_input(fmus, hot_fmus, ver, src):
    # FMPy's validator is clean for the self-heating FMU too (the thermal-off one: test_validate)
    assert validate_fmu(str(hot_fmus[(ver, src)])) == []
    for path in (fmus[(ver, src)], hot_fmus[(ver, src)]):
        md = fmpy.read_model_description(str(path))
        tv = [v for v in md.modelVariables if v.name == "T_ambient"]
        assert len(tv) == 1, "one quantity, one variable: no T_ambient parameter besides the input"
        tv = tv[0]
        assert (tv.causality, tv.variability, tv.unit) == ("input", "continuous", "K")
        assert float(tv.start) == pytest.approx(T_DEF)  # both definitions: ambient_temperature_degC = 20
        assert tv.description and tv.valueReference == fmu.VR_TAMB
    md = fmpy.read_model_description(str(hot_fmus[(ver, src)]))
    deps = {d.variable.name: {q.name for q in d.dependencies} for d in md.derivatives}
    # C dT/dt = P_diss - hA (T - T_ambient): only der(T_state) depends on the ambient
    assert "T_ambient" in deps["der(T_state)"]
    assert all("T_ambient" not in v for k, v in deps.items() if k != "der(T_state)")
    assert all("T_ambient" not in {q.name for q in o.dependencies} for o in md.outputs)


@pytest.mark.parametrize("ver", [2, 3])
@pytest.mark.parametrize("kind", ["ModelExchange", "CoSimulation"])
def test_t_ambient_step_relaxes_the_oil_temperature(hot_fmus, ver, kind):
    """A 40 K step of the T_ambient input at 0.2 s, damper at rest, through FMPy's own loop
    (ME: CVODE; CS: the FMU's integrator at 10 ms steps, the input held over each step)."""
    from fmpy import simulate_fmu

    T1, ts = 333.15, 0.2
    sig = _at_rest_with_tamb([(0.0, T_DEF), (ts, T_DEF), (ts, T1), (3.0, T1)])  # repeated time: a step event
    r = simulate_fmu(
        str(hot_fmus[(ver, False)]),
        fmi_type=kind,
        input=sig,
        stop_time=2.0,
        output_interval=0.01,
        output=["oil_temperature", "P_dissipated"],
        relative_tolerance=1e-8 if kind == "ModelExchange" else None,
    )
    t, T = r["time"], r["oil_temperature"]
    # closed form of C dT/dt = -hA (T - T_amb) with T(ts) = T_DEF (T_oil = T_amb before the step):
    # T = T1 + (T_DEF - T1) exp(-(t - ts) / tau)
    ref = np.where(t < ts, T_DEF, T1 + (T_DEF - T1) * np.exp(-(t - ts) / HOT_TAU))
    err = np.abs(T - ref).max()
    # at rest the only heat source is the oil pushed through the valves by its own thermal
    # expansion: a first-order lag driven by P_diss <= P_max stays within P_max / hA of the
    # unheated closed form (plus 1 mK for the integrators)
    p_max = np.abs(r["P_dissipated"]).max()
    print(
        f"\nFMI {ver} {kind}: T_ambient step 40 K: max |T - closed form| = {1e3 * err:.2f} mK, "
        f"max P_diss = {p_max:.2f} W (bound {1e3 * p_max / HOT_HA:.1f} mK)"
    )
    assert p_max < 0.01 * HOT_HA * (T1 - T_DEF)  # 'at rest': P_diss is under 1 % of the cooling power
    assert err <= p_max / HOT_HA + 1e-3
    assert T[t >= 1.99][0] == pytest.approx(T1 + (T_DEF - T1) * np.exp(-1.79 / HOT_TAU), abs=0.05)


def _cs_ramp(op, r, h, derivatives, T_end=2.0):
    """FMI 2 CS, damper at rest, T_ambient = T_DEF + r t set at each communication point."""
    vr = op.vr
    s = op.slave("ramp")
    s.instantiate()
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    s.exitInitializationMode()
    ts, Ts = [], []
    for k in range(int(round(T_end / h))):
        t = k * h
        s.setReal([vr["T_ambient"]], [T_DEF + r * t])
        if derivatives:
            s.setRealInputDerivatives([vr["T_ambient"]], [1], [r])
        s.doStep(t, h)
        ts.append((k + 1) * h)
        Ts.append(s.getReal([vr["oil_temperature"]])[0])
    T_amb_end = s.getReal([vr["T_ambient"]])[0]
    s.terminate()
    s.freeInstance()
    return np.array(ts), np.array(Ts), T_amb_end


def test_t_ambient_ramp_with_input_derivatives_fmi2_cs(hot_fmus):
    """fmi2SetRealInputDerivatives on T_ambient: the step runs at the ramp's mean over the step."""
    op = Opened(hot_fmus[(2, False)])
    r, h = 20.0, 0.1  # 20 K/s, 100 ms steps (h = tau / 5: a coarse grid on purpose)
    t, Td, T_end = _cs_ramp(op, r, h, True)
    _, Th, T_end_held = _cs_ramp(op, r, h, False)
    # closed form of tau dT/dt = T_amb - T, T_amb = T0 + r t, T(0) = T0:
    # T = T0 + r t - r tau (1 - exp(-t / tau))
    ref = T_DEF + r * t - r * HOT_TAU * (1 - np.exp(-t / HOT_TAU))
    e_d, e_h = np.abs(Td - ref).max(), np.abs(Th - ref).max()
    print(
        f"\nT_ambient ramp 20 K/s, CS 100 ms: max |T - closed form| with input derivatives {1e3 * e_d:.1f} mK, "
        f"held {1e3 * e_h:.0f} mK"
    )
    # with derivatives: the step mean misses the exact response by r h^3 / (12 tau^2) per step,
    # which the lag sums to r h^2 / (12 tau) = 33 mK; the self-heating from thermal-expansion
    # flows adds up to P_max / hA (< 60 mK, test above)
    assert e_d < r * h * h / (12 * HOT_TAU) + 0.06
    # held: the input lags by h/2 on average, so T lags by r h / 2 = 1 K in the ramp's steady state
    assert e_h == pytest.approx(r * h / 2, rel=0.1)
    # the input ends the step at its extrapolated value (x does likewise); held, it stays as set
    assert T_end == pytest.approx(T_DEF + r * 2.0) and T_end_held == pytest.approx(T_DEF + r * (2.0 - h))


def _me_in_continuous_time(op):
    """An FMI 2 or 3 ME instance of ``op`` in continuous-time mode, with its real
    setter, getter and directional-derivative call."""
    m = op.model("dd")
    set_r, get_r = op.initialized(m)
    m.enterContinuousTimeMode()
    return m, set_r, get_r, m.getDirectionalDerivative


@pytest.mark.parametrize("ver", [2, 3])
def test_t_ambient_directional_derivative_me(hot_fmus, ver):
    """ME: setting T_ambient changes dT/dt at once; its partial derivative is hA / C."""
    op = Opened(hot_fmus[(ver, False)])
    vr = op.vr
    m, set_r, get_r, dd = _me_in_continuous_time(op)
    der_names = [f"der({n})" for n in ("m_rebound_dev", "m_compression_dev", "m_reservoir_dev", "z", "T_state")]
    unknowns = [vr[n] for n in der_names] + [vr["F"], vr["oil_temperature"]]
    f0 = _derivatives(m, 6)  # the states above, then x_rod
    set_r([vr["T_ambient"]], [T_DEF + 10.0])
    f1 = _derivatives(m, 6)
    # dT/dt = (P_diss - hA (T - T_amb)) / C: +10 K of ambient is +10 hA / C = +20 K/s at once
    assert f1[4] - f0[4] == pytest.approx(10.0 * HOT_HA / HOT_C, rel=1e-9)
    others = [0, 1, 2, 3, 5]
    np.testing.assert_array_equal(f1[others], f0[others])  # no other derivative sees the ambient
    s = np.array(dd(unknowns, [vr["T_ambient"]], [1.0]))
    print(f"\nFMI {ver} ME: d der(T_state) / d T_ambient = {s[4]:.12g} 1/s (hA/C = {HOT_HA / HOT_C:g})")
    assert s[4] == pytest.approx(HOT_HA / HOT_C, rel=1e-12)
    np.testing.assert_array_equal(s[[0, 1, 2, 3, 5, 6]], 0.0)
    assert get_r([vr["T_ambient"]])[0] == T_DEF + 10.0
    m.terminate()
    m.freeInstance()


def test_t_ambient_is_harmless_without_the_heating_model(fmus):
    """damper_a has no [thermal] model (C = 0): T_ambient is accepted and changes nothing."""
    op = Opened(fmus[(2, False)])
    xf, vf, af = sine(8e-3, 30)
    a = CSRun(op, xf, vf, af, name="a")
    b = CSRun(op, xf, vf, af, name="b")
    Fa, Fb = [], []
    for k in range(60):
        if k == 20:
            b.s.setReal([op.vr["T_ambient"]], [353.15])
            b.s.setRealInputDerivatives([op.vr["T_ambient"]], [1], [5.0])
        Fa.append(a.step())
        Fb.append(b.step())
    assert b.s.getReal([op.vr["oil_temperature"]])[0] == pytest.approx(293.15)
    a.free()
    b.free()
    np.testing.assert_array_equal(Fb, Fa)  # bit for bit
    m = op.model()
    m.instantiate()
    m.setupExperiment(startTime=0.0)
    m.enterInitializationMode()
    m.exitInitializationMode()
    m.enterContinuousTimeMode()
    nx = op.md.numberOfContinuousStates
    f0 = _derivatives(m, nx)
    m.setReal([op.vr["T_ambient"]], [253.15])
    np.testing.assert_array_equal(_derivatives(m, nx), f0)
    sens = m.getDirectionalDerivative(
        [op.vr[f"der({n})"] for n in ("m_rebound_dev", "z")] + [op.vr["F"]], [op.vr["T_ambient"]], [1.0]
    )
    assert list(sens) == [0.0, 0.0, 0.0]
    m.terminate()
    m.freeInstance()


@pytest.mark.parametrize("ver,kind", [(2, "cs"), (2, "me"), (3, "cs")])
def test_t_ambient_bad_values_are_errors(hot_fmus, ver, kind, capfd):
    """NaN, inf, <= 0 K, a value in degC by mistake, an absurd one: an error status with a
    logged message, the input unchanged and the instance still usable."""
    from fmpy.fmi1 import FMICallException

    op = Opened(hot_fmus[(ver, False)])
    vr = op.vr
    logged = []
    inst = op.slave("bad") if kind == "cs" else op.model("bad")
    log = {} if ver == 2 else {"logMessage": lambda env, status, cat, msg: logged.append(msg.decode())}
    set_r, get_r = op.initialized(inst, **log)
    for bad in (float("nan"), float("inf"), float("-inf"), -10.0, 0.0, 20.0, 1e4):
        with pytest.raises(FMICallException):
            set_r([vr["T_ambient"]], [bad])
        assert get_r([vr["T_ambient"]])[0] == T_DEF
    if ver == 2 and kind == "cs":
        with pytest.raises(FMICallException):  # a non-finite rate
            inst.setRealInputDerivatives([vr["T_ambient"]], [1], [float("nan")])
        inst.setRealInputDerivatives([vr["T_ambient"]], [1], [-2e3])  # would leave the range within 0.1 s
        with pytest.raises(FMICallException):
            inst.doStep(0.0, 0.1)  # rejected; the offending derivative is dropped, the step below holds
    if kind == "cs":
        inst.doStep(0.0, 1e-3)
    else:
        inst.enterContinuousTimeMode()
        assert np.all(np.isfinite(_derivatives(inst, op.md.numberOfContinuousStates)))
    T = get_r([vr["oil_temperature"]])[0]
    assert T == pytest.approx(T_DEF, abs=1e-6)
    inst.terminate()
    inst.freeInstance()
    text = "\n".join(logged) + capfd.readouterr().out
    assert "T_ambient = 20 K is outside" in text and "kelvin expected" in text


@pytest.mark.skipif(shutil.which("cc") is None or shutil.which("nm") is None, reason="needs cc and nm")
def test_two_source_fmus_link_statically_into_one_program(tmp_path, fmus, damper):
    """A front and a rear damper as source FMUs in one statically linked program.

    The importer compiles each FMU's sources with FMI2_FUNCTION_PREFIX=<ident>_; every
    external symbol must then carry the prefix (checked with nm), the two link
    without clashes, and each steps exactly as its binary FMU does under FMPy.
    """
    b = Damper.load(ROOT / "dampers" / "damper_b.toml")
    srcs = {"damper_a": fmus[(2, True)], "damper_b": fmu.export(b, tmp_path / "b.fmu", fmi_version=2, source=True)}
    objs, defs = [], []
    for ident, path in srcs.items():
        d = tmp_path / ident
        with zipfile.ZipFile(path) as z:
            z.extractall(d)
        md = fmpy.read_model_description(str(path))
        vr = {v.name: v.valueReference for v in md.modelVariables}
        defs += [f'-DGUID_{ident[-1].upper()}="{md.guid}"', f'-DRES_{ident[-1].upper()}="file://{d}/resources"']
        files = md.buildConfigurations[0].sourceFileSets[0].sourceFiles  # FMI 2 <SourceFiles>
        for f in files:
            o = tmp_path / f"{ident}_{Path(f).stem}.o"
            subprocess.run(
                [
                    "cc",
                    "-c",
                    "-O2",
                    "-std=c99",
                    f"-DFMI2_FUNCTION_PREFIX={ident}_",
                    "-I",
                    str(d / "sources"),
                    "-I",
                    str(fmu.fmi_headers()),
                    str(d / "sources" / f),
                    "-o",
                    str(o),
                ],
                check=True,
            )
            objs.append(o)
        syms = subprocess.run(
            ["nm", "-g", "--defined-only", "-P", *map(str, objs[-len(files) :])],
            capture_output=True,
            text=True,
            check=True,
        ).stdout.splitlines()
        names = [ln.split()[0] for ln in syms if len(ln.split()) >= 2 and not ln.endswith(":")]
        bad = [n for n in names if not n.startswith(ident + "_")]
        assert names and not bad, f"{ident}: unprefixed external symbols {bad}"
    exe = tmp_path / "two"
    subprocess.run(
        [
            "cc",
            "-O2",
            "-std=c99",
            "-DPFX_A=damper_a_",
            "-DPFX_B=damper_b_",
            *defs,
            f"-DVR_X={vr['x']}",
            f"-DVR_V={vr['v']}",
            f"-DVR_F={vr['F']}",
            "-I",
            str(fmu.fmi_headers()),
            str(ROOT / "fmu" / "tests" / "two_static.c"),
            *map(str, objs),
            "-o",
            str(exe),
            "-lm",
        ],
        check=True,
    )
    out = subprocess.run([str(exe)], capture_output=True, text=True, check=True).stdout
    F = np.array([list(map(float, ln.split())) for ln in out.splitlines()])
    # the same run through each binary FMU under FMPy (tests/fmu_drivers.CSRun: input
    # derivatives set, 1 ms): the linked program must reproduce both exactly
    xf, vf, af = sine(8e-3, 30)
    Fa = CSRun(Opened(fmus[(2, False)]), xf, vf, af).run(0.1)[1]
    Fb = CSRun(Opened(fmu.export(b, tmp_path / "b_bin.fmu", fmi_version=2)), xf, vf, af).run(0.1)[1]
    np.testing.assert_allclose(F[:, 0], Fa, rtol=1e-9, atol=1e-6)
    np.testing.assert_allclose(F[:, 1], Fb, rtol=1e-9, atol=1e-6)
    assert not np.allclose(F[:, 0], F[:, 1])  # two different dampers


@pytest.mark.parametrize("A,f", [(15, 6), (8, 30)])
def test_fmi3_intermediate_update_samples_the_inputs(fmus, damper, A, f):
    """FMI 3 CS with intermediate update: the host sets x, v at the FMU's intermediate
    points, and the 1 ms co-simulation keeps the loop that holding v loses."""
    T, settle = (3 / f, 1 / f) if f < 10 else (10 / f, 3 / f)
    xf, vf, _ = sine(A * 1e-3, f)
    tr, Fr = reference(damper, A, f, T)
    t0, F0, _ = fmi3_cs(Opened(fmus[(3, False)]), xf, vf, T)
    t1, F1, per_step = fmi3_cs(Opened(fmus[(3, False)]), xf, vf, T, sample=True)
    t2, F2, _ = fmi3_cs(Opened(fmus[(3, False)]), xf, vf, T, sample=False)
    e0, e1, e2 = (rms_rel(t, F, tr, Fr, settle) for t, F in ((t0, F0), (t1, F1), (t2, F2)))
    print(
        f"\nFMI 3 CS 1 ms, {A} mm @ {f} Hz: held v {100 * e0:.3f} %, intermediate update sampling x, v "
        f"{100 * e1:.3f} % ({per_step:.2f} callbacks per step), callback that sets nothing {100 * e2:.3f} %"
    )
    # at least four samples per step (sub-steps of at most h/4): three intermediate points
    assert per_step >= 3
    # the CS agreement bound (0.5 % of peak, RMS) against the in-process model,
    # and far below the held-input error (3.8 % / 0.6 %, docs/fmu-guide.md)
    assert e1 < 0.005 and e1 < e0 / 5
    # a host that only listens gets the held-input result (the same input polynomials,
    # cut at other points: integration differences only)
    assert e2 == pytest.approx(e0, rel=0.1)


def test_fmi3_intermediate_update_allows_inputs_only(fmus):
    """In intermediate update mode the host may get outputs and set inputs; a parameter
    or a doStep there is an error, and the step still completes."""
    from fmpy.fmi1 import FMICallException

    seen = {}

    def on_iu(s, vr, t):
        if seen:
            return
        seen["F"] = s.getFloat64([vr["F"]])[0]
        for name, call in (
            ("parameter", lambda: s.setFloat64([vr["K1"]], [1.1])),
            ("doStep", lambda: s.doStep(t, 1e-4)),
        ):
            try:
                call()
                seen[name] = "accepted"
            except FMICallException:
                seen[name] = "error"

    xf, vf, _ = sine(8e-3, 30)
    t, F, _ = fmi3_cs(Opened(fmus[(3, False)]), xf, vf, 0.01, sample=True, on_iu=on_iu)
    assert np.isfinite(seen["F"]) and seen["parameter"] == "error" and seen["doStep"] == "error"
    assert np.all(np.isfinite(F))


# ---------------------------------------------------------------- hostile hosts
def _hostile(tmp_path, extra=()):
    cc = shutil.which("cc") or shutil.which("gcc")
    if not cc:
        pytest.skip("no C compiler")
    exe = tmp_path / ("hostile" + ("_asan" if extra else ""))
    subprocess.run(
        [
            cc,
            "-O1",
            "-g",
            "-std=gnu99",
            *extra,
            "-I",
            str(fmu.fmi_headers()),
            str(ROOT / "fmu" / "tests" / "hostile.c"),
            "-o",
            str(exe),
            "-ldl",
            "-lm",
        ],
        check=True,
    )
    return exe


def _asan_ok(cc, tmp_path):
    """True when cc builds and runs an AddressSanitizer program here."""
    src = tmp_path / "asan_probe.c"
    src.write_text("int main(void){return 0;}\n")
    exe = tmp_path / "asan_probe"
    r = subprocess.run([cc, "-fsanitize=address", str(src), "-o", str(exe)], capture_output=True)
    return r.returncode == 0 and subprocess.run([str(exe)], capture_output=True).returncode == 0


def _counts(out):
    m = re.search(r"tried (\d+) refused (\d+) accepted_finite (\d+) crash (\d+)", out)
    assert m, out
    return tuple(int(g) for g in m.groups())


@pytest.mark.parametrize("kind", ["cs", "me"])
def test_corrupted_states_are_refused_or_finite(fmus, tmp_path, kind):
    """Every 4-byte word of a serialized state, flipped, one bit flipped, 0x7fffffff
    and -1, as it is (the checksum must refuse each) and with the checksum
    recomputed (the field validation must refuse it or give finite results): no
    crash.  With AddressSanitizer where the compiler has it, so an out-of-bounds
    access that happens not to crash still fails the run."""
    cc = shutil.which("cc") or shutil.which("gcc")
    if not cc:
        pytest.skip("no C compiler")
    op = Opened(fmus[(2, True)])
    src = Path(op.dir) / "sources"
    flags = ["-fsanitize=address", "-fno-omit-frame-pointer"] if cc and _asan_ok(cc, tmp_path) else []
    so = tmp_path / "damper_a.so"
    subprocess.run(
        [
            cc,
            "-shared",
            "-fPIC",
            "-O1",
            "-g",
            "-std=c99",
            *flags,
            "-I",
            str(src),
            "-I",
            str(fmu.fmi_headers()),
            *[str(f) for f in sorted(src.glob("*.c"))],
            "-o",
            str(so),
            "-lm",
        ],
        check=True,
    )
    exe = _hostile(tmp_path, flags)
    uri = "file://" + str(Path(op.dir) / "resources")
    r = subprocess.run(
        [str(exe), str(so), uri, op.md.guid, kind],
        capture_output=True,
        text=True,
        env=dict(os.environ, ASAN_OPTIONS="detect_leaks=1:abort_on_error=0"),
    )
    print(r.stdout, "asan" if flags else "no asan")
    assert r.returncode == 0, r.stdout + r.stderr[-3000:]
    tried, refused, accepted, crash = _counts(r.stdout)
    # four corruptions of each word, minus those equal to the word, twice; minus the checksum word re-signed
    nw = int(re.search(r"words (\d+)", r.stdout).group(1))
    assert 2 * 3 * nw - 4 <= tried <= 2 * 4 * nw
    assert crash == 0 and refused + accepted == tried
    assert refused >= tried // 2  # at least every raw corruption (the checksum) is refused


@pytest.mark.skipif(not shutil.which("valgrind"), reason="valgrind not installed")
@pytest.mark.parametrize("kind", ["cs"])  # Model Exchange: the full sweep above, under ASan
def test_corrupted_states_under_valgrind(fmus, tmp_path, kind):
    """The hostile sweep under valgrind, over the words that hold the header, the
    counts and scalars of the parameter block, and everything after the node and
    element tables (the integrator, inputs, outputs): no invalid access, no leak."""
    import ctypes as C

    from damperlab import _core

    exe = _hostile(tmp_path)
    so, uri, guid = _unpacked(fmus[(2, False)], tmp_path)
    _core.lib.dl_params_sizeof.restype = C.c_size_t
    p_words = _core.lib.dl_params_sizeof() // 4
    r = subprocess.run(
        [
            "valgrind",
            "-q",
            "--leak-check=full",
            "--errors-for-leak-kinds=definite,indirect",
            "--error-exitcode=9",
            str(exe),
            str(so),
            uri,
            guid,
            kind,
            "0",
            "72",
            str(8 + p_words - 16),
            str(10**6),
        ],
        capture_output=True,
        text=True,
    )
    print(r.stdout)
    assert r.returncode == 0, r.stdout + r.stderr[-3000:]
    tried, refused, accepted, crash = _counts(r.stdout)
    assert tried > 1000 and crash == 0 and refused + accepted == tried


def _fmi_error():
    from fmpy.fmi1 import FMICallException

    return FMICallException


@pytest.mark.parametrize("ver", [2, 3])
def test_double_free_of_a_state_is_an_error(fmus, ver):
    """A second FreeFMUstate of the same pointer (the standard forbids it) is an
    error, not "double free or corruption"; so are set and free of a state of
    another instance."""
    import ctypes as C

    op = Opened(fmus[(ver, False)])
    a, b = op.slave("a"), op.slave("b")
    op.initialized(a)
    op.initialized(b)
    st = a.getFMUState()
    kept = type(st)(st.value)  # the host keeps a copy of the pointer
    a.freeFMUState(st)
    assert not st.value  # the FMU cleared the host's handle
    with pytest.raises(_fmi_error()):
        a.freeFMUState(kept)  # freed already
    with pytest.raises(_fmi_error()):
        a.setFMUState(kept)
    sb = b.getFMUState()
    with pytest.raises(_fmi_error()):
        a.setFMUState(sb)  # another instance's
    with pytest.raises(_fmi_error()):
        a.freeFMUState(type(sb)(sb.value))
    b.freeFMUState(sb)
    assert C.c_void_p(sb.value).value is None
    for s in (a, b):
        s.terminate()
        s.freeInstance()


def _serialized(op, kind):
    inst = op.slave("s") if kind == "cs" else op.model("s")
    op.initialized(inst)
    st = inst.getFMUState()
    data = inst.serializeFMUState(st) if op.version == 3 else inst.serializeFMUstate(st)
    inst.freeFMUState(st)
    inst.terminate()
    inst.freeInstance()
    return data


def _deserialize(inst, op, data):
    return inst.deserializeFMUState(data) if op.version == 3 else inst.deSerializeFMUstate(data)


def test_foreign_states_are_refused(fmus, hot_fmus, capfd):
    """A Co-Simulation state into a Model Exchange instance, an FMI 3 state into
    an FMI 2 instance and a state of another damper (another parameter block)
    are each refused with an error naming what is wrong; the own state loads."""
    op2, op3, oph = Opened(fmus[(2, False)]), Opened(fmus[(3, False)]), Opened(hot_fmus[(2, False)])
    cs2 = _serialized(op2, "cs")
    me = op2.model("me")
    op2.initialized(me)
    cases = [
        (cs2, "Co-Simulation state cannot be loaded into a Model Exchange"),
        (_serialized(op3, "me"), "FMI 3 state cannot be loaded into an FMI 2"),
        (_serialized(oph, "me"), "another parameter block"),
    ]
    for data, _why in cases:
        with pytest.raises(_fmi_error()):
            _deserialize(me, op2, data)
    st = _deserialize(me, op2, _serialized(op2, "me"))
    me.setFMUState(st)
    me.freeFMUState(st)
    me.terminate()
    me.freeInstance()
    err = capfd.readouterr()
    text = err.out + err.err
    for _, why in cases:
        assert why in text, why


@pytest.mark.parametrize("ver", [2, 3])
def test_instantiates_from_a_folder_named_100_percent_41_done(fmus, tmp_path, ver):
    """FMI 2 gets a URI (percent-decoded), FMI 3 a plain path (used as it is):
    both load the resources of a folder whose name holds '%41'."""
    d = tmp_path / "100%41done"
    shutil.copytree(Opened(fmus[(ver, False)]).dir, d)
    r = fmpy.simulate_fmu(str(d), fmi_type="CoSimulation", stop_time=0.01, output_interval=1e-3, output=["F"])
    assert len(r) == 11 and np.all(np.isfinite(r["F"]))


def test_every_parameter_has_a_range(fmus):
    """Min <= start <= max for every parameter, in both FMI versions, and the
    ranges are those of damperlab.fmu.PARAM_RANGES."""
    for ver in (2, 3):
        md = fmpy.read_model_description(str(fmus[(ver, False)]))
        params = [v for v in md.modelVariables if v.causality == "parameter"]
        assert len(params) > 30
        for v in params:
            r = fmu.param_range(v.name)
            if v.name in ("rtol", "atol_p"):
                continue  # solver tolerances, checked by their own rule in dl_fmu.c
            assert r is not None, v.name
            assert float(v.min) == r[0] and float(v.max) == r[1], v.name
            assert r[0] <= float(v.start) <= r[1], v.name


@pytest.mark.parametrize("ver", [2, 3])
def test_out_of_range_parameters_are_errors(fmus, ver, capfd):
    """LeakageGap = 1 m, m_moving = -1 kg, solver_method = 7 or 1.5, K1 = 0 and
    s_rel = 1 are refused before initialization and (the tunable ones) between
    steps; the FMU steps on afterwards."""
    op = Opened(fmus[(ver, False)])
    s = op.slave("r")
    logged = []
    s.instantiate(**({} if ver == 2 else {"logMessage": lambda env, status, cat, msg: logged.append(msg.decode())}))
    set_r = s.setReal if ver == 2 else s.setFloat64
    bad = [
        ("leakageGap", 1.0),
        ("m_moving", -1.0),
        ("solver_method", 7.0),
        ("solver_method", 1.5),
        ("K1", 0.0),
        ("s_rel", 1.0),
        ("gas_preload", -1e5),
    ]
    for name, val in bad:
        with pytest.raises(_fmi_error()):
            set_r([op.vr[name]], [val])
    if ver == 2:
        s.setupExperiment(startTime=0.0)
        s.enterInitializationMode()
    else:
        s.enterInitializationMode(startTime=0.0)
    s.exitInitializationMode()
    for name, val in bad:
        if name == "s_rel":
            continue  # fixed after initialization anyway
        with pytest.raises(_fmi_error()):
            set_r([op.vr[name]], [val])
    s.doStep(0.0, 1e-3)
    F = (s.getReal if ver == 2 else s.getFloat64)([op.vr["F"]])[0]
    assert np.isfinite(F)
    s.terminate()
    s.freeInstance()
    text = "\n".join(logged) + capfd.readouterr().out
    assert "leakageGap = 1 is outside (0, 0.001]" in text
