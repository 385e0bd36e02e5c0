# SPDX-License-Identifier: Apache-2.0
"""Post displacements from a CSV table (a time column and one column per post)."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from ...errors import MeasurementError
from .posts import POSTS, UNIT_SCALE, PostInput, from_post_displacement, post_of

__all__ = ["from_csv"]


def from_csv(path, cutoff_hz=40.0, fade_s=0.5) -> PostInput:
    """Four-post input from a CSV: a ``time_s`` column and four post displacement columns
    named by post and unit (``FL_mm``, ``fr_m``, ``rear_left_mm`` ...).  Velocity as in
    :func:`~damperlab.vehicle.road.rpc3.from_rsp`."""
    import csv

    path = Path(path)
    try:
        with path.open(newline="") as fh:
            rows = list(csv.reader(row for row in fh if not row.startswith("#")))
    except OSError as exc:
        raise MeasurementError(str(path), None, None, f"cannot read CSV: {exc.strerror}") from None
    if len(rows) < 3:
        raise MeasurementError(str(path), None, None, "needs a header row and at least two data rows")
    head = [h.strip() for h in rows[0]]
    low = [h.lower() for h in head]
    if "time_s" not in low:
        raise MeasurementError(str(path), 1, None, f"no time_s column in {head}")
    try:
        arr = np.array([[float(x) for x in r] for r in rows[1:] if r], float)
    except ValueError:
        bad = next(i for i, r in enumerate(rows[1:], 2) if r and not all(_isnum(x) for x in r))
        raise MeasurementError(str(path), bad, None, "not a number") from None
    cols = []
    for p in POSTS:
        found = None
        for i, h in enumerate(low):
            m = re.match(r"(.*)_(m|mm|cm)$", h)
            if m and post_of(m.group(1)) == p:
                found = (i, UNIT_SCALE[m.group(2)])
                break
        if found is None:
            raise MeasurementError(str(path), 1, None, f"no displacement column for post {p} (e.g. {p}_mm) in {head}")
        cols.append(found)
    t = arr[:, low.index("time_s")]
    r = np.stack([arr[:, i] * s for i, s in cols], axis=1)
    if np.any(np.diff(t) <= 0):
        k = int(np.argmax(np.diff(t) <= 0)) + 3
        raise MeasurementError(str(path), k, "time_s", "time must increase strictly")
    return from_post_displacement(t - t[0], r, f"csv_{path.stem}", dict(kind="csv", file=str(path)), cutoff_hz, fade_s)


def _isnum(x):
    try:
        float(x)
        return True
    except ValueError:
        return False
