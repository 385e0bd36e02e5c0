# SPDX-License-Identifier: Apache-2.0
"""An FVC written for vehicle tools: Adams (TeimOrbit ``.dpr``), CarSim, Simulink (``.mat``).

Each writer takes the table as it is (velocity in mm/s, force in N, the gas
force excluded, damperlab's signs: + velocity = rebound/extension, + force =
tension) and converts only what the target's convention asks for.  None of
them adds the gas force: every file states the table's ``gas_force_N`` in a
comment or a variable so the vehicle model can add it as a constant (or leave
it to its spring).

- :func:`write_dpr`: an Adams/Car damper property file in the TeimOrbit format
  (blocks ``[MDI_HEADER]``, ``[UNITS]``, ``[CURVE]``; ``$`` starts a comment;
  the ``[CURVE]`` table is headed ``{ velocity force }``).  Units are
  ``LENGTH = 'mm'``, ``FORCE = 'newton'``, ``TIME = 'second'``, so the velocity
  column is mm/s.  Signs as damperlab's (extension positive).
- :func:`write_carsim`: a CarSim-style table: compression rate (mm/s) and force
  (N), both positive in compression (jounce), as CarSim's suspension data are;
  a table keyword line, ``rate, force`` rows and ``ENDTABLE``.  The keyword is an
  argument (default :data:`CARSIM_KEYWORD`); check it against the shock-absorber
  screen of your CarSim version.
- :func:`write_simulink_mat`: a MAT v5 file for a 1-D Lookup Table block:
  ``velocity_breakpoints_m_s`` and ``force_table_N`` (SI, damperlab's signs) and
  ``gas_force_N``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

__all__ = ["FORMATS", "CARSIM_KEYWORD", "write_dpr", "write_carsim", "write_simulink_mat", "export"]

#: The ``--to`` choices of ``damperlab fvc export`` and the file suffix each writes.
FORMATS = {"dpr": ".dpr", "carsim": ".par", "simulink": ".mat"}
#: Table keyword written before the CarSim rows.
CARSIM_KEYWORD = "FD_DAMP_TABLE LINEAR"


def _bar(title: str) -> str:
    """A TeimOrbit block separator comment: ``$---...---TITLE`` (80 columns)."""
    return "$" + "-" * max(3, 79 - len(title)) + title


def _provenance(fvc) -> list[str]:
    m = fvc.meta
    out = [f"gas force excluded: gas_force_N = {fvc.gas_force_N:.6g} (add it as a constant on the vehicle)"]
    for k in ("damper", "program", "method", "gas_force_source", "file"):
        if m.get(k):
            out.append(f"{k}: {m[k]}")
    return out


def write_dpr(fvc, path, comment: str = "damperlab force-velocity table") -> Path:
    """Write the FVC as an Adams/Car damper property file (TeimOrbit ``.dpr``).

    Rows are ``velocity force`` in mm/s and N, extension (rebound) positive,
    sorted by velocity, one per table point.  Returns the path.
    """
    from .. import _core

    v, f = np.asarray(fvc.velocity_mm_s, float), np.asarray(fvc.force_N, float)
    lines = [
        _bar("MDI_HEADER"),
        "[MDI_HEADER]",
        "FILE_TYPE = 'dpr'",
        "FILE_VERSION = 4.0",
        "FILE_FORMAT = 'ASCII'",
        f"$ {comment.replace(chr(10), ' ')}",
        f"$ written by damperlab {_core.version}",
    ]
    lines += ["$ " + s for s in _provenance(fvc)]
    lines += [
        "$ signs: velocity > 0 in extension (rebound), force > 0 in tension",
        _bar("UNITS"),
        "[UNITS]",
        "LENGTH = 'mm'",
        "ANGLE = 'degrees'",
        "FORCE = 'newton'",
        "MASS = 'kg'",
        "TIME = 'second'",
        _bar("CURVE"),
        "[CURVE]",
        "{ velocity force }",
    ]
    lines += [f"{a:.10g} {b:.10g}" for a, b in zip(v, f)]
    path = Path(path)
    path.write_text("\n".join(lines) + "\n", encoding="ascii")
    return path


def write_carsim(fvc, path, keyword: str = CARSIM_KEYWORD, title: str = "damperlab FVC") -> Path:
    """Write a CarSim-style damper table: compression rate (mm/s), force (N), compression positive.

    damperlab's rebound-positive table is mirrored (``rate = -v``,
    ``force = -F``) and sorted by rate.  ``#`` lines are comments.
    """
    v, f = np.asarray(fvc.velocity_mm_s, float), np.asarray(fvc.force_N, float)
    rate, force = -v[::-1] + 0.0, -f[::-1] + 0.0  # + 0.0: no "-0" in the file
    lines = [
        "PARSFILE",
        f"#FullDataName Damper`{title}",
        "#Units: compression rate mm/s, force N",
        "# signs: compression (jounce) positive, as CarSim's suspension data",
    ]
    lines += ["# " + s for s in _provenance(fvc)]
    lines += [keyword]
    lines += [f"{a:.10g}, {b:.10g}" for a, b in zip(rate, force)]
    lines += ["ENDTABLE", "#ENDPARS"]
    path = Path(path)
    path.write_text("\n".join(lines) + "\n", encoding="ascii")
    return path


def write_simulink_mat(fvc, path) -> Path:
    """Write breakpoints and table for a Simulink 1-D Lookup Table (MAT v5, ``scipy.io.savemat``).

    Variables: ``velocity_breakpoints_m_s`` (row vector, m/s, rebound positive),
    ``force_table_N`` (N, tension positive, gas force excluded),
    ``gas_force_N`` (scalar) and ``description`` (text).
    """
    from scipy.io import savemat

    v = np.asarray(fvc.velocity_mm_s, float) * 1e-3
    f = np.asarray(fvc.force_N, float)
    desc = "; ".join(["damperlab FVC for a 1-D Lookup Table: F = table(v) + gas_force_N"] + _provenance(fvc))
    path = Path(path)
    with open(path, "wb") as fh:  # a file object: savemat would append ".mat" to a name without it
        savemat(
            fh,
            {
                "velocity_breakpoints_m_s": v.reshape(1, -1),
                "force_table_N": f.reshape(1, -1),
                "gas_force_N": float(fvc.gas_force_N),
                "description": desc,
            },
            format="5",
            oned_as="row",
        )
    return path


_WRITERS = {"dpr": write_dpr, "carsim": write_carsim, "simulink": write_simulink_mat}


def export(fvc, to: str, path) -> Path:
    """Write ``fvc`` (an :class:`~damperlab.fvc.FVC` or an FVC CSV path) in format ``to``.

    ``to`` is one of :data:`FORMATS` (``dpr``, ``carsim``, ``simulink``).
    """
    if to not in _WRITERS:
        raise ValueError(f"unknown export format {to!r}; choose one of: {', '.join(FORMATS)}")
    if isinstance(fvc, (str, Path)):
        from damperlab.fvc import FVC

        fvc = FVC.from_csv(fvc)
    return _WRITERS[to](fvc, path)
