# SPDX-License-Identifier: Apache-2.0
"""Run the thesis's table-1 dyno program on the built-in damper B.

Writes a CSV and a loop plot per run, summary.json and report.html to OUT_DIR
(default ``dyno_b``), and prints the peak forces and how far the model's own
force-velocity table (FVC) is from it. The same as
``damperlab dyno damper_b --out dyno_b``, from Python.
"""

import sys

from damperlab import Damper, dyno


def main(out_dir="dyno_b"):
    damper = Damper.load("damper_b")
    res = dyno.run(damper, out_dir=out_dir, progress=False)
    print(f"{'run':26s} {'v peak m/s':>10s} {'F reb N':>8s} {'F comp N':>9s} {'FVC radial SD':>14s}")
    for r in res.runs:
        s = r.summary
        print(
            f"{s['name']:26s} {s['peak_velocity_m_s']:10.3f} {s['peak_force_rebound_N']:8.0f} "
            f"{s['peak_force_compression_N']:9.0f} {s['fvc_vs_model']['radial_sd']:14.4f}"
        )
    print(f"report: {res.report}")
    return res


if __name__ == "__main__":
    main(*sys.argv[1:])
