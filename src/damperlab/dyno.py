"""The virtual dyno: test programs, per-run figures of merit, the dyno report.

The thesis's sine program (table 1) is data below.  Each run starts with the
damper at rest at the run's mean position, runs ``settle_cycles`` to reach the
periodic state and records ``cycles`` more.
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import metrics, outputs, signals
from .fvc import FVC
from .io.measured import write_run_csv
from .progress import bar as progress_bar

# Thesis table 1: (run, amplitude mm, frequency Hz, position)
TABLE1 = [
    (1, 2, 30, "mid"), (2, 4, 30, "mid"), (3, 8, 30, "mid"), (4, 8, 15, "mid"),
    (5, 8, 5, "mid"), (6, 15, 1, "mid"), (7, 15, 6, "mid"), (8, 15, 10, "mid"),
    (9, 15, 17, "mid"), (10, 45, 0.5, "mid"), (11, 45, 3, "mid"), (12, 45, 6, "mid"),
    (13, 15, 6, "high"), (14, 15, 6, "low"), (15, 30, 6, "high"), (16, 30, 6, "low"),
]
PROGRAMS = {"table1": TABLE1}


@dataclass
class RunSpec:
    """One sine run: amplitude (mm), frequency (Hz), position ``mid|high|low``."""

    number: int
    amplitude_mm: float
    frequency_hz: float
    position: str = "mid"
    offset_override_mm: float | None = None

    @property
    def name(self) -> str:
        pos = "" if self.position == "mid" else f"_{self.position}"
        return f"run{self.number:02d}_{self.amplitude_mm:g}mm@{self.frequency_hz:g}Hz{pos}"

    def offset_mm(self, stroke_mm: float, margin_mm: float) -> float:
        """Mean position: 0 at mid; high/low sit ``margin_mm`` short of the end stop."""
        if self.offset_override_mm is not None:
            if abs(self.offset_override_mm) + self.amplitude_mm > stroke_mm / 2:
                raise ValueError(f"offset {self.offset_override_mm} mm with amplitude {self.amplitude_mm} mm "
                                 f"leaves the stroke (+-{stroke_mm / 2} mm)")
            return float(self.offset_override_mm)
        if self.position == "mid":
            return 0.0
        room = stroke_mm / 2 - self.amplitude_mm - margin_mm
        if room < 0:
            raise ValueError(f"{self.name}: amplitude {self.amplitude_mm} mm does not fit the stroke "
                             f"{stroke_mm} mm with a {margin_mm} mm margin")
        return room if self.position == "high" else -room


def program(name="table1") -> list[RunSpec]:
    """The runs of a named test program (``table1``: thesis table 1, 16 runs)."""
    if name not in PROGRAMS:
        raise ValueError(f"unknown program {name!r}; available: {sorted(PROGRAMS)}")
    return [RunSpec(*r) for r in PROGRAMS[name]]


@dataclass
class RunResult:
    """A simulated run: its spec, the recorded cycles and its figures of merit."""

    spec: RunSpec
    offset_mm: float
    result: object                # model.Result of the whole run
    rec: slice                    # recorded samples
    summary: dict = field(default_factory=dict)

    @property
    def t(self):
        return self.result.t[self.rec]

    @property
    def x(self):
        return self.result.x[self.rec]

    @property
    def v(self):
        return self.result.v[self.rec]

    @property
    def F(self):
        return self.result.F[self.rec]

    @property
    def name(self):
        return self.spec.name


MIN_SAMPLES_PER_CYCLE = 20    # fewer cannot resolve the peak or the loop area of a sine
MAX_PEAK_VELOCITY_M_S = 10.0  # beyond any dyno, and beyond the valve data


def check_run_options(spec, settle_cycles, cycles, samples_per_cycle):
    """Refuse run options without physical meaning (ValueError naming the option).

    ``cycles >= 1`` (a figure of merit needs a recorded cycle), ``settle_cycles >= 0``,
    ``samples_per_cycle >= 20``, amplitude and frequency finite and > 0, and a
    peak velocity ``2 pi f A <= 10 m/s``.
    """
    for name, v, lo in (("cycles", cycles, 1), ("settle_cycles", settle_cycles, 0),
                        ("samples_per_cycle", samples_per_cycle, MIN_SAMPLES_PER_CYCLE)):
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < lo:
            raise ValueError(f"{name} must be an integer >= {lo}, got {v!r}")
    for name, v in (("amplitude_mm", spec.amplitude_mm), ("frequency_hz", spec.frequency_hz)):
        if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
            raise ValueError(f"{spec.name}: {name} must be a finite number > 0, got {v!r}")
    v_pk = 2 * math.pi * spec.frequency_hz * spec.amplitude_mm * 1e-3
    if v_pk > MAX_PEAK_VELOCITY_M_S:
        raise ValueError(f"{spec.name}: peak velocity 2 pi f A = {v_pk:.3g} m/s is above "
                         f"{MAX_PEAK_VELOCITY_M_S:g} m/s")


def run_sine(damper, spec: RunSpec, settle_cycles=3, cycles=5, samples_per_cycle=200,
             margin_mm=5.0, rtol=None, atol_bar=None) -> RunResult:
    """Simulate one sine run and compute its figures of merit.

    Parameters
    ----------
    damper : damperlab.Damper
    spec : RunSpec
    settle_cycles, cycles : int
        Cycles run before recording, and recorded cycles.
    samples_per_cycle : int
        Output samples per period (the integrator lands on each).
    margin_mm : float
        Distance kept from the end stop for the ``high``/``low`` positions.

    Returns
    -------
    RunResult
        ``summary`` has ``peak_force_rebound_N``, ``peak_force_compression_N``,
        ``peak_velocity_m_s``, ``gas_force_N`` (at rest at the mean position),
        ``min_pressure_bar``, ``cavitation``, ``oil_mass_drift_rel``,
        ``loop_work_J`` (the loop integral of F dx over the recorded cycles),
        ``dissipated_J``, ``energy_balance_rel_error`` and ``wall_time_s``.
    """
    check_run_options(spec, settle_cycles, cycles, samples_per_cycle)
    stroke = damper.definition.data["geometry"]["stroke_mm"]
    off = spec.offset_mm(stroke, margin_mm)
    total = settle_cycles + cycles
    sig = signals.sine(spec.amplitude_mm, spec.frequency_hz, total, offset_mm=off,
                       samples_per_cycle=samples_per_cycle, name=spec.name)
    t0 = time.perf_counter()
    res = damper.simulate(sig.t, sig.x, sig.v, rtol=rtol, atol_bar=atol_bar, name=spec.name)
    wall = time.perf_counter() - t0
    k0 = settle_cycles * samples_per_cycle
    rec = slice(k0, None)
    run = RunResult(spec, off, res, rec)
    W = metrics.loop_area(run.x, run.F, close=False)
    E = float(res.E_diss[-1] - res.E_diss[k0])
    run.summary = {
        "name": spec.name,
        "amplitude_mm": spec.amplitude_mm,
        "frequency_hz": spec.frequency_hz,
        "offset_mm": off,
        "position": spec.position,
        "peak_force_rebound_N": float(run.F.max()),
        "peak_force_compression_N": float(run.F.min()),
        "peak_velocity_m_s": float(np.abs(run.v).max()),
        "gas_force_N": float(damper.gas_force(off * 1e-3)),
        "min_pressure_bar": float(res.p_min / 1e5),
        "cavitation": bool(res.cavitation.any()),
        "oil_mass_drift_rel": res.oil_mass_drift_rel,
        "loop_work_J": float(W),
        "dissipated_J": E,
        "energy_balance_rel_error": float((W - E) / E) if E > 0 else float("nan"),
        "steps": int(res.stats["n_steps"]),
        "wall_time_s": wall,
        "simulated_s": float(sig.t[-1]),
    }
    return run


@dataclass
class DynoResult:
    """All runs of a program, the FVC built from them, and where files went."""

    damper_name: str
    runs: list
    fvc: FVC
    out_dir: Path | None = None
    report: Path | None = None
    wall_time_s: float = 0.0

    def summary(self) -> dict:
        return {
            "damper": self.damper_name,
            "runs": [r.summary for r in self.runs],
            "report": str(self.report) if self.report else None,
            "wall_time_s": self.wall_time_s,
        }


def fvc_from_runs(runs, gas_force_N: float) -> FVC:
    """FVC by the peak-velocity method from the recorded cycles of mid-position runs."""
    mids = [r for r in runs if r.spec.position == "mid"]
    fv = FVC.from_peak_velocity([{"name": r.name, "t": r.t, "x": r.x, "v": r.v, "F": r.F,
                                  "gas_force_N": r.summary.get("gas_force_N", gas_force_N)} for r in mids],
                                gas_force_N=gas_force_N)
    fv.meta["gas_force_source"] = "model gas_force() at each run's mean position (dyno summary gas_force_N)"
    return fv


def run(damper, program_name="table1", out_dir=None, settle_cycles=3, cycles=5,
        samples_per_cycle=200, margin_mm=5.0, plots=True, progress=True, rtol=None,
        atol_bar=None, force=False) -> DynoResult:
    """Run a test program on a damper; optionally write CSVs, loop plots and a report.

    Parameters
    ----------
    damper : damperlab.Damper
    program_name : str
        ``"table1"``: the thesis's 16 sine runs.
    out_dir : str or Path, optional
        Where to write ``<run>.csv``, loop PNGs, ``summary.json`` and ``report.html``.
    settle_cycles, cycles, samples_per_cycle, margin_mm
        See :func:`run_sine`.
    plots : bool
        Draw the figures (only with ``out_dir``).
    progress : bool
        A progress bar of the runs (count, ETA) on stderr when it is a terminal.
    force : bool
        Write into an ``out_dir`` that holds files damperlab did not write
        (they are kept; see :mod:`damperlab.outputs`).

    Returns
    -------
    DynoResult

    Examples
    --------
    >>> from damperlab import Damper, dyno
    >>> res = dyno.run(Damper.load("damper_a"), progress=False)
    >>> len(res.runs)
    16
    """
    specs = program(program_name)
    if out_dir is not None:
        outputs.check_folder(out_dir, "dyno", force)  # refuse before the runs, not after
    damper.compile()  # shim stacks are solved once, before the runs are timed
    t0 = time.perf_counter()
    runs = []
    with progress_bar(len(specs), "dyno", unit="run", enabled=progress) as bar:
        for spec in specs:
            bar.set_postfix_str(spec.name)
            runs.append(run_sine(damper, spec, settle_cycles, cycles, samples_per_cycle, margin_mm,
                                 rtol=rtol, atol_bar=atol_bar))
            bar.update(1)
    fvc = fvc_from_runs(runs, damper.gas_force(0.0))
    for r in runs:
        F_fvc = fvc.force(r.v)
        r.summary["fvc_vs_model"] = metrics.compare(r.x, F_fvc, r.x, r.F)
    res = DynoResult(damper.name, runs, fvc, wall_time_s=time.perf_counter() - t0)
    if out_dir is not None:
        write(res, damper, Path(out_dir), plots=plots, force=force)
    return res


def write(res: DynoResult, damper, out: Path, plots=True, force=False):
    """Write run CSVs, figures, ``summary.json``, ``fvc.csv`` and ``report.html``.

    The files are staged and moved in together (:class:`damperlab.outputs.OutputFolder`):
    a previous dyno run in ``out`` is replaced whole, its stale files removed.
    """
    out = Path(out)
    with outputs.OutputFolder(out, "dyno", force=force) as of:
        _write_staged(res, damper, out, of.stage, plots)
    return res


def _write_staged(res, damper, out: Path, stage: Path, plots):
    for r in res.runs:
        csv = stage / f"{r.name}.csv"
        rr = r.result
        k = r.rec
        write_run_csv(csv, r.t, r.x, r.v, r.F, extra={
            **rr.pressure_columns(k), "gas_volume_cm3": rr.V_gas[k] * 1e6,
            **{f"lift_{n}_mm": a[k] * 1e3 for n, a in rr.lift.items()},
        })
        r.summary["csv"] = str(out / csv.name)
    res.fvc.to_csv(stage / "fvc.csv")
    figures = {}
    if plots:
        from .report.plot import loops
        figures = loops.dyno_figures(res, stage)
    from . import report
    res.out_dir = out
    report.dyno_report(res, damper, figures, stage / "report.html")
    res.report = out / "report.html"
    (stage / "summary.json").write_text(json.dumps(res.summary(), indent=2))
