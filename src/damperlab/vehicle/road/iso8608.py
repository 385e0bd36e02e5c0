# SPDX-License-Identifier: Apache-2.0
"""ISO 8608 random roads, synthesised in the frequency domain.

PyPI's ``roadprofile`` (1.0.4) was inspected: it is GPL-3.0 (damperlab is
Apache-2.0), draws phases from the global ``numpy.random`` state (no seed),
evaluates a Python loop of cosine sums (O(N M)), and has no left/right coherence
or wheelbase delay.  So :func:`iso8608` is written here, in the frequency domain
(one FFT), with exact derivatives.
"""

from __future__ import annotations

import math

import numpy as np

from .posts import PostInput, RoadError, fade_in, positive

__all__ = ["ISO8608_GD_N0", "ISO8608_N0", "iso8608", "spatial_psd_class"]


#: ISO 8608:2016 table 2: geometric mean of the displacement PSD at n0 = 0.1 cycles/m,
#: in 1e-6 m^3 (class A..H; each class is a factor 4 above the previous one).
ISO8608_GD_N0 = {"A": 16.0, "B": 64.0, "C": 256.0, "D": 1024.0, "E": 4096.0, "F": 16384.0, "G": 65536.0, "H": 262144.0}


ISO8608_N0 = 0.1  # cycles/m


# ---------------------------------------------------------------------------- ISO 8608


def iso8608(
    road_class="C",
    speed_m_s=20.0,
    duration_s=20.0,
    wheelbase_m=2.7,
    track_m=1.55,
    sample_rate_hz=1000.0,
    seed=0,
    coherence_length_m=None,
    n_min=0.011,
    n_max=2.83,
    fade_s=1.0,
) -> PostInput:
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
    V = positive("road speed_m_s", speed_m_s)
    positive("duration_s", duration_s)
    positive("wheelbase_m", wheelbase_m)
    positive("track_m", track_m)
    fs = positive("sample_rate_hz", sample_rate_hz)
    lc = track_m if coherence_length_m is None else positive("coherence_length_m", coherence_length_m)
    n = int(round(duration_s * fs)) + 1
    N = 1 << int(math.ceil(math.log2(n + 1)))
    f = np.fft.rfftfreq(N, 1 / fs)
    nn = f / V
    df = fs / N
    Gd = ISO8608_GD_N0[cls] * 1e-6 * (np.maximum(nn, 1e-12) / ISO8608_N0) ** -2
    band = (nn >= n_min) & (nn <= n_max)
    amp = np.where(band, np.sqrt(2 * Gd * df / V), 0.0)  # G_d(n) dn with dn = df / V
    rng = np.random.default_rng(seed)
    pl = np.exp(2j * np.pi * rng.random(f.size))
    pu = np.exp(2j * np.pi * rng.random(f.size))
    gam = np.exp(-nn * track_m / lc)
    L = amp * pl
    R = amp * (gam * pl + np.sqrt(1 - gam**2) * pu)
    w = 2 * np.pi * f
    delay = np.exp(-1j * w * wheelbase_m / V)
    spec = np.stack([L, R, L * delay, R * delay], axis=1)
    # one-sided amplitudes a_k cos(w t + phi): x = Re(sum a_k e^{i(w t+phi)}) = irfft(N/2 * spec) * ...
    scale = N / 2.0
    r = np.fft.irfft(spec * scale, N, axis=0)[:n]
    rd = np.fft.irfft(1j * w[:, None] * spec * scale, N, axis=0)[:n]
    t = np.arange(n) / fs
    r, rd = fade_in(t, r, rd, fade_s)
    return PostInput(
        t,
        r,
        rd,
        f"iso8608_{cls}@{V:g}m_s",
        dict(
            kind="iso8608",
            road_class=cls,
            speed_m_s=V,
            Gd_n0_m3=ISO8608_GD_N0[cls] * 1e-6,
            n_band_cycles_m=[n_min, n_max],
            seed=seed,
            coherence_length_m=lc,
            wheelbase_m=wheelbase_m,
            track_m=track_m,
            fade_s=fade_s,
        ),
    )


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
