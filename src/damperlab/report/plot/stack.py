# SPDX-License-Identifier: Apache-2.0
"""Shim-stack figure: lift curve and deflected shapes (matplotlib, Agg)."""

from __future__ import annotations

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from ... import shimstack


def plot_stack(stack, table, out_png, dp_bar_list=(1.0, 5.0, 10.0)):
    """Draw the lift curve and the deflected shapes at a few ``dp``.

    Parameters
    ----------
    stack : damperlab.shimstack.Stack
    table : damperlab.shimstack.LiftTable
    out_png : str or Path
        Output file (PNG).
    dp_bar_list : sequence of float
        Pressure drops (bar) at which the shapes are drawn and marked.

    Notes
    -----
    Shapes are drawn at each shim's mid-surface, ``z_i + w_i(r)`` with
    ``z_i`` the unloaded position (sum of the thicknesses in front of it plus
    half its own), so crossover gaps are visible.  Uses the Agg canvas
    directly and does not change the global matplotlib backend.
    """
    fig = Figure(figsize=(10, 4.2))
    FigureCanvasAgg(fig)
    ax1, ax2 = fig.subplots(1, 2)
    dp = np.linspace(0.0, table.dp_Pa[-1], 400)
    dp = np.union1d(dp, table.dp_Pa)
    ax1.plot(dp / 1e5, table.lift(dp) * 1e3, "k-", lw=1.5, label="lift at seat")
    if len(table.breakpoints_Pa) <= 60:
        ax1.plot(
            table.breakpoints_Pa / 1e5,
            table.lift(table.breakpoints_Pa) * 1e3,
            "o",
            ms=3,
            color="C3",
            label="breakpoints",
        )
    if stack.max_lift_m is not None:
        ax1.axhline(stack.max_lift_m * 1e3, color="0.5", ls="--", lw=1, label="stop")
    dpl = np.asarray(dp_bar_list, float)
    ax1.plot(dpl, table.lift(dpl * 1e5) * 1e3, "s", color="C0", ms=5, label="shapes shown")
    ax1.set_xlabel("dp [bar]")
    ax1.set_ylabel("lift [mm]")
    ax1.set_xlim(0, max(float(dpl.max(initial=0.0)) * 1.5, 1e-9) if len(dpl) else None)
    ax1.grid(True, alpha=0.3)
    ax1.legend(fontsize=8)

    t = np.array([s.thickness_m for s in stack.shims])
    z = np.cumsum(t) - 0.5 * t
    for k, p in enumerate(dpl):
        shapes = shimstack.deflected_shapes(stack, p * 1e5)
        for i, (r, w) in enumerate(shapes):
            ax2.plot(r * 1e3, (z[i] + w) * 1e3, color=f"C{k}", lw=1, label=f"{p:g} bar" if i == 0 else None)
    ax2.axvline(stack.clamp_radius_m * 1e3, color="0.3", lw=1, ls=":")
    ax2.plot([stack.seat_radius_m * 1e3], [stack.seat_preload_m * 1e3], "k^", ms=7, label="seat")
    ax2.set_xlabel("r [mm]")
    ax2.set_ylabel("mid-surface position [mm]")
    ax2.grid(True, alpha=0.3)
    ax2.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out_png, dpi=110)
    return out_png
