# SPDX-License-Identifier: Apache-2.0
r"""The force-velocity curve (FVC): the table model damperlab is compared with.

Vehicle models (thesis fig. 1.1) describe a damper by a piecewise-linear table
of force against velocity, with velocity in mm/s.  The table excludes the gas
force; on a rig it is added as a constant (thesis 3.4.1):

.. math::

    F(v) = F_{table}(1000\,v) + F_{gas}, \qquad
    F_{gas} = -(p_{gas} - p_{atm}) A_{rod} < 0

(damperlab's convention: F positive in tension, so the gas force that pushes
the rod out is negative).

Tables are built from sine runs by the peak-velocity method
(:meth:`FVC.from_peak_velocity`) or, from one continuous run, by averaging the
two branches of the F-v loop (:meth:`FVC.from_continuous`), with each run's own
gas force removed (:func:`build` says from where: a dyno summary, a given
number, a definition or campaign at each run's preload, or
:func:`estimate_gas_force`), or imported from external curves
(:meth:`FVC.from_curves`).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .errors import MeasurementError

__all__ = ["FVC", "MERGE_REL_TOL", "PEAK_FRACTION", "estimate_gas_force", "read_curves"]

#: Table points whose velocities differ by less than this fraction are averaged.
MERGE_REL_TOL = 0.01
#: Half-strokes whose peak speed is below this fraction of the run's peak speed
#: in that direction (partial strokes at the ends of a record) are ignored.
PEAK_FRACTION = 0.95


def _get(run, key):
    if isinstance(run, dict):
        return np.asarray(run[key], dtype=float)
    return np.asarray(getattr(run, key), dtype=float)


def _opt(run, key):
    if isinstance(run, dict):
        return run.get(key)
    return getattr(run, key, None)


def _stroke_peaks(v, F, valid=None):
    """Per half-stroke peak speed and the force at that sample.

    Half-strokes are maximal runs of samples with the same sign of ``v``
    (zeros end a stroke).  Returns arrays ``(v_peak, F_at_peak)`` for rebound
    (v > 0) and compression (v < 0), keeping strokes whose peak ``|v|`` is at
    least :data:`PEAK_FRACTION` of the largest one in that direction and, with
    ``valid``, whose peak sample is valid.  Of equal speeds in one stroke the
    last sample is its peak.

    One pass over the samples for both directions: the runs of one sign start
    where ``sign(v)`` changes, ``numpy.maximum.reduceat`` gives each run's top
    speed, and each run's last sample at that speed is its peak.
    """
    sgn = np.sign(v)
    n = sgn.size
    starts = np.flatnonzero(np.concatenate(([n > 0], sgn[1:] != sgn[:-1])))
    spd = np.abs(v)
    peak = np.zeros(starts.size, dtype=np.intp)  # sample of peak speed per run
    if starts.size:
        lens = np.diff(np.append(starts, n))
        at = np.flatnonzero(spd == np.repeat(np.maximum.reduceat(spd, starts), lens))
        run = np.repeat(np.arange(starts.size), lens)[at]
        last = np.ones(run.size, dtype=bool)  # the last sample at the top speed of its run
        last[:-1] = run[1:] != run[:-1]
        peak[run[last]] = at[last]
    out = {}
    for d in (1.0, -1.0):
        pk = peak[sgn[starts] == d]  # runs of NaN (sign NaN) or zeros are no stroke
        if not pk.size:
            out[d] = (np.zeros(0), np.zeros(0))
            continue
        keep = spd[pk] >= PEAK_FRACTION * spd[pk].max()
        if valid is not None:
            keep &= np.asarray(valid, bool)[pk]
        out[d] = (v[pk[keep]], F[pk[keep]])
    return out


LBF_N = 4.4482216152605  # N per lbf (exact by definition of the pound-force)
IN_M = 0.0254  # m per inch (exact)


def estimate_gas_force(x, v, F, valid=None) -> dict:
    r"""Gas force of a run estimated from its reversal points, N.

    At a reversal (a sign change of ``v``, the ends of the stroke) no oil
    flows through the valves, so the force is the gas force plus the seal
    friction plus the odd terms of the acceleration (inertia):

    .. math::

        F_{top} = F_{gas}(x_{top}) + F_{fr,top} + m a_{top}, \qquad
        F_{bot} = F_{gas}(x_{bot}) + F_{fr,bot} + m a_{bot}.

    The estimate is the average of the mean force at the top reversals and the
    mean force at the bottom ones, each reversal's force linearly interpolated
    to ``v = 0`` between the two samples that bracket it:

    .. math::

        \hat F_{gas} = \tfrac12 (\bar F_{top} + \bar F_{bot}).

    For a symmetric friction band (the same :math:`F_c` turning from one sign to
    the other at each end) and a symmetric acceleration (a sine or a
    slider-crank at its two dead centres) the friction and inertia terms cancel,
    and the gas force is taken at the middle of the stroke to first order in
    its spring rate.  The mean of the whole loop would not do: it carries the
    asymmetry of the rebound and compression valves.  docs/calibration.md
    gives the error measured on simulated runs of known gas force.

    Parameters
    ----------
    x, v, F : array_like
        The run (``x`` in m, ``v`` in m/s, ``F`` in N).
    valid : array_like of bool, optional
        Samples to use; a reversal next to an invalid sample is skipped.

    Returns
    -------
    dict
        ``gas_force_N``, ``top_N``, ``bottom_N`` (the two means), ``reversals``
        (how many were used), ``method``.
    """
    x, v, F = (np.asarray(a, float) for a in (x, v, F))
    ok = np.ones(v.shape, bool) if valid is None else np.asarray(valid, bool)
    i = np.nonzero((np.sign(v[:-1]) != np.sign(v[1:])) & (v[:-1] != 0) & ok[:-1] & ok[1:])[0]
    if i.size == 0:
        raise ValueError("the run has no velocity reversal to estimate the gas force from")
    w = v[i] / (v[i] - v[i + 1])  # fraction of the step to v = 0
    Fr = F[i] + w * (F[i + 1] - F[i])
    top = v[i] > 0  # extension ends: top of the stroke
    if not (top.any() and (~top).any()):
        raise ValueError("the run needs reversals at both ends of the stroke to estimate the gas force")
    ft, fb = float(Fr[top].mean()), float(Fr[~top].mean())
    return dict(
        gas_force_N=0.5 * (ft + fb),
        top_N=ft,
        bottom_N=fb,
        reversals=int(i.size),
        method="mean of the forces at the top and at the bottom velocity reversals",
    )


def read_curves(path, setting=None):
    """Force-velocity curves from a CSV: a manufacturer's chart or a dyno program's export.

    Columns (header names, case-insensitive): ``direction`` (``rebound`` or
    ``compression``), optionally ``setting``, a velocity column
    ``velocity_in_per_s``, ``velocity_m_s`` or ``velocity_mm_s`` and a force
    column ``force_lbf``, ``force_N`` or ``force_kN``.  The signs in the file do
    not matter: a rebound point becomes ``(+|v|, +|F|)`` and a compression
    point ``(-|v|, -|F|)`` (damperlab's convention, rebound in tension).

    Returns
    -------
    dict
        ``{setting: (velocity_m_s, force_N)}``, each sorted by velocity, with
        duplicate velocities averaged and ``(0, 0)`` included.
    """
    from .io.measured import read_table, to_float

    file = str(path)
    header, cells, lineno = read_table(path)
    low = [h.strip().lower() for h in header]
    vel = {"velocity_in_per_s": IN_M, "velocity_in_s": IN_M, "velocity_m_s": 1.0, "velocity_mm_s": 1e-3}
    frc = {"force_lbf": LBF_N, "force_n": 1.0, "force_kn": 1e3}

    def pick(table, what):
        hit = [(k, low.index(k)) for k in table if k in low]
        if not hit:
            raise MeasurementError(file, 1, None, f"no {what} column; expected one of " + ", ".join(table))
        return table[hit[0][0]], hit[0][1]

    sv, iv = pick(vel, "velocity")
    sf, jf = pick(frc, "force")
    if "direction" not in low:
        raise MeasurementError(file, 1, None, "no 'direction' column (rebound/compression)")
    d = np.char.lower(np.char.strip(cells[:, low.index("direction")]))
    bad = ~np.isin(d, ["rebound", "compression"])
    if bad.any():
        k = int(np.argmax(bad))
        raise MeasurementError(
            file,
            int(lineno[k]),
            header[low.index("direction")],
            f"direction must be 'rebound' or 'compression', got {d[k]!r}",
        )
    sets = np.char.strip(cells[:, low.index("setting")]) if "setting" in low else np.full(d.shape, "")
    vals_v = np.abs(to_float(file, cells[:, iv], lineno, header[iv])) * sv
    vals_f = np.abs(to_float(file, cells[:, jf], lineno, header[jf])) * sf
    sgn = np.where(d == "rebound", 1.0, -1.0)
    out = {}
    names = list(dict.fromkeys(sets.tolist()))
    if setting is not None:
        if setting not in names:
            raise MeasurementError(
                file, None, "setting", f"no setting {setting!r}; the file has " + ", ".join(repr(n) for n in names)
            )
        names = [setting]
    for n in names:
        m = sets == n
        vv = np.append(sgn[m] * vals_v[m], 0.0)
        ff = np.append(sgn[m] * vals_f[m], 0.0)
        u, inv = np.unique(vv, return_inverse=True)
        out[n] = (u, np.bincount(inv, ff) / np.bincount(inv))
    return out


class FVC:
    r"""Piecewise-linear force-velocity table.

    Parameters
    ----------
    velocity_mm_s : array_like
        Table velocities, mm/s, strictly increasing (negative = compression).
    force_N : array_like
        Table forces, N, without the gas force.
    gas_force_N : float, optional
        Constant force added on the rig, N (negative in damperlab's convention).
    extrapolation : {"linear", "clamp"}, optional
        Outside the table: continue the first/last segment (default; a table
        that stops short of the run keeps its slope, as a viscous damper
        would), or hold the end force.
    meta : dict, optional
        Provenance (how the table was built).

    Notes
    -----
    :meth:`force` evaluates
    :math:`F(v) = F_k + (F_{k+1} - F_k)\frac{1000 v - v_k}{v_{k+1} - v_k} + F_{gas}`
    on the segment ``k`` that contains ``1000 v`` (mm/s).
    """

    def __init__(self, velocity_mm_s, force_N, gas_force_N=0.0, extrapolation="linear", meta=None):
        v = np.asarray(velocity_mm_s, dtype=float).ravel()
        f = np.asarray(force_N, dtype=float).ravel()
        if v.shape != f.shape:
            raise ValueError(f"velocity_mm_s has {v.size} points, force_N has {f.size}")
        if v.size < 2:
            raise ValueError("an FVC needs at least 2 points")
        if not (np.isfinite(v).all() and np.isfinite(f).all()):
            raise ValueError("FVC points must be finite")
        if np.any(np.diff(v) <= 0):
            k = int(np.argmax(np.diff(v) <= 0))
            raise ValueError(
                f"FVC velocities must be strictly increasing: point {k + 1} ({v[k + 1]:g} mm/s) follows {v[k]:g} mm/s"
            )
        if extrapolation not in ("linear", "clamp"):
            raise ValueError("extrapolation must be 'linear' or 'clamp'")
        self.velocity_mm_s = v
        self.force_N = f
        self.gas_force_N = float(gas_force_N)
        self.extrapolation = extrapolation
        self.meta = dict(meta or {})

    def __repr__(self):
        return (
            f"FVC({self.velocity_mm_s.size} points, {self.velocity_mm_s[0]:g}.."
            f"{self.velocity_mm_s[-1]:g} mm/s, gas_force_N={self.gas_force_N:g})"
        )

    # ------------------------------------------------------------ evaluation
    def table_force(self, v_m_s):
        """Table force at ``v_m_s`` (m/s), N, without the gas force."""
        vm = np.asarray(v_m_s, dtype=float) * 1e3
        vt, ft = self.velocity_mm_s, self.force_N
        f = np.interp(vm, vt, ft)
        if self.extrapolation == "linear":
            lo, hi = vm < vt[0], vm > vt[-1]
            s0 = (ft[1] - ft[0]) / (vt[1] - vt[0])
            s1 = (ft[-1] - ft[-2]) / (vt[-1] - vt[-2])
            f = np.where(lo, ft[0] + s0 * (vm - vt[0]), f)
            f = np.where(hi, ft[-1] + s1 * (vm - vt[-1]), f)
        return f if f.ndim else float(f)

    def force(self, v_m_s):
        """Rig force at velocity ``v_m_s`` (m/s), N: table force + ``gas_force_N``."""
        return self.table_force(v_m_s) + self.gas_force_N

    __call__ = force

    def simulate(self, t, x, v):
        """Force history for an input series (same call shape as the physical model)."""
        return np.asarray(self.force(v), dtype=float)

    # ------------------------------------------------------------ builders
    @classmethod
    def from_peak_velocity(cls, runs, gas_force_N=0.0, **kw) -> FVC:
        r"""Build a table by the peak-velocity method from sine runs.

        For each run and each direction (rebound ``v > 0``, compression
        ``v < 0``) the run is split into half-strokes (runs of samples with one
        sign of v).  In each half-stroke the sample of peak speed is taken,
        giving ``(v_peak, F(v_peak))``; strokes whose peak speed is below
        :data:`PEAK_FRACTION` (95 %) of the run's largest (partial strokes at
        the ends of a record) are ignored.  The point of the run and direction
        is the mean over strokes of ``v_peak`` and of ``F(v_peak) - F_gas``.
        The point ``(0, 0)`` is added (the table excludes the gas force, which
        is all a damper at rest carries).  Points whose velocities differ by
        less than :data:`MERGE_REL_TOL` (1 %) are averaged, e.g. the thesis's
        15 mm @ 6 Hz runs at mid, high and low position.

        At peak velocity the acceleration is zero, so inertia and (for a sine)
        the compressibility lag affect the point least; this is how such
        tables are measured.

        Parameters
        ----------
        runs : iterable
            Objects or dicts with ``t, x, v, F`` (recorded cycles only), and
            optionally ``gas_force_N`` (that run's own gas force, N, at its
            preload; removed instead of the common one) and ``valid`` (bool per
            sample; a stroke whose peak sample is invalid, e.g. a saturated
            load cell, is skipped).
        gas_force_N : float
            Gas force, N, subtracted from the forces of runs that do not carry
            their own, and stored in the table.
        **kw
            Passed to :class:`FVC` (e.g. ``extrapolation``).

        Returns
        -------
        FVC
            ``meta['points']`` lists every run's points before merging.
        """
        pts, gases = [], []
        for i, run in enumerate(runs):
            v, F = _get(run, "v"), _get(run, "F")
            name = run.get("name", str(i)) if isinstance(run, dict) else getattr(run, "name", str(i))
            g = _opt(run, "gas_force_N")
            g = float(gas_force_N if g is None else g)
            gases.append(dict(run=str(name), gas_force_N=g))
            valid = _opt(run, "valid")
            for vp, fp in _stroke_peaks(v, F, valid).values():
                if vp.size:
                    pts.append((float(vp.mean()) * 1e3, float(fp.mean()) - g, str(name), int(vp.size)))
        if not pts:
            raise ValueError("no run has any stroke to take a peak from")
        vv = np.array([p[0] for p in pts] + [0.0])
        ff = np.array([p[1] for p in pts] + [0.0])
        vt, ft = cls._merge(vv, ff)
        meta = dict(
            method="peak_velocity",
            gas_force_N=float(gas_force_N),
            gas_removed=gases,
            points=[dict(velocity_mm_s=p[0], force_N=p[1], run=p[2], strokes=p[3]) for p in pts],
        )
        return cls(vt, ft, gas_force_N, meta=meta, **kw)

    @staticmethod
    def _merge(v, f):
        order = np.argsort(v, kind="stable")
        v, f = v[order], f[order]
        # group consecutive points closer than MERGE_REL_TOL of the larger |v|
        gap = np.diff(v) > MERGE_REL_TOL * np.maximum(np.abs(v[1:]), np.abs(v[:-1]))
        grp = np.concatenate(([0], np.cumsum(gap)))
        n = grp[-1] + 1
        cnt = np.bincount(grp, minlength=n)
        vm = np.bincount(grp, v, n) / cnt
        fm = np.bincount(grp, f, n) / cnt
        # keep the origin exact when it was merged with tiny velocities
        zero = np.nonzero(v == 0.0)[0]
        if zero.size:
            g0 = grp[zero[0]]
            vm[g0], fm[g0] = 0.0, 0.0
        return vm, fm

    @classmethod
    def from_continuous(cls, t, x, v, F, gas_force_N=0.0, n_bins=40, valid=None, **kw) -> FVC:
        r"""Build a table from one continuous run: the mean of the two F-v branches.

        Each sample is on the *accelerating* branch (``v a > 0``, speed rising)
        or the *decelerating* one (``v a < 0``), with ``a = dv/dt`` from
        ``numpy.gradient``.  Velocity is binned: ``n_bins`` equal bins over
        ``[min v, max v]``, split so that 0 is a bin edge.  In each bin and
        branch the mean velocity and mean force are taken; the table point is
        the average of the two branch means (both must be present, else the
        bin is dropped), minus the gas force:

        .. math::

            v_b = \tfrac12(\bar v_{acc} + \bar v_{dec}), \qquad
            F_b = \tfrac12(\bar F_{acc} + \bar F_{dec}) - F_{gas}.

        Averaging the branches cancels the part of the hysteresis that is odd
        in the acceleration (inertia, compressibility lag of a sine).  When the
        run covers both directions the point ``(0, 0)`` is added, as in
        :meth:`from_peak_velocity` (the table excludes the gas force, which is
        all the damper carries at rest); it keeps the kink at ``v = 0`` that the
        bins next to zero would otherwise smear.  Points closer than
        :data:`MERGE_REL_TOL` are averaged.

        Parameters
        ----------
        t, x, v, F : array_like
            The run (``x`` is accepted for call symmetry; not used).
        gas_force_N : float
            The run's gas force, N, removed from the table and stored in it.
        n_bins : int
            Number of velocity bins.
        valid : array_like of bool, optional
            Samples to use (e.g. not saturated); the branch of each sample is
            found on the whole record first.
        **kw
            Passed to :class:`FVC`.
        """
        t = np.asarray(t, float)
        v = np.asarray(v, float)
        F = np.asarray(F, float)
        if not (t.shape == v.shape == F.shape) or t.size < 3:
            raise ValueError("t, v and F must have the same length (at least 3)")
        if n_bins < 2:
            raise ValueError("n_bins must be at least 2")
        acc = np.gradient(v, t)
        branch = np.sign(v * acc)  # +1 accelerating, -1 decelerating
        if valid is not None:
            ok_ = np.asarray(valid, bool)
            v, F, branch = v[ok_], F[ok_], branch[ok_]
        vmin, vmax = float(v.min()), float(v.max())
        if vmin < 0 < vmax:
            n_neg = max(1, int(round(n_bins * -vmin / (vmax - vmin))))
            n_pos = max(1, n_bins - n_neg)
            edges = np.concatenate((np.linspace(vmin, 0.0, n_neg + 1)[:-1], np.linspace(0.0, vmax, n_pos + 1)))
        else:
            edges = np.linspace(vmin, vmax, n_bins + 1)
        nb = edges.size - 1
        b = np.clip(np.searchsorted(edges, v, side="right") - 1, 0, nb - 1)
        means = {}
        for br in (1.0, -1.0):
            m = branch == br
            cnt = np.bincount(b[m], minlength=nb)
            with np.errstate(invalid="ignore", divide="ignore"):
                means[br] = (np.bincount(b[m], v[m], nb) / cnt, np.bincount(b[m], F[m], nb) / cnt, cnt)
        ok = (means[1.0][2] > 0) & (means[-1.0][2] > 0)
        if ok.sum() < 2:
            raise ValueError("fewer than 2 velocity bins hold both branches; is this a periodic run?")
        vb = 0.5 * (means[1.0][0] + means[-1.0][0])[ok] * 1e3
        fb = 0.5 * (means[1.0][1] + means[-1.0][1])[ok] - gas_force_N
        if vb.min() < 0 < vb.max():  # the table carries no force at rest
            vb, fb = np.append(vb, 0.0), np.append(fb, 0.0)
        vb, fb = cls._merge(vb, fb)
        meta = dict(
            method="continuous",
            n_bins=int(n_bins),
            gas_force_N=float(gas_force_N),
            gas_removed=[dict(run="0", gas_force_N=float(gas_force_N))],
        )
        return cls(vb, fb, gas_force_N, meta=meta, **kw)

    @classmethod
    def from_curves(cls, path, setting=None, **kw) -> FVC:
        """An FVC from external force-velocity curves (:func:`read_curves`).

        Such curves exclude the gas force (a chart shows the damping force),
        so the table's ``gas_force_N`` is 0 and nothing was removed;
        :func:`damperlab.compare.compare` adds the definition's gas force.
        ``setting`` chooses the curve when the file holds several.
        """
        curves = read_curves(path, setting)
        if setting is None and len(curves) > 1:
            raise MeasurementError(
                str(path),
                None,
                "setting",
                "the file holds several settings; choose one: " + ", ".join(repr(n) for n in curves),
            )
        name, (vm, fm) = next(iter(curves.items()))
        return cls(
            vm * 1e3,
            fm,
            0.0,
            meta=dict(
                method="imported",
                file=str(path),
                setting=name,
                gas_force_source="none (imported curves)",
                gas_removed=[],
            ),
            **kw,
        )

    # ------------------------------------------------------------ CSV
    def to_csv(self, path):
        """Write ``# gas_force_N = ...`` then ``velocity_mm_s,force_N`` rows
        (:func:`damperlab.io.fvc_csv.write_fvc_csv`)."""
        from .io.fvc_csv import write_fvc_csv

        return write_fvc_csv(
            path,
            self.velocity_mm_s,
            self.force_N,
            self.gas_force_N,
            self.extrapolation,
            source=self.meta.get("gas_force_source", "given"),
            removed=self.meta.get("gas_removed"),
        )

    @classmethod
    def from_csv(cls, path) -> FVC:
        """Read a table written by :meth:`to_csv` (or any CSV with those two columns).

        The comment line ``# gas_force_N = <value>`` sets the gas force (0 when
        absent).  Errors name the row and column
        (:class:`~damperlab.errors.MeasurementError`); see
        :func:`damperlab.io.fvc_csv.read_fvc_csv`.
        """
        from .io.fvc_csv import read_fvc_csv

        d = read_fvc_csv(path)
        extrap = d["extrapolation"]
        return cls(
            d["velocity_mm_s"],
            d["force_N"],
            d["gas_force_N"],
            extrapolation=extrap if extrap in ("linear", "clamp") else "linear",
            meta=dict(file=str(path), **d["meta"]),
        )


#: Module-level spellings of the builders (``fvc.from_peak_velocity(runs, gas)``).
from_peak_velocity = FVC.from_peak_velocity
from_continuous = FVC.from_continuous
from_csv = FVC.from_csv
from_curves = FVC.from_curves


# ------------------------------------------------------------ building from files
def read_campaign(path, data_dir=None) -> dict | None:
    r"""A campaign TOML (``[campaign] damper = ...`` and ``[[runs]]``), or None for a definition.

    A TOML file with a ``[campaign]`` table is a campaign; anything else is a
    damper definition.  ``campaign.damper`` is a built-in name or a path
    relative to the campaign file; ``campaign.data_dir`` (optional, relative
    to the campaign file; default its folder; the argument ``data_dir``
    overrides it) is where run files are looked up.  Each run has ``file``
    (relative to the data folder, or absolute), optional ``columns`` (that
    run's column mapping, e.g. its force sign) and ``[runs.set]`` (definition
    overrides at that run, e.g. ``"gas.preload_bar_gauge" = 3.447``).
    ``campaign.glob`` (optional) adds every matching file of the data folder
    that ``[[runs]]`` does not list.

    **Pattern.**  ``[campaign.pattern]`` with ``regex`` (named groups) and
    ``[campaign.pattern.fields.NAME]`` tables fills ``set`` from each file
    name: for a group ``NAME`` read as the number :math:`r`,

    .. math::  value = offset + direction \cdot scale \cdot r

    (``key`` required; ``scale`` 1, ``offset`` 0, ``direction`` +1 or -1 by
    default).  Groups without a field table are kept as metadata (``meta``);
    a field table with ``setting = true`` and no ``key`` is metadata that
    still tells settings apart (an adjuster the definition has no key for).
    A run's ``setting`` is its ``set`` without the ``gas.*`` keys plus those
    fields: runs with equal ``setting`` differ at most in gas charge.
    A run's own ``[runs.set]`` wins over the pattern.

    Returns
    -------
    dict or None
        ``damper`` (path or built-in name), ``file``, ``data_dir`` and
        ``runs``: a list of dicts with ``file`` (absolute), ``name`` (stem),
        ``set`` (dict), ``setting`` (dict), ``overrides`` (``set`` as ``KEY=VALUE`` strings),
        ``columns`` and ``meta``.
    """
    import re
    import tomllib

    from .errors import DefinitionError

    p = Path(path)
    if p.suffix.lower() != ".toml" or not p.is_file():
        return None
    try:
        data = tomllib.loads(p.read_text(encoding="utf-8"))
    except (OSError, tomllib.TOMLDecodeError) as e:
        raise DefinitionError(str(p), "", None, f"cannot read TOML: {e}") from None
    if "campaign" not in data:
        return None
    camp = data["campaign"]
    if not isinstance(camp, dict) or not isinstance(camp.get("damper"), str):
        raise DefinitionError(
            str(p),
            "campaign.damper",
            camp.get("damper") if isinstance(camp, dict) else camp,
            "a campaign names its damper definition (a path or a built-in name)",
        )
    base = p.parent
    dd = data_dir if data_dir is not None else camp.get("data_dir")
    if dd is not None and not isinstance(dd, (str, Path)):
        raise DefinitionError(str(p), "campaign.data_dir", dd, "must be a folder path")
    ddir = base if dd is None else (Path(dd) if Path(dd).is_absolute() or data_dir is not None else base / dd)
    if not ddir.is_dir():
        raise DefinitionError(str(p), "campaign.data_dir", str(dd), f"folder {ddir} does not exist")
    pat = camp.get("pattern")
    rx, fields = None, {}
    if pat is not None:
        if not isinstance(pat, dict) or not isinstance(pat.get("regex"), str):
            raise DefinitionError(
                str(p),
                "campaign.pattern.regex",
                pat.get("regex") if isinstance(pat, dict) else pat,
                "a pattern needs regex = '...' with named groups",
            )
        try:
            rx = re.compile(pat["regex"])
        except re.error as e:
            raise DefinitionError(
                str(p), "campaign.pattern.regex", pat["regex"], f"not a regular expression: {e}"
            ) from None
        fields = pat.get("fields", {})
        if not isinstance(fields, dict):
            raise DefinitionError(str(p), "campaign.pattern.fields", fields, "must be a table of field tables")
        for name, fd in fields.items():
            k = f"campaign.pattern.fields.{name}"
            if name not in rx.groupindex:
                raise DefinitionError(str(p), k, name, "the regex has no group of that name")
            if isinstance(fd, dict) and fd.get("key") is None and fd.get("setting") is True:
                continue  # an adjuster position the definition has no key for: metadata, but a setting
            if not isinstance(fd, dict) or not isinstance(fd.get("key"), str):
                raise DefinitionError(
                    str(p),
                    k + ".key",
                    fd.get("key") if isinstance(fd, dict) else fd,
                    'each field maps to a definition key: key = "gas.preload_bar_gauge"',
                )
            for opt in ("scale", "offset"):
                if not isinstance(fd.get(opt, 0.0), (int, float)) or isinstance(fd.get(opt), bool):
                    raise DefinitionError(str(p), f"{k}.{opt}", fd.get(opt), "must be a number")
            if fd.get("direction", 1) not in (1, -1):
                raise DefinitionError(str(p), k + ".direction", fd.get("direction"), "must be 1 or -1")
    runs = data.get("runs", [])
    if not isinstance(runs, list):
        raise DefinitionError(str(p), "runs", runs, "a campaign lists its runs as [[runs]] tables")
    items = []
    for k, r in enumerate(runs):
        key = f"runs[{k}]"
        if not isinstance(r, dict) or not isinstance(r.get("file"), str):
            raise DefinitionError(
                str(p), key + ".file", r.get("file") if isinstance(r, dict) else r, 'each run needs file = "RUN.csv"'
            )
        items.append((key, r))
    if camp.get("glob") is not None:
        if not isinstance(camp["glob"], str):
            raise DefinitionError(str(p), "campaign.glob", camp["glob"], 'must be a file pattern, e.g. "*.csv"')
        listed = {(ddir / r["file"]).resolve() for _, r in items}
        for f in sorted(ddir.glob(camp["glob"])):
            if f.resolve() not in listed:
                items.append((f"campaign.glob ({f.name})", {"file": str(f)}))
    if not items:
        raise DefinitionError(str(p), "runs", runs, "a campaign lists its runs as [[runs]] tables")
    out = []
    for key, r in items:
        st = r.get("set", {})
        if not isinstance(st, dict):
            raise DefinitionError(str(p), key + ".set", st, "must be a table of key = value")
        cols = r.get("columns")
        if cols is not None and not isinstance(cols, (str, dict)):
            raise DefinitionError(str(p), key + ".columns", cols, "must be a mapping string or table")
        f = Path(r["file"])
        f = f if f.is_absolute() else ddir / f
        settings, meta, setting_meta = {}, {}, {}
        if rx is not None:
            m = rx.search(f.stem)
            if m is None:
                raise DefinitionError(
                    str(p), "campaign.pattern.regex", rx.pattern, f"does not match the file name {f.name!r} ({key})"
                )
            for g, raw in m.groupdict().items():
                if g in fields and fields[g].get("key") is None:
                    meta[g] = raw
                    setting_meta[g] = raw
                elif g in fields and raw is not None:
                    fd = fields[g]
                    try:
                        num = float(raw)
                    except ValueError:
                        raise DefinitionError(
                            str(p), f"campaign.pattern.fields.{g}", raw, f"{f.name}: the group is not a number"
                        ) from None
                    val = float(fd.get("offset", 0.0)) + int(fd.get("direction", 1)) * float(fd.get("scale", 1.0)) * num
                    settings[fd["key"]] = int(val) if val == int(val) and "scale" not in fd else val
                else:
                    meta[g] = raw
        settings.update(st)
        ident = {k: v for k, v in settings.items() if not k.startswith("gas.")}
        ident.update({f"meta.{k}": v for k, v in setting_meta.items()})
        out.append(
            dict(
                file=str(f),
                name=f.stem,
                set=settings,
                setting=ident,
                overrides=[f"{kk}={vv!r}" if not isinstance(vv, str) else f"{kk}={vv}" for kk, vv in settings.items()],
                columns=cols,
                meta=meta,
            )
        )
    dam = camp["damper"]
    dam_path = base / dam
    return dict(damper=str(dam_path) if dam_path.is_file() else dam, runs=out, file=str(p), data_dir=str(ddir))


def _dyno_runs(folder):
    """Mid-position runs of a ``damperlab dyno`` folder, each with its gas force from summary.json."""
    import json

    from .errors import DamperlabError
    from .io.measured import read_measurement

    d = Path(folder)
    summ = d / "summary.json"
    try:
        runs = json.loads(summ.read_text())["runs"]
    except (OSError, ValueError, KeyError, TypeError) as e:
        raise DamperlabError(f"{summ}: cannot read the dyno summary ({e})") from None
    out = []
    for r in runs:
        if r.get("position", "mid") != "mid":
            continue
        csv = Path(r.get("csv") or d / f"{r['name']}.csv")
        if not csv.is_file():
            csv = d / f"{r['name']}.csv"
        if "gas_force_N" not in r:
            raise DamperlabError(f"{summ}: run {r.get('name')!r} has no gas_force_N")
        m = read_measurement(csv)
        out.append(m.run_dict(r["name"], gas_force_N=float(r["gas_force_N"])))
    if not out:
        raise DamperlabError(f"{d}: no mid-position runs in summary.json")
    return out


def build(
    measured=None,
    from_dyno=None,
    damper=None,
    overrides=None,
    gas_force_N=None,
    curves=None,
    setting=None,
    columns=None,
    n_bins=40,
    warn=None,
) -> FVC:
    """Build an FVC with each run's own gas force removed (the CLI's ``fvc build``).

    Sources, one of: ``measured`` (one run: :meth:`FVC.from_continuous`;
    several: :meth:`FVC.from_peak_velocity`), ``from_dyno`` (a ``damperlab
    dyno`` folder: peak velocity over its mid-position runs), ``damper`` as a
    campaign TOML (:func:`read_campaign`: its runs with their own preloads and
    columns), or ``curves`` (:meth:`FVC.from_curves`).

    The gas force removed from each run, in this order of precedence:

    1. ``from_dyno``: the run's ``gas_force_N`` in ``summary.json``;
    2. ``gas_force_N`` given: that number for every run;
    3. ``damper`` (definition + ``overrides``, or a campaign's definition with
       each run's ``set``): the model's :meth:`damperlab.Damper.gas_force` at
       that run's preload, the same source :func:`damperlab.compare.compare`
       adds back;
    4. otherwise estimated from the run (:func:`estimate_gas_force`).

    ``meta['gas_force_source']`` and ``meta['gas_removed']`` record it, and the
    CSV header states it.  Saturated samples (``Measurement.valid``) are
    skipped.  ``warn`` (a callable) receives the readers' warnings.
    """
    from .io.measured import parse_columns, read_measurement

    warn = warn or (lambda w: None)
    given = [n for n, v in (("measured", measured), ("from_dyno", from_dyno), ("curves", curves)) if v]
    if len(given) > 1 or ((from_dyno or curves) and (damper or gas_force_N is not None)):
        raise ValueError(
            "give one source: measured runs (with damper or gas_force_N), from_dyno, "
            "a campaign as damper, or curves; got "
            + ", ".join(given + [n for n, v in (("damper", damper), ("gas_force_N", gas_force_N)) if v is not None])
        )
    if curves:
        return FVC.from_curves(curves, setting)
    if from_dyno:
        runs = _dyno_runs(from_dyno)
        fv = FVC.from_peak_velocity(runs, gas_force_N=runs[0]["gas_force_N"])
        fv.meta["gas_force_source"] = f"gas_force_N of each run in {Path(from_dyno) / 'summary.json'}"
        return fv
    camp = read_campaign(damper) if damper else None
    items = []
    if camp:
        if measured:
            raise ValueError("give the runs either in the campaign or as measured files, not both")
        items = camp["runs"]
        dam = camp["damper"]
    else:
        if not measured:
            raise ValueError("give measured runs, a dyno folder, a campaign or curves")
        items = [dict(file=str(p), overrides=[], columns=columns) for p in measured]
        dam = damper
    runs = []
    for it in items:
        cols = it.get("columns")
        cols = parse_columns(cols) if isinstance(cols, str) else cols
        m = read_measurement(it["file"], columns=cols)
        for w in m.warnings:
            warn(f"{Path(it['file']).name}: {w}")
        if gas_force_N is not None:
            g, src = float(gas_force_N), "given (gas_force_N)"
        elif dam:
            from .model import Damper

            d = Damper.load(dam, list(overrides or []) + list(it["overrides"]))
            g = float(d.gas_force(0.0))
            src = f"model gas_force() of {d.name} at each run's preload"
        else:
            est = estimate_gas_force(m.x, m.v, m.F, m.valid)
            g = est["gas_force_N"]
            src = "estimated from each run: " + est["method"]
        runs.append(m.run_dict(Path(it["file"]).stem, gas_force_N=g))
    if len(runs) == 1:
        r = runs[0]
        fv = FVC.from_continuous(
            r["t"], r["x"], r["v"], r["F"], gas_force_N=r["gas_force_N"], n_bins=n_bins, valid=r["valid"]
        )
        fv.meta["gas_removed"] = [dict(run=r["name"], gas_force_N=r["gas_force_N"])]
    else:
        fv = FVC.from_peak_velocity(runs, gas_force_N=runs[0]["gas_force_N"])
    fv.meta["gas_force_source"] = src
    return fv
