# SPDX-License-Identifier: Apache-2.0
"""Tests of the shim-stack solver.

Every expected number names its source: the published Timoshenko table
(tests/data copy), an exact closed form, or an exact identity.
"""

import csv
import json
import math
from pathlib import Path

import numpy as np
import pytest

from damperlab import shimstack as ss
from damperlab.errors import DefinitionError
from damperlab.shimstack import contact, plate

DATA = Path(__file__).parent / "data" / "timoshenko_table3_cases7_8.csv"
EXAMPLE = Path(__file__).parents[1] / "dampers" / "stacks" / "example_stack.toml"
E_GPA, NU = 206.0, 0.3


def table_rows():
    with open(DATA) as fh:
        lines = [ln for ln in fh if not ln.startswith("#")]
    return [dict(r) for r in csv.DictReader(lines)]


def single(a_over_b, a_mm=10.0, t_mm=0.2, **kw):
    """One shim, OD 2a, clamp 2b, pressure over the whole free annulus, seat at the edge."""
    b_mm = a_mm / a_over_b
    d = {
        "clamp_diameter_mm": 2 * b_mm,
        "seat_diameter_mm": 2 * a_mm,
        "young_modulus_GPa": E_GPA,
        "poisson_ratio": NU,
        "shims": [{"od_mm": 2 * a_mm, "thickness_mm": t_mm, "count": kw.pop("count", 1)}],
    }
    d.update(kw)
    return ss.parse_stack(d)


def edge_compliance(stack, n_elements=ss.DEFAULT_ELEMENTS):
    """FE deflection at the seat radius per unit ring load there (m/N).

    The seat row of C is -e_seat, so (K^-1 C^T)[seat, seat] = -K^-1[seat, seat].
    """
    M = plate.plate_model(stack, n_elements)
    return -M.Y[M.seat_dof, int(np.flatnonzero(M.kind == 1)[0])]


# --- one plate: Timoshenko & Woinowsky-Krieger Table 3 ---------------------


@pytest.mark.parametrize(
    "row", [r for r in table_rows() if r["case"] == "7"], ids=lambda r: f"case7_a/b={r['a_over_b']}"
)
def test_case7_uniform_pressure(row):
    # source: Timoshenko & Woinowsky-Krieger Table 3 case 7 (tests/data copy):
    # w_max = k1 q a^4/(E t^3), sigma_max = k2 q a^2/t^2; within 1.5 % (file header)
    ab = float(row["a_over_b"])
    a, t, E, q = 10e-3, 0.2e-3, E_GPA * 1e9, 1e5
    st = single(ab)
    w = float(ss.lift_table(st, q).lift(q))
    k1 = w * E * t**3 / (q * a**4)
    assert k1 == pytest.approx(float(row["k1"]), rel=0.015)
    # stress at the clamp, sigma_r = 6 M_r / t^2 (Hermite moments converge
    # more slowly than deflections: checked on a finer mesh)
    r, sr, _ = ss.bending_stresses(st, q, n_elements=96)[0]
    k2 = np.max(np.abs(sr)) * t**2 / (q * a**2)
    assert k2 == pytest.approx(float(row["k2"]), rel=0.015)


@pytest.mark.parametrize(
    "row", [r for r in table_rows() if r["case"] == "8"], ids=lambda r: f"case8_a/b={r['a_over_b']}"
)
def test_case8_edge_ring_load(row):
    # source: Timoshenko & Woinowsky-Krieger Table 3 case 8 (tests/data copy):
    # w_max = k1 P a^2/(E t^3), sigma_max = k2 P/t^2
    ab = float(row["a_over_b"])
    a, t, E = 10e-3, 0.2e-3, E_GPA * 1e9
    k1 = edge_compliance(single(ab)) * E * t**3 / a**2
    assert k1 == pytest.approx(float(row["k1"]), rel=0.015)
    # k2 from the exact closed form (the FE stress API takes dp, not a ring load)
    _, sig = ss.closed_form_annular_plate(a, a / ab, t, E, NU, P=1.0)
    assert sig * t**2 == pytest.approx(float(row["k2"]), rel=0.015)


def test_fe_matches_exact_closed_form():
    # source: exact Kirchhoff solution (closed_form_annular_plate, derived in docs/shimstack.md)
    a, t, E, q = 10e-3, 0.2e-3, E_GPA * 1e9, 1e5
    for ab in (1.25, 2.0, 5.0):
        w_exact, _ = ss.closed_form_annular_plate(a, a / ab, t, E, NU, q=q)
        assert ss.lift_table(single(ab), q).lift(q) == pytest.approx(w_exact, rel=1e-5)


def test_refinement_convergence_rate():
    # source: exact closed form; cubic Hermite elements, the deflection error
    # falls as h^4 asymptotically: observed rates 3.5, 3.8, 3.9 for
    # n = 2 -> 4 -> 8 -> 16; asserted: every rate > 3.3, the last in [3.7, 4.3]
    a, t, E, q = 10e-3, 0.2e-3, E_GPA * 1e9, 1e5
    st = single(3.0)
    w_exact, _ = ss.closed_form_annular_plate(a, a / 3.0, t, E, NU, q=q)
    errs = []
    for n in (2, 4, 8, 16):
        w = float(ss.lift_table(st, q, n_elements=n).lift(q))
        errs.append(abs(w - w_exact) / w_exact)
    rates = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    assert np.all(np.diff(errs) < 0)
    assert np.all(rates > 3.3) and 3.7 < rates[-1] < 4.3, rates


# --- stacks ----------------------------------------------------------------

BASE = {
    "clamp_diameter_mm": 10.0,
    "seat_diameter_mm": 20.0,
    "port_inner_diameter_mm": 12.0,
    "port_outer_diameter_mm": 18.0,
    "young_modulus_GPa": E_GPA,
    "poisson_ratio": NU,
}


def mk(shims, **kw):
    d = dict(BASE)
    d.update(kw)
    d["shims"] = shims
    return ss.parse_stack(d)


@pytest.mark.parametrize("n", [2, 3, 5])
def test_identical_shims_lift_one_nth(n):
    # source: exact identity for a frictionless stack of n identical plates:
    # n times as stiff as one (PROVENANCE.md; thesis eq. 20 as the check)
    one = float(ss.lift_table(mk([{"od_mm": 22, "thickness_mm": 0.2}]), 10e5).lift(10e5))
    lt = ss.lift_table(mk([{"od_mm": 22, "thickness_mm": 0.2, "count": n}]), 10e5)
    assert float(lt.lift(10e5)) == pytest.approx(one / n, rel=1e-9)
    assert len(lt.breakpoints_Pa) == 0  # no contact change
    shapes = ss.deflected_shapes(mk([{"od_mm": 22, "thickness_mm": 0.2, "count": n}]), 10e5)
    for _r, w in shapes[1:]:  # all edges move together (eq. 20)
        assert np.allclose(w, shapes[0][1], rtol=1e-9, atol=1e-15)


def test_pyramid_between_bounds_and_contact_set():
    # source: bounds by monotonicity of stiffness (adding shims stiffens, a
    # smaller shim is softer than a full one)
    dp = 10e5
    pyr = mk([{"od_mm": od, "thickness_mm": 0.2} for od in (22, 20, 18, 16)])
    lt = ss.lift_table(pyr, dp)
    y = float(lt.lift(dp))
    y_one = float(ss.lift_table(mk([{"od_mm": 22, "thickness_mm": 0.2}]), dp).lift(dp))
    y_four = float(ss.lift_table(mk([{"od_mm": 22, "thickness_mm": 0.2, "count": 4}]), dp).lift(dp))
    assert y_four < y < y_one
    assert lt.contact_sets[0] == ((0, 1), (1, 2), (2, 3))
    assert all(len(v) > 0 for v in lt.contact_radii_m[0].values())


def test_crossover_gap_closes_and_stiffens():
    # crossover 0.1 mm: the face shim is soft until it touches the backing shim
    xo = mk(
        [{"od_mm": 22, "thickness_mm": 0.15}, {"od_mm": 13, "thickness_mm": 0.1}, {"od_mm": 22, "thickness_mm": 0.2}]
    )
    lt = ss.lift_table(xo, 50e5)
    assert len(lt.breakpoints_Pa) >= 1
    slopes = np.diff(lt.lift_m) / np.diff(lt.dp_Pa)
    assert slopes[-1] < 0.8 * slopes[0]
    assert (0, 2) not in lt.contact_sets[0] and (0, 2) in lt.contact_sets[-1]


def test_table_is_exact_against_direct_solves():
    # source: the LCP solved afresh (NNLS) at arbitrary dp must equal the table
    st = ss.load_stack_file(EXAMPLE)
    lt = ss.lift_table(st)
    M = plate.plate_model(st)
    rng = np.random.default_rng(0)
    for dp in np.concatenate([rng.uniform(0, 200e5, 15), lt.breakpoints_Pa[:5]]):
        w, _ = contact.solve_state(M, dp)
        y = max(w[M.seat_dof] - st.seat_preload_m, 0.0)
        assert float(lt.lift(dp)) == pytest.approx(y, rel=1e-6, abs=1e-12)


def test_stop_clips_exactly():
    # source: definition of the stop (max_lift_mm) and linearity before it
    free = ss.lift_table(mk([{"od_mm": 22, "thickness_mm": 0.2}]), 50e5)
    slope = free.lift_m[-1] / free.dp_Pa[-1]
    st = mk([{"od_mm": 22, "thickness_mm": 0.2}], max_lift_mm=0.3)
    lt = ss.lift_table(st, 50e5)
    assert lt.breakpoints_Pa[0] == pytest.approx(0.3e-3 / slope, rel=1e-9)
    assert np.all(lt.lift(np.linspace(lt.breakpoints_Pa[0], 80e5, 7)) == 0.3e-3)
    assert lt.on_stop[-1]
    assert np.max(lt.lift(np.linspace(0, 50e5, 101))) == 0.3e-3


@pytest.mark.parametrize("n", [1, 3])
def test_spring_crack_pressure_closed_form(n):
    # closed form: spring ring at the seat radius = outer edge, pressure over
    # the whole annulus.  While closed the seat holds w(a) = 0, so the seat
    # force is R = F - dp f_q/f_P and the stack cracks at
    #   dp_crack = F / A_eff,  A_eff = f_q / f_P = a^2 k1_case7 / k1_case8
    # (f_q: edge deflection per unit pressure, f_P: per unit edge ring load,
    # both exact from closed_form_annular_plate; both scale as 1/n, so A_eff
    # is the same for n identical shims).  The spring rate does not enter
    # because w = 0 at the spring radius until crack.
    a, b, t, E = 10e-3, 5e-3, 0.2e-3, E_GPA * 1e9
    F = 40.0
    fq, _ = ss.closed_form_annular_plate(a, b, t, E, NU, q=1.0)
    fP, _ = ss.closed_form_annular_plate(a, b, t, E, NU, P=1.0)
    crack = F / (fq / fP)
    st = single(2.0, count=n, spring={"rate_N_per_mm": 20.0, "preload_N": F, "diameter_mm": 20.0})
    lt = ss.lift_table(st, 3 * crack)
    # n = 1: exact to FE accuracy (1e-5); n = 3: the ring loads pass between
    # shims as element-wise contact pressure, 5e-5 off at 24 elements (mesh-convergent)
    assert lt.breakpoints_Pa[0] == pytest.approx(crack, rel=1e-5 if n == 1 else 2e-4)
    assert np.all(lt.lift(np.linspace(0, lt.breakpoints_Pa[0], 20)) == 0.0)
    assert lt.seat_closed[0] and not lt.seat_closed[-1]
    assert float(lt.lift(1.5 * crack)) > 0


def test_dished_seat_crack_pressure_closed_form():
    # closed form: seat raised by delta at the edge: the seat force vanishes
    # when dp * f_q = delta, i.e. dp_crack = delta / f_q (f_q exact, as above)
    a, b, t, E = 10e-3, 5e-3, 0.2e-3, E_GPA * 1e9
    fq, _ = ss.closed_form_annular_plate(a, b, t, E, NU, q=1.0)
    st = single(2.0, preload_mm=0.05)
    lt = ss.lift_table(st, 20e5)
    assert lt.breakpoints_Pa[0] == pytest.approx(0.05e-3 / fq, rel=1e-5)
    assert float(lt.lift(0.5 * lt.breakpoints_Pa[0])) == 0.0


def test_bleed_area_and_flow_area():
    st = ss.load_stack_file(EXAMPLE)
    assert st.bleed_area_m2 == pytest.approx(0.5e-6)
    res = ss.evaluate(EXAMPLE, dp_bar=[0.5, 10, 150])
    assert res["lift_mm"][0] == 0.0
    # flow area = bleed + pi D_seat y (definition), clipped at the stop
    for y, A in zip(res["lift_mm"], res["flow_area_mm2"]):
        assert A == pytest.approx(0.5 + math.pi * 20.0 * y)
    assert max(res["lift_mm"]) <= 0.6
    json.dumps(res)
    assert set(res) >= {"dp_bar", "lift_mm", "flow_area_mm2", "breakpoints_bar", "max_stress_MPa", "warnings"}


def test_yield_warning():
    st = mk([{"od_mm": 22, "thickness_mm": 0.1}], yield_stress_MPa=100)
    with pytest.warns(UserWarning, match="take a set"):
        sig, msgs = ss.max_stress(st, 10e5, return_warnings=True)
    assert sig[0] > 100e6 and len(msgs) == 1 and "stack.shims[0]" in msgs[0]


def test_damper_file_valve_selection(tmp_path):
    body = (
        EXAMPLE.read_text()
        .split("[stack]", 1)[1]
        .replace("[stack.", "[valves.rebound.stack.")
        .replace("[[stack.", "[[valves.rebound.stack.")
    )
    f = tmp_path / "damper.toml"
    f.write_text(
        "[valves.rebound.stack]" + body + "\n[valves.comp.stack]\nclamp_diameter_mm = 10.0\n"
        "seat_diameter_mm = 18.0\nyoung_modulus_GPa = 206.0\npoisson_ratio = 0.3\n"
        "[[valves.comp.stack.shims]]\nod_mm = 20.0\nthickness_mm = 0.2\n"
    )
    r = ss.evaluate(f, valve="rebound", dp_bar=[5])
    assert r["lift_mm"] == pytest.approx(ss.evaluate(EXAMPLE, dp_bar=[5])["lift_mm"])
    with pytest.raises(DefinitionError, match="rebound, comp|comp, rebound"):
        ss.evaluate(f, dp_bar=[5])
    with pytest.raises(DefinitionError, match="did you mean 'rebound'"):
        ss.evaluate(f, valve="rebund", dp_bar=[5])


def test_plot(tmp_path):
    from damperlab.report.plot.stack import plot_stack

    st = ss.load_stack_file(EXAMPLE)
    out = plot_stack(st, ss.lift_table(st), tmp_path / "s.png", [2, 10])
    assert Path(out).stat().st_size > 1000


# --- the fast tracer (tableau pivoting) against the first tracer ------------
# The benchmark stacks (benchmarks/bench_shimstack.py loads the same files).
STACK_DIR = Path(__file__).resolve().parents[1] / "dampers" / "stacks"
BENCH_STACKS = {
    "tapered": "tapered10.toml",
    "tapered+spring+stop": "tapered10_spring_stop.toml",
    "orifice+crossover+spring+stop": "orifice_crossover_spring_stop10.toml",
}


def _bench_stack(name):
    st = ss.load_stack_file(STACK_DIR / BENCH_STACKS[name])
    return st, plate.plate_model(st)


@pytest.mark.parametrize("name", list(BENCH_STACKS))
def test_fast_tracer_matches_reference_tracer(name):
    # source: the first tracer (_trace_reference, a fresh solve of G_AA at
    # every event) computes the same exact piecewise-linear table; at random
    # dp and at both tables' breakpoints within 1e-9 relative (plus 1e-11 of
    # the largest lift for points where y itself is ~0, at the crack point)
    st, M = _bench_stack(name)
    new = contact._trace(M, 200e5)
    ref = contact._trace_reference(M, 200e5)
    rng = np.random.default_rng(2)
    dp = np.concatenate([rng.uniform(0, 200e5, 300), ref.breakpoints_Pa, new.breakpoints_Pa])
    y_ref = ref.lift(dp)
    np.testing.assert_allclose(new.lift(dp), y_ref, rtol=1e-9, atol=1e-11 * np.max(y_ref, initial=1e-3))
    # the crack pressure and the pressure where the stop is reached
    for tab in (new, ref):
        assert tab.dp_Pa[0] == 0.0 and tab.dp_Pa[-1] == 200e5
    if ref.seat_closed[0]:
        assert new.seat_closed[0]
        assert new.dp_Pa[1] == pytest.approx(ref.dp_Pa[1], rel=1e-9)
    assert bool(new.on_stop[-1]) == bool(ref.on_stop[-1])
    if ref.on_stop[-1]:
        assert new.dp_Pa[-2] == pytest.approx(ref.dp_Pa[-2], rel=1e-9)
    assert len(new.contact_sets) == len(new.dp_Pa) - 1 == len(new.contact_radii_m)


@pytest.mark.parametrize("name", list(BENCH_STACKS))
def test_fast_tracer_against_direct_solves(name):
    # source: the LCP solved afresh (NNLS, _lcp) at arbitrary dp, an
    # independent check.  solve_state re-solves with a larger shift when NNLS
    # on the semi-definite G (seat and stop rows) returns a non-solution (seen on
    # the orifice stack at 63.1 bar: a seat force of 4e4 N and a negative gap),
    # so every direct solve must now be a valid LCP solution.
    st, M = _bench_stack(name)
    lt = contact._trace(M, 200e5)
    f_ref = 200e5 * math.pi * (st.port_outer_radius_m**2 - st.port_inner_radius_m**2)
    if st.spring is not None:
        f_ref += st.spring.preload_N
    tol_s = 1e-8 * f_ref * np.diag(M.G)
    rng = np.random.default_rng(3)
    n_ok = 0
    for dp in np.concatenate(
        [rng.uniform(0, 200e5, 30), [63.12e5], lt.breakpoints_Pa[:: max(1, len(lt.breakpoints_Pa) // 10)]]
    ):
        w, lam = contact.solve_state(M, dp)
        s = M.G @ lam - (M.q0 + dp * M.q1)
        assert not (np.any(s < -tol_s) or np.any((lam > 1e-8 * f_ref) & (s > tol_s))), dp
        n_ok += 1
        y = max(w[M.seat_dof] - st.seat_preload_m, 0.0)
        if st.max_lift_m is not None:
            y = min(y, st.max_lift_m)
        assert float(lt.lift(dp)) == pytest.approx(y, rel=1e-6, abs=1e-12)
    assert n_ok >= 25


@pytest.mark.parametrize(
    "stack",
    [
        lambda: ss.load_stack_file(EXAMPLE),
        lambda: mk([{"od_mm": od, "thickness_mm": 0.2} for od in (22, 20, 18, 16)]),
        lambda: mk(
            [
                {"od_mm": 22, "thickness_mm": 0.15},
                {"od_mm": 13, "thickness_mm": 0.1},
                {"od_mm": 22, "thickness_mm": 0.2},
            ]
        ),
        lambda: single(2.0, count=3, spring={"rate_N_per_mm": 20.0, "preload_N": 40.0, "diameter_mm": 20.0}),
    ],
    ids=["example", "pyramid", "crossover", "spring"],
)
def test_fast_tracer_same_contact_history_as_reference(stack):
    # on stacks without ties the two tracers pass the same events: the same
    # segments, contact sets and radii, seat/stop flags
    st = stack()
    M = plate.plate_model(st)
    new, ref = contact._trace(M, 200e5), contact._trace_reference(M, 200e5)
    np.testing.assert_allclose(new.dp_Pa, ref.dp_Pa, rtol=1e-9)
    np.testing.assert_allclose(new.lift_m, ref.lift_m, rtol=1e-9, atol=1e-11 * ref.lift_m.max())
    assert new.contact_sets == ref.contact_sets
    assert new.contact_radii_m == ref.contact_radii_m
    assert np.array_equal(new.seat_closed, ref.seat_closed) and np.array_equal(new.on_stop, ref.on_stop)
    # (events_Pa may differ: changes while on the seat include degenerate
    # zero-force contacts whose order is decided by round-off)


def test_tableau_stays_consistent_with_G():
    # the pivoted tableau is checked against G itself after every event: the
    # residual of the active constraints and the error of the gaps (and of
    # their rates over the whole dp range) stay below the tolerance that
    # decides the events (1e-10 of the force scale), so no event is decided by
    # drift.  Measured: 1.8e-11 of the force scale at worst over the trace
    # (5.06e-8 N on 2867 N; round-off accumulated over the pivots, which
    # differs between CPUs: another machine gave < 1e-11).
    st, M = _bench_stack("orifice+crossover+spring+stop")
    f_ref = 200e5 * math.pi * (st.port_outer_radius_m**2 - st.port_inner_radius_m**2) + st.spring.preload_N
    worst = []
    contact._trace(M, 200e5, _check=lambda tab, dp: worst.append(tab.drift(M, dp)))
    e = np.array(worst)
    assert len(e) > 100
    assert e[:, 0].max() < 1e-10 * f_ref and e[:, 1].max() * 200e5 < 1e-10 * f_ref


# --- bad input ---------------------------------------------------------------


def good():
    return {
        "clamp_diameter_mm": 10.0,
        "seat_diameter_mm": 20.0,
        "young_modulus_GPa": 206.0,
        "poisson_ratio": 0.3,
        "shims": [{"od_mm": 22.0, "thickness_mm": 0.2}],
    }


def bad(mod):
    d = good()
    mod(d)
    return d


CASES = [
    (
        "shim OD inside the clamp",
        lambda d: d["shims"].append({"od_mm": 9.0, "thickness_mm": 0.2}),
        "v.s.stack.shims[1].od_mm",
        "inside the clamp",
    ),
    (
        "seat outside every shim",
        lambda d: d.update(seat_diameter_mm=25.0),
        "v.s.stack.seat_diameter_mm",
        "seat outside every shim",
    ),
    (
        "zero thickness",
        lambda d: d["shims"][0].update(thickness_mm=0.0),
        "v.s.stack.shims[0].thickness_mm",
        "thickness must be > 0",
    ),
    (
        "negative thickness",
        lambda d: d["shims"][0].update(thickness_mm=-0.1),
        "v.s.stack.shims[0].thickness_mm",
        "thickness must be > 0",
    ),
    ("stop below zero lift", lambda d: d.update(max_lift_mm=-0.1), "v.s.stack.max_lift_mm", "stop below zero lift"),
    (
        "spring preload without rate",
        lambda d: d.update(spring={"preload_N": 30.0, "diameter_mm": 18.0}),
        "v.s.stack.spring.rate_N_per_mm",
        "spring preload with no spring rate",
    ),
    (
        "unknown key",
        lambda d: d["shims"][0].update(thicknes_mm=0.2),
        "v.s.stack.shims[0].thicknes_mm",
        "did you mean 'thickness_mm'",
    ),
    ("unknown top key", lambda d: d.update(max_lift=0.3), "v.s.stack.max_lift", "did you mean 'max_lift_mm'"),
    ("missing key", lambda d: d.pop("poisson_ratio"), "v.s.stack.poisson_ratio", "required key is missing"),
    (
        "port outside seat",
        lambda d: d.update(port_outer_diameter_mm=21.0),
        "v.s.stack.port_outer_diameter_mm",
        "inside the seat",
    ),
    (
        "first shim short of seat",
        lambda d: d["shims"].insert(0, {"od_mm": 18.0, "thickness_mm": 0.2}),
        "v.s.stack.shims[0].od_mm",
        "must reach it",
    ),
    (
        "spring outside shims",
        lambda d: d.update(spring={"rate_N_per_mm": 1.0, "diameter_mm": 30.0}),
        "v.s.stack.spring.diameter_mm",
        "outside every shim",
    ),
    ("count not integer", lambda d: d["shims"][0].update(count=1.5), "v.s.stack.shims[0].count", "positive integer"),
    ("not a number", lambda d: d.update(young_modulus_GPa="206"), "v.s.stack.young_modulus_GPa", "finite number"),
]


@pytest.mark.parametrize("name,mod,key,reason", CASES, ids=[c[0] for c in CASES])
def test_bad_input_names_file_key_reason(name, mod, key, reason):
    with pytest.raises(DefinitionError) as ei:
        ss.parse_stack(bad(mod), file="damper.toml", key="v.s.stack")
    e = ei.value
    assert e.file == "damper.toml" and e.key == key and reason in e.reason
    assert str(e).startswith("damper.toml: " + key)


def test_bad_standalone_file(tmp_path):
    f = tmp_path / "s.toml"
    f.write_text("[stak]\nclamp_diameter_mm = 10\n")
    with pytest.raises(DefinitionError, match="no \\[stack\\] table") as ei:
        ss.load_stack_file(f)
    assert ei.value.file == str(f)
