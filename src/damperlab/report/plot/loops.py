# SPDX-License-Identifier: Apache-2.0
"""Loop figures: force-displacement and force-velocity loops, peak-force curves.

Force-displacement is the view the thesis found clearest (ch. 5); force-velocity
loops show the hysteresis.  Drawing only: every number comes from the caller.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np


def save(fig, path):
    """Write ``fig`` to ``path`` (PNG, 110 dpi), close it and return the path."""
    path = Path(path)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def loop_pair(x, F, v, path, title="", overlays=()):
    """Force-displacement and force-velocity loops side by side.

    Parameters
    ----------
    x, F, v : array_like
        Extension (m), force (N), velocity (m/s) of the recorded cycles.
    path : path-like
        PNG to write.
    overlays : sequence of (label, x, F, v, style)
        Further curves (a measurement, an FVC) on the same axes.
    """
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 4))
    a1.plot(np.asarray(x) * 1e3, F, "C0", lw=1.4, label="model")
    a2.plot(v, F, "C0", lw=1.4, label="model")
    for label, xo, Fo, vo, style in overlays:
        a1.plot(np.asarray(xo) * 1e3, Fo, style, lw=1.1, label=label)
        a2.plot(vo, Fo, style, lw=1.1, label=label)
    a1.set_xlabel("displacement (mm, + extension)")
    a2.set_xlabel("velocity (m/s, + rebound)")
    for a in (a1, a2):
        a.set_ylabel("force (N, + tension)")
        a.grid(alpha=0.3)
        a.axhline(0, color="k", lw=0.5)
    a1.legend(fontsize=8)
    fig.suptitle(title)
    return save(fig, path)


def peak_curve(runs, fvc, path, title="peak force vs peak velocity"):
    """Peak force against peak velocity of every run, with the FVC table."""
    fig, ax = plt.subplots(figsize=(6, 4.5))
    for r in runs:
        s = r.summary
        mark = {"mid": "o", "high": "^", "low": "v"}[r.spec.position]
        ax.plot(
            [s["peak_velocity_m_s"], -s["peak_velocity_m_s"]],
            [s["peak_force_rebound_N"], s["peak_force_compression_N"]],
            mark,
            color=plt.cm.viridis(min(r.spec.frequency_hz / 30, 1)),
            ms=6,
        )
    vv = np.linspace(fvc.velocity_mm_s.min(), fvc.velocity_mm_s.max(), 200) * 1e-3
    ax.plot(vv, fvc.force(vv), "k-", lw=1, label="FVC (peak-velocity method) + gas")
    sm = plt.cm.ScalarMappable(cmap="viridis", norm=plt.Normalize(0, 30))
    fig.colorbar(sm, ax=ax, label="frequency (Hz)")
    ax.set_xlabel("peak velocity (m/s)")
    ax.set_ylabel("peak force (N)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(title)
    return save(fig, path)


def dyno_figures(res, out: Path, prefix: str = "") -> dict:
    """All dyno figures: one loop pair per run (model and its FVC), the peak curve and,
    for a program with a frequency-response sweep, its stiffness and loss-angle plot."""
    figs = {}
    for r in res.runs:
        Ff = res.fvc.force(r.v)
        figs[r.name] = loop_pair(
            r.x,
            r.F,
            r.v,
            out / f"{prefix}{r.name}.png",
            title=f"{res.damper_name}: {r.name}",
            overlays=[("FVC + gas", r.x, Ff, r.v, "C3--")],
        )
    figs["peak_curve"] = peak_curve(
        res.runs, res.fvc, out / f"{prefix}peak_curve.png", title=f"{res.damper_name}: peak force vs peak velocity"
    )
    if res.frequency_response:
        figs["frequency_response"] = frequency_response(
            [(res.damper_name, fr) for fr in res.frequency_response],
            out / f"{prefix}frequency_response.png",
            title=f"{res.damper_name}: dynamic stiffness and loss angle",
        )
    return figs


def frequency_response(sweeps, path, title="dynamic stiffness and loss angle"):
    """Dynamic stiffness |F|/|x| (log-log) and loss angle against frequency, model and FVC.

    ``sweeps`` is ``[(label, sweep), ...]`` with each sweep as
    :func:`damperlab.dyno.frequency_response` returns it.
    """
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 4))
    for i, (label, fr) in enumerate(sweeps):
        f = fr["frequency_hz"]
        tag = f"{label}, {fr['amplitude_mm']:g} mm"
        a1.loglog(f, fr["model"]["dynamic_stiffness_N_per_mm"], f"C{i}o-", lw=1.3, ms=4, label=f"model ({tag})")
        a1.loglog(f, fr["fvc"]["dynamic_stiffness_N_per_mm"], f"C{i}--", lw=1.1, label=f"FVC ({tag})")
        a2.semilogx(f, fr["model"]["loss_angle_deg"], f"C{i}o-", lw=1.3, ms=4, label=f"model ({tag})")
        a2.semilogx(f, fr["fvc"]["loss_angle_deg"], f"C{i}--", lw=1.1, label=f"FVC ({tag})")
    a1.set_ylabel("dynamic stiffness |F|/|x| (N/mm)")
    a2.set_ylabel("loss angle (deg; 90: a pure damper)")
    a2.set_ylim(0, 95)
    for a in (a1, a2):
        a.set_xlabel("frequency (Hz)")
        a.grid(alpha=0.3, which="both")
    a2.legend(fontsize=7)
    fig.suptitle(title)
    return save(fig, path)


def variant_figures(results, out: Path) -> dict:
    """Overlay of design variants: peak force against peak velocity with each FVC, and
    the frequency responses when the program has a sweep."""
    figs = {}
    fig, ax = plt.subplots(figsize=(7, 4.8))
    for i, res in enumerate(results):
        vp = [r.summary["peak_velocity_m_s"] for r in res.runs]
        ax.plot(vp, [r.summary["peak_force_rebound_N"] for r in res.runs], f"C{i}o", ms=4)
        ax.plot([-v for v in vp], [r.summary["peak_force_compression_N"] for r in res.runs], f"C{i}o", ms=4)
        vv = np.linspace(res.fvc.velocity_mm_s.min(), res.fvc.velocity_mm_s.max(), 200) * 1e-3
        ax.plot(vv, res.fvc.force(vv), f"C{i}-", lw=1, label=f"v{i + 1} {res.damper_name}: FVC + gas")
    ax.set_xlabel("peak velocity (m/s)")
    ax.set_ylabel("peak force (N)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title("design variants: peak force vs peak velocity")
    figs["variants_peak_curve"] = save(fig, out / "variants_peak_curve.png")
    sweeps = [(f"v{i + 1} {res.damper_name}", fr) for i, res in enumerate(results) for fr in res.frequency_response]
    if sweeps:
        figs["variants_frequency_response"] = frequency_response(
            sweeps, out / "variants_frequency_response.png", title="design variants: dynamic stiffness and loss angle"
        )
    return figs


def time_overlay(t, series, path, title=""):
    """Force against time for several models: ``series`` is ``[(label, F, style), ...]``."""
    fig, ax = plt.subplots(figsize=(10, 3.5))
    for label, F, style in series:
        ax.plot(t, F, style, lw=1.0, label=label)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("force (N)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(title)
    return save(fig, path)


def fv_families(curves, path, title="F-v families", label="design"):
    """One force-velocity curve per design, coloured by its index (viridis, with a colour bar).

    ``curves`` is ``[(velocity_mm_s, force_N, gas_force_N), ...]``, each design's
    FVC table points (without the gas force) and its gas force; the curve drawn
    is the rig force, table + gas, at the table's points.
    """
    from matplotlib.ticker import MaxNLocator

    fig, ax = plt.subplots(figsize=(7, 4.8))
    n = len(curves)
    cmap = plt.cm.viridis
    norm = plt.Normalize(0, max(n - 1, 1))
    for i, (v, F, gas) in enumerate(curves):
        ax.plot(np.asarray(v, float) * 1e-3, np.asarray(F, float) + gas, "-", color=cmap(norm(i)), lw=1.0, alpha=0.85)
    sm = plt.cm.ScalarMappable(cmap=cmap, norm=norm)
    cb = fig.colorbar(sm, ax=ax, label=label)
    cb.locator = MaxNLocator(integer=True)
    cb.update_ticks()
    ax.axhline(0, color="k", lw=0.5)
    ax.set_xlabel("peak velocity (m/s, + rebound)")
    ax.set_ylabel("peak force (N, + tension)")
    ax.grid(alpha=0.3)
    ax.set_title(title)
    return save(fig, path)
