# SPDX-License-Identifier: Apache-2.0
"""Error types that name where bad input came from.

Every error a user can cause carries the file, the location inside it (a key
path for definition files, a row and column for measurement files) and the
reason, so that the message alone is enough to fix the input.
"""

from __future__ import annotations


class DamperlabError(Exception):
    """Base class of all damperlab errors meant for the user."""


class DefinitionError(DamperlabError, ValueError):
    """An impossible or inconsistent value in a definition file.

    Parameters
    ----------
    file : str
        Path of the definition file (or ``"<dict>"`` for in-memory input).
    key : str
        Dotted key path, e.g. ``"valves.piston_rebound.stack.shims[2].od_mm"``.
    value : object
        The offending value (``None`` when the key is missing).
    reason : str
        Why the value is impossible.
    """

    def __init__(self, file: str, key: str, value, reason: str):
        self.file = str(file)
        self.key = key
        self.value = value
        self.reason = reason
        super().__init__(f"{self.file}: {key} = {value!r}: {reason}")


class MeasurementError(DamperlabError, ValueError):
    """A problem in a measured data file, located by row and column.

    Parameters
    ----------
    file : str
        Path of the measurement file.
    row : int or None
        1-based row number in the file (the header is row 1), or None.
    column : str or None
        Column name as written in the header, or None.
    reason : str
        What is wrong.
    """

    def __init__(self, file: str, row, column, reason: str):
        self.file = str(file)
        self.row = row
        self.column = column
        self.reason = reason
        where = []
        if row is not None:
            where.append(f"row {row}")
        if column is not None:
            where.append(f"column {column!r}")
        loc = (", ".join(where) + ": ") if where else ""
        super().__init__(f"{self.file}: {loc}{reason}")
