# SPDX-License-Identifier: Apache-2.0
"""The damper: load a definition, compile it into the core's parameter block,
simulate an input series.

Design-time work happens here (shim stacks to lift tables, the parameter
block); the network template of the definition (:mod:`damperlab.templates`)
gives the geometry, the nodes and the elements.  The equations of motion live
in the C core (``core/src/model.c``).  Python never loops over time steps.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike

from . import _core, shimstack, templates
from .definition import SOLVER_METHODS, THERMAL_MODES, Definition, resolve_path
from .errors import DefinitionError
from .templates import Geometry, Network

if TYPE_CHECKING:
    import pandas


P_ATM = 101325.0


def _kelvin(deg_c: float) -> float:
    return deg_c + 273.15


@dataclass
class ValveTable:
    """A compiled valve: lift table, bleed, seat and channel, with its name."""

    name: str
    number: int
    frm: str
    to: str
    dp_Pa: np.ndarray
    lift_m: np.ndarray
    bleed_area_m2: float
    seat_diameter_m: float
    max_lift_m: float
    channel_area_m2: float
    area_gain: float
    channel_scale: float
    Cd: float
    d_h: float
    stack: object = None
    breakpoints_Pa: np.ndarray | None = None


def _table_for_core(
    dp: ArrayLike, y: ArrayLike, max_rows: int = _core.MAX_TABLE, name: str = ""
) -> tuple[np.ndarray, np.ndarray]:
    """Fit an exact piecewise-linear table into the core's capacity.

    Collinear interior points are dropped first, which is exact. A table that
    still has more rows than the core holds is simplified by Douglas-Peucker
    with the smallest lift tolerance that fits. The largest lift error this
    causes is reported in a warning, never hidden.
    """
    import warnings

    dp = np.asarray(dp, float)
    y = np.asarray(y, float)
    keep = [0]
    for i in range(1, len(dp) - 1):
        a, b, c = keep[-1], i, i + 1
        s1 = (y[b] - y[a]) / (dp[b] - dp[a])
        s2 = (y[c] - y[b]) / (dp[c] - dp[b])
        if abs(s1 - s2) > 1e-12 * max(abs(s1), abs(s2), 1e-30):
            keep.append(i)
    keep.append(len(dp) - 1)
    dp, y = dp[keep], y[keep]
    if len(dp) <= max_rows:
        return dp, y
    tol = 1e-9 * max(float(np.ptp(y)), 1e-12)
    while True:
        idx = _douglas_peucker(dp, y, tol)
        if len(idx) <= max_rows:
            break
        tol *= 1.5
    err = float(np.max(np.abs(np.interp(dp, dp[idx], y[idx]) - y)))
    warnings.warn(
        f"{name}: lift table of {len(dp)} breakpoints simplified to {len(idx)} rows for the core "
        f"(largest lift error {err * 1e6:.3f} um)",
        stacklevel=2,
    )
    return dp[idx], y[idx]


def _douglas_peucker(x: np.ndarray, y: np.ndarray, tol: float) -> np.ndarray:
    """Indices of a Douglas-Peucker simplification with vertical tolerance ``tol``."""
    keep = np.zeros(len(x), bool)
    keep[0] = keep[-1] = True
    stack = [(0, len(x) - 1)]
    while stack:
        a, b = stack.pop()
        if b - a < 2:
            continue
        seg = y[a] + (y[b] - y[a]) * (x[a + 1 : b] - x[a]) / (x[b] - x[a])
        d = np.abs(y[a + 1 : b] - seg)
        k = int(np.argmax(d))
        if d[k] > tol:
            m = a + 1 + k
            keep[m] = True
            stack += [(a, m), (m, b)]
    return np.flatnonzero(keep)


_STACK_CACHE: dict = {}


def _solve_stack(table: dict, file: str, key: str, max_od_mm: float | None = None) -> tuple[Any, Any]:
    """Parse and solve a stack table, memoised on its content.

    Calibration changes gains and gaps, not shims, so the same stacks are
    solved once per process instead of once per model evaluation.
    """
    sig = (repr(sorted(_freeze(table))), key, max_od_mm)
    hit = _STACK_CACHE.get(sig)
    if hit is None:
        stack = shimstack.parse_stack(table, file=file, key=key, max_od_mm=max_od_mm)
        hit = (stack, shimstack.cached_lift_table(stack))
        if len(_STACK_CACHE) > 256:
            _STACK_CACHE.clear()
        _STACK_CACHE[sig] = hit
    return hit


def _freeze(obj: Any) -> Any:
    if isinstance(obj, dict):
        return tuple(sorted((k, _freeze(v)) for k, v in obj.items()))
    if isinstance(obj, list):
        return tuple(_freeze(v) for v in obj)
    return obj


class Result:
    """Named arrays of one simulated run (SI units).

    Attributes
    ----------
    t, x, v, F : ndarray
        Time (s), extension (m), velocity (m/s), force (N, + tension).
    pressure : dict of ndarray
        Absolute chamber pressure (Pa) by node name of the network template, in
        node order (twin-tube: ``rebound``, ``compression``, ``reservoir``;
        mono-tube: ``rebound``, ``compression``).
    p_<node> : ndarray
        The same arrays as attributes (``p_rebound``, ``p_compression``, and for
        the twin-tube ``p_reservoir``).
    p_gas : ndarray
        Absolute pressure of the template's gas node (Pa): the twin-tube's
        reservoir, the mono-tube's compression chamber.
    lift, flow : dict of ndarray
        Valve lift (m) by valve name, and volume flow (m3/s, from -> to) by
        element name: ``flow`` also holds the gaps (``"leakage"``).
    V_gas, z, F_friction, P_diss, E_diss, oil_mass, T : ndarray
        Gas volume (m3), friction state (m), friction force (N), dissipated
        power (W) and energy (J), total oil mass (kg), oil temperature (K; it
        changes only with the self-heating model, ``[thermal]``).
    cavitation : ndarray of bool
        Outputs not asked for (``Damper.simulate(..., outputs=...)``) are ``None``
        (``pressure``, ``lift``, ``flow``: empty, ``p_gas``: ``None``).
    p_min : float
        Lowest chamber pressure over the run (Pa, internal steps included).
    stats : dict
        Integrator statistics and ``wall_time_s``.

    Parameters
    ----------
    node_names : sequence of str
        Node names in core order (the template's ``nodes``).
    gas_node : str
        Name of the gas node (the template's ``gas_node``).
    lift_names : sequence of str, optional
        The elements that have a lift (default: all but ``"leakage"``).
    """

    V_gas: np.ndarray
    z: np.ndarray
    F_friction: np.ndarray
    P_diss: np.ndarray
    E_diss: np.ndarray
    oil_mass: np.ndarray
    cavitation: np.ndarray
    T: np.ndarray

    def __init__(
        self,
        t: np.ndarray,
        x: np.ndarray,
        v: np.ndarray,
        arrays: Mapping[str, np.ndarray],
        stats: dict[str, Any],
        elem_names: Iterable[str],
        name: str = "",
        *,
        node_names: Iterable[str],
        gas_node: str,
        lift_names: Iterable[str] | None = None,
    ) -> None:
        self.name = name
        self.t, self.x, self.v = t, x, v
        self.outputs = tuple(arrays)
        self.F = arrays.get("F")
        self.node_names = tuple(node_names)
        self.gas_node = gas_node
        p = arrays.get("p")
        self.pressure = {} if p is None else {n: p[:, i] for i, n in enumerate(self.node_names)}
        for n in self.node_names:
            setattr(self, f"p_{n}", self.pressure.get(n))
        self.p_gas = self.pressure.get(gas_node)
        lifted = set(lift_names) if lift_names is not None else set(elem_names) - {"leakage"}
        lift, flow = arrays.get("lift"), arrays.get("flow")
        self.lift = {} if lift is None else {n: lift[:, k] for k, n in enumerate(elem_names) if n in lifted}
        self.flow = {} if flow is None else {n: flow[:, k] for k, n in enumerate(elem_names)}
        for key in ("V_gas", "z", "F_friction", "P_diss", "E_diss", "oil_mass", "cavitation", "T"):
            setattr(self, key, arrays.get(key))
        self.p_min = stats["p_min"]
        self.stats = stats

    @property
    def oil_mass_drift_rel(self) -> float:
        """``(max m - min m) / m(0)`` of the total oil mass over the run."""
        m = self.oil_mass
        return float((m.max() - m.min()) / m[0])

    def pressure_columns(self, index: Any = slice(None)) -> dict:
        """``{"p_<node>_bar": p[index] / 1e5}`` in node order: the pressure columns of
        the CSV files (twin-tube: ``p_rebound_bar``, ``p_compression_bar``,
        ``p_reservoir_bar``)."""
        return {f"p_{n}_bar": p[index] / 1e5 for n, p in self.pressure.items()}

    def to_pandas(self) -> pandas.DataFrame:
        """A DataFrame with one column per quantity (units in the names)."""
        import pandas as pd

        def scaled(a: Any, k: float = 1.0, c: float = 0.0) -> Any:
            return None if a is None else a * k + c

        cols = {
            "time_s": self.t,
            "displacement_mm": self.x * 1e3,
            "velocity_m_s": self.v,
            "force_N": self.F,
            **self.pressure_columns(),
            "gas_volume_cm3": scaled(self.V_gas, 1e6),
            "F_friction_N": self.F_friction,
            "P_diss_W": self.P_diss,
            "E_diss_J": self.E_diss,
            "oil_temperature_degC": scaled(self.T, 1.0, -273.15),
            "cavitation": self.cavitation,
        }
        cols = {k: a for k, a in cols.items() if a is not None}  # outputs not kept
        for n, a in self.lift.items():
            cols[f"lift_{n}_mm"] = a * 1e3
        for n, a in self.flow.items():
            cols[f"flow_{n}_l_min"] = a * 6e4
        return pd.DataFrame(cols)


def _check_series(
    t: ArrayLike, x: ArrayLike, v: ArrayLike, a: ArrayLike | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray | None]:
    """The input series of :meth:`Damper.simulate` as float arrays, or a ValueError saying why not.

    Each of ``t, x, v`` (and ``a`` when given) must be 1-D, finite and of one
    length of at least 2 samples; ``t`` must be strictly increasing.  The core
    reads ``len(t)`` samples from every array, so a shorter one would be read
    past its end.
    """
    named = {"t": t, "x": x, "v": v} | ({"a": a} if a is not None else {})
    out = {}
    for k, arr in named.items():
        try:
            arr = np.asarray(arr, dtype=float)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"simulate: {k} must be an array of numbers ({exc})") from None
        if arr.ndim != 1:
            raise ValueError(f"simulate: {k} must be 1-D, got shape {arr.shape}")
        out[k] = arr
    n = out["t"].size
    for k, arr in out.items():
        if arr.size != n:
            raise ValueError(f"simulate: {k} has {arr.size} samples but t has {n}; all inputs need equal lengths")
    if n < 2:
        raise ValueError(f"simulate: need at least 2 samples, got {n}")
    for k, arr in out.items():
        if not np.isfinite(arr).all():
            bad = np.flatnonzero(~np.isfinite(arr))
            raise ValueError(f"simulate: {k}[{bad[0]}] = {arr[bad[0]]} is not finite")
    dt = np.diff(out["t"])
    if not dt.min() > 0:
        i = np.flatnonzero(~(dt > 0))[0]
        raise ValueError(
            f"simulate: t must be strictly increasing, but t[{i + 1}] = {out['t'][i + 1]:.9g} s "
            f"<= t[{i}] = {out['t'][i]:.9g} s"
        )
    return out["t"], out["x"], out["v"], out.get("a")


class Damper:
    """A damper built from a definition file.

    Examples
    --------
    >>> from damperlab import Damper, signals
    >>> d = Damper.load("damper_a")
    >>> s = signals.sine(15, 6, cycles=3)
    >>> r = d.simulate(s.t, s.x, s.v)
    >>> bool(r.F.max() > 0 > r.F.min())
    True
    """

    def __init__(self, definition: Definition):
        self.definition = definition
        self._params: _core.Params | None = None
        self._params_cosim: _core.Params | None = None
        self._valves: list[ValveTable] | None = None

    @classmethod
    def load(cls, path: str | Path, overrides: Mapping[str, Any] | Iterable[str] | None = None) -> Damper:
        """Read a definition (a path, or a built-in name such as ``"damper_a"``)."""
        return cls(Definition.load(resolve_path(path), overrides))

    @property
    def name(self) -> str:
        return self.definition.name

    @property
    def file(self) -> str:
        return self.definition.file

    def with_overrides(self, overrides: Mapping[str, Any] | Iterable[str]) -> Damper:
        d = self.definition.copy()
        d.apply(overrides)
        return Damper(d)

    # ---- design time --------------------------------------------------------
    @property
    def network_template(self) -> templates.Template:
        """The network template of the definition (:mod:`damperlab.templates`)."""
        return self.definition.network_template

    @property
    def geometry(self) -> Geometry:
        return self.network_template.geometry(self.definition)

    @property
    def node_names(self) -> tuple:
        """Node (chamber) names in core order, from the template."""
        return tuple(self.network_template.nodes)

    @property
    def gas_node(self) -> int:
        """Index of the node that holds the gas (twin-tube: reservoir; mono-tube: compression)."""
        return self.network_template.gas_index

    def valves(self) -> list[ValveTable]:
        """Solve each shim-stack valve's stack into its lift table (template order)."""
        if self._valves is not None:
            return self._valves
        out = []
        for tv in self.network_template.valves:
            if tv.kind != "shim_stack":
                continue  # compiled by the template's build
            name, num, frm, to = tv.name, tv.number, tv.frm, tv.to
            vdef = self.definition.data["valves"][name]
            key = f"valves.{name}.stack"
            try:
                stack, tab = _solve_stack(
                    vdef["stack"],
                    self.definition.file,
                    key,
                    max_od_mm=self.definition.data["geometry"]["bore_diameter_mm"],
                )
            except DefinitionError as exc:
                raise self.definition.error(exc.key, exc.value, exc.reason) from None
            dp, y = _table_for_core(tab.dp_Pa, tab.lift_m, name=f"{self.definition.file}: {key}")
            A_ch = vdef["channel_area_mm2"] * 1e-6
            bleed = float(stack.bleed_area_m2)
            d_h = math.sqrt(4 * bleed / math.pi) if bleed > 0 else (math.sqrt(4 * A_ch / math.pi) if A_ch > 0 else 1e-3)
            out.append(
                ValveTable(
                    name=name,
                    number=num,
                    frm=frm,
                    to=to,
                    dp_Pa=dp,
                    lift_m=y,
                    bleed_area_m2=bleed,
                    seat_diameter_m=float(stack.seat_diameter_m),
                    max_lift_m=float(stack.max_lift_m) if stack.max_lift_m else 0.0,
                    channel_area_m2=A_ch,
                    area_gain=vdef["area_gain"],
                    channel_scale=vdef["channel_scale"],
                    Cd=vdef["discharge_coefficient"],
                    d_h=d_h,
                    stack=stack,
                    breakpoints_Pa=np.asarray(getattr(tab, "breakpoints_Pa", []), float),
                )
            )
        self._valves = out
        return out

    def compile(self, cosim: bool = False) -> _core.Params:
        """Compile the definition into the core's flat parameter block.

        Parameters
        ----------
        cosim : bool
            Give the block the co-simulation integrator (``[solver] cosim_method``, used
            by the FMU's doStep and the rig) instead of the in-process one
            (``[solver] method``).  The two blocks differ in that one scalar only.
        """
        if cosim:
            if self._params_cosim is None:
                P = _core.Params.from_text(self.compile().to_text())
                P.set("solver_method", SOLVER_METHODS[self.definition.data["solver"]["cosim_method"]])
                P.finalize()
                self._params_cosim = P
            return self._params_cosim
        if self._params is not None:
            return self._params
        d = self.definition.data
        g = self.geometry
        P = _core.Params()
        oil, gas, fr = d["oil"], d["gas"], d["friction"]
        P.set("p_atm", P_ATM)
        P.set("p_vap", oil["vapour_pressure_bar"] * 1e5)
        P.set("rho_ref", oil["density_kg_m3"])
        P.set("T_ref", _kelvin(15.0))
        P.set("thermal_expansion", oil["thermal_expansion_per_K"])
        P.set("beta_ref", oil["bulk_modulus_bar"] * 1e5)
        P.set("beta_dT", oil["bulk_modulus_temperature_bar_per_K"] * 1e5)
        P.set("alpha0", oil["entrained_gas_fraction"])
        P.set("nu1", oil["viscosity_40degC_cSt"] * 1e-6)
        P.set("T1", _kelvin(40.0))
        P.set("nu2", oil["viscosity_100degC_cSt"] * 1e-6)
        P.set("T2", _kelvin(100.0))
        P.set("T_oil", _kelvin(oil["temperature_degC"]))
        if oil.get("blend_pressures_at_degC") is not None:
            P.set("T_stated", _kelvin(oil["blend_pressures_at_degC"]))
        P.set("T_gas_fill", _kelvin(gas["fill_temperature_degC"]))
        P.set("gas_n", gas["polytropic_exponent"])
        P.set("re_transition", oil["transition_reynolds"])
        P.set("F_coulomb", fr["coulomb_N"])
        P.set("F_coulomb_per_Pa", fr["coulomb_N_per_bar"] * 1e-5)  # friction_node: the template's
        P.set("k_presliding", fr["presliding_stiffness_N_per_mm"] * 1e3)
        P.set("c_presliding", fr["presliding_damping_Ns_per_m"])
        P.set("c_viscous", fr["viscous_Ns_per_m"])
        P.set("m_moving", fr["moving_mass_kg"])
        th = d["thermal"]
        P.set("C_thermal", th["heat_capacity_J_per_K"])
        P.set("hA_thermal", th["heat_transfer_W_per_K"])
        # with a measured oil temperature the input is that temperature: before any sample
        # it reads the oil's own, so the damper rests at oil.temperature_degC (gas_force())
        measured = th["mode"] == "measured"
        P.set("T_ambient", _kelvin(oil["temperature_degC"] if measured else th["ambient_temperature_degC"]))
        if measured:
            P.set("thermal_mode", THERMAL_MODES["measured"])
            P.set("T_lag_s", th["lag_s"])
        P.set("solver_method", SOLVER_METHODS[d["solver"]["method"]])
        P.set("x_min", g.x_min)
        P.set("x_max", g.x_max)
        p_gas0 = gas["preload_bar_gauge"] * 1e5 + P_ATM
        tpl = self.network_template
        net = Network(P, self.definition, g, p_gas0, {vt.name: vt for vt in self.valves()})
        tpl.build(P, net)
        if tuple(net.nodes) != tuple(tpl.nodes) or list(net.nodes.values()) != list(range(len(tpl.nodes))):
            raise RuntimeError(
                f"template {tpl.name!r}: build added the nodes {list(net.nodes)}, not {list(tpl.nodes)} in order"
            )
        try:
            P.finalize()
        except _core.CoreError as exc:
            raise DefinitionError(self.definition.file, "<compiled block>", None, str(exc)) from None
        self._params = P
        self.element_names = net.element_names
        self.element_nodes = net.element_nodes
        self.lift_names = [n for n, k in zip(net.element_names, net.element_kinds) if k != "gap"]
        self.node_dVdx = dict(net.dVdx)
        return P

    # ---- run time -----------------------------------------------------------
    def tolerances(
        self, rtol: float | None = None, atol_bar: float | None = None, cosim: bool = False
    ) -> tuple[float, float]:
        """The integrator tolerances ``(rtol, atol_bar)`` of the definition's ``[solver]``:
        of in-process runs, or with ``cosim=True`` of the co-simulation step
        (``cosim_rtol``, ``cosim_atol_bar``); a given value overrides."""
        s = self.definition.data["solver"]
        r, a = (s["cosim_rtol"], s["cosim_atol_bar"]) if cosim else (s["rtol"], s["atol_bar"])
        return (r if rtol is None else rtol), (a if atol_bar is None else atol_bar)

    def simulate(
        self,
        t: ArrayLike,
        x: ArrayLike,
        v: ArrayLike,
        a: ArrayLike | None = None,
        rtol: float | None = None,
        atol_bar: float | None = None,
        name: str = "",
        temperature_K: ArrayLike | None = None,
        outputs: tuple[str, ...] | list[str] | None = None,
    ) -> Result:
        """Simulate the damper over an input series in one core call.

        Parameters
        ----------
        t : array_like
            Sample times (s), strictly increasing; the integrator lands on each.
        x, v : array_like
            Rod extension from mid-stroke (m) and its rate (m/s). Between samples the
            input is the cubic Hermite through (x, v).
        a : array_like, optional
            Acceleration (m/s^2), only for the moving-mass inertia term.
        rtol, atol_bar : float, optional
            Integrator tolerances; default from the definition's ``[solver]``.
        name : str, optional
            Name of the run in the result.
        temperature_K : array_like, optional
            Temperature (K) at the samples, linear between them: the oil temperature
            to follow with ``[thermal] mode = "measured"`` (through ``lag_s``), or the
            ambient of the self-heating model.  Not accepted with the temperature fixed.
        outputs : sequence of str, optional
            The outputs kept per sample, names of :data:`damperlab._core.OUTPUTS`
            (``"F"``, ``"p"``, ``"lift"``, ``"flow"``, ``"V_gas"``, ``"z"``,
            ``"F_friction"``, ``"P_diss"``, ``"E_diss"``, ``"oil_mass"``, ``"T"``,
            ``"cavitation"``); default all of them.  Memory is
            :meth:`output_bytes` per sample besides the inputs (24 bytes for t, x, v):
            for ``damper_b`` (3 nodes, 5 elements) 169 bytes with all outputs, 8 with
            ``("F",)``, 32 with ``("F", "p")``.  Fewer outputs are also faster: without
            ``"lift"``, ``"flow"`` and ``"P_diss"`` a BDF run's step ends form only what
            the force needs, and without ``"E_diss"`` and ``"P_diss"`` its evaluations skip
            the dissipated power.  The kept outputs are the same bits either way.

        Returns
        -------
        Result
            The outputs not kept are ``None`` there.
        """
        t, x, v, a = _check_series(t, x, v, a)
        P = self.compile()
        T_in = None
        if temperature_K is not None:
            T_in = np.asarray(temperature_K, float)
            if T_in.shape != t.shape:
                raise ValueError(f"{self.name}: temperature_K has {T_in.size} samples, t has {t.size}")
            if not P.get("thermal_mode") and not P.get("C_thermal") > 0:
                raise ValueError(
                    f"{self.name}: temperature_K given but the oil temperature is fixed; set "
                    f'[thermal] mode = "measured" (or a heat capacity for self-heating)'
                )
            lo, hi = _core.T_RANGE_K
            bad = np.flatnonzero(~(T_in > lo) | ~(T_in < hi))
            if bad.size:
                i = bad[0]
                raise ValueError(
                    f"{self.name}: temperature_K sample {i} (t = {t[i]:.6g} s) is {T_in[i]:g} K, "
                    f"outside ({lo:g}, {hi:g}) K (kelvin expected)"
                )
        g = self.geometry
        if not (x.min() >= g.x_min and x.max() <= g.x_max):  # x is finite (_check_series)
            i = np.flatnonzero((x < g.x_min) | (x > g.x_max))[0]
            raise ValueError(
                f"{self.name}: input sample {i} (t = {t[i]:.6g} s) has x = {x[i] * 1e3:.3f} mm, "
                f"outside the stroke [{g.x_min * 1e3:.1f}, {g.x_max * 1e3:.1f}] mm"
            )
        rt, at = self.tolerances(rtol, atol_bar)
        t0 = time.perf_counter()
        try:
            arrays, stats = _core.simulate(
                P,
                t,
                x,
                v,
                a,
                rtol=rt,
                atol_p=at * 1e5,
                T_in=T_in,
                outputs=_core.OUTPUTS if outputs is None else outputs,
            )
        except ValueError as e:
            raise ValueError(f"{self.name}: {e}") from None
        stats["wall_time_s"] = time.perf_counter() - t0
        if stats["rc"]:
            k = stats["failed_index"]
            raise _core.CoreError(
                stats["rc"], f"{self.name}: simulation failed at sample {k} (t = {t[max(k, 0)]:.6g} s)"
            )
        tpl = self.network_template
        return Result(
            t,
            x,
            v,
            arrays,
            stats,
            self.element_names,
            name=name,
            node_names=tpl.nodes,
            gas_node=tpl.gas_node,
            lift_names=self.lift_names,
        )

    def output_bytes(self, outputs: tuple[str, ...] | list[str] | None = None) -> int:
        """Bytes per sample that :meth:`simulate` keeps for ``outputs`` (default all)."""
        return _core.output_bytes(self.compile(), _core.OUTPUTS if outputs is None else outputs)

    def simulate_signal(self, sig: Any, **kw: Any) -> Result:
        """Simulate a :class:`damperlab.signals.Signal`."""
        return self.simulate(sig.t, sig.x, sig.v, getattr(sig, "a", None), name=sig.name, **kw)

    # ---- closed forms ---------------------------------------------------------
    def rest_point(self, x0: float = 0.0) -> _core.Point:
        """The core's outputs at rest at extension ``x0`` (m): the static equilibrium."""
        P = self.compile()
        return P.rhs(x0, 0.0, P.equilibrium(x0))[1]

    def gas_force(self, x0: float = 0.0) -> float:
        """Force at rest at extension ``x0`` (N): ``-(p_gas - p_atm) A_rod`` from the core's equilibrium."""
        return self.rest_point(x0).F

    def static_pressure(self, x0: float = 0.0) -> float:
        """Gas pressure at rest at extension ``x0`` (Pa, absolute)."""
        return self.rest_point(x0).p[self.gas_node]

    def oil_properties(self, temperature_degC: float | None = None) -> dict[str, float]:
        """The gas-free oil at a temperature, by the core's oil laws.

        ``rho0 = rho_ref / (1 + alpha_T (T - T_ref))``, ``beta = beta_ref + dbeta/dT (T - T_ref)``
        and the Walther (ASTM D341) line through the two viscosity points,
        ``log10(log10(nu_cSt + 0.7)) = A - B log10(T)``.

        Parameters
        ----------
        temperature_degC : float, optional
            Oil temperature (degC); default ``oil.temperature_degC``.

        Returns
        -------
        dict
            ``density_kg_m3``, ``bulk_modulus_bar``, ``viscosity_cSt`` (kinematic) and
            ``viscosity_mPa_s`` (dynamic).
        """
        if temperature_degC is None:
            temperature_degC = float(self.definition.data["oil"]["temperature_degC"])
        rho, beta, nu = self.compile().oil_properties(temperature_degC + 273.15)
        return {
            "density_kg_m3": rho,
            "bulk_modulus_bar": beta / 1e5,
            "viscosity_cSt": nu * 1e6,
            "viscosity_mPa_s": rho * nu * 1e3,
        }

    def quasi_static_force(self, v: ArrayLike, x: float = 0.0, friction: bool = True) -> np.ndarray:
        """Force in the incompressible, quasi-static limit, from the valve laws alone.

        In that limit the flows are fixed by the kinematics.  The template's flow
        graph (:attr:`damperlab.templates.Template.quasi_static`) lists the
        unknown pressures in order, each with the node it is fed from and the net
        flow ``area(g) v`` into it (twin-tube: from O to C ``A_rod v``, then from C
        to R ``-A_annulus v``; mono-tube: C is at the gas pressure, then R; TTX:
        C and R each from the junction, their shim-poppet cavities solved inside
        the step).  Each net flow is a monotone function of its one unknown
        pressure, found with a bracketing root finder (never below the vapour
        pressure); a step's series (``via``) node is found the same way for each
        trial pressure, at zero net inflow.  The force is then the core's own force law
        evaluated at those pressures, with the friction in its sliding state
        ``z = sign(v) F_c / k`` (``F_c`` at the seal node's pressure where the
        Coulomb level is pressure-loaded).  Every flow law used is the core's
        (``dl_element_flow``); nothing is re-implemented here.

        Parameters
        ----------
        v : array_like
            Velocities (m/s).
        x : float
            Extension (m), which sets the gas pressure.
        friction : bool
            Include the seal friction (default).  ``False`` gives the hydraulic
            force alone, ``F - F_friction`` of the same evaluation: what a
            manufacturer's chart shows once the gas force is subtracted.

        Returns
        -------
        ndarray
            Force (N) at each velocity.
        """
        from scipy.optimize import brentq

        P = self.compile()
        g = self.geometry
        tpl = self.network_template
        idx = {n: i for i, n in enumerate(tpl.nodes)}
        steps = [(idx[s.node], idx[s.known], s.area(g), tuple(idx[m] for m in s.via)) for s in tpl.quasi_static]
        p_gas = self.static_pressure(x)
        lo = P.get("p_vap") * (1 + 1e-6) + 1.0

        def net(a: int, b: int, pa: float, pb: float, vr: float) -> float:
            q = 0.0
            for k, (f, t) in enumerate(self.element_nodes):
                if (f, t) == (a, b):
                    q += P.element_flow(k, pa, pb, vr)[0]
                elif (f, t) == (b, a):
                    q -= P.element_flow(k, pb, pa, vr)[0]
            return q

        def cavity(node: int, known: int, m: int, pn: float, pk: float, vr: float) -> float:
            # pressure of the cavity m between node and known: its own net inflow is zero
            def inflow(pm: float) -> float:
                return net(node, m, pn, pm, vr) + net(known, m, pk, pm, vr)

            a, b = min(pn, pk), max(pn, pk)
            fa, fb = inflow(a), inflow(b)
            if fa <= 0.0:
                pm = a
            elif fb >= 0.0:
                pm = b
            else:
                pm = brentq(inflow, a, b, xtol=1e-9, rtol=1e-13)
            return pm

        def balance(node: int, known: int, vias: Any, pn: float, pk: float, vr: float) -> float:
            return net(known, node, pk, pn, vr) + sum(
                net(m, node, cavity(node, known, m, pn, pk, vr), pn, vr) for m in vias
            )

        def solve(fun: Callable[[float], float]) -> float:
            # fun falls as the unknown pressure rises
            if fun(lo) < 0:
                return lo
            hi = 2e5
            while fun(hi) > 0:
                hi *= 2
                if hi > 1e10:
                    raise RuntimeError("no pressure balances the quasi-static flow")
            return brentq(fun, lo, hi, xtol=1e-7, rtol=1e-13)

        Fc, kz = P.get("F_coulomb"), P.get("k_presliding")
        # the pressure-loaded level F_c + F_coulomb_per_Pa (p_j - p_atm) of the template's seal node j
        Fc_per_Pa, fn = P.get("F_coulomb_per_Pa"), int(P.get("friction_node"))
        out = []
        for vi in np.atleast_1d(np.asarray(v, float)):
            p = {tpl.gas_index: p_gas}
            for node, known, area, vias in steps:
                p[node] = solve(lambda pn: balance(node, known, vias, pn, p[known], vi) - area * vi)  # noqa: B023 - solved here
                for m in vias:  # the cavity's pressure at the solution, for the force and node masses
                    p[m] = cavity(node, known, m, p[node], p[known], vi)
            masses = [P.node_mass(i, p[i], x) for i in range(len(tpl.nodes))]
            Fc_p = Fc + (Fc_per_Pa * max(p[fn] - P_ATM, 0.0) if fn >= 0 else 0.0)
            y = np.array(
                masses
                + [(np.sign(vi) * Fc_p / kz) if (Fc > 0 and kz > 0) else 0.0]
                + [P.get("T_oil")] * (P.n_states - len(masses) - 1)
            )
            _, pt = P.rhs(x, vi, y)
            out.append(pt.F if friction else pt.F - pt.F_friction)
        return np.asarray(out)
