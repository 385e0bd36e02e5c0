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
    parts = [f"<!doctype html><html><head><meta charset='utf-8'><title>{html.escape(title)}</title>"
             f"<style>{_CSS}</style></head><body><h1>{html.escape(title)}</h1>"]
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
    intro = (f"<p>Damper <b>{html.escape(damper.name)}</b> from <code>{html.escape(damper.file)}</code>. "
             f"{len(rows)} runs in {res.wall_time_s:.2f} s of wall time. Gas force at rest at mid-stroke "
             f"{damper.gas_force(0.0):.1f} N. The FVC is built from the model's own mid-position runs by the "
             "peak-velocity method; its error against the model (RMSE, normalised radial SD) shows what a "
             "force-velocity table misses: hysteresis at high frequency and the position dependence.</p>")
    sections = [("Summary", intro + table(rows, cols))]
    if "peak_curve" in figures:
        sections.append(("Peak force vs peak velocity", img(figures["peak_curve"])))
    for r in res.runs:
        if r.name in figures:
            sections.append((r.name, img(figures[r.name])))
    path = Path(path)
    path.write_text(page(f"damperlab dyno report: {damper.name}", sections))
    return path


def simple_report(title, text_html, figures, path) -> Path:
    """A report with a paragraph and a list of figures."""
    sections = [("Summary", text_html)] + [(Path(f).stem, img(f)) for f in figures]
    path = Path(path)
    path.write_text(page(title, sections))
    return path
