# SPDX-License-Identifier: Apache-2.0
"""Measured runs in the binary formats dyno software writes, as a table of named columns.

Each reader returns what :func:`damperlab.io.measured.read_table` returns for
a CSV file: a header (one name per column), the cells as text (``str`` of each
float64, which round-trips exactly) and a 1-based row number per sample, so
that the column rules, unit rules, validation and errors of CSV files apply
unchanged.  In errors the *row* of a binary file is the sample index, from 1.

* MAT v4-v7.2 (:func:`scipy.io.loadmat`) and MAT v7.3 (HDF5, :mod:`h5py`):
  every numeric 1-D variable (or ``N x 1`` / ``1 x N``) is a column named by
  the variable, e.g. ``time_s``, ``displacement_mm``, ``force_N``.
* ASAM MDF 4 (``.mf4``, ``.mdf``; :mod:`asammdf`): every channel of the data
  group with the most channels is a column named ``name (unit)`` from the
  channel's name and unit, and the group's master channel is ``time (s)``.

All variables that are columns must have the same length.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import MeasurementError

MAT_SUFFIXES = (".mat",)
MDF_SUFFIXES = (".mf4", ".mdf", ".mdf4")
SUFFIXES = MAT_SUFFIXES + MDF_SUFFIXES


def is_binary(path) -> bool:
    """Whether *path* names a format of this module (by its suffix)."""
    return Path(path).suffix.lower() in SUFFIXES


def _is_hdf5(path: Path) -> bool:
    """MAT v7.3 files are HDF5: a 512-byte user block, then the HDF5 signature."""
    try:
        with open(path, "rb") as f:
            head = f.read(520)
    except OSError:
        return False
    return head[512:520] == b"\x89HDF\r\n\x1a\n" or head[:8] == b"\x89HDF\r\n\x1a\n"


def _vector(file, name, arr):
    """A numeric column from a variable, or None when it is not one (skipped)."""
    arr = np.asarray(arr)
    if arr.dtype.kind not in "iuf" or arr.size < 2:
        return None
    if arr.ndim > 1:
        if sum(n > 1 for n in arr.shape) > 1:
            return None
        arr = arr.ravel()
    return arr.astype(float)


def _table(file, columns: dict):
    """Header, text cells and sample numbers from ``{name: float vector}``."""
    if not columns:
        raise MeasurementError(file, None, None, "no numeric vector variables or channels in the file")
    names = list(columns)
    n = len(columns[names[0]])
    for k in names[1:]:
        if len(columns[k]) != n:
            raise MeasurementError(
                file,
                None,
                k,
                f"has {len(columns[k])} samples, {names[0]!r} has {n}; all columns of a run must have the same length",
            )
    cells = np.column_stack([columns[k].astype(str) for k in names])
    return names, cells, np.arange(1, n + 1)


def read_mat(path):
    """A MAT file (v4-v7.2 by scipy, v7.3 by h5py) as ``(header, cells, rows)``."""
    path = Path(path)
    file = str(path)
    cols = {}
    if _is_hdf5(path):
        try:
            import h5py
        except ImportError:  # pragma: no cover - h5py is a dependency
            raise MeasurementError(file, None, None, "MAT v7.3 (HDF5) file: install h5py to read it") from None
        try:
            with h5py.File(path, "r") as h:
                for name, ds in h.items():
                    if name.startswith("#") or not isinstance(ds, h5py.Dataset):
                        continue
                    v = _vector(file, name, ds[()])
                    if v is not None:
                        cols[name] = v
        except OSError as e:
            raise MeasurementError(file, None, None, f"cannot read MAT v7.3 (HDF5) file: {e}") from None
    else:
        from scipy.io import loadmat

        try:
            data = loadmat(str(path), squeeze_me=True)
        except Exception as e:  # scipy raises several types for bad files
            raise MeasurementError(file, None, None, f"cannot read MAT file: {e}") from None
        for name, arr in data.items():
            if name.startswith("__"):
                continue
            v = _vector(file, name, arr)
            if v is not None:
                cols[name] = v
    return _table(file, cols)


def read_mdf(path):
    """An ASAM MDF 4 file as ``(header, cells, rows)``."""
    path = Path(path)
    file = str(path)
    try:
        from asammdf import MDF
    except ImportError:  # pragma: no cover - asammdf is a dependency
        raise MeasurementError(file, None, None, "MDF file: install asammdf to read it") from None
    try:
        mdf = MDF(str(path))
    except Exception as e:  # asammdf raises several types for bad files
        raise MeasurementError(file, None, None, f"cannot read MDF file: {e}") from None
    try:
        groups = {}
        for sig in mdf.iter_channels(skip_master=True):
            groups.setdefault(sig.group_index, []).append(sig)
        if not groups:
            raise MeasurementError(file, None, None, "no channels in the MDF file")
        sigs = max(groups.values(), key=len)
        cols = {"time (s)": np.asarray(sigs[0].timestamps, float)}
        for s in sigs:
            unit = (s.unit or "").strip()
            name = s.name.strip()
            header = f"{name} ({unit})" if unit and not name.endswith(f"({unit})") else name
            v = _vector(file, header, s.samples)
            if v is not None:
                cols[header] = v
    finally:
        mdf.close()
    return _table(file, cols)


def read_binary_table(path):
    """``(header, cells, rows)`` of a MAT or MDF file (see the module's docstring)."""
    suffix = Path(path).suffix.lower()
    if suffix in MAT_SUFFIXES:
        return read_mat(path)
    if suffix in MDF_SUFFIXES:
        return read_mdf(path)
    raise ValueError(f"{path}: not a binary measurement format ({', '.join(SUFFIXES)})")
