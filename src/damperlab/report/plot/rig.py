"""Rig figures: time histories, transmissibility from the sweep, spectra.

Drawing only: every number comes from :mod:`damperlab.rig`.
"""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from .loops import _save  # noqa: E402

_STYLES = ("-", "--", ":", "-.")


def time_histories(results: dict, path, corner="RL"):
    """Body acceleration, tyre load, damper force and damper travel at ``corner``, one line per run."""
    fig, axs = plt.subplots(4, 1, figsize=(10, 9), sharex=True)
    for k, (lab, r) in enumerate(results.items()):
        i = r.corner_names.index(corner)
        st = _STYLES[k % len(_STYLES)]
        axs[0].plot(r.t, r.body_acceleration, st, lw=0.8, label=lab)
        axs[1].plot(r.t, r.tyre_load[:, i], st, lw=0.8, label=lab)
        axs[2].plot(r.t, r.F[:, i], st, lw=0.8, label=lab)
        axs[3].plot(r.t, r.x_d[:, i] * 1e3, st, lw=0.8, label=lab)
    for ax, yl in zip(axs, ("body heave acc. (m/s2)", f"tyre load {corner} (N)", f"damper force {corner} (N)",
                            f"damper extension {corner} (mm)")):
        ax.set_ylabel(yl, fontsize=8)
        ax.grid(alpha=0.3)
    axs[0].legend(fontsize=8)
    axs[-1].set_xlabel("time (s)")
    return _save(fig, path)


def transmissibility(results: dict, path, corner="RL", f_lo=0.8, f_hi=30.0):
    """Body and wheel transmissibility (displacement over post displacement) from a sweep."""
    from ...vehicle.rig import frequency_response
    fig, axs = plt.subplots(1, 2, figsize=(11, 4))
    f = np.geomspace(f_lo, f_hi, 300)
    for k, (lab, r) in enumerate(results.items()):
        i = r.corner_names.index(corner)
        nb = r.q.shape[1] - len(r.corner_names)
        st = _STYLES[k % len(_STYLES)]
        u = r.r[:, i] - r.r[0, i]
        fb, Hb = frequency_response(r.t, u, r.q[:, 0] - r.q[0, 0], f)
        fw, Hw = frequency_response(r.t, u, r.q[:, nb + i] - r.q[0, nb + i], f)
        axs[0].loglog(fb, np.abs(Hb), st, label=lab)
        axs[1].loglog(fw, np.abs(Hw), st, label=lab)
    axs[0].set_title("body heave / post", fontsize=9)
    axs[1].set_title(f"wheel {corner} / post", fontsize=9)
    for ax in axs:
        ax.set_xlabel("frequency (Hz)")
        ax.grid(alpha=0.3, which="both")
    axs[0].set_ylabel("|transmissibility|")
    axs[0].legend(fontsize=8)
    return _save(fig, path)


def spectra(results: dict, path, corner="RL"):
    """Amplitude spectra (Welch PSD) of body acceleration and tyre load, one line per run."""
    from scipy.signal import welch
    fig, axs = plt.subplots(1, 2, figsize=(11, 4))
    for k, (lab, r) in enumerate(results.items()):
        i = r.corner_names.index(corner)
        fs = 1.0 / r.comm_step_s
        nper = min(len(r.t), int(4 * fs))
        st = _STYLES[k % len(_STYLES)]
        f, P = welch(r.body_acceleration, fs=fs, nperseg=nper)
        axs[0].semilogy(f, P, st, lw=0.9, label=lab)
        f, P = welch(r.tyre_load[:, i], fs=fs, nperseg=nper)
        axs[1].semilogy(f, P, st, lw=0.9, label=lab)
    axs[0].set_ylabel("PSD body acc. ((m/s2)2/Hz)")
    axs[1].set_ylabel(f"PSD tyre load {corner} (N2/Hz)")
    for ax in axs:
        ax.set_xlim(0, 30)
        ax.set_xlabel("frequency (Hz)")
        ax.grid(alpha=0.3)
    axs[0].legend(fontsize=8)
    return _save(fig, path)
