# SPDX-License-Identifier: Apache-2.0
"""What made an output: the command line that a report names.

:func:`damperlab.cli.main` records the words it was given (:func:`record`), so a
report written by ``main([...])`` names that command and not the host program's
``sys.argv``; outside the CLI, :func:`command` is ``sys.argv``.  Imports only the
standard library (the CLI's start-up stays fast).
"""

from __future__ import annotations

import sys

_recorded: list[str] = []


def record(argv) -> None:
    """Remember ``damperlab`` + ``argv`` as the running command."""
    _recorded[:] = ["damperlab", *map(str, argv)]


def command() -> list[str]:
    """The running command: what :func:`record` remembered, else ``sys.argv``."""
    return list(_recorded) if _recorded else list(sys.argv)
