# SPDX-License-Identifier: Apache-2.0
"""The dampers of the rig: one :class:`Coupling` per corner, whatever steps it.

The native core in-process, an FMU through FMPy, a force-velocity table, or a
linear rate; :func:`make_couplings` builds them from damper definitions.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

import numpy as np

from .definition import RigError

__all__ = [
    "Coupling",
    "Stops",
    "NativeDamper",
    "FMUDamper",
    "FVCDamper",
    "LinearDamper",
    "equivalent_linear_rate",
    "make_couplings",
]


@dataclass(frozen=True)
class Stops:
    r"""The end stops of a damper: springs beyond their touch points, in parallel.

    Linear: :math:`F_{stop} = k_b (x - x_b)` for :math:`x < x_b` (bump: pushes out,
    negative in the tension-positive sign of the damper force) and :math:`k_r (x - x_r)`
    for :math:`x > x_r` (rebound: pulls in); zero between.  ``x`` is the damper extension
    (m, 0 at mid-stroke), rates in N/m.  A rate of 0 means no stop at that end.

    Progressive: ``bump_curve`` / ``rebound_curve`` give ``(deflection m, force N)``
    points beyond the touch point (both rising from (0, 0)); the force is the piecewise-
    linear curve through them, the last segment's rate continuing beyond.  It is written
    as a sum of ramps, one per breakpoint :math:`x_j` (the touch point first),

    .. math:: F_{bump}(x) = \sum_j \Delta k_j \min(0, x - x_j),

    with :math:`\Delta k_j` the rise of the rate at :math:`x_j`; on segment :math:`m`
    (past :math:`m` breakpoints) it is :math:`K_m (x - x_{s,m})` with
    :math:`K_m = \sum_{j<m} \Delta k_j` and :math:`K_m x_{s,m} = \sum_{j<m} \Delta k_j x_j`,
    which is the form the rig's piecewise-linear vehicle takes (:meth:`engaged`).
    A curve replaces the end's linear rate.
    """

    bump_x_m: float = -math.inf
    bump_N_m: float = 0.0
    rebound_x_m: float = math.inf
    rebound_N_m: float = 0.0
    bump_curve: tuple = ()
    rebound_curve: tuple = ()

    @classmethod
    def of(cls, damper) -> Stops:
        """The ``[stops]`` table of a damper definition (travel from mid-stroke, mm; N/mm;
        curves in mm and N)."""
        st = damper.definition.data.get("stops", {})

        def curve(end):
            d = st.get(f"{end}_curve_deflection_mm") or []
            f = st.get(f"{end}_curve_force_N") or []
            return tuple((float(a) * 1e-3, float(b)) for a, b in zip(d, f))

        cb, cr = curve("bump"), curve("rebound")
        kb = float(st.get("bump_stiffness_N_per_mm", 0.0)) * 1e3
        kr = float(st.get("rebound_stiffness_N_per_mm", 0.0)) * 1e3
        return cls(
            -float(st.get("bump_travel_mm", 0.0)) * 1e-3 if kb > 0 or cb else -math.inf,
            kb,
            float(st.get("rebound_travel_mm", 0.0)) * 1e-3 if kr > 0 or cr else math.inf,
            kr,
            cb,
            cr,
        )

    def ramps(self, end: int) -> tuple[tuple[float, float], ...]:
        """``((x_j m, delta k_j N/m), ...)`` of the bump (``end < 0``) or rebound stop: its
        breakpoints in damper extension, from the touch point outwards, and the rise of
        the rate at each (empty: no stop at that end)."""
        x0, k, curve = (
            (self.bump_x_m, self.bump_N_m, self.bump_curve)
            if end < 0
            else (self.rebound_x_m, self.rebound_N_m, self.rebound_curve)
        )
        sgn = -1.0 if end < 0 else 1.0
        if not curve:
            return ((x0, k),) if k > 0 else ()
        out = []
        d_prev, f_prev, k_prev = 0.0, 0.0, 0.0
        for d, f in curve:
            rate = (f - f_prev) / (d - d_prev)
            out.append((x0 + sgn * d_prev, rate - k_prev))
            d_prev, f_prev, k_prev = d, f, rate
        return tuple(out)

    @property
    def present(self) -> bool:
        """True when the damper has a stop at either end."""
        return bool(self.ramps(-1) or self.ramps(1))

    def state(self, x: float) -> int:
        """``-m`` past the ``m``-th breakpoint of the bump stop, ``+m`` of the rebound stop,
        0 free (a linear stop has one breakpoint: -1, 0, +1)."""
        m = sum(1 for xj, _ in self.ramps(-1) if x < xj)
        if m:
            return -m
        return sum(1 for xj, _ in self.ramps(1) if x > xj)

    def engaged(self, state: int) -> tuple[float, float]:
        """``(rate N/m, effective touch point m)`` of a :meth:`state`: the stop force there is
        ``rate (x - touch)`` (``(0, 0)`` when free)."""
        if state == 0:
            return 0.0, 0.0
        r = self.ramps(-1 if state < 0 else 1)[: abs(state)]
        K = sum(dk for _, dk in r)
        return K, sum(dk * xj for xj, dk in r) / K

    def force(self, x):
        """Stop force (N, + tension) at extension(s) ``x`` (m): the sum of the ramps."""
        x = np.asarray(x, float)
        out = np.zeros_like(x)
        for xj, dk in self.ramps(-1):
            out = out + dk * np.minimum(x - xj, 0.0)
        for xj, dk in self.ramps(1):
            out = out + dk * np.maximum(x - xj, 0.0)
        return out


NO_STOPS = Stops()


class Coupling(Protocol):
    """What the rig needs of a damper at one corner, whatever steps it.

    The rig calls :meth:`static_force` while it solves the static equilibrium,
    :meth:`start` once at the equilibrium, then :meth:`step` once per
    communication step and :meth:`close` at the end.  Extensions ``x`` are in
    m (positive in rebound), velocities in m/s, forces in N (positive in tension).

    The rig solves the force of a step implicitly (docs/rig.md, coupling): it may call
    :meth:`save` before a step and :meth:`restore` to take the same step again with
    other inputs.  ``rate_N_s_m`` is an estimate of the largest slope dF/dv, the first
    guess of the iteration; ``stops`` are the end stops (:class:`Stops`).
    """

    name = "?"
    rate_N_s_m = 0.0
    stops = NO_STOPS

    def save(self):  # remember the state before a step
        pass

    def restore(self):  # go back to the state of the last save
        pass

    def static_force(self, x):  # force at rest at extension x (N)
        raise NotImplementedError

    def start(self, t0, x0):  # returns F at t0
        raise NotImplementedError

    def step(self, t1, h, x, xd, v, vd):
        raise NotImplementedError

    def close(self):
        pass


class NativeDamper(Coupling):
    """The damperlab core stepped in-process (:class:`damperlab._core.Solver`)."""

    name = "native"

    def __init__(self, damper, rtol=None, atol_p=None, rate_N_s_m=None):
        self.damper = damper
        self.stops = Stops.of(damper)
        self.rate_N_s_m = quasi_static_rate(damper) if rate_N_s_m is None else float(rate_N_s_m)
        self._saved = None
        self.P = damper.compile(cosim=True)  # the FMU's co-simulation integrator ([solver] cosim_*)
        r, a = damper.tolerances(cosim=True)
        self.rtol = r if rtol is None else rtol
        self.atol_p = a * 1e5 if atol_p is None else atol_p
        g = damper.geometry
        self.x_min, self.x_max = g.x_min, g.x_max

    def static_force(self, x):
        return self.damper.gas_force(x)

    def start(self, t0, x0):
        from .._core import Solver

        self.S = Solver(self.P, t0, x0, 0.0, self.rtol, self.atol_p)
        return self.S.point.F

    def step(self, t1, h, x, xd, v, vd):
        # the same co-simulation step as the FMU's doStep (dl_solver_cosim_step), with the
        # same first derivatives; a = dv/dt feeds the moving-mass inertia
        return self.S.step(t1, x, v, vd, dx=(xd,), dv=(vd,))

    def save(self):
        self._saved = self.S.save()

    def restore(self):
        self.S.restore(self._saved)


class FMUDamper(Coupling):
    """A damper FMU (FMI 2 co-simulation) through FMPy at the rig's communication step.

    With ``input_derivatives`` the first derivatives of ``x`` and ``v`` are passed with
    ``fmi2SetRealInputDerivatives`` (the FMU declares ``canInterpolateInputs``), so the
    FMU integrates over the step with linearly extrapolated inputs, as the native
    coupling does; without, the FMU holds ``x`` and ``v`` over each step.
    """

    name = "fmu"

    def __init__(
        self,
        fmu_path,
        damper=None,
        input_derivatives=True,
        instance_name="damper",
        rtol=None,
        atol_p=None,
        rate_N_s_m=None,
    ):
        from fmpy import extract, read_model_description
        from fmpy.fmi2 import FMU2Slave

        self.path = str(fmu_path)
        md = read_model_description(self.path)
        if md.coSimulation is None:
            raise RigError(f"{self.path}: the FMU has no co-simulation interface")
        vr = {v.name: v.valueReference for v in md.modelVariables}
        for k in ("x", "v", "F"):
            if k not in vr:
                raise RigError(f"{self.path}: the FMU has no variable {k!r}")
        # tolerances: the FMU's own (its definition's [solver] cosim_*) unless given
        given = [(k, t) for k, t in (("rtol", rtol), ("atol_p", atol_p)) if t is not None and k in vr]
        self.vr_tol = [vr[k] for k, _ in given]
        self.tol = [t for _, t in given]
        self.vr_in = [vr["x"], vr["v"]]
        self.vr_a = [vr["a"]] if "a" in vr else []
        self.vr_F = [vr["F"]]
        self.input_derivatives = bool(input_derivatives)
        if self.input_derivatives and not md.coSimulation.canInterpolateInputs:
            raise RigError(f"{self.path}: the FMU cannot interpolate inputs; use input_derivatives=False")
        self._dir = extract(self.path)
        self.fmu = FMU2Slave(
            guid=md.guid,
            unzipDirectory=self._dir,
            modelIdentifier=md.coSimulation.modelIdentifier,
            instanceName=instance_name,
        )
        self.damper = damper
        self.P = damper.compile() if damper is not None else None
        if damper is not None:
            g = damper.geometry
            self.x_min, self.x_max = g.x_min, g.x_max
            self.stops = Stops.of(damper)
            self.rate_N_s_m = quasi_static_rate(damper) if rate_N_s_m is None else float(rate_N_s_m)
        else:
            self.x_min, self.x_max = -math.inf, math.inf
        self._t = 0.0
        self._saved = None

    def static_force(self, x):
        if self.damper is not None:
            return self.damper.gas_force(x)
        raise RigError("FMU coupling needs the damper definition for the static equilibrium")

    def start(self, t0, x0):
        f = self.fmu
        f.instantiate()
        if self.vr_tol:
            f.setReal(self.vr_tol, self.tol)
        f.setupExperiment(startTime=t0)
        f.enterInitializationMode()
        f.setReal(self.vr_in, [x0, 0.0])
        f.exitInitializationMode()
        self._t = t0
        return f.getReal(self.vr_F)[0]

    def step(self, t1, h, x, xd, v, vd):
        f = self.fmu
        f.setReal(self.vr_in, [x, v])
        if self.vr_a:
            f.setReal(self.vr_a, [vd])
        if self.input_derivatives:
            f.setRealInputDerivatives(self.vr_in, [1, 1], [xd, vd])
        f.doStep(self._t, t1 - self._t)
        self._t = t1
        return f.getReal(self.vr_F)[0]

    def save(self):
        # fmi2GetFMUstate (the FMU declares canGetAndSetFMUstate); the previous copy is freed
        if self._saved is not None:
            self.fmu.freeFMUstate(self._saved[1])
        self._saved = (self._t, self.fmu.getFMUstate())

    def restore(self):
        self._t = self._saved[0]
        self.fmu.setFMUstate(self._saved[1])

    def close(self):
        try:
            if self._saved is not None:
                self.fmu.freeFMUstate(self._saved[1])
                self._saved = None
            self.fmu.terminate()
            self.fmu.freeInstance()
        except Exception:
            pass
        import shutil

        shutil.rmtree(self._dir, ignore_errors=True)


class FVCDamper(Coupling):
    r"""A force-velocity table: :math:`F = F_{FVC}(v + \dot v h)` at the step's end velocity."""

    name = "fvc"

    def __init__(self, fvc, x_min=-math.inf, x_max=math.inf, stops=NO_STOPS):
        self.fvc = fvc
        self.x_min, self.x_max = x_min, x_max
        self.stops = stops
        v = np.linspace(-2.0, 2.0, 81)
        self.rate_N_s_m = float(max(0.0, np.max(np.diff(fvc.force(v)) / np.diff(v))))

    def static_force(self, x):
        return float(self.fvc.force(0.0))

    def start(self, t0, x0):
        return self.static_force(x0)

    def step(self, t1, h, x, xd, v, vd):
        return float(self.fvc.force(v + vd * h))


class LinearDamper(Coupling):
    r"""A linear damper :math:`F = c\,v + F_{gas}` (for checks), at the step's end velocity."""

    name = "linear"

    def __init__(self, c_N_s_m, gas_force_N=0.0, x_min=-math.inf, x_max=math.inf, stops=NO_STOPS):
        if not (math.isfinite(c_N_s_m) and c_N_s_m >= 0):
            raise RigError(f"linear damper rate must be >= 0, got {c_N_s_m!r}")
        self.c, self.gas = float(c_N_s_m), float(gas_force_N)
        self.x_min, self.x_max = x_min, x_max
        self.stops = stops
        self.rate_N_s_m = self.c

    def static_force(self, x):
        return self.gas

    def start(self, t0, x0):
        return self.gas

    def step(self, t1, h, x, xd, v, vd):
        return self.c * (v + vd * h) + self.gas


def quasi_static_rate(damper, v_max=1.0, n=21):
    """Largest slope dF/dv (N s/m) of a damper's quasi-static force over +-v_max (the
    rig's first guess of the tangent damping; friction left out)."""
    v = np.linspace(-v_max, v_max, n)
    f = np.asarray(damper.quasi_static_force(v, friction=False), float)
    return float(max(0.0, np.max(np.diff(f) / np.diff(v))))


def equivalent_linear_rate(damper, v_ref=0.5):
    """Secant rate (N s/m) of a damper's FVC between -v_ref and +v_ref, for ``linear`` coupling."""
    from .. import dyno

    fv = dyno.run(damper, progress=False).fvc
    return float((fv.table_force(v_ref) - fv.table_force(-v_ref)) / (2 * v_ref))


def make_couplings(
    dampers,
    coupling="native",
    vehicle=None,
    comm_step_s=1e-3,
    input_derivatives=True,
    fmu_dir=None,
    linear_rate_N_s_m=None,
):
    """One coupling object per corner from damper definitions.

    Parameters
    ----------
    dampers : list of Damper
        One per corner, or ``[front, rear]`` for a full vehicle, or one for all.
    coupling : {"native", "fmu", "fvc", "linear"}
    fmu_dir : str or Path, optional
        Where ``fmu`` coupling writes the exported FMUs (default: a temporary folder).
    linear_rate_N_s_m : float or list, optional
        Rate of ``linear`` dampers (default: the FVC secant at +-0.5 m/s); the gas force
        of the definition is kept.
    """
    nc = len(vehicle.corners) if vehicle is not None else len(dampers)
    if len(dampers) == 1:
        per = list(dampers) * nc
    elif len(dampers) == 2 and nc == 4:
        per = [dampers[0], dampers[0], dampers[1], dampers[1]]
    elif len(dampers) == nc:
        per = list(dampers)
    else:
        raise RigError(f"give 1, 2 (front, rear) or {nc} dampers, got {len(dampers)}")
    out, cache, rates = [], {}, {}
    for i, d in enumerate(per):
        key = id(d)
        if coupling in ("native", "fmu") and key not in rates:
            rates[key] = quasi_static_rate(d)
        if coupling == "native":
            out.append(NativeDamper(d, rate_N_s_m=rates[key]))
        elif coupling == "fmu":
            import tempfile

            from .. import fmu as fmu_mod

            if key not in cache:
                folder = Path(fmu_dir) if fmu_dir else Path(tempfile.mkdtemp(prefix="damperlab_rig_"))
                folder.mkdir(parents=True, exist_ok=True)
                cache[key] = fmu_mod.export(d, folder / f"{Path(d.file).stem or 'damper'}_{i}.fmu", fmi_version=2)
            out.append(FMUDamper(cache[key], d, input_derivatives, instance_name=f"damper_{i}", rate_N_s_m=rates[key]))
        elif coupling == "fvc":
            if key not in cache:
                from .. import dyno

                cache[key] = dyno.run(d, progress=False).fvc
            g = d.geometry
            out.append(FVCDamper(cache[key], g.x_min, g.x_max, Stops.of(d)))
        elif coupling == "linear":
            if linear_rate_N_s_m is None:
                if key not in cache:
                    cache[key] = equivalent_linear_rate(d)
                c = cache[key]
            else:
                c = linear_rate_N_s_m[i] if np.ndim(linear_rate_N_s_m) else linear_rate_N_s_m
            g = d.geometry
            out.append(LinearDamper(c, d.gas_force(0.0), g.x_min, g.x_max, Stops.of(d)))
        else:
            raise RigError(f"unknown coupling {coupling!r}: use native, fmu, fvc or linear")
    return out
