# SPDX-License-Identifier: Apache-2.0
"""Benchmark of the damper FMU: prints figures and ratios, never asserts time.

The case: 8 mm @ 30 Hz sine, 1 ms communication / output steps, the definition's damper
(``--damper``, default damper_a) at its co-simulation defaults (``[solver] cosim_method``,
BDF; ``cosim_rtol``, ``cosim_atol_bar``).  Every ratio compares our co-simulation FMU
(fmi2DoStep) with SUNDIALS CVODE (BDF, Newton, dense LU) integrating our Model Exchange
FMU, **both hosted the same way in each row**, at equal accuracy:

- row "C host": fmi2DoStep called from C (fmu/tests/host.c --bench: four instances of the
  damper stepped alternately, input derivatives set; the mean cost of one doStep over the
  stepping loop) against CVODE called from C on the ME binary (benchmarks/cvode_host.c:
  the exact sine set with fmi2SetReal inside every right-hand side, output by CVode in
  CV_NORMAL mode at each 1 ms point).  This is the comparison a vehicle tool that calls
  FMUs from C sees.  cvode_host.c is built with SUNDIALS from pkg-config or Debian's
  libsundials-dev; without it the row prints "skipped".  CVODE's Jacobian is measured both
  ways (its internal difference quotient, "fd", and the FMU's directional derivatives,
  "dd"), each at its own equal-accuracy tolerance; the faster one is the row's peer;
- row "C host, instructions": the same two C programs counted in executed instructions
  (valgrind callgrind; fmi2DoStep's inclusive count per call over host.c's doStep calls, and
  the steady count inside CVode per simulated second, the slope between 10 and 5
  periods), for each Jacobian, the lower one used: the C-host ratio free of the
  machine's load (instructions are not time: the two sides' instructions per cycle
  differ), printed when valgrind is installed;
- row "FMPy host": our CS FMU stepped by FMPy from Python (tests/fmu_drivers.py
  ``CSRun``: setReal, setRealInputDerivatives, doStep, getReal per step) against FMPy's
  CVODE on the ME FMU with Python callbacks (``me_cvode``).  Both sides pay FMPy's
  per-call cost, the CS side about 4 calls per ms, CVODE about 4 per model evaluation.

Accuracy: RMS force error over t >= 3 periods of a 10-period run against the in-process
reference (``Damper.simulate`` at rtol 1e-8, atol 1e-5 bar on a 0.1 ms grid), relative to
the peak force.  The CS error is that of the FMPy-stepped CS run (the C host makes the same
calls).  CVODE's tolerance: rtol, with atol_i = rtol * nominal_i from
fmi2GetNominalsOfContinuousStates (FMPy's CVodeSolver rule, in both rows), so one number
sets both.  The equal-accuracy rtol is found per peer: a scan from 1e-3 down, four rtols
per decade, stops at the loosest rtol whose error is no larger than the CS error (so the
cheapest such CVODE, not a tighter crossing); bisection on log(rtol) between it and the
next looser scan point then narrows the bracket to a factor 1.02, keeping at each step
the half whose ends lie on both sides of the CS error.  The peer runs at the tight end of
the final bracket (error <= the CS error); both ends' errors are printed.

Cost: host seconds per simulated second of one damper.  CS in C: the mean doStep / 1 ms.
CVODE (both hosts) and CS under FMPy: the steady cost, the slope between runs of 10 and
5 periods from the same start, (wall(T) - wall(T/2)) / (t_end(T) - t_end(T/2)), each wall
the fastest of REPEAT runs (the lengths interleaved, and the two sides of a row
interleaved with each other); the fixed part wall(T) - slope * t_end(T) (instantiate,
initialization, solver construction, the start-up transient) is printed and is not in
the ratio.  The C host also prints the same slope in thread CPU time.  The machine's load
average is printed before and after: on a shared machine walls vary by tens of per cent.

The work per doStep (accepted and rejected integrator steps, model evaluations and how many
carry the Jacobian) is counted on the same co-simulation step function
(``dl_solver_cosim_step``, which fmi2DoStep calls) through the Python binding; CVODE's
counters (steps, RHS evaluations, Jacobians, Newton iterations, failures) come from
cvode_host.c.

Run: PYTHONPATH=src python benchmarks/bench_fmu.py [--damper damper_b] [--repeat 7]
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
import zipfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tests"))

import fmpy  # noqa: E402

from damperlab import _core, fmu  # noqa: E402
from damperlab.model import Damper  # noqa: E402
from fmu_drivers import CSRun, Opened, build_cvode_host, c_cvode, cvode_host_args, me_cvode, sine  # noqa: E402

#: each timing is repeated; the ratios use the fastest run of each (the least disturbed
#: one: on a shared machine single runs vary by tens of per cent), the median is printed
REPEAT = 7

#: scan of CVODE relative tolerances, loosest first: four per decade, 1e-3 down to 1e-8
RTOLS = tuple(10 ** (-k / 4) for k in range(12, 33))

#: the bisection stops when the bracket's rtols are within this factor
BRACKET = 1.02

A_MM, F_HZ, PERIODS, SETTLE_PERIODS = 8.0, 30.0, 10, 3


def equal_accuracy_rtol(error_of, e_ref):
    """The CVODE rtol whose error equals ``e_ref``: scan, then bisection on log(rtol).

    ``error_of(rtol)`` runs the peer and returns its error.  The scan (``RTOLS``,
    loosest first) stops at the first rtol with error <= e_ref; bisection at the
    geometric mean of the bracket then keeps the half whose ends straddle e_ref until
    the bracket is within ``BRACKET``.  Returns dict(rtol, e: the tight end, error <=
    e_ref; loose, e_loose: the other end or None; evals; notes)."""
    notes, seen, prev = [], [], None
    for r in RTOLS:
        e = error_of(r)
        seen.append((r, e))
        if e <= e_ref:
            break
        prev = (r, e)
    else:
        return None
    bumps = [f"{b[0]:.3g}" for a, b in zip(seen, seen[1:]) if b[1] > a[1]]
    if bumps:
        notes.append(
            "error not monotone in rtol in the scan (larger than at the looser rtol at "
            + ", ".join(bumps)
            + "); the loosest crossing is used"
        )
    if prev is None:
        notes.append("the loosest rtol scanned already meets the CS error: an upper bound on the cost")
        return dict(rtol=r, e=e, loose=None, e_loose=None, evals=len(seen), notes=notes)
    (lo, e_lo), (hi, e_hi), n = prev, (r, e), len(seen)
    while lo / hi > BRACKET:
        m = float(np.sqrt(lo * hi))
        em = error_of(m)
        n += 1
        if em <= e_ref:
            hi, e_hi = m, em
        else:
            lo, e_lo = m, em
    return dict(rtol=hi, e=e_hi, loose=lo, e_loose=e_lo, evals=n, notes=notes)


def steady(walls_full, walls_half, t_full, t_half):
    """Steady cost (s per simulated s: slope between the fastest run of each length),
    its median twin and the fixed part (s) of the full-length run."""
    d = t_full - t_half
    slope = (min(walls_full) - min(walls_half)) / d
    return dict(
        cost=slope, median=(np.median(walls_full) - np.median(walls_half)) / d, fixed=min(walls_full) - slope * t_full
    )


def cs_fmpy_run(op, xf, vf, af, T):
    """Wall time of one FMPy-stepped CS run of length T from instantiation to free."""
    t0 = time.perf_counter()
    r = CSRun(op, xf, vf, af)
    tc, _ = r.run(T)
    r.free()
    return time.perf_counter() - t0, tc[-1]


def me_fmpy_run(op, xf, vf, T, rtol):
    """Wall time and last output time of one FMPy + CVODE run of length T."""
    t0 = time.perf_counter()
    tm, _ = me_cvode(op, xf, vf, T, rtol=rtol, dt_out=1e-3)
    return time.perf_counter() - t0, tm[-1]


def host_cs_us(exe, so, uri, guid):
    """One run of fmu/tests/host.c --bench: mean fmi2DoStep (us) and a failure text or None."""
    r = subprocess.run(
        [str(exe), str(so), uri, guid, "3000", "--bench"],
        capture_output=True,
        text=True,
        env=dict(os.environ, HOST_QUIET="1"),
    )
    us = float(r.stdout.split("doStep_us")[1].split()[0])
    bad = (
        None
        if r.returncode == 0 and "fails 0" in r.stdout
        else (r.stdout.split("fails")[-1].strip() or "?") + " " + r.stderr.strip()[:200]
    )
    return us, bad


def callgrind_ir(cmd, toggle, td):
    """Instructions (Ir) executed inside calls of ``toggle`` by ``cmd`` under callgrind,
    and the call sites as (calls, Ir) pairs; None without valgrind."""
    if not shutil.which("valgrind"):
        return None
    out = Path(td) / "cg.out"
    subprocess.run(
        ["valgrind", "--tool=callgrind", f"--toggle-collect={toggle}", f"--callgrind-out-file={out}", *map(str, cmd)],
        capture_output=True,
        text=True,
        check=True,
        env=dict(os.environ, HOST_QUIET="1"),
    )
    lines = out.read_text().splitlines()
    total = next(int(x.split()[-1]) for x in lines if x.startswith(("summary:", "totals:")))
    # callgrind names a function once, as "fn=(id) name" or "cfn=(id) name", then by id alone
    ids = {
        x.split()[0].split("=", 1)[1]
        for x in lines
        if x.startswith(("fn=(", "cfn=(")) and len(x.split()) > 1 and x.split()[-1] == toggle
    }
    sites = []
    for i, x in enumerate(lines):
        if x.startswith("cfn=") and x.split()[0][4:] in ids and lines[i + 1].startswith("calls="):
            sites.append((int(lines[i + 1].split()[0][6:]), int(lines[i + 2].split()[1])))
    out.unlink()
    return total, sites


def load():
    return "load average %.2f %.2f %.2f" % os.getloadavg()


def counters_text(g, T):
    """CVODE's counters of a cvode_host.c run per simulated second."""
    n = {k: g[k] / T for k in ("steps", "model_rhs", "rhs_fd_jac", "jac", "newton", "err_fail", "newton_fail")}
    return (
        f"{n['steps']:.0f} steps/s ({n['err_fail']:.0f} error-test and {n['newton_fail']:.0f} Newton failures), "
        f"{n['model_rhs']:.0f} model evaluations/s ({n['rhs_fd_jac']:.0f} of them for difference-quotient "
        f"Jacobians), {n['jac']:.0f} Jacobians/s, {n['newton']:.0f} Newton iterations/s"
    )


def main(damper="damper_a", repeat=REPEAT):
    d = Damper.load(ROOT / "dampers" / f"{damper}.toml")
    T, settle = PERIODS / F_HZ, SETTLE_PERIODS / F_HZ
    print(f"{damper}: {A_MM:g} mm @ {F_HZ:g} Hz, 1 ms steps; {load()}; FMPy {fmpy.__version__}")
    with tempfile.TemporaryDirectory() as td:
        td = Path(td)
        path = fmu.export(d, td / f"{damper}.fmu", fmi_version=2)
        with zipfile.ZipFile(path) as z:
            z.extractall(td / "u")
        guid = fmpy.read_model_description(str(path)).guid
        so, uri = td / "u" / "binaries" / "linux64" / f"{damper}.so", "file://" + str(td / "u" / "resources")
        host = td / "host"
        subprocess.run(
            [
                "cc",
                "-O2",
                "-std=gnu99",
                "-I",
                str(fmu.fmi_headers()),
                str(ROOT / "fmu/tests/host.c"),
                "-o",
                str(host),
                "-ldl",
                "-lm",
            ],
            check=True,
        )
        cvh = build_cvode_host(td / "cvode_host", fmu.fmi_headers())

        tr = np.arange(0, T + 1e-9, 1e-4)
        xf, vf, af = sine(A_MM * 1e-3, F_HZ)
        Fr = d.simulate(tr, xf(tr), vf(tr), rtol=1e-8, atol_bar=1e-5).F

        def err(t, F):
            Fi = np.interp(t, tr, Fr)
            m = t >= settle
            return float(np.sqrt(np.mean((F[m] - Fi[m]) ** 2)) / np.abs(Fi[m]).max())

        op = Opened(path)
        tc, Fc = CSRun(op, xf, vf, af).run(T)
        e_cs = err(tc, Fc)
        rtol, atol_bar = d.tolerances(cosim=True)
        print(
            f"CS 1 ms with input derivatives ({d.definition.data['solver']['cosim_method']}, "
            f"rtol {rtol:g}, atol {atol_bar:g} bar): RMS error {100 * e_cs:.4f} % of peak"
        )
        S = _core.Solver(d.compile(cosim=True), 0.0, xf(0.0), vf(0.0), rtol=rtol, atol_p=atol_bar * 1e5)
        n = len(tc)
        for k in range(n):
            tk = k * 1e-3
            S.step(tk + 1e-3, xf(tk), vf(tk), dx=[vf(tk)], dv=[af(tk)])
        w = {k: v / n for k, v in S.stats.items()}
        print(
            f"CS work per doStep: {w['n_steps']:.2f} steps + {w['n_rejected']:.2f} rejected, "
            f"{w['n_rhs']:.1f} model evaluations ({w['n_jac']:.1f} with Jacobian)"
        )
        rows = {}

        # ---- row "C host": host.c doStep vs cvode_host.c ----------------------------------
        peers = {}
        if cvh is None:
            print(
                "C host row: skipped: libsundials-dev not installed (no SUNDIALS CVODE found by pkg-config "
                "or under /usr/include/cvode)"
            )
        else:
            for jac in ("fd", "dd"):
                res = equal_accuracy_rtol(lambda r: err(*c_cvode(cvh, op, r, jac=jac)[:2]), e_cs)  # noqa: B023 - called here
                if res is None:
                    print(f"  CVODE in C ({jac}): no rtol down to {RTOLS[-1]:.0e} reaches the CS error")
                    continue
                for note in res["notes"]:
                    print(f"  note ({jac}): {note}")
                peers[jac] = res
        cs_us, cs_bad = [], []
        walls = {j: dict(full=[], half=[], cfull=[], chalf=[]) for j in peers}
        figs = {}
        for _ in range(repeat):
            us, bad = host_cs_us(host, so, uri, guid)
            cs_us.append(us)
            if bad:
                cs_bad.append(bad)
            for jac, res in peers.items():
                _, _, g = c_cvode(cvh, op, res["rtol"], jac=jac, repeat=1)
                for k, key in (
                    ("full", "full_s"),
                    ("half", "half_s"),
                    ("cfull", "cpu_full_s"),
                    ("chalf", "cpu_half_s"),
                ):
                    walls[jac][k].append(g[key])
                figs[jac] = g
        us = min(cs_us)
        cs_c = us * 1e-6 / 1e-3
        print(
            f"C host CS: mean fmi2DoStep {us:.2f} us at h = 1 ms (fastest of {repeat}; median "
            f"{np.median(cs_us):.2f}) -> {cs_c:.5f} s per simulated s, {1 / cs_c:.0f}x real time; host checks "
            + ("all passed" if not cs_bad else f"FAILED in {len(cs_bad)} of {repeat} runs: fails {cs_bad[0]}")
        )
        for jac, res in peers.items():
            g, W = figs[jac], walls[jac]
            c = steady(W["full"], W["half"], g["t_end_full"], g["t_end_half"])
            cpu = steady(W["cfull"], W["chalf"], g["t_end_full"], g["t_end_half"])
            res.update(cost=c["cost"], cpu=cpu["cost"])
            loose = f", rtol {res['loose']:.4g} gives {100 * res['e_loose']:.4f} %" if res["loose"] else ""
            print(
                f"C host CVODE, Jacobian {'difference quotient (CVODE)' if jac == 'fd' else 'directional derivatives (FMU)'}:"
                f" rtol {res['rtol']:.4g} (atol = rtol * nominal), error {100 * res['e']:.4f} %{loose}; "
                f"{res['evals']} runs to find it"
            )
            print(
                f"    {c['cost']:.5f} s per simulated s (median {c['median']:.5f}; fixed part "
                f"{1e3 * c['fixed']:.2f} ms, not in the ratio); thread CPU {cpu['cost']:.5f} s/s"
            )
            print("    " + counters_text(g, g["t_end_full"]))
        if peers:
            best = min(peers, key=lambda j: peers[j]["cost"])
            print(
                f"C host CVODE peer: the {'difference-quotient' if best == 'fd' else 'directional-derivative'} "
                f"Jacobian (the faster at equal accuracy; SUNDIALS {figs[best]['sundials']})"
            )
            rows["C host"] = (cs_c, peers[best]["cost"], peers[best]["rtol"], peers[best]["e"])
            # the same comparison in executed instructions (callgrind): independent of the machine's load
            n_cg = 500
            cg = callgrind_ir([host, so, uri, guid, n_cg, "--bench"], "fmi2DoStep", td)
            if cg is None:
                print("C host instructions: skipped (valgrind not installed)")
            else:
                # the mean over every doStep call: callgrind may split one call site's
                # count across several records, and every call steps the same run
                ir_step = sum(ir for _c, ir in cg[1]) / sum(c for c, _ir in cg[1])
                ir_s = {}
                for jac, res in peers.items():
                    ir = [
                        callgrind_ir([cvh, *cvode_host_args(op, res["rtol"], jac=jac, periods=L)], "CVode", td)[0]
                        for L in (PERIODS / 2, PERIODS)
                    ]
                    ir_s[jac] = (ir[1] - ir[0]) / (PERIODS / 2 / F_HZ)
                jb = min(ir_s, key=ir_s.get)
                rows["C host, instructions"] = (ir_step * 1e3, ir_s[jb], peers[jb]["rtol"], peers[jb]["e"])
                print(
                    f"C host instructions (callgrind): {ir_step:.0f} per fmi2DoStep (the timed loop's calls); "
                    f"inside CVode per simulated ms (steady: slope between {PERIODS} and {PERIODS // 2} periods): "
                    + ", ".join(f"{ir_s[j] / 1e3:.0f} ({j} Jacobian)" for j in ir_s)
                    + f"; the row uses {jb}"
                )

        # ---- row "FMPy host": FMPy-stepped CS vs FMPy's CVODE ------------------------------
        res = equal_accuracy_rtol(lambda r: err(*me_cvode(op, xf, vf, T, rtol=r, dt_out=1e-3)), e_cs)
        if res is None:
            print(f"FMPy host row: no CVODE rtol down to {RTOLS[-1]:.0e} reaches the CS error")
        else:
            for note in res["notes"]:
                print(f"  note (FMPy CVODE): {note}")
            W = dict(csf=[], csh=[], mef=[], meh=[])
            t_end = {}
            for _ in range(repeat):
                for L, kc, km in ((T / 2, "csh", "meh"), (T, "csf", "mef")):
                    wall, t_end[kc] = cs_fmpy_run(op, xf, vf, af, L)
                    W[kc].append(wall)
                    wall, t_end[km] = me_fmpy_run(op, xf, vf, L, res["rtol"])
                    W[km].append(wall)
            cs = steady(W["csf"], W["csh"], t_end["csf"], t_end["csh"])
            me = steady(W["mef"], W["meh"], t_end["mef"], t_end["meh"])
            print(
                f"FMPy host CS: {cs['cost']:.5f} s per simulated s (median {cs['median']:.5f}; fixed part "
                f"{1e3 * cs['fixed']:.1f} ms)"
            )
            loose = f", rtol {res['loose']:.4g} gives {100 * res['e_loose']:.4f} %" if res["loose"] else ""
            print(
                f"FMPy host CVODE (difference-quotient Jacobian, Python callbacks): rtol {res['rtol']:.4g}, error "
                f"{100 * res['e']:.4f} %{loose}; {me['cost']:.5f} s per simulated s (median {me['median']:.5f}; "
                f"fixed part {1e3 * me['fixed']:.1f} ms, not in the ratio)"
            )
            rows["FMPy host"] = (cs["cost"], me["cost"], res["rtol"], res["e"])

        print(
            f"\nratios at equal accuracy (CS error {100 * e_cs:.4f} %), CVODE cost / CS cost (instructions: "
            f"per simulated s), both sides hosted the same way in each row ({load()}):"
        )
        what = {
            "C host": "fmi2DoStep called from C (host.c) vs CVODE called from C on the ME FMU "
            "(cvode_host.c): the FMU's own speed against CVODE's, as a C vehicle tool sees it",
            "C host, instructions": "the same two programs counted in executed instructions per "
            "simulated s (callgrind): the C-host ratio free of the machine's load",
            "FMPy host": "CS stepped by FMPy vs FMPy's CVODE with Python callbacks: both pay FMPy's "
            "per-call cost, which dominates the CVODE side",
        }
        print(f"  {'row':20s} {'CS s/s':>9s} {'CVODE s/s':>10s} {'CVODE rtol':>10s} {'ratio':>7s}  what it measures")
        for name in ("C host", "C host, instructions", "FMPy host"):
            if name not in rows:
                why = {
                    "C host": ": libsundials-dev not installed",
                    "C host, instructions": ": needs libsundials-dev and valgrind",
                }.get(name, "")
                print(f"  {name:20s} skipped{why}")
                continue
            c_cs, c_me, r, _ = rows[name]
            fmt = (lambda c: f"{c:.3g}") if "instructions" in name else (lambda c: f"{c:.5f}")
            print(f"  {name:20s} {fmt(c_cs):>9s} {fmt(c_me):>10s} {r:10.3g} {c_me / c_cs:6.1f}x  {what[name]}")


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description="FMU speed against CVODE at equal accuracy, per host")
    ap.add_argument("--damper", default="damper_a", help="built-in definition (dampers/NAME.toml)")
    ap.add_argument("--repeat", type=int, default=REPEAT, help="timed runs per figure (fastest is used)")
    a = ap.parse_args()
    main(damper=a.damper, repeat=a.repeat)
