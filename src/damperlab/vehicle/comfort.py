# SPDX-License-Identifier: Apache-2.0
"""Comfort and road-holding figures of rig runs: ISO 2631-1 weighting, band RMS, responses.

Every function takes the arrays of a :class:`damperlab.vehicle.rig.RigResult`
(or the result itself) and returns numbers; nothing here draws.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = [
    "wk_weighting",
    "weighted",
    "band_rms",
    "frequency_response",
    "metrics",
    "BANDS_HZ",
    "compare_bands",
    "transmissibility",
    "spectra",
]


def wk_weighting(f_hz):
    r"""ISO 2631-1:1997 frequency weighting :math:`W_k` (vertical, seated), complex gain.

    :math:`H = H_h H_l H_t H_s` (standard, Annex A), :math:`s = j 2\pi f`:

    .. math::

        H_h = \frac{s^2}{s^2 + \omega_1 s/Q_1 + \omega_1^2},\quad
        H_l = \frac{\omega_2^2}{s^2 + \omega_2 s/Q_2 + \omega_2^2},\quad
        H_t = \frac{1 + s/\omega_3}{1 + s/(Q_4\omega_4) + s^2/\omega_4^2},\quad
        H_s = \frac{1 + s/(Q_5\omega_5) + s^2/\omega_5^2}{1 + s/(Q_6\omega_6) + s^2/\omega_6^2}
              \left(\frac{\omega_5}{\omega_6}\right)^2

    with :math:`f_1 = 0.4, f_2 = 100, f_3 = f_4 = 12.5, f_5 = 2.37, f_6 = 3.35` Hz,
    :math:`Q_1 = Q_2 = 1/\sqrt2, Q_4 = 0.63, Q_5 = Q_6 = 0.91`.
    """
    s = 2j * np.pi * np.asarray(f_hz, float)
    w = {k: 2 * np.pi * v for k, v in dict(f1=0.4, f2=100.0, f3=12.5, f4=12.5, f5=2.37, f6=3.35).items()}
    q1 = q2 = 1 / math.sqrt(2)
    q4, q5, q6 = 0.63, 0.91, 0.91
    hh = s**2 / (s**2 + w["f1"] * s / q1 + w["f1"] ** 2)
    hl = w["f2"] ** 2 / (s**2 + w["f2"] * s / q2 + w["f2"] ** 2)
    ht = (1 + s / w["f3"]) / (1 + s / (q4 * w["f4"]) + s**2 / w["f4"] ** 2)
    hs = (
        (1 + s / (q5 * w["f5"]) + s**2 / w["f5"] ** 2)
        / (1 + s / (q6 * w["f6"]) + s**2 / w["f6"] ** 2)
        * (w["f5"] / w["f6"]) ** 2
    )
    return hh * hl * ht * hs


def weighted(a, fs, weight=wk_weighting):
    """Frequency-weighted signal, filtering in the frequency domain (zero-padded FFT)."""
    a = np.asarray(a, float)
    n = a.size
    N = 1 << int(math.ceil(math.log2(2 * n)))
    A = np.fft.rfft(a - a.mean(), N)
    f = np.fft.rfftfreq(N, 1 / fs)
    return np.fft.irfft(A * weight(f), N)[:n]


def band_rms(y, fs, f_lo, f_hi):
    """RMS of ``y`` in the band ``[f_lo, f_hi)`` Hz (Parseval on the FFT)."""
    y = np.asarray(y, float) - np.mean(y)
    Y = np.fft.rfft(y)
    f = np.fft.rfftfreq(y.size, 1 / fs)
    m = (f >= f_lo) & (f < f_hi)
    w = np.where((f == 0) | (np.isclose(f, fs / 2)), 1.0, 2.0)
    return float(np.sqrt(np.sum(w[m] * np.abs(Y[m]) ** 2)) / y.size)


def frequency_response(t, u, y, f_eval):
    """Ratio ``Y(f)/U(f)`` of the whole-record Fourier transforms at ``f_eval`` (nearest bin).

    Exact for a linear system when the record starts and ends at rest (as
    :func:`damperlab.vehicle.road.sweep` does, with its fade and rest)."""
    fs = 1.0 / float(np.median(np.diff(t)))
    U = np.fft.rfft(u)
    Y = np.fft.rfft(y)
    f = np.fft.rfftfreq(len(u), 1 / fs)
    k = np.clip(np.round(np.asarray(f_eval) / (f[1] - f[0])).astype(int), 1, f.size - 1)
    return f[k], Y[k] / U[k]


def metrics(res) -> dict:
    """Comfort and road-holding figures of a run.

    - ``body_acceleration_rms_m_s2``: RMS of the heave acceleration at the centre of gravity;
    - ``body_acceleration_weighted_rms_m_s2``: the same after ISO 2631-1 :math:`W_k`;
    - ``dynamic_wheel_load_rel_rms``: per corner, RMS of the tyre-load variation over the
      static load (road holding);
    - ``damper_travel_range_mm``: per corner, max - min damper extension;
    - ``wheel_lift_fraction``: per corner, share of the time the wheel is off its post (the
      tyre carries no tension: it lifts off), and ``wheel_lift_time_s``, that time in s;
    - ``bump_stop_time_s``, ``rebound_stop_time_s``, ``stop_force_max_N``: per corner, the
      time on each end stop and the largest stop force (magnitude);
    - damper force and velocity RMS, pitch and roll acceleration RMS, ``wall_time_s``, and
      ``damper_calls_per_step`` (damper steps per communication step, the implicit coupling's
      cost).
    """
    fs = 1.0 / res.comm_step_s
    a = res.body_acceleration
    names = res.corner_names
    dyn = res.tyre_load - res.static_tyre_load_N
    airborne = ~res.contact if res.contact is not None else res.tyre_load <= 0
    stop = res.stop_state if res.stop_state is not None else np.zeros(res.F.shape, dtype=int)
    f_stop = res.F_stop if res.F_stop is not None else np.zeros(res.F.shape)
    out = {
        "vehicle": res.vehicle.name,
        "model": res.vehicle.kind,
        "coupling": res.coupling,
        "input": res.input_name,
        "comm_step_ms": res.comm_step_s * 1e3,
        "duration_s": float(res.t[-1]),
        "body_acceleration_rms_m_s2": float(np.sqrt(np.mean((a - a.mean()) ** 2))),
        "body_acceleration_weighted_rms_m_s2": float(np.sqrt(np.mean(weighted(a, fs) ** 2))),
        "dynamic_wheel_load_rel_rms": {
            nm: float(np.sqrt(np.mean(dyn[:, i] ** 2)) / res.static_tyre_load_N[i]) for i, nm in enumerate(names)
        },
        "damper_travel_range_mm": {nm: float(np.ptp(res.x_d[:, i]) * 1e3) for i, nm in enumerate(names)},
        "damper_force_rms_N": {nm: float(np.std(res.F[:, i])) for i, nm in enumerate(names)},
        "damper_velocity_rms_m_s": {nm: float(np.std(res.v_d[:, i])) for i, nm in enumerate(names)},
        "wheel_lift_fraction": {nm: float(np.mean(airborne[:, i])) for i, nm in enumerate(names)},
        "wheel_lift_time_s": {nm: float(np.sum(airborne[:-1, i]) * res.comm_step_s) for i, nm in enumerate(names)},
        "bump_stop_time_s": {nm: float(np.sum(stop[:-1, i] < 0) * res.comm_step_s) for i, nm in enumerate(names)},
        "rebound_stop_time_s": {nm: float(np.sum(stop[:-1, i] > 0) * res.comm_step_s) for i, nm in enumerate(names)},
        "stop_force_max_N": {nm: float(np.max(np.abs(f_stop[:, i]))) for i, nm in enumerate(names)},
        "damper_calls_per_step": float(res.damper_calls_per_step),
        "equilibrium": res.equilibrium,
        "wall_time_s": res.wall_time_s,
        "steps": int(res.t.size - 1),
    }
    if res.vehicle.kind == "full":
        out["pitch_acceleration_rms_rad_s2"] = float(np.std(res.qdd[:, 1]))
        out["roll_acceleration_rms_rad_s2"] = float(np.std(res.qdd[:, 2]))
    return out


BANDS_HZ = ((0.5, 2.0), (2.0, 4.0), (4.0, 8.0), (8.0, 16.0), (16.0, 30.0))


def compare_bands(a, b, corner="RL", bands=BANDS_HZ):
    """Band RMS of the main outputs for two runs of the same input, and their difference (%).

    Outputs: body acceleration, tyre-load variation, damper force and velocity at
    ``corner``.  Returns a list of rows ``{output, band_hz, a, b, diff_pct}``.
    """
    fs = 1.0 / a.comm_step_s
    i = a.corner_names.index(corner)
    outs = {
        "body acceleration (m/s2)": (a.body_acceleration, b.body_acceleration),
        f"tyre load {corner} (N)": (a.tyre_load[:, i], b.tyre_load[:, i]),
        f"damper force {corner} (N)": (a.F[:, i], b.F[:, i]),
        f"damper velocity {corner} (m/s)": (a.v_d[:, i], b.v_d[:, i]),
    }
    rows = []
    for name, (ya, yb) in outs.items():
        for lo, hi in bands:
            ra, rb = band_rms(ya, fs, lo, hi), band_rms(yb, fs, lo, hi)
            rows.append(
                dict(
                    output=name, band_hz=[lo, hi], a=ra, b=rb, diff_pct=100 * (rb - ra) / ra if ra > 0 else float("nan")
                )
            )
    return rows


def transmissibility(res, corner="RL", f_lo=0.8, f_hi=30.0, n=300):
    """Body heave and wheel displacement over post displacement at ``corner`` (sweep runs).

    ``H(f) = (y - y0) / (u - u0)`` by :func:`frequency_response` on ``n`` geometric
    frequencies in ``[f_lo, f_hi]`` Hz, ``u`` the post of ``corner``.

    Returns
    -------
    dict
        ``body_f_hz``, ``body`` and ``wheel_f_hz``, ``wheel`` (complex).
    """
    f = np.geomspace(f_lo, f_hi, n)
    i = res.corner_names.index(corner)
    nb = res.q.shape[1] - len(res.corner_names)
    u = res.r[:, i] - res.r[0, i]
    fb, Hb = frequency_response(res.t, u, res.q[:, 0] - res.q[0, 0], f)
    fw, Hw = frequency_response(res.t, u, res.q[:, nb + i] - res.q[0, nb + i], f)
    return dict(body_f_hz=fb, body=Hb, wheel_f_hz=fw, wheel=Hw)


def spectra(res, corner="RL"):
    """Welch power spectral densities of body acceleration and tyre load at ``corner``.

    Segments of 4 s (or the whole run when shorter) at the communication rate.

    Returns
    -------
    dict
        ``f_hz``, ``body_acceleration`` ((m/s2)^2/Hz) and ``tyre_load`` (N^2/Hz).
    """
    from scipy.signal import welch

    i = res.corner_names.index(corner)
    fs = 1.0 / res.comm_step_s
    nper = min(len(res.t), int(4 * fs))
    f, Pb = welch(res.body_acceleration, fs=fs, nperseg=nper)
    _, Pt = welch(res.tyre_load[:, i], fs=fs, nperseg=nper)
    return dict(f_hz=f, body_acceleration=Pb, tyre_load=Pt)
