# SPDX-License-Identifier: Apache-2.0
"""The twin-tube template: rebound and compression chambers in the inner tube,
the reservoir (oil and gas) in the annulus between the tubes.

Nodes ``rebound`` (R), ``compression`` (C), ``reservoir`` (O, the gas node).
Valves, numbered as the thesis's K1..K4: the piston valves between R and C and
the base valves between C and O; the piston leakage gap runs R -> C.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

from .base import REQUIRED, FlowStep, Geometry, Network, Template, Valve
from .common import check_rod_and_chambers, piston_and_rebound, piston_leakage, wall_compliance

if TYPE_CHECKING:
    from .._core import Params

SCHEMA = {
    "geometry": {
        "compression_chamber_length_mm": ("mm", REQUIRED, 0.0, 1000.0, "piston to base valve at mid-stroke"),
        "reservoir_outer_diameter_mm": ("mm", REQUIRED, 10.0, 200.0, "inner diameter of the outer tube"),
        "inner_tube_outer_diameter_mm": ("mm", REQUIRED, 10.0, 200.0, "outer diameter of the inner tube"),
        "reservoir_length_mm": ("mm", REQUIRED, 10.0, 2000.0, "length of the reservoir annulus"),
        "dead_volume_reservoir_cm3": ("cm3", 0.0, 0.0, 1000.0, "extra reservoir volume (base valve geometry)"),
        "inner_tube_wall_mm": ("mm", 1.2, 0.1, 20.0, "inner tube wall thickness (wall compliance)"),
        "stop_position_mm": ("mm", 0.0, 0.0, 3000.0, "stop position on the rod, informational"),
    },
    "gas": {
        "oil_level_rel": ("", REQUIRED, 0.05, 0.95, "s_rel: fraction of the reservoir filled with oil at mid-stroke"),
    },
}

VALVES = (
    Valve("piston_rebound", 1, "rebound", "compression", "piston rebound valve (R -> C)"),
    Valve("piston_compression", 2, "compression", "rebound", "piston compression valve (C -> R)"),
    Valve("base_compression", 3, "compression", "reservoir", "base compression valve (C -> O)"),
    Valve("base_intake", 4, "reservoir", "compression", "base intake / check valve (O -> C)"),
)


def geometry(d: Any) -> Geometry:
    """Geometry of the twin-tube template.

    ``V_C0 = A_p L_C + V_dead,C``; the reservoir annulus
    ``V_O = pi/4 (D_o^2 - D_i^2) L_O + V_dead,O`` holds the gas ``(1 - s_rel) V_O``.
    """
    g = d.data["geometry"]
    mm, cm3 = 1e-3, 1e-6
    D, Ap, Ar, Aa, Vr = piston_and_rebound(g)
    Vc = Ap * g["compression_chamber_length_mm"] * mm + g["dead_volume_compression_cm3"] * cm3
    Do, Di = g["reservoir_outer_diameter_mm"] * mm, g["inner_tube_outer_diameter_mm"] * mm
    Vo = math.pi / 4 * (Do * Do - Di * Di) * g["reservoir_length_mm"] * mm + g["dead_volume_reservoir_cm3"] * cm3
    s_rel = d.data["gas"]["oil_level_rel"]
    c_wall = wall_compliance(D, g["inner_tube_wall_mm"] * mm, g)
    half = g["stroke_mm"] * mm / 2
    return Geometry(Ap, Ar, Aa, Vr, Vc, Vo, (1 - s_rel) * Vo, -half, half, c_wall, D)


def check(defn: Any) -> None:
    """The tubes nest, and the gas is not squeezed out at full compression:
    ``(1 - s_rel) V_O > A_r s/2``."""
    g = defn.data["geometry"]
    check_rod_and_chambers(
        defn, g, "the compression chamber would reach zero or negative volume before full compression"
    )
    if g["inner_tube_outer_diameter_mm"] <= g["bore_diameter_mm"]:
        raise defn.error(
            "geometry.inner_tube_outer_diameter_mm",
            g["inner_tube_outer_diameter_mm"],
            f"the inner tube's outer diameter must exceed the bore ({g['bore_diameter_mm']} mm)",
        )
    if g["reservoir_outer_diameter_mm"] <= g["inner_tube_outer_diameter_mm"]:
        raise defn.error(
            "geometry.reservoir_outer_diameter_mm",
            g["reservoir_outer_diameter_mm"],
            "the outer tube must be wider than the inner tube: the reservoir volume would be negative",
        )
    half = g["stroke_mm"] / 2
    rod_vol_cm3 = 3.141592653589793 / 4 * g["rod_diameter_mm"] ** 2 * half * 1e-3
    res_cm3 = (
        3.141592653589793
        / 4
        * (g["reservoir_outer_diameter_mm"] ** 2 - g["inner_tube_outer_diameter_mm"] ** 2)
        * g["reservoir_length_mm"]
        * 1e-3
        + g["dead_volume_reservoir_cm3"]
    )
    gas_cm3 = (1 - defn.data["gas"]["oil_level_rel"]) * res_cm3
    if gas_cm3 <= rod_vol_cm3:
        raise defn.error(
            "gas.oil_level_rel",
            defn.data["gas"]["oil_level_rel"],
            f"the gas volume at mid-stroke ({gas_cm3:.1f} cm3) is smaller than the rod volume "
            f"entering on half a stroke ({rod_vol_cm3:.1f} cm3): the reservoir would overfill",
        )


def build(P: Params, net: Network) -> None:
    """R and C (inner tube, wall compliance), O (rigid, with the gas); the four valves; the leakage."""
    g = net.g
    net.node("rebound", g.V_rebound0, -g.A_annulus, g.c_wall)
    net.node("compression", g.V_compression0, g.A_piston, g.c_wall)
    net.node("reservoir", g.V_reservoir, 0.0, 0.0, gas=True, gas_V0=g.V_gas0)
    for v in VALVES:
        net.valve(v.name)
    piston_leakage(net)


TEMPLATE = Template(
    name="twin_tube",
    description="twin-tube: piston valves R <-> C, base valves C <-> reservoir (gas in the outer annulus)",
    schema=SCHEMA,
    nodes=("rebound", "compression", "reservoir"),
    gas_node="reservoir",
    valves=VALVES,
    geometry=geometry,
    check=check,
    build=build,
    # the base valves pass the rod volume between O and C (C and R fill through them);
    # the piston valves pass the annulus volume from R to C
    quasi_static=(
        FlowStep("compression", "reservoir", lambda g: g.A_rod),
        FlowStep("rebound", "compression", lambda g: -g.A_annulus),
    ),
    aliases={"s_rel": "gas.oil_level_rel"},
)
