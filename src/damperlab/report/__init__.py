# SPDX-License-Identifier: Apache-2.0
"""HTML reports and the plots they embed."""

from .html import (
    command_line,
    dyno_report,
    file_name,
    fvc_table,
    img,
    page,
    parameters,
    simple_report,
    strip_paths,
    sweep_report,
    table,
    variants_report,
)

__all__ = [
    "command_line",
    "dyno_report",
    "file_name",
    "fvc_table",
    "img",
    "page",
    "parameters",
    "simple_report",
    "strip_paths",
    "sweep_report",
    "table",
    "variants_report",
]
