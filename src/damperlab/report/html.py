# SPDX-License-Identifier: Apache-2.0
"""Self-contained HTML reports: one file, viewable offline.

Every page has a table of contents, and ends with where it came from: the
damperlab version and the command that made it.  Interactive figures are Bokeh
models (:mod:`damperlab.report.plot.interactive`) with BokehJS inlined once per
page; static pictures are PNGs embedded as base64.  No machine path appears in
a page: files are named by their file name (:func:`file_name`, :func:`command_line`).
"""

from __future__ import annotations

import base64
import html
import re
import shlex
from pathlib import Path

_CSS = """body{font-family:system-ui,sans-serif;margin:2em;max-width:1100px}
table{border-collapse:collapse;font-size:13px}td,th{border:1px solid #ccc;padding:3px 7px;text-align:right}
th{background:#f0f0f0}td:first-child{text-align:left}img{max-width:100%}h2{margin-top:1.6em}
nav.toc ol{columns:2;font-size:14px}.figure{margin:0.6em 0}td.text{text-align:left}"""

# A run of characters holding a path separator, up to a delimiter of an option
# value ("--input crg:../road/x.crg@3", "KEY=dir/file.csv").
_PATHLIKE = re.compile(r"[^\s=:,;@'\"]*[/\\][^\s=:,;@'\"]*")


def file_name(path) -> str:
    """The file name of ``path`` (what a report shows instead of a machine path)."""
    return Path(str(path)).name if path not in (None, "") else ""


def strip_paths(text: str) -> str:
    """``text`` with every path in it reduced to its file name (``crg:../road/bb.crg@3`` -> ``crg:bb.crg@3``)."""
    return _PATHLIKE.sub(lambda m: file_name(m.group()) or m.group(), str(text))


def command_line(argv=None) -> str:
    """The command that made a report: ``argv`` joined, paths reduced to file names.

    ``argv`` defaults to :func:`damperlab.provenance.command` (the CLI's words, else ``sys.argv``).

    The program is shown by its name (``damperlab``), each path inside an
    argument by its file name: ``--input crg:../data/road/bb.crg@3`` becomes
    ``--input crg:bb.crg@3``.
    """
    if argv is None:
        from ..provenance import command

        argv = command()
    argv = list(argv)
    if not argv:
        return ""
    prog = file_name(argv[0]) or argv[0]
    words = [prog] + [strip_paths(a) for a in argv[1:]]
    return shlex.join(words)


def img(path) -> str:
    """An <img> tag with the PNG embedded as base64 (the report stays one file)."""
    data = base64.b64encode(Path(path).read_bytes()).decode()
    return f'<img src="data:image/png;base64,{data}" alt="{html.escape(Path(path).stem)}">'


def table(rows, cols) -> str:
    """An HTML table: ``cols`` is a list of (heading, row -> cell text)."""
    head = "".join(f"<th>{html.escape(c)}</th>" for c, _ in cols)
    body = []
    for r in rows:
        cells = []
        for _, fmt in cols:
            v = fmt(r)
            cells.append(f"<td>{html.escape(str(v))}</td>")
        body.append("<tr>" + "".join(cells) + "</tr>")
    return f"<table><tr>{head}</tr>{''.join(body)}</table>"


def _value_text(v) -> str:
    if isinstance(v, float):
        return f"{v:.6g}"
    return str(v)


def parameters(definition) -> str:
    """The damper's parameters: every key of the definition with its value, unit and meaning.

    ``definition`` is a :class:`damperlab.Definition` (a damper's ``.definition``);
    the units and meanings are the schema's (:func:`damperlab.definition.parameter_rows`).
    """
    from ..definition import parameter_rows

    rows = parameter_rows(definition)
    return "<p>The definition as it was run (file values, overrides and defaults).</p>" + table(
        rows,
        [
            ("key", lambda r: r["key"]),
            ("value", lambda r: _value_text(r["value"])),
            ("unit", lambda r: r["unit"]),
            ("meaning", lambda r: r["meaning"]),
        ],
    )


def fvc_table(fvc) -> str:
    """The force-velocity table: velocity, table force (gas force removed) and rig force (gas force added)."""
    rows = list(zip(fvc.velocity_mm_s, fvc.force_N))
    gas = (
        f"gas force {fvc.gas_force_N:.1f} N added on the rig"
        if fvc.gas_force_N
        else "the gas force of each run is added to the table force where it predicts that run"
    )
    return f"<p>{len(rows)} points; {gas}. Between points the force is linear in the velocity.</p>" + table(
        rows,
        [
            ("velocity (m/s)", lambda r: f"{r[0] * 1e-3:.4f}"),
            ("table force (N)", lambda r: f"{r[1]:.1f}"),
            ("rig force (N)", lambda r: f"{r[1] + fvc.gas_force_N:.1f}"),
        ],
    )


def _anchor(k: int, heading: str) -> str:
    return f"s{k}-" + (re.sub(r"[^a-z0-9]+", "-", heading.lower()).strip("-")[:40] or "section")


def page(title: str, sections: list[tuple[str, str]], argv=None) -> str:
    """A self-contained HTML page: a title, a table of contents, the ``(heading, html)`` sections
    and an "About this report" section (damperlab version, the command that made it).

    BokehJS is inlined in the head when a section holds an interactive figure.
    """
    from .._core import version  # damperlab.__version__

    about = (
        f"<p>Made by damperlab {html.escape(version)} with the command</p>"
        f"<pre><code>{html.escape(command_line(argv))}</code></pre>"
    )
    sections = list(sections) + [("About this report", about)]
    anchors = [_anchor(k, h) for k, (h, _) in enumerate(sections)]
    toc = "".join(f"<li><a href='#{a}'>{html.escape(h)}</a></li>" for a, (h, _) in zip(anchors, sections))
    scripts = ""
    if any("data-root-id" in c for _, c in sections):
        from .plot.interactive import resources

        scripts = resources()
    parts = [
        f"<!doctype html><html><head><meta charset='utf-8'><title>{html.escape(title)}</title>"
        f"<style>{_CSS}</style>{scripts}</head><body><h1>{html.escape(title)}</h1>"
        f"<nav class='toc'><h2>Contents</h2><ol>{toc}</ol></nav>"
    ]
    for a, (h, content) in zip(anchors, sections):
        parts.append(f"<section id='{a}'><h2>{html.escape(h)}</h2>{content}</section>")
    parts.append("</body></html>")
    return "".join(parts)


def dyno_report(res, damper, figures: dict, path) -> Path:
    """The dyno report: run table (model and FVC), peak curve, every loop."""
    cols = [
        ("run", lambda r: r["name"]),
        ("A (mm)", lambda r: f"{r['amplitude_mm']:g}"),
        ("f (Hz)", lambda r: f"{r['frequency_hz']:g}"),
        ("offset (mm)", lambda r: f"{r['offset_mm']:.1f}"),
        ("v peak (m/s)", lambda r: f"{r['peak_velocity_m_s']:.3f}"),
        ("F reb (N)", lambda r: f"{r['peak_force_rebound_N']:.0f}"),
        ("F comp (N)", lambda r: f"{r['peak_force_compression_N']:.0f}"),
        ("p min (bar)", lambda r: f"{r['min_pressure_bar']:.2f}"),
        ("cavitation", lambda r: "yes" if r["cavitation"] else "no"),
        ("energy bal.", lambda r: f"{r['energy_balance_rel_error']:.1e}"),
        ("FVC RMSE (N)", lambda r: f"{r['fvc_vs_model']['rmse_N']:.1f}"),
        ("FVC radial SD", lambda r: f"{r['fvc_vs_model']['radial_sd']:.4f}"),
        ("wall (ms)", lambda r: f"{r['wall_time_s'] * 1e3:.1f}"),
    ]
    rows = [r.summary for r in res.runs]
    intro = (
        f"<p>Damper <b>{html.escape(damper.name)}</b> from <code>{html.escape(file_name(damper.file))}</code>, "
        f"program <b>{html.escape(str(res.program))}</b>. "
        f"{len(rows)} runs in {res.wall_time_s:.2f} s of wall time. Gas force at rest at mid-stroke "
        f"{damper.gas_force(0.0):.1f} N. The FVC is built from the model's own mid-position runs by the "
        "peak-velocity method; its error against the model (RMSE, normalised radial SD) shows what a "
        "force-velocity table misses: hysteresis at high frequency and the position dependence.</p>"
    )
    sections = [("Summary", intro + table(rows, cols))]
    if figures:
        from .plot import interactive as ia

    if "peak_curve" in figures:
        fig = ia.peak_curve(res.runs, res.fvc, title=f"{res.damper_name}: peak force vs peak velocity")
        sections.append(("Peak force vs peak velocity", ia.embed(fig)))
    for fr in getattr(res, "frequency_response", []):
        sections.append((f"Frequency response, {fr['amplitude_mm']:g} mm", _fr_table(fr)))
    if "frequency_response" in figures:
        fig = ia.frequency_response(
            [(res.damper_name, fr) for fr in res.frequency_response],
            title=f"{res.damper_name}: dynamic stiffness and loss angle",
        )
        sections.append(("Dynamic stiffness and loss angle", ia.embed(fig)))
    sections.append(("Force-velocity table (FVC)", fvc_table(res.fvc)))
    for r in res.runs:
        if r.name in figures:
            fig = ia.loop_pair(
                r.x,
                r.F,
                r.v,
                title=f"{res.damper_name}: {r.name}",
                overlays=[("FVC + gas", r.x, res.fvc.force(r.v), r.v, "C3--")],
            )
            sections.append((r.name, ia.embed(fig)))
    sections.append((f"Parameters of {damper.name}", parameters(damper.definition)))
    path = Path(path)
    path.write_text(page(f"damperlab dyno report: {damper.name}", sections))
    return path


def _fr_table(fr) -> str:
    """The model's and the FVC's dynamic stiffness and loss angle, one row per frequency."""
    m, f = fr["model"], fr["fvc"]
    rows = list(range(len(fr["frequency_hz"])))
    cols = [
        ("f (Hz)", lambda i: f"{fr['frequency_hz'][i]:.3g}"),
        ("model |K| (N/mm)", lambda i: f"{m['dynamic_stiffness_N_per_mm'][i]:.1f}"),
        ("model loss angle (deg)", lambda i: f"{m['loss_angle_deg'][i]:.1f}"),
        ("FVC |K| (N/mm)", lambda i: f"{f['dynamic_stiffness_N_per_mm'][i]:.1f}"),
        ("FVC loss angle (deg)", lambda i: f"{f['loss_angle_deg'][i]:.1f}"),
    ]
    return (
        "<p>Dynamic stiffness |F|/|x| and loss angle at the fundamental of one settled cycle. "
        "A force-velocity table has no stiffness: its force is a function of the velocity alone, "
        "so its loss angle is 90 degrees at every frequency; the model's falls below it where oil "
        "compressibility, gas and friction store energy.</p>" + table(rows, cols)
    )


def variants_report(results, dampers, figures: dict, path) -> Path:
    """Design variants overlaid: one row per variant and run, overlay figures, links to each report."""
    rows = [(k, d, res, r) for k, (d, res) in enumerate(zip(dampers, results), 1) for r in res.runs]
    cols = [
        ("variant", lambda t: f"v{t[0]} {t[1].name}"),
        ("run", lambda t: t[3].name),
        ("v peak (m/s)", lambda t: f"{t[3].summary['peak_velocity_m_s']:.3f}"),
        ("F reb (N)", lambda t: f"{t[3].summary['peak_force_rebound_N']:.0f}"),
        ("F comp (N)", lambda t: f"{t[3].summary['peak_force_compression_N']:.0f}"),
        ("FVC radial SD", lambda t: f"{t[3].summary['fvc_vs_model']['radial_sd']:.4f}"),
    ]
    links = "".join(
        f"<li>v{k} <b>{html.escape(d.name)}</b> (<code>{html.escape(file_name(d.file))}</code>): "
        f"<a href='{html.escape(Path(res.report).name) if res.report else ''}'>its report</a></li>"
        for k, (d, res) in enumerate(zip(dampers, results), 1)
    )
    sections = [("Variants", f"<ul>{links}</ul>" + table(rows, cols))]
    if figures:
        from .plot import interactive as ia

    if "variants_peak_curve" in figures:
        sections.append(("Peak force vs peak velocity", ia.embed(ia.variants_peak_curve(results))))
    sweeps = [(f"v{i + 1} {res.damper_name}", fr) for i, res in enumerate(results) for fr in res.frequency_response]
    if "variants_frequency_response" in figures:
        fig = ia.frequency_response(sweeps, title="design variants: dynamic stiffness and loss angle")
        sections.append(("Dynamic stiffness and loss angle", ia.embed(fig)))
    for k, (d, res) in enumerate(zip(dampers, results), 1):
        sections.append((f"FVC of v{k} {d.name}", fvc_table(res.fvc)))
    for k, d in enumerate(dampers, 1):
        sections.append((f"Parameters of v{k} {d.name}", parameters(d.definition)))
    path = Path(path)
    path.write_text(page(f"damperlab dyno: {len(results)} design variants, program {results[0].program}", sections))
    return path


def simple_report(title, text_html, figures, path) -> Path:
    """A report with a paragraph and a list of figures."""
    sections = [("Summary", text_html)] + [(Path(f).stem, img(f)) for f in figures]
    path = Path(path)
    path.write_text(page(title, sections))
    return path


def sweep_report(res, figures: dict, path) -> Path:
    """The sweep report: what was varied, one row per design (its settings and program columns), the F-v families."""
    keys = list(res.keys)

    def cell(v):
        return f"{v:.6g}" if isinstance(v, float) else str(v)

    cols = [("design", lambda r: str(r["design"]))] + [(k, lambda r, k=k: cell(r[k])) for k in keys]
    cols += [
        ("F reb max (N)", lambda r: f"{r['program.peak_force_rebound_N']:.0f}"),
        ("F comp min (N)", lambda r: f"{r['program.peak_force_compression_N']:.0f}"),
        ("dissipated (J)", lambda r: f"{r['program.dissipated_J']:.1f}"),
        ("p min (bar)", lambda r: f"{r['program.min_pressure_bar']:.2f}"),
        ("cavitation", lambda r: "yes" if r["program.cavitation"] else "no"),
    ]
    table_name = Path(res.table).name if res.table else ""
    intro = (
        f"<p>Damper <b>{html.escape(res.damper_name)}</b> from <code>{html.escape(file_name(res.damper_file))}</code>: "
        f"{len(res.rows)} designs ({html.escape(res.method)}) of "
        + ", ".join(f"<code>{html.escape(k)}</code>" for k in keys)
        + f", each through the dyno program <b>{html.escape(res.program)}</b>, on {html.escape(res.scheduler)} "
        f"in {res.wall_time_s:.1f} s. The full table, every run's figures of merit, is "
        f"<code>{html.escape(table_name)}</code> ({html.escape(str(res.table_format))}); the peak forces and the "
        "dissipated energy below combine all runs of the program (largest, most negative, sum).</p>"
    )
    sections = [("Designs", intro + table(res.rows, cols))]
    if "fv_families" in figures:
        from .plot import interactive as ia

        designs = [
            (
                f"design {i}: " + ", ".join(f"{k}={cell(v)}" for k, v in st.items()),
                sm["fvc"]["velocity_mm_s"],
                sm["fvc"]["force_N"],
                sm["fvc"]["gas_force_N"],
            )
            for i, (st, sm) in enumerate(zip(res.settings, res.summaries))
        ]
        fig = ia.fv_families(designs, title=f"{res.damper_name}: F-v of {len(designs)} designs")
        sections.append(
            (
                "F-v families",
                "<p>Each design's force-velocity table by the peak-velocity method (gas force included), "
                f"coloured by design index (viridis; <code>{html.escape(Path(figures['fv_families']).name)}</code> "
                "is the same figure as a picture).</p>" + ia.embed(fig),
            )
        )
    if res.definition is not None:
        sections.append(
            (
                "Parameters of the base design",
                "<p>Every design is this definition with its row's settings.</p>" + parameters(res.definition),
            )
        )
    path = Path(path)
    path.write_text(page(f"damperlab sweep: {res.damper_name}, {len(res.rows)} designs", sections))
    return path
