# SPDX-License-Identifier: Apache-2.0
"""Seal friction whose Coulomb level grows with the pressure behind the seal.

See docs/theory.md, "Seal friction":

    F_c(p) = F_coulomb + F_coulomb_per_Pa smax(p_j - p_atm),
    smax(g) = 0 (g <= -w), (g + w)^2 / (4 w) (|g| < w), g (g >= w),   w = 1e4 Pa,

j = friction_node, with the presliding model dz/dt = v - |v|_e z / z_c,
z_c = F_c / k, F_friction = k z + c dz/dt + c_v v.  Expected numbers: that
closed form at rest with z at its sliding limit, the sliding steady state
F -> F_c(p) v / |v|_e, a central difference of the model (Jacobian), and the
invariant that the term is skipped when off.
"""

import numpy as np
import pytest

from damperlab import Damper, _core, signals

W = 1.0e4  # Pa, DL_FRICTION_P_CORNER in core/src/internal.h
F0, MU = 20.0, 1.16e-5  # N and N/Pa (1.16 N/bar)


def _smax(g):
    return np.where(g <= -W, 0.0, np.where(g < W, (g + W) ** 2 / (4 * W), g))


def _params(node="rebound", per_pa=MU, f0=F0):
    d = Damper.load("damper_b", {"friction.coulomb_N": f0})
    P = _core.Params.from_text(d.compile().to_text())
    P.set("F_coulomb_per_Pa", per_pa)
    P.set("friction_node", d.network_template.nodes.index(node))
    P.finalize()
    return d, P


def test_at_the_sliding_limit_the_deflection_rate_and_force_are_the_closed_form():
    """Z at its limit z_c(p) = F_c(p)/k: F_friction = +-F_c(p) and
    dz/dt = v -+ |v|_e, which holds only if the core's z_c is F_c(p)/k."""
    d, P = _params()
    j = int(P.get("friction_node"))
    k, pa, ve = P.get("k_presliding"), P.get("p_atm"), P.get("v_eps")
    N = P.n_nodes
    for x0 in np.linspace(-0.02, 0.02, 9):  # the gas pressure moves with the extension
        y = P.equilibrium(x0)
        p_j = P.rhs(x0, 0.0, y)[1].p[j]
        Fc = F0 + MU * _smax(p_j - pa)
        assert Fc > F0 + 5.0  # the pressure term is really there (gas preload)
        for sign in (1.0, -1.0):
            y[N] = sign * Fc / k
            for v in (0.0, 1e-4, -0.3):
                yd, pt = P.rhs(x0, v, y)
                # measured 1.1e-16 and 1.4e-16 relative
                assert pt.F_friction == pytest.approx(sign * Fc, rel=1e-14)
                assert yd[N] == pytest.approx(v - sign * np.sqrt(v * v + ve * ve), rel=1e-14)


def test_the_corner_of_the_pressure_term_is_the_stated_quadratic():
    """Near p_j = p_atm the level follows smax: the seal node's oil mass is set
    so that its pressure sits at each point of the corner, and the level is read
    back from the deflection rate at v = 0, dz/dt = -v_eps z k / F_c."""
    d, P = _params()
    j, N = int(P.get("friction_node")), P.n_nodes
    k, pa, ve = P.get("k_presliding"), P.get("p_atm"), P.get("v_eps")
    y = P.equilibrium(0.0)
    y[N] = 1e-5
    for g in np.linspace(-2 * W, 2 * W, 41):
        y[j] = P.node_mass(j, pa + g, 0.0)
        yd, pt = P.rhs(0.0, 0.0, y)
        Fc_model = -ve * y[N] * k / yd[N]
        Fc = F0 + MU * _smax(pt.p[j] - pa)
        assert Fc_model == pytest.approx(Fc, rel=1e-14)  # measured 2.2e-16


def test_sliding_friction_follows_the_rebound_pressure():
    # a slow stroke: after a reversal z settles at z_c v/|v|_e within a few z_c
    # (0.2-0.3 mm) of travel, then F_friction = F_c(p_R) v / sqrt(v^2 + v_eps^2) up to
    # the lag of z behind a moving z_c (about dF_c/dx z_c)
    d, P = _params()
    j = int(P.get("friction_node"))
    s = signals.sine(10, 2, 1, samples_per_cycle=400)
    arrays, st = _core.simulate(P, s.t, s.x, s.v, rtol=1e-6, atol_p=1.0)
    assert st["rc"] == 0
    v, ve = s.v, P.get("v_eps")
    Fc = F0 + MU * _smax(arrays["p"][:, j] - P.get("p_atm"))
    # sliding: 3 mm (over 10 z_c) from each reversal, and past the start from z = 0
    sliding = (np.abs(s.x) < 7e-3) & (s.t > 0.05)
    want = Fc * v / np.sqrt(v * v + ve * ve)
    err = np.max(np.abs(arrays["F_friction"][sliding] - want[sliding]))
    assert err < 0.5, err  # N; measured 0.16
    # the rebound pressure does load it: the level varies over the cycle by more than 1 N
    assert np.ptp(Fc[sliding]) > 1.0


def test_friction_row_of_the_jacobian_matches_a_central_difference():
    d, P = _params()
    N, j = P.n_nodes, int(P.get("friction_node"))
    k = P.get("k_presliding")
    y = P.equilibrium(0.005)
    y[N] = 0.6 * F0 / k  # presliding: z between the limits
    worst = 0.0
    for v in (-0.3, -1e-3, 0.0, 2e-3, 0.5):
        J = P.jacobian(0.005, v, y)
        fd = np.empty(N + 1)
        for i in range(N + 1):
            h = 1e-7 * y[i]
            yp, ym = y.copy(), y.copy()
            yp[i] += h
            ym[i] -= h
            fd[i] = (P.rhs(0.005, v, yp)[0][N] - P.rhs(0.005, v, ym)[0][N]) / (2 * h)
        assert J[N, j] != 0.0 and all(J[N, i] == 0.0 == fd[i] for i in range(N) if i != j)
        worst = max(worst, abs(J[N, j] / fd[j] - 1), abs(J[N, N] / fd[N] - 1))
    assert worst < 1e-7, worst  # measured 3.0e-9 (the difference's truncation)


def test_off_the_pressure_term_costs_nothing_and_changes_nothing():
    # invariant: friction_node set with F_coulomb_per_Pa = 0 is the run without it, bit for bit
    d = Damper.load("damper_b")
    s = signals.sine(8, 30, 3)
    P0 = d.compile()
    a0, _ = _core.simulate(P0, s.t, s.x, s.v)
    _, P1 = _params(per_pa=0.0, f0=P0.get("F_coulomb"))
    a1, _ = _core.simulate(P1, s.t, s.x, s.v)
    for key in a0:
        assert np.array_equal(a0[key], a1[key], equal_nan=True), key


@pytest.mark.parametrize(
    "scalars, message",
    [
        ({"friction_node": 7.0}, "friction_node = 7 must be -1 or a node index below 3"),
        ({"friction_node": 0.5}, "friction_node = 0.5 must be -1 or a node index below 3"),
        ({"F_coulomb_per_Pa": -1e-6}, "F_coulomb_per_Pa must be non-negative"),
        (
            {"F_coulomb_per_Pa": 1e-5, "friction_node": 0.0, "F_coulomb": 0.0},
            "F_coulomb_per_Pa > 0 needs F_coulomb > 0",
        ),
    ],
)
def test_impossible_friction_scalars_get_one_line(scalars, message):
    P = _core.Params.from_text(Damper.load("damper_b").compile().to_text())
    for k, v in scalars.items():
        P.set(k, v)
    with pytest.raises(_core.CoreError, match=message):
        P.finalize()


def test_pressure_loaded_friction_from_the_definition():
    d = Damper.load("damper_b", {"friction.coulomb_N_per_bar": 1.16})
    assert d.compile().get("F_coulomb_per_Pa") == pytest.approx(1.16e-5, rel=1e-15)
