# SPDX-License-Identifier: Apache-2.0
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
  :data:`REL_WIDTH_FLAG` (2 %: a value is called identifiable only when the
  data pin it to the precision the recovery test holds it to), or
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

from . import metrics, outputs
from .cluster import Cluster
from .definition import Definition, schema_entry
from .errors import DamperlabError
from .io.measured import Measurement, cycle_bounds, parse_columns, read_measurement
from .io.toml import toml_dumps, toml_update

__all__ = [
    "DEFAULT_PARAMS",
    "FIT_BOUNDS",
    "F_SCALE",
    "REL_WIDTH_FLAG",
    "CORR_FLAG",
    "FD_STEP",
    "Run",
    "prepare_run",
    "calibrate",
    "synthetic_runs",
    "fit_bounds",
    "CalibrationResult",
    "write_definition",
    "Calibration",
    "ReadOptions",
    "FitOptions",
    "OutputOptions",
    "validate",
    "read_campaign_runs",
    "repeatability_floor",
]

#: The thesis's ten calibration values (table 2), as aliases of :data:`damperlab.definition.ALIASES`.
DEFAULT_PARAMS = ("K1", "K2", "K3", "K4", "ScaleAch1", "ScaleAch2", "ScaleAch3", "ScaleAch4", "leakageGap", "s_rel")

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
#: Flag a value whose 95 % relative half-width exceeds this.  2 %: in the synthetic
#: recovery (tests/test_calibrate.py) a value with a +-4.3 % interval was off by 3.3 %, so a
#: 5 % threshold called values identifiable that the data do not pin to 2 %.
REL_WIDTH_FLAG = 0.02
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
    T : ndarray or None
        Measured temperature over the drive (K, pre-roll included), when the
        file has a temperature column.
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
    T: np.ndarray | None = None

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


def prepare_run(
    meas,
    settle_cycles=1,
    overrides=None,
    name=None,
    columns=None,
    sample_rate_hz=None,
    trim_s=None,
    cutoff_hz=30.0,
    centre=True,
    max_cycles=None,
) -> Run:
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
    max_cycles : int, optional
        Score at most this many whole cycles (the rest of a long record is dropped).

    Raises
    ------
    DamperlabError
        When the run has no whole cycle left to score after ``settle_cycles``.
    """
    if not isinstance(meas, Measurement):
        cols = parse_columns(columns) if isinstance(columns, str) else columns
        meas = read_measurement(meas, columns=cols, sample_rate_hz=sample_rate_hz, trim_s=trim_s, cutoff_hz=cutoff_hz)
    from .compare import measured_cycles, model_input, preroll

    settle_cycles = int(settle_cycles)
    if settle_cycles < 0:
        raise ValueError(f"settle_cycles must be >= 0, got {settle_cycles}")
    t, x, v, F = meas.t, model_input(meas, centre=centre), meas.v, meas.F
    cyc = measured_cycles(meas, centre=centre)
    n_whole = max(len(cyc) - 1, 0)
    label = name or Path(meas.file).stem
    if n_whole < settle_cycles + 1:
        raise DamperlabError(
            f"{meas.file}: run {label!r} has {n_whole} whole cycle(s) of displacement; "
            f"settle_cycles={settle_cycles} needs at least {settle_cycles + 1} (the settle cycles "
            f"plus one scored cycle). Record more cycles or lower settle_cycles."
        )
    # pre-roll: the first whole cycle shifted back one period (compare.preroll)
    i0 = int(cyc[0])
    tt, xx, vv, n_pre = preroll(t[i0:], x[i0:], v[i0:], cyc - i0)
    k0 = int(cyc[settle_cycles]) - i0
    k1 = len(tt) - n_pre
    if max_cycles is not None and settle_cycles + int(max_cycles) < len(cyc):
        k1 = int(cyc[settle_cycles + int(max_cycles)]) - i0 + 1
        tt, xx, vv = tt[: n_pre + k1], xx[: n_pre + k1], vv[: n_pre + k1]
    scored = slice(n_pre + k0, len(tt))
    Fs = np.asarray(F[i0:], float)[k0:k1]
    ok = np.asarray(meas.valid[i0:], bool)[k0:k1]
    T = None
    if getattr(meas, "temperature", None) is not None:
        Tr = np.asarray(meas.temperature[i0:], float)
        T = np.concatenate([Tr[:n_pre], Tr])[: len(tt)]  # the pre-roll repeats the first cycle
    return Run(label, tt, xx, vv, Fs, scored, dict(overrides or {}), meas.file, meas, ok, T)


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
    r"""The fitted vector ``u``: ``ln(p/p0)`` of each value, then the nuisance values.

    The nuisance values come in ``n_groups`` groups (one for the whole
    campaign, or one per run): ``G`` delays :math:`\tau_g = u\,`
    :data:`DELAY_SCALE` and ``G`` offsets :math:`c_g = u\,` :data:`OFFSET_SCALE`.
    """

    names: list  # as given (aliases kept)
    paths: list  # resolved key paths
    p0: np.ndarray  # nominal values
    lo: np.ndarray
    hi: np.ndarray
    fit_delay: bool
    max_delay_s: float
    fit_offset: bool = False
    max_offset_N: float = MAX_OFFSET_N
    n_groups: int = 1

    @property
    def n(self):
        return len(self.names) + self.n_groups * (int(self.fit_delay) + int(self.fit_offset))

    @property
    def i_delay(self):
        """Index of the first delay in ``u`` (None when not fitted)."""
        return len(self.names) if self.fit_delay else None

    @property
    def i_offset(self):
        """Index of the first force offset in ``u`` (None when not fitted)."""
        return len(self.names) + self.n_groups * int(self.fit_delay) if self.fit_offset else None

    def bounds_u(self):
        lo = list(np.log(self.lo / self.p0))
        hi = list(np.log(self.hi / self.p0))
        if self.fit_delay:
            lo += [-self.max_delay_s / DELAY_SCALE] * self.n_groups
            hi += [self.max_delay_s / DELAY_SCALE] * self.n_groups
        if self.fit_offset:
            lo += [-self.max_offset_N / OFFSET_SCALE] * self.n_groups
            hi += [self.max_offset_N / OFFSET_SCALE] * self.n_groups
        return np.array(lo), np.array(hi)

    def values(self, u):
        """Fitted values ``p`` and the delays ``tau_g`` (s, one per group) at ``u``."""
        u = np.asarray(u, float)
        p = self.p0 * np.exp(u[: len(self.names)])
        G = self.n_groups
        tau = u[self.i_delay : self.i_delay + G] * DELAY_SCALE if self.fit_delay else np.zeros(G)
        return p, tau

    def offset(self, u):
        """The force-channel offsets ``c_g`` (N, one per group) at ``u``; zeros when not fitted."""
        G = self.n_groups
        return (
            np.asarray(u, float)[self.i_offset : self.i_offset + G] * OFFSET_SCALE if self.fit_offset else np.zeros(G)
        )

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
            kw = {"temperature_K": r.T} if getattr(r, "T", None) is not None else {}
            # the force alone: the fit reads nothing else, and a BDF definition's step ends
            # then form only the force's outputs (the same forces, bit for bit)
            res = d.simulate(r.t, r.x, r.v, rtol=rtol, atol_bar=atol_bar, name=r.name, outputs=("F",), **kw)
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
        keys = [tuple(np.round(np.asarray(u)[: self.npar], 14)) for u in u_list]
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
        self._cluster = Cluster(scheduler, n_workers or max(1, min(os.cpu_count() or 1, 8)))
        self.client = self._cluster.client
        self.scheduler_desc = self._cluster.description
        if self.client is None:
            return
        nw = self._cluster.n_workers
        self.n_workers = nw
        # split the runs into about as many chunks as workers (at most one run per chunk)
        k = max(1, min(len(runs), nw))
        idx = np.array_split(np.arange(len(runs)), k)
        self.chunks = [list(map(int, c)) for c in idx if len(c)]
        self._data_f = self.client.scatter(data, broadcast=True)
        self._chunk_f = [self.client.scatter([runs[i] for i in c], broadcast=True) for c in self.chunks]

    def close(self):
        self._cluster.close()
        self.client = None

    def evaluate(self, override_list):
        """Force histories for each parameter point: ``[[F_run0, F_run1, ...], ...]``."""
        t0 = time.perf_counter()
        self.n_points += len(override_list)
        self.n_model_runs += len(override_list) * len(self.runs)
        if self.client is None:
            out = [simulate_runs(self.data, self.file, ov, self.runs, self.rtol, self.atol_bar) for ov in override_list]
        else:
            futs = [
                [
                    self.client.submit(
                        simulate_runs, self._data_f, self.file, ov, cf, self.rtol, self.atol_bar, pure=False
                    )
                    for cf in self._chunk_f
                ]
                for ov in override_list
            ]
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
    """Residual vector of a campaign (module docstring, "Residuals").

    ``group[j]`` is the nuisance group of run ``j`` (its delay and offset).
    """

    def __init__(self, runs, radial_weight=0.0, group=None):
        self.runs = runs
        self.radial_weight = float(radial_weight)
        n = np.array([len(r.F) for r in runs], float)
        nbar = n.mean()
        self.w = np.sqrt(nbar / n)
        self.R = np.array([max(np.ptp(r.F), 1e-9) for r in runs])
        self.sizes = [len(r.F) * (2 if self.radial_weight > 0 else 1) for r in runs]
        self.m = int(sum(self.sizes))
        self.group = list(group) if group is not None else [0] * len(runs)
        self.n_groups = max(self.group) + 1 if self.group else 1

    @staticmethod
    def shifted(r, F_full, tau, deriv=False, c=0.0):
        r"""What the force channel reads: :math:`F_{model}(t - \tau) + c` on the scored samples.

        Returns the force and, with ``deriv``, its time derivative.
        """
        tau, c = float(tau), float(c)
        ts = r.t_scored - tau
        if tau == 0.0 and not deriv:
            return F_full[r.scored] + c, None
        from scipy.interpolate import CubicSpline

        cs = CubicSpline(r.t, F_full)
        ts = np.clip(ts, r.t[0], r.t[-1])
        return cs(ts) + c, (cs(ts, 1) if deriv else None)

    def vector(self, F_list, tau, c=0.0, with_derivs=False):
        """Residual vector; with ``with_derivs`` also its derivatives in each group's tau and c.

        ``tau`` and ``c`` are per group (scalars broadcast).  The derivatives are
        ``(m, n_groups)`` arrays.
        """
        G = self.n_groups
        tau = np.broadcast_to(np.asarray(tau, float), (G,))
        c = np.broadcast_to(np.asarray(c, float), (G,))
        parts, dparts, cparts = [], [], []

        def put(store, j, vec):
            if with_derivs:
                blk = np.zeros((vec.size, G))
                blk[:, self.group[j]] = vec
                store.append(blk)

        for j, (r, F_full) in enumerate(zip(self.runs, F_list)):
            g = self.group[j]
            if F_full is None:
                parts.append(np.full(self.sizes[j], 10.0))  # failed: a large, finite penalty
                put(dparts, j, np.zeros(self.sizes[j]))
                put(cparts, j, np.zeros(self.sizes[j]))
                continue
            Fm, dF = self.shifted(r, F_full, tau[g], deriv=with_derivs, c=c[g])
            sc = self.w[j] / self.R[j] * r.ok  # saturated samples carry no weight
            parts.append((Fm - r.F) * sc)
            if with_derivs:
                put(dparts, j, -dF * sc)
                put(cparts, j, np.full(Fm.size, 1.0) * sc)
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
                    put(dparts, j, -dF * drdF * rw)
                    put(cparts, j, drdF * rw)
        e = np.concatenate(parts)
        if with_derivs:
            return e, np.concatenate(dparts), np.concatenate(cparts)
        return e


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
            "parameters": self.parameters,
            "nominal": self.nominal,
            "bounds": self.bounds,
            "intervals": self.intervals,
            "correlation": self.correlation,
            "flags": self.flags,
            "identifiable": self.identifiable,
            "delay_s": self.delay_s,
            "offset_N": self.offset_N,
            "metrics": self.metrics,
            "fvc_metrics": self.fvc_metrics,
            "starts": self.starts,
            "n_evaluations": self.n_evaluations,
            "n_model_runs": self.n_model_runs,
            "wall_time_s": self.wall_time_s,
            "mean_time_per_evaluation_s": self.eval_time_s / max(self.n_evaluations, 1),
            "scheduler": self.scheduler,
            "calibrated_file": self.calibrated_file,
            "report": self.report,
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


# --------------------------------------------------------------------------
# Options (shared with compare and validate)
# --------------------------------------------------------------------------


@dataclass
class ReadOptions:
    """How measured runs are read and cut (:func:`prepare_run`).

    Attributes
    ----------
    columns : str or dict, optional
        Column mapping for every run (a campaign run's own ``columns`` wins).
    sample_rate_hz, trim_s, cutoff_hz
        Passed to :func:`damperlab.io.measured.read_measurement`.
    settle_cycles : int
        Whole cycles driven but not scored at the start of each run.
    centre : bool
        Centre the measured displacement on mid-stroke.
    max_cycles : int, optional
        Score at most this many whole cycles of each run (long records).
    measured_temperature : bool
        Where a run has a temperature column, drive the oil temperature from
        it (``[thermal] mode = "measured"`` for that run).
    """

    columns: object = None
    sample_rate_hz: float | None = None
    trim_s: float | None = None
    cutoff_hz: float = 30.0
    settle_cycles: int = 1
    centre: bool = True
    max_cycles: int | None = None
    measured_temperature: bool = True


@dataclass
class FitOptions:
    r"""What is fitted and how (module docstring).

    Attributes
    ----------
    params : sequence of str
        Shared values, by key path or thesis alias, fitted once over all runs.
    fit_rod : bool or None
        Fit ``geometry.rod_diameter_mm`` too; ``None`` (default): when the
        training runs have two or more gas preloads (they identify the rod area:
        the gas force :math:`-(p_{gas} - p_{atm}) A_{rod}` changes by
        :math:`\\Delta p\\,A_{rod}` between them and nothing else does).
    nuisance : {"campaign", "run"}
        One delay and one offset for the whole campaign, or one per run.
    radial_weight, fit_delay, max_delay_s, fit_offset, max_offset_N, starts, seed,
    scheduler, n_workers, rtol, atol_bar, max_nfev, x_scale
        See :func:`calibrate`.
    progress : bool or None
        A progress line on stderr; ``None``: when stderr is a terminal.
    """

    params: tuple = DEFAULT_PARAMS
    fit_rod: bool | None = None
    nuisance: str = "campaign"
    radial_weight: float = 0.0
    fit_delay: bool = True
    max_delay_s: float = MAX_DELAY_S
    fit_offset: bool = False
    max_offset_N: float = MAX_OFFSET_N
    starts: int = 1
    seed: int = 0
    scheduler: object = None
    n_workers: int | None = None
    rtol: float | None = None  # None: the definition's [solver] rtol (in-process runs)
    atol_bar: float | None = None  # None: the definition's [solver] atol_bar
    max_nfev: int | None = None
    x_scale: object = None
    progress: bool | None = None


@dataclass
class OutputOptions:
    """What is written: ``out_dir`` (None: nothing) and the HTML ``report``; ``force``
    writes into a folder with files damperlab did not write (they are kept)."""

    out_dir: object = None
    report: bool = True
    force: bool = False


#: The key of the rod diameter, fitted when the runs have two gas preloads.
ROD_KEY = "geometry.rod_diameter_mm"
#: The key of the gas preload (a run's gas setting; not an adjuster setting).
PRELOAD_KEY = "gas.preload_bar_gauge"


class _Progress:
    """One progress line on stderr: evaluations done, best cost, ETA.

    The ETA is the evaluation budget left (``starts x max_nfev`` Jacobians of
    ``n + 1`` points) times the mean time of one evaluation so far: an upper
    bound, since least squares usually stops before its budget.
    """

    def __init__(self, enabled, budget):
        self.on = bool(sys.stderr.isatty()) if enabled is None else bool(enabled)
        self.tty = sys.stderr.isatty()
        self.budget = max(int(budget), 1)
        self.best = math.inf
        self.t0 = time.perf_counter()

    def update(self, n_done, cost=None):
        if cost is not None and cost < self.best:
            self.best = float(cost)
        if not self.on:
            return
        el = time.perf_counter() - self.t0
        eta = el / max(n_done, 1) * max(self.budget - n_done, 0)
        line = f"calibrate: {n_done} evaluations, best cost {self.best:.5g}, {el:.0f} s, ETA <= {eta:.0f} s"
        print(("\r" + line) if self.tty else line, end="" if self.tty else "\n", file=sys.stderr, flush=True)

    def done(self):
        if self.on and self.tty:
            print(file=sys.stderr, flush=True)


def _as_runs(items, read: ReadOptions):
    """Training or holdout items (paths, Measurements, Runs, ``(item, overrides)`` pairs or
    ``(item, overrides, columns)`` triples, or campaign-run dicts with ``file``, ``set``,
    ``columns``) as :class:`Run` objects; a run's own columns win over ``read.columns``."""
    out = []
    for it in items:
        ov, cols = {}, read.columns
        if isinstance(it, dict):
            ov, cols = dict(it.get("set") or {}), it.get("columns") or read.columns
            it = it["file"]
        elif isinstance(it, tuple):
            it, ov, *rest = it  # (item, overrides) or (item, overrides, columns)
            if rest and rest[0] is not None:
                cols = rest[0]
        if isinstance(it, Run):
            r = it
            r.overrides = {**r.overrides, **(ov or {})}
        else:
            r = prepare_run(
                it,
                settle_cycles=read.settle_cycles,
                overrides=ov,
                columns=cols,
                sample_rate_hz=read.sample_rate_hz,
                trim_s=read.trim_s,
                cutoff_hz=read.cutoff_hz,
                centre=read.centre,
                max_cycles=read.max_cycles,
            )
        r.overrides = {Definition.resolve(k): v for k, v in r.overrides.items()}
        if r.T is not None and read.measured_temperature:
            # the oil temperature follows the run's temperature column ([thermal] mode = "measured")
            if r.meas is not None:
                from . import _core

                r.meas.check_temperature(*_core.T_RANGE_K)  # a sample the model refuses: file, row, column
            r.overrides.setdefault("thermal.mode", "measured")
        elif r.overrides.get("thermal.mode") != "measured":
            r.T = None
        out.append(r)
    names = [r.name for r in out]
    for k, r in enumerate(out):
        if names.count(r.name) > 1:
            r.name = f"{r.name}#{k}"
    return out


class Calibration:
    """A calibration: ``prepare`` the runs, ``fit`` the shared values, ``predict`` runs, ``write``.

    Shared values (``fit.params``: geometry nobody measured, friction, leakage,
    entrained gas, the thesis's K and ScaleAch, and the parameters of a
    definition's adjuster laws) are fitted once over all training runs; each
    run's settings (gas preload, adjuster positions) are plain definition
    overrides of that run, so a setting-dependent value reaches the model
    through the definition's own laws.  Nuisance values (force-channel delay
    and load-cell zero) are fitted per campaign or per run
    (``fit.nuisance``).

    Parameters
    ----------
    file : str or Path
        Damper definition or built-in name.
    overrides : dict or list of str, optional
        Changes to the definition before fitting (``--set``).
    read, fit, output : ReadOptions, FitOptions, OutputOptions
    """

    def __init__(self, file, overrides=None, read=None, fit=None, output=None):
        from .model import Damper

        self.file = file
        self.overrides = overrides
        self.read = read or ReadOptions()
        self.opts = fit or FitOptions()
        self.output = output or OutputOptions()
        self.base = Damper.load(file, overrides or None)
        self.defn = self.base.definition
        self.train, self.hold = [], []
        self.result = None

    # ------------------------------------------------------------------ prepare
    def prepare(self, measured, holdout=()):
        """Read the training and holdout runs (see :func:`calibrate` for the forms)."""
        self.train = _as_runs(list(measured), self.read)
        if not self.train:
            raise DamperlabError("calibrate: give at least one measured run to fit")
        self.hold = _as_runs(list(holdout or ()), self.read)
        return self

    # ------------------------------------------------------------------ space
    def _names(self):
        names = list(self.opts.params)
        rod_why = None
        pre = {r.overrides.get(PRELOAD_KEY, self.defn.get(PRELOAD_KEY)) for r in self.train}
        paths = [Definition.resolve(k) for k in names]
        if ROD_KEY not in paths:
            if self.opts.fit_rod or (self.opts.fit_rod is None and len(pre) >= 2):
                names.append(ROD_KEY)
                rod_why = (
                    f"fitted: the training runs have {len(pre)} gas preloads "
                    f"({', '.join(f'{p:g}' for p in sorted(pre))} bar gauge), which identify the rod "
                    "area through the gas force"
                )
        elif len(pre) < 2:
            rod_why = "fitted on request, from one gas preload: separable only through the loop shape"
        else:
            rod_why = f"fitted on request, from {len(pre)} gas preloads"
        return names, rod_why

    def _space(self, names):
        defn = self.defn
        paths = [Definition.resolve(k) for k in names]
        if len(set(paths)) != len(paths):
            raise DamperlabError(f"calibrate: a value is named twice in params {names}")
        p0 = []
        for k, pth in zip(names, paths):
            v = defn.get(pth)
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                raise DamperlabError(
                    f"{defn.file}: {pth}: cannot calibrate {k!r}: it is not a number in the definition (got {v!r})"
                )
            if v <= 0:
                raise DamperlabError(
                    f"{defn.file}: {pth} = {v!r}: calibration fits ln(value); give a positive nominal value"
                )
            p0.append(float(v))
        p0 = np.array(p0)
        bl = [fit_bounds(k, v) for k, v in zip(names, p0)]
        lo = np.array([b[0] for b in bl])
        hi = np.array([b[1] for b in bl])
        for k, v, a, b in zip(names, p0, lo, hi):
            if not (a <= v <= b):
                raise DamperlabError(f"{defn.file}: {k} = {v:g} is outside its fit range [{a:g}, {b:g}]")
        if self.opts.nuisance not in ("campaign", "run"):
            raise DamperlabError(f"calibrate: nuisance={self.opts.nuisance!r}: must be 'campaign' or 'run'")
        G = len(self.train) if self.opts.nuisance == "run" else 1
        return _Space(
            names,
            paths,
            p0,
            lo,
            hi,
            bool(self.opts.fit_delay),
            float(self.opts.max_delay_s),
            bool(self.opts.fit_offset),
            float(self.opts.max_offset_N),
            G,
        )

    # ------------------------------------------------------------------ fit
    def fit(self) -> CalibrationResult:
        """Fit the shared and nuisance values to the training runs; score every run."""
        from scipy.optimize import least_squares
        from scipy.stats import qmc

        from .model import Damper

        o = self.opts
        t_start = time.perf_counter()
        defn, train = self.defn, self.train
        names, rod_why = self._names()
        space = self._space(names)
        self.space = space
        lo_u, hi_u = space.bounds_u()
        npar = len(names)
        G = space.n_groups
        ev = _Evaluator(defn.data, defn.file, train, o.rtol, o.atol_bar, scheduler=o.scheduler, n_workers=o.n_workers)
        resid = _Residuals(train, o.radial_weight, group=list(range(len(train))) if G > 1 else None)
        cache = _ModelCache(lambda us: ev.evaluate([space.overrides(u) for u in us]), npar)
        n_starts = max(1, int(o.starts))
        prog = _Progress(o.progress, n_starts * (o.max_nfev or 60) * (npar + 1))

        def fun(u):
            F = cache.get([u])[0]
            e = resid.vector(F, space.values(u)[1], space.offset(u))
            prog.update(ev.n_points, 0.5 * float(np.sum(2 * (np.sqrt(1 + (e / F_SCALE) ** 2) - 1))) * F_SCALE**2)
            return e

        def jac(u, *_):
            u = np.asarray(u, float)
            pts, steps = [u], []
            for a in range(npar):
                h = FD_STEP if u[a] + FD_STEP <= hi_u[a] else -FD_STEP
                ua = u.copy()
                ua[a] += h
                pts.append(ua)
                steps.append(h)
            Fs = cache.get(pts)
            tau, c = space.values(u)[1], space.offset(u)
            e0, de_dtau, de_dc = resid.vector(Fs[0], tau, c, with_derivs=True)
            J = np.empty((e0.size, space.n))
            for a in range(npar):
                J[:, a] = (resid.vector(Fs[a + 1], tau, c) - e0) / steps[a]
            if space.fit_delay:
                J[:, space.i_delay : space.i_delay + G] = de_dtau * DELAY_SCALE
            if space.fit_offset:
                J[:, space.i_offset : space.i_offset + G] = de_dc * OFFSET_SCALE
            prog.update(ev.n_points)
            return J

        u_starts = [np.zeros(space.n)]
        if n_starts > 1:
            lhs = qmc.LatinHypercube(d=npar, seed=o.seed).random(n_starts - 1)
            for row in lhs:
                u = np.clip((2 * row - 1) * math.log(2.0), lo_u[:npar] + 1e-9, hi_u[:npar] - 1e-9)
                u_starts.append(np.concatenate([u, np.zeros(space.n - npar)]))
        grp = resid.group
        if space.fit_offset:
            # start each offset at the median force residual of its runs (no extra model runs)
            for u in u_starts:
                F = cache.get([u])[0]
                for g in range(G):
                    dF = np.concatenate(
                        [
                            r.F - resid.shifted(r, Fr, 0.0)[0]
                            for j, (r, Fr) in enumerate(zip(train, F))
                            if Fr is not None and grp[j] == g
                        ]
                        or [np.zeros(1)]
                    )
                    k = space.i_offset + g
                    u[k] = float(np.clip(np.median(dF) / OFFSET_SCALE, lo_u[k], hi_u[k]))
        if space.fit_delay:
            # a coarse scan of each delay at each start point (no extra model runs)
            for u in u_starts:
                F = cache.get([u])[0]
                for g in range(G):
                    k = space.i_delay + g
                    grid = np.linspace(lo_u[k], hi_u[k], 61)
                    costs = []
                    for gv in grid:
                        uu = u.copy()
                        uu[k] = gv
                        e = resid.vector(F, space.values(uu)[1], space.offset(uu))
                        costs.append(float(np.sum(2 * (np.sqrt(1 + (e / F_SCALE) ** 2) - 1))))
                    u[k] = grid[int(np.argmin(costs))]
        start_log = []
        best = None
        try:
            for s, u0 in enumerate(u_starts):
                t0 = time.perf_counter()
                n0 = ev.n_points
                sol = least_squares(
                    fun,
                    u0,
                    jac=jac,
                    bounds=(lo_u, hi_u),
                    method="trf",
                    loss="soft_l1",
                    f_scale=F_SCALE,
                    x_scale=o.x_scale if o.x_scale is not None else 1.0,
                    max_nfev=o.max_nfev or 60,
                    xtol=1e-8,
                    ftol=1e-10,
                    gtol=1e-10,
                )
                p, tau = space.values(sol.x)
                entry = {
                    "start": s,
                    "u0": list(map(float, u0)),
                    "cost": float(sol.cost),
                    "nfev": int(sol.nfev),
                    "njev": int(sol.njev or 0),
                    "status": int(sol.status),
                    "message": str(sol.message),
                    "values": {k: float(v) for k, v in zip(names, p)},
                    "delay_s": self._nuis(tau) if o.fit_delay else None,
                    "offset_N": self._nuis(space.offset(sol.x)) if o.fit_offset else None,
                    "model_evaluations": ev.n_points - n0,
                    "wall_time_s": time.perf_counter() - t0,
                }
                start_log.append(entry)
                prog.update(ev.n_points, sol.cost)
                if best is None or sol.cost < best.cost:
                    best = sol
            prog.done()
            u_best = best.x
            J = jac(u_best)
            e = fun(u_best)
            s2, sd, corr = _uncertainty(space, J, e, lo_u, hi_u, u_best)
            F_train = cache.get([u_best])[0]
        finally:
            ev.close()

        self.u, self.sd, self.s2 = u_best, sd, s2
        # covariance of u (for force bands): C = s^2 (J^T J)^+ on the shared values
        Jp = J[:, :npar]
        self.cov_p = np.linalg.pinv(Jp.T @ Jp) * s2 if npar else np.zeros((0, 0))
        p_fit, tau = space.values(u_best)
        c_off = space.offset(u_best)
        self.tau, self.c = tau, c_off
        labels = (
            names
            + ([f"delay_s[{r.name}]" for r in train] if G > 1 else ["delay_s"]) * o.fit_delay
            + ([f"offset_N[{r.name}]" for r in train] if G > 1 else ["offset_N"]) * o.fit_offset
        )
        parameters = {k: float(v) for k, v in zip(names, p_fit)}
        intervals, flags = self._intervals(names, labels, p_fit, sd, corr, u_best, lo_u, hi_u, space)
        for g in range(G) if o.fit_delay else ():
            sig = float(sd[space.i_delay + g]) * DELAY_SCALE
            intervals[labels[npar + g]] = {
                "value": float(tau[g]),
                "low": tau[g] - Z95 * sig,
                "high": tau[g] + Z95 * sig,
                "stderr": sig,
            }
        for g in range(G) if o.fit_offset else ():
            sig = float(sd[space.i_offset + g]) * OFFSET_SCALE
            intervals[labels[space.i_offset + g]] = {
                "value": float(c_off[g]),
                "low": c_off[g] - Z95 * sig,
                "high": c_off[g] + Z95 * sig,
                "stderr": sig,
            }

        calibrated = defn.copy()
        calibrated.apply({pth: float(v) for pth, v in zip(space.paths, p_fit)})
        self.calibrated = calibrated
        self.cal_damper = Damper(calibrated)
        self.table = self.fvc_from(train)

        Fm_train = [
            resid.shifted(r, F, tau[grp[j]], c=c_off[grp[j]])[0] if F is not None else None
            for j, (r, F) in enumerate(zip(train, F_train))
        ]
        Fm_hold = self.predict(self.hold) if self.hold else []
        m_train, f_train = self._score(train, Fm_train)
        m_hold, f_hold = self._score(self.hold, Fm_hold)
        series = {
            "train": [(r, F, self.fvc_predict(r)) for r, F in zip(train, Fm_train)],
            "holdout": [(r, F, self.fvc_predict(r)) for r, F in zip(self.hold, Fm_hold)],
        }
        tab = self.table
        res = CalibrationResult(
            parameters=parameters,
            nominal={k: float(v) for k, v in zip(names, space.p0)},
            bounds={k: [float(a), float(b)] for k, a, b in zip(names, space.lo, space.hi)},
            intervals=intervals,
            correlation={"names": labels, "matrix": [[float(c) for c in row] for row in corr]},
            flags=flags,
            delay_s=self._nuis(tau) if o.fit_delay else None,
            offset_N=self._nuis(c_off) if o.fit_offset else None,
            metrics={"train": m_train, "holdout": m_hold},
            fvc_metrics={
                "train": f_train,
                "holdout": f_hold,
                "table": {"velocity_mm_s": tab.velocity_mm_s.tolist(), "force_N": tab.force_N.tolist()},
            },
            starts=start_log,
            n_evaluations=ev.n_points,
            n_model_runs=ev.n_model_runs,
            wall_time_s=0.0,
            eval_time_s=ev.eval_time_s,
            scheduler=ev.scheduler_desc,
            definition=calibrated,
            settings={
                "loss": "soft_l1",
                "f_scale": F_SCALE,
                "radial_weight": o.radial_weight,
                "settle_cycles": self.read.settle_cycles,
                "fit_delay": o.fit_delay,
                "fit_offset": o.fit_offset,
                "nuisance": o.nuisance,
                "fd_step_ln": FD_STEP,
                "rel_width_flag": REL_WIDTH_FLAG,
                "corr_flag": CORR_FLAG,
                "rtol": o.rtol,
                "atol_bar": o.atol_bar,
                "residual_sd": math.sqrt(s2),
                "n_residuals": int(e.size),
                "file": str(defn.file),
                "overrides": self.overrides or {},
                "rod": rod_why,
            },
            series=series,
        )
        res.wall_time_s = time.perf_counter() - t_start
        self.result = res
        return res

    def _nuis(self, arr):
        """A nuisance value as the result reports it: a float (campaign) or ``{run: value}``."""
        arr = np.asarray(arr, float)
        if self.space.n_groups == 1:
            return float(arr[0])
        return {r.name: float(v) for r, v in zip(self.train, arr)}

    def _intervals(self, names, labels, p_fit, sd, corr, u_best, lo_u, hi_u, space):
        """95 % intervals and identifiability flags of the shared values (module docstring)."""
        intervals, flags = {}, {}
        for a, k in enumerate(names):
            sig = float(sd[a])
            if math.isfinite(sig) and Z95 * sig < 50:
                low, high = p_fit[a] * math.exp(-Z95 * sig), p_fit[a] * math.exp(Z95 * sig)
                rel = math.exp(Z95 * sig) - 1
            else:
                low, high, rel = 0.0, math.inf, math.inf
            intervals[k] = {"value": float(p_fit[a]), "low": low, "high": high, "rel_halfwidth": rel, "stderr_ln": sig}
            why = []
            if rel > REL_WIDTH_FLAG:
                why.append(f"95% interval +-{rel * 100:.3g}% exceeds {REL_WIDTH_FLAG * 100:g}%")
            if high - low > space.hi[a] - space.lo[a]:
                why.append("95% interval wider than the fit range")
            for b, k2 in enumerate(labels):
                if b != a and abs(corr[a, b]) > CORR_FLAG:
                    why.append(f"correlation {corr[a, b]:+.3f} with {k2}")
            if abs(u_best[a] - lo_u[a]) < 1e-6 or abs(u_best[a] - hi_u[a]) < 1e-6:
                why.append("ends on a bound of its fit range")
            flags[k] = why
        return intervals, flags

    # ------------------------------------------------------------------ predict
    def _nuisance_for(self, r):
        """Delay and offset for run ``r``: its own when it was trained on, else the campaign's (mean)."""
        j = next((i for i, t in enumerate(self.train) if t is r), None)
        if j is not None and self.space.n_groups > 1:
            return float(self.tau[j]), float(self.c[j])
        return float(np.mean(self.tau)), float(np.mean(self.c))

    def predict(self, runs, band=False):
        r"""Model force on the scored samples of each run (calibrated values, each run's settings).

        With ``band``, also the 95 % force band of each run: with :math:`G_i =
        \\partial F_i/\\partial u` (forward differences, one model run per
        shared value) and :math:`C` the covariance of the shared values,
        :math:`\\pm 1.96 \\sqrt{(G C G^T)_{ii}}`.

        Returns
        -------
        list of ndarray, or (list of ndarray, list of ndarray) with ``band``
        """
        if self.result is None and not hasattr(self, "calibrated"):
            raise DamperlabError("calibrate: fit() before predict()")
        runs = _as_runs(list(runs), self.read) if runs and not isinstance(runs[0], Run) else list(runs)
        o = self.opts
        F_full = simulate_runs(self.calibrated.data, self.calibrated.file, {}, runs, o.rtol, o.atol_bar)
        bad = [r.name for r, f in zip(runs, F_full) if f is None]
        if bad:
            raise DamperlabError(f"calibrate: the calibrated model fails on run(s) {bad}")
        out = []
        for r, F in zip(runs, F_full):
            tau, c = self._nuisance_for(r)
            out.append(_Residuals.shifted(r, F, tau, c=c)[0])
        if not band:
            return out
        bands = []
        names, space = self.space.names, self.space
        p_fit = space.values(self.u)[0]
        for r, _F0, Fs in zip(runs, F_full, out):
            tau, c = self._nuisance_for(r)
            Gm = np.zeros((len(Fs), len(names)))
            for a in range(len(names)):
                uu = np.array(self.u, float)
                uu[a] += FD_STEP
                ov = space.overrides(uu)
                Fa = simulate_runs(self.defn.data, self.defn.file, ov, [r], o.rtol, o.atol_bar)[0]
                if Fa is None:
                    Gm[:, a] = np.nan
                    continue
                Gm[:, a] = (_Residuals.shifted(r, Fa, tau, c=c)[0] - Fs) / FD_STEP
            var = np.einsum("ia,ab,ib->i", Gm, self.cov_p, Gm) if len(names) else np.zeros(len(Fs))
            bands.append(Z95 * np.sqrt(np.maximum(np.where(np.isfinite(var), var, 0.0), 0.0)))
        del p_fit
        return out, bands

    def gas(self, r):
        """The calibrated model's gas force (N) at run ``r``'s settings (mid-stroke, fill temperature).

        The run's ``thermal.mode`` is left out: the static gas force is the
        charge at its fill temperature, whatever drives the oil temperature.
        """
        ov = {k: v for k, v in r.overrides.items() if k != "thermal.mode"}
        d = self.cal_damper.with_overrides(ov) if ov else self.cal_damper
        return float(d.gas_force(0.0))

    def fvc_from(self, runs, method="peak"):
        """FVC from ``runs``, each with its own gas force removed.

        ``method="peak"``: the peak-velocity method; ``"build"``: the rule of
        :func:`damperlab.fvc.build` (one run: both branches of its F-v loop
        averaged, :meth:`FVC.from_continuous`; several: peak velocity).
        """
        from .fvc import FVC

        fvc_runs = [
            {"name": r.name, "t": r.t_scored, "x": r.x_scored, "v": r.v_scored, "F": r.F - self.gas(r), "valid": r.ok}
            for r in runs
        ]
        if method == "build" and len(fvc_runs) == 1:
            r = fvc_runs[0]
            return FVC.from_continuous(r["t"], r["x"], r["v"], r["F"], gas_force_N=0.0, valid=r["valid"])
        return FVC.from_peak_velocity(fvc_runs, gas_force_N=0.0)

    def fvc_predict(self, r, table=None):
        """FVC force on run ``r``: ``table`` (default: from the training runs) plus ``r``'s gas force,
        with the same measurement-chain delay as the physical model."""
        from .fvc import FVC

        table = table if table is not None else self.table
        fv = FVC(table.velocity_mm_s, table.force_N, gas_force_N=self.gas(r))
        tau, _ = self._nuisance_for(r)
        if tau:
            from scipy.interpolate import CubicSpline

            v = CubicSpline(r.t, r.v)(np.clip(r.t_scored - tau, r.t[0], r.t[-1]))
        else:
            v = r.v_scored
        return fv.force(v)

    def _score(self, runs, Fm):
        out, fout = [], []
        for r, F in zip(runs, Fm):
            k = r.ok
            x = r.x_scored[k]
            mm = metrics.compare(x, F[k], x, r.F[k])
            Ff = self.fvc_predict(r)
            fm = metrics.compare(x, Ff[k], x, r.F[k])
            ratio = mm["radial_sd"] / fm["radial_sd"] if fm["radial_sd"] > 0 else math.nan
            out.append({"run": r.name, "file": r.file, **mm, "radial_sd_ratio_to_fvc": ratio, "overrides": r.overrides})
            fout.append({"run": r.name, **fm, "gas_force_N": self.gas(r)})
        return out, fout

    # ------------------------------------------------------------------ write
    def write(self, out_dir=None, report=None, force=None):
        """Write ``calibrated.toml``, ``calibration.json`` and (with ``report``) ``report.html``.

        Through :class:`damperlab.outputs.OutputFolder`: a rerun replaces the files of
        the last calibration in ``out_dir`` and drops its stale ones; a folder with
        files damperlab did not write is refused unless ``force`` (they are kept).
        """
        res = self.result
        if res is None:
            raise DamperlabError("calibrate: fit() before write()")
        out_dir = out_dir if out_dir is not None else self.output.out_dir
        report = self.output.report if report is None else report
        force = self.output.force if force is None else force
        o = Path(out_dir)
        with outputs.OutputFolder(o, "calibrate", force=force) as of:
            write_definition(self.calibrated, of.stage / "calibrated.toml", res)
            res.calibrated_file = str(o / "calibrated.toml")
            if report:
                write_report(res, of.stage, fvc=self.table)
                res.report = str(o / "report.html")
            (of.stage / "calibration.json").write_text(json.dumps(jsonable(res.to_dict()), indent=2))
        return res


def calibrate(
    file,
    measured=(),
    holdout=(),
    params=DEFAULT_PARAMS,
    overrides=None,
    columns=None,
    sample_rate_hz=None,
    trim_s=None,
    cutoff_hz=30.0,
    settle_cycles=1,
    radial_weight=0.0,
    fit_delay=True,
    max_delay_s=MAX_DELAY_S,
    fit_offset=False,
    max_offset_N=MAX_OFFSET_N,
    starts=1,
    seed=0,
    scheduler=None,
    n_workers=None,
    rtol=None,
    atol_bar=None,
    max_nfev=None,
    out_dir=None,
    report=True,
    force=False,
    x_scale=None,
    centre=True,
    progress=None,
    fit_rod=None,
    nuisance="campaign",
    max_cycles=None,
    data_dir=None,
    measured_temperature=True,
) -> CalibrationResult:
    r"""Fit definition values to measured runs (see the module docstring for the method).

    A thin wrapper over :class:`Calibration` (the CLI's ``calibrate``).

    Parameters
    ----------
    file : str or Path
        Damper definition (or a built-in name): the nominal values and start
        point; or a campaign TOML (:func:`damperlab.fvc.read_campaign`), whose
        runs are trained on (before ``measured``) and whose damper is used.
    data_dir : str or Path, optional
        Overrides a campaign's ``data_dir``.
    measured : sequence
        Training runs: CSV paths, :class:`~damperlab.io.measured.Measurement` or
        :class:`Run` objects, ``(path_or_measurement, {overrides})`` pairs
        for runs measured at other settings (e.g. another gas preload),
        ``(path, {overrides}, columns)`` triples for a run with its own column
        mapping (``--run-columns``), or campaign-run dicts (``file``, ``set``,
        ``columns``).
    holdout : sequence
        Runs the fit never sees, in the same forms; predicted with the
        calibrated values (plus their own overrides) and scored.
    params : sequence of str
        Values to fit, by key path or thesis alias; default the thesis's ten.
    overrides : dict or list of str
        ``KEY=VALUE`` changes to the definition before fitting (``--set``).
    columns, sample_rate_hz, trim_s, cutoff_hz, settle_cycles, centre, max_cycles, measured_temperature
        How runs are read (:class:`ReadOptions`); with ``measured_temperature``
        a run's temperature column drives its oil temperature.
    radial_weight : float
        Weight ``w`` of the loop-shape (radial) residuals; 0 = force only.
    fit_delay : bool
        Fit a pure time delay of the force channel (nuisance parameter).
    fit_offset : bool
        Fit a constant offset ``c`` (N) of the force channel (nuisance
        parameter: the load-cell zero of the rig), carried over to the holdout
        runs, which were measured on the same rig.  The model's gas force
        stays physical; ``c`` is what the measurement adds to it.
    max_offset_N : float
        Bound on ``|c|``, N.
    nuisance : {"campaign", "run"}
        One delay and offset for all runs, or one per run (holdout runs get the mean).
    fit_rod : bool or None
        Fit the rod diameter; ``None``: when the training runs have two gas preloads.
    starts : int
        Number of least-squares starts (the nominal point plus ``starts - 1``
        Latin-hypercube points).
    scheduler : None, str or dask.distributed.Client
        ``None``: a LocalCluster of processes; an address: that scheduler;
        ``"serial"``: in-process, no Dask.
    rtol, atol_bar : float
        Integrator tolerances used during the fit.
    progress : bool or None
        Progress line on stderr (``None``: when stderr is a terminal).
    out_dir : str or Path, optional
        Where to write ``calibrated.toml``, ``calibration.json`` and (with
        ``report``) ``report.html`` plus PNGs (:meth:`Calibration.write`); a
        folder with files damperlab did not write is refused before the fit.
    force : bool
        Write into such a folder anyway (its files are kept).

    Returns
    -------
    CalibrationResult
    """
    from .fvc import read_campaign

    camp = read_campaign(file, data_dir=data_dir)
    if camp is not None:
        file, measured = camp["damper"], list(camp["runs"]) + list(measured)
    read = ReadOptions(
        columns=columns,
        sample_rate_hz=sample_rate_hz,
        trim_s=trim_s,
        cutoff_hz=cutoff_hz,
        settle_cycles=settle_cycles,
        centre=centre,
        max_cycles=max_cycles,
        measured_temperature=measured_temperature,
    )
    fit = FitOptions(
        params=tuple(params),
        fit_rod=fit_rod,
        nuisance=nuisance,
        radial_weight=radial_weight,
        fit_delay=fit_delay,
        max_delay_s=max_delay_s,
        fit_offset=fit_offset,
        max_offset_N=max_offset_N,
        starts=starts,
        seed=seed,
        scheduler=scheduler,
        n_workers=n_workers,
        rtol=rtol,
        atol_bar=atol_bar,
        max_nfev=max_nfev,
        x_scale=x_scale,
        progress=progress,
    )
    if out_dir is not None:
        outputs.check_folder(out_dir, "calibrate", force)  # refuse before the fit, not after
    t0 = time.perf_counter()
    cal = Calibration(file, overrides, read=read, fit=fit, output=OutputOptions(out_dir, report, force))
    res = cal.prepare(measured, holdout).fit()
    if out_dir is not None:
        cal.write(out_dir, report)
    res.wall_time_s = time.perf_counter() - t0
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


def synthetic_runs(
    damper,
    specs,
    out_dir,
    sample_rate_hz,
    cycles=3,
    settle_cycles=3,
    noise_force_N=0.0,
    noise_force_rel=0.0,
    noise_x_mm=0.0,
    delay_s=0.0,
    offset_N=0.0,
    seed=0,
    margin_mm=5.0,
    prefix="",
):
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
        res = damper.simulate(ts, xs, vs, rtol=1e-6, atol_bar=1e-5, name=s.name, outputs=("F",))
        keep = t >= (settle_cycles - 0.5) / f
        x = off * 1e-3 + A * np.sin(w * t)
        F = res.F
        sdF = noise_force_N + noise_force_rel * float(np.ptp(F[keep]))
        xm = (x + rng.normal(0, noise_x_mm * 1e-3, x.shape)) if noise_x_mm else x
        Fm = F + offset_N + (rng.normal(0, sdF, F.shape) if sdF else 0.0)
        p = out / f"{prefix}{s.name}_{sample_rate_hz:g}Hz.csv"
        tk = t[keep] - t[keep][0]
        np.savetxt(
            p,
            np.column_stack([tk, xm[keep] * 1e3, Fm[keep]]),
            delimiter=",",
            header="time_s,displacement_mm,force_N",
            comments="",
            fmt="%.12g",
        )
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
            hdr.append(
                f"Force-channel delay of the measurement (not a damper value, not written): "
                f"{result.delay_s * 1e3:.3f} ms."
            )
        if result.offset_N is not None:
            hdr.append(
                f"Force-channel offset of the measurement (load-cell zero; not a damper value, "
                f"not written): {result.offset_N:+.2f} N."
            )
        src = data.get("damper", {}).get("source", "")
        data.setdefault("damper", {})["source"] = (
            src + "; " if src else ""
        ) + "calibrated values: damperlab calibrate (see header)"
    try:  # the source file's comments carry the provenance of its numbers: keep them
        text = toml_update(Path(defn.file).read_text(encoding="utf-8"), data, "\n".join(hdr))
        if tomllib.loads(text) != data:
            raise ValueError("not round-tripped")
    except (OSError, ValueError):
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


def write_report(res: CalibrationResult, out: Path, fvc=None) -> Path:
    """``report.html`` and its PNGs: loops and time overlays per run (measured, model, FVC;
    interactive in the page), the metrics table with the ratio to the FVC, the fitted
    values, the correlations, the FVC table (``fvc``: the training runs' table, gas
    force removed) and the calibrated damper's parameters."""
    import html

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from . import report as rep
    from .report.plot import interactive as ia
    from .report.plot import loops

    out = Path(out)
    figs = []
    views = []
    for role in ("train", "holdout"):
        for r, F, Ff in res.series[role]:
            x = r.x_scored
            stem = f"{role}_{r.name}".replace("/", "_").replace("#", "_")
            figs.append(
                loops.loop_pair(
                    x,
                    F,
                    r.v_scored,
                    out / f"{stem}_loops.png",
                    title=f"{role}: {r.name} (model = calibrated)",
                    overlays=[("measured", x, r.F, r.v_scored, "k-"), ("FVC + gas", x, Ff, r.v_scored, "C3--")],
                )
            )
            figs.append(
                loops.time_overlay(
                    r.t_scored,
                    [("measured", r.F, "k-"), ("model", F, "C0-"), ("FVC + gas", Ff, "C3--")],
                    out / f"{stem}_time.png",
                    title=f"{role}: {r.name}",
                )
            )
            overlays = [("measured", x, r.F, r.v_scored, "k-"), ("FVC + gas", x, Ff, r.v_scored, "C3--")]
            loop = ia.loop_pair(x, F, r.v_scored, title=f"{role}: {r.name} (model = calibrated)", overlays=overlays)
            series = [("measured", r.F, "k-"), ("model", F, "C0-"), ("FVC + gas", Ff, "C3--")]
            views.append((f"{stem}_loops", ia.embed(loop)))
            views.append((f"{stem}_time", ia.embed(ia.time_overlay(r.t_scored, series, title=f"{role}: {r.name}"))))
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

    prow = [
        {
            "k": k,
            **res.intervals[k],
            "nom": res.nominal[k],
            "b": res.bounds[k],
            "flag": "; ".join(res.flags[k]) or "identifiable",
        }
        for k in res.parameters
    ]
    ptab = rep.table(
        prow,
        [
            ("value", lambda r: r["k"]),
            ("nominal", lambda r: f"{r['nom']:.4g}"),
            ("fitted", lambda r: f"{r['value']:.5g}"),
            ("95% low", lambda r: f"{r['low']:.4g}"),
            ("95% high", lambda r: f"{r['high']:.4g}"),
            ("+- %", lambda r: f"{r['rel_halfwidth'] * 100:.3g}"),
            ("fit range", lambda r: f"[{r['b'][0]:g}, {r['b'][1]:g}]"),
            ("status", lambda r: r["flag"]),
        ],
    )
    mrows = []
    for role in ("train", "holdout"):
        for m, f in zip(res.metrics[role], res.fvc_metrics[role]):
            mrows.append({"role": role, **m, "f": f})
    mtab = rep.table(
        mrows,
        [
            ("run", lambda r: f"{r['run']} ({r['role']})"),
            ("model MAE N", lambda r: f"{r['mae_N']:.1f}"),
            ("model RMSE N", lambda r: f"{r['rmse_N']:.1f}"),
            ("model radial SD", lambda r: f"{r['radial_sd']:.4f}"),
            ("FVC MAE N", lambda r: f"{r['f']['mae_N']:.1f}"),
            ("FVC RMSE N", lambda r: f"{r['f']['rmse_N']:.1f}"),
            ("FVC radial SD", lambda r: f"{r['f']['radial_sd']:.4f}"),
            ("ratio model/FVC", lambda r: f"{r['radial_sd_ratio_to_fvc']:.3f}"),
        ],
    )
    d = res.delay_s
    intro = (
        f"<p>Definition <code>{html.escape(rep.file_name(res.settings['file']))}</code>; calibrated file "
        f"<code>{html.escape(rep.file_name(res.calibrated_file))}</code>. {res.n_evaluations} model evaluations "
        f"({res.n_model_runs} run simulations) on {html.escape(res.scheduler)}. Loss soft_l1, f_scale "
        f"{F_SCALE:g} of each run's force range; radial weight {res.settings['radial_weight']:g}. "
        + (f"Fitted force-channel delay {d * 1e3:.2f} ms (applied to model and FVC alike). " if d is not None else "")
        + (
            f"Fitted force-channel offset {res.offset_N:+.2f} N (the load-cell zero; added to the model on "
            "every run, holdout included; the FVC, built from the measured forces, carries it already). "
            if res.offset_N is not None
            else ""
        )
        + "Intervals are Jacobian-based (cov = s^2 (J^T J)^-1); they ignore the correlation of "
        "the residuals in time and are lower bounds on the real uncertainty. The FVC is built from the "
        "training runs by the peak-velocity method, each with the calibrated model's gas force removed, "
        "and predicts every run with that run's gas force added.</p>"
    )
    sections = [
        ("Summary", intro),
        ("Parameters", ptab),
        ("Metrics", mtab),
        ("Correlation", rep.img(out / "correlation.png")),
    ]
    sections += views
    if fvc is not None:
        sections.append(("Force-velocity table (FVC) of the training runs", rep.fvc_table(fvc)))
    sections.append((f"Parameters of {res.definition.name} (calibrated)", rep.parameters(res.definition)))
    path = out / "report.html"
    path.write_text(rep.page("damperlab calibration report", sections))
    return path


# --------------------------------------------------------------------------
# Campaigns and validation
# --------------------------------------------------------------------------


def read_campaign_runs(campaign, data_dir=None) -> dict:
    """A campaign TOML (:func:`damperlab.fvc.read_campaign`), or a clear error when it is not one."""
    from .fvc import read_campaign

    camp = read_campaign(campaign, data_dir=data_dir)
    if camp is None:
        raise DamperlabError(f"{campaign}: not a campaign (a TOML file with a [campaign] table and [[runs]])")
    return camp


def _setting_label(setting: dict) -> str:
    return (
        ", ".join(f"{k}={v:g}" if isinstance(v, (int, float)) else f"{k}={v}" for k, v in sorted(setting.items()))
        or "(the definition's own)"
    )


def _setting_of(item) -> dict:
    """Adjuster setting of a campaign-run dict: its ``setting``, else ``set`` without ``gas.*``."""
    if "setting" in item:
        return dict(item["setting"])
    return {k: v for k, v in (item.get("set") or {}).items() if not k.startswith("gas.")}


def repeatability_floor(run: Run) -> dict:
    r"""How well the run's own mean cycle predicts it: the floor no model can beat.

    The scored record is cut into whole cycles at the displacement's rising
    mid-stroke crossings (:func:`damperlab.io.measured.cycle_bounds`, refined
    to crossing times :math:`t_c` by linear interpolation).  A sample at
    :math:`t_k` in cycle ``c`` gets the phase
    :math:`\phi_k = (t_k - t_c)/(t_{c+1} - t_c)`; each cycle's force is
    interpolated onto a common phase grid of ``M`` points (``M`` = the
    median cycle length), the grid values are averaged over cycles (saturated
    samples left out) into the mean cycle :math:`\bar F(\phi)`, which is
    interpolated back (periodically) to every sample.  Then

    .. math::

        \mathrm{RMS}_{floor} = \sqrt{\tfrac1N \sum_k (F_k - \bar F(\phi_k))^2}

    and the radial SD of the measured loop with :math:`\bar F` as the model
    (:func:`damperlab.metrics.radial_sd`).  With ``n`` cycles the RMS is
    :math:`\sqrt{(n-1)/n}` of the cycle-to-cycle scatter (the mean includes
    each cycle).

    Returns
    -------
    dict
        ``rmse_N``, ``radial_sd``, ``n_cycles``; the values are None with fewer
        than two whole cycles.
    """
    x, F, ok, t = run.x_scored, run.F, run.ok, run.t_scored
    b = cycle_bounds(x)
    if len(b) < 3:
        return {"rmse_N": None, "radial_sd": None, "n_cycles": max(len(b) - 1, 0)}
    # crossing times to a fraction of a sample (a whole-sample phase error is
    # dF/dt / f_s, far above the noise at a few hundred samples per cycle)
    mid = 0.5 * (x.max() + x.min())
    tc = []
    for i in b:
        tci = float(t[i])
        for k in (i - 1, i, i + 1):
            if 0 <= k < len(x) - 1 and x[k] <= mid < x[k + 1]:
                tci = float(t[k] + (mid - x[k]) / (x[k + 1] - x[k]) * (t[k + 1] - t[k]))
                break
        tc.append(tci)
    tc = np.array(tc)
    M = int(np.median(np.diff(b)))
    grid = (np.arange(M) + 0.5) / M
    sel = np.flatnonzero((t >= tc[0]) & (t < tc[-1]))
    cidx = np.clip(np.searchsorted(tc, t[sel], side="right") - 1, 0, len(tc) - 2)
    ph = (t[sel] - tc[cidx]) / (tc[cidx + 1] - tc[cidx])
    rows = []
    for c in range(len(tc) - 1):
        k = cidx == c
        good = ok[sel][k]
        if good.sum() < 0.5 * k.sum():
            continue
        row = np.interp(grid, ph[k][good], F[sel][k][good], period=1.0)
        # phases of the grid with no valid sample nearby stay unknown
        near = np.interp(grid, ph[k], good.astype(float), period=1.0) > 0.5
        rows.append(np.where(near, row, np.nan))
    if len(rows) < 2:
        return {"rmse_N": None, "radial_sd": None, "n_cycles": len(rows)}
    with np.errstate(all="ignore"):
        mean = np.nanmean(np.array(rows), axis=0)
    okg = np.isfinite(mean)
    Fbar = np.interp(ph, grid[okg], mean[okg], period=1.0)
    k = ok[sel]
    x_s, F_s, Fb = x[sel][k], F[sel][k], Fbar[k]
    return {
        "rmse_N": metrics.rmse(Fb, F_s),
        "radial_sd": metrics.radial_sd(x_s, Fb, x_s, F_s),
        "n_cycles": int(len(tc) - 1),
    }


def _resolve_holdout(f, camp):
    p = Path(f)
    if not p.is_absolute() and not p.is_file():
        q = Path(camp["data_dir"]) / p
        if q.is_file():
            return q
    return p


def validate(
    campaign,
    holdout=(),
    mode="run",
    data_dir=None,
    overrides=None,
    read=None,
    fit=None,
    out_dir=None,
    report=True,
    bands=True,
    force=False,
) -> dict:
    r"""Validate the physical model against the FVC on runs it was not fitted to.

    Folds:

    - without ``holdout``, ``mode="run"``: leave one run out; ``mode="setting"``:
      leave out all runs of one adjuster setting (runs that differ only in gas
      charge share a setting);
    - with ``holdout`` (``[(file, {settings}), ...]``): train once on the whole
      campaign and predict each holdout run at the settings given for it; a
      holdout that is also in the campaign is removed from training
      (``removed_from_training``).

    For each held-out run, the physical model (:class:`Calibration` fitted to
    the training runs, the run's own settings) and the FVC built by the peak-
    velocity method from the training runs *with the same setting*, each with
    its own gas force removed and the held-out run's added (the calibrated
    model's ``gas_force()`` at the held-out run's preload), are scored against
    the measured force, with the repeatability floor
    (:func:`repeatability_floor`) beside them.  Without a training run of that
    setting the FVC is ``None`` and ``fvc_source`` says why.

    Parameters
    ----------
    campaign : str or Path
        Campaign TOML (:func:`damperlab.fvc.read_campaign`).
    holdout : sequence of (path, dict) or (path, dict, columns)
        Each run's settings, and optionally its own column mapping (a mapping
        string or dict; default: ``read.columns``).
    mode : {"run", "setting"}
    data_dir : str or Path, optional
        Overrides the campaign's ``data_dir``.
    overrides : dict or list of str, optional
        Changes to the campaign's definition for every run (``--set``).
    read, fit : ReadOptions, FitOptions
    out_dir : str or Path, optional
        Writes ``validation.json``, ``validation.csv`` and (``report``) ``report.html``
        (:func:`write_validation`); a folder with files damperlab did not write is
        refused before the folds run.
    bands : bool
        Draw the 95 % force band of the physical prediction (one model run
        per shared value and held-out run).
    force : bool
        Write into a folder with files damperlab did not write (they are kept).

    Returns
    -------
    dict
        ``{"runs": [{"file", "settings", "physical", "fvc", "floor", "fvc_source", ...}], ...}``
    """
    if out_dir is not None:
        outputs.check_folder(out_dir, "validate", force)  # refuse before the folds, not after
    camp = read_campaign_runs(campaign, data_dir)
    items = camp["runs"]
    read = read or ReadOptions()
    fit = fit or FitOptions()
    if mode not in ("run", "setting"):
        raise DamperlabError(f"validate: mode={mode!r}: must be 'run' or 'setting'")
    folds = []  # (train items, held-out items, removed names)
    if holdout:
        hold = []
        for f, st, *rest in holdout:
            p = _resolve_holdout(f, camp)
            if not p.is_file():
                raise DamperlabError(f"--holdout {f}: no such file")
            hold.append(
                dict(
                    file=str(p),
                    name=p.stem,
                    set=dict(st or {}),
                    setting={k: v for k, v in (st or {}).items() if not k.startswith("gas.")},
                    **({"columns": rest[0]} if rest and rest[0] is not None else {}),
                )
            )
        held = {Path(h["file"]).resolve() for h in hold}
        train = [it for it in items if Path(it["file"]).resolve() not in held]
        removed = [it["name"] for it in items if Path(it["file"]).resolve() in held]
        # a holdout that is in the campaign keeps the campaign's setting identity for the FVC
        for h in hold:
            same = [it for it in items if Path(it["file"]).resolve() == Path(h["file"]).resolve()]
            if same and not h["set"]:
                h["set"], h["setting"] = dict(same[0]["set"]), _setting_of(same[0])
        folds.append((train, hold, removed))
    elif mode == "run":
        for i, it in enumerate(items):
            folds.append(([x for j, x in enumerate(items) if j != i], [it], []))
    else:
        keys = []
        for it in items:
            s = json.dumps(_setting_of(it), sort_keys=True, default=str)
            if s not in keys:
                keys.append(s)
        for s in keys:
            inn = [it for it in items if json.dumps(_setting_of(it), sort_keys=True, default=str) == s]
            folds.append(([it for it in items if it not in inn], inn, []))
    for train, _, _ in folds:
        if not train:
            raise DamperlabError(
                f"{campaign}: a fold has no training run left (the campaign needs "
                "at least two runs, or two settings with --mode setting)"
            )
    rows, plots, tables = [], [], []
    definition = None
    for train, hold, removed in folds:
        cal = Calibration(camp["damper"], overrides, read=read, fit=fit)
        definition = definition or cal.base.definition
        cal.prepare(train)
        res = cal.fit()
        hruns = _as_runs(hold, read)
        if bands:
            Fp, Bp = cal.predict(hruns, band=True)
        else:
            Fp, Bp = cal.predict(hruns), [None] * len(hruns)
        for h, r, F, B in zip(hold, hruns, Fp, Bp):
            k = r.ok
            x = r.x_scored[k]
            phys = metrics.compare(x, F[k], x, r.F[k])
            st = _setting_of(h)
            same = [
                (it, tr)
                for it, tr in zip(train, cal.train)
                if json.dumps(_setting_of(it), sort_keys=True, default=str)
                == json.dumps(st, sort_keys=True, default=str)
            ]
            if same:
                table = cal.fvc_from([tr for _, tr in same], method="build")
                Ff = cal.fvc_predict(r, table)
                fvc = metrics.compare(x, Ff[k], x, r.F[k])
                how = "peak-velocity" if len(same) > 1 else "loop-averaged (one run)"
                src = (
                    f"{how} FVC from training run(s) {', '.join(it['name'] for it, _ in same)} "
                    f"(setting {_setting_label(st)}), each with its own gas force removed; this run's "
                    f"gas force {cal.gas(r):.2f} N added (model gas_force() at its preload)"
                )
            else:
                table, Ff, fvc = None, None, None
                src = f"no training run has the setting {_setting_label(st)}: no FVC can be built for it"
            fl = repeatability_floor(r)
            rows.append(
                {
                    "file": r.file,
                    "run": r.name,
                    "measured_temperature": r.T is not None,
                    "settings": dict(h.get("set") or {}),
                    "setting": st,
                    "physical": phys,
                    "fvc": fvc,
                    "floor": {"rmse_N": fl["rmse_N"], "radial_sd": fl["radial_sd"]},
                    "floor_cycles": fl["n_cycles"],
                    "fvc_source": src,
                    "force_range_N": float(np.ptp(r.F[k])),
                    "training": [it["name"] for it in train],
                    "removed_from_training": r.name in removed,
                    "parameters": res.parameters,
                    "flags": {n: bool(v) for n, v in res.flags.items()},
                    "rod": res.settings.get("rod"),
                    "delay_s": res.delay_s,
                    "offset_N": res.offset_N,
                    "band_rms_N": float(np.sqrt(np.mean(B[k] ** 2))) if B is not None else None,
                }
            )
            plots.append((r, F, Ff, B))
            tables.append(table)
    out = {
        "campaign": str(campaign),
        "damper": camp["damper"],
        "mode": "holdout" if holdout else mode,
        "runs": rows,
        "temperature": (
            "each run's temperature column where it has one (thermal.mode = measured, through thermal.lag_s), else the definition's"
            if read.measured_temperature
            else "the definition's"
        ),
    }
    if out_dir is not None:
        write_validation(out, plots, out_dir, report, force, definition=definition, tables=tables)
    return out


def write_validation(out: dict, plots, out_dir, report=True, force=False, definition=None, tables=None):
    """``validation.json``, ``validation.csv`` and (``report``) ``report.html`` with loops per held-out run,
    each held-out run's FVC table (``tables``, None where none could be built) and the
    parameters of the campaign's ``definition``.

    Through :class:`damperlab.outputs.OutputFolder` (command ``validate``): a rerun
    replaces the last validation's files and drops its stale ones; a folder with
    files damperlab did not write is refused unless ``force`` (they are kept).
    """
    folder = Path(out_dir)
    with outputs.OutputFolder(folder, "validate", force=force) as of:
        _write_validation_files(out, plots, of.stage, folder, report, definition, tables)
    return folder


def _write_validation_files(out: dict, plots, o: Path, folder: Path, report, definition=None, tables=None):
    import csv

    (o / "validation.json").write_text(json.dumps(jsonable(out), indent=2))
    cols = [
        "run",
        "file",
        "settings",
        "physical_mae_N",
        "physical_rmse_N",
        "physical_radial_sd",
        "fvc_mae_N",
        "fvc_rmse_N",
        "fvc_radial_sd",
        "floor_rmse_N",
        "floor_radial_sd",
        "force_range_N",
        "fvc_source",
    ]
    with open(o / "validation.csv", "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(cols)
        for r in out["runs"]:
            f = r["fvc"] or {}
            w.writerow(
                [
                    r["run"],
                    r["file"],
                    json.dumps(r["settings"]),
                    r["physical"]["mae_N"],
                    r["physical"]["rmse_N"],
                    r["physical"]["radial_sd"],
                    f.get("mae_N", ""),
                    f.get("rmse_N", ""),
                    f.get("radial_sd", ""),
                    r["floor"]["rmse_N"],
                    r["floor"]["radial_sd"],
                    r["force_range_N"],
                    r["fvc_source"],
                ]
            )
    if report:
        _validation_report(out, plots, o, definition, tables or [None] * len(plots))
        out["report"] = str(folder / "report.html")
        (o / "validation.json").write_text(json.dumps(jsonable(out), indent=2))


def _validation_report(out, plots, o: Path, definition, tables) -> Path:
    import html

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from . import report as rep
    from .report.plot import interactive as ia

    sections = []

    def fmt(v, f=".1f"):
        return "-" if v is None else format(v, f)

    rows = out["runs"]
    tab = rep.table(
        rows,
        [
            ("run", lambda r: html.escape(r["run"])),
            ("settings", lambda r: html.escape(_setting_label(r["settings"]))),
            ("physical RMSE N", lambda r: fmt(r["physical"]["rmse_N"])),
            ("physical radial SD", lambda r: fmt(r["physical"]["radial_sd"], ".4f")),
            ("FVC RMSE N", lambda r: fmt((r["fvc"] or {}).get("rmse_N"))),
            ("FVC radial SD", lambda r: fmt((r["fvc"] or {}).get("radial_sd"), ".4f")),
            ("floor RMSE N", lambda r: fmt(r["floor"]["rmse_N"])),
            ("floor radial SD", lambda r: fmt(r["floor"]["radial_sd"], ".4f")),
            ("95% band RMS N", lambda r: fmt(r["band_rms_N"])),
            ("FVC source", lambda r: html.escape(r["fvc_source"])),
        ],
    )
    intro = (
        f"<p>Campaign <code>{html.escape(rep.file_name(out['campaign']))}</code>, damper "
        f"<code>{html.escape(rep.file_name(out['damper']))}</code>, mode {out['mode']}. Each held-out run is predicted "
        "by the physical model fitted to the other runs and by the FVC built from the training runs of the "
        "same setting (gas force removed per run, the held-out run's added). The floor is the run's own "
        "mean cycle. The shaded band is the 95% force band of the physical model from the intervals of the "
        f"shared values. Oil temperature: {html.escape(out['temperature'])}.</p>"
    )
    sections += [("Summary", intro), ("Held-out runs", tab)]
    for _row, (r, F, Ff, B) in zip(rows, plots):
        k = r.ok
        fig, axs = plt.subplots(1, 2, figsize=(11, 4.2))
        x = r.x_scored * 1e3
        v = r.v_scored
        for ax, abscissa, lab in ((axs[0], x, "displacement (mm)"), (axs[1], v, "velocity (m/s)")):
            ax.plot(abscissa[k], r.F[k], "k.", ms=1.5, label="measured")
            if B is not None:
                ax.plot(abscissa, F + B, "C0:", lw=0.6)
                ax.plot(abscissa, F - B, "C0:", lw=0.6, label="95% band")
            ax.plot(abscissa, F, "C0-", lw=0.9, label="physical")
            if Ff is not None:
                ax.plot(abscissa, Ff, "C3--", lw=0.9, label="FVC + gas")
            ax.set_xlabel(lab)
            ax.set_ylabel("force (N)")
            ax.grid(alpha=0.3)
        axs[0].legend(fontsize=8)
        fig.suptitle(f"held out: {r.name}")
        fig.tight_layout()
        png = o / f"holdout_{r.name}.png".replace("#", "_")
        fig.savefig(png, dpi=100)
        plt.close(fig)
        panels = []
        for abscissa, lab in ((x, "displacement (mm)"), (v, "velocity (m/s)")):
            curves = [("measured", abscissa[k], r.F[k], "k.")]
            if B is not None:
                curves += [("95% band", abscissa, F + B, "C0:"), ("95% band", abscissa, F - B, "C0:")]
            curves.append(("physical", abscissa, F, "C0-"))
            if Ff is not None:
                curves.append(("FVC + gas", abscissa, Ff, "C3--"))
            panels.append(ia.xy(curves, lab, "force (N)", f"held out: {r.name}" if not panels else ""))
        sections.append((r.name, ia.embed(ia.grid(panels))))
    for (r, *_), table in zip(plots, tables):
        if table is not None:
            sections.append((f"FVC for {r.name} (training runs of its setting)", rep.fvc_table(table)))
    if definition is not None:
        sections.append((f"Parameters of {definition.name} (before fitting)", rep.parameters(definition)))
    path = o / "report.html"
    path.write_text(rep.page("damperlab validation report", sections))
    return path
