# SPDX-License-Identifier: Apache-2.0
r"""Accuracy metrics and loop measures (thesis 3.6; docs/theory.md, section 9).

All functions take sampled curves as arrays of equal length, compared point by
point (the model driven by the measured displacement, on the same time grid).

- :func:`mae`, :func:`rmse`: force errors in N.
- :func:`radial_sd`: the normalised radial deviation of the force-displacement
  loop, thesis eq. 23 made exact (docs/theory.md, section 9).
- :func:`compare`: the three together, as the ``compare`` command reports them.
- :func:`loop_area`, :func:`peak_forces`, :func:`loop_measures`: energy per
  cycle and peak forces of one loop.
"""

from __future__ import annotations

import numpy as np

__all__ = ["mae", "rmse", "radial_sd", "radial_deviation", "compare", "loop_area", "peak_forces", "loop_measures"]


def _pair(a, b, what="F_model and F_meas"):
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    if a.shape != b.shape:
        raise ValueError(f"{what} must have the same shape, got {a.shape} and {b.shape}")
    if a.size == 0:
        raise ValueError(f"{what} are empty")
    return a, b


def mae(F_model, F_meas) -> float:
    r"""Mean absolute error, N: :math:`\frac1N\sum_i |F_{model,i} - F_{meas,i}|`."""
    a, b = _pair(F_model, F_meas)
    return float(np.mean(np.abs(a - b)))


def rmse(F_model, F_meas) -> float:
    r"""Root-mean-square error, N: :math:`\sqrt{\frac1N\sum_i (F_{model,i} - F_{meas,i})^2}`."""
    a, b = _pair(F_model, F_meas)
    return float(np.sqrt(np.mean((a - b) ** 2)))


def radial_deviation(x_model, F_model, x_meas, F_meas):
    r"""Pointwise radial differences ``x_i`` of the normalised F-x loops.

    1. Normalise both curves by the *measured* ranges and centre:

       .. math::

          \hat x = \frac{x - c_x}{R_x},\quad \hat F = \frac{F - c_F}{R_F},\qquad
          R_x = \max x_{meas} - \min x_{meas},\;
          c_x = \tfrac12(\max x_{meas} + \min x_{meas})

       (same for F), so the measured loop fills the square ``[-1/2, 1/2]^2``.
    2. Polar radius about the measured centre (the origin after step 1):
       :math:`r = \sqrt{\hat x^2 + \hat F^2}`.
    3. :math:`x_i = r_{model,i} - r_{meas,i}`.

    Returns
    -------
    ndarray
        ``x_i`` (dimensionless).
    """
    xm, xd = _pair(x_model, x_meas, "x_model and x_meas")
    Fm, Fd = _pair(F_model, F_meas)
    if xm.shape != Fm.shape:
        raise ValueError("x_model and F_model must have the same shape")
    (x_hi, x_lo), (F_hi, F_lo) = (xd.max(), xd.min()), (Fd.max(), Fd.min())
    Rx, RF = x_hi - x_lo, F_hi - F_lo
    if not (Rx > 0 and RF > 0):
        raise ValueError(
            "the measured displacement and force must both vary (their ranges normalise the radial deviation)"
        )
    cx, cF = 0.5 * (x_hi + x_lo), 0.5 * (F_hi + F_lo)
    r_mod = np.hypot((xm - cx) / Rx, (Fm - cF) / RF)
    r_meas = np.hypot((xd - cx) / Rx, (Fd - cF) / RF)
    return r_mod - r_meas


def radial_sd(x_model, F_model, x_meas, F_meas) -> float:
    r"""Normalised radial standard deviation of the F-x loop (thesis eq. 23, corrected).

    .. math::

        SD = \sqrt{\frac1N \sum_i (x_i - \bar x)^2}

    with ``x_i`` from :func:`radial_deviation` (population standard deviation,
    ``1/N`` as in eq. 23).  The value is dimensionless; the thesis printed it
    scaled (198 for the FVC, 116 for its model), so compare ratios, e.g. to the
    FVC on the same data, not absolute numbers.
    """
    return float(np.std(radial_deviation(x_model, F_model, x_meas, F_meas)))


def compare(x_model, F_model, x_meas, F_meas) -> dict:
    """All accuracy metrics of a model run against a measured (or reference) run.

    Returns
    -------
    dict
        ``{"mae_N", "rmse_N", "radial_sd"}`` as plain floats (JSON-ready).
    """
    return {
        "mae_N": mae(F_model, F_meas),
        "rmse_N": rmse(F_model, F_meas),
        "radial_sd": radial_sd(x_model, F_model, x_meas, F_meas),
    }


def loop_area(x, F, close=True) -> float:
    r"""Loop integral :math:`\oint F\,dx`, J, by the trapezoid rule.

    .. math::

        W = \sum_{i} \tfrac12 (F_i + F_{i+1})(x_{i+1} - x_i)

    With ``close=True`` the closing segment from the last sample back to the
    first is included, so for a closed polygon the result is exactly its
    signed area (positive when the loop is run clockwise in the x-F plane,
    i.e. the damper dissipates: force above on the extension stroke).  For
    whole recorded cycles the closing segment is negligible.
    """
    x, F = _pair(x, F, "x and F")
    W = 0.5 * np.sum((F[1:] + F[:-1]) * np.diff(x))
    if close and x.size > 1:
        W += 0.5 * (F[0] + F[-1]) * (x[0] - x[-1])
    return float(W)


def peak_forces(F, v=None) -> dict:
    """Peak force per direction, N.

    Without ``v``: ``rebound_N = max F`` and ``compression_N = min F``.  With
    ``v``: the maximum of F over samples with ``v > 0`` (rebound stroke) and
    the minimum over ``v < 0`` (compression stroke); ``nan`` when a direction
    has no samples.
    """
    F = np.asarray(F, dtype=float)
    if v is None:
        return {"rebound_N": float(F.max()), "compression_N": float(F.min())}
    v = np.asarray(v, dtype=float)
    if v.shape != F.shape:
        raise ValueError("F and v must have the same shape")
    reb, com = v > 0, v < 0
    return {
        "rebound_N": float(F[reb].max()) if reb.any() else float("nan"),
        "compression_N": float(F[com].min()) if com.any() else float("nan"),
    }


def loop_measures(x, F, v=None) -> dict:
    """Loop area and peaks of one run.

    Returns
    -------
    dict
        ``loop_area_J`` (:func:`loop_area`), ``peak_force_rebound_N``,
        ``peak_force_compression_N`` (:func:`peak_forces`, by stroke direction
        when ``v`` is given), ``peak_velocity_m_s`` (``max |v|``, when given),
        ``stroke_m`` (``max x - min x``).
    """
    pk = peak_forces(F, v)
    out = {
        "loop_area_J": loop_area(x, F),
        "peak_force_rebound_N": pk["rebound_N"],
        "peak_force_compression_N": pk["compression_N"],
        "stroke_m": float(np.ptp(np.asarray(x, float))),
    }
    if v is not None:
        out["peak_velocity_m_s"] = float(np.max(np.abs(np.asarray(v, float))))
    return out
