# SPDX-License-Identifier: Apache-2.0
"""Shim stacks as data: the :class:`Stack` of shims, seat, spring and stop, read from TOML.

A stack is a ``[stack]`` table (a standalone stack file) or a
``[valves.<name>.stack]`` table of a damper definition; :func:`parse_stack`
checks it key by key and :func:`select_stack` picks it from either kind of file.
Units are in the key names; the :class:`Stack` holds SI values.
"""

from __future__ import annotations

import difflib
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import DefinitionError

__all__ = ["Shim", "Spring", "Stack", "parse_stack", "load_stack_file", "select_stack"]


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
    "clamp_diameter_mm",
    "seat_diameter_mm",
    "port_inner_diameter_mm",
    "port_outer_diameter_mm",
    "young_modulus_GPa",
    "poisson_ratio",
    "yield_stress_MPa",
    "max_lift_mm",
    "preload_mm",
    "spring",
    "shims",
    "description",
}
_SHIM_KEYS = {"od_mm", "thickness_mm", "count", "bleed_area_mm2", "description"}
_SPRING_KEYS = {"rate_N_per_mm", "preload_N", "diameter_mm"}


def _check_keys(table, allowed, file, key):
    for k in table:
        if k not in allowed:
            close = difflib.get_close_matches(str(k), sorted(allowed), n=1, cutoff=0.5)
            hint = f"; did you mean {close[0]!r}?" if close else ""
            raise DefinitionError(
                file, f"{key}.{k}", table[k], f"unknown key{hint} (allowed: {', '.join(sorted(allowed))})"
            )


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
MAX_STACK_DIAMETER_MM = 200.0  # standalone stack files: no damper bore is wider
MAX_SHIMS = 100  # shims in one stack, counts expanded (real stacks: 1-30)
THICK_WARN_SPAN = 0.1  # thickness / free span above which plate theory is rough: warn
THICK_MAX_SPAN = 0.5  # ... and above which the shim is a block, not a plate: refuse
MAX_YOUNG_MODULUS_GPA = 1200.0  # stiffer than any metal (tungsten carbide ~ 700)
MAX_YIELD_STRESS_MPA = 5000.0  # above any spring steel (~ 2000)
MAX_SPRING_RATE_N_PER_MM = 1e4  # a valve spring; 1e4 N/mm is a rigid stop
MAX_SPRING_PRELOAD_N = 1e4  # the pressure force on a 50 mm seat at 50 bar is ~ 1e4 N
MAX_BLEED_AREA_MM2 = 100.0  # a notch larger than a 11 mm hole is no bleed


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
        raise DefinitionError(
            file,
            f"{key}.seat_diameter_mm",
            seat_d,
            f"the seat must lie outside the clamp (clamp_diameter_mm = {clamp_d})",
        )
    pin = _num(table, "port_inner_diameter_mm", file, key, default=clamp_d)
    pout = _num(table, "port_outer_diameter_mm", file, key, default=seat_d)
    if pin < clamp_d:
        raise DefinitionError(
            file,
            f"{key}.port_inner_diameter_mm",
            pin,
            f"the port cannot reach inside the clamp (clamp_diameter_mm = {clamp_d})",
        )
    if pout > seat_d:
        raise DefinitionError(
            file,
            f"{key}.port_outer_diameter_mm",
            pout,
            f"pressure acts only inside the seat (seat_diameter_mm = {seat_d})",
        )
    if pout <= pin:
        raise DefinitionError(
            file, f"{key}.port_outer_diameter_mm", pout, f"must be larger than port_inner_diameter_mm = {pin}"
        )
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
        raise DefinitionError(
            file, f"{key}.max_lift_mm", stop, "stop below zero lift: the stop disc would push the stack into the seat"
        )
    if stop is not None and stop == 0:
        raise DefinitionError(
            file,
            f"{key}.max_lift_mm",
            stop,
            "stop at zero lift: the stack could never open (leave the key out for no stop)",
        )
    pre = _num(table, "preload_mm", file, key, default=0.0)
    if pre < 0:
        raise DefinitionError(
            file, f"{key}.preload_mm", pre, "dished-seat preload must be >= 0 (the seat is raised towards the stack)"
        )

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
            raise DefinitionError(
                file,
                f"{sk}.od_mm",
                od,
                f"shim OD inside the clamp (clamp_diameter_mm = {clamp_d}): it has no free annulus",
            )
        _upper(od, cap, file, f"{sk}.od_mm", cap_why)
        t = _num(s, "thickness_mm", file, sk, required=True)
        if t <= 0:
            raise DefinitionError(file, f"{sk}.thickness_mm", t, "thickness must be > 0")
        span = 0.5 * (od - clamp_d)
        if t > THICK_MAX_SPAN * span:
            raise DefinitionError(
                file,
                f"{sk}.thickness_mm",
                t,
                f"thicker than half its free span (od_mm - clamp_diameter_mm) / 2 = {span:g} mm: "
                "a block, not a plate; plate theory does not apply",
            )
        if t > THICK_WARN_SPAN * span:
            notes.append(
                f"{file}: {sk}.thickness_mm = {t:g}: thicker than a tenth of its free span "
                f"({span:g} mm); thin-plate theory overestimates its lift"
            )
        cnt = s.get("count", 1)
        if isinstance(cnt, bool) or not isinstance(cnt, int) or cnt < 1:
            raise DefinitionError(file, f"{sk}.count", cnt, "must be a positive integer")
        if cnt + len(shims) > MAX_SHIMS:
            raise DefinitionError(
                file, f"{sk}.count", cnt, f"the stack would hold {cnt + len(shims)} shims, more than {MAX_SHIMS}"
            )
        bleed = _num(s, "bleed_area_mm2", file, sk, default=0.0)
        if bleed < 0:
            raise DefinitionError(file, f"{sk}.bleed_area_mm2", bleed, "must be >= 0")
        _upper(
            bleed,
            min(MAX_BLEED_AREA_MM2, math.pi / 4 * od * od),
            file,
            f"{sk}.bleed_area_mm2",
            "a notch cannot be larger than the shim",
        )
        for _ in range(cnt):
            shims.append(Shim(od * mm, t * mm, bleed * mm * mm, source=sk))
    max_od = max(s.od_m for s in shims) / mm
    if seat_d > max_od:
        raise DefinitionError(
            file,
            f"{key}.seat_diameter_mm",
            seat_d,
            f"seat outside every shim (largest od_mm = {max_od:g}): nothing can seal on it",
        )
    if seat_d > shims[0].od_m / mm:
        raise DefinitionError(
            file,
            f"{key}.shims[0].od_mm",
            shims[0].od_m / mm,
            f"the first shim rests on the seat and must reach it (seat_diameter_mm = {seat_d})",
        )

    span_max = 0.5 * (max_od - clamp_d)
    _upper(
        stop,
        span_max,
        file,
        f"{key}.max_lift_mm",
        f"a lift beyond the free span {span_max:g} mm of the largest shim is no longer a bending plate",
    )
    _upper(
        pre,
        span_max,
        file,
        f"{key}.preload_mm",
        f"a dish beyond the free span {span_max:g} mm of the largest shim is no longer a bending plate",
    )

    spring = None
    if "spring" in table:
        spk = f"{key}.spring"
        sp = _table(table["spring"], file, spk)
        _check_keys(sp, _SPRING_KEYS, file, spk)
        rate = _num(sp, "rate_N_per_mm", file, spk)
        F0 = _num(sp, "preload_N", file, spk, default=0.0)
        if rate is None:
            if F0 != 0.0:
                raise DefinitionError(
                    file,
                    f"{spk}.rate_N_per_mm",
                    None,
                    f"spring preload with no spring rate (preload_N = {F0}); give rate_N_per_mm",
                )
            raise DefinitionError(file, f"{spk}.rate_N_per_mm", None, "required key is missing")
        if rate < 0:
            raise DefinitionError(file, f"{spk}.rate_N_per_mm", rate, "must be >= 0")
        _upper(rate, MAX_SPRING_RATE_N_PER_MM, file, f"{spk}.rate_N_per_mm", "a valve spring, not a rigid stop")
        _upper(F0, MAX_SPRING_PRELOAD_N, file, f"{spk}.preload_N", "more than the pressure force on any seat")
        if F0 < 0:
            raise DefinitionError(
                file, f"{spk}.preload_N", F0, "must be >= 0 (the spring pushes the stack onto the seat)"
            )
        dsp = _num(sp, "diameter_mm", file, spk, required=True)
        if dsp <= clamp_d:
            raise DefinitionError(
                file,
                f"{spk}.diameter_mm",
                dsp,
                f"the spring must act outside the clamp (clamp_diameter_mm = {clamp_d})",
            )
        if dsp > max_od:
            raise DefinitionError(
                file, f"{spk}.diameter_mm", dsp, f"the spring acts outside every shim (largest od_mm = {max_od:g})"
            )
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
    from ..definition import parse_toml, read_text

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
# Command-line helper
# ---------------------------------------------------------------------------


def select_stack(path, valve=None, overrides=None) -> Stack:
    """The stack of a standalone stack file, or of valve ``valve`` of a damper definition.

    ``path`` may be a built-in damper name (``damper_a``); ``overrides``
    (``KEY=VALUE`` strings or a dict of dotted keys, e.g.
    ``stack.max_lift_mm=0.5`` or ``valves.piston_rebound.stack.shims.0.thickness_mm=0.2``)
    are applied to the file's tables before the stack is read.
    """
    from ..definition import Definition, parse_overrides, resolve_path, set_dotted

    path = resolve_path(path)
    data = _read_toml(path)
    file = str(path)
    if overrides and "stack" in data:
        for k, v in parse_overrides(overrides, file):
            set_dotted(data, k, v, file)
    elif overrides:  # a damper definition: the same --set as every other command (schema, aliases)
        data = Definition.load(path, overrides).data
    if "stack" in data:
        if valve is not None:
            raise DefinitionError(file, "stack", valve, "a standalone stack file has no valves; drop --valve")
        _check_keys(data, {"stack"}, file, "<top level>")
        return parse_stack(data["stack"], file=file, key="stack")
    valves = data.get("valves")
    if not isinstance(valves, dict):
        raise DefinitionError(
            file, "stack", None, "neither a [stack] table nor [valves.<name>.stack] tables in the file"
        )
    names = [n for n, v in valves.items() if isinstance(v, dict) and "stack" in v]
    if not names:
        raise DefinitionError(file, "valves", None, "no valve has a [valves.<name>.stack] table")
    if valve is None:
        if len(names) > 1:
            raise DefinitionError(
                file, "valves", None, f"several valves have a stack, choose one with --valve: {', '.join(names)}"
            )
        valve = names[0]
    if valve not in names:
        close = difflib.get_close_matches(valve, names, n=1, cutoff=0.5)
        hint = f"; did you mean {close[0]!r}?" if close else ""
        raise DefinitionError(
            file,
            f"valves.{valve}.stack",
            None,
            f"no such valve with a stack{hint} (valves with a stack: {', '.join(names)})",
        )
    k = f"valves.{valve}.stack"
    return parse_stack(valves[valve]["stack"], file=file, key=k)
