r"""Post inputs for the four-post rig: sweeps, sines, ISO 8608 roads, OpenCRG, RPC III, CSV.

Every input is a :class:`PostInput`: post displacement ``r`` (m, up positive) and a
velocity ``rd`` consistent with it, for the four posts FL, FR, RL, RR.  There is never
an acceleration-only input: the thesis (5.2.4, 6.1.2) blamed its drifting rig
displacement on driving Adams with post acceleration alone.

Readers written here, and why:

- **ISO 8608** random roads.  PyPI's ``roadprofile`` (1.0.4) was inspected: it is
  GPL-3.0 (damperlab is Apache-2.0), draws phases from the global ``numpy.random`` state
  (no seed), evaluates a Python loop of cosine sums (O(N M)), and has no left/right
  coherence or wheelbase delay.  So :func:`iso8608` is written here, in the frequency
  domain (one FFT), with exact derivatives.
- **OpenCRG**: :func:`read_crg` parses the header and the data blocks (``LRFI``
  formatted, ``KRBI`` / ``KDBI`` big-endian IEEE binary) itself.
- **RPC III** (MTS ``.rsp``/``.rpc``/``.drv``): :func:`read_rsp` is a small reader of the
  ``SHORT_INTEGER`` and ``FLOATING_POINT`` time-history formats.  PyPI's ``rpc3-file``
  (BSD-2, 1.0.0rc6) reads the same files but is a release candidate that pulls in
  ``tqdm``; the tests cross-check this reader against it when it is installed.
  :func:`write_rsp` exists for the tests (to generate a drive file).
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ...errors import DamperlabError, MeasurementError

POSTS = ("FL", "FR", "RL", "RR")

#: ISO 8608:2016 table 2: geometric mean of the displacement PSD at n0 = 0.1 cycles/m,
#: in 1e-6 m^3 (class A..H; each class is a factor 4 above the previous one).
ISO8608_GD_N0 = {"A": 16.0, "B": 64.0, "C": 256.0, "D": 1024.0, "E": 4096.0,
                 "F": 16384.0, "G": 65536.0, "H": 262144.0}
ISO8608_N0 = 0.1  # cycles/m


class RoadError(DamperlabError, ValueError):
    """A bad road input: unreadable file, impossible speed, missing channel."""


@dataclass
class PostInput:
    """Displacement and velocity of the four posts.

    Attributes
    ----------
    t : ndarray, shape (n,)
        Time, s, uniformly sampled.
    r : ndarray, shape (n, 4)
        Post displacement, m, up positive, columns :data:`POSTS` (FL, FR, RL, RR).
    rd : ndarray, shape (n, 4)
        Post velocity ``dr/dt``, m/s, consistent with ``r`` (exact for generated
        inputs, zero-phase differentiated for measured ones).
    name : str
    meta : dict
        How it was made (kind, speed, class, filter, file, ...).
    """

    t: np.ndarray
    r: np.ndarray
    rd: np.ndarray
    name: str = "input"
    meta: dict = field(default_factory=dict)

    def __post_init__(self):
        self.t = np.asarray(self.t, float)
        self.r = np.asarray(self.r, float)
        self.rd = np.asarray(self.rd, float)
        n = self.t.size
        if self.r.shape != (n, 4) or self.rd.shape != (n, 4):
            raise RoadError(f"PostInput {self.name}: r and rd must have shape ({n}, 4), "
                            f"got {self.r.shape} and {self.rd.shape}")
        if n < 2 or np.any(np.diff(self.t) <= 0):
            raise RoadError(f"PostInput {self.name}: time must be strictly increasing with >= 2 samples")
        if not (np.isfinite(self.r).all() and np.isfinite(self.rd).all()):
            raise RoadError(f"PostInput {self.name}: NaN or inf in the post displacement or velocity")

    @property
    def dt(self) -> float:
        return float(np.median(np.diff(self.t)))

    @property
    def duration_s(self) -> float:
        return float(self.t[-1] - self.t[0])


def _positive(what, value):
    if not (isinstance(value, (int, float, np.floating, np.integer)) and math.isfinite(value) and value > 0):
        raise RoadError(f"{what} must be a positive finite number, got {value!r}")
    return float(value)


def _posts_mask(posts):
    posts = tuple(p.upper() for p in posts)
    bad = [p for p in posts if p not in POSTS]
    if bad:
        raise RoadError(f"unknown post(s) {bad}; use {POSTS}")
    return np.array([p in posts for p in POSTS], float)


def taper(t, x, v, fade_s):
    r"""Fade a displacement in and out with a raised-cosine window, keeping ``v`` consistent.

    With :math:`w(t) = \tfrac12(1-\cos(\pi t/T))` on ``[0, T]`` (and mirrored at the end),
    the faded signal is :math:`w x` with velocity :math:`w v + \dot w x`, so the posts
    start and stop at rest without a step.
    """
    t = np.asarray(t, float)
    T = max(float(fade_s), 0.0)

    def ramp(tau):
        w = np.ones_like(tau)
        wd = np.zeros_like(tau)
        if T > 0:
            a = tau < T
            w[a] = 0.5 * (1 - np.cos(np.pi * tau[a] / T))
            wd[a] = 0.5 * np.pi / T * np.sin(np.pi * tau[a] / T)
        return w, wd

    w1, d1 = ramp(t - t[0])
    w2, d2 = ramp(t[-1] - t)
    w, wd = w1 * w2, d1 * w2 - w1 * d2
    if x.ndim == 2:
        w, wd = w[:, None], wd[:, None]
    return w * x, w * v + wd * x


def _append_rest(t, r, rd, rest_s):
    if rest_s <= 0:
        return t, r, rd
    dt = float(np.median(np.diff(t)))
    n = int(round(rest_s / dt))
    t2 = t[-1] + dt * np.arange(1, n + 1)
    z = np.zeros((n, r.shape[1]))
    return np.concatenate([t, t2]), np.vstack([r, z + r[-1]]), np.vstack([rd, z])


def sweep(f_start_hz=1.0, f_end_hz=25.0, peak_velocity_m_s=0.1, duration_s=30.0, sample_rate_hz=1000.0,
          posts=POSTS, fade_s=0.5, rest_s=2.0) -> PostInput:
    """Log sine sweep at constant peak velocity on the chosen posts (thesis 3.7: 1-25 Hz).

    The sweep is :func:`damperlab.signals.sweep` (exact ``v``), faded in and out over
    ``fade_s`` with :func:`taper`, then held at rest for ``rest_s`` so that the response
    rings out (which makes the record's Fourier ratio the frequency response).

    Parameters
    ----------
    f_start_hz, f_end_hz, peak_velocity_m_s, duration_s, sample_rate_hz
        As :func:`damperlab.signals.sweep`.
    posts : sequence of str
        Driven posts, e.g. ``("RL", "RR")`` for the thesis's rear-axle test.
    fade_s, rest_s : float
        Fade-in/out time and trailing rest, s.
    """
    from ... import signals
    s = signals.sweep(f_start_hz, f_end_hz, peak_velocity_m_s, duration_s, sample_rate_hz)
    x, v = taper(s.t, s.x, s.v, fade_s)
    m = _posts_mask(posts)
    t, r, rd = _append_rest(s.t, np.outer(x, m), np.outer(v, m), rest_s)
    return PostInput(t, r, rd, s.name, dict(s.meta, kind="sweep", posts=list(posts), fade_s=fade_s,
                                            rest_s=rest_s))


def sine(amplitude_mm, frequency_hz, duration_s, sample_rate_hz=1000.0, posts=POSTS, phase_deg=None,
         fade_s=0.5) -> PostInput:
    """Single sine ``r = A sin(2 pi f t + phase)`` with exact velocity, faded in over ``fade_s``.

    ``phase_deg`` optionally gives one phase per post (e.g. ``(0, 180, 0, 180)`` for roll).
    """
    A = _positive("amplitude_mm", amplitude_mm) * 1e-3
    f = _positive("frequency_hz", frequency_hz)
    n = int(round(_positive("duration_s", duration_s) * sample_rate_hz))
    t = np.arange(n + 1) / sample_rate_hz
    ph = np.deg2rad(np.zeros(4) if phase_deg is None else np.asarray(phase_deg, float))
    arg = 2 * np.pi * f * t[:, None] + ph[None, :]
    m = _posts_mask(posts)
    x, v = _fade_in(t, A * np.sin(arg) * m, A * 2 * np.pi * f * np.cos(arg) * m, fade_s)
    return PostInput(t, x, v, f"sine_{amplitude_mm:g}mm@{f:g}Hz",
                     dict(kind="sine", amplitude_mm=amplitude_mm, frequency_hz=f, posts=list(posts)))


# ---------------------------------------------------------------------------- ISO 8608

def iso8608(road_class="C", speed_m_s=20.0, duration_s=20.0, wheelbase_m=2.7, track_m=1.55,
            sample_rate_hz=1000.0, seed=0, coherence_length_m=None, n_min=0.011, n_max=2.83,
            fade_s=1.0) -> PostInput:
    r"""ISO 8608 random road for the four posts, with left/right coherence and wheelbase delay.

    Each track has the ISO 8608 displacement PSD

    .. math:: G_d(n) = G_d(n_0)\,(n/n_0)^{-2}, \qquad n_0 = 0.1\ \mathrm{cycles/m},

    on ``n_min <= n <= n_max`` (ISO 8608's classification band), with :math:`G_d(n_0)`
    the class's geometric mean (:data:`ISO8608_GD_N0`).  Driving at speed :math:`V`
    maps :math:`f = nV`.  A spectrum line :math:`k` gets amplitude
    :math:`\sqrt{2 G_d(n_k)\Delta n}` and a random phase; the left and right tracks
    share a component with the coherence

    .. math:: \gamma(n) = \exp(-n B / \ell_c)

    (``B`` the track width, :math:`\ell_c` = ``coherence_length_m``, default ``B``), a
    model choice, since ISO 8608 defines single tracks only.  Right
    :math:`= \gamma\,L + \sqrt{1-\gamma^2}\,U` with :math:`U` independent, so both tracks
    keep :math:`G_d`.  The rear posts get the front signal delayed by
    :math:`\tau = L_{wb}/V` (exact, as a phase :math:`e^{-i\omega\tau}`).  Velocity is
    the exact derivative, :math:`i\omega` times each line.  The record is faded in over
    ``fade_s`` (:func:`taper`) so that the rig starts from its equilibrium.

    Raises
    ------
    RoadError
        Unknown class, or a speed that is not positive.
    """
    cls = str(road_class).upper()
    if cls not in ISO8608_GD_N0:
        raise RoadError(f"ISO 8608 road class {road_class!r}: use one of {', '.join(ISO8608_GD_N0)}")
    V = _positive("road speed_m_s", speed_m_s)
    _positive("duration_s", duration_s)
    _positive("wheelbase_m", wheelbase_m)
    _positive("track_m", track_m)
    fs = _positive("sample_rate_hz", sample_rate_hz)
    lc = track_m if coherence_length_m is None else _positive("coherence_length_m", coherence_length_m)
    n = int(round(duration_s * fs)) + 1
    N = 1 << int(math.ceil(math.log2(n + 1)))
    f = np.fft.rfftfreq(N, 1 / fs)
    nn = f / V
    df = fs / N
    Gd = ISO8608_GD_N0[cls] * 1e-6 * (np.maximum(nn, 1e-12) / ISO8608_N0) ** -2
    band = (nn >= n_min) & (nn <= n_max)
    amp = np.where(band, np.sqrt(2 * Gd * df / V), 0.0)   # G_d(n) dn with dn = df / V
    rng = np.random.default_rng(seed)
    pl = np.exp(2j * np.pi * rng.random(f.size))
    pu = np.exp(2j * np.pi * rng.random(f.size))
    gam = np.exp(-nn * track_m / lc)
    L = amp * pl
    R = amp * (gam * pl + np.sqrt(1 - gam ** 2) * pu)
    w = 2 * np.pi * f
    delay = np.exp(-1j * w * wheelbase_m / V)
    spec = np.stack([L, R, L * delay, R * delay], axis=1)
    # one-sided amplitudes a_k cos(w t + phi): x = Re(sum a_k e^{i(w t+phi)}) = irfft(N/2 * spec) * ...
    scale = N / 2.0
    r = np.fft.irfft(spec * scale, N, axis=0)[:n]
    rd = np.fft.irfft(1j * w[:, None] * spec * scale, N, axis=0)[:n]
    t = np.arange(n) / fs
    r, rd = _fade_in(t, r, rd, fade_s)
    return PostInput(t, r, rd, f"iso8608_{cls}@{V:g}m_s",
                     dict(kind="iso8608", road_class=cls, speed_m_s=V, Gd_n0_m3=ISO8608_GD_N0[cls] * 1e-6,
                          n_band_cycles_m=[n_min, n_max], seed=seed, coherence_length_m=lc,
                          wheelbase_m=wheelbase_m, track_m=track_m, fade_s=fade_s))


def _fade_in(t, r, rd, fade_s):
    """Raised-cosine fade-in only (``w r``, ``w rd + w' r``)."""
    if fade_s <= 0:
        return r, rd
    tt = t - t[0]
    a = tt < fade_s
    w = np.ones_like(t)
    wd = np.zeros_like(t)
    w[a] = 0.5 * (1 - np.cos(np.pi * tt[a] / fade_s))
    wd[a] = 0.5 * np.pi / fade_s * np.sin(np.pi * tt[a] / fade_s)
    return w[:, None] * r, w[:, None] * rd + wd[:, None] * r


def spatial_psd_class(x_m, z_m):
    r"""Equivalent ISO 8608 class of a profile: fit :math:`G_d(n) = G_0 (n/n_0)^{-2}`.

    The PSD (Welch, 2 m segments) is fitted in log space over 0.5-5 cycles/m (the
    band a 10 m scan resolves); returns ``(G_d(n_0) in m^3, class letter)``, the class
    whose geometric-mean band (a factor 2 either side) holds the fit.
    """
    from scipy.signal import welch
    dx = float(np.median(np.diff(x_m)))
    nper = min(len(z_m), int(round(2.0 / dx)))
    n, G = welch(z_m - np.mean(z_m), fs=1 / dx, nperseg=nper)
    m = (n >= 0.5) & (n <= 5.0)
    G0 = float(np.exp(np.mean(np.log(G[m] * (n[m] / ISO8608_N0) ** 2))))
    k = int(np.clip(np.round(np.log(G0 / 16e-6) / np.log(4.0)), 0, 7))
    return G0, "ABCDEFGH"[k]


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
            raise RoadError(f"{self.path}: lateral position {v_m:g} m outside the road "
                            f"[{self.v[0]:g}, {self.v[-1]:g}] m")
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
    head = raw[:m.start()].decode("latin-1")
    data = raw[m.end():]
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
    need = ["reference_line_start_u", "reference_line_end_u", "reference_line_increment",
            "long_section_v_right", "long_section_v_left", "long_section_v_increment"]
    miss = [k for k in need if not isinstance(hdr.get(k), float)]
    if miss:
        raise RoadError(f"{path}: $ROAD_CRG lacks numeric {', '.join(miss)}")
    du = hdr["reference_line_increment"]
    dv = hdr["long_section_v_increment"]
    if not (du > 0 and dv > 0):
        raise RoadError(f"{path}: increments must be positive (u {du!r}, v {dv!r})")
    u = hdr["reference_line_start_u"] + du * np.arange(
        int(round((hdr["reference_line_end_u"] - hdr["reference_line_start_u"]) / du)) + 1)
    v = hdr["long_section_v_right"] + dv * np.arange(
        int(round((hdr["long_section_v_left"] - hdr["long_section_v_right"]) / dv)) + 1)
    dchan = [name for kind, name in chans if kind == "D"]
    ls = [i for i, nme in enumerate(dchan) if nme.startswith("long section")]
    nch = len(dchan)
    if len(ls) != v.size:
        raise RoadError(f"{path}: {len(ls)} long sections in $KD_DEFINITION, but v_right..v_left "
                        f"step {dv:g} gives {v.size}")
    warnings = []
    repaired = 0
    if fmt in ("KRBI", "KDBI"):
        size = 4 if fmt == "KRBI" else 8
        dt = ">f4" if size == 4 else ">f8"
        rec = nch * size
        if len(data) < u.size * rec - rec // 2 or _garbage(data, rec, dt, u.size, ls):
            data, repaired = _repair_crlf(data, rec, dt, u.size, ls, path)
            warnings.append(f"{path}: restored {repaired} carriage return(s) lost in a text-mode "
                            "transfer of the binary data")
        if len(data) < u.size * rec:
            raise RoadError(f"{path}: data block is {u.size * rec - len(data)} bytes short of "
                            f"{u.size} records of {nch} values")
        extra = len(data) - u.size * rec
        if extra > 128:
            warnings.append(f"{path}: {extra} bytes after the last of {u.size} records ignored")
        arr = np.frombuffer(data[:u.size * rec], dtype=dt).reshape(u.size, nch).astype(float)
    elif fmt in ("LRFI", "LDFI"):
        try:
            vals = np.array(data.decode("latin-1").split(), dtype=float)
        except ValueError:
            raise RoadError(f"{path}: formatted data block holds a non-number") from None
        if vals.size < u.size * nch:
            raise RoadError(f"{path}: {vals.size} values, {u.size * nch} expected")
        arr = vals[:u.size * nch].reshape(u.size, nch)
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
        z = np.frombuffer(data[:n * rec], dtype=dt).reshape(n, -1)[:, ls].astype(float)
        return bool(np.any(np.abs(z[np.isfinite(z)]) > 1e4)) or n < nrec


def _repair_crlf(data, rec, dt, nrec, ls, path):
    """Put back the ``\\r`` before ``\\n`` bytes that a text transfer removed (see :func:`read_crg`)."""
    buf = bytearray(data)
    restored = 0

    def rough(row_bytes, prev):
        with np.errstate(invalid="ignore", over="ignore"):
            z = np.frombuffer(bytes(row_bytes), dtype=dt).astype(float)[ls]
            z[np.abs(z) > 1e4] = 1e4
            d = np.abs(z - prev)
        d = np.minimum(d[np.isfinite(d)], 1.0)      # a misaligned value scores 1 (m)
        nan_mis = np.sum(np.isfinite(z) != np.isfinite(prev))
        return (np.sum(d) + nan_mis) / z.size

    with np.errstate(invalid="ignore", over="ignore"):
        prev = np.frombuffer(bytes(buf[:rec]), dtype=dt).astype(float)[ls]
    for k in range(1, nrec):
        a = k * rec
        if a + rec > len(buf):
            break
        row = buf[a:a + rec]
        base = rough(row, prev)
        best = None
        # candidate LF bytes from the previous record's start to this record's end
        lo = a - rec
        for p in range(max(lo, a), a + rec):
            if buf[p] != 0x0A:
                continue
            cand = buf[a:p] + b"\r" + buf[p:a + rec - 1]
            sc = rough(cand, prev)
            if best is None or sc < best[0]:
                best = (sc, p)
        if best is not None and best[0] < 0.5 * base and base > 1e-2:
            buf[best[1]:best[1]] = b"\r"
            restored += 1
            row = buf[a:a + rec]
        with np.errstate(invalid="ignore", over="ignore"):
            prev = np.frombuffer(bytes(row), dtype=dt).astype(float)[ls]
    if len(buf) < nrec * rec:
        raise RoadError(f"{path}: data block is {nrec * rec - len(buf)} bytes short of {nrec} records "
                        f"after restoring {restored} carriage return(s)")
    return bytes(buf), restored


def crg_tracks(crg: CRG, track_m: float, offset_m: float = 0.0):
    """Left and right wheel-track elevations (m) along ``crg.u``, with the common straight-line
    grade (least squares over both tracks) removed, so that repeats join without a step."""
    _positive("track_m", track_m)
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
    core[:nb] = w * z[:nb] + (1 - w) * z[-nb:]      # periodic: end blends into the start
    period = core.size
    reps = int(math.ceil(length_needed / (period * ds))) + 1
    zz = np.tile(core, reps)
    return s[0] + ds * np.arange(zz.size), zz


def from_crg(path, speed_m_s, duration_s=None, wheelbase_m=2.7, track_m=1.55, sample_rate_hz=1000.0,
             offset_m=0.0, cutoff_hz=40.0, blend_m=0.5, fade_s=0.5) -> PostInput:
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
    V = _positive("road speed_m_s", speed_m_s)
    _positive("wheelbase_m", wheelbase_m)
    fs = _positive("sample_rate_hz", sample_rate_hz)
    crg = path if isinstance(path, CRG) else read_crg(path)
    zl, zr = crg_tracks(crg, track_m, offset_m)
    s = crg.u - crg.u[0]
    if duration_s is None:
        duration_s = max((s[-1] - wheelbase_m) / V, 0.5)
    _positive("duration_s", duration_s)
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
    r, rd = _fade_in(t, r, rd, fade_s)
    return PostInput(t, r, rd, f"crg_{Path(crg.path).stem}@{V:g}m_s",
                     dict(kind="crg", file=crg.path, speed_m_s=V, track_m=track_m, wheelbase_m=wheelbase_m,
                          cutoff_hz=cutoff_hz, road_length_m=crg.length_m, repeats=need > s[-1],
                          repaired_bytes=crg.repaired_bytes, warnings=list(crg.warnings)))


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
        ``DESC.CHAN_i`` (default ``FL FR RL RR`` for four channels).
    units : str or list of str
    pts_per_group : int
        Points per frame and per group.
    float_data : bool
        ``FLOATING_POINT`` instead of scaled ``SHORT_INTEGER``.
    """
    data = np.atleast_2d(np.asarray(channels, float))
    n, nch = data.shape
    names = names or (list(POSTS) if nch == 4 else [f"chan{i + 1}" for i in range(nch)])
    units = [units] * nch if isinstance(units, str) else list(units)
    frames = int(math.ceil(n / pts_per_group))
    params = [("FORMAT", "BINARY"), ("NUM_HEADER_BLOCKS", 0), ("NUM_PARAMS", 0),
              ("FILE_TYPE", "TIME_HISTORY"), ("TIME_TYPE", "DRIVE"), ("DATA_TYPE",
                                                                      "FLOATING_POINT" if float_data else "SHORT_INTEGER"),
              ("DELTA_T", repr(float(dt))), ("CHANNELS", nch), ("PTS_PER_FRAME", pts_per_group),
              ("PTS_PER_GROUP", pts_per_group), ("FRAMES", frames), ("SAMPLES", n), ("HALF_FRAMES", 0),
              ("INT_FULL_SCALE", 32768), ("BYPASS_FILTER", 0), ("REPEATS", 1)]
    scales = []
    for i in range(nch):
        pk = float(np.max(np.abs(data[:, i]))) or 1.0
        sc = 1.0 if float_data else pk / 32752.0
        scales.append(sc)
        params += [(f"DESC.CHAN_{i + 1}", names[i]), (f"UNITS.CHAN_{i + 1}", units[i]),
                   (f"SCALE.CHAN_{i + 1}", repr(sc)), (f"LOWER_LIMIT.CHAN_{i + 1}", -pk),
                   (f"UPPER_LIMIT.CHAN_{i + 1}", pk), (f"MAP.CHAN_{i + 1}", i + 1)]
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
        blk = padded[g * pts_per_group:(g + 1) * pts_per_group]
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
        b = raw[i * 128:(i + 1) * 128]
        return (b[:32].decode("latin-1").strip("\0 "), b[32:].decode("latin-1").strip("\0 "))

    if len(raw) < 512 or rec(0)[0] != "FORMAT" or rec(1)[0] != "NUM_HEADER_BLOCKS" or rec(2)[0] != "NUM_PARAMS":
        raise MeasurementError(str(path), None, None, "not an RPC III file (header must start with FORMAT, "
                                                      "NUM_HEADER_BLOCKS, NUM_PARAMS)")
    try:
        nblocks, nparam = int(rec(1)[1]), int(rec(2)[1])
    except ValueError:
        raise MeasurementError(str(path), None, None, "NUM_HEADER_BLOCKS / NUM_PARAMS are not integers") from None
    if nparam > nblocks * 4 or nblocks * 512 > len(raw):
        raise MeasurementError(str(path), None, None, f"{nparam} parameters do not fit {nblocks} header blocks "
                                                      f"of a {len(raw)}-byte file")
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
    body = raw[nblocks * 512:]
    if len(body) < need:
        raise MeasurementError(str(path), None, None, f"data truncated: {len(body)} bytes, {need} expected")
    a = np.frombuffer(body[:need], dtype=dtype).reshape(groups, nch, ppg).transpose(1, 0, 2).reshape(nch, -1)
    a = a[:, :npts].astype(float)
    if dtype.kind == "i":
        for i in range(nch):
            a[i] *= float(h.get(f"SCALE.CHAN_{i + 1}", 1.0))
    if "SAMPLES" in h:
        a = a[:, :int(h["SAMPLES"])]
    names = [h.get(f"DESC.CHAN_{i + 1}", f"chan{i + 1}") for i in range(nch)]
    units = [h.get(f"UNITS.CHAN_{i + 1}", "") for i in range(nch)]
    return dict(dt=dt, names=names, units=units, data=a.T.copy(), header=h)


_UNIT = {"m": 1.0, "mm": 1e-3, "cm": 1e-2, "in": 0.0254, "inch": 0.0254}
_ALIASES = {"FL": ("fl", "lf", "front_left", "frontleft"), "FR": ("fr", "rf", "front_right", "frontright"),
            "RL": ("rl", "lr", "rear_left", "rearleft"), "RR": ("rr", "rear_right", "rearright")}


def _post_of(name):
    s = re.sub(r"[^a-z_]", "", name.lower().replace(" ", "_").replace("-", "_"))
    for p, al in _ALIASES.items():
        for a in al:
            if s == a or s.startswith(a + "_") or s.endswith("_" + a) or ("_" + a + "_") in s:
                return p
    return None


def _from_displacement(t, r, name, meta, cutoff_hz, fade_s):
    from scipy.interpolate import CubicSpline
    from scipy.signal import butter, sosfiltfilt
    fs = 1.0 / float(np.median(np.diff(t)))
    if cutoff_hz and cutoff_hz < fs / 2:
        r = sosfiltfilt(butter(4, cutoff_hz, fs=fs, output="sos"), r, axis=0)
    r = r - r[0]
    rd = CubicSpline(t, r, axis=0)(t, 1)
    r, rd = _fade_in(t, r, rd, fade_s)
    return PostInput(t, r, rd, name, dict(meta, cutoff_hz=cutoff_hz))


def _map_channels(names, file):
    idx = {}
    for i, nm in enumerate(names):
        p = _post_of(nm)
        if p and p not in idx:
            idx[p] = i
    if len(idx) == 4:
        return [idx[p] for p in POSTS]
    if len(names) == 4:
        return [0, 1, 2, 3]
    raise MeasurementError(str(file), None, None, f"cannot map channels {names} to posts {POSTS}; name them "
                                                  "FL/FR/RL/RR or give exactly four channels")


def from_rsp(path, cutoff_hz=40.0, fade_s=0.5) -> PostInput:
    """Four-post input from an RPC III drive/response file of post displacements.

    Channels are mapped to posts by name (``FL``/``LF``/``front_left`` ...) or, with exactly
    four channels, in order; units from ``UNITS.CHAN_i`` (m, mm, cm, in; default mm).
    Velocity is the derivative of a cubic spline through the displacement after a
    zero-phase low-pass at ``cutoff_hz``.
    """
    d = read_rsp(path)
    cols = _map_channels(d["names"], path)
    r = np.empty((d["data"].shape[0], 4))
    for j, c in enumerate(cols):
        u = d["units"][c].strip().lower() or "mm"
        if u not in _UNIT:
            raise MeasurementError(str(path), None, d["names"][c], f"unit {u!r} is not a displacement unit "
                                                                   f"({', '.join(_UNIT)})")
        r[:, j] = d["data"][:, c] * _UNIT[u]
    t = np.arange(r.shape[0]) * d["dt"]
    return _from_displacement(t, r, f"rsp_{Path(path).stem}", dict(kind="rsp", file=str(path)), cutoff_hz, fade_s)


def from_csv(path, cutoff_hz=40.0, fade_s=0.5) -> PostInput:
    """Four-post input from a CSV: a ``time_s`` column and four post displacement columns
    named by post and unit (``FL_mm``, ``fr_m``, ``rear_left_mm`` ...).  Velocity as in
    :func:`from_rsp`."""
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
            if m and _post_of(m.group(1)) == p:
                found = (i, _UNIT[m.group(2)])
                break
        if found is None:
            raise MeasurementError(str(path), 1, None, f"no displacement column for post {p} "
                                                       f"(e.g. {p}_mm) in {head}")
        cols.append(found)
    t = arr[:, low.index("time_s")]
    r = np.stack([arr[:, i] * s for i, s in cols], axis=1)
    if np.any(np.diff(t) <= 0):
        k = int(np.argmax(np.diff(t) <= 0)) + 3
        raise MeasurementError(str(path), k, "time_s", "time must increase strictly")
    return _from_displacement(t - t[0], r, f"csv_{path.stem}", dict(kind="csv", file=str(path)), cutoff_hz, fade_s)


def _isnum(x):
    try:
        float(x)
        return True
    except ValueError:
        return False


def parse_input(spec: str, vehicle=None, duration_s=None, sample_rate_hz=1000.0, seed=0) -> PostInput:
    """Build an input from a CLI string.

    ``sweep`` | ``sweep:F0-F1@V`` (Hz, m/s) | ``sine:AMP_MM@FREQ_HZ`` | ``iso8608:C@20``
    (class at a speed in m/s) | ``crg:PATH@SPEED_M_S`` | ``rsp:PATH`` | ``csv:PATH``.
    The vehicle supplies wheelbase and track for road inputs.
    """
    wb = vehicle.wheelbase_m if vehicle is not None else 2.7
    tr = vehicle.track_m if vehicle is not None else 1.55
    kind, _, rest = spec.partition(":")
    kind = kind.strip().lower()
    try:
        if kind == "sweep":
            f0, f1, V = 1.0, 25.0, 0.1
            if rest:
                fr, _, vv = rest.partition("@")
                f0, f1 = (float(x) for x in fr.split("-"))
                V = float(vv) if vv else V
            return sweep(f0, f1, V, duration_s or 30.0, sample_rate_hz)
        if kind == "sine":
            a, f = rest.split("@")
            return sine(float(a), float(f), duration_s or 5.0, sample_rate_hz)
        if kind == "iso8608":
            c, _, v = rest.partition("@")
            return iso8608(c, float(v) if v else 20.0, duration_s or 20.0, wb, tr, sample_rate_hz, seed)
        if kind == "crg":
            p, _, v = rest.rpartition("@")
            if not p:
                raise RoadError(f"--input {spec!r}: give crg:PATH@SPEED_M_S")
            return from_crg(p, float(v), duration_s, wb, tr, sample_rate_hz)
        if kind == "rsp":
            return from_rsp(rest)
        if kind == "csv":
            return from_csv(rest)
    except ValueError as exc:
        if isinstance(exc, DamperlabError):
            raise
        raise RoadError(f"--input {spec!r}: {exc}") from None
    raise RoadError(f"--input {spec!r}: use sweep, sweep:F0-F1@V, sine:AMP_MM@F, iso8608:CLASS@SPEED_M_S, "
                    "crg:PATH@SPEED_M_S, rsp:PATH or csv:PATH")


__all__ = ["PostInput", "POSTS", "RoadError", "sweep", "sine", "iso8608", "read_crg", "CRG", "crg_tracks",
           "from_crg", "read_rsp", "write_rsp", "from_rsp", "from_csv", "parse_input", "taper",
           "spatial_psd_class", "ISO8608_GD_N0"]
