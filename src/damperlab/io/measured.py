# SPDX-License-Identifier: Apache-2.0
"""Measured dyno runs: reading, validating and writing force-displacement records.

A measured file is a CSV table with one header row.  Columns are recognised by
their header name and unit (``time_s``, ``Time (s)``, ``Timestamp``,
``Displacement (mm)``, ``force_N``, ``Force (kN)``, ``Temperature (C)``, ...) or
mapped explicitly with ``columns`` (see :func:`parse_columns`).  Every problem
raises :class:`damperlab.errors.MeasurementError` naming the file, the 1-based
row (the header is row 1) and the column as written in the header.

The full rules (names, units, sign rule, start-up trimming, velocity filter)
are in ``docs/signals.md``; the docstring of :func:`read_measurement`
summarises them.
"""

from __future__ import annotations

import csv
import math
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import MeasurementError
from ..signals import DEFAULT_CUTOFF_HZ, Signal, from_displacement, savgol_derivatives, savgol_position

__all__ = [
    "Measurement",
    "read_measurement",
    "read_displacement",
    "write_run_csv",
    "parse_columns",
    "clipped_samples",
    "per_cycle",
    "noise_sd",
    "OWN_HEADER",
    "GAP_FACTOR",
]

#: Header of damperlab's own run CSV (first four columns, in this order).
OWN_HEADER = ("time_s", "displacement_mm", "velocity_m_s", "force_N")
#: A time step larger than this many median steps is a gap (an error).
GAP_FACTOR = 5.0
#: Longest cell accepted, characters: a number needs fewer than 30; a longer cell is not data.
MAX_FIELD_CHARS = 100

# quantity -> accepted header names (lower case, single spaces)
_NAMES = {
    "time": {"time", "t", "timestamp", "zeit"},
    "displacement": {"displacement", "disp", "position", "pos", "x", "stroke", "travel"},
    "force": {"force", "load", "f"},
    "velocity": {"velocity", "vel", "speed", "v"},
    "temperature": {"temperature", "temp"},
}
# quantity -> unit (normalised) -> (scale, offset) to SI
_UNITS = {
    "time": {"s": (1.0, 0.0), "sec": (1.0, 0.0), "ms": (1e-3, 0.0), "us": (1e-6, 0.0), "µs": (1e-6, 0.0)},
    "displacement": {
        "m": (1.0, 0.0),
        "mm": (1e-3, 0.0),
        "cm": (1e-2, 0.0),
        "um": (1e-6, 0.0),
        "µm": (1e-6, 0.0),
        "in": (0.0254, 0.0),
        "inch": (0.0254, 0.0),
    },
    "force": {"n": (1.0, 0.0), "kn": (1e3, 0.0), "dan": (10.0, 0.0), "lbf": (4.4482216152605, 0.0)},
    "velocity": {"m/s": (1.0, 0.0), "mm/s": (1e-3, 0.0), "in/s": (0.0254, 0.0)},
    "temperature": {
        "c": (1.0, 273.15),
        "degc": (1.0, 273.15),
        "°c": (1.0, 273.15),
        "k": (1.0, 0.0),
        "f": (5.0 / 9.0, 273.15 - 32.0 * 5.0 / 9.0),
        "degf": (5.0 / 9.0, 273.15 - 32.0 * 5.0 / 9.0),
    },
}
_VOLT_UNITS = {"v", "mv", "volt", "volts"}
_SI_UNIT = {"time": "s", "displacement": "m", "force": "N", "velocity": "m/s", "temperature": "K"}
_BRACKET = re.compile(r"^\s*(.*?)\s*[\(\[]\s*(.*?)\s*[\)\]]\s*$")


# --------------------------------------------------------------------------
# Data class
# --------------------------------------------------------------------------


@dataclass
class Measurement:
    """A measured run in damperlab's conventions (SI, x + in rebound, F + in tension).

    Attributes
    ----------
    t : ndarray
        Time, s (relative to the first row of the file for wall-clock or
        row-index time; as written otherwise).  Trimmed.
    x : ndarray
        Displacement, m, as measured (the sensor's zero; ``meta['x_mid_m']`` is
        the middle of the measured stroke).
    v : ndarray
        Velocity, m/s (zero-phase filter, see :func:`damperlab.signals.savgol_derivatives`,
        or the stored column for damperlab's own files).
    a : ndarray
        Acceleration, m/s^2 (same filter).
    F : ndarray
        Force, N, positive in tension (rebound).
    temperature : ndarray or None
        Temperature, K (SI), when the file has a temperature column.
    file : str
    warnings : list of str
        Everything the reader changed or assumed (sign flips, trimming, units).
    meta : dict
        ``columns`` (role -> header used, ``-`` for negated), ``ignored_columns``,
        ``sample_rate_hz``, ``filter``, ``trim``, ``force_sign_flipped``,
        ``loop_area_J``, ``own_format``, ``x_mid_m``, ``clipped`` (file rows and
        levels of saturated force samples, :func:`clipped_samples`).
    valid : ndarray of bool
        False on samples that fits, FVC builders and metrics must skip
        (load-cell saturation).
    x_drive : ndarray
        Displacement, m, smoothed by the velocity's own filter
        (:func:`damperlab.signals.savgol_position`): with ``v`` the consistent pair a
        model is driven with (:func:`damperlab.compare.model_input`).  ``x`` itself for
        damperlab's own run files and where none is given.
    rows : ndarray of int or None
        The file row of each sample (the header is row 1), for errors that name a row.
    """

    t: np.ndarray
    x: np.ndarray
    v: np.ndarray
    a: np.ndarray
    F: np.ndarray
    temperature: np.ndarray | None
    file: str
    warnings: list = field(default_factory=list)
    meta: dict = field(default_factory=dict)
    valid: np.ndarray | None = None
    x_drive: np.ndarray | None = None
    rows: np.ndarray | None = None

    def __post_init__(self):
        if self.valid is None:
            self.valid = np.ones(np.shape(self.t), dtype=bool)
        if self.x_drive is None:
            self.x_drive = self.x

    def run_dict(self, name=None, **extra) -> dict:
        """``{name, t, x, v, F, valid}`` for the FVC builders (plus ``extra`` keys)."""
        return dict(
            name=name or Path(self.file).stem, t=self.t, x=self.x, v=self.v, F=self.F, valid=self.valid, **extra
        )

    def row(self, k: int):
        """The file row of sample ``k`` (None when the reader did not record rows)."""
        return None if self.rows is None else int(self.rows[k])

    def check_temperature(self, lo_K: float, hi_K: float) -> None:
        """Raise :class:`MeasurementError` (file, row, column) at the first temperature
        sample outside ``(lo_K, hi_K)``, the oil temperatures the model accepts
        (:data:`damperlab._core.T_RANGE_K`).  Nothing to check without a column."""
        T = self.temperature
        if T is None:
            return
        bad = np.flatnonzero(~((T > lo_K) & (T < hi_K)))
        if bad.size:
            k = int(bad[0])
            col = self.meta.get("columns", {}).get("temperature")
            raise MeasurementError(
                self.file,
                self.row(k),
                col,
                f"temperature {T[k] - 273.15:.6g} degC ({T[k]:.6g} K) is outside the {lo_K - 273.15:.4g} to "
                f"{hi_K - 273.15:.4g} degC the oil model accepts ({bad.size} such sample(s)); check the "
                "column's unit, or keep the definition's temperature (--no-measured-temperature)",
            )

    @property
    def sample_rate_hz(self) -> float:
        """Median sample rate, Hz."""
        return float(1.0 / np.median(np.diff(self.t)))

    @property
    def peak_velocity_m_s(self) -> float:
        """``max |v|``, m/s."""
        return float(np.max(np.abs(self.v)))

    def to_signal(self) -> Signal:
        """The displacement input of this run, to drive a model with."""
        return Signal(
            self.t,
            self.x,
            self.v,
            self.a,
            Path(self.file).stem,
            dict(kind="measured", file=self.file, filter=self.meta.get("filter")),
        )


# --------------------------------------------------------------------------
# Column mapping
# --------------------------------------------------------------------------


def parse_columns(spec) -> dict:
    """Parse a column mapping given as a CLI string (or pass a dict through).

    Format: comma-separated ``role=header`` items, e.g.
    ``"time=Timestamp,displacement_mm=Pos,force_N=-Load"``.

    - ``role`` is a quantity with an optional unit: ``time``, ``time_s``,
      ``time_ms``, ``displacement_mm``, ``displacement_m``, ``displacement_in``,
      ``force_N``, ``force_kN``, ``force_lbf``, ``velocity_m_s``,
      ``velocity_mm_s``, ``temperature_C``, ``temperature_K``.  Without a unit
      the unit is taken from the header (``Pos (mm)``).
    - ``header`` is the column name exactly as in the file.  A leading ``-``
      negates the column (``+`` keeps it); to name a header that itself starts
      with a sign, prefix another sign (``+-Load``).

    Parameters
    ----------
    spec : str, dict or None

    Returns
    -------
    dict
        ``{role: header}`` (header keeps its sign prefix).
    """
    if spec is None:
        return {}
    if isinstance(spec, dict):
        return {str(k).strip(): str(v).strip() for k, v in spec.items()}
    out = {}
    for item in str(spec).split(","):
        item = item.strip()
        if not item:
            continue
        if "=" not in item:
            raise ValueError(f"column mapping item {item!r} is not 'role=header' (e.g. 'force_N=-Load')")
        k, v = item.split("=", 1)
        k, v = k.strip(), v.strip()
        if not k or not v:
            raise ValueError(f"column mapping item {item!r} has an empty role or header")
        if k in out:
            raise ValueError(f"column mapping names role {k!r} twice")
        out[k] = v
    return out


def _norm_unit(u: str | None) -> str | None:
    if u is None:
        return None
    u = u.strip().lower().replace(" ", "").replace("_", "/").replace("per", "/")
    return u or None


def _split_name_unit(h: str):
    """``'Force (kN)' -> ('force', 'kn')``, ``'velocity_m_s' -> ('velocity', 'm/s')``."""
    m = _BRACKET.match(h)
    if m:
        return " ".join(m.group(1).lower().split()), _norm_unit(m.group(2))
    hs = h.strip()
    low = " ".join(hs.lower().split())
    if "_" in hs:
        name, unit = hs.split("_", 1)
        if name.lower() in {n for s in _NAMES.values() for n in s}:
            return name.lower(), _norm_unit(unit)
    return low, None


def _quantity(name: str):
    for q, names in _NAMES.items():
        if name in names:
            return q
    return None


def _unit_scale(file, quantity, unit, header):
    if unit is None:
        return None
    table = _UNITS[quantity]
    if unit not in table:
        raise MeasurementError(
            file, 1, header, f"unrecognised unit {unit!r} for {quantity}; known units: {', '.join(sorted(table))}"
        )
    return table[unit]


def _resolve_roles(file, header, columns):
    """Map quantities to columns.

    Returns ``{quantity: dict(index, header, scale, offset, sign, unit)}``,
    the list of ignored headers, and the set of quantities stated in ``columns``.
    """
    roles = {}
    mapped_idx = set()
    hdr_index = {}
    for i, h in enumerate(header):
        hdr_index.setdefault(h.strip(), i)
    for key, val in parse_columns(columns).items():
        qname, unit = _split_name_unit(key)
        q = _quantity(qname)
        if q is None:
            raise MeasurementError(
                file,
                None,
                None,
                f"column mapping: unknown role {key!r}; roles are "
                "time[_s|_ms], displacement_{mm|m|in}, force_{N|kN|lbf}, "
                "velocity_{m_s|mm_s}, temperature_{C|K}",
            )
        sign = 1.0
        name = val
        if name[:1] in "+-":
            sign = -1.0 if name[0] == "-" else 1.0
            name = name[1:].strip()
        if name not in hdr_index:
            raise MeasurementError(
                file,
                1,
                name,
                f"column mapping {key}={val}: no column named {name!r}; header has "
                + ", ".join(repr(h) for h in header),
            )
        if q == "time" and sign < 0:
            raise MeasurementError(file, 1, name, "time cannot be negated")
        idx = hdr_index[name]
        if unit is None:  # unit from the header, e.g. 'Pos (mm)'
            _, unit = _split_name_unit(name)
            if unit in _VOLT_UNITS:
                unit = None
            if unit is not None and unit not in _UNITS[q] and q == "time":
                unit = None
        if unit is None and q != "time":
            raise MeasurementError(
                file,
                1,
                name,
                f"column mapping {key}={val}: no unit; state it in the role, e.g. "
                f"{q}_{'mm' if q == 'displacement' else _SI_UNIT[q].replace('/', '_')}"
                f"={val}",
            )
        sc = _unit_scale(file, q, unit, name)
        roles[q] = dict(index=idx, header=name, scale=sc, sign=sign, unit=unit, mapped=True)
        mapped_idx.add(idx)
    stated = set(roles)
    ignored = []
    warnings = []
    for i, h in enumerate(header):
        if i in mapped_idx:
            continue
        name, unit = _split_name_unit(h)
        q = _quantity(name)
        if q is None or unit in _VOLT_UNITS or q in stated:
            ignored.append(h)
            continue
        if unit is None and q in ("velocity", "temperature"):
            ignored.append(h)
            warnings.append(f"column {h!r} ignored: no unit in the header")
            continue
        if unit is None and q != "time":
            raise MeasurementError(
                file,
                1,
                h,
                f"the {q} column has no unit; write it in the header, e.g. "
                f"'{h} ({'mm' if q == 'displacement' else _SI_UNIT[q]})', or map it "
                f"with columns",
            )
        sc = _unit_scale(file, q, unit, h)
        if q in roles:
            raise MeasurementError(
                file,
                1,
                h,
                f"two columns look like {q}: {roles[q]['header']!r} and {h!r}; "
                f"choose one with columns, e.g. '{q}...={h}'",
            )
        roles[q] = dict(index=i, header=h, scale=sc, sign=1.0, unit=unit, mapped=False)
    return roles, ignored, stated, warnings


# --------------------------------------------------------------------------
# Table reading
# --------------------------------------------------------------------------


def read_table(path):
    """Header, cell matrix (str) and the 1-based file line of each data row.

    MAT (v4-v7.3) and ASAM MDF 4 files (``.mat``, ``.mf4``, ``.mdf``) are read
    by :mod:`damperlab.io.binary` into the same table (the row is then the
    sample number), so every rule below applies to them unchanged.
    """
    from .binary import is_binary, read_binary_table

    if is_binary(path):
        if not Path(path).is_file():
            raise MeasurementError(str(path), None, None, "cannot read file: no such file")
        return read_binary_table(path)
    path = Path(path)
    file = str(path)
    try:
        raw = path.read_bytes()
    except OSError as e:
        raise MeasurementError(file, None, None, f"cannot read file: {e}") from None
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError:
        text = raw.decode("latin-1")
    lines = text.splitlines()
    keep = [i for i, ln in enumerate(lines) if ln.strip() and not ln.lstrip().startswith("#")]
    if not keep:
        raise MeasurementError(file, None, None, "file is empty (no header row)")
    hline = lines[keep[0]]
    delim = "," if "," in hline else (";" if ";" in hline else ("\t" if "\t" in hline else ","))
    rows = []
    reader = csv.reader((lines[i] for i in keep), delimiter=delim)
    while True:
        try:
            row = next(reader)
        except StopIteration:
            break
        except csv.Error as exc:
            k = keep[min(len(rows), len(keep) - 1)]
            parts = lines[k].split(delim)
            j = max(range(len(parts)), key=lambda i: len(parts[i]))
            col = rows[0][j].strip() if rows and j < len(rows[0]) else None
            if len(parts[j]) > MAX_FIELD_CHARS:
                raise MeasurementError(
                    file,
                    k + 1,
                    col,
                    f"field of {len(parts[j])} characters (more than {MAX_FIELD_CHARS}); not a measurement value",
                ) from None
            raise MeasurementError(file, k + 1, None, f"not a readable CSV row: {exc}") from None
        for j, c in enumerate(row):
            if len(c) > MAX_FIELD_CHARS:
                col = rows[0][j].strip() if rows and j < len(rows[0]) else None
                raise MeasurementError(
                    file,
                    int(keep[len(rows)]) + 1,
                    col,
                    f"field of {len(c)} characters (more than {MAX_FIELD_CHARS}); not a measurement value",
                )
        rows.append(row)
    header = [h.strip() for h in rows[0]]
    body = rows[1:]
    lineno = np.asarray(keep[1:], dtype=int) + 1
    if not body:
        raise MeasurementError(file, keep[0] + 2, None, "no data rows after the header")
    lens = np.fromiter((len(r) for r in body), dtype=int, count=len(body))
    bad = np.nonzero(lens != len(header))[0]
    if bad.size:
        k = bad[0]
        if lens[k] < len(header):
            raise MeasurementError(
                file,
                int(lineno[k]),
                header[lens[k]],
                f"row has {lens[k]} fields, the header has {len(header)}: missing cell",
            )
        raise MeasurementError(file, int(lineno[k]), None, f"row has {lens[k]} fields, the header has {len(header)}")
    cells = np.array(body, dtype=str)
    return header, cells, lineno


def _ascii_numerals(file, s, lineno, header):
    """Refuse cells with non-ASCII characters: ``float()`` would read Arabic-Indic or full-width digits."""
    if "".join(s.tolist()).isascii():
        return
    for k, c in enumerate(s):  # error path only: locate the cell
        if not c.isascii():
            raise MeasurementError(
                file, int(lineno[k]), header, f"not a number: {str(c)!r} (only ASCII numerals 0-9 are read)"
            )


def _check_finite(file, vals, cells, lineno, header, what="after unit scaling"):
    """Refuse values that became inf or NaN (e.g. 1e306 kN scaled to N)."""
    fin = np.isfinite(vals)
    if not fin.all():
        k = int(np.argmin(fin))
        raise MeasurementError(file, int(lineno[k]), header, f"value {str(cells[k]).strip()!r} is not finite {what}")


def to_float(file, cells, lineno, header):
    s = np.char.strip(cells)
    empty = s == ""
    if empty.any():
        k = int(np.argmax(empty))
        raise MeasurementError(file, int(lineno[k]), header, "empty cell")
    _ascii_numerals(file, s, lineno, header)
    try:
        vals = s.astype(float)
    except ValueError:
        vals = None
        for k, c in enumerate(s):  # error path only: locate the bad cell
            try:
                float(c)
            except ValueError:
                raise MeasurementError(file, int(lineno[k]), header, f"not a number: {str(c)!r}") from None
    fin = np.isfinite(vals)
    if not fin.all():
        k = int(np.argmin(fin))
        what = "NaN" if np.isnan(vals[k]) else "infinite value"
        raise MeasurementError(file, int(lineno[k]), header, f"{what} ({s[k]!r})")
    return vals


def _to_time(file, cells, lineno, header, unit_scale, warnings):
    """Seconds from a numeric or wall-clock text column."""
    s = np.char.strip(cells)
    if unit_scale is not None:
        vals = to_float(file, cells, lineno, header) * unit_scale[0]
        _check_finite(file, vals, cells, lineno, header)
        return vals
    empty = s == ""
    if empty.any():
        k = int(np.argmax(empty))
        raise MeasurementError(file, int(lineno[k]), header, "empty cell")
    _ascii_numerals(file, s, lineno, header)
    try:
        vals = s.astype(float)
        numeric = True
    except ValueError:
        numeric = False
    if numeric:
        if not np.isfinite(vals).all():
            k = int(np.argmin(np.isfinite(vals)))
            raise MeasurementError(file, int(lineno[k]), header, f"NaN ({s[k]!r})")
        warnings.append(f"time column {header!r} has no unit; assumed seconds")
        return vals
    try:
        ts = s.astype("datetime64[ns]")
    except ValueError:
        for k, c in enumerate(s):  # error path only
            try:
                np.datetime64(c, "ns")
            except ValueError:
                raise MeasurementError(
                    file,
                    int(lineno[k]),
                    header,
                    f"not a time: {c!r} (expected seconds or a timestamp such as '2025-11-14 19:25:35.107472')",
                ) from None
        raise
    if np.isnat(ts).any():
        k = int(np.argmax(np.isnat(ts)))
        raise MeasurementError(file, int(lineno[k]), header, f"not a time: {s[k]!r}")
    return (ts - ts[0]).astype("timedelta64[ns]").astype(np.int64) * 1e-9


def _check_time(file, t, lineno, header):
    """Strictly increasing, no duplicates, no gaps (dt > GAP_FACTOR * median dt)."""
    if t.size < 2:
        raise MeasurementError(file, int(lineno[0]), header, "fewer than 2 data rows")
    dt = np.diff(t)
    med = float(np.median(dt))
    if med <= 0:
        raise MeasurementError(file, int(lineno[1]), header, "time does not increase (median step <= 0)")
    bad = (dt <= 0) | (dt > GAP_FACTOR * med)
    if bad.any():
        k = int(np.argmax(bad))
        r, rprev = int(lineno[k + 1]), int(lineno[k])
        if dt[k] == 0:
            reason = f"duplicated time {t[k + 1]:.9g} s (same as row {rprev})"
        elif dt[k] < 0:
            reason = f"time is not monotonic: {t[k + 1]:.9g} s comes after {t[k]:.9g} s (row {rprev})"
        else:
            reason = (
                f"gap in time: step {dt[k]:.6g} s after row {rprev} is more than "
                f"{GAP_FACTOR:g}x the median step {med:.6g} s"
            )
        raise MeasurementError(file, r, header, reason)


def _read_columns(path, columns=None, sample_rate_hz=None, required=("time", "displacement", "force")):
    """Read and validate the recognised columns of a CSV file, in SI."""
    file = str(path)
    header, cells, lineno = read_table(path)
    roles, ignored, stated, warnings = _resolve_roles(file, header, columns)
    need = [q for q in required if not (q == "time" and sample_rate_hz)]
    for q in need:
        if q not in roles:
            hint = " (or pass sample_rate_hz)" if q == "time" else ""
            raise MeasurementError(
                file,
                1,
                None,
                f"missing required {q} column{hint}; header has "
                + ", ".join(repr(h) for h in header)
                + "; name it with a unit (e.g. 'Displacement (mm)') or map it with columns",
            )
    out = dict(header=header, lineno=lineno, ignored=ignored, stated=stated, warnings=warnings, used={})
    if sample_rate_hz:
        if not (np.isfinite(sample_rate_hz) and sample_rate_hz > 0):
            raise ValueError(f"sample_rate_hz must be positive, got {sample_rate_hz!r}")
        out["time"] = np.arange(cells.shape[0]) / float(sample_rate_hz)
        out["used"]["time"] = f"row index / {sample_rate_hz:g} Hz"
        if "time" in roles:
            ignored.append(roles.pop("time")["header"])
    elif "time" in roles:
        r = roles["time"]
        out["time"] = _to_time(file, cells[:, r["index"]], lineno, r["header"], r["scale"], warnings)
        out["used"]["time"] = r["header"]
    if "time" in out:
        _check_time(file, out["time"], lineno, out["used"]["time"] if not sample_rate_hz else None)
    for q, r in roles.items():
        if q == "time":
            continue
        vals = to_float(file, cells[:, r["index"]], lineno, r["header"])
        scale, offset = r["scale"]
        with np.errstate(over="ignore", invalid="ignore"):
            out[q] = r["sign"] * vals * scale + offset
        _check_finite(file, out[q], cells[:, r["index"]], lineno, r["header"])
        out["used"][q] = ("-" if r["sign"] < 0 else "") + r["header"]
    out["own_format"] = tuple(header[:4]) == OWN_HEADER
    return out


def _role_vector(file, q, arr, r, used) -> np.ndarray:
    """One role's variable of a MAT or RPC III file as a float vector in SI units.

    ``arr`` is the file's variable, ``r`` its role entry from :func:`_resolve_roles`
    (header, sign, scale); ``used[q]`` records the header that was used.  A non-numeric or
    2-D variable, or a value that is not finite before or after the unit scaling, is a
    :class:`MeasurementError` naming the element (as the row) and the variable (as the
    column).
    """
    if arr.dtype.kind not in "iuf" or arr.ndim > 1:
        raise MeasurementError(file, None, r["header"], f"must be a numeric vector, got {arr.dtype} {arr.shape}")
    arr = arr.astype(float).ravel()
    fin = np.isfinite(arr)
    if not fin.all():
        raise MeasurementError(
            file, int(np.argmin(fin)) + 1, r["header"], "NaN or infinite value (row = element index)"
        )
    scale = r["scale"] if r["scale"] is not None else (1.0, 0.0)
    used[q] = ("-" if r["sign"] < 0 else "") + r["header"]
    with np.errstate(over="ignore", invalid="ignore"):
        out = r["sign"] * arr * scale[0] + scale[1]
    fin = np.isfinite(out)
    if not fin.all():
        raise MeasurementError(
            file,
            int(np.argmin(fin)) + 1,
            r["header"],
            f"value {arr[np.argmin(fin)]!r} is not finite after unit scaling (row = element index)",
        )
    return out


def _read_rpc_displacement(path, columns=None):
    """Time (s) and displacement (m) from an RPC III drive file; see :func:`read_displacement`.

    The channels' headers are ``DESC.CHAN_i (UNITS.CHAN_i)`` and follow the column rules
    (a displacement channel by name, or ``columns``); a file of one channel is that
    channel's displacement.  Time is ``k DELTA_T``.
    """
    from .rpc3 import read_rsp

    file = str(path)
    d = read_rsp(path)
    headers = [f"{n} ({u})" if u.strip() else n for n, u in zip(d["names"], d["units"])]
    cols = parse_columns(columns)
    if not cols and len(headers) == 1:
        cols = {"displacement": headers[0]}
    roles, _, _, _ = _resolve_roles(file, headers, cols)
    if "displacement" not in roles:
        raise MeasurementError(
            file,
            None,
            None,
            f"no displacement channel; channels are {', '.join(headers)}; name one with columns "
            f"(e.g. 'displacement={headers[0]}')",
        )
    used: dict = {}
    r = roles["displacement"]
    x = _role_vector(file, "displacement", d["data"][:, r["index"]], r, used)
    t = np.arange(x.size) * d["dt"]
    used["time"] = f"row index x DELTA_T {d['dt']:g} s"
    return t, x, used


def _read_mat_displacement(path, columns=None, sample_rate_hz=None):
    """Time (s) and displacement (m) from a MAT file; see :func:`read_displacement`."""
    from scipy.io import loadmat

    file = str(path)
    try:
        data = loadmat(str(path), squeeze_me=True)
    except Exception as e:  # scipy raises several types for bad files
        raise MeasurementError(file, None, None, f"cannot read MAT file: {e}") from None
    names = [k for k in data if not k.startswith("__")]
    roles, _, _, _ = _resolve_roles(file, names, columns)
    for q in ("time", "displacement"):
        if q == "time" and sample_rate_hz:
            continue
        if q not in roles:
            raise MeasurementError(
                file,
                None,
                None,
                f"no {q} variable; variables are {', '.join(names)}; name them e.g. "
                "'time_s' and 'displacement_mm' or map them with columns",
            )
    used: dict = {}

    def vec(q):
        return _role_vector(file, q, np.asarray(data[roles[q]["header"]]), roles[q], used)

    x = vec("displacement")
    if sample_rate_hz:
        t = np.arange(x.size) / float(sample_rate_hz)
        used["time"] = f"row index / {sample_rate_hz:g} Hz"
    else:
        t = vec("time")
        if t.size != x.size:
            raise MeasurementError(
                file, None, roles["time"]["header"], f"has {t.size} elements, displacement has {x.size}"
            )
    _check_time(file, t, np.arange(t.size) + 1, used["time"])
    return t, x, used


# --------------------------------------------------------------------------
# Start-up trimming and the sign rule
# --------------------------------------------------------------------------


def whole_cycles(x, hysteresis=0.2):
    """Indices of the upward mid-stroke crossings that bound whole cycles.

    The mid level is ``(max x + min x) / 2``.  A crossing counts only when the
    signal goes from below ``mid - h`` to above ``mid + h`` (``h`` = hysteresis
    x half the stroke), so noise near mid-stroke makes no false cycles.  Each
    crossing is the last sample at or below mid before that rise.

    Returns
    -------
    ndarray of int
        Crossing sample indices (``len - 1`` whole cycles lie between them).
    """
    x = np.asarray(x, dtype=float)
    hi_, lo_ = x.max(), x.min()
    mid, half = 0.5 * (hi_ + lo_), 0.5 * (hi_ - lo_)
    if half <= 0:
        return np.zeros(0, dtype=int)
    state = np.where(x > mid + hysteresis * half, 1, np.where(x < mid - hysteresis * half, -1, 0))
    idx = np.where(state != 0, np.arange(x.size), 0)
    np.maximum.accumulate(idx, out=idx)
    filled = state[idx]
    flips = np.nonzero((filled[:-1] == -1) & (filled[1:] == 1))[0] + 1
    cross = np.nonzero((x[:-1] <= mid) & (x[1:] > mid))[0]
    if flips.size == 0 or cross.size == 0:
        return np.zeros(0, dtype=int)
    k = np.searchsorted(cross, flips, side="right") - 1
    return cross[k[k >= 0]]


def cycle_bounds(x):
    """Sample indices bounding the whole cycles of ``x``.

    :func:`whole_cycles` finds the interior upward
    mid-stroke crossings; a record that the reader trimmed to whole cycles
    starts and ends *on* a crossing, which that function cannot see (it needs
    a sample on each side).  The first and last sample are added as bounds
    when they lie one period (+-10 %) from the nearest interior crossing and
    the motion crosses mid-stroke upward there (first sample at or below mid,
    the next above; last sample at or below mid and within 1.5 steps of it,
    rising).
    """
    x = np.asarray(x, float)
    cyc = [int(c) for c in whole_cycles(x)]
    if not cyc:
        return np.zeros(0, dtype=int)
    mid = 0.5 * (x.max() + x.min())
    period = float(np.median(np.diff(cyc))) if len(cyc) > 1 else None
    if period is None:  # one interior crossing: use the distance to the nearer end
        period = float(min(cyc[0], len(x) - 1 - cyc[0])) or 1.0
    if cyc[0] > 0 and abs(cyc[0] - period) <= 0.1 * period and x[0] <= mid < x[1]:
        cyc.insert(0, 0)
    n1 = len(x) - 1
    step = x[-1] - x[-2]
    if cyc[-1] < n1 and abs(n1 - cyc[-1] - period) <= 0.1 * period and step > 0 and 0 <= mid - x[-1] <= 1.5 * step:
        cyc.append(n1)
    return np.asarray(cyc, dtype=int)


#: A flat run at a force extreme must hold at least this many samples to count as clipped.
CLIP_MIN_RUN = 3
#: ... and recur in at least this fraction of the whole cycles.
CLIP_MIN_CYCLE_FRACTION = 0.5
#: Samples within this many noise standard deviations of the extreme are "at" it.
CLIP_NOISE_FACTOR = 0.5
#: ... but never closer than this fraction of the force range.
CLIP_MIN_REL_TOL = 1e-4


def per_cycle(y, bounds, stat):
    """``stat`` (``np.max``, ``np.min``, ``np.mean``, ...) of ``y`` over each whole cycle:
    ``[stat(y[b_k:b_(k+1)]) for k]`` with ``bounds`` from :func:`cycle_bounds`."""
    y = np.asarray(y, float)
    return np.array([stat(y[a:b]) for a, b in zip(bounds[:-1], bounds[1:])])


def noise_sd(F):
    r"""Sample noise of a smooth signal, from its second difference.

    For white noise of standard deviation :math:`\sigma` on a signal that is
    smooth at the sample scale, :math:`\mathrm{Var}(F_{i+1} - 2F_i + F_{i-1}) =
    6\sigma^2`, so :math:`\hat\sigma = \mathrm{sd}(\Delta^2 F)/\sqrt 6`.
    """
    F = np.asarray(F, float)
    return float(np.std(np.diff(F, 2)) / math.sqrt(6.0)) if F.size > 3 else 0.0


def _runs(mask):
    """``(start, stop)`` index pairs of the runs of True in ``mask``."""
    d = np.diff(np.concatenate(([0], mask.astype(np.int8), [0])))
    return np.nonzero(d == 1)[0], np.nonzero(d == -1)[0]


def clipped_samples(F, cyc=None):
    r"""Samples where the force channel sits on a saturation level.

    A saturated load cell or amplifier holds its output at one level: the
    record goes flat at its maximum (or minimum) on every stroke that would
    exceed it, while the other extreme keeps moving.  Rule, for each extreme
    :math:`F_e` (max and min of the column):

    1. samples "at" the extreme are those with
       :math:`|F - F_e| \le \max(0.5\,\hat\sigma, 10^{-4}\,\mathrm{ptp}\,F)`, with
       :math:`\hat\sigma` the noise of :func:`noise_sd`;
    2. they form flat runs of at least :data:`CLIP_MIN_RUN` (3) consecutive
       samples;
    3. such runs occur in at least :data:`CLIP_MIN_CYCLE_FRACTION` (half) of the
       whole cycles ``cyc`` (cycle bounds; without them, at least 2 runs).

    A real peak, rounded and noisy, puts only a sample or two within half a
    noise deviation of the record's single highest sample, and only in the
    cycle that holds it.

    Parameters
    ----------
    F : array_like
        Force, N.
    cyc : array_like of int, optional
        Cycle bounds (:func:`cycle_bounds`).

    Returns
    -------
    dict
        ``mask`` (bool per sample), ``levels`` (list of ``side``, ``level_N``,
        ``cycles``, ``index``), ``n_cycles``, ``noise_N``, ``tolerance_N``.
    """
    F = np.asarray(F, float)
    mask = np.zeros(F.shape, dtype=bool)
    out = dict(mask=mask, levels=[], n_cycles=0, noise_N=0.0, tolerance_N=0.0)
    if F.size < 2 * CLIP_MIN_RUN or np.ptp(F) == 0:
        return out
    sd = noise_sd(F)
    tol = max(CLIP_NOISE_FACTOR * sd, CLIP_MIN_REL_TOL * float(np.ptp(F)))
    cyc = np.asarray(cyc if cyc is not None else [], dtype=int)
    n_cyc = max(int(cyc.size) - 1, 0)
    out.update(n_cycles=n_cyc, noise_N=sd, tolerance_N=tol)
    for side, ext in (("maximum", F.max()), ("minimum", F.min())):
        s0, s1 = _runs(np.abs(F - ext) <= tol)
        long_ = (s1 - s0) >= CLIP_MIN_RUN
        s0, s1 = s0[long_], s1[long_]
        if n_cyc:
            which = np.unique(np.searchsorted(cyc, s0, side="right") - 1)
            hits = int(np.count_nonzero((which >= 0) & (which < n_cyc)))
            flagged = hits >= max(2, math.ceil(CLIP_MIN_CYCLE_FRACTION * n_cyc))
        else:
            hits = int(s0.size)
            flagged = hits >= 2
        if flagged:
            idx = np.concatenate([np.arange(a, b) for a, b in zip(s0, s1)])
            mask[idx] = True
            out["levels"].append(dict(side=side, level_N=float(ext), cycles=hits, index=idx))
    return out


def _row_ranges(rows, limit=8):
    """``'12-14, 40-43, ...'`` for sorted row numbers."""
    rows = np.asarray(rows, int)
    if rows.size == 0:
        return ""
    br = np.nonzero(np.diff(rows) != 1)[0]
    st, en = np.concatenate(([0], br + 1)), np.concatenate((br, [rows.size - 1]))
    parts = [f"{rows[a]}-{rows[b]}" if b > a else f"{rows[a]}" for a, b in zip(st, en)]
    more = f", ... ({len(parts) - limit} more)" if len(parts) > limit else ""
    return ", ".join(parts[:limit]) + more


def _loop_area(x, F):
    from ..metrics import loop_area

    return loop_area(x, F)


# --------------------------------------------------------------------------
# Public reader / writer
# --------------------------------------------------------------------------


def read_measurement(path, columns=None, sample_rate_hz=None, trim_s=None, cutoff_hz=DEFAULT_CUTOFF_HZ) -> Measurement:
    r"""Read a measured force-displacement run into damperlab's conventions.

    Rules, in the order they are applied (details in ``docs/signals.md``):

    1. **Columns.**  A header row; names and units are recognised
       case-insensitively as ``name (unit)``, ``name [unit]`` or ``name_unit``:
       time (``time``, ``t``, ``timestamp``: ``s``, ``ms``, ``us``, or
       wall-clock text such as ``2025-11-14 19:25:35.107472``), displacement
       (``displacement``, ``position``, ``pos``, ``x``, ``stroke``: ``m``,
       ``mm``, ``cm``, ``um``, ``in``), force (``force``, ``load``: ``N``,
       ``kN``, ``daN``, ``lbf``), temperature (``C``, ``degC``, ``K``).
       Voltage columns (``Force (V)``) and unknown names are ignored.  An
       unknown unit of a known quantity is an error.  ``columns`` maps roles
       explicitly (:func:`parse_columns`).  With ``sample_rate_hz`` the time is
       ``row index / sample_rate_hz`` and any time column is ignored.
    2. **Validation** (:class:`~damperlab.errors.MeasurementError` with row and
       column): empty, NaN, infinite or non-numeric cells in a used column;
       duplicated or decreasing time; a step over ``5 x`` the median step.
    3. **Velocity** ``v`` and acceleration ``a`` from the zero-phase
       Savitzky-Golay derivative (:func:`damperlab.signals.savgol_derivatives`,
       cut-off ``cutoff_hz``), over the whole record before trimming.  Files in
       damperlab's own format (:func:`write_run_csv`) keep their stored velocity.
    4. **Trimming.**  ``trim_s=None`` keeps the whole cycles between the first
       and the last upward mid-stroke crossing of the displacement
       (:func:`whole_cycles`), which drops the start-up transient and the
       stop at the end; if there is less than one whole cycle nothing is
       dropped.  Damperlab's own files are not trimmed.  ``trim_s=T`` drops the
       first ``T`` seconds instead, ``trim_s=(T0, T1)`` keeps
       ``T0 <= t - t_first < T1``, ``trim_s=0`` keeps everything.
    5. **Sign rule.**  A passive damper dissipates: :math:`\oint F\,dx > 0`
       with F positive in tension and x positive in extension.  The loop
       integral (trapezoid, :func:`damperlab.metrics.loop_area`) of the trimmed
       run is computed; when it is negative the force is negated and a warning
       says so.  Not applied when ``columns`` maps the force (its sign is then
       stated, and a stated sign whose loop generates energy is an error naming
       the file and the column), nor to damperlab's own files.
    6. **Saturation.**  Flat runs at an extreme of the force column that recur
       cycle after cycle (:func:`clipped_samples`) are marked invalid
       (``valid``, ``meta['clipped']``) with a warning naming the rows and the
       level; fits, FVC builders and metrics skip them.

    Parameters
    ----------
    path : str or Path
        CSV file.
    columns : dict or str, optional
        Role -> header mapping, e.g. ``{"time": "Timestamp",
        "displacement_mm": "Pos", "force_N": "-Load"}`` or the string
        ``"time=Timestamp,displacement_mm=Pos,force_N=-Load"``.
    sample_rate_hz : float, optional
        Derive time from the row index.
    trim_s : None, float or (float, float), optional
        Start-up trimming; see rule 4.
    cutoff_hz : float, optional
        Velocity filter cut-off, Hz (default 30).

    Returns
    -------
    Measurement

    Raises
    ------
    damperlab.errors.MeasurementError
    """
    file = str(path)
    tab = _read_columns(path, columns, sample_rate_hz, required=("time", "displacement", "force"))
    warnings = list(tab["warnings"])
    t, x, F = tab["time"], tab["displacement"], tab["force"]
    temp = tab.get("temperature")
    if temp is not None:
        cold = np.flatnonzero(~(temp > 0.0))
        if cold.size:  # impossible whatever the model: the unit is wrong, or a sensor's error code
            k = int(cold[0])
            raise MeasurementError(
                file,
                int(tab["lineno"][k]),
                tab["used"]["temperature"],
                f"temperature {temp[k] - 273.15:.6g} degC is at or below absolute zero; check the column's unit",
            )
    own = tab["own_format"]
    try:
        v, a, finfo = savgol_derivatives(t, x, cutoff_hz)
    except ValueError as e:
        raise MeasurementError(file, None, tab["used"]["displacement"], str(e)) from None
    stored_v = own and "velocity" in tab  # a damperlab run file: x and v are the model's own pair
    # the displacement the filtered velocity belongs to (the model's drive)
    x_drive = x if stored_v else savgol_position(t, x, finfo)
    if stored_v:
        v = tab["velocity"]
        finfo = dict(finfo, velocity="stored column velocity_m_s")
    elif "velocity" in tab:
        tab["ignored"].append(tab["used"].pop("velocity"))
        warnings.append(
            "velocity column ignored: velocity is derived from displacement"
            f" by the zero-phase filter ({finfo['cutoff_hz']:.3g} Hz)"
        )

    # ---- trimming
    n = t.size
    lineno = tab["lineno"]
    if trim_s is None:
        if own:
            sl, rule = slice(0, n), "none (damperlab run file: recorded cycles)"
        else:
            c = whole_cycles(x)
            if c.size >= 2:
                sl = slice(int(c[0]), int(c[-1]) + 1)
                rule = f"whole cycles between upward mid-stroke crossings ({c.size - 1} cycles)"
            else:
                sl, rule = slice(0, n), "none (less than one whole cycle)"
    else:
        if np.isscalar(trim_s):
            t0, t1 = float(trim_s), math.inf
        else:
            t0, t1 = (float(v_) for v_ in trim_s)
        rel = t - t[0]
        keep = np.nonzero((rel >= t0) & (rel < t1))[0]
        if keep.size < 2:
            raise MeasurementError(file, None, None, f"trim_s={trim_s!r} leaves fewer than 2 rows")
        sl = slice(int(keep[0]), int(keep[-1]) + 1)
        rule = f"trim_s={trim_s!r}"
    if sl.start > 0 or sl.stop < n:
        warnings.append(
            f"trimmed to rows {int(lineno[sl.start])}-{int(lineno[sl.stop - 1])}"
            f" (t = {t[sl.start]:.4g}-{t[sl.stop - 1]:.4g} s): {rule}"
        )
    t, x, v, a, F, x_drive = t[sl], x[sl], v[sl], a[sl], F[sl], x_drive[sl]
    if temp is not None:
        temp = temp[sl]

    # ---- sign rule
    loop = float(_loop_area(x, F))
    scale = float(np.ptp(F) * np.ptp(x)) or 1.0
    flipped = False
    stated = "force" in tab["stated"]
    if own:
        pass
    elif stated:
        if loop < -1e-3 * scale:
            col = tab["used"]["force"]
            raise MeasurementError(
                file,
                None,
                col.lstrip("-"),
                f"the force sign stated in columns ({col!r}) makes the loop generate energy: "
                f"loop integral of F dx = {loop:.4g} J < 0 (F + in tension, x + in extension), "
                f"but a passive damper dissipates; state the other sign, e.g. "
                f"'force_N={'' if col.startswith('-') else '-'}{col.lstrip('-')}'",
            )
    elif abs(loop) < 1e-3 * scale:
        warnings.append(
            f"loop integral of F dx ({loop:.3g} J) is too small to check the force sign; force kept as read"
        )
    elif loop < 0:
        F = -F
        flipped = True
        loop = -loop
        warnings.append(
            f"force sign flipped to damperlab's convention (F > 0 in tension/rebound, "
            f"x > 0 in extension): the loop integral of F dx was {-loop:.4g} J < 0, but a "
            f"passive damper dissipates; state the signs with columns (e.g. "
            f"'force_N=-{tab['used']['force']}') to silence this"
        )
    # ---- load-cell saturation
    clip = clipped_samples(F, cycle_bounds(x))
    valid = ~clip["mask"]
    for lv in clip["levels"]:
        rows = lineno[sl][lv["index"]]
        warnings.append(
            f"force column {tab['used']['force']!r} looks saturated at {lv['level_N']:.4g} N "
            f"(flat at the {lv['side']} in {lv['cycles']} of {clip['n_cycles']} cycles): rows "
            f"{_row_ranges(rows)} excluded from fits, FVC builders and metrics"
        )
    meta = dict(
        columns=tab["used"],
        ignored_columns=tab["ignored"],
        sample_rate_hz=float(1.0 / np.median(np.diff(t))),
        filter=finfo,
        trim=dict(
            rule=rule,
            first_row=int(lineno[sl.start]),
            last_row=int(lineno[sl.stop - 1]),
            start_s=float(t[0]),
            end_s=float(t[-1]),
        ),
        force_sign_flipped=flipped,
        force_sign_stated=stated,
        loop_area_J=loop,
        own_format=own,
        x_mid_m=float(0.5 * (x.max() + x.min())),
        clipped=dict(
            rows=[int(r) for r in lineno[sl][clip["mask"]]],
            levels=[{k: lv[k] for k in ("side", "level_N", "cycles")} for lv in clip["levels"]],
            noise_N=clip["noise_N"],
            tolerance_N=clip["tolerance_N"],
        ),
    )
    return Measurement(t, x, v, a, F, temp, file, warnings, meta, valid, x_drive, np.asarray(lineno[sl], dtype=int))


def write_run_csv(path, t, x, v, F, extra=None):
    """Write a run in damperlab's own CSV format.

    Header ``time_s,displacement_mm,velocity_m_s,force_N`` followed by the
    ``extra`` columns in their given order; one row per sample, ``%.15g``.
    Inputs are SI (x in m, written in mm).  :func:`read_measurement` reads it
    back unchanged (no trimming, no sign rule, stored velocity).

    Parameters
    ----------
    path : str or Path
    t, x, v, F : array_like
        Time (s), displacement (m), velocity (m/s), force (N), equal length.
    extra : dict, optional
        ``{column_name: array}``; names should carry their unit
        (``p_R_Pa``, ``lift_piston_rebound_mm``).  Booleans are written as 0/1.

    Returns
    -------
    Path
    """
    cols = [np.asarray(t, float), np.asarray(x, float) * 1e3, np.asarray(v, float), np.asarray(F, float)]
    names = list(OWN_HEADER)
    for k, val in (extra or {}).items():
        k = str(k)
        if not k or any(c in k for c in ',\n\r"') or k in names:
            raise ValueError(f"bad or duplicate extra column name {k!r}")
        names.append(k)
        cols.append(np.asarray(val, dtype=float))
    n = cols[0].shape
    for nm, c in zip(names, cols):
        if c.shape != n:
            raise ValueError(f"column {nm!r} has shape {c.shape}, time has {n}")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    np.savetxt(path, np.column_stack(cols), delimiter=",", header=",".join(names), comments="", fmt="%.15g")
    return path


def read_displacement(path, columns=None, cutoff_hz=DEFAULT_CUTOFF_HZ, sample_rate_hz=None, name=None) -> Signal:
    """Read a displacement record from CSV, MAT or RPC III and differentiate it.

    CSV files follow the column rules of :func:`read_measurement`
    (header names with units, e.g. ``time_s``, ``Displacement (mm)``, or the
    ``columns`` mapping); only time and displacement are required.

    MAT files (``scipy.io.loadmat``, v4-v7.2) must hold 1-D (or ``N x 1``)
    variables.  They are recognised by name with a unit suffix, using the same
    roles as CSV: ``time_s`` / ``t`` / ``time`` (s), ``displacement_mm``,
    ``displacement_m``, ``x_mm``, ``x_m``; or named by ``columns``, e.g.
    ``{"time_s": "tt", "displacement_mm": "-zr"}``.  Without a time variable,
    ``sample_rate_hz`` gives ``t = k / fs``.

    RPC III drive files (``.rsp``, ``.rpc``, ``.drv``, ``.tim``; :mod:`damperlab.io.rpc3`)
    name their channels ``DESC.CHAN_i`` with the unit ``UNITS.CHAN_i`` and follow the same
    rules; a one-channel file is read as the displacement, and time is ``k DELTA_T``.

    Parameters
    ----------
    path : str or Path
    columns : dict or str, optional
        Role -> column/variable name (see :func:`parse_columns`).
    cutoff_hz : float
        Velocity filter cut-off, Hz (see :func:`damperlab.signals.savgol_derivatives`).
    sample_rate_hz : float, optional
        Derive time from the row index instead of a time column.
    name : str, optional
        Defaults to the file stem.

    Returns
    -------
    Signal
        ``meta`` holds ``file``, ``columns`` and ``filter``.

    Raises
    ------
    damperlab.errors.MeasurementError
        With the file, row and column of the problem.
    """
    from .rpc3 import SUFFIXES

    path = Path(path)
    if path.suffix.lower() == ".mat":
        t, x, used = _read_mat_displacement(path, columns, sample_rate_hz)
    elif path.suffix.lower() in SUFFIXES:
        t, x, used = _read_rpc_displacement(path, columns)
    else:
        tab = _read_columns(path, columns, sample_rate_hz, required=("time", "displacement"))
        t, x, used = tab["time"], tab["displacement"], tab["used"]
    sig = from_displacement(t, x, cutoff_hz=cutoff_hz, name=name or path.stem)
    sig.meta.update(file=str(path), columns=used)
    return sig
