# SPDX-License-Identifier: Apache-2.0
"""The twin-tube model and its integrator: invariants, closed forms, an independent solver.

Every expected number names its source: an invariant of the equations (oil mass,
energy), a closed form (gas law at rest, the quasi-static valve curve), or an
independent integrator (scipy's Radau on the core's own right-hand side).
"""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from damperlab import Damper, dyno, metrics, signals
from damperlab.model import P_ATM


@pytest.fixture(scope="module")
def damper_b():
    return Damper.load("damper_b")


@pytest.fixture(scope="module")
def program_b(damper_b):
    return dyno.run(damper_b, progress=False)


def run(d, amp, f, pos="mid", **kw):
    return dyno.run_sine(d, dyno.RunSpec(0, amp, f, pos), **kw)


# ---------------------------------------------------------------- invariants
def test_oil_mass_conserved_over_table1(program_b):
    # invariant: oil moves between chambers only through flow elements, so the total mass
    # changes by round-off only: at most eps per step (measured: 0.02 eps * steps, 7.4e-15
    # over 2251 steps at worst)
    for r in program_b.runs:
        assert r.summary["oil_mass_drift_rel"] <= np.finfo(float).eps * r.result.stats["n_steps"], r.name


def test_energy_balance_over_recorded_cycles(program_b):
    # invariant: over periodic cycles the loop integral of F dx equals the energy
    # dissipated in valves, leakage and friction, to the integrator's accuracy
    # (measured 2.4e-4 at worst over table 1 at the default tolerances)
    for r in program_b.runs:
        assert abs(r.summary["energy_balance_rel_error"]) < 1e-3, r.name


@pytest.mark.parametrize("x0_mm", [-60.0, 0.0, 40.0])
def test_force_at_rest_is_gas_force(damper_b, x0_mm):
    # closed form: at rest F = -(p_gas - p_atm) A_rod; the gas follows p V^n = const with the
    # reservoir gas volume V_G0 + A_rod x0 (incompressible oil; tolerance covers oil compression)
    d = damper_b
    g = d.geometry
    data = d.definition.data
    p0 = data["gas"]["preload_bar_gauge"] * 1e5 + P_ATM
    n = data["gas"]["polytropic_exponent"]
    x0 = x0_mm * 1e-3
    p = p0 * (g.V_gas0 / (g.V_gas0 + g.A_rod * x0)) ** n
    F_closed = -(p - P_ATM) * g.A_rod
    assert d.gas_force(x0) == pytest.approx(F_closed, rel=2e-3)
    if x0 == 0.0:
        # at the reference position the gas pressure is the stated preload exactly
        assert d.gas_force(0.0) == pytest.approx(-(p0 - P_ATM) * g.A_rod, rel=1e-9)


def test_at_rest_the_model_stays_at_rest(damper_b):
    # invariant: with x = const and v = 0 the equilibrium is a fixed point
    t = np.linspace(0, 0.5, 51)
    r = damper_b.simulate(t, np.full_like(t, 0.01), np.zeros_like(t))
    assert np.ptp(r.F) < 1e-6 * abs(r.F[0])
    assert r.F[0] == pytest.approx(damper_b.gas_force(0.01), rel=1e-9)


def test_low_frequency_loop_collapses_to_quasi_static_curve(damper_b):
    # closed form: at 0.05 Hz the flows are fixed by the kinematics (incompressible limit);
    # the quasi-static curve inverts the valve laws. Compared at every sample away from the
    # reversals, where the friction's presliding transition is not quasi-static. Run at
    # rtol 1e-5 so that the integrator's error does not hide in the comparison: at the default
    # tolerances it is 1.96 % of this small force (~115 N); at rtol 1e-5 and 1e-7 the
    # difference is 0.19 % (measured), the model's own compressibility at 0.05 Hz.
    r = run(damper_b, 45, 0.05, settle_cycles=1, cycles=1, samples_per_cycle=400, rtol=1e-5, atol_bar=1e-4)
    v, x, F = r.v, r.x, r.F
    idx = np.flatnonzero(np.abs(v) > 0.3 * np.abs(v).max())
    Fqs = np.array([damper_b.quasi_static_force([v[i]], x=x[i])[0] for i in idx])
    err = np.max(np.abs(F[idx] - Fqs))
    assert err < 0.003 * np.abs(F).max(), err  # measured 0.0019 * max |F|


def test_tolerance_halving_changes_peaks_less_than_accuracy(damper_b):
    # convergence: halving rtol and atol changes the peak forces by less than the stated
    # accuracy of the default tolerances (0.5 % of the peak force)
    for amp, f in [(8, 30), (15, 6)]:
        a = run(damper_b, amp, f)
        rt, at = damper_b.tolerances()
        b = run(damper_b, amp, f, rtol=rt / 2, atol_bar=at / 2)
        peak = max(a.summary["peak_force_rebound_N"], -a.summary["peak_force_compression_N"])
        for k in ("peak_force_rebound_N", "peak_force_compression_N"):
            assert abs(a.summary[k] - b.summary[k]) < 0.005 * peak


def test_output_sampling_does_not_change_the_answer(damper_b):
    # invariant: results do not depend on the output sampling beyond the stated accuracy
    a = run(damper_b, 8, 30, samples_per_cycle=100)
    b = run(damper_b, 8, 30, samples_per_cycle=400)
    k = np.searchsorted(b.t, a.t)  # b's samples at a's sample times
    np.testing.assert_allclose(b.t[k], a.t, rtol=0, atol=1e-12)
    Fb = b.F[k]
    peak = np.abs(a.F).max()
    assert np.sqrt(np.mean((a.F - Fb) ** 2)) < 0.005 * peak


RMS_REL_MEASURED = {"rodas4": 6.7e-6, "ros23": 7.15e-4}  # RMS / peak against Radau, as this test prints


@pytest.mark.parametrize("method", ["rodas4", "ros23"])
def test_independent_integrator_radau_30hz(damper_b, method):
    # independent solver: scipy Radau on the core's right-hand side and Jacobian at rtol 1e-9;
    # the force history agrees within 3x the measured RMS difference over the last cycle
    # (RMS_REL_MEASURED), for both of the core's integrators
    d = damper_b.with_overrides({"solver.method": method})
    P = d.compile()
    A, f = 8e-3, 30.0
    w = 2 * math.pi * f
    cycles = 3
    sig = signals.sine(8, 30, cycles, samples_per_cycle=200)
    ours = d.simulate(sig.t, sig.x, sig.v)

    def xin(t):
        return A * math.sin(w * t), A * w * math.cos(w * t)

    def rhs(t, y):
        x, v = xin(t)
        return P.rhs(x, v, y)[0]

    def jac(t, y):
        x, v = xin(t)
        return P.jacobian(x, v, y)

    y0 = P.equilibrium(0.0)
    scale = np.abs(y0) + 1e-12
    sol = solve_ivp(
        lambda t, z: rhs(t, z * scale) / scale,
        (0, sig.t[-1]),
        y0 / scale,
        method="Radau",
        t_eval=sig.t,
        rtol=1e-9,
        atol=1e-12,
        jac=lambda t, z: jac(t, z * scale) * scale[None, :] / scale[:, None],
    )
    assert sol.success
    F_ref = np.array([P.rhs(*xin(t), sol.y[:, k] * scale)[1].F for k, t in enumerate(sig.t)])
    last = sig.t >= sig.t[-1] - 1 / f
    peak = np.abs(F_ref[last]).max()
    rms = np.sqrt(np.mean((ours.F[last] - F_ref[last]) ** 2))
    print(f"30 Hz / 8 mm, {method}: RMS difference to Radau {rms:.4f} N = {rms / peak:.5%} of peak")
    assert rms < 3 * RMS_REL_MEASURED[method] * peak


# ---------------------------------------------------------------- physics the thesis saw
def fv_loop_area(r):
    return abs(metrics.loop_area(r.v, r.F))


def test_hysteresis_grows_with_frequency_at_equal_peak_velocity(program_b):
    # thesis 2.1 / fig. 2.3: compressibility opens the F-v loop at high frequency.
    # Runs 2 (4 mm @ 30 Hz) and 4 (8 mm @ 15 Hz) have the same peak velocity, 0.754 m/s.
    runs = {r.spec.number: r for r in program_b.runs}
    assert runs[2].summary["peak_velocity_m_s"] == pytest.approx(runs[4].summary["peak_velocity_m_s"])
    assert fv_loop_area(runs[2]) > 1.3 * fv_loop_area(runs[4])


def test_high_and_low_positions_differ_through_gas(program_b, damper_b):
    # thesis table 1 runs 15/16: the high position has more gas volume, so a lower gas force;
    # the mean force shifts with the gas force at the two positions (closed form: gas law above)
    runs = {r.spec.number: r for r in program_b.runs}
    hi, lo = runs[15], runs[16]
    shift = np.mean(hi.F) - np.mean(lo.F)
    gas_shift = hi.summary["gas_force_N"] - lo.summary["gas_force_N"]
    assert gas_shift > 0
    assert shift > 0.5 * gas_shift
    assert hi.summary["min_pressure_bar"] != pytest.approx(lo.summary["min_pressure_bar"], rel=0.05)


def test_more_entrained_gas_more_hysteresis(damper_b):
    # thesis 5.3 / fig. 5.36: raising the gas volume fraction increases the hysteresis at 30 Hz
    base = run(damper_b, 8, 30)
    more = run(damper_b.with_overrides({"oil.entrained_gas_fraction": 0.02}), 8, 30)
    assert fv_loop_area(more) > 1.2 * fv_loop_area(base)


def test_fvc_reproduces_low_frequency_and_misses_30hz(program_b):
    # thesis 1.1 / table 3: a table built from the model's own sine runs by the peak-velocity
    # method reproduces it at low frequency and misses it at 30 Hz (hysteresis)
    runs = {r.spec.number: r for r in program_b.runs}
    low = runs[11]  # 45 mm @ 3 Hz, 0.85 m/s
    peak_low = np.abs(low.F).max()
    assert low.summary["fvc_vs_model"]["rmse_N"] < 0.02 * peak_low
    # equal peak velocity: run 2 (30 Hz) against run 4 (15 Hz)
    assert runs[2].summary["fvc_vs_model"]["radial_sd"] > 1.5 * runs[4].summary["fvc_vs_model"]["radial_sd"]
    assert runs[3].summary["fvc_vs_model"]["radial_sd"] > 3 * low.summary["fvc_vs_model"]["radial_sd"]


def test_no_pressure_below_vapour_pressure_under_cavitation(damper_b):
    # docs/theory.md, section 2: pressures never fall below the vapour pressure. A tiny gas preload and a
    # fast stroke make the compression chamber cavitate in rebound.
    d = damper_b.with_overrides({"gas.preload_bar_gauge": 0.0})
    r = run(d, 30, 15)
    p_vap = d.definition.data["oil"]["vapour_pressure_bar"] * 1e5
    assert r.result.cavitation.any()
    assert r.result.p_min > p_vap
    assert np.all(np.isfinite(r.F))


def test_result_to_pandas_has_units(damper_b):
    r = run(damper_b, 15, 6, cycles=1, settle_cycles=0)
    df = r.result.to_pandas()
    for col in ("time_s", "displacement_mm", "force_N", "p_rebound_bar", "lift_piston_rebound_mm"):
        assert col in df.columns
    assert len(df) == len(r.result.t)


def test_long_lift_table_is_simplified_with_a_stated_error():
    # a lift table longer than the core holds (DL_MAX_TABLE) is simplified by Douglas-Peucker;
    # the warning states the largest lift error, which the test recomputes (closed form: the
    # interpolation error of the kept rows against the full table)
    from damperlab import _core
    from damperlab.model import _table_for_core

    dp = np.linspace(0, 100e5, 1001)
    y = 1e-3 * np.sqrt(dp / 100e5)
    with pytest.warns(UserWarning, match="simplified") as w:
        dps, ys = _table_for_core(dp, y, name="test")
    assert len(dps) <= _core.MAX_TABLE and dps[0] == 0 and dps[-1] == dp[-1]
    err = np.max(np.abs(np.interp(dp, dps, ys) - y))
    stated = float(str(w[0].message).split("largest lift error ")[1].split(" um")[0]) * 1e-6
    assert err == pytest.approx(stated, abs=1e-9)
    assert err < 1e-3 * 1e-3  # under 1 um on a 1 mm lift
