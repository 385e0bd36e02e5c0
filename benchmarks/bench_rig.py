# SPDX-License-Identifier: Apache-2.0
"""Benchmark: 20 s Belgian-block run of the 7-DOF car with four physical dampers.

Native coupling (target <= 5 s of wall time on one core), against the ``fvc`` table and
the ``fmu`` coupling (FMI 2 through FMPy, input derivatives) at a 1 ms communication
step, same process, same input; then native with a stiff top mount on every corner
(1500 N/mm, 300 N s/m: the implicit coupling iterates) against native without.
Prints the damper steps per communication step, the switches (tyre lift-off, end stops)
and ratios, never asserts.

    python benchmarks/bench_rig.py [--speed-m-s 3] [--duration-s 20]      # after pip install .
"""

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

from damperlab import vehicle
from damperlab.model import Damper
from damperlab.vehicle import road

ROOT = Path(__file__).resolve().parents[1]


def crg_path():
    env = os.environ.get("DAMPERLAB_SHARED")
    if env:
        return Path(env) / "data" / "road" / "belgian_block.crg"
    for p in ROOT.parents:
        if (p / "shared").is_dir():
            return p / "shared" / "data" / "road" / "belgian_block.crg"
    return None


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--speed-m-s", type=float, default=3.0)
    ap.add_argument("--duration-s", type=float, default=20.0)
    a = ap.parse_args()
    p = crg_path()
    if p is None or not p.is_file():
        print("belgian_block.crg not found (set DAMPERLAB_SHARED)")
        return 0
    car = vehicle.Vehicle.load(ROOT / "vehicles" / "passenger_car.toml")
    dampers = [Damper.load("damper_a"), Damper.load("damper_b")]
    inp = road.from_crg(p, a.speed_m_s, a.duration_s, car.wheelbase_m, car.track_m, cutoff_hz=30.0)
    print(f"Belgian block at {a.speed_m_s:g} m/s for {a.duration_s:g} s, 1 ms step, 4 dampers (A front, B rear)")
    wall = {}
    with tempfile.TemporaryDirectory() as td:
        for c in ("native", "fvc", "fmu"):
            t0 = time.perf_counter()
            res = vehicle.run(car, dampers, inp, c, 1.0, fmu_dir=td)
            total = time.perf_counter() - t0
            wall[c] = res.wall_time_s
            m = res.metrics
            print(
                f"{c:7s} stepping {res.wall_time_s:6.2f} s (with set-up {total:6.2f} s), "
                f"{res.wall_time_s / m['steps'] * 1e6:6.1f} us/step; body acc RMS "
                f"{m['body_acceleration_rms_m_s2']:.3f} m/s2, Wk {m['body_acceleration_weighted_rms_m_s2']:.3f}; "
                f"{m['damper_calls_per_step']:.2f} damper steps per step, {res.switch_events} switches, "
                f"off the ground {max(m['wheel_lift_time_s'].values()):.3f} s (worst corner)"
            )
    mounted = vehicle.Vehicle.load(
        ROOT / "vehicles" / "passenger_car.toml",
        [
            f"axle.{ax}.{k}={v}"
            for ax in ("front", "rear")
            for k, v in (("top_mount_stiffness_N_mm", 1500.0), ("top_mount_damping_N_s_m", 300.0))
        ],
    )
    res = vehicle.run(mounted, dampers, inp, "native", 1.0)
    m = res.metrics
    print(
        f"native + top mounts: stepping {res.wall_time_s:6.2f} s, {m['damper_calls_per_step']:.2f} damper steps "
        f"per step; ratio to native without mounts {res.wall_time_s / wall['native']:.2f}"
    )
    print(f"native target <= 5 s: {'met' if wall['native'] <= 5 else 'NOT met'} ({wall['native']:.2f} s)")
    print(f"ratio native / fvc = {wall['native'] / wall['fvc']:.2f}, native / fmu = {wall['native'] / wall['fmu']:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
