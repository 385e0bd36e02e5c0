# SPDX-License-Identifier: Apache-2.0
"""Tests of damperlab.metrics against closed forms."""

import math

import numpy as np
import pytest

from damperlab import metrics


def _circle(n=1000, R=0.02, S=500.0, cx=0.01, cF=-100.0):
    th = 2 * np.pi * np.arange(n) / n  # full turns, no repeated end point
    return th, cx + R * np.cos(th), cF + S * np.sin(th)


def test_mae_rmse_closed_forms():
    th, x, F = _circle()
    # constant offset d: MAE = RMSE = d
    assert metrics.mae(F + 7.0, F) == pytest.approx(7.0)
    assert metrics.rmse(F + 7.0, F) == pytest.approx(7.0)
    # error e sin(th) over whole periods: MAE = 2e/pi, RMSE = e/sqrt(2)
    e = 30.0
    Fm = F + e * np.sin(th)
    assert metrics.mae(Fm, F) == pytest.approx(2 * e / np.pi, rel=1e-5)
    assert metrics.rmse(Fm, F) == pytest.approx(e / math.sqrt(2), rel=1e-12)
    with pytest.raises(ValueError):
        metrics.mae(F[:-1], F)


def test_radial_sd_identical_is_zero():
    th, x, F = _circle()
    assert metrics.radial_sd(x, F, x, F) == 0.0
    assert metrics.compare(x, F, x, F) == {"mae_N": 0.0, "rmse_N": 0.0, "radial_sd": 0.0}


def test_radial_sd_scaled_circle():
    # a circle scaled by k about the measured centre: normalised radii 0.5 and 0.5 k,
    # so x_i = 0.5 (k - 1) is constant and its standard deviation is 0 (eq. 23 removes
    # the mean), while MAE is not
    th, x, F = _circle()
    k = 1.3
    xm, Fm = 0.01 + k * (x - 0.01), -100.0 + k * (F + 100.0)
    assert metrics.radial_sd(xm, Fm, x, F) == pytest.approx(0.0, abs=1e-12)
    assert np.allclose(metrics.radial_deviation(xm, Fm, x, F), 0.5 * (k - 1))
    assert metrics.mae(Fm, F) > 0


def test_radial_sd_wavy_circle_closed_form():
    # model radius modulated: r_model = 0.5 (1 + eps cos 2th), r_meas = 0.5, so
    # x_i = 0.5 eps cos 2th and SD = 0.5 eps / sqrt(2) over whole periods
    th, x, F = _circle()
    eps = 0.08
    g = 1 + eps * np.cos(2 * th)
    xm, Fm = 0.01 + g * (x - 0.01), -100.0 + g * (F + 100.0)
    assert metrics.radial_sd(xm, Fm, x, F) == pytest.approx(0.5 * eps / math.sqrt(2), rel=1e-12)
    # invariance: the same curves in mm and kN give the same SD (normalised by ranges)
    assert metrics.radial_sd(xm * 1e3, Fm / 1e3, x * 1e3, F / 1e3) == pytest.approx(0.5 * eps / math.sqrt(2), rel=1e-12)


def test_radial_sd_needs_ranges():
    with pytest.raises(ValueError, match="vary"):
        metrics.radial_sd(np.zeros(5), np.arange(5.0), np.zeros(5), np.arange(5.0))


def test_loop_area_polygon_closed_form():
    # N points on the ellipse x = A sin th, F = B cos th, closed: the trapezoid sum is
    # the polygon's area, (N/2) A B sin(2 pi / N); clockwise (dissipating) -> positive
    A, B, N = 0.015, 800.0, 50
    th = 2 * np.pi * np.arange(N) / N
    x, F = A * np.sin(th), B * np.cos(th)
    assert metrics.loop_area(x, F) == pytest.approx(N / 2 * A * B * np.sin(2 * np.pi / N), rel=1e-12)
    assert metrics.loop_area(x[::-1], F[::-1]) == pytest.approx(-metrics.loop_area(x, F))


def test_loop_area_linear_damper():
    # F = c v on x = A sin(wt): W = pi c A^2 w per cycle (closed form)
    c, A, f = 1500.0, 0.01, 2.0
    w = 2 * np.pi * f
    t = np.arange(2001) / (2000 * f)
    x, v = A * np.sin(w * t), A * w * np.cos(w * t)
    assert metrics.loop_area(x, c * v) == pytest.approx(np.pi * c * A**2 * w, rel=1e-5)
    # a constant (gas) force adds nothing over a closed cycle
    assert metrics.loop_area(x, c * v - 150.0) == pytest.approx(np.pi * c * A**2 * w, rel=1e-5)


def test_peak_forces_by_direction():
    t = np.linspace(0, 1, 1001)
    v = np.cos(2 * np.pi * t)
    F = np.where(v > 0, 2000 * v, 600 * v) - 100
    pk = metrics.peak_forces(F, v)
    assert pk["rebound_N"] == pytest.approx(1900)
    assert pk["compression_N"] == pytest.approx(-700, rel=1e-5)
    assert metrics.peak_forces(F) == {"rebound_N": F.max(), "compression_N": F.min()}
    lm = metrics.loop_measures(np.sin(2 * np.pi * t) / (2 * np.pi), F, v)
    assert lm["peak_velocity_m_s"] == pytest.approx(1.0)
    assert lm["loop_area_J"] > 0
