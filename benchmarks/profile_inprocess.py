# SPDX-License-Identifier: Apache-2.0
"""Profile of the in-process run (``Damper.simulate``, the definition's in-process
integrator and tolerances) on an 8 mm @ 30 Hz sine: where the steps and the time go.

Prints (never asserts):
- per cycle: accepted and rejected steps, model evaluations, Jacobians; the real-time
  factor (fastest of REPEAT) and the wall time per step and per evaluation;
- where in the cycle the rejections fall: the same block stepped 1 ms at a time
  (``_core.Solver``, which lands on each point as ``simulate`` does at 1 ms samples),
  the rejections per cycle within one step of each event (velocity reversal, a valve
  opening or closing, a valve reaching its stop, a sign change of the pressure drop
  across the piston or the base valve), over cycles 4 to 30;
- two candidates measured in the same run: the BDF integrator in process (the
  co-simulation block) at three tolerances, and a wider laminar-turbulent orifice blend
  (``re_transition``), each with its error against the block's own rtol 1e-8 reference
  (RMS over t >= 3 periods, relative to the peak force) and its real-time factor beside
  the default's.

Run: PYTHONPATH=src python benchmarks/profile_inprocess.py [damper_b]
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

from damperlab import _core
from damperlab.model import Damper

ROOT = Path(__file__).resolve().parent.parent
REPEAT = 7
A_M, F_HZ, CYCLES, SETTLE = 8e-3, 30.0, 30, 3


def timed(P, t, x, v, rtol, atol_bar, repeat=REPEAT):
    """Fastest wall of ``repeat`` bulk runs; returns (F, stats, wall)."""
    best = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        arr, st = _core.simulate(P, t, x, v, rtol=rtol, atol_p=atol_bar * 1e5)
        best = min(best, time.perf_counter() - t0)
    return arr["F"], st, best


def main(name="damper_b"):
    d = Damper.load(ROOT / "dampers" / f"{name}.toml")
    w = 2 * np.pi * F_HZ
    T = CYCLES / F_HZ
    t = np.arange(0, T + 1e-9, 1e-3)
    x, v = A_M * np.sin(w * t), A_M * w * np.cos(w * t)
    rt, at = d.tolerances()
    m = t >= SETTLE / F_HZ
    base = d.compile()
    F0, st, wall = timed(base, t, x, v, rt, at)
    per = {k: st[k] / CYCLES for k in ("n_steps", "n_rejected", "n_rhs", "n_jac")}
    print(f"{name}, 8 mm @ 30 Hz, {CYCLES} cycles at 1 ms samples, in-process rtol {rt:g}, atol {at:g} bar")
    print(
        f"  per cycle: {per['n_steps']:.1f} steps + {per['n_rejected']:.1f} rejected, {per['n_rhs']:.0f} model "
        f"evaluations, {per['n_jac']:.1f} Jacobians; {T / wall:.0f}x real time; {1e6 * wall / st['n_steps']:.2f} us "
        f"per step, {1e9 * wall / st['n_rhs']:.0f} ns per evaluation (the whole run over the count)"
    )

    # where the rejections fall
    S = _core.Solver(base, 0.0, x[0], v[0], rtol=rt, atol_p=at * 1e5)
    rows, prev = [], S.stats
    for k in range(len(t) - 1):
        a = -A_M * w * w * np.sin(w * t[k])
        S.step(t[k + 1], x[k], v[k], dx=[v[k]], dv=[a])
        s, pt = S.stats, S.point
        rows.append(
            [s["n_steps"] - prev["n_steps"], s["n_rejected"] - prev["n_rejected"]]
            + [pt.lift[i] for i in range(len(d.element_names))]
            + [pt.p[i] for i in range(3)]
        )
        prev = s
    R = np.array(rows)[t[1:] > SETTLE / F_HZ]
    tt = t[1:][t[1:] > SETTLE / F_HZ]
    nc = CYCLES - SETTLE
    ne = len(d.element_names)
    L, p = R[:, 2 : 2 + ne], R[:, 2 + ne :]
    print(f"  stepped 1 ms at a time: {R[:, 0].sum() / nc:.1f} steps + {R[:, 1].sum() / nc:.1f} rejected per cycle")

    def changes(b):
        return np.flatnonzero(b[1:] != b[:-1]) + 1

    events = {
        "velocity reversal": changes(np.cos(w * tt) > 0),
        "dp across the piston changes sign": changes(p[:, 0] > p[:, 1]),
        "dp across the base valve changes sign": changes(p[:, 1] > p[:, 2]),
    }
    for i, el in enumerate(d.element_names):
        if el == "leakage" or L[:, i].max() <= 0:
            continue
        events[f"{el} opens or closes"] = changes(L[:, i] > 1e-9)
        events[f"{el} reaches or leaves its stop"] = changes(L[:, i] >= L[:, i].max() * (1 - 1e-6))
    for k, idx in events.items():
        win = np.zeros(len(R), bool)
        for i in idx:
            win[max(i - 1, 0) : i + 2] = True
        ph = sorted({int(round(((tt[i] * F_HZ) % 1) * 360 / 5) * 5) for i in idx})
        print(
            f"  {k:44s} {len(idx) / nc:3.1f}/cycle at {ph[:6]} deg: {R[win, 1].sum() / nc:5.2f} rejected/cycle "
            f"within one step ({100 * win.mean():.0f} % of the time)"
        )

    # candidates, each against its own block's reference
    def err(F, Fr):
        return float(np.sqrt(np.mean((F[m] - Fr[m]) ** 2)) / np.abs(Fr[m]).max())

    Fr = timed(base, t, x, v, 1e-8, 1e-5, 1)[0]
    print(f"  RODAS4 (default): error {100 * err(F0, Fr):.4f} %")
    bdf = d.compile(cosim=True)
    for r, a in ((1e-3, 1e-2), (3e-4, 3e-3), (1e-4, 1e-3)):
        F1, s1, w1 = timed(bdf, t, x, v, r, a)
        w0 = timed(base, t, x, v, rt, at, 3)[2]
        print(
            f"  BDF in process, rtol {r:g}, atol {a:g} bar: error {100 * err(F1, Fr):.4f} %, "
            f"{s1['n_steps'] / CYCLES:.1f} + {s1['n_rejected'] / CYCLES:.1f} steps, {s1['n_rhs'] / CYCLES:.0f} "
            f"evaluations, {s1['n_jac'] / CYCLES:.1f} Jacobians per cycle; {T / w1:.0f}x real time "
            f"(RODAS4 {T / w0:.0f}x in the same run)"
        )
    for re_t in (100.0, 200.0, 400.0):
        Pq = _core.Params.from_text(base.to_text())
        Pq.set("re_transition", re_t)
        Pq.finalize()
        Fq_r = timed(Pq, t, x, v, 1e-8, 1e-5, 1)[0]
        Fq, sq, wq = timed(Pq, t, x, v, rt, at)
        w0 = timed(base, t, x, v, rt, at, 3)[2]
        print(
            f"  re_transition {re_t:g} (default {base.get('re_transition'):g}): model change "
            f"{100 * err(Fq_r, Fr):.4f} %, error {100 * err(Fq, Fq_r):.4f} %, {sq['n_steps'] / CYCLES:.1f} + "
            f"{sq['n_rejected'] / CYCLES:.1f} steps per cycle; {T / wq:.0f}x real time (default {T / w0:.0f}x)"
        )


if __name__ == "__main__":
    main(*sys.argv[1:2])
