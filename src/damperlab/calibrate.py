r"""Automatic calibration of definition values against measured dyno runs.

The thesis (table 2, section 4.2) tuned ten values by hand against sine dyno
runs: the valve area gains ``K1..K4``, the channel scalings
``ScaleAch1..ScaleAch4``, ``leakageGap`` and the oil level ``s_rel``.  This
module fits any subset of definition values (by dotted key path or thesis
alias) to one or more measured runs and says how well each is determined.

Method
------
**Model drive.**  Each run is driven by its measured displacement, centred on
mid-stroke (:func:`damperlab.compare.model_input`), and by the velocity of the
documented zero-phase filter (:func:`damperlab.io.measured.read_measurement`).
The first whole measured cycle, shifted back by one period, is run once
before the record (the pre-roll of :func:`damperlab.compare.drive`); then the
first ``settle_cycles`` whole cycles of the record are driven but not scored.

**Residuals.**  For run ``j`` with ``n_j`` scored samples and measured force
range :math:`R_j = \max F_{meas} - \min F_{meas}`,

.. math::

    e_{ij} = \frac{F_{model}(t_i - \tau) - F_{meas,i}}{R_j}
             \sqrt{\frac{\bar n}{n_j}},

so every run weighs the same whatever its force level and length
(:math:`\bar n` is the mean of the ``n_j``).  :math:`\tau` is a pure time
delay of the force channel against the displacement channel (thesis 5.2.3
and 6: the measurements lag the simulations; filters in the acquisition are
the likely cause), fitted as a nuisance parameter shared by all runs unless
``fit_delay=False``.  With ``radial_weight = w > 0`` the pointwise radial
deviations of the normalised force-displacement loop
(:func:`damperlab.metrics.radial_deviation`) are appended, times
:math:`\sqrt{w}\sqrt{\bar n / n_j}`, which weights the fit toward the loop shape.

**Loss.**  :func:`scipy.optimize.least_squares` (trust-region reflective,
bounded) minimises :math:`\sum_k \rho(e_k^2 / f_s^2) f_s^2` with the robust
``soft_l1`` loss :math:`\rho(z) = 2(\sqrt{1+z} - 1)` and
``f_scale`` :math:`f_s` = :data:`F_SCALE` = 0.02 (2 % of each run's force
range): residuals below that are treated as Gaussian, larger ones (spikes,
unmodelled transients) count linearly.

**Scaling.**  Every fitted value ``p`` (all are positive) is optimised as
:math:`u = \ln(p / p_0)`, so a step in ``u`` is a relative change and the
Jacobian-based interval of ``u`` is a relative interval of ``p``.  The
delay is fitted as ``u = tau / 1 ms``.  Bounds are :data:`FIT_BOUNDS`
(physically meaningful ranges), clipped to the schema's physical range.

**Multi-start.**  Start 0 is the nominal definition; further starts are a
seeded Latin hypercube in ``u`` over :math:`\ln p_0 \pm \ln 2` (clipped to the
bounds).  The best final cost wins.

**Parallel evaluation.**  Residual and Jacobian evaluations (one model run
per run and parameter point) are Dask tasks: a local cluster of processes
(``dask.distributed.LocalCluster``) by default, an existing scheduler by
address, or in-process evaluation with ``scheduler="serial"``.  The Jacobian
is by forward differences in ``u`` (step :data:`FD_STEP`); all its columns
are submitted at once.  The delay column needs no extra model run:
:math:`\partial F_{model}(t-\tau)/\partial\tau = -\dot F_{model}(t-\tau)`
from the cubic spline of the model output.

**Uncertainty.**  At the optimum, with ``J`` the Jacobian of the (non-robust)
residuals in ``u``, ``m`` residuals and ``n`` fitted values,

.. math::

    s^2 = \frac{\sum_k e_k^2}{m - n}, \qquad
    C_u = s^2 (J^T J)^{-1}, \qquad
    \rho_{ab} = \frac{C_{ab}}{\sqrt{C_{aa} C_{bb}}},

and the 95 % interval of ``p`` is :math:`p\,e^{\pm 1.96 \sqrt{C_{aa}}}`.
``(J^T J)^{-1}`` is the SVD pseudo-inverse; a direction the data do not see
(a singular value below ``1e-10`` of the largest) makes the interval
infinite.  The residuals of a time series are correlated (filter, model
error), so these intervals are lower bounds on the real uncertainty: read
them as "how well the data *could* separate this value", not as a coverage
guarantee.  A value is **flagged as not identifiable** when

- its 95 % relative half-width :math:`e^{1.96\sigma} - 1` exceeds
  :data:`REL_WIDTH_FLAG` (5 %), or
- its interval is wider than its fit range, or
- :math:`|\rho| >` :data:`CORR_FLAG` (0.95) with another fitted value (both
  are flagged: the data see only a combination), or
- it ends on a bound of its fit range.
"""

from __future__ import annotations

import json
import math
import os
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import metrics
from .definition import Definition, schema_entry
from .errors import DamperlabError
from .io.measured import Measurement, cycle_bounds, parse_columns, read_measurement
from .io.toml import toml_dumps

__all__ = ["DEFAULT_PARAMS", "FIT_BOUNDS", "F_SCALE", "REL_WIDTH_FLAG", "CORR_FLAG", "FD_STEP",
           "Run", "prepare_run", "calibrate", "synthetic_runs", "fit_bounds", "CalibrationResult", "write_definition"]

#: The thesis's ten calibration values (table 2), as aliases of :data:`damperlab.definition.ALIASES`.
DEFAULT_PARAMS = ("K1", "K2", "K3", "K4", "ScaleAch1", "ScaleAch2", "ScaleAch3", "ScaleAch4",
                  "leakageGap", "s_rel")

#: Fit ranges with their physical meaning (file units).  Other keys get the
#: schema range, narrowed to ``[p0/20, 20 p0]``.
FIT_BOUNDS = {
    # A_eff = K A: a gain of 0.05 ... 20 covers a discharge coefficient, port
    # and notch areas off by an order of magnitude either way; beyond that the
    # geometry in the file is wrong, not the gain.
    "area_gain": (0.05, 20.0),
    # 1/A^2 = 1/A_open^2 + 1/(S A_ch)^2: below 0.05 the channel would be a
    # pin-hole, above 20 it has no influence at all (A_open dominates).
    "channel_scale": (0.05, 20.0),
    # radial piston clearance: 1 um (a fitted band) ... 0.2 mm (no band).
    "leakage.gap_mm": (0.001, 0.2),
    # oil level: the gas may not be squeezed out (checked by the definition) and
    # the base valve must stay covered.
    "gas.oil_level_rel": (0.2, 0.9),
}
#: Robust loss scale, in units of each run's measured force range (see module docstring).
F_SCALE = 0.02
#: Flag a value whose 95 % relative half-width exceeds this.
REL_WIDTH_FLAG = 0.05
#: Flag two values whose correlation magnitude exceeds this.
CORR_FLAG = 0.95
#: Forward-difference step in ``u = ln(p/p0)`` (0.5 % relative change).
FD_STEP = 5e-3
#: Scale of the delay parameter, s (u = tau / DELAY_SCALE).
DELAY_SCALE = 1e-3
#: Default bound on |delay|, s.
MAX_DELAY_S = 0.03
#: Scale of the force-offset parameter, N (u = c / OFFSET_SCALE).
OFFSET_SCALE = 10.0
#: Default bound on |force offset|, N.
MAX_OFFSET_N = 200.0
Z95 = 1.959963984540054


# --------------------------------------------------------------------------
# Runs
# --------------------------------------------------------------------------

@dataclass
class Run:
    """One measured run, ready to drive the model.

    Attributes
    ----------
    name : str
    t, x, v : ndarray
        Drive: time (s), centred extension (m) and filtered velocity (m/s),
        pre-roll included (it comes first).
    F : ndarray
        Measured force at the scored samples (N).
    scored : slice
        Which samples of ``t`` are scored.
    overrides : dict
        Definition values that differ for this run (e.g. its gas preload).
    file : str
    meas : Measurement or None
    valid : ndarray of bool or None
        Per scored sample: False where the measured force is not trusted
        (load-cell saturation); such samples get zero weight in the fit and
        are left out of the metrics and the FVC.
    """

    name: str
    t: np.ndarray
    x: np.ndarray
    v: np.ndarray
    F: np.ndarray
    scored: slice
    overrides: dict = field(default_factory=dict)
    file: str = ""
    meas: Measurement | None = None
    valid: np.ndarray | None = None

    @property
    def ok(self):
        """Valid scored samples (all when no mask was given)."""
        return np.ones(len(self.F), bool) if self.valid is None else self.valid

    @property
    def t_scored(self):
        return self.t[self.scored]

    @property
    def x_scored(self):
        return self.x[self.scored]

    @property
    def v_scored(self):
        return self.v[self.scored]

    def __getstate__(self):  # workers need the drive only
        s = dict(self.__dict__)
        s["meas"] = None
        return s


def prepare_run(meas, settle_cycles=1, overrides=None, name=None, columns=None, sample_rate_hz=None,
                trim_s=None, cutoff_hz=30.0, centre=True) -> Run:
    """Turn a measurement (or a CSV path) into a :class:`Run`.

    Parameters
    ----------
    meas : Measurement, str or Path
        A measured run, or a CSV read with :func:`damperlab.io.measured.read_measurement`
        (``columns``, ``sample_rate_hz``, ``trim_s``, ``cutoff_hz`` are passed on).
    settle_cycles : int
        Whole cycles at the start of the record that drive the model but are
        not scored (after the one-period pre-roll).
    overrides : dict, optional
        Definition values for this run only (``{"gas.preload_bar_gauge": 10.34}``).
    centre : bool
        Centre the measured displacement on mid-stroke (a dyno's sensor zero is
        arbitrary).  ``False`` keeps it as measured from mid-stroke, which
        keeps the "high"/"low" positions of a program.

    Raises
    ------
    DamperlabError
        When the run has no whole cycle left to score after ``settle_cycles``.
    """
    if not isinstance(meas, Measurement):
        cols = parse_columns(columns) if isinstance(columns, str) else columns
        meas = read_measurement(meas, columns=cols, sample_rate_hz=sample_rate_hz, trim_s=trim_s,
                                cutoff_hz=cutoff_hz)
    from .compare import model_input, preroll

    settle_cycles = int(settle_cycles)
    if settle_cycles < 0:
        raise ValueError(f"settle_cycles must be >= 0, got {settle_cycles}")
    t, x, v, F = meas.t, model_input(meas, centre=centre), meas.v, meas.F
    cyc = cycle_bounds(x)
    n_whole = max(len(cyc) - 1, 0)
    label = name or Path(meas.file).stem
    if n_whole < settle_cycles + 1:
        raise DamperlabError(
            f"{meas.file}: run {label!r} has {n_whole} whole cycle(s) of displacement; "
            f"settle_cycles={settle_cycles} needs at least {settle_cycles + 1} (the settle cycles "
            f"plus one scored cycle). Record more cycles or lower settle_cycles.")
    # pre-roll: the first whole cycle shifted back one period (compare.preroll)
    i0 = int(cyc[0])
    tt, xx, vv, n_pre = preroll(t[i0:], x[i0:], v[i0:], cyc - i0)
    k0 = int(cyc[settle_cycles]) - i0
    scored = slice(n_pre + k0, len(tt))
    Fs = np.asarray(F[i0:], float)[k0:]
    ok = np.asarray(meas.valid[i0:], bool)[k0:]
    return Run(label, tt, xx, vv, Fs, scored, dict(overrides or {}), meas.file, meas, ok)


# --------------------------------------------------------------------------
# Parameters
# --------------------------------------------------------------------------

def fit_bounds(key: str, p0: float):
    """Fit range of a value (file units): :data:`FIT_BOUNDS` within the schema range."""
    path = Definition.resolve(key)
    ent = schema_entry(path)
    lo_s, hi_s = (ent[2], ent[3]) if ent else (None, None)
    leaf = path.split(".")[-1]
    if path in FIT_BOUNDS:
        lo, hi = FIT_BOUNDS[path]
    elif leaf in FIT_BOUNDS and path.startswith("valves."):
        lo, hi = FIT_BOUNDS[leaf]
    else:
        lo, hi = p0 / 20.0, p0 * 20.0
    if lo_s is not None:
        lo = max(lo, lo_s)
    if hi_s is not None:
        hi = min(hi, hi_s)
    if lo <= 0:
        lo = max(p0 * 1e-3, 1e-12)
    return float(lo), float(hi)


@dataclass
class _Space:
    names: list          # as given (aliases kept)
    paths: list          # resolved key paths
    p0: np.ndarray       # nominal values
    lo: np.ndarray
    hi: np.ndarray
    fit_delay: bool
    max_delay_s: float
    fit_offset: bool = False
    max_offset_N: float = MAX_OFFSET_N

    @property
    def n(self):
        return len(self.names) + int(self.fit_delay) + int(self.fit_offset)

    @property
    def i_delay(self):
        """Index of the delay in ``u`` (None when not fitted)."""
        return len(self.names) if self.fit_delay else None

    @property
    def i_offset(self):
        """Index of the force offset in ``u`` (None when not fitted)."""
        return len(self.names) + int(self.fit_delay) if self.fit_offset else None

    def bounds_u(self):
        lo = list(np.log(self.lo / self.p0))
        hi = list(np.log(self.hi / self.p0))
        if self.fit_delay:
            lo.append(-self.max_delay_s / DELAY_SCALE)
            hi.append(self.max_delay_s / DELAY_SCALE)
        if self.fit_offset:
            lo.append(-self.max_offset_N / OFFSET_SCALE)
            hi.append(self.max_offset_N / OFFSET_SCALE)
        return np.array(lo), np.array(hi)

    def values(self, u):
        """Fitted values ``p`` and the delay ``tau`` (s) at ``u``."""
        u = np.asarray(u, float)
        p = self.p0 * np.exp(u[:len(self.names)])
        tau = float(u[self.i_delay]) * DELAY_SCALE if self.fit_delay else 0.0
        return p, tau

    def offset(self, u):
        """The force-channel offset ``c`` (N) at ``u``; 0 when not fitted."""
        return float(np.asarray(u, float)[self.i_offset]) * OFFSET_SCALE if self.fit_offset else 0.0

    def overrides(self, u):
        p, _ = self.values(u)
        return {path: float(v) for path, v in zip(self.paths, p)}


# --------------------------------------------------------------------------
# Model evaluation (runs on Dask workers)
# --------------------------------------------------------------------------

_DAMPER_CACHE: dict = {}


def _base_damper(data, file):
    from .model import Damper

    key = (file, json.dumps(data, sort_keys=True, default=str))
    d = _DAMPER_CACHE.get(key)
    if d is None:
        defn = Definition.__new__(Definition)
        defn.data, defn.file, defn.text = data, file, ""
        d = Damper(defn)
        if len(_DAMPER_CACHE) > 16:
            _DAMPER_CACHE.clear()
        _DAMPER_CACHE[key] = d
    return d


def simulate_runs(data, file, overrides, runs, rtol=None, atol_bar=None):
    """Model force over the whole drive of each run (pre-roll included).

    A pure function of its arguments, so it can run on any Dask worker.

    Returns
    -------
    list of ndarray
        One force history per run; ``None`` where the simulation failed or a
        value left the definition's physical range (the residual then takes a
        large finite penalty).
    """
    base = _base_damper(data, file)
    out = []
    for r in runs:
        try:
            d = base.with_overrides({**overrides, **r.overrides})
            res = d.simulate(r.t, r.x, r.v, rtol=rtol, atol_bar=atol_bar, name=r.name)
            F = res.F
            out.append(F if np.all(np.isfinite(F)) else None)
        except (DamperlabError, ValueError, RuntimeError):
            out.append(None)
    return out


class _ModelCache:
    """Model runs by parameter point, so that the residual and the Jacobian share them.

    ``get(u_list)`` returns the model forces at each point, evaluating (all at once,
    through ``evaluate``) only the points it has not seen; the first ``npar`` entries
    of ``u`` identify a point (the nuisance values need no model run).  At most
    ``size`` points are kept: older ones are forgotten, never those of the call.
    """

    def __init__(self, evaluate, npar, size=64):
        self.evaluate, self.npar, self.size = evaluate, npar, size
        self.store = {}

    def get(self, u_list):
        keys = [tuple(np.round(np.asarray(u)[:self.npar], 14)) for u in u_list]
        found = {k: self.store[k] for k in keys if k in self.store}
        todo = {}
        for k, u in zip(keys, u_list):
            if k not in found:
                todo.setdefault(k, u)
        if todo:
            new = dict(zip(todo, self.evaluate(list(todo.values()))))
            if len(self.store) + len(new) > self.size:
                self.store.clear()
            self.store.update(new)
            found.update(new)
        return [found[k] for k in keys]


class _Evaluator:
    """Model evaluations, in-process or as Dask tasks; counts every model run."""

    def __init__(self, data, file, runs, rtol, atol_bar, scheduler=None, n_workers=None):
        self.data, self.file, self.runs = data, file, runs
        self.rtol, self.atol_bar = rtol, atol_bar
        self.n_model_runs = 0
        self.n_points = 0
        self.eval_time_s = 0.0
        self.client = None
        self._own_cluster = None
        self.scheduler_desc = "serial (in-process)"
        if isinstance(scheduler, str) and scheduler.lower() in ("serial", "none", "local-thread"):
            return
        from dask.distributed import Client

        if scheduler is None:
            from dask.distributed import LocalCluster

            nw = n_workers or max(1, min(os.cpu_count() or 1, 8))
            self._own_cluster = LocalCluster(n_workers=nw, threads_per_worker=1, processes=True,
                                             dashboard_address=None, silence_logs=40)
            self.client = Client(self._own_cluster)
            self.scheduler_desc = f"dask LocalCluster ({nw} worker processes)"
        elif isinstance(scheduler, str):
            self.client = Client(scheduler)
            self.scheduler_desc = f"dask scheduler {scheduler}"
        else:  # an existing Client
            self.client = scheduler
            self.scheduler_desc = f"dask client {getattr(scheduler, 'scheduler', scheduler)}"
        nw = len(self.client.scheduler_info().get("workers", {})) or 1
        self.n_workers = nw
        # split the runs into about as many chunks as workers (at most one run per chunk)
        k = max(1, min(len(runs), nw))
        idx = np.array_split(np.arange(len(runs)), k)
        self.chunks = [list(map(int, c)) for c in idx if len(c)]
        self._data_f = self.client.scatter(data, broadcast=True)
        self._chunk_f = [self.client.scatter([runs[i] for i in c], broadcast=True) for c in self.chunks]

    def close(self):
        if self._own_cluster is not None:
            self.client.close()
            self._own_cluster.close()
            self.client = None

    def evaluate(self, override_list):
        """Force histories for each parameter point: ``[[F_run0, F_run1, ...], ...]``."""
        t0 = time.perf_counter()
        self.n_points += len(override_list)
        self.n_model_runs += len(override_list) * len(self.runs)
        if self.client is None:
            out = [simulate_runs(self.data, self.file, ov, self.runs, self.rtol, self.atol_bar)
                   for ov in override_list]
        else:
            futs = [[self.client.submit(simulate_runs, self._data_f, self.file, ov, cf, self.rtol,
                                        self.atol_bar, pure=False)
                     for cf in self._chunk_f] for ov in override_list]
            res = self.client.gather(futs)
            out = []
            for per_point in res:
                F = [None] * len(self.runs)
                for c, part in zip(self.chunks, per_point):
                    for i, f in zip(c, part):
                        F[i] = f
                out.append(F)
        self.eval_time_s += time.perf_counter() - t0
        return out


# --------------------------------------------------------------------------
# Residuals
# --------------------------------------------------------------------------

class _Residuals:
    def __init__(self, runs, radial_weight=0.0):
        self.runs = runs
        self.radial_weight = float(radial_weight)
        n = np.array([len(r.F) for r in runs], float)
        nbar = n.mean()
        self.w = np.sqrt(nbar / n)
        self.R = np.array([max(np.ptp(r.F), 1e-9) for r in runs])
        self.sizes = [len(r.F) * (2 if self.radial_weight > 0 else 1) for r in runs]
        self.m = int(sum(self.sizes))

    def shifted(self, r, F_full, tau, deriv=False, c=0.0):
        r"""What the force channel reads: :math:`F_{model}(t - \tau) + c` on the scored samples.

        Returns the force and, with ``deriv``, its time derivative.
        """
        ts = r.t_scored - tau
        if tau == 0.0 and not deriv:
            return F_full[r.scored] + c, None
        from scipy.interpolate import CubicSpline

        cs = CubicSpline(r.t, F_full)
        ts = np.clip(ts, r.t[0], r.t[-1])
        return cs(ts) + c, (cs(ts, 1) if deriv else None)

    def vector(self, F_list, tau, c=0.0, with_derivs=False):
        """Residual vector; with ``with_derivs`` also its derivatives in tau and in c."""
        parts, dparts, cparts = [], [], []
        for j, (r, F_full) in enumerate(zip(self.runs, F_list)):
            if F_full is None:
                parts.append(np.full(self.sizes[j], 10.0))  # failed: a large, finite penalty
                dparts.append(np.zeros(self.sizes[j]))
                cparts.append(np.zeros(self.sizes[j]))
                continue
            Fm, dF = self.shifted(r, F_full, tau, deriv=with_derivs, c=c)
            sc = self.w[j] / self.R[j] * r.ok      # saturated samples carry no weight
            parts.append((Fm - r.F) * sc)
            if with_derivs:
                dparts.append(-dF * sc)
                cparts.append(np.full(Fm.size, sc))
            if self.radial_weight > 0:
                x = r.x_scored
                rw = math.sqrt(self.radial_weight) * self.w[j]
                parts.append(metrics.radial_deviation(x, Fm, x, r.F) * rw)
                if with_derivs:
                    # d r / d F for the radial measure: (F - cF) / (R_F^2 r)
                    cx, cF = 0.5 * (x.max() + x.min()), 0.5 * (r.F.max() + r.F.min())
                    Rx, RF = np.ptp(x), np.ptp(r.F)
                    rad = np.hypot((x - cx) / Rx, (Fm - cF) / RF)
                    drdF = (Fm - cF) / (RF * RF * np.maximum(rad, 1e-9))
                    dparts.append(-dF * drdF * rw)
                    cparts.append(drdF * rw)
        e = np.concatenate(parts)
        return (e, np.concatenate(dparts), np.concatenate(cparts)) if with_derivs else e


# --------------------------------------------------------------------------
# Result
# --------------------------------------------------------------------------

@dataclass
class CalibrationResult:
    """Everything a calibration produced (see :func:`calibrate`)."""

    parameters: dict
    nominal: dict
    bounds: dict
    intervals: dict
    correlation: dict
    flags: dict
    delay_s: float | None
    metrics: dict
    fvc_metrics: dict
    starts: list
    n_evaluations: int
    n_model_runs: int
    wall_time_s: float
    eval_time_s: float
    scheduler: str
    definition: Definition
    calibrated_file: str | None = None
    report: str | None = None
    offset_N: float | None = None
    settings: dict = field(default_factory=dict)
    series: dict = field(default_factory=dict)

    @property
    def identifiable(self) -> list:
        return [k for k in self.parameters if not self.flags.get(k)]

    def to_dict(self) -> dict:
        """JSON-ready summary (the CLI's ``--json`` output)."""
        return {
            "parameters": self.parameters, "nominal": self.nominal, "bounds": self.bounds,
            "intervals": self.intervals, "correlation": self.correlation, "flags": self.flags,
            "identifiable": self.identifiable, "delay_s": self.delay_s, "offset_N": self.offset_N, "metrics": self.metrics,
            "fvc_metrics": self.fvc_metrics, "starts": self.starts, "n_evaluations": self.n_evaluations,
            "n_model_runs": self.n_model_runs, "wall_time_s": self.wall_time_s,
            "mean_time_per_evaluation_s": self.eval_time_s / max(self.n_evaluations, 1),
            "scheduler": self.scheduler, "calibrated_file": self.calibrated_file, "report": self.report,
            "settings": self.settings,
        }


def _uncertainty(space, J, e, lo_u, hi_u, u):
    m, n = J.shape
    dof = max(m - n, 1)
    s2 = float(e @ e) / dof
    U, sv, Vt = np.linalg.svd(J, full_matrices=False)
    keep = sv > 1e-10 * sv.max() if sv.size and sv.max() > 0 else np.zeros_like(sv, bool)
    inv = np.where(keep, 1.0 / np.where(keep, sv, 1.0) ** 2, 0.0)
    cov = (Vt.T * inv) @ Vt * s2
    var = np.diag(cov).copy()
    # directions with no information: infinite variance on the values they involve
    null = Vt[~keep]
    if null.size:
        hit = np.any(np.abs(null) > 1e-6, axis=0)
        var[hit] = np.inf
    sd = np.sqrt(np.maximum(var, 0.0))
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = cov / np.outer(np.sqrt(np.diag(cov)), np.sqrt(np.diag(cov)))
    corr = np.where(np.isfinite(corr), corr, 0.0)
    np.fill_diagonal(corr, 1.0)
    return s2, sd, corr


def calibrate(file, measured, holdout=(), params=DEFAULT_PARAMS, overrides=None, columns=None,
              sample_rate_hz=None, trim_s=None, cutoff_hz=30.0, settle_cycles=1, radial_weight=0.0,
              fit_delay=True, max_delay_s=MAX_DELAY_S, fit_offset=False, max_offset_N=MAX_OFFSET_N, starts=1, seed=0, scheduler=None,
              n_workers=None, rtol=1e-4, atol_bar=1e-3, max_nfev=None, out_dir=None, report=True,
              x_scale=None, centre=True, progress=False) -> CalibrationResult:
    r"""Fit definition values to measured runs (see the module docstring for the method).

    Parameters
    ----------
    file : str or Path
        Damper definition (or a built-in name): the nominal values and start point.
    measured : sequence
        Training runs: CSV paths, :class:`~damperlab.io.measured.Measurement` or
        :class:`Run` objects, or ``(path_or_measurement, {overrides})`` pairs
        for runs measured at other settings (e.g. another gas preload).
    holdout : sequence
        Runs the fit never sees, in the same forms; predicted with the
        calibrated values (plus their own overrides) and scored.
    params : sequence of str
        Values to fit, by key path or thesis alias; default the thesis's ten.
    overrides : dict or list of str
        ``KEY=VALUE`` changes to the definition before fitting (``--set``).
    columns, sample_rate_hz, trim_s, cutoff_hz
        How CSV files are read (:func:`damperlab.io.measured.read_measurement`).
    settle_cycles : int
        Whole measured cycles driven but not scored at the start of each run.
    centre : bool
        Centre each measured displacement on mid-stroke (see :func:`prepare_run`).
    radial_weight : float
        Weight ``w`` of the loop-shape (radial) residuals; 0 = force only.
    fit_delay : bool
        Fit a pure time delay of the force channel (nuisance parameter).
    fit_offset : bool
        Fit a constant offset ``c`` (N) of the force channel (nuisance
        parameter: the load-cell zero of the rig), shared by all runs and
        carried over to the holdout runs, which were measured on the same
        rig.  The model's gas force stays physical; ``c`` is what the
        measurement adds to it.
    max_offset_N : float
        Bound on ``|c|``, N.
    starts : int
        Number of least-squares starts (the nominal point plus ``starts - 1``
        Latin-hypercube points).
    scheduler : None, str or dask.distributed.Client
        ``None``: a LocalCluster of processes; an address: that scheduler;
        ``"serial"``: in-process, no Dask.
    rtol, atol_bar : float
        Integrator tolerances used during the fit.
    out_dir : str or Path, optional
        Where to write ``calibrated.toml``, ``calibration.json`` and (with
        ``report``) ``report.html`` plus PNGs.

    Returns
    -------
    CalibrationResult
    """
    from scipy.optimize import least_squares
    from scipy.stats import qmc

    from .fvc import FVC
    from .model import Damper

    t_start = time.perf_counter()
    base = Damper.load(file, overrides or None)
    defn = base.definition

    def as_runs(items, role):
        out = []
        for it in items:
            ov = {}
            if isinstance(it, tuple):
                it, ov = it
            if isinstance(it, Run):
                r = it
                r.overrides = {**r.overrides, **(ov or {})}
            else:
                r = prepare_run(it, settle_cycles=settle_cycles, overrides=ov, columns=columns,
                                sample_rate_hz=sample_rate_hz, trim_s=trim_s, cutoff_hz=cutoff_hz,
                                centre=centre)
            r.overrides = {Definition.resolve(k): v for k, v in r.overrides.items()}
            out.append(r)
        names = [r.name for r in out]
        for k, r in enumerate(out):
            if names.count(r.name) > 1:
                r.name = f"{r.name}#{k}"
        return out

    train = as_runs(list(measured), "train")
    if not train:
        raise DamperlabError("calibrate: give at least one measured run to fit")
    hold = as_runs(list(holdout or ()), "holdout")

    names = list(params)
    paths = [Definition.resolve(k) for k in names]
    if len(set(paths)) != len(paths):
        raise DamperlabError(f"calibrate: a value is named twice in params {names}")
    p0 = []
    for k, pth in zip(names, paths):
        v = defn.get(pth)
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise DamperlabError(f"{defn.file}: {pth}: cannot calibrate {k!r}: it is not a number "
                                 f"in the definition (got {v!r})")
        if v <= 0:
            raise DamperlabError(f"{defn.file}: {pth} = {v!r}: calibration fits ln(value); "
                                 "give a positive nominal value")
        p0.append(float(v))
    p0 = np.array(p0)
    bl = [fit_bounds(k, v) for k, v in zip(names, p0)]
    lo = np.array([b[0] for b in bl])
    hi = np.array([b[1] for b in bl])
    for k, v, a, b in zip(names, p0, lo, hi):
        if not (a <= v <= b):
            raise DamperlabError(f"{defn.file}: {k} = {v:g} is outside its fit range [{a:g}, {b:g}]")
    space = _Space(names, paths, p0, lo, hi, bool(fit_delay), float(max_delay_s), bool(fit_offset),
                   float(max_offset_N))
    lo_u, hi_u = space.bounds_u()

    ev = _Evaluator(defn.data, defn.file, train, rtol, atol_bar, scheduler=scheduler, n_workers=n_workers)
    resid = _Residuals(train, radial_weight)
    npar = len(names)
    cache = _ModelCache(lambda us: ev.evaluate([space.overrides(u) for u in us]), npar)

    def model_at(u_list):
        return cache.get(u_list)

    def fun(u):
        F = model_at([u])[0]
        return resid.vector(F, space.values(u)[1], space.offset(u))

    def jac(u, *_):
        if progress:
            print(f"  iteration: {ev.n_points} model evaluations, {ev.eval_time_s:.1f} s in the model",
                  file=sys.stderr, flush=True)
        u = np.asarray(u, float)
        pts = [u]
        steps = []
        for a in range(npar):
            h = FD_STEP if u[a] + FD_STEP <= hi_u[a] else -FD_STEP
            ua = u.copy()
            ua[a] += h
            pts.append(ua)
            steps.append(h)
        Fs = model_at(pts)
        tau, c = space.values(u)[1], space.offset(u)
        e0, de_dtau, de_dc = resid.vector(Fs[0], tau, c, with_derivs=True)
        J = np.empty((e0.size, space.n))
        for a in range(npar):
            J[:, a] = (resid.vector(Fs[a + 1], tau, c) - e0) / steps[a]
        if space.fit_delay:
            J[:, space.i_delay] = de_dtau * DELAY_SCALE
        if space.fit_offset:
            J[:, space.i_offset] = de_dc * OFFSET_SCALE
        return J

    # ---- starts
    n_starts = max(1, int(starts))
    u_starts = [np.zeros(space.n)]
    if n_starts > 1:
        lhs = qmc.LatinHypercube(d=npar, seed=seed).random(n_starts - 1)
        for row in lhs:
            u = np.clip((2 * row - 1) * math.log(2.0), lo_u[:npar] + 1e-9, hi_u[:npar] - 1e-9)
            u_starts.append(np.concatenate([u, np.zeros(space.n - npar)]))
    if space.fit_offset:
        # start the offset at the mean force residual (no extra model runs)
        for u in u_starts:
            F = model_at([u])[0]
            dF = np.concatenate([r.F - resid.shifted(r, Fr, 0.0)[0] for r, Fr in zip(train, F)
                                 if Fr is not None] or [np.zeros(1)])
            u[space.i_offset] = float(np.clip(np.median(dF) / OFFSET_SCALE, lo_u[space.i_offset],
                                              hi_u[space.i_offset]))
    if space.fit_delay:
        # a coarse scan of the delay at each start point (no extra model runs)
        k = space.i_delay
        for u in u_starts:
            F = model_at([u])[0]
            grid = np.linspace(lo_u[k], hi_u[k], 61)
            costs = []
            for g in grid:
                e = resid.vector(F, g * DELAY_SCALE, space.offset(u))
                costs.append(float(np.sum(2 * (np.sqrt(1 + (e / F_SCALE) ** 2) - 1))))
            u[k] = grid[int(np.argmin(costs))]
    start_log = []
    best = None
    try:
        for s, u0 in enumerate(u_starts):
            t0 = time.perf_counter()
            n0 = ev.n_points
            sol = least_squares(fun, u0, jac=jac, bounds=(lo_u, hi_u), method="trf", loss="soft_l1",
                                f_scale=F_SCALE, x_scale=x_scale if x_scale is not None else 1.0,
                                max_nfev=max_nfev or 60, xtol=1e-8, ftol=1e-10, gtol=1e-10)
            p, tau = space.values(sol.x)
            entry = {"start": s, "u0": list(map(float, u0)), "cost": float(sol.cost), "nfev": int(sol.nfev),
                     "njev": int(sol.njev or 0), "status": int(sol.status), "message": str(sol.message),
                     "values": {k: float(v) for k, v in zip(names, p)}, "delay_s": tau if fit_delay else None,
                     "offset_N": space.offset(sol.x) if fit_offset else None,
                     "model_evaluations": ev.n_points - n0, "wall_time_s": time.perf_counter() - t0}
            start_log.append(entry)
            if progress:
                print(f"start {s}: cost {sol.cost:.6g} after {sol.nfev} evaluations "
                      f"({entry['wall_time_s']:.1f} s)", file=sys.stderr, flush=True)
            if best is None or sol.cost < best.cost:
                best = sol
        u_best = best.x
        J = jac(u_best)
        e = fun(u_best)
        s2, sd, corr = _uncertainty(space, J, e, lo_u, hi_u, u_best)
        F_train = model_at([u_best])[0]
    finally:
        ev.close()

    p_fit, tau = space.values(u_best)
    c_off = space.offset(u_best)
    labels = names + (["delay_s"] if fit_delay else []) + (["offset_N"] if fit_offset else [])
    parameters = {k: float(v) for k, v in zip(names, p_fit)}
    intervals, flags = {}, {}
    for a, k in enumerate(names):
        sig = float(sd[a])
        if math.isfinite(sig) and Z95 * sig < 50:
            low, high = p_fit[a] * math.exp(-Z95 * sig), p_fit[a] * math.exp(Z95 * sig)
            rel = math.exp(Z95 * sig) - 1
        else:
            low, high, rel = 0.0, math.inf, math.inf
        intervals[k] = {"value": float(p_fit[a]), "low": low, "high": high, "rel_halfwidth": rel,
                        "stderr_ln": sig}
        why = []
        if rel > REL_WIDTH_FLAG:
            why.append(f"95% interval +-{rel * 100:.3g}% exceeds {REL_WIDTH_FLAG * 100:g}%")
        if high - low > hi[a] - lo[a]:
            why.append("95% interval wider than the fit range")
        for b, k2 in enumerate(labels):
            if b != a and abs(corr[a, b]) > CORR_FLAG:
                why.append(f"correlation {corr[a, b]:+.3f} with {k2}")
        if abs(u_best[a] - lo_u[a]) < 1e-6 or abs(u_best[a] - hi_u[a]) < 1e-6:
            why.append("ends on a bound of its fit range")
        flags[k] = why
    if fit_delay:
        sig = float(sd[space.i_delay]) * DELAY_SCALE
        intervals["delay_s"] = {"value": tau, "low": tau - Z95 * sig, "high": tau + Z95 * sig,
                                "stderr": sig}
    if fit_offset:
        sig = float(sd[space.i_offset]) * OFFSET_SCALE
        intervals["offset_N"] = {"value": c_off, "low": c_off - Z95 * sig, "high": c_off + Z95 * sig,
                                 "stderr": sig}

    calibrated = defn.copy()
    calibrated.apply({pth: float(v) for pth, v in zip(paths, p_fit)})
    cal_damper = Damper(calibrated)

    # ---- metrics on training and holdout runs, physical model and FVC
    def scored_F(runs, F_list):
        return [resid.shifted(r, F, tau, c=c_off)[0] if F is not None else None
                for r, F in zip(runs, F_list)]

    Fm_train = scored_F(train, F_train)
    if hold:
        F_hold = simulate_runs(calibrated.data, calibrated.file, {}, hold, rtol, atol_bar)
        if any(f is None for f in F_hold):
            bad = [r.name for r, f in zip(hold, F_hold) if f is None]
            raise DamperlabError(f"calibrate: the calibrated model fails on holdout run(s) {bad}")
        Fm_hold = scored_F(hold, F_hold)
    else:
        Fm_hold = []

    def gas(r):
        return cal_damper.with_overrides(r.overrides).gas_force(0.0) if r.overrides else cal_damper.gas_force(0.0)

    # FVC by the peak-velocity method from the training runs, each with its own gas force removed
    fvc_runs = []
    for r in train:
        g = gas(r)
        fvc_runs.append({"name": r.name, "t": r.t_scored, "x": r.x_scored, "v": r.v_scored, "F": r.F - g,
                         "valid": r.ok})
    table = FVC.from_peak_velocity(fvc_runs, gas_force_N=0.0)

    def fvc_pred(r):
        fv = FVC(table.velocity_mm_s, table.force_N, gas_force_N=gas(r))
        # the same measurement-chain delay as the physical model (both see it equally)
        if tau:
            from scipy.interpolate import CubicSpline
            v = CubicSpline(r.t, r.v)(np.clip(r.t_scored - tau, r.t[0], r.t[-1]))
        else:
            v = r.v_scored
        return fv.force(v)

    def score(runs, Fm):
        out, fout = [], []
        for r, F in zip(runs, Fm):
            k = r.ok
            x = r.x_scored[k]
            mm = metrics.compare(x, F[k], x, r.F[k])
            Ff = fvc_pred(r)
            fm = metrics.compare(x, Ff[k], x, r.F[k])
            ratio = mm["radial_sd"] / fm["radial_sd"] if fm["radial_sd"] > 0 else math.nan
            out.append({"run": r.name, "file": r.file, **mm, "radial_sd_ratio_to_fvc": ratio,
                        "overrides": r.overrides})
            fout.append({"run": r.name, **fm, "gas_force_N": gas(r)})
        return out, fout

    m_train, f_train = score(train, Fm_train)
    m_hold, f_hold = score(hold, Fm_hold)
    series = {"train": [(r, F, fvc_pred(r)) for r, F in zip(train, Fm_train)],
              "holdout": [(r, F, fvc_pred(r)) for r, F in zip(hold, Fm_hold)]}

    res = CalibrationResult(
        parameters=parameters, nominal={k: float(v) for k, v in zip(names, p0)},
        bounds={k: [float(a), float(b)] for k, a, b in zip(names, lo, hi)},
        intervals=intervals,
        correlation={"names": labels, "matrix": [[float(c) for c in row] for row in corr]},
        flags=flags, delay_s=tau if fit_delay else None, offset_N=c_off if fit_offset else None,
        metrics={"train": m_train, "holdout": m_hold},
        fvc_metrics={"train": f_train, "holdout": f_hold,
                     "table": {"velocity_mm_s": table.velocity_mm_s.tolist(), "force_N": table.force_N.tolist()}},
        starts=start_log, n_evaluations=ev.n_points, n_model_runs=ev.n_model_runs,
        wall_time_s=0.0, eval_time_s=ev.eval_time_s, scheduler=ev.scheduler_desc, definition=calibrated,
        settings={"loss": "soft_l1", "f_scale": F_SCALE, "radial_weight": radial_weight,
                  "settle_cycles": settle_cycles, "fit_delay": fit_delay, "fit_offset": fit_offset, "fd_step_ln": FD_STEP,
                  "rel_width_flag": REL_WIDTH_FLAG, "corr_flag": CORR_FLAG, "rtol": rtol,
                  "atol_bar": atol_bar, "residual_sd": math.sqrt(s2), "n_residuals": int(e.size),
                  "file": str(defn.file), "overrides": overrides or {}},
        series=series)
    if out_dir is not None:
        o = Path(out_dir)
        o.mkdir(parents=True, exist_ok=True)
        res.calibrated_file = str(write_definition(calibrated, o / "calibrated.toml", res))
        if report:
            res.report = str(write_report(res, o))
    res.wall_time_s = time.perf_counter() - t_start
    if out_dir is not None:
        (Path(out_dir) / "calibration.json").write_text(json.dumps(jsonable(res.to_dict()), indent=2))
    return res


def jsonable(o):
    if isinstance(o, dict):
        return {str(k): jsonable(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [jsonable(v) for v in o]
    if isinstance(o, (np.floating, np.integer)):
        o = o.item()
    if isinstance(o, float) and not math.isfinite(o):
        return None
    return o


# --------------------------------------------------------------------------
# Synthetic runs (ground truth known)
# --------------------------------------------------------------------------

def synthetic_runs(damper, specs, out_dir, sample_rate_hz, cycles=3, settle_cycles=3,
                   noise_force_N=0.0, noise_force_rel=0.0, noise_x_mm=0.0, delay_s=0.0, offset_N=0.0,
                   seed=0, margin_mm=5.0, prefix=""):
    r"""Write sine runs of a known damper as measured CSV files (for recovery tests and design).

    For run spec ``s`` (:class:`damperlab.dyno.RunSpec`) the rig samples at
    ``t_k = k / f_s``; the recorded displacement and force are

    .. math::

        x_k = x_0 + A \sin(2\pi f t_k) + n_x, \qquad
        F_k = F_{true}(t_k - \tau) + c + n_F,

    with ``F_true`` the damper's force for the exact sine (simulated on the
    shifted grid ``t_k - tau``), white Gaussian noise ``n_x`` (sd
    ``noise_x_mm``) and ``n_F`` (sd ``noise_force_N + noise_force_rel *
    range(F)``), a pure delay ``tau`` and a zero offset ``c = offset_N`` of
    the force channel.  The first
    ``settle_cycles`` cycles are dropped; ``cycles`` are written (time_s,
    displacement_mm, force_N), plus half a cycle at each end so the reader's
    whole-cycle trimming keeps ``cycles - 1`` or ``cycles`` whole cycles.

    Returns
    -------
    list of Path
    """
    rng = np.random.default_rng(seed)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    stroke = damper.definition.data["geometry"]["stroke_mm"]
    paths = []
    for s in specs:
        off = s.offset_mm(stroke, margin_mm)
        f, A = s.frequency_hz, s.amplitude_mm * 1e-3
        T_end = (settle_cycles + cycles + 0.5) / f
        k = np.arange(int(math.floor(T_end * sample_rate_hz)) + 1)
        t = k / sample_rate_hz
        ts = t - delay_s
        w = 2 * math.pi * f
        xs = off * 1e-3 + A * np.sin(w * ts)
        vs = A * w * np.cos(w * ts)
        res = damper.simulate(ts, xs, vs, rtol=1e-6, atol_bar=1e-5, name=s.name)
        keep = t >= (settle_cycles - 0.5) / f
        x = off * 1e-3 + A * np.sin(w * t)
        F = res.F
        sdF = noise_force_N + noise_force_rel * float(np.ptp(F[keep]))
        xm = (x + rng.normal(0, noise_x_mm * 1e-3, x.shape)) if noise_x_mm else x
        Fm = F + offset_N + (rng.normal(0, sdF, F.shape) if sdF else 0.0)
        p = out / f"{prefix}{s.name}_{sample_rate_hz:g}Hz.csv"
        tk = t[keep] - t[keep][0]
        np.savetxt(p, np.column_stack([tk, xm[keep] * 1e3, Fm[keep]]), delimiter=",",
                   header="time_s,displacement_mm,force_N", comments="", fmt="%.12g")
        paths.append(p)
    return paths


def write_definition(defn: Definition, path, result: CalibrationResult | None = None) -> Path:
    """Write a (calibrated) definition as TOML that :meth:`Damper.load` reads back unchanged."""
    import copy
    import tomllib

    data = copy.deepcopy(defn.data)
    hdr = [f"Calibrated by damperlab.calibrate from {defn.file}."]
    if result is not None:
        runs = ", ".join(Path(m["file"]).name or m["run"] for m in result.metrics["train"])
        hdr.append(f"Training runs: {runs}.")
        hdr.append("Fitted values (95% Jacobian interval; '!' = flagged not identifiable):")
        for k, v in result.parameters.items():
            iv = result.intervals[k]
            mark = " !" if result.flags.get(k) else ""
            hdr.append(f"  {k} ({Definition.resolve(k)}) = {v:.6g}  [{iv['low']:.4g}, {iv['high']:.4g}]{mark}")
        if result.delay_s is not None:
            hdr.append(f"Force-channel delay of the measurement (not a damper value, not written): "
                       f"{result.delay_s * 1e3:.3f} ms.")
        if result.offset_N is not None:
            hdr.append(f"Force-channel offset of the measurement (load-cell zero; not a damper value, "
                       f"not written): {result.offset_N:+.2f} N.")
        src = data.get("damper", {}).get("source", "")
        data.setdefault("damper", {})["source"] = (src + "; " if src else "") + \
            "calibrated values: damperlab calibrate (see header)"
    text = toml_dumps(data, "\n".join(hdr))
    back = tomllib.loads(text)
    if back != data:
        raise RuntimeError("internal error: the TOML writer does not round-trip this definition")
    path = Path(path)
    path.write_text(text)
    Definition.load(path)  # validates
    return path


# --------------------------------------------------------------------------
# Report
# --------------------------------------------------------------------------

def write_report(res: CalibrationResult, out: Path) -> Path:
    """``report.html`` with PNGs: loops and time overlays per run (measured, model, FVC),
    the metrics table with the ratio to the FVC, the parameter table and the correlations."""
    import html

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from . import report as rep
    from .report.plot import loops

    out = Path(out)
    figs = []
    for role in ("train", "holdout"):
        for r, F, Ff in res.series[role]:
            x = r.x_scored
            stem = f"{role}_{r.name}".replace("/", "_").replace("#", "_")
            figs.append(loops.loop_pair(x, F, r.v_scored, out / f"{stem}_loops.png",
                                        title=f"{role}: {r.name} (model = calibrated)",
                                        overlays=[("measured", x, r.F, r.v_scored, "k-"),
                                                  ("FVC + gas", x, Ff, r.v_scored, "C3--")]))
            figs.append(loops.time_overlay(r.t_scored, [("measured", r.F, "k-"), ("model", F, "C0-"),
                                                        ("FVC + gas", Ff, "C3--")],
                                           out / f"{stem}_time.png", title=f"{role}: {r.name}"))
    names = res.correlation["names"]
    C = np.array(res.correlation["matrix"])
    fig, ax = plt.subplots(figsize=(1 + 0.55 * len(names), 0.8 + 0.5 * len(names)))
    im = ax.imshow(C, vmin=-1, vmax=1, cmap="RdBu_r")
    ax.set_xticks(range(len(names)), names, rotation=60, ha="right", fontsize=8)
    ax.set_yticks(range(len(names)), names, fontsize=8)
    for i in range(len(names)):
        for j in range(len(names)):
            ax.text(j, i, f"{C[i, j]:.2f}", ha="center", va="center", fontsize=6)
    fig.colorbar(im, ax=ax)
    ax.set_title("parameter correlation")
    fig.tight_layout()
    fig.savefig(out / "correlation.png", dpi=110)
    plt.close(fig)

    prow = [{"k": k, **res.intervals[k], "nom": res.nominal[k], "b": res.bounds[k],
             "flag": "; ".join(res.flags[k]) or "identifiable"} for k in res.parameters]
    ptab = rep.table(prow, [("value", lambda r: r["k"]), ("nominal", lambda r: f"{r['nom']:.4g}"),
                             ("fitted", lambda r: f"{r['value']:.5g}"),
                             ("95% low", lambda r: f"{r['low']:.4g}"), ("95% high", lambda r: f"{r['high']:.4g}"),
                             ("+- %", lambda r: f"{r['rel_halfwidth'] * 100:.3g}"),
                             ("fit range", lambda r: f"[{r['b'][0]:g}, {r['b'][1]:g}]"),
                             ("status", lambda r: r["flag"])])
    mrows = []
    for role in ("train", "holdout"):
        for m, f in zip(res.metrics[role], res.fvc_metrics[role]):
            mrows.append({"role": role, **m, "f": f})
    mtab = rep.table(mrows, [("run", lambda r: f"{r['run']} ({r['role']})"),
                              ("model MAE N", lambda r: f"{r['mae_N']:.1f}"),
                              ("model RMSE N", lambda r: f"{r['rmse_N']:.1f}"),
                              ("model radial SD", lambda r: f"{r['radial_sd']:.4f}"),
                              ("FVC MAE N", lambda r: f"{r['f']['mae_N']:.1f}"),
                              ("FVC RMSE N", lambda r: f"{r['f']['rmse_N']:.1f}"),
                              ("FVC radial SD", lambda r: f"{r['f']['radial_sd']:.4f}"),
                              ("ratio model/FVC", lambda r: f"{r['radial_sd_ratio_to_fvc']:.3f}")])
    d = res.delay_s
    intro = (f"<p>Definition <code>{html.escape(res.settings['file'])}</code>; calibrated file "
             f"<code>{html.escape(str(res.calibrated_file))}</code>. {res.n_evaluations} model evaluations "
             f"({res.n_model_runs} run simulations) on {html.escape(res.scheduler)}. Loss soft_l1, f_scale "
             f"{F_SCALE:g} of each run's force range; radial weight {res.settings['radial_weight']:g}. "
             + (f"Fitted force-channel delay {d * 1e3:.2f} ms (applied to model and FVC alike). " if d is not None
                else "")
             + (f"Fitted force-channel offset {res.offset_N:+.2f} N (the load-cell zero; added to the model on "
                "every run, holdout included; the FVC, built from the measured forces, carries it already). "
                if res.offset_N is not None else "") +
             "Intervals are Jacobian-based (cov = s^2 (J^T J)^-1); they ignore the correlation of "
             "the residuals in time and are lower bounds on the real uncertainty. The FVC is built from the "
             "training runs by the peak-velocity method, each with the calibrated model's gas force removed, "
             "and predicts every run with that run's gas force added.</p>")
    sections = [("Summary", intro), ("Parameters", ptab), ("Metrics", mtab),
                ("Correlation", rep.img(out / "correlation.png"))]
    sections += [(Path(f).stem, rep.img(f)) for f in figs]
    path = out / "report.html"
    path.write_text(rep.page("damperlab calibration report", sections))
    return path
