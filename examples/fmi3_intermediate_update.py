# SPDX-License-Identifier: Apache-2.0
"""Co-simulate damper A as an FMI 3.0 FMU whose host samples x and v inside each step.

FMI 3 has no input derivatives. This FMU offers intermediate update instead: during
each fmi3DoStep it calls the host back at least three times (at the ends of its own
integrator steps, at most h/4 apart), and the host sets x and v at those times. The
example runs an 8 mm, 30 Hz sine at a 1 ms communication step, with FMPy's
FMU3Slave as the host, once holding the inputs over each step and once sampling them
through the callback. It compares both with the in-process model
(docs/fmu-guide.md, "Communication step and input interpolation").
"""

import sys

import fmpy
import numpy as np
from fmpy.fmi3 import FMU3Slave

from damperlab import Damper, fmu

A, FREQ, H, T = 8e-3, 30.0, 1e-3, 10 / 30.0


def x_of(t):
    return A * np.sin(2 * np.pi * FREQ * t)


def v_of(t):
    return A * 2 * np.pi * FREQ * np.cos(2 * np.pi * FREQ * t)


def cosimulate(path, sample_inside_steps):
    """Step the FMU at H; return the force at the step ends (N) and callbacks per step."""
    md = fmpy.read_model_description(path)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    s = FMU3Slave(
        guid=md.guid,
        unzipDirectory=fmpy.extract(path),
        modelIdentifier=md.coSimulation.modelIdentifier,
        instanceName="damper",
    )
    calls = [0]

    def intermediate_update(
        env, t, set_requested, get_allowed, step_finished, can_return_early, early_return_requested, early_return_time
    ):
        # the host's own signals at the FMU's intermediate time t
        calls[0] += 1
        s.setFloat64([vr["x"], vr["v"]], [x_of(t), v_of(t)])

    s.instantiate(intermediateUpdate=intermediate_update if sample_inside_steps else None)
    s.enterInitializationMode(startTime=0.0)
    s.setFloat64([vr["x"], vr["v"]], [x_of(0.0), v_of(0.0)])
    s.exitInitializationMode()
    n = int(round(T / H))
    F = np.empty(n)
    for k in range(n):
        t = k * H
        s.setFloat64([vr["x"], vr["v"]], [x_of(t), v_of(t)])
        s.doStep(t, H)
        F[k] = s.getFloat64([vr["F"]])[0]
    s.terminate()
    s.freeInstance()
    return F, calls[0] / n


def main(path="damper_a_fmi3.fmu"):
    path = str(fmu.export("damper_a", path, fmi_version=3))
    t_end = np.arange(1, int(round(T / H)) + 1) * H
    tr = np.arange(0.0, T + 1e-9, 1e-4)
    F_ref = np.interp(t_end, tr, Damper.load("damper_a").simulate(tr, x_of(tr), v_of(tr), rtol=1e-7).F)
    last = t_end >= 3 / FREQ  # the last seven cycles
    errors = {}
    for label, sample in (("inputs held over each step", False), ("inputs sampled by intermediate update", True)):
        F, per_step = cosimulate(path, sample)
        errors[label] = np.sqrt(np.mean((F[last] - F_ref[last]) ** 2)) / np.abs(F_ref[last]).max()
        print(
            f"{label:40s}: RMS difference {100 * errors[label]:.3f} % of peak"
            + (f" ({per_step:.1f} callbacks per step)" if sample else "")
        )
    return errors


if __name__ == "__main__":
    main(*sys.argv[1:])
