# SPDX-License-Identifier: Apache-2.0
"""Displacement inputs for the virtual dyno and the road rig.

Every input is a :class:`Signal`: sampled time ``t`` (s), rod extension ``x`` (m,
positive in rebound), velocity ``v = dx/dt`` (m/s) and, where known, acceleration
``a`` (m/s^2).  The generators (:func:`sine`, :func:`triangle`, :func:`sweep`)
give ``v`` and ``a`` in closed form, so they are exact derivatives of ``x``.
Measured displacement (:func:`from_displacement`; files through
:func:`damperlab.io.measured.read_displacement`) is differentiated by a
zero-phase Savitzky-Golay derivative filter, described in
:func:`savgol_derivatives` and in ``docs/signals.md``.

All functions are vectorised; nothing loops over time steps.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

__all__ = [
    "Signal",
    "sine",
    "triangle",
    "rounded_triangle",
    "sweep",
    "from_displacement",
    "savgol_derivatives",
    "savgol_window_for_cutoff",
    "DEFAULT_CUTOFF_HZ",
    "DEFAULT_POLYORDER",
]

#: Default -3 dB cut-off of the velocity filter (Hz).  It passes the thesis's
#: fastest dyno run (30 Hz) and the four-post sweep (25 Hz) almost unchanged.
DEFAULT_CUTOFF_HZ = 30.0
#: Polynomial order of the Savitzky-Golay fit (a cubic: exact for cubic motion).
DEFAULT_POLYORDER = 3


@dataclass
class Signal:
    """A sampled displacement input.

    Attributes
    ----------
    t : ndarray
        Time, s, strictly increasing.
    x : ndarray
        Rod extension, m (0 at mid-stroke, positive in rebound).
    v : ndarray
        Velocity ``dx/dt``, m/s.
    a : ndarray or None
        Acceleration ``d^2x/dt^2``, m/s^2, or None when not known.
    name : str
        Short label, used in file names and plots.
    meta : dict
        Generator parameters or filter settings (see each constructor).
    """

    t: np.ndarray
    x: np.ndarray
    v: np.ndarray
    a: np.ndarray | None = None
    name: str = "signal"
    meta: dict = field(default_factory=dict)

    def __post_init__(self):
        self.t = np.asarray(self.t, dtype=float)
        self.x = np.asarray(self.x, dtype=float)
        self.v = np.asarray(self.v, dtype=float)
        if self.a is not None:
            self.a = np.asarray(self.a, dtype=float)
        n = self.t.shape
        for nm in ("x", "v", "a"):
            arr = getattr(self, nm)
            if arr is not None and arr.shape != n:
                raise ValueError(f"Signal.{nm} has shape {arr.shape}, t has {n}")

    @property
    def duration_s(self) -> float:
        """Length of the record, s."""
        return float(self.t[-1] - self.t[0]) if self.t.size else 0.0

    @property
    def sample_rate_hz(self) -> float:
        """Median sample rate, Hz (``1 / median(diff(t))``)."""
        if self.t.size < 2:
            return float("nan")
        return float(1.0 / np.median(np.diff(self.t)))

    @property
    def peak_velocity_m_s(self) -> float:
        """``max |v|``, m/s."""
        return float(np.max(np.abs(self.v))) if self.v.size else 0.0

    def __len__(self):
        return int(self.t.size)


# --------------------------------------------------------------------------
# Generators with analytic derivatives
# --------------------------------------------------------------------------


def _check_positive(**kw):
    for k, val in kw.items():
        if not (np.isfinite(val) and val > 0):
            raise ValueError(f"{k} must be a positive finite number, got {val!r}")


def sine(amplitude_mm, frequency_hz, cycles, offset_mm=0.0, samples_per_cycle=200, name=None) -> Signal:
    r"""Sine displacement, as a sine dyno run.

    .. math::

        x(t) = x_0 + A \sin(2\pi f t), \quad
        v(t) = 2\pi f A \cos(2\pi f t), \quad
        a(t) = -(2\pi f)^2 A \sin(2\pi f t)

    sampled at ``t_k = k / (f N)``, ``k = 0 .. cycles*N`` (the end point is
    included, so the loop closes).  With an integer ``N`` the phase ``2 pi k / N``
    is reduced exactly: one period is evaluated and repeated, so every cycle has the
    same samples (on a long run this also avoids the rounding of ``w t`` at large
    ``t``, 1e-13 m at 300 s of 30 Hz).

    Parameters
    ----------
    amplitude_mm : float
        Amplitude ``A`` (half the stroke), mm.
    frequency_hz : float
        Frequency ``f``, Hz.
    cycles : float
        Number of cycles; ``cycles * samples_per_cycle`` is rounded to an integer.
    offset_mm : float, optional
        Mean position ``x_0``, mm (positive: more extended, the thesis's "high").
    samples_per_cycle : int, optional
        Samples per period ``N``.
    name : str, optional
        Defaults to ``"sine_<A>mm@<f>Hz"`` (plus ``"_off<x0>mm"``).

    Returns
    -------
    Signal
        ``meta`` holds ``kind, amplitude_mm, frequency_hz, offset_mm, cycles,
        peak_velocity_m_s`` (``= 2 pi f A``).
    """
    _check_positive(
        amplitude_mm=amplitude_mm, frequency_hz=frequency_hz, cycles=cycles, samples_per_cycle=samples_per_cycle
    )
    A = amplitude_mm * 1e-3
    x0 = offset_mm * 1e-3
    w = 2.0 * math.pi * frequency_hz
    n = int(round(cycles * samples_per_cycle))
    t = np.arange(n + 1) / (frequency_hz * samples_per_cycle)
    if float(samples_per_cycle).is_integer():
        # w t_k = 2 pi k / N: every cycle repeats the first one's samples, so one period
        # is evaluated (its phase exact) and repeated (a long run then costs copies,
        # not two transcendentals a sample)
        N = int(samples_per_cycle)
        ph = 2.0 * math.pi * np.arange(N) / N
        s, c = np.resize(np.sin(ph), n + 1), np.resize(np.cos(ph), n + 1)
    else:
        s, c = np.sin(w * t), np.cos(w * t)
    if name is None:
        name = f"sine_{amplitude_mm:g}mm@{frequency_hz:g}Hz"
        if offset_mm:
            name += f"_off{offset_mm:+g}mm"
    meta = dict(
        kind="sine",
        amplitude_mm=float(amplitude_mm),
        frequency_hz=float(frequency_hz),
        offset_mm=float(offset_mm),
        cycles=float(cycles),
        peak_velocity_m_s=w * A,
    )
    return Signal(t, x0 + A * s, A * w * c, -A * w * w * s, name, meta)


def triangle(
    amplitude_mm, velocity_m_s, cycles, offset_mm=0.0, samples_per_cycle=200, corner_fraction=0.05, name=None
) -> Signal:
    r"""Constant-velocity triangle wave with rounded corners.

    The velocity is a trapezoid wave: ``+V`` on the rebound stroke, ``-V`` on the
    compression stroke, and at each stroke end it reverses linearly over
    ``2 tau`` (constant acceleration ``V / tau``), so the displacement is a
    parabola there.  With ``tau = corner_fraction * 2A / V`` the period is

    .. math::  T = 2 (2A / V + \tau),

    the peaks are exactly ``x_0 +- A`` and the plateau velocity is exactly
    ``V``.  Over one period, with ``s = (t + T/4) mod T`` (the wave starts at
    mid-stroke moving out, like :func:`sine`):

    ====================  ===========================================  ===============
    interval of ``s``     ``x - x_0``                                  ``v``
    ====================  ===========================================  ===============
    ``[0, tau)``          ``-A + V s^2 / (2 tau)``                      ``V s / tau``
    ``[tau, T/2-tau)``    ``-A + V tau/2 + V (s - tau)``                ``V``
    ``[T/2-tau, T/2+tau)````A - V (s - T/2)^2 / (2 tau)``               ``-V (s-T/2)/tau``
    ``[T/2+tau, T-tau)``  ``A - V tau/2 - V (s - T/2 - tau)``           ``-V``
    ``[T-tau, T)``        ``-A + V (s - T)^2 / (2 tau)``                ``V (s-T)/tau``
    ====================  ===========================================  ===============

    Parameters
    ----------
    amplitude_mm : float
        Amplitude ``A``, mm.
    velocity_m_s : float
        Plateau speed ``V``, m/s.
    cycles : float
        Number of periods.
    offset_mm : float, optional
        Mean position, mm.
    samples_per_cycle : int, optional
        Samples per period (end point included).
    corner_fraction : float, optional
        ``tau`` as a fraction of the stroke time ``2A/V`` (0 < value < 0.5).
        The default 0.05 keeps 90 % of each stroke at constant velocity.
    name : str, optional

    Returns
    -------
    Signal
        ``a`` is the (piecewise constant) analytic acceleration.
    """
    _check_positive(
        amplitude_mm=amplitude_mm,
        velocity_m_s=velocity_m_s,
        cycles=cycles,
        samples_per_cycle=samples_per_cycle,
        corner_fraction=corner_fraction,
    )
    if corner_fraction >= 0.5:
        raise ValueError("corner_fraction must be below 0.5")
    A = amplitude_mm * 1e-3
    V = float(velocity_m_s)
    tau = corner_fraction * 2.0 * A / V
    T = 2.0 * (2.0 * A / V + tau)
    n = int(round(cycles * samples_per_cycle))
    t = np.arange(n + 1) * (T / samples_per_cycle)
    s = np.mod(t + T / 4.0, T)
    h = T / 2.0
    conds = [s < tau, s < h - tau, s < h + tau, s < T - tau]
    x = np.select(
        conds,
        [
            -A + V * s**2 / (2 * tau),
            -A + V * tau / 2 + V * (s - tau),
            A - V * (s - h) ** 2 / (2 * tau),
            A - V * tau / 2 - V * (s - h - tau),
        ],
        default=-A + V * (s - T) ** 2 / (2 * tau),
    )
    v = np.select(
        conds, [V * s / tau, np.full_like(s, V), -V * (s - h) / tau, np.full_like(s, -V)], default=V * (s - T) / tau
    )
    a = np.select(
        conds,
        [np.full_like(s, V / tau), np.zeros_like(s), np.full_like(s, -V / tau), np.zeros_like(s)],
        default=V / tau,
    )
    if name is None:
        name = f"triangle_{amplitude_mm:g}mm_{velocity_m_s:g}m_s"
    meta = dict(
        kind="triangle",
        amplitude_mm=float(amplitude_mm),
        velocity_m_s=V,
        offset_mm=float(offset_mm),
        cycles=float(cycles),
        period_s=T,
        corner_time_s=tau,
        corner_fraction=float(corner_fraction),
        peak_velocity_m_s=V,
    )
    return Signal(t, offset_mm * 1e-3 + x, v, a, name, meta)


def rounded_triangle(
    amplitude_mm, velocity_m_s, cycles, offset_mm=0.0, samples_per_cycle=400, rounding_fraction=0.1, name=None
) -> Signal:
    r"""Constant-velocity triangle wave whose reversals are quarter-sine arcs (C1 velocity).

    Each stroke end is rounded over ``d = r A`` of travel (``r`` =
    ``rounding_fraction``), so ``(1 - r)`` of the stroke ``2A`` is at the
    plateau speed ``V``.  Across a reversal of half-width ``tau = pi d / (2 V)``
    (time ``u`` from the turning point) the velocity is a quarter sine on each
    side, so velocity *and* acceleration are continuous (the acceleration is
    zero where the arc meets the plateau):

    .. math::

        v = \mp V \sin\frac{\pi u}{2\tau}, \qquad
        x - x_0 = \pm\Bigl(A - \frac{2 V \tau}{\pi}\bigl(1 - \cos\frac{\pi u}{2\tau}\bigr)\Bigr),
        \qquad |u| \le \tau,

    (upper signs at the top of the stroke), and on the plateaus
    ``x - x_0 = \pm(A - d) + V (\ldots)`` at ``v = \pm V``.  The period is

    .. math::  T = 2 \Bigl(2\tau + \frac{2 (A - d)}{V}\Bigr),

    the peaks are exactly ``x_0 +- A`` and the wave starts at mid-stroke moving
    out, like :func:`sine`.

    Parameters
    ----------
    amplitude_mm : float
        Amplitude ``A``, mm.
    velocity_m_s : float
        Plateau speed ``V``, m/s.
    cycles : float
        Number of periods.
    offset_mm : float, optional
        Mean position ``x_0``, mm.
    samples_per_cycle : int, optional
        Samples per period (end point included).
    rounding_fraction : float, optional
        ``r``, the fraction of the stroke taken by the two rounded ends
        together (0 < r < 1; default 0.1: 90 % of the stroke at constant speed).
    name : str, optional

    Returns
    -------
    Signal
        ``meta`` has ``period_s``, ``reversal_half_time_s`` (``tau``),
        ``rounding_fraction`` and ``peak_velocity_m_s`` (``= V``).
    """
    _check_positive(
        amplitude_mm=amplitude_mm,
        velocity_m_s=velocity_m_s,
        cycles=cycles,
        samples_per_cycle=samples_per_cycle,
        rounding_fraction=rounding_fraction,
    )
    if rounding_fraction >= 1:
        raise ValueError(f"rounding_fraction must be below 1, got {rounding_fraction!r}")
    A = amplitude_mm * 1e-3
    V = float(velocity_m_s)
    d = rounding_fraction * A
    tau = math.pi * d / (2.0 * V)
    h = 2.0 * tau + 2.0 * (A - d) / V  # half period
    T = 2.0 * h
    n = int(round(cycles * samples_per_cycle))
    t = np.arange(n + 1) * (T / samples_per_cycle)
    s = np.mod(t + T / 4.0, T)  # s = 0: bottom turning point
    k = math.pi / (2.0 * tau)
    R = 2.0 * V * tau / math.pi  # = d
    u_top = s - h
    u_bot = np.where(s < h, s, s - T)
    conds = [s < tau, s < h - tau, s < h + tau, s < T - tau]
    x = np.select(
        conds,
        [
            -A + R * (1 - np.cos(k * u_bot)),
            -A + d + V * (s - tau),
            A - R * (1 - np.cos(k * u_top)),
            A - d - V * (s - h - tau),
        ],
        default=-A + R * (1 - np.cos(k * u_bot)),
    )
    v = np.select(
        conds,
        [V * np.sin(k * u_bot), np.full_like(s, V), -V * np.sin(k * u_top), np.full_like(s, -V)],
        default=V * np.sin(k * u_bot),
    )
    a = np.select(
        conds,
        [V * k * np.cos(k * u_bot), np.zeros_like(s), -V * k * np.cos(k * u_top), np.zeros_like(s)],
        default=V * k * np.cos(k * u_bot),
    )
    if name is None:
        name = f"triangle_{amplitude_mm:g}mm_{velocity_m_s:g}m_s"
    meta = dict(
        kind="rounded_triangle",
        amplitude_mm=float(amplitude_mm),
        velocity_m_s=V,
        offset_mm=float(offset_mm),
        cycles=float(cycles),
        period_s=T,
        reversal_half_time_s=tau,
        rounding_fraction=float(rounding_fraction),
        peak_velocity_m_s=V,
    )
    return Signal(t, offset_mm * 1e-3 + x, v, a, name, meta)


def rounded_triangle_period_s(amplitude_mm, velocity_m_s, rounding_fraction=0.1) -> float:
    """Period of :func:`rounded_triangle`, s: ``T = 2 (2 tau + 2 (A - d) / V)``."""
    A = amplitude_mm * 1e-3
    d = rounding_fraction * A
    tau = math.pi * d / (2.0 * velocity_m_s)
    return 2.0 * (2.0 * tau + 2.0 * (A - d) / velocity_m_s)


def sweep(
    f_start_hz=1.0,
    f_end_hz=25.0,
    peak_velocity_m_s=0.1,
    duration_s=60.0,
    sample_rate_hz=1000.0,
    offset_mm=0.0,
    name=None,
) -> Signal:
    r"""Logarithmic sine sweep at constant peak velocity (four-post style).

    Instantaneous frequency and phase:

    .. math::

        f(t) = f_0 k^{t/D},\; k = f_1/f_0, \qquad
        \varphi(t) = \frac{2\pi f_0 D}{\ln k}\,(k^{t/D} - 1).

    The amplitude keeps the velocity amplitude at ``V``:
    ``A(t) = V / (2 pi f(t))``, and ``x = x_0 + A(t) sin(phi)``.  Differentiating
    exactly (``A' = -A ln k / D``, ``phi' = 2 pi f``), with
    ``eps(t) = ln k / (2 pi f(t) D)``:

    .. math::

        v = V\,(\cos\varphi - \varepsilon \sin\varphi), \qquad
        a = -V\left(2\pi f - \varepsilon\frac{\ln k}{D}\right)\sin\varphi
            - V\frac{\ln k}{D}\cos\varphi .

    So the peak velocity is ``V sqrt(1 + eps^2)``; ``eps`` is largest at
    ``f_0`` (0.0085 for the defaults), the price of ``v`` being the exact
    derivative of ``x``.

    Parameters
    ----------
    f_start_hz, f_end_hz : float
        Start and end frequency, Hz (``f_end_hz < f_start_hz`` sweeps down).
    peak_velocity_m_s : float
        Velocity amplitude ``V``, m/s.
    duration_s : float
        Sweep time ``D``, s.
    sample_rate_hz : float
        Sample rate, Hz; end point included.
    offset_mm : float, optional
        Mean position, mm.
    name : str, optional

    Returns
    -------
    Signal
        ``meta['frequency_hz']`` is not stored; use ``f(t)`` above, or
        ``meta['f_start_hz']``, ``meta['f_end_hz']``, ``meta['duration_s']``.
    """
    _check_positive(
        f_start_hz=f_start_hz,
        f_end_hz=f_end_hz,
        peak_velocity_m_s=peak_velocity_m_s,
        duration_s=duration_s,
        sample_rate_hz=sample_rate_hz,
    )
    V = float(peak_velocity_m_s)
    D = float(duration_s)
    n = int(round(D * sample_rate_hz))
    t = np.arange(n + 1) / sample_rate_hz
    lnk = math.log(f_end_hz / f_start_hz)
    if abs(lnk) < 1e-12:  # constant frequency: plain sine
        f = np.full_like(t, f_start_hz)
        phi = 2 * math.pi * f_start_hz * t
        rate = 0.0
    else:
        f = f_start_hz * np.exp(lnk * t / D)
        phi = 2 * math.pi * f_start_hz * D / lnk * np.expm1(lnk * t / D)
        rate = lnk / D
    w = 2 * math.pi * f
    eps = rate / w
    s, c = np.sin(phi), np.cos(phi)
    x = offset_mm * 1e-3 + V / w * s
    v = V * (c - eps * s)
    a = -V * (w - eps * rate) * s - V * rate * c
    if name is None:
        name = f"sweep_{f_start_hz:g}-{f_end_hz:g}Hz_{V:g}m_s"
    meta = dict(
        kind="sweep",
        f_start_hz=float(f_start_hz),
        f_end_hz=float(f_end_hz),
        peak_velocity_m_s=V,
        duration_s=D,
        sample_rate_hz=float(sample_rate_hz),
        offset_mm=float(offset_mm),
    )
    return Signal(t, x, v, a, name, meta)


# --------------------------------------------------------------------------
# Zero-phase differentiation of measured displacement
# --------------------------------------------------------------------------


def _savgol_cutoff(window: int, polyorder: int) -> float:
    """-3 dB point, as a fraction of the sample rate, of the SG derivative.

    The first-derivative filter has the response ``j w G(w)`` with G real
    (antisymmetric taps), so the cut-off is where ``|G| = 1/sqrt(2)``.
    """
    from scipy.signal import freqz, savgol_coeffs  # scipy.signal costs ~1 s to import: only where used

    c = savgol_coeffs(window, polyorder, deriv=1, use="dot")
    w = np.linspace(1e-4, np.pi, 4096)
    _, h = freqz(c[::-1], worN=w)
    g = np.abs(h) / w
    below = np.nonzero(g < 1 / math.sqrt(2))[0]
    return float(w[below[0]] / (2 * np.pi)) if below.size else 0.5


def savgol_window_for_cutoff(
    cutoff_hz: float, sample_rate_hz: float, polyorder: int = DEFAULT_POLYORDER
) -> tuple[int, float]:
    """Odd window length whose SG derivative has its -3 dB point nearest ``cutoff_hz``.

    The cut-off of a window is computed from the exact response of its
    derivative taps (:func:`_savgol_cutoff`); it falls monotonically with the
    half-width ``M``, which is found by bisection.  (Schafer's estimate
    ``f_c / f_s ~ (p + 1) / (3.2 M - 4.6)`` for the *smoothing* filter, R. W.
    Schafer, IEEE Signal Processing Magazine 28(4), 2011, only brackets it: the
    derivative filter's cut-off is lower.)

    Returns
    -------
    window : int
        Odd window length ``2M + 1`` (at least ``polyorder + 2``).
    actual_cutoff_hz : float
        The -3 dB frequency of that window's derivative filter.
    """
    _check_positive(cutoff_hz=cutoff_hz, sample_rate_hz=sample_rate_hz)
    target = cutoff_hz / sample_rate_hz
    mmin = (polyorder + 2) // 2
    fc_of = {}

    def fc(m):
        if m not in fc_of:
            fc_of[m] = _savgol_cutoff(2 * m + 1, polyorder)
        return fc_of[m]

    # the cut-off falls monotonically with the half-width M: bracket, then bisect
    lo = mmin
    if fc(lo) <= target:
        return 2 * lo + 1, fc(lo) * sample_rate_hz
    hi = max(lo + 1, int(((polyorder + 1) / target + 4.6) / 3.2))
    while fc(hi) > target:
        lo, hi = hi, 2 * hi
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if fc(mid) > target:
            lo = mid
        else:
            hi = mid
    m = min((lo, hi), key=lambda k: abs(np.log(fc(k) / target)))
    return 2 * m + 1, fc(m) * sample_rate_hz


def _uniform_grid(t, dt):
    """The uniform grid from ``t[0]`` at step ``dt`` within ``t`` (non-uniform records are
    filtered on it)."""
    return t[0] + dt * np.arange(int(math.floor((t[-1] - t[0]) / dt)) + 1)


def savgol_derivatives(t, x, cutoff_hz=DEFAULT_CUTOFF_HZ, polyorder=DEFAULT_POLYORDER):
    r"""Zero-phase velocity and acceleration of a sampled displacement.

    Filter: Savitzky-Golay (local least-squares polynomial of order
    ``polyorder``, default 3, over a centred window of ``2M + 1`` samples),
    differentiated analytically at the window centre.  The taps of the first
    derivative are antisymmetric, so its response is ``j w G(w)`` with ``G``
    real: a pure derivative times a real gain, i.e. **no phase lag** at any
    frequency.  The window is chosen so that ``|G| = 1/sqrt(2)`` at
    ``cutoff_hz`` (:func:`savgol_window_for_cutoff`); below about a third of
    the cut-off ``G`` is 1 to better than 1e-3, and it is exact for any cubic
    motion.  The acceleration uses the second-derivative taps of the same
    window and order.  At the ends of the record the polynomial fitted to the
    first/last window is differentiated (``mode='interp'``), which keeps zero
    bias for cubic motion.

    Non-uniform sampling: when ``max |dt - median(dt)| > 1 %`` of the median,
    ``x`` is interpolated linearly onto a uniform grid, filtered, and the
    results interpolated back.

    Parameters
    ----------
    t : array_like
        Time, s, strictly increasing.
    x : array_like
        Displacement (any unit; the outputs are per second of that unit).
    cutoff_hz : float
        Requested -3 dB cut-off, Hz.  Clipped to the shortest window possible.
    polyorder : int
        Polynomial order of the local fit.

    Returns
    -------
    v, a : ndarray
        First and second derivative.
    info : dict
        ``filter, polyorder, window, cutoff_hz (actual), sample_rate_hz, resampled``.
    """
    t = np.asarray(t, dtype=float)
    x = np.asarray(x, dtype=float)
    if t.ndim != 1 or t.shape != x.shape:
        raise ValueError("t and x must be 1-D arrays of equal length")
    dt_all = np.diff(t)
    if t.size < 2 or np.any(dt_all <= 0):
        raise ValueError("t must be strictly increasing with at least 2 samples")
    dt = float(np.median(dt_all))
    fs = 1.0 / dt
    window, fc = savgol_window_for_cutoff(cutoff_hz, fs, polyorder)
    if window > t.size:
        # short record: largest odd window that fits, at least polyorder + 2
        window = t.size if t.size % 2 else t.size - 1
        if window < polyorder + 2:
            raise ValueError(f"record of {t.size} samples is too short to differentiate with polyorder {polyorder}")
        fc = _savgol_cutoff(window, polyorder) * fs
    resampled = bool(np.max(np.abs(dt_all - dt)) > 0.01 * dt)
    if resampled:
        tu = _uniform_grid(t, dt)
        xu = np.interp(tu, t, x)
    else:
        xu = x
    from scipy.signal import savgol_filter

    v = savgol_filter(xu, window, polyorder, deriv=1, delta=dt, mode="interp")
    a = savgol_filter(xu, window, polyorder, deriv=2, delta=dt, mode="interp")
    if resampled:
        v = np.interp(t, tu, v)
        a = np.interp(t, tu, a)
    info = dict(
        filter="savitzky-golay",
        polyorder=int(polyorder),
        window=int(window),
        cutoff_hz=float(fc),
        requested_cutoff_hz=float(cutoff_hz),
        sample_rate_hz=fs,
        resampled=resampled,
    )
    return v, a, info


def savgol_position(t, x, info):
    """The displacement smoothed by the same filter as its :func:`savgol_derivatives`.

    The zeroth-derivative taps of the window and order in ``info`` (symmetric, so zero
    phase; exact for cubic motion), on the same uniform grid when the derivatives were
    resampled.  The smoothed displacement and the filtered velocity are then one
    consistent pair: the velocity is this curve's derivative.  Driving a model with the
    raw displacement and the filtered velocity feeds it sensor noise through the
    displacement alone (on the TTX25 dyno runs, 50-60 um RMS above the cut-off, which a
    stiff oil column turns into +-100 N of chatter at the reversals).

    Parameters
    ----------
    t, x : array_like
        As given to :func:`savgol_derivatives`.
    info : dict
        Its returned ``info`` (``window``, ``polyorder``, ``resampled``).

    Returns
    -------
    ndarray
        The smoothed displacement at ``t``.
    """
    from scipy.signal import savgol_filter

    t = np.asarray(t, dtype=float)
    x = np.asarray(x, dtype=float)
    if info["resampled"]:
        tu = _uniform_grid(t, float(np.median(np.diff(t))))
        return np.interp(t, tu, savgol_filter(np.interp(tu, t, x), info["window"], info["polyorder"], mode="interp"))
    return savgol_filter(x, info["window"], info["polyorder"], mode="interp")


def from_displacement(t, x_m, cutoff_hz=DEFAULT_CUTOFF_HZ, name="displacement", polyorder=DEFAULT_POLYORDER) -> Signal:
    """Signal from a sampled displacement, differentiated without phase lag.

    Velocity and acceleration come from :func:`savgol_derivatives` (zero-phase
    Savitzky-Golay derivative, cubic fit, window set by ``cutoff_hz``, default
    30 Hz).  The filter settings are stored in ``meta['filter']``.

    Parameters
    ----------
    t : array_like
        Time, s, strictly increasing.
    x_m : array_like
        Rod extension, m.
    cutoff_hz : float
        -3 dB cut-off of the derivative filter, Hz.
    name : str
    polyorder : int

    Returns
    -------
    Signal
    """
    v, a, info = savgol_derivatives(t, x_m, cutoff_hz, polyorder)
    return Signal(np.asarray(t, float), np.asarray(x_m, float), v, a, name, dict(kind="measured", filter=info))
