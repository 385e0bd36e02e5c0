# SPDX-License-Identifier: Apache-2.0
"""MTS RPC III time-history files (``.rsp``, ``.rpc``, ``.drv``, ``.tim``).

:func:`read_rsp` is a small reader of the ``SHORT_INTEGER`` and ``FLOATING_POINT``
time-history formats.  PyPI's ``rpc3-file`` (BSD-2, 1.0.0rc6) reads the same files
but is a release candidate that pulls in ``tqdm``; the tests cross-check this reader
against it.  :func:`write_rsp` writes the same format (the tests make drive files with
it).  Users: the rig's four-post drive files (:func:`damperlab.vehicle.road.from_rsp`)
and the dyno's displacement drive files (:func:`damperlab.io.measured.read_displacement`).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..errors import MeasurementError

__all__ = ["SUFFIXES", "read_rsp", "write_rsp"]

#: File name endings read as RPC III time histories.
SUFFIXES = (".rsp", ".rpc", ".drv", ".tim")

# ---------------------------------------------------------------------------- RPC III


def _rpc_key(key, value):
    return key.encode("latin-1").ljust(32, b"\0")[:32] + str(value).encode("latin-1").ljust(96, b"\0")[:96]


def write_rsp(path, channels, dt, names=None, units="mm", pts_per_group=1024, float_data=False):
    """Write an RPC III time-history file (used by the tests to make a drive file).

    Parameters
    ----------
    path : str or Path
    channels : array_like, shape (n, nch)
    dt : float
        Sample interval, s.
    names : list of str, optional
        ``DESC.CHAN_i`` (default ``chan1``, ``chan2``, ...).
    units : str or list of str
    pts_per_group : int
        Points per frame and per group.
    float_data : bool
        ``FLOATING_POINT`` instead of scaled ``SHORT_INTEGER``.
    """
    data = np.atleast_2d(np.asarray(channels, float))
    n, nch = data.shape
    names = names or [f"chan{i + 1}" for i in range(nch)]
    units = [units] * nch if isinstance(units, str) else list(units)
    frames = int(math.ceil(n / pts_per_group))
    params = [
        ("FORMAT", "BINARY"),
        ("NUM_HEADER_BLOCKS", 0),
        ("NUM_PARAMS", 0),
        ("FILE_TYPE", "TIME_HISTORY"),
        ("TIME_TYPE", "DRIVE"),
        ("DATA_TYPE", "FLOATING_POINT" if float_data else "SHORT_INTEGER"),
        ("DELTA_T", repr(float(dt))),
        ("CHANNELS", nch),
        ("PTS_PER_FRAME", pts_per_group),
        ("PTS_PER_GROUP", pts_per_group),
        ("FRAMES", frames),
        ("SAMPLES", n),
        ("HALF_FRAMES", 0),
        ("INT_FULL_SCALE", 32768),
        ("BYPASS_FILTER", 0),
        ("REPEATS", 1),
    ]
    scales = []
    for i in range(nch):
        pk = float(np.max(np.abs(data[:, i]))) or 1.0
        sc = 1.0 if float_data else pk / 32752.0
        scales.append(sc)
        params += [
            (f"DESC.CHAN_{i + 1}", names[i]),
            (f"UNITS.CHAN_{i + 1}", units[i]),
            (f"SCALE.CHAN_{i + 1}", repr(sc)),
            (f"LOWER_LIMIT.CHAN_{i + 1}", -pk),
            (f"UPPER_LIMIT.CHAN_{i + 1}", pk),
            (f"MAP.CHAN_{i + 1}", i + 1),
        ]
    nparam = len(params)
    nblocks = (nparam + 3) // 4
    params[1] = ("NUM_HEADER_BLOCKS", nblocks)
    params[2] = ("NUM_PARAMS", nparam)
    out = bytearray()
    for k, v in params:
        out += _rpc_key(k, v)
    out += b"\0" * (nblocks * 512 - len(out))
    padded = np.vstack([data, np.repeat(data[-1:], frames * pts_per_group - n, axis=0)])
    for g in range(frames):
        blk = padded[g * pts_per_group : (g + 1) * pts_per_group]
        for i in range(nch):
            col = blk[:, i]
            if float_data:
                out += col.astype("<f4").tobytes()
            else:
                out += np.clip(np.round(col / scales[i]), -32768, 32767).astype("<i2").tobytes()
    Path(path).write_bytes(bytes(out))
    return Path(path)


def read_rsp(path):
    """Read an MTS RPC III time-history file (``.rsp``, ``.rpc``, ``.drv``, ``.tim``).

    The header is 128-byte records (32-byte key, 96-byte value) in 512-byte blocks;
    ``FORMAT`` (``BINARY``/``BINARY_IEEE_LITTLE_END`` or ``BINARY_IEEE_BIG_END``),
    ``NUM_HEADER_BLOCKS`` and ``NUM_PARAMS`` come first.  Data are groups of
    ``PTS_PER_GROUP`` points per channel, channel after channel, ``SHORT_INTEGER``
    (times ``SCALE.CHAN_i``) or ``FLOATING_POINT``.

    Returns
    -------
    dict
        ``dt`` (s), ``names``, ``units``, ``data`` (n, nch) in file units, ``header``.

    Raises
    ------
    MeasurementError
        Not an RPC III file, missing keys, truncated data.
    """
    path = Path(path)
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise MeasurementError(str(path), None, None, f"cannot read RPC III file: {exc.strerror}") from None

    def rec(i):
        b = raw[i * 128 : (i + 1) * 128]
        return (b[:32].decode("latin-1").strip("\0 "), b[32:].decode("latin-1").strip("\0 "))

    if len(raw) < 512 or rec(0)[0] != "FORMAT" or rec(1)[0] != "NUM_HEADER_BLOCKS" or rec(2)[0] != "NUM_PARAMS":
        raise MeasurementError(
            str(path), None, None, "not an RPC III file (header must start with FORMAT, NUM_HEADER_BLOCKS, NUM_PARAMS)"
        )
    try:
        nblocks, nparam = int(rec(1)[1]), int(rec(2)[1])
    except ValueError:
        raise MeasurementError(str(path), None, None, "NUM_HEADER_BLOCKS / NUM_PARAMS are not integers") from None
    if nparam > nblocks * 4 or nblocks * 512 > len(raw):
        raise MeasurementError(
            str(path), None, None, f"{nparam} parameters do not fit {nblocks} header blocks of a {len(raw)}-byte file"
        )
    h = dict(rec(i) for i in range(nparam))
    fmt = h["FORMAT"].upper()
    endian = ">" if "BIG" in fmt else "<"
    if fmt not in ("BINARY", "BINARY_IEEE_LITTLE_END", "BINARY_IEEE_BIG_END"):
        raise MeasurementError(str(path), None, "FORMAT", f"unsupported RPC III format {fmt!r}")
    if h.get("FILE_TYPE", "TIME_HISTORY").upper() != "TIME_HISTORY":
        raise MeasurementError(str(path), None, "FILE_TYPE", f"{h['FILE_TYPE']!r}: only TIME_HISTORY is supported")
    try:
        dt = float(h["DELTA_T"])
        nch = int(h["CHANNELS"])
        ppf = int(h["PTS_PER_FRAME"])
        ppg = int(h["PTS_PER_GROUP"])
        frames = int(h["FRAMES"])
    except (KeyError, ValueError) as exc:
        raise MeasurementError(str(path), None, None, f"RPC III header key missing or not a number: {exc}") from None
    if not (dt > 0 and nch > 0 and ppf > 0 and ppg > 0 and ppg % ppf == 0 and frames > 0):
        raise MeasurementError(str(path), None, None, "impossible DELTA_T, CHANNELS, PTS_PER_FRAME/GROUP or FRAMES")
    dtype = np.dtype(endian + ("f4" if h.get("DATA_TYPE", "SHORT_INTEGER").upper() == "FLOATING_POINT" else "i2"))
    npts = frames * ppf
    groups = int(math.ceil(npts / ppg))
    need = groups * ppg * nch * dtype.itemsize
    body = raw[nblocks * 512 :]
    if len(body) < need:
        raise MeasurementError(str(path), None, None, f"data truncated: {len(body)} bytes, {need} expected")
    a = np.frombuffer(body[:need], dtype=dtype).reshape(groups, nch, ppg).transpose(1, 0, 2).reshape(nch, -1)
    a = a[:, :npts].astype(float)
    if dtype.kind == "i":
        for i in range(nch):
            a[i] *= float(h.get(f"SCALE.CHAN_{i + 1}", 1.0))
    if "SAMPLES" in h:
        a = a[:, : int(h["SAMPLES"])]
    names = [h.get(f"DESC.CHAN_{i + 1}", f"chan{i + 1}") for i in range(nch)]
    units = [h.get(f"UNITS.CHAN_{i + 1}", "") for i in range(nch)]
    return dict(dt=dt, names=names, units=units, data=a.T.copy(), header=h)
