# SPDX-License-Identifier: Apache-2.0
"""Benchmark: time for the full y(dp) table of 10-shim stacks (not a test).

Run: ``PYTHONPATH=src python benchmarks/bench_shimstack.py``.
Prints, per stack, the best-of-N wall time for building the plate model and
tracing the exact piecewise-linear lift table from 0 to 200 bar, and the
number of breakpoints.  Target: <= 50 ms.

``--reference`` also times the first tracer (``_trace_reference``, a fresh
solve of the active block of G at every active-set event) for comparison.
"""

import sys
import time
from pathlib import Path

from damperlab import shimstack as ss
from damperlab.shimstack import contact, plate

STACK_DIR = Path(__file__).resolve().parents[1] / "dampers" / "stacks"
STACKS = {
    "tapered 10 (22..13 mm)": "tapered10.toml",
    "tapered 10 + spring + stop": "tapered10_spring_stop.toml",
    "orifice+crossover+spring+stop 10": "orifice_crossover_spring_stop10.toml",
}


def main(repeat=7, reference=False):
    tracers = [("", ss.lift_table)]
    if reference:
        tracers.append((" [reference tracer]", lambda st, dp: contact._trace_reference(plate.plate_model(st), dp)))
    for name, table in STACKS.items():
        stack = ss.load_stack_file(STACK_DIR / table)
        for label, fn in tracers:
            best = float("inf")
            for _ in range(repeat):
                plate.plate_model.cache_clear()
                t0 = time.perf_counter()
                lt = fn(stack, 200e5)
                best = min(best, time.perf_counter() - t0)
            print(
                f"{name + label:56s} shims={len(stack.shims):2d}  time={best * 1e3:7.1f} ms  "
                f"breakpoints={len(lt.breakpoints_Pa):4d}  active-set events={len(lt.events_Pa):4d}"
            )


if __name__ == "__main__":
    main(reference="--reference" in sys.argv[1:])
