"""The lumped self-heating model (docs/theory.md, section 4b): C dT/dt = P_diss - hA (T - T_amb).

Expected numbers come from invariants (energy into heat), the closed-form steady state
of a first-order lag, and the Walther viscosity law through the two definition points.
"""

import numpy as np
import pytest

from damperlab import Damper, signals


def heated(C, hA, T_amb=20.0):
    return Damper.load("damper_b", {"thermal.heat_capacity_J_per_K": C, "thermal.heat_transfer_W_per_K": hA,
                                    "thermal.ambient_temperature_degC": T_amb})


def test_off_by_default_and_identical():
    # invariant: with C = 0 the temperature is no state and the run is the same as before
    d = Damper.load("damper_b")
    assert d.compile().n_states == 4
    s = signals.sine(8, 30, 3)
    r = d.simulate(s.t, s.x, s.v)
    assert np.all(r.T == pytest.approx(293.15))


def test_all_dissipated_energy_heats_the_oil_without_cooling():
    # invariant: with hA = 0, C (T_end - T_0) equals the dissipated energy E_diss
    C = 500.0
    d = heated(C, 0.0)
    assert d.compile().n_states == 5
    s = signals.sine(15, 6, 20)
    r = d.simulate(s.t, s.x, s.v)
    dT = r.T[-1] - r.T[0]
    assert dT > 0
    assert C * dT == pytest.approx(r.E_diss[-1], rel=0.01)


def test_steady_state_temperature_is_the_first_order_lag():
    # closed form: a first-order lag settles at T_amb + mean(P_diss) / hA; with the time
    # constant C/hA = 0.5 s and 10 s of 6 Hz running, the last second is in steady state
    C, hA = 25.0, 50.0
    d = heated(C, hA)
    s = signals.sine(15, 6, 60)
    r = d.simulate(s.t, s.x, s.v)
    last = s.t >= s.t[-1] - 1.0
    T_ss = 293.15 + np.mean(r.P_diss[last]) / hA
    assert np.mean(r.T[last]) == pytest.approx(T_ss, abs=0.02 * (T_ss - 293.15))


def test_at_rest_the_oil_relaxes_to_ambient_as_a_first_order_lag():
    # closed form: with P_diss ~ 0 (damper at rest), C dT/dt = -hA (T - T_amb) gives
    # T(t) = T_amb + (T0 - T_amb) exp(-hA t / C); oil at 20 degC, ambient 60 degC, C/hA = 0.5 s.
    # The only heat at rest comes from the oil pushed through the valves by its own thermal
    # expansion; a lag driven by P_diss <= P_max stays within P_max / hA of the closed form.
    C, hA, T0, T_amb = 25.0, 50.0, 293.15, 333.15
    d = heated(C, hA, T_amb=60.0)
    t = np.linspace(0.0, 2.0, 401)
    r = d.simulate(t, np.zeros_like(t), np.zeros_like(t))
    ref = T_amb + (T0 - T_amb) * np.exp(-hA * t / C)
    p_max = np.abs(r.P_diss).max()
    assert p_max < 0.01 * hA * (T_amb - T0)
    assert np.abs(r.T - ref).max() <= p_max / hA + 1e-3


def test_hot_oil_fades_the_low_speed_damping():
    # Walther law (the definition's 40/100 degC points): the viscosity falls as the oil heats,
    # so laminar leakage grows and the low-speed force falls (fade); at rest the gas force
    # rises with the gas temperature (isochoric gas law, p ~ T)
    cold = Damper.load("damper_b")
    hot = Damper.load("damper_b", {"oil.temperature_degC": 80.0, "gas.fill_temperature_degC": 20.0})
    s = signals.sine(15, 1, 3)
    rc = cold.simulate(s.t, s.x, s.v)
    rh = hot.simulate(s.t, s.x, s.v)
    k = slice(len(s.t) // 3 * 2, None)
    assert np.ptp(rh.F[k]) < np.ptp(rc.F[k])
    ratio = (hot.static_pressure(0) - 101325) / (cold.static_pressure(0) - 101325)
    p0 = 6.0e5 + 101325                         # damper_b.toml: 6 bar gauge at 20 degC
    assert ratio == pytest.approx((p0 * 353.15 / 293.15 - 101325) / (p0 - 101325), rel=1e-3)


def test_heated_damper_fmu_has_the_temperature_state(tmp_path):
    # FMPy's validator on the FMU of a self-heating damper, and its ME state list
    import shutil
    if shutil.which("cc") is None:
        pytest.skip("no C compiler to build the FMU")
    validation = pytest.importorskip("fmpy.validation")
    from fmpy import read_model_description

    from damperlab import fmu
    path = fmu.export(heated(500.0, 5.0), tmp_path / "hot.fmu", fmi_version=2)
    assert validation.validate_fmu(str(path)) == []
    md = read_model_description(str(path))
    states = [d.variable.derivative.name for d in md.derivatives]
    assert len(states) == 5 and states[-1] == "T_state"   # 3 node masses, friction, temperature
    assert "oil_temperature" in {v.name for v in md.modelVariables}
    # the ambient is the FMU input T_ambient (K), and dT/dt depends on it (C dT/dt = ... + hA T_amb)
    tamb = [v for v in md.modelVariables if v.name == "T_ambient"]
    assert [(v.causality, v.unit, float(v.start)) for v in tamb] == [("input", "K", 293.15)]
    assert "T_ambient" in {v.name for v in md.derivatives[-1].dependencies}
