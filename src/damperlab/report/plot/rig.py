# SPDX-License-Identifier: Apache-2.0
"""Rig figures: time histories, transmissibility from the sweep, spectra.

Drawing only: every number comes from :mod:`damperlab.vehicle.rig`.
"""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from .loops import save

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
    for ax, yl in zip(
        axs,
        (
            "body heave acc. (m/s2)",
            f"tyre load {corner} (N)",
            f"damper force {corner} (N)",
            f"damper extension {corner} (mm)",
        ),
    ):
        ax.set_ylabel(yl, fontsize=8)
        ax.grid(alpha=0.3)
    axs[0].legend(fontsize=8)
    axs[-1].set_xlabel("time (s)")
    return save(fig, path)


def transmissibility(curves: dict, path, corner="RL"):
    """Body and wheel transmissibility (displacement over post displacement), one line per run.

    ``curves`` maps a label to :func:`damperlab.vehicle.rig.transmissibility` of that run.
    """
    fig, axs = plt.subplots(1, 2, figsize=(11, 4))
    for k, (lab, c) in enumerate(curves.items()):
        st = _STYLES[k % len(_STYLES)]
        axs[0].loglog(c["body_f_hz"], np.abs(c["body"]), st, label=lab)
        axs[1].loglog(c["wheel_f_hz"], np.abs(c["wheel"]), st, label=lab)
    axs[0].set_title("body heave / post", fontsize=9)
    axs[1].set_title(f"wheel {corner} / post", fontsize=9)
    for ax in axs:
        ax.set_xlabel("frequency (Hz)")
        ax.grid(alpha=0.3, which="both")
    axs[0].set_ylabel("|transmissibility|")
    axs[0].legend(fontsize=8)
    return save(fig, path)


def spectra(curves: dict, path, corner="RL"):
    """Power spectral densities of body acceleration and tyre load, one line per run.

    ``curves`` maps a label to :func:`damperlab.vehicle.rig.spectra` of that run.
    """
    fig, axs = plt.subplots(1, 2, figsize=(11, 4))
    for k, (lab, c) in enumerate(curves.items()):
        st = _STYLES[k % len(_STYLES)]
        axs[0].semilogy(c["f_hz"], c["body_acceleration"], st, lw=0.9, label=lab)
        axs[1].semilogy(c["f_hz"], c["tyre_load"], st, lw=0.9, label=lab)
    axs[0].set_ylabel("PSD body acc. ((m/s2)2/Hz)")
    axs[1].set_ylabel(f"PSD tyre load {corner} (N2/Hz)")
    for ax in axs:
        ax.set_xlim(0, 30)
        ax.set_xlabel("frequency (Hz)")
        ax.grid(alpha=0.3)
    axs[0].legend(fontsize=8)
    return save(fig, path)
