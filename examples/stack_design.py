# SPDX-License-Identifier: Apache-2.0
"""Compare three rebound stacks of the same orifice disc: cylindrical, tapered, and with a
crossover. Prints crack and lift at a few pressure differences and plots the lift curves.
"""

import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from damperlab import shimstack

BASE = {
    "clamp_diameter_mm": 9.0,
    "seat_diameter_mm": 19.0,
    "port_inner_diameter_mm": 12.0,
    "port_outer_diameter_mm": 19.0,
    "young_modulus_GPa": 206.0,
    "poisson_ratio": 0.3,
    "yield_stress_MPa": 1600.0,
    "max_lift_mm": 0.5,
}
DISC = {"od_mm": 20.0, "thickness_mm": 0.15, "bleed_area_mm2": 0.45}
STACKS = {
    "cylindrical 5 x 20 mm": [DISC, {"od_mm": 20.0, "thickness_mm": 0.2, "count": 5}],
    "tapered 20-16 mm": [DISC] + [{"od_mm": 20.0 - i, "thickness_mm": 0.2} for i in range(5)],
    "crossover": [
        DISC,
        {"od_mm": 20.0, "thickness_mm": 0.2, "count": 2},
        {"od_mm": 12.0, "thickness_mm": 0.1},
        {"od_mm": 20.0, "thickness_mm": 0.2, "count": 2},
    ],
}


def main(out_png="stacks.png"):
    dp_bar = np.array([1, 2, 5, 10, 20, 40])
    fig, ax = plt.subplots(figsize=(6, 4))
    for name, shims in STACKS.items():
        st = shimstack.parse_stack(dict(BASE, shims=shims), key=name)
        tab = shimstack.lift_table(st)
        y = tab.lift(dp_bar * 1e5) * 1e3
        print(
            f"{name:24s} breakpoints {len(tab.breakpoints_Pa):3d}  lift (mm) at {dp_bar.tolist()} bar: "
            + " ".join(f"{v:.3f}" for v in y)
        )
        dd = np.linspace(0, 60e5, 400)
        ax.plot(dd / 1e5, tab.lift(dd) * 1e3, label=name)
    ax.set_xlabel("pressure difference (bar)")
    ax.set_ylabel("lift at the seat (mm)")
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(out_png, dpi=110)
    print(f"plot: {out_png}")


if __name__ == "__main__":
    main(*sys.argv[1:])
