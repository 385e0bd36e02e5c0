# SPDX-License-Identifier: Apache-2.0
"""Benchmark: a 1-hour road at 1 kHz on one damper, three ways.

The input: the front-left post of an ISO 8608 class C road at 20 m/s
(:func:`damperlab.vehicle.road.iso8608`, seed 1, 1 kHz), taken as the damper's
stroke (body held still, motion ratio 1: compression when the road rises):
3.6 M samples.

Prints (never asserts), for each path: wall time (fastest of ``REPEAT``),
real-time factor, bytes kept per sample, and the ratios against the peer:

- **one call**: ``Damper.simulate(t, x, v, outputs=("F",))`` (the in-process
  integrator and tolerances of the definition, cubic Hermite input between samples);
- **batched co-simulation**: ``_core.Solver.step_many`` over chunks of
  ``CHUNK_S`` (the co-simulation block and tolerances, the rig's inputs: x, v, a
  and dx/dt = v, dv/dt = a at each 1 ms step start);
- **the peer**: the same co-simulation steps from a Python loop, one
  ``_core.Solver.step`` per ms (as the rig steps it), over the first ``PEER_S``
  seconds; its real-time factor is that of those seconds.

A further row times the one call at the co-simulation tolerances (for a caller who
accepts that accuracy; not the target's row).  Then each path's accuracy: its RMS force error over the peak force over the first
``ACC_S`` seconds against the same path at rtol 1e-8 (the speed at a stated accuracy).

The batched and the per-step paths take the same steps: their forces over the
peer's seconds are compared sample by sample (printed as the largest difference).
Bytes per sample are those of the outputs kept, besides the input series
(t, x, v, a: 32 bytes); ``Damper.output_bytes`` gives them for every choice.

Run: ``python benchmarks/bench_road.py [damper] [duration_s]`` (default damper_b, 3600).
Targets: one call <= 10 s, batched co-simulation <= 20 s for the hour.
"""

import sys
import time

import numpy as np

from damperlab import Damper, _core, metrics
from damperlab.vehicle import road

REPEAT = 3
CHUNK_S = 60.0
PEER_S = 60.0
ACC_S = 20.0


def best_of(fn, n=REPEAT):
    best, out = float("inf"), None
    for _ in range(n):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def road_input(damper, duration_s):
    """The stroke of the class C road's FL post: t, x, v, a (SI), 1 kHz."""
    r = road.iso8608("C", 20.0, duration_s, sample_rate_hz=1000.0, seed=1)
    x, v = -r.r[:, 0], -r.rd[:, 0]
    a = np.gradient(v, r.t)
    g = damper.geometry
    if x.min() < g.x_min or x.max() > g.x_max:
        raise SystemExit(f"road stroke [{x.min() * 1e3:.1f}, {x.max() * 1e3:.1f}] mm exceeds the damper's")
    return r.t, x, v, a


def batched(damper, t, x, v, a, tol=None):
    """The co-simulation steps t[k] -> t[k+1] in chunks of CHUNK_S through step_many
    (at the definition's co-simulation tolerances, or ``tol = (rtol, atol_bar)``)."""
    P = damper.compile(cosim=True)
    rt, at = tol or damper.tolerances(cosim=True)
    S = _core.Solver(P, t[0], x[0], v[0], rt, at * 1e5)
    m = int(round(CHUNK_S * 1000))
    F = np.empty(len(t) - 1)
    for i in range(0, len(t) - 1, m):
        j = min(i + m, len(t) - 1)
        o = S.step_many(t[i + 1 : j + 1], x[i:j], v[i:j], a[i:j], dx=v[i:j, None], dv=a[i:j, None])
        F[i:j] = o["F"]
    return F


def per_step(damper, t, x, v, a):
    """The same steps from Python, one Solver.step each."""
    P = damper.compile(cosim=True)
    rt, at = damper.tolerances(cosim=True)
    S = _core.Solver(P, t[0], x[0], v[0], rt, at * 1e5)
    return np.array([S.step(t[k + 1], x[k], v[k], a[k], dx=(v[k],), dv=(a[k],)) for k in range(len(t) - 1)])


def main(name="damper_b", duration_s="3600"):
    duration_s = float(duration_s)
    d = Damper.load(name)
    d.compile()
    d.compile(cosim=True)
    t, x, v, a = road_input(d, duration_s)
    sim = t[-1] - t[0]
    s = d.definition.data["solver"]
    print(
        f"damper: {d.name}; ISO 8608 class C at 20 m/s, {sim:.0f} s at 1 kHz ({len(t)} samples), "
        f"stroke [{x.min() * 1e3:.1f}, {x.max() * 1e3:.1f}] mm"
    )
    print(
        "bytes kept per sample (besides the inputs): "
        + ", ".join(
            f"{'+'.join(o) if o else 'all'} {d.output_bytes(o or None)}"
            for o in ((), ("F",), ("F", "p"), ("F", "p", "E_diss"))
        )
    )

    w1, r1 = best_of(lambda: d.simulate(t, x, v, outputs=("F",)))
    print(
        f"one call ({s['method']}, rtol {s['rtol']:g}, atol {s['atol_bar']:g} bar, outputs F): "
        f"wall {w1:.2f} s, {sim / w1:.0f}x real time, {d.output_bytes(('F',))} B/sample, "
        f"{r1.stats['n_steps']} steps  [target <= 10 s for the hour]"
    )

    # the same call at the co-simulation tolerances: what a caller who accepts the
    # co-simulation's accuracy (printed below) pays in one call; not the target's row
    rc_, ac_ = d.tolerances(cosim=True)
    w1c, r1c = best_of(lambda: d.simulate(t, x, v, outputs=("F",), rtol=rc_, atol_bar=ac_))
    print(
        f"one call at the co-simulation tolerances (rtol {rc_:g}, atol {ac_:g} bar; "
        f"Damper.simulate(..., rtol=, atol_bar=)): wall {w1c:.2f} s, {sim / w1c:.0f}x real time, "
        f"{r1c.stats['n_steps']} steps"
    )

    wb, Fb = best_of(lambda: batched(d, t, x, v, a))
    print(
        f"batched co-simulation ({s['cosim_method']}, rtol {s['cosim_rtol']:g}, "
        f"atol {s['cosim_atol_bar']:g} bar, step_many in {CHUNK_S:.0f} s chunks, outputs F): "
        f"wall {wb:.2f} s, {sim / wb:.0f}x real time, 8 B/sample  [target <= 20 s for the hour]"
    )

    n_peer = min(len(t), int(round(PEER_S * 1000)) + 1)
    wp, Fp = best_of(lambda: per_step(d, t[:n_peer], x[:n_peer], v[:n_peer], a[:n_peer]), n=1)
    sim_p = t[n_peer - 1] - t[0]
    diff = np.abs(Fp - Fb[: n_peer - 1]).max()
    print(
        f"peer: Solver.step per ms from Python over the first {sim_p:.0f} s: wall {wp:.2f} s, "
        f"{sim_p / wp:.0f}x real time, {wp / (n_peer - 1) * 1e6:.1f} us/step "
        f"(the hour at this rate: {wp * sim / sim_p:.0f} s); largest |F| difference to the batched path "
        f"{diff:.3g} N"
    )
    rt_peer = sim_p / wp
    print(
        f"ratios against the peer (real-time factor): batched co-simulation {sim / wb / rt_peer:.1f}x, "
        f"one call {sim / w1 / rt_peer:.1f}x"
    )

    # what each path's speed buys: its RMS force error over the peak force over the first
    # ACC_S seconds, against the same path at rtol 1e-8 / atol 1e-6 bar (the same inputs and
    # interpolation, so only the integration error is measured)
    n_acc = min(len(t), int(round(ACC_S * 1000)) + 1)
    sl = slice(0, n_acc)
    ref1 = d.simulate(t[sl], x[sl], v[sl], rtol=1e-8, atol_bar=1e-6, outputs=("F",)).F
    refb = batched(d, t[sl], x[sl], v[sl], a[sl], tol=(1e-8, 1e-6))
    e1, e1c = (metrics.rmse(r.F[:n_acc], ref1) / np.abs(ref1).max() for r in (r1, r1c))
    eb = metrics.rmse(Fb[: n_acc - 1], refb) / np.abs(refb).max()
    print(
        f"accuracy over the first {t[n_acc - 1] - t[0]:.0f} s (RMS force error over peak against the same "
        f"path at rtol 1e-8): one call {e1:.2e}, one call at the co-simulation tolerances {e1c:.2e}, "
        f"batched co-simulation {eb:.2e}"
    )


if __name__ == "__main__":
    if {"-h", "--help"} & set(sys.argv[1:]):
        print(__doc__)
        raise SystemExit(0)
    main(*sys.argv[1:])
