# SPDX-License-Identifier: Apache-2.0
"""Force-velocity tables as CSV: ``# key = value`` comment lines, then ``velocity_mm_s,force_N``.

The comment lines carry ``gas_force_N`` (the gas force the table excludes; 0 when
absent), ``gas_force_source`` (where that number came from), one
``gas_force_removed_N`` line per run (the gas force taken out of that run before
the table was built) and ``extrapolation``.  :class:`damperlab.fvc.FVC` reads and writes its
tables through these two functions.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import MeasurementError
from .measured import read_table, to_float

__all__ = ["write_fvc_csv", "read_fvc_csv"]


def write_fvc_csv(path, velocity_mm_s, force_N, gas_force_N, extrapolation, source="given", removed=None) -> Path:
    """Write the ``# key = value`` header then ``velocity_mm_s,force_N`` rows (15 significant digits).

    ``removed`` is a list of ``{"run", "gas_force_N"}``: the gas force removed from
    each run the table was built from (an empty list: imported curves, nothing
    removed; None: not stated).
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    lines = [
        "# damperlab force-velocity table (force excludes the gas force)",
        f"# gas_force_N = {gas_force_N!r}",
        f"# gas_force_source = {source}",
    ]
    for r in removed if removed is not None else []:
        lines.append(f"# gas_force_removed_N = {r['gas_force_N']!r} (run {r['run']})")
    if removed is not None and not removed:
        lines.append("# gas_force_removed_N = none (imported curves)")
    lines += [f"# extrapolation = {extrapolation}", "velocity_mm_s,force_N"]
    head = "\n".join(lines)
    np.savetxt(path, np.column_stack((velocity_mm_s, force_N)), delimiter=",", header=head, comments="", fmt="%.15g")
    return path


def read_fvc_csv(path) -> dict:
    """Read a table written by :func:`write_fvc_csv` (or any CSV with those two columns).

    Returns
    -------
    dict
        ``velocity_mm_s``, ``force_N`` (arrays, velocities strictly increasing),
        ``gas_force_N`` (0 when absent) and ``extrapolation`` (as written,
        ``"linear"`` when absent) and ``meta`` (``gas_force_source`` and the list
        ``gas_force_removed`` of the header's removal lines, where present).

    Raises
    ------
    damperlab.errors.MeasurementError
        Naming the file, row and column of the problem.
    """
    file = str(path)
    gas, extrap = 0.0, "linear"
    meta: dict = {}
    try:
        lines = Path(path).read_text(encoding="utf-8-sig").splitlines()
    except OSError as e:
        raise MeasurementError(file, None, None, f"cannot read file: {e}") from None
    for i, ln in enumerate(lines):
        s = ln.strip()
        if s.startswith("#") and "=" in s:
            k, val = s[1:].split("=", 1)
            k = k.strip()
            if k == "gas_force_N":
                try:
                    gas = float(val)
                except ValueError:
                    raise MeasurementError(file, i + 1, "gas_force_N", f"not a number: {val.strip()!r}") from None
            elif k == "extrapolation":
                extrap = val.strip()
            elif k == "gas_force_source":
                meta["gas_force_source"] = val.strip()
            elif k == "gas_force_removed_N":
                meta.setdefault("gas_force_removed", []).append(val.strip())
    header, cells, lineno = read_table(path)
    cols = {}
    for name in ("velocity_mm_s", "force_N"):
        if name not in header:
            raise MeasurementError(file, None, name, f"missing column {name!r}; header has {header}")
        cols[name] = to_float(file, cells[:, header.index(name)], lineno, name)
    dv = np.diff(cols["velocity_mm_s"])
    if np.any(dv <= 0):
        k = int(np.argmax(dv <= 0))
        raise MeasurementError(file, int(lineno[k + 1]), "velocity_mm_s", "velocities must be strictly increasing")
    return dict(
        velocity_mm_s=cols["velocity_mm_s"], force_N=cols["force_N"], gas_force_N=gas, extrapolation=extrap, meta=meta
    )
