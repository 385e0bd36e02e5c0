# SPDX-License-Identifier: Apache-2.0
"""The TTX template: a solid piston with both valve circuits in the cylinder head
(an Öhlins TTX-type twin-tube, where the oil circulates one way round the loop).

Nodes, in core order:

- ``rebound`` (R): the rod side of the inner tube, annulus ``A_a``;
- ``compression`` (C): the full-bore side, ``A_p``;
- ``junction`` (J, the gas node): the head channel lumped with the reservoir oil,
  the gas behind a separating piston (massless, frictionless: one pressure);
- ``mid_compression`` (M_c), ``mid_rebound`` (M_r): the small cavity between each
  shim valve and its poppet.

The solid piston passes only the leakage gap, so every stroke pushes its chamber's
oil through that direction's head circuit into J, and J refills the other chamber
through its check valve.  Per direction ``d`` (c: C -> J, r: R -> J) the circuit
is a needle bleed (low-speed adjuster, clicks) in parallel with a shim valve in
series with a spring-loaded poppet (high-speed adjuster, turns).

Valves, numbered for ``K<i>``/``ScaleAch<i>`` and the core's element order
(compression odd, rebound even; the shim stacks first, so that ``K1``/``K2`` and
``ScaleAch1``/``ScaleAch2`` are the two stacks, the only valves with a lift table):

== ============ ============= ========================================
 1  shim_c      C -> M_c      compression shim stack (valve kind)
 2  shim_r      R -> M_r      rebound shim stack (valve kind)
 3  needle_c    C -> J        LSC needle bleed, both ways (lsc_clicks)
 4  needle_r    R -> J        LSR needle bleed, both ways (lsr_clicks)
 5  poppet_c    M_c -> J      HSC poppet, one way (hsc_turns)
 6  poppet_r    M_r -> J      HSR poppet, one way (hsr_turns)
 7  check_c     J -> C        compression-side refill check, one way
 8  check_r     J -> R        rebound-side refill check, one way
== ============ ============= ========================================

Element 9 is the piston leakage gap R -> C (``[leakage]``).

The adjusters are design-time data (``[adjusters]``): they set the needles' areas
and the poppets' preloads and spring rates when the definition is compiled.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

from .base import REQUIRED, FlowStep, Geometry, Template, Valve
from .common import check_rod_and_chambers, piston_and_rebound, piston_leakage, wall_compliance

if TYPE_CHECKING:
    from .._core import Params
    from .base import Network

SCHEMA = {
    "geometry": {
        "compression_chamber_length_mm": ("mm", REQUIRED, 0.0, 1000.0, "piston to cylinder head at mid-stroke"),
        "inner_tube_wall_mm": ("mm", 1.5, 0.1, 20.0, "inner tube wall thickness (wall compliance)"),
        "head_channel_volume_cm3": (
            "cm3",
            2.0,
            0.01,
            1000.0,
            "oil in the head channel and the tube gap, lumped into the junction",
        ),
        "reservoir_oil_volume_cm3": ("cm3", 5.0, 0.0, 1000.0, "oil in the reservoir at mid-stroke"),
        "intermediate_volume_cm3": (
            "cm3",
            0.2,
            0.001,
            100.0,
            "cavity between each shim valve and its poppet (M_c, M_r)",
        ),
    },
    "gas": {
        "volume_cm3": ("cm3", REQUIRED, 0.1, 2000.0, "gas volume behind the separating piston at mid-stroke"),
    },
    "adjusters": {
        "lsc_clicks": ("clicks", 12.0, 0.0, 200.0, "low-speed compression needle setting, counted from ls_clicks_from"),
        "lsr_clicks": ("clicks", 12.0, 0.0, 200.0, "low-speed rebound needle setting, counted from ls_clicks_from"),
        "ls_clicks_from": (
            "",
            "closed",
            None,
            None,
            '"closed": clicks = positions open; "open": positions open = ls_clicks_total - clicks',
        ),
        "ls_clicks_total": ("clicks", 25.0, 1.0, 200.0, "needle positions from fully closed to fully open"),
        "hsc_turns": ("turns", 2.0, 0.0, 20.0, "high-speed compression poppet preload, turns in from the softest"),
        "hsr_turns": ("turns", 2.0, 0.0, 20.0, "high-speed rebound poppet preload, turns in from the softest"),
        "hs_turns_max": ("turns", 4.0, 0.1, 20.0, "turns from the softest to the hardest setting"),
    },
}

#: ``[valves.needle_*]``: ``A = A_0 + a_click n_open^beta`` (m2 from mm2).
NEEDLE = {
    "area_per_click_mm2": ("mm2", REQUIRED, 0.0, 100.0, "a_click: needle area at one position open"),
    "area_exponent": ("", 1.0, 0.2, 3.0, "beta in A = A_0 + a_click n_open^beta"),
    "closed_area_mm2": ("mm2", 0.0, 0.0, 100.0, "A_0: area left when the needle is closed (seat leak)"),
    "transition_pressure_bar": (
        "bar",
        2.5,
        1e-4,
        100.0,
        "dp_t of the regularised orifice: laminar below, orifice law above",
    ),
    "discharge_coefficient": ("", 0.7, 0.05, 1.0, "Cd"),
    "description": ("", "", None, None, "free text"),
}

#: ``[valves.poppet_*]``: preload ``F_0 = F_00 + k_turn turns``, rate ``k = k_0 exp(c_k turns)``.
POPPET = {
    "seat_diameter_mm": ("mm", REQUIRED, 0.5, 50.0, "poppet seat diameter d_s (seat area pi d_s^2/4)"),
    "preload_N": ("N", REQUIRED, 0.0, 5000.0, "F_00: spring preload at 0 turns (the softest setting)"),
    "preload_per_turn_N": ("N", 0.0, 0.0, 5000.0, "k_turn: preload added per turn in"),
    "spring_rate_N_per_mm": ("N/mm", REQUIRED, 1e-3, 1e5, "k_0: spring rate at 0 turns"),
    "spring_rate_growth_per_turn": (
        "1/turn",
        0.0,
        0.0,
        5.0,
        "c_k in k = k_0 exp(c_k turns) (an effective law; 0 for a plain coil spring)",
    ),
    "max_lift_mm": ("mm", 2.0, 0.01, 20.0, "lift at the stop"),
    "ramp_bar": (
        "bar",
        0.05,
        1e-5,
        10.0,
        "pressure width of the smoothed opening and saturation corners (at most the cracking pressure F_0 / A_s)",
    ),
    "transition_pressure_bar": ("bar", 0.1, 1e-4, 100.0, "dp_t of the regularised orifice through the curtain"),
    "discharge_coefficient": ("", 0.7, 0.05, 1.0, "Cd"),
    "description": ("", "", None, None, "free text"),
}

#: ``[valves.check_*]``: a one-way port, shut below the crack pressure, open ``ramp_bar`` above it.
CHECK = {
    "flow_area_mm2": ("mm2", REQUIRED, 0.01, 1000.0, "port area when fully open"),
    "crack_pressure_bar": ("bar", 0.05, 0.0, 20.0, "pressure at which the check starts to open"),
    "ramp_bar": ("bar", 0.05, 1e-5, 10.0, "pressure over the crack pressure at which it is fully open"),
    "discharge_coefficient": ("", 0.7, 0.05, 1.0, "Cd"),
    "description": ("", "", None, None, "free text"),
}

VALVES = (
    Valve("shim_c", 1, "compression", "mid_compression", "compression shim stack (C -> M_c)"),
    Valve("shim_r", 2, "rebound", "mid_rebound", "rebound shim stack (R -> M_r)"),
    Valve("needle_c", 3, "compression", "junction", "LSC needle bleed (C -> J, both ways)", kind="needle"),
    Valve("needle_r", 4, "rebound", "junction", "LSR needle bleed (R -> J, both ways)", kind="needle"),
    Valve("poppet_c", 5, "mid_compression", "junction", "HSC poppet (M_c -> J)", kind="poppet"),
    Valve("poppet_r", 6, "mid_rebound", "junction", "HSR poppet (M_r -> J)", kind="poppet"),
    Valve("check_c", 7, "junction", "compression", "compression-side refill check (J -> C)", kind="check"),
    Valve("check_r", 8, "junction", "rebound", "rebound-side refill check (J -> R)", kind="check"),
)

CLICKS_FROM = ("closed", "open")


def clicks_open(adj: dict, which: str) -> float:
    """Needle positions open: ``n = clicks`` counted from closed, ``n = total - clicks`` from open."""
    clicks = adj[f"{which}_clicks"]
    return clicks if adj["ls_clicks_from"] == "closed" else adj["ls_clicks_total"] - clicks


def needle_area_m2(vdef: dict, n_open: float) -> float:
    """Needle area ``A = A_0 + a_click n_open^beta`` (m2)."""
    return (vdef["closed_area_mm2"] + vdef["area_per_click_mm2"] * n_open ** vdef["area_exponent"]) * 1e-6


def poppet_spring(vdef: dict, turns: float) -> tuple[float, float]:
    """Preload and rate at ``turns``: ``F_0 = F_00 + k_turn turns`` (N), ``k = k_0 exp(c_k turns)`` (N/m)."""
    F0 = vdef["preload_N"] + vdef["preload_per_turn_N"] * turns
    k = vdef["spring_rate_N_per_mm"] * 1e3 * math.exp(vdef["spring_rate_growth_per_turn"] * turns)
    return F0, k


def poppet_seat_area_m2(vdef: dict) -> float:
    """Seat area of a poppet (m^2): ``A_s = pi d_s^2 / 4``."""
    return math.pi / 4 * (vdef["seat_diameter_mm"] * 1e-3) ** 2


def poppet_ramp_Pa(vdef: dict, F0: float) -> float:
    """Width of the poppet's smoothed opening (Pa): ``min(ramp_bar, F_0 / A_s)``.

    The opening is smoothed over ``F_0/A_s -+ ramp`` (``A_s = pi d_s^2 / 4``), so a ramp
    wider than the cracking pressure ``F_0/A_s`` would lift the poppet at ``dp <= 0`` and pass
    flow backwards.  Capped, the opening starts at ``dp >= 0`` at every adjuster position (at
    small preloads, e.g. 0 turns, the corner is narrower than ``ramp_bar``).
    """
    return min(vdef["ramp_bar"] * 1e5, F0 / poppet_seat_area_m2(vdef))


def geometry(d: Any) -> Geometry:
    """Geometry of the TTX template.

    ``V_R0 = A_a L_R + V_dead,R``, ``V_C0 = A_p L_C + V_dead,C``; the junction holds
    ``V_head + V_res,oil`` of oil at mid-stroke and the gas ``V_gas``;
    ``V_reservoir`` of the returned record is the junction node's whole volume
    ``V_J = V_head + V_res,oil + V_gas`` (the core's gas node holds its gas).
    """
    g = d.data["geometry"]
    mm, cm3 = 1e-3, 1e-6
    D, Ap, Ar, Aa, Vr = piston_and_rebound(g)
    Vc = Ap * g["compression_chamber_length_mm"] * mm + g["dead_volume_compression_cm3"] * cm3
    Vgas = d.data["gas"]["volume_cm3"] * cm3
    Vj = (g["head_channel_volume_cm3"] + g["reservoir_oil_volume_cm3"]) * cm3 + Vgas
    c_wall = wall_compliance(D, g["inner_tube_wall_mm"] * mm, g)
    half = g["stroke_mm"] * mm / 2
    return Geometry(Ap, Ar, Aa, Vr, Vc, Vj, Vgas, -half, half, c_wall, D)


def check(defn: Any) -> None:
    """The chambers keep a positive volume over the stroke; the gas is not squeezed out
    (``V_gas > A_r s/2``) and the reservoir oil not drawn dry (``V_res,oil + V_head > A_r s/2``);
    the adjusters are inside their ranges; each poppet's smoothed corners fit its lift."""
    d = defn.data
    g = d["geometry"]
    check_rod_and_chambers(
        defn, g, "the compression chamber would reach zero or negative volume before full compression"
    )
    half = g["stroke_mm"] / 2
    rod_cm3 = math.pi / 4 * g["rod_diameter_mm"] ** 2 * half * 1e-3
    if d["gas"]["volume_cm3"] <= rod_cm3:
        raise defn.error(
            "gas.volume_cm3",
            d["gas"]["volume_cm3"],
            f"smaller than the rod volume entering on half a stroke ({rod_cm3:.2f} cm3): the gas "
            "would be squeezed out before full compression",
        )
    if g["reservoir_oil_volume_cm3"] + g["head_channel_volume_cm3"] <= rod_cm3:
        raise defn.error(
            "geometry.reservoir_oil_volume_cm3",
            g["reservoir_oil_volume_cm3"],
            f"with the head channel, less oil than the rod draws out on half a stroke "
            f"({rod_cm3:.2f} cm3): the junction would run dry at full extension",
        )
    adj = d["adjusters"]
    if adj["ls_clicks_from"] not in CLICKS_FROM:
        raise defn.error("adjusters.ls_clicks_from", adj["ls_clicks_from"], 'must be "closed" or "open"')
    for which in ("lsc", "lsr"):
        if adj[f"{which}_clicks"] > adj["ls_clicks_total"]:
            raise defn.error(
                f"adjusters.{which}_clicks",
                adj[f"{which}_clicks"],
                f"more than the needle's {adj['ls_clicks_total']:g} positions (ls_clicks_total)",
            )
    for which in ("hsc", "hsr"):
        if adj[f"{which}_turns"] > adj["hs_turns_max"]:
            raise defn.error(
                f"adjusters.{which}_turns",
                adj[f"{which}_turns"],
                f"more than hs_turns_max = {adj['hs_turns_max']:g} turns",
            )
    for name, which in (("poppet_c", "hsc"), ("poppet_r", "hsr")):
        v = d["valves"][name]
        if v["seat_diameter_mm"] >= g["bore_diameter_mm"]:
            raise defn.error(
                f"valves.{name}.seat_diameter_mm",
                v["seat_diameter_mm"],
                f"must be smaller than the bore ({g['bore_diameter_mm']} mm)",
            )
        F0, k = poppet_spring(v, adj[f"{which}_turns"])
        if not F0 > 0.0:
            raise defn.error(
                f"valves.{name}.preload_N",
                v["preload_N"],
                f"gives a preload of {F0:g} N at {adj[f'{which}_turns']:g} turns: a poppet needs a positive "
                "preload to stay shut at dp = 0",
            )
        eps = poppet_ramp_Pa(v, F0) * poppet_seat_area_m2(v) / k
        if 2 * eps > v["max_lift_mm"] * 1e-3:
            raise defn.error(
                f"valves.{name}.ramp_bar",
                v["ramp_bar"],
                f"spans a lift of {eps * 1e3:.3g} mm at {adj[f'{which}_turns']:g} turns, more than "
                f"half of max_lift_mm = {v['max_lift_mm']:g}",
            )
    for name in ("shim_c", "shim_r"):
        st = d["valves"][name]["stack"]
        seat = st.get("seat_diameter_mm") if isinstance(st, dict) else None
        shims = st.get("shims") if isinstance(st, dict) else None
        if isinstance(seat, (int, float)) and isinstance(shims, list) and shims and isinstance(shims[0], dict):
            od = shims[0].get("od_mm")
            if isinstance(od, (int, float)) and od <= seat:
                raise defn.error(
                    f"valves.{name}.stack.shims[0].od_mm",
                    od,
                    f"the first shim must cover its seat ({seat} mm): it lies inside it",
                )


def _needle(net: Network, name: str, which: str) -> int:
    d = net.definition.data
    v = d["valves"][name]
    spec = {
        "Cd": v["discharge_coefficient"],
        "area_m2": needle_area_m2(v, clicks_open(d["adjusters"], which)),
        "dp_transition_Pa": v["transition_pressure_bar"] * 1e5,
    }
    tv = _VALVE[name]
    return net.element(name, tv.frm, tv.to, net.P.add_element(net.nodes[tv.frm], net.nodes[tv.to], "needle", spec))


def _poppet(net: Network, name: str, which: str) -> int:
    d = net.definition.data
    v = d["valves"][name]
    F0, k = poppet_spring(v, d["adjusters"][f"{which}_turns"])
    spec = {
        "Cd": v["discharge_coefficient"],
        "seat_diameter_m": v["seat_diameter_mm"] * 1e-3,
        "preload_N": F0,
        "spring_rate_N_per_m": k,
        "max_lift_m": v["max_lift_mm"] * 1e-3,
        "ramp_Pa": poppet_ramp_Pa(v, F0),
        "dp_transition_Pa": v["transition_pressure_bar"] * 1e5,
    }
    tv = _VALVE[name]
    return net.element(name, tv.frm, tv.to, net.P.add_element(net.nodes[tv.frm], net.nodes[tv.to], "poppet", spec))


def _check(net: Network, name: str) -> int:
    v = net.definition.data["valves"][name]
    spec = {
        "Cd": v["discharge_coefficient"],
        "area_m2": v["flow_area_mm2"] * 1e-6,
        "crack_pressure_Pa": v["crack_pressure_bar"] * 1e5,
        "ramp_Pa": v["ramp_bar"] * 1e5,
    }
    tv = _VALVE[name]
    return net.element(name, tv.frm, tv.to, net.P.add_element(net.nodes[tv.frm], net.nodes[tv.to], "check", spec))


_VALVE = {v.name: v for v in VALVES}


def build(P: Params, net: Network) -> None:
    """R and C (inner tube, wall compliance), J (rigid, with the gas), M_c and M_r (rigid);
    the eight valves in their numbers' order; the leakage.  The seal friction's node is R
    (the rod seal faces the rebound chamber): ``[friction] coulomb_N_per_bar`` loads it."""
    g = net.g
    net.node("rebound", g.V_rebound0, -g.A_annulus, g.c_wall)
    net.node("compression", g.V_compression0, g.A_piston, g.c_wall)
    net.node("junction", g.V_reservoir, 0.0, 0.0, gas=True, gas_V0=g.V_gas0)
    Vm = net.definition.data["geometry"]["intermediate_volume_cm3"] * 1e-6
    net.node("mid_compression", Vm, 0.0)
    net.node("mid_rebound", Vm, 0.0)
    net.valve("shim_c")
    net.valve("shim_r")
    _needle(net, "needle_c", "lsc")
    _needle(net, "needle_r", "lsr")
    _poppet(net, "poppet_c", "hsc")
    _poppet(net, "poppet_r", "hsr")
    _check(net, "check_c")
    _check(net, "check_r")
    piston_leakage(net)
    P.set("friction_node", float(net.nodes["rebound"]))


TEMPLATE = Template(
    name="ttx",
    description="TTX: solid piston, head valves per direction (needle || shim + poppet) to the junction, "
    "check valves back",
    schema=SCHEMA,
    nodes=("rebound", "compression", "junction", "mid_compression", "mid_rebound"),
    gas_node="junction",
    valves=VALVES,
    geometry=geometry,
    check=check,
    build=build,
    # Each chamber exchanges its whole volume change with the junction (the solid piston
    # passes only the leakage, which the quasi-static solve leaves out: at 10 bar it is
    # about 1e-10 m3/s against A_p v = 1e-5 m3/s at 1 in/s).  The shim-poppet cavity of
    # each circuit is solved inside its chamber's step (no volume change: shim flow = poppet flow).
    quasi_static=(
        FlowStep("compression", "junction", lambda g: g.A_piston, via=("mid_compression",)),
        FlowStep("rebound", "junction", lambda g: -g.A_annulus, via=("mid_rebound",)),
    ),
    valve_kinds={"needle": NEEDLE, "poppet": POPPET, "check": CHECK},
)
