# SPDX-License-Identifier: Apache-2.0
"""Shim-stack valves at design time: stack files, the annular-plate FE, contact tracing, stresses.

* :mod:`.stack`: the :class:`Stack` data and its TOML readers;
* :mod:`.plate`: Kirchhoff annular plates, closed form and cubic Hermite elements;
* :mod:`.contact`: the lift table by parametric pivoting of the contact LCP;
* :mod:`.stress`: deflected shapes, bending stresses and :func:`evaluate`.

The public names of all four are re-exported here (``shimstack.lift_table(...)``).
"""

from .cache import cached_lift_table
from .contact import LiftTable, lift_table
from .plate import DEFAULT_ELEMENTS, PlateModel, closed_form_annular_plate, flexural_rigidity, plate_model
from .stack import MAX_SHIMS, MAX_STACK_DIAMETER_MM, Shim, Spring, Stack, load_stack_file, parse_stack, select_stack
from .stress import bending_stresses, deflected_shapes, evaluate, max_stress

__all__ = [
    "DEFAULT_ELEMENTS",
    "MAX_SHIMS",
    "MAX_STACK_DIAMETER_MM",
    "PlateModel",
    "plate_model",
    "Shim",
    "Spring",
    "Stack",
    "LiftTable",
    "parse_stack",
    "load_stack_file",
    "lift_table",
    "cached_lift_table",
    "deflected_shapes",
    "bending_stresses",
    "max_stress",
    "evaluate",
    "select_stack",
    "flexural_rigidity",
    "closed_form_annular_plate",
]
