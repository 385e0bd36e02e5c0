"""FMU export checks with FMPy, the independent importer (issue 3).

Expected numbers and their sources:
- the in-process model: ``Damper.simulate`` at rtol 1e-7 on a 0.1 ms grid (the core's
  own integrator, cubic Hermite inputs);
- CVODE: FMPy's SUNDIALS CVODE (BDF) integrating the Model Exchange FMU, an integrator
  independent of the core's Rosenbrock method.
"""

from __future__ import annotations

import os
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
from fmu_drivers import CSRun, Opened, me_cvode, sine  # noqa: E402

from damperlab import fmu  # noqa: E402
from damperlab.model import Damper  # noqa: E402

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
    assert {"binaries/linux64/damper_a.so", "resources/damper.params", "resources/damper_a.toml",
            "sources/fmi2_damper.c", "sources/model.c"} <= names
    with zipfile.ZipFile(fmus[(3, True)]) as z:
        names = set(z.namelist())
    assert {"binaries/x86_64-linux/damper_a.so", "sources/buildDescription.xml"} <= names
    md2 = fmpy.read_model_description(str(fmus[(2, False)]))
    cs = md2.coSimulation
    assert cs.canHandleVariableCommunicationStepSize and cs.canInterpolateInputs
    assert cs.maxOutputDerivativeOrder >= 1 and cs.canGetAndSetFMUstate
    assert md2.modelExchange.providesDirectionalDerivative
    names = {v.name for v in md2.modelVariables}
    assert {"x", "v", "a", "F", "p_rebound", "p_compression", "p_reservoir", "V_gas", "P_dissipated", "cavitation",
            "K1", "K4", "ScaleAch1", "leakageGap", "s_rel", "gas_preload", "F_coulomb", "T_oil"} <= names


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
    print(f"\n{A} mm @ {f} Hz: RMS error / peak force: ME+CVODE {100 * e_me:.3f} %, "
          f"CS 1 ms with input derivatives {100 * e_cs:.3f} %, without {100 * e_no:.3f} %")
    # issue 3: ME under CVODE (the independent integrator) and CS at 1 ms with input derivatives
    # match the in-process model within 0.5 % of the peak force (RMS)
    assert e_me < 0.005
    assert e_cs < 0.005
    if f == 30:  # issue 3: the 30 Hz loop stays within 1 % with interpolated inputs, and is lost without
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
    r = simulate_fmu(str(fmus[(3, False)]), fmi_type="CoSimulation", input=sig, output=["F"], stop_time=T,
                     output_interval=1e-3)
    # FMPy sets the inputs at t_k and reads F at t_k + h: compare at the step ends
    e = rms_rel(r["time"][1:], r["F"][1:], tr, Fr, 2 / f)
    print(f"\nFMI 3 CS, 1 ms, held v: {100 * e:.3f} %")
    # closed form for the bound: holding v over h = 1 ms at 6 Hz misplaces x by up to
    # A w^2 h^2 / 2 (0.5 % of A) and v by A w^2 h (3.8 % of the peak velocity, half of it on
    # average over the step); 2 % of the peak force covers that input error
    assert e < 0.02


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


def test_bad_calls(fmus):
    from fmpy.fmi1 import FMICallException
    op = Opened(fmus[(2, False)])
    s = op.slave("bad")
    s.instantiate()
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    s.exitInitializationMode()
    vr = op.vr
    for call in (lambda: s.setReal([vr["x"]], [float("nan")]),
                 lambda: s.setReal([vr["v"]], [float("inf")]),
                 lambda: s.setReal([vr["x"]], [1.0]),               # beyond the end stops
                 lambda: s.doStep(0.0, -1e-3),                      # negative step
                 lambda: s.doStep(5.0, 1e-3),                       # wrong communication point
                 lambda: s.enterInitializationMode(),               # out of order
                 lambda: s.setReal([vr["s_rel"]], [0.5]),           # fixed parameter after init
                 lambda: s.setReal([vr["F"]], [1.0])):              # an output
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
    subprocess.run([cc, "-O2", "-std=gnu99", "-I", str(fmu.fmi_headers()), str(ROOT / "fmu" / "tests" / "host.c"),
                    "-o", str(exe), "-ldl", "-lm"], check=True)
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
    r = subprocess.run([str(exe), str(so), uri, guid, "200"], capture_output=True, text=True,
                       env=dict(os.environ, HOST_QUIET="1"))
    assert r.returncode == 0, r.stdout + r.stderr
    assert "fails 0" in r.stdout


@pytest.mark.skipif(not shutil.which("valgrind"), reason="valgrind not installed")
def test_c_host_valgrind(fmus, tmp_path):
    exe = _host(tmp_path)
    so, uri, guid = _unpacked(fmus[(2, False)], tmp_path)
    r = subprocess.run(["valgrind", "--leak-check=full", "--show-leak-kinds=definite,indirect,possible",
                        "--errors-for-leak-kinds=definite,indirect,possible", "--error-exitcode=9",
                        str(exe), str(so), uri, guid, "60"], capture_output=True, text=True,
                       env=dict(os.environ, HOST_QUIET="1"))
    assert r.returncode == 0, r.stderr[-3000:]
    assert "ERROR SUMMARY: 0 errors" in r.stderr


@pytest.mark.skipif(not shutil.which("x86_64-w64-mingw32-gcc"), reason="mingw-w64 not installed")
def test_win64_dll_imports(tmp_path, damper):
    p = fmu.export(damper, tmp_path / "w.fmu", fmi_version=2, platforms=("linux64", "win64"))
    with zipfile.ZipFile(p) as z:
        z.extract("binaries/win64/damper_a.dll", tmp_path)
    objdump = shutil.which("x86_64-w64-mingw32-objdump") or shutil.which("objdump")
    out = subprocess.run([objdump, "-p", str(tmp_path / "binaries/win64/damper_a.dll")], capture_output=True,
                         text=True, check=True).stdout
    dlls = {line.split(":", 1)[1].strip().lower() for line in out.splitlines() if "DLL Name:" in line}
    assert dlls and dlls <= {"kernel32.dll", "msvcrt.dll", "ucrtbase.dll"} | {
        d for d in dlls if d.startswith("api-ms-win-crt-")}, dlls
    assert "fmi2DoStep" in out
    assert validate_fmu(str(p)) == []


def test_cli_export(tmp_path):
    from damperlab.cli import main
    out = tmp_path / "c.fmu"
    rc = main(["export-fmu", str(DEF), "--fmi", "3", "--set", "K1=1.1", "--out", str(out), "--json"])
    assert rc == 0 and out.is_file()
    md = fmpy.read_model_description(str(out))
    assert [v.start for v in md.modelVariables if v.name == "K1"][0] in ("1.1", 1.1)
