# SPDX-License-Identifier: Apache-2.0
"""Self-contained HTML reports (figures embedded as base64 PNG)."""

from __future__ import annotations

import base64
import html
from pathlib import Path

_CSS = """body{font-family:system-ui,sans-serif;margin:2em;max-width:1100px}
table{border-collapse:collapse;font-size:13px}td,th{border:1px solid #ccc;padding:3px 7px;text-align:right}
th{background:#f0f0f0}td:first-child{text-align:left}img{max-width:100%}h2{margin-top:1.6em}"""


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


def page(title: str, sections: list[tuple[str, str]]) -> str:
    """A self-contained HTML page: a title and ``(heading, html)`` sections."""
    parts = [
        f"<!doctype html><html><head><meta charset='utf-8'><title>{html.escape(title)}</title>"
        f"<style>{_CSS}</style></head><body><h1>{html.escape(title)}</h1>"
    ]
    for h, content in sections:
        parts.append(f"<h2>{html.escape(h)}</h2>{content}")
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
        f"<p>Damper <b>{html.escape(damper.name)}</b> from <code>{html.escape(damper.file)}</code>. "
        f"{len(rows)} runs in {res.wall_time_s:.2f} s of wall time. Gas force at rest at mid-stroke "
        f"{damper.gas_force(0.0):.1f} N. The FVC is built from the model's own mid-position runs by the "
        "peak-velocity method; its error against the model (RMSE, normalised radial SD) shows what a "
        "force-velocity table misses: hysteresis at high frequency and the position dependence.</p>"
    )
    sections = [("Summary", intro + table(rows, cols))]
    if "peak_curve" in figures:
        sections.append(("Peak force vs peak velocity", img(figures["peak_curve"])))
    for fr in getattr(res, "frequency_response", []):
        sections.append((f"Frequency response, {fr['amplitude_mm']:g} mm", _fr_table(fr)))
    if "frequency_response" in figures:
        sections.append(("Dynamic stiffness and loss angle", img(figures["frequency_response"])))
    for r in res.runs:
        if r.name in figures:
            sections.append((r.name, img(figures[r.name])))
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
        f"<li>v{k} <b>{html.escape(d.name)}</b> (<code>{html.escape(d.file)}</code>): "
        f"<a href='{html.escape(Path(res.report).name) if res.report else ''}'>its report</a></li>"
        for k, (d, res) in enumerate(zip(dampers, results), 1)
    )
    sections = [("Variants", f"<ul>{links}</ul>" + table(rows, cols))]
    for key, head in (
        ("variants_peak_curve", "Peak force vs peak velocity"),
        ("variants_frequency_response", "Dynamic stiffness and loss angle"),
    ):
        if key in figures:
            sections.append((head, img(figures[key])))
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
        f"<p>Damper <b>{html.escape(res.damper_name)}</b> from <code>{html.escape(res.damper_file)}</code>: "
        f"{len(res.rows)} designs ({html.escape(res.method)}) of "
        + ", ".join(f"<code>{html.escape(k)}</code>" for k in keys)
        + f", each through the dyno program <b>{html.escape(res.program)}</b>, on {html.escape(res.scheduler)} "
        f"in {res.wall_time_s:.1f} s. The full table, every run's figures of merit, is "
        f"<code>{html.escape(table_name)}</code> ({html.escape(str(res.table_format))}); the peak forces and the "
        "dissipated energy below combine all runs of the program (largest, most negative, sum).</p>"
    )
    sections = [("Designs", intro + table(res.rows, cols))]
    if "fv_families" in figures:
        sections.append(
            (
                "F-v families",
                "<p>Each design's force-velocity table by the peak-velocity method (gas force included), "
                "coloured by design index.</p>" + img(figures["fv_families"]),
            )
        )
    path = Path(path)
    path.write_text(page(f"damperlab sweep: {res.damper_name}, {len(res.rows)} designs", sections))
    return path
