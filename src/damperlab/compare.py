# SPDX-License-Identifier: Apache-2.0
"""Drive a model with a measured run and compare it, with the FVC baseline.

The measured displacement is centred on the model's mid-stroke (the sensor's
zero is arbitrary): ``x_model = x_meas - x_mid``, with ``x_mid`` the middle of
the measured stroke.  The model starts at rest; one whole measured cycle is
run first as a pre-roll (time-shifted copy), so the compared record starts in
the periodic state.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from . import metrics, outputs
from .fvc import FVC
from .io.measured import Measurement, cycle_bounds, parse_columns, read_measurement


def model_input(meas: Measurement, centre: bool = True):
    """Model extension (m) for a measurement: its displacement smoothed by the velocity's
    own filter (``meas.x_drive``, so that x and v are one consistent pair), centred on
    mid-stroke when ``centre``."""
    return meas.x_drive - _x_mid(meas, centre)


def _x_mid(meas: Measurement, centre: bool) -> float:
    return meas.meta.get("x_mid_m", 0.5 * (meas.x.max() + meas.x.min())) if centre else 0.0


def measured_cycles(meas: Measurement, centre: bool = True):
    """Cycle bounds of a measurement (:func:`damperlab.io.measured.cycle_bounds`) on its
    displacement as measured, centred like :func:`model_input`: the crossings the reader
    trimmed the record to, which the smoothed drive can miss by a sample at the ends."""
    return cycle_bounds(meas.x - _x_mid(meas, centre))


def preroll(t, x, v, cyc):
    r"""Prepend the first whole cycle, shifted back by one period, its end blended into the record.

    A cycle's bounds are whole samples, so the sample after the copy's last one (the first
    of the second cycle, ``i1``) and the record's first (``i0``) sit at different
    fractions of a sample from the crossing: joined as they are, the input's step into the
    record is off by up to one sample's travel (on a 5 in/s record at 300 Hz, a step of
    0.80 mm where the record moves 0.42 mm a sample), and the model's first recorded force
    jumps with it.  The copy is therefore shifted by the difference, spread smoothly over
    the cycle:

    .. math::

        x_{pre}(s) = x(s) + \Delta x\,S(s), \qquad
        v_{pre}(s) = v(s) + \Delta v\,S(s) + \Delta x\,S'(s) / T,

    with :math:`\Delta x = x_{i_0} - x_{i_1}`, :math:`\Delta v = v_{i_0} - v_{i_1}`,
    :math:`S(s) = 3 s^2 - 2 s^3` over the copy's phase :math:`s = (t - t_{i_0}) / T \in
    [0, 1)` and :math:`T = t_{i_1} - t_{i_0}`.  The copy starts where the record starts
    (:math:`S(0) = 0`) and reaches it one period later with the record's own step
    (:math:`S(1) = 1`, :math:`S'(0) = S'(1) = 0`, so the velocity is continuous too).

    Parameters
    ----------
    t, x, v : ndarray
        The record (it starts on the crossing ``cyc[0] == 0``).
    cyc : ndarray of int
        Cycle bounds (:func:`damperlab.io.measured.cycle_bounds`).

    Returns
    -------
    t, x, v : ndarray
        With the pre-roll first.
    n_pre : int
        Number of pre-roll samples.
    """
    i0, i1 = int(cyc[0]), int(cyc[1])
    T = t[i1] - t[i0]
    pre = slice(i0, i1)
    s = (t[pre] - t[i0]) / T
    S, dS = s * s * (3.0 - 2.0 * s), 6.0 * s * (1.0 - s)
    dx, dv = x[i0] - x[i1], v[i0] - v[i1]
    return (
        np.concatenate([t[pre] - T, t[i0:]]),
        np.concatenate([x[pre] + dx * S, x[i0:]]),
        np.concatenate([v[pre] + dv * S + dx * dS / T, v[i0:]]),
        i1 - i0,
    )


def drive(damper, meas: Measurement, with_preroll=True, rtol=None, atol_bar=None, temperature=False):
    """Simulate ``damper`` with the measured displacement and velocity.

    Parameters
    ----------
    damper : damperlab.Damper
    meas : Measurement
    with_preroll : bool
        Run the first whole cycle once before the record (:func:`preroll`); its
        temperature samples are repeated with it.
    temperature : bool
        Pass the run's temperature column as ``temperature_K`` (the damper must
        follow it: ``thermal.mode = "measured"``, see :func:`temperature_drive`).

    Returns
    -------
    F : ndarray
        Model force at the measured samples (N).
    result : damperlab.Result
        The full run, pre-roll included.
    """
    t, x, v = meas.t, model_input(meas), meas.v
    T = np.asarray(meas.temperature, float) if temperature and meas.temperature is not None else None
    n0 = 0
    if with_preroll:
        cyc = measured_cycles(meas)
        if len(cyc) >= 2 and cyc[0] == 0:
            t, x, v, n0 = preroll(t, x, v, cyc)
            if T is not None:
                T = np.concatenate([T[:n0], T])
    kw = {"temperature_K": T} if T is not None else {}
    res = damper.simulate(t, x, v, rtol=rtol, atol_bar=atol_bar, name=Path(meas.file).stem, **kw)
    return res.F[n0:], res


def temperature_drive(damper, meas: Measurement, use=True):
    """The damper that a measured run drives, and what sets its oil temperature.

    Where the run has a temperature column (the damper body's, read as the oil's) and
    ``use`` holds, the oil temperature follows it: ``thermal.mode = "measured"``
    (through ``thermal.lag_s``), unless the definition or its overrides chose another
    mode.  This is what ``calibrate`` and ``validate`` do with each run, so a fitted
    definition is compared as it was fitted.

    Raises
    ------
    damperlab.errors.MeasurementError
        When the column is followed and a sample is outside the oil model's range
        (:meth:`Measurement.check_temperature`: file, row, column).

    Returns
    -------
    damper : damperlab.Damper
        ``damper``, with ``thermal.mode = "measured"`` where that was chosen.
    follow : bool
        Whether the run's temperature drives the model (pass it to :func:`drive`).
    text : str
        What set the oil temperature, for a report.
    """
    mode = damper.definition.data["thermal"]["mode"]
    fixed = f"the definition's ({damper.definition.data['oil']['temperature_degC']:g} degC)"
    if meas.temperature is None:
        return damper, False, f"{fixed}: the run has no temperature column"
    span = f"{meas.temperature.min() - 273.15:.1f} to {meas.temperature.max() - 273.15:.1f} degC"
    if not use:
        return damper, False, f"{fixed}; the run's temperature column ({span}) not used"
    if mode not in ("", "measured"):
        return damper, False, f"thermal.mode = {mode!r} (the run's temperature column, {span}, not used)"
    from . import _core

    meas.check_temperature(*_core.T_RANGE_K)
    if mode == "":
        damper = damper.with_overrides({"thermal.mode": "measured"})
    lag = damper.definition.data["thermal"]["lag_s"]
    return damper, True, f"the run's temperature column, {span} (thermal.mode = measured, lag {lag:g} s)"


def compare(
    file,
    measured,
    overrides=None,
    fvc_path=None,
    out_dir=None,
    columns=None,
    curves=None,
    setting=None,
    force=False,
    measured_temperature=True,
):
    """Metrics of the physical model (and an FVC) against a measured run.

    Parameters
    ----------
    file : str or Path
        Damper definition (or built-in name).
    measured : str or Path
        Measured run CSV.
    overrides : list of str, optional
        ``KEY=VALUE`` definition overrides.
    fvc_path : str, optional
        FVC CSV.  It gets the definition's static gas force added, so both
        models know the same gas pressure.
    out_dir : str, optional
        Folder for overlay plots (force-displacement, force-velocity, time) and
        ``compare.json``, written through :class:`damperlab.outputs.OutputFolder`
        (a folder with files damperlab did not write is refused before the run).
    columns : str or dict, optional
        Column mapping for the measured file.
    curves, setting : str, optional
        External force-velocity curves (:meth:`damperlab.fvc.FVC.from_curves`)
        compared as the FVC instead of ``fvc_path``.
    force : bool
        Write into ``out_dir`` even when it holds files damperlab did not write
        (they are kept).
    measured_temperature : bool
        Where the run has a temperature column, the oil temperature follows it
        (default, as in ``calibrate``; :func:`temperature_drive`).  ``False``
        keeps the definition's temperature.

    Returns
    -------
    dict
        ``{"physical": {"mae_N", "rmse_N", "radial_sd"}, "fvc": {...} or None, ...}``;
        ``temperature`` says what set the oil temperature;
        with an FVC also ``fvc_gas_force_N`` (the gas force added to the
        table: the definition's ``gas_force()`` at this run's preload),
        ``fvc_gas_force_source``, and ``fvc_table_gas_force_removed`` (what the
        table's header says was removed when it was built).  Metrics skip the
        measured samples marked invalid (saturation; ``n_excluded_samples``).
    """
    from .model import Damper

    if out_dir:
        outputs.check_folder(out_dir, "compare", force)  # refuse before the run, not after
    d = Damper.load(file, overrides)
    cols = parse_columns(columns) if isinstance(columns, str) else columns
    m = read_measurement(measured, columns=cols)
    dm, follow, temp_text = temperature_drive(d, m, measured_temperature)
    F, _ = drive(dm, m, temperature=follow)
    x = model_input(m)
    ok = m.valid
    out = {
        "damper": d.name,
        "measured": str(measured),
        "temperature": temp_text,
        "physical": metrics.compare(x[ok], F[ok], x[ok], m.F[ok]),
        "fvc": None,
        "n_excluded_samples": int(np.count_nonzero(~ok)),
        "warnings": list(m.warnings),
    }
    F_fvc, fv = None, None
    if fvc_path or curves:
        fv = FVC.from_curves(curves, setting) if curves else FVC.from_csv(fvc_path)
        gas = d.gas_force(0.0)
        removed = fv.meta.get("gas_force_removed") if not curves else ["none (imported curves)"]
        src = fv.meta.get("gas_force_source")
        fv = FVC(fv.velocity_mm_s, fv.force_N, gas_force_N=gas)
        F_fvc = fv.force(m.v)
        out["fvc"] = metrics.compare(x[ok], F_fvc[ok], x[ok], m.F[ok])
        out["fvc_gas_force_N"] = gas
        out["fvc_gas_force_source"] = f"model gas_force() of {d.name} at this run's preload (rest, mid-stroke)"
        out["fvc_table_gas_force_removed"] = removed if removed else "not stated (table from an older build)"
        out["fvc_table_gas_force_source"] = src
        if out["fvc"]["radial_sd"] > 0:
            out["radial_sd_ratio_physical_to_fvc"] = out["physical"]["radial_sd"] / out["fvc"]["radial_sd"]
    if out_dir:
        from .report.plot import loops

        o = Path(out_dir)
        overlays = [("measured", x, m.F, m.v, "k-")]
        if F_fvc is not None:
            overlays.append(("FVC + gas", x, F_fvc, m.v, "C3--"))
        series = [("measured", m.F, "k-"), ("model", F, "C0-")]
        if F_fvc is not None:
            series.append(("FVC + gas", F_fvc, "C3--"))
        title = f"{d.name} vs {Path(measured).name}"
        with outputs.OutputFolder(o, "compare", force=force) as of:
            loops.loop_pair(x, F, m.v, of.stage / "loops.png", title=title, overlays=overlays)
            loops.time_overlay(m.t, series, of.stage / "time.png", title=title)
            text = json.dumps({k: v for k, v in out.items() if k != "warnings"}, indent=2)
            (of.stage / "compare.json").write_text(text)
            write_report(out, d, m, x, F, fv, overlays, series, of.stage)
        out["figures"] = [str(o / "loops.png"), str(o / "time.png")]
        out["report"] = str(o / "report.html")
    return out


def write_report(out: dict, damper, meas: Measurement, x, F, fvc, overlays, series, o: Path) -> Path:
    """``report.html``: the metrics, interactive loops and time overlay (measured, model, FVC),
    the FVC table (when one was compared) and the damper's parameters.

    ``overlays`` and ``series`` are the curves of the PNG figures (:func:`compare`), drawn
    here again as interactive figures."""
    import html

    from . import report as rep
    from .report.plot import interactive as ia

    name = rep.file_name(meas.file)
    rows = [(k, out[k]) for k in ("physical", "fvc") if out.get(k)]
    tab = rep.table(
        rows,
        [
            ("model", lambda r: {"physical": "physical model", "fvc": "FVC + gas"}[r[0]]),
            ("MAE (N)", lambda r: f"{r[1]['mae_N']:.1f}"),
            ("RMSE (N)", lambda r: f"{r[1]['rmse_N']:.1f}"),
            ("radial SD", lambda r: f"{r[1]['radial_sd']:.4f}"),
        ],
    )
    intro = (
        f"<p>Damper <b>{html.escape(damper.name)}</b> (<code>{html.escape(rep.file_name(damper.file))}</code>) "
        f"driven with the measured displacement of <code>{html.escape(name)}</code>, centred on mid-stroke, "
        f"after one measured cycle of pre-roll. Oil temperature: {html.escape(out['temperature'])}. "
        f"{out['n_excluded_samples']} measured samples marked invalid are left out of the metrics.</p>"
    )
    sections = [
        ("Summary", intro + tab),
        ("Loops", ia.embed(ia.loop_pair(x, F, meas.v, title=f"{damper.name} vs {name}", overlays=overlays))),
        ("Force against time", ia.embed(ia.time_overlay(meas.t, series, title=f"{damper.name} vs {name}"))),
    ]
    if fvc is not None:
        sections.append(("Force-velocity table (FVC)", rep.fvc_table(fvc)))
    sections.append((f"Parameters of {damper.name}", rep.parameters(damper.definition)))
    path = o / "report.html"
    path.write_text(rep.page(f"damperlab compare: {damper.name} vs {name}", sections))
    return path


def road(file, input_path, overrides=None, out_dir=None, columns=None, cutoff_hz=30.0, force=False):
    """Drive the model with a measured displacement (CSV or MAT) and write the result.

    Velocity and acceleration come from the zero-phase Savitzky-Golay filter of
    :func:`damperlab.signals.from_displacement` with the given cut-off.
    ``road.csv`` and ``force.png`` go into ``out_dir`` through
    :class:`damperlab.outputs.OutputFolder`; a folder with files damperlab did
    not write is refused before the run unless ``force`` (they are kept).
    """
    from .io.measured import read_displacement, write_run_csv
    from .model import Damper

    outputs.check_folder(out_dir, "road", force)  # refuse before the run, not after
    d = Damper.load(file, overrides)
    sig = read_displacement(
        input_path, columns=parse_columns(columns) if isinstance(columns, str) else columns, cutoff_hz=cutoff_hz
    )
    res = d.simulate_signal(sig)
    o = Path(out_dir)
    from .report.plot import loops

    with outputs.OutputFolder(o, "road", force=force) as of:
        write_run_csv(of.stage / "road.csv", res.t, res.x, res.v, res.F, extra=res.pressure_columns())
        loops.time_overlay(res.t, [("model", res.F, "C0-")], of.stage / "force.png", title=f"{d.name}: road input")
    return {
        "damper": d.name,
        "input": str(input_path),
        "csv": str(o / "road.csv"),
        "peak_force_rebound_N": float(res.F.max()),
        "peak_force_compression_N": float(res.F.min()),
        "rms_force_N": float(np.sqrt(np.mean(res.F**2))),
        "min_pressure_bar": res.p_min / 1e5,
        "cavitation": bool(res.cavitation.any()),
        "wall_time_s": res.stats["wall_time_s"],
        "simulated_s": float(res.t[-1] - res.t[0]),
    }
