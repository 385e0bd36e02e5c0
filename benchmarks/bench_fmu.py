"""Benchmark of the damper FMU (issue 3): prints figures and ratios, never asserts time.

- mean cost of one fmi2DoStep (µs) at a 1 ms communication step on an 8 mm @ 30 Hz sine,
  from the C host fmu/tests/host.c (four instances of the definition's damper stepped
  alternately, input derivatives set), and the real-time factor it implies;
- the ratio against FMPy integrating the Model Exchange FMU with CVODE at equal accuracy
  (the loosest CVODE rtol whose RMS force error against the in-process reference is no
  larger than the co-simulation's);
- the work per doStep (accepted and rejected integrator steps, model evaluations and
  how many of them carry the Jacobian), counted on the same co-simulation step function
  (``dl_solver_cosim_step``, which fmi2DoStep calls) through the Python binding, for the
  default parameters at the FMU's tolerances and the same inputs.

Run: PYTHONPATH=src python benchmarks/bench_fmu.py
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time
import zipfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tests"))

from fmu_drivers import CSRun, Opened, me_cvode, sine  # noqa: E402

import fmpy  # noqa: E402
from damperlab import _core, fmu  # noqa: E402
from damperlab.model import Damper  # noqa: E402


#: each timing (C host, each CVODE run) is repeated; the ratio uses the fastest
#: run of each side (the least disturbed one: on a shared machine single runs vary
#: by tens of per cent), and the median is printed beside it
REPEAT = 5


def main():
    d = Damper.load(ROOT / "dampers" / "damper_a.toml")
    A, f, T, settle = 8.0, 30.0, 10 / 30.0, 3 / 30.0
    with tempfile.TemporaryDirectory() as td:
        td = Path(td)
        path = fmu.export(d, td / "a.fmu", fmi_version=2)
        with zipfile.ZipFile(path) as z:
            z.extractall(td / "u")
        guid = fmpy.read_model_description(str(path)).guid
        exe = td / "host"
        subprocess.run(["cc", "-O2", "-std=gnu99", "-I", str(fmu.fmi_headers()), str(ROOT / "fmu/tests/host.c"),
                        "-o", str(exe), "-ldl", "-lm"], check=True)
        runs, failed = [], []
        for _ in range(REPEAT):
            r = subprocess.run([str(exe), str(td / "u/binaries/linux64/damper_a.so"),
                                "file://" + str(td / "u/resources"), guid, "3000", "--bench"],
                               capture_output=True, text=True, env=dict(os.environ, HOST_QUIET="1"))
            runs.append(float(r.stdout.split("doStep_us")[1].split()[0]))
            if r.returncode != 0 or "fails 0" not in r.stdout:
                failed.append((r.stdout.split("fails")[-1].strip() or "?") + " " + r.stderr.strip()[:200])
        us = min(runs)
        print(f"C host: mean fmi2DoStep {us:.2f} us at h = 1 ms (fastest of {REPEAT} runs; median "
              f"{np.median(runs):.2f}) -> {1e3 / us:.0f}x real time per damper")
        # the host's own checks (state restore, reset run, bad calls) after the timed loop
        print("C host checks: " + ("all passed" if not failed else
                                   f"FAILED in {len(failed)} of {REPEAT} runs: fails {failed[0]}"))

        tr = np.arange(0, T + 1e-9, 1e-4)
        xf, vf, af = sine(A * 1e-3, f)
        Fr = d.simulate(tr, xf(tr), vf(tr), rtol=1e-7, atol_bar=1e-4).F

        def err(t, F):
            Fi = np.interp(t, tr, Fr)
            m = t >= settle
            return np.sqrt(np.mean((F[m] - Fi[m]) ** 2)) / np.abs(Fi[m]).max()

        op = Opened(path)
        tc, Fc = CSRun(op, xf, vf, af).run(T)
        e_cs = err(tc, Fc)
        cs_wall_per_s = us * 1e-6 / 1e-3  # host seconds per simulated second
        print(f"CS 1 ms with input derivatives: RMS error {100 * e_cs:.3f} % of peak")
        rtol, atol_bar = d.tolerances()
        S = _core.Solver(d.compile(), 0.0, xf(0.0), vf(0.0), rtol=rtol, atol_p=atol_bar * 1e5)
        n = len(tc)
        for k in range(n):
            tk = k * 1e-3
            S.step(tk + 1e-3, xf(tk), vf(tk), dx=[vf(tk)], dv=[af(tk)])
        w = {k: v / n for k, v in S.stats.items()}
        print(f"per doStep: {w['n_steps']:.2f} steps + {w['n_rejected']:.2f} rejected, "
              f"{w['n_rhs']:.1f} model evaluations ({w['n_jac']:.1f} with Jacobian)")
        chosen = None
        for rtol in (1e-3, 3e-4, 1e-4, 3e-5, 1e-5, 3e-6, 1e-6):
            walls = []
            try:
                for _ in range(REPEAT):
                    t0 = time.perf_counter()
                    tm, Fm = me_cvode(op, xf, vf, T, rtol=rtol, dt_out=1e-3)
                    walls.append(time.perf_counter() - t0)
            except RuntimeError as exc:
                print(f"  CVODE rtol {rtol:g}: failed ({str(exc)[:60]})")
                continue
            wall = min(walls)
            e = err(tm, Fm)
            print(f"  FMPy ME + CVODE rtol {rtol:g}: RMS error {100 * e:.3f} %, {wall / T:.3f} s per simulated s "
                  f"(fastest of {REPEAT}; median {np.median(walls) / T:.3f})")
            if e <= e_cs and chosen is None:
                chosen = (rtol, wall / T)
        if chosen:
            print(f"ratio FMPy/CVODE (rtol {chosen[0]:g}) to CS doStep in the C host: "
                  f"{chosen[1] / cs_wall_per_s:.0f}x (target >= 50x)")
        else:
            print("no CVODE tolerance reached the co-simulation's accuracy")


if __name__ == "__main__":
    main()
