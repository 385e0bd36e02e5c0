# SPDX-License-Identifier: Apache-2.0
"""The mono-tube template: one tube, the gas behind a floating piston below the
compression chamber.

Nodes ``rebound`` (R) and ``compression`` (C).  The floating piston is massless
and frictionless, so the oil of C and the gas share one pressure: C is the gas
node and there is no reservoir.  Valves: the piston valves only (K1, K2); the
piston leakage gap runs R -> C.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from .base import REQUIRED, FlowStep, Geometry, Network, Template, Valve
from .common import bore_mm2, check_rod_and_chambers, piston_and_rebound, piston_leakage, wall_compliance

if TYPE_CHECKING:
    from .._core import Params

SCHEMA = {
    "geometry": {
        "compression_chamber_length_mm": ("mm", REQUIRED, 0.0, 1000.0, "piston to floating piston at mid-stroke"),
        "gas_chamber_length_mm": ("mm", REQUIRED, 1.0, 1000.0, "floating piston to the tube end at mid-stroke"),
        "dead_volume_gas_cm3": ("cm3", 0.0, 0.0, 1000.0, "extra gas volume (e.g. a piggyback reservoir)"),
        "tube_wall_mm": ("mm", 2.0, 0.1, 20.0, "tube wall thickness (wall compliance)"),
    },
}

VALVES = (
    Valve("piston_rebound", 1, "rebound", "compression", "piston rebound valve (R -> C)"),
    Valve("piston_compression", 2, "compression", "rebound", "piston compression valve (C -> R)"),
)


def geometry(d: Any) -> Geometry:
    """Geometry of the mono-tube template (floating piston, gas below it).

    One node of volume ``A_p (L_C + L_G) + V_dead`` that grows by ``A_p x``,
    holding the gas volume ``V_G0 = A_p L_G + V_dead,gas`` at mid-stroke.
    """
    g = d.data["geometry"]
    mm, cm3 = 1e-3, 1e-6
    D, Ap, Ar, Aa, Vr = piston_and_rebound(g)
    Vg = Ap * g["gas_chamber_length_mm"] * mm + g["dead_volume_gas_cm3"] * cm3
    Vc = Ap * g["compression_chamber_length_mm"] * mm + g["dead_volume_compression_cm3"] * cm3 + Vg
    c_wall = wall_compliance(D, g["tube_wall_mm"] * mm, g)
    half = g["stroke_mm"] * mm / 2
    return Geometry(Ap, Ar, Aa, Vr, Vc, 0.0, Vg, -half, half, c_wall, D)


def check(defn: Any) -> None:
    """The floating piston, moving by ``(d/D)^2 s/2`` over half a stroke, leaves gas:
    ``L_G + V_dead,gas / A_p > (d/D)^2 s/2``."""
    g = defn.data["geometry"]
    check_rod_and_chambers(defn, g, "the piston would reach the floating piston before full compression")
    half = g["stroke_mm"] / 2
    travel = half * (g["rod_diameter_mm"] / g["bore_diameter_mm"]) ** 2
    gas_len = g["gas_chamber_length_mm"] + g["dead_volume_gas_cm3"] * 1e3 / bore_mm2(g)
    if gas_len <= travel:
        raise defn.error(
            "geometry.gas_chamber_length_mm",
            g["gas_chamber_length_mm"],
            f"the floating piston travels {travel:.1f} mm over half a stroke: the gas chamber "
            "would be squeezed to nothing",
        )


def build(P: Params, net: Network) -> None:
    """R (wall compliance) and C (oil and gas, rigid); the two piston valves; the leakage."""
    g = net.g
    net.node("rebound", g.V_rebound0, -g.A_annulus, g.c_wall)
    net.node("compression", g.V_compression0, g.A_piston, 0.0, gas=True, gas_V0=g.V_gas0)
    for v in VALVES:
        net.valve(v.name)
    piston_leakage(net)


TEMPLATE = Template(
    name="mono_tube",
    description="mono-tube: piston valves R <-> C, gas behind a floating piston (C is the gas node)",
    schema=SCHEMA,
    nodes=("rebound", "compression"),
    gas_node="compression",
    valves=VALVES,
    geometry=geometry,
    check=check,
    build=build,
    # C is at the gas pressure; the piston valves pass the annulus volume from R to C
    quasi_static=(FlowStep("rebound", "compression", lambda g: -g.A_annulus),),
)
