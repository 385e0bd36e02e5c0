"""Shim-stack valves at design time: stack files, the annular-plate FE, contact tracing, stresses."""

from .contact import (
    DEFAULT_ELEMENTS,
    Shim, Spring, Stack, LiftTable, parse_stack, load_stack_file, lift_table, deflected_shapes,
    bending_stresses, max_stress, evaluate, select_stack, flexural_rigidity,
    closed_form_annular_plate,
)

__all__ = [
    "DEFAULT_ELEMENTS",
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
    "select_stack",
    "flexural_rigidity",
    "closed_form_annular_plate",
]
