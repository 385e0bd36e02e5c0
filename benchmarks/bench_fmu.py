"""Benchmark of the damper FMU (issue 3): prints figures and ratios, never asserts time.

- mean cost of one fmi2DoStep (µs) at a 1 ms communication step on an 8 mm @ 30 Hz sine,
  from the C host fmu/tests/host.c (four instances of the definition's damper stepped
  alternately, input derivatives set; only the stepping loop is timed, after
  instantiation and initialization), the real-time factor it implies, and whether the
  host's own checks after the timed loop passed;
- the co-simulation's RMS force error against the in-process reference (rtol 1e-7),
  over t >= 3 periods of a 10-period run, relative to the peak force;
- the ratio against FMPy integrating the Model Exchange FMU with CVODE
  (tests/fmu_drivers.py ``me_cvode``) at equal accuracy, both sides in host seconds
  per simulated second of one damper (CS: the C host's fmi2DoStep cost / 1 ms):

  * "per simulated second" (CVODE) is the steady cost, the slope between two run
    lengths of the same sine from the same start: (wall(T) - wall(T/2)) / (t_end(T) -
    t_end(T/2)) with T = 10 periods, t_end the last output time actually reached and
    wall the fastest of REPEAT runs of each length (the two lengths interleaved).  The
    fixed part wall(T) - slope * t_end(T) (instantiate, initialization, CVodeSolver
    construction, the start-up transient) is printed beside it and is not in the ratio;
  * "equal accuracy": CVODE rtol is swept over 10**(-k/4), 1e-3 down to 1e-7, the error
    measured on the full-length run (same metric as the CS error).  The bracketing pair
    is the loosest rtol whose error is no larger than the CS error (the conservative
    bracket) and the next looser rtol of the sweep (whose error is larger).  CVODE's
    cost at exactly the CS error is interpolated between them linearly in log(cost)
    against log(error).  If the errors are not monotone in rtol, this pair (adjacent in
    rtol) is still the one used, and the output says so and lists any other crossing;
  * the headline ratio is that interpolated, overhead-free cost over the CS cost; the
    conservative bracket's ratio (the former "loosest rtol at least as accurate"
    figure, at its steady cost and, for comparison with earlier notes, with the fixed
    part included as before) is printed on its own line;
- the work per doStep (accepted and rejected integrator steps, model evaluations and
  how many of them carry the Jacobian), counted on the same co-simulation step function
  (``dl_solver_cosim_step``, which fmi2DoStep calls) through the Python binding, for the
  FMU's own parameter block (the co-simulation integrator, ``[solver] cosim_method``,
  BDF by default) at the FMU's tolerances (``cosim_rtol``, ``cosim_atol_bar``) and the
  same inputs.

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


#: each timing (C host, each CVODE run length) is repeated; the ratio uses the fastest
#: run of each (the least disturbed one: on a shared machine single runs vary by tens
#: of per cent), and the median is printed beside it
REPEAT = 7

#: CVODE relative tolerances swept, loosest first: four per decade, 1e-3 down to 1e-7
RTOLS = tuple(10 ** (-k / 4) for k in range(12, 29))


def cvode_cost(op, xf, vf, T, rtol):
    """Time ``me_cvode`` on runs of length T and T/2 (same sine, same start), REPEAT of
    each, interleaved.  Returns the full-length run's (t, F), the steady cost (s per
    simulated s: slope between the two lengths, fastest run of each), the fixed part
    (s), the old whole-run cost wall(T) / t_end(T), and the median slope."""
    walls = {T / 2: [], T: []}
    t_end = {}
    for _ in range(REPEAT):
        for L in (T / 2, T):
            t0 = time.perf_counter()
            tm, Fm = me_cvode(op, xf, vf, L, rtol=rtol, dt_out=1e-3)
            walls[L].append(time.perf_counter() - t0)
            t_end[L] = tm[-1]
            if L == T:
                full = (tm, Fm)
    dL = t_end[T] - t_end[T / 2]
    slope = (min(walls[T]) - min(walls[T / 2])) / dL
    median = (np.median(walls[T]) - np.median(walls[T / 2])) / dL
    return dict(rtol=rtol, tF=full, cost=slope, fixed=min(walls[T]) - slope * t_end[T],
                whole=min(walls[T]) / t_end[T], median=median)


def equal_accuracy(sweep, e_ref):
    """CVODE's steady cost at exactly the error ``e_ref``.

    ``sweep``: runs loosest rtol first, each with ``e`` and ``cost``.  Returns
    (conservative bracket run or None, looser partner or None, interpolated cost or
    None, notes).  The bracket is the loosest run with e <= e_ref, its partner the next
    looser run (e > e_ref by construction); the cost is interpolated linearly in
    log(cost) against log(e) between them."""
    notes = []
    bad = [(a, b) for a, b in zip(sweep, sweep[1:]) if b["e"] > a["e"]]
    if bad:
        notes.append("CVODE's error is not monotone in rtol: " + ", ".join(
            f"rtol {b['rtol']:.3g} ({100 * b['e']:.4f} %) > looser {a['rtol']:.3g} ({100 * a['e']:.4f} %)"
            for a, b in bad) + "; interpolating over the bracketing pair nearest in rtol (adjacent in the sweep)")
    j = next((k for k, r in enumerate(sweep) if r["e"] <= e_ref), None)
    if j is None:
        return None, None, None, notes
    lo = sweep[j]
    others = [f"{a['rtol']:.3g}/{b['rtol']:.3g}" for a, b in zip(sweep[j:], sweep[j + 1:])
              if (a["e"] - e_ref) * (b["e"] - e_ref) < 0]
    if others:
        notes.append("CVODE's error crosses the CS error again at tighter rtol (pairs " + ", ".join(others)
                     + "); those pairs are not used")
    if j == 0:
        notes.append("the loosest rtol swept is already at least as accurate: no interpolation (an upper bound)")
        return lo, None, None, notes
    hi = sweep[j - 1]
    if lo["e"] <= 0 or min(lo["cost"], hi["cost"]) <= 0:
        notes.append("a bracketing run's error or cost is not positive: no log interpolation")
        return lo, hi, None, notes
    u = (np.log(e_ref) - np.log(hi["e"])) / (np.log(lo["e"]) - np.log(hi["e"]))
    return lo, hi, float(np.exp(np.log(hi["cost"]) + u * (np.log(lo["cost"]) - np.log(hi["cost"])))), notes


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
        print(f"CS 1 ms with input derivatives: RMS error {100 * e_cs:.4f} % of peak")
        rtol, atol_bar = d.tolerances(cosim=True)
        S = _core.Solver(d.compile(cosim=True), 0.0, xf(0.0), vf(0.0), rtol=rtol, atol_p=atol_bar * 1e5)
        n = len(tc)
        for k in range(n):
            tk = k * 1e-3
            S.step(tk + 1e-3, xf(tk), vf(tk), dx=[vf(tk)], dv=[af(tk)])
        w = {k: v / n for k, v in S.stats.items()}
        print(f"per doStep: {w['n_steps']:.2f} steps + {w['n_rejected']:.2f} rejected, "
              f"{w['n_rhs']:.1f} model evaluations ({w['n_jac']:.1f} with Jacobian)")
        sweep = []
        for rtol in RTOLS:
            try:
                r = cvode_cost(op, xf, vf, T, rtol)
            except RuntimeError as exc:
                print(f"  CVODE rtol {rtol:.3g}: failed ({str(exc)[:60]})")
                continue
            r["e"] = err(*r["tF"])
            sweep.append(r)
            print(f"  FMPy ME + CVODE rtol {rtol:.3g}: RMS error {100 * r['e']:.4f} %, {r['cost']:.4f} s per "
                  f"simulated s + {1e3 * r['fixed']:.1f} ms fixed (median slope {r['median']:.4f}; "
                  f"whole run {r['whole']:.4f})")
        fixed = [r["fixed"] for r in sweep]
        if fixed:
            print(f"CVODE fixed part per run (instantiate, initialization, solver construction, start-up): "
                  f"median {1e3 * np.median(fixed):.1f} ms, {1e3 * min(fixed):.1f} to {1e3 * max(fixed):.1f} ms "
                  f"over the sweep; not in the ratios below (except where said)")
        lo, hi, c, notes = equal_accuracy(sweep, e_cs)
        for note in notes:
            print("note: " + note)
        if lo is None:
            print("no CVODE tolerance reached the co-simulation's accuracy")
            return
        if hi is not None:
            print(f"bracketing runs for the CS error {100 * e_cs:.4f} %: rtol {hi['rtol']:.3g} "
                  f"({100 * hi['e']:.4f} %, {hi['cost']:.4f} s/s) and rtol {lo['rtol']:.3g} "
                  f"({100 * lo['e']:.4f} %, {lo['cost']:.4f} s/s)")
        print(f"conservative bracket (loosest rtol at least as accurate, {lo['rtol']:.3g}): "
              f"{lo['cost'] / cs_wall_per_s:.1f}x steady; {lo['whole'] / cs_wall_per_s:.1f}x with the fixed "
              f"part included (the former method)")
        if c is not None:
            print(f"CVODE at exactly the CS error (log-log interpolation): {c:.4f} s per simulated s "
                  f"vs CS {1e3 * cs_wall_per_s:.2f} ms")
            print(f"ratio FMPy/CVODE to CS doStep in the C host at equal accuracy (interpolated, fixed "
                  f"overhead excluded): {c / cs_wall_per_s:.1f}x (target >= 50x)")
        else:
            print(f"ratio FMPy/CVODE to CS doStep in the C host: <= {lo['cost'] / cs_wall_per_s:.1f}x, not "
                  f"interpolated (target >= 50x)")

if __name__ == "__main__":
    main()
