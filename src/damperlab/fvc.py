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
two branches of the F-v loop (:meth:`FVC.from_continuous`).
"""

from __future__ import annotations

import numpy as np

__all__ = ["FVC", "MERGE_REL_TOL", "PEAK_FRACTION"]

#: Table points whose velocities differ by less than this fraction are averaged.
MERGE_REL_TOL = 0.01
#: Half-strokes whose peak speed is below this fraction of the run's peak speed
#: in that direction (partial strokes at the ends of a record) are ignored.
PEAK_FRACTION = 0.95


def _get(run, key):
    if isinstance(run, dict):
        return np.asarray(run[key], dtype=float)
    return np.asarray(getattr(run, key), dtype=float)


def _stroke_peaks(v, F):
    """Per half-stroke peak speed and the force at that sample.

    Half-strokes are maximal runs of samples with the same sign of ``v``
    (zeros end a stroke).  Returns arrays ``(v_peak, F_at_peak)`` for rebound
    (v > 0) and compression (v < 0), keeping strokes whose peak ``|v|`` is at
    least :data:`PEAK_FRACTION` of the largest one in that direction.
    """
    sgn = np.sign(v)
    out = {}
    for d in (1.0, -1.0):
        m = sgn == d
        if not m.any():
            out[d] = (np.zeros(0), np.zeros(0))
            continue
        start = m & ~np.concatenate(([False], m[:-1]))
        label = np.cumsum(start) - 1          # stroke index for samples in m
        idx = np.nonzero(m)[0]
        lab = label[idx]
        spd = np.abs(v[idx])
        order = np.lexsort((spd, lab))        # by stroke, then speed
        last = np.nonzero(np.diff(np.concatenate((lab[order], [lab.max() + 1]))))[0]
        pk = idx[order[last]]                 # sample of peak speed per stroke
        keep = np.abs(v[pk]) >= PEAK_FRACTION * np.abs(v[pk]).max()
        out[d] = (v[pk[keep]], F[pk[keep]])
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

    def __init__(self, velocity_mm_s, force_N, gas_force_N=0.0, extrapolation="linear",
                 meta=None):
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
            raise ValueError(f"FVC velocities must be strictly increasing: point {k + 1} "
                             f"({v[k + 1]:g} mm/s) follows {v[k]:g} mm/s")
        if extrapolation not in ("linear", "clamp"):
            raise ValueError("extrapolation must be 'linear' or 'clamp'")
        self.velocity_mm_s = v
        self.force_N = f
        self.gas_force_N = float(gas_force_N)
        self.extrapolation = extrapolation
        self.meta = dict(meta or {})

    def __repr__(self):
        return (f"FVC({self.velocity_mm_s.size} points, {self.velocity_mm_s[0]:g}.."
                f"{self.velocity_mm_s[-1]:g} mm/s, gas_force_N={self.gas_force_N:g})")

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
    def from_peak_velocity(cls, runs, gas_force_N=0.0, **kw) -> "FVC":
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
            Objects or dicts with ``t, x, v, F`` (recorded cycles only).
        gas_force_N : float
            Gas force of the rig, N, subtracted from the measured forces and
            stored in the table.
        **kw
            Passed to :class:`FVC` (e.g. ``extrapolation``).

        Returns
        -------
        FVC
            ``meta['points']`` lists every run's points before merging.
        """
        pts = []
        for i, run in enumerate(runs):
            v, F = _get(run, "v"), _get(run, "F")
            name = run.get("name", str(i)) if isinstance(run, dict) else getattr(run, "name", str(i))
            for d, (vp, fp) in _stroke_peaks(v, F).items():
                if vp.size:
                    pts.append((float(vp.mean()) * 1e3, float(fp.mean()) - gas_force_N,
                                str(name), int(vp.size)))
        if not pts:
            raise ValueError("no run has any stroke to take a peak from")
        vv = np.array([p[0] for p in pts] + [0.0])
        ff = np.array([p[1] for p in pts] + [0.0])
        vt, ft = cls._merge(vv, ff)
        meta = dict(method="peak_velocity", gas_force_N=float(gas_force_N),
                    points=[dict(velocity_mm_s=p[0], force_N=p[1], run=p[2], strokes=p[3])
                            for p in pts])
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
    def from_continuous(cls, t, x, v, F, gas_force_N=0.0, n_bins=40, **kw) -> "FVC":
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
        n_bins : int
            Number of velocity bins.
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
        branch = np.sign(v * acc)                  # +1 accelerating, -1 decelerating
        vmin, vmax = float(v.min()), float(v.max())
        if vmin < 0 < vmax:
            n_neg = max(1, int(round(n_bins * -vmin / (vmax - vmin))))
            n_pos = max(1, n_bins - n_neg)
            edges = np.concatenate((np.linspace(vmin, 0.0, n_neg + 1)[:-1],
                                    np.linspace(0.0, vmax, n_pos + 1)))
        else:
            edges = np.linspace(vmin, vmax, n_bins + 1)
        nb = edges.size - 1
        b = np.clip(np.searchsorted(edges, v, side="right") - 1, 0, nb - 1)
        means = {}
        for br in (1.0, -1.0):
            m = branch == br
            cnt = np.bincount(b[m], minlength=nb)
            with np.errstate(invalid="ignore", divide="ignore"):
                means[br] = (np.bincount(b[m], v[m], nb) / cnt,
                             np.bincount(b[m], F[m], nb) / cnt, cnt)
        ok = (means[1.0][2] > 0) & (means[-1.0][2] > 0)
        if ok.sum() < 2:
            raise ValueError("fewer than 2 velocity bins hold both branches; "
                             "is this a periodic run?")
        vb = 0.5 * (means[1.0][0] + means[-1.0][0])[ok] * 1e3
        fb = 0.5 * (means[1.0][1] + means[-1.0][1])[ok] - gas_force_N
        if vb.min() < 0 < vb.max():          # the table carries no force at rest
            vb, fb = np.append(vb, 0.0), np.append(fb, 0.0)
        vb, fb = cls._merge(vb, fb)
        meta = dict(method="continuous", n_bins=int(n_bins), gas_force_N=float(gas_force_N))
        return cls(vb, fb, gas_force_N, meta=meta, **kw)

    # ------------------------------------------------------------ CSV
    def to_csv(self, path):
        """Write ``# gas_force_N = ...`` then ``velocity_mm_s,force_N`` rows
        (:func:`damperlab.io.fvc_csv.write_fvc_csv`)."""
        from .io.fvc_csv import write_fvc_csv

        return write_fvc_csv(path, self.velocity_mm_s, self.force_N, self.gas_force_N, self.extrapolation)

    @classmethod
    def from_csv(cls, path) -> "FVC":
        """Read a table written by :meth:`to_csv` (or any CSV with those two columns).

        The comment line ``# gas_force_N = <value>`` sets the gas force (0 when
        absent).  Errors name the row and column
        (:class:`~damperlab.errors.MeasurementError`); see
        :func:`damperlab.io.fvc_csv.read_fvc_csv`.
        """
        from .io.fvc_csv import read_fvc_csv

        d = read_fvc_csv(path)
        extrap = d["extrapolation"]
        return cls(d["velocity_mm_s"], d["force_N"], d["gas_force_N"],
                   extrapolation=extrap if extrap in ("linear", "clamp") else "linear",
                   meta=dict(file=str(path)))


#: Module-level spellings of the builders (``fvc.from_peak_velocity(runs, gas)``).
from_peak_velocity = FVC.from_peak_velocity
from_continuous = FVC.from_continuous
from_csv = FVC.from_csv
