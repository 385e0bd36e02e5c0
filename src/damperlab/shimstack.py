"""Shim-stack solver: stacks of annular Kirchhoff plates with unilateral contact.

Every shim is an axisymmetric Kirchhoff annular plate, clamped at the clamp
radius ``b`` (``w = w' = 0``) and free at its own outer radius ``a_i``
(``M_r = V = 0``), with flexural rigidity ``D = E t^3 / (12 (1 - nu^2))``.
The plates are discretised with cubic Hermite elements in ``r`` on one radial
grid shared by all shims, so that neighbouring shims have coincident nodes.

Loads:

* the pressure drop ``dp`` on the seat-side shim over the port band
  ``[port_inner, port_outer]``;
* the seat, a rigid ring at the seat radius that the first shim cannot pass
  (raised by ``preload_mm`` for a dished seat);
* an optional preloaded coil spring, a ring load with stiffness at its radius
  on the rearmost shim that reaches it;
* an optional rigid stop that limits the lift at the seat to ``max_lift_mm``;
* frictionless unilateral node-to-node contact between shims that are
  neighbours at a radius, with the initial gap equal to the thickness of any
  (crossover) shims between them that do not reach that radius.

The contact problem is a linear complementarity problem (LCP) in the contact
forces, affine in ``dp``.  Between changes of the active set the solution is
exactly linear in ``dp``, so :func:`lift_table` follows ``dp`` from 0 and finds
the next ``dp`` at which a contact force vanishes or a gap closes (parametric
principal pivoting).  The lift at the seat radius is then an exact
piecewise-linear function of ``dp`` for the discretised model.

All quantities inside are SI (m, Pa, N).  See ``docs/shimstack.md``.
"""

from __future__ import annotations

import difflib
import math
import tomllib
import warnings
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path

import numpy as np
from scipy.linalg import cholesky, solve_triangular
from scipy.linalg.lapack import dpotrf as _dpotrf, dtrtrs as _dtrtrs
from scipy import sparse
from scipy.optimize import nnls

from .errors import DefinitionError

__all__ = [
    "Shim",
    "Spring",
    "Stack",
    "LiftTable",
    "parse_stack",
    "load_stack_file",
    "lift_table",
    "deflected_shapes",
    "bending_stresses",
    "max_stress",
    "evaluate",
    "flexural_rigidity",
    "closed_form_annular_plate",
]

DEFAULT_ELEMENTS = 24
"""Default number of elements between the clamp and the largest shim OD."""

# ---------------------------------------------------------------------------
# Definitions
# ---------------------------------------------------------------------------


@dataclass(frozen=True)
class Shim:
    """One shim (or orifice disc, crossover, backing washer) in SI units.

    Parameters
    ----------
    od_m : float
        Outer diameter, m.
    thickness_m : float
        Thickness ``t``, m.
    bleed_area_m2 : float
        Always-open notch area if the shim is an orifice disc, m^2.
    source : str
        Dotted key of the definition entry it came from.
    """

    od_m: float
    thickness_m: float
    bleed_area_m2: float = 0.0
    source: str = field(default="", compare=False)

    @property
    def radius_m(self) -> float:
        """Outer radius ``a = od / 2``, m."""
        return 0.5 * self.od_m


@dataclass(frozen=True)
class Spring:
    """Preloaded coil spring acting as a ring load on the back of the stack.

    The force on the stack, towards the seat, is ``F = preload + rate * w``
    where ``w`` is the deflection of the loaded shim at ``radius_m``.
    """

    rate_N_per_m: float
    preload_N: float
    radius_m: float


@dataclass(frozen=True)
class Stack:
    """A validated shim stack, SI units.  Build it with :func:`parse_stack`.

    ``shims`` are listed from the seat outward, with ``count`` expanded.
    """

    clamp_radius_m: float
    seat_radius_m: float
    port_inner_radius_m: float
    port_outer_radius_m: float
    young_modulus_Pa: float
    poisson_ratio: float
    shims: tuple
    yield_stress_Pa: float | None = None
    max_lift_m: float | None = None
    seat_preload_m: float = 0.0
    spring: Spring | None = None
    file: str = field(default="<dict>", compare=False)
    key: str = field(default="stack", compare=False)
    warnings: tuple = field(default=(), compare=False)

    @property
    def seat_diameter_m(self) -> float:
        """Seat diameter, m."""
        return 2.0 * self.seat_radius_m

    @property
    def clamp_diameter_m(self) -> float:
        """Clamp diameter, m."""
        return 2.0 * self.clamp_radius_m

    @property
    def bleed_area_m2(self) -> float:
        """Always-open bleed area, the sum of the orifice-disc notch areas, m^2."""
        return float(sum(s.bleed_area_m2 for s in self.shims))

    def flow_area_m2(self, lift_m):
        """Flow area ``A = A_bleed + pi * D_seat * y`` for lift ``y`` (m), m^2."""
        return self.bleed_area_m2 + math.pi * self.seat_diameter_m * np.asarray(lift_m)


_TOP_KEYS = {
    "clamp_diameter_mm", "seat_diameter_mm", "port_inner_diameter_mm",
    "port_outer_diameter_mm", "young_modulus_GPa", "poisson_ratio",
    "yield_stress_MPa", "max_lift_mm", "preload_mm", "spring", "shims",
    "description",
}
_SHIM_KEYS = {"od_mm", "thickness_mm", "count", "bleed_area_mm2", "description"}
_SPRING_KEYS = {"rate_N_per_mm", "preload_N", "diameter_mm"}


def _check_keys(table, allowed, file, key):
    for k in table:
        if k not in allowed:
            close = difflib.get_close_matches(str(k), sorted(allowed), n=1, cutoff=0.5)
            hint = f"; did you mean {close[0]!r}?" if close else ""
            raise DefinitionError(file, f"{key}.{k}", table[k],
                                  f"unknown key{hint} (allowed: {', '.join(sorted(allowed))})")


def _num(table, name, file, key, required=False, default=None):
    full = f"{key}.{name}"
    if name not in table:
        if required:
            raise DefinitionError(file, full, None, "required key is missing")
        return default
    v = table[name]
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise DefinitionError(file, full, v, "must be a finite number")
    try:
        f = float(v)
    except OverflowError:
        raise DefinitionError(file, full, v, "too large for a float") from None
    if not math.isfinite(f):
        raise DefinitionError(file, full, v, "must be a finite number")
    return f


def _upper(v, cap, file, key, why):
    """Refuse a value above its physical upper bound ``cap``."""
    if v is not None and v > cap:
        raise DefinitionError(file, key, v, f"above the physical bound {cap:g} ({why})")


def _table(v, file, key):
    if not isinstance(v, dict):
        raise DefinitionError(file, key, v, "must be a table")
    return v


# Upper bounds of a stack, from what fits in a damper and what a shim is.
MAX_STACK_DIAMETER_MM = 200.0   # standalone stack files: no damper bore is wider
MAX_SHIMS = 100                 # shims in one stack, counts expanded (real stacks: 1-30)
THICK_WARN_SPAN = 0.1           # thickness / free span above which plate theory is rough: warn
THICK_MAX_SPAN = 0.5            # ... and above which the shim is a block, not a plate: refuse
MAX_YOUNG_MODULUS_GPA = 1200.0  # stiffer than any metal (tungsten carbide ~ 700)
MAX_YIELD_STRESS_MPA = 5000.0   # above any spring steel (~ 2000)
MAX_SPRING_RATE_N_PER_MM = 1e4  # a valve spring; 1e4 N/mm is a rigid stop
MAX_SPRING_PRELOAD_N = 1e4      # the pressure force on a 50 mm seat at 50 bar is ~ 1e4 N
MAX_BLEED_AREA_MM2 = 100.0      # a notch larger than a 11 mm hole is no bleed


def parse_stack(table: dict, file: str = "<dict>", key: str = "stack", max_od_mm: float | None = None) -> Stack:
    """Validate a ``[stack]`` table and convert it to SI once.

    Parameters
    ----------
    table : dict
        The stack table as read by :mod:`tomllib` (keys carry their units).
    file : str
        File name used in error messages.
    key : str
        Dotted key prefix of the table, e.g. ``"valves.piston_rebound.stack"``.
    max_od_mm : float, optional
        The largest diameter that fits: the bore inside a damper definition;
        default :data:`MAX_STACK_DIAMETER_MM`.

    Returns
    -------
    Stack
        With ``warnings`` for shims thicker than ``THICK_WARN_SPAN`` of their
        free span ``(od - clamp) / 2`` (plate theory is then rough).

    Raises
    ------
    DefinitionError
        For unknown keys (with a "did you mean" hint) and impossible stacks:
        shim OD inside the clamp, seat outside every shim, non-positive
        thickness, stop below zero lift, spring preload without a rate, etc.
    """
    _table(table, file, key)
    _check_keys(table, _TOP_KEYS, file, key)
    mm = 1e-3
    cap = MAX_STACK_DIAMETER_MM if max_od_mm is None else float(max_od_mm)
    cap_why = "the bore diameter" if max_od_mm is not None else "no damper bore is wider"
    clamp_d = _num(table, "clamp_diameter_mm", file, key, required=True)
    if clamp_d <= 0:
        raise DefinitionError(file, f"{key}.clamp_diameter_mm", clamp_d, "must be > 0")
    _upper(clamp_d, cap, file, f"{key}.clamp_diameter_mm", cap_why)
    seat_d = _num(table, "seat_diameter_mm", file, key, required=True)
    if seat_d <= clamp_d:
        raise DefinitionError(file, f"{key}.seat_diameter_mm", seat_d,
                              f"the seat must lie outside the clamp (clamp_diameter_mm = {clamp_d})")
    pin = _num(table, "port_inner_diameter_mm", file, key, default=clamp_d)
    pout = _num(table, "port_outer_diameter_mm", file, key, default=seat_d)
    if pin < clamp_d:
        raise DefinitionError(file, f"{key}.port_inner_diameter_mm", pin,
                              f"the port cannot reach inside the clamp (clamp_diameter_mm = {clamp_d})")
    if pout > seat_d:
        raise DefinitionError(file, f"{key}.port_outer_diameter_mm", pout,
                              f"pressure acts only inside the seat (seat_diameter_mm = {seat_d})")
    if pout <= pin:
        raise DefinitionError(file, f"{key}.port_outer_diameter_mm", pout,
                              f"must be larger than port_inner_diameter_mm = {pin}")
    E = _num(table, "young_modulus_GPa", file, key, required=True)
    if E <= 0:
        raise DefinitionError(file, f"{key}.young_modulus_GPa", E, "must be > 0")
    _upper(E, MAX_YOUNG_MODULUS_GPA, file, f"{key}.young_modulus_GPa", "stiffer than any shim material")
    nu = _num(table, "poisson_ratio", file, key, required=True)
    if not (0.0 <= nu < 0.5):
        raise DefinitionError(file, f"{key}.poisson_ratio", nu, "must be in [0, 0.5)")
    ys = _num(table, "yield_stress_MPa", file, key)
    if ys is not None and ys <= 0:
        raise DefinitionError(file, f"{key}.yield_stress_MPa", ys, "must be > 0")
    _upper(ys, MAX_YIELD_STRESS_MPA, file, f"{key}.yield_stress_MPa", "stronger than any spring steel")
    stop = _num(table, "max_lift_mm", file, key)
    if stop is not None and stop < 0:
        raise DefinitionError(file, f"{key}.max_lift_mm", stop,
                              "stop below zero lift: the stop disc would push the stack into the seat")
    if stop is not None and stop == 0:
        raise DefinitionError(file, f"{key}.max_lift_mm", stop,
                              "stop at zero lift: the stack could never open (leave the key out for no stop)")
    pre = _num(table, "preload_mm", file, key, default=0.0)
    if pre < 0:
        raise DefinitionError(file, f"{key}.preload_mm", pre,
                              "dished-seat preload must be >= 0 (the seat is raised towards the stack)")

    # shims
    if "shims" not in table:
        raise DefinitionError(file, f"{key}.shims", None, "required: at least one [[shims]] entry")
    raw = table["shims"]
    if not isinstance(raw, list) or not raw:
        raise DefinitionError(file, f"{key}.shims", raw, "must be a non-empty array of tables [[shims]]")
    shims = []
    notes = []
    for i, s in enumerate(raw):
        sk = f"{key}.shims[{i}]"
        _table(s, file, sk)
        _check_keys(s, _SHIM_KEYS, file, sk)
        od = _num(s, "od_mm", file, sk, required=True)
        if od <= clamp_d:
            raise DefinitionError(file, f"{sk}.od_mm", od,
                                  f"shim OD inside the clamp (clamp_diameter_mm = {clamp_d}): "
                                  "it has no free annulus")
        _upper(od, cap, file, f"{sk}.od_mm", cap_why)
        t = _num(s, "thickness_mm", file, sk, required=True)
        if t <= 0:
            raise DefinitionError(file, f"{sk}.thickness_mm", t, "thickness must be > 0")
        span = 0.5 * (od - clamp_d)
        if t > THICK_MAX_SPAN * span:
            raise DefinitionError(file, f"{sk}.thickness_mm", t,
                                  f"thicker than half its free span (od_mm - clamp_diameter_mm) / 2 = {span:g} mm: "
                                  "a block, not a plate; plate theory does not apply")
        if t > THICK_WARN_SPAN * span:
            notes.append(f"{file}: {sk}.thickness_mm = {t:g}: thicker than a tenth of its free span "
                         f"({span:g} mm); thin-plate theory overestimates its lift")
        cnt = s.get("count", 1)
        if isinstance(cnt, bool) or not isinstance(cnt, int) or cnt < 1:
            raise DefinitionError(file, f"{sk}.count", cnt, "must be a positive integer")
        if cnt + len(shims) > MAX_SHIMS:
            raise DefinitionError(file, f"{sk}.count", cnt,
                                  f"the stack would hold {cnt + len(shims)} shims, more than {MAX_SHIMS}")
        bleed = _num(s, "bleed_area_mm2", file, sk, default=0.0)
        if bleed < 0:
            raise DefinitionError(file, f"{sk}.bleed_area_mm2", bleed, "must be >= 0")
        _upper(bleed, min(MAX_BLEED_AREA_MM2, math.pi / 4 * od * od), file, f"{sk}.bleed_area_mm2",
               "a notch cannot be larger than the shim")
        for _ in range(cnt):
            shims.append(Shim(od * mm, t * mm, bleed * mm * mm, source=sk))
    max_od = max(s.od_m for s in shims) / mm
    if seat_d > max_od:
        raise DefinitionError(file, f"{key}.seat_diameter_mm", seat_d,
                              f"seat outside every shim (largest od_mm = {max_od:g}): nothing can seal on it")
    if seat_d > shims[0].od_m / mm:
        raise DefinitionError(file, f"{key}.shims[0].od_mm", shims[0].od_m / mm,
                              f"the first shim rests on the seat and must reach it (seat_diameter_mm = {seat_d})")

    span_max = 0.5 * (max_od - clamp_d)
    _upper(stop, span_max, file, f"{key}.max_lift_mm", f"a lift beyond the free span {span_max:g} mm of the "
                                                      "largest shim is no longer a bending plate")
    _upper(pre, span_max, file, f"{key}.preload_mm", f"a dish beyond the free span {span_max:g} mm of the "
                                                    "largest shim is no longer a bending plate")

    spring = None
    if "spring" in table:
        spk = f"{key}.spring"
        sp = _table(table["spring"], file, spk)
        _check_keys(sp, _SPRING_KEYS, file, spk)
        rate = _num(sp, "rate_N_per_mm", file, spk)
        F0 = _num(sp, "preload_N", file, spk, default=0.0)
        if rate is None:
            if F0 != 0.0:
                raise DefinitionError(file, f"{spk}.rate_N_per_mm", None,
                                      f"spring preload with no spring rate (preload_N = {F0}); "
                                      "give rate_N_per_mm")
            raise DefinitionError(file, f"{spk}.rate_N_per_mm", None, "required key is missing")
        if rate < 0:
            raise DefinitionError(file, f"{spk}.rate_N_per_mm", rate, "must be >= 0")
        _upper(rate, MAX_SPRING_RATE_N_PER_MM, file, f"{spk}.rate_N_per_mm", "a valve spring, not a rigid stop")
        _upper(F0, MAX_SPRING_PRELOAD_N, file, f"{spk}.preload_N", "more than the pressure force on any seat")
        if F0 < 0:
            raise DefinitionError(file, f"{spk}.preload_N", F0, "must be >= 0 (the spring pushes the stack onto the seat)")
        dsp = _num(sp, "diameter_mm", file, spk, required=True)
        if dsp <= clamp_d:
            raise DefinitionError(file, f"{spk}.diameter_mm", dsp,
                                  f"the spring must act outside the clamp (clamp_diameter_mm = {clamp_d})")
        if dsp > max_od:
            raise DefinitionError(file, f"{spk}.diameter_mm", dsp,
                                  f"the spring acts outside every shim (largest od_mm = {max_od:g})")
        spring = Spring(rate / mm, F0, 0.5 * dsp * mm)

    return Stack(
        clamp_radius_m=0.5 * clamp_d * mm,
        seat_radius_m=0.5 * seat_d * mm,
        port_inner_radius_m=0.5 * pin * mm,
        port_outer_radius_m=0.5 * pout * mm,
        young_modulus_Pa=E * 1e9,
        poisson_ratio=nu,
        shims=tuple(shims),
        yield_stress_Pa=None if ys is None else ys * 1e6,
        max_lift_m=None if stop is None else stop * mm,
        seat_preload_m=pre * mm,
        spring=spring,
        file=str(file),
        key=key,
        warnings=tuple(notes),
    )


def _read_toml(path):
    """Parse a stack or definition file; a missing, non-UTF-8 or malformed file is a DefinitionError."""
    from .definition import parse_toml, read_text
    path = Path(path)
    if not path.is_file():
        raise DefinitionError(str(path), "<file>", None, "file not found" if not path.exists() else "not a file")
    return parse_toml(read_text(path), path)


def load_stack_file(path) -> Stack:
    """Read a standalone stack file (a top-level ``[stack]`` table).

    Parameters
    ----------
    path : str or Path

    Returns
    -------
    Stack
    """
    data = _read_toml(path)
    if "stack" not in data:
        hint = " (a damper definition: use evaluate(path, valve=...))" if "valves" in data else ""
        raise DefinitionError(str(path), "stack", None, f"no [stack] table in the file{hint}")
    _check_keys(data, {"stack"}, str(path), "<top level>")
    return parse_stack(data["stack"], file=str(path), key="stack")


# ---------------------------------------------------------------------------
# Plate formulas
# ---------------------------------------------------------------------------


def flexural_rigidity(E, t, nu):
    """Plate flexural rigidity ``D = E t^3 / (12 (1 - nu^2))`` (thesis eq. 10 has ``1 - nu``: wrong)."""
    return E * t**3 / (12.0 * (1.0 - nu**2))


def closed_form_annular_plate(a, b, t, E, nu, q=0.0, P=0.0, r=None):
    """Exact Kirchhoff solution, annular plate clamped at ``b``, free at ``a``.

    ``w = A + B rho^2 + C ln rho + E' rho^2 ln rho + q a^4 rho^4 / (64 D)``
    with ``rho = r/a`` and the constants from ``w(b) = w'(b) = 0``,
    ``M_r(a) = 0`` and ``D d/dr(nabla^2 w)(a) = -P / (2 pi a)`` (free edge
    with the total ring load ``P`` on it; ``P = 0`` gives ``V = 0``).
    Loads: uniform pressure ``q`` on the whole annulus (Timoshenko Table 3
    case 7) and total line load ``P`` along the outer edge (case 8).

    Parameters
    ----------
    a, b, t, E, nu : float
        Outer and inner radius, thickness, Young's modulus, Poisson ratio.
    q, P : float
        Pressure (Pa) and total edge load (N), positive in ``+w``.
    r : array_like, optional
        Radii for the deflection; default ``a``.

    Returns
    -------
    w : ndarray or float
        Deflection at ``r``.
    sigma_b : float
        Radial bending stress magnitude at the clamp,
        ``6 |M_r(b)| / t^2 = 6 D |w''(b)| / t^2``.
    """
    D = flexural_rigidity(E, t, nu)
    beta = b / a
    Q = q * a**4 / (64.0 * D)
    lb = math.log(beta)
    M = np.array([
        [1.0, beta**2, lb, beta**2 * lb],
        [0.0, 2 * beta, 1 / beta, 2 * beta * lb + beta],
        [0.0, 2 + 2 * nu, -1 + nu, 3 + nu],
        [0.0, 0.0, 0.0, 4.0],
    ])
    rhs = np.array([
        -Q * beta**4,
        -4 * Q * beta**3,
        -(12 * Q + 4 * nu * Q),
        -32 * Q - P * a**2 / (2 * math.pi * D),
    ])
    A, B, C, Ee = np.linalg.solve(M, rhs)
    rr = np.asarray(a if r is None else r, dtype=float) / a
    with np.errstate(divide="ignore"):
        lr = np.log(rr)
    w = A + B * rr**2 + C * lr + Ee * rr**2 * lr + Q * rr**4
    wrr_b = 2 * B - C / beta**2 + Ee * (2 * lb + 3) + 12 * Q * beta**2
    sigma_b = 6.0 * D * abs(wrr_b) / (a**2 * t**2)
    return (float(w) if np.ndim(w) == 0 else w), sigma_b


# ---------------------------------------------------------------------------
# Finite-element model
# ---------------------------------------------------------------------------

_GX, _GW = np.polynomial.legendre.leggauss(8)
_GX = 0.5 * (_GX + 1.0)
_GW = 0.5 * _GW


def _hermite(xi, h):
    """Cubic Hermite shape functions on an element of length ``h``.

    ``N = [1 - 3x^2 + 2x^3, h(x - 2x^2 + x^3), 3x^2 - 2x^3, h(-x^2 + x^3)]``
    with ``x = (r - r1)/h``; returns ``N, dN/dr, d2N/dr2`` with shape
    ``broadcast(xi, h) + (4,)``.
    """
    x = np.asarray(xi, float)
    h = np.asarray(h, float)
    x, h = np.broadcast_arrays(x, h)
    N = np.stack([1 - 3 * x**2 + 2 * x**3, h * (x - 2 * x**2 + x**3),
                  3 * x**2 - 2 * x**3, h * (-x**2 + x**3)], axis=-1)
    dN = np.stack([-6 * x + 6 * x**2, h * (1 - 4 * x + 3 * x**2),
                   6 * x - 6 * x**2, h * (-2 * x + 3 * x**2)], axis=-1) / h[..., None]
    d2N = np.stack([-6 + 12 * x, h * (-4 + 6 * x), 6 - 12 * x, h * (-2 + 6 * x)],
                   axis=-1) / (h[..., None] ** 2)
    return N, dN, d2N


@dataclass
class _Model:
    stack: Stack
    nodes: np.ndarray          # common radial grid, nodes[0] = clamp radius
    n_nodes: np.ndarray        # per shim: index of its outer node
    offset: np.ndarray         # per shim: first global DOF (shared by the shims of one pack)
    ndof: int
    Y: np.ndarray              # Kinv C^T, (ndof, m)
    u0: np.ndarray             # Kinv f0 (preload)
    u1: np.ndarray             # Kinv f1 (unit dp)
    g: np.ndarray              # initial gaps
    kind: np.ndarray           # 0 contact, 1 seat, 2 stop
    pair: np.ndarray           # (m, 2) shim indices of contacts (-1 for seat/stop)
    cnode: np.ndarray          # element index of a contact, node index of seat/stop
    G: np.ndarray              # C Kinv C^T
    q0: np.ndarray             # C u0 - g
    q1: np.ndarray             # C u1
    seat_dof: int
    hseat: np.ndarray          # (Kinv C^T)[seat_dof, :]


def _node_of(nodes, r):
    j = int(np.argmin(np.abs(nodes - r)))
    return j


def _grid(stack: Stack, n_elements: int) -> np.ndarray:
    b = stack.clamp_radius_m
    radii = [b] + [s.radius_m for s in stack.shims] + [
        stack.seat_radius_m, stack.port_inner_radius_m, stack.port_outer_radius_m]
    if stack.spring is not None:
        radii.append(stack.spring.radius_m)
    a_max = max(s.radius_m for s in stack.shims)
    radii = np.unique(np.round(np.asarray(radii) / a_max, 12)) * a_max
    h = (a_max - b) / n_elements
    pts = [radii[:1]]
    for r0, r1 in zip(radii[:-1], radii[1:]):
        m = max(1, int(math.ceil((r1 - r0) / h - 1e-9)))
        pts.append(np.linspace(r0, r1, m + 1)[1:])
    return np.concatenate(pts)


@lru_cache(maxsize=64)
def _packs(shims):
    """Runs of identical adjacent shims: ``[(first index, count), ...]``.

    Identical shims (same OD, thickness, bleed) in contact bend together: with
    no friction between them a pack of ``n`` has the rigidity ``n D`` of one
    plate, ``D = E t^3 / (12 (1 - nu^2))``, and each carries ``1/n`` of the
    moment at the pack's common curvature.  Solving the pack as one plate makes
    the cost independent of ``count`` (checked against the shim-by-shim
    solution for n = 2..5 in tests/test_shimstack.py).
    """
    out = []
    for i, sh in enumerate(shims):
        if out and shims[out[-1][0]] == sh:
            out[-1][1] += 1
        else:
            out.append([i, 1])
    return [tuple(p) for p in out]


def _model(stack: Stack, n_elements: int = DEFAULT_ELEMENTS) -> _Model:
    nu = stack.poisson_ratio
    E = stack.young_modulus_Pa
    nodes = _grid(stack, n_elements)
    ne = len(nodes) - 1
    h = np.diff(nodes)
    # element matrices for D = 1, all elements at once: (ne, 4, 4)
    _, dN, d2N = _hermite(_GX[None, :], h[:, None])          # (ne, nq, 4)
    r = nodes[:-1, None] + h[:, None] * _GX[None, :]          # (ne, nq)
    wq = 2 * math.pi * _GW[None, :] * h[:, None] * r          # 2 pi r dr
    Bt = dN / r[..., None]                                    # w'/r
    Ke = (np.einsum("eq,eqi,eqj->eij", wq, d2N, d2N)
          + nu * (np.einsum("eq,eqi,eqj->eij", wq, d2N, Bt)
                  + np.einsum("eq,eqi,eqj->eij", wq, Bt, d2N))
          + np.einsum("eq,eqi,eqj->eij", wq, Bt, Bt))
    N, _, _ = _hermite(_GX[None, :], h[:, None])
    fe = np.einsum("eq,eqi->ei", wq, N)                       # unit pressure

    packs = _packs(stack.shims)
    shims = [stack.shims[i] for i, _ in packs]                # one plate per pack
    counts = [c for _, c in packs]
    pack_of = np.concatenate([np.full(c, k) for k, (_, c) in enumerate(packs)])
    first = [i for i, _ in packs]
    last = [i + c - 1 for i, c in packs]
    nsh = len(shims)
    n_nodes = np.array([_node_of(nodes, s.radius_m) for s in shims])
    ndofs = 2 * n_nodes
    offset = np.concatenate([[0], np.cumsum(ndofs)[:-1]])
    ndof = int(ndofs.sum())

    j_seat = _node_of(nodes, stack.seat_radius_m)
    j_pin = _node_of(nodes, stack.port_inner_radius_m)
    j_pout = _node_of(nodes, stack.port_outer_radius_m)

    def wdof(i, j):
        return int(offset[i] + 2 * (j - 1))

    Kblocks = []
    f0 = np.zeros(ndof)
    f1 = np.zeros(ndof)
    spring_shim = -1
    if stack.spring is not None:
        j_sp = _node_of(nodes, stack.spring.radius_m)
        spring_shim = max(i for i in range(nsh) if n_nodes[i] >= j_sp)
    eidx = np.arange(ne)
    L = np.stack([2 * eidx, 2 * eidx + 1, 2 * eidx + 2, 2 * eidx + 3], axis=1)  # +2 shifted
    for i, s in enumerate(shims):
        n = int(n_nodes[i])
        D = counts[i] * flexural_rigidity(E, s.thickness_m, nu)
        Kx = np.zeros((2 * n + 2, 2 * n + 2))
        Li = L[:n]
        np.add.at(Kx, (Li[:, :, None], Li[:, None, :]), D * Ke[:n])
        K = Kx[2:, 2:]
        if i == spring_shim:
            K[2 * (j_sp - 1), 2 * (j_sp - 1)] += stack.spring.rate_N_per_m
            f0[wdof(i, j_sp)] -= stack.spring.preload_N
        if i == 0:
            fx = np.zeros(2 * n + 2)
            np.add.at(fx, L[j_pin:j_pout], fe[j_pin:j_pout])
            f1[offset[0]:offset[0] + 2 * n] = fx[2:]
        Kblocks.append(np.linalg.inv(K))

    # constraints  C w <= g, reactions lam >= 0 enter as K w = f - C^T lam
    rows, kind, pair, cnode, g = [], [], [], [], []

    def ring(sign, dof):
        c = np.zeros(ndof)
        c[dof] = sign
        return c

    seat_dof = wdof(0, j_seat)
    rows.append(ring(-1.0, seat_dof)); g.append(-stack.seat_preload_m)
    kind.append(1); pair.append((-1, -1)); cnode.append(j_seat)
    if stack.max_lift_m is not None:
        rows.append(ring(1.0, seat_dof)); g.append(stack.seat_preload_m + stack.max_lift_m)
        kind.append(2); pair.append((-1, -1)); cnode.append(j_seat)
    # contact: uniform contact pressure per element between the two shims that
    # are neighbours on it; the row is the area-weighted mean gap
    # (f_e / A_e) . (u_p - u_q) <= g, with f_e = int N 2 pi r dr, A_e = int 2 pi r dr
    thick = np.array([c * s.thickness_m for s, c in zip(shims, counts)])
    area = math.pi * (nodes[1:] ** 2 - nodes[:-1] ** 2)
    for e in range(ne):
        present = [i for i in range(nsh) if n_nodes[i] >= e + 1]
        for p, qq in zip(present[:-1], present[1:]):
            c = np.zeros(ndof)
            for i, sgn in ((p, 1.0), (qq, -1.0)):
                loc = offset[i] + np.arange(2 * e - 2, 2 * e + 2)
                ok = loc >= offset[i]
                c[loc[ok]] += sgn * fe[e][ok] / area[e]
            rows.append(c); g.append(float(thick[p + 1:qq].sum()))
            kind.append(0); pair.append((last[p], first[qq])); cnode.append(e)
    C = np.array(rows)
    g = np.array(g)
    Y = np.zeros((ndof, len(rows)))                           # Kinv C^T, block by block
    for i in range(nsh):
        o, n2 = int(offset[i]), int(2 * n_nodes[i])
        Ci = C[:, o:o + n2]
        ri = np.flatnonzero(np.any(Ci != 0.0, axis=1))   # the rows that touch shim i
        Y[o:o + n2, ri] = Kblocks[i] @ Ci[ri].T
    G = sparse.csr_matrix(C) @ Y
    G = 0.5 * (G + G.T)
    u0 = np.concatenate([Kb @ f0[int(o):int(o) + Kb.shape[0]] for Kb, o in zip(Kblocks, offset)])
    u1 = np.concatenate([Kb @ f1[int(o):int(o) + Kb.shape[0]] for Kb, o in zip(Kblocks, offset)])
    q0 = C @ u0 - g
    q1 = C @ u1
    return _Model(stack, nodes, n_nodes[pack_of], offset[pack_of], ndof, Y, u0, u1, g,
                  np.array(kind), np.array(pair), np.array(cnode), G, q0, q1, seat_dof, Y[seat_dof].copy())


def _lcp(G, q, shift=1e-13):
    """Solve ``s = G lam - q >= 0, lam >= 0, lam.s = 0`` for SPD ``G``.

    Equivalent to ``min 1/2 lam^T G lam - q^T lam, lam >= 0``; with
    ``G = L L^T`` this is the non-negative least-squares problem
    ``min ||L^T lam - L^{-1} q||``, solved exactly by Lawson-Hanson NNLS.
    """
    if len(q) == 0:
        return np.zeros(0)
    # the seat and stop rows are +-the same DOF, so G is only semi-definite
    # when a stop exists; a relative 1e-13 shift keeps the factor regular
    eps = shift * float(np.max(np.diag(G)))
    # LAPACK directly (what cholesky / solve_triangular call, without their
    # checks, which cost more than the factorisation of the small rate LCPs)
    Gs = G + eps * np.eye(len(q))
    Lc, info = _dpotrf(Gs, lower=1, clean=1)
    if info != 0:
        Lc = cholesky(Gs, lower=True)         # raises LinAlgError as before
    y, info = _dtrtrs(Lc, q, lower=1)
    if info != 0:                             # pragma: no cover - singular factor
        y = solve_triangular(Lc, q, lower=True)
    lam, _ = nnls(Lc.T, y, maxiter=50 * len(q))
    return lam


def _force_scale(stack, dp_Pa: float = 200e5) -> float:
    """A force scale of the stack (N): the port load at ``dp_Pa`` (200 bar unless given),
    ``dp pi (r_po^2 - r_pi^2)``, plus the spring preload."""
    f = dp_Pa * math.pi * (stack.port_outer_radius_m**2 - stack.port_inner_radius_m**2)
    return f + (stack.spring.preload_N if stack.spring is not None else 0.0)


def _lcp_valid(M, lam, q) -> bool:
    """Whether ``lam`` solves the LCP of ``M`` for ``q``: no gap below ``-tol_s``, and no
    constraint that both pushes (``lam > tol_l``) and is open (``s > tol_s``), with
    ``tol_l = 1e-8 F`` and ``tol_s = 1e-8 F G_kk`` for the stack's force scale ``F``."""
    if lam.size == 0:
        return True
    f_ref = _force_scale(M.stack)
    tol_s = 1e-8 * f_ref * np.diag(M.G)
    s = M.G @ lam - q
    return not (np.any(s < -tol_s) or np.any((lam > 1e-8 * f_ref) & (s > tol_s)))


def _solve_state(M: _Model, dp):
    """Static solution at one ``dp``: returns the extended DOF vector and forces.

    The NNLS answer is checked against the complementarity conditions
    (:func:`_lcp_valid`). On a semi-definite ``G`` (seat and stop rows on one
    DOF) the 1e-13 shift can leave the factor too ill-conditioned for NNLS; the
    solve is then repeated with larger shifts, and a state that never passes is
    an error, never a result.
    """
    q = M.q0 + dp * M.q1
    for shift in (1e-13, 1e-12, 1e-11, 1e-10):
        lam = _lcp(M.G, q, shift)
        if _lcp_valid(M, lam, q):
            break
    else:
        raise RuntimeError(f"shim stack: no valid contact state at dp = {dp / 1e5:.6g} bar")
    w = M.u0 + dp * M.u1 - M.Y @ lam
    return w, lam


# ---------------------------------------------------------------------------
# Lift table
# ---------------------------------------------------------------------------


@dataclass
class LiftTable:
    """Exact piecewise-linear lift ``y(dp)`` at the seat radius.

    Attributes
    ----------
    dp_Pa : ndarray
        Increasing pressure drops, starting at 0 and ending at ``dp_max``.
    lift_m : ndarray
        Lift at the seat radius at ``dp_Pa`` (linear in between).
    breakpoints_Pa : ndarray
        Interior points of ``dp_Pa``: contact-set changes, crack pressure,
        stop reached.
    contact_sets : list of tuple
        Per segment ``[dp_Pa[k], dp_Pa[k+1]]``: sorted pairs ``(i, j)`` of
        shim indices (0 = on the seat, ``count`` expanded) that touch.
    seat_closed, on_stop : ndarray of bool
        Per segment: the stack rests on the seat / on the stop.
    contact_radii_m : list of dict
        Per segment: ``{(i, j): mid radii of the elements in contact}``.
    events_Pa : ndarray
        Every change of the active set, including those while the stack
        rests on the seat (merged out of ``dp_Pa``: the lift is 0 there).
    """

    dp_Pa: np.ndarray
    lift_m: np.ndarray
    breakpoints_Pa: np.ndarray
    contact_sets: list
    seat_closed: np.ndarray
    on_stop: np.ndarray
    contact_radii_m: list
    events_Pa: np.ndarray = field(default_factory=lambda: np.zeros(0))

    def lift(self, dp):
        """Lift at ``dp`` (Pa) by ``np.interp``; 0 for ``dp <= 0``.

        Above the last table point the last segment is extended linearly
        (exact until the next event, which the table does not know).
        """
        dp = np.asarray(dp, float)
        y = np.interp(dp, self.dp_Pa, self.lift_m)
        hi = dp > self.dp_Pa[-1]
        if np.any(hi):
            slope = (self.lift_m[-1] - self.lift_m[-2]) / (self.dp_Pa[-1] - self.dp_Pa[-2])
            y = np.where(hi, self.lift_m[-1] + slope * (dp - self.dp_Pa[-1]), y)
        return np.where(dp <= 0, 0.0, y)


def _rate_active_set(G, q1, lam, s, tol_l, tol_s, scale_rate):
    """Active set for the next segment from the rate problem at a state.

    Strongly active ``P`` (``lam > 0``) stay active; for the degenerate set
    ``Z`` (``lam = s = 0``) solve the rate LCP with the Schur complement
    ``S = G_ZZ - G_ZP G_PP^-1 G_PZ``, ``r = q1_Z - G_ZP G_PP^-1 q1_P``:
    ``S x - r >= 0, x >= 0``; those with ``x > 0`` become active.
    """
    P = lam > tol_l
    Z = (~P) & (s <= tol_s)
    if not Z.any():
        return P
    iz = np.flatnonzero(Z)
    ip = np.flatnonzero(P)
    GZZ = G[np.ix_(iz, iz)]
    r = q1[iz]
    if ip.size:
        GPP = G[np.ix_(ip, ip)]
        GPZ = G[np.ix_(ip, iz)]
        X = np.linalg.solve(GPP, np.column_stack([GPZ, q1[ip]]))
        S = GZZ - GPZ.T @ X[:, :-1]
        r = r - GPZ.T @ X[:, -1]
    else:
        S = GZZ
    S = 0.5 * (S + S.T)
    x = _lcp(S, r)
    A = P.copy()
    A[iz[x * scale_rate > tol_l]] = True
    return A


def _pivot_tolerances(M: _Model, dp_max: float):
    """Zero tolerances of the pivoting tracers: the force scale ``f_ref`` (the port load at
    ``dp_max`` plus the spring preload, :func:`_force_scale`), ``1e-10 f_ref`` for the
    contact forces, and per constraint the gap that this force opens, ``1e-10 f_ref G_kk``.
    Returns ``(f_ref, tol_l, tol_s)``."""
    f_ref = _force_scale(M.stack, dp_max)
    return f_ref, 1e-10 * f_ref, 1e-10 * f_ref * np.diag(M.G)


def _trace_reference(M: _Model, dp_max: float):
    """The first tracer: re-solves ``G_AA`` at every event (slow, kept as a test reference)."""
    G, q0, q1 = M.G, M.q0, M.q1
    m = len(q0)
    _, tol_l, tol_s = _pivot_tolerances(M, dp_max)
    delta = M.stack.seat_preload_m
    stop = M.stack.max_lift_m

    lam = _lcp(G, q0)
    s = G @ lam - q0
    dp = 0.0
    A = _rate_active_set(G, q1, lam, s, tol_l, tol_s, dp_max)

    def lift_at(dp_, lam_):
        return M.u0[M.seat_dof] + dp_ * M.u1[M.seat_dof] - M.hseat @ lam_ - delta

    def solve_set(A, dp):
        """Forces and their rates for active set ``A`` at ``dp``, and the gaps."""
        ia = np.flatnonzero(A)
        lam = np.zeros(m)
        dlam = np.zeros(m)
        if ia.size:
            sol = np.linalg.solve(G[np.ix_(ia, ia)],
                                  np.column_stack([q0[ia] + dp * q1[ia], q1[ia]]))
            lam[ia] = sol[:, 0]
            dlam[ia] = sol[:, 1]
        s = G @ lam - (q0 + dp * q1)
        ds = G @ dlam - q1
        s[A] = 0.0
        ds[A] = 0.0
        return lam, dlam, s, ds

    dps = [0.0]
    ys = [lift_at(0.0, lam)]
    sets = []
    state = solve_set(A, dp)
    n_zero = 0
    for _ in range(20 * m + 50):
        lam, dlam, s, ds = state
        t = dp_max - dp
        k_ev = -1
        leave = A & (dlam * dp_max < -tol_l)
        if leave.any():
            tl = np.where(leave, np.maximum(lam, 0.0) / np.where(leave, -dlam, 1.0), np.inf)
            k = int(np.argmin(tl))
            if tl[k] < t:
                t, k_ev = float(tl[k]), k
        enter = (~A) & (ds * dp_max < -tol_s)
        if enter.any():
            ts = np.where(enter, np.maximum(s, 0.0) / np.where(enter, -ds, 1.0), np.inf)
            k = int(np.argmin(ts))
            if ts[k] < t:
                t, k_ev = float(ts[k]), k
        lam = lam + t * dlam
        s = s + t * ds
        # anti-cycling: repeated zero-length steps come from round-off in
        # degenerate contacts (zero force and zero gap); coarsen the
        # tolerances by 10 after every 4 such steps in a row
        n_zero = n_zero + 1 if t <= 1e-12 * dp_max else 0
        if n_zero and n_zero % 4 == 0:
            tol_l = tol_l * 10.0
            tol_s = tol_s * 10.0
        if t > 1e-12 * dp_max:
            dp = dp + t
            dps.append(dp)
            ys.append(lift_at(dp, lam))
            sets.append(A.copy())
        if k_ev < 0 or dp >= dp_max * (1 - 1e-14):
            break
        # next active set: try the single pivot of the event index; accept it
        # if the rates are consistent (a leaving force's gap opens, an
        # entering force grows), else solve the rate LCP (degenerate event)
        # after a zero-length step use the rate LCP at once (no cycling)
        ok = t > 1e-12 * dp_max
        if ok:
            A_try = A.copy()
            A_try[k_ev] = not A[k_ev]
            st = solve_set(A_try, dp)
            lam_t, dlam_t, s_t, ds_t = st
        ok = ok and (np.all(lam_t[A_try] >= -tol_l) and np.all(s_t[~A_try] >= -tol_s[~A_try])
              and (dlam_t[k_ev] * dp_max > tol_l if A_try[k_ev] else ds_t[k_ev] * dp_max >= -tol_s[k_ev]))
        if ok:
            A, state = A_try, st
        else:
            A = _rate_active_set(G, q1, lam, s, tol_l, tol_s, dp_max)
            state = solve_set(A, dp)
        if A[M.kind == 2].any():
            # on the stop: the lift stays at max_lift for all larger dp, so
            # the table ends with one flat segment (contact changes behind
            # the stop do not move the seat radius)
            dps.append(dp_max)
            ys.append(stop)
            sets.append(A.copy())
            dp = dp_max
            break
    else:  # pragma: no cover - guard
        raise RuntimeError("shim stack: active-set tracing did not terminate")

    dps = np.array(dps)
    dps[-1] = dp_max
    ys = np.array(ys)
    seat_closed = np.array([bool(a[M.kind == 1].any()) for a in sets])
    on_stop = np.array([bool(a[M.kind == 2].any()) for a in sets])
    # snap exactly: on the seat the lift is 0, on the stop it is max_lift
    for k in range(len(sets)):
        if seat_closed[k]:
            ys[k] = ys[k + 1] = 0.0
        if on_stop[k]:
            ys[k] = ys[k + 1] = stop
    ys = np.maximum(ys, 0.0)
    events = dps[1:-1].copy()
    # merge consecutive segments on the seat: contact changes there do not
    # move the lift (it is 0), so they are not breakpoints of y(dp)
    keep = [0]
    for k in range(1, len(sets)):
        if seat_closed[k] and seat_closed[k - 1]:
            continue
        keep.append(k)
    dps = np.append(dps[keep], dps[-1])
    ys = np.append(ys[keep], ys[-1])
    merged = [sets[k2 - 1] for k2 in keep[1:]] + [sets[-1]]
    sets = merged
    seat_closed = seat_closed[keep]
    on_stop = on_stop[keep]
    contact_sets, radii = [], []
    for a in sets:
        sel = a & (M.kind == 0)
        d = {}
        for (i, j), node in zip(M.pair[sel], M.cnode[sel]):
            d.setdefault((int(i), int(j)), []).append(float(0.5 * (M.nodes[node] + M.nodes[node + 1])))
        contact_sets.append(tuple(sorted(d)))
        radii.append({k: tuple(v) for k, v in sorted(d.items())})
    return LiftTable(dps, ys, dps[1:-1].copy(), contact_sets, seat_closed, on_stop, radii, events)


# -- fast tracer: principal pivoting on a tableau ----------------------------
#
# With active set A (lam_A and s_I basic, s_A = lam_I = 0) the system
# s = G lam - q(dp) is written in the basis of the basic variables b:
#
#     b = T[:, :m] @ n + T[:, m],      d b / d dp = T[:, m + 1],
#
# n the nonbasic variables (s_A, lam_I), which are zero at the solution, so
# T[:, m] holds the values (lam_k for k in A, s_k otherwise) at the current
# dp and T[:, m + 1] their rates.  Row m is the lift at the seat radius,
# y = y_c(dp) - hseat . lam, carried along as one more basic row.  T is the
# principal pivot transform of the tableau [G | -q | -q1] on A:
#
#     T_AA = G_AA^-1,  T_AI = -G_AA^-1 G_AI,  T_IA = G_IA G_AA^-1,
#     T_II = G_II - G_IA G_AA^-1 G_AI       (likewise the value columns).
#
# An event (a basic variable reaching 0) is one diagonal pivot: a rank-one
# update of T, O(m^2), instead of a fresh solve with G_AA and two products
# with G.  Every diagonal pivot exists: the principal pivot transforms of
# the SPD G are P-matrices (positive diagonals); the seat and stop rows
# (+- the same DOF, so G is only semi-definite) are never active together.
# Column m + 2 is the direction of the homotopy that finds the state at
# dp = 0 by the same pivoting (see _trace).
#
# The rank-one update is BLAS dger on column blocks of the Fortran-ordered
# T, each small enough that OpenBLAS runs it on one thread: on a busy
# machine a threaded BLAS call on matrices this small can cost milliseconds,
# so the tracer makes none (no LAPACK factorisation of an m x m matrix).

from scipy.linalg.blas import dger as _dger

_BLAS_SERIAL = 6144
"""Elements per BLAS level-2 call: OpenBLAS runs ``dger`` threaded from about
8192 elements (measured here; ``interface/ger.c``), 3/4 of that is safe."""


class _Tableau:
    """The pivoting tableau ``T`` (Fortran order) and its active set ``A``."""

    def __init__(self, M: _Model, dp, q_start=None):
        m = len(M.q0)
        self.m = m
        T = np.empty((m + 1, m + 3), order="F")
        q = M.q0 + dp * M.q1
        T[:m, :m] = M.G
        T[:m, m] = -(q if q_start is None else q_start)
        T[:m, m + 1] = -M.q1
        T[:m, m + 2] = 0.0 if q_start is None else -(q - q_start)
        sd = M.seat_dof
        T[m, :m] = -M.hseat
        T[m, m] = M.u0[sd] + dp * M.u1[sd] - M.stack.seat_preload_m
        T[m, m + 1] = M.u1[sd]
        T[m, m + 2] = 0.0
        self.T = T
        self.A = np.zeros(m, bool)
        nb = -(-(m + 1) * (m + 3) // _BLAS_SERIAL)
        w = -(-(m + 3) // nb)
        self.blocks = [(a, min(a + w, m + 3), T[:, a:min(a + w, m + 3)])
                       for a in range(0, m + 3, w)]

    def pivot(self, k):
        """Principal pivot on ``(k, k)``: exchange ``lam_k`` and ``s_k``.

        ``T'_kk = 1/p, T'_kj = -T_kj/p, T'_ik = T_ik/p,
        T'_ij = T_ij - T_ik T_kj/p`` with ``p = T_kk``.
        """
        T = self.T
        p = T[k, k]
        col = T[:, k].copy()
        row = T[k] / p
        for a, b, blk in self.blocks:
            _dger(-1.0, col, row[a:b], a=blk, overwrite_a=1)
        col /= p
        T[:, k] = col
        T[k] = -row
        T[k, k] = 1.0 / p
        self.A[k] = not self.A[k]

    def pivot_set(self, B):
        """Pivot on every index in ``B``: a block principal pivot done one
        index at a time, the largest remaining diagonal first."""
        B = [int(k) for k in B]
        T = self.T
        while B:
            j = max(range(len(B)), key=lambda i: T[B[i], B[i]])
            self.pivot(B.pop(j))

    def fix_feasibility(self, tol_l, tol_s, max_iter):
        """Make the basic solution feasible at the current ``dp`` (after
        round-off in a degenerate homotopy step).

        Block principal pivoting (Judice and Pires 1994): pivot on every
        basic variable below its tolerance at once while their number falls;
        after 3 steps without progress, Murty's single pivot on the last one.
        """
        vals = self.T[:self.m, self.m]
        best, spare = self.m + 1, 3
        for _ in range(max_iter):
            bad = np.flatnonzero(vals < -np.where(self.A, tol_l, tol_s))
            if not bad.size:
                return True
            if bad.size < best:
                best, spare = bad.size, 3
                self.pivot_set(bad)
            elif spare > 0:
                spare -= 1
                self.pivot_set(bad)
            else:
                self.pivot(int(bad[-1]))
        return False

    def drift(self, M: _Model, dp):
        """Largest error of the basic values and rates against ``G`` itself,
        per constraint in units of ``G_kk`` (a gap per unit force)."""
        m, T, A = self.m, self.T, self.A
        lam = np.where(A, T[:m, m], 0.0)
        dlam = np.where(A, T[:m, m + 1], 0.0)
        s = M.G @ lam - (M.q0 + dp * M.q1)
        ds = M.G @ dlam - M.q1
        e = np.where(A, s, s - T[:m, m])
        de = np.where(A, ds, ds - T[:m, m + 1])
        d = np.diag(M.G)
        return float(np.max(np.abs(e) / d)), float(np.max(np.abs(de) / d))


def _block_pivot(W, B):
    """Principal block pivot of a small dense tableau ``W`` on ``B``, in place."""
    B = np.asarray(B, dtype=np.intp)
    if B.size == 0:
        return
    Hb = np.linalg.inv(W[np.ix_(B, B)])
    X = Hb @ W[B]                         # X[:, B] = I
    colsB = W[:, B].copy()
    W -= colsB @ X
    W[:, B] = colsB @ Hb
    W[B] = -X
    W[np.ix_(B, B)] = Hb


def _rate_set_tableau(tab: _Tableau, tol_l, tol_s, scale_rate, rate_col=None):
    """:func:`_rate_active_set` from the tableau (no solve with ``G_PP``).

    Strongly active ``P`` (``lam > tol_l``) stay active.  For the degenerate
    set ``Z`` the rate LCP needs ``S = G_ZZ - G_ZP G_PP^-1 G_PZ`` and
    ``r = q1_Z - G_ZP G_PP^-1 q1_P``: the tableau of ``P`` restricted to
    ``Z``, which is the small block ``T_ZZ`` (with the rate column) after
    pivoting back the indices of ``Z`` that are in ``A``.
    """
    T, A, m = tab.T, tab.A, tab.m
    rc = m + 1 if rate_col is None else rate_col
    v = T[:m, m]
    lam = np.where(A, v, 0.0)
    s = np.where(A, 0.0, v)
    P = lam > tol_l
    Z = (~P) & (s <= tol_s)
    if not Z.any():
        return P
    iz = np.flatnonzero(Z)
    W = np.empty((iz.size, iz.size + 1))
    W[:, :-1] = T[np.ix_(iz, iz)]
    W[:, -1] = T[iz, rc]
    _block_pivot(W, np.flatnonzero(A[iz]))
    S = W[:, :-1]
    S = 0.5 * (S + S.T)
    x = _lcp(S, -W[:, -1])
    A_new = P.copy()
    A_new[iz[x * scale_rate > tol_l]] = True
    return A_new


_DRIFT_EVERY = 64
"""Events between checks of the tableau against ``G`` (rebuilt if it drifted)."""


def _follow(tab: _Tableau, rc, t_end, tol_l, tol_s, scale, on_event, max_iter):
    """Follow the parameter of column ``rc`` from 0 to ``t_end`` by pivoting.

    Between events the basic values move along column ``rc``; at an event
    the index whose value reaches 0 first is pivoted, unless the step had
    zero length or the new state is inconsistent (a degenerate event), when
    the next active set comes from the rate LCP.  The rules and tolerances
    are those of :func:`_trace_reference`.  ``on_event(t, k_ev)`` is called
    after every step of non-zero length (``k_ev = -1`` at the end) and may
    return True to stop.  Returns the final tolerances.
    """
    T, A, m = tab.T, tab.A, tab.m
    vals, rates = T[:m, m], T[:m, rc]              # views into T
    eps_t = 1e-12 * scale
    ntolv = -np.where(A, tol_l, tol_s)             # -(tolerance of each basic value)
    nrate = ntolv / scale                          # rate below which it is an event
    pos = 0.0
    n_zero = 0
    nonzero, argmin, maximum = np.nonzero, np.argmin, np.maximum
    for _ in range(max_iter):
        t = t_end - pos
        k_ev = -1
        idx = nonzero(rates < nrate)[0]
        if idx.size:
            r = maximum(vals[idx], 0.0) / -rates[idx]
            j = int(argmin(r))
            if r[j] < t:
                t, k_ev = float(r[j]), int(idx[j])
        T[:, m] += t * T[:, rc]
        n_zero = n_zero + 1 if t <= eps_t else 0
        if n_zero and n_zero % 4 == 0:
            # anti-cycling, as in _trace_reference
            tol_l = tol_l * 10.0
            tol_s = tol_s * 10.0
            ntolv = -np.where(A, tol_l, tol_s)
            nrate = ntolv / scale
        if t > eps_t:
            pos = pos + t
            if k_ev < 0 or pos >= t_end * (1 - 1e-14):
                on_event(pos, -1)
                return tol_l, tol_s
            if on_event(pos, k_ev):
                return tol_l, tol_s
        elif k_ev < 0:
            on_event(pos, -1)
            return tol_l, tol_s
        ok = t > eps_t
        if ok:
            # single pivot of the event index; keep it if the state stays
            # feasible and the new basic variable grows
            T[k_ev, m] = 0.0
            tab.pivot(k_ev)
            a = A[k_ev]
            tk = tol_l if a else tol_s[k_ev]
            ntolv[k_ev] = -tk
            nrate[k_ev] = -tk / scale
            rk = T[k_ev, rc] * scale
            ok = (rk > tol_l if a else rk >= -tk) and bool((vals >= ntolv).all())
        if not ok:
            A_new = _rate_set_tableau(tab, tol_l, tol_s, scale, rc)
            tab.pivot_set(np.flatnonzero(A_new != A))
            ntolv = -np.where(A, tol_l, tol_s)
            nrate = ntolv / scale
        if on_event(pos, None):
            return tol_l, tol_s
    raise RuntimeError("shim stack: active-set tracing did not terminate")


def _trace(M: _Model, dp_max: float, _check=None):
    """Active-set tracing of ``y(dp)`` from 0 to ``dp_max`` by tableau pivoting.

    The same events, tolerances and degenerate-event rule as
    :func:`_trace_reference`; only the linear algebra differs (see the
    comment above :class:`_Tableau`).  The state at ``dp = 0`` comes from a
    homotopy ``q(tau) = q_s + tau (q0 - q_s)``, ``q_s = -|q0|``, whose
    solution at ``tau = 0`` is ``lam = 0``, followed to ``tau = 1`` by the
    same pivoting.  ``_check(tab, dp)`` is called after every event (tests).
    """
    q0 = M.q0
    m = len(q0)
    st = M.stack
    f_ref, tol_l, tol_s = _pivot_tolerances(M, dp_max)
    stop_idx = np.flatnonzero(M.kind == 2)
    max_iter = 20 * m + 50

    # the state at dp = 0
    tab = _Tableau(M, 0.0, q_start=-np.abs(q0))
    T, A = tab.T, tab.A
    _follow(tab, m + 2, 1.0, tol_l, tol_s, 1.0, lambda t, k: False, max_iter)
    T[:m, m + 2] = 0.0
    if not tab.fix_feasibility(tol_l, tol_s, 50 * m + 50):     # pragma: no cover - guard
        raise RuntimeError("shim stack: the LCP at dp = 0 did not converge")
    dps = [0.0]
    ys = [float(T[m, m])]
    sets = []
    tab.pivot_set(np.flatnonzero(_rate_set_tableau(tab, tol_l, tol_s, dp_max) != A))
    tol_drift = 1e-2 * 1e-10 * f_ref
    n_ev = [0]

    def on_event(dp, k_ev):
        if k_ev is not None:                      # a step of non-zero length
            dps.append(dp)
            ys.append(T[m, m])
            sets.append(A.copy())
            if k_ev < 0:
                return True
            return False
        # after the pivot(s) of an event
        n_ev[0] += 1
        if _check is not None:
            _check(tab, dp)
        if n_ev[0] % _DRIFT_EVERY == 0:
            e, de = tab.drift(M, dp)
            if max(e, de * dp_max) > tol_drift:
                _rebuild(tab, M, dp)
        if stop_idx.size and A[stop_idx].any():
            # on the stop: the lift stays at max_lift for all larger dp
            dps.append(dp_max)
            ys.append(st.max_lift_m)
            sets.append(A.copy())
            return True
        return False

    _follow(tab, m + 1, dp_max, tol_l, tol_s, dp_max, on_event, max_iter)
    return _finish_table(M, np.array(dps), np.array(ys, dtype=float), np.array(sets), dp_max)


def _rebuild(tab: _Tableau, M: _Model, dp):
    """Rebuild the tableau of the current active set from ``G`` at ``dp``."""
    fresh = _Tableau(M, dp)
    fresh.pivot_set(np.flatnonzero(tab.A))
    tab.T[:] = fresh.T


def _finish_table(M: _Model, dps, ys, S, dp_max):
    """Build the :class:`LiftTable` from the traced segments (vectorised).

    ``S[k]`` is the active set on ``[dps[k], dps[k+1]]``.  The same rules as
    the end of :func:`_trace_reference`: snap the lift to 0 on the seat and to
    ``max_lift`` on the stop, merge consecutive segments on the seat.
    """
    stop = M.stack.max_lift_m
    dps = dps.copy()
    dps[-1] = dp_max
    ys = ys.astype(float).copy()
    seat_closed = S[:, M.kind == 1].any(axis=1)
    on_stop = S[:, M.kind == 2].any(axis=1)
    k = np.flatnonzero(seat_closed)
    ys[k] = 0.0
    ys[k + 1] = 0.0
    k = np.flatnonzero(on_stop)
    ys[k] = stop
    ys[k + 1] = stop
    ys = np.maximum(ys, 0.0)
    events = dps[1:-1].copy()
    nseg = len(S)
    kept = np.ones(nseg, bool)
    kept[1:] = ~(seat_closed[1:] & seat_closed[:-1])
    keep = np.flatnonzero(kept)
    src = np.append(keep[1:] - 1, nseg - 1)       # the last set of each merged run
    dps = np.append(dps[keep], dps[-1])
    ys = np.append(ys[keep], ys[-1])
    S = S[src]
    seat_closed = seat_closed[keep]
    on_stop = on_stop[keep]

    # contact pairs and radii per segment, updated by the changes only
    ci = np.flatnonzero(M.kind == 0)
    pairs = [(int(i), int(j)) for i, j in M.pair[ci]]
    mid = (0.5 * (M.nodes[M.cnode[ci]] + M.nodes[M.cnode[ci] + 1])).tolist()
    pos = {}                                       # contact column -> its rank in its pair
    members = {}
    for c, pr in enumerate(pairs):
        lst = members.setdefault(pr, [])
        pos[c] = len(lst)
        lst.append(c)
    Sc = S[:, ci]
    on = {pr: [False] * len(lst) for pr, lst in members.items()}

    def radii_of(pr):
        return tuple(mid[c] for c, f in zip(members[pr], on[pr]) if f)

    contact_sets, radii = [], []
    d = {}
    keys = ()
    rows, cols = np.nonzero(np.vstack([Sc[:1], Sc[1:] ^ Sc[:-1]]) if len(Sc) else Sc)
    rows, cols = rows.tolist(), cols.tolist()
    p = 0
    for seg in range(len(Sc)):
        touched = set()
        while p < len(rows) and rows[p] == seg:
            c = cols[p]
            pr = pairs[c]
            on[pr][pos[c]] = not on[pr][pos[c]]
            touched.add(pr)
            p += 1
        if touched:
            d = dict(d)
            for pr in touched:
                tup = radii_of(pr)
                if tup:
                    d[pr] = tup
                else:
                    d.pop(pr, None)
            keys = tuple(sorted(d))
            d = {k2: d[k2] for k2 in keys}
        contact_sets.append(keys)
        radii.append(dict(d))
    return LiftTable(dps, ys, dps[1:-1].copy(), contact_sets, seat_closed, on_stop, radii, events)


def lift_table(stack: Stack, dp_max_Pa: float = 200e5, n_elements: int = DEFAULT_ELEMENTS) -> LiftTable:
    """Exact piecewise-linear lift table ``y(dp)`` at the seat radius.

    Parameters
    ----------
    stack : Stack
    dp_max_Pa : float
        Last pressure drop of the table, Pa.
    n_elements : int
        Elements between the clamp and the largest OD (nodes are added at
        every OD, the seat, port and spring radii).

    Returns
    -------
    LiftTable

    Notes
    -----
    With the active set ``A`` fixed, the contact forces
    ``lam_A = G_AA^-1 (q0_A + dp q1_A)`` and the lift are affine in ``dp``;
    the segment ends at the smallest ``dp`` where an active force reaches 0 or
    an inactive gap closes.  Degenerate events are resolved by the rate LCP.
    Each event is one principal pivot of a tableau that holds ``G_AA^-1``
    and the Schur complement of the active set (a rank-one update), not a
    fresh solve; see :func:`_trace`.
    """
    if not (dp_max_Pa > 0):
        raise ValueError("dp_max_Pa must be > 0")
    M = _model(stack, n_elements)
    try:
        return _trace(M, float(dp_max_Pa))
    except (RuntimeError, np.linalg.LinAlgError):   # pragma: no cover - guard
        # the pivoting did not converge: the first tracer (slow, same table)
        return _trace_reference(M, float(dp_max_Pa))


# ---------------------------------------------------------------------------
# Shapes and stresses
# ---------------------------------------------------------------------------


def _shim_dofs(M: _Model, i, w):
    """Nodal (w, w') of shim ``i`` including the clamped node, shape (n+1, 2)."""
    n = int(M.n_nodes[i])
    o = int(M.offset[i])
    v = np.zeros((n + 1, 2))
    v[1:] = w[o:o + 2 * n].reshape(n, 2)
    return v


def deflected_shapes(stack: Stack, dp_Pa: float, n_r: int = 8, n_elements: int = DEFAULT_ELEMENTS):
    """Deflected shape of every shim at one ``dp``.

    Parameters
    ----------
    stack : Stack
    dp_Pa : float
    n_r : int
        Points per element (Hermite interpolation
        ``w(r) = N(r) . [w1, w1', w2, w2']``).

    Returns
    -------
    list of (r_m, w_m)
        One pair of arrays per shim, from the clamp to its OD; ``w`` is the
        mid-surface deflection away from the seat.
    """
    M = _model(stack, n_elements)
    w, _ = _solve_state(M, float(dp_Pa))
    x = np.linspace(0.0, 1.0, n_r + 1)[:-1]
    out = []
    for i in range(len(stack.shims)):
        n = int(M.n_nodes[i])
        v = _shim_dofs(M, i, w)
        h = np.diff(M.nodes[:n + 1])
        N, _, _ = _hermite(x[None, :], h[:, None])
        ue = np.concatenate([v[:-1], v[1:]], axis=1)          # (n, 4)
        we = np.einsum("eqi,ei->eq", N, ue).ravel()
        re = (M.nodes[:n, None] + h[:, None] * x[None, :]).ravel()
        out.append((np.append(re, M.nodes[n]), np.append(we, v[-1, 0])))
    return out


def bending_stresses(stack: Stack, dp_Pa: float, n_elements: int = DEFAULT_ELEMENTS):
    """Surface bending stresses of every shim at one ``dp``.

    ``sigma_r = E t/(2(1-nu^2)) (w'' + nu w'/r)``,
    ``sigma_t = E t/(2(1-nu^2)) (nu w'' + w'/r)`` (magnitudes at the
    surfaces ``z = +-t/2``; ``sigma = 6 M / t^2``), evaluated at both ends
    and three interior points of every element.

    Returns
    -------
    list of (r_m, sigma_r_Pa, sigma_t_Pa)
    """
    M = _model(stack, n_elements)
    w, _ = _solve_state(M, float(dp_Pa))
    nu = stack.poisson_ratio
    x = np.array([0.0, 0.25, 0.5, 0.75, 1.0])
    out = []
    for i, s in enumerate(stack.shims):
        n = int(M.n_nodes[i])
        v = _shim_dofs(M, i, w)
        h = np.diff(M.nodes[:n + 1])
        _, dN, d2N = _hermite(x[None, :], h[:, None])
        ue = np.concatenate([v[:-1], v[1:]], axis=1)
        w1 = np.einsum("eqi,ei->eq", dN, ue)
        w2 = np.einsum("eqi,ei->eq", d2N, ue)
        r = M.nodes[:n, None] + h[:, None] * x[None, :]
        c = stack.young_modulus_Pa * s.thickness_m / (2 * (1 - nu**2))
        out.append((r.ravel(), (c * (w2 + nu * w1 / r)).ravel(), (c * (nu * w2 + w1 / r)).ravel()))
    return out


def max_stress(stack: Stack, dp_Pa: float, n_elements: int = DEFAULT_ELEMENTS, return_warnings=False):
    """Peak bending stress in each shim at one ``dp``.

    The peak is the von Mises stress of the biaxial surface state,
    ``sigma_v = sqrt(sigma_r^2 - sigma_r sigma_t + sigma_t^2)``, maximised
    over the radius (see :func:`bending_stresses`).  Where it exceeds the
    stack's ``yield_stress`` a :class:`UserWarning` is issued: the shim
    would take a set.

    Returns
    -------
    ndarray
        Peak stress per shim, Pa.  With ``return_warnings=True`` a tuple
        ``(stresses, list_of_warning_strings)``.
    """
    peaks = []
    for r, sr, st in bending_stresses(stack, dp_Pa, n_elements):
        peaks.append(float(np.max(np.sqrt(sr**2 - sr * st + st**2))))
    peaks = np.array(peaks)
    msgs = []
    if stack.yield_stress_Pa is not None:
        for i in np.flatnonzero(peaks > stack.yield_stress_Pa):
            msg = (f"{stack.file}: {stack.shims[i].source} (shim {i}) at dp = {dp_Pa / 1e5:g} bar: "
                   f"peak bending stress {peaks[i] / 1e6:.0f} MPa exceeds yield_stress_MPa = "
                   f"{stack.yield_stress_Pa / 1e6:g}: the stack would take a set")
            warnings.warn(msg, UserWarning, stacklevel=2)
            msgs.append(msg)
    return (peaks, msgs) if return_warnings else peaks


# ---------------------------------------------------------------------------
# Command-line helper
# ---------------------------------------------------------------------------


def _select_stack(path, valve=None) -> Stack:
    data = _read_toml(path)
    file = str(path)
    if "stack" in data:
        if valve is not None:
            raise DefinitionError(file, "stack", valve,
                                  "a standalone stack file has no valves; drop --valve")
        return load_stack_file(path)
    valves = data.get("valves")
    if not isinstance(valves, dict):
        raise DefinitionError(file, "stack", None,
                              "neither a [stack] table nor [valves.<name>.stack] tables in the file")
    names = [n for n, v in valves.items() if isinstance(v, dict) and "stack" in v]
    if not names:
        raise DefinitionError(file, "valves", None, "no valve has a [valves.<name>.stack] table")
    if valve is None:
        if len(names) > 1:
            raise DefinitionError(file, "valves", None,
                                  f"several valves have a stack, choose one with --valve: {', '.join(names)}")
        valve = names[0]
    if valve not in names:
        close = difflib.get_close_matches(valve, names, n=1, cutoff=0.5)
        hint = f"; did you mean {close[0]!r}?" if close else ""
        raise DefinitionError(file, f"valves.{valve}.stack", None,
                              f"no such valve with a stack{hint} (valves with a stack: {', '.join(names)})")
    k = f"valves.{valve}.stack"
    return parse_stack(valves[valve]["stack"], file=file, key=k)


def evaluate(path, valve=None, dp_bar=(0.5, 1, 2, 5, 10)) -> dict:
    """Lift, flow area and stresses of a stack at given pressure drops.

    Parameters
    ----------
    path : str or Path
        A standalone stack file (``[stack]``) or a damper definition with
        ``[valves.<name>.stack]`` tables.
    valve : str, optional
        Which valve of a damper definition; needed when several have a stack.
    dp_bar : sequence of float
        Pressure drops, bar.

    Returns
    -------
    dict
        ``dp_bar``, ``lift_mm``, ``flow_area_mm2`` (``A_bleed + pi D_seat y``,
        ``y`` clipped at the stop), ``breakpoints_bar``, ``max_stress_MPa``
        (peak over the stack, per dp), ``max_stress_per_shim_MPa`` (per dp,
        per shim), ``warnings`` (list of str).
    """
    stack = _select_stack(path, valve)
    dp = np.asarray([float(x) for x in dp_bar]) * 1e5
    dp_max = max(200e5, float(dp.max(initial=0.0)))
    table = lift_table(stack, dp_max)
    lift = table.lift(dp)
    area = stack.flow_area_m2(lift)
    warns, per_shim = [], []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        for p in dp:
            sig, msgs = max_stress(stack, max(float(p), 0.0), return_warnings=True)
            per_shim.append([float(x) / 1e6 for x in sig])
            warns.extend(msgs)
    return {
        "dp_bar": [float(x) for x in dp / 1e5],
        "lift_mm": [float(x) * 1e3 for x in lift],
        "flow_area_mm2": [float(x) * 1e6 for x in area],
        "breakpoints_bar": [float(x) / 1e5 for x in table.breakpoints_Pa],
        "max_stress_MPa": [max(s) for s in per_shim],
        "max_stress_per_shim_MPa": per_shim,
        "warnings": list(stack.warnings) + warns,
    }
