# SPDX-License-Identifier: Apache-2.0
"""OpenCRG road surfaces: :func:`read_crg` parses the header and the data blocks
(``LRFI`` formatted, ``KRBI`` / ``KDBI`` big-endian IEEE binary) itself.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .posts import PostInput, RoadError, fade_in, positive

__all__ = ["CRG", "read_crg", "crg_tracks", "from_crg"]


# ---------------------------------------------------------------------------- OpenCRG


@dataclass
class CRG:
    """A regular OpenCRG road grid.

    Attributes
    ----------
    u : ndarray, (nu,)
        Longitudinal positions along the reference line, m.
    v : ndarray, (nv,)
        Lateral positions, m (left positive, ``long_section_v_right`` first).
    z : ndarray, (nu, nv)
        Elevation, m (NaN where the scan has no data).
    header : dict
        ``$ROAD_CRG`` keys, parsed as numbers where possible.
    path : str
    repaired_bytes : int
        Carriage returns restored by :func:`read_crg` (see there).
    """

    u: np.ndarray
    v: np.ndarray
    z: np.ndarray
    header: dict
    path: str = ""
    repaired_bytes: int = 0
    warnings: list = field(default_factory=list)

    @property
    def length_m(self) -> float:
        return float(self.u[-1] - self.u[0])

    def track(self, v_m: float) -> np.ndarray:
        """Elevation along ``u`` at lateral position ``v_m`` (linear in ``v``; NaN gaps filled
        by linear interpolation along ``u``)."""
        if not (self.v[0] <= v_m <= self.v[-1]):
            raise RoadError(
                f"{self.path}: lateral position {v_m:g} m outside the road [{self.v[0]:g}, {self.v[-1]:g}] m"
            )
        j = int(np.clip(np.searchsorted(self.v, v_m) - 1, 0, self.v.size - 2))
        a = (v_m - self.v[j]) / (self.v[j + 1] - self.v[j])
        z = (1 - a) * self.z[:, j] + a * self.z[:, j + 1]
        ok = np.isfinite(z)
        if ok.sum() < 2:
            raise RoadError(f"{self.path}: no data along the track at v = {v_m:g} m")
        return np.interp(self.u, self.u[ok], z[ok])


def _crg_number(s):
    try:
        return float(s.replace("D", "e").replace("d", "e"))
    except ValueError:
        return s.strip()


def read_crg(path) -> CRG:
    r"""Read an OpenCRG file (regular grid): header blocks and data.

    The file is a text header of ``$BLOCK`` sections closed by ``$``; ``$ROAD_CRG``
    holds ``key = value`` lines (``reference_line_start_u``, ``reference_line_end_u``,
    ``reference_line_increment``, ``long_section_v_right``, ``long_section_v_left``,
    ``long_section_v_increment``, ...); ``$KD_DEFINITION`` names the data format
    (``#:LRFI`` formatted text, ``#:KRBI`` 4-byte or ``#:KDBI`` 8-byte big-endian IEEE
    binary) and the channels (``U:`` the implicit longitudinal channel, ``D:`` stored
    channels: optionally ``reference line phi`` / ``reference line z``, then one
    ``long section`` per lateral position).  A line of ``$$$$`` ends the header; the
    records follow, one value per channel each, NaN meaning "no data".

    A binary file that went through a text-mode transfer has lost the carriage return
    of every CR LF byte pair, which shifts the records after it.  When the data block
    is short of whole records, each record is resynchronised on its neighbours: the
    missing ``\r`` is put back before the ``\n`` whose restoration makes the record
    closest to the previous one (road elevations 1 cm apart are nearly equal).  The
    number of restored bytes is in :attr:`CRG.repaired_bytes` and a warning.

    Raises
    ------
    RoadError
        Not an OpenCRG file, missing keys, unsupported format, or data that cannot be
        made into whole records.
    """
    path = Path(path)
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise RoadError(f"{path}: cannot read OpenCRG file: {exc.strerror}") from None
    m = re.search(rb"\n\$\$\$\$+\r?\n", raw)
    if not raw.startswith(b"$") or m is None:
        raise RoadError(f"{path}: not an OpenCRG file (no '$' header or no '$$$$' end of header)")
    head = raw[: m.start()].decode("latin-1")
    data = raw[m.end() :]
    blocks, cur = {}, None
    for line in head.splitlines():
        s = line.strip()
        if s.startswith("$$"):
            continue
        if s.startswith("$"):
            cur = s[1:].strip().upper() or None
            if cur:
                blocks.setdefault(cur, [])
            continue
        if cur and s and not s.startswith("*") and not s.startswith("%"):
            blocks[cur].append(s)
    if "ROAD_CRG" not in blocks or "KD_DEFINITION" not in blocks:
        raise RoadError(f"{path}: OpenCRG header lacks $ROAD_CRG or $KD_DEFINITION")
    hdr = {}
    for s in blocks["ROAD_CRG"]:
        if "=" in s:
            k, v = s.split("=", 1)
            hdr[k.strip().lower()] = _crg_number(v.strip())
    fmt, chans = None, []
    for s in blocks["KD_DEFINITION"]:
        if s.startswith("#:"):
            fmt = s[2:].strip().upper()
        elif s[:2] in ("U:", "D:"):
            chans.append((s[0], s[2:].split(",")[0].strip().lower()))
    need = [
        "reference_line_start_u",
        "reference_line_end_u",
        "reference_line_increment",
        "long_section_v_right",
        "long_section_v_left",
        "long_section_v_increment",
    ]
    miss = [k for k in need if not isinstance(hdr.get(k), float)]
    if miss:
        raise RoadError(f"{path}: $ROAD_CRG lacks numeric {', '.join(miss)}")
    du = hdr["reference_line_increment"]
    dv = hdr["long_section_v_increment"]
    if not (du > 0 and dv > 0):
        raise RoadError(f"{path}: increments must be positive (u {du!r}, v {dv!r})")
    u = hdr["reference_line_start_u"] + du * np.arange(
        int(round((hdr["reference_line_end_u"] - hdr["reference_line_start_u"]) / du)) + 1
    )
    v = hdr["long_section_v_right"] + dv * np.arange(
        int(round((hdr["long_section_v_left"] - hdr["long_section_v_right"]) / dv)) + 1
    )
    dchan = [name for kind, name in chans if kind == "D"]
    ls = [i for i, nme in enumerate(dchan) if nme.startswith("long section")]
    nch = len(dchan)
    if len(ls) != v.size:
        raise RoadError(
            f"{path}: {len(ls)} long sections in $KD_DEFINITION, but v_right..v_left step {dv:g} gives {v.size}"
        )
    warnings = []
    repaired = 0
    if fmt in ("KRBI", "KDBI"):
        size = 4 if fmt == "KRBI" else 8
        dt = ">f4" if size == 4 else ">f8"
        rec = nch * size
        if len(data) < u.size * rec - rec // 2 or _garbage(data, rec, dt, u.size, ls):
            data, repaired = _repair_crlf(data, rec, dt, u.size, ls, path)
            warnings.append(
                f"{path}: restored {repaired} carriage return(s) lost in a text-mode transfer of the binary data"
            )
        if len(data) < u.size * rec:
            raise RoadError(
                f"{path}: data block is {u.size * rec - len(data)} bytes short of {u.size} records of {nch} values"
            )
        extra = len(data) - u.size * rec
        if extra > 128:
            warnings.append(f"{path}: {extra} bytes after the last of {u.size} records ignored")
        arr = np.frombuffer(data[: u.size * rec], dtype=dt).reshape(u.size, nch).astype(float)
    elif fmt in ("LRFI", "LDFI"):
        try:
            vals = np.array(data.decode("latin-1").split(), dtype=float)
        except ValueError:
            raise RoadError(f"{path}: formatted data block holds a non-number") from None
        if vals.size < u.size * nch:
            raise RoadError(f"{path}: {vals.size} values, {u.size * nch} expected")
        arr = vals[: u.size * nch].reshape(u.size, nch)
    else:
        raise RoadError(f"{path}: OpenCRG data format {fmt!r} not supported (LRFI, KRBI, KDBI)")
    z = arr[:, ls]
    z[np.abs(z) > 1e4] = np.nan
    if np.isfinite(z).sum() < 4:
        raise RoadError(f"{path}: no finite elevations in the data block")
    return CRG(u, v, z, hdr, str(path), repaired, warnings)


def _garbage(data, rec, dt, nrec, ls):
    """True when the records hold values no road has (|z| > 10 km): misaligned data."""
    n = min(len(data) // rec, nrec)
    with np.errstate(invalid="ignore", over="ignore"):
        z = np.frombuffer(data[: n * rec], dtype=dt).reshape(n, -1)[:, ls].astype(float)
        return bool(np.any(np.abs(z[np.isfinite(z)]) > 1e4)) or n < nrec


def _repair_crlf(data, rec, dt, nrec, ls, path):
    r"""Put back the ``\r`` before ``\n`` bytes that a text transfer removed (see :func:`read_crg`)."""
    buf = bytearray(data)
    restored = 0

    def rough(row_bytes, prev):
        with np.errstate(invalid="ignore", over="ignore"):
            z = np.frombuffer(bytes(row_bytes), dtype=dt).astype(float)[ls]
            z[np.abs(z) > 1e4] = 1e4
            d = np.abs(z - prev)
        d = np.minimum(d[np.isfinite(d)], 1.0)  # a misaligned value scores 1 (m)
        nan_mis = np.sum(np.isfinite(z) != np.isfinite(prev))
        return (np.sum(d) + nan_mis) / z.size

    with np.errstate(invalid="ignore", over="ignore"):
        prev = np.frombuffer(bytes(buf[:rec]), dtype=dt).astype(float)[ls]
    for k in range(1, nrec):
        a = k * rec
        if a + rec > len(buf):
            break
        row = buf[a : a + rec]
        base = rough(row, prev)
        best = None
        # candidate LF bytes from the previous record's start to this record's end
        lo = a - rec
        for p in range(max(lo, a), a + rec):
            if buf[p] != 0x0A:
                continue
            cand = buf[a:p] + b"\r" + buf[p : a + rec - 1]
            sc = rough(cand, prev)
            if best is None or sc < best[0]:
                best = (sc, p)
        if best is not None and best[0] < 0.5 * base and base > 1e-2:
            buf[best[1] : best[1]] = b"\r"
            restored += 1
            row = buf[a : a + rec]
        with np.errstate(invalid="ignore", over="ignore"):
            prev = np.frombuffer(bytes(row), dtype=dt).astype(float)[ls]
    if len(buf) < nrec * rec:
        raise RoadError(
            f"{path}: data block is {nrec * rec - len(buf)} bytes short of {nrec} records "
            f"after restoring {restored} carriage return(s)"
        )
    return bytes(buf), restored


def crg_tracks(crg: CRG, track_m: float, offset_m: float = 0.0):
    """Left and right wheel-track elevations (m) along ``crg.u``, with the common straight-line
    grade (least squares over both tracks) removed, so that repeats join without a step."""
    positive("track_m", track_m)
    zl = crg.track(offset_m + track_m / 2)
    zr = crg.track(offset_m - track_m / 2)
    p = np.polyfit(np.concatenate([crg.u, crg.u]), np.concatenate([zl, zr]), 1)
    g = np.polyval(p, crg.u)
    return zl - g, zr - g


def _periodic_extend(s, z, length_needed, blend_m):
    """Repeat a profile with a cosine cross-fade of ``blend_m`` at each junction."""
    ds = s[1] - s[0]
    nb = max(int(round(blend_m / ds)), 1)
    w = 0.5 * (1 - np.cos(np.pi * np.arange(nb) / nb))
    core = z[:-nb].copy()
    core[:nb] = w * z[:nb] + (1 - w) * z[-nb:]  # periodic: end blends into the start
    period = core.size
    reps = int(math.ceil(length_needed / (period * ds))) + 1
    zz = np.tile(core, reps)
    return s[0] + ds * np.arange(zz.size), zz


def from_crg(
    path,
    speed_m_s,
    duration_s=None,
    wheelbase_m=2.7,
    track_m=1.55,
    sample_rate_hz=1000.0,
    offset_m=0.0,
    cutoff_hz=40.0,
    blend_m=0.5,
    fade_s=0.5,
) -> PostInput:
    r"""Four-post input from an OpenCRG road driven at ``speed_m_s``.

    The left and right tracks at :math:`\pm B/2` (plus ``offset_m``) are sampled along
    ``u``; the front axle is ``wheelbase_m`` ahead of the rear axle, so the rear posts
    see the front posts' profile :math:`L_{wb}/V` later.  Longer runs than the road
    repeat it with a ``blend_m`` cosine cross-fade at the junctions.  Sampling in time:
    ``z(u0 + L_wb + V t)`` (front) by cubic spline, then a zero-phase 4th-order
    Butterworth low-pass at ``cutoff_hz`` (the thesis's rig filtered at 30 Hz; the 1 cm
    scan has content far above what posts and tyres pass) and velocity as the exact
    derivative of a cubic spline through the filtered displacement.

    Raises
    ------
    RoadError
        Unreadable file or a speed that is not positive.
    """
    from scipy.interpolate import CubicSpline
    from scipy.signal import butter, sosfiltfilt

    V = positive("road speed_m_s", speed_m_s)
    positive("wheelbase_m", wheelbase_m)
    fs = positive("sample_rate_hz", sample_rate_hz)
    crg = path if isinstance(path, CRG) else read_crg(path)
    zl, zr = crg_tracks(crg, track_m, offset_m)
    s = crg.u - crg.u[0]
    if duration_s is None:
        duration_s = max((s[-1] - wheelbase_m) / V, 0.5)
    positive("duration_s", duration_s)
    need = wheelbase_m + V * duration_s
    if need > s[-1]:
        s2, zl2 = _periodic_extend(s, zl, need, blend_m)
        _, zr2 = _periodic_extend(s, zr, need, blend_m)
    else:
        s2, zl2, zr2 = s, zl, zr
    n = int(round(duration_s * fs)) + 1
    t = np.arange(n) / fs
    pos = np.stack([wheelbase_m + V * t, wheelbase_m + V * t, V * t, V * t], axis=1)
    r = np.empty((n, 4))
    for j, zz in enumerate((zl2, zr2, zl2, zr2)):
        r[:, j] = CubicSpline(s2, zz)(pos[:, j])
    if cutoff_hz and cutoff_hz < fs / 2:
        sos = butter(4, cutoff_hz, fs=fs, output="sos")
        r = sosfiltfilt(sos, r, axis=0)
    r = r - r[0]
    rd = CubicSpline(t, r, axis=0)(t, 1)
    r, rd = fade_in(t, r, rd, fade_s)
    return PostInput(
        t,
        r,
        rd,
        f"crg_{Path(crg.path).stem}@{V:g}m_s",
        dict(
            kind="crg",
            file=crg.path,
            speed_m_s=V,
            track_m=track_m,
            wheelbase_m=wheelbase_m,
            cutoff_hz=cutoff_hz,
            road_length_m=crg.length_m,
            repeats=need > s[-1],
            repaired_bytes=crg.repaired_bytes,
            warnings=list(crg.warnings),
        ),
    )
