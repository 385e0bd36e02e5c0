r"""Four-post rig and vehicle ride models: the damper in a car.

Two ride models in vertical dynamics share one co-simulation master:

- a **quarter car**: sprung mass :math:`m_s`, unsprung mass :math:`m_u`, wheel-rate
  spring :math:`k`, tyre stiffness :math:`k_t` and damping :math:`c_t`, the damper at
  motion ratio :math:`i_d`, optionally a top-mount bushing in series;
- a **7-DOF four-post full vehicle**: body heave :math:`z`, pitch :math:`\theta`
  (positive nose down) and roll :math:`\varphi` (positive left side up), and four wheel
  hops :math:`w_i`, with per-axle motion ratios, springs, anti-roll bars and tyres.

Equations (corner :math:`i` at :math:`(x_i, y_i)` from the centre of gravity, :math:`x`
forward, :math:`y` left).  Body displacement at the corner
:math:`u_i = z - x_i\theta + y_i\varphi`, i.e. :math:`u = T q_b`; suspension extension at
the wheel :math:`s = T q_b - w`; damper extension :math:`x_{d,i} = x_{d0,i} + i_{d,i} s_i
- \delta_i` (:math:`\delta` the top-mount deflection) and force :math:`F_i` (positive in
tension).  With the wheel rates :math:`K_s = \mathrm{diag}(k_i i_{s,i}^2) + K_{arb}`
(:math:`K_{arb}` couples left and right of an axle: :math:`k_{arb}(s_L - s_R)`):

.. math::

    M_b \ddot q_b &= T^\top \left(-K_s s - i_d F\right) \\
    m_{u,i} \ddot w_i &= (K_s s)_i + i_{d,i} F_i - k_{t,i}(w_i - r_i) - c_{t,i}(\dot w_i - \dot r_i) \\
    c_{b,i} \dot\delta_i + k_{b,i} \delta_i &= F_i

in coordinates measured from the design position, where gravity and the spring
preloads cancel (the preloads carry the static axle loads :math:`m g\,b/L`,
:math:`m g\,a/L`).  The vehicle is linear apart from the dampers, so it is written
:math:`\dot X = A X + B u` with :math:`u = (r, \dot r, F)`.

**Discretisation.**  Over each communication step :math:`h` the linear part is solved
exactly for inputs that vary linearly in the step (first-order hold of the post
displacement, post velocity and damper force):
:math:`X_{n+1} = \Phi X_n + \Gamma_0 u_n + \Gamma_1 (u_{n+1} - u_n)`, with
:math:`\Phi, \Gamma_0, \Gamma_1` the blocks of ``scipy.linalg.expm`` of the augmented
matrix :math:`[[A h, B h, 0], [0, 0, I], [0, 0, 0]]`.

**Coupling (Gauss-Seidel).**  At :math:`t_n` each damper gets its extension, velocity
and their slopes (velocity and acceleration, from :math:`\dot X_n = A X_n + B u_n`), is
advanced to :math:`t_{n+1}` (native core: linearly extrapolated inputs; FMU:
``fmi2SetRealInputDerivatives``; table and linear: evaluated at the extrapolated
velocity) and returns :math:`F_{n+1}`; then the vehicle is advanced with the force
interpolated between :math:`F_n` and :math:`F_{n+1}`.  Post inputs are displacement with
a consistent velocity, never acceleration alone.  The master is a Python loop over
communication steps (a handful of small matrix products per step); the dampers' own
stiff integration runs in C.

**Equilibrium first.**  Before the excitation, the static equilibrium with the dampers'
gas forces is solved (:math:`K q = B_F F_{gas}(x_d(q))`, fixed point on the gas force);
the run starts there, at rest, with each damper initialised at its own equilibrium, so
there is no start-up transient ("built-in wave", thesis 5.2.4).

With a top mount, the damper sees :math:`\dot x_d = i_d \dot s - \dot\delta`; the explicit
coupling of the massless mount is stable when the mount damping :math:`c_b` exceeds the
damper's local slope :math:`\partial F/\partial v` (see docs/rig.md).
"""

from __future__ import annotations

import math
import time
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import DamperlabError, DefinitionError

G = 9.80665
CORNERS = ("FL", "FR", "RL", "RR")


class RigError(DamperlabError, RuntimeError):
    """A run that cannot go on: a damper beyond its stroke, a failed FMU, a bad option."""


# ============================================================================ vehicle

_AXLE_KEYS = {  # key -> (required, must be > 0, or >= 0)
    "track_m": (True, ">0"), "unsprung_mass_kg": (True, ">0"), "spring_rate_N_mm": (True, ">0"),
    "spring_motion_ratio": (True, ">0"), "damper_motion_ratio": (True, ">0"),
    "anti_roll_bar_N_mm": (False, ">=0"), "tyre_stiffness_N_mm": (True, ">0"),
    "tyre_damping_N_s_m": (False, ">=0"), "damper_static_extension_mm": (False, "any"),
    "top_mount_stiffness_N_mm": (False, ">0"), "top_mount_damping_N_s_m": (False, ">0"),
}
_BODY_KEYS = {"sprung_mass_kg": ">0", "pitch_inertia_kg_m2": ">0", "roll_inertia_kg_m2": ">0",
              "wheelbase_m": ">0", "cg_to_front_axle_m": ">0"}


def _check(file, key, value, rule):
    if not isinstance(value, (int, float)) or isinstance(value, bool) or not math.isfinite(value):
        raise DefinitionError(file, key, value, "must be a finite number")
    if rule == ">0" and not value > 0:
        raise DefinitionError(file, key, value, "must be positive" + (
            " (a motion ratio of 0 would disconnect the part from the wheel)" if "ratio" in key else ""))
    if rule == ">=0" and value < 0:
        raise DefinitionError(file, key, value, "must not be negative")
    return float(value)


@dataclass
class Corner:
    """One suspension corner, at the wheel, in SI units."""

    name: str
    x_m: float
    y_m: float
    unsprung_mass_kg: float
    wheel_rate_N_m: float          # spring rate times spring motion ratio squared
    damper_motion_ratio: float     # damper travel / wheel travel
    arb_N_m: float                 # anti-roll bar wheel rate of the axle
    tyre_stiffness_N_m: float
    tyre_damping_N_s_m: float
    damper_static_extension_m: float = 0.0
    top_mount_stiffness_N_m: float | None = None
    top_mount_damping_N_s_m: float | None = None
    static_body_load_N: float = 0.0

    @property
    def has_top_mount(self) -> bool:
        return self.top_mount_stiffness_N_m is not None


@dataclass
class Vehicle:
    """A ride model: the 7-DOF full vehicle or a quarter car (``kind``).

    Load one with :meth:`load` (TOML with units in the key names, see
    ``vehicles/passenger_car.toml``) and take a corner of it with :meth:`quarter`.
    """

    name: str
    kind: str                      # "full" or "quarter"
    sprung_mass_kg: float
    pitch_inertia_kg_m2: float
    roll_inertia_kg_m2: float
    wheelbase_m: float
    cg_to_front_axle_m: float
    corners: list
    file: str = "<dict>"
    source: str = ""

    @property
    def track_m(self) -> float:
        return float(np.mean([2 * abs(c.y_m) for c in self.corners])) if self.kind == "full" else 1.55

    @classmethod
    def load(cls, path) -> "Vehicle":
        """Read and validate a vehicle definition TOML.

        Raises
        ------
        DefinitionError
            A missing or impossible value (negative mass, motion ratio 0, ...), naming
            the file and the key.
        """
        path = Path(path)
        try:
            data = tomllib.loads(path.read_text())
        except OSError as exc:
            raise DefinitionError(str(path), "", None, f"cannot read: {exc.strerror}") from None
        except tomllib.TOMLDecodeError as exc:
            raise DefinitionError(str(path), "", None, f"not valid TOML: {exc}") from None
        return cls.from_dict(data, str(path))

    @classmethod
    def from_dict(cls, data: dict, file="<dict>") -> "Vehicle":
        body = data.get("body", {})
        b = {}
        for k, rule in _BODY_KEYS.items():
            if k not in body:
                raise DefinitionError(file, f"body.{k}", None, "missing")
            b[k] = _check(file, f"body.{k}", body[k], rule)
        L, a = b["wheelbase_m"], b["cg_to_front_axle_m"]
        if not a < L:
            raise DefinitionError(file, "body.cg_to_front_axle_m", a, f"must be less than the wheelbase {L} m")
        corners = []
        m = b["sprung_mass_kg"]
        for axle, x, share in (("front", a, (L - a) / L), ("rear", -(L - a), a / L)):
            ax = data.get("axle", {}).get(axle)
            if ax is None:
                raise DefinitionError(file, f"axle.{axle}", None, "missing axle table")
            v = {}
            for k, (req, rule) in _AXLE_KEYS.items():
                if k not in ax:
                    if req:
                        raise DefinitionError(file, f"axle.{axle}.{k}", None, "missing")
                    continue
                v[k] = _check(file, f"axle.{axle}.{k}", ax[k], rule)
            unknown = set(ax) - set(_AXLE_KEYS)
            if unknown:
                raise DefinitionError(file, f"axle.{axle}.{sorted(unknown)[0]}", ax[sorted(unknown)[0]],
                                      f"unknown key (known: {', '.join(_AXLE_KEYS)})")
            if ("top_mount_stiffness_N_mm" in v) != ("top_mount_damping_N_s_m" in v):
                raise DefinitionError(file, f"axle.{axle}.top_mount_damping_N_s_m", None,
                                      "a top mount needs both top_mount_stiffness_N_mm and "
                                      "top_mount_damping_N_s_m (a massless mount without damping has no state)")
            for side, y in (("L", v["track_m"] / 2), ("R", -v["track_m"] / 2)):
                corners.append(Corner(
                    name=("F" if axle == "front" else "R") + side, x_m=x, y_m=y,
                    unsprung_mass_kg=v["unsprung_mass_kg"],
                    wheel_rate_N_m=v["spring_rate_N_mm"] * 1e3 * v["spring_motion_ratio"] ** 2,
                    damper_motion_ratio=v["damper_motion_ratio"],
                    arb_N_m=v.get("anti_roll_bar_N_mm", 0.0) * 1e3,
                    tyre_stiffness_N_m=v["tyre_stiffness_N_mm"] * 1e3,
                    tyre_damping_N_s_m=v.get("tyre_damping_N_s_m", 0.0),
                    damper_static_extension_m=v.get("damper_static_extension_mm", 0.0) * 1e-3,
                    top_mount_stiffness_N_m=(v["top_mount_stiffness_N_mm"] * 1e3
                                             if "top_mount_stiffness_N_mm" in v else None),
                    top_mount_damping_N_s_m=v.get("top_mount_damping_N_s_m"),
                    static_body_load_N=m * G * share / 2))
        meta = data.get("vehicle", {})
        return cls(meta.get("name", Path(file).stem), "full", m, b["pitch_inertia_kg_m2"],
                   b["roll_inertia_kg_m2"], L, a, corners, file, meta.get("source", ""))

    def quarter(self, corner="RL") -> "Vehicle":
        """The quarter car of one corner: its static sprung-mass share and its suspension
        (the anti-roll bar does not act in a quarter car)."""
        c = next((c for c in self.corners if c.name == corner.upper()), None)
        if c is None:
            raise RigError(f"no corner {corner!r} (use {', '.join(CORNERS)})")
        q = Corner(**{**c.__dict__, "x_m": 0.0, "y_m": 0.0, "arb_N_m": 0.0})
        ms = c.static_body_load_N / G
        return Vehicle(f"{self.name} quarter {c.name}", "quarter", ms, 1.0, 1.0, self.wheelbase_m, 0.0, [q],
                       self.file, self.source)

    @classmethod
    def quarter_car(cls, sprung_mass_kg, unsprung_mass_kg, spring_rate_N_m, tyre_stiffness_N_m,
                    tyre_damping_N_s_m=0.0, damper_motion_ratio=1.0, top_mount_stiffness_N_m=None,
                    top_mount_damping_N_s_m=None) -> "Vehicle":
        """A quarter car from numbers (wheel rate ``spring_rate_N_m`` at the wheel)."""
        for k, val in dict(sprung_mass_kg=sprung_mass_kg, unsprung_mass_kg=unsprung_mass_kg,
                           spring_rate_N_m=spring_rate_N_m, tyre_stiffness_N_m=tyre_stiffness_N_m,
                           damper_motion_ratio=damper_motion_ratio).items():
            _check("<quarter_car>", k, val, ">0")
        c = Corner("RL", 0.0, 0.0, unsprung_mass_kg, spring_rate_N_m, damper_motion_ratio, 0.0,
                   tyre_stiffness_N_m, tyre_damping_N_s_m, 0.0, top_mount_stiffness_N_m,
                   top_mount_damping_N_s_m, sprung_mass_kg * G)
        return cls("quarter car", "quarter", sprung_mass_kg, 1.0, 1.0, 2.7, 0.0, [c])

    # ------------------------------------------------------------------ matrices
    def matrices(self):
        """Linear model ``M q'' + C q' + K q = B_r r + B_rd r' + B_F F`` plus the top-mount states.

        Returns
        -------
        dict
            ``A`` (n x n), ``B`` (n x 3nc; columns r, r', F), ``T`` (nc x nb), and the
            index layout ``nb``, ``nc``, ``nq``, ``mount`` (corner indices with a mount).
        """
        cs = self.corners
        nc = len(cs)
        if self.kind == "full":
            T = np.array([[1.0, -c.x_m, c.y_m] for c in cs])
            Mb = np.diag([self.sprung_mass_kg, self.pitch_inertia_kg_m2, self.roll_inertia_kg_m2])
        else:
            T = np.ones((nc, 1))
            Mb = np.array([[self.sprung_mass_kg]])
        nb = T.shape[1]
        Ks = np.diag([c.wheel_rate_N_m for c in cs])
        for i, ci in enumerate(cs):
            for j, cj in enumerate(cs):
                if i != j and ci.x_m == cj.x_m and self.kind == "full":
                    Ks[i, i] += ci.arb_N_m
                    Ks[i, j] -= ci.arb_N_m
        kt = np.array([c.tyre_stiffness_N_m for c in cs])
        ct = np.array([c.tyre_damping_N_s_m for c in cs])
        mr = np.array([c.damper_motion_ratio for c in cs])
        mu = np.array([c.unsprung_mass_kg for c in cs])
        nq = nb + nc
        K = np.zeros((nq, nq))
        K[:nb, :nb] = T.T @ Ks @ T
        K[:nb, nb:] = -T.T @ Ks
        K[nb:, :nb] = -Ks @ T
        K[nb:, nb:] = Ks + np.diag(kt)
        C = np.zeros((nq, nq))
        C[nb:, nb:] = np.diag(ct)
        M = np.zeros((nq, nq))
        M[:nb, :nb] = Mb
        M[nb:, nb:] = np.diag(mu)
        Br = np.zeros((nq, nc))
        Br[nb:, :] = np.diag(kt)
        Brd = np.zeros((nq, nc))
        Brd[nb:, :] = np.diag(ct)
        BF = np.zeros((nq, nc))
        BF[:nb, :] = -T.T @ np.diag(mr)
        BF[nb:, :] = np.diag(mr)
        mount = [i for i, c in enumerate(cs) if c.has_top_mount]
        nm = len(mount)
        n = 2 * nq + nm
        Minv = np.linalg.inv(M)
        A = np.zeros((n, n))
        A[:nq, nq:2 * nq] = np.eye(nq)
        A[nq:2 * nq, :nq] = -Minv @ K
        A[nq:2 * nq, nq:2 * nq] = -Minv @ C
        B = np.zeros((n, 3 * nc))
        B[nq:2 * nq, :nc] = Minv @ Br
        B[nq:2 * nq, nc:2 * nc] = Minv @ Brd
        B[nq:2 * nq, 2 * nc:] = Minv @ BF
        for k, i in enumerate(mount):
            kb, cb = cs[i].top_mount_stiffness_N_m, cs[i].top_mount_damping_N_s_m
            A[2 * nq + k, 2 * nq + k] = -kb / cb
            B[2 * nq + k, 2 * nc + i] = 1.0 / cb
        return dict(A=A, B=B, M=M, K=K, C=C, T=T, nb=nb, nc=nc, nq=nq, mount=mount, mr=mr, kt=kt, ct=ct,
                    BF=BF, Ks=Ks)

    def modal(self, damper_rate_N_s_m=None):
        """Undamped eigenfrequencies (Hz) of ``M q'' + K q = 0``, ascending (numpy ``eig``)."""
        m = self.matrices()
        w2 = np.linalg.eigvals(np.linalg.solve(m["M"], m["K"]))
        return np.sort(np.sqrt(np.abs(w2.real))) / (2 * np.pi)


# ============================================================================ dampers

class _Coupling:
    name = "?"

    def static_force(self, x):  # force at rest at extension x (N)
        raise NotImplementedError

    def start(self, t0, x0):  # returns F at t0
        raise NotImplementedError

    def step(self, t1, h, x, xd, v, vd):
        raise NotImplementedError

    def close(self):
        pass


class NativeDamper(_Coupling):
    """The damperlab core stepped in-process (:class:`damperlab._core.Solver`)."""

    name = "native"

    def __init__(self, damper, rtol=None, atol_p=None):
        self.damper = damper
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


class FMUDamper(_Coupling):
    """A damper FMU (FMI 2 co-simulation) through FMPy at the rig's communication step.

    With ``input_derivatives`` the first derivatives of ``x`` and ``v`` are passed with
    ``fmi2SetRealInputDerivatives`` (the FMU declares ``canInterpolateInputs``), so the
    FMU integrates over the step with linearly extrapolated inputs, as the native
    coupling does; without, the FMU holds ``x`` and ``v`` over each step.
    """

    name = "fmu"

    def __init__(self, fmu_path, damper=None, input_derivatives=True, instance_name="damper", rtol=None,
                 atol_p=None):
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
        self.fmu = FMU2Slave(guid=md.guid, unzipDirectory=self._dir,
                             modelIdentifier=md.coSimulation.modelIdentifier, instanceName=instance_name)
        self.damper = damper
        self.P = damper.compile() if damper is not None else None
        if damper is not None:
            g = damper.geometry
            self.x_min, self.x_max = g.x_min, g.x_max
        else:
            self.x_min, self.x_max = -math.inf, math.inf
        self._t = 0.0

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

    def close(self):
        try:
            self.fmu.terminate()
            self.fmu.freeInstance()
        except Exception:  # noqa: BLE001 - best effort on teardown
            pass
        import shutil
        shutil.rmtree(self._dir, ignore_errors=True)


class FVCDamper(_Coupling):
    r"""A force-velocity table: :math:`F = F_{FVC}(v + \dot v h)` at the step's end velocity."""

    name = "fvc"

    def __init__(self, fvc, x_min=-math.inf, x_max=math.inf):
        self.fvc = fvc
        self.x_min, self.x_max = x_min, x_max

    def static_force(self, x):
        return float(self.fvc.force(0.0))

    def start(self, t0, x0):
        return self.static_force(x0)

    def step(self, t1, h, x, xd, v, vd):
        return float(self.fvc.force(v + vd * h))


class LinearDamper(_Coupling):
    r"""A linear damper :math:`F = c\,v + F_{gas}` (for checks), at the step's end velocity."""

    name = "linear"

    def __init__(self, c_N_s_m, gas_force_N=0.0, x_min=-math.inf, x_max=math.inf):
        if not (math.isfinite(c_N_s_m) and c_N_s_m >= 0):
            raise RigError(f"linear damper rate must be >= 0, got {c_N_s_m!r}")
        self.c, self.gas = float(c_N_s_m), float(gas_force_N)
        self.x_min, self.x_max = x_min, x_max

    def static_force(self, x):
        return self.gas

    def start(self, t0, x0):
        return self.gas

    def step(self, t1, h, x, xd, v, vd):
        return self.c * (v + vd * h) + self.gas


def equivalent_linear_rate(damper, v_ref=0.5):
    """Secant rate (N s/m) of a damper's FVC between -v_ref and +v_ref, for ``linear`` coupling."""
    from .. import dyno
    fv = dyno.run(damper, progress=False).fvc
    return float((fv.table_force(v_ref) - fv.table_force(-v_ref)) / (2 * v_ref))


def make_couplings(dampers, coupling="native", vehicle=None, comm_step_s=1e-3, input_derivatives=True,
                   fmu_dir=None, linear_rate_N_s_m=None):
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
    out, cache = [], {}
    for i, d in enumerate(per):
        key = id(d)
        if coupling == "native":
            out.append(NativeDamper(d))
        elif coupling == "fmu":
            from .. import fmu as fmu_mod
            import tempfile
            if key not in cache:
                folder = Path(fmu_dir) if fmu_dir else Path(tempfile.mkdtemp(prefix="damperlab_rig_"))
                folder.mkdir(parents=True, exist_ok=True)
                cache[key] = fmu_mod.export(d, folder / f"{Path(d.file).stem or 'damper'}_{i}.fmu", fmi_version=2)
            out.append(FMUDamper(cache[key], d, input_derivatives, instance_name=f"damper_{i}"))
        elif coupling == "fvc":
            if key not in cache:
                from .. import dyno
                cache[key] = dyno.run(d, progress=False).fvc
            g = d.geometry
            out.append(FVCDamper(cache[key], g.x_min, g.x_max))
        elif coupling == "linear":
            if linear_rate_N_s_m is None:
                if key not in cache:
                    cache[key] = equivalent_linear_rate(d)
                c = cache[key]
            else:
                c = linear_rate_N_s_m[i] if np.ndim(linear_rate_N_s_m) else linear_rate_N_s_m
            g = d.geometry
            out.append(LinearDamper(c, d.gas_force(0.0), g.x_min, g.x_max))
        else:
            raise RigError(f"unknown coupling {coupling!r}: use native, fmu, fvc or linear")
    return out


# ============================================================================ results

@dataclass
class RigResult:
    """Time histories and figures of one rig run.

    Attributes (arrays over time, corner columns in :data:`CORNERS` order)
    ----------
    t : (n,) s
    r, rd : (n, nc) post displacement (m) and velocity (m/s)
    q, qd, qdd : (n, nq) generalised displacements (from the design position), velocities,
        accelerations: body ``z`` (m), ``theta``, ``phi`` (rad) for the full vehicle, then
        the wheels (m)
    x_d, v_d, F : (n, nc) damper extension (m), velocity (m/s), force (N, + tension)
    tyre_load : (n, nc) tyre force (N, + compression), static included
    static_tyre_load_N : (nc,)
    equilibrium : dict
    metrics : dict (see :func:`metrics`)
    """

    t: np.ndarray
    r: np.ndarray
    rd: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    x_d: np.ndarray
    v_d: np.ndarray
    F: np.ndarray
    tyre_load: np.ndarray
    static_tyre_load_N: np.ndarray
    equilibrium: dict
    vehicle: Vehicle
    coupling: str
    comm_step_s: float
    input_name: str
    wall_time_s: float
    q_eq: np.ndarray = None
    metrics: dict = field(default_factory=dict)

    @property
    def body_acceleration(self):
        """Body heave acceleration at the centre of gravity, m/s^2."""
        return self.qdd[:, 0]

    @property
    def corner_names(self):
        return [c.name for c in self.vehicle.corners]

    def post_relative(self):
        """Wheel and body-corner displacement relative to their posts (m), ``(wheel, body)``."""
        m = self.vehicle.matrices()
        nb = m["nb"]
        body = self.q[:, :nb] @ m["T"].T
        return self.q[:, nb:] - self.r, body - self.r


# ============================================================================ ISO 2631

def wk_weighting(f_hz):
    r"""ISO 2631-1:1997 frequency weighting :math:`W_k` (vertical, seated), complex gain.

    :math:`H = H_h H_l H_t H_s` (standard, Annex A), :math:`s = j 2\pi f`:

    .. math::

        H_h = \frac{s^2}{s^2 + \omega_1 s/Q_1 + \omega_1^2},\quad
        H_l = \frac{\omega_2^2}{s^2 + \omega_2 s/Q_2 + \omega_2^2},\quad
        H_t = \frac{1 + s/\omega_3}{1 + s/(Q_4\omega_4) + s^2/\omega_4^2},\quad
        H_s = \frac{1 + s/(Q_5\omega_5) + s^2/\omega_5^2}{1 + s/(Q_6\omega_6) + s^2/\omega_6^2}
              \left(\frac{\omega_5}{\omega_6}\right)^2

    with :math:`f_1 = 0.4, f_2 = 100, f_3 = f_4 = 12.5, f_5 = 2.37, f_6 = 3.35` Hz,
    :math:`Q_1 = Q_2 = 1/\sqrt2, Q_4 = 0.63, Q_5 = Q_6 = 0.91`.
    """
    s = 2j * np.pi * np.asarray(f_hz, float)
    w = {k: 2 * np.pi * v for k, v in dict(f1=0.4, f2=100.0, f3=12.5, f4=12.5, f5=2.37, f6=3.35).items()}
    q1 = q2 = 1 / math.sqrt(2)
    q4, q5, q6 = 0.63, 0.91, 0.91
    hh = s ** 2 / (s ** 2 + w["f1"] * s / q1 + w["f1"] ** 2)
    hl = w["f2"] ** 2 / (s ** 2 + w["f2"] * s / q2 + w["f2"] ** 2)
    ht = (1 + s / w["f3"]) / (1 + s / (q4 * w["f4"]) + s ** 2 / w["f4"] ** 2)
    hs = (1 + s / (q5 * w["f5"]) + s ** 2 / w["f5"] ** 2) / (1 + s / (q6 * w["f6"]) + s ** 2 / w["f6"] ** 2) * \
        (w["f5"] / w["f6"]) ** 2
    return hh * hl * ht * hs


def weighted(a, fs, weight=wk_weighting):
    """Frequency-weighted signal, filtering in the frequency domain (zero-padded FFT)."""
    a = np.asarray(a, float)
    n = a.size
    N = 1 << int(math.ceil(math.log2(2 * n)))
    A = np.fft.rfft(a - a.mean(), N)
    f = np.fft.rfftfreq(N, 1 / fs)
    return np.fft.irfft(A * weight(f), N)[:n]


def band_rms(y, fs, f_lo, f_hi):
    """RMS of ``y`` in the band ``[f_lo, f_hi)`` Hz (Parseval on the FFT)."""
    y = np.asarray(y, float) - np.mean(y)
    Y = np.fft.rfft(y)
    f = np.fft.rfftfreq(y.size, 1 / fs)
    m = (f >= f_lo) & (f < f_hi)
    w = np.where((f == 0) | (np.isclose(f, fs / 2)), 1.0, 2.0)
    return float(np.sqrt(np.sum(w[m] * np.abs(Y[m]) ** 2)) / y.size)


def frequency_response(t, u, y, f_eval):
    """Ratio ``Y(f)/U(f)`` of the whole-record Fourier transforms at ``f_eval`` (nearest bin).

    Exact for a linear system when the record starts and ends at rest (as
    :func:`damperlab.road.sweep` does, with its fade and rest)."""
    fs = 1.0 / float(np.median(np.diff(t)))
    U = np.fft.rfft(u)
    Y = np.fft.rfft(y)
    f = np.fft.rfftfreq(len(u), 1 / fs)
    k = np.clip(np.round(np.asarray(f_eval) / (f[1] - f[0])).astype(int), 1, f.size - 1)
    return f[k], Y[k] / U[k]


# ============================================================================ simulation

def discretise(A, B, h):
    r"""Exact first-order-hold discretisation: ``X1 = Phi X0 + G0 u0 + G1 (u1 - u0)``.

    ``expm([[A h, B h, 0], [0, 0, I], [0, 0, 0]])`` has the blocks
    :math:`[\Phi, \Gamma_0, \Gamma_1]` in its first block row.
    """
    from scipy.linalg import expm
    n, m = B.shape
    Z = np.zeros((n + 2 * m, n + 2 * m))
    Z[:n, :n] = A * h
    Z[:n, n:n + m] = B * h
    Z[n:n + m, n + m:] = np.eye(m)
    E = expm(Z)
    return E[:n, :n], E[:n, n:n + m], E[:n, n + m:]


def equilibrium(vehicle: Vehicle, couplings, r0=None, iterations=20):
    r"""Static equilibrium with the dampers' static (gas) forces.

    Solves :math:`K q = B_F F_{st}(x_d(q)) + B_r r_0` by fixed-point iteration on the
    static force (the gas spring is far softer than the suspension), then the top-mount
    deflection :math:`\delta = F_{st}/k_b`.

    Returns
    -------
    q : ndarray (nq,)
    delta : ndarray (n_mount,)
    F : ndarray (nc,) static damper forces, N
    x_d : ndarray (nc,) damper extensions, m
    """
    m = vehicle.matrices()
    nc, nb = m["nc"], m["nb"]
    cs = vehicle.corners
    xd0 = np.array([c.damper_static_extension_m for c in cs])
    r0 = np.zeros(nc) if r0 is None else np.asarray(r0, float)
    Br = np.zeros((m["nq"], nc))
    Br[nb:, :] = np.diag(m["kt"])
    kb = np.array([cs[i].top_mount_stiffness_N_m for i in m["mount"]])
    F = np.array([cp.static_force(x) for cp, x in zip(couplings, xd0)])
    q = np.zeros(m["nq"])
    for _ in range(iterations):
        q = np.linalg.solve(m["K"], m["BF"] @ F + Br @ r0)
        s = m["T"] @ q[:nb] - q[nb:]
        delta = np.zeros(nc)
        delta[m["mount"]] = F[m["mount"]] / kb if m["mount"] else 0.0
        xd = xd0 + m["mr"] * s - delta
        Fn = np.array([cp.static_force(x) for cp, x in zip(couplings, xd)])
        if np.max(np.abs(Fn - F)) < 1e-6:
            F = Fn
            break
        F = Fn
    return q, delta[m["mount"]], F, xd


def simulate(vehicle: Vehicle, couplings, inp, comm_step_s=1e-3, progress=False) -> RigResult:
    """Run the rig: vehicle + dampers + post input (see the module docstring for the scheme).

    Parameters
    ----------
    vehicle : Vehicle
    couplings : list
        One per corner (:func:`make_couplings`, or the classes directly).
    inp : damperlab.road.PostInput
        Post displacement and velocity (the four posts; a quarter car uses the column of
        its corner).
    comm_step_s : float
        Communication step, s; the input is linearly interpolated onto its grid.

    Returns
    -------
    RigResult, with :func:`metrics` filled in.

    Raises
    ------
    RigError
        A damper beyond its stroke, or a failed damper step.
    """
    from .._core import CoreError
    h = float(comm_step_s)
    if not (h > 0 and math.isfinite(h)):
        raise RigError(f"comm_step_s must be positive, got {comm_step_s!r}")
    cs = vehicle.corners
    nc = len(cs)
    if len(couplings) != nc:
        raise RigError(f"{len(couplings)} dampers for {nc} corners")
    col = [CORNERS.index(c.name) for c in cs]
    t_in = inp.t - inp.t[0]
    N = int(math.floor(t_in[-1] / h + 1e-9)) + 1
    t = np.arange(N) * h
    r = np.stack([np.interp(t, t_in, inp.r[:, j]) for j in col], axis=1)
    rd = np.stack([np.interp(t, t_in, inp.rd[:, j]) for j in col], axis=1)

    m = vehicle.matrices()
    A, B, T, nb, nq, mount = m["A"], m["B"], m["T"], m["nb"], m["nq"], m["mount"]
    mr = m["mr"]
    n = A.shape[0]
    Phi, G0, G1 = discretise(A, B, h)
    Gd = G0 - G1                     # X1 = Phi X0 + Gd u0 + G1 u1
    q_eq, d_eq, F_eq, xd_eq = equilibrium(vehicle, couplings, r[0])
    X = np.zeros(n)
    X[:nq] = q_eq
    X[2 * nq:] = d_eq
    xd0 = np.array([c.damper_static_extension_m for c in cs])
    # damper extension, velocity from X:  x_d = xd0 + Cx X,  v_d = Cx Xdot (mount: minus delta)
    S = np.zeros((nc, n))
    S[:, :nb] = T
    S[:, nb:nq] = -np.eye(nc)
    Cx = np.zeros((nc, n))
    Cx[:, :nq] = mr[:, None] * S[:, :nq]
    Cv = np.zeros((nc, n))
    Cv[:, nq:2 * nq] = Cx[:, :nq]
    for k, i in enumerate(mount):
        Cx[i, 2 * nq + k] = -1.0
    CxA = Cx @ A                      # v_d = Cx (A X + B u)
    CxB = Cx @ B
    CvA = Cv @ A                      # slope of the rigid part of v_d (mount rate term added below)
    CvB = Cv @ B
    x_lo = np.array([cp.x_min for cp in couplings])
    x_hi = np.array([cp.x_max for cp in couplings])

    Xs = np.empty((N, n))
    Fs = np.empty((N, nc))
    F = np.array([cp.start(0.0, x) for cp, x in zip(couplings, xd_eq)])
    Xs[0] = X
    Fs[0] = F
    u = np.concatenate([r[0], rd[0], F])
    vd_prev = None
    steps = [cp.step for cp in couplings]
    t0w = time.perf_counter()
    try:
        for k in range(N - 1):
            xdam = xd0 + Cx @ X
            vdam = CxA @ X + CxB @ u
            adam = CvA @ X + CvB @ u
            if mount and vd_prev is not None:   # with a mount, the slope of v_d by a backward difference
                adam[mount] = (vdam[mount] - vd_prev[mount]) / h
            if np.any(xdam < x_lo) or np.any(xdam > x_hi):
                i = int(np.argmax((xdam < x_lo) | (xdam > x_hi)))
                raise RigError(f"damper at corner {cs[i].name} reached the end of its stroke at t = {t[k]:.3f} s "
                               f"(extension {xdam[i] * 1e3:.1f} mm, stroke [{x_lo[i] * 1e3:.1f}, "
                               f"{x_hi[i] * 1e3:.1f}] mm): reduce the excitation; end stops are not modelled")
            t1 = t[k + 1]
            Fn = np.array([st(t1, h, xdam[i], vdam[i], vdam[i], adam[i]) for i, st in enumerate(steps)])
            u1 = np.concatenate([r[k + 1], rd[k + 1], Fn])
            X = Phi @ X + Gd @ u + G1 @ u1
            u = u1
            vd_prev = vdam
            Xs[k + 1] = X
            Fs[k + 1] = Fn
            if not np.all(np.isfinite(X)):
                raise RigError(f"the rig state became non-finite at t = {t1:.3f} s (unstable coupling: "
                               "reduce comm_step_s, or raise the top-mount damping)")
    except CoreError as exc:
        raise RigError(f"damper step failed at t = {t[k]:.3f} s: {exc}") from None
    finally:
        for cp in couplings:
            cp.close()
    wall = time.perf_counter() - t0w
    U = np.concatenate([r, rd, Fs], axis=1)
    Xd = Xs @ A.T + U @ B.T
    q, qd, qdd = Xs[:, :nq], Xs[:, nq:2 * nq], Xd[:, nq:2 * nq]
    x_d = xd0 + Xs @ Cx.T
    v_d = Xd @ Cx.T
    w, wdot = q[:, nb:], qd[:, nb:]
    static_tyre = np.array([c.static_body_load_N + c.unsprung_mass_kg * G for c in cs])
    tyre = static_tyre + m["kt"] * (r - w) + m["ct"] * (rd - wdot)
    static_tyre_eq = static_tyre + m["kt"] * (r[0] - q_eq[nb:])
    res = RigResult(t, r, rd, q, qd, qdd, x_d, v_d, Fs, tyre, static_tyre_eq,
                    dict(q_m=q_eq.tolist(), damper_extension_mm=(xd_eq * 1e3).tolist(),
                         damper_static_force_N=F_eq.tolist(),
                         body_rise_from_gas_mm=float(q_eq[0] * 1e3)),
                    vehicle, couplings[0].name if couplings else "", h, inp.name, wall, q_eq)
    res.metrics = metrics(res)
    return res


def metrics(res: RigResult) -> dict:
    """Comfort and road-holding figures of a run.

    - ``body_acceleration_rms_m_s2``: RMS of the heave acceleration at the centre of gravity;
    - ``body_acceleration_weighted_rms_m_s2``: the same after ISO 2631-1 :math:`W_k`;
    - ``dynamic_wheel_load_rel_rms``: per corner, RMS of the tyre-load variation over the
      static load (road holding);
    - ``damper_travel_range_mm``: per corner, max - min damper extension;
    - ``wheel_lift_fraction``: per corner, share of the time the tyre load is below 0 (the
      linear tyre keeps pulling: lift-off is flagged, not modelled);
    - damper force and velocity RMS, pitch and roll acceleration RMS, ``wall_time_s``.
    """
    fs = 1.0 / res.comm_step_s
    a = res.body_acceleration
    names = res.corner_names
    dyn = res.tyre_load - res.static_tyre_load_N
    out = {
        "vehicle": res.vehicle.name, "model": res.vehicle.kind, "coupling": res.coupling,
        "input": res.input_name, "comm_step_ms": res.comm_step_s * 1e3, "duration_s": float(res.t[-1]),
        "body_acceleration_rms_m_s2": float(np.sqrt(np.mean((a - a.mean()) ** 2))),
        "body_acceleration_weighted_rms_m_s2": float(np.sqrt(np.mean(weighted(a, fs) ** 2))),
        "dynamic_wheel_load_rel_rms": {nm: float(np.sqrt(np.mean(dyn[:, i] ** 2)) / res.static_tyre_load_N[i])
                                       for i, nm in enumerate(names)},
        "damper_travel_range_mm": {nm: float(np.ptp(res.x_d[:, i]) * 1e3) for i, nm in enumerate(names)},
        "damper_force_rms_N": {nm: float(np.std(res.F[:, i])) for i, nm in enumerate(names)},
        "damper_velocity_rms_m_s": {nm: float(np.std(res.v_d[:, i])) for i, nm in enumerate(names)},
        "wheel_lift_fraction": {nm: float(np.mean(res.tyre_load[:, i] < 0)) for i, nm in enumerate(names)},
        "equilibrium": res.equilibrium,
        "wall_time_s": res.wall_time_s,
        "steps": int(res.t.size - 1),
    }
    if res.vehicle.kind == "full":
        out["pitch_acceleration_rms_rad_s2"] = float(np.std(res.qdd[:, 1]))
        out["roll_acceleration_rms_rad_s2"] = float(np.std(res.qdd[:, 2]))
    return out


def run(vehicle, dampers, inp, coupling="native", comm_step_ms=1.0, input_derivatives=True, fmu_dir=None,
        linear_rate_N_s_m=None) -> RigResult:
    """Convenience: build the couplings and :func:`simulate`.

    Examples
    --------
    >>> from damperlab import rig, road
    >>> from damperlab.model import Damper
    >>> car = rig.Vehicle.load("vehicles/passenger_car.toml")                # doctest: +SKIP
    >>> res = rig.run(car, [Damper.load("damper_a"), Damper.load("damper_b")],
    ...               road.iso8608("C", 20.0, 5.0), coupling="fvc")          # doctest: +SKIP
    """
    if not isinstance(vehicle, Vehicle):
        vehicle = Vehicle.load(vehicle)
    h = float(comm_step_ms) * 1e-3
    cps = make_couplings(dampers, coupling, vehicle, h, input_derivatives, fmu_dir, linear_rate_N_s_m)
    res = simulate(vehicle, cps, inp, h)
    res.metrics["input_derivatives"] = bool(input_derivatives) if coupling == "fmu" else None
    return res


BANDS_HZ = ((0.5, 2.0), (2.0, 4.0), (4.0, 8.0), (8.0, 16.0), (16.0, 30.0))


def compare_bands(a: RigResult, b: RigResult, corner="RL", bands=BANDS_HZ):
    """Band RMS of the main outputs for two runs of the same input, and their difference (%).

    Outputs: body acceleration, tyre-load variation, damper force and velocity at
    ``corner``.  Returns a list of rows ``{output, band_hz, a, b, diff_pct}``.
    """
    fs = 1.0 / a.comm_step_s
    i = a.corner_names.index(corner)
    outs = {"body acceleration (m/s2)": (a.body_acceleration, b.body_acceleration),
            f"tyre load {corner} (N)": (a.tyre_load[:, i], b.tyre_load[:, i]),
            f"damper force {corner} (N)": (a.F[:, i], b.F[:, i]),
            f"damper velocity {corner} (m/s)": (a.v_d[:, i], b.v_d[:, i])}
    rows = []
    for name, (ya, yb) in outs.items():
        for lo, hi in bands:
            ra, rb = band_rms(ya, fs, lo, hi), band_rms(yb, fs, lo, hi)
            rows.append(dict(output=name, band_hz=[lo, hi], a=ra, b=rb,
                             diff_pct=100 * (rb - ra) / ra if ra > 0 else float("nan")))
    return rows


def transmissibility(res: RigResult, corner="RL", f_lo=0.8, f_hi=30.0, n=300):
    """Body heave and wheel displacement over post displacement at ``corner`` (sweep runs).

    ``H(f) = (y - y0) / (u - u0)`` by :func:`frequency_response` on ``n`` geometric
    frequencies in ``[f_lo, f_hi]`` Hz, ``u`` the post of ``corner``.

    Returns
    -------
    dict
        ``body_f_hz``, ``body`` and ``wheel_f_hz``, ``wheel`` (complex).
    """
    f = np.geomspace(f_lo, f_hi, n)
    i = res.corner_names.index(corner)
    nb = res.q.shape[1] - len(res.corner_names)
    u = res.r[:, i] - res.r[0, i]
    fb, Hb = frequency_response(res.t, u, res.q[:, 0] - res.q[0, 0], f)
    fw, Hw = frequency_response(res.t, u, res.q[:, nb + i] - res.q[0, nb + i], f)
    return dict(body_f_hz=fb, body=Hb, wheel_f_hz=fw, wheel=Hw)


def spectra(res: RigResult, corner="RL"):
    """Welch power spectral densities of body acceleration and tyre load at ``corner``.

    Segments of 4 s (or the whole run when shorter) at the communication rate.

    Returns
    -------
    dict
        ``f_hz``, ``body_acceleration`` ((m/s2)^2/Hz) and ``tyre_load`` (N^2/Hz).
    """
    from scipy.signal import welch
    i = res.corner_names.index(corner)
    fs = 1.0 / res.comm_step_s
    nper = min(len(res.t), int(4 * fs))
    f, Pb = welch(res.body_acceleration, fs=fs, nperseg=nper)
    _, Pt = welch(res.tyre_load[:, i], fs=fs, nperseg=nper)
    return dict(f_hz=f, body_acceleration=Pb, tyre_load=Pt)


def write(results: dict, out_dir, title=None, corner="RL"):
    """Figures, ``summary.json`` and a side-by-side ``report.html`` for runs keyed by label.

    The first run is the reference; each other run gets a band table against it.
    """
    import json
    from .. import report
    from ..report.plot import rig as prig
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    labels = list(results)
    ref = results[labels[0]]
    figs = [prig.time_histories(results, out / "time_histories.png", corner)]
    if "sweep" in ref.input_name:
        figs.append(prig.transmissibility({lab: transmissibility(r, corner) for lab, r in results.items()},
                                          out / "transmissibility.png", corner))
    figs.append(prig.spectra({lab: spectra(r, corner) for lab, r in results.items()},
                             out / "spectra.png", corner))
    bands = {lab: compare_bands(ref, results[lab], corner) for lab in labels[1:]}
    summary = {lab: r.metrics for lab, r in results.items()}
    summary["bands_vs_" + labels[0]] = bands
    (out / "summary.json").write_text(json.dumps(summary, indent=1, default=float))
    import html as _h
    rows = []
    keys = [("body accel RMS (m/s2)", lambda m: m["body_acceleration_rms_m_s2"], "{:.3f}"),
            ("Wk-weighted RMS (m/s2)", lambda m: m["body_acceleration_weighted_rms_m_s2"], "{:.3f}")]
    for c in ref.corner_names:
        keys.append((f"dyn. wheel load {c} (rel. RMS)", lambda m, c=c: m["dynamic_wheel_load_rel_rms"][c], "{:.3f}"))
    for c in ref.corner_names:
        keys.append((f"damper travel {c} (mm)", lambda m, c=c: m["damper_travel_range_mm"][c], "{:.1f}"))
    keys.append(("wall time (s)", lambda m: m["wall_time_s"], "{:.2f}"))
    head = "<tr><th>figure</th>" + "".join(f"<th>{_h.escape(lab)}</th>" for lab in labels) + "</tr>"
    for name, get, fmt in keys:
        rows.append(f"<tr><td>{_h.escape(name)}</td>" + "".join(
            f"<td>{fmt.format(get(results[lab].metrics))}</td>" for lab in labels) + "</tr>")
    text = (f"<p>Vehicle <b>{_h.escape(ref.vehicle.name)}</b> ({ref.vehicle.kind}), input "
            f"<code>{_h.escape(ref.input_name)}</code>, communication step {ref.comm_step_s * 1e3:g} ms. "
            "Static equilibrium with the dampers' gas forces solved first (body rise "
            f"{ref.equilibrium['body_rise_from_gas_mm']:.2f} mm). Comfort: RMS and ISO 2631-1 Wk-weighted heave "
            "acceleration; road holding: RMS dynamic wheel load over static load.</p>"
            f"<table>{head}{''.join(rows)}</table>")
    sections = [("Summary", text)]
    for lab, rows_b in bands.items():
        th = "<tr><th>output</th><th>band (Hz)</th><th>" + _h.escape(labels[0]) + "</th><th>" + _h.escape(lab) + \
             "</th><th>difference (%)</th></tr>"
        tr = "".join(f"<tr><td>{_h.escape(rw['output'])}</td><td>{rw['band_hz'][0]:g}-{rw['band_hz'][1]:g}</td>"
                     f"<td>{rw['a']:.4g}</td><td>{rw['b']:.4g}</td><td>{rw['diff_pct']:+.1f}</td></tr>"
                     for rw in rows_b)
        sections.append((f"Where {lab} differs from {labels[0]} (band RMS)", f"<table>{th}{tr}</table>"))
    for f in figs:
        sections.append((Path(f).stem.replace("_", " "), report.img(f)))
    path = out / "report.html"
    path.write_text(report.page(title or f"damperlab rig: {ref.vehicle.name}, {ref.input_name}", sections))
    return path


__all__ = ["Vehicle", "Corner", "RigResult", "RigError", "simulate", "run", "equilibrium", "discretise",
           "metrics", "wk_weighting", "weighted", "band_rms", "frequency_response", "transmissibility",
           "spectra", "compare_bands", "write",
           "make_couplings", "NativeDamper", "FMUDamper", "FVCDamper", "LinearDamper", "CORNERS"]
