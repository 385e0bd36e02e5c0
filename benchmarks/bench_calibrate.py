# SPDX-License-Identifier: Apache-2.0
"""Benchmark: a 10-parameter calibration on the 16-run synthetic thesis program.

Damper B at perturbed values (the ground truth of tests/test_calibrate.py) runs
the thesis table-1 program (16 runs); runs of at most 6 Hz are sampled at 300 Hz,
the faster ones at 5 kHz, three recorded cycles each, 0.2 % force noise and a
4 ms force-channel delay.  The calibration starts from dampers/damper_b.toml and
fits K1..K4, ScaleAch1..4, leakageGap and s_rel (plus the delay) on a Dask
LocalCluster of processes (one per core).

Prints wall time, the number of model evaluations (one evaluation = all 16 runs
at one parameter point) and the mean time per evaluation.  Target:
<= 60 s of wall time on a 2-core machine.  It prints; it never asserts.

    python benchmarks/bench_calibrate.py [--scheduler serial|ADDRESS]      # after pip install .
"""

import argparse
import tempfile
import time

from damperlab import Damper, dyno
from damperlab import calibrate as cal

TRUTH = {
    "K1": 1.15,
    "K2": 0.88,
    "K3": 1.10,
    "K4": 0.90,
    "ScaleAch1": 0.85,
    "ScaleAch2": 1.20,
    "ScaleAch3": 0.90,
    "ScaleAch4": 1.15,
    "leakageGap": 0.018,
    "s_rel": 0.50,
}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--scheduler", default=None)
    ap.add_argument("--starts", type=int, default=1)
    a = ap.parse_args()
    truth = Damper.load("damper_b", TRUTH)
    with tempfile.TemporaryDirectory() as tmp:
        specs = dyno.program("table1")
        slow = [s for s in specs if s.frequency_hz <= 6]
        fast = [s for s in specs if s.frequency_hz > 6]
        t0 = time.perf_counter()
        runs = cal.synthetic_runs(
            truth, slow, tmp, 300.0, cycles=3, noise_force_rel=0.002, noise_x_mm=0.005, delay_s=0.004, seed=1
        )
        runs += cal.synthetic_runs(
            truth, fast, tmp, 5000.0, cycles=3, noise_force_rel=0.002, noise_x_mm=0.002, delay_s=0.004, seed=2
        )
        print(f"generated {len(runs)} runs in {time.perf_counter() - t0:.2f} s")
        t0 = time.perf_counter()
        r = cal.calibrate(
            "damper_b", runs, scheduler=a.scheduler, starts=a.starts, cutoff_hz=100.0, centre=False, report=False
        )
        wall = time.perf_counter() - t0
    print(f"scheduler: {r.scheduler}")
    print(f"wall time {wall:.1f} s (target <= 60 s on 2 cores)")
    print(
        f"model evaluations {r.n_evaluations} (x {len(runs)} runs = {r.n_model_runs} simulations), "
        f"mean time per evaluation {r.eval_time_s / r.n_evaluations * 1e3:.1f} ms"
    )
    for k, v in r.parameters.items():
        err = v / TRUTH[k] - 1
        print(
            f"  {k:11s} {v:9.5g} (true {TRUTH[k]:g}, {err:+.2%}) +-{r.intervals[k]['rel_halfwidth']:.2%} "
            f"{'FLAG: ' + '; '.join(r.flags[k]) if r.flags[k] else 'identifiable'}"
        )
    print(f"  delay {r.delay_s * 1e3:.3f} ms (true 4 ms)")


if __name__ == "__main__":
    main()
