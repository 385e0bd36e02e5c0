"""Benchmark: time for the full y(dp) table of 10-shim stacks (not a test).

Run: ``PYTHONPATH=src python benchmarks/bench_shimstack.py``.
Prints, per stack, the best-of-N wall time for building the plate model and
tracing the exact piecewise-linear lift table from 0 to 200 bar, and the
number of breakpoints.  Target (issue 2): <= 50 ms.

``--reference`` also times the first tracer (``_trace_reference``, a fresh
solve of the active block of G at every active-set event) for comparison.
"""

import sys
import time

from damperlab import shimstack as ss

BASE = {"clamp_diameter_mm": 10.0, "seat_diameter_mm": 20.0,
        "port_inner_diameter_mm": 12.0, "port_outer_diameter_mm": 18.0,
        "young_modulus_GPa": 206.0, "poisson_ratio": 0.3}

STACKS = {
    "tapered 10 (22..13 mm)": dict(BASE, shims=[
        {"od_mm": 22.0 - i, "thickness_mm": 0.2} for i in range(10)]),
    "tapered 10 + spring + stop": dict(BASE, max_lift_mm=0.5,
        spring={"rate_N_per_mm": 20.0, "preload_N": 40.0, "diameter_mm": 18.0},
        shims=[{"od_mm": 22.0 - i, "thickness_mm": 0.2} for i in range(10)]),
    "orifice+crossover+spring+stop 10": dict(BASE, max_lift_mm=0.5,
        spring={"rate_N_per_mm": 20.0, "preload_N": 40.0, "diameter_mm": 14.0},
        shims=[{"od_mm": 22, "thickness_mm": 0.1, "bleed_area_mm2": 0.4},
               {"od_mm": 22, "thickness_mm": 0.2, "count": 2},
               {"od_mm": 21, "thickness_mm": 0.2}, {"od_mm": 20, "thickness_mm": 0.15},
               {"od_mm": 13, "thickness_mm": 0.1}, {"od_mm": 19, "thickness_mm": 0.2},
               {"od_mm": 17, "thickness_mm": 0.2}, {"od_mm": 15, "thickness_mm": 0.2},
               {"od_mm": 12, "thickness_mm": 0.3}]),
}


def main(repeat=7, reference=False):
    tracers = [("", ss.lift_table)]
    if reference:
        tracers.append((" [reference tracer]",
                        lambda st, dp: ss._trace_reference(ss._model(st), dp)))
    for name, table in STACKS.items():
        stack = ss.parse_stack(table)
        for label, fn in tracers:
            best = float("inf")
            for _ in range(repeat):
                ss._model.cache_clear()
                t0 = time.perf_counter()
                lt = fn(stack, 200e5)
                best = min(best, time.perf_counter() - t0)
            print(f"{name + label:56s} shims={len(stack.shims):2d}  time={best * 1e3:7.1f} ms  "
                  f"breakpoints={len(lt.breakpoints_Pa):4d}  active-set events={len(lt.events_Pa):4d}")


if __name__ == "__main__":
    main(reference="--reference" in sys.argv[1:])
