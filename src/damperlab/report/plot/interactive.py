# SPDX-License-Identifier: Apache-2.0
"""Interactive figures for the HTML reports (Bokeh): zoom, pan and values on hover.

Drawing only: every number comes from the caller.  A figure is a Bokeh model;
:func:`embed` turns it into the ``<script>`` and ``<div>`` of a report section,
and :func:`resources` is the BokehJS library, inlined once per page, so a report
works offline as one file.  Styles follow the matplotlib shorthand the static
figures use (``"C0-"``, ``"C3--"``, ``"k:"``, ``"C1o"``, ``"k."``).
"""

from __future__ import annotations

import re

import numpy as np

#: matplotlib's default colour cycle (``C0`` ... ``C9``), so a curve keeps its colour between PNG and HTML.
COLOURS = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f", "#bcbd22", "#17becf")

_TOOLS = "pan,wheel_zoom,box_zoom,reset,save"


def _style(style: str) -> tuple[str, str, str | None]:
    """``(colour, dash, marker)`` of a matplotlib-style format string (``"C3--"`` -> red, dashed, no marker)."""
    m = re.fullmatch(r"(C\d|[kbrgm])?([o.^v])?(--|-\.|-|:)?", style or "")
    if m is None:
        raise ValueError(f"unknown line style {style!r}")
    c, marker, dash = m.groups()
    colour = (
        COLOURS[int(c[1])]
        if c and c.startswith("C")
        else {"k": "black", "b": COLOURS[0], "r": COLOURS[3], "g": COLOURS[2], "m": COLOURS[6], None: COLOURS[0]}[c]
    )
    line = {"-": "solid", "--": "dashed", ":": "dotted", "-.": "dashdot", None: "solid" if marker is None else ""}[dash]
    return colour, line, marker


def xy(
    curves, xlabel: str, ylabel: str, title: str = "", x_log=False, y_log=False, height=330, y_range=None, legend=True
):
    """One panel of curves: ``curves`` is ``[(label, x, y, style), ...]``; a style may also be
    a ``#rrggbb`` colour (a solid line).

    Hovering shows the curve's label and the nearest sample's ``x`` and ``y``;
    clicking a legend entry hides that curve (``legend=False``: no legend, for many curves).
    """
    from bokeh.models import HoverTool, Range1d
    from bokeh.plotting import figure

    fig = figure(
        title=title,
        x_axis_label=xlabel,
        y_axis_label=ylabel,
        x_axis_type="log" if x_log else "linear",
        y_axis_type="log" if y_log else "linear",
        tools=_TOOLS,
        active_scroll="wheel_zoom",
        sizing_mode="stretch_width",
        height=height,
    )
    if y_range is not None:
        fig.y_range = Range1d(*y_range)
    for label, x, y, style in curves:
        colour, dash, marker = (style, "solid", None) if style.startswith("#") else _style(style)
        data = {"x": np.asarray(x, float), "y": np.asarray(y, float)}
        leg = {"legend_label": label} if legend else {}
        if dash:
            fig.line("x", "y", source=data, color=colour, line_dash=dash, line_width=1.5, name=label, **leg)
        if marker:
            size = 3 if marker == "." else 7
            kind = {"o": "circle", ".": "circle", "^": "triangle", "v": "inverted_triangle"}[marker]
            fig.scatter("x", "y", source=data, color=colour, marker=kind, size=size, name=label, **leg)
    fig.add_tools(HoverTool(tooltips=[("", "$name"), (xlabel, "@x{0.[000]}"), (ylabel, "@y{0.[000]}")]))
    if fig.legend:
        fig.legend.click_policy = "hide"
        fig.legend.label_text_font_size = "8pt"
        fig.legend.location = "top_left"
    return fig


def grid(figures, ncols: int = 2):
    """Panels side by side (``ncols`` per row), each with its own zoom."""
    from bokeh.layouts import gridplot

    return gridplot(list(figures), ncols=ncols, sizing_mode="stretch_width")


def embed(model) -> str:
    """The ``<script>`` and ``<div>`` that render ``model`` in a page that holds :func:`resources`."""
    from bokeh.embed import components

    script, div = components(model)
    return f'<div class="figure">{div}</div>{script}'


def resources() -> str:
    """The BokehJS library as inline ``<script>`` tags (no network needed to view the page)."""
    from bokeh.resources import Resources

    return Resources(mode="inline", components=["bokeh"]).render_js()


def loop_pair(x, F, v, title="", overlays=()):
    """Force-displacement and force-velocity loops side by side (as :func:`.loops.loop_pair`).

    ``x`` in m (shown in mm), ``F`` in N, ``v`` in m/s; ``overlays`` is
    ``[(label, x, F, v, style), ...]`` (a measurement, an FVC).
    """
    curves = [("model", x, F, v, "C0-")] + list(overlays)
    fd = xy(
        [(lab, np.asarray(xc) * 1e3, Fc, st) for lab, xc, Fc, _, st in curves],
        "displacement (mm, + extension)",
        "force (N, + tension)",
        title,
    )
    fv = xy([(lab, vc, Fc, st) for lab, _, Fc, vc, st in curves], "velocity (m/s, + rebound)", "force (N, + tension)")
    return grid([fd, fv])


def time_overlay(t, series, title=""):
    """Force against time for several models: ``series`` is ``[(label, F, style), ...]``."""
    return xy([(lab, t, F, st) for lab, F, st in series], "time (s)", "force (N)", title, height=300)


def peak_curve(runs, fvc, title="peak force vs peak velocity"):
    """Peak force against peak velocity of every run (one marker per direction), with the FVC table."""
    rebound = [(r.summary["peak_velocity_m_s"], r.summary["peak_force_rebound_N"]) for r in runs]
    compression = [(-r.summary["peak_velocity_m_s"], r.summary["peak_force_compression_N"]) for r in runs]
    vv = np.linspace(fvc.velocity_mm_s.min(), fvc.velocity_mm_s.max(), 200) * 1e-3
    curves = [
        ("runs, rebound", [p[0] for p in rebound], [p[1] for p in rebound], "C0o"),
        ("runs, compression", [p[0] for p in compression], [p[1] for p in compression], "C1o"),
        ("FVC + gas", vv, fvc.force(vv), "k-"),
    ]
    return xy(curves, "peak velocity (m/s)", "peak force (N)", title, height=420)


def variants_peak_curve(results, title="design variants: peak force vs peak velocity"):
    """Peak force against peak velocity of design variants, each with its FVC."""
    curves = []
    for i, res in enumerate(results):
        vp = [r.summary["peak_velocity_m_s"] for r in res.runs]
        v = vp + [-u for u in vp]
        F = [r.summary["peak_force_rebound_N"] for r in res.runs] + [
            r.summary["peak_force_compression_N"] for r in res.runs
        ]
        vv = np.linspace(res.fvc.velocity_mm_s.min(), res.fvc.velocity_mm_s.max(), 200) * 1e-3
        curves += [
            (f"v{i + 1} {res.damper_name}: runs", v, F, f"C{i % 10}o"),
            (f"v{i + 1} {res.damper_name}: FVC + gas", vv, res.fvc.force(vv), f"C{i % 10}-"),
        ]
    return xy(curves, "peak velocity (m/s)", "peak force (N)", title, height=420)


#: Designs of a sweep drawn with a legend entry each; more get hover labels only.
MAX_LEGEND = 12


def fv_families(designs, title="F-v families"):
    """One force-velocity curve per design of a sweep, coloured by its index (viridis).

    ``designs`` is ``[(label, velocity_mm_s, force_N, gas_force_N), ...]``: each design's FVC
    table points (without the gas force) and its gas force; the curve is the rig force,
    table + gas, at the table's points.  Hovering names the design and its settings.
    """
    from bokeh.palettes import Viridis256

    n = len(designs)
    curves = [
        (
            label,
            np.asarray(v, float) * 1e-3,
            np.asarray(F, float) + gas,
            Viridis256[int(round(255 * i / max(n - 1, 1)))],
        )
        for i, (label, v, F, gas) in enumerate(designs)
    ]
    return xy(
        curves,
        "peak velocity (m/s, + rebound)",
        "peak force (N, + tension)",
        title,
        height=420,
        legend=n <= MAX_LEGEND,
    )


def frequency_response(sweeps, title="dynamic stiffness and loss angle"):
    """Dynamic stiffness (log-log) and loss angle against frequency, model and FVC, as
    :func:`.loops.frequency_response`; ``sweeps`` is ``[(label, sweep), ...]``."""
    k, a = [], []
    for i, (label, fr) in enumerate(sweeps):
        f = fr["frequency_hz"]
        tag = f"{label}, {fr['amplitude_mm']:g} mm"
        c = f"C{i % 10}"
        k += [
            (f"model ({tag})", f, fr["model"]["dynamic_stiffness_N_per_mm"], c + "o-"),
            (f"FVC ({tag})", f, fr["fvc"]["dynamic_stiffness_N_per_mm"], c + "--"),
        ]
        a += [
            (f"model ({tag})", f, fr["model"]["loss_angle_deg"], c + "o-"),
            (f"FVC ({tag})", f, fr["fvc"]["loss_angle_deg"], c + "--"),
        ]
    return grid(
        [
            xy(k, "frequency (Hz)", "dynamic stiffness |F|/|x| (N/mm)", title, x_log=True, y_log=True),
            xy(a, "frequency (Hz)", "loss angle (deg; 90: a pure damper)", x_log=True, y_range=(0, 95)),
        ]
    )


_DASHES = ("-", "--", ":", "-.")


def rig_time_histories(results: dict, corner="RL"):
    """Body acceleration, tyre load, damper force and travel at ``corner``, one line per run,
    stacked with a shared time axis (zooming one zooms all)."""
    panels = []
    quantities = (
        ("body heave acc. (m/s2)", lambda r, i: r.body_acceleration),
        (f"tyre load {corner} (N)", lambda r, i: r.tyre_load[:, i]),
        (f"damper force {corner} (N)", lambda r, i: r.F[:, i]),
        (f"damper extension {corner} (mm)", lambda r, i: r.x_d[:, i] * 1e3),
    )
    for ylabel, get in quantities:
        curves = []
        for k, (lab, r) in enumerate(results.items()):
            i = r.corner_names.index(corner)
            curves.append((lab, r.t, get(r, i), f"C{k % 10}{_DASHES[k % len(_DASHES)]}"))
        fig = xy(curves, "time (s)", ylabel, height=220)
        if panels:
            fig.x_range = panels[0].x_range
        panels.append(fig)
    return grid(panels, ncols=1)


def rig_transmissibility(curves: dict, corner="RL"):
    """Body and wheel transmissibility magnitude (log-log), one line per run; ``curves`` maps a
    label to :func:`damperlab.vehicle.comfort.transmissibility` of that run."""
    body, wheel = [], []
    for k, (lab, c) in enumerate(curves.items()):
        st = f"C{k % 10}{_DASHES[k % len(_DASHES)]}"
        body.append((lab, c["body_f_hz"], np.abs(c["body"]), st))
        wheel.append((lab, c["wheel_f_hz"], np.abs(c["wheel"]), st))
    return grid(
        [
            xy(body, "frequency (Hz)", "|body heave / post|", "body heave / post", x_log=True, y_log=True),
            xy(wheel, "frequency (Hz)", f"|wheel {corner} / post|", f"wheel {corner} / post", x_log=True, y_log=True),
        ]
    )


def rig_spectra(curves: dict, corner="RL", f_max_hz=30.0):
    """Power spectral densities of body acceleration and tyre load up to ``f_max_hz``, one line per run;
    ``curves`` maps a label to :func:`damperlab.vehicle.comfort.spectra` of that run."""
    acc, load = [], []
    for k, (lab, c) in enumerate(curves.items()):
        st = f"C{k % 10}{_DASHES[k % len(_DASHES)]}"
        f = np.asarray(c["f_hz"])
        keep = (f > 0) & (f <= f_max_hz)
        acc.append((lab, f[keep], np.asarray(c["body_acceleration"])[keep], st))
        load.append((lab, f[keep], np.asarray(c["tyre_load"])[keep], st))
    return grid(
        [
            xy(acc, "frequency (Hz)", "PSD body acc. ((m/s2)2/Hz)", y_log=True),
            xy(load, "frequency (Hz)", f"PSD tyre load {corner} (N2/Hz)", y_log=True),
        ]
    )
