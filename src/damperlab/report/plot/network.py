# SPDX-License-Identifier: Apache-2.0
"""Schematic of a network template: its nodes as boxes, its elements as labelled arrows.

It draws what the template declares (:class:`damperlab.templates.Template`: nodes,
gas node, valves with their numbers and kinds) at positions the caller gives, so
the figure follows the template's data.  ``python -m damperlab.report.plot.network
ttx docs/img/ttx_network.svg`` makes the figure in docs/theory.md.
"""

from __future__ import annotations

import sys

#: Node positions (x, y) of the built-in TTX layout: chambers left, head centre.
TTX_LAYOUT = {
    "rebound": (0.0, 3.0),
    "compression": (0.0, -3.0),
    "junction": (5.5, 0.0),
    "mid_rebound": (3.2, 3.0),
    "mid_compression": (3.2, -3.0),
}


def network_figure(template, layout, path, extra=(("leakage", "rebound", "compression", "gap"),)):
    """Draw ``template`` with nodes at ``layout[name] = (x, y)`` into ``path`` (SVG or PNG).

    Parameters
    ----------
    template : damperlab.templates.Template
    layout : dict
        Node name -> (x, y).
    path : str or Path
    extra : sequence of (name, from, to, kind)
        Elements that are not valves (the leakage gap).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import FancyArrowPatch, FancyBboxPatch

    fig, ax = plt.subplots(figsize=(9, 6))
    for name, (x, y) in layout.items():
        gas = name == template.gas_node
        ax.add_patch(
            FancyBboxPatch(
                (x - 0.75, y - 0.35), 1.5, 0.7, boxstyle="round,pad=0.05", fc="#fde9c9" if gas else "#dde8f5", ec="k"
            )
        )
        ax.text(x, y, name + ("\n(gas)" if gas else ""), ha="center", va="center", fontsize=9)
    edges = [(f"{v.number} {v.name}\n({v.kind})", v.frm, v.to) for v in template.valves]
    edges += [(f"{n} ({k})", a, b) for n, a, b, k in extra]
    seen = {}
    cx = sum(p[0] for p in layout.values()) / len(layout)
    cy = sum(p[1] for p in layout.values()) / len(layout)
    for label, a, b in edges:
        key = frozenset((a, b))
        k = seen.get(key, 0)
        seen[key] = k + 1
        (x0, y0), (x1, y1) = layout[a], layout[b]
        rad = 0.3 * (1 + (k - 1) // 2) if k else 0.0
        # a second edge between the same nodes bends toward the middle of the figure
        if rad and ((y1 - y0) * (cx - (x0 + x1) / 2) - (x1 - x0) * (cy - (y0 + y1) / 2)) < 0:
            rad = -rad
        ax.add_patch(
            FancyArrowPatch(
                (x0, y0),
                (x1, y1),
                connectionstyle=f"arc3,rad={rad}",
                arrowstyle="-|>",
                mutation_scale=14,
                shrinkA=28,
                shrinkB=28,
                lw=1.2,
            )
        )
        mx, my = (x0 + x1) / 2, (y0 + y1) / 2
        dx, dy = x1 - x0, y1 - y0
        # the midpoint of matplotlib's arc3 curve: mid + rad/2 (dy, -dx)
        ax.text(
            mx + 0.5 * rad * dy,
            my - 0.5 * rad * dx,
            label,
            fontsize=7,
            ha="center",
            va="center",
            bbox=dict(fc="white", ec="none", alpha=0.8),
        )
    xs = [p[0] for p in layout.values()]
    ys = [p[1] for p in layout.values()]
    ax.set_xlim(min(xs) - 1.3, max(xs) + 1.3)
    ax.set_ylim(min(ys) - 1.2, max(ys) + 1.2)
    ax.set_aspect("equal")
    ax.axis("off")
    ax.set_title(f"{template.name}: {template.description}", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, metadata={"Date": None} if str(path).endswith(".svg") else None)
    plt.close(fig)
    return path


def main(argv=None):
    """Draw the ttx template's network schematic (the figure in docs/theory.md)."""
    from damperlab import templates

    argv = sys.argv[1:] if argv is None else argv
    name, path = (argv + ["ttx", "ttx_network.svg"][len(argv) :])[:2]
    layout = {"ttx": TTX_LAYOUT}.get(name)
    if layout is None:
        raise SystemExit(f"no layout for template {name!r}; known: ttx")
    network_figure(templates.get(name), layout, path)
    print(path)


if __name__ == "__main__":
    main()
