# SPDX-License-Identifier: Apache-2.0
"""Benchmark: the thesis table-1 dyno program on one core.

Prints (never asserts):
- wall time and real-time factor of the whole 16-run program (3 settle + 5
  recorded cycles per run), keeping every output (as ``damperlab dyno --out`` does) and
  the summary's outputs only (as ``damperlab sweep`` does for each design), and of the
  hardest run alone (8 mm @ 30 Hz);
- the 30 Hz run over a long run (8 mm @ 30 Hz, ``LONG_CYCLES`` cycles = 300 s, as
  ``damperlab simulate damper_b --sine 8@30 --cycles 9000``): real-time factor and
  its RMS force error over peak against the rtol 1e-8 reference (measured on 8 cycles,
  recorded from the 4th), for the definition's in-process integrator and, in the same
  run, RODAS4 at rtol 1e-3 / atol 0.01 bar (the default before BDF);
- the same long run through ``dyno.run_sine`` keeping every output against the summary's
  outputs only (``dyno.SUMMARY_OUTPUTS``, what ``damperlab simulate`` keeps without
  ``--out``), and the whole ``damperlab simulate`` command in a fresh process, best of 3;
- the ratio against the FVC table model on the same inputs (the cost floor);
- the ratio against scipy ``solve_ivp(method="BDF")`` integrating the same
  equations (the core's right-hand side and Jacobian through the binding) at
  the same accuracy, measured on runs 3 (8 mm @ 30 Hz) and 7 (15 mm @ 6 Hz),
  with the model evaluations (right-hand sides, Jacobians) of both sides.

"Same accuracy": both integrators are scored by the RMS force error over the
recorded cycles against a reference from the core's RODAS4 at rtol 1e-8; scipy's rtol
is found by bisection (in log rtol) as the loosest that reaches the core's
error. Both sides are timed best-of-N, warm.

What the scipy ratio measures: at equal accuracy scipy BDF needs about as
many model evaluations as the core, so the ratio is the per-call cost of a
C model stepping in C against the same C model called from a Python
right-hand side (ctypes marshalling and scipy's Python-level step logic).
It is not a claim that the core's integrator takes fewer steps.

Run: ``python benchmarks/bench_dyno.py [damper]`` (default damper_b).
Targets: >= 1000x real time for the program, >= 200x for the long 8 mm @ 30 Hz run,
>= 50x faster than scipy BDF.
"""

import json
import math
import os
import subprocess
import sys
import time

import numpy as np
from scipy.integrate import solve_ivp

from damperlab import Damper, dyno, signals

LONG_CYCLES = 9000  # 300 s of 8 mm @ 30 Hz


def best_of(fn, n=5):
    """The fastest of ``n`` calls of ``fn``: its wall time (s) and its result."""
    best = float("inf")
    out = None
    for _ in range(n):
        t0 = time.perf_counter()
        got = fn()
        t = time.perf_counter() - t0
        if t < best:
            best, out = t, got
    return best, out


def scipy_bdf(P, sig, rtol):
    """The same equations integrated by scipy BDF with the core's Jacobian."""
    A = sig.meta["amplitude_mm"] * 1e-3
    w = 2 * math.pi * sig.meta["frequency_hz"]
    y0 = P.equilibrium(0.0)
    sc = np.abs(y0) + 1e-12
    sc[-1] = 1e-4  # friction state scale, m

    def xin(t):
        return A * math.sin(w * t), A * w * math.cos(w * t)

    def f(t, z):
        return P.rhs(*xin(t), z * sc)[0] / sc

    def jac(t, z):
        return P.jacobian(*xin(t), z * sc) * sc[None, :] / sc[:, None]

    sol = solve_ivp(f, (sig.t[0], sig.t[-1]), y0 / sc, method="BDF", t_eval=sig.t, rtol=rtol, atol=rtol * 1e-3, jac=jac)
    F = np.array([P.rhs(*xin(t), sol.y[:, k] * sc)[1].F for k, t in enumerate(sig.t)])
    return F, sol.nfev, sol.njev


def per_run_errors(d, old, specs):
    """RMS force error over peak of every table-1 run (8 cycles, recorded from the 4th) against
    RODAS4 at rtol 1e-8, for the definition's integrator (d) and the old default (old)."""
    stroke = d.definition.data["geometry"]["stroke_mm"]
    rows = []
    for s in specs:
        sg = signals.sine(s.amplitude_mm, s.frequency_hz, 8, offset_mm=s.offset_mm(stroke, 5.0), samples_per_cycle=200)
        rec = slice(3 * 200, None)
        ref = old.simulate(sg.t, sg.x, sg.v, rtol=1e-8, atol_bar=1e-6).F[rec]
        pk = np.abs(ref).max()
        e = [np.sqrt(np.mean((m.simulate(sg.t, sg.x, sg.v, outputs=("F",)).F[rec] - ref) ** 2)) / pk for m in (old, d)]
        rows.append((s.name, *e))
    return rows


def main(name="damper_b"):
    d = Damper.load(name)
    d.compile()
    specs = dyno.program("table1")
    sim_s = 0.0
    # every output (what `damperlab dyno --out` keeps) and the summary's outputs only (what
    # `damperlab sweep` keeps for each design's program), best of 5 each, interleaved
    wall = w_sum = float("inf")
    for _ in range(5):
        w, r = best_of(lambda: dyno.run(d, progress=False), n=1)
        if w < wall:
            wall, res = w, r
        w, r = best_of(lambda: dyno.run(d, progress=False, outputs=dyno.SUMMARY_OUTPUTS), n=1)
        if w < w_sum:
            w_sum, res_sum = w, r
    sim_s = sum(r.summary["simulated_s"] for r in res.runs)
    core_s = sum(r.summary["wall_time_s"] for r in res.runs)
    core_sum = sum(r.summary["wall_time_s"] for r in res_sum.runs)
    print(f"damper: {d.name}")
    print(
        f"table-1 program: {len(specs)} runs, {sim_s:.1f} s simulated, every output: wall {wall * 1e3:.1f} ms "
        f"(core {core_s * 1e3:.1f} ms) -> {sim_s / wall:.0f}x real time; the summary's outputs "
        f"(a sweep's program per design): wall {w_sum * 1e3:.1f} ms (core {core_sum * 1e3:.1f} ms) -> "
        f"{sim_s / w_sum:.0f}x  [target >= 1000x]"
    )

    old_prog = d.with_overrides({"solver.method": "rodas4", "solver.rtol": 1e-3, "solver.atol_bar": 0.01})
    wold, _ = best_of(lambda: dyno.run(old_prog, progress=False), n=5)
    print(
        f"  the same program with RODAS4, rtol 1e-3, atol 0.01 bar (the old default): wall {wold * 1e3:.1f} ms "
        f"-> {sim_s / wold:.0f}x real time; ratio {wold / wall:.2f}"
    )

    print("per-run RMS force error over peak against RODAS4 at rtol 1e-8 (old default -> default):")
    worse = 0
    for run, e_old, e_new in per_run_errors(d, old_prog, specs):
        worse += e_new > e_old
        print(f"  {run:22s} {e_old:.2e} -> {e_new:.2e}{'  (worse)' if e_new > e_old else ''}")
    print(f"  runs where the default is less accurate than the old default: {worse} of {len(specs)}")

    hard = dyno.RunSpec(3, 8, 30)
    wh, rh = best_of(lambda: dyno.run_sine(d, hard), n=7)
    print(
        f"hardest run alone (8 mm @ 30 Hz, 8 cycles): wall {wh * 1e3:.2f} ms, "
        f"{rh.summary['simulated_s'] / wh:.0f}x real time, {rh.summary['steps']} steps"
    )

    # the long 30 Hz run: the definition's integrator against RODAS4 (the old default)
    long_sig = signals.sine(8, 30, LONG_CYCLES, samples_per_cycle=200)
    short = signals.sine(8, 30, 8, samples_per_cycle=200)
    rec = slice(3 * 200, None)
    old = d.with_overrides({"solver.method": "rodas4", "solver.rtol": 1e-3, "solver.atol_bar": 0.01})
    ref = old.simulate(short.t, short.x, short.v, rtol=1e-8, atol_bar=1e-6).F[rec]
    sv = d.definition.data["solver"]
    for label, dd in (
        (f"{sv['method']}, rtol {sv['rtol']:g}, atol {sv['atol_bar']:g} bar (default)", d),
        ("rodas4, rtol 0.001, atol 0.01 bar (old default)", old),
    ):
        wl, rl = best_of(lambda: dd.simulate(long_sig.t, long_sig.x, long_sig.v, outputs=("F",)), n=3)  # noqa: B023 - timed in this iteration
        err = np.sqrt(np.mean((dd.simulate(short.t, short.x, short.v).F[rec] - ref) ** 2)) / np.abs(ref).max()
        print(
            f"8 mm @ 30 Hz, {LONG_CYCLES} cycles ({long_sig.t[-1]:.0f} s), {label}: wall {wl:.2f} s, "
            f"{long_sig.t[-1] / wl:.0f}x real time, RMS error {err:.2e} of peak, "
            f"{rl.stats['n_steps'] / LONG_CYCLES:.0f} steps and {rl.stats['n_rhs'] / LONG_CYCLES:.0f} model "
            f"evaluations per cycle  [target >= 200x]"
        )

    # what the simulate command keeps: every output against the summary's outputs, in process
    long_spec = dyno.RunSpec(0, 8, 30)
    w_all = w_sum = float("inf")
    for _ in range(3):  # best of 3, interleaved: a drift of the machine's speed touches both alike
        w_all = min(w_all, best_of(lambda: dyno.run_sine(d, long_spec, 0, LONG_CYCLES), n=1)[0])
        w_sum = min(
            w_sum, best_of(lambda: dyno.run_sine(d, long_spec, 0, LONG_CYCLES, outputs=dyno.SUMMARY_OUTPUTS), n=1)[0]
        )
    print(
        f"the same run through dyno.run_sine (summary included): every output {w_all:.2f} s "
        f"({d.output_bytes()} bytes a sample), the summary's outputs {w_sum:.2f} s "
        f"({d.output_bytes(dyno.SUMMARY_OUTPUTS)} bytes a sample, what `simulate` keeps without --out)"
    )
    # the whole command in a fresh process, as a user runs it (interpreter, imports, summary).
    # An installed package has its bytecode compiled: PYTHONDONTWRITEBYTECODE (set on some
    # machines) is dropped for these runs and one untimed run writes the caches, so a run
    # from the source tree does not time the compiling of its modules either.
    cmd = [sys.executable, "-m", "damperlab.cli", "simulate", "damper_b", "--sine", "8@30"]
    cmd += ["--cycles", str(LONG_CYCLES), "--json"]
    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    subprocess.run(cmd, capture_output=True, text=True, check=True, env=env)
    w_cmd, out = best_of(lambda: subprocess.run(cmd, capture_output=True, text=True, check=True, env=env), n=3)
    js = json.loads(out.stdout)
    print(
        f"`damperlab simulate damper_b --sine 8@30 --cycles {LONG_CYCLES} --json`, a fresh "
        f"process: {w_cmd:.2f} s, {js['simulated_s'] / w_cmd:.0f}x real time (its integrator {js['wall_time_s']:.2f} s, "
        f"command_time_s {js['command_time_s']:.2f} s)  [target >= 150x]"
    )

    # FVC on the same inputs: the cost floor of any model
    fv = res.fvc
    sigs = []
    for s in specs:
        off = s.offset_mm(d.definition.data["geometry"]["stroke_mm"], 5.0)
        sigs.append(signals.sine(s.amplitude_mm, s.frequency_hz, 8, offset_mm=off, samples_per_cycle=200))
    wf, _ = best_of(lambda: [fv.force(sg.v) for sg in sigs], n=7)
    print(f"FVC table on the same inputs: {wf * 1e3:.2f} ms -> physical model costs {wall / wf:.0f}x the FVC")

    # scipy BDF on the same equations at the same accuracy
    P = d.compile()
    tot_ours = tot_scipy = 0.0
    for spec in (dyno.RunSpec(3, 8, 30), dyno.RunSpec(7, 15, 6)):
        sig = signals.sine(spec.amplitude_mm, spec.frequency_hz, 8, samples_per_cycle=200)
        rec = slice(3 * 200, None)
        ref = old.simulate(sig.t, sig.x, sig.v, rtol=1e-8, atol_bar=1e-6).F
        peak = np.abs(ref[rec]).max()
        wo, ours = best_of(lambda: d.simulate(sig.t, sig.x, sig.v), n=5)  # noqa: B023 - called in this iteration
        e_ours = np.sqrt(np.mean((ours.F[rec] - ref[rec]) ** 2)) / peak
        rt, e_s, nfev, njev = equal_accuracy_rtol(P, sig, ref, rec, peak, e_ours)
        ws, _ = best_of(lambda: scipy_bdf(P, sig, rt), n=3)  # noqa: B023 - called in this iteration
        tot_ours += wo
        tot_scipy += ws
        print(
            f"  {spec.name}: core {wo * 1e3:.1f} ms (RMS error {e_ours:.2e} of peak; "
            f"{ours.stats['n_rhs']} RHS, {ours.stats['n_jac']} Jacobians, {ours.stats['n_steps']} steps); "
            f"scipy BDF rtol {rt:.3g} {ws * 1e3:.0f} ms ({e_s:.2e}; {nfev} RHS, {njev} Jacobians) "
            f"-> {ws / wo:.0f}x; per model evaluation {ws / (nfev + njev) / (wo / (ours.stats['n_rhs'] + ours.stats['n_jac'])):.0f}x"
        )
    print(f"ratio against scipy BDF at equal accuracy (runs 3 and 7): {tot_scipy / tot_ours:.0f}x  [target >= 50x]")
    print(
        "  (the per-call cost of the C model stepping in C against a Python right-hand side calling it: "
        "compare the evaluation counts above)"
    )


def equal_accuracy_rtol(P, sig, ref, rec, peak, target, lo=1e-9, hi=1e-2, iters=8):
    """Loosest scipy rtol whose RMS force error is <= ``target``: bisection in log10(rtol).

    Returns ``(rtol, error, nfev, njev)`` of that rtol (``lo`` when even it misses).
    """

    def err(rt):
        F, nfev, njev = scipy_bdf(P, sig, rt)
        return np.sqrt(np.mean((F[rec] - ref[rec]) ** 2)) / peak, nfev, njev

    best = (lo, *err(lo))
    a, b = math.log10(lo), math.log10(hi)
    for _ in range(iters):
        m = 0.5 * (a + b)
        e, nfev, njev = err(10**m)
        if e <= target:
            best, a = (10**m, e, nfev, njev), m
        else:
            b = m
    return best


if __name__ == "__main__":
    if {"-h", "--help"} & set(sys.argv[1:]):
        print(__doc__)
        raise SystemExit(0)
    main(*sys.argv[1:])
