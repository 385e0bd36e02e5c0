# SPDX-License-Identifier: Apache-2.0
"""Export damper A as an FMU (FMI 2.0, ME + CS) and co-simulate it in FMPy.

Drives the FMU with a 15 mm, 6 Hz sine given as displacement and velocity (never
acceleration alone), at a 1 ms communication step, with K1 changed in the host,
and compares the force with the in-process model. The runnable example of
docs/fmu-guide.md.
"""

import sys

import numpy as np
from fmpy import simulate_fmu

from damperlab import Damper, fmu


def main(path="damper_a.fmu"):
    fmu.export("damper_a", path, fmi_version=2)
    t = np.arange(0, 1.0 + 1e-9, 1e-3)
    w = 2 * np.pi * 6
    sig = np.zeros(len(t), dtype=[("time", float), ("x", float), ("v", float), ("a", float)])
    sig["time"], sig["x"], sig["v"] = t, 0.015 * np.sin(w * t), 0.015 * w * np.cos(w * t)
    sig["a"] = -0.015 * w * w * np.sin(w * t)
    res = simulate_fmu(
        path,
        fmi_type="CoSimulation",
        input=sig,
        output=["F", "p_rebound"],
        stop_time=1.0,
        output_interval=1e-3,
        start_values={"K1": 1.1},
    )
    ref = Damper.load("damper_a", ["K1=1.1"]).simulate(sig["time"], sig["x"], sig["v"]).F
    # FMPy sets the inputs at t_k and reads F at t_k + h: compare at the step ends, last 3 cycles
    sel = res["time"] >= 0.5
    F_fmu = res["F"][sel]
    F_ref = np.interp(res["time"][sel], sig["time"], ref)
    err = np.sqrt(np.mean((F_fmu - F_ref) ** 2)) / np.abs(F_ref).max()
    print(
        f"FMU force {F_fmu.min():.0f} .. {F_fmu.max():.0f} N; RMS difference to the in-process "
        f"model {100 * err:.2f} % of peak (1 ms, inputs held over each step)"
    )
    return err


if __name__ == "__main__":
    main(*sys.argv[1:])
