"""FMPy-based drivers for the FMU tests and the benchmark.

FMPy's ``simulate_fmu`` applies continuous inputs of a Model Exchange FMU only at
output points (zero-order hold, and CVODE in CV_NORMAL mode steps past them), and its
Co-Simulation input-derivative path sizes its derivative buffer for 9 inputs.  These
drivers therefore call FMPy's FMU classes and its CVODE wrapper directly, with the
input evaluated at every right-hand-side call (ME) or set with its derivatives at
every communication point (CS).
"""

from __future__ import annotations

import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Model, FMU2Slave


class Opened:
    def __init__(self, fmu_path):
        self.md = read_model_description(fmu_path)
        self.dir = extract(fmu_path)
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}

    def slave(self, name="cs"):
        return FMU2Slave(guid=self.md.guid, unzipDirectory=self.dir,
                         modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName=name)

    def model(self, name="me"):
        return FMU2Model(guid=self.md.guid, unzipDirectory=self.dir,
                         modelIdentifier=self.md.modelExchange.modelIdentifier, instanceName=name)


def sine(A_m, f_hz):
    w = 2 * np.pi * f_hz
    return (lambda t: A_m * np.sin(w * t), lambda t: A_m * w * np.cos(w * t),
            lambda t: -A_m * w * w * np.sin(w * t))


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
    solver = CVodeSolver(set_time=set_time, startTime=0.0, maxStep=1e-3, relativeTolerance=rtol,
                         nx=nx, nz=0, get_x=m.getContinuousStates, set_x=m.setContinuousStates,
                         get_dx=m.getDerivatives, get_z=m.getEventIndicators,
                         get_nominals=m.getNominalsOfContinuousStates, input=NoInput())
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
