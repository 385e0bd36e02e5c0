# SPDX-License-Identifier: Apache-2.0
"""FMPy-based drivers for the FMU tests and the benchmark.

FMPy's ``simulate_fmu`` applies continuous inputs of a Model Exchange FMU only at
output points (zero-order hold, and CVODE in CV_NORMAL mode steps past them; the FMU
copes with that, tests/test_fmu.py runs it plainly too), and its
Co-Simulation input-derivative path sizes its derivative buffer for 9 inputs.  These
drivers therefore call FMPy's FMU classes and its CVODE wrapper directly, with the
input evaluated at every right-hand-side call (ME) or set with its derivatives at
every communication point (CS).  :func:`c_cvode` runs the C host
benchmarks/cvode_host.c (SUNDIALS CVODE in C on the ME binary) for the benchmark and its
smoke test.
"""

from __future__ import annotations

import ctypes.util
import os
import re
import shutil
import subprocess
import tempfile
from pathlib import Path

import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Model, FMU2Slave
from fmpy.fmi3 import FMU3Model, FMU3Slave


class Opened:
    """An unpacked FMU: its model description, value references by name, and FMPy
    instances of the FMI version it declares (``slave`` for CS, ``model`` for ME)."""

    def __init__(self, fmu_path):
        fmu_path = str(fmu_path)
        self.md = read_model_description(fmu_path)
        self.dir = extract(fmu_path)
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.version = int(self.md.fmiVersion.split(".")[0])

    def slave(self, name="cs"):
        cls = FMU2Slave if self.version == 2 else FMU3Slave
        return cls(
            guid=self.md.guid,
            unzipDirectory=self.dir,
            modelIdentifier=self.md.coSimulation.modelIdentifier,
            instanceName=name,
        )

    def model(self, name="me"):
        cls = FMU2Model if self.version == 2 else FMU3Model
        return cls(
            guid=self.md.guid,
            unzipDirectory=self.dir,
            modelIdentifier=self.md.modelExchange.modelIdentifier,
            instanceName=name,
        )

    def initialized(self, inst, x=None, v=None, **instantiate):
        """Instantiate ``inst`` and take it through initialization at t = 0 (FMI 2 or 3),
        setting the inputs x and v when given.  Returns its real setter and getter."""
        inst.instantiate(**instantiate)
        if self.version == 2:
            inst.setupExperiment(startTime=0.0)
            inst.enterInitializationMode()
            set_r, get_r = inst.setReal, inst.getReal
        else:
            inst.enterInitializationMode(startTime=0.0)
            set_r, get_r = inst.setFloat64, inst.getFloat64
        if x is not None:
            set_r([self.vr["x"], self.vr["v"]], [x, v])
        inst.exitInitializationMode()
        return set_r, get_r


def sine(A_m, f_hz):
    w = 2 * np.pi * f_hz
    return (lambda t: A_m * np.sin(w * t), lambda t: A_m * w * np.cos(w * t), lambda t: -A_m * w * w * np.sin(w * t))


class CSRun:
    """One co-simulation instance stepped by the caller (so several can alternate)."""

    def __init__(self, op: Opened, xf, vf, af, h=1e-3, derivatives=True, params=None, name="cs"):
        self.op, self.xf, self.vf, self.af, self.h, self.deriv = op, xf, vf, af, h, derivatives
        self.s = op.slave(name)
        self.s.instantiate()
        self.s.setupExperiment(startTime=0.0)
        vr = op.vr
        if params:
            self.s.setReal([vr[k] for k in params], list(params.values()))
        self.s.enterInitializationMode()
        self.s.setReal([vr["x"], vr["v"]], [xf(0.0), vf(0.0)])
        self.s.exitInitializationMode()
        self.t = 0.0
        self.k = 0
        self.vrs = [vr["x"], vr["v"]]
        self.vF = vr["F"]

    def step(self):
        t = self.t
        self.s.setReal(self.vrs, [self.xf(t), self.vf(t)])
        if self.deriv:
            # d/dt x = v, d/dt v = a: the exact rates of the input signal
            self.s.setRealInputDerivatives(self.vrs, [1, 1], [self.vf(t), self.af(t)])
        self.s.doStep(t, self.h)
        self.k += 1
        self.t = self.k * self.h
        return self.s.getReal([self.vF])[0]

    def run(self, T):
        n = int(round(T / self.h))
        t = np.arange(1, n + 1) * self.h
        F = np.array([self.step() for _ in range(n)])
        return t, F

    def free(self):
        self.s.terminate()
        self.s.freeInstance()


def fmi3_cs(op: Opened, xf, vf, T, h=1e-3, sample=None, on_iu=None):
    """FMI 3 CS, x and v set at each communication point (the FMI 3 twin of :class:`CSRun`).

    ``sample``: None (no intermediate-update callback), or True / False: pass a
    callback that sets x and v at each intermediate point (True) or only counts
    (False).  ``on_iu(slave, vr, t)`` runs in the callback as well.  Returns
    (t, F, callbacks per step)."""
    s = op.slave("iu")
    vr = op.vr
    calls = [0]

    def cb(env, t, set_requested, get_allowed, step_finished, can_return_early, early_requested, early_time):
        calls[0] += 1
        if sample:
            s.setFloat64([vr["x"], vr["v"]], [xf(t), vf(t)])
        if on_iu:
            on_iu(s, vr, t)

    op.initialized(s, xf(0.0), vf(0.0), intermediateUpdate=None if sample is None else cb)
    n = int(round(T / h))
    F = np.empty(n)
    for k in range(n):
        t = k * h
        s.setFloat64([vr["x"], vr["v"]], [xf(t), vf(t)])
        s.doStep(t, h)
        F[k] = s.getFloat64([vr["F"]])[0]
    s.terminate()
    s.freeInstance()
    return np.arange(1, n + 1) * h, F, calls[0] / n


def me_cvode(op: Opened, xf, vf, T, rtol=1e-6, dt_out=1e-4, params=None):
    """ME under FMPy's CVODE (BDF, dense Newton), the inputs set at every rhs call."""
    from fmpy.sundials import CVodeSolver

    m = op.model()
    m.instantiate()
    m.setupExperiment(startTime=0.0)
    vr = op.vr
    vin = [vr["x"], vr["v"]]
    if params:
        m.setReal([vr[k] for k in params], list(params.values()))
    m.enterInitializationMode()
    m.setReal(vin, [xf(0.0), vf(0.0)])
    m.exitInitializationMode()
    m.newDiscreteStates()
    m.enterContinuousTimeMode()

    def set_time(t):
        m.setTime(t)
        m.setReal(vin, [xf(t), vf(t)])

    class NoInput:
        def apply(self, *a, **k):
            pass

    nx = op.md.numberOfContinuousStates
    solver = CVodeSolver(
        set_time=set_time,
        startTime=0.0,
        maxStep=1e-3,
        relativeTolerance=rtol,
        nx=nx,
        nz=0,
        get_x=m.getContinuousStates,
        set_x=m.setContinuousStates,
        get_dx=m.getDerivatives,
        get_z=m.getEventIndicators,
        get_nominals=m.getNominalsOfContinuousStates,
        input=NoInput(),
    )
    n = int(round(T / dt_out))
    ts, Fs = [], []
    t = 0.0
    for k in range(1, n + 1):
        _, _, t = solver.step(t, k * dt_out)
        set_time(t)
        ts.append(t)
        Fs.append(m.getReal([vr["F"]])[0])
    m.terminate()
    m.freeInstance()
    del solver
    return np.array(ts), np.array(Fs)


# ---- CVODE in C (benchmarks/cvode_host.c) ------------------------------------------

#: the SUNDIALS libraries the C host links (SUNDIALS 7 adds sundials_core)
SUNDIALS_LIBS = ("sundials_cvode", "sundials_nvecserial", "sundials_sunlinsoldense", "sundials_sunmatrixdense")

CVODE_HOST_C = Path(__file__).resolve().parent.parent / "benchmarks" / "cvode_host.c"


def sundials_flags():
    """Compiler and linker flags for SUNDIALS CVODE, or None when it is not installed.

    pkg-config first (``sundials-cvode`` and friends, as a SUNDIALS install from source
    provides them), then Debian's ``libsundials-dev`` layout (headers under
    /usr/include/cvode, libraries on the default path, no .pc files)."""
    pkgs = [n.replace("_", "-") for n in SUNDIALS_LIBS]
    if shutil.which("pkg-config"):
        r = subprocess.run(["pkg-config", "--cflags", "--libs", *pkgs], capture_output=True, text=True)
        if r.returncode == 0:
            return r.stdout.split()
    cfg = Path("/usr/include/sundials/sundials_config.h")
    if not (Path("/usr/include/cvode/cvode.h").is_file() and cfg.is_file()):
        return None
    m = re.search(r"#define\s+SUNDIALS_VERSION_MAJOR\s+(\d+)", cfg.read_text())
    libs = list(SUNDIALS_LIBS) + (["sundials_core"] if m and int(m.group(1)) >= 7 else [])
    if any(ctypes.util.find_library(n) is None for n in libs):
        return None
    return ["-l" + n for n in libs]


def build_cvode_host(exe, fmi_headers):
    """Compile benchmarks/cvode_host.c to ``exe``; returns the path, or None without SUNDIALS."""
    flags = sundials_flags()
    if flags is None:
        return None
    subprocess.run(
        ["cc", "-O2", "-std=gnu99", "-I", str(fmi_headers), str(CVODE_HOST_C), "-o", str(exe), *flags, "-ldl", "-lm"],
        check=True,
        capture_output=True,
        text=True,
    )
    return Path(exe)


def cvode_host_args(
    op: Opened,
    rtol,
    jac="fd",
    amp_mm=8.0,
    f_hz=30.0,
    periods=10.0,
    repeat=0,
    max_step=1e-3,
    atol_factor=1.0,
    params=None,
    out=None,
):
    """The command-line arguments of benchmarks/cvode_host.c for the ME binary of ``op``
    (value references from its model description); see :func:`c_cvode`."""
    md = op.md
    if md.numberOfEventIndicators:
        raise RuntimeError("cvode_host has no event iteration; the FMU declares event indicators")
    ders = [d.variable for d in md.derivatives]
    lib = Path(op.dir) / "binaries" / "linux64" / (md.modelExchange.modelIdentifier + ".so")
    cmd = [
        str(lib),
        Path(op.dir, "resources").as_uri(),
        md.guid,
        "--nx",
        str(len(ders)),
        "--nz",
        "0",
        "--vr-states",
        ",".join(str(d.derivative.valueReference) for d in ders),
        "--vr-ders",
        ",".join(str(d.valueReference) for d in ders),
        "--vr-x",
        str(op.vr["x"]),
        "--vr-v",
        str(op.vr["v"]),
        "--vr-a",
        str(op.vr["a"]),
        "--vr-F",
        str(op.vr["F"]),
        "--amp-mm",
        repr(amp_mm),
        "--freq-hz",
        repr(f_hz),
        "--periods",
        repr(periods),
        "--rtol",
        repr(rtol),
        "--atol-factor",
        repr(atol_factor),
        "--jac",
        jac,
        "--max-step",
        repr(max_step),
        "--repeat",
        str(repeat),
    ]
    if out is not None:
        cmd += ["--out", str(out)]
    for k, v in (params or {}).items():
        cmd += ["--set", f"{op.vr[k]}={v!r}"]
    return cmd


def c_cvode(
    exe,
    op: Opened,
    rtol,
    jac="fd",
    amp_mm=8.0,
    f_hz=30.0,
    periods=10.0,
    repeat=0,
    max_step=1e-3,
    atol_factor=1.0,
    params=None,
):
    """Run the C host ``exe`` (benchmarks/cvode_host.c) on the ME binary of ``op``.

    ``params``: {name: value} set before initialization.  Returns (t, F, figures):
    the force at each 1 ms output point of the full-length run and the host's
    printed figures (CVODE's counters; with ``repeat`` >= 1 the costs, s)."""
    with tempfile.TemporaryDirectory() as td:
        out = Path(td) / "F.txt"
        cmd = [str(exe)] + cvode_host_args(
            op, rtol, jac, amp_mm, f_hz, periods, repeat, max_step, atol_factor, params, out
        )
        r = subprocess.run(cmd, capture_output=True, text=True, env=dict(os.environ, HOST_QUIET="1"))
        if r.returncode != 0:
            raise RuntimeError(f"cvode_host failed ({r.returncode}): {r.stderr.strip()[:300]}")
        tF = np.loadtxt(out, ndmin=2)
    figures = {}
    for line in r.stdout.splitlines():
        k, _, v = line.partition(" ")
        try:
            figures[k] = float(v)
        except ValueError:
            figures[k] = v
    return tF[:, 0], tF[:, 1], figures
