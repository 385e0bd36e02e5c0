# SPDX-License-Identifier: Apache-2.0
"""Post inputs for the four-post rig: the :class:`PostInput`, sweeps and sines.

Every input is a :class:`PostInput`: post displacement ``r`` (m, up positive) and a
velocity ``rd`` consistent with it, for the four posts FL, FR, RL, RR.  There is never
an acceleration-only input: the thesis (5.2.4, 6.1.2) blamed its drifting rig
displacement on driving Adams with post acceleration alone.  The helpers at the end
turn a measured displacement record of any format into a :class:`PostInput`.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field

import numpy as np

from ...errors import DamperlabError, MeasurementError

__all__ = [
    "POSTS",
    "RoadError",
    "PostInput",
    "positive",
    "taper",
    "sweep",
    "sine",
    "fade_in",
    "UNIT_SCALE",
    "post_of",
    "from_post_displacement",
    "map_channels",
]


POSTS = ("FL", "FR", "RL", "RR")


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
            raise RoadError(
                f"PostInput {self.name}: r and rd must have shape ({n}, 4), got {self.r.shape} and {self.rd.shape}"
            )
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


def positive(what, value):
    """``value`` as a float when it is a positive finite number, else a :class:`RoadError` naming ``what``."""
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


def sweep(
    f_start_hz=1.0,
    f_end_hz=25.0,
    peak_velocity_m_s=0.1,
    duration_s=30.0,
    sample_rate_hz=1000.0,
    posts=POSTS,
    fade_s=0.5,
    rest_s=2.0,
) -> PostInput:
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
    return PostInput(t, r, rd, s.name, dict(s.meta, kind="sweep", posts=list(posts), fade_s=fade_s, rest_s=rest_s))


def sine(
    amplitude_mm, frequency_hz, duration_s, sample_rate_hz=1000.0, posts=POSTS, phase_deg=None, fade_s=0.5
) -> PostInput:
    """Single sine ``r = A sin(2 pi f t + phase)`` with exact velocity, faded in over ``fade_s``.

    ``phase_deg`` optionally gives one phase per post (e.g. ``(0, 180, 0, 180)`` for roll).
    """
    A = positive("amplitude_mm", amplitude_mm) * 1e-3
    f = positive("frequency_hz", frequency_hz)
    n = int(round(positive("duration_s", duration_s) * sample_rate_hz))
    t = np.arange(n + 1) / sample_rate_hz
    ph = np.deg2rad(np.zeros(4) if phase_deg is None else np.asarray(phase_deg, float))
    arg = 2 * np.pi * f * t[:, None] + ph[None, :]
    m = _posts_mask(posts)
    x, v = fade_in(t, A * np.sin(arg) * m, A * 2 * np.pi * f * np.cos(arg) * m, fade_s)
    return PostInput(
        t,
        x,
        v,
        f"sine_{amplitude_mm:g}mm@{f:g}Hz",
        dict(kind="sine", amplitude_mm=amplitude_mm, frequency_hz=f, posts=list(posts)),
    )


def fade_in(t, r, rd, fade_s):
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


UNIT_SCALE = {"m": 1.0, "mm": 1e-3, "cm": 1e-2, "in": 0.0254, "inch": 0.0254}


_ALIASES = {
    "FL": ("fl", "lf", "front_left", "frontleft"),
    "FR": ("fr", "rf", "front_right", "frontright"),
    "RL": ("rl", "lr", "rear_left", "rearleft"),
    "RR": ("rr", "rear_right", "rearright"),
}


def post_of(name):
    """The post (FL, FR, RL, RR) a channel name refers to, or None."""
    s = re.sub(r"[^a-z_]", "", name.lower().replace(" ", "_").replace("-", "_"))
    for p, al in _ALIASES.items():
        for a in al:
            if s == a or s.startswith(a + "_") or s.endswith("_" + a) or ("_" + a + "_") in s:
                return p
    return None


def from_post_displacement(t, r, name, meta, cutoff_hz, fade_s):
    """Post displacements ``r`` (m) as a :class:`PostInput`: low-pass filtered, zeroed, differentiated, faded in."""
    from scipy.interpolate import CubicSpline
    from scipy.signal import butter, sosfiltfilt

    fs = 1.0 / float(np.median(np.diff(t)))
    if cutoff_hz and cutoff_hz < fs / 2:
        r = sosfiltfilt(butter(4, cutoff_hz, fs=fs, output="sos"), r, axis=0)
    r = r - r[0]
    rd = CubicSpline(t, r, axis=0)(t, 1)
    r, rd = fade_in(t, r, rd, fade_s)
    return PostInput(t, r, rd, name, dict(meta, cutoff_hz=cutoff_hz))


def map_channels(names, file):
    """Column index of each post in :data:`POSTS` order, by channel name or, with four channels, by position."""
    idx = {}
    for i, nm in enumerate(names):
        p = post_of(nm)
        if p and p not in idx:
            idx[p] = i
    if len(idx) == 4:
        return [idx[p] for p in POSTS]
    if len(names) == 4:
        return [0, 1, 2, 3]
    raise MeasurementError(
        str(file),
        None,
        None,
        f"cannot map channels {names} to posts {POSTS}; name them FL/FR/RL/RR or give exactly four channels",
    )
