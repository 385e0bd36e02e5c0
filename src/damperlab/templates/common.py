# SPDX-License-Identifier: Apache-2.0
"""Pieces that several templates share: piston and rebound-chamber geometry, tube
wall compliance, the rod and chamber checks, and the piston leakage gap."""

from __future__ import annotations

import math
from typing import Any

from .base import Network


def annulus_mm2(g: dict[str, Any]) -> float:
    """Annulus area (mm2) from a ``[geometry]`` table: ``pi/4 (D^2 - d^2)``."""
    return 3.141592653589793 / 4 * (g["bore_diameter_mm"] ** 2 - g["rod_diameter_mm"] ** 2)


def bore_mm2(g: dict[str, Any]) -> float:
    """Bore area (mm2) from a ``[geometry]`` table: ``pi/4 D^2``."""
    return 3.141592653589793 / 4 * g["bore_diameter_mm"] ** 2


def piston_and_rebound(g: dict[str, Any]) -> tuple[float, float, float, float, float]:
    """Bore (m), piston, rod and annulus areas (m2) and the rebound chamber volume at mid-stroke (m3).

    ``A_p = pi D^2/4``, ``A_r = pi d^2/4``, ``A_a = A_p - A_r``, ``V_R0 = A_a L_R + V_dead,R``.
    """
    mm, cm3 = 1e-3, 1e-6
    D, dr = g["bore_diameter_mm"] * mm, g["rod_diameter_mm"] * mm
    Ap = math.pi / 4 * D * D
    Ar = math.pi / 4 * dr * dr
    Aa = Ap - Ar
    return D, Ap, Ar, Aa, Aa * g["rebound_chamber_length_mm"] * mm + g["dead_volume_rebound_cm3"] * cm3


def wall_compliance(D: float, t: float, g: dict[str, Any]) -> float:
    """Thin closed tube (thesis eq. 7 with hoop and axial strain): ``dV/V = (D / (t E)) (5/4 - nu) dp``."""
    return D / (t * g["wall_young_modulus_GPa"] * 1e9) * (1.25 - g["wall_poisson_ratio"])


def check_rod_and_chambers(defn: Any, g: dict[str, Any], compression_reason: str) -> None:
    """The rod fits the bore, and neither chamber reaches zero volume within the stroke.

    ``L_R + V_dead,R / A_a > s/2`` and ``L_C + V_dead,C / A_p > s/2``.
    """
    if g["rod_diameter_mm"] >= g["bore_diameter_mm"]:
        raise defn.error(
            "geometry.rod_diameter_mm",
            g["rod_diameter_mm"],
            f"the rod must be thinner than the bore ({g['bore_diameter_mm']} mm)",
        )
    half = g["stroke_mm"] / 2
    if g["rebound_chamber_length_mm"] + g["dead_volume_rebound_cm3"] * 1e3 / annulus_mm2(g) <= half:
        raise defn.error(
            "geometry.rebound_chamber_length_mm",
            g["rebound_chamber_length_mm"],
            f"the rebound chamber would reach zero or negative volume before full extension (half stroke {half} mm)",
        )
    if g["compression_chamber_length_mm"] + g["dead_volume_compression_cm3"] * 1e3 / bore_mm2(g) <= half:
        raise defn.error(
            "geometry.compression_chamber_length_mm",
            g["compression_chamber_length_mm"],
            f"{compression_reason} (half stroke {half} mm)",
        )


def piston_leakage(net: Network, frm: str = "rebound", to: str = "compression") -> int:
    """Leakage past the piston (thesis eq. 5), element ``leakage``: the ``[leakage]`` gap
    between the bore and the piston; the piston wall moves toward ``frm`` when v > 0."""
    lk = net.definition.data["leakage"]
    return net.gap("leakage", frm, to, net.g.bore, lk["gap_mm"] * 1e-3, lk["land_length_mm"] * 1e-3, -1.0)
