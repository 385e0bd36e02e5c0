# SPDX-License-Identifier: Apache-2.0
"""HTML reports and the plots they embed."""

from .html import (
    dyno_report,
    img,
    page,
    simple_report,
    sweep_report,
    table,
    variants_report,
)

__all__ = [
    "dyno_report",
    "img",
    "page",
    "simple_report",
    "sweep_report",
    "table",
    "variants_report",
]
