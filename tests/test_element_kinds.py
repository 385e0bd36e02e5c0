"""Element kinds through the core's kind table, end to end from Python.

The test kind ``linear`` (core/src/elements/linear.c, a laminar resistance
Q = G (p_from - p_to)) reaches Python only through the kind table
(``_core.Params.add_element``): no Python code names it.  Two closed liquid
nodes joined only by it relax exponentially,
    d(p0 - p1)/dt = -(p0 - p1) / tau,  tau = V0 V1 / ((V0 + V1) G beta_eff),
with beta_eff = -v / (dv/dp) from the oil law
    v(p) = va - vb p + vc / (p - p_vap),  va = (1 + p_atm/beta)/rho0,
    vb = 1/(rho0 beta),  vc = alpha0 / ((1 - alpha0) rho0) (p_atm - p_vap)
(linearised: rho dp/dm = beta_eff / V for a rigid node, and mdot = rho Q).
"""


import numpy as np
import pytest

from damperlab import _core


def test_kind_table_lists_the_shipped_kinds_with_their_spec_names():
    kinds = {k["name"]: k for k in _core.kind_table()}
    assert kinds["valve"]["params"] == ["Cd", "A_bleed", "D_seat", "A_channel", "K", "scale_channel",
                                        "y_max", "d_h"]
    assert kinds["valve"]["has_table"] and not kinds["gap"]["has_table"]
    assert kinds["gap"]["params"] == ["D", "b", "l", "wall_sign"]
    assert kinds["linear"]["params"] == ["G"] and kinds["linear"]["units"] == ["m3/(s.Pa)"]
    assert [k["tag"] for k in _core.kind_table()] == list(range(1, len(kinds) + 1))


def test_add_element_rejects_unknown_kinds_and_spec_names():
    P = _core.Params()
    P.add_node(1e-5, 0.0)
    P.add_node(1e-5, 0.0)
    with pytest.raises(KeyError, match="unknown element kind 'orifice'"):
        P.add_element(0, 1, "orifice", {})
    with pytest.raises(KeyError, match="missing G"):
        P.add_element(0, 1, "linear", {})
    with pytest.raises(KeyError, match="unknown H"):
        P.add_element(0, 1, "linear", {"G": 1e-13, "H": 1.0})
    with pytest.raises(ValueError, match="takes no table"):
        P.add_element(0, 1, "linear", {"G": 1e-13}, table=([0.0], [0.0]))
    P.add_element(0, 1, "linear", {"G": -1.0})
    with pytest.raises(_core.CoreError, match="linear 0: conductance G must be finite and non-negative"):
        P.finalize()


def _oil_beta_eff(P, p):
    """-v / (dv/dp) of the oil law at pressure p (T_oil = T_ref: rho0 = rho_ref, beta = beta_ref)."""
    rho0, beta, a0 = P.get("rho_ref"), P.get("beta_ref"), P.get("alpha0")
    pa, pv = P.get("p_atm"), P.get("p_vap")
    va, vb = (1 + pa / beta) / rho0, 1 / (rho0 * beta)
    vc = a0 / ((1 - a0) * rho0) * (pa - pv)
    v = va - vb * p + vc / (p - pv)
    dv = -vb - vc / (p - pv) ** 2
    return -v / dv


def test_linear_resistance_relaxes_with_the_closed_form_time_constant():
    V0, V1, A = 1.0e-5, 2.0e-5, 1.0e-4       # m3, m3, m2 (node 0 is squeezed by the rod)
    tau_target = 0.01                          # s
    P = _core.Params()
    P.set("T_oil", P.get("T_ref"))
    P.set("alpha0", 1e-9)  # nearly gas-free: beta_eff varies by 1e-4 over the run, the relaxation is linear
    P.set("F_coulomb", 0.0)
    P.set("x_min", -0.01)
    P.set("x_max", 0.01)
    P.add_node(V0, -A)
    P.add_node(V1, 0.0)
    beta = P.get("beta_ref")
    G = V0 * V1 / ((V0 + V1) * beta * tau_target)
    assert P.add_element(0, 1, "linear", {"G": G}) == 0
    P.finalize()
    # round trip through the text form: the kind is written and read by name
    assert _core.Params.from_text(P.to_text()).to_text() == P.to_text()

    S = _core.Solver(P, rtol=1e-7, atol_p=1e-2)
    t_r, dx = 1e-4, 1e-5                       # a 10 um push in 0.1 ms, then hold
    S.advance(t_r, 0.0, dx / t_r, dx / t_r)
    pt = S.point
    dp0 = pt.p[0] - pt.p[1]
    assert dp0 > 1e5                           # ~1.5e5 Pa: the push is far faster than tau
    ts = t_r + np.arange(1, 501) * 1e-4        # five time constants, every sample checked
    dps, pm = [], []
    for t in ts:
        S.advance(t, dx, 0.0, 0.0)
        pt = S.point
        dps.append(pt.p[0] - pt.p[1])
        pm.append(0.5 * (pt.p[0] + pt.p[1]))
    p_end = pm[-1]
    tau = V0 * V1 / ((V0 + V1) * G * _oil_beta_eff(P, p_end))
    got = np.array(dps) / dp0
    want = np.exp(-(ts - t_r) / tau)
    err = np.max(np.abs(got - want))
    # measured 1.41e-5: the linearisation (beta_eff moves by ~1e-4 between the two
    # nodes' pressures) plus the integrator at rtol 1e-7; a 1 % error in tau gives 3.7e-3
    assert err < 4e-5, err
