# SPDX-License-Identifier: Apache-2.0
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
    assert kinds["valve"]["params"] == ["Cd", "A_bleed", "D_seat", "A_channel", "K", "scale_channel", "y_max", "d_h"]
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
    V0, V1, A = 1.0e-5, 2.0e-5, 1.0e-4  # m3, m3, m2 (node 0 is squeezed by the rod)
    tau_target = 0.01  # s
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
    t_r, dx = 1e-4, 1e-5  # a 10 um push in 0.1 ms, then hold
    S.advance(t_r, 0.0, dx / t_r, dx / t_r)
    pt = S.point
    dp0 = pt.p[0] - pt.p[1]
    assert dp0 > 1e5  # ~1.5e5 Pa: the push is far faster than tau
    ts = t_r + np.arange(1, 501) * 1e-4  # five time constants, every sample checked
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


# ---- the TTX head-valve kinds: needle, poppet, check ---------------------------
# Each against its closed form (core/src/elements/<kind>.c, docs/theory.md
# "Head valves"), evaluated here in numpy:
#   g(dp) = dp / (dp^2 + dp_t^2)^(1/4),  Q = Cd A_open(dp) sqrt(2/rho) g(dp),
# with rho the mean of the two node densities of the oil law (as the core takes it).

P_TO = 5.0e5  # Pa, downstream pressure of every check


def _two_nodes():
    P = _core.Params()
    P.set("T_oil", P.get("T_ref"))  # rho0 = rho_ref, beta = beta_ref, dp_scale = 1
    P.set("F_coulomb", 0.0)
    P.add_node(1e-5, 0.0)
    P.add_node(2e-5, 0.0)
    return P


def _rho(P, p):
    rho0, beta, a0 = P.get("rho_ref"), P.get("beta_ref"), P.get("alpha0")
    pa, pv = P.get("p_atm"), P.get("p_vap")
    va, vb = (1 + pa / beta) / rho0, 1 / (rho0 * beta)
    vc = a0 / ((1 - a0) * rho0) * (pa - pv)
    return 1.0 / (va - vb * p + vc / (p - pv))


def _g(dp, dpt):
    return dp / (dp * dp + dpt * dpt) ** 0.25


def _ramp(u, eps, top):
    """The C1 piecewise-quadratic ramp 0 .. top with corners over +-eps."""
    u = np.asarray(u, dtype=float)
    return np.select(
        [u <= -eps, u < eps, u <= top - eps, u < top + eps],
        [0.0, (u + eps) ** 2 / (4 * eps), u, top - (top + eps - u) ** 2 / (4 * eps)],
        top,
    )


def _flows(P, dps):
    q, lift = zip(*(P.element_flow(0, P_TO + dp, P_TO) for dp in dps))
    return np.array(q), np.array(lift)


def _rb(P, dps):
    return 0.5 * (_rho(P, P_TO + dps) + _rho(P, P_TO))


NEEDLE = {"Cd": 0.7, "area_m2": 4.0e-6, "dp_transition_Pa": 2.5e5}
POPPET = {
    "Cd": 0.7,
    "seat_diameter_m": 8e-3,
    "preload_N": 5.0,
    "spring_rate_N_per_m": 1.6e4,
    "max_lift_m": 2e-3,
    "ramp_Pa": 5e3,
    "dp_transition_Pa": 2.5e5,
}
CHECK = {"Cd": 0.7, "area_m2": 2e-5, "crack_pressure_Pa": 1e4, "ramp_Pa": 5e3}


def test_head_valve_kinds_are_in_the_table_with_si_spec_names():
    kinds = {k["name"]: k for k in _core.kind_table()}
    assert kinds["needle"]["params"] == list(NEEDLE) and kinds["needle"]["units"] == ["1", "m2", "Pa"]
    assert kinds["poppet"]["params"] == list(POPPET)
    assert kinds["poppet"]["units"] == ["1", "m", "N", "N/m", "m", "Pa", "Pa"]
    assert kinds["check"]["params"] == list(CHECK) and kinds["check"]["units"] == ["1", "m2", "Pa", "Pa"]
    assert not any(kinds[k]["has_table"] for k in ("needle", "poppet", "check"))


def test_needle_matches_the_regularised_orifice_both_ways():
    P = _two_nodes()
    P.add_element(0, 1, "needle", NEEDLE)
    P.finalize()
    dps = np.linspace(-4.0e5, 4.0e5, 801)  # both directions, through dp = 0
    q, lift = _flows(P, dps)
    want = NEEDLE["Cd"] * NEEDLE["area_m2"] * np.sqrt(2 / _rb(P, dps)) * _g(dps, NEEDLE["dp_transition_Pa"])
    err = np.max(np.abs(q - want)) / np.max(np.abs(want))
    assert err < 1e-14, err  # measured 4.3e-16 (the same formula, rounding only)
    assert np.all(lift == 0.0)
    # the limits the law is built for: laminar slope at 0, orifice law for |dp| >> dp_t
    rho = _rho(P, P_TO)
    slope = (P.element_flow(0, P_TO + 1.0, P_TO)[0] - P.element_flow(0, P_TO - 1.0, P_TO)[0]) / 2.0
    lam = NEEDLE["Cd"] * NEEDLE["area_m2"] * np.sqrt(2 / rho) / np.sqrt(NEEDLE["dp_transition_Pa"])
    assert abs(slope / lam - 1) < 1e-10  # measured 4.0e-12
    big = 1e3 * NEEDLE["dp_transition_Pa"]
    q_big = P.element_flow(0, P_TO + big, P_TO)[0]
    orifice = NEEDLE["Cd"] * NEEDLE["area_m2"] * np.sqrt(2 * big / (0.5 * (_rho(P, P_TO + big) + rho)))
    assert abs(q_big / orifice - 1) < 3e-7  # (1 + 1e-6)^(-1/4) - 1 = -2.5e-7; measured -2.5e-7


def _poppet_lift(dps):
    As = np.pi * POPPET["seat_diameter_m"] ** 2 / 4
    k = POPPET["spring_rate_N_per_m"]
    u = (dps * As - POPPET["preload_N"]) / k
    return _ramp(u, POPPET["ramp_Pa"] * As / k, POPPET["max_lift_m"])


def test_poppet_matches_its_force_balance_and_orifice_law():
    P = _two_nodes()
    P.add_element(0, 1, "poppet", POPPET)
    P.finalize()
    As = np.pi * POPPET["seat_diameter_m"] ** 2 / 4
    p_crack = POPPET["preload_N"] / As  # 99.5 kPa
    p_full = p_crack + POPPET["max_lift_m"] * POPPET["spring_rate_N_per_m"] / As  # 736 kPa
    dps = np.concatenate(
        [
            np.linspace(-2e5, 1.2e6, 1401),
            p_crack + np.linspace(-2, 2, 81) * POPPET["ramp_Pa"],
            p_full + np.linspace(-2, 2, 81) * POPPET["ramp_Pa"],
        ]
    )
    q, lift = _flows(P, dps)
    y = _poppet_lift(dps)
    want = (
        POPPET["Cd"]
        * np.pi
        * POPPET["seat_diameter_m"]
        * y
        * np.sqrt(2 / _rb(P, dps))
        * _g(dps, POPPET["dp_transition_Pa"])
    )
    assert np.max(np.abs(lift - y)) < 1e-17  # measured 6.5e-19 (m)
    err = np.max(np.abs(q - want)) / np.max(np.abs(want))
    assert err < 1e-14, err  # measured 3.6e-16
    # one-way: shut below the cracking pressure less the ramp, full lift above p_full + ramp
    assert np.all(q[dps < (p_crack - POPPET["ramp_Pa"]) * (1 - 1e-12)] == 0.0)
    assert np.all(lift[dps >= p_full + POPPET["ramp_Pa"]] == POPPET["max_lift_m"])


def test_check_valve_opens_from_its_crack_pressure_over_the_ramp():
    P = _two_nodes()
    P.add_element(0, 1, "check", CHECK)
    P.finalize()
    pc, w = CHECK["crack_pressure_Pa"], CHECK["ramp_Pa"]
    dps = np.concatenate([np.linspace(-1e5, 3e5, 801), pc + np.linspace(-0.5, 1.5, 201) * w])
    q, lift = _flows(P, dps)
    s = np.clip((dps - pc) / w, 0.0, 1.0)
    f = np.where(s < 0.5, 2 * s * s, 1 - 2 * (1 - s) ** 2)
    want = CHECK["Cd"] * CHECK["area_m2"] * f * np.sqrt(2 / _rb(P, dps)) * _g(dps, w)
    err = np.max(np.abs(q - want)) / np.max(np.abs(want))
    assert err < 1e-14, err  # measured 4.4e-16
    D = np.sqrt(4 * CHECK["area_m2"] / np.pi)
    assert np.max(np.abs(lift - f * D / 4)) < 1e-18  # measured 6.8e-21 (m)
    assert np.all(q[dps <= pc] == 0.0)


@pytest.mark.parametrize(
    "kind, spec, dps, tol",
    [
        # measured: needle 1.4e-7, poppet 2.5e-6, check 1.8e-4 (the difference's
        # truncation where its 1.5 Pa step crosses a corner of the 5 kPa ramps, whose
        # second derivative jumps: C1, not C2)
        ("needle", NEEDLE, np.linspace(-4e5, 4e5, 161), 1e-6),
        (
            "poppet",
            POPPET,
            np.concatenate([np.linspace(-1e5, 1.2e6, 131), 99472.0 + np.linspace(-1.5, 1.5, 31) * 5e3]),
            1e-5,
        ),
        ("check", CHECK, np.concatenate([np.linspace(-5e4, 2e5, 126), 1e4 + np.linspace(-0.4, 1.4, 37) * 5e3]), 1e-3),
    ],
)
def test_head_valve_jacobian_matches_a_central_difference(kind, spec, dps, tol):
    """The model's analytic d(mdot)/dm (through d/d(dp), d/d(rb) and dp/dm of the
    oil law) against a central difference of its right-hand side in each node mass."""
    P = _two_nodes()
    P.add_element(0, 1, kind, spec)
    P.finalize()
    Js, fds = [], []
    for dp in dps:
        y = np.array([P.node_mass(0, P_TO + dp, 0.0), P.node_mass(1, P_TO, 0.0), 0.0])
        J = P.jacobian(0.0, 0.0, y)
        for j in range(2):
            h = 1e-9 * y[j]  # moves that node's pressure by ~1.5 Pa
            yp, ym = y.copy(), y.copy()
            yp[j] += h
            ym[j] -= h
            fds.append((P.rhs(0.0, 0.0, yp)[0][:2] - P.rhs(0.0, 0.0, ym)[0][:2]) / (2 * h))
            Js.append(J[:2, j])
    Js, fds = np.array(Js), np.array(fds)
    err = np.max(np.abs(Js - fds)) / np.max(np.abs(Js))
    assert err < tol, (kind, err)  # relative to the kind's largest entry


@pytest.mark.parametrize(
    "kind, spec, corners",
    [
        (
            "poppet",
            POPPET,
            [5.0 / (np.pi * 16e-6) + c * 5e3 for c in (-1, 1)]
            + [5.0 / (np.pi * 16e-6) + 2e-3 * 1.6e4 / (np.pi * 16e-6) + c * 5e3 for c in (-1, 1)],
        ),
        ("check", CHECK, [1e4, 1.25e4, 1.5e4]),
    ],
)
def test_head_valve_flow_and_slope_are_continuous_at_the_ramp_corners(kind, spec, corners):
    P = _two_nodes()
    P.add_element(0, 1, kind, spec)
    P.finalize()
    w = spec["ramp_Pa"]
    for c in corners:
        # the slope scale near the corner: the largest slope within two ramp widths
        grid = c + np.linspace(-2, 2, 801) * w
        qg = np.array([P.element_flow(0, P_TO + g, P_TO)[0] for g in grid])
        ref = np.max(np.abs(np.diff(qg) / np.diff(grid)))
        d = 1e-3  # Pa either side of the corner
        q = [P.element_flow(0, P_TO + c + o, P_TO)[0] for o in (-2 * d, -d, d, 2 * d)]
        slope_l, slope_r = (q[1] - q[0]) / d, (q[3] - q[2]) / d
        # value: no jump beyond what the slope carries over 2 d
        assert abs(q[2] - q[1]) <= 2 * d * ref * 1.05
        # slope: C1, the one-sided slopes agree to the curvature times d
        # (curvature ~ ref / w: ~ ref d / w = 2e-7 ref; measured at most 6.4e-7 ref)
        assert abs(slope_l - slope_r) <= 1e-5 * ref, (c, slope_l, slope_r, ref)


@pytest.mark.parametrize(
    "kind, key, value, message",
    [
        (
            "needle",
            "area_m2",
            -1e-6,
            "needle 0: Cd = 0.7 and dp_transition_Pa = 250000 must be positive, area_m2 = -1e-06 non-negative",
        ),
        ("needle", "dp_transition_Pa", 0.0, "needle 0: .*must be positive"),
        ("poppet", "preload_N", -1.0, "poppet 0: preload_N = -1 must be non-negative"),
        ("poppet", "spring_rate_N_per_m", 0.0, "poppet 0: Cd, seat_diameter_m, spring_rate_N_per_m"),
        ("poppet", "ramp_Pa", 1e9, "poppet 0: ramp_Pa = 1e\\+09 spans a lift of"),
        ("check", "area_m2", 0.0, "check 0: Cd = 0.7, area_m2 = 0 and ramp_Pa = 5000 must be positive"),
        ("check", "crack_pressure_Pa", -5.0, "check 0: crack_pressure_Pa = -5 must be non-negative"),
    ],
)
def test_head_valve_kinds_reject_impossible_values_with_one_line(kind, key, value, message):
    spec = dict({"needle": NEEDLE, "poppet": POPPET, "check": CHECK}[kind], **{key: value})
    P = _two_nodes()
    P.add_element(0, 1, kind, spec)
    with pytest.raises(_core.CoreError, match=message):
        P.finalize()


def test_head_valve_kinds_round_trip_through_the_text_form():
    P = _two_nodes()
    P.add_node(1e-5, 0.0)
    P.add_element(0, 1, "needle", NEEDLE)
    P.add_element(1, 2, "poppet", POPPET)
    P.add_element(2, 0, "check", CHECK)
    P.finalize()
    Q = _core.Params.from_text(P.to_text())
    assert Q.to_text() == P.to_text()
    for k, dp in ((0, 3e5), (1, 4e5), (2, 1.3e4)):
        assert Q.element_flow(k, P_TO + dp, P_TO) == P.element_flow(k, P_TO + dp, P_TO)
